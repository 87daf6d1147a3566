"""A stop (Ctrl-C, SIGTERM) ends `dreamer.train` with its final checkpoint and one line: where
it stopped, what was saved and the command that resumes; exit status 128 + the signal."""

from __future__ import annotations

import json
import os
import re
import shlex
import signal
import subprocess
import sys
import time

import pytest
import torch

import dreamer.train as train_module
from dreamer.config import parse_config

FAST = ["--preset", "tiny", "--agent", "lidar", "--steps", "1000000", "--eval-every", "0"]
FAST += ["--select-every", "0"]
STOP_LINE = re.compile(
    r"stopped by (?P<why>Ctrl-C \(SIGINT\)|SIGTERM) at step (?P<step>[\d,]+) of 1,000,000 "
    r"\((?P<updates>[\d,]+) updates\); saved (?P<saved>\S+); resume with: (?P<command>.+)"
)
BAR = re.compile(r"lidar/tiny: +\d+%\|")
"""The start of a progress-bar line (dreamer.forecast.BudgetBar)."""


def _trained(logdir) -> bool:
    """Whether the run has logged a `train` row: its updates have begun."""
    path = logdir / "metrics.jsonl"
    if not path.exists():
        return False
    for line in path.read_text().splitlines():
        try:
            if json.loads(line)["kind"] == "train":
                return True
        except (ValueError, KeyError):
            continue  # a line being written
    return False


def _check_saved(match: re.Match, logdir) -> None:
    """The checkpoint the line names is the run's, at the step it names, and the command it
    gives continues this run."""
    assert match["saved"] == str(logdir / "checkpoint.pt")
    step = int(match["step"].replace(",", ""))
    ckpt = torch.load(logdir / "checkpoint.pt", weights_only=True)
    assert ckpt["step"] == step > 0
    argv = shlex.split(match["command"])
    assert argv[:3] == ["python", "-m", "dreamer.train"], argv
    cfg = parse_config(argv[3:])  # the stored run's options, continued
    assert cfg.resume and cfg.logdir == str(logdir) and cfg.agent == "lidar"
    assert cfg.preset == "tiny" and cfg.steps == 1_000_000


def test_ctrl_c_of_a_real_run_prints_one_line_and_exits_130(tmp_path):
    logdir = tmp_path / "run"
    env = {k: v for k, v in os.environ.items() if k != train_module.MAKE_TRAIN_ENV}
    proc = subprocess.Popen(
        [sys.executable, "-m", "dreamer.train", *FAST, "--logdir", str(logdir)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    try:
        deadline = time.monotonic() + 240
        while not _trained(logdir):  # SIGINT once it is training, not while it sets up
            assert proc.poll() is None, proc.communicate()[1][-3000:]
            assert time.monotonic() < deadline, "no training in time"
            time.sleep(0.2)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err[-3000:]
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err[-3000:]
    lines = [ln for ln in re.split(r"[\r\n]", err) if ln.strip() and not BAR.match(ln)]
    assert len(lines) == 1, lines
    match = STOP_LINE.fullmatch(lines[0])
    assert match and match["why"] == "Ctrl-C (SIGINT)", lines[0]
    _check_saved(match, logdir)
    assert not out.strip().splitlines()[-1].startswith("{")  # no summary: it did not finish


def test_sigterm_stops_with_the_line_exit_143_and_restores_the_handler(
    tmp_path, monkeypatch, capsys
):
    logdir = tmp_path / "run"
    monkeypatch.delenv(train_module.MAKE_TRAIN_ENV, raising=False)
    real = train_module.prefetched

    def sigterm_at_the_first_update(*args, **kw):  # as a scheduler would, mid-training
        os.kill(os.getpid(), signal.SIGTERM)
        return real(*args, **kw)

    monkeypatch.setattr(train_module, "prefetched", sigterm_at_the_first_update)
    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(SystemExit) as exit_info:
        train_module.main([*FAST, "--logdir", str(logdir)])
    assert exit_info.value.code == 143
    assert signal.getsignal(signal.SIGTERM) is before
    err = capsys.readouterr().err
    assert "Traceback" not in err
    match = STOP_LINE.fullmatch(err.strip().splitlines()[-1])
    assert match and match["why"] == "SIGTERM", err[-2000:]
    _check_saved(match, logdir)


def test_a_stop_while_setting_up_says_nothing_was_trained(tmp_path, monkeypatch, capsys):
    import dreamer.forecast

    def interrupted(*args, **kw):
        raise KeyboardInterrupt

    monkeypatch.setattr(dreamer.forecast, "measure", interrupted)
    with pytest.raises(SystemExit) as exit_info:
        train_module.main([*FAST, "--logdir", str(tmp_path / "run")])
    assert exit_info.value.code == 130
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        "stopped by Ctrl-C (SIGINT) before training started; nothing was trained; start again"
    ]


def test_the_resume_command_is_spelled_as_the_run_was_started(monkeypatch):
    monkeypatch.delenv(train_module.MAKE_TRAIN_ENV, raising=False)
    command = train_module.resume_command("my runs/a")
    assert shlex.split(command) == ["python", "-m", "dreamer.train", "--logdir", "my runs/a",
                                    "--resume"]  # fmt: skip
    monkeypatch.setattr(sys, "argv", ["/venv/bin/dreamer-train", "--minutes", "5"])
    assert train_module.resume_command("runs/x") == "dreamer-train --logdir runs/x --resume"
    monkeypatch.setenv(train_module.MAKE_TRAIN_ENV, "1")  # the Makefile's train target
    assert train_module.resume_command("runs/dreamer") == (
        'make train ARGS="--logdir runs/dreamer --resume"'
    )
    make, target, args = shlex.split(train_module.resume_command("my runs/a"))
    assert (make, target) == ("make", "train")
    assert shlex.split(args.removeprefix("ARGS=")) == ["--logdir", "my runs/a", "--resume"]
