"""`python -m dreamer.train`: collect with the vector env, learn the world model and behavior.

torch is imported only after the config is parsed so that OMP_WAIT_POLICY takes effect.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import sys
import threading
import time
from collections import deque
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from dreamer.config import (
    Config,
    parse_config,
)
from dreamer.errors import user_error
from dreamer.fileio import (
    OutputError,
    atomic_write,
)
from dreamer.prefetch import keep_freed_memory, prefetched
from dreamer.runfolder import (
    SELECT_SEED_OFFSET,
    Run,
    check_run,
    keep_models,
    kept_path,
    open_run,
)
from dreamer.runlock import RunLock
from racesim._cli import prog

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
"""Signals that stop training cleanly: Ctrl-C, and SIGTERM (timeouts, schedulers, sweeps)."""


class Stopped(KeyboardInterrupt):
    """Training stopped by a signal (`signum`: SIGINT for Ctrl-C, SIGTERM) or an interrupt.

    Raised out of `run_loop` after the final checkpoint, with `step`, `updates` and
    `checkpoint` (its path) set; `main` turns it into one line and exit status 128 + signum
    (130 for SIGINT, 143 for SIGTERM). A KeyboardInterrupt, so code that catches Ctrl-C
    catches it too.
    """

    def __init__(self, signum: int = signal.SIGINT) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = int(signum)
        self.step: int | None = None
        self.updates: int | None = None
        self.checkpoint: Path | None = None

    @property
    def exit_status(self) -> int:
        """The shell's convention for a process ended by the signal: 128 + its number."""
        return 128 + self.signum

    def what(self) -> str:
        """`Ctrl-C (SIGINT)` or `SIGTERM`."""
        name = signal.Signals(self.signum).name
        return "Ctrl-C (SIGINT)" if self.signum == signal.SIGINT else name


class StopSignals:
    """While installed, SIGINT and SIGTERM raise Stopped in the main thread, once; after
    `hold()` (the final checkpoint is being written, which a signal must not cut short) they
    are only recorded in `received`. `restore()` puts the previous handlers back. Outside the
    main thread, which alone can take signals, it changes nothing."""

    def __init__(self) -> None:
        self.received: int | None = None
        self.holding = False
        self.previous: dict[int, Any] = {}
        if threading.current_thread() is threading.main_thread():
            self.previous = {sig: signal.signal(sig, self._stop) for sig in STOP_SIGNALS}

    def _stop(self, signum: int, _frame: Any) -> None:
        first = self.received is None
        if first:
            self.received = signum
        if first and not self.holding:
            raise Stopped(signum)

    def hold(self) -> None:
        """From now on a signal is recorded, not raised."""
        self.holding = True

    def restore(self) -> None:
        """Put the handlers found at installation back."""
        for sig, handler in self.previous.items():
            signal.signal(sig, handler)
        self.previous = {}


def configure_threads(cfg: Config) -> None:
    """Apply the preset's measured threading choice; OMP_WAIT_POLICY must precede `import torch`."""
    if cfg.omp_passive and "torch" not in sys.modules:
        os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    keep_freed_memory()  # malloc reuses freed tensor memory (see dreamer/prefetch.py)
    import torch

    if cfg.resolved_threads() > 0:
        torch.set_num_threads(cfg.resolved_threads())


def first_frame(frame: Any) -> np.ndarray | None:
    """The env-0 RGB frame from a vector env's render() (array, batch of arrays, or tuple)."""
    if frame is None:
        return None
    if isinstance(frame, list | tuple):
        frame = frame[0]
    frame = np.asarray(frame)
    return frame[0] if frame.ndim == 4 else frame


class EpisodeBuilder:
    """Accumulates one env's steps in the replay layout (o_t, a_{t-1}, r_t, flags)."""

    def __init__(self, obs: dict[str, np.ndarray], keys: tuple[str, ...]) -> None:
        self.keys = keys
        self.data: dict[str, list] = {
            k: [] for k in (*keys, "action", "reward", "is_first", "is_terminal")
        }
        self.ret = 0.0
        self.add(obs, np.zeros(2, np.float32), 0.0, True, False)

    def add(self, obs, action, reward: float, first: bool, terminal: bool) -> None:
        """Append one step."""
        for k in self.keys:
            self.data[k].append(obs[k])
        self.data["action"].append(np.asarray(action, np.float32))
        self.data["reward"].append(np.float32(reward))
        self.data["is_first"].append(first)
        self.data["is_terminal"].append(terminal)
        self.ret += float(reward)

    def finish(self) -> dict[str, np.ndarray]:
        """The episode as stacked arrays."""
        return {k: np.stack(v) for k, v in self.data.items()}


def lap_time(info: dict[str, Any], i: int) -> float:
    """Best completed lap time of env `i` this episode (s), NaN before its first lap (racesim
    reports `best_lap_time` 0 until `laps` > 0)."""
    return float(info["best_lap_time"][i]) if info["laps"][i] > 0 else float("nan")


@contextmanager
def isolated_rng(device: str, seed: int) -> Iterator[None]:
    """Run the block on torch's random streams seeded with `seed`, then restore them.

    The evaluations sample (the PoE posterior) but must not move the training's streams: with
    them isolated, training is the same whatever the evaluation schedule, and an evaluation of
    the same parameters gives the same result.
    """
    import torch

    devices = [torch.device(device).index or 0] if torch.device(device).type == "cuda" else []
    with torch.random.fork_rng(devices=devices):
        torch.manual_seed(seed)
        yield


def evaluate(agent, env, episodes: int, video_frames: int) -> tuple[dict[str, float], list]:
    """Deterministic-policy episodes on `env` (1 env); returns mean metrics and video frames."""
    from dreamer.agent import to_env_action

    low, high = env.single_action_space.low, env.single_action_space.high
    keys = agent.wm.sensors
    results, frames = [], []
    for ep in range(episodes):
        obs, _ = env.reset()
        state, first, ret, done = None, np.ones(1, bool), 0.0, False
        info: dict[str, Any] = {}
        term = np.zeros(1, bool)
        while not done:
            if ep == 0 and len(frames) < video_frames:
                frame = first_frame(env.render())
                if frame is not None:
                    frames.append(frame)
            action, state = agent.policy({k: obs[k] for k in keys}, state, first, explore=False)
            obs, reward, term, trunc, info = env.step(to_env_action(action, low, high))
            ret += float(reward[0])
            first = np.zeros(1, bool)
            done = bool(term[0] or trunc[0])
        lap = lap_time(info, 0)
        results.append(
            {
                "return": ret,
                "progress": float(info.get("progress", [np.nan])[0]),
                "collision": float(term[0]),
                "lap_time": float(lap),
            }
        )
    mean = {
        k: float(np.nanmean([r[k] for r in results]))
        if not all(np.isnan(r[k]) for r in results)
        else float("nan")
        for k in results[0]
    }
    return mean, frames


def selection_poses(env) -> np.ndarray:
    """Start poses of the selection episodes: env i's ego at arc length i L / N of the lap
    (N = num_envs), heading along the centerline, the other cars at their scenario offsets.

    (num_envs, num_cars, 3) of (x, y, yaw) for `reset(options={"poses": ...})`.
    """
    track = env.track
    cars = env.car_states()[0]  # (num_cars, 5): the scenario's start, for the cars' offsets
    lap = track.length_m
    offsets = [
        ((track.progress(c[0], c[1]) - track.progress(cars[0, 0], cars[0, 1])) % 1.0) * lap
        for c in cars
    ]
    return np.array(
        [[track.pose_at(i * lap / env.num_envs + d) for d in offsets] for i in range(env.num_envs)],
        np.float64,
    )


def select_evaluate(agent, env, seed: int) -> dict[str, float]:
    """The best-model selection: one deterministic episode (the actor's mode, no exploration
    noise) per env of `env`, from starts spread evenly along the track (selection_poses), on
    the training track and scenario. Returns the mean, min and max progress (laps), the
    collision rate and the mean return. Played on isolated random streams seeded by `seed`
    (obstacles and the posterior's samples alike), so the same parameters score the same.
    """
    from dreamer.agent import to_env_action

    low, high = env.single_action_space.low, env.single_action_space.high
    n = env.num_envs
    with isolated_rng(str(agent.device), seed):
        env.reset(seed=seed)  # the scenario's start: where the other cars sit
        poses = selection_poses(env)
        options = {"poses": poses}
        obs, info = env.reset(seed=seed, options=options)
        state, first = None, np.ones(n, bool)
        live = np.ones(n, bool)
        progress, collided, returns = np.zeros(n), np.zeros(n), np.zeros(n)
        while live.any():
            obs_in = {k: obs[k] for k in agent.wm.sensors}
            action, state = agent.policy(obs_in, state, first, explore=False)
            obs, reward, term, trunc, info = env.step(to_env_action(action, low, high))
            first = np.zeros(n, bool)
            returns += np.where(live, reward, 0.0)
            done = live & (term | trunc)
            progress[done] = np.asarray(info["progress"])[done]
            collided[done] = term[done]
            live &= ~done
    return {
        "progress": float(progress.mean()),
        "progress_min": float(progress.min()),
        "progress_max": float(progress.max()),
        "collision": float(collided.mean()),
        "return": float(returns.mean()),
    }


def next_multiple(step: int, every: int) -> int:
    """The first multiple of `every` after `step` (`every` 0: never)."""
    return (step // every + 1) * every if every > 0 else 0


def last_multiple(step: int, every: int) -> int:
    """The last multiple of `every` at or before `step` (`every` 0: 0)."""
    return (step // every) * every if every > 0 else 0


def train(cfg: Config) -> dict[str, Any]:
    """Run training as configured; returns a summary (steps, updates, episodes, last metrics).
    A stop (Ctrl-C, SIGTERM) raises Stopped after the final checkpoint."""
    return run_loop(open_run(cfg))


def run_loop(run: Run, estimate: Any = None) -> dict[str, Any]:
    """Collect, train, evaluate, select and checkpoint until `cfg.steps` or the `cfg.minutes`
    budget; returns a summary. A stop (SIGINT, SIGTERM, or a KeyboardInterrupt raised inside)
    writes the final checkpoint and raises Stopped with where it stopped. `estimate` (a
    dreamer.forecast.Estimate) gives the progress bar its first estimate of where the run stops."""
    return TrainLoop(run, estimate).run()


class TrainLoop:
    """One run's training loop (`run_loop`): what lives across its iterations, and one method
    per phase of an iteration, in the order `run` calls them: `collect` (one env step, finished
    episodes into the replay), `train` (the updates that step made due), `report` (the train and
    perf rows, the bar), `periodic` (evaluation, selection, kept models, checkpoints)."""

    def __init__(self, run: Run, estimate: Any = None) -> None:
        from torch.utils.tensorboard import SummaryWriter

        from dreamer.agent import to_env_action
        from dreamer.forecast import BudgetBar, Forecast

        self.to_env_action = to_env_action  # imported with torch, once, not at every step
        # self.r: the opened run (runfolder.Run: its folder, envs, agent, replay and RNG)
        self.r, self.cfg, self.agent, self.replay = run, run.cfg, run.agent, run.replay
        cfg, logdir = run.cfg, run.logdir
        self.ckpt_path, self.best_path = logdir / "checkpoint.pt", logdir / "best.pt"
        self.step, self.last_train = run.step, run.last_train
        self.best_select, self.best_select_step = run.best_select, run.best_select_step
        self.last_select = run.last_select_step
        self.repeat = cfg.resolved_action_repeat()
        self.stride = cfg.num_envs * self.repeat  # physics steps per env step of the batch
        space = run.env.single_action_space
        self.low, self.high = space.low, space.high
        # A resumed run hides the tensorboard events of the rewound steps (purge_step).
        purge = self.step + 1 if run.resumed else None
        self.writer = SummaryWriter(str(logdir / "tb"), purge_step=purge)
        self.metrics_file = (logdir / "metrics.jsonl").open("a")
        self.start_time, self.start_step = time.time(), self.step
        self.start_updates = self.agent.updates
        self.recent: deque = deque(maxlen=20)
        self.best_progress, self.train_metrics = float("-inf"), []
        self.next_log, self.next_eval = self.step + cfg.log_every, self.step + cfg.eval_every
        # Selections, checkpoints and kept models fall on multiples of their period, also
        # after a resume (a kept model's budget is a selection's step).
        self.next_ckpt = next_multiple(self.step, cfg.checkpoint_every)
        self.next_select = next_multiple(self.step, cfg.select_every)
        self.next_keep = next_multiple(self.step, cfg.keep_every)
        # The bar counts to the step where the run is expected to stop (the step budget or the
        # minutes budget, whichever comes first) and shows the time left until then.
        self.forecast = Forecast(estimate, cfg.steps, cfg.minutes, self.start_time)
        self.bar = BudgetBar(
            self.forecast,
            total=cfg.steps,
            initial=self.step,
            unit="step",
            dynamic_ncols=True,
            mininterval=1.0,
            desc=f"{cfg.agent}/{cfg.preset}",
        )

    def log(self, kind: str, scalars: dict[str, float]) -> None:
        """One `metrics.jsonl` row (and its TensorBoard scalars) at the current step."""
        for k, v in scalars.items():
            self.writer.add_scalar(f"{kind}/{k}", v, self.step)
        row = {
            "kind": kind,
            "step": self.step,
            "updates": self.agent.updates,
            "time_s": round(time.time() - self.start_time, 3),
            **scalars,
        }
        try:
            self.metrics_file.write(json.dumps(row) + "\n")
            self.metrics_file.flush()
        except OSError as err:
            raise OutputError(
                err.errno, f"cannot write metrics {self.metrics_file.name}: {err.strerror or err}"
            ) from err

    def checkpoint(self) -> None:
        """`checkpoint.pt`: the model, its optimizers and everything a resume continues from."""
        from dreamer.checkpoint import save_checkpoint

        save_checkpoint(
            self.ckpt_path,
            self.agent,
            {
                "step": self.step,
                "last_train": self.last_train,
                "episodes": self.replay.stored,
                "np_rng": json.dumps(self.r.rng.bit_generator.state),
                "best_select": self.best_select,
                "best_select_step": self.best_select_step,
                "last_select_step": self.last_select,
            },
        )

    def select(self) -> None:
        """One selection evaluation; best.pt follows its maximum."""
        scalars = select_evaluate(self.agent, self.r.select_env, self.cfg.seed + SELECT_SEED_OFFSET)
        improved = scalars["progress"] > self.best_select
        if improved:
            self.best_select, self.best_select_step = scalars["progress"], self.step
        self.last_select = self.step
        best = {"best_progress": self.best_select, "best_step": self.best_select_step}
        self.log("select", {**scalars, **best})
        # The record and the model it names are written together: checkpoint.pt first, then
        # best.pt as its copy (open_run repairs a kill in between).
        self.checkpoint()
        if improved:
            ckpt = self.ckpt_path
            atomic_write(self.best_path, lambda tmp: shutil.copyfile(ckpt, tmp), "best model")

    def sample_batch(self) -> dict:
        """One replay sample as host tensors (prefetched: drawn during the previous update)."""
        cfg = self.cfg
        return self.agent.host_tensors(
            self.replay.sample(cfg.batch_size, cfg.batch_length, self.r.rng)
        )

    def make_up_after_resume(self) -> None:
        """A stop inside the step that crossed a selection's or a kept model's budget, before
        that selection or those copies, is made up now, on the model of that step."""
        cfg, step = self.cfg, self.step
        sel, kept = last_multiple(step, cfg.select_every), last_multiple(step, cfg.keep_every)
        if cfg.select_every > 0 and step - sel < self.stride and self.last_select < sel:
            self.select()
        missing = not kept_path(self.r.logdir, "checkpoint", kept).exists()
        if cfg.keep_every > 0 and 0 < kept and step - kept < self.stride and missing:
            keep_models(self.r.logdir, kept)

    def reset_envs(self) -> None:
        """The batch's first observations and an episode builder per env."""
        cfg, keys = self.cfg, self.r.sensors
        self.obs, _ = self.r.env.reset(seed=cfg.seed + self.step)
        self.builders = [
            EpisodeBuilder({k: self.obs[k][i] for k in keys}, keys) for i in range(cfg.num_envs)
        ]
        self.is_first = np.ones(cfg.num_envs, bool)
        self.pending_reset = np.zeros(cfg.num_envs, bool)
        self.policy_state = None

    def collect(self) -> None:
        """One env step of the batch (random actions in the prefill, else the exploring
        policy); each finished episode goes to the replay and logs an `episode` row."""
        cfg, agent, keys = self.cfg, self.agent, self.r.sensors
        if self.step < cfg.prefill:
            action = self.r.rng.uniform(-1.0, 1.0, (cfg.num_envs, 2)).astype(np.float32)
        else:
            action, self.policy_state = agent.policy(
                {k: self.obs[k] for k in agent.wm.sensors},
                self.policy_state,
                self.is_first,
                explore=True,
            )
        env_action = self.to_env_action(action, self.low, self.high)
        self.obs, reward, term, trunc, info = self.r.env.step(env_action)
        self.step += self.stride
        self.bar.update(self.stride)
        for i in range(cfg.num_envs):
            o = {k: self.obs[k][i] for k in keys}
            if self.pending_reset[i]:  # NEXT_STEP autoreset: this is the new episode's first obs
                self.builders[i] = EpisodeBuilder(o, keys)
                self.is_first[i] = True
                continue
            self.is_first[i] = False
            builder = self.builders[i]
            builder.add(o, action[i], float(reward[i]), False, bool(term[i]))
            if term[i] or trunc[i]:
                self.replay.add(builder.finish())
                progress = float(info["progress"][i]) if "progress" in info else float("nan")
                stats = {
                    "return": builder.ret,
                    "progress": progress,
                    "collision": float(term[i]),
                    "length": float(len(builder.data["reward"]) * self.repeat),
                }
                lap_s = lap_time(info, i)
                if np.isfinite(lap_s):
                    stats["lap_time"] = lap_s
                self.log("episode", stats)
                self.recent.append(stats)
                self.best_progress = max(self.best_progress, progress)
        self.pending_reset = term | trunc

    def train(self) -> None:
        """The updates due: none in the prefill, the pretrain once after it, then
        `train_steps` updates per `train_every` physics steps collected."""
        cfg, agent = self.cfg, self.agent
        updates_before = agent.updates
        if self.step < cfg.prefill or not self.replay.episodes:
            self.last_train = self.step  # no catch-up for the prefill phase
        elif agent.updates == 0 and cfg.pretrain > 0:  # Dreamer v1: pretrain after prefill
            for batch in prefetched(self.sample_batch, cfg.pretrain, cfg.prefetch):
                self.train_metrics.append(agent.train_step(batch))
            self.last_train = self.step
        while self.step - self.last_train >= cfg.train_every:
            for batch in prefetched(self.sample_batch, cfg.train_steps, cfg.prefetch):
                self.train_metrics.append(agent.train_step(batch))
            self.last_train += cfg.train_every
        if agent.updates > updates_before:
            self.forecast.trained(self.step, time.time())

    def report(self) -> None:
        """Every `log_every` steps: the mean of the updates' metrics, the speed, the bar."""
        if self.step < self.next_log:
            return
        self.next_log += self.cfg.log_every
        if self.train_metrics:
            names = self.train_metrics[0]
            self.log(
                "train", {k: float(np.mean([m[k] for m in self.train_metrics])) for k in names}
            )
            self.train_metrics = []
        elapsed = max(time.time() - self.start_time, 1e-9)
        perf = {
            "steps_per_s": (self.step - self.start_step) / elapsed,
            "updates_per_s": (self.agent.updates - self.start_updates) / elapsed,
        }
        self.log("perf", perf)
        if self.recent:
            recent = self.recent
            self.bar.set_postfix(
                ret=f"{np.mean([r['return'] for r in recent]):.1f}",
                prog=f"{np.mean([r['progress'] for r in recent]):.2f}",
                best=f"{self.best_progress:.2f}",
                crash=f"{np.mean([r['collision'] for r in recent]):.0%}",
                ups=f"{perf['updates_per_s']:.2f}",
                refresh=False,
            )

    def periodic(self) -> None:
        """What falls due at this step: an evaluation (and its video), a selection, the kept
        models of a budget, a checkpoint."""
        cfg, step = self.cfg, self.step
        if cfg.eval_every > 0 and step >= self.next_eval:
            self.next_eval += cfg.eval_every
            with isolated_rng(self.r.device, cfg.seed + 10_000 + step):
                scalars, frames = evaluate(
                    self.agent, self.r.eval_env, cfg.eval_episodes, cfg.video_frames
                )
            self.log("eval", scalars)
            if frames:
                write_video(self.r.logdir / "videos" / f"eval_{step:09d}.gif", frames)
        if cfg.select_every > 0 and step >= self.next_select:
            self.next_select = next_multiple(step, cfg.select_every)
            self.select()
        if cfg.keep_every > 0 and step >= self.next_keep:
            budget, self.next_keep = self.next_keep, next_multiple(step, cfg.keep_every)
            self.checkpoint()
            keep_models(self.r.logdir, budget)
        if step >= self.next_ckpt:
            self.next_ckpt = next_multiple(step, cfg.checkpoint_every)
            self.checkpoint()

    def run(self) -> dict[str, Any]:
        """Iterate until a budget ends or a stop arrives; the final checkpoint either way."""
        cfg = self.cfg
        if self.r.resumed:
            self.log("resume", self.r.resumed)
            self.make_up_after_resume()
        self.reset_envs()
        deadline = self.start_time + cfg.minutes * 60.0 if cfg.minutes > 0 else float("inf")
        stopped: Stopped | None = None
        signals = StopSignals()  # SIGTERM and Ctrl-C unwind to the final checkpoint below
        try:
            while self.step < cfg.steps and time.time() < deadline:
                self.collect()
                self.train()
                self.report()
                self.periodic()
        except KeyboardInterrupt as err:  # a stop: Stopped from the signals, or Ctrl-C elsewhere
            stopped = err if isinstance(err, Stopped) else Stopped(signal.SIGINT)
        finally:
            signals.hold()  # the final checkpoint is written whatever arrives meanwhile
            try:
                try:
                    self.checkpoint()
                finally:
                    self.bar.close()
                    self.writer.close()
                    self.metrics_file.close()
                    self.r.close()  # the envs, then the run folder's lock
            finally:
                signals.restore()
        if stopped is None and signals.received is not None:  # arrived during the last checkpoint
            stopped = Stopped(signals.received)
        if stopped is not None:
            stopped.step, stopped.updates = self.step, self.agent.updates
            stopped.checkpoint = self.ckpt_path
            raise stopped
        return {
            "step": self.step,
            "updates": self.agent.updates,
            "episodes": self.replay.stored,
            "recent": list(self.recent),
            "best_progress": self.best_progress,
            "best_select_progress": self.best_select,
            "best_select_step": self.best_select_step,
        }


def write_video(path: Path, frames: list[np.ndarray], fps: int = 25) -> None:
    """Write frames as an animated GIF (dreamer.fileio.atomic_write: no temp file survives)."""
    import imageio.v3 as iio

    video = np.stack(frames).astype(np.uint8)
    atomic_write(
        path,
        lambda tmp: iio.imwrite(tmp, video, extension=".gif", duration=1000 / fps, loop=0),
        "evaluation video",
    )


MAKE_TRAIN_ENV = "RACESIM_MAKE_TRAIN"
"""Set by the Makefile's `train` target: the resume command is then `make train ARGS=...`."""


def resume_command(logdir: str) -> str:
    """The command that continues the run in `logdir`: its config.json holds every other
    option (a resume may still change the RESUME_MUTABLE ones, --steps, --minutes, ...).
    Spelled as the run was started: `make train ARGS="..."`, `dreamer-train` or
    `python -m dreamer.train`."""
    import shlex

    args = f"--logdir {shlex.quote(str(logdir))} --resume"
    if os.environ.get(MAKE_TRAIN_ENV):
        quoted = f'"{args}"' if not any(c in args for c in '"$`\\') else shlex.quote(args)
        return f"make train ARGS={quoted}"
    return f"{prog('dreamer.train', 'dreamer-train')} {args}"


def stop_message(
    why: str,
    logdir: str,
    step: int | None = None,
    steps: int = 0,
    updates: int = 0,
    saved: Path | None = None,
    resuming: bool = False,
) -> str:
    """The one line a stopped run ends with: where it stopped, what was saved, how to go on
    (`step` None: stopped while setting up, before the loop, so nothing was trained)."""
    if step is None and resuming:
        return (
            f"stopped by {why} before training resumed; nothing was trained; resume with: "
            f"{resume_command(logdir)}"
        )
    if step is None:
        return f"stopped by {why} before training started; nothing was trained; start again"
    return (
        f"stopped by {why} at step {step:,} of {steps:,} ({updates:,} updates); saved {saved}; "
        f"resume with: {resume_command(logdir)}"
    )


def main(argv: list[str] | None = None) -> None:
    """Command-line entry point: a bad option, a refused resume, a damaged or missing run file
    ends with `error: ...` naming it (exit status 2) before anything is written. A stop
    (Ctrl-C, SIGTERM) writes the final checkpoint and ends with one line saying where it
    stopped, what was saved and the command that resumes; exit status 130 for SIGINT, 143 for
    SIGTERM (128 + the signal's number). The --minutes budget ends with the same line, status 0.
    """
    signals = StopSignals()  # a stop while setting up ends with the line too, not a traceback
    logdir, resuming = Config.logdir, False
    try:
        try:
            cfg = parse_config(argv)
            logdir, resuming = cfg.logdir, cfg.resume
            check_run(cfg)  # in a second, before torch
            lock = RunLock.acquire(cfg.logdir)  # a second trainer on the folder stops here
            try:
                configure_threads(cfg)
                run = open_run(cfg, lock)
            except BaseException:
                lock.abandon()  # nothing written: leave no trace (a no-op if open_run did)
                raise
        except Exception as err:
            if (message := user_error(err)) is None:
                raise
            print(f"python -m dreamer.train: error: {message}", file=sys.stderr)
            raise SystemExit(2) from None
        from dreamer.forecast import measure

        obs_space = run.env.single_observation_space
        repeat = cfg.resolved_action_repeat()
        pretrained = run.agent.updates > 0
        estimate = measure(cfg, run.device, obs_space, run.step, repeat, pretrained=pretrained)
        print(estimate.describe(), flush=True)
        try:
            summary = run_loop(run, estimate)
        except Exception as err:  # a full disk, a vanished folder, no memory left: one line
            if (message := user_error(err)) is None or isinstance(err, ValueError):
                raise
            print(f"python -m dreamer.train: error: {message}", file=sys.stderr)
            raise SystemExit(1) from None
    except KeyboardInterrupt as err:  # Stopped, or Ctrl-C before the handlers were in place
        signals.hold()  # a further Ctrl-C must not cut the line short with a traceback
        stop = err if isinstance(err, Stopped) else Stopped(signal.SIGINT)
        if stop.step is None:
            line = stop_message(stop.what(), logdir, resuming=resuming)
        else:
            line = stop_message(
                stop.what(), logdir, stop.step, cfg.steps, stop.updates or 0, stop.checkpoint
            )
        print(line, file=sys.stderr, flush=True)
        raise SystemExit(stop.exit_status) from None
    finally:
        signals.restore()
    if summary["step"] < cfg.steps:  # the --minutes budget ended it
        why = f"the {cfg.minutes:g} min budget (--minutes)"
        saved = Path(cfg.logdir) / "checkpoint.pt"
        line = stop_message(why, logdir, summary["step"], cfg.steps, summary["updates"], saved)
        print(line, file=sys.stderr, flush=True)
    print(json_line({k: v for k, v in summary.items() if k != "recent"}))


def json_line(values: dict[str, Any]) -> str:
    """`values` as one line of strict JSON: a non-finite number (no episode or selection yet:
    -inf) is null."""

    def clean(v: Any) -> Any:
        if isinstance(v, float) and not np.isfinite(v):
            return None
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items()}
        if isinstance(v, list | tuple):
            return [clean(x) for x in v]
        return v

    return json.dumps(clean(values), allow_nan=False)


if __name__ == "__main__":
    main()
