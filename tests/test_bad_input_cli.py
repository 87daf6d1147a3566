"""Bad input and damaged run files against the `dreamer` command lines (issue 16, Python side).

Every case runs in its own subprocess with a timeout, so an abort, a panic or a hang fails the
test instead of taking pytest down. Each asserts the exception type (or the command line's
exit status) and that the message names the problem; the cases on a saved run also assert that
nothing in it changed.
"""

from __future__ import annotations

import hashlib
import json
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
        (["--steer-penalty", "-1"], ["steer_penalty", "in [0.0, 1000000.0]"]),
        (["--collision-penalty", "1"], ["collision_penalty", "in [-1000000.0, 0.0]"]),
        (["--progress-scale", "-1"], ["progress_scale", "in [0.0, 1000000.0]"]),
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


# -- issue 25: special files, a second writer, output paths, a full disk, late failures ---------
def tmp_files(directory: Path) -> list[str]:
    """The temp files a writer left under `directory` (racesim._files' `.NAME.tmpPID.EXT`)."""
    return sorted(str(p) for p in directory.rglob(".*.tmp*"))


@pytest.mark.parametrize("which", ["config.json", "checkpoint.pt", "metrics.jsonl", "replay"])
def test_run_files_that_are_special_files_are_refused_without_blocking(saved_run, which):
    """Item 2: a run file replaced by a FIFO (which would block the read) or /dev/zero (which
    would never end it) is an UnreadableFileError naming it, at once; a replay episode that is
    one is skipped with a warning, left on disk."""
    import os

    if which == "replay":
        (saved_run / "replay").mkdir()
        os.mkfifo(saved_run / "replay" / "0000000-12.npz")
        body = f"""
        from dreamer.replay import Replay
        r = Replay({str(saved_run / "replay")!r})
        report(lambda: [r.load(), r.skipped])
        """
    else:
        target = saved_run / which
        target.unlink()
        if which == "metrics.jsonl":
            target.symlink_to("/dev/zero")
            body = f"""
            from dreamer.fileio import read_jsonl
            report(lambda: read_jsonl({str(target)!r}))
            """
        else:
            os.mkfifo(target)
            call = (
                f"parse_config(['--resume', '--logdir', {str(saved_run)!r}])"
                if which == "config.json"
                else f"check_archive({str(target)!r}, 'checkpoint')"
            )
            body = f"""
            from dreamer.config import parse_config
            from dreamer.fileio import check_archive
            report(lambda: {call})
            """
    before = snapshot(saved_run)
    out = run_python(body, timeout=60)
    if which == "replay":
        assert out["type"] is None, out
        loaded, skipped = out["value"]
        assert loaded == 0 and "FIFO" in skipped[0][1], out
        assert any("skipped 1 unreadable" in w for w in out["warnings"]), out
    else:
        assert out["type"] == "UnreadableFileError", out
        kind = "character device" if which == "metrics.jsonl" else "FIFO"
        assert kind in out["message"] and which in out["message"], out
    assert snapshot(saved_run) == before


def test_a_file_that_grows_past_its_cap_while_read_is_refused(tmp_path):
    """Item 2: a file whose reading goes on past its size (here /proc's, which report 0 bytes)
    is cut at the kind's cap (lowered here to 64 bytes) and refused."""
    out = run_python(
        """
        from dreamer import fileio
        from dreamer.config import load_config
        fileio.MAX_BYTES["run config"] = 64
        report(lambda: load_config("/proc/self/maps"))
        """
    )
    assert out["type"] == "UnreadableFileError" and "grew past the 64 bytes" in out["message"]


def test_a_track_given_to_the_trainer_that_is_a_fifo_fails_at_once(tmp_path):
    import os

    os.mkfifo(tmp_path / "t.toml")
    logdir = tmp_path / "run"
    proc = run_cli("dreamer.train", "--preset", "tiny", "--logdir", str(logdir),
                   "--track", str(tmp_path / "t.toml"))  # fmt: skip
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert "FIFO (named pipe), not a regular file" in proc.stderr
    assert "Traceback" not in proc.stderr and not logdir.exists()


LOCK_HOLDER = """
import sys, time
from dreamer.runlock import RunLock
lock = RunLock.acquire(sys.argv[1])
print("LOCKED", flush=True)
time.sleep(120)
"""


def test_a_second_trainer_on_a_run_folder_in_use_is_refused_and_a_killed_holder_frees_it(
    tmp_path,
):
    """Item 3: the run folder's lock is taken before anything is checked or written, so a
    second `dreamer.train` on a folder another process holds exits 2 at once naming the
    holder, writing nothing; the OS drops a killed holder's lock, so the folder is free again."""
    import signal
    import subprocess

    logdir = tmp_path / "twin"
    holder = subprocess.Popen(
        [sys.executable, "-c", LOCK_HOLDER, str(logdir)], stdout=subprocess.PIPE, text=True
    )
    try:
        assert holder.stdout.readline().strip() == "LOCKED"
        before = snapshot(logdir)
        proc = run_cli("dreamer.train", "--preset", "tiny", "--logdir", str(logdir))
        assert proc.returncode == 2, proc.stderr[-2000:]
        assert f"logdir {logdir} is in use by another run (pid {holder.pid} on host" in proc.stderr
        assert "Traceback" not in proc.stderr
        assert snapshot(logdir) == before
    finally:
        holder.send_signal(signal.SIGKILL)
        holder.wait()
    out = run_python(
        f"""
        from dreamer.runlock import RunLock
        report(lambda: RunLock.acquire({str(logdir)!r}).held)
        """
    )
    assert out["value"] is True, out


RACE = """
import sys, time
from dreamer.runlock import RunLock, RunLockedError
start = float(sys.argv[2])
while time.time() < start:
    pass
try:
    lock = RunLock.acquire(sys.argv[1])
    print("HELD", flush=True)
    time.sleep(3)
except RunLockedError as err:
    print("REFUSED " + str(err), flush=True)
"""


def test_trainers_started_at_the_same_instant_on_one_folder_get_it_once(tmp_path):
    """Item 3, the issue's race (two trainers started together): of processes taking a run
    folder's lock at the same instant exactly one gets it; the others are refused naming it."""
    import subprocess
    import time

    logdir = tmp_path / "twin"
    at = str(time.time() + 2.0)
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", RACE, str(logdir), at], stdout=subprocess.PIPE, text=True
        )
        for _ in range(4)
    ]
    outs = [p.communicate(timeout=TIMEOUT_S)[0] for p in procs]
    assert sum(o.startswith("HELD") for o in outs) == 1, outs
    assert all("in use by another run (pid" in o for o in outs if not o.startswith("HELD"))


@pytest.mark.parametrize(
    "train_args, words",
    [
        ("--seed 3 --logdir X", ["--seed, --logdir are set by the study"]),
        ("--logd=X", ["--logdir is set by the study"]),
        ("--gamma 5", ["gamma (--gamma", "in (0.0, 1.0]", "got 5.0"]),
        ("--mvae", ["mvae needs a product-of-experts agent", "lidar trials"]),
        ("--num-envs 'two", ["--train-args", "No closing quotation"]),
        ("--no-such-flag", ["unrecognized arguments: --no-such-flag"]),
    ],
    ids=["owned", "owned_abbreviated", "bad_value", "agent_specific", "quote", "unknown"],
)
def test_experiments_check_train_args_before_any_trial(tmp_path, train_args, words):
    """Item 3 and 8: `--train-args` may not give a trial's own options (two trials would share
    a folder or a seed), and the rest is checked with dreamer.train's parser and validation
    before any trial starts, with the trainer's message."""
    root = tmp_path / "study"
    proc = run_cli("dreamer.experiments", "single-agent", "--agents", "lidar,multimodal",
                   "--seeds", "0", "--root", str(root), f"--train-args={train_args}")  # fmt: skip
    assert proc.returncode == 2, proc.stderr[-2000:]
    for word in words:
        assert word in proc.stderr, (word, proc.stderr[-1500:])
    assert "Traceback" not in proc.stderr and not root.exists()


def test_experiments_give_each_trial_its_own_folder_and_refuse_absurd_seed_lists(tmp_path):
    dry = run_cli("dreamer.experiments", "single-agent", "--agents", "lidar,lidar", "--seeds",
                  "0,0", "--dry-run", "--root", str(tmp_path / "s"))  # fmt: skip
    assert dry.returncode == 0, dry.stderr[-2000:]
    assert dry.stdout.count("-m dreamer.train") == 1  # one lidar_s0 trial, not four
    proc = run_cli("dreamer.experiments", "multi-agent", "--seeds", "0-100000000", "--dry-run")
    assert proc.returncode == 2 and "at most 1000 trials" in proc.stderr, proc.stderr[-1000:]


@pytest.mark.parametrize("kind", ["directory", "under_a_file", "study_root_file"])
def test_output_paths_are_checked_before_the_work_starts(tmp_path, kind):
    """Item 4: an output that is a directory or lies under a regular file fails in seconds
    (before torch is loaded and any episode is played), naming the path; nothing is written."""
    (tmp_path / "file").write_text("keep")
    if kind == "study_root_file":
        proc = run_cli("dreamer.experiments", "single-agent", "--root", str(tmp_path / "file"),
                       "--dry-run")  # fmt: skip
        words = ["study folder", "is a file, not a directory"]
    else:
        out = tmp_path if kind == "directory" else tmp_path / "file" / "x.md"
        proc = run_cli("dreamer.evaluate", "--policy", "waypoint-follower", "--markdown", str(out))
        words = ["--markdown", "is a directory" if kind == "directory" else "is not a directory"]
    assert proc.returncode == 2, proc.stderr[-2000:]
    for word in words:
        assert word in proc.stderr, (word, proc.stderr[-1000:])
    assert (tmp_path / "file").read_text() == "keep" and not tmp_files(tmp_path)


def test_an_output_fifo_is_written_in_place_and_stays_a_fifo(tmp_path):
    """Item 4: the rename of an atomic write would replace what the path names (a device node,
    a FIFO) with a regular file: those are written in place; a FIFO nobody reads is refused
    instead of blocking, and the analyze command line checks its outputs too."""
    import os
    import stat
    import threading

    fifo = tmp_path / "results.json"
    os.mkfifo(fifo)
    got = []
    reader = threading.Thread(target=lambda: got.append(fifo.read_text()))
    reader.start()
    out = run_python(
        f"""
        from dreamer.fileio import atomic_write_text
        report(lambda: atomic_write_text({str(fifo)!r}, '{{"ok": 1}}', "results JSON"))
        """,
        timeout=60,
    )
    reader.join(timeout=60)
    assert out["type"] is None, out
    assert got == ['{"ok": 1}'] and stat.S_ISFIFO(fifo.stat().st_mode)
    unread = run_python(
        f"""
        from dreamer.fileio import atomic_write_text
        report(lambda: atomic_write_text({str(fifo)!r}, "x", "results JSON"))
        """,
        timeout=60,
    )
    assert unread["type"] == "OutputError" and "no process reads this FIFO" in unread["message"]
    assert stat.S_ISFIFO(fifo.stat().st_mode) and not tmp_files(tmp_path)
    proc = run_cli("dreamer.analyze", "curves", str(tmp_path), "--out", str(tmp_path))
    assert proc.returncode == 2 and "--out" in proc.stderr and "is a directory" in proc.stderr


def _tmpfs_works() -> bool:
    import subprocess

    try:
        return (
            subprocess.run(
                ["unshare", "-Urm", "sh", "-c", "mount -t tmpfs -o size=64k tmpfs /tmp"],
                capture_output=True,
                timeout=30,
            ).returncode
            == 0
        )
    except (OSError, subprocess.TimeoutExpired):
        return False


DISK_FULL_RUN = """
import os, subprocess, sys, json
logdir, limit = sys.argv[1], sys.argv[2]
cmd = [sys.executable, "-m", "dreamer.train", "--preset", "tiny", "--agent", "lidar",
       "--steps", "2000", "--prefill", "80", "--select-every", "0", "--eval-every", "200",
       "--logdir", logdir]
if limit == "tmpfs":
    import shutil
    folder = os.path.dirname(logdir)
    left = shutil.disk_usage(folder).free - 96 * 1024
    with open(os.path.join(folder, "filler"), "wb") as f:
        f.write(b"\\0" * left)
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
else:
    import resource
    def small():
        resource.setrlimit(resource.RLIMIT_FSIZE, (64 * 1024, 64 * 1024))
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600, preexec_fn=small)
temps = [os.path.join(d, f) for d, _, fs in os.walk(logdir) for f in fs if ".tmp" in f]
print("RESULT " + json.dumps({"rc": proc.returncode, "stderr": proc.stderr[-3000:],
                              "temps": temps}))
"""


def test_a_full_disk_is_one_line_naming_the_file_and_leaves_no_temp_file(tmp_path):
    """Item 5: on a 2 MB filesystem with 96 kB left (a tmpfs mounted in a user namespace, so no
    root is needed; where there is none, files capped at 64 kB by ulimit -f), training stops
    with one error line naming the file and what was being written, exit 1, and no temp file
    left behind (the checkpoint's, the replay episode's, the evaluation GIF's)."""
    import subprocess

    if _tmpfs_works():
        disk = tmp_path / "disk"
        disk.mkdir()
        script = (
            f"mount -t tmpfs -o size=2m tmpfs {disk} && exec {sys.executable} -c "
            f'"$0" {disk / "run"} tmpfs'
        )
        argv = ["unshare", "-Urm", "sh", "-c", script, DISK_FULL_RUN]
    else:
        argv = [sys.executable, "-c", DISK_FULL_RUN, str(tmp_path / "run"), "ulimit"]
    proc = subprocess.run(argv, capture_output=True, text=True, timeout=TIMEOUT_S)
    lines = [line for line in proc.stdout.splitlines() if line.startswith("RESULT ")]
    assert lines, proc.stderr[-2000:]
    out = json.loads(lines[-1][len("RESULT ") :])
    assert out["rc"] == 1, out
    last = out["stderr"].strip().splitlines()[-1]
    assert last.startswith("python -m dreamer.train: error: cannot write "), out["stderr"]
    assert "/run/" in last and ("No space left on device" in last or "File too large" in last)
    assert "Traceback" not in out["stderr"], out["stderr"]
    assert out["temps"] == [], out


@pytest.mark.parametrize(
    "args, words",
    [
        (["dreamer.train", "--logdir", "FILE"], ["logdir", "is a file, not a directory"]),
        (["dreamer.train", "--prefill", "1000000000", "--steps", "200"], ["covers every"]),
        (
            ["dreamer.evaluate", "--policy", "waypoint-follower", "--plan-samples", "100000000"],
            ["--plan-samples must be <= 4096"],
        ),
        (
            ["dreamer.train", "--num-envs", "100000", "--steps", "200"],
            ["one collection step of 100000 envs", "400,000 physics steps"],
        ),
    ],
    ids=["logdir_file", "prefill", "plan_samples", "one_step"],
)
def test_commands_that_cannot_work_fail_at_once_without_a_traceback(tmp_path, args, words):
    """Item 8: refused in seconds, before set-up, with one line naming the option."""
    import time

    (tmp_path / "file").write_text("keep")
    args = [str(tmp_path / "file") if a == "FILE" else a for a in args]
    if args[0] == "dreamer.train":
        args += ["--preset", "tiny"] + (
            [] if "--logdir" in args else ["--logdir", str(tmp_path / "r")]
        )
    start = time.perf_counter()
    proc = run_cli(*args)
    assert proc.returncode == 2, proc.stderr[-2000:]
    for word in words:
        assert word in proc.stderr, (word, proc.stderr[-1000:])
    assert "Traceback" not in proc.stderr and time.perf_counter() - start < 60
    assert (tmp_path / "file").read_text() == "keep" and not (tmp_path / "r").exists()


def test_a_resume_below_the_runs_step_is_refused_and_the_summary_is_json(saved_run):
    """Item 8: `--resume --steps` below the run's step trains nothing: refused; the summary
    line is strict JSON (no -Infinity) even when nothing was selected yet."""
    import torch

    ckpt = saved_run / "checkpoint.pt"
    state = torch.load(ckpt, weights_only=True)
    torch.save({**state, "step": 5000}, ckpt)
    before = snapshot(saved_run)
    proc = run_cli("dreamer.train", "--resume", "--logdir", str(saved_run), "--steps", "1000")
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert "is at step 5,000, past --steps 1,000" in proc.stderr
    assert snapshot(saved_run) == before
    out = run_python(
        """
        import json
        from dreamer.train import json_line
        report(lambda: json.loads(json_line({"best_progress": float("-inf"), "step": 3})))
        """
    )
    assert out["value"] == {"best_progress": None, "step": 3}


def test_more_envs_than_the_memory_holds_is_one_line_and_writes_nothing(tmp_path):
    """Item 8: `--num-envs 100000` under a 6 GB address-space limit (numpy's raw MemoryError
    traceback) is one error line, exit 2, and the refused run leaves no folder."""
    import resource
    import subprocess

    def limit():
        resource.setrlimit(resource.RLIMIT_AS, (6_000_000_000, 6_000_000_000))

    logdir = tmp_path / "run"
    proc = subprocess.run(
        [sys.executable, "-m", "dreamer.train", "--preset", "tiny", "--agent", "lidar",
         "--num-envs", "100000", "--logdir", str(logdir)],
        capture_output=True, text=True, timeout=TIMEOUT_S, preexec_fn=limit,
    )  # fmt: skip
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert "error: out of memory: Unable to allocate" in proc.stderr, proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr and not logdir.exists()
