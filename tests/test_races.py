"""Head-to-head races that measure something (issue 22): each race drawn from the evaluation
seed, the same draws for every agent and driver, and what a race did (gaps, following, passes,
the solo lap from the same start)."""

import dataclasses
import json

import numpy as np
import pytest
from conftest import Scripted

import racesim
from dreamer.harness import DriverController, EvalSpec, duel_stats, play

RACE = EvalSpec(track="head_to_head", scenario="head_to_head", episodes=30, race_laps=1)


def test_every_controller_races_the_same_30_drawn_races():
    short = dataclasses.replace(RACE, max_episode_steps=200)
    follower, _ = play(DriverController("waypoint-follower"), short)
    still, _ = play(Scripted(0.005, 0.0), short)
    starts = [e.start for e in follower]
    assert starts == [e.start for e in still]  # race i is the same race for both
    assert len({round(s["ego_lap_fraction"], 4) for s in starts}) >= 25
    draws = racesim.PRESETS["head_to_head"]["draws"]
    gap, jitter = racesim.PRESETS["head_to_head"]["opponent_gap_m"], draws["gap_jitter_m"]
    for s in starts:  # within the bands the simulator defines (projected arc lengths: +-2 cm)
        assert gap - jitter - 0.02 <= s["gaps_m"][0] <= gap + jitter + 0.02
        assert max(abs(x) for x in s["lateral_m"]) <= draws["lateral_jitter_m"] + 1e-3
        assert abs(s["opponent_speed_mps"][0] / 3.4 - 1.0) <= draws["pace_jitter"] + 1e-6
        assert 0 <= s["decision_phase_steps"] <= draws["decision_phase_steps"]
    # another evaluation seed draws other races (negative control)
    other, _ = play(Scripted(0.005, 0.0), dataclasses.replace(short, seed=1))
    assert [e.start for e in other] != starts


def _outcomes(spec):
    episodes, _ = play(DriverController("pure-pursuit"), spec)
    return [(e.race_result, e.collided) for e in episodes]


def test_a_constant_pace_driver_gets_one_outcome_on_the_grid_and_a_mix_of_drawn_races():
    # Pure pursuit cruises at 3.5 m/s behind the 3.4 m/s waypoint follower: from the grid every
    # race is the same race. Drawn, the opponent's pace spreads over 3.23-3.57 m/s and the gap
    # over 2.5-3.5 m: against a slow draw it catches up within the lap and rear-ends it, against
    # a fast one it follows home and loses.
    grid = _outcomes(dataclasses.replace(RACE, start="grid"))
    assert len(set(grid)) == 1
    drawn = _outcomes(RACE)
    counts = {o: drawn.count(o) for o in set(drawn)}
    assert len(counts) >= 2 and min(counts.values()) >= 3, counts
    assert (-1, False) in counts and any(collided for _, collided in counts)


def test_duel_stats_of_a_hand_series():
    # The opponent's lead (m) at each agent step of 0.04 s; bumper gaps |lead| - 0.58.
    lead = [3.0, 2.0, 1.2, 0.9, 0.2, -0.2, -0.4, -1.0, -0.1, 0.5, 0.2, -0.35]
    stats = duel_stats(np.array(lead), 0.04, 0.58)
    assert stats["min_gap_m"] == pytest.approx(-0.48)  # side by side at -0.1
    # following within 1 m (bumper gap in [0, 1], opponent ahead): 1.2 and 0.9 only
    assert stats["follow_time_s"] == pytest.approx(0.08)
    # ahead at -0.4 (past the 0.3 m hysteresis), passed back at 0.5, ahead again at -0.35;
    # -0.2 and -0.1 are within the hysteresis and change nothing
    assert (stats["passes"], stats["passed"]) == (2, 1)
    assert duel_stats(np.array([3.0, 3.1, 3.2]), 0.04, 0.58)["passes"] == 0

    def passes(lead):
        stats = duel_stats(np.array(lead), 0.04, 0.58)
        return stats["passes"], stats["passed"]

    # side-by-side jitter inside the 0.3 m band, before a pass and after one, counts nothing
    assert passes([1.0, -0.2, 0.4, -0.2, 0.4, -0.5]) == (1, 0)
    assert passes([1.0, -0.5, 0.2, -0.1, 0.2, -0.5]) == (1, 0)
    # the ego starting ahead: the opponent's getting ahead is the first change of order
    assert passes([-1.0, -0.8, 0.5, -0.5]) == (1, 1)


def test_a_faster_car_starting_ahead_never_passes_and_its_gap_only_grows():
    length = racesim.Track.load("head_to_head").length_m
    spec = dataclasses.replace(RACE, start="grid", opponent_gap_m=length - 3.0, episodes=2)
    episodes, _ = play(DriverController("pure-pursuit"), spec)
    for e in episodes:
        assert e.race_result == 1 and (e.passes, e.passed) == (0, 0) and e.follow_time_s == 0.0
        # the smallest gap is the one at the start: 3 m between rear axles, less a car
        assert e.min_gap_m == pytest.approx(3.0 - 0.58, abs=0.02)


def test_evaluate_records_every_races_start_and_its_solo_lap(tmp_path):
    from dreamer.evaluate import main

    out = tmp_path / "race.json"
    main(["--scenario", "head_to_head", "--policy", "pure-pursuit", "--episodes", "3",
          "--opponent-speed", "2.0", "--out", str(out)])  # fmt: skip
    results = json.loads(out.read_text())
    assert results["settings"]["start"] == "drawn"
    assert results["settings"]["opponent_speed_mps"] == 2.0
    runs = results["agents"]["pure-pursuit"]["tracks"]["head_to_head"]["runs"]
    length = racesim.Track.load("head_to_head").length_m
    for r in runs:
        assert abs(r["start"]["opponent_speed_mps"][0] / 2.0 - 1.0) <= 0.05 + 1e-6
        # alone it laps at its own pace (3.5 m/s, corners cut a little): about length / 3.5
        assert r["solo_lap_time_s"] == pytest.approx(length / 3.5, rel=0.05)
        assert r["passes"] >= 0 and r["min_gap_m"] is not None
