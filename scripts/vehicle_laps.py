"""The README's vehicle-model comparison: one hard lap of each model, and its friction circle.

Runs `cargo run --release -p racesim --example vehicle_laps` (pure pursuit asking for the top
speed on `training`, every physics step recorded) at the car's top speed (5 m/s) and at 6 m/s
(a faster motor: there the track's corners ask for more than the tires' mu g), then draws

- `docs/friction_circle.png`: lateral against longitudinal acceleration of every physics step
  of the 6 m/s laps, with the tires' friction circle (mu_y g and mu_x g);
- `docs/vehicle_laps.png`: the 6 m/s lines on the track, colored by speed, and where the
  flat-out drift car leaves it;

and prints the lap table (Markdown) the README shows. Usage, from the repository root:
`.venv/bin/python scripts/vehicle_laps.py`.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
TRACK = "training"
# The drift model's default tires: peak lateral and longitudinal friction (p_dy1, p_dx1).
MU_Y, MU_X, G = 1.0489, 1.1739, 9.81
STYLE = {
    "kinematic": ("tab:blue", "kinematic"),
    "single_track": ("tab:green", "single_track"),
    "single_track_drift": ("tab:red", "single_track_drift"),
    "single_track_drift, flat out": ("tab:orange", "single_track_drift, flat out"),
}


def laps(top_speed: float, out: Path) -> dict:
    """The example's laps at `top_speed` (m/s)."""
    cmd = ["cargo", "run", "--release", "--quiet", "-p", "racesim", "--example", "vehicle_laps"]
    subprocess.run([*cmd, "--", str(out), TRACK, str(top_speed)], check=True, cwd=ROOT)
    return json.loads(out.read_text())


def table(results: list[dict]) -> str:
    """The lap comparison as Markdown rows."""
    rows = [
        "| model (driver) | top speed | lap | peak lateral accel. | peak accel. | largest slip |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for d in results:
        for r in d["runs"]:
            lat = np.abs(np.array(r["accel_lat"]))
            tot = np.hypot(r["accel_lat"], r["accel_long"])
            o = r["outcome"]
            lap = (
                f"{o['lap_time_s']:.2f} s"
                if o["lap_time_s"] is not None
                else f"{o['ended']} at {100 * o['progress']:.0f}%"
            )
            rows.append(
                f"| {r['name']} | {d['top_speed_mps']:g} m/s | {lap} | {lat.max():.1f} m/s^2 "
                f"({lat.max() / (MU_Y * G):.2f} mu g) | {tot.max():.1f} m/s^2 | "
                f"{np.abs(r['slip']).max():.2f} rad |"
            )
    return "\n".join(rows)


def friction_circle(d: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(8.4, 8.4), sharex=True, sharey=True)
    theta = np.linspace(0.0, 2.0 * np.pi, 200)
    for ax, r in zip(axes.flat, d["runs"], strict=True):
        color, label = STYLE[r["name"]]
        ax.scatter(r["accel_lat"], r["accel_long"], s=2, color=color, alpha=0.5)
        for mu, ls in ((MU_Y, "-"), (MU_X, "--")):
            ax.plot(mu * G * np.cos(theta), mu * G * np.sin(theta), "k", ls=ls, lw=0.8)
        o = r["outcome"]
        result = f"lap {o['lap_time_s']:.2f} s" if o["lap_time_s"] else f"{o['ended']}"
        ax.set_title(f"{label}: {result}", fontsize=10)
        ax.set_xlim(-16, 16)
        ax.set_ylim(-14, 14)
        ax.set_aspect("equal")
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("lateral acceleration, m/s^2")
    for ax in axes[:, 0]:
        ax.set_ylabel("longitudinal acceleration, m/s^2")
    fig.suptitle(
        f"One lap of {d['track']}, pure pursuit asking for {d['top_speed_mps']:g} m/s, every "
        "physics step\n(circles: the drift tires' peaks mu_y g, solid, and mu_x g, dashed)",
        fontsize=11,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def lines(d: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(10, 5.6))
    for ax, r in zip(axes.flat, d["runs"], strict=True):
        for w in d["walls"]:
            p = np.array(w + [w[0]])
            ax.plot(p[:, 0], p[:, 1], color="0.3", lw=0.8)
        sc = ax.scatter(r["x"], r["y"], c=r["speed"], s=1.5, cmap="viridis", vmin=0, vmax=6.5)
        o = r["outcome"]
        if o["lap_time_s"] is None:
            ax.plot(r["x"][-1], r["y"][-1], "rx", ms=10, mew=2)
        _, label = STYLE[r["name"]]
        result = f"lap {o['lap_time_s']:.2f} s" if o["lap_time_s"] else f"{o['ended']} (x)"
        ax.set_title(f"{label}: {result}", fontsize=10)
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
    fig.colorbar(sc, ax=axes.ravel().tolist(), shrink=0.8, label="speed, m/s")
    fig.suptitle(
        f"The same lap ({d['track']}, pure pursuit asking for {d['top_speed_mps']:g} m/s)",
        fontsize=11,
    )
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def main() -> int:
    with tempfile.TemporaryDirectory() as tmp:
        results = [laps(v, Path(tmp) / f"laps_{v:g}.json") for v in (5.0, 6.0)]
    DOCS.mkdir(exist_ok=True)
    friction_circle(results[1], DOCS / "friction_circle.png")
    lines(results[1], DOCS / "vehicle_laps.png")
    print(table(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
