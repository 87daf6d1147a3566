"""`python -m dreamer.experiments`: the seed paper's two studies, one command each.

    python -m dreamer.experiments single-agent --seeds 0-4          # train + zero-shot tables
    python -m dreamer.experiments multi-agent --seeds 0-4           # train + head-to-head table
    python -m dreamer.experiments single-agent --dry-run            # print the commands only

single-agent: every variant trained on the `training` track (no obstacles), evaluated zero-shot
on the other shipped tracks (and the rule-based drivers as baselines). multi-agent: the
variants of the paper's Table II trained among 5 static obstacles on the `head_to_head` track,
evaluated in one-lap races against a waypoint follower starting 3 m ahead.

Each (variant, seed) trains with `python -m dreamer.train` in `ROOT/<variant>_s<seed>` (a run
that has already reached `--steps` is skipped; an unfinished one is resumed from its checkpoint
and replay), seed by seed. Then every run's best model (`best.pt`, selected during training by
the mean progress of deterministic episodes on the training track and scenario, never on an
evaluation track or race; `--checkpoint last` takes the final checkpoint instead; with
`--budgets`, the models each run kept at those steps, `--keep-every`) and the drivers are
evaluated with `dreamer.evaluate` (30 episodes each), the learning curves over seeds are
drawn with `dreamer.analyze curves`, and ROOT gets the evaluations, `results.md` and the
curves (`curves.png`: training episodes; `curves_select.png`, `curves_select_minutes.png`: the
selection's deterministic episodes against steps and minutes). Single-agent: `evaluation.json`
and `results.md` with one row per run and each variant's mean over seeds with its 95%
bootstrap interval over seeds. Multi-agent (head-to-head): each race drawn from the
evaluation seed (the same 30 races for every run and driver; `--race-start grid` races the one
fixed grid race instead), at each of the study's opponent speeds (`--opponent-speeds`,
3.4,4.0,4.5 m/s), into `ROOT/eval/<budget>/opp_<speed>.json`, plus each model alone on the
other tracks (`zero_shot.json`); `results.md` has per budget Table II with intervals over seeds
(dreamer/report.py), the permutation tests between variants, what the races did (solo laps,
gaps, following, passes), every run with Wilson intervals, where the collisions happen, and
the pace curves (`pace_<budget>.png`). `--train-only` trains and stops (a study run over
several sessions), `--skip-train` only evaluates.
`--jobs N` trains N trials at once, each in its own process with its output in
`ROOT/<variant>_s<seed>.log` (on 2 cores, two runs at one torch thread each collect more per
hour than one run after another; docs/learner_performance.md) and without the overlapped
backward thread (`--no-overlap`, unless `--train-args` sets it); `dreamer.sweep` runs the
same grid across machines. The studies themselves are defined in `dreamer/study.py`.

Compute, honestly (2M physics steps per run, the paper's budget): racing_dreamer reported about
48 h per run on a V100, so the single-agent study (6 variants x 5 seeds = 30 runs) is ~60
GPU-days and the multi-agent study (4 x 5 = 20 runs) ~40 GPU-days at the paper's model size.
On a 2-core CPU with `--preset cpu`, a LiDAR agent collects ~160k steps per hour (its 60-minute
run reached 90% of a pure-pursuit driver's progress on the training track), camera agents a
third to half of that: a 2M-step CPU run is half a day (LiDAR) to two days (camera); one CPU
hour buys one LiDAR seed at `--steps 160000`.
"""

from __future__ import annotations

import argparse
import json
import shlex
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from dreamer.config import EVAL_EPISODE_STEPS, PAPER_TRAIN_STEPS
from dreamer.evaluate import CHECKPOINTS
from dreamer.fileio import atomic_write_text, check_folder, check_output, reading, regular_file
from dreamer.study import (
    EPISODES,
    EVAL_SEED,
    PRESET,
    SEEDS,
    STUDIES,
    Study,
    Trial,
    check_train_args,
    evaluate_command,
    parse_agents,
    parse_seeds,
    train_command,
)
from racesim._cli import prog


def trial_steps(logdir: Path) -> int:
    """Physics steps a run has reached (its checkpoint's step counter), 0 if none.

    Raises UnreadableFileError naming a damaged checkpoint.
    """
    ckpt = logdir / "checkpoint.pt"
    if not ckpt.exists():
        return 0
    import torch

    with reading(ckpt, "checkpoint"):
        state = torch.load(regular_file(ckpt, "checkpoint"), map_location="cpu", weights_only=True)
        return int(state["step"])


OUTPUTS = {
    "evaluation.json": "evaluation JSON",
    "results.md": "results Markdown",
    "curves.png": "learning curves",
    "curves_select.png": "selection curves",
    "curves_select_minutes.png": "selection curves against minutes",
}
"""The study's own files in ROOT, by name, and what each holds."""


def check_outputs(
    root: Path, agents: tuple[str, ...], seeds: list[int], jobs: int, train_only: bool
) -> None:
    """Check, before any trial starts, that ROOT can hold the study: a folder (or a path one
    can be made at), each trial's folder and log a folder and a file if they exist, the study's
    own files writable. Raises OSError naming the path."""
    check_folder(root, "study folder")
    for agent in agents:
        for seed in seeds:
            logdir = root / f"{agent}_s{seed}"
            if logdir.exists() and not logdir.is_dir():
                raise NotADirectoryError(f"trial folder {logdir} is a file, not a directory")
            if jobs > 1:
                check_output(root / f"{agent}_s{seed}.log", "trial log")
    if not train_only:
        for name, what in OUTPUTS.items():
            check_output(root / name, what)


def aggregate(results: dict[str, Any], trials: list[Trial]) -> dict[str, dict[str, Any]]:
    """Per variant and track: the mean over seeds of every figure, its 95% bootstrap interval
    over seeds and the per-seed values (the seed is the sampling unit; dreamer/stats.py). No
    seed is singled out by its results."""
    from dreamer.stats import bootstrap_interval

    summary: dict[str, dict[str, Any]] = {}
    agents = results["agents"]
    for variant in dict.fromkeys(t.agent for t in trials):
        names = [t.name for t in trials if t.agent == variant and t.name in agents]
        per_track = {}
        for track in results["settings"]["tracks"]:
            rows = [agents[n]["tracks"][track] for n in names]
            # every figure any seed has (a seed without a lap has lap times of None: the
            # others' still count)
            keys = [
                k
                for k in dict.fromkeys(k for r in rows for k in r)
                if k != "episodes" and any(isinstance(r.get(k), int | float) for r in rows)
            ]
            mean, ci, values = {}, {}, {}
            for k in keys:
                vals = [float(r[k]) for r in rows if r.get(k) is not None]
                values[k] = vals
                mean[k] = float(np.mean(vals)) if vals else None
                ci[k] = list(bootstrap_interval(vals)) if vals else None
            per_track[track] = {
                "seeds": len(names),
                "runs": names,
                "mean": mean,
                "ci": ci,
                "values": values,
            }
        summary[variant] = per_track
    return summary


def results_markdown(results: dict[str, Any], summary: dict[str, Any], race: bool) -> str:
    """The study's tables: every run and driver, then each variant's mean over seeds with its
    95% bootstrap interval over seeds."""
    from dreamer.evaluate import markdown
    from dreamer.metrics import HEAD_TO_HEAD_COLUMNS, SINGLE_COLUMNS, markdown_table

    columns = [c for c in (HEAD_TO_HEAD_COLUMNS if race else SINGLE_COLUMNS) if "_ci_" not in c[0]]
    parts = [markdown(results)]
    for track in results["settings"]["tracks"]:
        rows = {}
        for variant, per_track in summary.items():
            entry = per_track[track]
            n = entry["seeds"]
            rows[f"{variant} (mean of {n} seed{'s' if n != 1 else ''})"] = entry["mean"]
            if n > 1:  # a bootstrap over one seed is that seed: no interval
                rows[f"{variant} (95% CI over seeds)"] = entry["ci"]
        parts.append(f"### Variants over seeds: {track}\n")
        parts.append(markdown_table(rows, columns))
    return "\n".join(parts)


def collision_sites(results: dict[str, Any], start_laps: float = 0.1) -> str:
    """Where the collided episodes ended, per run and track: the progress (laps from the start)
    at the collision, median / min / max, how many were within `start_laps` of the start (in a
    race: behind the opponent at the grid), and what they touched (a wall, the other car, an
    obstacle; "n/a" in records written before the env reported it). From the per-episode
    records ("runs")."""
    lines = [
        "| agent | track | episodes | collisions | at (laps): median | min | max | "
        f"within {start_laps:g} lap of the start | touched |",
        "|---|---|---:|---:|---:|---:|---:|---:|---|",
    ]
    for name, agent in results["agents"].items():
        for track, row in agent["tracks"].items():
            runs = row["runs"]
            crashed = [r for r in runs if r["collided"]]
            at = np.array([r["progress_laps"] for r in crashed], float)
            if at.size == 0:
                cells = ["0", "n/a", "n/a", "n/a", "n/a", "n/a"]
            else:
                cells = [str(at.size), f"{np.median(at):.2f}", f"{at.min():.2f}",
                         f"{at.max():.2f}", str(int((at < start_laps).sum())),
                         _touched(crashed)]  # fmt: skip
            lines.append(f"| {name} | {track} | {len(runs)} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _touched(crashed: list[dict[str, Any]]) -> str:
    """How many of the collided episodes touched each thing, e.g. "wall 3, car 1"."""
    from dreamer.harness import CONTACTS

    if any("collided_with" not in r for r in crashed):
        return "n/a"
    counts = [(c, sum(c in r["collided_with"] for r in crashed)) for c in CONTACTS]
    return ", ".join(f"{c} {k}" for c, k in counts if k) or "n/a"


def _run(cmd: list, dry_run: bool) -> None:
    print("$ " + " ".join(str(c) for c in cmd), flush=True)
    if not dry_run:
        subprocess.run([str(c) for c in cmd], check=True)


def _analyze(args: list) -> None:
    """`python -m dreamer.analyze ARGS`, run in this process (one matplotlib import for every
    figure of the study), printed as `_run` prints its commands."""
    from dreamer.analyze.cli import main as analyze

    print("$ " + " ".join(str(c) for c in [sys.executable, "-m", "dreamer.analyze", *args]))
    analyze([str(a) for a in args])


def _run_parallel(jobs: list[tuple[list, Path | None]], width: int, dry_run: bool) -> None:
    """Run the commands, at most `width` at a time, each one's output into its log file (None:
    to the terminal).

    Every command runs to its end even when another fails; then a failure raises
    CalledProcessError naming the first failed command and its log. SIGTERM or Ctrl-C stops
    the study cleanly: no trial is started any more, each running one gets one SIGTERM (it
    writes its checkpoint and exits), and when all have, SystemExit(143) with a line saying how
    to go on. The trials run in sessions of their own, so a terminal's Ctrl-C reaches them only
    through this (a second SIGINT in the middle of a checkpoint could cut it short).
    """
    pending = list(jobs)
    running: list[tuple[subprocess.Popen, list, Path | None, Any]] = []
    failed: list[tuple[int, list, Path | None]] = []
    stopping: list[str] = []

    def stop(signum, _frame) -> None:
        if not stopping:
            stopping.append(signal.Signals(signum).name)
            for proc, *_ in running:
                proc.send_signal(signal.SIGTERM)

    handlers = {}
    if threading.current_thread() is threading.main_thread() and not dry_run:
        handlers = {sig: signal.signal(sig, stop) for sig in (signal.SIGTERM, signal.SIGINT)}
    try:
        while (pending and not stopping) or running:
            while pending and not stopping and len(running) < width:
                cmd, log = pending.pop(0)
                print(
                    f"$ {' '.join(str(c) for c in cmd)}" + (f" > {log}" if log else ""), flush=True
                )
                if dry_run:
                    continue
                fh = None
                if log is not None:
                    log.parent.mkdir(parents=True, exist_ok=True)
                    fh = open(log, "a")  # appended: a resumed trial keeps its earlier output
                proc = subprocess.Popen(
                    [str(c) for c in cmd],
                    stdout=fh,
                    stderr=subprocess.STDOUT if fh else None,
                    start_new_session=True,
                )
                running.append((proc, cmd, log, fh))
            if not running:
                continue
            time.sleep(0.5)
            for item in list(running):
                proc, cmd, log, fh = item
                if proc.poll() is None:
                    continue
                if fh is not None:
                    fh.close()
                running.remove(item)
                print(f"# exit {proc.returncode}: {log or ' '.join(map(str, cmd[:3]))}", flush=True)
                if proc.returncode != 0 and not stopping:
                    failed.append((proc.returncode, cmd, log))
    finally:
        for sig, previous in handlers.items():
            signal.signal(sig, previous)
    if stopping:
        print(
            f"# {stopping[0]}: stopped; every started trial wrote its checkpoint, "
            f"{len(pending)} not started; the same command resumes",
            file=sys.stderr,
            flush=True,
        )
        raise SystemExit(143)
    if failed:
        code, cmd, log = failed[0]
        where = f"see {log}" if log else "its output is above"
        print(f"# {len(failed)} trial(s) failed; first: {where}", file=sys.stderr, flush=True)
        raise subprocess.CalledProcessError(code, [str(c) for c in cmd])


def build_parser() -> argparse.ArgumentParser:
    """The command line of `python -m dreamer.experiments`."""
    p = argparse.ArgumentParser(
        prog=prog("dreamer.experiments", "dreamer-experiments"),
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("study", choices=sorted(STUDIES))
    p.add_argument("--agents", default=None, help="comma-separated variants (default: study's)")
    p.add_argument("--seeds", default=SEEDS, help="e.g. 0-4 or 0,2,7")
    p.add_argument("--steps", type=int, default=PAPER_TRAIN_STEPS, help="physics steps per run")
    p.add_argument("--preset", default=PRESET, help="dreamer.train preset (auto: GPU or CPU)")
    p.add_argument("--root", type=Path, default=None, help="directory (default runs/<study>)")
    p.add_argument("--episodes", type=int, default=EPISODES, help="evaluation episodes")
    p.add_argument(
        "--max-episode-steps", type=int, default=EVAL_EPISODE_STEPS, help="evaluation, physics"
    )
    p.add_argument("--eval-seed", type=int, default=EVAL_SEED)
    p.add_argument(
        "--checkpoint",
        default="best",
        choices=CHECKPOINTS,
        help="which model of each run is evaluated: best (best.pt, chosen during training by "
        "the mean progress of deterministic episodes on the training track and scenario) or "
        "last (checkpoint.pt)",
    )
    p.add_argument(
        "--jobs",
        type=int,
        default=1,
        help="trials trained at once, each a process logging to ROOT/<trial>.log (1: one "
        "after another, output to the terminal)",
    )
    p.add_argument(
        "--keep-every",
        type=int,
        default=0,
        help="physics steps between the models each run keeps (dreamer.train --keep-every: "
        "kept/checkpoint_<step>.pt and kept/best_<step>.pt; 0: none)",
    )
    p.add_argument(
        "--budgets",
        default=None,
        help="evaluate each run's models kept at these physics-step budgets (e.g. "
        "50000,100000,150000,200000; trained with --keep-every), each into ROOT/eval/<budget>/ "
        "with its own tables in results.md (default: the final models into ROOT/evaluation.json)",
    )
    p.add_argument(
        "--opponent-speeds",
        default=None,
        help="head-to-head: race at each of these opponent cruise speeds, m/s (default: the "
        "study's, multi-agent: 3.4,4.0,4.5; 3.4 is the waypoint follower's own pace); the "
        "first one is the table's",
    )
    p.add_argument(
        "--race-start",
        default=None,
        choices=("drawn", "grid"),
        help="head-to-head: drawn races (the default: each its own start, gap, offsets, "
        "opponent pace and decision phase, the same for every run) or the one fixed grid race",
    )
    p.add_argument("--skip-train", action="store_true", help="only evaluate existing runs")
    p.add_argument(
        "--train-only",
        action="store_true",
        help="train (or resume) the trials and stop: no evaluation, curves or tables",
    )
    p.add_argument("--dry-run", action="store_true", help="print the commands, run nothing")
    p.add_argument(
        "--train-args",
        default="",
        help='more dreamer.train flags, e.g. "--num-envs 8"; checked by dreamer.train\'s own '
        "parser before any trial starts; the study's own options (--agent, --seed, --logdir, "
        "--steps, --track, --scenario, --preset) are refused",
    )
    return p


def main(argv: list[str] | None = None) -> dict[str, Any] | None:
    """Command-line entry point; returns the aggregated results (None in a dry run)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    study = STUDIES[args.study]
    try:
        try:
            extra = shlex.split(args.train_args)
        except ValueError as err:
            raise ValueError(f"--train-args {args.train_args!r}: {err}") from None
        agents = parse_agents(args.agents, study)
        seeds = parse_seeds(args.seeds)
        for flag, value in (
            ("--steps", args.steps),
            ("--episodes", args.episodes),
            ("--max-episode-steps", args.max_episode_steps),
            ("--jobs", args.jobs),
        ):
            if value < 1:
                raise ValueError(f"{flag} must be >= 1, got {value}")
        if args.keep_every < 0:
            raise ValueError(f"--keep-every must be >= 0, got {args.keep_every}")
        if args.eval_seed < 0:
            raise ValueError(f"--eval-seed must be >= 0, got {args.eval_seed}")
        if args.train_only and args.skip_train:
            raise ValueError("--train-only and --skip-train exclude each other")
        budgets = parse_numbers(args.budgets, "--budgets", int) if args.budgets else [None]
        if args.budgets and args.keep_every and any(b % args.keep_every for b in budgets):
            raise ValueError(f"--budgets {args.budgets} must be multiples of --keep-every")
        speeds = (
            parse_numbers(args.opponent_speeds, "--opponent-speeds", float)
            if args.opponent_speeds
            else list(study.opponent_speeds)
        )
        if speeds and study.eval_scenario != "head_to_head":
            raise ValueError(f"--opponent-speeds: the {args.study} study has no opponent")
        if not args.skip_train:
            check_train_args(extra, study, agents, args.preset)
        root = args.root or Path("runs") / args.study
        check_outputs(root, agents, seeds, args.jobs, args.train_only)
    except (ValueError, OSError) as err:
        parser.error(str(err))
    if args.keep_every:
        extra += ["--keep-every", str(args.keep_every)]
    if args.jobs > 1 and not {"--overlap", "--no-overlap"} & set(extra):
        # Processes already fill the cores: a second thread per run only contends (two runs at
        # once collect 0.84-0.94x with it; docs/learner_performance.md).
        extra.append("--no-overlap")
    trials = [Trial(a, s, root / f"{a}_s{s}") for a in agents for s in seeds]
    if not args.skip_train:
        todo = []
        # seed by seed (every variant's seed 0 first), so a study stopped early is balanced
        for t in sorted(trials, key=lambda t: (seeds.index(t.seed), agents.index(t.agent))):
            try:
                done = 0 if args.dry_run else trial_steps(t.logdir)
            except ValueError as err:
                parser.error(str(err))
            if done >= args.steps:
                print(f"# {t.name}: finished ({done} steps), skipped", flush=True)
                continue
            todo.append((train_command(study, t, args.steps, args.preset, extra), t))
        # one trial at a time: its output to the terminal; several: each to ROOT/<trial>.log
        logs = [(cmd, root / f"{t.name}.log" if args.jobs > 1 else None) for cmd, t in todo]
        _run_parallel(logs, args.jobs, args.dry_run)
    if args.train_only:
        return None
    if args.race_start and study.eval_scenario != "head_to_head":
        parser.error(f"--race-start: the {args.study} study has no race")
    common = (args.episodes, args.max_episode_steps, args.eval_seed, args.checkpoint)
    start = {"start": args.race_start}
    if args.dry_run:
        for budget in budgets:
            for v in speeds or [None]:
                out = evaluation_path(root, budget, v, speeds)
                _run(evaluate_command(study, trials, out, *common, budget, v, **start), True)
        return None
    # training episodes (with exploration noise), then the selection's deterministic episodes,
    # against physics steps and against the minutes each run trained
    for kind, x, png in (
        ("episode", "steps", "curves.png"),
        ("select", "steps", "curves_select.png"),
        ("select", "minutes", "curves_select_minutes.png"),
    ):
        curves_cmd = ["curves", "--kind", kind, "--x", x, "--out", root / png]
        for a in agents:
            curves_cmd += ["--run", f"{a}={root}/{a}_s*"]
        _analyze(curves_cmd)
    if study.eval_scenario != "head_to_head":
        out = evaluation_path(root, budgets[-1], None, speeds)
        _run(evaluate_command(study, trials, out, *common, budgets[-1]), False)
        results = json.loads(out.read_text())
        summary = aggregate(results, trials)
        text = results_markdown(results, summary, False)
        text += "\n### Where the collisions happen\n\n" + collision_sites(results)
        atomic_write_text(root / "results.md", text, OUTPUTS["results.md"])
        print(text)
        return summary
    return race_study(study, trials, root, budgets, speeds, common, args.race_start)


def evaluation_path(root: Path, budget: int | None, speed: float | None, speeds: list) -> Path:
    """Where one evaluation goes: ROOT/evaluation.json for the final models at the one (or the
    driver's own) opponent speed, else ROOT/eval/<budget or final>/opp_<speed>.json."""
    if budget is None and len(speeds) <= 1:
        return root / "evaluation.json"
    folder = root / "eval" / (str(budget) if budget is not None else "final")
    return folder / (f"opp_{speed:g}.json" if speed is not None else "evaluation.json")


def race_study(
    study: Study,
    trials: list[Trial],
    root: Path,
    budgets: list,
    speeds: list,
    common: tuple,
    start: str | None = None,
) -> dict[str, Any]:
    """Evaluate every budget at every opponent speed (and zero-shot), then write results.md:
    per budget Table II at the first speed with intervals over seeds and the tests between
    variants, what the races did, every run, where the collisions happen, the pace curves."""
    from dreamer import report

    variants = {
        a: [t.name for t in trials if t.agent == a] for a in dict.fromkeys(t.agent for t in trials)
    }
    track = study.eval_tracks[0]
    parts = [f"# {study.eval_scenario} study: {len(trials)} runs\n"]
    summary: dict[str, Any] = {}
    for budget in budgets:
        by_speed = {}
        for v in speeds or [None]:
            out = evaluation_path(root, budget, v, speeds)
            out.parent.mkdir(parents=True, exist_ok=True)
            _run(evaluate_command(study, trials, out, *common, budget, v, start=start), False)
            by_speed[v] = json.loads(out.read_text())
        label = f"{budget:,} steps" if budget is not None else "the final models"
        first = by_speed[(speeds or [None])[0]]
        rows = report.variant_rows(first, variants, track)
        summary[str(budget)] = rows
        pace = f" against the opponent at {speeds[0]:g} m/s" if speeds else ""
        parts += [
            f"## {label}{pace}\n",
            "Table II: each rate over a run's races, then mean [95% bootstrap interval] over "
            "seeds, IQM from 5 seeds, (the per-seed values):\n",
            report.variant_table(rows),
            "Between variants, race wins (exact permutation test over seeds; Holm's adjustment "
            "over the table's pairs):\n",
            report.pvalue_table(rows, "race_wins_pct"),
            "Collisions:\n",
            report.pvalue_table(rows, "collisions_pct"),
            "What the races did (mean over seeds, per-seed values):\n",
            report.diagnostics_table(first, variants, track),
            "Every run (Wilson 95% intervals over its races):\n",
            _evaluate_markdown(first),
            "Where the collisions happen:\n",
            collision_sites(first),
        ]
        if len(by_speed) > 1:
            tag = budget if budget is not None else "final"
            png = root / f"pace_{tag}.png"
            report.pace_curves(by_speed, variants, track, study.drivers, png)
            parts.append(f"Against the opponent's pace: ![pace]({png.name})\n")
            for key, name in report.RATES[:2]:
                parts.append(f"{name} by opponent speed:\n")
                parts.append(_pace_table(by_speed, variants, track, key, study.drivers))
        if study.zero_shot_tracks:
            out = evaluation_path(root, budget, None, [None, None]).with_name("zero_shot.json")
            _run(evaluate_command(study, trials, out, *common, budget, zero_shot=True), False)
            zero = json.loads(out.read_text())
            parts.append("Zero-shot, alone on the other tracks (grid start):\n")
            parts.append(results_markdown(zero, aggregate(zero, trials), False))
    text = "\n".join(parts)
    atomic_write_text(root / "results.md", text, OUTPUTS["results.md"])
    print(text)
    return summary


def _evaluate_markdown(results: dict[str, Any]) -> str:
    from dreamer.evaluate import markdown

    return markdown(results)


def _pace_table(by_speed, variants, track, key, drivers) -> str:
    """Markdown: per variant (and driver) the mean over seeds of `key` at each opponent speed."""
    from dreamer import report

    speeds = list(by_speed)
    lines = [
        "| | " + " | ".join(f"{v:g} m/s" for v in speeds) + " |",
        "|---|" + "---:|" * len(speeds),
    ]
    for v, runs in variants.items():
        cells = []
        for sp in speeds:
            st = report.over_seeds(report.seed_values(by_speed[sp], runs, track, key))
            cells.append(report.mean_interval(st, digits=0))
        lines.append(f"| {v} | " + " | ".join(cells) + " |")
    for d in drivers:
        vals = [by_speed[sp]["agents"][d]["tracks"][track][key] for sp in speeds]
        lines.append(
            f"| {d} | " + " | ".join("n/a" if x is None else f"{x:.1f}" for x in vals) + " |"
        )
    return "\n".join(lines) + "\n"


def parse_numbers(text: str, flag: str, kind: type) -> list:
    """`50000,100000` -> [50000, 100000] (each > 0, of `kind`); an error names the flag."""
    try:
        values = [kind(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ValueError(f"{flag} {text!r} must be comma-separated numbers") from None
    if not values or any(not (v > 0) or v != v for v in values):
        raise ValueError(f"{flag} {text!r} must name at least one value, all > 0")
    return values


def cli() -> None:
    """The `dreamer-experiments` script (pyproject.toml): main without its return value."""
    main(sys.argv[1:])


if __name__ == "__main__":
    main(sys.argv[1:])
