"""The turns of a track's centerline (where the reconstruction is evaluated: `--points turns`)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

TURN_MIN_CURVATURE = 1.0 / 25.0
"""A centerline sample belongs to a turn when its smoothed |curvature| is at least this (1/m),
i.e. its radius is under 25 m."""
TURN_MIN_ANGLE_DEG = 30.0
"""A turn must change the heading by at least this much (drops kinks and spline wiggles)."""
TURN_SMOOTH_M = 1.0
"""Arc length of the moving average applied to the curvature before thresholding, meters."""


@dataclass
class Turn:
    """One turn of a track's centerline."""

    fraction: float
    """Middle of the turn (half of its heading change done), fraction of the lap in [0, 1)."""
    start: float
    """Where the turn begins, fraction of the lap."""
    end: float
    """Where it ends, fraction of the lap (smaller than `start` when it spans the start line)."""
    angle_deg: float
    """Signed heading change, degrees (positive: left)."""
    min_radius_m: float
    """Smallest radius of the smoothed curvature within the turn, meters."""


def centerline_curvature(centerline: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(s, dh, kappa): arc length of each vertex from vertex 0, the signed heading change at
    each vertex (radians, left positive) and the curvature there (1/m), of a closed polyline."""
    c = np.asarray(centerline, np.float64)  # (M, 2)
    d = np.roll(c, -1, axis=0) - c  # (M, 2) segment i: vertex i -> i + 1
    seg = np.hypot(d[:, 0], d[:, 1])  # (M,)
    s = np.concatenate([[0.0], np.cumsum(seg)[:-1]])  # (M,)
    heading = np.arctan2(d[:, 1], d[:, 0])  # (M,)
    dh = np.angle(np.exp(1j * (heading - np.roll(heading, 1))))  # (M,) turn at vertex i
    kappa = dh / (0.5 * (seg + np.roll(seg, 1)))  # (M,) turn angle / length around vertex i
    return s, dh, kappa


def find_turns(
    track,
    min_curvature: float = TURN_MIN_CURVATURE,
    min_angle_deg: float = TURN_MIN_ANGLE_DEG,
    smooth_m: float = TURN_SMOOTH_M,
) -> list[Turn]:
    """The turns of a track in driving order from the start line (vertex 0 of its centerline).

    Curvature kappa at each centerline vertex = the heading change there over the mean length of
    its two segments, smoothed by a circular moving average over `smooth_m` of arc length. A turn
    is a maximal run of vertices with |kappa| >= `min_curvature` and one sign (a left-right
    chicane is two turns), circular so a turn may span the start line, whose total heading change
    is at least `min_angle_deg`. Its point is where half of that heading change is done: the
    middle of a constant-radius arc, the apex of a symmetric turn. Turns are ordered by that point.
    """
    c = np.asarray(track.centerline, np.float64)  # (M, 2)
    m = len(c)
    s, dh, kappa = centerline_curvature(c)
    length = float(s[-1] + np.hypot(*(c[0] - c[-1])))
    spacing = length / m
    half = max(0, int(round(0.5 * smooth_m / spacing)))
    kernel = np.ones(2 * half + 1) / (2 * half + 1)
    padded = np.concatenate([kappa[m - half :], kappa, kappa[:half]]) if half else kappa
    smooth = np.convolve(padded, kernel, mode="valid")  # (M,)
    label = np.where(smooth >= min_curvature, 1, np.where(smooth <= -min_curvature, -1, 0))
    if np.all(label == label[0]):
        if label[0] == 0:
            return []
        runs = [np.arange(m)]  # one turn all the way round (a circle)
    else:
        # rotate so index 0 starts a run, then split where the label changes
        first = int(np.flatnonzero(label != np.roll(label, 1))[0])
        order = (np.arange(m) + first) % m
        cuts = np.flatnonzero(np.diff(label[order]) != 0) + 1
        runs = [r for r in np.split(order, cuts) if label[r[0]] != 0]
    turns = []
    for idx in runs:
        angle = float(dh[idx].sum())
        if abs(math.degrees(angle)) < min_angle_deg:
            continue
        # arc length along the run, unwrapped across the start line
        s_run = s[idx] + length * (np.concatenate([[0], np.cumsum(np.diff(s[idx]) < 0)]))  # (K,)
        # fraction of the heading change done at each vertex, its own change counted half
        done = (np.cumsum(dh[idx]) - 0.5 * dh[idx]) / angle  # (K,)
        s_mid = float(np.interp(0.5, np.maximum.accumulate(done), s_run)) % length
        turns.append(
            Turn(
                fraction=float(s_mid / length),
                start=float(s[idx[0]] / length),
                end=float(s[idx[-1]] / length),
                angle_deg=math.degrees(angle),
                min_radius_m=float(1.0 / np.abs(smooth[idx]).max()),
            )
        )
    return sorted(turns, key=lambda t: t.fraction)
