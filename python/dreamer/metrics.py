"""Evaluation metrics: the paper's per-agent figures from episodes, and reconstruction quality
(SSIM and cosine similarity). Pure numpy; no torch, no simulator.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from dreamer.harness import Episode
from dreamer.stats import wilson_interval

SUMMARY_KEYS = (
    "episodes",
    "mean_progress_pct",
    "min_progress_pct",
    "max_progress_pct",
    "mean_progress_laps",
    "min_progress_laps",
    "max_progress_laps",
    "mean_lap_time_s",
    "best_lap_time_s",
    "mean_reward",
    "race_wins_pct",
    "collisions_pct",
    "finishes_pct",
    "race_wins_ci_pct",
    "collisions_ci_pct",
    "finishes_ci_pct",
    "mean_solo_lap_time_s",
    "median_min_gap_m",
    "mean_follow_time_s",
    "passes",
    "passed",
)
"""Keys of `summarize`, in table order (the race's diagnostics None outside a race)."""


def _nan_to_none(x: float) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def summarize(episodes: Sequence[Episode], race_laps: int = 0) -> dict[str, float | int | None]:
    """The per-agent row: progress (%, and laps), lap times, reward, race wins, collisions.

    Progress in % is of the race distance `race_laps` (capped at 100%) in a race, else of one
    lap (an agent that drives 1.3 laps in 40 s scores 130%). Lap times are over every completed
    lap of every episode (None when no lap was completed); race wins are None without a race.
    """
    if not episodes:
        raise ValueError("summarize needs at least one episode")
    laps = np.array([e.progress_laps for e in episodes], float)
    if race_laps > 0:
        pct = 100.0 * np.clip(laps / race_laps, None, 1.0)
    else:
        pct = 100.0 * laps
    times = [t for e in episodes for t in e.lap_times_s]
    races = [e.race_result for e in episodes if e.race_result is not None]
    n = len(episodes)

    def rate(k: int) -> tuple[float, list[float]]:
        """A rate over the episodes, % with its 95% Wilson interval."""
        return 100.0 * k / n, [100.0 * x for x in wilson_interval(k, n)]

    wins = sum(r == 1 for r in races)
    crashes = sum(e.collided for e in episodes)
    finished = int((laps >= max(race_laps, 1)).sum())
    solo = [e.solo_lap_time_s for e in episodes if e.solo_lap_time_s is not None]
    duels = [e for e in episodes if e.min_gap_m is not None]
    return {
        "episodes": len(episodes),
        "mean_progress_pct": float(pct.mean()),
        "min_progress_pct": float(pct.min()),
        "max_progress_pct": float(pct.max()),
        "mean_progress_laps": float(laps.mean()),
        "min_progress_laps": float(laps.min()),
        "max_progress_laps": float(laps.max()),
        "mean_lap_time_s": _nan_to_none(float(np.mean(times))) if times else None,
        "best_lap_time_s": _nan_to_none(float(np.min(times))) if times else None,
        "mean_reward": float(np.mean([e.reward for e in episodes])),
        "race_wins_pct": rate(wins)[0] if races else None,
        "collisions_pct": rate(crashes)[0],
        "finishes_pct": rate(finished)[0],
        "race_wins_ci_pct": rate(wins)[1] if races else None,
        "collisions_ci_pct": rate(crashes)[1],
        "finishes_ci_pct": rate(finished)[1],
        "mean_solo_lap_time_s": float(np.mean(solo)) if solo else None,
        "median_min_gap_m": float(np.median([e.min_gap_m for e in duels])) if duels else None,
        "mean_follow_time_s": float(np.mean([e.follow_time_s for e in duels])) if duels else None,
        "passes": sum(e.passes for e in duels) if duels else None,
        "passed": sum(e.passed for e in duels) if duels else None,
    }


def markdown_table(rows: dict[str, dict], columns: Sequence[tuple[str, str, str]]) -> str:
    """A Markdown table: one row per entry of `rows`, columns as (key, header, format)."""
    head = "| agent | " + " | ".join(h for _, h, _ in columns) + " |"
    rule = "|---|" + "|".join("---:" for _ in columns) + "|"
    lines = [head, rule]
    for name, row in rows.items():
        cells = []
        for key, _, fmt in columns:
            v = row.get(key)
            if v is None:
                cells.append("n/a")
            elif isinstance(v, list | tuple):  # an interval
                cells.append("[" + ", ".join(format(x, fmt) for x in v) + "]")
            else:
                cells.append(format(v, fmt))
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


HEAD_TO_HEAD_COLUMNS = (
    ("mean_progress_pct", "progress (%)", ".2f"),
    ("mean_lap_time_s", "mean lap (s)", ".2f"),
    ("best_lap_time_s", "best lap (s)", ".2f"),
    ("mean_reward", "reward", ".2f"),
    ("race_wins_pct", "race wins (%)", ".2f"),
    ("race_wins_ci_pct", "95% CI", ".0f"),
    ("collisions_pct", "collisions (%)", ".2f"),
    ("collisions_ci_pct", "95% CI", ".0f"),
)
"""The paper's head-to-head table (Table II), with Wilson intervals over the races."""
RACE_COLUMNS = (
    ("finishes_pct", "finishes (%)", ".1f"),
    ("mean_lap_time_s", "race lap (s)", ".2f"),
    ("mean_solo_lap_time_s", "solo lap (s)", ".2f"),
    ("median_min_gap_m", "min gap (m), median", ".2f"),
    ("mean_follow_time_s", "following (s), mean", ".1f"),
    ("passes", "passes", "d"),
    ("passed", "passed back", "d"),
)
"""What the races did: "follows", "is slower" and "passes" told apart."""
SINGLE_COLUMNS = (
    ("mean_progress_laps", "mean progress (laps)", ".2f"),
    ("min_progress_laps", "min", ".2f"),
    ("max_progress_laps", "max", ".2f"),
    ("mean_lap_time_s", "mean lap (s)", ".2f"),
    ("best_lap_time_s", "best lap (s)", ".2f"),
    ("collisions_pct", "collisions (%)", ".1f"),
)
"""The single-agent zero-shot table."""


# -- reconstruction quality -----------------------------------------------------------------------
SSIM_K1, SSIM_K2 = 0.01, 0.03
"""Stabilizing constants of SSIM (Wang et al. 2004): C1 = (K1 L)^2, C2 = (K2 L)^2."""


def _gaussian_window(size: int, sigma: float) -> np.ndarray:
    x = np.arange(size) - (size - 1) / 2.0
    w = np.exp(-0.5 * (x / sigma) ** 2)
    return w / w.sum()


def _filter(x: np.ndarray, w: np.ndarray, axes: tuple[int, ...]) -> np.ndarray:
    """Separable 'valid' correlation of x with window w along each of `axes`."""
    for ax in axes:
        x = np.apply_along_axis(lambda v: np.correlate(v, w, mode="valid"), ax, x)
    return x


def ssim(
    a: np.ndarray,
    b: np.ndarray,
    data_range: float,
    window: int = 11,
    sigma: float = 1.5,
    channel_axis: int | None = None,
) -> float:
    """Mean structural similarity of two signals (1D scans or 2D images), Wang et al. 2004.

    Gaussian window of `window` samples (sigma 1.5), 'valid' borders, sample covariances
    normalized by N - 1 like scikit-image's `gaussian_weights=True, use_sample_covariance=True`.
    `channel_axis` averages SSIM over channels (RGB images: -1). Identical inputs give 1.
    """
    a = np.asarray(a, np.float64)
    b = np.asarray(b, np.float64)
    if a.shape != b.shape:
        raise ValueError(f"ssim needs equal shapes, got {a.shape} and {b.shape}")
    if data_range <= 0:
        raise ValueError(f"data_range must be > 0, got {data_range}")
    if channel_axis is not None:
        a, b = np.moveaxis(a, channel_axis, -1), np.moveaxis(b, channel_axis, -1)
        return float(
            np.mean(
                [ssim(a[..., c], b[..., c], data_range, window, sigma) for c in range(a.shape[-1])]
            )
        )
    if a.ndim not in (1, 2):
        raise ValueError(f"ssim takes 1D or 2D arrays (or channel_axis), got shape {a.shape}")
    if min(a.shape) < window:
        raise ValueError(f"ssim window {window} is larger than the input shape {a.shape}")
    w = _gaussian_window(window, sigma)
    axes = tuple(range(a.ndim))
    n = window**a.ndim
    cov_norm = n / (n - 1.0)
    mu_a, mu_b = _filter(a, w, axes), _filter(b, w, axes)
    var_a = cov_norm * (_filter(a * a, w, axes) - mu_a**2)
    var_b = cov_norm * (_filter(b * b, w, axes) - mu_b**2)
    cov = cov_norm * (_filter(a * b, w, axes) - mu_a * mu_b)
    c1, c2 = (SSIM_K1 * data_range) ** 2, (SSIM_K2 * data_range) ** 2
    num = (2 * mu_a * mu_b + c1) * (2 * cov + c2)
    den = (mu_a**2 + mu_b**2 + c1) * (var_a + var_b + c2)
    return float(np.mean(num / den))


def cosine_similarity(a: np.ndarray, b: np.ndarray) -> float:
    """Cosine of the angle between two arrays flattened to vectors (1 for parallel ones)."""
    a = np.asarray(a, np.float64).ravel()
    b = np.asarray(b, np.float64).ravel()
    if a.shape != b.shape:
        raise ValueError(f"cosine_similarity needs equal sizes, got {a.size} and {b.size}")
    na, nb = np.linalg.norm(a), np.linalg.norm(b)
    if na == 0.0 or nb == 0.0:
        raise ValueError("cosine_similarity of a zero vector is undefined")
    return float(a @ b / (na * nb))
