"""What a training run will do, how long it will take and what it is likely to give, printed
before it starts; and the progress bar's forecast of where the run stops.

The cost comes from this machine, measured just before the run: a few updates of a throwaway
copy of the agent (same configuration, its own random state, so the run itself is unchanged)
on a batch of the observation space's shapes, and a few policy calls. Training first collects
`prefill` physics steps with random actions (no update, no policy call: counted as free,
though its env steps and episode files took ~2 min of the cpu preset's hour on a loaded 2-core
machine; the progress bar corrects for it once the run has measured its own speed),
then runs `pretrain` updates once, then alternates `train_steps` updates with `train_every`
physics steps of collection, so from there a physics step costs `train_steps / train_every`
updates plus its share of a policy call.

What the run is likely to give comes from the project's measured learning curves
(dreamer/measured.py), read at the step where this run's budget ends: the `--steps` budget or
the `--minutes` one, whichever comes first here. A configuration with no measured curve is
told so, with no number.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass

import numpy as np
from tqdm import tqdm

from dreamer.config import Config
from dreamer.measured import GOOD_LAPS, Checkpoint, MeasuredRun

STEP_TOLERANCE = 0.025
"""A checkpoint counts as reached by a budget that ends at most this fraction before it."""


@dataclass(frozen=True)
class Estimate:
    """A run's budget, its measured cost and the measured curve that applies to it."""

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
    prefill: int = 0
    pretrain_updates: int = 0
    """the updates run once after the prefill (0 when a resumed run has done them)"""
    cpu: str = ""
    precision: str = ""
    measured: MeasuredRun | None = None
    """the measured run whose curve applies (dreamer.measured.find)"""
    unmatched: str = ""
    """why no measured run applies (dreamer.measured.find)"""

    @property
    def steps_per_s(self) -> float:
        """Physics steps per second once training runs (collection plus updates)."""
        cost_s = self.update_s * self.updates_per_physics_step
        cost_s += self.policy_s / max(self.physics_steps_per_policy_call, 1)
        return 1.0 / max(cost_s, 1e-12)

    def seconds_to(self, step: float) -> float:
        """Wall seconds from `start_step` to `step` (the prefill free, the pretrain once)."""
        trained = step - max(self.start_step, self.prefill)
        if trained <= 0:
            return 0.0
        return self.pretrain_updates * self.update_s + trained / self.steps_per_s

    def step_after(self, seconds: float) -> float:
        """The step reached `seconds` after the start (the inverse of `seconds_to`)."""
        begin = max(self.start_step, self.prefill)
        trained_s = seconds - self.pretrain_updates * self.update_s
        return begin + max(trained_s, 0.0) * self.steps_per_s

    def estimate_s(self) -> float:
        """Seconds to reach `steps` (ignoring the budget in minutes)."""
        return self.seconds_to(self.steps)

    def ends_by_minutes(self) -> bool:
        """Whether the wall-clock budget ends the run before `steps` is reached."""
        return self.minutes > 0 and self.minutes * 60.0 < self.estimate_s()

    def stop_step(self) -> float:
        """The step at which the run is expected to stop: `steps` or the budget's end."""
        if self.ends_by_minutes():
            return min(self.step_after(self.minutes * 60.0), float(self.steps))
        return float(self.steps)

    def describe(self) -> str:
        """The estimate in a few lines, for the terminal."""
        est = self.estimate_s()
        lines = [
            f"estimate: train {self.agent!r} (preset {self.preset}) on {self.device}, "
            f"physics steps {self.start_step:,} -> {self.steps:,}",
        ]
        if self.cpu:
            precision = f"; {self.precision}" if self.precision else ""
            lines.append(f"  this machine: {self.cpu}{precision}")
        lines.append(
            f"  measured here: {self.update_s * 1e3:.0f} ms per update, "
            f"{self.policy_s * 1e3:.1f} ms per policy call -> ~{self.steps_per_s:,.0f} physics "
            f"steps/s while training"
        )
        if self.ends_by_minutes():
            lines.append(
                f"  stops after the --minutes budget: {self.minutes:g} min, at about "
                f"{self.stop_step():,.0f} steps (all {self.steps:,} would take "
                f"{_duration(est)})"
            )
        else:
            lines.append(f"  estimated wall time: {_duration(est)}")
        lines += self.outlook()
        return "\n".join(lines)

    def outlook(self) -> list[str]:
        """What the run is likely to give at its budget, from the measured curve."""
        if self.measured is None:
            why = self.unmatched or "no measured run was looked up"
            return [f"  likely outcome: not measured: {why}; no number can be given"]
        run, stop = self.measured, self.stop_step()
        approx = "~" if self.ends_by_minutes() else ""
        return [
            f"  likely outcome at {approx}{_k(stop)} steps: {_at_budget(run.checkpoints, stop)}",
            f"  {self._goal(run, stop)}",
            f"  measured: `{run.command}` ({run.learner} learner, {_seeds(run.seeds)}, "
            f"{run.precision}, on an {run.cpu}), each checkpoint evaluated on 40 random-start "
            f"20 s episodes ({run.source}). Steps carry over between CPUs, minutes do not",
        ]

    def _goal(self, run: MeasuredRun, stop: float) -> str:
        """Where the measured run first drove GOOD_LAPS, and what that costs here."""
        goal = run.first_reaching(GOOD_LAPS)
        if goal is None:
            return f"the measured run never reached {GOOD_LAPS:g} laps"
        later = [c for c in run.checkpoints if c.steps > goal.steps]

        def span(lo: str, hi: str) -> str:  # "0.92-0.93", or one value when both are equal
            return lo if lo == hi else f"{lo}-{hi}"

        spread = (
            "; its later checkpoints: "
            + span(f"{min(c.laps for c in later):.2f}", f"{max(c.laps for c in later):.2f}")
            + " laps, "
            + span(
                _pct(min(c.crashed for c in later)).rstrip("%"),
                _pct(max(c.crashed for c in later)).rstrip("%"),
            )
            + "% crashed"
            if later
            else ""
        )
        first = f"{goal.laps:.2f} laps (first >= {GOOD_LAPS:g}) at {_k(goal.steps)} steps"
        if goal.steps <= stop * (1 + STEP_TOLERANCE):
            return f"this budget passes the measured run's {first}{spread}"
        here_s = self.seconds_to(goal.steps)
        minutes = math.ceil(here_s / 60.0 / 5.0) * 5
        return (
            f"the measured run reached {first} ({goal.minutes:g} min there): about "
            f"{_duration(here_s)} here (--minutes {minutes} or --steps {goal.steps}){spread}"
        )


def _at_budget(checkpoints: tuple[Checkpoint, ...], stop: float) -> str:
    """The measured checkpoints around `stop`, in words."""
    reached = [c for c in checkpoints if c.steps <= stop * (1 + STEP_TOLERANCE)]
    ahead = [c for c in checkpoints if c.steps > stop * (1 + STEP_TOLERANCE)]
    if not reached:
        first = checkpoints[0]
        return (
            f"before the first measured checkpoint ({_result(first)} at {_k(first.steps)} "
            f"steps); nothing is measured below it"
        )
    last = reached[-1]
    text = f"about {_result(last)} (the measured run's checkpoint at {_k(last.steps)} steps"
    if ahead:
        nxt = ahead[0]
        return text + f"; at {_k(nxt.steps)}: {nxt.laps:.2f} laps, {_pct(nxt.crashed)} crashed)"
    if stop > last.steps * (1 + STEP_TOLERANCE):
        return text + "; nothing is measured beyond it)"
    return text + ")"


def _result(c: Checkpoint) -> str:
    return f"{c.laps:.2f} laps per 20 s episode, {_pct(c.crashed)} crashed"


def _pct(x: float) -> str:
    return f"{100 * x:.1f}".rstrip("0").rstrip(".") + "%"


def _k(steps: float) -> str:
    """20000 -> 20k, 54185 -> 54k, 231000 -> 231k."""
    return f"{steps / 1000:.0f}k" if steps >= 1000 else f"{steps:.0f}"


def _seeds(seeds: tuple[int, ...]) -> str:
    return f"seed {seeds[0]} only" if len(seeds) == 1 else f"seeds {seeds}"


def _duration(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "unknown"
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 2 * 3600:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


class Forecast:
    """Where the run stops (the `--steps` budget or the `--minutes` one, whichever comes first)
    and how long until then, for the progress bar.

    Until the run has measured a training cycle of its own, the estimate's cost model says (from
    the current step: the prefill free, the pretrain once); from then on the run's own speed
    between the end of its first training phase in this invocation and the end of its latest
    one (whole cycles of collection and updates, so the bursts of updates average out).
    """

    def __init__(self, estimate: Estimate | None, steps: int, minutes: float, start_time: float):
        self.estimate, self.steps = estimate, steps
        self.minutes = minutes
        self.deadline = start_time + minutes * 60.0 if minutes > 0 else math.inf
        self.anchor: tuple[float, int] | None = None
        self.latest: tuple[float, int] | None = None

    def trained(self, step: int, now: float) -> None:
        """A training phase (or the pretrain) ended at `step`, at time `now`."""
        if self.anchor is None:
            self.anchor = (now, step)
        else:
            self.latest = (now, step)

    def rate(self) -> float | None:
        """Physics steps per second while training: measured, else the estimate's, else None."""
        if self.anchor is not None and self.latest is not None:
            (t0, s0), (t1, s1) = self.anchor, self.latest
            if s1 > s0 and t1 > t0:
                return (s1 - s0) / (t1 - t0)
        return self.estimate.steps_per_s if self.estimate is not None else None

    def _model(self, step: int) -> Estimate | None:
        """The estimate's cost model from `step` on, while the run has not trained yet."""
        if self.anchor is not None or self.estimate is None:
            return None
        return dataclasses.replace(self.estimate, start_step=step)

    def stop_step(self, step: int, now: float) -> float | None:
        """The step the run is expected to stop at (None: unknown yet)."""
        left = self.deadline - now
        if not math.isfinite(left):
            return float(self.steps)
        model, rate = self._model(step), self.rate()
        if model is not None:
            return min(float(self.steps), max(model.step_after(max(left, 0.0)), float(step)))
        if rate is None:
            return None
        return min(float(self.steps), step + rate * max(left, 0.0))

    def remaining_s(self, step: int, now: float) -> float | None:
        """Seconds until the run stops (None: unknown yet)."""
        left = max(self.deadline - now, 0.0)
        model, rate = self._model(step), self.rate()
        if model is not None:
            return min(left, model.seconds_to(self.steps))
        if rate is None:
            return left if math.isfinite(left) else None
        return min(left, max(self.steps - step, 0) / rate)

    def by_minutes(self, step: int, now: float) -> bool:
        """Whether the wall-clock budget is expected to stop the run before `steps`."""
        stop = self.stop_step(step, now)
        return math.isfinite(self.deadline) and (stop is None or stop < self.steps)


class BudgetBar(tqdm):
    """The training progress bar: steps done of the step where the run is expected to stop,
    the time left until then, and the measured speed (a Forecast), e.g.
    `multimodal/cpu:  23%|##   | 12,448/~54,012 steps [13:50 elapsed, 46:10 left of the
    60 min budget, 15.0 steps/s, ...]`. A `~` marks a total estimated from the speed."""

    FORMAT = (
        "{desc}: {percentage:3.0f}%|{bar}| {n_fmt}/{total_fmt} steps [{elapsed} elapsed, "
        "{remaining} left{budget}, {rate_fmt}{postfix}]"
    )

    def __init__(self, forecast: Forecast, **kwargs) -> None:
        self.forecast = forecast
        super().__init__(bar_format=self.FORMAT, **kwargs)

    @property
    def format_dict(self) -> dict:
        """tqdm's fields with the total, time left and speed of the forecast."""
        d = super().format_dict
        if not hasattr(self, "forecast"):
            return d
        now, step = time.time(), int(self.n)
        stop = self.forecast.stop_step(step, now)
        left = self.forecast.remaining_s(step, now)
        rate = self.forecast.rate()
        by_minutes = self.forecast.by_minutes(step, now)
        d.update(
            total=max(stop, step, 1) if stop is not None else None,
            n_fmt=f"{step:,}",
            total_fmt="?" if stop is None else ("~" if by_minutes else "") + f"{stop:,.0f}",
            remaining="?" if left is None else tqdm.format_interval(left),
            budget=f" of the {self.forecast.minutes:g} min budget" if by_minutes else "",
            rate_fmt="? steps/s" if rate is None else f"{rate:,.1f} steps/s",
        )
        return d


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
    cfg: Config,
    device: str,
    obs_space,
    start_step: int,
    repeat: int,
    budget_s: float = 5.0,
    pretrained: bool = False,
) -> Estimate:
    """Time a few updates (up to 3, fewer past `budget_s`) and policy calls of a throwaway
    agent; return the estimate, with the measured curve that applies to `cfg` (if any).
    `pretrained`: the run has done its pretrain updates (a resumed run)."""
    import torch

    from dreamer.agent import Agent
    from dreamer.measured import find
    from racesim.cpu import cpu_info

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
        precision = agent.precision
    measured, unmatched = find(cfg)
    return Estimate(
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
        prefill=cfg.prefill,
        pretrain_updates=0 if pretrained else cfg.pretrain,
        cpu=cpu_info().describe(),
        precision=f"learner precision {precision} (--precision {cfg.precision})",
        measured=measured,
        unmatched=unmatched,
    )
