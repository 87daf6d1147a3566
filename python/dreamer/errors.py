"""What the command lines report as one `error:` line instead of a traceback: bad values and
damaged files (ValueError), files and folders that cannot be read or written (OSError, a full
disk included), and allocations the machine cannot make (numpy's MemoryError, torch's
allocator errors)."""

from __future__ import annotations

OUT_OF_MEMORY = ("can't allocate memory", "out of memory", "Unable to allocate")
"""Phrases of torch's and numpy's allocation failures (torch raises them as RuntimeError)."""


def out_of_memory(err: BaseException) -> bool:
    """Whether `err` is an allocation the machine could not make."""
    if isinstance(err, MemoryError):
        return True
    return isinstance(err, RuntimeError) and any(p in str(err) for p in OUT_OF_MEMORY)


def user_error(err: BaseException) -> str | None:
    """The one-line message for an error a command line reports without a traceback (None for
    any other error, a bug, whose traceback is shown)."""
    if out_of_memory(err):
        what = str(err).strip().splitlines()[-1] if str(err).strip() else type(err).__name__
        return f"out of memory: {what[:300]}; use smaller sizes (environments, samples, batch)"
    if isinstance(err, ValueError | OSError):
        return str(err) or type(err).__name__
    return None
