"""One process owns a run folder at a time: an exclusive `flock` on `LOGDIR/.lock`.

`dreamer.train` takes the lock before it checks or writes anything in the folder and holds it
until it exits, so a second trainer started on the same `--logdir` (by hand, or by a study
that named one folder twice) is refused at once, naming the holder, instead of mixing its
replay, metrics and checkpoints into the first one's. The operating system releases a flock
when its process dies, however it dies, so a lock is never stale: the pid, host and start time
written into the file only say who holds it. Whoever takes the lock owns the folder, so it
removes the temp files a killed writer left there (`racesim._files.remove_temp_files`).
"""

from __future__ import annotations

import errno
import fcntl
import os
import socket
import time
from pathlib import Path
from typing import IO

from racesim._files import remove_temp_files

LOCK_NAME = ".lock"
"""The lock file inside a run folder (not a run file: `config.run_files` ignores it)."""


class RunLockedError(OSError):
    """Another process holds the run folder; the message names it and the folder."""


class RunLock:
    """The exclusive lock on one run folder, held from `acquire` to `release` (or the end of
    the process). `abandon` releases it and removes what `acquire` created, for a start that
    was refused before it wrote anything."""

    def __init__(self, logdir: Path, file: IO[str], created: list[Path], new_file: bool) -> None:
        self.logdir = logdir
        self._file: IO[str] | None = file
        self._created = created
        self._new_file = new_file

    @classmethod
    def acquire(cls, logdir: str | os.PathLike) -> RunLock:
        """Take the lock of `logdir`, creating the folder (and its parents) if needed.

        Raises RunLockedError naming the holder when another process has it, and
        NotADirectoryError / PermissionError naming the folder when it cannot be a run folder
        (a file of that name, a read-only place), before anything is written.
        """
        logdir = Path(logdir)
        created = _make_dirs(logdir)
        path = logdir / LOCK_NAME
        while True:
            new_file = not path.exists()
            try:
                file = open(path, "a+")  # noqa: SIM115 (held open for the lock's lifetime)
            except OSError:
                _remove_dirs(created)
                raise
            try:
                fcntl.flock(file.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = _holder(file)
                file.close()
                raise RunLockedError(
                    f"logdir {logdir} is in use by another run ({holder}); wait for it to end "
                    "(or stop it), or pick another --logdir"
                ) from None
            # A refused start removes the lock file it created while holding the lock: if the
            # file now at the path is not the one locked, lock that one instead.
            try:
                same = os.stat(path).st_ino == os.fstat(file.fileno()).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            file.close()
        file.seek(0)
        file.truncate()
        file.write(
            f"pid {os.getpid()} on host {socket.gethostname()} since "
            f"{time.strftime('%Y-%m-%d %H:%M:%S %Z')}\n"
        )
        file.flush()
        remove_temp_files(logdir)
        return cls(logdir, file, created, new_file)

    @property
    def held(self) -> bool:
        """Whether this object still holds the lock."""
        return self._file is not None

    def release(self) -> None:
        """Give the lock up (the lock file stays: removing it could let two processes lock two
        different files of the same name)."""
        if self._file is not None:
            self._file.close()
            self._file = None

    def abandon(self) -> None:
        """Release the lock after removing what `acquire` created (the lock file, the folders),
        for a start refused before it wrote anything: it leaves no trace."""
        if self._file is None:
            return
        if self._new_file:
            (self.logdir / LOCK_NAME).unlink(missing_ok=True)  # still holding the lock
        _remove_dirs(self._created)
        self.release()


def _holder(file: IO[str]) -> str:
    """The holder's line in the lock file. It writes the line right after taking the lock, so
    an empty file (a holder between its lock and its write) is read again for up to a second."""
    deadline = time.monotonic() + 1.0
    while True:
        file.seek(0)
        text = file.read().strip()
        if text or time.monotonic() > deadline:
            return text or "a process that has not written its name yet"
        time.sleep(0.01)


def _make_dirs(logdir: Path) -> list[Path]:
    """Create `logdir` and its missing parents; returns those this call created, deepest first
    (a folder another process creates at the same instant is left out). A path component that
    is a file is a NotADirectoryError naming it."""
    missing = []
    p = logdir
    while not p.exists() and p != p.parent:
        missing.append(p)
        p = p.parent
    for q in [logdir, *logdir.parents]:
        if q.exists() and not q.is_dir():
            raise NotADirectoryError(
                errno.ENOTDIR,
                f"logdir {logdir}: {q} is a file, not a directory; pick another --logdir",
            )
    created = []
    for q in reversed(missing):
        try:
            q.mkdir()
        except FileExistsError:
            if not q.is_dir():
                raise NotADirectoryError(
                    errno.ENOTDIR,
                    f"logdir {logdir}: {q} is a file, not a directory; pick another --logdir",
                ) from None
            continue  # another process made it at the same instant: its folder, not ours
        created.append(q)
    return created[::-1]


def _remove_dirs(created: list[Path]) -> None:
    """Remove the folders `_make_dirs` created (deepest first), where they are empty."""
    for p in created:
        try:
            p.rmdir()
        except OSError:
            return
