"""`dreamer.experiments`: the study grid, seed parsing, aggregation over seeds, and a tiny study
run end to end (train, skip when finished, evaluate, curves, tables)."""

import json
from pathlib import Path

import pytest

from dreamer.experiments import aggregate, collision_sites, main
from dreamer.study import STUDIES, Trial, parse_agents, parse_seeds


def test_parse_seeds_ranges_and_lists():
    assert parse_seeds("0-4") == [0, 1, 2, 3, 4]
    assert parse_seeds("0,3, 7") == [0, 3, 7]
    assert parse_seeds("0-2,9,1") == [0, 1, 2, 9]
    for bad in ("", "a", "4-2", "-1"):
        with pytest.raises(ValueError, match="seeds"):
            parse_seeds(bad)


def test_parse_agents_checks_the_variants():
    assert parse_agents(None, STUDIES["multi-agent"]) == STUDIES["multi-agent"].agents
    assert parse_agents("lidar, camera", STUDIES["single-agent"]) == ("lidar", "camera")
    with pytest.raises(ValueError, match="not among"):
        parse_agents("lidar,radar", STUDIES["single-agent"])


def test_aggregate_mean_over_seeds_with_the_bootstrap_interval_over_seeds():
    def row(progress, wins):
        return {"mean_progress_pct": progress, "race_wins_pct": wins, "runs": []}

    results = {
        "settings": {"tracks": ["t"]},
        "agents": {
            "mm_s0": {"tracks": {"t": row(80.0, 50.0)}},
            "mm_s1": {"tracks": {"t": row(100.0, None)}},
            "wf": {"tracks": {"t": row(100.0, 0.0)}},
        },
    }
    trials = [Trial("mm", 0, Path("a")), Trial("mm", 1, Path("b"))]
    summary = aggregate(results, trials)["mm"]["t"]
    assert summary["seeds"] == 2 and summary["runs"] == ["mm_s0", "mm_s1"]
    assert "best_seed" not in summary  # no seed is picked by its results
    assert summary["mean"]["mean_progress_pct"] == pytest.approx(90.0)
    # two seeds: resample means 80, 90, 100 with weights 1/4, 1/2, 1/4 -> [80, 100]
    assert summary["ci"]["mean_progress_pct"] == [80.0, 100.0]
    assert summary["values"]["mean_progress_pct"] == [80.0, 100.0]
    assert summary["mean"]["race_wins_pct"] == pytest.approx(50.0)  # None is not averaged
    assert summary["ci"]["race_wins_pct"] == [50.0, 50.0]
    # a figure the first seed lacks (no lap: lap time None) is the mean of the seeds that have it
    results["agents"]["mm_s0"]["tracks"]["t"]["mean_lap_time_s"] = None
    results["agents"]["mm_s1"]["tracks"]["t"]["mean_lap_time_s"] = 24.0
    summary = aggregate(results, trials)["mm"]["t"]
    assert summary["mean"]["mean_lap_time_s"] == 24.0
    assert summary["values"]["mean_lap_time_s"] == [24.0]


def test_dry_run_prints_the_plan(capsys):
    assert main(["multi-agent", "--seeds", "0-1", "--dry-run", "--root", "r"]) is None
    out = capsys.readouterr().out
    assert out.count("dreamer.train") == 2 * len(STUDIES["multi-agent"].agents)
    assert "--scenario obstacles" in out and "--track head_to_head" in out
    assert "dreamer.evaluate --scenario head_to_head" in out


def test_dry_run_of_a_race_study_at_budgets_and_opponent_speeds(capsys):
    main(["multi-agent", "--seeds", "0", "--agents", "lidar", "--dry-run", "--root", "r",
          "--budgets", "50000,100000", "--opponent-speeds", "3.4,4.5"])  # fmt: skip
    out = capsys.readouterr().out
    evals = [line for line in out.splitlines() if "dreamer.evaluate" in line]
    assert len(evals) == 4  # 2 budgets x 2 speeds
    for budget in (50000, 100000):
        model = f"lidar_s0=r/lidar_s0/kept/best_{budget:09d}.pt"
        for speed in ("3.4", "4.5"):
            assert any(
                model in e
                and f"--opponent-speed {speed} " in e
                and f"r/eval/{budget}/opp_{speed}.json" in e
                for e in evals
            ), (budget, speed)
    with pytest.raises(SystemExit):
        main(["single-agent", "--dry-run", "--opponent-speeds", "4.0"])  # no opponent there
    with pytest.raises(SystemExit):
        main(["multi-agent", "--dry-run", "--budgets", "50000,x"])


def test_tiny_race_study_end_to_end(tmp_path):
    """Train two tiny seeds keeping models every 200 steps, race the 200-step models at two
    opponent speeds and zero-shot, and write the tables with intervals over seeds and the pace
    curves."""
    pytest.importorskip("racesim")
    root = tmp_path / "study"
    summary = main(["multi-agent", "--agents", "lidar", "--seeds", "0-1", "--preset", "tiny",
                    "--steps", "400", "--keep-every", "200", "--budgets", "200",
                    "--opponent-speeds", "3.4,4.0", "--episodes", "2",
                    "--max-episode-steps", "200", "--jobs", "2",  # the two seeds side by side
                    "--root", str(root)])  # fmt: skip
    for run in ("lidar_s0", "lidar_s1"):
        kept = sorted(p.name for p in (root / run / "kept").iterdir())
        assert kept == [f"{w}_{b:09d}.pt" for w in ("best", "checkpoint") for b in (200, 400)]
    for speed in ("3.4", "4"):
        results = json.loads((root / "eval" / "200" / f"opp_{speed}.json").read_text())
        assert set(results["agents"]) == {"lidar_s0", "lidar_s1", "waypoint-follower",
                                          "follow-the-gap"}  # fmt: skip
        assert results["settings"]["checkpoint_files"]["lidar_s0"].endswith("best_000000200.pt")
        row = results["agents"]["lidar_s0"]["tracks"]["head_to_head"]
        assert len(row["runs"]) == 2 and "race_wins_ci_pct" in row
    assert (root / "pace_200.png").read_bytes()[:4] == b"\x89PNG"
    wins = summary["200"]["lidar"]["race_wins_pct"]
    assert wins["seeds"] == 2 and len(wins["ci"]) == 2
    zero = json.loads((root / "eval" / "200" / "zero_shot.json").read_text())
    assert zero["settings"]["scenario"] == "single"
    assert set(zero["settings"]["tracks"]) == set(STUDIES["multi-agent"].zero_shot_tracks)
    text = (root / "results.md").read_text()
    assert "## 200 steps against the opponent at 3.4 m/s" in text
    assert "p (two-sided, exact)" in text and "solo lap (s)" in text and "best:" not in text


def test_tiny_study_end_to_end(tmp_path, capsys):
    pytest.importorskip("racesim")
    args = ["single-agent", "--agents", "lidar", "--seeds", "0-1", "--preset", "tiny",
            "--steps", "300", "--episodes", "1", "--max-episode-steps", "200",
            "--root", str(tmp_path)]  # fmt: skip
    summary = main(args)
    for seed in (0, 1):
        run = tmp_path / f"lidar_s{seed}"
        assert (run / "checkpoint.pt").exists() and (run / "metrics.jsonl").exists()
    results = json.loads((tmp_path / "evaluation.json").read_text())
    assert {"lidar_s0", "lidar_s1", "waypoint-follower", "follow-the-gap"} <= set(results["agents"])
    assert set(summary["lidar"]) == set(STUDIES["single-agent"].eval_tracks)
    assert "lidar (mean of 2 seeds)" in (tmp_path / "results.md").read_text()
    assert (tmp_path / "curves.png").stat().st_size > 0
    assert (tmp_path / "curves_select.png").read_bytes()[:4] == b"\x89PNG"
    capsys.readouterr()
    main([*args, "--train-only"])  # the finished runs are not trained again
    out = capsys.readouterr().out
    assert out.count("finished") == 2 and "dreamer.train" not in out


@pytest.mark.determinism
def test_jobs_train_trials_at_once_with_the_same_result_as_one_after_another(tmp_path, capsys):
    """`--jobs 2`: both trials train in their own processes, each logging to ROOT/<trial>.log,
    and a trial's model is the one it gets trained alone (same seed, same weights), in fp32
    (MKL's matmuls, whose reduction order followed the thread count in issue 28) as in what
    `auto` picks on this CPU."""
    pytest.importorskip("racesim")
    torch = pytest.importorskip("torch")
    common = ["single-agent", "--agents", "lidar", "--preset", "tiny", "--steps", "300",
              "--train-only", "--train-args", "--precision fp32"]  # fmt: skip
    main(common + ["--seeds", "0-1", "--jobs", "2", "--root", str(tmp_path / "par")])
    main(common + ["--seeds", "1", "--root", str(tmp_path / "seq")])
    out = capsys.readouterr().out
    for seed in (0, 1):
        log = tmp_path / "par" / f"lidar_s{seed}.log"
        assert f"> {log}" in out and "estimate:" in log.read_text()
    # the parallel trials run without the backward thread, the sequential one with it: the
    # same weights all the same (the overlap changes no number)
    assert out.count("--no-overlap") == 2
    assert "dreamer.evaluate" not in out  # --train-only

    def weights(run):
        return torch.load(run / "checkpoint.pt", map_location="cpu", weights_only=True)["agent"]

    par, seq = weights(tmp_path / "par" / "lidar_s1"), weights(tmp_path / "seq" / "lidar_s1")
    assert par.keys() == seq.keys()
    assert all(torch.equal(par[k], seq[k]) for k in par if torch.is_tensor(par[k]))


def test_jobs_must_be_positive():
    with pytest.raises(SystemExit):
        main(["multi-agent", "--dry-run", "--jobs", "0"])


def test_collision_sites_hand_computed():
    def ep(progress, collided, touched=()):
        return {"progress_laps": progress, "collided": collided, "collided_with": list(touched)}

    runs = [ep(0.05, True, ["car"]), ep(0.30, True, ["wall"]), ep(0.50, True, ["wall", "car"]),
            ep(1.0, False)]  # fmt: skip
    old = {"progress_laps": 0.4, "collided": True}  # a record from before collided_with
    results = {"agents": {"a": {"tracks": {"t": {"runs": runs}}},
                          "b": {"tracks": {"t": {"runs": [ep(1.0, False)]}}},
                          "c": {"tracks": {"t": {"runs": [old]}}}}}  # fmt: skip
    rows = collision_sites(results).splitlines()
    assert rows[2] == "| a | t | 4 | 3 | 0.30 | 0.05 | 0.50 | 1 | wall 2, car 2 |"
    assert rows[3] == "| b | t | 1 | 0 | n/a | n/a | n/a | n/a | n/a |"
    assert rows[4] == "| c | t | 1 | 1 | 0.40 | 0.40 | 0.40 | 0 | n/a |"
