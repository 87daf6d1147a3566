"""Optional dependencies: which extra brings which module, and the error that says so.

`pip install racesim` gives the simulator and its Gymnasium environments (numpy, gymnasium);
everything else comes with an extra (pyproject.toml): `video` (imageio + its ffmpeg plugin),
`sb3` (stable-baselines3), `train` (torch and the Dreamer agent's needs), `sweep` (ray), `dev`.
"""

from __future__ import annotations

import importlib
import importlib.util
from types import ModuleType


def missing_extra(module: str, extra: str, user: str) -> ImportError:
    """The ImportError for `user` needing `module`, which the `extra` extra installs."""
    return ImportError(
        f"{user} needs {module.split('.')[0]!r}, which is not installed; it comes with the "
        f"{extra!r} extra: pip install 'racesim[{extra}]'"
    )


def require(module: str, extra: str, user: str) -> ModuleType:
    """Import `module`, or raise an ImportError naming the extra that installs it."""
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as err:
        # Only the optional module itself being absent is ours to explain; a broken
        # installation (a missing dependency of that module) keeps its own message.
        if err.name is None or err.name.split(".")[0] != module.split(".")[0]:
            raise
        raise missing_extra(module, extra, user) from err


def require_installed(modules: tuple[str, ...], extra: str, user: str) -> None:
    """Check, without importing them, that top-level `modules` are installed."""
    for module in modules:
        if importlib.util.find_spec(module) is None:
            raise missing_extra(module, extra, user)
