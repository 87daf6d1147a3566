"""Bad input and damaged run files against the `dreamer` command lines (issue 16, Python side).

Every case runs in its own subprocess with a timeout, so an abort, a panic or a hang fails the
test instead of taking pytest down. Each asserts the exception type (or the command line's
exit status) and that the message names the problem; the cases on a saved run also assert that
nothing in it changed.
"""

from __future__ import annotations

import hashlib
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import TIMEOUT_S, make_tiny_run, run_python


def run_cli(*args: str) -> subprocess.CompletedProcess:
    """`python -m <args>` with a timeout."""
    return subprocess.run(
        [sys.executable, "-m", *args], capture_output=True, text=True, timeout=TIMEOUT_S
    )


def snapshot(directory: Path) -> dict[str, str]:
    """Every file under `directory` by relative path -> SHA-256 of its bytes."""
    return {
        str(p.relative_to(directory)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(directory.rglob("*"))
        if p.is_file()
    }


# -- every schedule and model option is validated, with the allowed range in the message ---------
@pytest.mark.parametrize(
    "flags, words",
    [
        (["--train-every", "0"], ["train_every", "--train-every", ">= 1", "got 0"]),
        (["--eval-episodes", "0"], ["eval_episodes", ">= 1"]),
        (["--action-repeat", "-1"], ["action_repeat", ">= 0", "got -1"]),
        (["--select-episodes", "0"], ["select_episodes", ">= 1"]),
        (["--select-every", "-5"], ["select_every", ">= 0"]),
        (["--log-every", "0"], ["log_every", ">= 1"]),
        (["--checkpoint-every", "0"], ["checkpoint_every", ">= 1"]),
        (["--steps", "0"], ["steps", ">= 1"]),
        (["--num-envs", "0"], ["num_envs", ">= 1"]),
        (["--seed", "-1"], ["seed", "in [0, 4611686018427387904]"]),
        (["--gamma", "0"], ["gamma", "in (0.0, 1.0]"]),
        (["--lambda", "1.5"], ["lambda_", "--lambda", "in [0.0, 1.0]"]),
        (["--grad-clip", "0"], ["grad_clip", "> 0.0"]),
        (["--grad-clip", "inf"], ["grad_clip", "finite"]),
        (["--free-nats", "nan"], ["free_nats", "finite"]),
        (["--model-lr", "-0.001"], ["model_lr", "> 0"]),
        (["--min-std", "0"], ["min_std", "> 0"]),
        (["--expl-noise", "-0.1"], ["expl_noise", ">= 0"]),
        (["--lidar-dec-units", "16", "0"], ["lidar_dec_units", ">= 1", "got 0"]),
        (["--steer-penalty", "-1"], ["steer_penalty", ">= 0"]),
        (["--collision-penalty", "1"], ["collision_penalty", "<= 0"]),
        (["--progress-scale", "0"], ["progress_scale", "> 0"]),
        (["--cnn-act", "tanh"], ["cnn_act", "'tanh'", "relu"]),
        (["--scenario", "race"], ["scenario", "'race'", "head_to_head"]),
        (["--agent", "lidar", "--action-repeat", "300"], ["action_repeat 300", "max_episode"]),
        (["--agent", "lidar", "--mvae"], ["mvae", "product-of-experts"]),
    ],
)
def test_bad_option_raises_value_error_naming_it(flags, words):
    out = run_python(
        f"""
        from dreamer.config import parse_config
        report(lambda: parse_config(["--preset", "tiny", *{flags!r}], cuda_available=False))
        """
    )
    assert out["type"] == "ValueError", out
    for word in words:
        assert word in out["message"], (word, out["message"])


def test_train_command_line_refuses_a_livelock_schedule_with_exit_2(tmp_path):
    logdir = tmp_path / "run"
    proc = run_cli(
        "dreamer.train", "--preset", "tiny", "--train-every", "0", "--logdir", str(logdir)
    )
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert "error: train_every (--train-every" in proc.stderr and ">= 1" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert not logdir.exists()  # refused before anything was written


@pytest.mark.parametrize(
    "flags, words",
    [
        (["--track", "nowhere"], ["unknown track", "nowhere"]),
        (["--eval-track", "nowhere"], ["unknown track", "nowhere"]),
        (["--track", "/nonexistent/track.toml"], ["cannot read track file"]),
    ],
)
def test_train_refuses_an_unknown_track_before_writing(tmp_path, flags, words):
    """The env, the side-evaluation env and the selection env are all built before the run
    starts, so a bad --eval-track fails at once instead of at the first evaluation."""
    logdir = tmp_path / "run"
    proc = run_cli("dreamer.train", "--preset", "tiny", "--logdir", str(logdir), *flags)
    assert proc.returncode == 2, proc.stderr[-2000:]
    for word in words:
        assert word in proc.stderr, (word, proc.stderr[-1000:])
    assert "Traceback" not in proc.stderr
    assert not logdir.exists()


# -- a resume reads the run's config first and refuses conflicting flags -------------------------
@pytest.fixture
def saved_run(tmp_path):
    """A tiny multimodal run directory (config.json, checkpoint.pt, metrics.jsonl)."""
    return make_tiny_run(tmp_path / "run", "multimodal")


@pytest.mark.parametrize(
    "flags, refused",
    [
        (["--agent", "lidar"], ["--agent 'lidar'", "'multimodal'"]),
        (["--preset", "cpu"], ["--preset 'cpu'", "'tiny'"]),
        (["--agent", "camera", "--batch-size", "7"], ["--agent 'camera'", "--batch-size 7"]),
    ],
)
def test_resume_with_conflicting_flags_names_them_and_writes_nothing(saved_run, flags, refused):
    before = snapshot(saved_run)
    out = run_python(
        f"""
        from dreamer.config import parse_config
        report(lambda: parse_config(["--resume", "--logdir", {str(saved_run)!r}, *{flags!r}]))
        """
    )
    assert out["type"] == "ValueError", out
    for word in ("--resume", str(saved_run), *refused):
        assert word in out["message"], (word, out["message"])
    assert snapshot(saved_run) == before


def test_resume_command_line_refuses_a_changed_agent_and_keeps_the_run(saved_run):
    before = snapshot(saved_run)
    proc = run_cli("dreamer.train", "--resume", "--logdir", str(saved_run), "--agent", "lidar")
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert "--agent 'lidar' (the run has 'multimodal')" in proc.stderr
    assert snapshot(saved_run) == before


def test_resume_without_flags_takes_the_stored_options(saved_run):
    out = run_python(
        f"""
        import dataclasses
        from dreamer.config import load_config, parse_config
        cfg = parse_config(["--resume", "--logdir", {str(saved_run)!r}, "--steps", "999"])
        stored = load_config({str(saved_run / "config.json")!r})
        report(lambda: {{k: v for k, v in dataclasses.asdict(cfg).items()
                         if v != getattr(stored, k)}})
        """
    )
    assert out["type"] is None, out
    assert out["value"] == {"steps": 999, "resume": True}  # everything else is the run's


def test_resume_of_a_run_without_config_json_is_refused(saved_run):
    (saved_run / "config.json").unlink()
    before = snapshot(saved_run)
    out = run_python(
        f"""
        from dreamer.config import parse_config
        report(lambda: parse_config(["--resume", "--logdir", {str(saved_run)!r}]))
        """
    )
    assert out["type"] == "ValueError" and "no config.json" in out["message"], out
    assert snapshot(saved_run) == before


def test_train_in_a_directory_holding_a_run_without_resume_is_refused(saved_run):
    before = snapshot(saved_run)
    out = run_python(
        f"""
        from dreamer.config import parse_config
        from dreamer.train import train
        report(lambda: train(parse_config(["--preset", "tiny", "--logdir", {str(saved_run)!r}])))
        """
    )
    assert out["type"] == "ValueError" and "already holds a run" in out["message"], out
    assert "--resume" in out["message"]
    assert snapshot(saved_run) == before


def test_direct_train_call_with_a_conflicting_config_is_refused(saved_run):
    """train(cfg) from Python checks the stored config too, not only the command line."""
    before = snapshot(saved_run)
    out = run_python(
        f"""
        import dataclasses
        from dreamer.config import load_config
        from dreamer.train import train
        stored = load_config({str(saved_run / "config.json")!r})
        cfg = dataclasses.replace(stored, resume=True, train_every=50)
        report(lambda: train(cfg))
        """
    )
    assert out["type"] == "ValueError", out
    assert "--train-every 50 (the run has 100)" in out["message"]
    assert snapshot(saved_run) == before


# -- damaged run files: errors name the file and the problem --------------------------------------
@pytest.mark.parametrize(
    "damage, words",
    [
        ("truncate", ["truncated or corrupt"]),
        ("empty", ["empty (0 bytes)"]),
        ("junk", ["cannot be read"]),
    ],
)
def test_resume_from_a_damaged_checkpoint_names_it_and_writes_nothing(saved_run, damage, words):
    ckpt = saved_run / "checkpoint.pt"
    data = ckpt.read_bytes()
    ckpt.write_bytes(
        {"truncate": data[: len(data) // 2], "empty": b"", "junk": b"not a checkpoint" * 9}[damage]
    )
    before = snapshot(saved_run)
    out = run_python(
        f"""
        from dreamer.config import parse_config
        from dreamer.train import train
        report(lambda: train(parse_config(["--resume", "--logdir", {str(saved_run)!r}])))
        """
    )
    assert out["type"] == "UnreadableFileError" and "ValueError" in out["mro"], out
    assert f"checkpoint {ckpt} cannot be read" in out["message"]
    for word in words:
        assert word in out["message"], (word, out["message"])
    assert snapshot(saved_run) == before


def test_evaluate_of_a_truncated_checkpoint_exits_2_naming_the_file(saved_run):
    ckpt = saved_run / "checkpoint.pt"
    ckpt.write_bytes(ckpt.read_bytes()[:1000])
    proc = run_cli(
        "dreamer.evaluate", "--agent", f"mm={saved_run}", "--checkpoint", "last",
        "--episodes", "1", "--max-episode-steps", "20",
    )  # fmt: skip
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert f"checkpoint {ckpt} cannot be read" in proc.stderr and "truncated" in proc.stderr
    assert "Traceback" not in proc.stderr


@pytest.mark.parametrize(
    "text, words",
    [
        ('{"agent": "multimodal", "pres', ["run config", "cannot be read", "JSONDecodeError"]),
        ("[1, 2]", ["run config", "JSON list, not an object"]),
        (None, ["run config", "train_every", ">= 1", "got 0"]),
    ],
)
def test_a_damaged_config_json_names_the_file(saved_run, text, words):
    path = saved_run / "config.json"
    if text is None:  # hand-edited into a livelock
        path.write_text(path.read_text().replace('"train_every": 100', '"train_every": 0'))
    else:
        path.write_text(text)
    out = run_python(
        f"""
        from dreamer.config import parse_config
        report(lambda: parse_config(["--resume", "--logdir", {str(saved_run)!r}]))
        """
    )
    assert out["type"] in ("UnreadableFileError", "ValueError") and "ValueError" in out["mro"]
    assert str(path) in out["message"]
    for word in words:
        assert word in out["message"], (word, out["message"])


def test_torn_metrics_line_is_a_warning_and_a_damaged_middle_line_an_error(tmp_path):
    path = tmp_path / "metrics.jsonl"
    path.write_text('{"kind": "perf", "step": 8}\n{"kind": "perf", "step": 16}\n{"kind": "epi')
    torn = run_python(
        f"""
        from dreamer.fileio import read_jsonl
        report(lambda: [r["step"] for r in read_jsonl({str(path)!r})])
        """
    )
    assert torn["type"] is None and torn["value"] == [8, 16]
    assert len(torn["warnings"]) == 1 and str(path) in torn["warnings"][0]
    assert "line 3 is incomplete" in torn["warnings"][0]
    path.write_text('{"kind": "perf", "step": 8}\n{"kind": "ep{"kind": "perf", "step": 16}\n')
    bad = run_python(
        f"""
        from dreamer.fileio import read_jsonl
        report(lambda: read_jsonl({str(path)!r}))
        """
    )
    assert bad["type"] == "UnreadableFileError", bad
    assert f"{path}: line 2 is not a JSON object" in bad["message"]


def test_analyze_curves_read_a_killed_runs_metrics(saved_run):
    with (saved_run / "metrics.jsonl").open("a") as f:
        f.write('{"kind": "episode", "step": 99000, "prog')  # the write a kill cut off
    out = run_python(
        f"""
        from dreamer.analyze.curves import read_metrics
        report(lambda: read_metrics({str(saved_run)!r}, "episode", "progress")[0].tolist())
        """
    )
    assert out["type"] is None and len(out["value"]) == 12  # the 12 whole rows
    assert any("metrics.jsonl: line 13 is incomplete" in w for w in out["warnings"])


# -- the other command lines ----------------------------------------------------------------------
@pytest.mark.parametrize(
    "args, words",
    [
        (["--episodes", "0"], ["--episodes must be >= 1"]),
        (["--opponent-gap", "-1"], ["--opponent-gap must be >= 0"]),
        (["--lidar-noise", "nan"], ["--lidar-noise must be finite"]),
        (["--num-obstacles", "-2"], ["--num-obstacles must be >= 0"]),
        (["--race-laps", "-1"], ["--race-laps must be >= 0"]),
        (["--checkpoint", "first"], ["--checkpoint", "'first'"]),
    ],
)
def test_evaluate_refuses_bad_options_with_exit_2(args, words):
    proc = run_cli("dreamer.evaluate", "--policy", "waypoint-follower", *args)
    assert proc.returncode == 2, proc.stderr[-2000:]
    for word in words:
        assert word in proc.stderr, (word, proc.stderr[-1000:])
    assert "Traceback" not in proc.stderr


@pytest.mark.parametrize(
    "args, words",
    [
        (["--max-episode-steps", "0"], ["--max-episode-steps must be >= 1"]),
        (["--eval-seed", "-3"], ["--eval-seed must be >= 0"]),
        (["--checkpoint", "first"], ["--checkpoint", "'first'"]),
    ],
)
def test_experiments_refuse_bad_options_with_exit_2(args, words):
    proc = run_cli("dreamer.experiments", "multi-agent", "--dry-run", *args)
    assert proc.returncode == 2, proc.stderr[-2000:]
    for word in words:
        assert word in proc.stderr, (word, proc.stderr[-1000:])
