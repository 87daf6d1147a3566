"""The estimate printed before training, and the wall-clock budget (`--minutes`) that ends a run."""

from __future__ import annotations

import io
import json
import math
import re
import time

import pytest

from dreamer.config import parse_config
from dreamer.forecast import BudgetBar, Estimate, Forecast
from dreamer.measured import RUNS, find


def _estimate(**kw) -> Estimate:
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
    return Estimate(**{**base, **kw})


def test_estimate_is_updates_plus_policy_calls_per_physics_step():
    estimate = _estimate()
    # per physics step: 0.05 updates x 0.1 s + 0.002 s / 16 steps = 0.005125 s
    assert estimate.steps_per_s == pytest.approx(1 / 0.005125)
    assert estimate.estimate_s() == pytest.approx(100_000 * 0.005125)
    assert _estimate(start_step=60_000).estimate_s() == pytest.approx(40_000 * 0.005125)
    text = estimate.describe()
    for word in ("'multimodal'", "preset cpu", "on cpu", "100,000", "estimated wall time: 9 min"):
        assert word in text, text


def test_a_budget_shorter_than_the_estimate_says_where_it_stops():
    estimate = _estimate(minutes=5.0)  # 300 s < 512.5 s
    assert estimate.ends_by_minutes()
    assert "5 min, at about 58,537 steps" in estimate.describe()
    assert not _estimate(minutes=10.0).ends_by_minutes()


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
    assert "estimate: train 'multimodal' (preset tiny)" in out.out
    assert "stops after the --minutes budget" in out.out
    # The bar counts to where the budget stops the run, not to the 1M steps it will never see.
    totals = [int(t.replace(",", "")) for t in re.findall(r"/~([\d,]+) steps", out.err)]
    assert totals and max(totals) < 1_000_000, out.err[-2000:]
    assert "left of the 0.025 min budget" in out.err
    last = out.err.strip().splitlines()[-1]
    assert re.fullmatch(
        rf"stopped by the 0.025 min budget \(--minutes\) at step [\d,]+ of 1,000,000 "
        rf"\([\d,]+ updates\); saved {re.escape(logdir)}/checkpoint.pt; resume with: "
        rf"python -m dreamer.train --logdir {re.escape(logdir)} --resume",
        last,
    ), last

    summary = json.loads(out.out.strip().splitlines()[-1])
    assert 0 < summary["step"] < 1_000_000
    # Resumed with a step budget just past where it stopped: it goes on from there and ends.
    target = summary["step"] + 16
    main(["--logdir", logdir, "--resume", "--steps", str(target)])
    resumed = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert resumed["step"] >= target and math.isfinite(resumed["step"])


def test_the_prefill_is_free_and_the_pretrain_costs_its_updates_once():
    estimate = _estimate(prefill=5000, pretrain_updates=100)  # 100 updates x 0.1 s = 10 s, once
    per_step = 0.1 * 25 / 500 + 0.002 / 16  # 0.005125 s, as above
    assert estimate.seconds_to(5000) == 0.0  # random actions: no update, no policy call
    assert estimate.seconds_to(6000) == pytest.approx(10 + 1000 * per_step)
    assert estimate.step_after(10 + 1000 * per_step) == pytest.approx(6000)
    assert estimate.step_after(4.0) == 5000  # still in the pretrain
    resumed = _estimate(start_step=60_000, prefill=5000, pretrain_updates=0)  # pretrained before
    assert resumed.seconds_to(61_000) == pytest.approx(1000 * per_step)


def _cpu_hour(**kw) -> Estimate:
    """`make train` on a CPU like issue 27's (1316 ms per update): the cpu preset's 60 min."""
    cfg = parse_config(["--preset", "cpu"])
    run, unmatched = find(cfg)
    base = dict(
        agent=cfg.agent,
        preset=cfg.preset,
        steps=cfg.steps,
        minutes=cfg.minutes,
        update_s=1.316,
        policy_s=0.012,
        physics_steps_per_policy_call=16,
        updates_per_physics_step=25 / 500,
        prefill=5000,
        pretrain_updates=100,
        measured=run,
        unmatched=unmatched,
    )
    return _estimate(**{**base, **kw})


# by hand: 1.316 s x 25 / 500 + 0.012 s / 16 per physics step after the 5000 free prefill
# steps and the 100 pretrain updates (131.6 s)
PER_STEP_S = 1.316 * 25 / 500 + 0.012 / 16
PRETRAIN_S = 100 * 1.316


def test_the_plan_says_what_the_budget_gives_from_the_measured_curve():
    estimate = _cpu_hour()
    stop = 5000 + (3600 - PRETRAIN_S) / PER_STEP_S  # 57,117: the hour ends the run here
    assert estimate.stop_step() == pytest.approx(stop)
    text = estimate.describe()
    # The README's table of the 2026-12-15 run: 0.78 laps / 15% at 40k, 0.88 / 7.5% at 60k,
    # 0.94 / 0% at 100k (the first >= 0.9), 24.1 min into that run.
    assert (
        "likely outcome at ~57k steps: about 0.78 laps per 20 s episode, 15% crashed (the "
        "measured run's checkpoint at 40k steps; at 60k: 0.88 laps, 7.5% crashed)"
    ) in text, text
    to_100k_min = (PRETRAIN_S + 95_000 * PER_STEP_S) / 60  # 107.6 min here
    assert f"about {to_100k_min:.0f} min here (--minutes 110 or --steps 100000)" in text, text
    assert "0.94 laps (first >= 0.9) at 100k steps (24.1 min there)" in text
    assert "Sapphire Rapids" in text and "seed 0 only" in text
    # A budget past the measured steps: the last checkpoint, and nothing invented beyond it.
    long = _cpu_hour(steps=300_000, minutes=0.0).describe()
    assert "likely outcome at 300k steps: about 0.92 laps per 20 s episode, 20% crashed" in long
    assert "nothing is measured beyond it" in long
    assert "this budget passes the measured run's 0.94 laps" in long


def test_without_a_measured_curve_the_plan_says_so_and_gives_no_number():
    laps = re.compile(r"\d\.\d\d laps")
    for argv, why in (
        (["--preset", "cpu", "--agent", "camera"], "no run of camera/cpu (single scenario on"),
        (["--preset", "tiny"], "no run of multimodal/tiny (single scenario on training"),
        (["--preset", "cpu", "--scenario", "obstacles"], "multimodal/cpu (obstacles scenario"),
        (["--preset", "cpu", "--num-envs", "8"], "differs in --num-envs 8 (measured: 4)"),
        (["--preset", "cpu", "--model-lr", "0.001"], "differs in --model-lr 0.001"),
    ):
        cfg = parse_config(argv)
        run, unmatched = find(cfg)
        assert run is None, argv
        text = "\n".join(_cpu_hour(agent=cfg.agent, preset=cfg.preset, measured=None,
                                   unmatched=unmatched).outlook())  # fmt: skip
        assert "likely outcome: not measured" in text and why in text, text
        assert not laps.search(text), text


def test_options_that_do_not_change_learning_keep_the_measured_curve():
    newest = next(r for r in reversed(RUNS) if r.agent == "multimodal")
    assert newest.date == "2026-12-15"
    argv = ["--preset", "cpu", "--seed", "3", "--threads", "2", "--precision", "fp32"]
    argv += ["--select-every", "0", "--minutes", "30", "--logdir", "elsewhere"]
    assert find(parse_config(argv)) == (newest, "")  # the newest multimodal/cpu run
    lidar, _ = find(parse_config(["--preset", "cpu", "--agent", "lidar"]))
    assert lidar is not None and lidar.checkpoints[-1].steps == 183_040  # the newest lidar run
    tires, _ = find(
        parse_config(["--preset", "cpu", "--agent", "lidar", "--vehicle-model", "single_track"])
    )
    assert tires is not None and tires.checkpoints[-1].laps == 0.94


def test_the_forecast_follows_the_budget_that_stops_the_run():
    estimate = _cpu_hour()
    t0 = 1000.0
    hour = Forecast(estimate, steps=2_000_000, minutes=60, start_time=t0)
    # Before the run has trained, the estimate's model: the hour ends it at ~57k, not at 2M.
    assert hour.stop_step(0, t0) == pytest.approx(estimate.stop_step())
    assert hour.remaining_s(0, t0) == pytest.approx(3600)
    assert hour.by_minutes(0, t0)
    # Then the run's own speed over whole training cycles: 500 steps in 50 s = 10 steps/s.
    hour.trained(5000, t0 + 140)
    hour.trained(5500, t0 + 190)
    assert hour.rate() == pytest.approx(10.0)
    assert hour.stop_step(5600, t0 + 200) == pytest.approx(5600 + 10.0 * 3400)
    assert hour.remaining_s(5600, t0 + 200) == pytest.approx(3400)
    # A step budget that comes first: the bar counts to it, the time left is its steps' time.
    short = Forecast(estimate, steps=20_000, minutes=60, start_time=t0)
    short.trained(5000, t0 + 140)
    short.trained(5500, t0 + 190)
    assert short.stop_step(5600, t0 + 200) == 20_000
    assert short.remaining_s(5600, t0 + 200) == pytest.approx((20_000 - 5600) / 10.0)
    assert not short.by_minutes(5600, t0 + 200)
    # No estimate (train() from Python), no minutes: the steps, and no time until measured.
    bare = Forecast(None, steps=1000, minutes=0, start_time=t0)
    assert bare.stop_step(0, t0) == 1000 and bare.remaining_s(0, t0) is None


def test_the_bar_shows_the_budgets_total_and_time_left():
    estimate = _cpu_hour()
    forecast = Forecast(estimate, steps=2_000_000, minutes=60, start_time=time.time())
    bar = BudgetBar(forecast, total=2_000_000, file=io.StringIO(), desc="multimodal/cpu")
    text = str(bar)
    bar.close()
    assert f"0/~{estimate.stop_step():,.0f} steps" in text, text
    assert re.search(r"(1:00:00|59:\d\d) left of the 60 min budget", text), text
    assert "2,000,000" not in text and "6:45:41" not in text


def test_the_plan_measures_more_envs_than_the_batch_has_sequences():
    """The policy is timed on num_envs observations even when the batch has fewer sequences
    (tiny: 2): the estimate of `--num-envs 5` crashed on mismatched sizes before any step."""
    import gymnasium as gym
    import numpy as np

    from dreamer.forecast import measure

    cfg = parse_config(["--preset", "tiny", "--agent", "lidar", "--num-envs", "5"])
    space = gym.spaces.Dict({"lidar": gym.spaces.Box(0.0, 15.0, (1080,), np.float32)})
    estimate = measure(cfg, "cpu", space, 0, 8, budget_s=0.1)
    assert estimate.physics_steps_per_policy_call == 40 and estimate.policy_s > 0
