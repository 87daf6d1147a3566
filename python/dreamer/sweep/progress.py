"""The live table of a sweep's trials: state, attempt, steps, steps/s and eval progress, read
from each trial's status file and the new rows of its metrics.jsonl."""

from __future__ import annotations

import json
import socket
import sys
import time
from pathlib import Path

from dreamer.fileio import regular_file
from dreamer.sweep.grid import Sweep, SweepTrial
from dreamer.sweep.store import read_json
from dreamer.sweep.tasks import STATUS_FILE, pid_runs

APPEND_EVERY_S = 30.0
"""Without a terminal the table is appended at most this often."""


class MetricsTail:
    """Incremental reader of a run's metrics.jsonl: last step, steps/s (last perf row) and
    progress of the last eval row. Reads only the bytes appended since the previous call."""

    def __init__(self, path: Path) -> None:
        self.path, self.offset, self.partial = path, 0, b""
        self.step: int | None = None
        self.steps_per_s: float | None = None
        self.eval_progress: float | None = None

    def update(self) -> None:
        """Read the new rows (a truncated last line waits for its end)."""
        try:
            size = regular_file(self.path, "JSON-lines file").stat().st_size
        except (OSError, ValueError):  # missing, or not a regular file: nothing to read
            return
        if size < self.offset:  # rewritten: start over
            self.__init__(self.path)
        with self.path.open("rb") as f:
            f.seek(self.offset)
            data = f.read()
        self.offset += len(data)
        lines = (self.partial + data).split(b"\n")
        self.partial = lines.pop()
        for line in lines:
            try:
                row = json.loads(line)
            except ValueError:
                continue  # a line cut by a killed process
            self.step = row.get("step", self.step)
            if row.get("kind") == "perf" and "steps_per_s" in row:
                self.steps_per_s = row["steps_per_s"]
            if row.get("kind") == "eval" and row.get("progress") is not None:
                self.eval_progress = row["progress"]


class Progress:
    """The live table of a sweep's trials."""

    COLUMNS = ("trial", "state", "try", "steps", "steps/s", "eval progress")

    def __init__(self, sweep_dir: Path, sweep: Sweep, trials: list[SweepTrial], run_id: str):
        self.sweep_dir, self.sweep, self.trials, self.run_id = sweep_dir, sweep, trials, run_id
        self.tails = {t.name: MetricsTail(sweep_dir / t.name / "metrics.jsonl") for t in trials}
        self.final: dict[str, str] = {}
        """Trial name -> done / failed, once Ray has answered."""
        self.start = time.time()
        self.tty = sys.stdout.isatty()
        self.last_print = float("-inf")

    def state(self, trial: SweepTrial) -> tuple[str, str]:
        """(state, attempt) of one trial."""
        status = read_json(self.sweep_dir / trial.name / STATUS_FILE) or {}
        attempt = str(status.get("attempt", "")) if status.get("run") == self.run_id else ""
        if trial.name in self.final:
            return self.final[trial.name], attempt
        if status.get("run") != self.run_id:
            return "pending", ""
        state = status.get("state", "pending")
        pid, here = status.get("pid"), status.get("host") == socket.gethostname()
        if state == "died" or (
            state != "done" and here and pid and not pid_runs(pid, self.sweep_dir / trial.name)
        ):
            state = "retrying"  # its process is gone (killed, or its worker lost): Ray retries
        return state, attempt

    def table(self) -> str:
        """The table as text, with a one-line summary above it."""
        rows = []
        counts: dict[str, int] = {}
        for t in self.trials:
            tail = self.tails[t.name]
            tail.update()
            state, attempt = self.state(t)
            counts[state] = counts.get(state, 0) + 1
            step = "-" if tail.step is None else f"{tail.step}/{self.sweep.steps}"
            sps = "-" if tail.steps_per_s is None else f"{tail.steps_per_s:.0f}"
            prog = "-" if tail.eval_progress is None else f"{tail.eval_progress:.2f}"
            rows.append((t.name, state, attempt or "-", step, sps, prog))
        widths = [max(len(r[i]) for r in [self.COLUMNS, *rows]) for i in range(len(self.COLUMNS))]
        elapsed = time.time() - self.start
        head = ", ".join(f"{n} {s}" for s, n in counts.items())
        lines = [f"sweep {self.sweep_dir}: {len(self.trials)} trials, {head} ({elapsed:.0f} s)"]
        for r in [self.COLUMNS, *rows]:
            lines.append("  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip())
        return "\n".join(lines)

    def show(self, force: bool = False) -> None:
        """Redraw on a terminal; otherwise append the table at most every APPEND_EVERY_S."""
        now = time.time()
        if self.tty:
            print("\x1b[H\x1b[2J" + self.table(), flush=True)
        elif force or now - self.last_print >= APPEND_EVERY_S:
            print(self.table() + "\n", flush=True)
        else:
            return
        self.last_print = now

    def event(self, text: str) -> None:
        """One line about a trial finishing (not on a terminal, where the table shows it)."""
        if not self.tty:
            print(text, flush=True)
