"""The sweep's results: every trial's evaluation merged, aggregated over seeds per variant
(DIR/evaluation.json, summary.json, results.md) and the learning curves (DIR/curves.png)."""

from __future__ import annotations

import contextlib
import json
from collections import namedtuple
from pathlib import Path
from typing import Any

from dreamer.experiments import aggregate, results_markdown
from dreamer.fileio import atomic_write_text, regular_file
from dreamer.sweep.grid import Sweep, SweepTrial
from dreamer.sweep.store import read_json

_Member = namedtuple("_Member", "agent name")
"""What experiments.aggregate reads of a trial: the group (here the variant) and its entry."""


def merge_evaluations(sweep_dir: Path, trials: list[SweepTrial]) -> dict[str, Any] | None:
    """Every trial's evaluation.json and drivers.json in one dreamer.evaluate layout (trials in
    grid order, then the drivers); None when nothing was evaluated."""
    docs = [(t, read_json(sweep_dir / t.name / "evaluation.json")) for t in trials]
    drivers = read_json(sweep_dir / "drivers.json")
    parts = [d for _, d in docs if d] + ([drivers] if drivers else [])
    if not parts:
        return None
    merged: dict[str, Any] = {"settings": parts[0]["settings"], "agents": {}}
    for doc in parts:
        if doc["settings"].get("tracks") != merged["settings"].get("tracks"):
            print(f"warning: an evaluation ran on {doc['settings'].get('tracks')}, not the sweep's")
        merged["agents"].update(doc["agents"])
    return merged


def _has_episodes(run: Path) -> bool:
    with contextlib.suppress(OSError, ValueError):
        path = regular_file(run / "metrics.jsonl", "JSON-lines file")
        with path.open() as f:
            return any('"kind": "episode"' in line for line in f)
    return False


def draw_curves(sweep_dir: Path, trials: list[SweepTrial]) -> None:
    """DIR/curves.png with dreamer.analyze's learning curves: per variant the mean and its
    95% bootstrap band over its seeds of the training episodes' progress (trials without
    episodes left out)."""
    from dreamer.analyze.curves import bin_curves, plot_curves
    from dreamer.analyze.inputs import AnalyzeError

    variants: dict[str, list[Path]] = {}
    for t in trials:
        if _has_episodes(sweep_dir / t.name):
            variants.setdefault(t.variant, []).append(sweep_dir / t.name)
    if not variants:
        print("no training episodes yet: no learning curves")
        return
    try:
        plot_curves(bin_curves(variants), sweep_dir / "curves.png")
    except AnalyzeError as err:
        print(f"warning: learning curves failed: {err}")


def finalize(sweep_dir: Path, sweep: Sweep, trials: list[SweepTrial]) -> dict[str, Any] | None:
    """DIR/evaluation.json, summary.json, results.md and curves.png from what the trials left;
    prints the tables. Returns the per-variant summary (None when nothing was evaluated)."""
    draw_curves(sweep_dir, trials)
    merged = merge_evaluations(sweep_dir, trials)
    if merged is None:
        print("no evaluation to aggregate")
        return None
    atomic_write_text(sweep_dir / "evaluation.json", json.dumps(merged, indent=2) + "\n")
    members = [_Member(t.variant, t.name) for t in trials if t.name in merged["agents"]]
    summary = aggregate(merged, members)
    atomic_write_text(sweep_dir / "summary.json", json.dumps(summary, indent=2) + "\n")
    text = results_markdown(merged, summary, sweep.eval_scenario == "head_to_head")
    atomic_write_text(sweep_dir / "results.md", text)
    print(text)
    print(f"wrote {sweep_dir}/evaluation.json, summary.json, results.md and curves.png")
    return summary
