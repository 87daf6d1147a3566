"""Evaluation video frames: the top-down view, the camera, the LiDAR scan and the agent's decoded
reconstructions side by side, one frame per agent step (see `compose`).
"""

from __future__ import annotations

import numpy as np

import racesim

PANEL_PX = 256
"""Height of every frame, pixels."""
LIDAR_VIEW_M: float = racesim.PRESETS["single"]["lidar"]["max_range_m"]
"""Half-width of the LiDAR panel's field of view around the car, meters: the LiDAR's range."""
TRUTH_RGB = (235, 235, 235)
"""Color of the measured LiDAR points."""
RECON_RGB = (255, 140, 0)
"""Color of the reconstructed LiDAR points."""
BACKGROUND_RGB = (24, 24, 28)
"""Background of the panels."""


def _resize(image: np.ndarray, height: int) -> np.ndarray:
    """Resize an (H, W, 3) uint8 image to `height` rows, keeping its aspect ratio."""
    from PIL import Image

    h, w = image.shape[:2]
    width = max(1, round(w * height / h))
    return np.asarray(Image.fromarray(image).resize((width, height), Image.BILINEAR))


def _upscale(image: np.ndarray, size: int) -> np.ndarray:
    """Nearest-neighbour upscale of a square (n, n, 3) or (n, n) image to (size, size, 3)."""
    if image.ndim == 2:  # occupancy probability or 0/1 in [0, 1]
        image = np.repeat((np.clip(image, 0.0, 1.0) * 255).astype(np.uint8)[..., None], 3, -1)
    k = max(1, size // image.shape[0])
    return np.repeat(np.repeat(image, k, 0), k, 1)[:size, :size]


def lidar_panel(
    angles: np.ndarray, truth: np.ndarray | None, recon: np.ndarray | None, size: int
) -> np.ndarray:
    """A (size, size, 3) top-down plot of the scan around the car (heading up): the measured
    ranges in light grey, the reconstruction in orange."""
    img = np.empty((size, size, 3), np.uint8)
    img[...] = BACKGROUND_RGB
    scale = size / (2.0 * LIDAR_VIEW_M)
    center = size / 2.0
    for ranges, rgb in ((truth, TRUTH_RGB), (recon, RECON_RGB)):
        if ranges is None:
            continue
        fwd = ranges * np.cos(angles)  # (R,) meters ahead
        left = ranges * np.sin(angles)  # (R,) meters to the left
        col = np.round(center - left * scale).astype(int)
        row = np.round(center - fwd * scale).astype(int)
        ok = (col >= 0) & (col < size) & (row >= 0) & (row < size)
        img[row[ok], col[ok]] = rgb
    c = int(center)
    img[c - 2 : c + 3, c - 1 : c + 2] = (60, 200, 60)  # the car
    return img


def _label(image: np.ndarray, text: str, bottom: bool = False) -> np.ndarray:
    """Write `text` in the top-left (or bottom-left) corner, PIL's default bitmap font."""
    from PIL import Image, ImageDraw

    pil = Image.fromarray(np.ascontiguousarray(image))
    draw = ImageDraw.Draw(pil)
    y = image.shape[0] - 13 if bottom else 0
    draw.rectangle((0, y, 6 * len(text) + 6, y + 12), fill=(0, 0, 0))
    draw.text((3, y + 1), text, fill=(255, 255, 255))
    return np.asarray(pil)


def _pair(truth: np.ndarray | None, recon: np.ndarray | None, title: str) -> np.ndarray:
    """An image over its reconstruction (each half height), or the image alone at full height."""
    half = PANEL_PX // 2
    if recon is None:
        return _label(_upscale(truth, PANEL_PX), title)
    top = (
        _label(_upscale(truth, half), title)
        if truth is not None
        else np.zeros((half, half, 3), np.uint8)
    )
    return np.concatenate([top, _label(_upscale(recon, half), "decoded")], 0)


def compose(
    topdown: np.ndarray | None,
    obs: dict[str, np.ndarray],
    recon: dict[str, np.ndarray] | None,
    lidar_angles: np.ndarray | None,
    caption: str = "",
) -> np.ndarray:
    """One video frame (256, W, 3) uint8: top-down | camera (over its reconstruction) | LiDAR
    scan with its reconstruction | occupancy map over its prediction (map agents)."""
    recon = recon or {}
    panels: list[np.ndarray] = []
    if topdown is not None:
        frame = _resize(topdown, PANEL_PX)
        panels.append(_label(frame, caption, bottom=True) if caption else frame)
    if "camera" in obs or "camera" in recon:
        panels.append(_pair(obs.get("camera"), recon.get("camera"), "camera"))
    if lidar_angles is not None and ("lidar" in obs or "lidar" in recon):
        scan = lidar_panel(lidar_angles, obs.get("lidar"), recon.get("lidar"), PANEL_PX)
        panels.append(_label(scan, "lidar + decoded" if "lidar" in recon else "lidar"))
    if "occupancy" in recon:
        panels.append(_pair(obs.get("occupancy"), recon["occupancy"], "map"))
    if not panels:
        raise ValueError("nothing to draw: no top-down frame, camera, LiDAR or map")
    gap = np.full((PANEL_PX, 4, 3), 60, np.uint8)
    out: list[np.ndarray] = []
    for p in panels:
        out += [p, gap]
    return np.concatenate(out[:-1], 1)
