"""What the analysis subcommands take from the user: NAME=VALUE pairs, agent runs, tracks, and
the LiDAR's geometry read from the env; every bad value raises AnalyzeError naming it."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np


class AnalyzeError(ValueError):
    """A user error (bad argument, missing file); the CLI prints it and exits with status 2."""


def parse_named(value: str, what: str = "--agent") -> tuple[str, str]:
    """Split NAME=VALUE (both non-empty)."""
    name, sep, rest = value.partition("=")
    if not sep or not name.strip() or not rest.strip():
        raise AnalyzeError(f"{what} {value!r} is not NAME=VALUE (e.g. lidar=runs/lidar60)")
    return name.strip(), rest.strip()


def parse_agent(value: str) -> tuple[str, Path]:
    """NAME=RUN with RUN a run directory (config.json + checkpoint.pt) or a checkpoint file."""
    from dreamer.checkpoint import find_checkpoint

    name, path = parse_named(value, "--agent")
    try:
        find_checkpoint(path)
    except FileNotFoundError as err:
        raise AnalyzeError(f"--agent {value!r}: {err}") from None
    return name, Path(path)


def load_track(track: Any):
    """A racesim.Track from a shipped name or a track file (AnalyzeError naming it otherwise)."""
    import racesim

    if isinstance(track, racesim.Track):
        return track
    try:
        return racesim.vector.load_track(track)
    except Exception as err:  # the native loader raises ValueError / OSError with its reason
        raise AnalyzeError(f"cannot load track {track!r}: {err}") from None


def lidar_spec(track) -> tuple[np.ndarray, float]:
    """The LiDAR the evaluation laps see, read from a one-env racesim env on `track`: (R,) ray
    angles relative to the heading (radians) and the maximum range (meters, the upper bound of
    its observation space)."""
    import racesim

    env = racesim.RaceVectorEnv(1, track=track, sensors=("lidar",))
    try:
        high = env.single_observation_space["lidar"].high  # (R,)
        return np.asarray(env.lidar_angles, np.float64), float(high.max())
    finally:
        env.close()
