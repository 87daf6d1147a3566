"""Checkpoints and replay survive save / load / resume unchanged."""

import json

import numpy as np
import pytest
import torch

from dreamer.agent import Agent, load_checkpoint, save_checkpoint
from dreamer.config import PRESETS, Config
from dreamer.replay import Replay
from dreamer.train import train

torch.set_num_threads(1)


def _cfg(tmp_path, **kw):
    return Config(
        **{
            **PRESETS["tiny"],
            "agent": "multimodal",
            "logdir": str(tmp_path / "run"),
            "eval_every": 0,
            **kw,
        }
    )


def test_checkpoint_roundtrip_gives_identical_parameters_and_optimizer(tmp_path, dreamer_replay):
    torch.manual_seed(0)
    cfg = _cfg(tmp_path)
    agent = Agent(cfg)
    rng = np.random.default_rng(0)
    for _ in range(2):
        agent.train_step(dreamer_replay.sample(2, 6, rng))
    path = tmp_path / "ckpt.pt"
    save_checkpoint(path, agent, {"step": 123, "np_rng": json.dumps(rng.bit_generator.state)})
    assert not list(tmp_path.glob("*.tmp*"))  # the temp file was renamed away
    torch.manual_seed(1)
    other = Agent(cfg)
    extra = load_checkpoint(path, other)
    assert extra["step"] == 123 and other.updates == 2
    for (name, a), (_, b) in zip(
        agent.state_dict().items(), other.state_dict().items(), strict=True
    ):
        assert torch.equal(a, b), name
    sa, sb = agent.model_opt.state_dict()["state"], other.model_opt.state_dict()["state"]
    assert all(torch.equal(sa[k]["exp_avg"], sb[k]["exp_avg"]) for k in sa)
    # Both continue identically from the same RNG state.
    rng_b = np.random.default_rng()
    rng_b.bit_generator.state = json.loads(extra["np_rng"])
    batch_a, batch_b = dreamer_replay.sample(2, 6, rng), dreamer_replay.sample(2, 6, rng_b)
    assert all(np.array_equal(batch_a[k], batch_b[k]) for k in batch_a)


def test_replay_files_reload_identically_and_sampling_marks_episode_starts(tmp_path):
    replay = Replay(tmp_path / "replay")
    rng = np.random.default_rng(0)
    for length in (3, 5):
        ep = {
            "lidar": rng.random((length, 4)).astype(np.float32),
            "reward": np.arange(length, dtype=np.float32) + 10 * length,
            "is_first": np.eye(1, length, dtype=bool)[0],
            "is_terminal": np.zeros(length, bool),
        }
        replay.add(ep)
    assert sorted(p.name for p in (tmp_path / "replay").iterdir()) == [
        "0000000-3.npz",
        "0000001-5.npz",
    ]
    loaded = Replay(tmp_path / "replay")
    assert loaded.load() == 2
    for a, b in zip(replay.episodes, loaded.episodes, strict=True):
        assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)
    batch = loaded.sample(64, 7, np.random.default_rng(1))
    assert batch["lidar"].shape == (64, 7, 4)
    # Reward encodes (episode, step): a step follows its predecessor unless is_first is set.
    r, first = batch["reward"], batch["is_first"]
    consecutive = r[:, 1:] == r[:, :-1] + 1
    assert np.all(consecutive | first[:, 1:])
    assert np.all(~first[:, 1:] | (r[:, 1:] % 10 == 0))
    # Start steps are uniform over all 8 stored steps.
    starts = loaded.sample(4000, 1, np.random.default_rng(2))["reward"][:, 0]
    counts = np.unique(starts, return_counts=True)[1]
    assert len(counts) == 8 and counts.min() > 4000 / 8 * 0.8


def test_replay_capacity_evicts_oldest_first_and_never_overwrites_files(tmp_path):
    def episode(length, tag):
        return {
            "reward": np.full(length, tag, np.float32),
            "is_first": np.eye(1, length, dtype=bool)[0],
        }

    replay = Replay(tmp_path / "replay", capacity=10)
    for tag, length in enumerate([4, 4, 4, 12, 3]):
        replay.add(episode(length, tag))
        assert replay.steps == sum(len(e["reward"]) for e in replay.episodes)
    # 4+4+4 > 10 drops the first; the 12-step episode alone exceeds the capacity but the
    # newest is always kept; then 12 + 3 > 10 drops it.
    assert [int(e["reward"][0]) for e in replay.episodes] == [4]
    assert replay.names == ["0000004-3.npz"]
    on_disk = sorted(p.name for p in (tmp_path / "replay").glob("*.npz"))
    assert on_disk == [
        "0000000-4.npz",
        "0000001-4.npz",
        "0000002-4.npz",
        "0000003-12.npz",
        "0000004-3.npz",
    ]
    # A resume reads only the newest that fit, and numbers new files after the last one.
    resumed = Replay(tmp_path / "replay", capacity=8)
    (tmp_path / "replay" / "notes.npz").write_bytes(b"not an episode")  # ignored
    assert resumed.load() == 1 and resumed.steps == 3
    resumed.add(episode(5, 9))
    assert resumed.names == ["0000004-3.npz", "0000005-5.npz"]
    unbounded = Replay(tmp_path / "replay")
    assert unbounded.load() == 6 and unbounded.steps == 4 + 4 + 4 + 12 + 3 + 5
    with pytest.raises(ValueError, match="capacity"):
        Replay(None, capacity=0)


def test_resume_continues_with_identical_parameters_and_replay(tmp_path):
    cfg = _cfg(tmp_path, steps=300)
    first = train(cfg)
    logdir = tmp_path / "run"
    ckpt = torch.load(logdir / "checkpoint.pt", weights_only=True)
    files_before = sorted(p.name for p in (logdir / "replay").glob("*.npz"))
    assert len(files_before) == first["episodes"] > 0
    probe = Agent(cfg)
    load_checkpoint(logdir / "checkpoint.pt", probe)
    assert all(torch.equal(v, ckpt["agent"][k]) for k, v in probe.state_dict().items())
    resumed = train(Config(**{**cfg.__dict__, "steps": 600, "resume": True}))
    assert resumed["step"] >= 600 and resumed["updates"] > first["updates"]
    files_after = sorted(p.name for p in (logdir / "replay").glob("*.npz"))
    assert files_after[: len(files_before)] == files_before
    assert resumed["episodes"] == len(files_after)
    steps = [json.loads(line)["step"] for line in (logdir / "metrics.jsonl").open()]
    assert steps == sorted(steps)  # the resumed run appends after the first one
