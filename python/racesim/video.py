"""Recording videos of any environment of a vector env (top-down frames).

`gymnasium.wrappers.RecordVideo` works on the single `RaceEnv` (render_mode="rgb_array");
`VideoRecorder` records environment `index` of a `RaceVectorEnv` step by step:

    rec = VideoRecorder(envs, index=3, path="episode.mp4")   # or .gif
    for _ in range(500):
        envs.step(actions); rec.capture()
    rec.close()
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from racesim._extras import require
from racesim._files import write_output
from racesim.vector import RaceVectorEnv


class VideoRecorder:
    """Collects top-down frames of one environment and writes them as MP4 or GIF on `close`."""

    def __init__(
        self,
        env: RaceVectorEnv,
        index: int = 0,
        path: str | os.PathLike = "video.mp4",
        fps: int | None = None,
    ) -> None:
        if not 0 <= index < env.num_envs:
            raise ValueError(f"env index {index} out of range for num_envs = {env.num_envs}")
        self.path = Path(path)
        if self.path.suffix.lower() not in (".mp4", ".gif"):
            raise ValueError(f"video path must end in .mp4 or .gif, got {self.path.name!r}")
        self.env, self.index = env, index
        self.fps = fps or int(env.metadata.get("render_fps", 25))
        self.frames: list[np.ndarray] = []

    def capture(self) -> None:
        """Appends the current top-down frame of the recorded environment."""
        self.frames.append(self.env.render_env(self.index))

    def close(self) -> Path:
        """Writes the video (atomically: a temporary file, then rename) and returns its path."""
        if not self.frames:
            raise ValueError("no frames captured; call capture() after reset/step first")
        return write_frames(self.path, self.frames, self.fps)


def write_frames(path: str | os.PathLike, frames: list[np.ndarray], fps: int = 25) -> Path:
    """Writes RGB frames (H, W, 3) uint8 as an MP4 (H.264) or GIF, chosen by the suffix.

    Written as `racesim._files.write_output` writes (atomically through a temp file beside
    `path` that no exit leaves behind; a device or FIFO in place; a directory refused), so a
    crash never leaves half a video.
    """
    imageio = require("imageio.v2", "video", "racesim.video")
    path = Path(path)
    if path.suffix.lower() not in (".mp4", ".gif"):
        raise ValueError(f"video path must end in .mp4 or .gif, got {path.name!r}")
    if not frames:
        raise ValueError("no frames to write")
    if path.suffix.lower() == ".gif":

        def write(target: Path) -> None:
            # format: the extension, so a device written in place gets the same writer
            imageio.mimsave(target, frames, format=".gif", duration=1000.0 / fps, loop=0)

    else:
        require("imageio_ffmpeg", "video", "racesim.video (MP4)")
        # Even frame sizes for H.264.
        even = [f[: f.shape[0] // 2 * 2, : f.shape[1] // 2 * 2] for f in frames]

        def write(target: Path) -> None:
            imageio.mimsave(target, even, format=".mp4", fps=fps, macro_block_size=1)

    return write_output(path, write, "video")
