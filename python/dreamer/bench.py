"""`python -m dreamer.bench`: world-model and imagination time per update, updates/s, peak memory.

Each (agent, preset, threading) runs in a fresh subprocess so that OMP_WAIT_POLICY applies
before torch is imported and peak memory (RSS on CPU, max allocated on CUDA) is per run.
A benchmark, not a test: numbers depend on the machine and its load; quote medians.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

from dreamer.config import AGENTS, PRESETS, Config

THREADINGS = {
    "1-thread": {"threads": 1, "passive": False},
    "2-threads-spin": {"threads": 2, "passive": False},
    "2-threads-passive": {"threads": 2, "passive": True},
}
"""Threading settings compared by --threading-sweep."""


def _synthetic_batch(cfg: Config, rng) -> dict:
    import numpy as np

    b, t = cfg.batch_size, cfg.batch_length
    first = np.zeros((b, t), bool)
    first[:, 0] = True
    return {
        "lidar": rng.uniform(0.0, 15.0, (b, t, 1080)).astype(np.float32),  # (B, T, 1080)
        "camera": rng.integers(0, 256, (b, t, 64, 64, 3), dtype=np.uint8),  # (B, T, 64, 64, 3)
        "occupancy": rng.integers(0, 2, (b, t, 64, 64), dtype=np.uint8),  # (B, T, 64, 64)
        "action": rng.uniform(-1.0, 1.0, (b, t, 2)).astype(np.float32),  # (B, T, 2)
        "reward": rng.normal(size=(b, t)).astype(np.float32),  # (B, T)
        "is_first": first,
        "is_terminal": np.zeros((b, t), bool),
    }


def worker(agent: str, preset: str, updates: int, device: str, threads: int) -> dict:
    """Time `updates` updates of one configuration in this process; returns the measurements."""
    import numpy as np
    import torch

    from dreamer.agent import Agent
    from dreamer.train import resolve_device

    if threads > 0:
        torch.set_num_threads(threads)
    device = resolve_device(device)
    cfg = Config(**{**PRESETS[preset], "agent": agent, "preset": preset, "device": device})
    torch.manual_seed(0)
    ag = Agent(cfg, device)
    rng = np.random.default_rng(0)
    batch = ag.to_tensors(_synthetic_batch(cfg, rng))
    cuda = device == "cuda"

    def sync() -> None:
        if cuda:
            torch.cuda.synchronize()

    wm_times, beh_times = [], []
    for i in range(updates + 2):  # two warm-up updates
        sync()
        t0 = time.perf_counter()
        loss, post, _ = ag.wm.loss(batch)
        ag.model_opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(ag.wm.parameters(), cfg.grad_clip)
        ag.model_opt.step()
        sync()
        t1 = time.perf_counter()
        start = {k: v.detach().reshape(-1, v.shape[-1]) for k, v in post.items()}
        ag.behavior.update(start, ag.wm, ag.actor_opt, ag.value_opt)
        sync()
        t2 = time.perf_counter()
        if i >= 2:
            wm_times.append(t1 - t0)
            beh_times.append(t2 - t1)
    if cuda:
        peak_mb = torch.cuda.max_memory_allocated() / 2**20
    else:
        import resource

        peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    wm_s, beh_s = float(np.median(wm_times)), float(np.median(beh_times))
    params = sum(p.numel() for p in ag.parameters())
    return {
        "agent": agent,
        "preset": preset,
        "device": device,
        "threads": torch.get_num_threads(),
        "omp_wait_policy": os.environ.get("OMP_WAIT_POLICY", "default"),
        "params": params,
        "batch": f"{cfg.batch_size}x{cfg.batch_length}",
        "world_model_s": wm_s,
        "imagination_s": beh_s,
        "updates_per_s": 1.0 / (wm_s + beh_s),
        "peak_memory_mb": peak_mb,
    }


def _run_subprocess(
    agent: str, preset: str, updates: int, device: str, threads: int, passive: bool | None
) -> dict:
    env = dict(os.environ)
    if passive is None:
        passive = bool(PRESETS[preset].get("omp_passive", Config.omp_passive))
    if passive:
        env["OMP_WAIT_POLICY"] = "PASSIVE"
    else:
        env.pop("OMP_WAIT_POLICY", None)
    cmd = [
        sys.executable,
        "-m",
        "dreamer.bench",
        "--worker",
        "--agents",
        agent,
        "--presets",
        preset,
        "--updates",
        str(updates),
        "--device",
        device,
        "--threads",
        str(threads),
    ]
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=False)
    if out.returncode != 0:
        raise RuntimeError(f"bench worker {agent}/{preset} failed:\n{out.stderr[-2000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> None:
    """Command-line entry point."""
    parser = argparse.ArgumentParser(
        prog="python -m dreamer.bench",
        description=__doc__,
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("--agents", nargs="+", default=list(AGENTS), help="agent variants")
    parser.add_argument("--presets", nargs="+", default=["cpu"], help="presets to measure")
    parser.add_argument("--updates", type=int, default=10, help="timed updates (median)")
    parser.add_argument("--device", default="auto", help="auto | cpu | cuda")
    parser.add_argument("--threads", type=int, default=0, help="torch threads (0: preset's)")
    parser.add_argument(
        "--threading-sweep",
        action="store_true",
        help="compare 1 thread, 2 spinning threads, 2 passive threads",
    )
    parser.add_argument("--json", default="", help="also write the rows to this JSON file")
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        cfg = Config(
            **{**PRESETS[args.presets[0]], "agent": args.agents[0], "preset": args.presets[0]}
        )
        threads = args.threads or cfg.resolved_threads()
        print(
            json.dumps(worker(args.agents[0], args.presets[0], args.updates, args.device, threads))
        )
        return
    rows = []
    header = (
        f"{'agent':15} {'preset':6} {'threading':18} {'params':>9} {'batch':>6} "
        f"{'wm ms':>8} {'imag ms':>8} {'upd/s':>6} {'peak MB':>8}"
    )
    print(header)
    for preset in args.presets:
        for agent in args.agents:
            if args.threading_sweep:
                settings = THREADINGS.items()
            else:
                settings = [("default", {"threads": args.threads, "passive": None})]
            for name, s in settings:
                row = _run_subprocess(
                    agent, preset, args.updates, args.device, s["threads"], s["passive"]
                )
                row["threading"] = name
                rows.append(row)
                label = f"{row['threads']}t/{row['omp_wait_policy']}" if name == "default" else name
                print(
                    f"{agent:15} {preset:6} {label:18} {row['params']:>9} {row['batch']:>6} "
                    f"{1e3 * row['world_model_s']:8.1f} {1e3 * row['imagination_s']:8.1f} "
                    f"{row['updates_per_s']:6.2f} {row['peak_memory_mb']:8.0f}",
                    flush=True,
                )
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=2)


if __name__ == "__main__":
    main()
