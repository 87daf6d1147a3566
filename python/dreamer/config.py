"""Typed configuration of the Dreamer agent, its presets, and the command line built from them.

This module never imports torch: `train.py` and `bench.py` parse the config first and set the
threading environment (OMP_WAIT_POLICY) before torch is loaded.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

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

PRECISIONS = ("auto", "fp32", "bf16")
"""Learner arithmetic choices (`--precision`)."""


def _f(default: Any, help: str) -> Any:
    """A dataclass field carrying its help text."""
    if isinstance(default, list | dict):
        return field(default_factory=lambda: default, metadata={"help": help})
    return field(default=default, metadata={"help": help})


@dataclass
class Config:
    """Every option of `python -m dreamer.train`; defaults are racing_dreamer's (paper preset)."""

    # run
    agent: str = _f("multimodal", f"agent variant, one of {', '.join(AGENTS)}")
    preset: str = _f("auto", "paper | cpu | tiny | auto (paper with a GPU, cpu without)")
    env: str = _f("auto", "auto (racesim.RaceVectorEnv) | racesim | fake (tests only)")
    track: str = _f("training", "training track (shipped name or track file)")
    eval_track: str = _f("", "evaluation track (empty: the training track)")
    scenario: str = _f("single", "single | obstacles | head_to_head")
    steps: int = _f(2_000_000, "total physics steps to collect (action repeat counted)")
    num_envs: int = _f(4, "parallel environments for collection")
    seed: int = _f(0, "random seed")
    logdir: str = _f("runs/dreamer", "log directory: config, replay, checkpoint, metrics, videos")
    device: str = _f("auto", "auto | cpu | cuda")
    resume: bool = _f(False, "continue from logdir/checkpoint.pt with the stored replay")
    threads: int = _f(0, "torch intra-op threads (0: measured best, see resolved_threads)")
    omp_passive: bool = _f(True, "set OMP_WAIT_POLICY=PASSIVE before torch is imported")
    compile: bool = _f(False, "torch.compile the world model (CUDA only; falls back on error)")
    # learner speed options; all off (--precision fp32 --no-channels-last --no-prefetch) is the
    # reference path, eager fp32 as written (see dreamer/README.md, "Performance")
    precision: str = _f(
        "auto",
        "fp32 | bf16 (encoders, decoders and heads in bfloat16 autocast; recurrences, PoE and "
        "losses fp32) | auto (bf16 on CPUs with AVX512-BF16 or AMX and bf16 GPUs, else fp32)",
    )
    channels_last: bool = _f(True, "camera CNNs in channels-last memory layout")
    prefetch: bool = _f(True, "sample the next replay batch on a background thread")
    # env
    action_repeat: int = _f(0, "physics steps per action (0: 8 for lidar agents, 4 otherwise)")
    max_episode_steps: int = _f(2000, "physics steps per training episode (20 s)")
    eval_max_episode_steps: int = _f(4000, "physics steps per evaluation episode (40 s)")
    # world model
    deter: int = _f(200, "GRU deterministic state size")
    stoch: int = _f(30, "Gaussian stochastic state size")
    hidden: int = _f(200, "RSSM hidden layer size")
    units: int = _f(400, "MLP units of encoders and heads")
    act: str = _f("elu", "activation: elu | silu | relu")
    min_std: float = _f(0.1, "lower bound of the latent standard deviations")
    cnn_depth: int = _f(32, "camera CNN depth (channels 1x, 2x, 4x, 8x)")
    lidar_layers: int = _f(2, "LiDAR encoder hidden layers")
    lidar_embed: int = _f(400, "LiDAR encoder output size (non-PoE variants)")
    lidar_dec_units: list = _f([256, 512], "LiDAR decoder hidden layer sizes")
    occ_depth: int = _f(32, "occupancy decoder transposed-conv depth (32, 16, 8, 1 by default)")
    z_pi: int = _f(1080, "PoE intermediate latent size (200 / 514 / 1024 / 1080)")
    fusion_units: int = _f(400, "units of the second encoder fusing z_pi with h_t")
    reward_layers: int = _f(2, "reward head layers")
    value_layers: int = _f(3, "value head layers")
    actor_layers: int = _f(4, "actor layers")
    pcont: bool = _f(True, "learn a continue head (episodes end on collision)")
    # loss
    free_nats: float = _f(3.0, "free nats of the KL term")
    kl_scale: float = _f(1.0, "beta_KL")
    beta_lidar: float = _f(1.0, "beta of the LiDAR reconstruction")
    beta_camera: float = _f(1.0, "beta of the camera reconstruction")
    beta_occupancy: float = _f(1.0, "beta of the occupancy-map reconstruction")
    pcont_scale: float = _f(10.0, "weight of the continue-head loss")
    mvae: bool = _f(False, "MVAE subsampling: ELBO(all) + ELBO(each modality alone), PoE agents")
    # training
    batch_size: int = _f(50, "sequences per batch")
    batch_length: int = _f(50, "steps per sequence")
    model_lr: float = _f(6e-4, "world-model learning rate (Adam)")
    actor_lr: float = _f(8e-5, "actor learning rate")
    value_lr: float = _f(8e-5, "value learning rate")
    grad_clip: float = _f(100.0, "gradient norm clip")
    adam_eps: float = _f(1e-7, "Adam epsilon")
    prefill: int = _f(5000, "physics steps of uniform random actions before training")
    replay_capacity: int = _f(
        1_000_000,
        "agent steps of replay kept in memory, oldest episodes out first (0: unbounded); "
        "a multimodal step is ~17 KB",
    )
    pretrain: int = _f(100, "updates once the prefill is collected")
    train_every: int = _f(1000, "physics steps between training phases")
    train_steps: int = _f(100, "updates per training phase")
    # behavior
    horizon: int = _f(15, "imagination horizon")
    gamma: float = _f(0.99, "discount")
    lambda_: float = _f(0.95, "lambda of the lambda-returns")
    actor_init_std: float = _f(5.0, "actor initial standard deviation (pre-tanh)")
    actor_entropy: float = _f(0.0, "actor entropy bonus")
    expl_noise: float = _f(0.3, "Gaussian exploration noise on the [-1, 1] action")
    # logging
    log_every: int = _f(1000, "physics steps between scalar logs")
    eval_every: int = _f(50_000, "physics steps between evaluation episodes (0: never)")
    eval_episodes: int = _f(1, "evaluation episodes each time")
    video_frames: int = _f(100, "frames of the evaluation video (0: no video)")
    checkpoint_every: int = _f(10_000, "physics steps between checkpoints")

    def resolved_action_repeat(self) -> int:
        """Action repeat: the explicit value, else 8 for LiDAR-only agents and 4 otherwise."""
        if self.action_repeat > 0:
            return self.action_repeat
        return 8 if self.agent in ("lidar", "lidar-map") else 4

    def resolved_threads(self) -> int:
        """Torch threads: the explicit value; else 1 on CPU presets and 0 (torch's default) for
        the paper preset (a GPU). One thread was measured fastest for the fast learner on 2
        shared cores, for the MLP-only and the camera agents alike (2 passive threads 1.3-1.5x
        and 2 spinning ones 13-18x slower per update; dreamer/README.md, "Performance")."""
        if self.threads > 0:
            return self.threads
        return 0 if self.preset == "paper" else 1

    def validate(self) -> None:
        """Raise ValueError naming the first option with a value outside what is allowed."""
        if self.agent not in AGENTS:
            raise ValueError(f"agent {self.agent!r} is not one of {AGENTS}")
        if self.preset not in (*PRESETS, "auto"):
            raise ValueError(f"preset {self.preset!r} is not one of {(*PRESETS, 'auto')}")
        if self.env not in ("auto", "racesim", "fake"):
            raise ValueError(f"env {self.env!r} is not one of ('auto', 'racesim', 'fake')")
        if self.device not in ("auto", "cpu", "cuda"):
            raise ValueError(f"device {self.device!r} is not one of ('auto', 'cpu', 'cuda')")
        if self.precision not in PRECISIONS:
            raise ValueError(f"precision {self.precision!r} is not one of {PRECISIONS}")
        if self.act not in ("elu", "silu", "relu"):
            raise ValueError(f"act {self.act!r} is not one of ('elu', 'silu', 'relu')")
        if self.mvae and self.agent not in POE_AGENTS:
            raise ValueError(
                f"mvae needs a product-of-experts agent {POE_AGENTS}, got {self.agent!r}"
            )
        for name in (
            "steps",
            "num_envs",
            "batch_size",
            "batch_length",
            "horizon",
            "deter",
            "stoch",
        ):
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)}")
        if self.replay_capacity < 0:
            raise ValueError(
                f"replay_capacity must be >= 0 (0: unbounded), got {self.replay_capacity}"
            )
        if not 0.0 < self.gamma <= 1.0 or not 0.0 <= self.lambda_ <= 1.0:
            raise ValueError(
                f"gamma {self.gamma} must be in (0, 1], lambda {self.lambda_} in [0, 1]"
            )

    def to_json(self) -> str:
        """The effective configuration as JSON (saved in the logdir)."""
        return json.dumps(dataclasses.asdict(self), indent=2, sort_keys=True)


PRESETS: dict[str, dict[str, Any]] = {
    "paper": {},
    # Sized for a 2-core CPU: small MLPs, batch 16 x 32, frequent short training phases.
    "cpu": {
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
        "prefill": 5000,
        "pretrain": 100,
        "train_every": 500,
        "train_steps": 25,
        "num_envs": 4,
        "log_every": 2000,
        "eval_every": 50_000,
        "checkpoint_every": 20_000,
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
        "threads": 1,
    },
}
"""Named overrides of the Config defaults; explicit command-line flags override a preset."""


def resolve_preset(preset: str, cuda_available: bool) -> str:
    """The concrete preset for `auto`: paper with a GPU, cpu without."""
    if preset == "auto":
        return "paper" if cuda_available else "cpu"
    return preset


def _cuda_available_without_torch() -> bool:
    """Whether a CUDA GPU is visible, judged without importing torch (which fixes threading)."""
    return Path("/dev/nvidia0").exists() or Path("/proc/driver/nvidia/version").exists()


def build_parser() -> argparse.ArgumentParser:
    """An argparse parser with one flag per Config field, each showing its default."""
    parser = argparse.ArgumentParser(
        prog="python -m dreamer.train",
        description="Train a Dreamer agent on racesim. Defaults below are the paper preset; "
        "--preset overrides them (see dreamer/config.py PRESETS) and explicit flags override "
        "the preset.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    for f in dataclasses.fields(Config):
        flag = "--" + f.name.rstrip("_").replace("_", "-")
        default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
        helptext = f.metadata["help"]
        presets = [f"{p}: {v[f.name]}" for p, v in PRESETS.items() if f.name in v]
        if presets:
            helptext += " [" + "; ".join(presets) + "]"
        if isinstance(default, bool):
            parser.add_argument(
                flag,
                dest=f.name,
                action=argparse.BooleanOptionalAction,
                default=None,
                help=helptext + f" (default: {default})",
            )
        elif isinstance(default, list):
            parser.add_argument(
                flag,
                dest=f.name,
                type=int,
                nargs="+",
                default=None,
                help=helptext + f" (default: {default})",
            )
        else:
            parser.add_argument(
                flag,
                dest=f.name,
                type=type(default),
                default=None,
                help=helptext + f" (default: {default})",
            )
    return parser


def parse_config(argv: list[str] | None = None, cuda_available: bool | None = None) -> Config:
    """Parse the command line: Config defaults, then the preset, then explicit flags."""
    args = build_parser().parse_args(argv)
    explicit = {k: v for k, v in vars(args).items() if v is not None}
    preset = explicit.get("preset", Config.preset)
    if cuda_available is None:
        cuda_available = _cuda_available_without_torch() and explicit.get("device") != "cpu"
    concrete = resolve_preset(preset, cuda_available)
    if concrete not in PRESETS:
        raise ValueError(f"preset {preset!r} is not one of {(*PRESETS, 'auto')}")
    values = {**PRESETS[concrete], **explicit, "preset": concrete}
    cfg = Config(**values)
    cfg.validate()
    return cfg


def load_config(path: str | Path) -> Config:
    """Read a config.json written by `Config.to_json`."""
    values = json.loads(Path(path).read_text())
    known = {f.name for f in dataclasses.fields(Config)}
    return Config(**{k: v for k, v in values.items() if k in known})
