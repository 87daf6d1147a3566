"""Output files, written so that no path a user names is destroyed and no half-written file or
temp file is left behind: the one implementation racesim's video writer and every `dreamer`
command line use (`dreamer.fileio` re-exports it).

- A regular file, or a path that does not exist yet, is written atomically: into a temp file
  beside it (`.NAME.tmpPID.EXT`, the extension kept for writers that choose a format by it),
  then renamed over it, so a crash never leaves half a result.
- A character device or a FIFO is written in place: what a user naming /dev/stdout, /dev/null
  or a pipe means (the rename would replace the device node with a regular file). A FIFO that
  no process reads is refused instead of blocking.
- A directory, a socket or a block device is refused (OSError naming it), and so is a path
  under a regular file or in a folder this process cannot write.
- A symbolic link is followed: its target is written, the link kept.
- A failed write (a full disk, a quota) removes the temp file and raises `OutputError`, one
  line naming the path and what was being written.

`check_output` runs the same checks before any work starts, so a bad path fails at once rather
than after a whole evaluation.
"""

from __future__ import annotations

import errno
import os
import re
import stat
from collections.abc import Callable
from pathlib import Path

TEMP_NAME = re.compile(r"^\..+\.tmp\d+(\.[^.]*)?$")
"""Names of the temp files `write_output` makes (`.NAME.tmpPID.EXT`): a killed writer's are
recognized by this and removed by whoever next owns their folder (dreamer's run lock)."""


class OutputError(OSError):
    """An output could not be written; the message names the path, what it is and why (its
    `errno` is the cause's)."""

    def __str__(self) -> str:
        return self.strerror or super().__str__()


def temp_path(path: Path) -> Path:
    """Where `write_output` writes `path` before renaming it into place."""
    return path.with_name(f".{path.stem}.tmp{os.getpid()}{path.suffix}")


def _kind(mode: int) -> str:
    for test, name in (
        (stat.S_ISDIR, "a directory"),
        (stat.S_ISSOCK, "a socket"),
        (stat.S_ISBLK, "a block device"),
        (stat.S_ISCHR, "a character device"),
        (stat.S_ISFIFO, "a FIFO (named pipe)"),
    ):
        if test(mode):
            return name
    return "not a regular file"


def _mode(path: Path) -> int | None:
    """The mode of the file at `path`, None where there is none (or a file is in the way)."""
    try:
        return path.stat().st_mode
    except (FileNotFoundError, NotADirectoryError):
        return None


def _in_place(mode: int) -> bool:
    """Whether an existing file of this mode is written in place (not renamed over)."""
    return stat.S_ISCHR(mode) or stat.S_ISFIFO(mode)


def check_output(path: str | os.PathLike, what: str) -> Path:
    """Check that `what` can be written to `path` before any work is done; returns the path
    writes go to (a symbolic link's target). Raises OSError (IsADirectoryError,
    NotADirectoryError, PermissionError or OutputError) naming the path and the problem."""
    path = Path(os.path.realpath(path))
    mode = _mode(path)
    if mode is not None:
        if stat.S_ISDIR(mode):
            raise IsADirectoryError(f"cannot write {what} to {path}: it is a directory, not a file")
        if _in_place(mode):
            if not os.access(path, os.W_OK):
                raise PermissionError(f"cannot write {what} to {path}: no write permission")
            return path
        if not stat.S_ISREG(mode):
            raise OutputError(
                errno.EINVAL,
                f"cannot write {what} to {path}: it is {_kind(mode)}, not a regular file",
            )
    folder = path.parent
    while not folder.exists():  # the nearest folder that exists must be writable
        folder = folder.parent
    if not folder.is_dir():
        raise NotADirectoryError(f"cannot write {what} to {path}: {folder} is not a directory")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise PermissionError(f"cannot write {what} to {path}: the folder {folder} is not writable")
    return path


def check_folder(path: str | os.PathLike, what: str) -> Path:
    """Check that `path` is a folder outputs can be written in, or can be made into one (its
    nearest existing ancestor a writable folder); returns it. Raises OSError naming it."""
    path = Path(os.path.realpath(path))
    folder = path
    while not folder.exists():
        folder = folder.parent
    if not folder.is_dir():
        raise NotADirectoryError(f"{what} {path}: {folder} is a file, not a directory")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise PermissionError(f"{what} {path}: the folder {folder} is not writable")
    return path


def write_output(path: str | os.PathLike, write: Callable[[Path], None], what: str) -> Path:
    """Write `what` to `path` through `write(target)`, which writes a whole file at `target`
    (see the module's rules: atomically for a regular or new file, in place for a character
    device or a FIFO); returns the path written. Creates missing parent folders."""
    path = check_output(path, what)
    mode = _mode(path)
    if mode is not None and _in_place(mode):
        held = None
        if stat.S_ISFIFO(mode):
            try:  # a FIFO nobody reads would block the open forever
                held = os.open(path, os.O_WRONLY | os.O_NONBLOCK)
            except OSError as err:
                if err.errno != errno.ENXIO:
                    raise
                raise OutputError(
                    errno.ENXIO, f"cannot write {what} to {path}: no process reads this FIFO"
                ) from None
        try:  # held open while `write` writes, so the reader sees one stream, one end
            _guarded(write, path, path, what)
        finally:
            if held is not None:
                os.close(held)
        return path
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = temp_path(path)
    try:
        _guarded(write, tmp, path, what)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def _guarded(write: Callable[[Path], None], target: Path, path: Path, what: str) -> None:
    """`write(target)`, its OSError (a full disk, a quota, a device's refusal) re-raised as
    OutputError naming `path` and `what`."""
    try:
        write(target)
    except OutputError:
        raise
    except OSError as err:
        reason = err.strerror or str(err)
        code = f"[Errno {err.errno}] " if err.errno else ""
        raise OutputError(err.errno, f"cannot write {what} {path}: {code}{reason}") from err


def remove_temp_files(folder: str | os.PathLike, recursive: bool = True) -> list[Path]:
    """Remove the temp files `write_output` leaves when its process is killed mid-write (the
    caller must own `folder`: nothing else may be writing there); returns what was removed."""
    folder = Path(folder)
    removed = []
    candidates = folder.rglob(".*.tmp*") if recursive else folder.glob(".*.tmp*")
    for p in candidates:
        if TEMP_NAME.match(p.name) and p.is_file():
            p.unlink(missing_ok=True)
            removed.append(p)
    return removed
