"""racesim with the libraries users bring: Stable-Baselines3, Gymnasium's RecordVideo, videos."""

from __future__ import annotations

import gymnasium as gym
import imageio.v2 as imageio
import numpy as np
import pytest

import racesim
from racesim.vector import RaceVectorEnv
from racesim.video import VideoRecorder

FAST = dict(lidar={"num_rays": 109})


def test_single_env_passes_sb3_check_env():
    from stable_baselines3.common.env_checker import check_env

    env = racesim.RaceEnv(sensors=("lidar", "state"), normalized_actions=True, **FAST)
    check_env(env, warn=True)


def test_sb3_vec_env_resets_in_step_with_terminal_observation():
    from racesim.sb3 import make_sb3_vec_env

    venv = make_sb3_vec_env(2, keys=("lidar",), seed=0, **FAST)
    assert venv.observation_space.shape == (109,)
    obs = venv.reset()
    assert obs.shape == (2, 109)
    crash = np.tile([[1.0, 1.0]], (2, 1))  # normalized: full motor, full left
    for _ in range(400):
        obs, rewards, dones, infos = venv.step(crash)
        if dones.any():
            i = int(np.flatnonzero(dones)[0])
            term = infos[i]["terminal_observation"]
            assert term.shape == (109,) and not np.array_equal(term, obs[i])
            assert infos[i]["TimeLimit.truncated"] is False and infos[i]["collision"]
            assert infos[i]["agent_steps"] > 0, "the info is the final step's (SB3 convention)"
            return
    pytest.fail("no episode ended")


@pytest.mark.slow
def test_readme_ppo_example_trains():
    import torch
    from stable_baselines3 import PPO

    from racesim.sb3 import make_sb3_vec_env

    venv = make_sb3_vec_env(8, keys=("lidar",), track="training", action_repeat=8, seed=0)
    model = PPO("MlpPolicy", venv, n_steps=128, batch_size=256, n_epochs=2, seed=0, device="cpu")
    before = {k: v.clone() for k, v in model.policy.state_dict().items()}
    model.learn(total_timesteps=3072)
    assert model.num_timesteps >= 3072
    # it learned: every gradient step moved the policy and the value net's weights
    moved = [k for k, v in model.policy.state_dict().items() if not torch.equal(v, before[k])]
    assert any("policy_net" in k for k in moved) and any("value_net" in k for k in moved)
    assert model._n_updates == 3 * 2  # 3 rollouts of 8 x 128 steps, 2 epochs each
    assert len(model.ep_info_buffer) > 0, "episodes finished and were logged"
    action, _ = model.predict(venv.reset(), deterministic=True)
    assert action.shape == (8, 2) and np.all(np.abs(action) <= 1.0)


def test_vector_env_video_helper_writes_decodable_frames(tmp_path):
    env = RaceVectorEnv(3, scenario="obstacles", sensors=("lidar",), seed=1, **FAST)
    env.reset(seed=1)
    path = tmp_path / "env2.gif"
    rec = VideoRecorder(env, index=2, path=path, fps=10)
    rec.capture()
    for _ in range(11):
        env.step(np.tile([[0.5, 0.0]], (3, 1)).astype(np.float32))
        rec.capture()
    assert rec.close() == path
    frames = imageio.mimread(path)
    assert len(frames) == 12
    assert frames[0].shape[:2] == env.render_env(2).shape[:2]
    with pytest.raises(ValueError, match=r"\.mp4 or \.gif"):
        VideoRecorder(env, 0, tmp_path / "x.avi")
    with pytest.raises(ValueError, match="out of range"):
        VideoRecorder(env, 3, path)


def test_gymnasium_record_video_on_single_env(tmp_path):
    env = gym.make("racesim/Race-v0", render_mode="rgb_array", sensors=("state",))
    env = gym.wrappers.RecordVideo(
        env, str(tmp_path / "videos"), episode_trigger=lambda e: True, disable_logger=True
    )
    env.reset(seed=0)
    for _ in range(30):
        env.step(np.array([0.5, 0.0], np.float32))
    env.close()
    videos = list((tmp_path / "videos").glob("*.mp4"))
    assert len(videos) == 1
    reader = imageio.get_reader(videos[0])
    assert sum(1 for _ in reader) == 31  # the reset frame and one per step
