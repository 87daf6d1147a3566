"""The project's measured learning curves: what a training budget gave, run by run.

Each `MeasuredRun` is one training run of this project whose checkpoints were evaluated the
same way: `python -m dreamer.evaluate --start random --max-episode-steps 2000 --episodes 40`
(the actor's mode, 40 episodes of 20 s from random starts on the training track), giving laps
per episode and the share of episodes that crashed. The estimate printed before training
(dreamer/forecast.py) reads them to say what a run is likely to give at its budget: steps carry
over from one CPU to another, minutes do not, so a curve is kept against physics steps and the
estimate converts with the speed it measured here. A configuration no run here matches gets no
number.

A run matches a training configuration when its agent, preset, track, scenario and vehicle
model are the same and no other option that changes what is learned differs (`differences`).
A run's configuration is rebuilt from today's preset, so each run keeps the `fingerprint` of
its learning options as measured: when a preset changes, the runs measured with the old one no
longer match (`find` skips them, and tests/test_dreamer_measured.py fails until each is given
the old values in `options`, or removed).

Adding a run: append a `MeasuredRun` (the newest matching one is used) with its command, date,
CPU, precision, `fingerprint(run.config())` and every evaluated checkpoint; the README table it
comes from shows the same numbers (tests/test_dreamer_measured.py compares them).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass, field
from typing import Any

from dreamer.config import PRESETS, RESUME_MUTABLE, Config

GOOD_LAPS = 0.9
"""Laps per 20 s evaluation episode that this project calls driving the training track well:
the first 60-minute runs' 0.91, 140% of the pure-pursuit driver's 0.65 there."""

NOT_LEARNING = frozenset(
    {
        *RESUME_MUTABLE,
        "seed",  # one seed was measured: the estimate says so
        "select_every",  # the selection plays on its own random streams
        "select_episodes",
        "keep_every",
        "precision",  # reported beside the curve: bf16 measured within the seed-to-seed noise
        "channels_last",  # layout only
        "prefetch",  # the same batches in the same order
        "eval_max_episode_steps",  # the selection's and side evaluation's episodes
    }
)
"""Config fields that do not change what a run learns per step; the rest must match."""


@dataclass(frozen=True)
class Checkpoint:
    """One evaluated checkpoint of a measured run."""

    steps: int
    """physics steps (action repeat counted) when it was written"""
    minutes: float
    """wall time the measured run had trained until then"""
    updates: int
    laps: float
    """mean laps per 20 s evaluation episode"""
    crashed: float
    """share of the evaluation episodes that ended in a collision, 0-1"""
    note: str = ""


@dataclass(frozen=True)
class MeasuredRun:
    """One measured training run and where its numbers come from."""

    name: str
    agent: str
    preset: str
    command: str
    """the training command as it was run"""
    evaluation: str
    date: str
    cpu: str
    precision: str
    """the learner's arithmetic there (--precision auto resolves per CPU)"""
    learner: str
    """which learner ran it, as `<learner> learner` reads (docs/learner_performance.md)"""
    source: str
    """where the numbers are published"""
    checkpoints: tuple[Checkpoint, ...]
    fingerprint: str
    """`fingerprint()` of the options it learned with, as measured"""
    conditions: str = ""
    """what else ran on the machine meanwhile"""
    options: dict[str, Any] = field(default_factory=dict)
    """options the command set beyond the preset's (vehicle_model, ...)"""
    seeds: tuple[int, ...] = (0,)

    def config(self) -> Config:
        """The configuration it trained with, as this code's presets give it."""
        preset = PRESETS[self.preset]
        return Config(**{**preset, "agent": self.agent, "preset": self.preset, **self.options})

    def stale(self) -> bool:
        """Whether today's presets no longer rebuild the configuration it was measured with."""
        return fingerprint(self.config()) != self.fingerprint

    def first_reaching(self, laps: float) -> Checkpoint | None:
        """The first checkpoint with at least `laps`."""
        return next((c for c in self.checkpoints if c.laps >= laps), None)


EVALUATE = "python -m dreamer.evaluate --start random --max-episode-steps 2000 --episodes 40"
AMX_XEON = "Intel Xeon (Sapphire Rapids family, model 167; AVX-512, AVX512-BF16, AMX), 2 cores"
"""The development machine of December 2026 (docs/learner_performance.md)."""
ZEN3_EPYC = (
    "AMD EPYC (Zen 3, family 25 model 1; AVX2 only: no AVX-512, AVX512-BF16 or AMX), 2 cores"
)
"""The development machine of 2026-12-20: a CPU without the learner's bf16 paths."""
OLD_LEARNER = "the first (before 2026-12-15)"
"""fp32 only; the world model stepped before the actor imagined through it"""

RUNS: tuple[MeasuredRun, ...] = (
    MeasuredRun(
        name="lidar, 60 min, 2026-12-13",
        agent="lidar",
        preset="cpu",
        command="python -m dreamer.train --agent lidar --preset cpu (stopped by timeout 3600)",
        evaluation=EVALUATE,
        date="2026-12-13",
        cpu=AMX_XEON,
        conditions="its first ~35 min shared the cores with builds",
        precision="fp32",
        learner=OLD_LEARNER,
        fingerprint="9d59a9b2d17b",
        source="docs/agents.md",
        checkpoints=(Checkpoint(164_000, 60.0, 8_025, 0.91, 0.0, "last"),),
    ),
    MeasuredRun(
        name="multimodal, 60 min, 2026-12-13",
        agent="multimodal",
        preset="cpu",
        command="python -m dreamer.train --agent multimodal --preset cpu (stopped by timeout 3600)",
        evaluation=EVALUATE,
        date="2026-12-13",
        cpu=AMX_XEON,
        precision="fp32",
        learner=OLD_LEARNER,
        fingerprint="2bcbb6823188",
        source="docs/agents.md",
        checkpoints=(Checkpoint(86_000, 60.0, 4_125, 0.91, 0.0, "last"),),
    ),
    MeasuredRun(
        name="lidar, single_track, 2026-12-15",
        agent="lidar",
        preset="cpu",
        command=(
            "python -m dreamer.train --agent lidar --preset cpu --vehicle-model single_track "
            "--steps 164000 --threads 1 --seed 0"
        ),
        evaluation=EVALUATE + " --vehicle-model single_track",
        date="2026-12-15",
        cpu=AMX_XEON,
        conditions="four other jobs shared the machine",
        precision="bf16",
        learner="the 2026-12-15 fast-path (before Dreamer's update order)",
        fingerprint="7bbe0818dbdc",
        source="docs/vehicle_models.md",
        checkpoints=(Checkpoint(164_000, 59.0, 8_025, 0.94, 0.0, "last; best.pt 0.95"),),
        options={"vehicle_model": "single_track"},
    ),
    MeasuredRun(
        name="multimodal, 60 min, 2026-12-15 learner",
        agent="multimodal",
        preset="cpu",
        command="python -m dreamer.train --agent multimodal --preset cpu --seed 0",
        evaluation=EVALUATE,
        date="2026-12-15",
        cpu=AMX_XEON,
        conditions="idle but for light editing and, for ~25 min, a test run at nice 19",
        precision="bf16",
        learner="the 2026-12-15",  # Dreamer's update order, overlapped backward, bf16 autocast
        fingerprint="2bcbb6823188",
        source="docs/agents.md",
        checkpoints=(
            Checkpoint(20_000, 4.0, 825, 0.39, 0.425),
            Checkpoint(40_000, 8.9, 1_825, 0.78, 0.15),
            Checkpoint(60_000, 14.0, 2_825, 0.88, 0.075),
            Checkpoint(80_000, 19.2, 3_825, 0.55, 0.675),
            Checkpoint(100_000, 24.1, 4_825, 0.94, 0.0),
            Checkpoint(120_000, 30.1, 5_825, 0.80, 0.275),
            Checkpoint(140_000, 35.2, 6_825, 0.95, 0.025),
            Checkpoint(160_000, 40.8, 7_825, 0.92, 0.10),
            Checkpoint(180_000, 45.9, 8_825, 0.94, 0.10, "best.pt"),
            Checkpoint(200_000, 51.3, 9_825, 0.90, 0.20),
            Checkpoint(220_000, 57.1, 10_825, 0.95, 0.025),
            Checkpoint(231_000, 60.0, 11_400, 0.92, 0.20, "last"),
        ),
    ),
    MeasuredRun(
        name="lidar, 60 min, 2026-12-20, no AMX (make train)",
        agent="lidar",
        preset="cpu",
        command=(
            "python -m dreamer.train --agent lidar --seed 0 --keep-every 20000 (make train's "
            "command; --preset auto: cpu, its 60 min)"
        ),
        evaluation=EVALUATE,
        date="2026-12-20",
        cpu=ZEN3_EPYC,
        conditions="idle but for light editing and a few short builds at nice 19",
        precision="fp32",
        learner="the 2026-12-19",  # the 2026-12-15 learner with issue 28's thread-count fix
        fingerprint="9d59a9b2d17b",
        source="docs/agents.md",
        checkpoints=(
            Checkpoint(20_000, 4.9, 825, 0.10, 0.95),
            Checkpoint(40_000, 11.7, 1_825, 0.14, 0.90),
            Checkpoint(60_000, 18.9, 2_825, 0.27, 0.45),
            Checkpoint(80_000, 26.9, 3_825, 0.35, 0.55),
            Checkpoint(100_000, 33.6, 4_825, 0.69, 0.025),
            Checkpoint(120_000, 40.4, 5_825, 0.83, 0.025),
            Checkpoint(140_000, 46.8, 6_825, 0.86, 0.0),
            Checkpoint(160_000, 53.0, 7_825, 0.87, 0.025),
            Checkpoint(175_008, 57.4, 8_575, 0.92, 0.0, "best.pt, chosen by the selection"),
            Checkpoint(180_000, 58.9, 8_825, 0.92, 0.0),
            Checkpoint(183_040, 60.0, 9_000, 0.93, 0.0, "last"),
        ),
    ),
    MeasuredRun(
        name="lidar, single_track_drift, 60 min, 2026-12-20, no AMX",
        agent="lidar",
        preset="cpu",
        command=(
            "python -m dreamer.train --agent lidar --preset cpu --vehicle-model "
            "single_track_drift --minutes 60 --seed 0 --keep-every 20000"
        ),
        evaluation=EVALUATE + " --vehicle-model single_track_drift",
        date="2026-12-20",
        cpu=ZEN3_EPYC,
        conditions="idle but for editing, test runs and builds at nice 19 (~1/4 of a core)",
        precision="fp32",
        learner="the 2026-12-19",
        fingerprint="aefebfbb2f4f",
        source="docs/agents.md",
        checkpoints=(
            Checkpoint(20_000, 5.1, 825, 0.26, 0.475),
            Checkpoint(40_000, 11.8, 1_825, 0.08, 0.875),
            Checkpoint(60_000, 19.0, 2_825, 0.46, 0.175),
            Checkpoint(80_000, 26.6, 3_825, 0.36, 0.25),
            Checkpoint(100_000, 34.5, 4_825, 0.48, 0.20),
            Checkpoint(120_000, 42.0, 5_825, 0.32, 0.55),
            Checkpoint(130_016, 45.6, 6_325, 0.52, 0.20, "best.pt, chosen by the selection"),
            Checkpoint(140_000, 48.7, 6_825, 0.37, 0.50),
            Checkpoint(160_000, 55.9, 7_825, 0.41, 0.325),
            Checkpoint(170_528, 60.0, 8_375, 0.39, 0.375, "last"),
        ),
        options={"vehicle_model": "single_track_drift"},
    ),
)
"""Every measured run, oldest first."""


def learning_options(cfg: Config) -> dict[str, Any]:
    """The options of `cfg` that change what a run learns (action repeat resolved)."""
    out = {
        f.name: getattr(cfg, f.name)
        for f in dataclasses.fields(Config)
        if f.name not in NOT_LEARNING
    }
    out["action_repeat"] = cfg.resolved_action_repeat()
    return out


def fingerprint(cfg: Config) -> str:
    """A short hash of `learning_options(cfg)`."""
    text = json.dumps(learning_options(cfg), sort_keys=True, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


MATCHED = ("agent", "preset", "track", "scenario", "vehicle_model")
"""What a run must share with a configuration before its other options are compared."""


def differences(cfg: Config, run: MeasuredRun) -> list[str]:
    """The options that change what is learned in which `cfg` differs from `run`, as
    `--flag value (measured: value)`."""
    from dreamer.config import flag_of

    mine, theirs = learning_options(cfg), learning_options(run.config())
    return [
        f"{flag_of(name)} {mine[name]!r} (measured: {theirs[name]!r})"
        for name in mine
        if mine[name] != theirs[name]
    ]


def describe(cfg: Config) -> str:
    """`multimodal/cpu (single scenario on training, kinematic)`: what MATCHED compares."""
    return f"{cfg.agent}/{cfg.preset} ({cfg.scenario} scenario on {cfg.track}, {cfg.vehicle_model})"


def find(cfg: Config) -> tuple[MeasuredRun | None, str]:
    """The newest run measured with `cfg`'s configuration and "", or None and why none
    applies (in words, for the estimate)."""
    fresh = [r for r in RUNS if not r.stale()]
    same = [r for r in fresh if all(getattr(r.config(), k) == getattr(cfg, k) for k in MATCHED)]
    if not same:
        if any(all(getattr(r.config(), k) == getattr(cfg, k) for k in MATCHED) for r in RUNS):
            return None, (
                f"the runs of {describe(cfg)} were measured with other {cfg.preset} preset "
                "options than today's (dreamer/measured.py: stale)"
            )
        measured = ", ".join(sorted({describe(r.config()) for r in fresh}))
        return None, f"no run of {describe(cfg)} was measured (measured: {measured})"
    for run in reversed(same):
        if not differences(cfg, run):
            return run, ""
    changed = "; ".join(differences(cfg, same[-1]))
    return None, f"the measured run of {describe(cfg)} differs in {changed}"
