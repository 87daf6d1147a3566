"""The run folder's lifecycle: what a run directory holds and how a run is opened, new or
resumed (its lock, the checks before anything is written, the checkpoint, replay and
best-model record loaded, the metrics rewound to the checkpoint, a best.pt left by a kill
repaired), and the models it keeps at each budget. `dreamer.train` opens a run here and steps
it in `run_loop`.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dreamer.config import (
    Config,
    load_config,
    needed_sensors,
    resume_conflicts,
    run_files,
)
from dreamer.fileio import (
    atomic_write,
    atomic_write_text,
    check_archive,
    check_folder,
    read_capped,
    read_jsonl,
    reading,
    regular_file,
)
from dreamer.runlock import RunLock

SELECT_SEED_OFFSET = 20_000
"""The selection env's seed is the run's plus this (the side evaluation's is plus 10,000)."""


KEPT_DIR = "kept"
"""Where a run keeps its models at the `keep_every` budgets."""


def kept_path(logdir: Path, which: str, budget: int) -> Path:
    """`kept/<which>_<budget>.pt` of a run: `which` is checkpoint or best."""
    return Path(logdir) / KEPT_DIR / f"{which}_{budget:09d}.pt"


def keep_models(logdir: Path, budget: int, missing_only: bool = False) -> None:
    """Copy checkpoint.pt and best.pt (where it exists) to their kept names for `budget`."""
    for which, src in (("checkpoint", "checkpoint.pt"), ("best", "best.pt")):
        source, dest = Path(logdir) / src, kept_path(logdir, which, budget)
        if not source.exists() or (missing_only and dest.exists()):
            continue
        dest.parent.mkdir(exist_ok=True)
        atomic_write(dest, lambda tmp, source=source: shutil.copyfile(source, tmp), "kept model")


REWOUND_FILE = "metrics.rewound.jsonl"
"""Where a resume moves the metrics rows logged after the checkpoint it continues from."""


def rewind_metrics(logdir: Path, step: int) -> int:
    """Make metrics.jsonl continue from the checkpoint at `step`: the rows logged after it (a
    run killed between checkpoints) are moved to metrics.rewound.jsonl, each marked with
    `rewound_at`, and a torn last line is dropped (with a warning); returns the rows moved.

    The resumed run then logs those steps again, so metrics.jsonl never holds duplicated or
    out-of-order rows. Both files are rewritten atomically.
    """
    path = logdir / "metrics.jsonl"
    if not path.exists():
        return 0
    rows = read_jsonl(path, skip_bad=True)
    keep = [r for r in rows if r.get("step", 0) <= step]
    moved = [{**r, "rewound_at": step} for r in rows if r.get("step", 0) > step]
    if moved:
        rewound = logdir / REWOUND_FILE
        old = read_capped(rewound, "JSON-lines file").decode() if rewound.exists() else ""
        text = "".join(json.dumps(r) + "\n" for r in moved)
        atomic_write_text(logdir / REWOUND_FILE, old + text, "rewound metrics")
    atomic_write_text(path, "".join(json.dumps(r) + "\n" for r in keep), "metrics")
    return len(moved)


@dataclass
class Run:
    """A run opened by `open_run`: everything checked and loaded, ready to step."""

    cfg: Config
    logdir: Path
    device: str
    env: Any
    agent: Any
    replay: Any
    rng: np.random.Generator
    sensors: tuple[str, ...]
    step: int = 0
    last_train: int = 0
    best_select: float = float("-inf")
    best_select_step: int = -1
    last_select_step: int = -1
    resumed: dict[str, Any] = field(default_factory=dict)
    eval_env: Any = None
    """The side evaluation's env on eval_track (None with eval_every 0)."""
    select_env: Any = None
    """The best-model selection's env: select_episodes envs on the training track."""
    lock: Any = None
    """The run folder's RunLock, held while the run is open."""

    def close(self) -> None:
        """Close the envs and release the run folder's lock (run_loop does it when it ends)."""
        for env in (self.env, self.eval_env, self.select_env):
            if env is not None:
                env.close()
        if self.lock is not None:
            self.lock.release()


def _checked_resume(cfg: Config, logdir: Path) -> bool:
    """Whether `cfg` continues a run in `logdir`; raises ValueError, before anything is
    written, when a new run would mix with a stored one or a resume would change it."""
    saved = [p for p in run_files(logdir) if p.name != "config.json"]
    if not cfg.resume:
        if saved:
            raise ValueError(
                f"logdir {logdir} already holds a run ({saved[0].name}...); pass --resume to "
                "continue it or pick another --logdir"
            )
        return False
    stored_path = logdir / "config.json"
    if not stored_path.exists():
        if saved:
            raise ValueError(
                f"--resume: {logdir} holds a run ({saved[0].name}...) but no config.json, so "
                "its options are unknown"
            )
        return False  # nothing to continue: the run starts here
    conflicts = resume_conflicts(load_config(stored_path), dataclasses.asdict(cfg))
    if conflicts:
        raise ValueError(
            f"--resume: the run in {logdir} was configured differently: {'; '.join(conflicts)}"
        )
    return bool(saved)


def check_run(cfg: Config) -> None:
    """The checks of a run that need nothing loaded (`open_run` runs them first; the command
    line before torch is imported, so they fail in a second): the options' ranges, a budget
    that would train nothing (a prefill or a single collection step covering it), and a logdir
    that cannot be a folder. Raises ValueError or OSError naming the option."""
    cfg.validate()
    if cfg.train_steps > 0 and cfg.prefill >= cfg.steps:
        raise ValueError(
            f"prefill (--prefill) {cfg.prefill} covers every one of the run's {cfg.steps} steps "
            "(--steps): it would end before its first update; lower --prefill below --steps "
            "(or pass --train-steps 0 to only collect)"
        )
    stride = cfg.num_envs * cfg.resolved_action_repeat()
    if stride >= cfg.steps:
        raise ValueError(
            f"one collection step of {cfg.num_envs} envs (--num-envs) x action repeat "
            f"{cfg.resolved_action_repeat()} is {stride:,} physics steps, not below the run's "
            f"{cfg.steps:,} (--steps): it would end after one step, before any update; use "
            "fewer envs or more steps"
        )
    check_folder(cfg.logdir, "logdir")


def open_run(cfg: Config, lock: RunLock | None = None) -> Run:
    """Take the run directory's lock (dreamer.runlock: one process per run folder), check the
    configuration and the directory, build the env and agent, load a resumed run (checkpoint,
    replay, best-model record), and only then write: config.json, the rewound metrics, a best.pt
    left behind by a kill. Raises ValueError (UnreadableFileError for a damaged file, naming it)
    or OSError (RunLockedError while another process holds the folder) with nothing written
    when a check fails. The returned run holds the lock until `run_loop` ends (or `run.close()`);
    `lock`: the logdir's lock, already taken (the command line takes it before torch loads).
    """
    check_run(cfg)
    lock = lock or RunLock.acquire(cfg.logdir)
    try:
        run = _open_locked(cfg)
    except BaseException:
        lock.abandon()
        raise
    run.lock = lock
    return run


def _open_locked(cfg: Config) -> Run:
    """`open_run`'s work once the lock is held."""
    logdir = Path(cfg.logdir)
    resuming = _checked_resume(cfg, logdir)
    ckpt_path, best_path = logdir / "checkpoint.pt", logdir / "best.pt"
    if resuming and ckpt_path.exists():
        check_archive(ckpt_path, "checkpoint")  # fails fast, before torch is even imported
    import racesim  # the tracks load once here (a bad name or file fails before torch), shared

    tracks = {name: racesim.Track.load(name) for name in (cfg.track, cfg.eval_track) if name}
    import torch

    from dreamer.agent import Agent
    from dreamer.checkpoint import load_checkpoint
    from dreamer.compute import resolve_device
    from dreamer.envs import make_env
    from dreamer.replay import Replay

    device = resolve_device(cfg.device)
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    sensors = needed_sensors(cfg)
    agent = Agent(cfg, device)
    run = Run(cfg, logdir, device, None, agent, None, rng, sensors)
    extra: dict[str, Any] = {}
    if resuming and ckpt_path.exists():
        with reading(ckpt_path, "checkpoint"):
            extra = load_checkpoint(ckpt_path, agent)
            run.step = int(extra["step"])
        if cfg.steps < run.step:
            raise ValueError(
                f"--resume: the run in {logdir} is at step {run.step:,}, past --steps "
                f"{cfg.steps:,}: nothing would be trained; pass --steps above {run.step} to "
                "train on"
            )
        with reading(ckpt_path, "checkpoint"):
            run.last_train = int(extra["last_train"])
            rng.bit_generator.state = json.loads(extra["np_rng"])
        run.best_select = float(extra.get("best_select", float("-inf")))
        run.best_select_step = int(extra.get("best_select_step", -1))
        run.last_select_step = int(extra.get("last_select_step", -1))
    replay_dir = logdir / "replay"
    if resuming and replay_dir.is_dir():
        replay = Replay(replay_dir, capacity=cfg.replay_capacity or None)
        replay.load(keys=(*sensors, "action", "reward", "is_first", "is_terminal"))
    else:
        replay = None
    # Last of the checks, the slowest: every env the run will use, so none fails mid-run.
    repeat = cfg.resolved_action_repeat()
    reward = cfg.reward_overrides()  # the scenario's reward, with the terms set explicitly
    try:
        run.env = make_env(
            cfg.num_envs,
            tracks[cfg.track],
            cfg.scenario,
            sensors,
            repeat,
            cfg.max_episode_steps,
            cfg.seed,
            reward,
            cfg.vehicle_model,
        )
        if cfg.eval_every > 0:
            run.eval_env = make_env(
                1,
                tracks[cfg.eval_track or cfg.track],
                cfg.scenario,
                sensors,
                repeat,
                cfg.eval_max_episode_steps,
                cfg.seed + 10_000,
                reward,
                cfg.vehicle_model,
            )
        if cfg.select_every > 0:  # the training track and scenario, never eval_track
            run.select_env = make_env(
                cfg.select_episodes,
                tracks[cfg.track],
                cfg.scenario,
                sensors,
                repeat,
                cfg.eval_max_episode_steps,
                cfg.seed + SELECT_SEED_OFFSET,
                reward,
                cfg.vehicle_model,
            )
    except BaseException:
        for built in (run.env, run.eval_env, run.select_env):
            if built is not None:
                built.close()
        raise
    # The checks passed: from here on the run directory is written.
    if replay is None:
        replay = Replay(replay_dir, capacity=cfg.replay_capacity or None)
    run.replay = replay
    atomic_write_text(logdir / "config.json", cfg.to_json(), "run config")
    # What the simulator was actually configured with (its scenario preset, the reward terms
    # in effect), next to the options that chose it.
    options = json.dumps(run.env.options, indent=2, sort_keys=True)
    atomic_write_text(logdir / "env.json", options, "env options")
    if resuming:
        best_repaired = _repair_best(run, ckpt_path, best_path)
        run.resumed = {
            "checkpoint_episodes": float(extra.get("episodes", 0)),
            "episodes_on_disk": float(run.replay.stored),
            "skipped_episodes": float(len(run.replay.skipped)),
            "rewound_rows": float(rewind_metrics(logdir, run.step)),
            "best_repaired": float(best_repaired),
        }
    return run


def _repair_best(run: Run, ckpt_path: Path, best_path: Path) -> bool:
    """Make best.pt the checkpoint the record names after a kill; returns whether it changed.

    A new best writes checkpoint.pt (recording it) and then copies it to best.pt, so a kill in
    between leaves best.pt one selection behind: copy again. A best.pt that is gone or damaged
    while an older best is recorded cannot be rebuilt: the record is reset with a warning, so
    the next selection writes a new best.pt.
    """
    import torch

    if run.best_select_step < 0:
        return False
    try:
        with reading(best_path, "best model"):
            best = torch.load(
                regular_file(best_path, "best model"), map_location="cpu", weights_only=True
            )
            problem = f"it is the model of step {int(best['step'])}"
            if int(best["step"]) == run.best_select_step:
                return False
    except (OSError, ValueError) as err:
        problem = str(err)
    if run.best_select_step == run.step:  # the checkpoint is the best model itself
        atomic_write(best_path, lambda tmp: shutil.copyfile(ckpt_path, tmp), "best model")
        return True
    warnings.warn(
        f"{best_path} is not the best model the checkpoint records (step "
        f"{run.best_select_step}): {problem}; the best-model record starts again",
        stacklevel=2,
    )
    run.best_select, run.best_select_step = float("-inf"), -1
    return False
