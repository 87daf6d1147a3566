"""`python -m dreamer.train`: collect with the vector env, learn the world model and behavior.

torch is imported only after the config is parsed so that OMP_WAIT_POLICY takes effect.
"""

from __future__ import annotations

import json
import os
import signal
import sys
import threading
import time
from collections import deque
from pathlib import Path
from typing import Any

import numpy as np

from dreamer.config import DECODED_TARGETS, ENCODED_SENSORS, Config, parse_config
from dreamer.fileio import atomic_write_text
from dreamer.prefetch import keep_freed_memory, prefetched


def configure_threads(cfg: Config) -> None:
    """Apply the preset's measured threading choice; OMP_WAIT_POLICY must precede `import torch`."""
    if cfg.omp_passive and "torch" not in sys.modules:
        os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    keep_freed_memory()  # malloc reuses freed tensor memory (see dreamer/prefetch.py)
    import torch

    if cfg.resolved_threads() > 0:
        torch.set_num_threads(cfg.resolved_threads())


def resolve_device(name: str) -> str:
    """`auto` -> cuda when available, else cpu."""
    import torch

    if name == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    if name == "cuda" and not torch.cuda.is_available():
        raise ValueError("device 'cuda' requested but torch.cuda.is_available() is False")
    return name


def needed_sensors(cfg: Config) -> tuple[str, ...]:
    """Observation keys the agent encodes or decodes."""
    keys = ENCODED_SENSORS[cfg.agent] + DECODED_TARGETS[cfg.agent]
    return tuple(dict.fromkeys(keys))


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
    """Best completed lap time of env `i` this episode (s), NaN before its first lap.

    racesim reports `laps` and `best_lap_time` (0 until a lap is completed); the fake env
    reports `lap_time` (NaN until then).
    """
    if "laps" in info and "best_lap_time" in info:
        return float(info["best_lap_time"][i]) if info["laps"][i] > 0 else float("nan")
    if "lap_time" in info:
        return float(info["lap_time"][i])
    return float("nan")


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


def train(cfg: Config) -> dict[str, Any]:
    """Run training as configured; returns a summary (steps, updates, episodes, last metrics)."""
    import torch
    from torch.utils.tensorboard import SummaryWriter
    from tqdm import tqdm

    from dreamer.agent import Agent, load_checkpoint, save_checkpoint, to_env_action
    from dreamer.envs import make_env
    from dreamer.replay import Replay

    logdir = Path(cfg.logdir)
    logdir.mkdir(parents=True, exist_ok=True)
    ckpt_path = logdir / "checkpoint.pt"
    if not cfg.resume and (ckpt_path.exists() or any((logdir / "replay").glob("*.npz"))):
        raise ValueError(f"logdir {logdir} already holds a run; pass --resume or pick another")
    device = resolve_device(cfg.device)
    atomic_write_text(logdir / "config.json", cfg.to_json())
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    repeat = cfg.resolved_action_repeat()
    sensors = needed_sensors(cfg)
    env = make_env(
        cfg.env,
        cfg.num_envs,
        cfg.track,
        cfg.scenario,
        sensors,
        repeat,
        cfg.max_episode_steps,
        cfg.seed,
    )
    low, high = env.single_action_space.low, env.single_action_space.high
    agent = Agent(cfg, device)
    replay = Replay(logdir / "replay", capacity=cfg.replay_capacity or None)
    step, last_train, episodes = 0, 0, 0
    if cfg.resume and ckpt_path.exists():
        extra = load_checkpoint(ckpt_path, agent)
        step, last_train = int(extra["step"]), int(extra["last_train"])
        episodes = int(extra["episodes"])
        rng.bit_generator.state = json.loads(extra["np_rng"])
    if cfg.resume:
        replay.load()
    writer = SummaryWriter(str(logdir / "tb"))
    metrics_file = (logdir / "metrics.jsonl").open("a")
    start_time, start_step, start_updates = time.time(), step, agent.updates
    eval_env = None

    def log(kind: str, scalars: dict[str, float]) -> None:
        for k, v in scalars.items():
            writer.add_scalar(f"{kind}/{k}", v, step)
        row = {
            "kind": kind,
            "step": step,
            "updates": agent.updates,
            "time_s": round(time.time() - start_time, 3),
            **scalars,
        }
        metrics_file.write(json.dumps(row) + "\n")
        metrics_file.flush()

    def checkpoint() -> None:
        save_checkpoint(
            ckpt_path,
            agent,
            {
                "step": step,
                "last_train": last_train,
                "episodes": episodes,
                "np_rng": json.dumps(rng.bit_generator.state),
            },
        )

    def sample_batch() -> dict:
        """One replay sample as host tensors (prefetched: drawn during the previous update)."""
        return agent.host_tensors(replay.sample(cfg.batch_size, cfg.batch_length, rng))

    keys = sensors
    obs, _ = env.reset(seed=cfg.seed + step)
    builders = [EpisodeBuilder({k: obs[k][i] for k in keys}, keys) for i in range(cfg.num_envs)]
    is_first = np.ones(cfg.num_envs, bool)
    pending_reset = np.zeros(cfg.num_envs, bool)
    policy_state = None
    recent = deque(maxlen=20)
    best_progress, train_metrics = float("-inf"), []
    next_log, next_eval = step + cfg.log_every, step + cfg.eval_every
    next_ckpt = step + cfg.checkpoint_every
    bar = tqdm(
        total=cfg.steps,
        initial=step,
        unit="step",
        dynamic_ncols=True,
        mininterval=1.0,
        desc=f"{cfg.agent}/{cfg.preset}",
    )
    # SIGTERM (timeouts, schedulers) unwinds like Ctrl-C, so the final checkpoint is written.
    previous_handler = None
    if threading.current_thread() is threading.main_thread():
        previous_handler = signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    try:
        while step < cfg.steps:
            if step < cfg.prefill:
                action = rng.uniform(-1.0, 1.0, (cfg.num_envs, 2)).astype(np.float32)
            else:
                action, policy_state = agent.policy(
                    {k: obs[k] for k in agent.wm.sensors}, policy_state, is_first, explore=True
                )
            obs, reward, term, trunc, info = env.step(to_env_action(action, low, high))
            step += cfg.num_envs * repeat
            bar.update(cfg.num_envs * repeat)
            for i in range(cfg.num_envs):
                o = {k: obs[k][i] for k in keys}
                if pending_reset[i]:  # NEXT_STEP autoreset: this is the new episode's first obs
                    builders[i] = EpisodeBuilder(o, keys)
                    is_first[i] = True
                    continue
                is_first[i] = False
                builders[i].add(o, action[i], float(reward[i]), False, bool(term[i]))
                if term[i] or trunc[i]:
                    replay.add(builders[i].finish())
                    episodes += 1
                    progress = float(info["progress"][i]) if "progress" in info else float("nan")
                    stats = {
                        "return": builders[i].ret,
                        "progress": progress,
                        "collision": float(term[i]),
                        "length": float(len(builders[i].data["reward"]) * repeat),
                    }
                    if np.isfinite(lap_time(info, i)):
                        stats["lap_time"] = lap_time(info, i)
                    log("episode", stats)
                    recent.append(stats)
                    best_progress = max(best_progress, progress)
            pending_reset = term | trunc
            if step < cfg.prefill or not replay.episodes:
                last_train = step  # no catch-up for the prefill phase
            elif agent.updates == 0 and cfg.pretrain > 0:  # Dreamer v1: pretrain after prefill
                for batch in prefetched(sample_batch, cfg.pretrain, cfg.prefetch):
                    train_metrics.append(agent.train_step(batch))
                last_train = step
            while step - last_train >= cfg.train_every:
                for batch in prefetched(sample_batch, cfg.train_steps, cfg.prefetch):
                    train_metrics.append(agent.train_step(batch))
                last_train += cfg.train_every
            if step >= next_log:
                next_log += cfg.log_every
                if train_metrics:
                    log(
                        "train",
                        {
                            k: float(np.mean([m[k] for m in train_metrics]))
                            for k in train_metrics[0]
                        },
                    )
                    train_metrics = []
                elapsed = max(time.time() - start_time, 1e-9)
                perf = {
                    "steps_per_s": (step - start_step) / elapsed,
                    "updates_per_s": (agent.updates - start_updates) / elapsed,
                }
                log("perf", perf)
                if recent:
                    bar.set_postfix(
                        ret=f"{np.mean([r['return'] for r in recent]):.1f}",
                        prog=f"{np.mean([r['progress'] for r in recent]):.2f}",
                        best=f"{best_progress:.2f}",
                        crash=f"{np.mean([r['collision'] for r in recent]):.0%}",
                        ups=f"{perf['updates_per_s']:.2f}",
                        refresh=False,
                    )
            if cfg.eval_every > 0 and step >= next_eval:
                next_eval += cfg.eval_every
                if eval_env is None:
                    eval_env = make_env(
                        cfg.env,
                        1,
                        cfg.eval_track or cfg.track,
                        cfg.scenario,
                        sensors,
                        repeat,
                        cfg.eval_max_episode_steps,
                        cfg.seed + 10_000,
                    )
                scalars, frames = evaluate(agent, eval_env, cfg.eval_episodes, cfg.video_frames)
                log("eval", scalars)
                if frames:
                    write_video(logdir / "videos" / f"eval_{step:09d}.gif", frames)
            if step >= next_ckpt:
                next_ckpt += cfg.checkpoint_every
                checkpoint()
    finally:
        if previous_handler is not None:
            signal.signal(signal.SIGTERM, previous_handler)
        checkpoint()
        bar.close()
        writer.close()
        metrics_file.close()
        env.close()
        if eval_env is not None:
            eval_env.close()
    return {
        "step": step,
        "updates": agent.updates,
        "episodes": episodes,
        "recent": list(recent),
        "best_progress": best_progress,
    }


def write_video(path: Path, frames: list[np.ndarray], fps: int = 25) -> None:
    """Write frames as an animated GIF (atomic: temp file + os.replace)."""
    import imageio.v3 as iio

    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp.gif")
    iio.imwrite(tmp, np.stack(frames).astype(np.uint8), duration=1000 / fps, loop=0)
    os.replace(tmp, path)


def main(argv: list[str] | None = None) -> None:
    """Command-line entry point."""
    cfg = parse_config(argv)
    configure_threads(cfg)
    summary = train(cfg)
    print(json.dumps({k: v for k, v in summary.items() if k != "recent"}))


if __name__ == "__main__":
    main()
