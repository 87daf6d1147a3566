"""How a command was started, for its usage and hint lines: `python -m MODULE` or the script
that pyproject.toml's [project.scripts] installs for it."""

from __future__ import annotations

import sys
from pathlib import Path


def prog(module: str, script: str) -> str:
    """`script` when the process runs that installed script, else `python -m module`."""
    return script if Path(sys.argv[0]).name == script else f"python -m {module}"
