"""Files a run saves, written so a crash never leaves them half-written and read so a damaged
one is named instead of failing anonymously.

Writes: a temp file beside the target, then `os.replace` (a crash or a bad call never leaves a
half-written result, config or log summary behind). Reads: `read_jsonl` tolerates the torn
last line a killed writer leaves; `reading` turns a library's error on a truncated or corrupt
file (torch, numpy, zip, JSON) into an `UnreadableFileError` that names the file.
"""

from __future__ import annotations

import json
import os
import pickle
import warnings
import zipfile
import zlib
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any


def atomic_write(path: str | os.PathLike, write: Callable[[Path], None]) -> None:
    """Create the parent directories, write through `write(tmp)`, move the temp file into place."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """Atomically write a text file."""
    atomic_write(path, lambda tmp: tmp.write_text(text))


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
    with reading(path, "JSON-lines file"):
        text = path.read_text()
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
