"""`recon-grid`: the qualitative figure, camera / LiDAR / occupancy truth beside the agent's
reconstruction at each evaluation point."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from dreamer.analyze.figures import FIG_DPI, save_figure
from dreamer.analyze.inputs import lidar_spec, load_track
from dreamer.analyze.lap import drive_lap
from dreamer.analyze.points import nearest_steps, parse_points
from dreamer.analyze.reconstruction import METRIC_KEYS, point_metrics
from dreamer.config import EVAL_EPISODE_STEPS


def recon_grid(
    name: str,
    run: Path,
    out: Path,
    track: Any = "training",
    points: str = "turns",
    driver: str | None = None,
    max_steps: int = EVAL_EPISODE_STEPS,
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
    angles, range_m = lidar_spec(track)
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
                hits = hits[hits < 0.99 * range_m]
                lim = min(range_m, float(hits.max()) + 1.0) if hits.size else range_m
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
                m = point_metrics(truth, recon, range_m)
                score = ", ".join(
                    f"{k.split('_')[0]} {m[k]:.2f}"
                    for k in METRIC_KEYS
                    if k.endswith("ssim") and m[k] is not None
                )
                ax.set_title(f"{label} ({p:g}), step {t}\nSSIM: {score}", fontsize=8)
    how = f", driven by {driver}" if driver else ""
    fig.suptitle(f"{name} on {track.name}: truth vs reconstruction{how}")
    fig.tight_layout()
    save_figure(fig, out)
    plt.close(fig)
    return {"points": pts, "steps": shown}
