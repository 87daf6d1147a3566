"""Type stubs for the native module `racesim._racesim` (PyO3)."""

from collections.abc import Sequence
from typing import Any, overload

import numpy as np
import numpy.typing as npt

__version__: str
"""The Cargo workspace's version (Cargo.toml), the package's one definition of it."""
SCENARIOS: list[str]
SENSORS: list[str]
DRIVERS: list[str]
DRIVER_SENSORS: dict[str, list[str]]
"""The sensors each driver needs among the observed ones."""
STARTS: list[str]
DRAW_OPTIONS: list[str]
COLLISION_MODES: list[str]
AUTORESET_MODES: list[str]
REWARD_TERMS: list[str]
REWARD_RANGES: dict[str, tuple[float, float, bool]]
"""Each reward term's allowed values: (low, high, whether low itself is allowed)."""
LIDAR_OPTIONS: list[str]
COLORS: list[str]
VEHICLE_MODELS: list[str]
VEHICLE_PARAMS: dict[str, list[str]]
SIM_TO_REAL_OPTIONS: list[str]
STATE_FIELDS: list[str]
DT_S: float
"""Physics step, seconds."""
DEFAULTS: dict[str, Any]
"""Batch's defaults, as RaceVectorEnv keyword arguments (None: the scenario's preset)."""
PRESETS: dict[str, dict[str, Any]]
"""Every scenario's full configuration, as RaceVectorEnv keyword arguments."""
EVALUATION_STARTS: dict[str, str]
"""Where an evaluation of each scenario starts its episodes (grid, or drawn head-to-head)."""
ACTION_LOW: list[float]
ACTION_HIGH: list[float]

def unit_to_box(
    actions: npt.ArrayLike,
    low: Sequence[float] | None = None,
    high: Sequence[float] | None = None,
) -> npt.NDArray[np.float32]:
    """(..., 2) actions in [-1, 1] (clamped) onto the box [low, high] (default the paper's);
    NaN or infinite values are a ValueError."""

def box_to_unit(
    actions: npt.ArrayLike,
    low: Sequence[float] | None = None,
    high: Sequence[float] | None = None,
) -> npt.NDArray[np.float32]:
    """(..., 2) actions in the box [low, high] onto [-1, 1] (clamped): unit_to_box's inverse
    (NaN or infinite values are a ValueError)."""

def list_tracks() -> list[str]:
    """Names of the tracks shipped with racesim."""

class Track:
    """A closed racing circuit: centerline with widths, and the walls that bound it."""

    @staticmethod
    def load(name_or_path: str) -> Track:
        """A shipped name, or a .toml track, an F1TENTH centerline .csv or a ROS map .yaml."""
    @property
    def name(self) -> str: ...
    @property
    def description(self) -> str: ...
    @property
    def length_m(self) -> float: ...
    @property
    def walls(self) -> list[npt.NDArray[np.float64]]:
        """One (K, 2) array per wall polyline, world meters."""
    @property
    def walls_closed(self) -> list[bool]: ...
    @property
    def centerline(self) -> npt.NDArray[np.float64]:
        """(N, 2) centerline vertices in driving order."""
    @property
    def widths(self) -> npt.NDArray[np.float64]:
        """(N, 2) widths (right, left) at each centerline vertex, meters."""
    def progress(self, x: float, y: float) -> float:
        """Track position of (x, y) as a fraction of a lap, in [0, 1)."""
    def pose_at(self, s_m: float) -> tuple[float, float, float]:
        """(x, y, yaw) on the centerline at arc length s_m (wrapped into the lap; finite and
        within +-1e9 m, else a ValueError)."""

class Batch:
    """num_envs environments stepped together in Rust; writes into its own numpy buffers."""

    def __init__(
        self,
        track: Track,
        num_envs: int,
        *,
        seed: int,
        scenario: str | None = None,
        sensors: Sequence[str] | None = None,
        action_repeat: int | None = None,
        max_episode_steps: int | None = None,
        autoreset: str | None = None,
        collision: str | None = None,
        start: str | None = None,
        num_obstacles: int | None = None,
        opponents: Sequence[str] | None = None,
        opponent_gap_m: float | None = None,
        opponent_speed_mps: float | None = None,
        draws: dict[str, float] | None = None,
        reward: dict[str, float] | None = None,
        lidar: dict[str, float] | None = None,
        colors: dict[str, Sequence[int]] | None = None,
        vehicle_model: str | None = None,
        vehicle_params: dict[str, float] | None = None,
        sim_to_real: dict[str, float] | None = None,
        normalized_actions: bool = False,
    ) -> None: ...
    @property
    def num_envs(self) -> int: ...
    @property
    def num_cars(self) -> int: ...
    @property
    def lidar_angles(self) -> npt.NDArray[np.float32]: ...
    @property
    def lidar_offset(self) -> float: ...
    @property
    def lidar_range(self) -> float: ...
    @property
    def camera_shape(self) -> tuple[int, int]: ...
    @property
    def occupancy_cells(self) -> int: ...
    @property
    def state_fields(self) -> list[str]: ...
    @property
    def action_low(self) -> list[float]: ...
    @property
    def action_high(self) -> list[float]: ...
    @property
    def normalized_actions(self) -> bool: ...
    @property
    def state_bounds(self) -> list[tuple[float, float]]: ...
    @property
    def options(self) -> dict[str, Any]: ...
    @property
    def reward_terms(self) -> list[tuple[str, float]]: ...
    @property
    def max_episode_steps(self) -> int: ...
    @property
    def scenario(self) -> str: ...
    @property
    def action_repeat(self) -> int: ...
    @property
    def track(self) -> Track: ...
    @property
    def vehicle(self) -> dict[str, float]: ...
    def obs_arrays(self) -> dict[str, np.ndarray]: ...
    def final_obs_arrays(self) -> dict[str, np.ndarray]: ...
    def info_arrays(self) -> dict[str, np.ndarray]: ...
    def final_info_arrays(self) -> dict[str, np.ndarray]: ...
    def step_arrays(
        self,
    ) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.bool_], npt.NDArray[np.bool_]]: ...
    def reset(
        self,
        seed: int | None = None,
        mask: npt.NDArray[np.bool_] | None = None,
        poses: npt.NDArray[np.float64] | None = None,
    ) -> None: ...
    @overload
    def step(self, actions: npt.NDArray[np.float32], out: None = None) -> None: ...
    @overload
    def step(
        self, actions: npt.NDArray[np.float32], out: dict[str, np.ndarray]
    ) -> tuple[
        npt.NDArray[np.float64], npt.NDArray[np.bool_], npt.NDArray[np.bool_], dict[str, Any]
    ]: ...
    def step_one(
        self, actions: npt.NDArray[np.float32], with_state: bool
    ) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]: ...
    def render(self, index: int) -> npt.NDArray[np.uint8]: ...
    def driver_actions(self, name: str) -> npt.NDArray[np.float32]: ...
    def car_states(self) -> npt.NDArray[np.float64]: ...
    def car_progress(self) -> npt.NDArray[np.float64]: ...
    def race_draws(self) -> dict[str, npt.NDArray[Any]]: ...
    def obstacles(self, index: int) -> npt.NDArray[np.float64]: ...
