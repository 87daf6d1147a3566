"""racesim: a fast vectorized F1TENTH-scale racing simulator with a Gymnasium API.

import racesim, gymnasium as gym
envs = racesim.RaceVectorEnv(64, track="training", sensors=("lidar", "camera"))
obs, info = envs.reset(seed=0)
obs, reward, terminated, truncated, info = envs.step(envs.action_space.sample())
"""

from __future__ import annotations

import gymnasium

from racesim._racesim import STATE_FIELDS, Batch, Track, list_tracks
from racesim.env import RaceEnv
from racesim.vector import RaceVectorEnv

__all__ = ["Batch", "RaceEnv", "RaceVectorEnv", "STATE_FIELDS", "Track", "list_tracks"]
__version__ = "0.1.0"

if "racesim/Race-v0" not in gymnasium.registry:
    gymnasium.register(
        id="racesim/Race-v0",
        entry_point="racesim.env:RaceEnv",
        vector_entry_point="racesim.vector:RaceVectorEnv",
    )
