"""`python -m dreamer.analyze`: the seed paper's reconstruction table, latent map and learning
curves, from trained runs.

    # Table I: SSIM and cosine similarity of the decoded LiDAR / camera at the first two turns
    python -m dreamer.analyze reconstruction --agent lidar=runs/lidar60 --agent mm=runs/mm \\
        --track training --points turns --out recon.json --markdown recon.md

    # t-SNE of the posterior states along one lap, colored by track position, beside the track
    python -m dreamer.analyze latent-map --agent lidar=runs/lidar60 --out latent.png
    python -m dreamer.analyze latent-map --agent mm=runs/mm --driver waypoint-follower --out l.png

    # learning curves: mean and min/max band over seeds (one glob per variant), or by agent
    python -m dreamer.analyze curves --run lidar='runs/lidar_s*' --run mm='runs/mm_s*' \\
        --out curves.png --json curves.json
    python -m dreamer.analyze curves runs/lidar_s0 runs/mm_s0 --out curves.png

    # qualitative figure: camera / LiDAR / occupancy truth vs reconstruction at each point
    python -m dreamer.analyze recon-grid --agent mm=runs/mm --points turns --out grid.png

Every agent subcommand drives one lap (grid start, stopped at the first lap or after
`--max-steps` physics steps, 40 s by default) with the agent's own policy, or with
`--driver NAME` a rule-based driver steers while the agent only filters its observations
(its posterior is updated with the driver's actions). Evaluation points are track fractions in
[0, 1) or `turns`: the middles of the track's first and second turns (`find_turns`). A point the
car did not reach (crash or time limit) gets null metrics. Outputs are written atomically.
"""

from __future__ import annotations

import argparse
import glob
import json
import math
import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from dreamer.fileio import atomic_write, atomic_write_text, read_jsonl
from dreamer.rollout import DRIVER_SENSORS, DRIVERS, AgentController

LIDAR_RANGE_M = 15.0
"""SSIM data range of the LiDAR scan (its maximum range), meters."""
CAMERA_RANGE = 255.0
"""SSIM data range of the uint8 camera image."""
TURN_MIN_CURVATURE = 1.0 / 25.0
"""A centerline sample belongs to a turn when its smoothed |curvature| is at least this (1/m),
i.e. its radius is under 25 m."""
TURN_MIN_ANGLE_DEG = 30.0
"""A turn must change the heading by at least this much (drops kinks and spline wiggles)."""
TURN_SMOOTH_M = 1.0
"""Arc length of the moving average applied to the curvature before thresholding, meters."""
METRIC_KEYS = (
    "lidar_ssim",
    "lidar_cosine",
    "camera_ssim",
    "camera_cosine",
    "occupancy_iou",
    "occupancy_ssim",
)
"""Per-point reconstruction metrics (null where the agent does not decode the modality)."""
FIG_DPI = 100
"""Dots per inch of every figure (sizes are given in inches, so pixels = inches * 100)."""


class AnalyzeError(ValueError):
    """A user error (bad argument, missing file); the CLI prints it and exits with status 2."""


# -- argument parsing helpers ---------------------------------------------------------------------
def parse_named(value: str, what: str = "--agent") -> tuple[str, str]:
    """Split NAME=VALUE (both non-empty)."""
    name, sep, rest = value.partition("=")
    if not sep or not name.strip() or not rest.strip():
        raise AnalyzeError(f"{what} {value!r} is not NAME=VALUE (e.g. lidar=runs/lidar60)")
    return name.strip(), rest.strip()


def parse_agent(value: str) -> tuple[str, Path]:
    """NAME=RUN with RUN a run directory (config.json + checkpoint.pt) or a checkpoint file."""
    from dreamer.rollout import find_checkpoint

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


# -- turns ----------------------------------------------------------------------------------------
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


# -- driving one lap ------------------------------------------------------------------------------
class FilteringController(AgentController):
    """A rule-based driver steers; the agent only filters (posterior updated with its actions).

    Its trace has the agent's features and reconstructions of states the agent might never reach
    on its own (an untrained agent crashes at once).
    """

    def __init__(self, agent, cfg, driver: str, name: str = "agent") -> None:
        if driver not in DRIVERS:
            raise AnalyzeError(f"unknown driver {driver!r}; allowed: {', '.join(DRIVERS)}")
        super().__init__(agent, cfg, name)
        self.driver = driver
        self.sensors = tuple(dict.fromkeys((*self.sensors, *DRIVER_SENSORS[driver])))

    def act(self, env, obs: dict[str, np.ndarray], is_first: np.ndarray) -> np.ndarray:
        """(N, 2) driver actions; the posterior sees the previous driver action."""
        from dreamer.agent import from_env_action

        super().act(env, obs, is_first)  # posterior update; the agent's own action is discarded
        action = env.driver_actions(self.driver)  # (N, 2) in the env's box
        low, high = env.single_action_space.low, env.single_action_space.high
        own = np.clip(from_env_action(action, low, high), -1.0, 1.0)  # (N, 2) in [-1, 1]
        self.state = (self.state[0], self._tensor(own))
        return action


@dataclass
class Lap:
    """One traced lap of an agent."""

    name: str
    controller: AgentController
    trace: Any
    """dreamer.rollout.Trace of the lap."""
    progress_laps: float
    collided: bool


def drive_lap(
    name: str,
    run: Path,
    track,
    driver: str | None = None,
    max_steps: int = 4000,
    device: str = "cpu",
    seed: int = 0,
) -> Lap:
    """Load the agent of `run` and trace one lap from the grid (see the module docstring)."""
    from dreamer.rollout import EvalSpec, load_agent, play

    agent, cfg = load_agent(run, device)
    controller = (
        FilteringController(agent, cfg, driver, name)
        if driver
        else AgentController(agent, cfg, name)
    )
    spec = EvalSpec(
        track=track, episodes=1, max_episode_steps=max_steps, start="grid", race_laps=1, seed=seed
    )
    episodes, trace = play(controller, spec, trace=True, extra_sensors=controller.decoded)
    return Lap(name, controller, trace, episodes[0].progress_laps, episodes[0].collided)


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


# -- reconstruction metrics -----------------------------------------------------------------------
def _cosine(a: np.ndarray, b: np.ndarray) -> float:
    """Cosine similarity; 0 where one side is all zeros (nothing in common)."""
    from dreamer.metrics import cosine_similarity

    if not np.any(a) or not np.any(b):
        return 1.0 if not np.any(a) and not np.any(b) else 0.0
    return cosine_similarity(a, b)


def point_metrics(truth: dict[str, np.ndarray], recon: dict[str, np.ndarray]) -> dict[str, Any]:
    """Reconstruction quality of one step: METRIC_KEYS, None for modalities not in `recon`.

    lidar: 1D SSIM of the (R,) scans in meters (data range 15 m) and cosine similarity; camera:
    SSIM over RGB of the (64, 64, 3) uint8 images (data range 255) and cosine of the flattened
    pixels; occupancy: IoU of drivable cells (prediction >= 0.5 vs truth 1) and SSIM of the
    probability against the 0/1 truth (data range 1).
    """
    from dreamer.metrics import ssim

    out: dict[str, Any] = dict.fromkeys(METRIC_KEYS)
    if "lidar" in recon:
        t = np.asarray(truth["lidar"], np.float64)  # (R,)
        r = np.asarray(recon["lidar"], np.float64)  # (R,)
        out["lidar_ssim"] = ssim(t, r, data_range=LIDAR_RANGE_M)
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


def window_metrics(trace, steps: np.ndarray | None) -> dict[str, Any]:
    """point_metrics averaged over the given trace steps (all None when steps is None)."""
    if steps is None:
        return dict.fromkeys(METRIC_KEYS)
    rows = [point_metrics(trace.obs[t], trace.recon[t]) for t in steps]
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
    max_steps: int = 4000,
    device: str = "cpu",
) -> dict[str, Any]:
    """Table I as a dict: {"track", "points", "labels", "window", "agents": {NAME: {point: {...}}},
    "laps": {NAME: {"progress_laps", "collided", "steps"}}}."""
    if window < 1:
        raise AnalyzeError(f"--window must be >= 1, got {window}")
    track = load_track(track)
    pts, labels = parse_points(points, track)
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
            point_key(p): window_metrics(lap.trace, nearest_steps(frac, p, window)) for p in pts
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


# -- latent map -----------------------------------------------------------------------------------
def tsne_2d(features: np.ndarray, perplexity: float, seed: int = 0) -> tuple[np.ndarray, float]:
    """(N, 2) t-SNE embedding of (N, F) features and the perplexity used.

    sklearn needs perplexity < N; with few states it is clamped to (N - 1) / 3 (the usual
    3 * perplexity < N), at least 1.
    """
    from sklearn.manifold import TSNE

    n = len(features)
    if n < 5:
        raise AnalyzeError(f"t-SNE needs at least 5 states, the lap traced {n}")
    used = float(perplexity)
    if used >= (n - 1) / 3:
        used = max(1.0, (n - 1) / 3)
    tsne = TSNE(
        n_components=2, perplexity=used, init="pca", learning_rate="auto", random_state=seed
    )
    return tsne.fit_transform(np.asarray(features, np.float64)), used  # (N, 2)


def _track_axes(ax, track, cmap: str, positions: np.ndarray | None = None) -> None:
    """Walls in grey, centerline colored by track fraction, optionally the driven path."""
    from matplotlib.collections import LineCollection

    for wall, closed in zip(track.walls, track.walls_closed, strict=True):
        w = np.vstack([wall, wall[:1]]) if closed else wall  # (K, 2)
        ax.plot(w[:, 0], w[:, 1], color="0.6", lw=0.8)
    c = np.asarray(track.centerline)  # (M, 2)
    s, _, _ = centerline_curvature(c)
    closed_c = np.vstack([c, c[:1]])  # (M + 1, 2)
    segments = np.stack([closed_c[:-1], closed_c[1:]], axis=1)  # (M, 2, 2)
    lc = LineCollection(segments, cmap=cmap, norm=_norm01(), linewidths=3)
    lc.set_array(s / track.length_m)
    ax.add_collection(lc)
    if positions is not None:
        ax.plot(positions[:, 0], positions[:, 1], color="k", lw=0.6, ls="--", label="driven")
        ax.legend(loc="upper right", fontsize=7)
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def _norm01():
    from matplotlib.colors import Normalize

    return Normalize(0.0, 1.0)


def latent_map(
    name: str,
    run: Path,
    out: Path,
    track: Any = "training",
    perplexity: float = 30.0,
    driver: str | None = None,
    max_steps: int = 4000,
    device: str = "cpu",
    cmap: str = "twilight",
) -> dict[str, Any]:
    """Write the latent-map PNG; returns {"states", "perplexity", "progress_laps", ...}."""
    track = load_track(track)
    lap = drive_lap(name, run, track, driver, max_steps, device)
    feats = lap.trace.stacked("features")  # (N, S + D)
    frac = np.asarray(lap.trace.track_fraction)  # (N,)
    emb, used = tsne_2d(feats, perplexity)  # (N, 2)
    if used != perplexity:
        print(
            f"latent-map: perplexity {perplexity:g} clamped to {used:g} "
            f"(t-SNE needs perplexity < states; {len(feats)} states)",
            file=sys.stderr,
        )
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_e, ax_t) = plt.subplots(
        1, 2, figsize=(12, 5.5), dpi=FIG_DPI, layout="constrained", width_ratios=(1, 1.3)
    )
    sc = ax_e.scatter(emb[:, 0], emb[:, 1], c=frac, cmap=cmap, norm=_norm01(), s=10)
    ax_e.set_xlabel("t-SNE 1")
    ax_e.set_ylabel("t-SNE 2")
    ax_e.set_title(f"posterior states (perplexity {used:g})")
    poses = lap.trace.stacked("poses")[:, 0, :2]  # (N, 2) ego x, y
    _track_axes(ax_t, track, cmap, poses)
    ax_t.set_title("track (centerline by fraction)")
    fig.colorbar(sc, ax=ax_t, label="track fraction", shrink=0.8)
    how = f", driven by {driver}" if driver else ""
    fig.suptitle(f"{name} on {track.name}: {len(feats)} states{how}")
    _save_figure(fig, out)
    plt.close(fig)
    return {
        "states": len(feats),
        "perplexity": used,
        "progress_laps": lap.progress_laps,
        "collided": lap.collided,
    }


# -- reconstruction grid --------------------------------------------------------------------------
def _lidar_angles(track) -> np.ndarray:
    """(R,) LiDAR ray angles relative to the heading, radians (from a one-env racesim batch)."""
    import racesim

    env = racesim.RaceVectorEnv(1, track=track, sensors=("lidar",))
    try:
        return np.asarray(env.lidar_angles, np.float64)
    finally:
        env.close()


def recon_grid(
    name: str,
    run: Path,
    out: Path,
    track: Any = "training",
    points: str = "turns",
    driver: str | None = None,
    max_steps: int = 4000,
    device: str = "cpu",
) -> dict[str, Any]:
    """Write the qualitative figure: one column per point, rows camera truth / reconstruction,
    LiDAR top-down (truth grey, reconstruction red, car at the origin heading up), occupancy
    truth / prediction; only the modalities the agent decodes. Returns the steps shown."""
    track = load_track(track)
    pts, labels = parse_points(points, track)
    lap = drive_lap(name, run, track, driver, max_steps, device)
    decoded = lap.controller.decoded
    frac = np.asarray(lap.trace.track_fraction)  # (T,)
    steps = [nearest_steps(frac, p, 1) for p in pts]
    shown = [None if s is None else int(s[0]) for s in steps]
    rows: list[str] = []
    if "camera" in decoded:
        rows += ["camera truth", "camera recon"]
    if "lidar" in decoded:
        rows.append("lidar")
    if "occupancy" in decoded:
        rows += ["occupancy truth", "occupancy recon"]
    angles = _lidar_angles(track) if "lidar" in decoded else None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(
        len(rows), len(pts), figsize=(3.2 * len(pts), 3.0 * len(rows)), dpi=FIG_DPI, squeeze=False
    )
    for j, (p, label, t) in enumerate(zip(pts, labels, shown, strict=True)):
        for i, row in enumerate(rows):
            ax = axes[i, j]
            if j == 0:
                ax.set_ylabel(row)
            if t is None:
                ax.text(0.5, 0.5, "not reached", ha="center", va="center", transform=ax.transAxes)
                ax.set_xticks([])
                ax.set_yticks([])
                if i == 0:
                    ax.set_title(f"{label} ({p:g})")
                continue
            truth, recon = lap.trace.obs[t], lap.trace.recon[t]
            if row.startswith("camera"):
                img = truth["camera"] if row == "camera truth" else recon["camera"]  # (64, 64, 3)
                ax.imshow(img, interpolation="nearest")
                ax.set_xticks([])
                ax.set_yticks([])
            elif row == "lidar":
                for scan, color, size, lab in (
                    (truth, "k", 2.0, "truth"),
                    (recon, "tab:red", 0.8, "recon"),
                ):
                    r = np.asarray(scan["lidar"], np.float64)  # (R,)
                    # car frame x forward, y left -> plot forward up, left to the left
                    ax.scatter(-r * np.sin(angles), r * np.cos(angles), s=size, c=color, label=lab)
                ax.plot([0], [0], marker="^", color="tab:blue", ms=6)
                # zoom on the walls in view: rays at the maximum range hit nothing
                hits = np.asarray(truth["lidar"], np.float64)
                hits = hits[hits < 0.99 * LIDAR_RANGE_M]
                lim = min(LIDAR_RANGE_M, float(hits.max()) + 1.0) if hits.size else LIDAR_RANGE_M
                ax.set_xlim(-lim, lim)
                ax.set_ylim(-0.5 * lim, 1.5 * lim)
                ax.set_aspect("equal")
                ax.tick_params(labelsize=6)
                if j == 0:
                    ax.legend(loc="lower right", fontsize=6, markerscale=4)
            else:
                img = truth["occupancy"] if row == "occupancy truth" else recon["occupancy"]
                ax.imshow(img, cmap="gray", vmin=0, vmax=1, interpolation="nearest")  # (64, 64)
                ax.set_xticks([])
                ax.set_yticks([])
            if i == 0:
                m = point_metrics(truth, recon)
                score = ", ".join(
                    f"{k.split('_')[0]} {m[k]:.2f}"
                    for k in METRIC_KEYS
                    if k.endswith("ssim") and m[k] is not None
                )
                ax.set_title(f"{label} ({p:g}), step {t}\nSSIM: {score}", fontsize=8)
    how = f", driven by {driver}" if driver else ""
    fig.suptitle(f"{name} on {track.name}: truth vs reconstruction{how}")
    fig.tight_layout()
    _save_figure(fig, out)
    plt.close(fig)
    return {"points": pts, "steps": shown}


# -- learning curves ------------------------------------------------------------------------------
def read_metrics(run: Path, kind: str, metric: str) -> tuple[np.ndarray, np.ndarray]:
    """(steps, values) of the `kind` rows of run/metrics.jsonl that carry `metric`."""
    path = Path(run) / "metrics.jsonl"
    if not path.is_file():
        raise AnalyzeError(f"run {str(run)!r} has no metrics.jsonl")
    steps, values = [], []
    for row in read_jsonl(path):  # a torn last line (a killed run) is dropped with a warning
        if row.get("kind") == kind and row.get(metric) is not None:
            steps.append(float(row["step"]))
            values.append(float(row[metric]))
    return np.asarray(steps), np.asarray(values)


def resolve_runs(specs: Sequence[str], dirs: Sequence[str]) -> dict[str, list[Path]]:
    """Variants -> run directories, from LABEL=GLOB specs and from plain directories grouped by
    their config.json "agent"."""
    variants: dict[str, list[Path]] = {}
    for spec in specs:
        label, pattern = parse_named(spec, "--run")
        matches = sorted(Path(p) for p in glob.glob(os.path.expanduser(pattern)))
        matches = [p for p in matches if p.is_dir()]
        if not matches:
            raise AnalyzeError(f"--run {spec!r}: the glob {pattern!r} matches no directory")
        variants.setdefault(label, []).extend(matches)
    for d in dirs:
        cfg = Path(d) / "config.json"
        if not cfg.is_file():
            raise AnalyzeError(f"run {d!r} has no config.json (needed to group it by agent)")
        agent = json.loads(cfg.read_text()).get("agent", "unknown")
        variants.setdefault(agent, []).append(Path(d))
    if not variants:
        raise AnalyzeError("curves needs --run LABEL=GLOB or run directories")
    return variants


def bin_curves(
    variants: dict[str, list[Path]], metric: str = "progress", kind: str = "episode", bins: int = 50
) -> dict[str, Any]:
    """Per run the mean `metric` per bin of a common env-step grid (bins over [0, the largest
    step of any run]; a row at step x goes to bin floor(x / width), the last bin closed); per
    variant the mean, min and max over the runs that have data in each bin (others are NaN)."""
    if bins < 1:
        raise AnalyzeError(f"--bins must be >= 1, got {bins}")
    data = {
        label: [(run, *read_metrics(run, kind, metric)) for run in runs]
        for label, runs in variants.items()
    }
    for runs in data.values():
        for run, steps, _ in runs:
            if steps.size == 0:
                raise AnalyzeError(f"run {str(run)!r} has no {kind!r} rows with {metric!r}")
    x_max = max(float(steps.max()) for runs in data.values() for _, steps, _ in runs)
    edges = np.linspace(0.0, x_max, bins + 1)  # (B + 1,)
    out: dict[str, Any] = {
        "metric": metric,
        "kind": kind,
        "bin_edges": edges.tolist(),
        "x": (0.5 * (edges[:-1] + edges[1:])).tolist(),
        "variants": {},
    }
    for label, runs in data.items():
        per_run = np.full((len(runs), bins), np.nan)  # (runs, B)
        for i, (_, steps, values) in enumerate(runs):
            idx = np.clip(np.searchsorted(edges, steps, side="right") - 1, 0, bins - 1)  # (rows,)
            total = np.bincount(idx, weights=values, minlength=bins)  # (B,)
            count = np.bincount(idx, minlength=bins)  # (B,)
            with np.errstate(invalid="ignore", divide="ignore"):
                per_run[i] = np.where(count > 0, total / np.maximum(count, 1), np.nan)
        n = np.sum(~np.isnan(per_run), axis=0)  # (B,)
        with np.errstate(invalid="ignore"):
            safe = np.where(np.isnan(per_run), 0.0, per_run)
            mean = np.where(n > 0, safe.sum(0) / np.maximum(n, 1), np.nan)
            lo = np.where(n > 0, np.where(np.isnan(per_run), np.inf, per_run).min(0), np.nan)
            hi = np.where(n > 0, np.where(np.isnan(per_run), -np.inf, per_run).max(0), np.nan)
        out["variants"][label] = {
            "runs": [str(r) for r, _, _ in runs],
            "mean": _nan_list(mean),
            "min": _nan_list(lo),
            "max": _nan_list(hi),
            "n": n.tolist(),
            "per_run": [_nan_list(r) for r in per_run],
        }
    return out


def _nan_list(x: np.ndarray) -> list[float | None]:
    return [None if not math.isfinite(v) else float(v) for v in x]


def plot_curves(curves: dict[str, Any], out: Path, title: str = "") -> None:
    """Mean line and min/max band per variant against env steps (800 x 500 px)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x = np.asarray(curves["x"])  # (B,)
    fig, ax = plt.subplots(figsize=(8, 5), dpi=FIG_DPI)
    for k, (label, v) in enumerate(curves["variants"].items()):
        color = f"C{k % 10}"
        mean, lo, hi = (
            np.array([np.nan if y is None else y for y in v[key]]) for key in ("mean", "min", "max")
        )
        runs = len(v["runs"])
        ax.plot(x, mean, color=color, lw=1.6, label=f"{label} ({runs} run{'s' * (runs > 1)})")
        if runs > 1:
            ax.fill_between(x, lo, hi, color=color, alpha=0.2, lw=0)
    ax.set_xlabel("env steps (physics)")
    unit = " (laps)" if curves["metric"] == "progress" else ""
    ax.set_ylabel(f"mean {curves['metric']}{unit}")
    ax.set_title(title or f"{curves['kind']} {curves['metric']}: mean and min/max over seeds")
    ax.grid(alpha=0.3)
    ax.legend(loc="best")
    fig.tight_layout()
    _save_figure(fig, out)
    plt.close(fig)


# -- output ---------------------------------------------------------------------------------------
def _save_figure(fig, path: Path) -> None:
    fmt = Path(path).suffix.lstrip(".").lower() or "png"
    atomic_write(path, lambda tmp: fig.savefig(tmp, format=fmt, dpi=FIG_DPI))


# -- command line ---------------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    """The command line of `python -m dreamer.analyze`."""
    p = argparse.ArgumentParser(
        prog="python -m dreamer.analyze",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=__doc__.split("\n\n", 1)[1],
    )
    sub = p.add_subparsers(dest="command", required=True)

    def lap_args(sp: argparse.ArgumentParser, many: bool) -> None:
        sp.add_argument(
            "--agent",
            action="append" if many else None,
            default=[] if many else None,
            required=not many,
            metavar="NAME=RUN",
            help="agent name and run directory (config.json + checkpoint.pt) or checkpoint",
        )
        sp.add_argument("--track", default="training", help="shipped track name or track file")
        sp.add_argument(
            "--driver",
            choices=DRIVERS,
            default=None,
            help="drive with this rule-based driver while the agent only filters",
        )
        sp.add_argument(
            "--max-steps", type=int, default=4000, help="physics steps of the lap (4000 = 40 s)"
        )
        sp.add_argument("--device", default="cpu", help="torch device")

    sp = sub.add_parser("reconstruction", help="Table I: SSIM / cosine at evaluation points")
    lap_args(sp, many=True)
    sp.add_argument("--points", default="turns", help="'turns' or fractions, e.g. 0.12,0.3")
    sp.add_argument("--window", type=int, default=5, help="agent steps averaged per point")
    sp.add_argument("--out", type=Path, help="JSON output")
    sp.add_argument("--markdown", type=Path, help="Markdown table output")

    sp = sub.add_parser("latent-map", help="t-SNE of the posterior states along one lap")
    lap_args(sp, many=False)
    sp.add_argument("--out", type=Path, required=True, help="PNG output")
    sp.add_argument("--perplexity", type=float, default=30.0, help="t-SNE perplexity")

    sp = sub.add_parser("curves", help="learning curves over seeds")
    sp.add_argument("runs", nargs="*", help="run directories, grouped by config.json 'agent'")
    sp.add_argument("--run", action="append", default=[], metavar="LABEL=GLOB", help="a variant")
    sp.add_argument("--out", type=Path, required=True, help="PNG output")
    sp.add_argument("--metric", default="progress", help="field of the rows to plot")
    sp.add_argument("--kind", default="episode", choices=("episode", "eval"), help="row kind")
    sp.add_argument("--bins", type=int, default=50, help="env-step bins")
    sp.add_argument("--json", type=Path, help="write the binned curves here")

    sp = sub.add_parser("recon-grid", help="truth vs reconstruction at evaluation points")
    lap_args(sp, many=False)
    sp.add_argument("--points", default="turns", help="'turns' or fractions, e.g. 0.12,0.3")
    sp.add_argument("--out", type=Path, required=True, help="PNG output")
    return p


def main(argv: list[str] | None = None) -> dict[str, Any]:
    """Run one subcommand; user errors exit with status 2 and the message."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        if getattr(args, "max_steps", 1) < 1:
            raise AnalyzeError(f"--max-steps must be >= 1, got {args.max_steps}")
        if args.command == "curves":
            variants = resolve_runs(args.run, args.runs)
            curves = bin_curves(variants, args.metric, args.kind, args.bins)
        else:
            agents = [
                parse_agent(a)
                for a in (args.agent if args.command == "reconstruction" else [args.agent])
            ]
            if not agents:
                raise AnalyzeError("reconstruction needs at least one --agent NAME=RUN")
            track = load_track(args.track)
            if hasattr(args, "points"):
                parse_points(args.points, track)  # fail early, before any lap is driven
            if getattr(args, "window", 1) < 1:
                raise AnalyzeError(f"--window must be >= 1, got {args.window}")
    except AnalyzeError as err:
        parser.error(str(err))

    import torch

    torch.set_num_threads(1)
    if args.command == "curves":
        plot_curves(curves, args.out)
        if args.json:
            atomic_write_text(args.json, json.dumps(curves, indent=2) + "\n")
        for label, v in curves["variants"].items():
            last = next((m for m in reversed(v["mean"]) if m is not None), None)
            print(f"{label}: {len(v['runs'])} run(s), last binned mean {args.metric} {last}")
        print(f"wrote {args.out}")
        return curves
    if args.command == "reconstruction":
        result = reconstruction(
            agents, track, args.points, args.window, args.driver, args.max_steps, args.device
        )
        table = reconstruction_markdown(result)
        print(table, end="")
        if args.out:
            atomic_write_text(args.out, json.dumps(result, indent=2) + "\n")
        if args.markdown:
            atomic_write_text(args.markdown, table)
        return result
    name, run = agents[0]
    if args.command == "latent-map":
        info = latent_map(
            name, run, args.out, track, args.perplexity, args.driver, args.max_steps, args.device
        )
    else:
        info = recon_grid(
            name, run, args.out, track, args.points, args.driver, args.max_steps, args.device
        )
    print(f"wrote {args.out}: {info}")
    return info


if __name__ == "__main__":
    main()
