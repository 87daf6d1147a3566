"""The world model (encoders, RSSM, decoders, ELBO), and the Agent tying it to behavior learning."""

from __future__ import annotations

import io
import os
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor, nn

import racesim
from dreamer.behavior import Behavior
from dreamer.config import DECODED_TARGETS, ENCODED_SENSORS, POE_AGENTS, Config
from dreamer.fileio import atomic_write, regular_file
from dreamer.fusion import product_of_experts
from dreamer.networks import (
    CameraEncoder,
    ConvDecoder,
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


ISA_WITHOUT_BF16 = {
    "ONEDNN_MAX_CPU_ISA": {
        "SSE41", "AVX", "AVX2", "AVX2_VNNI", "AVX2_VNNI_2", "AVX512_CORE", "AVX512_CORE_VNNI",
    },
    "ATEN_CPU_CAPABILITY": {"default", "avx2"},
}  # fmt: skip
"""ISA caps (oneDNN's and ATen's environment variables) that rule out the bf16 kernels: with
one set, a CPU runs as one without AVX512-BF16/AMX would (the test suite's portable pass)."""


def bf16_fast_on_cpu() -> bool:
    """Whether bfloat16 matmuls are fast here: the CPU has AVX512-BF16 or AMX, and no ISA cap
    in the environment (`ISA_WITHOUT_BF16`) keeps torch from using them."""
    for var, capped in ISA_WITHOUT_BF16.items():
        if os.environ.get(var, "").strip() in capped | {v.upper() for v in capped}:
            return False
    cpu = torch.cpu
    return bool(
        getattr(cpu, "_is_avx512_bf16_supported", lambda: False)()
        or getattr(cpu, "_is_amx_tile_supported", lambda: False)()
    )


def resolve_precision(precision: str, device: torch.device) -> str:
    """The learner's arithmetic for `precision` on `device`: `auto` is bf16 where bfloat16 is
    fast (a CPU with AVX512-BF16 or AMX, `bf16_fast_on_cpu`, a CUDA GPU that supports bf16),
    fp32 elsewhere."""
    if precision != "auto":
        return precision
    if device.type == "cuda":
        return "bf16" if torch.cuda.is_bf16_supported() else "fp32"
    return "bf16" if bf16_fast_on_cpu() else "fp32"


_BACKWARD_THREAD: ThreadPoolExecutor | None = None


def _backward_thread() -> ThreadPoolExecutor:
    """The one worker thread that runs world-model backwards for `Agent.update` (`overlap`)."""
    global _BACKWARD_THREAD
    if _BACKWARD_THREAD is None:
        _BACKWARD_THREAD = ThreadPoolExecutor(1, thread_name_prefix="dreamer-backward")
    return _BACKWARD_THREAD


def resolve_device(name: str) -> str:
    """`auto` -> cuda when available, else cpu."""
    if name == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    if name == "cuda" and not torch.cuda.is_available():
        raise ValueError("device 'cuda' requested but torch.cuda.is_available() is False")
    return name


def on_backward_thread(fn: Callable[[], Any]) -> Future:
    """Run `fn` on the backward thread with the calling thread's intra-op thread count.

    OpenMP's and MKL's thread counts are per-thread settings (`omp_set_num_threads`,
    `mkl_set_num_threads_local`); torch applies its own count to a new thread only at the
    thread's first ATen parallel op, so a fresh worker runs the kernels before it (170 of the
    426 backward nodes of the lidar agent, its first matmuls among them) with the hardware
    default instead. MKL's sgemm splits its reduction by thread count on some CPUs (an Intel
    Xeon with AVX-512, not AMX), so there the overlapped backward gave other bits than the
    sequential one (issue 28). Setting the count first makes the worker run every kernel as
    the caller would, on every CPU.
    """
    threads = torch.get_num_threads()

    def job() -> Any:
        torch.set_num_threads(threads)
        return fn()

    return _backward_thread().submit(job)


class Agent(nn.Module):
    """World model + actor-critic, their optimizers, and the acting policy.

    Speed options (Config; each off gives the reference path, eager fp32 as written):
    `precision` (bf16 autocast of the wide matmuls and convolutions, see WorldModel),
    `channels_last` (the camera CNNs' memory layout) and `overlap` (the world model's backward
    on a second thread, see `update`; the same numbers either way).
    """

    def __init__(self, cfg: Config, device: torch.device | str = "cpu") -> None:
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
        eps = cfg.adam_eps
        self.model_opt = torch.optim.Adam(self.wm.parameters(), cfg.model_lr, eps=eps)
        self.actor_opt = torch.optim.Adam(self.behavior.actor.parameters(), cfg.actor_lr, eps=eps)
        self.value_opt = torch.optim.Adam(self.behavior.value.parameters(), cfg.value_lr, eps=eps)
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


def save_checkpoint(path: str | Path, agent: Agent, extra: dict[str, Any]) -> None:
    """Atomically write parameters, optimizer states and `extra` (dreamer.fileio.atomic_write:
    serialized in memory first, so a full disk is one OutputError naming the file, not torch's
    stream error, and no temp file is left)."""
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
    """Load a checkpoint with torch.load(weights_only=True); returns the remaining entries."""
    state = torch.load(
        regular_file(path, "checkpoint"), map_location=agent.device, weights_only=True
    )
    agent.load_state_dict(state.pop("agent"))
    agent.model_opt.load_state_dict(state.pop("model_opt"))
    agent.actor_opt.load_state_dict(state.pop("actor_opt"))
    agent.value_opt.load_state_dict(state.pop("value_opt"))
    agent.updates = int(state.pop("updates"))
    torch.set_rng_state(state.pop("torch_rng").cpu())
    return state
