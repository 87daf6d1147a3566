"""The agent's side of the env contract, on the real racesim env: the observations each variant
asks for, the [-1, 1] <-> action-box map read from the env's space, and the lap-time info."""

import numpy as np
import pytest

from dreamer.agent import from_env_action, to_env_action
from dreamer.config import AGENTS, PRESETS, Config, needed_sensors
from dreamer.envs import make_env
from dreamer.train import lap_time
from dreamer.world_model import LIDAR_RAYS

racesim = pytest.importorskip("racesim")


@pytest.mark.parametrize("agent", AGENTS)
def test_each_variant_gets_the_observations_it_encodes_and_decodes(agent):
    cfg = Config(**{**PRESETS["tiny"], "agent": agent})
    keys = needed_sensors(cfg)
    env = make_env(2, sensors=keys, action_repeat=4, max_episode_steps=50, seed=0)
    obs, _ = env.reset(seed=0)
    assert set(obs) == set(keys) == set(env.single_observation_space.spaces)
    shapes = {
        "lidar": ((2, LIDAR_RAYS), np.float32),
        "camera": ((2, 64, 64, 3), np.uint8),
        "occupancy": ((2, 64, 64), np.uint8),
    }
    for k in keys:
        assert (obs[k].shape, obs[k].dtype) == shapes[k], k
        assert env.observation_space[k].contains(obs[k]), k
    frame = env.render()  # top-down frames for the evaluation video
    assert frame is not None and np.asarray(frame).shape[-1] == 3
    env.close()


def test_action_map_spans_exactly_the_envs_action_box():
    env = make_env(3, sensors=("lidar",), action_repeat=1, max_episode_steps=10)
    space = env.single_action_space
    low, high = space.low, space.high
    corners = np.array([[-1.0, -1.0], [1.0, 1.0], [0.0, 0.0]], np.float32)
    mapped = to_env_action(corners, low, high)
    np.testing.assert_array_equal(mapped[0], low)
    np.testing.assert_array_equal(mapped[1], high)
    np.testing.assert_allclose(mapped[2], 0.5 * (low + high), rtol=1e-6)
    rng = np.random.default_rng(0)
    a = rng.uniform(-1.0, 1.0, (64, 2)).astype(np.float32)
    env_a = to_env_action(a, low, high)
    assert all(space.contains(x) for x in env_a)
    np.testing.assert_allclose(from_env_action(env_a, low, high), a, atol=1e-6)
    # Beyond [-1, 1] the agent's action is clipped onto the box, never outside it.
    np.testing.assert_array_equal(to_env_action(4.0 * corners[:2], low, high), mapped[:2])
    env.close()


def test_lap_time_is_nan_until_the_first_lap_then_the_best_lap():
    env = make_env(1, sensors=("lidar",), action_repeat=4, max_episode_steps=20000, seed=0)
    env.reset(seed=0)
    info, laps = {}, []
    for _ in range(5000):  # the waypoint follower laps the training track in ~30 s
        action = env.driver_actions("waypoint-follower")
        if len(laps) == 2:  # the third lap at half the speed: slower than both before it
            action[:, 0] *= 0.5
        _, _, term, trunc, info = env.step(action)
        assert not term[0] and not trunc[0]
        if info["laps"][0] == 0:
            assert np.isnan(lap_time(info, 0))
        elif info["laps"][0] > len(laps):
            laps.append(float(info["last_lap_time"][0]))
            assert 0.0 < lap_time(info, 0) <= info["time"][0]
            if len(laps) == 3:
                break
    assert len(laps) == 3 and laps[2] > max(laps[:2])
    # the best lap, not the last one (nor the first, from the standing start)
    assert lap_time(info, 0) == pytest.approx(min(laps)) and lap_time(info, 0) < laps[2]
    env.close()


def test_the_agents_lidar_size_and_scale_are_the_envs_space():
    """The encoder's input size, the [-0.5, 0.5] scaling and the video's LiDAR panel use the
    simulator's ray count and range, read from racesim, never re-typed (1080 rays, 15 m)."""
    from dreamer.networks import LIDAR_MAX_M, scale_lidar
    from dreamer.video import LIDAR_VIEW_M

    env = make_env(1, sensors=("lidar",), action_repeat=1, max_episode_steps=10)
    space = env.single_observation_space["lidar"]
    env.close()
    assert space.shape == (LIDAR_RAYS,) == (1080,)
    assert float(space.high.max()) == LIDAR_MAX_M == LIDAR_VIEW_M == 15.0
    torch = pytest.importorskip("torch")
    ends = scale_lidar(torch.tensor([0.0, LIDAR_MAX_M]))
    assert ends.tolist() == [-0.5, 0.5]
