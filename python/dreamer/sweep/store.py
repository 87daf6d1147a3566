"""What a sweep keeps in its directory: DIR/sweep.json (the settings and the grid, which
`--resume` reads back) and whether a trial has finished."""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path
from typing import Any

from dreamer.experiments import trial_steps
from dreamer.fileio import atomic_write_text, read_capped
from dreamer.sweep.grid import Sweep, SweepError, SweepTrial


def read_json(path: Path) -> dict[str, Any] | None:
    """The JSON document at `path` (a regular file, dreamer.fileio.read_capped), None when it
    is missing or unreadable."""
    try:
        return json.loads(read_capped(path, "JSON document"))
    except (OSError, ValueError):
        return None


def write_sweep(sweep_dir: Path, sweep: Sweep, trials: list[SweepTrial]) -> None:
    """DIR/sweep.json: the settings and the full grid."""
    doc = {
        "version": 1,
        "created": time.strftime("%Y-%m-%dT%H:%M:%S"),
        "settings": sweep.to_dict(),
        "trials": [dataclasses.asdict(t) for t in trials],
    }
    atomic_write_text(sweep_dir / "sweep.json", json.dumps(doc, indent=2) + "\n")


def read_sweep(sweep_dir: Path) -> tuple[Sweep, list[SweepTrial]]:
    """The Sweep and its trials back from DIR/sweep.json."""
    doc = read_json(sweep_dir / "sweep.json")
    if doc is None:
        raise SweepError(f"--resume {str(sweep_dir)!r}: no readable sweep.json there")
    try:
        return Sweep(**doc["settings"]), [SweepTrial(**t) for t in doc["trials"]]
    except (KeyError, TypeError) as err:
        raise SweepError(f"{sweep_dir}/sweep.json is not a dreamer.sweep file: {err}") from None


def is_finished(sweep_dir: Path, sweep: Sweep, trial: SweepTrial) -> bool:
    """Trained to --steps (its checkpoint's counter) and evaluated."""
    logdir = sweep_dir / trial.name
    return (logdir / "evaluation.json").exists() and trial_steps(logdir) >= sweep.steps
