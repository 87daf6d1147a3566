"""Ray: importing it, starting or joining a cluster, and running the unfinished trials (and the
drivers' evaluation) as tasks with retries while the live table is shown."""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import os
import re
import time
from pathlib import Path

from dreamer.sweep.commands import device_flags
from dreamer.sweep.grid import Sweep, SweepError, SweepTrial
from dreamer.sweep.progress import Progress
from dreamer.sweep.tasks import run_drivers, run_trial


def import_ray():
    """The ray module, or a SweepError saying how to install it."""
    try:
        import ray
    except ImportError:
        raise SweepError(
            "dreamer.sweep needs Ray: pip install 'racesim[sweep]' (or run make setup)"
        ) from None
    return ray


def detect_gpus() -> int:
    """NVIDIA GPUs visible to this process, without importing torch: CUDA_VISIBLE_DEVICES when
    set (its entries up to the first invalid one, as CUDA reads it), else /dev/nvidia<N>."""
    visible = os.environ.get("CUDA_VISIBLE_DEVICES")
    if visible is not None:
        count = 0
        for entry in visible.split(","):
            entry = entry.strip()
            if not entry or entry.startswith("-"):
                break
            count += 1
        return count
    return sum(1 for p in Path("/dev").glob("nvidia*") if re.fullmatch(r"nvidia\d+", p.name))


def start_ray(ray, address: str | None) -> bool:
    """Connect to `address`, or start a local Ray with the detected CPUs and GPUs (already
    connected, e.g. from Python: reuse it). Returns whether this call connected."""
    if ray.is_initialized():
        return False
    kwargs = {"include_dashboard": False, "log_to_driver": False, "configure_logging": False}
    try:
        if address:
            ray.init(address=address, **kwargs)
        else:
            cpus = (
                len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
            )
            ray.init(num_cpus=cpus, num_gpus=detect_gpus(), **kwargs)
    except (ConnectionError, ValueError, RuntimeError) as err:
        raise SweepError(f"cannot start or reach Ray ({address or 'local'}): {err}") from None
    return True


def run_sweep(
    ray,
    sweep_dir: Path,
    sweep: Sweep,
    trials: list[SweepTrial],
    todo: list[SweepTrial],
    with_drivers: bool,
    args: argparse.Namespace,
) -> list[str]:
    """Submit the unfinished trials (and the drivers' evaluation), show the live table until
    all have answered; returns the names of the trials that failed after their retries."""
    total = ray.cluster_resources()
    for key, need in (("CPU", args.cpus_per_trial), ("GPU", args.gpus_per_trial)):
        if need > total.get(key, 0):
            raise SweepError(
                f"each trial asks for {need} {key}(s) but the Ray cluster has {total.get(key, 0)}"
            )
    run_id = f"{time.strftime('%Y%m%d-%H%M%S')}-{os.getpid()}"
    device = device_flags(args.gpus_per_trial, args.cpus_per_trial)
    trial_task = ray.remote(run_trial)
    options = {
        "num_cpus": args.cpus_per_trial,
        "num_gpus": args.gpus_per_trial,
        "max_retries": args.max_retries,
        "retry_exceptions": True,
    }
    refs = {}
    for t in todo:
        ref = trial_task.options(name=t.name, **options).remote(
            str(sweep_dir), sweep.to_dict(), dataclasses.asdict(t), device, run_id, args.max_retries
        )
        refs[ref] = t.name
    if with_drivers:
        driver_task = ray.remote(run_drivers).options(
            name="drivers", num_cpus=1, max_retries=args.max_retries, retry_exceptions=True
        )
        refs[driver_task.remote(str(sweep_dir), sweep.to_dict())] = "drivers"
    progress = Progress(sweep_dir, sweep, trials, run_id)
    for t in trials:
        if t not in todo:
            progress.final[t.name] = "done"
    failed: list[str] = []
    pending = list(refs)
    try:
        progress.show(force=True)
        while pending:
            ready, pending = ray.wait(pending, num_returns=len(pending), timeout=args.refresh)
            for ref in ready:
                name = refs[ref]
                try:
                    info = ray.get(ref)
                    state = "done"
                    msg = f"{name}: done" + (
                        f" ({info['attempts']} attempt(s))" if "attempts" in info else ""
                    )
                except ray.exceptions.RayError as err:
                    state = "failed"
                    failed.append(name)
                    last = str(err).strip().splitlines()
                    msg = f"{name}: FAILED after {args.max_retries + 1} attempt(s): {last[-1]}"
                progress.final[name] = state
                progress.event(msg)
            progress.show(force=not pending)
    except KeyboardInterrupt:
        for ref in pending:
            with contextlib.suppress(Exception):
                ray.cancel(ref, force=True)  # the train subprocesses get SIGTERM: checkpoint
        print(f"\ninterrupted; continue with: python -m dreamer.sweep --resume {sweep_dir}")
        raise
    return failed
