"""Shared fixtures and helpers (dreamer_* entries belong to the Dreamer agent's tests)."""

import json
import subprocess
import sys
import textwrap

import numpy as np
import pytest


def _dreamer_collect(num_envs: int, steps: int, seed: int):
    """Random-action episodes of the racesim env on the training track in a memory-only Replay.

    The cars drive slowly, steering at random a little: most reach the 4 s time limit (100 agent
    steps), some hit a wall first.
    """
    from dreamer.agent import to_env_action
    from dreamer.envs import make_env
    from dreamer.replay import Replay
    from dreamer.train import EpisodeBuilder

    keys = ("lidar", "camera", "occupancy")
    env = make_env(num_envs, "training", "single", keys, 4, max_episode_steps=400, seed=seed)
    rng = np.random.default_rng(seed)
    replay = Replay(None)
    obs, _ = env.reset(seed=seed)
    builders = [EpisodeBuilder({k: obs[k][i] for k in keys}, keys) for i in range(num_envs)]
    pending = np.zeros(num_envs, bool)
    low, high = env.single_action_space.low, env.single_action_space.high
    for _ in range(steps):
        action = np.stack(
            [rng.uniform(-0.6, -0.2, num_envs), rng.uniform(-0.5, 0.5, num_envs)], -1
        ).astype(np.float32)  # (N, 2) in [-1, 1]: 1-2 m/s, steering up to half the lock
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
    env.close()
    return replay


@pytest.fixture(scope="session")
def dreamer_replay():
    """A small in-memory replay of racesim episodes (random actions)."""
    return _dreamer_collect(num_envs=4, steps=150, seed=0)


def make_tiny_run(logdir, agent: str = "multimodal", seed: int = 0, episodes: int = 12):
    """An untrained tiny-preset run directory: config.json, checkpoint.pt, metrics.jsonl.

    The metrics hold `episodes` episode rows whose progress rises linearly with the step, so
    learning-curve code has a known answer: progress = seed * 0.01 + step / 10_000.
    """
    import json
    from pathlib import Path

    import torch

    from dreamer.agent import Agent
    from dreamer.checkpoint import save_checkpoint
    from dreamer.config import parse_config

    logdir = Path(logdir)
    logdir.mkdir(parents=True, exist_ok=True)
    cfg = parse_config(
        ["--agent", agent, "--preset", "tiny", "--seed", str(seed), "--logdir", str(logdir)],
        cuda_available=False,
    )
    torch.manual_seed(seed)
    model = Agent(cfg, "cpu")
    (logdir / "config.json").write_text(cfg.to_json())
    save_checkpoint(logdir / "checkpoint.pt", model, {"step": 0, "last_train": 0, "episodes": 0})
    with (logdir / "metrics.jsonl").open("w") as f:
        for k in range(episodes):
            step = 1000 * (k + 1)
            row = {"kind": "episode", "step": step, "updates": k, "time_s": float(k)}
            row.update(progress=seed * 0.01 + step / 10_000, collision=0.0, **{"return": 1.0})
            f.write(json.dumps(row) + "\n")
    return logdir


@pytest.fixture(scope="session")
def tiny_multimodal_run(tmp_path_factory):
    """An untrained tiny multimodal agent's run directory (see make_tiny_run)."""
    return make_tiny_run(tmp_path_factory.mktemp("tiny_multimodal"), "multimodal")


# -- bad-input suites: each case in its own interpreter ---------------------------------------
TIMEOUT_S = 180
"""Per subprocess: generous for a loaded 2-core machine, still a failure instead of a hang."""

PRELUDE = """
import json, sys, warnings
def report(fn):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            value = fn()
        except BaseException as err:
            out = {"type": type(err).__name__, "mro": [c.__name__ for c in type(err).__mro__],
                   "message": str(err)}
        else:
            out = {"type": None, "value": value}
    out["warnings"] = [str(w.message) for w in caught]
    print("RESULT " + json.dumps(out, default=str))
"""


def run_python(code: str, timeout: float = TIMEOUT_S) -> dict:
    """Run `code` (which calls report(fn)) in a fresh interpreter; its report as a dict.

    An abort (non-zero exit) or a hang (past `timeout` seconds) fails the calling test.
    """
    proc = subprocess.run(
        [sys.executable, "-c", PRELUDE + textwrap.dedent(code)],
        capture_output=True,
        text=True,
        timeout=timeout,
    )
    assert proc.returncode == 0, f"exit {proc.returncode} (abort?):\n{proc.stderr[-3000:]}"
    lines = [line for line in proc.stdout.splitlines() if line.startswith("RESULT ")]
    assert lines, f"no report:\n{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}"
    return json.loads(lines[-1][len("RESULT ") :])


class Scripted:
    """A controller holding one action (motor, steering) in the env's box."""

    def __init__(self, motor, steer, action_repeat=4):
        self.name, self.sensors, self.decoded = "scripted", (), ()
        self.action = np.array([motor, steer], np.float32)
        self.action_repeat = action_repeat

    def reset(self, n):
        pass

    def act(self, env, obs, is_first):
        return np.tile(self.action, (env.num_envs, 1))
