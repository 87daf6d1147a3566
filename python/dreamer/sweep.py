"""`python -m dreamer.sweep`: multi-seed, multi-variant experiment sweeps in parallel on Ray.

    python -m dreamer.sweep --study single-agent --seeds 0-4 --steps 160000 --preset cpu
    python -m dreamer.sweep --agents multimodal,lidar --seeds 0-4 --tracks training,technical \\
        --scenarios single,obstacles --axis horizon=10,15 --steps 100000 --dir runs/h-sweep
    python -m dreamer.sweep --file sweep.toml --gpus-per-trial 0.25      # 4 trials per GPU
    python -m dreamer.sweep --resume runs/h-sweep                         # continue a stopped sweep
    python -m dreamer.sweep --file sweep.toml --address ray://head:10001  # an existing cluster

The grid is agents x seeds x tracks x scenarios x every `--axis FLAG=V1,V2` (any flag of
`dreamer.train`, passed as `--FLAG V`). Each grid point is one trial, named after its values
(`lidar_s0_training_single_h10`: agent, seed, training track, scenario, then each axis by the
initials of its name and its value): `dreamer.train` in `DIR/<name>` (stdout and stderr in
`DIR/<name>/train.log`), then `dreamer.evaluate` of that run alone into
`DIR/<name>/evaluation.json` (log: `eval.log`). `--study` takes a study's grid from
dreamer.experiments (its agents, training track and scenario, evaluation tracks, scenario and
rule-based drivers); explicit flags override it. Without a study the trials are evaluated on the
grid's training tracks in its first scenario. The study's drivers are evaluated once, into
`DIR/drivers.json`.

At the end every evaluation is merged into `DIR/evaluation.json`, aggregated with
`experiments.aggregate` (a variant is everything but the seed: mean over seeds and best seed)
into `DIR/summary.json` and `DIR/results.md` (`experiments.results_markdown`), and the learning
curves over seeds (mean and min/max band per variant) are drawn into `DIR/curves.png` with
`dreamer.analyze curves`. The exit status is 1 when a trial failed after its retries (what
could be aggregated is still written), 2 for a usage error.

A sweep file (`--file sweep.toml`) holds the same keys as the flags (dashes as underscores);
flags given on the command line override it:

    study = "single-agent"            # optional: the defaults below come from the study
    agents = ["multimodal", "lidar"]  # or "multimodal,lidar"
    seeds = "0-4"                     # or [0, 1, 2]
    tracks = ["training"]
    scenarios = ["single"]
    steps = 160000
    preset = "cpu"
    train_args = "--num-envs 4"       # fixed dreamer.train flags of every trial
    episodes = 30                     # evaluation
    max_episode_steps = 4000
    eval_tracks = ["oval_chicane", "technical"]
    eval_scenario = "single"
    drivers = ["waypoint-follower"]   # [] or "none": no driver baseline

    [axes]                            # one list per swept dreamer.train flag
    horizon = [10, 15]
    model_lr = [3e-4, 6e-4]

Why plain Ray tasks and not Ray Tune: the trials are independent fixed-budget jobs (no search
algorithm, no early-stopping scheduler, no trial-to-trial communication), `dreamer.train`
already checkpoints and resumes by itself, and its metrics are files in the run directory. A
remote function per trial with Ray's own retries gives the parallelism, the per-trial resource
share and the fault tolerance; Tune would add its own experiment state, trial directories and
reporting API around a subprocess it could not look inside, for nothing this needs, and a larger
dependency (`ray[tune]`) than the core `ray` package.

Resources: without `--address` the command starts a local Ray with the CPUs and GPUs it detects
and stops it at the end. Each trial asks for `--cpus-per-trial` CPUs (its torch threads,
`--threads`) and `--gpus-per-trial` GPUs (0.25 runs four trials per GPU); trials with a GPU share
train and evaluate with `--device cuda`, the others with `--device cpu`. With `--address` the
sweep joins an existing cluster: `DIR` must then be on a filesystem every node mounts at the same
path (NFS or similar), since the trials write their runs there and this command reads them for
the live table and the aggregate, and every node needs this package installed.

Fault tolerance: a trial whose process dies (a node lost, its Ray worker killed, the train
subprocess killed by a signal or exiting non-zero) is retried up to `--max-retries` times (Ray's
`max_retries` for system failures, `retry_exceptions=True` for a failed subprocess); every
attempt passes `--resume` when the run directory already holds a run, so it continues from the
last checkpoint and the stored replay instead of from step 0. The train subprocess gets SIGTERM
when its worker dies (Linux `PR_SET_PDEATHSIG`), so it writes a final checkpoint and does not
train on beside the retry. `DIR/sweep.json` (the grid and its settings, written atomically
before the first trial starts) lets `--resume DIR` continue a stopped sweep: finished trials
(checkpoint step >= `--steps` and `evaluation.json` present) are skipped; with nothing left to
run no trial starts (not even Ray) and only the aggregate is rebuilt.

Progress: a table of the trials (state pending / running / retrying / evaluating / done /
failed, attempt, steps, steps/s from the last perf row of metrics.jsonl, latest eval progress in
laps) is redrawn every `--refresh` seconds on a terminal, and appended at most every 30 s
otherwise (logs, CI). Each trial reports its state in `DIR/<name>/trial-status.json`.

Ray is an optional extra (`pip install racesim[sweep]`, or `make setup`); nothing else imports it.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import io
import itertools
import json
import os
import re
import shlex
import signal
import socket
import subprocess
import sys
import time
import tomllib
from collections import namedtuple
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dreamer.config import AGENTS, Config
from dreamer.evaluate import SCENARIOS
from dreamer.experiments import (
    STUDIES,
    Study,
    Trial,
    aggregate,
    evaluate_command,
    parse_agents,
    parse_seeds,
    results_markdown,
    train_command,
    trial_steps,
)
from dreamer.fileio import atomic_write_text
from dreamer.rollout import DRIVERS

DEFAULT_DRIVERS = ("waypoint-follower", "follow-the-gap")
"""Driver baselines without a study (both studies use these)."""
RESERVED_AXES = {
    "agent": "--agents",
    "seed": "--seeds",
    "track": "--tracks",
    "scenario": "--scenarios",
    "steps": "--steps",
    "preset": "--preset",
    "logdir": "--dir",
    "resume": "--resume",
    "device": "--gpus-per-trial",
    "threads": "--cpus-per-trial",
}
"""dreamer.train flags a sweep sets itself, and the sweep flag that sets each."""
GRID_KEYS = (
    "study",
    "agents",
    "seeds",
    "tracks",
    "scenarios",
    "axes",
    "steps",
    "preset",
    "train_args",
    "episodes",
    "max_episode_steps",
    "eval_tracks",
    "eval_scenario",
    "eval_seed",
    "drivers",
)
"""Keys of a sweep file; also the flags `--resume` takes from sweep.json instead."""
STATUS_FILE = "trial-status.json"
"""Per-trial state written by the Ray task, read by the live table."""
APPEND_EVERY_S = 30.0
"""Without a terminal the table is appended at most this often."""
DEATH_SIGNAL = signal.SIGTERM
"""Sent to a train subprocess when its Ray worker dies (train checkpoints on SIGTERM)."""
PR_SET_PDEATHSIG = 1
"""prctl(2) option: signal the child when the thread that forked it exits."""


class SweepError(ValueError):
    """A user error (bad grid, missing sweep.json, ray not installed): exit status 2."""


class TrialProcessError(RuntimeError):
    """A trial's subprocess exited non-zero or was killed; raised inside the Ray task so that
    Ray retries it (retry_exceptions=True)."""


# -- the grid -------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Sweep:
    """A sweep's grid and the settings shared by its trials (stored in DIR/sweep.json)."""

    agents: list[str]
    seeds: list[int]
    tracks: list[str]
    scenarios: list[str]
    axes: dict[str, list[str]] = field(default_factory=dict)
    """Config field name -> normalized values, in the order given."""
    steps: int = 2_000_000
    preset: str = "auto"
    train_args: str = ""
    episodes: int = 30
    max_episode_steps: int = 4000
    eval_tracks: list[str] = field(default_factory=list)
    eval_scenario: str = "single"
    eval_seed: int = 0
    drivers: list[str] = field(default_factory=list)
    study: str | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready settings."""
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class SweepTrial:
    """One grid point: one dreamer.train run and its evaluation."""

    name: str
    """Run directory name: agent, seed, track, scenario, then the axes."""
    variant: str
    """The name without the seed: trials of one variant are aggregated over seeds."""
    agent: str
    seed: int
    track: str
    scenario: str
    axes: dict[str, str] = field(default_factory=dict)

    def axis_flags(self) -> list[str]:
        """The swept values as dreamer.train flags."""
        flags: list[str] = []
        for key, value in self.axes.items():
            kind, flag = _config_fields()[key]
            if kind is bool:
                flags.append(flag if value == "true" else "--no-" + flag[2:])
            else:
                flags += [flag, *value.split()]
        return flags


def _config_fields() -> dict[str, tuple[type, str]]:
    """Config field name -> (type, dreamer.train flag), as config.build_parser names them."""
    out = {}
    for f in dataclasses.fields(Config):
        default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
        out[f.name] = (type(default), "--" + f.name.rstrip("_").replace("_", "-"))
    return out


def _axis_key(key: str) -> str:
    """A Config field from a field name or a flag name (`model-lr`, `model_lr`, `lambda`)."""
    fields = _config_fields()
    by_flag = {flag[2:]: name for name, (_, flag) in fields.items()}
    k = key.strip().lstrip("-")
    name = k if k in fields else by_flag.get(k.replace("_", "-"))
    if name is None:
        raise SweepError(
            f"axis {key!r} is not a dreamer.train flag (see python -m dreamer.train -h)"
        )
    if name in RESERVED_AXES:
        raise SweepError(f"axis {key!r} is set by the sweep itself: use {RESERVED_AXES[name]}")
    return name


def _normalize(name: str, value: Any) -> str:
    """One axis value as the canonical string of its Config type (so 3e-4 and 0.0003 agree)."""
    kind, flag = _config_fields()[name]
    text = str(value).strip().lower() if isinstance(value, bool) else str(value).strip()
    try:
        if kind is bool:
            if text.lower() in ("true", "yes", "on", "1"):
                return "true"
            if text.lower() in ("false", "no", "off", "0"):
                return "false"
            raise ValueError
        if kind is int:
            return str(int(text))
        if kind is float:
            return repr(float(text))
        if kind is list:
            items = value if isinstance(value, list) else text.replace(",", " ").split()
            if not items:
                raise ValueError
            return " ".join(str(int(v)) for v in items)
    except ValueError:
        raise SweepError(
            f"axis {name}: {value!r} is not a valid {kind.__name__} for {flag}"
        ) from None
    if not text:
        raise SweepError(f"axis {name}: empty value")
    return text


def parse_axis(text: str) -> tuple[str, list[str]]:
    """`horizon=10,15` -> ("horizon", ["10", "15"]); the key may be a flag or field name."""
    key, sep, values = text.partition("=")
    if not sep or not key.strip() or not values.strip():
        raise SweepError(f"--axis {text!r} is not FLAG=V1,V2 (e.g. horizon=10,15)")
    name = _axis_key(key)
    return name, _axis_values(name, values.split(","))


def _axis_values(name: str, values: list[Any]) -> list[str]:
    out = [_normalize(name, v) for v in values if str(v).strip()]
    if not out:
        raise SweepError(f"axis {name} has no values")
    if len(set(out)) != len(out):
        raise SweepError(f"axis {name} repeats a value: {out}")
    return out


def _listed(value: Any, what: str) -> list[str]:
    """A list from a comma-separated string or a TOML list (strings), without empties."""
    if isinstance(value, str):
        items = [v.strip() for v in value.split(",")]
    elif isinstance(value, list | tuple):
        items = [str(v).strip() for v in value]
    else:
        raise SweepError(f"{what} must be a list or a comma-separated string, got {value!r}")
    return [v for v in items if v]


def _unique(items: list[str], what: str) -> list[str]:
    if len(set(items)) != len(items):
        raise SweepError(f"{what} repeats an entry: {items}")
    return items


def _name_part(value: str) -> str:
    """An axis value as it appears in a run directory name."""
    return re.sub(r"[^A-Za-z0-9.+-]+", "-", value).strip("-") or "x"


def axis_labels(names: list[str]) -> dict[str, str]:
    """Short name of each axis in trial names: the initials of its words (horizon -> h,
    model_lr -> ml), or the whole name (with dashes) where two axes would share initials."""
    short = {n: "".join(w[0] for w in n.rstrip("_").split("_") if w) for n in names}
    clash = {s for s in short.values() if list(short.values()).count(s) > 1}
    return {n: (n.rstrip("_").replace("_", "-") if s in clash else s) for n, s in short.items()}


def expand(sweep: Sweep) -> list[SweepTrial]:
    """Every grid point, agents x seeds x tracks x scenarios x axes, with unique names."""
    axis_names = list(sweep.axes)
    labels = axis_labels(axis_names)
    trials = []
    for agent, seed, track, scenario, *values in itertools.product(
        sweep.agents,
        sweep.seeds,
        sweep.tracks,
        sweep.scenarios,
        *(sweep.axes[n] for n in axis_names),
    ):
        track_part = _name_part(Path(track).stem if track.endswith(".toml") else track)
        axes = dict(zip(axis_names, values, strict=True))
        axes_part = [labels[n] + _name_part(v) for n, v in axes.items()]
        variant = "_".join([agent, track_part, _name_part(scenario), *axes_part])
        name = "_".join([agent, f"s{seed}", track_part, _name_part(scenario), *axes_part])
        trials.append(SweepTrial(name, variant, agent, seed, track, scenario, axes))
    names = [t.name for t in trials]
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise SweepError(f"two grid points share the run name(s) {dup}: rename a track file")
    return trials


def load_sweep_file(path: str | Path) -> dict[str, Any]:
    """The raw settings of a TOML sweep file (keys as GRID_KEYS; see the module docstring)."""
    path = Path(path)
    try:
        raw = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise SweepError(f"--file {str(path)!r} does not exist") from None
    except tomllib.TOMLDecodeError as err:
        raise SweepError(f"--file {str(path)!r} is not valid TOML: {err}") from None
    unknown = sorted(set(raw) - set(GRID_KEYS))
    if unknown:
        raise SweepError(f"--file {str(path)!r}: unknown key(s) {unknown}; known: {GRID_KEYS}")
    axes = raw.get("axes", {})
    if not isinstance(axes, dict):
        raise SweepError(f"--file {str(path)!r}: [axes] must be a table of lists")
    out = dict(raw)
    out["axes"] = {}
    for key, values in axes.items():
        name = _axis_key(key)
        items = values.split(",") if isinstance(values, str) else values
        if not isinstance(items, list):
            items = [items]
        out["axes"][name] = _axis_values(name, items)
    return out


def resolve(raw: dict[str, Any]) -> Sweep:
    """A validated Sweep from raw settings (a sweep file's, then the flags' on top): the study's
    defaults where a key is missing, every list parsed and checked."""
    study_name = raw.get("study")
    if study_name is not None and study_name not in STUDIES:
        raise SweepError(f"study {study_name!r} is not one of {sorted(STUDIES)}")
    study: Study | None = STUDIES[study_name] if study_name else None
    if raw.get("agents") is None and study is None:
        raise SweepError("give --agents (e.g. multimodal,lidar) or --study")
    try:
        agents_text = (
            None if raw.get("agents") is None else ",".join(_listed(raw["agents"], "agents"))
        )
        agents = list(parse_agents(agents_text, study or STUDIES["single-agent"]))
        seeds_raw = raw.get("seeds", "0-4")
        if isinstance(seeds_raw, list):
            seeds_raw = ",".join(str(s) for s in seeds_raw)
        seeds = parse_seeds(str(seeds_raw))
    except ValueError as err:
        raise SweepError(str(err)) from None
    _unique(agents, "agents")
    tracks = _listed(raw.get("tracks", [study.train_track] if study else ["training"]), "tracks")
    scenarios = _listed(
        raw.get("scenarios", [study.train_scenario] if study else ["single"]), "scenarios"
    )
    default_eval_tracks = list(study.eval_tracks) if study else list(dict.fromkeys(tracks))
    eval_tracks = _listed(raw.get("eval_tracks", default_eval_tracks), "eval_tracks")
    eval_scenario = raw.get("eval_scenario") or (study.eval_scenario if study else scenarios[0])
    drivers_raw = raw.get("drivers", list(study.drivers) if study else list(DEFAULT_DRIVERS))
    drivers = [] if drivers_raw == "none" else _listed(drivers_raw, "drivers")
    for what, items in (("tracks", tracks), ("scenarios", scenarios), ("eval_tracks", eval_tracks)):
        if not items:
            raise SweepError(f"{what} is empty")
        _unique(items, what)
    for s in [*scenarios, eval_scenario]:
        if s not in SCENARIOS:
            raise SweepError(f"scenario {s!r} is not one of {SCENARIOS}")
    for d in drivers:
        if d not in DRIVERS:
            raise SweepError(f"driver {d!r} is not one of {DRIVERS}")
    ints = {}
    for key, default, low in (
        ("steps", 2_000_000, 1),
        ("episodes", 30, 1),
        ("max_episode_steps", 4000, 1),
        ("eval_seed", 0, 0),
    ):
        value = raw.get(key, default)
        if isinstance(value, bool) or not isinstance(value, int) or value < low:
            raise SweepError(f"{key} must be an integer >= {low}, got {value!r}")
        ints[key] = value
    train_args = raw.get("train_args", "")
    try:
        shlex.split(train_args)
    except (ValueError, AttributeError):
        raise SweepError(f"train_args {train_args!r} is not a shell-quoted flag string") from None
    return Sweep(
        agents=agents,
        seeds=seeds,
        tracks=tracks,
        scenarios=scenarios,
        axes={k: list(v) for k, v in raw.get("axes", {}).items()},
        preset=str(raw.get("preset", "auto")),
        train_args=train_args,
        eval_tracks=eval_tracks,
        eval_scenario=eval_scenario,
        drivers=drivers,
        study=study_name,
        **ints,
    )


def check_tracks(sweep: Sweep) -> None:
    """Every training and evaluation track loads (a shipped name or a track file)."""
    import racesim

    for track in dict.fromkeys([*sweep.tracks, *sweep.eval_tracks]):
        try:
            racesim.vector.load_track(track)
        except Exception as err:  # the native loader raises ValueError / OSError with its reason
            raise SweepError(f"cannot load track {track!r}: {err}") from None


# -- commands -------------------------------------------------------------------------------------
def _study_of(sweep: Sweep, trial: SweepTrial | None, drivers: tuple[str, ...] = ()) -> Study:
    """The experiments.Study one trial trains and is evaluated in (for the shared commands)."""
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
"""What experiments.evaluate_command reads of a trial: its entry name and run directory."""
_Member = namedtuple("_Member", "agent name")
"""What experiments.aggregate reads of a trial: the group (here the variant) and its entry."""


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


# -- files ----------------------------------------------------------------------------------------
def _read_json(path: Path) -> dict[str, Any] | None:
    try:
        return json.loads(path.read_text())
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
    doc = _read_json(sweep_dir / "sweep.json")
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


# -- the Ray task ---------------------------------------------------------------------------------
def _die_with_parent() -> None:
    """preexec_fn: SIGTERM the child when the Ray worker that started it dies."""
    if sys.platform.startswith("linux"):
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, int(DEATH_SIGNAL))


def _pid_runs(pid: int, logdir: Path) -> bool:
    """Whether process `pid` is alive here and has `logdir` on its command line."""
    try:
        return str(logdir) in Path(f"/proc/{pid}/cmdline").read_bytes().decode(errors="replace")
    except OSError:
        return False


def _stop_previous(status: dict[str, Any] | None, logdir: Path) -> None:
    """A retry on the same host first ends the previous attempt's subprocess if it outlived
    its worker (SIGTERM: it checkpoints; SIGKILL after 60 s), so two never share a logdir."""
    if not status or status.get("host") != socket.gethostname() or not status.get("pid"):
        return
    pid = int(status["pid"])
    if not _pid_runs(pid, logdir):
        return
    with contextlib.suppress(OSError):
        os.kill(pid, signal.SIGTERM)
    for _ in range(600):
        if not _pid_runs(pid, logdir):
            return
        time.sleep(0.1)
    with contextlib.suppress(OSError):
        os.kill(pid, signal.SIGKILL)


def _set_status(logdir: Path, **status: Any) -> None:
    atomic_write_text(logdir / STATUS_FILE, json.dumps({**status, "time": time.time()}) + "\n")


def _spawn(cmd: list[str], log) -> subprocess.Popen:
    """Start a trial's subprocess writing to the open file `log`. Its own session keeps it out
    of the Ray worker's process group, which Ray SIGKILLs when the worker dies; it gets
    SIGTERM instead (PR_SET_PDEATHSIG), so dreamer.train writes its final checkpoint."""
    return subprocess.Popen(
        cmd, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
        start_new_session=True, preexec_fn=_die_with_parent,
    )  # fmt: skip


def _run_logged(cmd: list[str], log: Path, header: str, logdir: Path, status: dict) -> int:
    """Run cmd with stdout and stderr appended to `log`; returns its exit status."""
    with log.open("a") as f:
        f.write(f"\n=== {header} on {socket.gethostname()} at {time.strftime('%H:%M:%S')}\n")
        f.write("$ " + shlex.join(cmd) + "\n")
        f.flush()
        proc = _spawn(cmd, f)
        _set_status(logdir, **status, pid=proc.pid)
        try:
            return proc.wait()
        except BaseException:  # the task is cancelled: do not leave the run training
            proc.terminate()
            proc.wait()
            raise


def run_trial(
    sweep_dir: str, sweep: dict, trial: dict, device: list[str], run_id: str, max_retries: int
) -> dict[str, Any]:
    """Body of one trial's Ray task: train (resuming when the logdir holds a run) unless it has
    reached --steps, then evaluate unless evaluation.json exists. Raises TrialProcessError when
    a subprocess fails, which makes Ray retry the task."""
    sw, t = Sweep(**sweep), SweepTrial(**trial)
    logdir = Path(sweep_dir) / t.name
    logdir.mkdir(parents=True, exist_ok=True)
    previous = _read_json(logdir / STATUS_FILE)
    attempt = previous["attempt"] + 1 if previous and previous.get("run") == run_id else 1
    _stop_previous(previous, logdir)
    base = {"run": run_id, "attempt": attempt, "host": socket.gethostname()}
    of = f"attempt {attempt} of {max_retries + 1}"
    done = trial_steps(logdir)  # imports torch only when there is a checkpoint
    if done < sw.steps:
        state = "running" if attempt == 1 else "retrying"
        cmd = trial_train_command(sw, t, logdir, device)
        resume = f" (resuming at step {done})" if "--resume" in cmd else ""
        rc = _run_logged(cmd, logdir / "train.log", of + resume, logdir, {**base, "state": state})
        if rc != 0:
            _set_status(logdir, **base, state="died", rc=rc)
            how = f"killed by signal {-rc}" if rc < 0 else f"exited with status {rc}"
            raise TrialProcessError(f"{t.name}: dreamer.train {how} ({of}); see {logdir}/train.log")
    out = logdir / "evaluation.json"
    if not out.exists():
        cmd = trial_eval_command(sw, t, logdir, out, device)
        rc = _run_logged(cmd, logdir / "eval.log", of, logdir, {**base, "state": "evaluating"})
        if rc != 0:
            _set_status(logdir, **base, state="died", rc=rc)
            raise TrialProcessError(f"{t.name}: dreamer.evaluate exited with {rc}; see eval.log")
    _set_status(logdir, **base, state="done")
    return {"name": t.name, "attempts": attempt}


def run_drivers(sweep_dir: str, sweep: dict) -> dict[str, Any]:
    """Body of the drivers' Ray task: their evaluation into DIR/drivers.json."""
    sw, root = Sweep(**sweep), Path(sweep_dir)
    out = root / "drivers.json"
    with (root / "drivers.log").open("a") as f:
        rc = _spawn(drivers_eval_command(sw, out), f).wait()
    if rc != 0:
        raise TrialProcessError(f"driver evaluation exited with {rc}; see {root}/drivers.log")
    return {"name": "drivers"}


def import_ray():
    """The ray module, or a SweepError saying how to install it."""
    try:
        import ray
    except ImportError:
        raise SweepError(
            "dreamer.sweep needs Ray: pip install 'racesim[sweep]' (or run make setup)"
        ) from None
    return ray


# -- progress -------------------------------------------------------------------------------------
class MetricsTail:
    """Incremental reader of a run's metrics.jsonl: last step, steps/s (last perf row) and
    progress of the last eval row. Reads only the bytes appended since the previous call."""

    def __init__(self, path: Path) -> None:
        self.path, self.offset, self.partial = path, 0, b""
        self.step: int | None = None
        self.steps_per_s: float | None = None
        self.eval_progress: float | None = None

    def update(self) -> None:
        """Read the new rows (a truncated last line waits for its end)."""
        try:
            size = self.path.stat().st_size
        except OSError:
            return
        if size < self.offset:  # rewritten: start over
            self.__init__(self.path)
        with self.path.open("rb") as f:
            f.seek(self.offset)
            data = f.read()
        self.offset += len(data)
        lines = (self.partial + data).split(b"\n")
        self.partial = lines.pop()
        for line in lines:
            try:
                row = json.loads(line)
            except ValueError:
                continue  # a line cut by a killed process
            self.step = row.get("step", self.step)
            if row.get("kind") == "perf" and "steps_per_s" in row:
                self.steps_per_s = row["steps_per_s"]
            if row.get("kind") == "eval" and row.get("progress") is not None:
                self.eval_progress = row["progress"]


class Progress:
    """The live table of a sweep's trials."""

    COLUMNS = ("trial", "state", "try", "steps", "steps/s", "eval progress")

    def __init__(self, sweep_dir: Path, sweep: Sweep, trials: list[SweepTrial], run_id: str):
        self.sweep_dir, self.sweep, self.trials, self.run_id = sweep_dir, sweep, trials, run_id
        self.tails = {t.name: MetricsTail(sweep_dir / t.name / "metrics.jsonl") for t in trials}
        self.final: dict[str, str] = {}
        """Trial name -> done / failed, once Ray has answered."""
        self.start = time.time()
        self.tty = sys.stdout.isatty()
        self.last_print = float("-inf")

    def state(self, trial: SweepTrial) -> tuple[str, str]:
        """(state, attempt) of one trial."""
        status = _read_json(self.sweep_dir / trial.name / STATUS_FILE) or {}
        attempt = str(status.get("attempt", "")) if status.get("run") == self.run_id else ""
        if trial.name in self.final:
            return self.final[trial.name], attempt
        if status.get("run") != self.run_id:
            return "pending", ""
        state = status.get("state", "pending")
        pid, here = status.get("pid"), status.get("host") == socket.gethostname()
        if state == "died" or (
            state != "done" and here and pid and not _pid_runs(pid, self.sweep_dir / trial.name)
        ):
            state = "retrying"  # its process is gone (killed, or its worker lost): Ray retries
        return state, attempt

    def table(self) -> str:
        """The table as text, with a one-line summary above it."""
        rows = []
        counts: dict[str, int] = {}
        for t in self.trials:
            tail = self.tails[t.name]
            tail.update()
            state, attempt = self.state(t)
            counts[state] = counts.get(state, 0) + 1
            step = "-" if tail.step is None else f"{tail.step}/{self.sweep.steps}"
            sps = "-" if tail.steps_per_s is None else f"{tail.steps_per_s:.0f}"
            prog = "-" if tail.eval_progress is None else f"{tail.eval_progress:.2f}"
            rows.append((t.name, state, attempt or "-", step, sps, prog))
        widths = [max(len(r[i]) for r in [self.COLUMNS, *rows]) for i in range(len(self.COLUMNS))]
        elapsed = time.time() - self.start
        head = ", ".join(f"{n} {s}" for s, n in counts.items())
        lines = [f"sweep {self.sweep_dir}: {len(self.trials)} trials, {head} ({elapsed:.0f} s)"]
        for r in [self.COLUMNS, *rows]:
            lines.append("  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip())
        return "\n".join(lines)

    def show(self, force: bool = False) -> None:
        """Redraw on a terminal; otherwise append the table at most every APPEND_EVERY_S."""
        now = time.time()
        if self.tty:
            print("\x1b[H\x1b[2J" + self.table(), flush=True)
        elif force or now - self.last_print >= APPEND_EVERY_S:
            print(self.table() + "\n", flush=True)
        else:
            return
        self.last_print = now

    def event(self, text: str) -> None:
        """One line about a trial finishing (not on a terminal, where the table shows it)."""
        if not self.tty:
            print(text, flush=True)


# -- running --------------------------------------------------------------------------------------
def detect_gpus() -> int:
    """NVIDIA GPUs visible to this process, without importing torch: CUDA_VISIBLE_DEVICES when
    set (its entries up to the first invalid one, as CUDA reads it), else /dev/nvidia<N>."""
    visible = os.environ.get("CUDA_VISIBLE_DEVICES")
    if visible is not None:
        count = 0
        for entry in visible.split(","):
            entry = entry.strip()
            if not entry or entry.startswith("-"):
                break
            count += 1
        return count
    return sum(1 for p in Path("/dev").glob("nvidia*") if re.fullmatch(r"nvidia\d+", p.name))


def start_ray(ray, address: str | None) -> bool:
    """Connect to `address`, or start a local Ray with the detected CPUs and GPUs (already
    connected, e.g. from Python: reuse it). Returns whether this call connected."""
    if ray.is_initialized():
        return False
    kwargs = {"include_dashboard": False, "log_to_driver": False, "configure_logging": False}
    try:
        if address:
            ray.init(address=address, **kwargs)
        else:
            cpus = (
                len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
            )
            ray.init(num_cpus=cpus, num_gpus=detect_gpus(), **kwargs)
    except (ConnectionError, ValueError, RuntimeError) as err:
        raise SweepError(f"cannot start or reach Ray ({address or 'local'}): {err}") from None
    return True


def run_sweep(
    ray,
    sweep_dir: Path,
    sweep: Sweep,
    trials: list[SweepTrial],
    todo: list[SweepTrial],
    with_drivers: bool,
    args: argparse.Namespace,
) -> list[str]:
    """Submit the unfinished trials (and the drivers' evaluation), show the live table until
    all have answered; returns the names of the trials that failed after their retries."""
    total = ray.cluster_resources()
    for key, need in (("CPU", args.cpus_per_trial), ("GPU", args.gpus_per_trial)):
        if need > total.get(key, 0):
            raise SweepError(
                f"each trial asks for {need} {key}(s) but the Ray cluster has {total.get(key, 0)}"
            )
    run_id = f"{time.strftime('%Y%m%d-%H%M%S')}-{os.getpid()}"
    device = device_flags(args.gpus_per_trial, args.cpus_per_trial)
    trial_task = ray.remote(run_trial)
    options = {
        "num_cpus": args.cpus_per_trial,
        "num_gpus": args.gpus_per_trial,
        "max_retries": args.max_retries,
        "retry_exceptions": True,
    }
    refs = {}
    for t in todo:
        ref = trial_task.options(name=t.name, **options).remote(
            str(sweep_dir), sweep.to_dict(), dataclasses.asdict(t), device, run_id, args.max_retries
        )
        refs[ref] = t.name
    if with_drivers:
        driver_task = ray.remote(run_drivers).options(
            name="drivers", num_cpus=1, max_retries=args.max_retries, retry_exceptions=True
        )
        refs[driver_task.remote(str(sweep_dir), sweep.to_dict())] = "drivers"
    progress = Progress(sweep_dir, sweep, trials, run_id)
    for t in trials:
        if t not in todo:
            progress.final[t.name] = "done"
    failed: list[str] = []
    pending = list(refs)
    try:
        progress.show(force=True)
        while pending:
            ready, pending = ray.wait(pending, num_returns=len(pending), timeout=args.refresh)
            for ref in ready:
                name = refs[ref]
                try:
                    info = ray.get(ref)
                    state = "done"
                    msg = f"{name}: done" + (
                        f" ({info['attempts']} attempt(s))" if "attempts" in info else ""
                    )
                except ray.exceptions.RayError as err:
                    state = "failed"
                    failed.append(name)
                    last = str(err).strip().splitlines()
                    msg = f"{name}: FAILED after {args.max_retries + 1} attempt(s): {last[-1]}"
                progress.final[name] = state
                progress.event(msg)
            progress.show(force=not pending)
    except KeyboardInterrupt:
        for ref in pending:
            with contextlib.suppress(Exception):
                ray.cancel(ref, force=True)  # the train subprocesses get SIGTERM: checkpoint
        print(f"\ninterrupted; continue with: python -m dreamer.sweep --resume {sweep_dir}")
        raise
    return failed


# -- the aggregate --------------------------------------------------------------------------------
def merge_evaluations(sweep_dir: Path, trials: list[SweepTrial]) -> dict[str, Any] | None:
    """Every trial's evaluation.json and drivers.json in one dreamer.evaluate layout (trials in
    grid order, then the drivers); None when nothing was evaluated."""
    docs = [(t, _read_json(sweep_dir / t.name / "evaluation.json")) for t in trials]
    drivers = _read_json(sweep_dir / "drivers.json")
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
    with contextlib.suppress(OSError), (run / "metrics.jsonl").open() as f:
        return any('"kind": "episode"' in line for line in f)
    return False


def draw_curves(sweep_dir: Path, trials: list[SweepTrial]) -> None:
    """DIR/curves.png with dreamer.analyze's learning curves: per variant the mean and min/max
    band over its seeds of the training episodes' progress (trials without episodes left out)."""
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


# -- command line ---------------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    """The command line of `python -m dreamer.sweep`."""
    p = argparse.ArgumentParser(
        prog="python -m dreamer.sweep",
        description=__doc__.split("\n\n")[0],
        epilog=__doc__.split("\n\n", 1)[1],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    g = p.add_argument_group("grid (defaults: --study's, else the ones shown)")
    g.add_argument("--study", choices=sorted(STUDIES), default=None, help="a study's grid")
    g.add_argument("--file", type=Path, default=None, help="TOML sweep file (flags override it)")
    g.add_argument("--agents", default=None, help=f"comma-separated, of {', '.join(AGENTS)}")
    g.add_argument("--seeds", default=None, help="e.g. 0-4 or 0,2,7 (default 0-4)")
    g.add_argument("--tracks", default=None, help="training tracks, comma-separated (training)")
    g.add_argument("--scenarios", default=None, help="training scenarios (single)")
    g.add_argument(
        "--axis", action="append", default=[], metavar="FLAG=V1,V2",
        help="sweep a dreamer.train flag, e.g. horizon=10,15 (repeatable)",
    )  # fmt: skip
    g.add_argument("--steps", type=int, default=None, help="physics steps per trial (2000000)")
    g.add_argument("--preset", default=None, help="dreamer.train preset (auto)")
    g.add_argument(
        "--train-args",
        default=None,
        help='fixed dreamer.train flags: "--num-envs 8" (one flag: --train-args=--compile)',
    )
    g.add_argument("--episodes", type=int, default=None, help="evaluation episodes (30)")
    g.add_argument("--max-episode-steps", type=int, default=None, help="evaluation (4000)")
    g.add_argument("--eval-tracks", default=None, help="(study's, else the training tracks)")
    g.add_argument("--eval-scenario", default=None, help="(study's, else the first scenario)")
    g.add_argument("--eval-seed", type=int, default=None, help="evaluation seed (0)")
    g.add_argument("--drivers", default=None, help="driver baselines, comma-separated, or none")
    r = p.add_argument_group("running")
    r.add_argument("--dir", type=Path, default=None, help="sweep directory (runs/sweep-<time>)")
    r.add_argument("--resume", type=Path, default=None, metavar="DIR", help="continue DIR")
    r.add_argument("--address", default=None, help="an existing Ray cluster (default: local)")
    r.add_argument("--cpus-per-trial", type=float, default=1.0, help="CPUs (= torch threads)")
    r.add_argument("--gpus-per-trial", type=float, default=0.0, help="GPU share, 0.25: 4 per GPU")
    r.add_argument("--max-retries", type=int, default=3, help="retries of a trial that died")
    r.add_argument("--refresh", type=float, default=5.0, help="seconds between table redraws")
    return p


def settings_from_args(args: argparse.Namespace) -> dict[str, Any]:
    """Raw settings: the sweep file's, then the flags given on the command line."""
    raw = load_sweep_file(args.file) if args.file else {}
    for key in GRID_KEYS:
        value = getattr(args, key, None)
        if key != "axes" and value is not None:
            raw[key] = value
    axes = dict(raw.get("axes", {}))
    for text in args.axis:
        name, values = parse_axis(text)
        axes[name] = values
    raw["axes"] = axes
    return raw


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point; returns the exit status (1: a trial failed)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        if args.max_retries < 0 or args.cpus_per_trial <= 0 or args.gpus_per_trial < 0:
            raise SweepError(
                "--max-retries and --gpus-per-trial must be >= 0, --cpus-per-trial > 0"
            )
        if args.refresh <= 0:
            raise SweepError(f"--refresh must be > 0, got {args.refresh}")
        if args.resume is not None:
            given = [k for k in GRID_KEYS if getattr(args, k, None) is not None]
            if given or args.axis or args.file or args.dir:
                flags = ["--" + k.replace("_", "-") for k in given] + ["--axis"] * bool(args.axis)
                flags += ["--file"] * bool(args.file) + ["--dir"] * bool(args.dir)
                raise SweepError(f"--resume takes the grid from sweep.json; drop {flags}")
            sweep_dir = args.resume.resolve()
            sweep, trials = read_sweep(sweep_dir)
        else:
            sweep = resolve(settings_from_args(args))
            trials = expand(sweep)
            sweep_dir = args.dir or Path("runs") / f"sweep-{time.strftime('%Y%m%d-%H%M%S')}"
            sweep_dir = sweep_dir.resolve()
            if (sweep_dir / "sweep.json").exists():
                raise SweepError(f"{sweep_dir} already holds a sweep: use --resume {sweep_dir}")
            check_tracks(sweep)
        device = device_flags(args.gpus_per_trial, args.cpus_per_trial)
        check_train_flags(sweep, trials, device)
        todo = [t for t in trials if not is_finished(sweep_dir, sweep, t)]
        with_drivers = bool(sweep.drivers) and not (sweep_dir / "drivers.json").exists()
        ray = import_ray() if todo or with_drivers else None
        if args.resume is None:
            write_sweep(sweep_dir, sweep, trials)
    except SweepError as err:
        parser.error(str(err))
    print(f"sweep {sweep_dir}: {len(trials)} trials, {len(trials) - len(todo)} finished")
    failed: list[str] = []
    if ray is None:
        print(f"all {len(trials)} trials finished: no trial to run; rebuilding the aggregate")
    else:
        try:
            started = start_ray(ray, args.address)
        except SweepError as err:
            parser.error(str(err))
        try:
            failed = run_sweep(ray, sweep_dir, sweep, trials, todo, with_drivers, args)
        except SweepError as err:
            parser.error(str(err))
        except KeyboardInterrupt:
            return 130
        finally:
            if started:
                ray.shutdown()
    finalize(sweep_dir, sweep, trials)
    if failed:
        print(f"{len(failed)} failed after {args.max_retries} retries: {', '.join(failed)}")
        print(f"fix the cause, then: python -m dreamer.sweep --resume {sweep_dir}")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
