"""Checkpoint I/O: a run's parameters, optimizer states and RNG in one atomically written file;
finding the checkpoint and config of a run folder or a kept model; rebuilding its Agent."""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import torch

from dreamer.agent import ACTING_ONLY, Agent
from dreamer.config import Config, load_config
from dreamer.fileio import atomic_write, regular_file


def save_checkpoint(path: str | Path, agent: Agent, extra: dict[str, Any]) -> None:
    """Atomically write parameters, optimizer states and `extra` (dreamer.fileio.atomic_write:
    serialized in memory first, so a full disk is one OutputError naming the file, not torch's
    stream error, and no temp file is left)."""
    if agent.model_opt is None:
        raise RuntimeError(ACTING_ONLY)
    path = Path(path)
    state = {
        "agent": agent.state_dict(),
        "model_opt": agent.model_opt.state_dict(),
        "actor_opt": agent.actor_opt.state_dict(),
        "value_opt": agent.value_opt.state_dict(),
        "updates": agent.updates,
        "torch_rng": torch.get_rng_state(),
        **extra,
    }
    buffer = io.BytesIO()
    torch.save(state, buffer)
    data = buffer.getbuffer()
    atomic_write(path, lambda tmp: tmp.write_bytes(data), "checkpoint")


def load_checkpoint(path: str | Path, agent: Agent) -> dict[str, Any]:
    """Load a checkpoint with torch.load(weights_only=True); returns the remaining entries.
    An agent built to act only (`Agent(train=False)`) takes the weights, not the optimizer
    states."""
    state = torch.load(
        regular_file(path, "checkpoint"), map_location=agent.device, weights_only=True
    )
    agent.load_state_dict(state.pop("agent"))
    for name in ("model_opt", "actor_opt", "value_opt"):
        opt_state = state.pop(name)
        if getattr(agent, name) is not None:
            getattr(agent, name).load_state_dict(opt_state)
    agent.updates = int(state.pop("updates"))
    torch.set_rng_state(state.pop("torch_rng").cpu())
    return state


def find_checkpoint(path: str | Path) -> tuple[Path, Path]:
    """(checkpoint.pt, config.json) of a run directory, of a checkpoint file beside its config,
    or of a model the run kept in its `kept/` folder."""
    from dreamer.runfolder import KEPT_DIR

    path = Path(path)
    ckpt = path / "checkpoint.pt" if path.is_dir() else path
    config = ckpt.parent / "config.json"
    if ckpt.parent.name == KEPT_DIR and not config.is_file():  # a model a run kept at a budget
        config = ckpt.parent.parent / "config.json"
    if not ckpt.is_file():
        raise FileNotFoundError(f"no checkpoint at {ckpt} (give a run directory or a .pt file)")
    if not config.is_file():
        raise FileNotFoundError(f"checkpoint {ckpt} has no config.json beside it ({config})")
    return ckpt, config


def load_agent(path: str | Path, device: str = "cpu", overrides: dict[str, Any] | None = None):
    """Rebuild the Agent of a run from its config.json and load its checkpoint's weights, as
    an agent that acts only (no optimizers: evaluation and analysis never update it).

    `overrides` replaces config fields that do not change the network shapes (e.g. `horizon`).
    Returns (agent, cfg).
    """
    ckpt, config = find_checkpoint(path)
    cfg: Config = load_config(config)
    for k, v in (overrides or {}).items():
        if not hasattr(cfg, k):
            raise ValueError(f"unknown config field {k!r} to override")
        setattr(cfg, k, v)
    agent = Agent(cfg, device, train=False)
    load_checkpoint(ckpt, agent)
    agent.eval()
    return agent, cfg
