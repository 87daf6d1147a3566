"""Throughput benchmark of the Python vector env: `python -m racesim.bench [--json]`.

Configs (each for num_envs 1, 16, 64, 256 by default):
- `lidar`: one car, action_repeat 1, 1080 rays.
- `multimodal`: action_repeat 4, LiDAR + 64x64 camera, ego + 5 static obstacles.
- `head_to_head`: action_repeat 4, LiDAR, ego + a waypoint-follower opponent.
Env-steps/s counts agent steps of all environments (num_envs * steps / seconds). Every env
holds the action the Rust bench (`cargo bench -p racesim --bench sim`) gives it. Beside the
vector env's rate, the table gives the bare Rust batch's (`Batch.step` on the same env, no
Python layer), measured in alternating short windows, and the median ratio of the two.
`--single-env` adds a row per config for the single `gymnasium.Env` that `gymnasium.make`
returns (one environment, reset whenever an episode ends).

The table is measured `--rounds` times (5 by default), round after round, and each number is
the median over the rounds with their min-max beside it. On a shared machine the load moves
the absolute rates 2-3x within minutes (72k and 191k LiDAR env-steps/s at 256 envs, five
minutes apart, on the 2-core development machine); the ratio column, measured in alternating
windows, moves much less. Compare builds side by side in one run and quote ratios. The CPU
(model, AVX2 / AVX-512 / AMX flags) and the load average are printed first (and in --json).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from racesim._cli import prog
from racesim.cpu import HOW_TO_READ, machine_json, machine_lines
from racesim.env import RaceEnv
from racesim.vector import RaceVectorEnv

CONFIGS = {
    "lidar": dict(scenario="single", sensors=("lidar",), action_repeat=1),
    "multimodal": dict(scenario="obstacles", sensors=("lidar", "camera"), action_repeat=4),
    "head_to_head": dict(scenario="head_to_head", sensors=("lidar",), action_repeat=4),
}


@dataclass
class Cell:
    """One measured configuration: its step functions and the rates of every round so far."""

    config: str
    num_envs: int
    single: bool
    steps: dict[str, Callable[[], object]]
    close: Callable[[], None]
    env: list[float] = field(default_factory=list)
    """the vector env's (or single env's) env-steps/s, one median per round"""
    batch: list[float] = field(default_factory=list)
    """the bare Rust batch's env-steps/s, one median per round"""
    ratio: list[float] = field(default_factory=list)
    """the median ratio of the round's window pairs"""

    def result(self) -> dict:
        """The JSON row: medians over the rounds, their min and max, and every round."""
        row = {"config": self.config, "num_envs": self.num_envs}
        for key, values in (
            ("env_steps_per_s", self.env),
            ("rust_batch_env_steps_per_s", self.batch),
            ("ratio", self.ratio),
        ):
            row[key] = float(np.median(values))
            row[f"{key}_min"], row[f"{key}_max"] = float(min(values)), float(max(values))
            row[f"{key}_rounds"] = [float(v) for v in values]
        return {**row, "single_env": True} if self.single else row


def make_cell(config: str, num_envs: int, track: str, copy: bool, single: bool = False) -> Cell:
    """The vector env's `step` and the bare Rust batch it wraps, on one env.

    `single`: time the single `gymnasium.Env` (`racesim.RaceEnv`, reset when an episode ends)
    instead of the vector env, beside the bare batch of one environment.
    """
    env = RaceVectorEnv(num_envs, track=track, seed=0, copy=copy, **CONFIGS[config])
    env.reset(seed=0)
    # The Rust bench's actions (crates/racesim/benches/sim.rs), so the two measure one workload.
    i = np.arange(num_envs)
    actions = np.stack([0.4 + 0.5 * ((i * 37) % 11) / 11.0, np.full(num_envs, 0.1)], axis=1).astype(
        np.float32
    )
    raw = env._check_actions(actions)
    steps = {"env": lambda: env.step(actions), "batch": lambda: env._batch.step(raw)}
    closers = [env.close]
    if single:
        one = RaceEnv(track=track, seed=0, copy=copy, **CONFIGS[config])
        one.reset(seed=0)

        def single_step() -> None:
            if any(one.step(actions[0])[2:4]):
                one.reset()

        steps["env"] = single_step
        closers.append(one.close)
    for _ in range(3):
        steps["env"]()

    def close() -> None:
        for closer in closers:
            closer()

    return Cell(config, num_envs, single, steps, close)


def measure_round(cell: Cell, seconds: float, pairs: int = 10) -> None:
    """One round: `pairs` pairs of short windows, the env and the bare batch alternating (about
    `seconds` each in all), so load from elsewhere slows both sides of a pair alike. Appends
    the round's median rates and median ratio of the pairs to the cell."""
    rates: dict[str, list[float]] = {"env": [], "batch": []}
    for _ in range(pairs):
        for name, step in cell.steps.items():
            n, t0 = 0, time.perf_counter()
            while True:
                step()
                n += 1
                dt = time.perf_counter() - t0
                if dt >= seconds / pairs:
                    break
            rates[name].append(n * cell.num_envs / dt)
    env_r, batch_r = np.array(rates["env"]), np.array(rates["batch"])
    cell.env.append(float(np.median(env_r)))
    cell.batch.append(float(np.median(batch_r)))
    cell.ratio.append(float(np.median(env_r / batch_r)))


def _spread(values: list[float], fmt: str) -> str:
    """`13,022-28,239` or `29-37%`."""
    low = format(min(values), fmt).rstrip("%")
    return f"{low}-{format(max(values), fmt)}"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog=prog("racesim.bench", "racesim-bench"),
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--configs", default=",".join(CONFIGS), help="comma-separated configs (default: all)"
    )
    p.add_argument("--num-envs", default="1,16,64,256", help="comma-separated batch sizes")
    p.add_argument(
        "--seconds", type=float, default=1.0, help="timed seconds per measurement and round"
    )
    p.add_argument(
        "--rounds",
        type=int,
        default=5,
        help="rounds over the whole table (each measurement's median and min-max are over them)",
    )
    p.add_argument("--track", default="training", help="track name or file")
    p.add_argument("--no-copy", action="store_true", help="use the copy=False fast path")
    p.add_argument(
        "--single-env",
        action="store_true",
        help="also time the single gymnasium.Env (gymnasium.make's env) of each config",
    )
    p.add_argument("--json", action="store_true", help="print a JSON object instead of a table")
    args = p.parse_args(argv)
    configs = [c for c in args.configs.split(",") if c]
    for c in configs:
        if c not in CONFIGS:
            p.error(f"unknown config {c!r}; allowed: {', '.join(CONFIGS)}")
    if args.rounds < 1:
        p.error(f"--rounds must be >= 1, got {args.rounds}")
    sizes = [int(n) for n in args.num_envs.split(",") if n]
    runs = [(c, n, False) for c in configs for n in sizes]
    runs += [(c, 1, True) for c in configs] if args.single_env else []
    if not args.json:
        print(
            f"racesim.bench: the Python env against the bare Rust batch it wraps, "
            f"{args.rounds} rounds over the table, {args.seconds:g} s per measurement and round"
        )
        for line in [*machine_lines(), HOW_TO_READ]:
            print(line)
    cells = [make_cell(c, n, args.track, not args.no_copy, single) for c, n, single in runs]
    try:
        # Round-major: every measurement sees the machine at several moments, and the spread
        # over rounds says how much the load moved it.
        for _ in range(args.rounds):
            for cell in cells:
                measure_round(cell, args.seconds)
    finally:
        for cell in cells:
            cell.close()
    if args.json:
        out = {"rounds": args.rounds, **machine_json(), "results": [c.result() for c in cells]}
        json.dump(out, sys.stdout, indent=2)
        print()
        return 0
    print(
        f"{'config':>14} {'num_envs':>8} {'env-steps/s':>12} {'min-max':>17} "
        f"{'Rust batch':>12} {'min-max':>17} {'ratio':>6} {'min-max':>9}"
    )
    for cell in cells:
        n_col = "single" if cell.single else str(cell.num_envs)
        print(
            f"{cell.config:>14} {n_col:>8} {np.median(cell.env):>12,.0f} "
            f"{_spread(cell.env, ',.0f'):>17} {np.median(cell.batch):>12,.0f} "
            f"{_spread(cell.batch, ',.0f'):>17} {np.median(cell.ratio):>6.0%} "
            f"{_spread(cell.ratio, '.0%'):>9}",
            flush=True,
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
