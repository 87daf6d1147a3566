"""End-to-end `dreamer.train` of every variant for a few hundred env steps on the tiny preset."""

import json

import imageio.v3 as iio
import numpy as np
import pytest
import torch

from dreamer.config import AGENTS, DECODED_TARGETS, ENCODED_SENSORS, load_config, parse_config
from dreamer.fileio import read_jsonl
from dreamer.train import train

torch.set_num_threads(1)


@pytest.mark.slow
@pytest.mark.parametrize("agent", AGENTS)
def test_train_every_variant_end_to_end(agent, tmp_path):
    logdir = tmp_path / agent
    cfg = parse_config(
        [
            "--preset",
            "tiny",
            "--agent",
            agent,
            "--steps",
            "400",
            "--logdir",
            str(logdir),
            "--action-repeat",
            "4",
            "--max-episode-steps",
            "100",
        ]
    )
    summary = train(cfg)
    # 2 envs x repeat 4 = 8 steps per env step. The pretrain updates run at the first step E
    # past the prefill (100) with a finished episode; from E on, train_steps every 100 steps
    # (the phases caught up at each step): floor((400 - E) / 100) phases by the end.
    assert summary["step"] == 400
    assert load_config(logdir / "config.json") == cfg
    rows = read_jsonl(logdir / "metrics.jsonl")
    first_episode = min(r["step"] for r in rows if r["kind"] == "episode")
    pretrained_at = max(first_episode, 104)
    phases = (400 - pretrained_at) // cfg.train_every
    assert summary["updates"] == cfg.pretrain + phases * cfg.train_steps
    kinds = {r["kind"] for r in rows}
    assert {"train", "perf", "eval"} <= kinds
    train_rows = [r for r in rows if r["kind"] == "train"]
    assert all(np.isfinite(r["model_loss"]) and r["kl"] >= 0 for r in train_rows)
    keys = set(ENCODED_SENSORS[agent] + DECODED_TARGETS[agent])
    episodes = sorted((logdir / "replay").glob("*.npz"))
    assert len(episodes) == summary["episodes"]
    with np.load(episodes[0]) as ep:
        assert set(ep.files) == keys | {"action", "reward", "is_first", "is_terminal"}
        assert ep["is_first"][0] and not ep["is_first"][1:].any()
        assert ep["is_terminal"][-1] or len(ep["reward"]) == 100 // 4 + 1
    videos = sorted((logdir / "videos").glob("*.gif"))
    assert videos and iio.imread(videos[-1]).shape[0] == cfg.video_frames
    assert (logdir / "checkpoint.pt").exists()


def test_reward_flags_reach_the_simulator_and_are_recorded(tmp_path):
    """--steer-penalty etc. override the scenario's reward in the env the agent trains in; the
    terms in effect (racesim's preset for the rest) are written to env.json."""
    from dreamer.runfolder import open_run

    def terms(*flags: str) -> dict:
        logdir = tmp_path / str(len(list(tmp_path.iterdir())))
        base = ["--preset", "tiny", "--agent", "lidar", "--logdir", str(logdir)]
        cfg = parse_config([*base, *flags])
        run = open_run(cfg)
        for env in (run.env, run.eval_env, run.select_env):
            if env is not None:
                assert env.reward_terms == run.env.reward_terms  # one reward for all three
                env.close()
        return json.loads((logdir / "env.json").read_text())["reward"]

    # The paper's rewards: single-agent without, multi-agent with the steering term.
    assert terms("--scenario", "single")["steer_change_penalty"] == 0.0
    obstacles = terms("--scenario", "obstacles")
    assert obstacles == {
        "progress_scale": 100.0,
        "collision_penalty": -1.0,
        "steer_change_penalty": 0.1,
    }
    custom = terms("--scenario", "obstacles", "--steer-penalty", "0.3", "--collision-penalty", "-2")
    assert custom == {**obstacles, "steer_change_penalty": 0.3, "collision_penalty": -2.0}
