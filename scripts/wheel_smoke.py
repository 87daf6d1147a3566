"""Run inside a fresh venv that holds the installed racesim wheel (scripts/wheel_check.sh).

`core`: the wheel with only its core dependencies (numpy, gymnasium). The installed package
(not the source tree) passes Gymnasium's env checker, its vector env steps, and the Dreamer
package, whose dependencies are not there, names the `train` extra, both on import and from
`python -m dreamer.train --help` and the `dreamer-train` script.
`train`: the `train` extra installed: `python -m dreamer.train --help` and `dreamer-train
--help` work.
"""

from __future__ import annotations

import subprocess
import sys
import warnings
from pathlib import Path

EXTRA_HINT = "racesim[train]"
"""What the ImportError for the missing `train` extra must say (racesim/_extras.py)."""


def _installed(module) -> None:
    """The module comes from this venv's site-packages, not a source tree on the path."""
    where = Path(module.__file__).resolve()
    assert Path(sys.prefix).resolve() in where.parents, f"{module.__name__} from {where}"


def _script(name: str) -> str:
    return str(Path(sys.executable).parent / name)


def _run(cmd: list[str]) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300)


def core() -> None:
    import gymnasium
    import numpy as np
    from gymnasium.utils.env_checker import check_env

    import racesim

    _installed(racesim)
    env = gymnasium.make("racesim/Race-v0").unwrapped
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env)
    # The paper's action box (motor from 0.005) draws only the checker's advice to use a
    # symmetric box (tests/test_env.py); anything else is a finding.
    others = [str(w.message) for w in caught if "symmetric" not in str(w.message)]
    assert not others, others
    env.close()

    n = 4
    envs = racesim.RaceVectorEnv(n, sensors=("lidar", "state"), seed=0)
    obs, _ = envs.reset(seed=0)
    assert obs["lidar"].shape == (n, 1080), obs["lidar"].shape
    progress = np.zeros(n)
    for _ in range(50):
        actions = np.tile(np.array([[0.5, 0.0]], np.float32), (n, 1))
        obs, reward, terminated, truncated, info = envs.step(actions)
        assert reward.shape == (n,) and np.isfinite(reward).all()
        progress = np.maximum(progress, info["progress"])
    assert (progress > 0).all(), progress  # every car drove forward
    envs.close()

    try:
        import dreamer  # noqa: F401
    except ImportError as err:
        assert EXTRA_HINT in str(err), str(err)
    else:
        raise AssertionError("import dreamer worked without the train extra")
    for cmd in ([sys.executable, "-m", "dreamer.train", "--help"], [_script("dreamer-train")]):
        out = _run(cmd)
        assert out.returncode != 0 and EXTRA_HINT in out.stderr, (cmd, out.stderr[-2000:])
    out = _run([_script("racesim-bench"), "--help"])
    assert out.returncode == 0 and "racesim-bench" in out.stdout, out.stdout + out.stderr
    print(f"core: racesim {racesim.__version__} from the wheel: check_env passed, "
          f"RaceVectorEnv({n}) stepped, dreamer names the train extra")  # fmt: skip


def train() -> None:
    import dreamer

    _installed(dreamer)
    for cmd in (
        [sys.executable, "-m", "dreamer.train", "--help"],
        [_script("dreamer-train"), "-h"],
    ):
        out = _run(cmd)
        assert out.returncode == 0 and "--resume" in out.stdout, (cmd, out.stderr[-2000:])
    print("train: dreamer.train --help and dreamer-train -h work from the sdist's install")


if __name__ == "__main__":
    {"core": core, "train": train}[sys.argv[1]]()
