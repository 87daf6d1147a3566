"""Stable-Baselines3 adapter: `SB3VecEnv` wraps a `RaceVectorEnv` as an SB3 `VecEnv`.

SB3 resets finished environments in the same step and passes the final observation in
`infos[i]["terminal_observation"]`; the adapter runs the racesim batch in SAME_STEP autoreset
mode to match. `keys=("lidar",)` exposes a single sensor as a flat Box (for `MlpPolicy`);
otherwise observations are dicts (for `MultiInputPolicy`).

    from stable_baselines3 import PPO
    from racesim.sb3 import make_sb3_vec_env
    venv = make_sb3_vec_env(8, keys=("lidar",), track="training", action_repeat=8)
    PPO("MlpPolicy", venv).learn(10_000)
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode

from racesim._extras import require
from racesim.vector import RaceVectorEnv

VecEnv = require("stable_baselines3.common.vec_env.base_vec_env", "sb3", "racesim.sb3").VecEnv


class SB3VecEnv(VecEnv):
    """A racesim vector env speaking SB3's VecEnv protocol (built in SAME_STEP autoreset)."""

    def __init__(self, env: RaceVectorEnv, keys: Sequence[str] | None = None) -> None:
        if env.metadata["autoreset_mode"] != AutoresetMode.SAME_STEP:
            raise ValueError(
                "SB3VecEnv needs a RaceVectorEnv built with autoreset_mode=SAME_STEP "
                "(SB3 resets in the same step); use make_sb3_vec_env"
            )
        self.env = env
        available = tuple(env.single_observation_space)
        self.keys = tuple(keys) if keys is not None else available
        for k in self.keys:
            if k not in available:
                raise ValueError(f"unknown observation key {k!r}; this env observes {available}")
        if len(self.keys) == 1:
            obs_space: gym.Space = env.single_observation_space[self.keys[0]]
        else:
            obs_space = gym.spaces.Dict({k: env.single_observation_space[k] for k in self.keys})
        super().__init__(env.num_envs, obs_space, env.single_action_space)
        self._actions: np.ndarray | None = None

    def _select(self, obs: dict[str, np.ndarray]) -> Any:
        if len(self.keys) == 1:
            return obs[self.keys[0]]
        return {k: obs[k] for k in self.keys}

    def reset(self) -> Any:
        seed = self._seeds[0] if any(s is not None for s in self._seeds) else None
        obs, _ = self.env.reset(seed=seed)
        self._reset_seeds()
        return self._select(obs)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions, dtype=np.float32).reshape(self.num_envs, 2)

    def step_wait(self) -> tuple[Any, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        obs, reward, terminated, truncated, info = self.env.step(self._actions)
        done = terminated | truncated
        infos: list[dict[str, Any]] = []
        final = info.get("final_info", {})
        for i in range(self.num_envs):
            # A finished env reports its final step's info (SB3's convention), not the reset's.
            src = final if done[i] else info
            d = {k: v[i] for k, v in src.items() if not k.startswith("_") and k[:6] != "final_"}
            if done[i]:
                d["terminal_observation"] = self._select(info["final_obs"][i])
                d["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
            infos.append(d)
        return self._select(obs), reward.astype(np.float32), done, infos

    def close(self) -> None:
        self.env.close()

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        return [getattr(self.env, attr_name)] * len(self._get_indices(indices))

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        setattr(self.env, attr_name, value)

    def env_method(self, method_name: str, *args: Any, indices: Any = None, **kwargs: Any) -> list:
        return [getattr(self.env, method_name)(*args, **kwargs)] * len(self._get_indices(indices))

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        return [False] * len(self._get_indices(indices))

    def get_images(self) -> list[np.ndarray]:
        return [self.env.render_env(i) for i in range(self.num_envs)]


def make_sb3_vec_env(
    num_envs: int, keys: Sequence[str] | None = None, monitor: bool = True, **kwargs: Any
) -> VecEnv:
    """A `RaceVectorEnv(num_envs, **kwargs)` in SAME_STEP autoreset, wrapped for SB3.

    Actions are normalized to [-1, 1]^2 by default (SB3's recommendation); with `monitor`
    the env is wrapped in SB3's `VecMonitor`, so episode returns and lengths are logged.
    """
    from stable_baselines3.common.vec_env import VecMonitor

    kwargs.setdefault("normalized_actions", True)
    env = RaceVectorEnv(num_envs, autoreset_mode=AutoresetMode.SAME_STEP, **kwargs)
    venv: VecEnv = SB3VecEnv(env, keys)
    return VecMonitor(venv) if monitor else venv
