"""Figure output shared by the plotting subcommands."""

from __future__ import annotations

from pathlib import Path

from dreamer.fileio import atomic_write

FIG_DPI = 100
"""Dots per inch of every figure (sizes are given in inches, so pixels = inches * 100)."""


def save_figure(fig, path: Path) -> None:
    fmt = Path(path).suffix.lstrip(".").lower() or "png"
    atomic_write(path, lambda tmp: fig.savefig(tmp, format=fmt, dpi=FIG_DPI), "figure")
