"""Typed configuration of the Dreamer agent, its presets, and the command line built from them.

Every option is one `Config` field with its default, its help text and the values it allows
(`Config.validate` checks them all and names the option, its meaning and the allowed range).
A resumed run (`--resume`) takes its options from the run's own config.json: a flag that would
change what the run learns is refused, naming it (see `RESUME_MUTABLE`).

This module never imports torch: `train.py` and `bench.py` parse the config first and set the
threading environment (OMP_WAIT_POLICY) before torch is loaded.
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import racesim
from racesim import REWARD_RANGES
from racesim._cli import prog

ENV_DEFAULTS: dict[str, Any] = racesim.DEFAULTS
"""The simulator's defaults (scenario, max_episode_steps, vehicle_model, ...), defined in Rust."""
PAPER_TRAIN_STEPS = 2_000_000
"""The seed paper's training budget per run, physics steps (racing_dreamer's 2M)."""
EVAL_EPISODE_STEPS = 4000
"""Physics steps of an evaluation or selection episode: the paper's 40 s (racing_dreamer's
4,000-step evaluation limit)."""
EVAL_TRACKS = {"head_to_head": "head_to_head"}
"""The track a scenario is evaluated on when none is named (the paper races on its head-to-head
track); every other scenario: the training track."""

AGENTS = ("lidar", "camera", "multi-rssm", "multimodal", "multimodal-map", "lidar-map")
"""The agent variants selectable with `--agent`."""

ENCODED_SENSORS = {
    "lidar": ("lidar",),
    "camera": ("camera",),
    "multi-rssm": ("lidar", "camera"),
    "multimodal": ("lidar", "camera"),
    "multimodal-map": ("lidar", "camera"),
    "lidar-map": ("lidar",),
}
"""Observation keys each variant encodes."""

DECODED_TARGETS = {
    "lidar": ("lidar",),
    "camera": ("camera",),
    "multi-rssm": ("lidar", "camera"),
    "multimodal": ("lidar", "camera"),
    "multimodal-map": ("occupancy",),
    "lidar-map": ("occupancy",),
}
"""Observation keys each variant reconstructs (occupancy: the supervised map variants)."""

POE_AGENTS = ("multimodal", "multimodal-map")
"""Variants that fuse the modalities with a product of Gaussian experts."""

ACTIVATIONS = ("elu", "silu", "relu")
"""Activation names of `act` and `cnn_act` (dreamer.networks.ACTIVATIONS maps them to modules)."""

PRECISIONS = ("auto", "fp32", "bf16")
"""Learner arithmetic choices (`--precision`)."""


SEED_MAX = 2**62
"""Largest `--seed`: the evaluation envs add offsets and racesim takes seeds below 2**63."""


def _f(
    default: Any,
    help: str,
    *,
    ge: float | None = None,
    gt: float | None = None,
    le: float | None = None,
    choices: tuple[str, ...] | None = None,
    kind: type | None = None,
) -> Any:
    """A dataclass field carrying its help text and the values it allows.

    ge / gt / le: bounds (inclusive, exclusive, inclusive); choices: the allowed strings;
    kind: the value type where the default does not tell it (None: "scenario default").
    """
    meta = {"help": help, "ge": ge, "gt": gt, "le": le, "choices": choices, "kind": kind}
    if isinstance(default, list | dict):
        return field(default_factory=lambda: copy.deepcopy(default), metadata=meta)
    return field(default=default, metadata=meta)


def _reward_range(term: str) -> dict[str, float]:
    """The allowed values of the simulator's reward term `term` as `_f` bounds: the one rule,
    defined in racesim (RewardConfig::RANGES), read here."""
    low, high, low_inclusive = REWARD_RANGES[term]
    return {"ge" if low_inclusive else "gt": low, "le": high}


@dataclass
class Config:
    """Every option of `python -m dreamer.train`; defaults are racing_dreamer's (paper preset).

    The cpu and tiny presets differ from racing_dreamer deliberately in two more places than
    their sizes: they clip gradients at 100 (not 1.0) and use ELU (not ReLU) in the CNNs. Every
    CPU result in the README was measured with those two choices; changing them is a separate,
    measured decision, not a silent side effect of matching the paper preset.
    """

    # run
    agent: str = _f("multimodal", f"agent variant, one of {', '.join(AGENTS)}", choices=AGENTS)
    preset: str = _f("auto", "paper | cpu | tiny | auto (paper with a GPU, cpu without)")
    track: str = _f("training", "training track (shipped name or track file)")
    eval_track: str = _f("", "evaluation track (empty: the training track)")
    scenario: str = _f(
        ENV_DEFAULTS["scenario"], " | ".join(racesim.SCENARIOS), choices=tuple(racesim.SCENARIOS)
    )
    vehicle_model: str = _f(
        ENV_DEFAULTS["vehicle_model"],
        "vehicle model (racesim.VEHICLE_MODELS): " + " | ".join(racesim.VEHICLE_MODELS),
        choices=tuple(racesim.VEHICLE_MODELS),
    )
    steps: int = _f(
        PAPER_TRAIN_STEPS, "total physics steps to collect (action repeat counted)", ge=1
    )
    minutes: float = _f(
        0.0,
        "wall-clock budget of this invocation, minutes (0: none): when it is spent the run "
        "checkpoints and stops, to be continued with --resume; an explicit --steps without "
        "--minutes means no budget",
        ge=0.0,
    )
    num_envs: int = _f(4, "parallel environments for collection", ge=1)
    seed: int = _f(0, "random seed", ge=0, le=SEED_MAX)
    logdir: str = _f("runs/dreamer", "log directory: config, replay, checkpoint, metrics, videos")
    device: str = _f("auto", "auto | cpu | cuda", choices=("auto", "cpu", "cuda"))
    resume: bool = _f(False, "continue the run in logdir (its config.json, checkpoint, replay)")
    threads: int = _f(0, "torch intra-op threads (0: measured best, see resolved_threads)", ge=0)
    omp_passive: bool = _f(True, "set OMP_WAIT_POLICY=PASSIVE before torch is imported")
    compile: bool = _f(False, "torch.compile the world model (CUDA only; falls back on error)")
    # learner speed options; all off (--precision fp32 --no-channels-last --no-prefetch
    # --no-overlap) is the reference path, eager fp32 as written (see
    # docs/learner_performance.md)
    precision: str = _f(
        "auto",
        "fp32 | bf16 (encoders, decoders and heads in bfloat16 autocast; recurrences, PoE and "
        "losses fp32) | auto (bf16 on CPUs with AVX512-BF16 or AMX and bf16 GPUs, else fp32)",
        choices=PRECISIONS,
    )
    channels_last: bool = _f(True, "camera CNNs in channels-last memory layout")
    prefetch: bool = _f(True, "sample the next replay batch on a background thread")
    overlap: bool = _f(
        True,
        "CPU: backpropagate the world model on a second thread while the actor and value "
        "learn (the same numbers, bit for bit; see Agent.update)",
    )
    # env
    action_repeat: int = _f(
        0, "physics steps per action (0: 8 for lidar agents, 4 otherwise)", ge=0
    )
    max_episode_steps: int = _f(
        ENV_DEFAULTS["max_episode_steps"], "physics steps per training episode (20 s)", ge=1
    )
    eval_max_episode_steps: int = _f(
        EVAL_EPISODE_STEPS, "physics steps per evaluation and selection episode (40 s)", ge=1
    )
    # the reward terms' ranges are the simulator's (racesim.REWARD_RANGES)
    progress_scale: float | None = _f(
        None,
        "reward per lap of progress (None: the scenario's own, set in racesim)",
        **_reward_range("progress_scale"),
        kind=float,
    )
    collision_penalty: float | None = _f(
        None,
        "reward added on a collision, <= 0 (None: the scenario's own)",
        **_reward_range("collision_penalty"),
        kind=float,
    )
    steer_penalty: float | None = _f(
        None,
        "weight of the reward term -|steer_t - steer_(t-1)| (None: the scenario's own)",
        **_reward_range("steer_change_penalty"),
        kind=float,
    )
    # world model
    deter: int = _f(200, "GRU deterministic state size", ge=1)
    stoch: int = _f(30, "Gaussian stochastic state size", ge=1)
    hidden: int = _f(200, "RSSM hidden layer size", ge=1)
    units: int = _f(400, "MLP units of encoders and heads", ge=1)
    act: str = _f("elu", "activation of the dense layers: elu | silu | relu", choices=ACTIVATIONS)
    cnn_act: str = _f(
        "relu",
        "activation of the camera and occupancy CNNs: elu | silu | relu",
        choices=ACTIVATIONS,
    )
    min_std: float = _f(0.1, "lower bound of the latent standard deviations", gt=0.0)
    cnn_depth: int = _f(32, "camera CNN depth (channels 1x, 2x, 4x, 8x)", ge=1)
    lidar_layers: int = _f(2, "LiDAR encoder hidden layers", ge=0)
    lidar_embed: int = _f(400, "LiDAR encoder output size (non-PoE variants)", ge=1)
    lidar_dec_units: list = _f([256, 512], "LiDAR decoder hidden layer sizes", ge=1)
    occ_depth: int = _f(
        32, "occupancy decoder transposed-conv depth (32, 16, 8, 1 by default)", ge=1
    )
    z_pi: int = _f(1080, "PoE intermediate latent size (200 / 514 / 1024 / 1080)", ge=1)
    fusion_units: int = _f(400, "units of the second encoder fusing z_pi with h_t", ge=1)
    reward_layers: int = _f(2, "reward head layers", ge=0)
    value_layers: int = _f(3, "value head layers", ge=0)
    actor_layers: int = _f(4, "actor layers", ge=0)
    pcont: bool = _f(True, "learn a continue head (episodes end on collision)")
    # loss
    free_nats: float = _f(3.0, "free nats of the KL term", ge=0.0)
    kl_scale: float = _f(1.0, "beta_KL", ge=0.0)
    beta_lidar: float = _f(1.0, "beta of the LiDAR reconstruction", ge=0.0)
    beta_camera: float = _f(1.0, "beta of the camera reconstruction", ge=0.0)
    beta_occupancy: float = _f(1.0, "beta of the occupancy-map reconstruction", ge=0.0)
    pcont_scale: float = _f(10.0, "weight of the continue-head loss", ge=0.0)
    mvae: bool = _f(False, "MVAE subsampling: ELBO(all) + ELBO(each modality alone), PoE agents")
    # training
    batch_size: int = _f(50, "sequences per batch", ge=1)
    batch_length: int = _f(50, "steps per sequence", ge=1)
    model_lr: float = _f(6e-4, "world-model learning rate (Adam)", gt=0.0)
    actor_lr: float = _f(8e-5, "actor learning rate", gt=0.0)
    value_lr: float = _f(8e-5, "value learning rate", gt=0.0)
    grad_clip: float = _f(1.0, "gradient norm clip (world model, actor, value)", gt=0.0)
    adam_eps: float = _f(1e-7, "Adam epsilon", gt=0.0)
    prefill: int = _f(5000, "physics steps of uniform random actions before training", ge=0)
    replay_capacity: int = _f(
        1_000_000,
        "agent steps of replay kept in memory, oldest episodes out first (0: unbounded); "
        "a multimodal step is ~17 KB",
        ge=0,
    )
    pretrain: int = _f(100, "updates once the prefill is collected", ge=0)
    train_every: int = _f(1000, "physics steps between training phases", ge=1)
    train_steps: int = _f(100, "updates per training phase (0: collect only)", ge=0)
    # behavior
    horizon: int = _f(15, "imagination horizon", ge=1)
    gamma: float = _f(0.99, "discount", gt=0.0, le=1.0)
    lambda_: float = _f(0.95, "lambda of the lambda-returns", ge=0.0, le=1.0)
    actor_init_std: float = _f(5.0, "actor initial standard deviation (pre-tanh)", gt=0.0)
    actor_entropy: float = _f(0.0, "actor entropy bonus", ge=0.0)
    expl_noise: float = _f(0.3, "Gaussian exploration noise on the [-1, 1] action", ge=0.0)
    # logging
    log_every: int = _f(1000, "physics steps between scalar logs", ge=1)
    eval_every: int = _f(
        50_000, "physics steps between evaluation episodes on eval_track (0: never)", ge=0
    )
    eval_episodes: int = _f(1, "evaluation episodes each time", ge=1)
    video_frames: int = _f(100, "frames of the evaluation video (0: no video)", ge=0)
    checkpoint_every: int = _f(10_000, "physics steps between checkpoints", ge=1)
    # best-model selection (the paper's "best model ... selected based on the mean progress")
    select_every: int = _f(
        10_000,
        "physics steps between selection evaluations on the training track and scenario; "
        "the best by mean progress is kept as best.pt (0: never)",
        ge=0,
    )
    select_episodes: int = _f(
        10,
        "selection episodes, deterministic actor, starts spread evenly along the track, each "
        "env its own obstacle layout, the same set for every candidate",
        ge=1,
    )
    keep_every: int = _f(
        0,
        "physics steps between kept models: at each multiple, after that step's selection, "
        "checkpoint.pt and best.pt are copied to kept/checkpoint_<step>.pt and "
        "kept/best_<step>.pt (the model and the best by selection at that budget; 0: none)",
        ge=0,
    )

    def resolved_action_repeat(self) -> int:
        """Action repeat: the explicit value, else 8 for LiDAR-only agents and 4 otherwise."""
        if self.action_repeat > 0:
            return self.action_repeat
        return 8 if self.agent in ("lidar", "lidar-map") else 4

    def resolved_threads(self) -> int:
        """Torch threads: the explicit value; else 1 on CPU presets and 0 (torch's default) for
        the paper preset (a GPU). One thread was measured fastest for the fast learner on 2
        shared cores, for the MLP-only and the camera agents alike (2 passive threads 1.3-1.5x
        and 2 spinning ones 13-18x slower per update; docs/learner_performance.md)."""
        if self.threads > 0:
            return self.threads
        return 0 if self.preset == "paper" else 1

    def reward_overrides(self) -> dict[str, float]:
        """The reward terms set explicitly, as racesim.RaceVectorEnv's `reward=` option."""
        keys = {
            "progress_scale": "progress_scale",
            "collision_penalty": "collision_penalty",
            "steer_penalty": "steer_change_penalty",
        }
        return {
            key: getattr(self, name)
            for name, key in keys.items()
            if getattr(self, name) is not None
        }

    def validate(self) -> None:
        """Raise ValueError naming the first option with a value outside what is allowed."""
        for f in dataclasses.fields(self):
            _check_field(f, getattr(self, f.name))
        if self.preset not in (*PRESETS, "auto"):
            raise ValueError(f"preset {self.preset!r} is not one of {(*PRESETS, 'auto')}")
        if not self.track:
            raise ValueError("track must name a shipped track or a track file, got ''")
        if not self.logdir:
            raise ValueError("logdir must be a directory path, got ''")
        if self.mvae and self.agent not in POE_AGENTS:
            raise ValueError(
                f"mvae needs a product-of-experts agent {POE_AGENTS}, got {self.agent!r}"
            )
        repeat = self.resolved_action_repeat()
        for name in ("max_episode_steps", "eval_max_episode_steps"):
            if repeat > getattr(self, name):
                raise ValueError(
                    f"action_repeat {repeat} exceeds {name} {getattr(self, name)}: an episode "
                    "must hold at least one action"
                )

    def to_json(self) -> str:
        """The effective configuration as JSON (saved in the logdir)."""
        return json.dumps(dataclasses.asdict(self), indent=2, sort_keys=True)


def flag_of(name: str) -> str:
    """The command-line flag of a Config field: `lambda_` -> `--lambda`."""
    return "--" + name.rstrip("_").replace("_", "-")


def _rule(meta: dict[str, Any]) -> str:
    """The allowed range of a numeric field in words: `>= 1`, `in (0, 1]`."""
    ge, gt, le = meta["ge"], meta["gt"], meta["le"]
    lo = ge if ge is not None else gt
    if lo is not None and le is not None:
        return f"in {'[' if ge is not None else '('}{lo}, {le}]"
    if lo is not None:
        return f"{'>=' if ge is not None else '>'} {lo}"
    return f"<= {le}" if le is not None else "a finite number"


def _check_field(f: dataclasses.Field, value: Any) -> None:
    """Raise ValueError unless `value` has the field's type and lies in its allowed range."""
    meta = f.metadata
    default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
    where = f"{f.name} ({flag_of(f.name)}: {meta['help']})"
    kind = meta["kind"] or type(default)
    if default is None and value is None:
        return
    if kind is bool:
        if not isinstance(value, bool):
            raise ValueError(f"{where} must be true or false, got {value!r}")
        return
    if kind is str:
        if not isinstance(value, str):
            raise ValueError(f"{where} must be a string, got {value!r}")
        if meta["choices"] is not None and value not in meta["choices"]:
            raise ValueError(f"{where} must be one of {meta['choices']}, got {value!r}")
        return
    items = value if kind is list else [value]
    if kind is list and not isinstance(value, list | tuple):
        raise ValueError(f"{where} must be a list of integers, got {value!r}")
    for x in items:
        integral = kind in (int, list)
        if isinstance(x, bool) or not isinstance(x, int if integral else int | float):
            noun = "an integer" if integral else "a number"
            raise ValueError(f"{where} must be {noun}, got {x!r}")
        if not math.isfinite(x):
            raise ValueError(f"{where} must be finite, got {x!r}")
        ge, gt, le = meta["ge"], meta["gt"], meta["le"]
        if (
            (ge is not None and x < ge)
            or (gt is not None and x <= gt)
            or (le is not None and x > le)
        ):
            raise ValueError(f"{where} must be {_rule(meta)}, got {x!r}")


PRESETS: dict[str, dict[str, Any]] = {
    "paper": {},
    # Sized for a 2-core CPU: small MLPs, batch 16 x 32, frequent short training phases.
    "cpu": {
        "minutes": 60.0,  # `make train` on a CPU: a one-hour run that laps the training track
        "deter": 128,
        "stoch": 24,
        "hidden": 128,
        "units": 128,
        "cnn_depth": 8,
        "lidar_embed": 128,
        "lidar_dec_units": [128, 256],
        "occ_depth": 16,
        "z_pi": 128,
        "fusion_units": 128,
        "reward_layers": 2,
        "value_layers": 2,
        "actor_layers": 2,
        "batch_size": 16,
        "batch_length": 32,
        "horizon": 15,
        "actor_init_std": 1.0,
        "free_nats": 1.0,  # a small latent stays under 3 nats, leaving the prior untrained
        "actor_lr": 2e-4,
        "value_lr": 2e-4,
        "grad_clip": 100.0,  # deliberate (see Config): the measured CPU runs used it
        "cnn_act": "elu",  # deliberate (see Config): the measured CPU runs used it
        "prefill": 5000,
        "pretrain": 100,
        "train_every": 500,
        "train_steps": 25,
        "num_envs": 4,
        "log_every": 2000,
        "eval_every": 50_000,
        "checkpoint_every": 20_000,
        "select_every": 5_000,
    },
    # For tests and smoke runs: a few hundred env steps in seconds.
    "tiny": {
        "deter": 16,
        "stoch": 4,
        "hidden": 16,
        "units": 16,
        "cnn_depth": 2,
        "lidar_embed": 16,
        "lidar_dec_units": [16],
        "occ_depth": 2,
        "z_pi": 8,
        "fusion_units": 16,
        "reward_layers": 1,
        "value_layers": 1,
        "actor_layers": 1,
        "grad_clip": 100.0,
        "cnn_act": "elu",
        "batch_size": 2,
        "batch_length": 8,
        "horizon": 3,
        "prefill": 100,
        "pretrain": 2,
        "train_every": 100,
        "train_steps": 2,
        "num_envs": 2,
        "max_episode_steps": 200,
        "eval_max_episode_steps": 100,
        "log_every": 100,
        "eval_every": 200,
        "video_frames": 5,
        "checkpoint_every": 200,
        "select_every": 200,
        "select_episodes": 2,
        "threads": 1,
    },
}
"""Named overrides of the Config defaults; explicit command-line flags override a preset."""

RESUME_MUTABLE = (
    "steps",
    "minutes",
    "resume",
    "logdir",
    "device",
    "threads",
    "omp_passive",
    "compile",
    "overlap",
    "log_every",
    "checkpoint_every",
    "keep_every",
    "eval_every",
    "eval_episodes",
    "eval_track",
    "video_frames",
)
"""Options a resume may change: how long, where and how fast the run goes on, and its side
evaluations (they play on their own random streams, so they never change what is learned).
Every other option is the run's: a resume takes it from config.json and refuses a flag that
gives it another value."""


def resolve_preset(preset: str, cuda_available: bool) -> str:
    """The concrete preset for `auto`: paper with a GPU, cpu without."""
    if preset == "auto":
        return "paper" if cuda_available else "cpu"
    return preset


def _cuda_available_without_torch() -> bool:
    """Whether a CUDA GPU is visible, judged without importing torch (which fixes threading)."""
    return Path("/dev/nvidia0").exists() or Path("/proc/driver/nvidia/version").exists()


HELP_GROUPS = {
    "agent": "run",
    "precision": "learner speed (all off is the reference path: dreamer/README.md, Performance)",
    "action_repeat": "environment",
    "progress_scale": "reward (each term's range: racesim.REWARD_RANGES)",
    "deter": "world model",
    "free_nats": "losses",
    "batch_size": "training",
    "horizon": "behavior (imagination)",
    "log_every": "logging and side evaluation",
    "select_every": "best-model selection",
}
"""The sections of `--help`: the Config field each one starts at (the fields in their order)."""


def build_parser() -> argparse.ArgumentParser:
    """An argparse parser with one flag per Config field, each showing its default, in the
    sections of HELP_GROUPS; a field with choices shows them as its metavar."""
    parser = argparse.ArgumentParser(
        prog=prog("dreamer.train", "dreamer-train"),
        description="Train a Dreamer agent on racesim. Defaults below are the paper preset; "
        "--preset overrides them (see dreamer/config.py PRESETS) and explicit flags override "
        "the preset. --resume continues the run in --logdir with its stored options.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    group: Any = parser
    for f in dataclasses.fields(Config):
        if f.name in HELP_GROUPS:
            group = parser.add_argument_group(HELP_GROUPS[f.name])
        flag = flag_of(f.name)
        default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
        helptext = f.metadata["help"]
        presets = [f"{p}: {v[f.name]}" for p, v in PRESETS.items() if f.name in v]
        if presets:
            helptext += " [" + "; ".join(presets) + "]"
        choices = f.metadata["choices"]
        metavar = "{" + ",".join(choices) + "}" if choices else f.name.rstrip("_").upper()
        if isinstance(default, bool):
            group.add_argument(
                flag,
                dest=f.name,
                action=argparse.BooleanOptionalAction,
                default=None,
                help=helptext + f" (default: {default})",
            )
        elif isinstance(default, list):
            group.add_argument(
                flag,
                dest=f.name,
                type=int,
                nargs="+",
                default=None,
                metavar=f.name.rstrip("_").upper(),
                help=helptext + f" (default: {default})",
            )
        else:
            group.add_argument(
                flag,
                dest=f.name,
                type=f.metadata["kind"] or type(default),
                default=None,
                metavar=metavar,
                help=helptext + f" (default: {default})",
            )
    return parser


def run_files(logdir: str | Path) -> list[Path]:
    """What a run has saved in `logdir`: config, checkpoints, replay episodes, metrics."""
    logdir = Path(logdir)
    names = ("config.json", "checkpoint.pt", "best.pt", "metrics.jsonl")
    found = [logdir / n for n in names if (logdir / n).exists()]
    replay = logdir / "replay"
    if replay.is_dir():
        found += sorted(replay.glob("*.npz"))
    return found


def resume_conflicts(stored: Config, given: dict[str, Any]) -> list[str]:
    """The options in `given` that would change the stored run, as `name=given (run: stored)`."""
    out = []
    for name, value in given.items():
        if name in RESUME_MUTABLE or not hasattr(stored, name):
            continue
        old = getattr(stored, name)
        if value != old:
            out.append(f"{flag_of(name)} {value!r} (the run has {old!r})")
    return out


def parse_config(argv: list[str] | None = None, cuda_available: bool | None = None) -> Config:
    """Parse the command line: Config defaults, then the preset, then explicit flags.

    With --resume and a logdir holding a run, the run's config.json replaces the defaults and
    the preset: only the RESUME_MUTABLE options may be given another value (ValueError naming
    every other flag that differs). --resume on an empty logdir starts the run.
    """
    args = build_parser().parse_args(argv)
    explicit = {k: v for k, v in vars(args).items() if v is not None}
    preset = explicit.get("preset", Config.preset)
    if cuda_available is None:
        cuda_available = _cuda_available_without_torch() and explicit.get("device") != "cpu"
    concrete = resolve_preset(preset, cuda_available)
    if concrete not in PRESETS:
        raise ValueError(f"preset {preset!r} is not one of {(*PRESETS, 'auto')}")
    if "preset" in explicit:
        explicit["preset"] = concrete
    if "steps" in explicit and "minutes" not in explicit:
        explicit["minutes"] = 0.0  # a step budget asked for is the budget
    if explicit.get("resume"):
        logdir = Path(explicit.get("logdir", Config.logdir))
        stored_path = logdir / "config.json"
        if stored_path.exists():
            stored = load_config(stored_path)
            conflicts = resume_conflicts(stored, explicit)
            if conflicts:
                raise ValueError(
                    f"--resume: the run in {logdir} was configured differently; refused "
                    f"flags: {'; '.join(conflicts)}. Leave them out to continue the run as "
                    f"configured (its config.json), or start a new run in another --logdir"
                )
            kept = {k: v for k, v in explicit.items() if k in RESUME_MUTABLE}
            cfg = Config(**{**dataclasses.asdict(stored), **kept})
            cfg.validate()
            return cfg
        saved = run_files(logdir)
        if saved:
            raise ValueError(
                f"--resume: {logdir} holds a run ({', '.join(p.name for p in saved[:3])}...) "
                f"but no config.json, so its options are unknown; restore {stored_path} or "
                "start a new run in another --logdir"
            )
    values = {**PRESETS[concrete], **explicit, "preset": concrete}
    cfg = Config(**values)
    cfg.validate()
    return cfg


LEGACY_FIELDS = {"cnn_act": "act"}
"""Fields added after runs were saved, each with the stored field that held its value then
(before cnn_act the CNNs used `act`)."""


def load_config(path: str | Path) -> Config:
    """Read and validate a config.json written by `Config.to_json`.

    Unknown keys are ignored; a field the file lacks (a run saved before the field existed)
    takes the value that run used: LEGACY_FIELDS, else its preset's value, else the default.
    Errors name the file.
    """
    from dreamer.fileio import UnreadableFileError, read_capped, reading  # noqa: PLC0415

    path = Path(path)
    data = read_capped(path, "run config")
    with reading(path, "run config"):
        values = json.loads(data)
    if not isinstance(values, dict):
        raise UnreadableFileError(
            f"run config {path} holds a JSON {type(values).__name__}, not an object"
        )
    known = {f.name for f in dataclasses.fields(Config)}
    values = {k: v for k, v in values.items() if k in known}
    preset = PRESETS.get(values.get("preset"), {})
    for name in known - set(values):
        if name in LEGACY_FIELDS and LEGACY_FIELDS[name] in values:
            values[name] = values[LEGACY_FIELDS[name]]
        elif name in preset:
            values[name] = preset[name]
    cfg = Config(**values)
    try:
        cfg.validate()
    except ValueError as err:
        raise ValueError(f"run config {path}: {err}") from None
    return cfg


def needed_sensors(cfg: Config) -> tuple[str, ...]:
    """Observation keys the agent encodes or decodes."""
    keys = ENCODED_SENSORS[cfg.agent] + DECODED_TARGETS[cfg.agent]
    return tuple(dict.fromkeys(keys))
