"""`python -m dreamer.sweep`: multi-seed, multi-variant experiment sweeps in parallel on Ray.

Examples (the grid, resources, fault tolerance and outputs: python/dreamer/README.md):

    python -m dreamer.sweep --study single-agent --seeds 0-4 --steps 160000 --preset cpu
    python -m dreamer.sweep --agents multimodal,lidar --seeds 0-4 --tracks training,technical \\
        --scenarios single,obstacles --axis horizon=10,15 --steps 100000 --dir runs/h-sweep
    python -m dreamer.sweep --file sweep.toml --gpus-per-trial 0.25      # 4 trials per GPU
    python -m dreamer.sweep --resume runs/h-sweep                         # continue a stopped sweep
    python -m dreamer.sweep --file sweep.toml --address ray://head:10001  # an existing cluster

Exit status: 0, 1 when a trial failed after its retries (what could be aggregated is still
written), 2 for a usage error.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

from dreamer import study as defaults
from dreamer.config import AGENTS, EVAL_EPISODE_STEPS, PAPER_TRAIN_STEPS
from dreamer.study import STUDIES
from dreamer.sweep import cluster
from dreamer.sweep.aggregate import finalize
from dreamer.sweep.commands import check_train_flags, device_flags
from dreamer.sweep.grid import (
    GRID_KEYS,
    SweepError,
    check_tracks,
    expand,
    load_sweep_file,
    parse_axis,
    resolve,
)
from dreamer.sweep.store import is_finished, read_sweep, write_sweep


def build_parser() -> argparse.ArgumentParser:
    """The command line of `python -m dreamer.sweep`."""
    p = argparse.ArgumentParser(
        prog="python -m dreamer.sweep",
        description=__doc__.split("\n\n")[0],
        epilog=__doc__.split("\n\n", 1)[1],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    g = p.add_argument_group("grid (defaults: --study's, else the ones shown)")
    g.add_argument("--study", choices=sorted(STUDIES), default=None, help="a study's grid")
    g.add_argument("--file", type=Path, default=None, help="TOML sweep file (flags override it)")
    g.add_argument("--agents", default=None, help=f"comma-separated, of {', '.join(AGENTS)}")
    g.add_argument("--seeds", default=None, help=f"e.g. 0-4 or 0,2,7 (default {defaults.SEEDS})")
    g.add_argument("--tracks", default=None, help="training tracks, comma-separated (training)")
    g.add_argument("--scenarios", default=None, help="training scenarios (single)")
    g.add_argument(
        "--axis", action="append", default=[], metavar="FLAG=V1,V2",
        help="sweep a dreamer.train flag, e.g. horizon=10,15 (repeatable)",
    )  # fmt: skip
    g.add_argument(
        "--steps", type=int, default=None, help=f"physics steps per trial ({PAPER_TRAIN_STEPS})"
    )
    g.add_argument("--preset", default=None, help=f"dreamer.train preset ({defaults.PRESET})")
    g.add_argument(
        "--train-args",
        default=None,
        help='fixed dreamer.train flags: "--num-envs 8" (one flag: --train-args=--compile)',
    )
    g.add_argument(
        "--episodes", type=int, default=None, help=f"evaluation episodes ({defaults.EPISODES})"
    )
    g.add_argument(
        "--max-episode-steps",
        type=int,
        default=None,
        help=f"evaluation ({EVAL_EPISODE_STEPS})",
    )
    g.add_argument("--eval-tracks", default=None, help="(study's, else the training tracks)")
    g.add_argument("--eval-scenario", default=None, help="(study's, else the first scenario)")
    g.add_argument(
        "--eval-seed", type=int, default=None, help=f"evaluation seed ({defaults.EVAL_SEED})"
    )
    g.add_argument("--drivers", default=None, help="driver baselines, comma-separated, or none")
    r = p.add_argument_group("running")
    r.add_argument("--dir", type=Path, default=None, help="sweep directory (runs/sweep-<time>)")
    r.add_argument("--resume", type=Path, default=None, metavar="DIR", help="continue DIR")
    r.add_argument("--address", default=None, help="an existing Ray cluster (default: local)")
    r.add_argument("--cpus-per-trial", type=float, default=1.0, help="CPUs (= torch threads)")
    r.add_argument("--gpus-per-trial", type=float, default=0.0, help="GPU share, 0.25: 4 per GPU")
    r.add_argument("--max-retries", type=int, default=3, help="retries of a trial that died")
    r.add_argument("--refresh", type=float, default=5.0, help="seconds between table redraws")
    return p


def settings_from_args(args: argparse.Namespace) -> dict[str, Any]:
    """Raw settings: the sweep file's, then the flags given on the command line."""
    raw = load_sweep_file(args.file) if args.file else {}
    for key in GRID_KEYS:
        value = getattr(args, key, None)
        if key != "axes" and value is not None:
            raw[key] = value
    axes = dict(raw.get("axes", {}))
    for text in args.axis:
        name, values = parse_axis(text)
        axes[name] = values
    raw["axes"] = axes
    return raw


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point; returns the exit status (1: a trial failed)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        if args.max_retries < 0 or args.cpus_per_trial <= 0 or args.gpus_per_trial < 0:
            raise SweepError(
                "--max-retries and --gpus-per-trial must be >= 0, --cpus-per-trial > 0"
            )
        if args.refresh <= 0:
            raise SweepError(f"--refresh must be > 0, got {args.refresh}")
        if args.resume is not None:
            given = [k for k in GRID_KEYS if getattr(args, k, None) is not None]
            if given or args.axis or args.file or args.dir:
                flags = ["--" + k.replace("_", "-") for k in given] + ["--axis"] * bool(args.axis)
                flags += ["--file"] * bool(args.file) + ["--dir"] * bool(args.dir)
                raise SweepError(f"--resume takes the grid from sweep.json; drop {flags}")
            sweep_dir = args.resume.resolve()
            sweep, trials = read_sweep(sweep_dir)
        else:
            sweep = resolve(settings_from_args(args))
            trials = expand(sweep)
            sweep_dir = args.dir or Path("runs") / f"sweep-{time.strftime('%Y%m%d-%H%M%S')}"
            sweep_dir = sweep_dir.resolve()
            if (sweep_dir / "sweep.json").exists():
                raise SweepError(f"{sweep_dir} already holds a sweep: use --resume {sweep_dir}")
            check_tracks(sweep)
        device = device_flags(args.gpus_per_trial, args.cpus_per_trial)
        check_train_flags(sweep, trials, device)
        todo = [t for t in trials if not is_finished(sweep_dir, sweep, t)]
        with_drivers = bool(sweep.drivers) and not (sweep_dir / "drivers.json").exists()
        ray = cluster.import_ray() if todo or with_drivers else None
        if args.resume is None:
            write_sweep(sweep_dir, sweep, trials)
    except SweepError as err:
        parser.error(str(err))
    print(f"sweep {sweep_dir}: {len(trials)} trials, {len(trials) - len(todo)} finished")
    failed: list[str] = []
    if ray is None:
        print(f"all {len(trials)} trials finished: no trial to run; rebuilding the aggregate")
    else:
        try:
            started = cluster.start_ray(ray, args.address)
        except SweepError as err:
            parser.error(str(err))
        try:
            failed = cluster.run_sweep(ray, sweep_dir, sweep, trials, todo, with_drivers, args)
        except SweepError as err:
            parser.error(str(err))
        except KeyboardInterrupt:
            return 130
        finally:
            if started:
                ray.shutdown()
    finalize(sweep_dir, sweep, trials)
    if failed:
        print(f"{len(failed)} failed after {args.max_retries} retries: {', '.join(failed)}")
        print(f"fix the cause, then: python -m dreamer.sweep --resume {sweep_dir}")
        return 1
    return 0
