"""What a training run will do and how long it will take, printed before it starts.

The estimate comes from this machine, measured just before the run: a few updates of a
throwaway copy of the agent (same configuration, its own random state, so the run itself is
unchanged) on a batch of the observation space's shapes, and a few policy calls. Training
alternates `train_steps` updates with `train_every` physics steps of collection, so after the
prefill a physics step costs `train_steps / train_every` updates plus its share of a policy call.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from dreamer.config import Config


@dataclass(frozen=True)
class Plan:
    """A run's budget and its measured cost."""

    agent: str
    preset: str
    device: str
    start_step: int
    steps: int
    minutes: float
    update_s: float
    policy_s: float
    physics_steps_per_policy_call: int
    updates_per_physics_step: float

    @property
    def steps_per_s(self) -> float:
        """Physics steps per second once training runs (collection plus updates)."""
        cost_s = self.update_s * self.updates_per_physics_step
        cost_s += self.policy_s / max(self.physics_steps_per_policy_call, 1)
        return 1.0 / max(cost_s, 1e-12)

    def estimate_s(self) -> float:
        """Seconds to reach `steps` (ignoring the budget in minutes)."""
        return max(self.steps - self.start_step, 0) / self.steps_per_s

    def ends_by_minutes(self) -> bool:
        """Whether the wall-clock budget ends the run before `steps` is reached."""
        return self.minutes > 0 and self.minutes * 60.0 < self.estimate_s()

    def describe(self) -> str:
        """The plan in a few lines, for the terminal."""
        est = self.estimate_s()
        lines = [
            f"plan: train {self.agent!r} (preset {self.preset}) on {self.device}, physics steps "
            f"{self.start_step:,} -> {self.steps:,}",
            f"  measured here: {self.update_s * 1e3:.0f} ms per update, "
            f"{self.policy_s * 1e3:.1f} ms per policy call -> ~{self.steps_per_s:,.0f} physics "
            f"steps/s while training",
        ]
        if self.ends_by_minutes():
            reach = self.start_step + self.minutes * 60.0 * self.steps_per_s
            lines.append(
                f"  stops after the --minutes budget: {self.minutes:g} min, at about "
                f"{min(reach, self.steps):,.0f} steps (all {self.steps:,} would take "
                f"{_duration(est)})"
            )
        else:
            lines.append(f"  estimated wall time: {_duration(est)}")
        return "\n".join(lines)


def _duration(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "unknown"
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 2 * 3600:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


def synthetic_batch(cfg: Config, obs_space, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """A replay batch of random values with the shapes and dtypes of `obs_space`'s sensors."""
    b, t = cfg.batch_size, cfg.batch_length
    batch: dict[str, np.ndarray] = {}
    for key, space in obs_space.spaces.items():
        shape = (b, t, *space.shape)
        if np.issubdtype(space.dtype, np.integer):
            batch[key] = rng.integers(0, 2, shape).astype(space.dtype)  # (B, T, ...)
        else:
            batch[key] = rng.uniform(0.0, 1.0, shape).astype(space.dtype)  # (B, T, ...)
    first = np.zeros((b, t), bool)
    first[:, 0] = True
    batch.update(
        action=rng.uniform(-1.0, 1.0, (b, t, 2)).astype(np.float32),  # (B, T, 2)
        reward=rng.normal(size=(b, t)).astype(np.float32),  # (B, T)
        is_first=first,  # (B, T)
        is_terminal=np.zeros((b, t), bool),  # (B, T)
    )
    return batch


def measure(
    cfg: Config, device: str, obs_space, start_step: int, repeat: int, budget_s: float = 5.0
) -> Plan:
    """Time a few updates (up to 3, fewer past `budget_s`) and policy calls of a throwaway
    agent; return the plan."""
    import torch

    from dreamer.agent import Agent

    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(0)
        agent = Agent(cfg, device)
        rng = np.random.default_rng(0)
        keys = agent.wm.sensors
        batch = synthetic_batch(cfg, obs_space, rng)
        agent.train_step(batch)  # warm-up (allocations, lazy init)
        t0, updates = time.perf_counter(), 0
        while updates < 3 and (updates == 0 or time.perf_counter() - t0 < budget_s):
            agent.train_step(batch)
            updates += 1
        update_s = (time.perf_counter() - t0) / updates
        # (N, ...): the batch's first steps, repeated when there are more envs than sequences
        obs = {k: np.resize(batch[k][:, 0], (cfg.num_envs, *batch[k].shape[2:])) for k in keys}
        first = np.ones(cfg.num_envs, bool)
        state = None
        t0 = time.perf_counter()
        for _ in range(5):
            _, state = agent.policy(obs, state, first, explore=True)
        policy_s = (time.perf_counter() - t0) / 5
    return Plan(
        agent=cfg.agent,
        preset=cfg.preset,
        device=device,
        start_step=start_step,
        steps=cfg.steps,
        minutes=cfg.minutes,
        update_s=update_s,
        policy_s=policy_s,
        physics_steps_per_policy_call=cfg.num_envs * repeat,
        updates_per_physics_step=cfg.train_steps / cfg.train_every,
    )
