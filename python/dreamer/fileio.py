"""Files a run saves, written so a crash never leaves them half-written and read so a damaged
one is named instead of failing anonymously.

Writes: `atomic_write` is racesim's one output writer (`racesim._files.write_output`): a temp
file beside the target, then `os.replace`, so a crash or a bad call never leaves a
half-written result, config or log summary behind; a character device or FIFO written in
place, a directory refused; a failed write (a full disk) is one `OutputError` line naming the
path and what was being written, and its temp file is removed. `check_output` runs those checks
before a command's work starts.

Reads: every file a run reads back is checked first by `regular_file`: a regular file (not a
FIFO, a device or a directory, which would block or never end) of at most its kind's size cap
(`MAX_BYTES`). `read_jsonl` tolerates the torn last line a killed writer leaves; `reading`
turns a library's error on a truncated or corrupt file (torch, numpy, zip, JSON) into an
`UnreadableFileError` that names the file.
"""

from __future__ import annotations

import json
import os
import pickle
import stat
import warnings
import zipfile
import zlib
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from racesim._files import (
    OutputError,
    check_folder,
    check_output,
    remove_temp_files,
    write_output,
)

__all__ = [
    "MAX_BYTES",
    "OutputError",
    "UnreadableFileError",
    "atomic_write",
    "atomic_write_text",
    "check_archive",
    "check_folder",
    "check_output",
    "read_capped",
    "read_jsonl",
    "reading",
    "regular_file",
    "remove_temp_files",
]

MAX_BYTES = {
    "run config": 1 << 20,
    "JSON-lines file": 2 << 30,
    "checkpoint": 8 << 30,
    "best model": 8 << 30,
    "replay episode": 4 << 30,
    "JSON document": 1 << 30,
}
"""The largest file of each kind a run reads back, bytes. A run config (config.json) is about
5 kB; metrics.jsonl gains about 200 bytes per episode, so 2 GiB holds ten million episodes; a
checkpoint of the paper preset's multimodal agent (weights and Adam's two moments) is about
60 MB, of the largest presets' agents a few hundred MB; a replay episode of 100,000 agent steps
with every sensor is about 2 GB uncompressed; a JSON document (an evaluation with every
episode's record, a sweep's status) is a few MB."""


def atomic_write(
    path: str | os.PathLike, write: Callable[[Path], None], what: str = "file"
) -> None:
    """Write `what` to `path` through `write(target)` (see the module docstring: atomically,
    parents created, a device in place, a directory refused, OutputError on a full disk)."""
    write_output(path, write, what)


def atomic_write_text(path: str | os.PathLike, text: str, what: str = "file") -> None:
    """Atomically write a text file."""
    atomic_write(path, lambda tmp: tmp.write_text(text), what)


class UnreadableFileError(ValueError):
    """A file a run saved cannot be read back; the message names the file and the problem."""


READ_ERRORS = (
    OSError,
    EOFError,
    RuntimeError,
    ValueError,
    KeyError,
    TypeError,
    zipfile.BadZipFile,
    zlib.error,
    pickle.UnpicklingError,
)
"""What torch.load, np.load, json and a state-dict load raise on a truncated or corrupt file."""


def describe_read_error(path: str | os.PathLike, err: BaseException) -> str:
    """Why `path` could not be read, in words: empty, truncated/corrupt, or the library's reason."""
    path = Path(path)
    try:
        size = path.stat().st_size
    except OSError:
        size = None
    reason = f"{type(err).__name__}: {err}" if str(err) else type(err).__name__
    if len(reason) > 240:
        reason = reason[:240] + "..."
    if size == 0:
        return "the file is empty (0 bytes)"
    if isinstance(err, zipfile.BadZipFile | EOFError | zlib.error) or "zip archive" in str(err):
        return f"the file ({size} bytes) is truncated or corrupt ({reason})"
    return reason if size is None else f"{reason} (file of {size} bytes)"


def regular_file(path: str | os.PathLike, what: str) -> Path:
    """`path`, checked before anything reads it: a regular file (a FIFO would block the read,
    a device like /dev/zero never end it, a directory is not a file) of at most
    `MAX_BYTES[what]`; else UnreadableFileError naming it. A missing file stays a
    FileNotFoundError."""
    path = Path(path)
    st = path.stat()
    if not stat.S_ISREG(st.st_mode):
        kind = "a directory" if stat.S_ISDIR(st.st_mode) else _special_kind(st.st_mode)
        raise UnreadableFileError(f"{what} {path} cannot be read: it is {kind}, not a regular file")
    if st.st_size > MAX_BYTES[what]:
        raise UnreadableFileError(
            f"{what} {path} cannot be read: it is {st.st_size} bytes, more than the "
            f"{MAX_BYTES[what]} a {what} may have (dreamer.fileio.MAX_BYTES)"
        )
    return path


def _special_kind(mode: int) -> str:
    if stat.S_ISFIFO(mode):
        return "a FIFO (named pipe)"
    if stat.S_ISCHR(mode):
        return "a character device"
    if stat.S_ISBLK(mode):
        return "a block device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def read_capped(path: str | os.PathLike, what: str) -> bytes:
    """The bytes of `path`, a `regular_file` of kind `what`, read up to its cap (a file that
    grows past it while being read is UnreadableFileError too)."""
    path = regular_file(path, what)
    with reading(path, what), path.open("rb") as f:
        data = f.read(MAX_BYTES[what] + 1)
    if len(data) > MAX_BYTES[what]:
        raise UnreadableFileError(
            f"{what} {path} cannot be read: it grew past the {MAX_BYTES[what]} bytes a {what} "
            "may have while it was read"
        )
    return data


@contextmanager
def reading(path: str | os.PathLike, what: str) -> Iterator[None]:
    """Re-raise the errors of reading `what` at `path` as UnreadableFileError naming the file.

    A missing file stays a FileNotFoundError (whose message already names it).
    """
    try:
        yield
    except (FileNotFoundError, UnreadableFileError):
        raise
    except READ_ERRORS as err:
        raise UnreadableFileError(
            f"{what} {path} cannot be read: {describe_read_error(path, err)}"
        ) from err


def check_archive(path: str | os.PathLike, what: str) -> None:
    """Raise UnreadableFileError naming `path` unless it is a whole zip archive (every member's
    CRC checked): torch checkpoints and numpy .npz files are zip archives, so a truncated,
    empty or overwritten one is caught here, without torch and before anything is built."""
    regular_file(path, what)
    with reading(path, what), zipfile.ZipFile(path) as archive:
        bad = archive.testzip()
        if bad is not None:
            raise zipfile.BadZipFile(f"member {bad!r} fails its CRC check")


def read_jsonl(path: str | os.PathLike, skip_bad: bool = False) -> list[dict[str, Any]]:
    """The rows (JSON objects) of a JSON-lines file, e.g. a run's metrics.jsonl.

    A last line without its newline that does not parse is the write a killed process left
    torn: it is dropped with a warning naming the file and the line. Any other line that is not
    a JSON object raises UnreadableFileError naming the file and the line (`skip_bad`: dropped
    with a warning instead). Blank lines are ignored.
    """
    path = Path(path)
    data = read_capped(path, "JSON-lines file")
    with reading(path, "JSON-lines file"):
        text = data.decode()
    lines = text.split("\n")
    torn_tail = not text.endswith("\n")  # the last piece never got its newline
    rows: list[dict[str, Any]] = []
    for number, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
            if not isinstance(row, dict):
                raise ValueError(f"a JSON {type(row).__name__}, not an object")
        except ValueError as err:
            if number == len(lines) and torn_tail:
                warnings.warn(
                    f"{path}: line {number} is incomplete (a write cut off, e.g. by a killed "
                    f"run); ignored: {line[:80]!r}",
                    stacklevel=2,
                )
                continue
            message = f"{path}: line {number} is not a JSON object ({err}): {line[:80]!r}"
            if not skip_bad:
                raise UnreadableFileError(message) from None
            warnings.warn(message + "; ignored", stacklevel=2)
            continue
        rows.append(row)
    return rows
