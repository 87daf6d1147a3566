"""Episode replay: one .npz per finished episode under the logdir, uniform sequence sampling."""

from __future__ import annotations

import io
import re
import warnings
import zipfile
from pathlib import Path

import numpy as np

from dreamer.fileio import UnreadableFileError, atomic_write, reading, regular_file

_NAME = re.compile(r"\d{7,}-\d+\.npz")
"""Stored episode files: `{index:07d}-{length}.npz`."""

Episode = dict[str, np.ndarray]
"""One episode: each key (L, ...); step t holds o_t, a_{t-1}, r_t, is_first_t, is_terminal_t."""


class Replay:
    """Episodes kept in memory and mirrored to `directory` as they complete.

    `capacity` bounds the agent steps held in memory (None: unbounded): past it the oldest
    episodes leave memory, first in first out (their files stay on disk; the newest episode
    is always kept, however long). Files are named `{index:07d}-{length}.npz` with an index
    that only grows, so no file is ever overwritten, across resumes too.
    """

    def __init__(self, directory: str | Path | None, capacity: int | None = None) -> None:
        if capacity is not None and capacity < 1:
            raise ValueError(f"replay capacity must be at least 1 step (or None), got {capacity}")
        self.directory = Path(directory) if directory is not None else None
        if self.directory is not None:
            self.directory.mkdir(parents=True, exist_ok=True)
        self.capacity = capacity
        self.episodes: list[Episode] = []
        self.names: list[str] = []
        self.next_index = 0
        self._steps = 0
        self.skipped: list[tuple[str, str]] = []
        """Episode files `load` skipped, as (name, problem)."""
        self.stored = 0
        """Episode files on disk (loaded, added, or found intact past the capacity)."""

    @property
    def steps(self) -> int:
        """Agent steps of the episodes in memory."""
        return self._steps

    def add(self, episode: Episode) -> None:
        """Store a finished episode (written atomically: dreamer.fileio.atomic_write)."""
        length = len(episode["reward"])
        if length == 0:
            raise ValueError("episode has no steps")
        for key, value in episode.items():
            if len(value) != length:
                raise ValueError(f"episode key {key!r} has {len(value)} steps, reward {length}")
        name = f"{self.next_index:07d}-{length}.npz"
        if self.directory is not None:
            buffer = io.BytesIO()
            np.savez_compressed(buffer, **episode)
            data = buffer.getbuffer()
            atomic_write(self.directory / name, lambda tmp: tmp.write_bytes(data), "replay episode")
            self.stored += 1
        self.next_index += 1
        self.episodes.append(episode)
        self.names.append(name)
        self._steps += length
        self._evict()

    def _evict(self) -> None:
        while self.capacity is not None and self._steps > self.capacity and len(self.episodes) > 1:
            self._steps -= len(self.episodes.pop(0)["reward"])
            self.names.pop(0)

    def load(self, keys: tuple[str, ...] | None = None) -> int:
        """Read the stored episodes from the directory (for --resume), the newest that fit
        within `capacity`; returns how many were loaded.

        A file that cannot be read (truncated, corrupt) or does not hold a consistent episode
        (a key of `keys` missing, keys of unequal lengths, a length other than its name's) is
        skipped: it stays on disk untouched, is listed in `skipped` as (name, problem) and
        reported in one warning. `stored` counts the episode files on disk that are not
        known to be damaged: the loaded ones, and the older ones past the capacity whose zip
        directory reads (a truncated file fails that check).
        """
        self.skipped, self.stored = [], 0
        if self.directory is None:
            return 0
        self.episodes, self.names, self._steps = [], [], 0
        paths = sorted(p for p in self.directory.glob("*.npz") if _NAME.fullmatch(p.name))
        self.next_index = 1 + max((int(p.name.split("-")[0]) for p in paths), default=-1)
        loaded: list[tuple[str, Episode]] = []
        steps = 0
        for path in reversed(paths):  # newest first, until the capacity is filled
            full = loaded and self.capacity is not None and steps >= self.capacity
            try:
                if full:
                    regular_file(path, "replay episode")
                    with reading(path, "replay episode"), zipfile.ZipFile(path) as archive:
                        archive.namelist()
                else:
                    episode = _read_episode(path, keys)
                    loaded.append((path.name, episode))
                    steps += len(episode["reward"])
            except UnreadableFileError as err:
                self.skipped.append((path.name, str(err)))
                continue
            self.stored += 1
        for name, episode in reversed(loaded):
            self.episodes.append(episode)
            self.names.append(name)
            self._steps += len(episode["reward"])
        self._evict()
        if self.skipped:
            listed = "; ".join(problem for _, problem in self.skipped[:5])
            more = f" (and {len(self.skipped) - 5} more)" if len(self.skipped) > 5 else ""
            warnings.warn(
                f"replay {self.directory}: skipped {len(self.skipped)} unreadable episode "
                f"file(s), left on disk: {listed}{more}",
                stacklevel=2,
            )
        return len(self.episodes)

    def sample(self, batch: int, length: int, rng: np.random.Generator) -> Episode:
        """`batch` sequences of `length` steps, (B, T, ...).

        Start steps are uniform over all stored steps; a sequence running past its episode's
        end continues with the start of another uniformly chosen episode (is_first marks it).
        """
        if not self.episodes:
            raise ValueError("replay is empty")
        lengths = np.array([len(e["reward"]) for e in self.episodes])
        probs = lengths / lengths.sum()
        keys = list(self.episodes[0])
        out = {k: [] for k in keys}
        for _ in range(batch):
            idx = int(rng.choice(len(lengths), p=probs))
            start = int(rng.integers(0, lengths[idx]))
            pieces = {k: [] for k in keys}
            remaining = length
            while remaining > 0:
                ep = self.episodes[idx]
                stop = min(start + remaining, lengths[idx])
                for k in keys:
                    pieces[k].append(ep[k][start:stop])
                remaining -= stop - start
                idx, start = int(rng.integers(0, len(lengths))), 0
            for k in keys:
                out[k].append(np.concatenate(pieces[k]))
        return {k: np.stack(v) for k, v in out.items()}  # (B, T, ...)


def _read_episode(path: Path, keys: tuple[str, ...] | None) -> Episode:
    """One stored episode, checked: every key of `keys`, equal lengths, the length in its name.

    Raises UnreadableFileError naming the file and the problem.
    """
    regular_file(path, "replay episode")
    with reading(path, "replay episode"), path.open("rb") as file, np.load(file) as data:
        episode = {k: data[k] for k in data.files}  # (np.load(path) leaks a bad file's handle)
    missing = [k for k in (*(keys or ()), "reward") if k not in episode]
    if missing:
        raise UnreadableFileError(f"replay episode {path} lacks {missing} (has {sorted(episode)})")
    length = int(path.stem.split("-")[1])
    wrong = {k: v.shape for k, v in episode.items() if v.ndim == 0 or len(v) != length}
    if wrong:
        raise UnreadableFileError(
            f"replay episode {path} is named for {length} steps but holds {wrong}"
        )
    return episode
