"""`python -m dreamer.evaluate`: the seed paper's evaluation of trained agents and rule-based
drivers, zero-shot on any tracks and head-to-head against the waypoint follower.

    # single-agent, zero-shot on the tracks it was not trained on (30 episodes of 40 s each)
    python -m dreamer.evaluate --agent lidar=runs/lidar60 --policy follow-the-gap \\
        --track oval_chicane --track technical --out zero_shot.json

    # head-to-head (Table II): one-lap races against a waypoint follower 3 m ahead
    python -m dreamer.evaluate --scenario head_to_head --agent multimodal=runs/mm \\
        --policy waypoint-follower --policy follow-the-gap --out h2h.json --markdown h2h.md

    # robustness: a multimodal agent with its camera blanked, and a video of one episode
    python -m dreamer.evaluate --agent mm=runs/mm --sensor-dropout camera --video mm.mp4

Every agent (`--agent NAME=RUN_DIR_OR_CHECKPOINT`) and driver (`--policy NAME`) plays the same
episodes: same track, scenario, seeds and starts (grid by default). Results go to stdout as
Markdown tables, to `--out` as JSON (`{"agents": {NAME: {...}}}`, null where a figure does not
apply; each agent's entry pools all tracks and holds one entry per track under "tracks") and to
`--markdown`.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path
from typing import Any

from dreamer.errors import user_error
from dreamer.fileio import atomic_write_text, check_output
from racesim._cli import prog

CHECKPOINTS = ("best", "last")
"""Which model of a run `--checkpoint` picks: best.pt or checkpoint.pt."""


def build_parser() -> argparse.ArgumentParser:
    """The command line of `python -m dreamer.evaluate`."""
    from dreamer.config import ENV_DEFAULTS, EVAL_EPISODE_STEPS
    from dreamer.harness import DRIVERS
    from racesim import EVALUATION_STARTS, PRESETS, SCENARIOS, STARTS, VEHICLE_MODELS

    p = argparse.ArgumentParser(
        prog=prog("dreamer.evaluate", "dreamer-evaluate"),
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument(
        "--run",
        "--agent",
        dest="agent",
        action="append",
        default=[],
        metavar="NAME=PATH",
        help="a trained agent to evaluate, named NAME in the tables: its run directory "
        "(config.json + best.pt / checkpoint.pt) or a checkpoint file (--agent is the same "
        "flag; in dreamer.train --agent names a variant)",
    )
    p.add_argument(
        "--checkpoint",
        default="best",
        choices=CHECKPOINTS,
        help="which model of a run directory: best (best.pt, the best selection evaluation's "
        "by mean progress; checkpoint.pt with a warning when the run has none yet) or last "
        "(checkpoint.pt)",
    )
    p.add_argument(
        "--policy",
        action="append",
        default=[],
        choices=DRIVERS,
        help="a rule-based driver to evaluate beside (or instead of) the agents",
    )
    p.add_argument(
        "--track",
        action="append",
        default=[],
        help="shipped track name or track file (.toml, F1TENTH centerline .csv, map .yaml); "
        "repeat for several (default: training, or head_to_head in that scenario)",
    )
    p.add_argument("--scenario", default=ENV_DEFAULTS["scenario"], choices=SCENARIOS)
    p.add_argument("--episodes", type=int, default=30)
    p.add_argument(
        "--max-episode-steps", type=int, default=EVAL_EPISODE_STEPS, help="physics steps (40 s)"
    )
    p.add_argument(
        "--start",
        default=None,
        choices=STARTS,
        help="where episodes start (default: the scenario's evaluation start, "
        f"{', '.join(f'{k}: {v}' for k, v in EVALUATION_STARTS.items())}); drawn: each race "
        "its own start, gap, offsets, opponent pace and decision phase, the same for every "
        "agent with the same --seed",
    )
    p.add_argument(
        "--race-laps",
        type=int,
        default=None,
        help="end an episode when the ego completes this many laps (default: 1 in "
        "head_to_head, 0 = play to the time limit otherwise)",
    )
    race = PRESETS["head_to_head"]  # the scenario's defaults, defined in the simulator
    p.add_argument(
        "--opponent",
        default=race["opponents"][0],
        choices=DRIVERS,
        help="the opponent's driver in head_to_head",
    )
    p.add_argument(
        "--opponent-gap",
        type=float,
        default=race["opponent_gap_m"],
        help="opponent's start ahead of the ego, m",
    )
    p.add_argument(
        "--opponent-speed",
        type=float,
        default=None,
        help="the opponent's cruise speed in head_to_head, m/s (default: its driver's; the "
        "waypoint follower's 3.4 m/s laps head_to_head in the paper's 22.5 s)",
    )
    p.add_argument(
        "--solo-laps",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="in head_to_head, also drive each race's start alone (the ego's solo lap time)",
    )
    p.add_argument("--num-obstacles", type=int, default=None, help="obstacles scenario")
    p.add_argument("--lidar-noise", type=float, default=0.0, help="LiDAR range noise std, m")
    p.add_argument("--vehicle-model", default=ENV_DEFAULTS["vehicle_model"], choices=VEHICLE_MODELS)
    p.add_argument(
        "--sensor-dropout",
        default=None,
        choices=("camera", "lidar"),
        help="blank this sensor of every multimodal agent",
    )
    p.add_argument(
        "--horizon", type=int, default=None, help="imagination horizon for planning (steps)"
    )
    p.add_argument(
        "--plan-samples",
        type=int,
        default=0,
        help="plan by imagining this many actor rollouts of --horizon steps (0: act directly)",
    )
    p.add_argument(
        "--driver-action-repeat", type=int, default=4, help="physics steps per driver action"
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--device", default="cpu", choices=("auto", "cpu", "cuda"))
    p.add_argument("--threads", type=int, default=1, help="torch intra-op threads")
    p.add_argument("--out", type=Path, default=None, help="results as JSON")
    p.add_argument("--markdown", type=Path, default=None, help="results as Markdown tables")
    p.add_argument(
        "--video", type=Path, default=None, help="MP4 or GIF of one episode (first track)"
    )
    p.add_argument("--video-agent", default=None, help="whose episode (default: the first)")
    return p


def parse_named(value: str) -> tuple[str, str]:
    """`NAME=PATH` -> (NAME, PATH); a bare PATH is named after its directory."""
    if "=" in value:
        name, path = value.split("=", 1)
        if not name or not path:
            raise ValueError(f"--agent {value!r} must be NAME=PATH with both parts non-empty")
        return name, path
    path = Path(value)
    return (path.parent.name if path.suffix == ".pt" else path.name) or value, value


ARG_BOUNDS = {
    "episodes": 1,
    "max_episode_steps": 1,
    "race_laps": 0,
    "num_obstacles": 0,
    "opponent_gap": 0.0,
    "opponent_speed": 0.0,
    "lidar_noise": 0.0,
    "horizon": 1,
    "plan_samples": 0,
    "driver_action_repeat": 1,
    "seed": 0,
    "threads": 0,
}
"""The smallest value each numeric option allows (None, where an option has it, means unset)."""

ARG_MAX = {"plan_samples": 4096}
"""The largest value of the options that size an allocation: the planner imagines every
sample of every environment in one batch, so its memory grows with the samples; 4,096 is four
times PlaNet's 1,000 candidates (a hundred million was a raw allocator error)."""

OUTPUTS = {"out": "results JSON", "markdown": "results Markdown", "video": "video"}
"""The output options and what each writes (checked before any episode is played)."""


def check_args(args: argparse.Namespace) -> str | None:
    """The first numeric option outside its allowed range, or the first output path that
    cannot be written, as a message naming it (or None)."""
    for name, lowest in ARG_BOUNDS.items():
        value = getattr(args, name)
        if value is None:
            continue
        flag = "--" + name.replace("_", "-")
        if not math.isfinite(value):
            return f"{flag} must be finite, got {value}"
        if value < lowest:
            return f"{flag} must be >= {lowest}, got {value}"
        if name in ARG_MAX and value > ARG_MAX[name]:
            return f"{flag} must be <= {ARG_MAX[name]}, got {value}"
    for name, what in OUTPUTS.items():
        path = getattr(args, name)
        if path is not None:
            try:
                check_output(path, what)
            except OSError as err:
                return f"--{name}: {err}"
    return None


def resolve_checkpoint(path: str | Path, which: str = "best") -> Path:
    """The checkpoint file of `--agent PATH`: a file as given; in a run directory best.pt
    (`which` = best; checkpoint.pt, with a warning on stderr, while the run has no best.pt)
    or checkpoint.pt (`which` = last)."""
    if which not in CHECKPOINTS:
        raise ValueError(f"checkpoint {which!r} is not one of {CHECKPOINTS}")
    path = Path(path)
    if not path.is_dir():
        return path
    if which == "best":
        if (path / "best.pt").is_file():
            return path / "best.pt"
        if (path / "checkpoint.pt").is_file():
            print(
                f"warning: run {path} has no best.pt (no selection evaluation yet, or "
                "--select-every 0): evaluating its last checkpoint.pt",
                file=sys.stderr,
            )
    return path / "checkpoint.pt"


def make_controllers(args: argparse.Namespace) -> tuple[list, dict[str, str]]:
    """The agents and drivers to evaluate, in command-line order (agents first), and the
    checkpoint file each agent was loaded from."""
    from dreamer.harness import AgentController, DriverController

    if args.agent:  # torch and the agent's modules only where there is an agent
        from dreamer.checkpoint import find_checkpoint, load_agent
        from dreamer.compute import resolve_device
        from dreamer.config import load_config
        from dreamer.fileio import check_archive, reading
    controllers, names, files = [], set(), {}
    overrides = {} if args.horizon is None else {"horizon": args.horizon}
    for value in args.agent:
        name, path = parse_named(value)
        ckpt, config = find_checkpoint(resolve_checkpoint(path, args.checkpoint))
        load_config(config)  # its errors name config.json, the checkpoint's name the .pt
        check_archive(ckpt, "checkpoint")
        with reading(ckpt, "checkpoint"):
            agent, cfg = load_agent(ckpt, resolve_device(args.device), overrides)
        files[name] = str(ckpt)
        drop = ()
        if args.sensor_dropout:
            if args.sensor_dropout not in agent.wm.sensors or len(agent.wm.sensors) < 2:
                raise ValueError(
                    f"--sensor-dropout {args.sensor_dropout} needs a multimodal agent; "
                    f"{name!r} ({cfg.agent}) encodes {agent.wm.sensors}"
                )
            drop = (args.sensor_dropout,)
        controllers.append(AgentController(agent, cfg, name, drop, args.plan_samples))
    for driver in args.policy:
        controllers.append(DriverController(driver, args.driver_action_repeat))
    for c in controllers:
        if c.name in names:
            raise ValueError(f"two entries are named {c.name!r}; name agents with NAME=PATH")
        names.add(c.name)
    if not controllers:
        raise ValueError("nothing to evaluate: give at least one --agent or --policy")
    return controllers, files


def solo_laps(controller, spec, episodes: list) -> list:
    """The episodes with each race's solo lap: the ego alone (the `single` scenario) from the
    race's own start pose, one lap, the same seed."""
    import dataclasses

    import numpy as np

    import racesim
    from dreamer.harness import play

    track = racesim.vector.load_track(spec.track)
    length = track.length_m
    poses = []
    for e in episodes:
        st = e.start
        x, y, heading = track.pose_at(st["ego_lap_fraction"] * length)
        lat, yaw = st["lateral_m"][0], np.radians(st["yaw_deg"][0])
        poses.append([[x - lat * np.sin(heading), y + lat * np.cos(heading), heading + yaw]])
    alone = dataclasses.replace(
        spec, scenario="single", start="grid", race_laps=1, poses=np.array(poses)
    )
    solo, _ = play(controller, alone)
    return [
        dataclasses.replace(e, solo_lap_time_s=s.lap_times_s[0] if s.lap_times_s else None)
        for e, s in zip(episodes, solo, strict=True)
    ]


def evaluate(controllers: list, tracks: list[str], spec, solo: bool = False) -> dict[str, Any]:
    """Play every controller on every track; the results in the `--out` JSON layout. With
    `solo` (head-to-head), every race's start is also driven alone (`solo_laps`)."""
    import dataclasses

    from dreamer.harness import play
    from dreamer.metrics import summarize

    agents: dict[str, Any] = {}
    for c in controllers:
        pooled, per_track = [], {}
        for track in tracks:
            here = dataclasses.replace(spec, track=track)
            episodes, _ = play(c, here)
            if solo and spec.scenario == "head_to_head":
                episodes = solo_laps(c, here, episodes)
            pooled += episodes
            per_track[track] = {
                **summarize(episodes, spec.race_laps),
                "runs": [dataclasses.asdict(e) for e in episodes],
            }
        agents[c.name] = {**summarize(pooled, spec.race_laps), "tracks": per_track}
    settings = {
        k: v
        for k, v in dataclasses.asdict(spec).items()
        if k not in ("track", "poses") and v is not None
    }
    return {"settings": {**settings, "tracks": tracks}, "agents": agents}


def markdown(results: dict[str, Any]) -> str:
    """Markdown tables: the head-to-head table in a race, else one zero-shot table per track."""
    from dreamer.metrics import HEAD_TO_HEAD_COLUMNS, RACE_COLUMNS, SINGLE_COLUMNS, markdown_table

    settings = results["settings"]
    race = settings["scenario"] == "head_to_head"
    columns = HEAD_TO_HEAD_COLUMNS if race else SINGLE_COLUMNS
    out = []
    for track in settings["tracks"]:
        rows = {name: a["tracks"][track] for name, a in results["agents"].items()}
        title = "Head-to-head" if race else "Single agent"
        speed = settings.get("opponent_speed_mps")
        against = f", opponent at {speed:g} m/s" if race and speed else ""
        out.append(
            f"### {title}: {track} ({settings['scenario']}, {settings['episodes']} episodes "
            f"of {settings['max_episode_steps'] / 100:.0f} s, {settings['start']} start"
            f"{against})\n"
        )
        out.append(markdown_table(rows, columns))
        if race:
            out.append(f"What the races did: {track}\n")
            out.append(markdown_table(rows, RACE_COLUMNS))
    return "\n".join(out)


def record_video(controller, spec, path: Path) -> int:
    """Play one episode of `controller` on `spec` and write its video; returns the frame count."""
    import dataclasses

    from dreamer.harness import play
    from dreamer.video import compose
    from racesim.video import write_frames

    sensors = ("lidar", "camera") + tuple(s for s in controller.decoded if s == "occupancy")
    _, trace = play(
        controller,
        dataclasses.replace(spec, episodes=1),
        trace=True,
        frames=True,
        extra_sensors=sensors,
    )
    frames = []
    for t, topdown in enumerate(trace.frames):
        recon = trace.recon[t] if t < len(trace.recon) else None
        caption = f"{controller.name}  t={t * controller.action_repeat / 100:5.2f} s"
        frames.append(compose(topdown, trace.obs[t], recon, trace.lidar_angles, caption))
    fps = max(1, round(100 / controller.action_repeat))  # real time
    write_frames(path, frames, fps)
    return len(frames)


def main(argv: list[str] | None = None) -> dict[str, Any]:
    """Command-line entry point; returns the results."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.video is not None and args.video.suffix.lower() not in (".mp4", ".gif"):
        parser.error(f"--video must end in .mp4 or .gif, got {args.video.name!r}")
    problem = check_args(args)
    if problem:
        parser.error(problem)
    if args.agent:  # the rule-based drivers need no torch (a second or so of startup, not four)
        os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # before torch is imported
        import torch

        torch.set_num_threads(max(1, args.threads))
        torch.manual_seed(args.seed)
    from dreamer.config import EVAL_TRACKS, Config
    from dreamer.harness import EvalSpec
    from racesim import EVALUATION_STARTS

    tracks = args.track or [EVAL_TRACKS.get(args.scenario, Config().track)]
    race_laps = args.race_laps
    if race_laps is None:
        race_laps = 1 if args.scenario == "head_to_head" else 0
    try:
        controllers, checkpoint_files = make_controllers(args)
        spec = EvalSpec(
            track=tracks[0],
            scenario=args.scenario,
            episodes=args.episodes,
            max_episode_steps=args.max_episode_steps,
            start=args.start or EVALUATION_STARTS[args.scenario],
            race_laps=race_laps,
            opponent=args.opponent,
            opponent_gap_m=args.opponent_gap,
            opponent_speed_mps=args.opponent_speed,
            num_obstacles=args.num_obstacles,
            lidar_noise_std_m=args.lidar_noise,
            vehicle_model=args.vehicle_model,
            seed=args.seed,
        )
        results = evaluate(controllers, tracks, spec, solo=args.solo_laps)
        results["settings"].update(
            sensor_dropout=args.sensor_dropout,
            plan_samples=args.plan_samples,
            horizon=args.horizon,
            checkpoint=args.checkpoint,
            checkpoint_files=checkpoint_files,
        )
        if args.video is not None:
            by_name = {c.name: c for c in controllers}
            who = args.video_agent or controllers[0].name
            if who not in by_name:
                raise ValueError(f"--video-agent {who!r} is not one of {sorted(by_name)}")
            n = record_video(by_name[who], spec, args.video)
            results["video"] = {"path": str(args.video), "agent": who, "frames": n}
        text = markdown(results)
        print(text)
        if args.out is not None:
            atomic_write_text(args.out, json.dumps(results, indent=2) + "\n", "results JSON")
        if args.markdown is not None:
            atomic_write_text(args.markdown, text, "results Markdown")
    except Exception as err:
        if (message := user_error(err)) is None:
            raise
        parser.error(message)
    return results


def cli() -> None:
    """The `dreamer-evaluate` script (pyproject.toml): main without its return value."""
    main(sys.argv[1:])


if __name__ == "__main__":
    main(sys.argv[1:])
