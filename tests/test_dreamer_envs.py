"""The fake env honors the racesim contract: spaces, reward, NEXT_STEP autoreset, LiDAR."""

import numpy as np
import pytest

from dreamer.envs import FakeRaceVectorEnv, make_env


def test_spaces_and_lidar_match_corridor_geometry():
    env = FakeRaceVectorEnv(1, action_repeat=1, seed=0)
    obs, _ = env.reset(seed=0)
    assert env.observation_space["lidar"].shape == (1, 1080)
    assert obs["camera"].shape == (1, 64, 64, 3) and obs["camera"].dtype == np.uint8
    assert obs["occupancy"].shape == (1, 64, 64) and obs["occupancy"].dtype == np.uint8
    # Put the car at radius 5 heading +y at (5, 0): the mount is 0.27 m ahead at (5, 0.27).
    env._x[:], env._y[:], env._yaw[:] = 5.0, 0.0, np.pi / 2
    lidar = env._observe()["lidar"][0]
    mount = np.array([5.0, 0.27])
    right = 1080 // 6  # beam at -90 deg: -135 + 180 * (270 / 1079) ~ -90.03 deg
    angle = np.pi / 2 + env._beams[right]
    d = np.array([np.cos(angle), np.sin(angle)])
    b = mount @ d
    expected = -b + np.sqrt(b * b - (mount @ mount - 36.0))  # outer circle radius 6
    assert lidar[right] == pytest.approx(expected, abs=1e-4)
    assert lidar.max() <= 15.0


def test_reward_is_progress_and_autoreset_is_next_step():
    env = FakeRaceVectorEnv(2, action_repeat=4, max_episode_steps=2000, seed=1)
    env.reset(seed=1)
    progress0 = env._progress.copy()
    actions = np.array([[0.4, 0.157], [1.0, 0.0]], np.float32)  # circle vs straight into a wall
    total = np.zeros(2)
    crashed_at = None
    for i in range(100):
        _, reward, term, trunc, info = env.step(actions)
        total += reward
        if term[1]:
            crashed_at = i
            assert info["collision"][1]
            # Reward = 100 * progress delta - 1 on the collision step.
            assert total[1] == pytest.approx(
                100 * (info["progress"][1] - progress0[1]) - 1, abs=1e-3
            )
            break
    assert crashed_at is not None
    obs, reward, term, trunc, info = env.step(actions)
    assert reward[1] == 0.0 and not term[1] and not trunc[1]  # the reset step
    assert info["progress"][1] == 0.0
    total += reward
    assert total[0] == pytest.approx(100 * (info["progress"][0] - progress0[0]), abs=1e-3)


def test_factory_refuses_unknown_kind():
    with pytest.raises(ValueError, match="warp"):
        make_env("warp", 1)
