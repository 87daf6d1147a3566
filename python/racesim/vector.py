"""`RaceVectorEnv`: the native Gymnasium vector environment over the Rust batch."""

from __future__ import annotations

import os
import re
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from racesim._racesim import DEFAULTS, DRIVERS, SENSORS, Batch, Track

_SEED_MAX = 2**63


def load_track(track: str | os.PathLike | Track) -> Track:
    """A shipped track by name, a track file path (str or path-like), or a loaded Track."""
    if isinstance(track, Track):
        return track
    if isinstance(track, os.PathLike):
        track = os.fspath(track)
    if not isinstance(track, str):
        raise TypeError(
            f"track must be a shipped name, a path or a racesim.Track, got {type(track)}"
        )
    return Track.load(track)


def _names(what: str, value: Any, allowed: Sequence[str]) -> tuple[str, ...]:
    """`value` as a tuple of names: one name (a str) or a sequence of them; anything else is
    a TypeError naming `what` and the allowed names."""
    if isinstance(value, str):
        return (value,)
    if isinstance(value, Iterable) and not isinstance(value, bytes | Mapping):
        names = tuple(value)
        if all(isinstance(v, str) for v in names):
            return names
    raise TypeError(
        f"{what} must be a name or a sequence of names (of {', '.join(allowed)}), got {value!r}"
    )


def _flag(what: str, value: Any) -> bool:
    """`value` as a bool: True or False (numpy's too); anything else ("no", 1) is a
    TypeError, never taken by its truth value."""
    if isinstance(value, bool | np.bool_):
        return bool(value)
    raise TypeError(f"{what} must be True or False, got {value!r}")


class _ClosedBatch:
    """What a closed environment holds instead of its batch: what it was configured with
    (`CONFIGURATION`) still reads back; every other use (step, reset, render, the cars' states)
    raises gymnasium's ClosedEnvironmentError."""

    CONFIGURATION = ("options", "reward_terms", "lidar_angles", "lidar_offset", "num_cars")

    def __init__(self, batch: Batch) -> None:
        self._configuration = {k: getattr(batch, k) for k in self.CONFIGURATION}

    def __getattr__(self, name: str) -> Any:
        if name in _ClosedBatch.CONFIGURATION:
            return self.__dict__["_configuration"][name]
        raise gym.error.ClosedEnvironmentError(
            f"the environment is closed (close() was called); {name} needs a new one"
        )


def check_actions(actions: Any, shape: tuple[int, ...], what: str, named: str) -> np.ndarray:
    """`actions` as a contiguous float32 array of `shape`, or the error the single and the vector
    env both raise: TypeError for anything but real numbers (bool, complex, strings, objects),
    ValueError for another shape (`named` spells the shape in the message). The values
    themselves (finite, clipped into the box) are checked in Rust."""
    a = np.asarray(actions)
    if a.dtype.kind not in "fiu":
        raise TypeError(
            f"{what} must be a numeric array (real numbers: int or float) of shape {shape}, "
            f"got dtype {a.dtype}"
        )
    if a.shape != shape:
        raise ValueError(
            f"{what} must have shape {named} = {shape} as (motor, steering), got {a.shape}"
        )
    return np.ascontiguousarray(a, dtype=np.float32)


def _autoreset_mode(mode: AutoresetMode | str) -> AutoresetMode:
    if isinstance(mode, AutoresetMode):
        return mode
    by_name = {m.value.lower(): m for m in AutoresetMode}
    key = str(mode).replace("_", "").lower()
    if key not in by_name:
        allowed = ", ".join(m.value for m in AutoresetMode)
        raise ValueError(f"unknown autoreset_mode {mode!r}; allowed: {allowed} (or snake_case)")
    return by_name[key]


def _snake_case(mode: AutoresetMode) -> str:
    """Gymnasium's mode as the simulator names it (NextStep -> next_step)."""
    return re.sub(r"(?<!^)(?=[A-Z])", "_", mode.value).lower()


class RaceVectorEnv(VectorEnv):
    """`num_envs` racing environments stepped together in Rust (one call per step, GIL released).

    Every option left `None` takes the simulator's default (`racesim.DEFAULTS`) or the
    scenario's preset (`racesim.PRESETS[scenario]`); both, the allowed names
    (`racesim.SCENARIOS`, `SENSORS`, `DRIVERS`, `STARTS`, `COLLISION_MODES`, `REWARD_TERMS`,
    `LIDAR_OPTIONS`, `COLORS`, `VEHICLE_MODELS`, `VEHICLE_PARAMS`, `SIM_TO_REAL_OPTIONS`) and
    every check of a value are defined once, in the Rust crate.
    `env.options` reads back what the environment runs with.

    Args:
        num_envs: number of environments.
        track: a shipped track name (see `racesim.list_tracks()`), a track file (.toml, an
            F1TENTH centerline .csv or map .yaml) or a `racesim.Track`.
        scenario: "single" (alone), "obstacles" (5 static car-shaped obstacles) or
            "head_to_head" (a waypoint-follower opponent about 3 m ahead, each race drawn).
        sensors: observed sensors, any of "lidar", "camera", "occupancy", "state".
        action_repeat: physics steps (10 ms each) per agent step, the action held.
        max_episode_steps: time limit in physics steps (2000 = 20 s); reaching it truncates.
        reward: reward terms to override, by name: progress_scale (per lap of progress),
            collision_penalty (added on a collision step), steer_change_penalty (times
            |steer_t - steer_t-1| of the normalized steering command). Presets: the paper's
            single-agent reward (100, -1, 0) for "single", its multi-agent reward (100, -1, 0.1)
            for "obstacles" and "head_to_head". `env.reward_terms` reads back the terms in effect.
        seed: seed of the environments' random streams (`reset(seed=...)` reseeds).
        render_mode: None or "rgb_array" (top-down frames).
        autoreset_mode: Gymnasium's NEXT_STEP (default), SAME_STEP or DISABLED.
        copy: every step returns new observation arrays that no later step touches (default;
            the simulator writes each step straight into fresh arrays, so this costs no copy).
            With `copy=False` the arrays returned are the simulator's own buffers, overwritten
            by the next step (a little faster still: no allocation).
        num_obstacles, opponents, opponent_gap_m, lidar (dict of num_rays, fov_deg,
            max_range_m, noise_std_m): scenario and sensor options.
        start: "grid" (the ego on the start line, the others `opponent_gap_m` apart), "random"
            (the same line at a uniform point of the lap) or "drawn" (the head-to-head
            default: a random start whose gaps, the cars' lateral and yaw offsets, each
            opponent's pace and the opponents' decision-clock phase are drawn per episode, from
            `draws`). Each env draws from its own stream of `seed`, so episode i of two
            evaluations with the same seed is the same race; `race_draws()` reads the pace and
            phase back.
        draws: what a "drawn" start draws, by name (`racesim.DRAW_OPTIONS`): gap_jitter_m
            (gap in opponent_gap_m +- this, 0.5), lateral_jitter_m (0.2), yaw_jitter_deg (3),
            pace_jitter (each opponent's cruise speed times 1 +- this, 0.05),
            decision_phase_steps (phase in 0..=this physics steps, 3).
        opponent_speed_mps: every opponent's cruise speed, m/s (default: its driver's; the
            waypoint follower's 3.4 m/s laps head_to_head in the paper's 22.5 s).
        collision: "terminate" (the paper's rule: an ego collision ends the episode) or
            "contact" (rapier2d resolves the contact: cars bump off walls, obstacles and each
            other and lose speed; the collision penalty applies and the episode goes on).
        colors: camera colors to override, by name: obstacle_rgb, opponent_rgb, each (r, g, b)
            in 0..255. The opponents wear the obstacles' red unless opponent_rgb is given (the
            paper's opponent is a dynamic obstacle; a camera agent trained among red obstacles
            never saw another color).
        vehicle_model: one of `racesim.VEHICLE_MODELS`: "kinematic" (default: the kinematic
            bicycle, no tires), "single_track" (the CommonRoad single-track model: linear tires
            with load transfer, F1TENTH parameters, RK4) or "single_track_drift" (CommonRoad's
            single-track drift model: Pacejka tires with combined slip and wheel spin, so the
            car is friction-limited and can slide and spin; its wheel spin rates are in
            `info["wheel_speed_front"]` and `info["wheel_speed_rear"]`). Same action interface.
        vehicle_params: the model's parameters to override, by name
            (`racesim.VEHICLE_PARAMS[vehicle_model]`, e.g. friction, mass_kg, cg_height_m; the
            kinematic car has none).
        sim_to_real: the ego's sim-to-real options, by name, all off by default:
            actuator_delay_steps (commands take effect this many physics steps later),
            lidar_dropout_prob (a ray reports max range), camera_noise_std (per pixel, 0-255
            units), camera_gain_spread (per-episode brightness gain in [1 - s, 1 + s]). The
            LiDAR's Gaussian range noise is lidar={"noise_std_m": ...}.
        normalized_actions: expose the action space as Box([-1, -1], [1, 1]) (the symmetric
            space RL libraries and Gymnasium's checker recommend), mapped affinely onto the
            paper's box (motor [0.005, 1], steering [-1, 1]) by the simulator's one map
            (`racesim.unit_to_box`). Default: the paper's box.
    """

    metadata = {
        "render_modes": ["rgb_array"],
        "render_fps": 25,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self,
        num_envs: int = 1,
        track: str | os.PathLike | Track = "training",
        scenario: str | None = None,
        sensors: Sequence[str] | str | None = None,
        action_repeat: int | None = None,
        max_episode_steps: int | None = None,
        reward: dict[str, float] | None = None,
        seed: int | None = None,
        render_mode: str | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        copy: bool = True,
        num_obstacles: int | None = None,
        opponents: Sequence[str] | None = None,
        opponent_gap_m: float | None = None,
        opponent_speed_mps: float | None = None,
        start: str | None = None,
        draws: dict[str, float] | None = None,
        collision: str | None = None,
        lidar: dict[str, float] | None = None,
        colors: dict[str, Sequence[int]] | None = None,
        vehicle_model: str | None = None,
        vehicle_params: dict[str, float] | None = None,
        sim_to_real: dict[str, float] | None = None,
        normalized_actions: bool = False,
    ) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"unknown render_mode {render_mode!r}; allowed: None, 'rgb_array'")
        if sensors is not None:
            sensors = _names("sensors", sensors, SENSORS)
        if opponents is not None:
            opponents = _names("opponents", opponents, DRIVERS)
        sensors = tuple(dict.fromkeys(DEFAULTS["sensors"] if sensors is None else sensors))
        mode = _autoreset_mode(autoreset_mode)
        self.metadata = {**type(self).metadata, "autoreset_mode": mode}
        self.render_mode = render_mode
        self.copy = _flag("copy", copy)
        normalized_actions = _flag("normalized_actions", normalized_actions)
        self._seed = 0 if seed is None else self._check_seed(seed)
        self.track = load_track(track)
        self._batch = Batch(
            self.track,
            num_envs,
            seed=self._seed,
            scenario=scenario,
            sensors=list(sensors),
            action_repeat=action_repeat,
            max_episode_steps=max_episode_steps,
            autoreset=_snake_case(mode),
            collision=collision,
            start=start,
            num_obstacles=num_obstacles,
            opponents=None if opponents is None else list(opponents),
            opponent_gap_m=opponent_gap_m,
            opponent_speed_mps=opponent_speed_mps,
            draws=None if draws is None else dict(draws),
            reward=None if reward is None else dict(reward),
            lidar=None if lidar is None else dict(lidar),
            colors=None if colors is None else dict(colors),
            vehicle_model=vehicle_model,
            vehicle_params=None if vehicle_params is None else dict(vehicle_params),
            sim_to_real=None if sim_to_real is None else dict(sim_to_real),
            normalized_actions=normalized_actions,
        )
        # The observation keys in the simulator's order of its sensor names.
        self.sensors = tuple(s for s in SENSORS if s in sensors)
        self.num_envs = self._batch.num_envs
        self.scenario = self._batch.scenario
        self.action_repeat = self._batch.action_repeat
        self.max_episode_steps = self._batch.max_episode_steps
        self.normalized_actions = self._batch.normalized_actions
        self.single_observation_space = self._make_obs_space()
        self.single_action_space = gym.spaces.Box(
            low=np.array(self._batch.action_low, dtype=np.float32),
            high=np.array(self._batch.action_high, dtype=np.float32),
            dtype=np.float32,
        )
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._obs = dict(self._batch.obs_arrays())
        self._final_obs = dict(self._batch.final_obs_arrays())
        self._info = dict(self._batch.info_arrays())
        self._final_info = dict(self._batch.final_info_arrays())
        self._reward, self._terminated, self._truncated = self._batch.step_arrays()
        self._all = np.ones(self.num_envs, dtype=bool)
        self._np_random_seed = self._seed

    # ----- what the environment runs with --------------------------------------------------
    @property
    def options(self) -> dict[str, Any]:
        """Every option this environment runs with, as keyword arguments of this class (the
        scenario's preset filled in): record it, or pass it back to build the same env."""
        return {**self._batch.options, "sensors": list(self.sensors)}

    @property
    def reward_terms(self) -> dict[str, float]:
        """The reward terms in effect: progress_scale, collision_penalty, steer_change_penalty."""
        return dict(self._batch.reward_terms)

    # ----- spaces -------------------------------------------------------------------------
    @property
    def lidar_angles(self) -> np.ndarray:
        """LiDAR ray angles relative to the car's heading, radians (-135 deg to +135 deg)."""
        return self._batch.lidar_angles

    @property
    def lidar_offset(self) -> float:
        """LiDAR mount point ahead of the car's reference point (rear axle center), meters."""
        return self._batch.lidar_offset

    @property
    def num_cars(self) -> int:
        """Cars per environment, the ego first."""
        return self._batch.num_cars

    def _make_obs_space(self) -> gym.spaces.Dict:
        spaces: dict[str, gym.spaces.Space] = {}
        b = self._batch
        if "lidar" in self.sensors:
            n = len(b.lidar_angles)
            spaces["lidar"] = gym.spaces.Box(0.0, b.lidar_range, (n,), np.float32)
        if "camera" in self.sensors:
            h, w = b.camera_shape
            spaces["camera"] = gym.spaces.Box(0, 255, (h, w, 3), np.uint8)
        if "occupancy" in self.sensors:
            c = b.occupancy_cells
            spaces["occupancy"] = gym.spaces.Box(0, 1, (c, c), np.uint8)
        if "state" in self.sensors:
            lo, hi = zip(*b.state_bounds, strict=True)  # one (low, high) per STATE_FIELDS entry
            spaces["state"] = gym.spaces.Box(
                np.array(lo, np.float32), np.array(hi, np.float32), dtype=np.float32
            )
        return gym.spaces.Dict(spaces)

    # ----- helpers ------------------------------------------------------------------------
    @staticmethod
    def _check_seed(seed: Any) -> int:
        if (
            isinstance(seed, bool)
            or not isinstance(seed, (int, np.integer))
            or not 0 <= seed < _SEED_MAX
        ):
            raise ValueError(f"seed must be an integer in [0, 2**63), got {seed!r}")
        return int(seed)

    def _observation(self, arrays: dict[str, np.ndarray], copy: bool) -> dict[str, np.ndarray]:
        return {k: (arrays[k].copy() if copy else arrays[k]) for k in self.single_observation_space}

    def _infos(
        self, arrays: dict[str, np.ndarray], mask: np.ndarray, copy: bool = True
    ) -> dict[str, Any]:
        infos: dict[str, Any] = {}
        for k, v in arrays.items():
            infos[k] = v.copy() if copy else v
            infos["_" + k] = mask
        return infos

    def _check_actions(self, actions: Any) -> np.ndarray:
        return check_actions(actions, (self.num_envs, 2), "actions", "(num_envs, 2)")

    # ----- Gymnasium API ------------------------------------------------------------------
    def reset(
        self, *, seed: int | Sequence[int] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Resets all environments (or those in `options["reset_mask"]`).

        `seed` reseeds every environment's stream (an int, or a list whose first entry is used
        as the base seed); `options["poses"]` places the cars: (num_envs, num_cars, 3) float64
        of (x, y, yaw) in world meters and radians, the ego first.
        """
        if isinstance(seed, (list, tuple)):
            seed = seed[0] if seed else None
        if seed is not None:
            seed = self._check_seed(seed)
            self._np_random_seed = seed
        options = dict(options or {})
        unknown = set(options) - {"reset_mask", "poses"}
        if unknown:
            raise ValueError(
                f"unknown reset options {sorted(unknown)}; allowed: 'reset_mask', 'poses'"
            )
        mask = options.get("reset_mask")
        if mask is not None:
            mask = np.asarray(mask)
            if mask.dtype != np.bool_ or mask.shape != (self.num_envs,):
                raise ValueError(
                    f"reset_mask must be a bool array of shape ({self.num_envs},), "
                    f"got {mask.dtype} {mask.shape}"
                )
        poses = options.get("poses")
        if poses is not None:
            kind = np.asarray(poses).dtype.kind
            if kind not in "fiu":
                raise TypeError(
                    "reset poses must be real numbers (int or float) of shape (num_envs, "
                    f"num_cars, 3), got dtype {np.asarray(poses).dtype}"
                )
            poses = np.ascontiguousarray(poses, dtype=np.float64)
            if poses.ndim != 3 or poses.shape[0] != self.num_envs or poses.shape[2] != 3:
                raise ValueError(
                    f"reset poses must have shape (num_envs, num_cars, 3) = ({self.num_envs}, "
                    f"num_cars, 3), one (x, y, yaw) per car, the ego first; got {poses.shape}"
                )
            if not np.all(np.isfinite(poses)):
                raise ValueError("reset poses must be finite")
        self._batch.reset(seed=seed, mask=mask, poses=poses)
        info_mask = self._all if mask is None else mask
        return self._observation(self._obs, self.copy), self._infos(self._info, info_mask)

    def step(
        self, actions: Any
    ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Steps every environment with `actions` of shape (num_envs, 2): (motor, steering).

        Finite out-of-range actions are clipped into the action box; NaN or infinite ones raise.
        """
        actions = self._check_actions(actions)
        if self.copy:
            # Fresh arrays that this step fills completely: the user's own, at no copy; the
            # reward, flags and infos come back as new arrays too.
            out = {k: np.empty_like(v) for k, v in self._obs.items()}
            reward, terminated, truncated, infos = self._batch.step(actions, out)
            obs = {k: out[k] for k in self.single_observation_space}
        else:
            self._batch.step(actions)
            obs = self._observation(self._obs, False)
            reward = self._reward.astype(np.float64)
            terminated, truncated = self._terminated, self._truncated
            infos = self._infos(self._info, self._all, False)
        if self.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP:
            done = np.logical_or(terminated, truncated)
            if done.any():
                final_obs = np.full(self.num_envs, None, dtype=object)
                for i in np.flatnonzero(done):
                    final_obs[i] = {
                        k: self._final_obs[k][i].copy() for k in self.single_observation_space
                    }
                infos["final_obs"] = final_obs
                infos["_final_obs"] = done.copy()
                infos["final_info"] = self._infos(self._final_info, done.copy())
                infos["_final_info"] = done.copy()
        return obs, reward, terminated, truncated, infos

    def car_states(self) -> np.ndarray:
        """(num_envs, num_cars, 5) float64: x, y, yaw, speed, steer of every car, the ego first."""
        return self._batch.car_states()

    def car_progress(self) -> np.ndarray:
        """(num_envs, num_cars, 4) float64: progress (laps), laps, last and best lap time (s)."""
        return self._batch.car_progress()

    @property
    def vehicle(self) -> dict[str, float]:
        """The car's geometry and limits, by name (length_m, width_m, wheelbase_m, ...)."""
        return dict(self._batch.vehicle)

    def race_draws(self) -> dict[str, np.ndarray]:
        """What each env's episode drew beside the poses (see `start`): opponent_speed_mps
        (num_envs, num_opponents) float32, each opponent's cruise speed this episode, and
        decision_phase_steps (num_envs,) int64, the physics step of the opponents' first
        decision."""
        return dict(self._batch.race_draws())

    def driver_actions(self, driver: str = "waypoint-follower") -> np.ndarray:
        """What a rule-based driver would do with every ego car now: (num_envs, 2) float32.

        `driver` is one of `racesim.DRIVERS`; those in `racesim.DRIVER_SENSORS` that need
        "lidar" need it among the sensors. The actions are in this env's action space
        (normalized when `normalized_actions`), so `env.step(env.driver_actions())` drives the
        baseline. Each environment keeps its own driver per name, whose PID state carries from
        one call to the next and is cleared at that environment's episode start.
        """
        return self._batch.driver_actions(driver)

    def render_env(self, index: int = 0) -> np.ndarray:
        """Top-down RGB frame (H, W, 3) uint8 of environment `index`."""
        if not 0 <= index < self.num_envs:
            raise ValueError(f"env index {index} out of range for num_envs = {self.num_envs}")
        return self._batch.render(index)

    def render(self) -> tuple[np.ndarray, ...] | None:
        """One top-down frame per environment (like SyncVectorEnv) in render_mode "rgb_array"."""
        if self.render_mode is None:
            gym.logger.warn("render() called without render_mode='rgb_array'; returning None")
            return None
        return tuple(self.render_env(i) for i in range(self.num_envs))

    def close_extras(self, **kwargs: Any) -> None:
        """Frees the Rust batch: every later step, reset or render raises gymnasium's
        ClosedEnvironmentError (the options and reward terms still read back)."""
        if not isinstance(self._batch, _ClosedBatch):
            self._batch = _ClosedBatch(self._batch)
