"""Episode replay: one .npz per finished episode under the logdir, uniform sequence sampling."""

from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np

Episode = dict[str, np.ndarray]
"""One episode: each key (L, ...); step t holds o_t, a_{t-1}, r_t, is_first_t, is_terminal_t."""


class Replay:
    """Episodes kept in memory and mirrored to `directory` as they complete."""

    def __init__(self, directory: str | Path | None) -> None:
        self.directory = Path(directory) if directory is not None else None
        if self.directory is not None:
            self.directory.mkdir(parents=True, exist_ok=True)
        self.episodes: list[Episode] = []
        self.names: list[str] = []

    @property
    def steps(self) -> int:
        """Stored agent steps over all episodes."""
        return sum(len(e["reward"]) for e in self.episodes)

    def add(self, episode: Episode) -> None:
        """Store a finished episode (written atomically: temp file + os.replace)."""
        length = len(episode["reward"])
        if length == 0:
            raise ValueError("episode has no steps")
        for key, value in episode.items():
            if len(value) != length:
                raise ValueError(f"episode key {key!r} has {len(value)} steps, reward {length}")
        name = f"{len(self.episodes):07d}-{length}.npz"
        if self.directory is not None:
            buffer = io.BytesIO()
            np.savez_compressed(buffer, **episode)
            tmp = self.directory / (name + ".tmp")
            tmp.write_bytes(buffer.getvalue())
            os.replace(tmp, self.directory / name)
        self.episodes.append(episode)
        self.names.append(name)

    def load(self) -> int:
        """Read every stored episode from the directory (for --resume); returns their count."""
        if self.directory is None:
            return 0
        self.episodes, self.names = [], []
        for path in sorted(self.directory.glob("*.npz")):
            with np.load(path) as data:
                self.episodes.append({k: data[k] for k in data.files})
            self.names.append(path.name)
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
