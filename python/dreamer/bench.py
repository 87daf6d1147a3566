"""`python -m dreamer.bench`: the learner's time per update and the collection policy's per step.

Columns: world-model and imagination (behavior) ms per update (the two halves of Agent.update,
timed one after the other), updates/s (Agent.update as training runs it, with `--overlap` by
default), the update's CPU ms (all threads; on a shared machine the steadier number), peak
memory, the acting policy's ms per vector-env step (Agent.policy on the preset's num_envs) and
the host ms of one replay sample (what --prefetch overlaps with the update). Each (agent,
preset, threading) runs in a fresh subprocess so that OMP_WAIT_POLICY applies before torch is
imported and peak memory (RSS on CPU, max allocated on CUDA) is per run. `--reference` turns
every speed option off (fp32, no channels-last, no overlap).
The table is measured `--rounds` times (5 by default), round-major: every configuration runs
once per round, so each sees the machine at several moments; each column is the median over
the rounds, and updates/s also shows their min-max. The CPU (model, AVX2 / AVX-512 /
AVX512-BF16 / AMX flags: the bf16 path needs the last two) and the load are printed first and
written into --json.
A benchmark, not a test: the load of a shared machine moves the numbers 2-3x; compare
configurations side by side in one run and quote ratios of medians.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import subprocess
import sys
import time

from dreamer.config import AGENTS, PRESETS, Config
from dreamer.fileio import atomic_write_text, check_output
from racesim.cpu import HOW_TO_READ, machine_json, machine_lines

GOAL_UPDATES = 200_000
"""The paper's 2M-step run at 100 updates per 1000 physics steps."""
GOAL_SECONDS = 2 * 3600
"""... in at most 2 hours on one GPU (issue 13): >= 27.8 updates/s."""

THREADINGS = {
    "1-thread": {"threads": 1, "passive": False},
    "2-threads-spin": {"threads": 2, "passive": False},
    "2-threads-passive": {"threads": 2, "passive": True},
}
"""Threading settings compared by --threading-sweep."""


def _synthetic_batch(cfg: Config, rng) -> dict:
    import numpy as np

    from dreamer.networks import LIDAR_MAX_M
    from dreamer.world_model import LIDAR_RAYS as R

    b, t = cfg.batch_size, cfg.batch_length
    first = np.zeros((b, t), bool)
    first[:, 0] = True
    return {
        "lidar": rng.uniform(0.0, LIDAR_MAX_M, (b, t, R)).astype(np.float32),  # (B, T, R)
        "camera": rng.integers(0, 256, (b, t, 64, 64, 3), dtype=np.uint8),  # (B, T, 64, 64, 3)
        "occupancy": rng.integers(0, 2, (b, t, 64, 64), dtype=np.uint8),  # (B, T, 64, 64)
        "action": rng.uniform(-1.0, 1.0, (b, t, 2)).astype(np.float32),  # (B, T, 2)
        "reward": rng.normal(size=(b, t)).astype(np.float32),  # (B, T)
        "is_first": first,
        "is_terminal": np.zeros((b, t), bool),
    }


def _synthetic_obs(cfg: Config, n: int, rng) -> dict:
    import numpy as np

    from dreamer.networks import LIDAR_MAX_M
    from dreamer.world_model import LIDAR_RAYS as R

    return {
        "lidar": rng.uniform(0.0, LIDAR_MAX_M, (n, R)).astype(np.float32),  # (N, R)
        "camera": rng.integers(0, 256, (n, 64, 64, 3), dtype=np.uint8),  # (N, 64, 64, 3)
    }


def _synthetic_replay(cfg: Config, rng):
    """A memory-only Replay of random episodes (20 x 250 steps) with the agent's keys."""
    from dreamer.config import needed_sensors
    from dreamer.replay import Replay

    keys = (*needed_sensors(cfg), "action", "reward", "is_first", "is_terminal")
    replay = Replay(None)
    for _ in range(20):
        one = dataclasses.replace(cfg, batch_size=1, batch_length=250)
        episode = {k: v[0] for k, v in _synthetic_batch(one, rng).items()}
        replay.add({k: episode[k] for k in keys})
    return replay


def worker(
    agent: str,
    preset: str,
    updates: int,
    device: str,
    threads: int,
    reference: bool = False,
    overlap: bool = True,
) -> dict:
    """Time `updates` updates of one configuration in this process; returns the measurements."""
    import numpy as np
    import torch

    from dreamer.agent import Agent
    from dreamer.compute import resolve_device
    from dreamer.prefetch import keep_freed_memory

    keep_freed_memory()
    if threads > 0:
        torch.set_num_threads(threads)
    device = resolve_device(device)
    options = {"precision": "fp32", "channels_last": False} if reference else {}
    options["overlap"] = overlap and not reference
    cfg = Config(
        **{**PRESETS[preset], "agent": agent, "preset": preset, "device": device, **options}
    )
    torch.manual_seed(0)
    ag = Agent(cfg, device)
    rng = np.random.default_rng(0)
    batch = ag.to_tensors(_synthetic_batch(cfg, rng))
    cuda = device == "cuda"

    def sync() -> None:
        if cuda:
            torch.cuda.synchronize()

    update_times, cpu_times = [], []
    for i in range(updates + 2):  # two warm-up updates
        sync()
        t0, c0 = time.perf_counter(), time.process_time()
        ag.update(batch)  # the training code path, with the configured overlap
        sync()
        if i >= 2:
            update_times.append(time.perf_counter() - t0)
            cpu_times.append(time.process_time() - c0)
    # The two parts one after the other: the world model (loss, backward, step) and the
    # actor-critic (imagination, gradients, steps), the same calls `Agent.update` makes.
    wm_times, beh_times = [], []
    for i in range(updates + 1):
        sync()
        t0 = time.perf_counter()
        loss, post, _ = ag.world_model_loss(batch)
        ag.model_opt.zero_grad(set_to_none=True)
        loss.backward()
        ag.model_opt.step()
        sync()
        t1 = time.perf_counter()
        start = ag.behavior.starts(post)
        ag.behavior.update(start, ag.wm, ag.actor_opt, ag.value_opt)
        sync()
        if i >= 1:
            wm_times.append(t1 - t0)
            beh_times.append(time.perf_counter() - t1)
    if cuda:
        peak_mb = torch.cuda.max_memory_allocated() / 2**20
    else:
        import resource

        peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    # Collection: one policy call per vector-env step for the preset's num_envs.
    n = cfg.num_envs
    obs = {k: v for k, v in _synthetic_obs(cfg, n, rng).items() if k in ag.wm.sensors}
    state, first, policy_times = None, np.ones(n, bool), []
    for i in range(60):
        sync()
        t0 = time.perf_counter()
        _, state = ag.policy(obs, state, first, explore=True)
        sync()
        if i >= 10:
            policy_times.append(time.perf_counter() - t0)
        first = np.zeros(n, bool)
    # Host side of one update: a replay sample and its host tensors (what --prefetch overlaps).
    replay, sample_times = _synthetic_replay(cfg, rng), []
    for _ in range(10):
        t0 = time.perf_counter()
        ag.host_tensors(replay.sample(cfg.batch_size, cfg.batch_length, rng))
        sample_times.append(time.perf_counter() - t0)
    wm_s, beh_s = float(np.median(wm_times)), float(np.median(beh_times))
    update_s = float(np.median(update_times))
    params = sum(p.numel() for p in ag.parameters())
    return {
        "agent": agent,
        "preset": preset,
        "device": device,
        "precision": ag.precision,
        "channels_last": cfg.channels_last,
        "threads": torch.get_num_threads(),
        "omp_wait_policy": os.environ.get("OMP_WAIT_POLICY", "default"),
        "params": params,
        "batch": f"{cfg.batch_size}x{cfg.batch_length}",
        "world_model_s": wm_s,
        "imagination_s": beh_s,
        "overlap": ag.overlap,
        "update_s": update_s,
        "updates_per_s": 1.0 / update_s,
        "update_cpu_s": float(np.median(cpu_times)),
        "peak_memory_mb": peak_mb,
        "num_envs": n,
        "policy_step_s": float(np.median(policy_times)),
        "replay_sample_s": float(np.median(sample_times)),
    }


def timed_run(agent: str, preset: str, updates: int, device: str, threads: int) -> dict:
    """`updates` training updates end to end as train.py runs them: replay samples drawn on the
    background thread (prefetch), host-to-device copies, Agent.train_step; wall time."""
    import numpy as np
    import torch

    from dreamer.agent import Agent
    from dreamer.compute import resolve_device
    from dreamer.prefetch import keep_freed_memory, prefetched

    keep_freed_memory()
    if threads > 0:
        torch.set_num_threads(threads)
    device = resolve_device(device)
    cfg = Config(**{**PRESETS[preset], "agent": agent, "preset": preset, "device": device})
    torch.manual_seed(0)
    ag = Agent(cfg, device)
    rng = np.random.default_rng(0)
    replay = _synthetic_replay(cfg, rng)

    def sample() -> dict:
        return ag.host_tensors(replay.sample(cfg.batch_size, cfg.batch_length, rng))

    for batch in prefetched(sample, 3, cfg.prefetch):  # warm-up (cuDNN / oneDNN choices)
        ag.train_step(batch)
    if device == "cuda":
        torch.cuda.synchronize()
    t0 = time.perf_counter()
    for batch in prefetched(sample, updates, cfg.prefetch):
        metrics = ag.train_step(batch)  # its scalars reach the host: the last one syncs
    seconds = time.perf_counter() - t0
    rate = updates / seconds
    goal = GOAL_UPDATES / GOAL_SECONDS
    return {
        "agent": agent,
        "preset": preset,
        "device": device,
        "precision": ag.precision,
        "updates": updates,
        "seconds": seconds,
        "updates_per_s": rate,
        "goal_updates_per_s": goal,
        "meets_goal": rate >= goal,
        "hours_for_goal_updates": GOAL_UPDATES / rate / 3600,
        "final_model_loss": metrics["model_loss"],
    }


def _run_subprocess(
    agent: str,
    preset: str,
    updates: int,
    device: str,
    threads: int,
    passive: bool | None,
    reference: bool = False,
    timed: int = 0,
    overlap: bool = True,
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
        *(["--reference"] if reference else []),
        *([] if overlap else ["--no-overlap"]),
        *(["--timed-run", str(timed)] if timed else []),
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
    parser.add_argument(
        "--updates", type=int, default=5, help="timed updates per round (their median)"
    )
    parser.add_argument(
        "--rounds",
        type=int,
        default=5,
        help="rounds over the table (medians and min-max over them); --timed-run runs once",
    )
    parser.add_argument("--device", default="auto", help="auto | cpu | cuda")
    parser.add_argument("--threads", type=int, default=0, help="torch threads (0: preset's)")
    parser.add_argument(
        "--threading-sweep",
        action="store_true",
        help="compare 1 thread, 2 spinning threads, 2 passive threads",
    )
    parser.add_argument(
        "--reference",
        action="store_true",
        help="the reference path: every speed option off (--precision fp32 --no-channels-last "
        "--no-overlap)",
    )
    parser.add_argument(
        "--overlap",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="the world model's backward on a second thread during the actor-critic's "
        "gradients (CPU; Agent.update)",
    )
    parser.add_argument(
        "--timed-run",
        type=int,
        default=0,
        metavar="N",
        help="instead of the table: N updates end to end (replay sampling, prefetch, copies) "
        f"per agent and preset, against the goal of {GOAL_UPDATES:,} updates in "
        f"{GOAL_SECONDS // 3600} h",
    )
    parser.add_argument("--json", default="", help="also write the rows to this JSON file")
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        cfg = Config(
            **{**PRESETS[args.presets[0]], "agent": args.agents[0], "preset": args.presets[0]}
        )
        threads = args.threads or cfg.resolved_threads()
        if args.timed_run:
            row = timed_run(args.agents[0], args.presets[0], args.timed_run, args.device, threads)
        else:
            row = worker(
                args.agents[0],
                args.presets[0],
                args.updates,
                args.device,
                threads,
                args.reference,
                args.overlap,
            )
        print(json.dumps(row))
        return
    if args.json:
        try:
            check_output(args.json, "benchmark JSON")
        except OSError as err:
            parser.error(f"--json: {err}")
    if args.device == "cuda":
        import torch

        if not torch.cuda.is_available():
            parser.error("--device cuda: torch.cuda.is_available() is False (no GPU or driver)")
    rows = []
    if args.timed_run:
        for preset in args.presets:
            for agent in args.agents:
                row = _run_subprocess(
                    agent, preset, 0, args.device, args.threads, None, timed=args.timed_run
                )
                rows.append(row)
                verdict = "meets" if row["meets_goal"] else "BELOW"
                print(
                    f"{agent} {preset} {row['device']} {row['precision']}: {row['updates']} "
                    f"updates in {row['seconds']:.1f} s = {row['updates_per_s']:.2f} updates/s "
                    f"({verdict} the goal of {row['goal_updates_per_s']:.1f}; "
                    f"{GOAL_UPDATES:,} updates would take {row['hours_for_goal_updates']:.2f} h)",
                    flush=True,
                )
        if args.json:
            atomic_write_text(args.json, json.dumps(rows, indent=2), "benchmark JSON")
        return
    if args.rounds < 1:
        parser.error(f"--rounds must be >= 1, got {args.rounds}")
    print(
        f"dreamer.bench: {args.rounds} rounds over the table, {args.updates} timed updates per "
        "configuration and round"
    )
    for line in [*machine_lines(), HOW_TO_READ]:
        print(line, flush=True)
    cases = []
    for preset in args.presets:
        for agent in args.agents:
            if args.threading_sweep:
                settings = list(THREADINGS.items())
            else:
                settings = [("default", {"threads": args.threads, "passive": None})]
            cases += [(agent, preset, name, s) for name, s in settings]
    rounds: list[list[dict]] = [[] for _ in cases]
    for r in range(args.rounds):  # round-major: each case sees the machine at several moments
        for (agent, preset, name, s), done in zip(cases, rounds, strict=True):
            row = _run_subprocess(
                agent,
                preset,
                args.updates,
                args.device,
                s["threads"],
                s["passive"],
                args.reference,
                overlap=args.overlap,
            )
            done.append(row)
            print(
                f"  round {r + 1}/{args.rounds}: {agent} {preset} {name}: "
                f"{row['updates_per_s']:.2f} updates/s",
                file=sys.stderr,
                flush=True,
            )
    header = (
        f"{'agent':15} {'preset':6} {'prec':5} {'threading':18} {'params':>9} {'batch':>6} "
        f"{'wm ms':>8} {'imag ms':>8} {'upd/s':>6} {'min-max':>11} {'cpu ms':>7} {'peak MB':>8} "
        f"{'policy ms':>9} {'sample ms':>9}"
    )
    print(header)
    for (_agent, _preset, name, _s), done in zip(cases, rounds, strict=True):
        row = summarize_rounds(done)
        row["threading"] = name
        rows.append(row)
        label = f"{row['threads']}t/{row['omp_wait_policy']}" if name == "default" else name
        label += "+overlap" if row["overlap"] else ""
        ups = row["updates_per_s_rounds"]
        print(
            f"{row['agent']:15} {row['preset']:6} {row['precision']:5} {label:18} "
            f"{row['params']:>9} {row['batch']:>6} {1e3 * row['world_model_s']:8.1f} "
            f"{1e3 * row['imagination_s']:8.1f} {row['updates_per_s']:6.2f} "
            f"{f'{min(ups):.2f}-{max(ups):.2f}':>11} "
            f"{1e3 * row['update_cpu_s']:7.0f} {row['peak_memory_mb']:8.0f} "
            f"{1e3 * row['policy_step_s']:9.2f} {1e3 * row['replay_sample_s']:9.2f}",
            flush=True,
        )
    if args.json:
        atomic_write_text(
            args.json,
            json.dumps({"rounds": args.rounds, **machine_json(), "rows": rows}, indent=2),
            "benchmark JSON",
        )


MEDIANS = (
    "world_model_s",
    "imagination_s",
    "update_s",
    "updates_per_s",
    "update_cpu_s",
    "peak_memory_mb",
    "policy_step_s",
    "replay_sample_s",
)
"""The measured columns: their median over the rounds, and every round's value beside it."""


def summarize_rounds(rounds: list[dict]) -> dict:
    """One row from a configuration's rounds: the first round's description, each measured
    column's median over the rounds, its min and max, and the list of rounds."""
    import numpy as np

    row = dict(rounds[0])
    for key in MEDIANS:
        values = [float(r[key]) for r in rounds]
        row[key] = float(np.median(values))
        row[f"{key}_min"], row[f"{key}_max"] = min(values), max(values)
        row[f"{key}_rounds"] = values
    return row


if __name__ == "__main__":
    main()
