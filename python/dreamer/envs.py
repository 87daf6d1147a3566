"""Environment factory: racesim.RaceVectorEnv when installed, else (only when asked) a small fake.

The fake is a car on an analytic circular corridor that honors the racesim contract (spaces,
NEXT_STEP autoreset, reward, infos) so the agent's training loop and tests run without the
simulator. It is deliberately tiny: not a simulator.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

ACTION_LOW = np.array([0.005, -1.0], np.float32)
"""Lower corner of the action box: motor, steering."""
ACTION_HIGH = np.array([1.0, 1.0], np.float32)
"""Upper corner of the action box: motor, steering."""
LIDAR_RANGE_M = 15.0
"""Maximum LiDAR range (the observation space's upper bound)."""


def make_env(
    kind: str,
    num_envs: int,
    track: str = "training",
    scenario: str = "single",
    sensors: tuple[str, ...] = ("lidar", "camera", "occupancy", "state"),
    action_repeat: int = 4,
    max_episode_steps: int = 2000,
    seed: int = 0,
) -> VectorEnv:
    """Build the vector env: `racesim` (or `auto`) gives racesim.RaceVectorEnv, `fake` the fake."""
    if kind in ("auto", "racesim"):
        try:
            import racesim  # noqa: PLC0415
        except ImportError as err:
            raise RuntimeError(
                f"env {kind!r} needs the racesim package (maturin develop); import failed: {err}. "
                "Use --env fake only for tests."
            ) from err
        return racesim.RaceVectorEnv(
            num_envs,
            track=track,
            scenario=scenario,
            sensors=tuple(sensors),
            action_repeat=action_repeat,
            max_episode_steps=max_episode_steps,
            seed=seed,
            render_mode="rgb_array",
        )
    if kind == "fake":
        return FakeRaceVectorEnv(num_envs, sensors, action_repeat, max_episode_steps, seed)
    raise ValueError(f"env kind {kind!r} is not one of ('auto', 'racesim', 'fake')")


def _ray_circle(px, py, dx, dy, radius, inside: bool):
    """Distance along unit rays (p + t d) to a circle at the origin; inf where missed."""
    b = px * dx + py * dy  # (..., R)
    c = px * px + py * py - radius * radius  # (..., R)
    disc = b * b - c
    root = np.sqrt(np.maximum(disc, 0.0))
    if inside:  # p inside the circle: the far root always exists
        return -b + root
    t = -b - root
    return np.where((disc >= 0.0) & (t > 0.0), t, np.inf)


class FakeRaceVectorEnv(VectorEnv):
    """A car on a circular corridor (inner radius 4 m, outer 6 m), counter-clockwise laps."""

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": ["rgb_array"]}
    R_IN, R_OUT, DT, WHEELBASE, MAX_SPEED, MAX_STEER = 4.0, 6.0, 0.01, 0.33, 5.0, 0.4189
    CAR_HALF_WIDTH, LIDAR_OFFSET, NUM_RAYS = 0.2, 0.27, 1080

    def __init__(
        self,
        num_envs: int,
        sensors: tuple[str, ...] = ("lidar", "camera", "occupancy", "state"),
        action_repeat: int = 4,
        max_episode_steps: int = 2000,
        seed: int = 0,
    ) -> None:
        if num_envs <= 0 or action_repeat <= 0 or max_episode_steps <= 0:
            raise ValueError(
                f"num_envs {num_envs}, action_repeat {action_repeat}, max_episode_steps "
                f"{max_episode_steps} must all be positive"
            )
        self.num_envs = num_envs
        self.sensors = tuple(sensors)
        self.action_repeat = action_repeat
        self.max_episode_steps = max_episode_steps
        self.render_mode = "rgb_array"
        spaces: dict[str, gym.Space] = {
            "lidar": gym.spaces.Box(0.0, LIDAR_RANGE_M, (self.NUM_RAYS,), np.float32),
            "camera": gym.spaces.Box(0, 255, (64, 64, 3), np.uint8),
            "occupancy": gym.spaces.Box(0, 1, (64, 64), np.uint8),
            "state": gym.spaces.Box(-np.inf, np.inf, (2,), np.float32),
        }
        unknown = [s for s in self.sensors if s not in spaces]
        if unknown:
            raise ValueError(f"sensors {unknown} unknown; allowed: {list(spaces)}")
        self.single_observation_space = gym.spaces.Dict({s: spaces[s] for s in self.sensors})
        self.single_action_space = gym.spaces.Box(ACTION_LOW, ACTION_HIGH, (2,), np.float32)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._rng = np.random.default_rng(seed)
        n = num_envs
        self._x, self._y, self._yaw = np.zeros(n), np.zeros(n), np.zeros(n)
        self._v, self._steer, self._theta = np.zeros(n), np.zeros(n), np.zeros(n)
        self._progress, self._t = np.zeros(n), np.zeros(n, np.int64)
        self._lap_start, self._laps = np.zeros(n, np.int64), np.zeros(n, np.int64)
        self._needs_reset = np.zeros(n, bool)
        beams = np.linspace(-0.75 * np.pi, 0.75 * np.pi, self.NUM_RAYS)
        self._beams = beams  # (1080,)
        self._cam_angles = np.linspace(np.pi / 4, -np.pi / 4, 64)  # (64,) left to right
        cells = (31.5 - np.arange(64)) * (10.0 / 64)
        self._grid_fwd, self._grid_left = np.meshgrid(cells, cells, indexing="ij")  # (64, 64)

    # -- gymnasium API --------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Reset every env; returns the batched observation and empty infos."""
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        self._reset_envs(np.ones(self.num_envs, bool))
        return self._observe(), self._infos(np.zeros(self.num_envs, bool))

    def step(self, actions):
        """Advance every env by `action_repeat` physics steps (NEXT_STEP autoreset)."""
        actions = np.asarray(actions, np.float64).reshape(self.num_envs, 2)
        motor = np.clip(actions[:, 0], ACTION_LOW[0], ACTION_HIGH[0])
        steer_cmd = np.clip(actions[:, 1], -1.0, 1.0) * self.MAX_STEER
        resetting = self._needs_reset.copy()
        start_progress = self._progress.copy()
        collided = np.zeros(self.num_envs, bool)
        for _ in range(self.action_repeat):
            live = ~resetting & ~collided & (self._t < self.max_episode_steps)
            self._physics(motor, steer_cmd, live)
            collided |= live & self._collided()
        self._reset_envs(resetting)
        reward = 100.0 * (self._progress - start_progress) - collided.astype(np.float64)
        reward[resetting] = 0.0
        terminated = collided & ~resetting
        truncated = (self._t >= self.max_episode_steps) & ~terminated & ~resetting
        self._needs_reset = terminated | truncated
        return (
            self._observe(),
            reward.astype(np.float32),
            terminated,
            truncated,
            self._infos(collided & ~resetting),
        )

    def render(self):
        """A 128 x 128 top-down RGB view of env 0."""
        size, scale = 128, 128 / 14.0
        coords = (np.arange(size) + 0.5) / scale - 7.0
        gx, gy = np.meshgrid(coords, -coords)  # (128, 128)
        r = np.hypot(gx, gy)
        img = np.full((size, size, 3), 30, np.uint8)
        img[(r >= self.R_IN) & (r <= self.R_OUT)] = (110, 110, 110)
        car = np.hypot(gx - self._x[0], gy - self._y[0]) < 0.35
        img[car] = (230, 40, 40)
        return img

    # -- internals ------------------------------------------------------------------------------
    def _reset_envs(self, mask: np.ndarray) -> None:
        k = int(mask.sum())
        if k == 0:
            return
        theta = self._rng.uniform(0.0, 2.0 * np.pi, k)
        radius = 0.5 * (self.R_IN + self.R_OUT) + self._rng.uniform(-0.2, 0.2, k)
        self._x[mask], self._y[mask] = radius * np.cos(theta), radius * np.sin(theta)
        self._yaw[mask] = theta + np.pi / 2 + self._rng.uniform(-0.1, 0.1, k)
        self._v[mask], self._steer[mask], self._theta[mask] = 0.0, 0.0, theta
        self._progress[mask], self._t[mask] = 0.0, 0
        self._lap_start[mask], self._laps[mask] = 0, 0
        self._needs_reset[mask] = False

    def _physics(self, motor, steer_cmd, live) -> None:
        accel = np.clip((motor * self.MAX_SPEED - self._v) / 0.25, -9.5, 7.5)
        dsteer = np.clip(steer_cmd - self._steer, -3.2 * self.DT, 3.2 * self.DT)
        v = np.where(live, self._v + accel * self.DT, self._v)
        self._steer = np.where(live, self._steer + dsteer, self._steer)
        self._x = np.where(live, self._x + v * np.cos(self._yaw) * self.DT, self._x)
        self._y = np.where(live, self._y + v * np.sin(self._yaw) * self.DT, self._y)
        yaw_rate = v / self.WHEELBASE * np.tan(self._steer)
        self._yaw = np.where(live, self._yaw + yaw_rate * self.DT, self._yaw)
        self._v = v
        theta = np.arctan2(self._y, self._x)
        dtheta = (theta - self._theta + np.pi) % (2.0 * np.pi) - np.pi
        self._progress += np.where(live, dtheta / (2.0 * np.pi), 0.0)
        self._theta = theta
        self._t += live
        laps = np.floor(np.maximum(self._progress, 0.0)).astype(np.int64)
        new_lap = laps > self._laps
        self._lap_start = np.where(new_lap, self._t, self._lap_start)
        self._laps = np.maximum(laps, self._laps)

    def _collided(self) -> np.ndarray:
        cx = self._x + 0.165 * np.cos(self._yaw)
        cy = self._y + 0.165 * np.sin(self._yaw)
        r = np.hypot(cx, cy)
        return (r < self.R_IN + self.CAR_HALF_WIDTH) | (r > self.R_OUT - self.CAR_HALF_WIDTH)

    def _ranges(self, rel_angles: np.ndarray, offset: float) -> tuple[np.ndarray, np.ndarray]:
        px = (self._x + offset * np.cos(self._yaw))[:, None]  # (N, 1)
        py = (self._y + offset * np.sin(self._yaw))[:, None]  # (N, 1)
        ang = self._yaw[:, None] + rel_angles[None, :]  # (N, R)
        dx, dy = np.cos(ang), np.sin(ang)
        outer = _ray_circle(px, py, dx, dy, self.R_OUT, inside=True)  # (N, R)
        inner = _ray_circle(px, py, dx, dy, self.R_IN, inside=False)  # (N, R)
        return np.minimum(outer, inner), inner < outer

    def _observe(self) -> dict[str, np.ndarray]:
        obs: dict[str, np.ndarray] = {}
        if "lidar" in self.sensors:
            ranges, _ = self._ranges(self._beams, self.LIDAR_OFFSET)
            obs["lidar"] = np.minimum(ranges, LIDAR_RANGE_M).astype(np.float32)  # (N, 1080)
        if "camera" in self.sensors:
            obs["camera"] = self._camera()  # (N, 64, 64, 3)
        if "occupancy" in self.sensors:
            cos, sin = np.cos(self._yaw)[:, None, None], np.sin(self._yaw)[:, None, None]
            wx = self._x[:, None, None] + cos * self._grid_fwd - sin * self._grid_left
            wy = self._y[:, None, None] + sin * self._grid_fwd + cos * self._grid_left
            r = np.hypot(wx, wy)  # (N, 64, 64)
            obs["occupancy"] = ((r >= self.R_IN) & (r <= self.R_OUT)).astype(np.uint8)
        if "state" in self.sensors:
            obs["state"] = np.stack([self._v, self._steer], -1).astype(np.float32)  # (N, 2)
        return obs

    def _camera(self) -> np.ndarray:
        dist, inner = self._ranges(self._cam_angles, self.LIDAR_OFFSET)  # (N, 64)
        depth = np.maximum(dist * np.cos(self._cam_angles)[None, :], 0.05)
        half = np.minimum(16.0 / depth, 32.0)  # (N, 64) half wall height in pixels
        rows = (np.arange(64) + 0.5 - 32.0)[None, :, None]  # (1, 64, 1)
        wall = np.abs(rows) < half[:, None, :]  # (N, 64, 64)
        sky = rows < 0
        img = np.empty((self.num_envs, 64, 64, 3), np.uint8)
        img[...] = np.where(sky[..., None], np.uint8(150), np.uint8(70))
        color = np.where(inner[..., None], [[[240, 240, 240]]], [[[200, 40, 40]]])  # (N, 64, 3)
        shade = np.clip(1.2 - depth / 15.0, 0.2, 1.0)[..., None]  # (N, 64, 1)
        wall_rgb = (color * shade).astype(np.uint8)[:, None, :, :]  # (N, 1, 64, 3)
        img = np.where(wall[..., None], wall_rgb, img)
        return img.astype(np.uint8)

    def _infos(self, collided: np.ndarray) -> dict[str, Any]:
        ones = np.ones(self.num_envs, bool)
        lap_time = np.where(self._laps > 0, self._lap_start * self.DT, np.nan)
        return {
            "progress": self._progress.copy(),
            "_progress": ones,
            "lap_count": self._laps.copy(),
            "_lap_count": ones,
            "collision": collided.copy(),
            "_collision": ones,
            "lap_time": lap_time,
            "_lap_time": ones,
        }
