"""`curves`: learning curves over seeds, per variant the mean and its 95% bootstrap band over
seeds (min and max in the JSON) of a metric of the runs' metrics.jsonl rows on a common grid of
env steps or of training wall minutes."""

from __future__ import annotations

import glob
import json
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from dreamer.analyze.figures import FIG_DPI, save_figure
from dreamer.analyze.inputs import AnalyzeError, parse_named
from dreamer.fileio import read_jsonl
from dreamer.stats import bootstrap_interval

X_AXES = {"steps": "env steps (physics)", "minutes": "training wall time (minutes)"}
"""What `--x` may put on the horizontal axis, with its label."""


def read_metrics(
    run: Path, kind: str, metric: str, x: str = "steps"
) -> tuple[np.ndarray, np.ndarray]:
    """(x, values) of the `kind` rows of run/metrics.jsonl that carry `metric`; x is the row's
    physics `step`, or with x="minutes" the run's wall time in minutes (each invocation logs
    `time_s` from its own start, so after a `resume` row the times continue from the last time
    logged before it: the minutes the run trained, not the pause between invocations).

    A torn last line (dreamer.train killed with SIGKILL) and any other line that is not JSON
    are skipped with a warning naming the file and the line (dreamer.fileio.read_jsonl).
    """
    if x not in X_AXES:
        raise AnalyzeError(f"--x must be one of {sorted(X_AXES)}, got {x!r}")
    path = Path(run) / "metrics.jsonl"
    if not path.is_file():
        raise AnalyzeError(f"run {str(run)!r} has no metrics.jsonl")
    xs, values = [], []
    offset_s = last_s = 0.0  # seconds trained by the earlier invocations; the last time seen
    for row in read_jsonl(path, skip_bad=True):
        if row.get("kind") == "resume":
            offset_s = last_s
        if "time_s" in row:
            last_s = offset_s + float(row["time_s"])
        if row.get("kind") == kind and row.get(metric) is not None:
            if x == "steps":
                xs.append(float(row["step"]))
            elif "time_s" in row:
                xs.append(last_s / 60.0)
            else:
                raise AnalyzeError(f"{path}: a {kind!r} row has no time_s for --x minutes")
            values.append(float(row[metric]))
    return np.asarray(xs), np.asarray(values)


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
    variants: dict[str, list[Path]],
    metric: str = "progress",
    kind: str = "episode",
    bins: int = 50,
    x: str = "steps",
) -> dict[str, Any]:
    """Per run the mean `metric` per bin of a common grid of `x` (env steps or minutes, see
    `read_metrics`; bins over [0, the largest x of any run]; a row at x goes to bin
    floor(x / width), the last bin closed); per variant the mean, min and max over the runs that
    have data in each bin (others are NaN), and the mean's 95% bootstrap interval over those
    runs (dreamer.stats: the seed is the sampling unit; None below two runs)."""
    if bins < 1:
        raise AnalyzeError(f"--bins must be >= 1, got {bins}")
    data = {
        label: [(run, *read_metrics(run, kind, metric, x)) for run in runs]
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
        "x_axis": x,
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
        ci = np.array(
            [
                bootstrap_interval(col[~np.isnan(col)]) if k >= 2 else (np.nan, np.nan)
                for col, k in zip(per_run.T, n, strict=True)
            ]
        ).reshape(bins, 2)  # (B, 2)
        out["variants"][label] = {
            "runs": [str(r) for r, _, _ in runs],
            "mean": _nan_list(mean),
            "min": _nan_list(lo),
            "max": _nan_list(hi),
            "ci_lo": _nan_list(ci[:, 0]),
            "ci_hi": _nan_list(ci[:, 1]),
            "n": n.tolist(),
            "per_run": [_nan_list(r) for r in per_run],
        }
    return out


def _nan_list(x: np.ndarray) -> list[float | None]:
    return [None if not math.isfinite(v) else float(v) for v in x]


def plot_curves(curves: dict[str, Any], out: Path, title: str = "") -> None:
    """Mean line and its 95% bootstrap band over seeds per variant against env steps or minutes
    (800 x 500 px); one run: the line alone."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x = np.asarray(curves["x"])  # (B,)
    fig, ax = plt.subplots(figsize=(8, 5), dpi=FIG_DPI)
    for k, (label, v) in enumerate(curves["variants"].items()):
        color = f"C{k % 10}"
        mean, lo, hi = (
            np.array([np.nan if y is None else y for y in v[key]])
            for key in ("mean", "ci_lo", "ci_hi")
        )
        runs = len(v["runs"])
        ok = np.isfinite(mean)  # bins without rows are skipped, the line joins their neighbours
        sparse = ok.sum() <= 20  # e.g. the selection's few evaluations: mark each one
        ax.plot(
            x[ok],
            mean[ok],
            color=color,
            lw=1.6,
            marker="o" if sparse else None,
            ms=4,
            label=f"{label} ({runs} run{'s' * (runs > 1)})",
        )
        band = np.isfinite(lo)  # bins with at least two runs
        if band.any():
            ax.fill_between(x[band], lo[band], hi[band], color=color, alpha=0.2, lw=0)
    ax.set_xlabel(X_AXES[curves.get("x_axis", "steps")])
    unit = " (laps)" if curves["metric"] == "progress" else ""
    ax.set_ylabel(f"mean {curves['metric']}{unit}")
    ax.set_title(
        title or f"{curves['kind']} {curves['metric']}: mean and 95% bootstrap interval over seeds"
    )
    ax.grid(alpha=0.3)
    ax.legend(loc="best")
    fig.tight_layout()
    save_figure(fig, out)
    plt.close(fig)
