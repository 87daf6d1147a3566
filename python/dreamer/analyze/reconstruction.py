"""`reconstruction`: the seed paper's Table I, SSIM and cosine similarity of the decoded LiDAR /
camera (and IoU / SSIM of the decoded occupancy map) at evaluation points of one lap."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from dreamer.analyze.inputs import AnalyzeError, lidar_spec, load_track
from dreamer.analyze.lap import drive_lap
from dreamer.analyze.points import nearest_steps, parse_points, point_key
from dreamer.config import EVAL_EPISODE_STEPS

CAMERA_RANGE = 255.0
"""SSIM data range of the uint8 camera image."""
METRIC_KEYS = (
    "lidar_ssim",
    "lidar_cosine",
    "camera_ssim",
    "camera_cosine",
    "occupancy_iou",
    "occupancy_ssim",
)
"""Per-point reconstruction metrics (null where the agent does not decode the modality)."""


def _cosine(a: np.ndarray, b: np.ndarray) -> float:
    """Cosine similarity; 0 where one side is all zeros (nothing in common)."""
    from dreamer.metrics import cosine_similarity

    if not np.any(a) or not np.any(b):
        return 1.0 if not np.any(a) and not np.any(b) else 0.0
    return cosine_similarity(a, b)


def point_metrics(
    truth: dict[str, np.ndarray], recon: dict[str, np.ndarray], lidar_range_m: float
) -> dict[str, Any]:
    """Reconstruction quality of one step: METRIC_KEYS, None for modalities not in `recon`.

    lidar: 1D SSIM of the (R,) scans in meters (data range `lidar_range_m`, the LiDAR's maximum
    range) and cosine similarity; camera: SSIM over RGB of the (64, 64, 3) uint8 images (data
    range 255) and cosine of the flattened pixels; occupancy: IoU of drivable cells (prediction
    >= 0.5 vs truth 1) and SSIM of the probability against the 0/1 truth (data range 1).
    """
    from dreamer.metrics import ssim

    out: dict[str, Any] = dict.fromkeys(METRIC_KEYS)
    if "lidar" in recon:
        t = np.asarray(truth["lidar"], np.float64)  # (R,)
        r = np.asarray(recon["lidar"], np.float64)  # (R,)
        out["lidar_ssim"] = ssim(t, r, data_range=lidar_range_m)
        out["lidar_cosine"] = _cosine(t, r)
    if "camera" in recon:
        t = np.asarray(truth["camera"], np.float64)  # (64, 64, 3)
        r = np.asarray(recon["camera"], np.float64)  # (64, 64, 3)
        out["camera_ssim"] = ssim(t, r, data_range=CAMERA_RANGE, channel_axis=-1)
        out["camera_cosine"] = _cosine(t, r)
    if "occupancy" in recon:
        t = np.asarray(truth["occupancy"], np.float64)  # (64, 64) 0/1
        r = np.asarray(recon["occupancy"], np.float64)  # (64, 64) probability
        pred, real = r >= 0.5, t >= 0.5
        union = np.logical_or(pred, real).sum()
        out["occupancy_iou"] = float(np.logical_and(pred, real).sum() / union) if union else 1.0
        out["occupancy_ssim"] = ssim(t, r, data_range=1.0)
    return out


def window_metrics(trace, steps: np.ndarray | None, lidar_range_m: float) -> dict[str, Any]:
    """point_metrics averaged over the given trace steps (all None when steps is None)."""
    if steps is None:
        return dict.fromkeys(METRIC_KEYS)
    rows = [point_metrics(trace.obs[t], trace.recon[t], lidar_range_m) for t in steps]
    out: dict[str, Any] = {}
    for key in METRIC_KEYS:
        vals = [r[key] for r in rows if r[key] is not None]
        out[key] = float(np.mean(vals)) if vals else None
    return out


def reconstruction(
    agents: Sequence[tuple[str, Path]],
    track: Any = "training",
    points: str = "turns",
    window: int = 5,
    driver: str | None = None,
    max_steps: int = EVAL_EPISODE_STEPS,
    device: str = "cpu",
) -> dict[str, Any]:
    """Table I as a dict: {"track", "points", "labels", "window", "agents": {NAME: {point: {...}}},
    "laps": {NAME: {"progress_laps", "collided", "steps"}}}."""
    if window < 1:
        raise AnalyzeError(f"--window must be >= 1, got {window}")
    track = load_track(track)
    pts, labels = parse_points(points, track)
    _, range_m = lidar_spec(track)
    result: dict[str, Any] = {
        "track": track.name,
        "points": pts,
        "labels": labels,
        "window": window,
        "driver": driver,
        "agents": {},
        "laps": {},
    }
    for name, run in agents:
        lap = drive_lap(name, run, track, driver, max_steps, device)
        frac = np.asarray(lap.trace.track_fraction)  # (T,)
        result["agents"][name] = {
            point_key(p): window_metrics(lap.trace, nearest_steps(frac, p, window), range_m)
            for p in pts
        }
        result["laps"][name] = {
            "progress_laps": lap.progress_laps,
            "collided": lap.collided,
            "steps": len(frac),
            "decoded": list(lap.controller.decoded),
        }
    return result


def reconstruction_markdown(result: dict[str, Any]) -> str:
    """The reconstruction table: one row per agent and point, n/a where not decoded/reached."""
    from dreamer.metrics import markdown_table

    columns = [
        ("lidar_ssim", "LiDAR SSIM", ".3f"),
        ("lidar_cosine", "LiDAR cosine", ".3f"),
        ("camera_ssim", "camera SSIM", ".3f"),
        ("camera_cosine", "camera cosine", ".3f"),
    ]
    if any("occupancy" in lap["decoded"] for lap in result["laps"].values()):
        columns += [("occupancy_iou", "map IoU", ".3f"), ("occupancy_ssim", "map SSIM", ".3f")]
    columns.append(("reached", "reached", "s"))
    rows = {}
    for name, per_point in result["agents"].items():
        for p, label in zip(result["points"], result["labels"], strict=True):
            row = dict(per_point[point_key(p)])
            row["reached"] = "no" if all(row[k] is None for k in METRIC_KEYS) else "yes"
            where = label if label == point_key(p) else f"{label} ({point_key(p)})"
            rows[f"{name} @ {where}"] = row
    return markdown_table(rows, columns)
