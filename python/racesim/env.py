"""`RaceEnv`: a single Gymnasium environment (a one-env batch with autoreset disabled)."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode

from racesim.vector import RaceVectorEnv, check_actions


class RaceEnv(gym.Env):
    """One racing environment; takes the same options as `RaceVectorEnv` (without num_envs).

    Time limits: the option `max_episode_steps` counts physics steps (10 ms each; 2000 = 20 s
    by default) and truncates the episode in the simulator. `gymnasium.make("racesim/Race-v0",
    max_episode_steps=N)` is gymnasium's own keyword, taken by `make` and never passed here: it
    adds a TimeLimit wrapper that truncates after N agent steps (calls to `step`, each
    `action_repeat` physics steps), on top of the simulator's limit.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 25}

    def __init__(self, render_mode: str | None = None, **kwargs: Any) -> None:
        for k in ("num_envs", "autoreset_mode"):
            if k in kwargs:
                raise ValueError(f"RaceEnv does not take {k!r}; use RaceVectorEnv for batches")
        self._vec = RaceVectorEnv(
            1, render_mode=render_mode, autoreset_mode=AutoresetMode.DISABLED, **kwargs
        )
        self.render_mode = render_mode
        self.observation_space = self._vec.single_observation_space
        self.action_space = self._vec.single_action_space
        self._reset_once = False
        self._with_state = "state" in self.observation_space.spaces

    @property
    def track(self):  # noqa: ANN201 - racesim.Track
        """The track."""
        return self._vec.track

    @property
    def options(self) -> dict[str, Any]:
        """Every option this environment runs with (see `RaceVectorEnv.options`)."""
        return self._vec.options

    @property
    def reward_terms(self) -> dict[str, float]:
        """The reward terms in effect (see `RaceVectorEnv.reward_terms`)."""
        return self._vec.reward_terms

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        super().reset(seed=seed)
        options = dict(options or {})
        if "poses" in options:
            options["poses"] = np.asarray(options["poses"], dtype=np.float64)[None]
        obs, info = self._vec.reset(seed=seed, options=options)
        self._reset_once = True
        return {k: v[0] for k, v in obs.items()}, self._unbatch(info)

    @staticmethod
    def _unbatch(info: dict[str, Any]) -> dict[str, Any]:
        return {k: v[0].item() for k, v in info.items() if not k.startswith("_")}

    def step(self, action: Any) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        """Steps with `action` (motor, steering), validated as the vector env's are. Stepping
        before the first reset, or again after the episode ended without a reset, raises
        gymnasium's ResetNeeded."""
        if not self._reset_once:
            raise gym.error.ResetNeeded(
                "step() before the first reset(): call reset() to start an episode"
            )
        a = check_actions(action, (2,), "action", "(2,)")
        # One call builds every returned object in Rust (new arrays, Python scalars).
        return self._vec._batch.step_one(a[None], self._with_state)

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn("render() called without render_mode='rgb_array'; returning None")
            return None
        return self._vec.render_env(0)

    def close(self) -> None:
        """Frees the simulator: every later step, reset or render raises gymnasium's
        ClosedEnvironmentError."""
        self._vec.close()
