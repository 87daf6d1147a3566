"""Checkpoints and replay survive save / load / resume unchanged."""

import copy
import json

import numpy as np
import pytest
import torch

from dreamer.agent import Agent
from dreamer.checkpoint import load_agent, load_checkpoint, save_checkpoint
from dreamer.config import PRESETS, Config
from dreamer.fileio import read_jsonl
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


@pytest.mark.determinism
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


def test_load_agent_acts_with_the_saved_weights_and_refuses_to_train(tmp_path, dreamer_replay):
    """load_agent builds an agent that only acts (no optimizers): every tensor of the trained
    agent's state, its update count, and nothing that could train or overwrite the run."""
    torch.manual_seed(0)
    cfg = _cfg(tmp_path)
    agent = Agent(cfg)
    agent.train_step(dreamer_replay.sample(2, 6, np.random.default_rng(0)))
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.json").write_text(cfg.to_json())
    save_checkpoint(run / "checkpoint.pt", agent, {"step": 7})
    before = (run / "checkpoint.pt").read_bytes()
    torch.manual_seed(1)  # a different initialization, which the load must replace everywhere
    acting, loaded_cfg = load_agent(run)
    assert acting.model_opt is None and acting.actor_opt is None and acting.value_opt is None
    assert loaded_cfg == cfg and acting.updates == 1 and not acting.training
    for (name, a), (_, b) in zip(
        agent.state_dict().items(), acting.state_dict().items(), strict=True
    ):
        assert torch.equal(a, b), name
    batch = dreamer_replay.sample(2, 6, np.random.default_rng(1))
    with pytest.raises(RuntimeError, match="built to act only"):
        acting.train_step(batch)
    with pytest.raises(RuntimeError, match="built to act only"):
        save_checkpoint(run / "checkpoint.pt", acting, {"step": 8})
    assert (run / "checkpoint.pt").read_bytes() == before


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


@pytest.mark.determinism
def test_resume_continues_with_identical_parameters_and_replay(tmp_path, monkeypatch):
    cfg = _cfg(tmp_path, steps=300)
    first = train(cfg)
    logdir = tmp_path / "run"
    ckpt = torch.load(logdir / "checkpoint.pt", weights_only=True)
    files_before = sorted(p.name for p in (logdir / "replay").glob("*.npz"))
    assert len(files_before) == first["episodes"] > 0
    probe = Agent(cfg)
    load_checkpoint(logdir / "checkpoint.pt", probe)
    assert all(torch.equal(v, ckpt["agent"][k]) for k, v in probe.state_dict().items())
    # The resumed run's first update starts from the checkpoint's weights and optimizer
    # moments (a resume that re-initialised either would start elsewhere).
    seen = []
    real_step = Agent.train_step

    def spy(agent, batch):
        if not seen:
            moments = copy.deepcopy(agent.model_opt.state_dict()["state"])
            seen.append((copy.deepcopy(agent.state_dict()), moments, agent.updates))
        return real_step(agent, batch)

    monkeypatch.setattr(Agent, "train_step", spy)
    resumed = train(Config(**{**cfg.__dict__, "steps": 600, "resume": True}))
    assert resumed["step"] >= 600 and resumed["updates"] > first["updates"]
    weights, moments, updates = seen[0]
    assert updates == ckpt["updates"] == first["updates"]
    assert weights.keys() == ckpt["agent"].keys()
    assert all(torch.equal(weights[k], v) for k, v in ckpt["agent"].items())
    saved = ckpt["model_opt"]["state"]
    assert all(torch.equal(moments[k]["exp_avg"], saved[k]["exp_avg"]) for k in saved)
    files_after = sorted(p.name for p in (logdir / "replay").glob("*.npz"))
    assert files_after[: len(files_before)] == files_before
    assert resumed["episodes"] == len(files_after)
    steps = [row["step"] for row in read_jsonl(logdir / "metrics.jsonl")]
    assert steps == sorted(steps)  # the resumed run appends after the first one


# -- damage and kills (issue 16): a resume skips what it cannot read and rewinds the logs ----------
def _episode_files(logdir):
    return sorted(p.name for p in (logdir / "replay").glob("*.npz"))


def _real_cfg(tmp_path, **kw):
    """The tiny LiDAR agent on the real simulator."""
    return Config(
        **{
            **PRESETS["tiny"],
            "agent": "lidar",
            "logdir": str(tmp_path / "run"),
            "eval_every": 0,
            "select_every": 0,
            **kw,
        }
    )


def test_resume_skips_and_reports_unreadable_episodes_and_keeps_them(tmp_path):
    cfg = _real_cfg(tmp_path, steps=600)
    first = train(cfg)
    logdir = tmp_path / "run"
    files = _episode_files(logdir)
    assert len(files) == first["episodes"] >= 3
    torn, empty = logdir / "replay" / files[0], logdir / "replay" / files[1]
    torn.write_bytes(torn.read_bytes()[:100])
    empty.write_bytes(b"")
    torn_bytes = torn.read_bytes()
    with pytest.warns(UserWarning, match="skipped 2 unreadable episode") as caught:
        resumed = train(Config(**{**cfg.__dict__, "steps": 900, "resume": True}))
    (message,) = [str(w.message) for w in caught if "skipped" in str(w.message)]
    assert files[0] in message and "truncated or corrupt" in message
    assert files[1] in message and "empty (0 bytes)" in message
    assert torn.read_bytes() == torn_bytes and empty.exists()  # left as they were
    after = _episode_files(logdir)
    assert after[: len(files)] == files  # nothing overwritten or renamed
    assert resumed["episodes"] == len(after) - 2  # the counter counts the readable files
    row = next(r for r in read_jsonl(logdir / "metrics.jsonl") if r["kind"] == "resume")
    assert row["skipped_episodes"] == 2 and row["episodes_on_disk"] == len(files) - 2


def test_rewind_moves_the_rows_after_the_checkpoint_and_drops_a_torn_line(tmp_path):
    from dreamer.runfolder import REWOUND_FILE, rewind_metrics

    rows = [{"kind": "perf", "step": s, "updates": s // 10} for s in (8, 16, 24, 32)]
    text = "".join(json.dumps(r) + "\n" for r in rows)
    (tmp_path / "metrics.jsonl").write_text(text + '{"kind": "perf", "st')
    with pytest.warns(UserWarning, match="line 5 is incomplete"):
        assert rewind_metrics(tmp_path, 16) == 2
    assert read_jsonl(tmp_path / "metrics.jsonl") == rows[:2]
    moved = read_jsonl(tmp_path / REWOUND_FILE)
    assert moved == [{**r, "rewound_at": 16} for r in rows[2:]]
    assert rewind_metrics(tmp_path, 16) == 0  # idempotent
    assert read_jsonl(tmp_path / REWOUND_FILE) == moved


def test_a_best_pt_left_one_selection_behind_by_a_kill_is_repaired(tmp_path):
    """A new best writes checkpoint.pt, then copies it to best.pt: a kill in between leaves
    an older best.pt, which the resume replaces by the checkpoint (the best model itself)."""
    cfg = _real_cfg(tmp_path, steps=400, select_every=200, select_episodes=2)
    train(cfg)
    logdir = tmp_path / "run"
    ckpt = torch.load(logdir / "checkpoint.pt", weights_only=True)
    assert ckpt["best_select_step"] == ckpt["step"] == 400  # rising scores: the last is best
    stale = {**ckpt, "step": 208}  # what best.pt held before the copy
    torch.save(stale, logdir / "best.pt")
    resumed = train(Config(**{**cfg.__dict__, "steps": 400, "resume": True}))
    best = torch.load(logdir / "best.pt", weights_only=True)
    assert best["step"] == 400 == resumed["best_select_step"]
    assert all(torch.equal(best["agent"][k], v) for k, v in ckpt["agent"].items())
    row = next(r for r in read_jsonl(logdir / "metrics.jsonl") if r["kind"] == "resume")
    assert row["best_repaired"] == 1.0


def test_kill_9_then_resume_logs_without_duplicates_and_counts_the_files(tmp_path):
    """SIGKILL between checkpoints, a torn metrics line, then `--resume`: metrics.jsonl
    continues from the checkpoint (the rewound rows moved aside, marked), the tensorboard and
    episode counters are rebuilt from disk, no replay file is lost."""
    import signal
    import subprocess
    import sys
    import time
    import warnings

    logdir = tmp_path / "run"
    train_cmd = [sys.executable, "-m", "dreamer.train", "--logdir", str(logdir)]
    first = subprocess.Popen(
        [*train_cmd, "--preset", "tiny", "--agent", "lidar", "--steps", "1000000",
         "--checkpoint-every", "400", "--select-every", "0", "--eval-every", "0"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 240
        while True:  # until the run has logged rows and stored episodes past a checkpoint
            assert first.poll() is None, "training ended before it was killed"
            assert time.monotonic() < deadline, "no checkpoint with later rows in time"
            if (logdir / "checkpoint.pt").exists():
                ckpt = torch.load(logdir / "checkpoint.pt", weights_only=True)
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")  # a line being written reads as torn
                    rows = read_jsonl(logdir / "metrics.jsonl")
                later = [r for r in rows if r["step"] > ckpt["step"] + 64]
                if later and len(_episode_files(logdir)) > ckpt["episodes"]:
                    break
            time.sleep(0.05)
        first.send_signal(signal.SIGKILL)
        first.wait(30)
    finally:
        if first.poll() is None:
            first.kill()
    ckpt = torch.load(logdir / "checkpoint.pt", weights_only=True)
    step = ckpt["step"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        before = read_jsonl(logdir / "metrics.jsonl")
    with (logdir / "metrics.jsonl").open("a") as f:
        f.write('{"kind": "episode", "step": 99999, "ret')  # the write a kill cuts off
    files_before = _episode_files(logdir)
    assert len(files_before) > ckpt["episodes"]  # episodes stored after the checkpoint
    second = subprocess.run(
        [*train_cmd, "--resume", "--steps", str(step + 400)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert second.returncode == 0, second.stderr[-3000:]
    summary = json.loads(second.stdout.strip().splitlines()[-1])
    rows = read_jsonl(logdir / "metrics.jsonl")  # no warning: the torn line is gone
    steps = [r["step"] for r in rows]
    assert steps == sorted(steps)
    perf = [r["step"] for r in rows if r["kind"] == "perf"]
    assert len(perf) == len(set(perf))  # no duplicated rows
    resume_at = next(i for i, r in enumerate(rows) if r["kind"] == "resume")
    assert rows[:resume_at] == [r for r in before if r["step"] <= step]
    assert rows[resume_at]["step"] == step and all(r["step"] > step for r in rows[resume_at + 1 :])
    moved = read_jsonl(logdir / "metrics.rewound.jsonl")
    assert moved == [{**r, "rewound_at": step} for r in before if r["step"] > step]
    assert rows[resume_at]["rewound_rows"] == len(moved) > 0
    files_after = _episode_files(logdir)
    assert files_after[: len(files_before)] == files_before
    assert rows[resume_at]["episodes_on_disk"] == len(files_before)
    assert rows[resume_at]["checkpoint_episodes"] == ckpt["episodes"]
    final = torch.load(logdir / "checkpoint.pt", weights_only=True)
    assert summary["episodes"] == final["episodes"] == len(files_after)
    assert summary["step"] == final["step"] >= step + 400
