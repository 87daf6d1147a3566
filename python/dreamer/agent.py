"""The Agent: the world model and the actor-critic, their optimizers, one update, and the acting
policy; the map between the actor's [-1, 1] actions and the env's box."""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor, nn

from dreamer.behavior import Behavior
from dreamer.compute import on_backward_thread, resolve_precision
from dreamer.config import Config
from dreamer.networks import (
    CameraEncoder,
    ConvDecoder,
)
from dreamer.rssm import RSSM, State
from dreamer.world_model import ACT_DIM, WorldModel

ACTING_ONLY = (
    "this Agent was built to act only (Agent(train=False), as load_agent builds it for "
    "evaluation): it has no optimizers, so it cannot update or save a checkpoint"
)


class Agent(nn.Module):
    """World model + actor-critic, their optimizers, and the acting policy.

    Speed options (Config; each off gives the reference path, eager fp32 as written):
    `precision` (bf16 autocast of the wide matmuls and convolutions, see WorldModel),
    `channels_last` (the camera CNNs' memory layout) and `overlap` (the world model's backward
    on a second thread, see `update`; the same numbers either way).
    """

    def __init__(self, cfg: Config, device: torch.device | str = "cpu", train: bool = True) -> None:
        """`train=False` builds an agent that only acts (evaluation): no optimizers, which also
        spares the process torch's import of its compiler stack (~2.5 s on a 2-core CPU), which
        every `torch.optim` optimizer's first construction pulls in."""
        super().__init__()
        self.cfg = cfg
        self.device = torch.device(device)
        self.precision = resolve_precision(cfg.precision, self.device)
        amp = self.precision == "bf16"
        self.wm = WorldModel(cfg, amp=amp)
        self.behavior = Behavior(cfg, self.wm.rssm.feat_dim, ACT_DIM, amp=amp)
        self.to(self.device)
        if cfg.channels_last:
            for module in (*self.wm.encoders.values(), *self.wm.decoders.values()):
                if isinstance(module, CameraEncoder | ConvDecoder):
                    module.to(memory_format=torch.channels_last)
                if isinstance(module, ConvDecoder):
                    module.channels_last = True
        self.model_opt = self.actor_opt = self.value_opt = None
        if train:
            eps = cfg.adam_eps
            self.model_opt = torch.optim.Adam(self.wm.parameters(), cfg.model_lr, eps=eps)
            self.actor_opt = torch.optim.Adam(
                self.behavior.actor.parameters(), cfg.actor_lr, eps=eps
            )
            self.value_opt = torch.optim.Adam(
                self.behavior.value.parameters(), cfg.value_lr, eps=eps
            )
        self._wm_loss = self.wm.loss
        if cfg.compile and self.device.type == "cuda":
            self._wm_loss = torch.compile(self.wm.loss)
        self.overlap = cfg.overlap and self.device.type == "cpu"
        self.updates = 0

    def host_tensors(self, batch: dict[str, np.ndarray]) -> dict[str, Tensor]:
        """Numpy replay batch -> CPU tensors sharing its memory, copied into pinned memory when
        the agent is on CUDA (for asynchronous copies). Safe on a background thread."""
        tensors = {k: torch.as_tensor(v) for k, v in batch.items()}
        if self.device.type == "cuda":
            tensors = {k: v.pin_memory() for k, v in tensors.items()}
        return tensors

    def to_tensors(self, batch: dict[str, np.ndarray] | dict[str, Tensor]) -> dict[str, Tensor]:
        """Replay batch (numpy or `host_tensors`) -> tensors on the agent's device (images stay
        uint8); host-to-device copies are asynchronous from pinned memory."""
        if any(isinstance(v, np.ndarray) for v in batch.values()):
            batch = self.host_tensors(batch)
        return {k: v.to(self.device, non_blocking=True) for k, v in batch.items()}

    def train_step(self, batch: dict[str, np.ndarray] | dict[str, Tensor]) -> dict[str, float]:
        """One update (`update`); returns scalar metrics.

        `batch`: a replay sample (numpy), its `host_tensors`, or tensors on the device.
        """
        metrics = self.update(self.to_tensors(batch))
        self.updates += 1
        # One device-to-host transfer for all the scalars (one sync on CUDA, not one each).
        values = torch.stack([v.detach().float() for v in metrics.values()]).tolist()
        return dict(zip(metrics, values, strict=True))

    def world_model_loss(self, data: dict[str, Tensor]) -> tuple[Tensor, State, dict[str, Tensor]]:
        """The world model's loss on a device batch: (loss, posterior (B, T, ...), metrics)."""
        try:
            return self._wm_loss(data)
        except Exception:  # torch.compile failure: fall back to eager for good
            if self._wm_loss is self.wm.loss:
                raise
            self._wm_loss = self.wm.loss
            return self._wm_loss(data)

    def update(self, data: dict[str, Tensor]) -> dict[str, Tensor]:
        """One world-model step and one actor-critic step on a device batch; returns metrics.

        Dreamer's order (danijar/dreamer, racing_dreamer): all three losses come from the same
        parameters before any optimizer steps, so the actor imagines from every posterior state
        (B T starts) through the world model that inferred them. The world model's backward
        and the actor-critic's gradients read the same parameters and write disjoint gradients,
        so with `overlap` (CPU) the backward runs on a second thread meanwhile: the same
        numbers, bit for bit, in about the time of the longer of the two.
        """
        if self.model_opt is None:
            raise RuntimeError(ACTING_ONLY)
        loss, post, metrics = self.world_model_loss(data)
        self.model_opt.zero_grad(set_to_none=True)
        start = Behavior.starts(post)  # (B T, ...)
        backward = on_backward_thread(loss.backward) if self.overlap else None
        try:
            if backward is None:
                loss.backward()
            metrics.update(self.behavior.gradients(start, self.wm))
        finally:
            if backward is not None:
                backward.result()  # waits (and re-raises) before any parameter changes
        metrics["model_grad_norm"] = nn.utils.clip_grad_norm_(
            self.wm.parameters(), self.cfg.grad_clip
        )
        self.model_opt.step()
        metrics.update(self.behavior.step(self.actor_opt, self.value_opt))
        return metrics

    def initial_policy_state(self, n: int) -> tuple[State, Tensor]:
        """Zero latent and previous action for `n` environments."""
        return self.wm.rssm.initial(n, self.device), torch.zeros(n, ACT_DIM, device=self.device)

    @torch.no_grad()
    def policy(
        self,
        obs: dict[str, np.ndarray],
        state: tuple[State, Tensor] | None,
        is_first: np.ndarray,
        explore: bool,
        drop: tuple[str, ...] = (),
    ) -> tuple[np.ndarray, tuple[State, Tensor]]:
        """Act for a batch of N envs: returns actions in [-1, 1]^2 (N, 2) and the new state.

        is_first (N,) resets the latent where an episode starts; `drop` removes sensors.
        """
        n = len(is_first)
        if state is None:
            state = self.initial_policy_state(n)
        latent, prev_action = state
        keep = torch.as_tensor(1.0 - is_first.astype(np.float32), device=self.device)[:, None]
        latent = {k: v * keep for k, v in latent.items()}
        prev_action = prev_action * keep  # (N, 2)
        data = {k: torch.as_tensor(obs[k], device=self.device) for k in self.wm.sensors}
        only = tuple(s for s in self.wm.sensors if s not in drop) if drop else None
        embed = self.wm.embed(data, only)  # (N, E)
        latent, _ = self.wm.rssm.obs_step(latent, prev_action, embed)
        feat = RSSM.feat(latent)  # (N, F)
        if explore:
            action = self.behavior.actor(feat).sample()  # (N, 2)
            action = action + self.cfg.expl_noise * torch.randn_like(action)
            action = action.clamp(-1.0, 1.0)
        else:
            action = self.behavior.actor.mode(feat)  # (N, 2)
        return action.cpu().numpy(), (latent, action)


def to_env_action(action: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """Map actions in [-1, 1] onto the env's box [low, high] (the simulator's one map)."""
    import racesim

    return racesim.unit_to_box(action, low, high)


def from_env_action(action: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """Inverse of to_env_action: the env's box onto [-1, 1] (clamped)."""
    import racesim

    return racesim.box_to_unit(action, low, high)
