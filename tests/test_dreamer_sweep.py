"""dreamer.sweep: grid expansion and naming, sweep files, the live table's metrics reader, and
end to end on local Ray: a 1 x 2 sweep whose one trial is SIGKILLed mid-run (retried, resumed
from its checkpoint), then --resume of the finished sweep (runs nothing)."""

import contextlib
import io
import json
import os
import signal
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from dreamer.experiments import trial_steps
from dreamer.sweep import aggregate, cli, cluster, commands, grid, progress

STEPS = 800
"""Physics steps per trial of the end-to-end sweep: four checkpoints at --checkpoint-every 200."""


def _sweep(argv: list[str]) -> grid.Sweep:
    return grid.resolve(cli.settings_from_args(cli.build_parser().parse_args(argv)))


def _exit_code(argv: list[str], capsys) -> tuple[int, str]:
    with pytest.raises(SystemExit) as exc:
        cli.main(argv)
    return exc.value.code, capsys.readouterr().err


# -- the grid (no Ray) ----------------------------------------------------------------------------
def test_grid_is_the_product_of_every_axis_with_names_from_the_values():
    s = _sweep(
        "--agents multimodal,lidar --seeds 0-1 --tracks training,technical "
        "--scenarios single,obstacles --axis horizon=10,15".split()
    )
    trials = grid.expand(s)
    assert len(trials) == 2 * 2 * 2 * 2 * 2
    expected = {
        (a, seed, t, sc, h)
        for a in ("multimodal", "lidar")
        for seed in (0, 1)
        for t in ("training", "technical")
        for sc in ("single", "obstacles")
        for h in ("10", "15")
    }
    assert {(t.agent, t.seed, t.track, t.scenario, t.axes["horizon"]) for t in trials} == expected
    names = {t.name for t in trials}
    assert len(names) == len(trials)
    lidar = next(
        t for t in trials if t.agent == "lidar" and t.seed == 0 and t.axes["horizon"] == "10"
    )
    assert lidar.name == f"lidar_s0_{lidar.track}_{lidar.scenario}_h10"
    assert lidar.variant == f"lidar_{lidar.track}_{lidar.scenario}_h10"  # the name minus the seed
    assert lidar.axis_flags() == ["--horizon", "10"]
    # a variant groups exactly its seeds
    variants = {}
    for t in trials:
        variants.setdefault(t.variant, []).append(t.seed)
    assert len(variants) == 16 and all(sorted(v) == [0, 1] for v in variants.values())


def test_defaults_come_from_the_study_and_explicit_flags_override_them():
    s = _sweep(["--study", "multi-agent", "--seeds", "3"])
    assert s.agents == ["multimodal", "multi-rssm", "camera", "lidar"]
    assert (s.tracks, s.scenarios) == (["head_to_head"], ["obstacles"])
    assert (s.eval_tracks, s.eval_scenario) == (["head_to_head"], "head_to_head")
    assert [t.name for t in grid.expand(s)][0] == "multimodal_s3_head-to-head_obstacles"
    s = _sweep(["--study", "single-agent", "--agents", "lidar", "--drivers", "none"])
    assert s.agents == ["lidar"] and s.drivers == [] and "technical" in s.eval_tracks
    s = _sweep(["--agents", "lidar", "--tracks", "technical,training", "--scenarios", "obstacles"])
    assert (s.eval_tracks, s.eval_scenario) == (["technical", "training"], "obstacles")


def test_axis_values_take_the_train_flag_type_and_shared_initials_are_spelled_out():
    s = _sweep(
        "--agents lidar --seeds 0 --axis model-lr=3e-4,0.0006 --axis pcont=false "
        "--axis beta_lidar=0.5 --axis batch-length=16 --axis lambda=0.9".split()
    )
    assert s.axes == {
        "model_lr": ["0.0003", "0.0006"],
        "pcont": ["false"],
        "beta_lidar": ["0.5"],
        "batch_length": ["16"],
        "lambda_": ["0.9"],
    }
    (t, _) = grid.expand(s)
    assert t.name == "lidar_s0_training_single_ml0.0003_pfalse_beta-lidar0.5_batch-length16_l0.9"
    assert t.axis_flags() == [
        "--model-lr", "0.0003", "--no-pcont", "--beta-lidar", "0.5",
        "--batch-length", "16", "--lambda", "0.9",
    ]  # fmt: skip


def test_a_sweep_file_equals_the_flag_form(tmp_path):
    path = tmp_path / "sweep.toml"
    path.write_text(
        'agents = ["multimodal", "lidar"]\nseeds = "0-2"\ntracks = "training,technical"\n'
        "steps = 300\npreset = 'tiny'\ntrain_args = \"--num-envs 2\"\nepisodes = 2\n"
        "max_episode_steps = 200\neval_tracks = ['technical']\ndrivers = ['waypoint-follower']\n"
        "[axes]\nhorizon = [10, 15]\nmodel_lr = [3e-4]\n"
    )
    from_file = _sweep(["--file", str(path)])
    from_flags = _sweep(
        [
            "--agents", "multimodal,lidar", "--seeds", "0,1,2", "--tracks", "training,technical",
            "--steps", "300", "--preset", "tiny", "--train-args", "--num-envs 2",
            "--episodes", "2", "--max-episode-steps", "200", "--eval-tracks", "technical",
            "--drivers", "waypoint-follower", "--axis", "horizon=10,15", "--axis", "model-lr=3e-4",
        ]
    )  # fmt: skip
    assert from_file == from_flags
    assert [t.name for t in grid.expand(from_file)] == [t.name for t in grid.expand(from_flags)]
    # flags override the file; an axis flag replaces the file's axis of that name
    over = _sweep(["--file", str(path), "--seeds", "4", "--axis", "horizon=20"])
    assert over.seeds == [4] and over.axes["horizon"] == ["20"] and over.agents == from_file.agents


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--agents", "lidar,wheel"], "not among"),
        (["--seeds", "0-2"], "give --agents"),
        (["--agents", "lidar", "--seeds", "2-1"], "not an integer or a range"),
        (["--agents", "lidar", "--axis", "horizon"], "FLAG=V1,V2"),
        (["--agents", "lidar", "--axis", "horizon=ten"], "not a valid int"),
        (["--agents", "lidar", "--axis", "warp=1"], "not a dreamer.train flag"),
        (["--agents", "lidar", "--axis", "seed=1,2"], "use --seeds"),
        (["--agents", "lidar", "--axis", "horizon=5,5"], "repeats"),
        (["--agents", "lidar", "--scenarios", "drag"], "scenario 'drag'"),
        (["--agents", "lidar", "--drivers", "cruise"], "driver 'cruise'"),
        (["--agents", "lidar", "--tracks", "nowhere"], "cannot load track 'nowhere'"),
        (["--agents", "lidar", "--steps", "0"], "steps must be an integer >= 1"),
        (["--agents", "lidar", "--train-args", "--warp 9"], "rejects its flags"),
        (["--resume", "/nonexistent/sweep"], "no readable sweep.json"),
    ],
)
def test_user_errors_exit_2_with_a_clear_message(argv, message, tmp_path, capsys):
    code, err = _exit_code(
        [*argv, "--dir", str(tmp_path / "s")] if "--resume" not in argv else argv, capsys
    )
    assert code == 2 and message in err
    assert not (tmp_path / "s" / "sweep.json").exists()  # nothing was started


def test_bad_sweep_files_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("agents = ['lidar']\nseed = 3\n")
    assert "unknown key(s) ['seed']" in _exit_code(["--file", str(bad)], capsys)[1]
    bad.write_text("agents = ['lidar'\n")
    assert "not valid TOML" in _exit_code(["--file", str(bad)], capsys)[1]


def test_resume_refuses_grid_flags(tmp_path, capsys):
    code, err = _exit_code(["--resume", str(tmp_path), "--seeds", "0-9"], capsys)
    assert code == 2 and "drop ['--seeds']" in err


def test_missing_ray_says_how_to_install_it(monkeypatch, tmp_path, capsys):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray raises ImportError
    with pytest.raises(grid.SweepError, match=r"racesim\[sweep\]"):
        cluster.import_ray()
    code, err = _exit_code(["--agents", "lidar", "--seeds", "0", "--dir", str(tmp_path)], capsys)
    assert code == 2 and "pip install 'racesim[sweep]'" in err and "make setup" in err
    assert not (tmp_path / "sweep.json").exists()


def test_train_command_resumes_a_started_run_and_sets_the_resource_share(tmp_path):
    s = _sweep(["--agents", "lidar", "--seeds", "2", "--axis", "pcont=off", "--preset", "tiny"])
    (t,) = grid.expand(s)
    device = commands.device_flags(gpus_per_trial=0.25, cpus_per_trial=2)
    cmd = commands.trial_train_command(s, t, tmp_path, device)
    assert cmd[1:3] == ["-m", "dreamer.train"] and "--resume" not in cmd
    flags = dict(zip(cmd[3::1], cmd[4::1], strict=False))
    assert flags["--agent"] == "lidar" and flags["--seed"] == "2" and flags["--device"] == "cuda"
    assert flags["--threads"] == "2" and flags["--logdir"] == str(tmp_path) and "--no-pcont" in cmd
    (tmp_path / "config.json").write_text("{}")  # killed before its first checkpoint
    assert "--resume" in commands.trial_train_command(s, t, tmp_path, device)
    assert commands.device_flags(0, 0.5) == ["--device", "cpu", "--threads", "1"]


def test_gpus_are_counted_from_cuda_visible_devices(monkeypatch):
    monkeypatch.setenv("CUDA_VISIBLE_DEVICES", "0,1,3")
    assert cluster.detect_gpus() == 3
    monkeypatch.setenv("CUDA_VISIBLE_DEVICES", "1,-1,2")  # CUDA stops at the invalid entry
    assert cluster.detect_gpus() == 1
    monkeypatch.setenv("CUDA_VISIBLE_DEVICES", "")
    assert cluster.detect_gpus() == 0


def test_metrics_tail_reads_only_new_rows_and_skips_a_cut_line(tmp_path):
    path = tmp_path / "metrics.jsonl"
    tail = progress.MetricsTail(path)
    tail.update()  # no file yet
    assert tail.step is None
    rows = [
        {"kind": "perf", "step": 100, "steps_per_s": 50.0},
        {"kind": "eval", "step": 200, "progress": 0.25},
        {"kind": "episode", "step": 300, "progress": 0.1},
    ]
    path.write_text("".join(json.dumps(r) + "\n" for r in rows) + '{"kind": "pe')
    tail.update()
    assert (tail.step, tail.steps_per_s, tail.eval_progress) == (300, 50.0, 0.25)
    with path.open("a") as f:  # the cut line is finished, then a killed process left garbage
        f.write('rf", "step": 400, "steps_per_s": 80.0}\n{"kind": "ev\n')
        f.write(json.dumps({"kind": "train", "step": 500}) + "\n")
    tail.update()
    assert (tail.step, tail.steps_per_s, tail.eval_progress) == (500, 80.0, 0.25)


def _evaluation(names: dict[str, float], track: str = "training") -> dict:
    """A dreamer.evaluate result whose entries have the given mean progress (%)."""
    rows = {
        n: {
            "mean_progress_pct": p,
            "collisions_pct": 10.0,
            "tracks": {track: {"mean_progress_pct": p, "collisions_pct": 10.0, "runs": []}},
        }
        for n, p in names.items()
    }
    settings = {"scenario": "single", "episodes": 1, "max_episode_steps": 100, "start": "grid"}
    return {"settings": {**settings, "tracks": [track]}, "agents": rows}


def test_finalize_merges_the_drivers_and_aggregates_over_seeds(tmp_path, capsys):
    s = _sweep(["--agents", "lidar,camera", "--seeds", "0-1", "--drivers", "follow-the-gap"])
    trials = grid.expand(s)
    progress = {t.name: 10.0 * (i + 1) for i, t in enumerate(trials)}  # 10, 20, 30, 40
    for t in trials[:3]:  # camera_s1 failed: no evaluation, no metrics
        run = tmp_path / t.name
        run.mkdir()
        (run / "evaluation.json").write_text(json.dumps(_evaluation({t.name: progress[t.name]})))
        rows = [{"kind": "episode", "step": 100 * k, "progress": 0.1 * k} for k in range(1, 6)]
        (run / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    (tmp_path / "drivers.json").write_text(json.dumps(_evaluation({"follow-the-gap": 55.0})))
    summary = aggregate.finalize(tmp_path, s, trials)
    merged = json.loads((tmp_path / "evaluation.json").read_text())
    assert list(merged["agents"]) == [t.name for t in trials[:3]] + ["follow-the-gap"]
    lidar = summary["lidar_training_single"]["training"]
    assert lidar["seeds"] == 2 and lidar["mean"]["mean_progress_pct"] == pytest.approx(15.0)
    assert lidar["ci"]["mean_progress_pct"] == [10.0, 20.0]  # two seeds: the exact bootstrap
    camera = summary["camera_training_single"]["training"]
    assert camera["seeds"] == 1 and camera["mean"]["mean_progress_pct"] == pytest.approx(30.0)
    results = (tmp_path / "results.md").read_text()
    assert "follow-the-gap" in results and "camera_training_single (mean of 1 seed)" in results
    # one seed has no interval over seeds; two do
    assert "camera_training_single (95% CI" not in results
    assert "lidar_training_single (95% CI over seeds)" in results
    assert (tmp_path / "curves.png").read_bytes()[:4] == b"\x89PNG"
    assert json.loads((tmp_path / "summary.json").read_text()) == summary
    assert "lidar_training_single (mean of 2 seeds)" in capsys.readouterr().out


# -- end to end on local Ray ----------------------------------------------------------------------
@pytest.fixture(scope="module")
def ray_local():
    """One local Ray (2 CPUs) for this module; dreamer.sweep reuses a connected Ray."""
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False)
    yield ray
    ray.shutdown()


def _train_pids(logdir: Path) -> list[int]:
    """dreamer.train processes whose command line names `logdir`."""
    pids = []
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            cmd = (proc / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if b"dreamer.train" in cmd and str(logdir).encode() in cmd:
            pids.append(int(proc.name))
    return pids


def _stopped(pid: int, timeout: float = 5.0) -> bool:
    """Wait until `pid` is stopped (SIGSTOP is delivered asynchronously); False if it exited."""
    end = time.time() + timeout
    while time.time() < end:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except (OSError, IndexError):
            return False
        if state in ("T", "t"):
            return True
        if state in ("Z", "X"):
            return False
        time.sleep(0.001)
    return False


def _kill_after_its_first_checkpoint(
    victim: Path, alive, deadline: float
) -> tuple[dict | None, str]:
    """SIGKILL the trainer of `victim` once its first checkpoint exists, as a lost process
    would die. No race with the trainer finishing first: at every look the trainer is held
    (SIGSTOP, then SIGCONT if there is nothing to see yet), so it cannot write its last
    checkpoint and exit between the look and the kill. Returns the pid and the checkpoint's
    step (None if the sweep ended or the deadline passed first), and what it saw."""
    seen = []
    while alive() and time.time() < deadline:
        for pid in _train_pids(victim):
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGSTOP)
            try:  # SIGCONT however the look ends, so no trainer is left stopped
                if not _stopped(pid):
                    seen.append(f"{pid} exited (or was not held) before the look")
                    continue
                if (victim / "checkpoint.pt").exists():
                    step = trial_steps(victim)
                    os.kill(pid, signal.SIGKILL)
                    return {"pid": pid, "checkpoint_step": step}, "; ".join(seen)
            finally:
                with contextlib.suppress(ProcessLookupError):
                    os.kill(pid, signal.SIGCONT)
            if not seen or seen[-1] != f"{pid} held, no checkpoint yet":
                seen.append(f"{pid} held, no checkpoint yet")
        time.sleep(0.02)
    return None, "; ".join(seen) or f"no trainer of {victim}"


@pytest.fixture(scope="module")
def killed_sweep(ray_local, tmp_path_factory):
    """A 1 agent x 2 seeds tiny sweep (the aggregate over seeds; several variants' aggregates:
    the tests above); once lidar_s0's first checkpoint exists its train
    subprocess is SIGKILLed (from outside, as a lost process would be; held at each look, so
    the trial cannot finish first however loaded the machine is). No driver baseline here
    (one process less on 2 cores): test_finalize_merges_the_drivers covers that part."""
    import torch  # noqa: F401  (imported before the race against the trial, not during it)

    root = tmp_path_factory.mktemp("sweep") / "sw"
    argv = [
        "--agents", "lidar", "--seeds", "0-1", "--steps", str(STEPS),
        "--preset", "tiny", "--train-args", "--checkpoint-every 200", "--episodes", "1",
        "--max-episode-steps", "100", "--drivers", "none", "--dir", str(root),
        "--refresh", "0.5",
    ]  # fmt: skip
    out, result = io.StringIO(), {}

    def run():
        with contextlib.redirect_stdout(out):
            result["rc"] = cli.main(argv)

    thread = threading.Thread(target=run)
    thread.start()
    killed, watcher = _kill_after_its_first_checkpoint(
        root / "lidar_s0_training_single", thread.is_alive, deadline=time.time() + 150
    )
    thread.join(timeout=240)
    assert not thread.is_alive(), "the sweep did not finish"
    return {
        "root": root, "rc": result.get("rc"), "out": out.getvalue(), "killed": killed,
        "watcher": watcher,
    }  # fmt: skip


def test_sweep_trains_evaluates_and_aggregates_every_trial(killed_sweep):
    root, out = killed_sweep["root"], killed_sweep["out"]
    assert killed_sweep["rc"] == 0, out
    names = [f"lidar_s{s}_training_single" for s in (0, 1)]
    merged = json.loads((root / "evaluation.json").read_text())
    assert list(merged["agents"]) == names
    for name in names:
        run = root / name
        assert (run / "metrics.jsonl").stat().st_size > 0
        assert trial_steps(run) >= STEPS
        own = json.loads((run / "evaluation.json").read_text())
        assert list(own["agents"]) == [name] and own["settings"]["tracks"] == ["training"]
        assert "=== attempt 1 of 4" in (run / "train.log").read_text()
    # the aggregate: each variant's mean over its two seeds, computed here from the trials
    summary = json.loads((root / "summary.json").read_text())
    assert set(summary) == {"lidar_training_single"}
    for agent in ("lidar",):
        entry = summary[f"{agent}_training_single"]["training"]
        seeds = [merged["agents"][f"{agent}_s{s}_training_single"] for s in (0, 1)]
        want = np.mean([r["tracks"]["training"]["mean_progress_pct"] for r in seeds])
        assert entry["seeds"] == 2 and entry["mean"]["mean_progress_pct"] == pytest.approx(want)
    results = (root / "results.md").read_text()
    assert "lidar_training_single (mean of 2 seeds)" in results
    png = (root / "curves.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    # the live table showed the trials and their final states
    assert "trial" in out and "steps/s" in out and f"{STEPS}/{STEPS}" in out
    assert out.count(": done (") == 2


def test_a_killed_trial_is_retried_and_resumes_from_its_checkpoint(killed_sweep):
    killed = killed_sweep["killed"]
    assert killed is not None, f"not killed; the watcher saw: {killed_sweep['watcher']}"
    run = killed_sweep["root"] / "lidar_s0_training_single"
    log = (run / "train.log").read_text()
    assert "=== attempt 1 of 4" in log and "=== attempt 2 of 4 (resuming at step" in log
    resumed_at = int(log.split("resuming at step ")[1].split(")")[0])
    assert 200 <= killed["checkpoint_step"] < STEPS, "killed after training, not during it"
    assert resumed_at == killed["checkpoint_step"]
    assert "lidar_s0_training_single: done" in killed_sweep["out"]
    assert "2 attempt(s)" in killed_sweep["out"]
    # the second process's rows (time_s restarts) continue the step counter
    rows = []
    for line in (run / "metrics.jsonl").read_text().splitlines():
        with contextlib.suppress(ValueError):
            rows.append(json.loads(line))
    restart = next(i for i in range(1, len(rows)) if rows[i]["time_s"] < rows[i - 1]["time_s"])
    first, second = rows[:restart], rows[restart:]
    assert first[0]["step"] < 200  # the first attempt started from zero
    assert second[0]["kind"] == "resume" and second[0]["step"] == resumed_at  # then it goes on
    assert min(r["step"] for r in second[1:]) > resumed_at
    assert second[-1]["updates"] > 0 and trial_steps(run) >= STEPS


def test_resume_of_a_finished_sweep_runs_no_trial(killed_sweep, monkeypatch, capsys):
    root = killed_sweep["root"]
    watched = [p for p in root.glob("*/*") if p.name in ("checkpoint.pt", "metrics.jsonl")]
    watched += list(root.glob("*/evaluation.json"))
    before = {p: p.stat().st_mtime_ns for p in watched}
    results_before = (root / "results.md").stat().st_mtime_ns

    def no_ray():
        raise AssertionError("a finished sweep must not need Ray")

    monkeypatch.setattr(cluster, "import_ray", no_ray)
    assert cli.main(["--resume", str(root)]) == 0
    out = capsys.readouterr().out
    assert "2 trials, 2 finished" in out and "no trial to run" in out
    assert {p: p.stat().st_mtime_ns for p in watched} == before
    assert (root / "results.md").stat().st_mtime_ns > results_before  # the aggregate is rebuilt
    assert "lidar_training_single (mean of 2 seeds)" in out
