"""The sweep's grid: agents x seeds x tracks x scenarios x `dreamer.train` flag axes, read from
flags or a TOML sweep file, validated, and expanded into named trials."""

from __future__ import annotations

import dataclasses
import functools
import itertools
import re
import shlex
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dreamer import study as defaults
from dreamer.config import (
    ENV_DEFAULTS,
    EVAL_EPISODE_STEPS,
    PAPER_TRAIN_STEPS,
    Config,
    build_parser,
)
from dreamer.harness import DRIVERS
from dreamer.study import STUDIES, Study, parse_agents, parse_seeds
from racesim import SCENARIOS

RESERVED_AXES = {
    "agent": "--agents",
    "seed": "--seeds",
    "track": "--tracks",
    "scenario": "--scenarios",
    "steps": "--steps",
    "preset": "--preset",
    "logdir": "--dir",
    "resume": "--resume",
    "device": "--gpus-per-trial",
    "threads": "--cpus-per-trial",
}
"""dreamer.train flags a sweep sets itself, and the sweep flag that sets each."""
GRID_KEYS = (
    "study",
    "agents",
    "seeds",
    "tracks",
    "scenarios",
    "axes",
    "steps",
    "preset",
    "train_args",
    "episodes",
    "max_episode_steps",
    "eval_tracks",
    "eval_scenario",
    "eval_seed",
    "drivers",
)
"""Keys of a sweep file; also the flags `--resume` takes from sweep.json instead."""


class SweepError(ValueError):
    """A user error (bad grid, missing sweep.json, ray not installed): exit status 2."""


@dataclass(frozen=True)
class Sweep:
    """A sweep's grid and the settings shared by its trials (stored in DIR/sweep.json)."""

    agents: list[str]
    seeds: list[int]
    tracks: list[str]
    scenarios: list[str]
    axes: dict[str, list[str]] = field(default_factory=dict)
    """Config field name -> normalized values, in the order given."""
    steps: int = PAPER_TRAIN_STEPS
    preset: str = defaults.PRESET
    train_args: str = ""
    episodes: int = defaults.EPISODES
    max_episode_steps: int = EVAL_EPISODE_STEPS
    eval_tracks: list[str] = field(default_factory=list)
    eval_scenario: str = ENV_DEFAULTS["scenario"]
    eval_seed: int = defaults.EVAL_SEED
    drivers: list[str] = field(default_factory=list)
    study: str | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready settings."""
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class SweepTrial:
    """One grid point: one dreamer.train run and its evaluation."""

    name: str
    """Run directory name: agent, seed, track, scenario, then the axes."""
    variant: str
    """The name without the seed: trials of one variant are aggregated over seeds."""
    agent: str
    seed: int
    track: str
    scenario: str
    axes: dict[str, str] = field(default_factory=dict)

    def axis_flags(self) -> list[str]:
        """The swept values as dreamer.train flags."""
        flags: list[str] = []
        for key, value in self.axes.items():
            kind, flag = _config_fields()[key]
            if kind is bool:
                flags.append(flag if value == "true" else "--no-" + flag[2:])
            else:
                flags += [flag, *value.split()]
        return flags


@functools.cache
def _config_fields() -> dict[str, tuple[type, str]]:
    """Config field name -> (type, dreamer.train flag), the flag read from dreamer.train's own
    parser (its first option string: `--pcont` of `--pcont/--no-pcont`)."""
    flags = {a.dest: a.option_strings[0] for a in build_parser()._actions if a.option_strings}
    out = {}
    for f in dataclasses.fields(Config):
        default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
        out[f.name] = (type(default), flags[f.name])
    return out


def _axis_key(key: str) -> str:
    """A Config field from a field name or a flag name (`model-lr`, `model_lr`, `lambda`)."""
    fields = _config_fields()
    by_flag = {flag[2:]: name for name, (_, flag) in fields.items()}
    k = key.strip().lstrip("-")
    name = k if k in fields else by_flag.get(k.replace("_", "-"))
    if name is None:
        raise SweepError(
            f"axis {key!r} is not a dreamer.train flag (see python -m dreamer.train -h)"
        )
    if name in RESERVED_AXES:
        raise SweepError(f"axis {key!r} is set by the sweep itself: use {RESERVED_AXES[name]}")
    return name


def _normalize(name: str, value: Any) -> str:
    """One axis value as the canonical string of its Config type (so 3e-4 and 0.0003 agree)."""
    kind, flag = _config_fields()[name]
    text = str(value).strip().lower() if isinstance(value, bool) else str(value).strip()
    try:
        if kind is bool:
            if text.lower() in ("true", "yes", "on", "1"):
                return "true"
            if text.lower() in ("false", "no", "off", "0"):
                return "false"
            raise ValueError
        if kind is int:
            return str(int(text))
        if kind is float:
            return repr(float(text))
        if kind is list:
            items = value if isinstance(value, list) else text.replace(",", " ").split()
            if not items:
                raise ValueError
            return " ".join(str(int(v)) for v in items)
    except ValueError:
        raise SweepError(
            f"axis {name}: {value!r} is not a valid {kind.__name__} for {flag}"
        ) from None
    if not text:
        raise SweepError(f"axis {name}: empty value")
    return text


def parse_axis(text: str) -> tuple[str, list[str]]:
    """`horizon=10,15` -> ("horizon", ["10", "15"]); the key may be a flag or field name."""
    key, sep, values = text.partition("=")
    if not sep or not key.strip() or not values.strip():
        raise SweepError(f"--axis {text!r} is not FLAG=V1,V2 (e.g. horizon=10,15)")
    name = _axis_key(key)
    return name, _axis_values(name, values.split(","))


def _axis_values(name: str, values: list[Any]) -> list[str]:
    out = [_normalize(name, v) for v in values if str(v).strip()]
    if not out:
        raise SweepError(f"axis {name} has no values")
    if len(set(out)) != len(out):
        raise SweepError(f"axis {name} repeats a value: {out}")
    return out


def _listed(value: Any, what: str) -> list[str]:
    """A list from a comma-separated string or a TOML list (strings), without empties."""
    if isinstance(value, str):
        items = [v.strip() for v in value.split(",")]
    elif isinstance(value, list | tuple):
        items = [str(v).strip() for v in value]
    else:
        raise SweepError(f"{what} must be a list or a comma-separated string, got {value!r}")
    return [v for v in items if v]


def _unique(items: list[str], what: str) -> list[str]:
    if len(set(items)) != len(items):
        raise SweepError(f"{what} repeats an entry: {items}")
    return items


def _name_part(value: str) -> str:
    """An axis value as it appears in a run directory name."""
    return re.sub(r"[^A-Za-z0-9.+-]+", "-", value).strip("-") or "x"


def axis_labels(names: list[str]) -> dict[str, str]:
    """Short name of each axis in trial names: the initials of its words (horizon -> h,
    model_lr -> ml), or the whole name (with dashes) where two axes would share initials."""
    short = {n: "".join(w[0] for w in n.rstrip("_").split("_") if w) for n in names}
    clash = {s for s in short.values() if list(short.values()).count(s) > 1}
    return {n: (n.rstrip("_").replace("_", "-") if s in clash else s) for n, s in short.items()}


def expand(sweep: Sweep) -> list[SweepTrial]:
    """Every grid point, agents x seeds x tracks x scenarios x axes, with unique names."""
    axis_names = list(sweep.axes)
    labels = axis_labels(axis_names)
    trials = []
    for agent, seed, track, scenario, *values in itertools.product(
        sweep.agents,
        sweep.seeds,
        sweep.tracks,
        sweep.scenarios,
        *(sweep.axes[n] for n in axis_names),
    ):
        track_part = _name_part(Path(track).stem if track.endswith(".toml") else track)
        axes = dict(zip(axis_names, values, strict=True))
        axes_part = [labels[n] + _name_part(v) for n, v in axes.items()]
        variant = "_".join([agent, track_part, _name_part(scenario), *axes_part])
        name = "_".join([agent, f"s{seed}", track_part, _name_part(scenario), *axes_part])
        trials.append(SweepTrial(name, variant, agent, seed, track, scenario, axes))
    names = [t.name for t in trials]
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise SweepError(f"two grid points share the run name(s) {dup}: rename a track file")
    return trials


def load_sweep_file(path: str | Path) -> dict[str, Any]:
    """The raw settings of a TOML sweep file (keys as GRID_KEYS; an example: dreamer/README.md)."""
    path = Path(path)
    try:
        raw = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise SweepError(f"--file {str(path)!r} does not exist") from None
    except tomllib.TOMLDecodeError as err:
        raise SweepError(f"--file {str(path)!r} is not valid TOML: {err}") from None
    unknown = sorted(set(raw) - set(GRID_KEYS))
    if unknown:
        raise SweepError(f"--file {str(path)!r}: unknown key(s) {unknown}; known: {GRID_KEYS}")
    axes = raw.get("axes", {})
    if not isinstance(axes, dict):
        raise SweepError(f"--file {str(path)!r}: [axes] must be a table of lists")
    out = dict(raw)
    out["axes"] = {}
    for key, values in axes.items():
        name = _axis_key(key)
        items = values.split(",") if isinstance(values, str) else values
        if not isinstance(items, list):
            items = [items]
        out["axes"][name] = _axis_values(name, items)
    return out


def resolve(raw: dict[str, Any]) -> Sweep:
    """A validated Sweep from raw settings (a sweep file's, then the flags' on top): the study's
    defaults where a key is missing, every list parsed and checked."""
    study_name = raw.get("study")
    if study_name is not None and study_name not in STUDIES:
        raise SweepError(f"study {study_name!r} is not one of {sorted(STUDIES)}")
    study: Study | None = STUDIES[study_name] if study_name else None
    if raw.get("agents") is None and study is None:
        raise SweepError("give --agents (e.g. multimodal,lidar) or --study")
    try:
        agents_text = (
            None if raw.get("agents") is None else ",".join(_listed(raw["agents"], "agents"))
        )
        agents = list(parse_agents(agents_text, study or STUDIES["single-agent"]))
        seeds_raw = raw.get("seeds", defaults.SEEDS)
        if isinstance(seeds_raw, list):
            seeds_raw = ",".join(str(s) for s in seeds_raw)
        seeds = parse_seeds(str(seeds_raw))
    except ValueError as err:
        raise SweepError(str(err)) from None
    _unique(agents, "agents")
    tracks = _listed(raw.get("tracks", [study.train_track] if study else ["training"]), "tracks")
    scenarios = _listed(
        raw.get("scenarios", [study.train_scenario] if study else [ENV_DEFAULTS["scenario"]]),
        "scenarios",
    )
    default_eval_tracks = list(study.eval_tracks) if study else list(dict.fromkeys(tracks))
    eval_tracks = _listed(raw.get("eval_tracks", default_eval_tracks), "eval_tracks")
    eval_scenario = raw.get("eval_scenario") or (study.eval_scenario if study else scenarios[0])
    drivers_raw = raw.get(
        "drivers", list(study.drivers) if study else list(defaults.BASELINE_DRIVERS)
    )
    drivers = [] if drivers_raw == "none" else _listed(drivers_raw, "drivers")
    for what, items in (("tracks", tracks), ("scenarios", scenarios), ("eval_tracks", eval_tracks)):
        if not items:
            raise SweepError(f"{what} is empty")
        _unique(items, what)
    for s in [*scenarios, eval_scenario]:
        if s not in SCENARIOS:
            raise SweepError(f"scenario {s!r} is not one of {SCENARIOS}")
    for d in drivers:
        if d not in DRIVERS:
            raise SweepError(f"driver {d!r} is not one of {DRIVERS}")
    ints = {}
    for key, default, low in (
        ("steps", PAPER_TRAIN_STEPS, 1),
        ("episodes", defaults.EPISODES, 1),
        ("max_episode_steps", EVAL_EPISODE_STEPS, 1),
        ("eval_seed", defaults.EVAL_SEED, 0),
    ):
        value = raw.get(key, default)
        if isinstance(value, bool) or not isinstance(value, int) or value < low:
            raise SweepError(f"{key} must be an integer >= {low}, got {value!r}")
        ints[key] = value
    train_args = raw.get("train_args", "")
    try:
        shlex.split(train_args)
    except (ValueError, AttributeError):
        raise SweepError(f"train_args {train_args!r} is not a shell-quoted flag string") from None
    return Sweep(
        agents=agents,
        seeds=seeds,
        tracks=tracks,
        scenarios=scenarios,
        axes={k: list(v) for k, v in raw.get("axes", {}).items()},
        preset=str(raw.get("preset", "auto")),
        train_args=train_args,
        eval_tracks=eval_tracks,
        eval_scenario=eval_scenario,
        drivers=drivers,
        study=study_name,
        **ints,
    )


def check_tracks(sweep: Sweep) -> None:
    """Every training and evaluation track loads (a shipped name or a track file)."""
    import racesim

    for track in dict.fromkeys([*sweep.tracks, *sweep.eval_tracks]):
        try:
            racesim.vector.load_track(track)
        except Exception as err:  # the native loader raises ValueError / OSError with its reason
            raise SweepError(f"cannot load track {track!r}: {err}") from None
