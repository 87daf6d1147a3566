"""The head-to-head study's report: Table II over seeds with intervals, the tests between
variants, the opponent-pace curves and what the races did, from `dreamer.evaluate` results.

Seeds are the sampling unit (dreamer/stats.py): each run's rate over its races is one value; a
variant's row is the mean of its seeds' values with a 95% bootstrap interval over seeds (and the
interquartile mean from 5 seeds on); two variants are compared by an exact permutation test over
their seeds. Within a run, the rate over its races gets a Wilson interval (dreamer/metrics.py).
No row is chosen by its race results.
"""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Any

import numpy as np

from dreamer.stats import (
    bootstrap_interval,
    holm_adjusted,
    interquartile_mean,
    permutation_test,
    smallest_p_value,
)

RATES = (
    ("race_wins_pct", "wins (%)"),
    ("collisions_pct", "collisions (%)"),
    ("finishes_pct", "finishes (%)"),
)
"""The rates of Table II, per run over its races."""
PAPER_TABLE_II = {
    "multimodal": {"race_wins_pct": 100.0, "collisions_pct": 0.0},
    "multi-rssm": {"race_wins_pct": 96.67, "collisions_pct": 3.33},
    "camera": {"race_wins_pct": 43.33, "collisions_pct": 53.33},
    "lidar": {"race_wins_pct": 0.0, "collisions_pct": 80.0},
}
"""The seed paper's Table II (best of 5 seeds, 30 races, waypoint follower at 22.54 s a lap)."""
IQM_MIN_SEEDS = 5
"""The interquartile mean is reported from this many seeds on (below it trims too little)."""


def seed_values(results: dict[str, Any], runs: list[str], track: str, key: str) -> list[float]:
    """`key` of every run in `runs` that the results hold (one value per seed)."""
    agents = results["agents"]
    return [float(agents[r]["tracks"][track][key]) for r in runs if r in agents]


def over_seeds(values: list[float]) -> dict[str, Any]:
    """Mean over seeds, its 95% bootstrap interval, the IQM (>= IQM_MIN_SEEDS) and the values."""
    if not values:
        return {"seeds": 0, "mean": None, "ci": None, "iqm": None, "values": []}
    return {
        "seeds": len(values),
        "mean": float(np.mean(values)),
        "ci": list(bootstrap_interval(values)),
        "iqm": interquartile_mean(values) if len(values) >= IQM_MIN_SEEDS else None,
        "values": values,
    }


def variant_rows(
    results: dict[str, Any], variants: dict[str, list[str]], track: str
) -> dict[str, dict[str, Any]]:
    """Per variant (name -> its runs) and rate: `over_seeds` of the runs' rates."""
    return {
        v: {key: over_seeds(seed_values(results, runs, track, key)) for key, _ in RATES}
        for v, runs in variants.items()
    }


def mean_interval(entry: dict[str, Any], digits: int = 1) -> str:
    """`mean [lo, hi]` of an `over_seeds` entry; from one seed `mean [one seed: no interval]`
    (a bootstrap over one seed is that seed's value, not an interval)."""
    if entry["mean"] is None:
        return "n/a"
    if len(entry["values"]) < 2:
        return f"{entry['mean']:.1f} [one seed: no interval]"
    lo, hi = entry["ci"]
    return f"{entry['mean']:.1f} [{lo:.{digits}f}, {hi:.{digits}f}]"


def _cell(entry: dict[str, Any]) -> str:
    """`mean [lo, hi]` (IQM x) (per-seed values); for one seed or none, `mean_interval`'s text
    alone."""
    text = mean_interval(entry)
    if len(entry["values"]) < 2:
        return text
    if entry["iqm"] is not None:
        text += f", IQM {entry['iqm']:.1f}"
    return text + " (" + ", ".join(f"{x:.0f}" for x in entry["values"]) + ")"


def variant_table(rows: dict[str, dict[str, Any]], paper: bool = True) -> str:
    """Markdown: one row per variant, each rate as mean [95% bootstrap CI over seeds] (per
    seed), and the paper's wins / collisions beside."""
    head = "| variant | seeds | " + " | ".join(h for _, h in RATES)
    rule = "|---|---:|" + "---|" * len(RATES)
    if paper:
        head += " | paper: wins / collisions (%)"
        rule += "---|"
    lines = [head + " |", rule]
    for v, row in rows.items():
        seeds = row[RATES[0][0]]["seeds"]
        cells = [_cell(row[key]) for key, _ in RATES]
        if paper:
            p = PAPER_TABLE_II.get(v)
            cells.append(f"{p['race_wins_pct']:g} / {p['collisions_pct']:g}" if p else "n/a")
        lines.append(f"| {v} | {seeds} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def pvalue_table(rows: dict[str, dict[str, Any]], key: str = "race_wins_pct") -> str:
    """Markdown: the exact two-sided permutation p-value over seeds of every pair of variants'
    mean `key`, beside the smallest p its seed counts allow (2 / C(2n, n) with n seeds each:
    1.0 with one, 0.33 with two, 0.008 with five), so a p of 1 from too few seeds reads as what
    it is, and Holm's adjustment over the table's pairs (dreamer.stats.holm_adjusted)."""
    names = [v for v in rows if rows[v][key]["values"]]
    lines = [
        "| variant A | variant B | mean A | mean B | p (two-sided, exact) | smallest possible p "
        "| Holm-adjusted p |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    pairs = list(itertools.combinations(names, 2))
    values = [(rows[a][key]["values"], rows[b][key]["values"]) for a, b in pairs]
    ps = [permutation_test(va, vb) for va, vb in values]
    for (a, b), (va, vb), p, adj in zip(pairs, values, ps, holm_adjusted(ps), strict=True):
        floor = smallest_p_value(len(va), len(vb))
        means = f"{np.mean(va):.1f} | {np.mean(vb):.1f}"
        lines.append(f"| {a} | {b} | {means} | {p:.3f} | {floor:.3f} | {adj:.3f} |")
    return "\n".join(lines) + "\n"


DIAGNOSTICS = (
    ("mean_lap_time_s", "race lap (s)", ".2f"),
    ("mean_solo_lap_time_s", "solo lap (s)", ".2f"),
    ("median_min_gap_m", "min gap (m)", ".2f"),
    ("mean_follow_time_s", "following (s)", ".1f"),
    ("passes", "passes", ".0f"),
    ("passed", "passed back", ".0f"),
)
"""What the races did, per variant (means over seeds of the runs' values)."""


def diagnostics_table(results: dict[str, Any], variants: dict[str, list[str]], track: str) -> str:
    """Markdown: per variant, the mean over seeds (and the per-seed values) of what its races
    did: race and solo lap times (is a non-winner slow, or cautious behind the opponent?), the
    median smallest gap, the time spent following within 1 m, the passes made and suffered."""
    lines = [
        "| variant | " + " | ".join(h for _, h, _ in DIAGNOSTICS) + " |",
        "|---|" + "---|" * len(DIAGNOSTICS),
    ]
    for v, runs in variants.items():
        cells = []
        for key, _, fmt in DIAGNOSTICS:
            vals = [x for x in _maybe(results, runs, track, key) if x is not None]
            if not vals:
                cells.append("n/a")
                continue
            per = ", ".join(format(x, fmt) for x in vals)
            cells.append(f"{format(float(np.mean(vals)), fmt)} ({per})")
        lines.append(f"| {v} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _maybe(results: dict[str, Any], runs: list[str], track: str, key: str) -> list:
    agents = results["agents"]
    return [agents[r]["tracks"][track].get(key) for r in runs if r in agents]


def pace_curves(
    by_speed: dict[float, dict[str, Any]],
    variants: dict[str, list[str]],
    track: str,
    drivers: tuple[str, ...],
    out: Path,
) -> None:
    """Wins and collisions against the opponent's speed: per variant the mean over seeds with
    its 95% bootstrap interval as a band, the rule-based drivers as gray lines (one dash
    pattern each)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    speeds = sorted(by_speed)
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharex=True)
    for ax, (key, label) in zip(axes, RATES[:2], strict=True):
        for v, runs in variants.items():
            stats = [over_seeds(seed_values(by_speed[s], runs, track, key)) for s in speeds]
            have = [i for i, st in enumerate(stats) if st["mean"] is not None]
            if not have:
                continue
            x = [speeds[i] for i in have]
            mean = [stats[i]["mean"] for i in have]
            seeds = stats[have[0]]["seeds"]
            ax.plot(x, mean, marker="o", label=f"{v} ({seeds} seed{'s' * (seeds != 1)})")
            ax.fill_between(
                x, [stats[i]["ci"][0] for i in have], [stats[i]["ci"][1] for i in have], alpha=0.2
            )
        for d, style in zip(drivers, itertools.cycle(("--", ":", "-.")), strict=False):
            vals = [
                by_speed[s]["agents"].get(d, {}).get("tracks", {}).get(track, {}).get(key)
                for s in speeds
            ]
            if all(val is not None for val in vals):
                ax.plot(speeds, vals, linestyle=style, color="gray", alpha=0.8, label=d)
        ax.set_xlabel("opponent cruise speed (m/s)")
        ax.set_ylabel(label)
        ax.set_ylim(-5, 105)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(f"Head-to-head on {track}: against the opponent's pace (95% intervals over seeds)")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
