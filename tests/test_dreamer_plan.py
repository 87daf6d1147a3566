"""The plan printed before training, and the wall-clock budget (`--minutes`) that ends a run."""

from __future__ import annotations

import json
import math

import pytest

from dreamer.config import parse_config
from dreamer.plan import Plan


def _plan(**kw) -> Plan:
    base = dict(
        agent="multimodal",
        preset="cpu",
        device="cpu",
        start_step=0,
        steps=100_000,
        minutes=0.0,
        update_s=0.1,
        policy_s=0.002,
        physics_steps_per_policy_call=16,
        updates_per_physics_step=25 / 500,
    )
    return Plan(**{**base, **kw})


def test_estimate_is_updates_plus_policy_calls_per_physics_step():
    plan = _plan()
    # per physics step: 0.05 updates x 0.1 s + 0.002 s / 16 steps = 0.005125 s
    assert plan.steps_per_s == pytest.approx(1 / 0.005125)
    assert plan.estimate_s() == pytest.approx(100_000 * 0.005125)
    assert _plan(start_step=60_000).estimate_s() == pytest.approx(40_000 * 0.005125)
    text = plan.describe()
    for word in ("'multimodal'", "preset cpu", "on cpu", "100,000", "estimated wall time: 9 min"):
        assert word in text, text


def test_a_budget_shorter_than_the_estimate_says_where_it_stops():
    plan = _plan(minutes=5.0)  # 300 s < 512.5 s
    assert plan.ends_by_minutes()
    assert "5 min, at about 58,537 steps" in plan.describe()
    assert not _plan(minutes=10.0).ends_by_minutes()


def test_cpu_preset_is_an_hour_unless_a_step_budget_is_given():
    assert parse_config(["--preset", "cpu"]).minutes == 60.0
    assert parse_config(["--preset", "cpu", "--steps", "1000"]).minutes == 0.0
    assert parse_config(["--preset", "cpu", "--steps", "1000", "--minutes", "5"]).minutes == 5.0
    assert parse_config(["--preset", "paper"]).minutes == 0.0
    with pytest.raises(ValueError, match="minutes"):
        parse_config(["--minutes", "-1"])


def test_minutes_budget_checkpoints_a_resumable_run(tmp_path, capsys):
    from dreamer.train import main

    logdir = str(tmp_path / "run")
    # 1.5 s of wall time is far less than the 1M steps asked for: the budget ends the run.
    main(["--preset", "tiny", "--steps", "1000000", "--minutes", "0.025", "--logdir", logdir])
    out = capsys.readouterr()
    assert "plan: train 'multimodal' (preset tiny)" in out.out
    assert "stops after the --minutes budget" in out.out
    assert "continue with: python -m dreamer.train" in out.err

    summary = json.loads(out.out.strip().splitlines()[-1])
    assert 0 < summary["step"] < 1_000_000
    # Resumed with a step budget just past where it stopped: it goes on from there and ends.
    target = summary["step"] + 16
    main(["--logdir", logdir, "--resume", "--steps", str(target)])
    resumed = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert resumed["step"] >= target and math.isfinite(resumed["step"])


def test_the_plan_measures_more_envs_than_the_batch_has_sequences():
    """The policy is timed on num_envs observations even when the batch has fewer sequences
    (tiny: 2): the plan of `--num-envs 5` crashed on mismatched sizes before any step."""
    import gymnasium as gym
    import numpy as np

    from dreamer.plan import measure

    cfg = parse_config(["--preset", "tiny", "--agent", "lidar", "--num-envs", "5"])
    space = gym.spaces.Dict({"lidar": gym.spaces.Box(0.0, 15.0, (1080,), np.float32)})
    plan = measure(cfg, "cpu", space, 0, 8, budget_s=0.1)
    assert plan.physics_steps_per_policy_call == 40 and plan.policy_s > 0
