"""The bodies of the Ray tasks: one trial (train, resuming, then evaluate) and the drivers'
evaluation, each in a subprocess that outlives no worker and never shares a run directory."""

from __future__ import annotations

import contextlib
import json
import os
import shlex
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from dreamer.experiments import trial_steps
from dreamer.fileio import atomic_write_text
from dreamer.sweep.commands import drivers_eval_command, trial_eval_command, trial_train_command
from dreamer.sweep.grid import Sweep, SweepTrial
from dreamer.sweep.store import read_json

STATUS_FILE = "trial-status.json"
"""Per-trial state written by the Ray task, read by the live table."""
DEATH_SIGNAL = signal.SIGTERM
"""Sent to a train subprocess when its Ray worker dies (train checkpoints on SIGTERM)."""
PR_SET_PDEATHSIG = 1
"""prctl(2) option: signal the child when the thread that forked it exits."""


class TrialProcessError(RuntimeError):
    """A trial's subprocess exited non-zero or was killed; raised inside the Ray task so that
    Ray retries it (retry_exceptions=True)."""


def _die_with_parent() -> None:
    """preexec_fn: SIGTERM the child when the Ray worker that started it dies."""
    if sys.platform.startswith("linux"):
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, int(DEATH_SIGNAL))


def pid_runs(pid: int, logdir: Path) -> bool:
    """Whether process `pid` is alive here and has `logdir` on its command line."""
    try:
        return str(logdir) in Path(f"/proc/{pid}/cmdline").read_bytes().decode(errors="replace")
    except OSError:
        return False


def _stop_previous(status: dict[str, Any] | None, logdir: Path) -> None:
    """A retry on the same host first ends the previous attempt's subprocess if it outlived
    its worker (SIGTERM: it checkpoints; SIGKILL after 60 s), so two never share a logdir."""
    if not status or status.get("host") != socket.gethostname() or not status.get("pid"):
        return
    pid = int(status["pid"])
    if not pid_runs(pid, logdir):
        return
    with contextlib.suppress(OSError):
        os.kill(pid, signal.SIGTERM)
    for _ in range(600):
        if not pid_runs(pid, logdir):
            return
        time.sleep(0.1)
    with contextlib.suppress(OSError):
        os.kill(pid, signal.SIGKILL)


def _set_status(logdir: Path, **status: Any) -> None:
    atomic_write_text(logdir / STATUS_FILE, json.dumps({**status, "time": time.time()}) + "\n")


def _spawn(cmd: list[str], log) -> subprocess.Popen:
    """Start a trial's subprocess writing to the open file `log`. Its own session keeps it out
    of the Ray worker's process group, which Ray SIGKILLs when the worker dies; it gets
    SIGTERM instead (PR_SET_PDEATHSIG), so dreamer.train writes its final checkpoint."""
    return subprocess.Popen(
        cmd, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
        start_new_session=True, preexec_fn=_die_with_parent,
    )  # fmt: skip


def _run_logged(cmd: list[str], log: Path, header: str, logdir: Path, status: dict) -> int:
    """Run cmd with stdout and stderr appended to `log`; returns its exit status."""
    with log.open("a") as f:
        f.write(f"\n=== {header} on {socket.gethostname()} at {time.strftime('%H:%M:%S')}\n")
        f.write("$ " + shlex.join(cmd) + "\n")
        f.flush()
        proc = _spawn(cmd, f)
        _set_status(logdir, **status, pid=proc.pid)
        try:
            return proc.wait()
        except BaseException:  # the task is cancelled: do not leave the run training
            proc.terminate()
            proc.wait()
            raise


def run_trial(
    sweep_dir: str, sweep: dict, trial: dict, device: list[str], run_id: str, max_retries: int
) -> dict[str, Any]:
    """Body of one trial's Ray task: train (resuming when the logdir holds a run) unless it has
    reached --steps, then evaluate unless evaluation.json exists. Raises TrialProcessError when
    a subprocess fails, which makes Ray retry the task."""
    sw, t = Sweep(**sweep), SweepTrial(**trial)
    logdir = Path(sweep_dir) / t.name
    logdir.mkdir(parents=True, exist_ok=True)
    previous = read_json(logdir / STATUS_FILE)
    attempt = previous["attempt"] + 1 if previous and previous.get("run") == run_id else 1
    _stop_previous(previous, logdir)
    base = {"run": run_id, "attempt": attempt, "host": socket.gethostname()}
    of = f"attempt {attempt} of {max_retries + 1}"
    done = trial_steps(logdir)  # imports torch only when there is a checkpoint
    if done < sw.steps:
        state = "running" if attempt == 1 else "retrying"
        cmd = trial_train_command(sw, t, logdir, device)
        resume = f" (resuming at step {done})" if "--resume" in cmd else ""
        rc = _run_logged(cmd, logdir / "train.log", of + resume, logdir, {**base, "state": state})
        if rc != 0:
            _set_status(logdir, **base, state="died", rc=rc)
            how = f"killed by signal {-rc}" if rc < 0 else f"exited with status {rc}"
            raise TrialProcessError(f"{t.name}: dreamer.train {how} ({of}); see {logdir}/train.log")
    out = logdir / "evaluation.json"
    if not out.exists():
        cmd = trial_eval_command(sw, t, logdir, out, device)
        rc = _run_logged(cmd, logdir / "eval.log", of, logdir, {**base, "state": "evaluating"})
        if rc != 0:
            _set_status(logdir, **base, state="died", rc=rc)
            raise TrialProcessError(f"{t.name}: dreamer.evaluate exited with {rc}; see eval.log")
    _set_status(logdir, **base, state="done")
    return {"name": t.name, "attempts": attempt}


def run_drivers(sweep_dir: str, sweep: dict) -> dict[str, Any]:
    """Body of the drivers' Ray task: their evaluation into DIR/drivers.json."""
    sw, root = Sweep(**sweep), Path(sweep_dir)
    out = root / "drivers.json"
    with (root / "drivers.log").open("a") as f:
        rc = _spawn(drivers_eval_command(sw, out), f).wait()
    if rc != 0:
        raise TrialProcessError(f"driver evaluation exited with {rc}; see {root}/drivers.log")
    return {"name": "drivers"}
