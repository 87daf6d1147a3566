"""The world model: encoders, the product-of-experts fusion, the RSSM, decoders, reward and
continue heads, and its ELBO."""

from __future__ import annotations

from typing import Any

import torch
import torch.nn.functional as F
from torch import Tensor, nn

import racesim
from dreamer.config import DECODED_TARGETS, ENCODED_SENSORS, POE_AGENTS, Config
from dreamer.fusion import product_of_experts
from dreamer.networks import (
    CameraEncoder,
    DenseHead,
    LidarDecoder,
    LidarEncoder,
    bf16_autocast,
    camera_decoder,
    full_precision,
    half_squared_error,
    occupancy_decoder,
    scale_image,
    scale_lidar,
)
from dreamer.rssm import RSSM, State, kl_loss

LIDAR_RAYS: int = racesim.PRESETS["single"]["lidar"]["num_rays"]
"""Rays of the racesim LiDAR, as the simulator defines them (the observation contract; 1080)."""
ACT_DIM = 2
"""Action size: motor, steering."""


class WorldModel(nn.Module):
    """Encoders (+ PoE fusion for the multimodal agents), the RSSM, decoders, reward/continue.

    With `amp`, the encoders, decoders and heads (the wide matmuls and convolutions over all
    B x T steps) run in bfloat16 autocast and return fp32; the RSSM recurrence, the PoE, the
    distributions and the losses stay fp32.
    """

    def __init__(self, cfg: Config, amp: bool = False) -> None:
        super().__init__()
        self.cfg = cfg
        self.amp = amp
        self.sensors = ENCODED_SENSORS[cfg.agent]
        self.targets = DECODED_TARGETS[cfg.agent]
        self.poe = cfg.agent in POE_AGENTS
        z = cfg.z_pi
        self.encoders = nn.ModuleDict()
        self.experts = nn.ModuleDict()  # PoE: encoder output -> (mean, std) of z_pi
        embed = 0
        if "lidar" in self.sensors:
            out = 2 * z if self.poe else cfg.lidar_embed
            self.encoders["lidar"] = LidarEncoder(
                LIDAR_RAYS, cfg.units, cfg.lidar_layers, out, cfg.act
            )
            embed += out
        if "camera" in self.sensors:
            self.encoders["camera"] = CameraEncoder(cfg.cnn_depth, cfg.cnn_act)
            if self.poe:
                self.experts["camera"] = nn.Linear(self.encoders["camera"].out_dim, 2 * z)
            embed += self.encoders["camera"].out_dim
        embed = z if self.poe else embed
        self.rssm = RSSM(
            cfg.stoch,
            cfg.deter,
            cfg.hidden,
            ACT_DIM,
            embed,
            cfg.act,
            cfg.min_std,
            post_hidden=cfg.fusion_units if self.poe else None,
        )
        feat = self.rssm.feat_dim
        self.decoders = nn.ModuleDict()
        if "lidar" in self.targets:
            self.decoders["lidar"] = LidarDecoder(
                feat, list(cfg.lidar_dec_units), LIDAR_RAYS, cfg.act
            )
        if "camera" in self.targets:
            self.decoders["camera"] = camera_decoder(feat, cfg.cnn_depth, cfg.cnn_act)
        if "occupancy" in self.targets:
            self.decoders["occupancy"] = occupancy_decoder(feat, cfg.occ_depth, cfg.cnn_act)
        self.reward_head = DenseHead(feat, cfg.units, cfg.reward_layers, cfg.act)
        self.cont_head = (
            DenseHead(feat, cfg.units, cfg.reward_layers, cfg.act) if cfg.pcont else None
        )

    # -- encoding -------------------------------------------------------------------------------
    def _autocast(self) -> Any:
        """bf16 autocast where `amp` (see the class doc) in gradient-recording (training) passes,
        else a no-op: acting and evaluation batches are too small to gain from bf16."""
        return bf16_autocast(self.amp and torch.is_grad_enabled(), next(self.parameters()).device)

    def _encode(self, name: str, obs: dict[str, Tensor]) -> Tensor:
        """One modality's encoder output (..., E_m) in fp32 (PoE: its expert's 2 z_pi)."""
        with self._autocast():
            x = self.encoders[name](obs[name])  # (..., E)
            if name in self.experts:
                x = self.experts[name](x)  # (..., 2 z)
        return full_precision(x)

    def experts_of(self, obs: dict[str, Tensor]) -> tuple[Tensor, Tensor]:
        """PoE agents: per-modality Gaussian experts, means and stds each (K, ..., z_pi)."""
        means, stds = [], []
        for name in self.sensors:
            mean, std = self._encode(name, obs).chunk(2, -1)  # (..., z) each
            means.append(mean)
            stds.append(F.softplus(std.contiguous()) + self.cfg.min_std)
        return torch.stack(means), torch.stack(stds)  # (K, ..., z)

    def embed(self, obs: dict[str, Tensor], only: tuple[str, ...] | None = None) -> Tensor:
        """Observation embedding (..., E); `only` keeps just those modalities (others absent).

        PoE agents: z_pi sampled from the product of the present experts and the prior expert.
        Other agents: absent modalities are zeroed in the concatenated embedding.
        obs["camera"] is uint8 pixels or their `scale_image` (the ELBO scales them once).
        """
        if self.poe:
            means, stds = self.experts_of(obs)  # (K, ..., z)
            present = None
            if only is not None:
                keep = torch.tensor([s in only for s in self.sensors], device=means.device)
                present = keep.view(-1, *([1] * (means.dim() - 2))).expand(means.shape[:-1])
            mean, std = product_of_experts(means, stds, present)  # (..., z)
            return mean + std * torch.randn_like(std)  # (..., z) z_pi
        parts = []
        for name in self.sensors:
            e = self._encode(name, obs)  # (..., E_m)
            parts.append(e if only is None or name in only else torch.zeros_like(e))
        return torch.cat(parts, -1)  # (..., E)

    def reward(self, feat: Tensor) -> Tensor:
        """Predicted reward mean, (...)."""
        with self._autocast():
            return full_precision(self.reward_head(feat))

    def cont_logit(self, feat: Tensor) -> Tensor:
        """Logit of the probability that the episode continues, (...) (needs the cont head)."""
        with self._autocast():
            return full_precision(self.cont_head(feat))

    def cont(self, feat: Tensor) -> Tensor:
        """Predicted probability that the episode continues, (...)."""
        if self.cont_head is None:
            return torch.ones(feat.shape[:-1], device=feat.device)
        return torch.sigmoid(self.cont_logit(feat))

    def decode(self, name: str, feat: Tensor, fp32: bool = True) -> Tensor:
        """Decoder `name` on (..., F) model states; fp32 output, or bf16 under `amp` when not
        `fp32` (for `half_squared_error`, which promotes it on the fly)."""
        with self._autocast():
            out = self.decoders[name](feat)
        return full_precision(out) if fp32 else out

    def img_step(self, state: State, action: Tensor) -> State:
        """One imagined step of the prior."""
        return self.rssm.img_step(state, action)

    def feat(self, state: State) -> Tensor:
        """Model state fed to heads and the actor, (..., S + D)."""
        return RSSM.feat(state)

    # -- the ELBO ------------------------------------------------------------------------------
    def _scale_camera(self, batch: dict[str, Tensor]) -> dict[str, Tensor]:
        """The batch with its camera pixels scaled once, for the encoder and the target."""
        uses_camera = "camera" in self.sensors or "camera" in self.decoders
        if uses_camera and batch["camera"].dtype == torch.uint8:
            batch = {**batch, "camera": scale_image(batch["camera"])}  # (B, T, 3, 64, 64)
        return batch

    def elbo_terms(self, batch: dict[str, Tensor], only: tuple[str, ...] | None = None):
        """Negative ELBO terms for one modality subset; returns (loss, post, metrics)."""
        cfg = self.cfg
        batch = self._scale_camera(batch)
        embed = self.embed(batch, only)  # (B, T, E)
        post, prior = self.rssm.observe(embed, batch["action"], batch["is_first"])
        feat = RSSM.feat(post)  # (B, T, S + D)
        kl, raw_kl = kl_loss(post, prior, cfg.free_nats)
        metrics = {"kl": raw_kl}
        loss = cfg.kl_scale * kl
        steps = feat.shape[0] * feat.shape[1]  # B T: the losses are sums per step, mean over steps
        # Unit-variance Normal log-likelihoods, written as 0.5 * squared error (constants dropped).
        if "lidar" in self.decoders:
            pred = self.decode("lidar", feat, fp32=False)  # (B, T, 1080)
            nll = half_squared_error(pred, scale_lidar(batch["lidar"])) / steps
            metrics["lidar_loss"] = nll
            loss = loss + cfg.beta_lidar * nll
        if "camera" in self.decoders:
            pred = self.decode("camera", feat, fp32=False)  # (B, T, 3, 64, 64)
            nll = half_squared_error(pred, batch["camera"]) / steps
            metrics["camera_loss"] = nll
            loss = loss + cfg.beta_camera * nll
        if "occupancy" in self.decoders:
            logits = self.decode("occupancy", feat).squeeze(-3)  # (B, T, 64, 64)
            target = batch["occupancy"].float()  # (B, T, 64, 64)
            nll = F.binary_cross_entropy_with_logits(logits, target, reduction="sum") / steps
            metrics["occupancy_loss"] = nll
            loss = loss + cfg.beta_occupancy * nll
        reward_nll = 0.5 * (self.reward(feat) - batch["reward"]).pow(2).mean()
        metrics["reward_loss"] = reward_nll
        loss = loss + reward_nll
        if self.cont_head is not None:
            target = 1.0 - batch["is_terminal"].float()  # (B, T)
            cont_nll = F.binary_cross_entropy_with_logits(self.cont_logit(feat), target)
            metrics["cont_loss"] = cont_nll
            loss = loss + cfg.pcont_scale * cont_nll
        return loss, post, metrics

    def loss(self, batch: dict[str, Tensor]) -> tuple[Tensor, State, dict[str, Tensor]]:
        """World-model loss: -ELBO(all), plus -ELBO(each modality alone) with MVAE subsampling."""
        batch = self._scale_camera(batch)
        loss, post, metrics = self.elbo_terms(batch)
        if self.cfg.mvae:
            for name in self.sensors:
                sub, _, sub_metrics = self.elbo_terms(batch, only=(name,))
                loss = loss + sub
                metrics[f"mvae_{name}_loss"] = sub
        metrics["model_loss"] = loss
        return loss, post, metrics
