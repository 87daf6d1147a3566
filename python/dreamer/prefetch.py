"""Host-side work beside the learner: the next replay batch sampled on a background thread, and
glibc malloc settings that keep freed tensor memory for reuse."""

from __future__ import annotations

import ctypes
import sys
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from typing import TypeVar

Item = TypeVar("Item")

MALLOC_KEEP_BYTES = 32 * 2**20
"""Blocks up to this size (glibc's largest mmap threshold, 32 MiB on 64-bit) come from the heap."""
MALLOC_TRIM_BYTES = 2**30
"""Free memory at the heap's top kept before glibc returns it to the OS (RSS stays <= the peak)."""


def prefetched(sample: Callable[[], Item], count: int, enabled: bool = True) -> Iterator[Item]:
    """Yield `count` results of `sample()`; while the caller works on one, a background thread
    computes the next.

    The calls happen one at a time, in the same order as without the thread, so a `sample`
    drawing from a random generator gives the same sequence; the caller must not use that
    generator before the iteration ends. An exception in `sample` is raised where its result
    would have been yielded. With `enabled` False (or one item) nothing runs in the background.
    """
    if not enabled or count <= 1:
        for _ in range(count):
            yield sample()
        return
    with ThreadPoolExecutor(1, thread_name_prefix="prefetch") as pool:
        pending = pool.submit(sample)
        for i in range(count):
            item = pending.result()
            if i + 1 < count:
                pending = pool.submit(sample)
            yield item


def keep_freed_memory() -> bool:
    """Let glibc keep freed blocks up to MALLOC_KEEP_BYTES for reuse instead of returning each
    large tensor's pages to the OS (mmap/munmap per allocation): measured here, a multimodal
    cpu-preset update went from ~30,000 page faults and ~60 ms of kernel time to ~1,000 and
    ~2 ms. Process-wide; the numbers are unchanged. Returns whether the settings took effect
    (False off glibc, e.g. macOS or musl)."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL("libc.so.6")
    except OSError:
        return False
    m_trim_threshold, m_mmap_threshold = -1, -3  # glibc's mallopt parameter numbers
    ok = libc.mallopt(m_mmap_threshold, MALLOC_KEEP_BYTES) == 1
    return ok and libc.mallopt(m_trim_threshold, MALLOC_TRIM_BYTES) == 1
