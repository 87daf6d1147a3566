"""Driving one traced lap from the grid: with the agent's own policy, or with a rule-based
driver steering while the agent only filters its observations."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from dreamer.analyze.inputs import AnalyzeError
from dreamer.config import EVAL_EPISODE_STEPS
from dreamer.harness import DRIVER_SENSORS, DRIVERS, AgentController


class FilteringController(AgentController):
    """A rule-based driver steers; the agent only filters (posterior updated with its actions).

    Its trace has the agent's features and reconstructions of states the agent might never reach
    on its own (an untrained agent crashes at once).
    """

    def __init__(self, agent, cfg, driver: str, name: str = "agent") -> None:
        if driver not in DRIVERS:
            raise AnalyzeError(f"unknown driver {driver!r}; allowed: {', '.join(DRIVERS)}")
        super().__init__(agent, cfg, name)
        self.driver = driver
        self.sensors = tuple(dict.fromkeys((*self.sensors, *DRIVER_SENSORS[driver])))

    def act(self, env, obs: dict[str, np.ndarray], is_first: np.ndarray) -> np.ndarray:
        """(N, 2) driver actions; the posterior sees the previous driver action."""
        from dreamer.agent import from_env_action

        super().act(env, obs, is_first)  # posterior update; the agent's own action is discarded
        action = env.driver_actions(self.driver)  # (N, 2) in the env's box
        low, high = env.single_action_space.low, env.single_action_space.high
        own = np.clip(from_env_action(action, low, high), -1.0, 1.0)  # (N, 2) in [-1, 1]
        self.state = (self.state[0], self._tensor(own))
        return action


@dataclass
class Lap:
    """One traced lap of an agent."""

    name: str
    controller: AgentController
    trace: Any
    """dreamer.harness.Trace of the lap."""
    progress_laps: float
    collided: bool


def drive_lap(
    name: str,
    run: Path,
    track,
    driver: str | None = None,
    max_steps: int = EVAL_EPISODE_STEPS,
    device: str = "cpu",
    seed: int = 0,
) -> Lap:
    """Load the agent of `run` and trace one lap from the grid, stopped at the first lap or
    after `max_steps` physics steps; with `driver`, that driver steers while the agent filters."""
    from dreamer.checkpoint import load_agent
    from dreamer.harness import EvalSpec, play

    agent, cfg = load_agent(run, device)
    controller = (
        FilteringController(agent, cfg, driver, name)
        if driver
        else AgentController(agent, cfg, name)
    )
    spec = EvalSpec(
        track=track, episodes=1, max_episode_steps=max_steps, start="grid", race_laps=1, seed=seed
    )
    episodes, trace = play(controller, spec, trace=True, extra_sensors=controller.decoded)
    return Lap(name, controller, trace, episodes[0].progress_laps, episodes[0].collided)
