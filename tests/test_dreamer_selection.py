"""Best-model selection (issue 14 point 3): deterministic episodes on the training track and
scenario every `select_every` steps, best.pt kept by their mean progress, and the evaluation
tools reading best.pt by default."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

import dreamer.runfolder as runfolder
import dreamer.train as train_module
import racesim
from dreamer.agent import Agent
from dreamer.checkpoint import load_checkpoint
from dreamer.config import PRESETS, Config, needed_sensors
from dreamer.envs import make_env
from dreamer.evaluate import resolve_checkpoint
from dreamer.fileio import read_jsonl
from dreamer.runfolder import SELECT_SEED_OFFSET
from dreamer.train import select_evaluate, selection_poses

torch.set_num_threads(1)


def _cfg(tmp_path, **kw) -> Config:
    return Config(
        **{
            **PRESETS["tiny"],
            "agent": "lidar",
            "logdir": str(tmp_path / "run"),
            "eval_every": 0,
            "video_frames": 0,
            **kw,
        }
    )


def _select_env(cfg: Config):
    """The selection env exactly as dreamer.train builds it."""
    return make_env(
        cfg.select_episodes,
        cfg.track,
        cfg.scenario,
        needed_sensors(cfg),
        cfg.resolved_action_repeat(),
        cfg.eval_max_episode_steps,
        cfg.seed + SELECT_SEED_OFFSET,
    )


def test_selection_starts_are_spread_evenly_along_the_lap():
    env = racesim.RaceVectorEnv(4, track="training", scenario="obstacles", sensors=("lidar",))
    env.reset(seed=3)
    poses = selection_poses(env)
    assert poses.shape == (4, 1, 3)
    track = env.track
    fractions = [track.progress(x, y) for x, y, _ in poses[:, 0]]
    np.testing.assert_allclose(fractions, [0.0, 0.25, 0.5, 0.75], atol=1e-4)
    # Heading along the centerline: the pose a quarter lap on is the track's own there.
    np.testing.assert_allclose(poses[1, 0], track.pose_at(track.length_m / 4), atol=1e-9)
    obs, info = env.reset(seed=3, options={"poses": poses})
    np.testing.assert_allclose(env.car_states()[:, 0, :2], poses[:, 0, :2], atol=1e-4)
    assert np.all(info["progress"] == 0.0)  # progress counts from each episode's own start
    env.close()


def test_selection_places_opponents_at_their_scenario_offsets():
    env = racesim.RaceVectorEnv(2, track="head_to_head", scenario="head_to_head")
    env.reset(seed=0)
    cars = env.car_states()[0]
    track = env.track
    gap = (track.progress(*cars[1, :2]) - track.progress(*cars[0, :2])) % 1.0
    poses = selection_poses(env)
    assert poses.shape == (2, 2, 3)
    for ego, opponent in poses:
        ahead = (track.progress(*opponent[:2]) - track.progress(*ego[:2])) % 1.0
        assert ahead == pytest.approx(gap, abs=1e-4)
    env.close()


@pytest.mark.determinism
def test_best_pt_is_the_model_of_the_best_logged_selection_and_reproduces_its_score(tmp_path):
    # eval_track differs: the selection must still play the training track (and it does, since
    # re-scoring best.pt there reproduces the logged value exactly).
    cfg = _cfg(tmp_path, steps=1000, select_episodes=3, eval_track="oval_chicane")
    summary = train_module.train(cfg)
    logdir = tmp_path / "run"
    rows = [r for r in read_jsonl(logdir / "metrics.jsonl") if r["kind"] == "select"]
    assert [r["step"] for r in rows] == [208, 400, 608, 800, 1008]
    best_row = max(rows, key=lambda r: r["progress"])  # the first of equal maxima
    running = np.maximum.accumulate([r["progress"] for r in rows])
    assert [r["best_progress"] for r in rows] == running.tolist()
    best = torch.load(logdir / "best.pt", weights_only=True)
    assert best["step"] == best_row["step"] == summary["best_select_step"]
    assert best["updates"] == best_row["updates"]
    agent = Agent(cfg)
    load_checkpoint(logdir / "best.pt", agent)
    env = _select_env(cfg)
    again = select_evaluate(agent, env, cfg.seed + SELECT_SEED_OFFSET)
    env.close()
    assert again == {k: best_row[k] for k in again}  # bit for bit: isolated, seeded streams


def test_best_pt_follows_the_maximum_not_the_latest(tmp_path, monkeypatch):
    """With scripted selection scores (rising, then falling) best.pt stays at the peak."""
    scores = iter([0.1, 0.5, 0.3, 0.2, 0.05])
    real = train_module.select_evaluate

    def scripted(agent, env, seed):
        return {**real(agent, env, seed), "progress": next(scores)}

    monkeypatch.setattr(train_module, "select_evaluate", scripted)
    cfg = _cfg(tmp_path, steps=1000, select_episodes=2)
    summary = train_module.train(cfg)
    logdir = tmp_path / "run"
    rows = [r for r in read_jsonl(logdir / "metrics.jsonl") if r["kind"] == "select"]
    assert [r["progress"] for r in rows] == [0.1, 0.5, 0.3, 0.2, 0.05]
    assert [r["best_step"] for r in rows] == [rows[0]["step"]] + [rows[1]["step"]] * 4
    best = torch.load(logdir / "best.pt", weights_only=True)
    last = torch.load(logdir / "checkpoint.pt", weights_only=True)
    assert best["step"] == rows[1]["step"] == summary["best_select_step"]
    assert best["updates"] == rows[1]["updates"] < last["updates"]
    assert last["best_select"] == 0.5 and last["best_select_step"] == rows[1]["step"]
    assert any(not torch.equal(best["agent"][k], v) for k, v in last["agent"].items())


@pytest.mark.determinism
def test_kept_models_are_the_model_and_the_best_so_far_at_each_budget(tmp_path):
    cfg = _cfg(tmp_path, steps=1000, select_episodes=2, keep_every=400)
    train_module.train(cfg)
    logdir = tmp_path / "run"
    rows = [r for r in read_jsonl(logdir / "metrics.jsonl") if r["kind"] == "select"]
    kept = sorted(p.name for p in (logdir / "kept").iterdir())
    assert kept == sorted(f"{w}_{b:09d}.pt" for b in (400, 800) for w in ("best", "checkpoint"))
    for budget in (400, 800):
        model = torch.load(runfolder.kept_path(logdir, "checkpoint", budget), weights_only=True)
        best = torch.load(runfolder.kept_path(logdir, "best", budget), weights_only=True)
        assert model["step"] == budget  # the step of the budget's selection (stride 16)
        # the best by selection among the selections up to this budget, not the run's best
        so_far = [r for r in rows if r["step"] <= budget]
        peak = max(so_far, key=lambda r: r["progress"])
        assert best["step"] == peak["step"] == model["best_select_step"]


@pytest.mark.parametrize("stopped_in", ["select_evaluate", "keep_models"])
def test_a_stop_inside_a_budgets_step_is_made_up_on_resume(tmp_path, monkeypatch, stopped_in):
    # A stop (Ctrl-C, SIGTERM) during the selection of step 400, or between its checkpoint and
    # the kept copies: the final checkpoint is that step's, and the resume makes up what the
    # stop skipped before it goes on.
    cfg = _cfg(tmp_path, steps=1000, select_episodes=2, keep_every=400)
    real = getattr(train_module, stopped_in)
    calls = []
    stop_at_call = 1 if stopped_in == "keep_models" else 2  # the call at step 400

    def stopped_at_400(*args, **kw):
        calls.append(1)
        if len(calls) == stop_at_call:
            raise KeyboardInterrupt
        return real(*args, **kw)

    monkeypatch.setattr(train_module, stopped_in, stopped_at_400)
    with pytest.raises(KeyboardInterrupt):
        train_module.train(cfg)
    logdir = tmp_path / "run"
    assert torch.load(logdir / "checkpoint.pt", weights_only=True)["step"] == 400
    assert not (logdir / "kept").exists()
    train_module.train(dataclasses.replace(cfg, resume=True))
    model = torch.load(runfolder.kept_path(logdir, "checkpoint", 400), weights_only=True)
    assert model["step"] == 400
    selects = [r["step"] for r in read_jsonl(logdir / "metrics.jsonl") if r["kind"] == "select"]
    assert selects == [208, 400, 608, 800, 1008]  # none repeated, none lost


def test_the_side_evaluation_does_not_change_what_is_learned(tmp_path):
    """Evaluations play on isolated random streams: with or without them, same parameters."""
    a = _cfg(tmp_path / "a", steps=600, select_every=0, eval_every=0)
    b = dataclasses.replace(a, logdir=str(tmp_path / "b" / "run"), select_every=200, eval_every=200)
    train_module.train(a)
    train_module.train(b)
    pa = torch.load(tmp_path / "a" / "run" / "checkpoint.pt", weights_only=True)["agent"]
    pb = torch.load(tmp_path / "b" / "run" / "checkpoint.pt", weights_only=True)["agent"]
    assert all(torch.equal(pa[k], pb[k]) for k in pa)


def test_evaluate_and_experiments_take_best_pt_by_default(tmp_path, capsys):
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.json").write_text("{}")
    (run / "checkpoint.pt").write_bytes(b"last")
    assert resolve_checkpoint(run) == run / "checkpoint.pt"  # no best.pt yet: the last, noted
    assert "has no best.pt" in capsys.readouterr().err
    (run / "best.pt").write_bytes(b"best")
    assert resolve_checkpoint(run) == run / "best.pt"
    assert resolve_checkpoint(run, "last") == run / "checkpoint.pt"
    assert resolve_checkpoint(run / "checkpoint.pt", "best") == run / "checkpoint.pt"  # a file
    from dreamer.experiments import main

    main(["multi-agent", "--seeds", "0", "--dry-run", "--root", str(tmp_path)])
    assert "dreamer.evaluate --scenario head_to_head --checkpoint best" in capsys.readouterr().out
    main(
        [
            "multi-agent",
            "--seeds",
            "0",
            "--dry-run",
            "--root",
            str(tmp_path),
            "--checkpoint",
            "last",
        ]
    )
    assert "--checkpoint last" in capsys.readouterr().out
