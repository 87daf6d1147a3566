"""racesim: a fast vectorized F1TENTH-scale racing simulator with a Gymnasium API.

import racesim, gymnasium as gym
envs = racesim.RaceVectorEnv(64, track="training", sensors=("lidar", "camera"))
obs, info = envs.reset(seed=0)
obs, reward, terminated, truncated, info = envs.step(envs.action_space.sample())

The environment's contract is defined once, in the Rust crate, and read from here: the allowed
names (SCENARIOS, SENSORS, DRIVERS and which sensors each needs in DRIVER_SENSORS, STARTS,
COLLISION_MODES, AUTORESET_MODES, REWARD_TERMS (and each one's allowed values in REWARD_RANGES:
name -> (low, high, low included)), LIDAR_OPTIONS, COLORS, VEHICLE_MODELS,
VEHICLE_PARAMS, SIM_TO_REAL_OPTIONS, STATE_FIELDS), the
defaults (DEFAULTS) and scenario presets (PRESETS), the physics step DT_S, and the action box
(ACTION_LOW, ACTION_HIGH) with its map onto and from [-1, 1] (unit_to_box, box_to_unit), and
the version (__version__, the Cargo workspace's).
"""

from __future__ import annotations

import gymnasium

from racesim._racesim import (
    ACTION_HIGH,
    ACTION_LOW,
    AUTORESET_MODES,
    COLLISION_MODES,
    COLORS,
    DEFAULTS,
    DRAW_OPTIONS,
    DRIVER_SENSORS,
    DRIVERS,
    DT_S,
    EVALUATION_STARTS,
    LIDAR_OPTIONS,
    PRESETS,
    REWARD_RANGES,
    REWARD_TERMS,
    SCENARIOS,
    SENSORS,
    SIM_TO_REAL_OPTIONS,
    STARTS,
    STATE_FIELDS,
    VEHICLE_MODELS,
    VEHICLE_PARAMS,
    Batch,
    Track,
    __version__,
    box_to_unit,
    list_tracks,
    unit_to_box,
)
from racesim.env import RaceEnv
from racesim.vector import RaceVectorEnv

__all__ = [
    "__version__",
    "ACTION_HIGH",
    "ACTION_LOW",
    "AUTORESET_MODES",
    "Batch",
    "COLLISION_MODES",
    "COLORS",
    "DEFAULTS",
    "DRAW_OPTIONS",
    "DRIVERS",
    "DRIVER_SENSORS",
    "DT_S",
    "EVALUATION_STARTS",
    "LIDAR_OPTIONS",
    "PRESETS",
    "REWARD_RANGES",
    "REWARD_TERMS",
    "RaceEnv",
    "RaceVectorEnv",
    "SCENARIOS",
    "SENSORS",
    "SIM_TO_REAL_OPTIONS",
    "STARTS",
    "STATE_FIELDS",
    "Track",
    "VEHICLE_MODELS",
    "VEHICLE_PARAMS",
    "box_to_unit",
    "list_tracks",
    "unit_to_box",
]

if "racesim/Race-v0" not in gymnasium.registry:
    gymnasium.register(
        id="racesim/Race-v0",
        entry_point="racesim.env:RaceEnv",
        vector_entry_point="racesim.vector:RaceVectorEnv",
    )
