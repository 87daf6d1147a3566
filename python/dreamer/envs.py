"""Environment factory: the racesim vector env the Dreamer agents train and are evaluated in.

Everything the agent needs to know about the env (the action box, the sensors' spaces and
ranges) it reads from the env's spaces; nothing about the simulator is re-declared here.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from gymnasium.vector import VectorEnv

if TYPE_CHECKING:
    import racesim


def make_env(
    num_envs: int,
    track: str | racesim.Track = "training",
    scenario: str | None = None,
    sensors: tuple[str, ...] = ("lidar", "camera", "occupancy", "state"),
    action_repeat: int = 4,
    max_episode_steps: int | None = None,
    seed: int = 0,
    reward: dict[str, float] | None = None,
    vehicle_model: str | None = None,
) -> VectorEnv:
    """racesim.RaceVectorEnv with top-down frames (rgb_array) for the evaluation videos;
    `reward` overrides terms of the scenario's reward (racesim.REWARD_TERMS). Left None, the
    scenario, the time limit and the vehicle model are the simulator's defaults."""
    try:
        import racesim  # noqa: PLC0415
    except ImportError as err:
        raise RuntimeError(
            f"dreamer needs the racesim package (make setup builds it); import failed: {err}"
        ) from err
    return racesim.RaceVectorEnv(
        num_envs,
        track=track,
        scenario=scenario,
        sensors=tuple(sensors),
        action_repeat=action_repeat,
        max_episode_steps=max_episode_steps,
        seed=seed,
        reward=reward or None,
        render_mode="rgb_array",
        vehicle_model=vehicle_model,
    )
