"""Throughput benchmark of the Python vector env: `python -m racesim.bench [--json]`.

Configs (each for num_envs 1, 16, 64, 256 by default):
- `lidar`: one car, action_repeat 1, 1080 rays.
- `multimodal`: action_repeat 4, LiDAR + 64x64 camera, ego + 5 static obstacles.
- `head_to_head`: action_repeat 4, LiDAR, ego + a waypoint-follower opponent.
Env-steps/s counts agent steps of all environments (num_envs * steps / seconds). Every env
holds the action the Rust bench (`cargo bench -p racesim --bench sim`) gives it, so the two
numbers differ only by the Python layer.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from racesim.vector import RaceVectorEnv

CONFIGS = {
    "lidar": dict(scenario="single", sensors=("lidar",), action_repeat=1),
    "multimodal": dict(scenario="obstacles", sensors=("lidar", "camera"), action_repeat=4),
    "head_to_head": dict(scenario="head_to_head", sensors=("lidar",), action_repeat=4),
}


def measure(config: str, num_envs: int, seconds: float, track: str, copy: bool) -> float:
    """Median env-steps/s over a few timed windows of about `seconds` in total."""
    env = RaceVectorEnv(num_envs, track=track, seed=0, copy=copy, **CONFIGS[config])
    env.reset(seed=0)
    # The Rust bench's actions (crates/racesim/benches/sim.rs), so the two measure one workload.
    i = np.arange(num_envs)
    actions = np.stack([0.4 + 0.5 * ((i * 37) % 11) / 11.0, np.full(num_envs, 0.1)], axis=1).astype(
        np.float32
    )
    for _ in range(3):
        env.step(actions)
    rates = []
    for _ in range(5):
        steps, t0 = 0, time.perf_counter()
        while True:
            env.step(actions)
            steps += 1
            dt = time.perf_counter() - t0
            if dt >= seconds / 5:
                break
        rates.append(steps * num_envs / dt)
    env.close()
    return float(np.median(rates))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument(
        "--configs", default=",".join(CONFIGS), help="comma-separated configs (default: all)"
    )
    p.add_argument("--num-envs", default="1,16,64,256", help="comma-separated batch sizes")
    p.add_argument("--seconds", type=float, default=2.0, help="timed seconds per measurement")
    p.add_argument("--track", default="training", help="track name or file")
    p.add_argument("--no-copy", action="store_true", help="use the copy=False fast path")
    p.add_argument("--json", action="store_true", help="print a JSON object instead of a table")
    args = p.parse_args(argv)
    configs = [c for c in args.configs.split(",") if c]
    for c in configs:
        if c not in CONFIGS:
            p.error(f"unknown config {c!r}; allowed: {', '.join(CONFIGS)}")
    sizes = [int(n) for n in args.num_envs.split(",") if n]
    results = []
    for c in configs:
        for n in sizes:
            rate = measure(c, n, args.seconds, args.track, not args.no_copy)
            results.append({"config": c, "num_envs": n, "env_steps_per_s": rate})
            if not args.json:
                print(f"{c:>14} num_envs={n:>5} {rate:>12,.0f} env-steps/s", flush=True)
    if args.json:
        json.dump({"results": results}, sys.stdout, indent=2)
        print()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
