"""`python -m dreamer.analyze`: the seed paper's reconstruction table, latent map and learning
curves, from trained runs.

Examples (what each subcommand drives and measures: python/dreamer/README.md):

    python -m dreamer.analyze reconstruction --agent lidar=runs/lidar60 --agent mm=runs/mm \\
        --track training --points turns --out recon.json --markdown recon.md
    python -m dreamer.analyze latent-map --agent lidar=runs/lidar60 --out latent.png
    python -m dreamer.analyze latent-map --agent mm=runs/mm --driver waypoint-follower --out l.png
    python -m dreamer.analyze curves --run lidar='runs/lidar_s*' --run mm='runs/mm_s*' \\
        --out curves.png --json curves.json
    python -m dreamer.analyze curves runs/lidar_s0 runs/mm_s0 --out curves.png
    python -m dreamer.analyze recon-grid --agent mm=runs/mm --points turns --out grid.png
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from dreamer.analyze.curves import X_AXES, bin_curves, plot_curves, resolve_runs
from dreamer.analyze.inputs import AnalyzeError, load_track, parse_agent
from dreamer.analyze.latent_map import latent_map
from dreamer.analyze.points import parse_points
from dreamer.analyze.recon_grid import recon_grid
from dreamer.analyze.reconstruction import reconstruction, reconstruction_markdown
from dreamer.config import EVAL_EPISODE_STEPS
from dreamer.errors import user_error
from dreamer.fileio import atomic_write_text, check_output
from dreamer.harness import DRIVERS


def build_parser() -> argparse.ArgumentParser:
    """The command line of `python -m dreamer.analyze`."""
    p = argparse.ArgumentParser(
        prog="python -m dreamer.analyze",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=__doc__.split("\n\n", 1)[1],
    )
    sub = p.add_subparsers(dest="command", required=True)

    def lap_args(sp: argparse.ArgumentParser, many: bool) -> None:
        sp.add_argument(
            "--agent",
            action="append" if many else None,
            default=[] if many else None,
            required=not many,
            metavar="NAME=RUN",
            help="agent name and run directory (config.json + checkpoint.pt) or checkpoint",
        )
        sp.add_argument("--track", default="training", help="shipped track name or track file")
        sp.add_argument(
            "--driver",
            choices=DRIVERS,
            default=None,
            help="drive with this rule-based driver while the agent only filters",
        )
        sp.add_argument(
            "--max-steps",
            type=int,
            default=EVAL_EPISODE_STEPS,
            help="physics steps of the lap (40 s)",
        )
        sp.add_argument("--device", default="cpu", help="torch device")

    sp = sub.add_parser("reconstruction", help="Table I: SSIM / cosine at evaluation points")
    lap_args(sp, many=True)
    sp.add_argument("--points", default="turns", help="'turns' or fractions, e.g. 0.12,0.3")
    sp.add_argument("--window", type=int, default=5, help="agent steps averaged per point")
    sp.add_argument("--out", type=Path, help="JSON output")
    sp.add_argument("--markdown", type=Path, help="Markdown table output")

    sp = sub.add_parser("latent-map", help="t-SNE of the posterior states along one lap")
    lap_args(sp, many=False)
    sp.add_argument("--out", type=Path, required=True, help="PNG output")
    sp.add_argument("--perplexity", type=float, default=30.0, help="t-SNE perplexity")

    sp = sub.add_parser("curves", help="learning curves over seeds")
    sp.add_argument("runs", nargs="*", help="run directories, grouped by config.json 'agent'")
    sp.add_argument("--run", action="append", default=[], metavar="LABEL=GLOB", help="a variant")
    sp.add_argument("--out", type=Path, required=True, help="PNG output")
    sp.add_argument("--metric", default="progress", help="field of the rows to plot")
    sp.add_argument(
        "--kind",
        default="episode",
        choices=("episode", "eval", "select"),
        help="row kind: training episodes (exploring), evaluation episodes on eval_track, or "
        "the best-model selection's deterministic episodes on the training scenario",
    )
    sp.add_argument("--bins", type=int, default=50, help="bins of the horizontal axis")
    sp.add_argument(
        "--x",
        default="steps",
        choices=tuple(X_AXES),
        help="horizontal axis: physics steps, or the minutes the run trained (time_s, summed "
        "over resumes)",
    )
    sp.add_argument("--json", type=Path, help="write the binned curves here")

    sp = sub.add_parser("recon-grid", help="truth vs reconstruction at evaluation points")
    lap_args(sp, many=False)
    sp.add_argument("--points", default="turns", help="'turns' or fractions, e.g. 0.12,0.3")
    sp.add_argument("--out", type=Path, required=True, help="PNG output")
    return p


def main(argv: list[str] | None = None) -> dict[str, Any]:
    """Run one subcommand; user errors exit with status 2 and the message."""
    parser = build_parser()
    args = parser.parse_args(argv)
    curves, agents, track = None, [], None
    try:
        for flag, what in (("out", "output"), ("markdown", "Markdown table"), ("json", "curves")):
            if getattr(args, flag, None) is not None:
                try:
                    check_output(getattr(args, flag), what)
                except OSError as err:
                    raise AnalyzeError(f"--{flag}: {err}") from None
        if getattr(args, "max_steps", 1) < 1:
            raise AnalyzeError(f"--max-steps must be >= 1, got {args.max_steps}")
        if args.command == "curves":
            variants = resolve_runs(args.run, args.runs)
            curves = bin_curves(variants, args.metric, args.kind, args.bins, args.x)
        else:
            agents = [
                parse_agent(a)
                for a in (args.agent if args.command == "reconstruction" else [args.agent])
            ]
            if not agents:
                raise AnalyzeError("reconstruction needs at least one --agent NAME=RUN")
            track = load_track(args.track)
            if hasattr(args, "points"):
                parse_points(args.points, track)  # fail early, before any lap is driven
            if getattr(args, "window", 1) < 1:
                raise AnalyzeError(f"--window must be >= 1, got {args.window}")
    except AnalyzeError as err:
        parser.error(str(err))

    try:
        return _run(args, curves, agents, track)
    except Exception as err:
        if (message := user_error(err)) is None:
            raise
        parser.error(message)


def _run(
    args: argparse.Namespace, curves: dict[str, Any] | None, agents: list, track: Any
) -> dict[str, Any]:
    """The subcommand's work on its checked inputs (the binned curves, or the agents and the
    track)."""
    import torch

    torch.set_num_threads(1)
    if args.command == "curves":
        plot_curves(curves, args.out)
        if args.json:
            atomic_write_text(args.json, json.dumps(curves, indent=2) + "\n", "curves")
        for label, v in curves["variants"].items():
            last = next((m for m in reversed(v["mean"]) if m is not None), None)
            print(f"{label}: {len(v['runs'])} run(s), last binned mean {args.metric} {last}")
        print(f"wrote {args.out}")
        return curves
    if args.command == "reconstruction":
        result = reconstruction(
            agents, track, args.points, args.window, args.driver, args.max_steps, args.device
        )
        table = reconstruction_markdown(result)
        print(table, end="")
        if args.out:
            atomic_write_text(args.out, json.dumps(result, indent=2) + "\n", "output")
        if args.markdown:
            atomic_write_text(args.markdown, table, "Markdown table")
        return result
    name, run = agents[0]
    if args.command == "latent-map":
        info = latent_map(
            name, run, args.out, track, args.perplexity, args.driver, args.max_steps, args.device
        )
    else:
        info = recon_grid(
            name, run, args.out, track, args.points, args.driver, args.max_steps, args.device
        )
    print(f"wrote {args.out}: {info}")
    return info
