"""The measured learning curves the training estimate reads (dreamer/measured.py) are the numbers
docs/agents.md publishes, and each run still names a configuration this code can build."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from dreamer import config
from dreamer.measured import RUNS, find, fingerprint

PUBLISHED = (Path(__file__).resolve().parent.parent / "docs" / "agents.md").read_text()
"""Where the measured runs are published (the README links it)."""


ROW = re.compile(
    r"^\| ([\d.]+) \| (\d+)k(?: \([^)]*\))? \| ([\d,]+) \| ([\d.]+) \| ([\d.]+)% \|$", re.M
)
"""| minutes | physics steps | updates | laps per 20 s episode | crashed |"""


def _section(start: str) -> str:
    """The published text from `start` to the next table's end (a blank line after rows)."""
    text = PUBLISHED[PUBLISHED.index(start) :]
    rows = text[text.index("\n| ") :]
    return rows[: rows.index("\n\n")]


@pytest.mark.parametrize(
    "name, start",
    [
        (
            "multimodal, 60 min, 2026-12-15 learner",
            "The multimodal run again with the learner of 2026-12-15",
        ),
        ("lidar, 60 min, 2026-12-20, no AMX (make train)", "## `make train` on a CPU without AMX"),
        (
            "lidar, single_track_drift, 60 min, 2026-12-20, no AMX",
            "## The LiDAR agent's hour on the friction-limited car",
        ),
    ],
)
def test_each_checkpoint_curve_is_its_published_table(name, start):
    table = [
        (float(m[1]), int(m[2]), int(m[3].replace(",", "")), float(m[4]), float(m[5]))
        for m in ROW.finditer(_section(start))
    ]
    (run,) = [r for r in RUNS if r.name == name]
    curve = [(c.minutes, c.steps // 1000, c.updates, c.laps, round(100 * c.crashed, 1))
             for c in run.checkpoints]  # fmt: skip
    assert table and curve == table


def test_the_first_60_minute_runs_are_the_published_rows():
    for agent in ("lidar", "multimodal"):
        run = next(r for r in RUNS if r.agent == agent and r.date == "2026-12-13")
        (c,) = run.checkpoints
        row = re.search(rf"^\| `{agent}`.*$", PUBLISHED, re.M)[0]
        cells = [x.strip() for x in row.split("|")[1:-1]]
        assert cells[1] == f"{c.updates:,}" and cells[2] == f"{c.steps // 1000}k", cells
        assert cells[4].startswith(f"{c.laps:.2f} laps") and f"{c.crashed:.0%} crashed" in cells[4]


def test_every_run_is_a_configuration_of_this_code_with_increasing_checkpoints():
    for run in RUNS:
        cfg = run.config()  # raises on an option this code no longer has
        cfg.validate()
        steps = [c.steps for c in run.checkpoints]
        assert steps == sorted(set(steps)) and all(0 <= c.crashed <= 1 for c in run.checkpoints)
        assert run.command.startswith("python -m dreamer.train") and run.cpu and run.date


@pytest.mark.parametrize("run", RUNS, ids=lambda r: r.name)
def test_each_run_is_rebuilt_with_the_options_it_learned_with(run):
    assert fingerprint(run.config()) == run.fingerprint, (
        f"{run.name}: the options its configuration is rebuilt with changed since it was "
        "measured (a preset or a default). Give the run the values it used in `options`, or "
        "remove it; if the change cannot alter what it learned (a new option whose default "
        "is the old behaviour), record the new fingerprint, or list the option in NOT_LEARNING"
    )


def test_a_preset_changed_since_the_measurement_has_no_curve(monkeypatch):
    cpu = {**config.PRESETS["cpu"], "train_steps": 50}  # e.g. twice the updates per step
    monkeypatch.setitem(config.PRESETS, "cpu", cpu)
    run, why = find(config.parse_config(["--preset", "cpu"]))
    assert run is None and "stale" in why, why
