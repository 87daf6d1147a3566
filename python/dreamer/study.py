"""The paper's two studies, defined once: what each trains where, how it is evaluated, its grid
of trials (variants x seeds) and each trial's `dreamer.train` and `dreamer.evaluate` command
lines. Two ways run a study: `dreamer.experiments` in local processes, `dreamer.sweep` on Ray;
both read everything here.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from pathlib import Path

from dreamer.config import AGENTS, SEED_MAX

SEEDS = "0-4"
"""The seeds of a study by default: the paper's 5 per variant."""
EPISODES = 30
"""Evaluation episodes (races) per model and driver: the paper's 30."""
EVAL_SEED = 0
"""The evaluation seed by default (it draws every race's start; the same races for every run)."""
BASELINE_DRIVERS = ("waypoint-follower", "follow-the-gap")
"""The rule-based baselines evaluated beside the learned agents (both studies'). A trial trains
for `config.PAPER_TRAIN_STEPS` and is evaluated over `config.EVAL_EPISODE_STEPS` by default."""
PRESET = "auto"
"""The dreamer.train preset of a trial by default (auto: the GPU's where one is, else cpu)."""


@dataclass(frozen=True)
class Study:
    """One of the paper's experiments: what is trained where, and how it is evaluated."""

    agents: tuple[str, ...]
    train_track: str
    train_scenario: str
    eval_tracks: tuple[str, ...]
    eval_scenario: str
    drivers: tuple[str, ...]
    train_flags: tuple[str, ...] = field(default=())
    opponent_speeds: tuple[float, ...] = field(default=())
    """Head-to-head: the opponent cruise speeds raced at (m/s; the first is the paper's pace)."""
    zero_shot_tracks: tuple[str, ...] = field(default=())
    """Tracks each run's model also drives alone, zero-shot (the `single` scenario)."""


STUDIES: dict[str, Study] = {
    "single-agent": Study(
        agents=AGENTS,
        train_track="training",
        train_scenario="single",
        eval_tracks=("oval_chicane", "technical", "head_to_head"),
        eval_scenario="single",
        drivers=BASELINE_DRIVERS,
    ),
    "multi-agent": Study(
        agents=("multimodal", "multi-rssm", "camera", "lidar"),
        train_track="head_to_head",
        train_scenario="obstacles",
        eval_tracks=("head_to_head",),
        eval_scenario="head_to_head",
        drivers=BASELINE_DRIVERS,
        # 3.4 m/s: the waypoint follower's own pace, its 22.5 s lap the paper's 22.54 s
        opponent_speeds=(3.4, 4.0, 4.5),
        zero_shot_tracks=("training", "oval_chicane", "technical"),
    ),
}
"""The paper's two studies."""


@dataclass(frozen=True)
class Trial:
    """One training run of a study's grid."""

    agent: str
    seed: int
    logdir: Path

    @property
    def name(self) -> str:
        """`<agent>_s<seed>`, also the run directory's name."""
        return f"{self.agent}_s{self.seed}"


MAX_TRIALS = 1000
"""Most trials one study runs: each is a training run of hours (the paper's studies are 30 and
20); a longer seed list is a typo, refused before it is built."""

TRAINER_OWNED = ("agent", "seed", "logdir", "steps", "track", "scenario", "preset")
"""dreamer.train options the study sets for each trial (its grid, folder and budget):
`--train-args` may not give them (one folder per trial, one seed per folder)."""


def parse_seeds(text: str) -> list[int]:
    """`0-4` -> [0, 1, 2, 3, 4]; `0,3,7` -> [0, 3, 7]; mixed forms allowed (`0-2,9`). Every seed
    in dreamer.train's range, at most MAX_TRIALS of them (checked before the list is built)."""
    ranges: list[tuple[int, int]] = []
    for part in text.split(","):
        part = part.strip()
        try:
            if "-" in part:
                lo, hi = (int(x) for x in part.split("-", 1))
                if hi < lo:
                    raise ValueError
                ranges.append((lo, hi))
            else:
                ranges.append((int(part), int(part)))
        except ValueError:
            raise ValueError(
                f"seeds {text!r}: {part!r} is not an integer or a range like 0-4"
            ) from None
    if not ranges or min(lo for lo, _ in ranges) < 0 or max(hi for _, hi in ranges) > SEED_MAX:
        raise ValueError(f"seeds {text!r} must name at least one seed, all in [0, {SEED_MAX}]")
    count = sum(hi - lo + 1 for lo, hi in ranges)
    if count > MAX_TRIALS:
        raise ValueError(
            f"seeds {text!r} name {count:,} seeds; a study runs at most {MAX_TRIALS} trials"
        )
    seeds = [s for lo, hi in ranges for s in range(lo, hi + 1)]
    return list(dict.fromkeys(seeds))


def check_train_args(extra: list[str], study: Study, agents: tuple[str, ...], preset: str) -> None:
    """Refuse `--train-args` that would give trials the study's own options (TRAINER_OWNED:
    two trials could share a folder, or every trial one seed), then check the rest with
    dreamer.train's own parser and validation for every agent, so a bad value fails now with
    the trainer's message instead of in every trial. Raises ValueError."""
    from dreamer.config import build_parser, flag_of, parse_config

    parser = build_parser()

    def refuse(message: str) -> None:
        raise ValueError(f"--train-args: {message}")

    parser.error = refuse  # type: ignore[method-assign]  # argparse would exit
    given = vars(parser.parse_args(extra))
    owned = [flag_of(name) for name in TRAINER_OWNED if given.get(name) is not None]
    if owned:
        refuse(
            f"{', '.join(owned)} {'is' if len(owned) == 1 else 'are'} set by the study for each "
            "trial (--agents, --seeds, --root, --steps, --preset; its track and scenario), not "
            "by --train-args"
        )
    base = ["--preset", preset, "--track", study.train_track, "--scenario", study.train_scenario]
    for agent in agents:
        try:
            parse_config([*base, "--agent", agent, *extra])
        except ValueError as err:
            refuse(f"{err} (for the {agent} trials)")


def parse_agents(text: str | None, study: Study) -> tuple[str, ...]:
    """Comma-separated variants (default: the study's), each one of dreamer.config.AGENTS."""
    if not text:
        return study.agents
    agents = tuple(a.strip() for a in text.split(",") if a.strip())
    bad = [a for a in agents if a not in AGENTS]
    if bad or not agents:
        raise ValueError(f"agents {bad or text!r} not among {', '.join(AGENTS)}")
    return tuple(dict.fromkeys(agents))  # one trial (and one folder) per variant and seed


def train_command(study: Study, trial: Trial, steps: int, preset: str, extra: list[str]) -> list:
    """The `dreamer.train` command line of one trial (resuming when it has a checkpoint)."""
    cmd = [
        sys.executable, "-m", "dreamer.train",
        "--agent", trial.agent, "--seed", str(trial.seed), "--preset", preset,
        "--track", study.train_track, "--scenario", study.train_scenario,
        "--steps", str(steps), "--logdir", str(trial.logdir),
    ]  # fmt: skip
    if (trial.logdir / "checkpoint.pt").exists():
        cmd.append("--resume")
    return cmd + list(study.train_flags) + extra


def trial_model(trial: Trial, checkpoint: str, budget: int | None) -> Path:
    """What `dreamer.evaluate --agent` gets for a trial: its run directory (with `--checkpoint`
    choosing best.pt or checkpoint.pt), or at a `budget` the model it kept there."""
    if budget is None:
        return trial.logdir
    from dreamer.runfolder import kept_path

    return kept_path(trial.logdir, "best" if checkpoint == "best" else "checkpoint", budget)


def evaluate_command(
    study: Study,
    trials: list[Trial],
    out: Path,
    episodes: int,
    max_steps: int,
    seed: int,
    checkpoint: str = "best",
    budget: int | None = None,
    opponent_speed: float | None = None,
    zero_shot: bool = False,
    start: str | None = None,
) -> list:
    """One `dreamer.evaluate` call for every trial (its `checkpoint` model, best or last, at
    `budget` steps if given) and the study's drivers: the study's evaluation, or with
    `zero_shot` each model alone on the study's zero-shot tracks."""
    scenario = "single" if zero_shot else study.eval_scenario
    cmd = [sys.executable, "-m", "dreamer.evaluate", "--scenario", scenario]
    cmd += ["--checkpoint", checkpoint]
    for t in trials:
        cmd += ["--agent", f"{t.name}={trial_model(t, checkpoint, budget)}"]
    for d in study.drivers:
        cmd += ["--policy", d]
    for track in study.zero_shot_tracks if zero_shot else study.eval_tracks:
        cmd += ["--track", track]
    if opponent_speed is not None and not zero_shot:
        cmd += ["--opponent-speed", f"{opponent_speed:g}"]
    if start is not None and not zero_shot:
        cmd += ["--start", start]
    cmd += ["--episodes", str(episodes), "--max-episode-steps", str(max_steps)]
    return cmd + ["--seed", str(seed), "--out", str(out)]
