"""`latent-map`: t-SNE of the agent's posterior states along one lap, colored by track
position, beside the track."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np

from dreamer.analyze.figures import FIG_DPI, save_figure
from dreamer.analyze.inputs import AnalyzeError, load_track
from dreamer.analyze.lap import drive_lap
from dreamer.analyze.turns import centerline_curvature
from dreamer.config import EVAL_EPISODE_STEPS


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
    max_steps: int = EVAL_EPISODE_STEPS,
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
    save_figure(fig, out)
    plt.close(fig)
    return {
        "states": len(feats),
        "perplexity": used,
        "progress_laps": lap.progress_laps,
        "collided": lap.collided,
    }
