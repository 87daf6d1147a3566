"""Shared fixtures (dreamer_* entries belong to the Dreamer agent's tests)."""

import numpy as np
import pytest


def _dreamer_collect(num_envs: int, steps: int, seed: int):
    """Random-action episodes from the fake env in a memory-only Replay."""
    from dreamer.agent import to_env_action
    from dreamer.envs import FakeRaceVectorEnv
    from dreamer.replay import Replay
    from dreamer.train import EpisodeBuilder

    keys = ("lidar", "camera", "occupancy")
    env = FakeRaceVectorEnv(num_envs, keys, action_repeat=4, max_episode_steps=400, seed=seed)
    rng = np.random.default_rng(seed)
    replay = Replay(None)
    obs, _ = env.reset(seed=seed)
    builders = [EpisodeBuilder({k: obs[k][i] for k in keys}, keys) for i in range(num_envs)]
    pending = np.zeros(num_envs, bool)
    low, high = env.single_action_space.low, env.single_action_space.high
    for _ in range(steps):
        action = rng.uniform(-1, 1, (num_envs, 2)).astype(np.float32)
        action[:, 0] = rng.uniform(0.0, 0.3, num_envs)  # slow enough to survive a while
        action[:, 1] = rng.uniform(0.0, 0.6, num_envs)  # mostly turning left, like the track
        obs, reward, term, trunc, _ = env.step(to_env_action(action, low, high))
        for i in range(num_envs):
            o = {k: obs[k][i] for k in keys}
            if pending[i]:
                builders[i] = EpisodeBuilder(o, keys)
                continue
            builders[i].add(o, action[i], float(reward[i]), False, bool(term[i]))
            if term[i] or trunc[i]:
                replay.add(builders[i].finish())
        pending = term | trunc
    return replay


@pytest.fixture(scope="session")
def dreamer_replay():
    """A small in-memory replay of fake-env episodes (random actions)."""
    return _dreamer_collect(num_envs=4, steps=150, seed=0)
