"""The command lines of a trial: `dreamer.train` (resuming a started run) and `dreamer.evaluate`
of its run, the drivers' evaluation, and a dry parse of every trial's train flags."""

from __future__ import annotations

import contextlib
import io
import shlex
from collections import namedtuple
from pathlib import Path

from dreamer.study import Study, Trial, evaluate_command, train_command
from dreamer.sweep.grid import Sweep, SweepError, SweepTrial


def _study_of(sweep: Sweep, trial: SweepTrial | None, drivers: tuple[str, ...] = ()) -> Study:
    """The dreamer.study.Study one trial trains and is evaluated in (for the shared commands)."""
    return Study(
        agents=(trial.agent,) if trial else (),
        train_track=trial.track if trial else "",
        train_scenario=trial.scenario if trial else "",
        eval_tracks=tuple(sweep.eval_tracks),
        eval_scenario=sweep.eval_scenario,
        drivers=drivers,
    )


def device_flags(gpus_per_trial: float, cpus_per_trial: float) -> list[str]:
    """--device and --threads of a trial from its resource share."""
    device = "cuda" if gpus_per_trial > 0 else "cpu"
    return ["--device", device, "--threads", str(max(1, int(cpus_per_trial)))]


def trial_train_command(
    sweep: Sweep, trial: SweepTrial, logdir: Path, device: list[str]
) -> list[str]:
    """dreamer.train of one trial; --resume whenever the logdir already holds a run."""
    extra = [*device, *shlex.split(sweep.train_args), *trial.axis_flags()]
    run = Trial(trial.agent, trial.seed, logdir)
    cmd = [
        str(c)
        for c in train_command(_study_of(sweep, trial), run, sweep.steps, sweep.preset, extra)
    ]
    if "--resume" not in cmd and (logdir / "config.json").exists():
        cmd.append("--resume")  # a run killed before its first checkpoint keeps its replay
    return cmd


_Named = namedtuple("_Named", "name logdir")
"""What dreamer.study.evaluate_command reads of a trial: its entry name and run directory."""


def trial_eval_command(
    sweep: Sweep, trial: SweepTrial, logdir: Path, out: Path, device: list[str]
) -> list[str]:
    """dreamer.evaluate of one trial's run alone."""
    cmd = evaluate_command(
        _study_of(sweep, trial),
        [_Named(trial.name, logdir)],
        out,
        sweep.episodes,
        sweep.max_episode_steps,
        sweep.eval_seed,
    )
    return [str(c) for c in cmd] + device


def drivers_eval_command(sweep: Sweep, out: Path) -> list[str]:
    """dreamer.evaluate of the rule-based drivers (once per sweep)."""
    study = _study_of(sweep, None, tuple(sweep.drivers))
    cmd = evaluate_command(study, [], out, sweep.episodes, sweep.max_episode_steps, sweep.eval_seed)
    return [str(c) for c in cmd]


def check_train_flags(sweep: Sweep, trials: list[SweepTrial], device: list[str]) -> None:
    """Parse every distinct trial command line with dreamer.train's own parser, so a bad flag
    or value fails here (exit 2) instead of in every trial and its retries."""
    from dreamer.config import parse_config

    for t in trials:
        argv = trial_train_command(sweep, t, Path("/nonexistent"), device)[3:]  # no python -m
        err = io.StringIO()
        try:
            with contextlib.redirect_stderr(err):
                parse_config(argv, cuda_available=False)
        except SystemExit:
            msg = err.getvalue().strip().splitlines()
            raise SweepError(
                f"trial {t.name}: dreamer.train rejects its flags: {msg[-1]}"
            ) from None
        except ValueError as e:
            raise SweepError(f"trial {t.name}: {e}") from None
