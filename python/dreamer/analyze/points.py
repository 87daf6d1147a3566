"""Evaluation points (track fractions or the first two turns) and the traced steps nearest each."""

from __future__ import annotations

import math

import numpy as np

from dreamer.analyze.inputs import AnalyzeError
from dreamer.analyze.turns import find_turns


def parse_points(value: str, track) -> tuple[list[float], list[str]]:
    """Evaluation points (track fractions rounded to 1e-4) and their labels, from `turns` or a
    comma-separated list of fractions in [0, 1)."""
    if value.strip() == "turns":
        turns = find_turns(track)
        if len(turns) < 2:
            raise AnalyzeError(f"track {track.name!r} has {len(turns)} turn(s); give --points")
        points = [round(t.fraction, 4) for t in turns[:2]]
        return points, [f"turn {i + 1}" for i in range(2)]
    points = []
    for item in value.split(","):
        try:
            p = float(item)
        except ValueError:
            raise AnalyzeError(f"--points: {item.strip()!r} is not a number or 'turns'") from None
        if not (0.0 <= p < 1.0):
            raise AnalyzeError(f"--points: {p} is outside [0, 1) (a fraction of the lap)")
        points.append(round(p, 4))
    if len(set(points)) != len(points):
        raise AnalyzeError(f"--points {value!r} repeats a point")
    return points, [f"{p:g}" for p in points]


def point_key(p: float) -> str:
    """JSON key of an evaluation point."""
    return f"{p:g}"


def reached(fractions: np.ndarray, point: float) -> bool:
    """Whether a car with these track fractions (in driving order) passed `point`.

    The fractions are unwrapped across the start line; the point is reached when the driven
    interval [min, max] contains it or it plus a whole number of laps.
    """
    f = np.asarray(fractions, np.float64)  # (T,)
    if f.size == 0:
        return False
    steps = np.angle(np.exp(2j * np.pi * np.diff(f))) / (2 * np.pi)  # (T-1,) in [-0.5, 0.5)
    u = f[0] + np.concatenate([[0.0], np.cumsum(steps)])  # (T,) unwrapped
    k = math.ceil(u.min() - point)
    return point + k <= u.max() + 1e-12


def nearest_steps(fractions: np.ndarray, point: float, window: int) -> np.ndarray | None:
    """Indices of the `window` steps whose track fraction is closest to `point` (circularly),
    or None when the car never reached it."""
    if window < 1:
        raise AnalyzeError(f"--window must be >= 1, got {window}")
    f = np.asarray(fractions, np.float64)  # (T,)
    if not reached(f, point):
        return None
    dist = np.abs((f - point + 0.5) % 1.0 - 0.5)  # (T,)
    return np.sort(np.argsort(dist, kind="stable")[:window])
