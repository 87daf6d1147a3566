"""Encoders, decoders and heads: LiDAR MLPs, camera CNNs, occupancy decoder, dense heads, actor."""

from __future__ import annotations

import contextlib
import math
from typing import Any

import torch
import torch.nn.functional as F
from torch import Tensor, nn
from torch.distributions import Independent, Normal, TanhTransform, TransformedDistribution

import racesim

LIDAR_MAX_M: float = racesim.PRESETS["single"]["lidar"]["max_range_m"]
"""LiDAR range used for scaling, meters, as the simulator defines it (15): the input is
r / 15 - 0.5 (racing_dreamer)."""

ACTIVATIONS = {"elu": nn.ELU, "silu": nn.SiLU, "relu": nn.ReLU}
"""Activation names accepted by the config."""


def mlp(inp: int, units: int, layers: int, out: int | None, act: str = "elu") -> nn.Sequential:
    """`layers` hidden Linear+activation layers of `units`, then an optional linear output."""
    mods: list[nn.Module] = []
    for _ in range(layers):
        mods += [nn.Linear(inp, units), ACTIVATIONS[act]()]
        inp = units
    if out is not None:
        mods.append(nn.Linear(inp, out))
    return nn.Sequential(*mods)


def scale_lidar(ranges: Tensor) -> Tensor:
    """Scale LiDAR ranges in meters to about [-0.5, 0.5] (racing_dreamer's r / 15 - 0.5)."""
    return ranges / LIDAR_MAX_M - 0.5


def scale_image(image: Tensor) -> Tensor:
    """uint8 RGB (..., 64, 64, 3) -> float (..., 3, 64, 64) in [-0.5, 0.5].

    The result has channels-last strides (a view of the HWC pixels), what the CNNs run best on.
    """
    return image.float().div_(255.0).sub_(0.5).movedim(-1, -3)  # in place: one allocation


def bf16_autocast(enabled: bool, device: torch.device) -> contextlib.AbstractContextManager:
    """bfloat16 autocast on `device` where `enabled` (on CPU: AVX512-BF16 / AMX matmuls and
    convolutions, fp32 accumulation), else a no-op. Callers cast the results back to fp32."""
    if not enabled:
        return contextlib.nullcontext()
    return torch.autocast(device.type, dtype=torch.bfloat16)


def full_precision(x: Tensor) -> Tensor:
    """An autocast result back in fp32 (a bf16 / fp16 tensor); other dtypes unchanged."""
    return x.float() if x.dtype in (torch.bfloat16, torch.float16) else x


class _HalfSquaredError(torch.autograd.Function):
    """0.5 * sum((pred - target)^2) in fp32; backward (pred - target) * g from the saved error."""

    @staticmethod
    def forward(ctx: Any, pred: Tensor, target: Tensor) -> Tensor:
        error = torch.sub(pred, target)  # fp32 (a bf16 pred is promoted on the fly)
        ctx.pred_dtype = pred.dtype
        ctx.save_for_backward(error)
        return 0.5 * error.square().sum()  # cascade summation: accurate to fp32 rounding

    @staticmethod
    def backward(ctx: Any, grad: Tensor) -> tuple[Tensor, None]:
        (error,) = ctx.saved_tensors
        return (error * grad).to(ctx.pred_dtype), None


def half_squared_error(pred: Tensor, target: Tensor) -> Tensor:
    """0.5 * sum((pred - target)^2) over every element (the negative log-likelihood of a
    unit-variance Normal without its constant), in fp32 whatever pred's dtype; the target gets
    no gradient. One pass for the error, one for its sum; the backward reuses the error."""
    return _HalfSquaredError.apply(pred, target)


def _fold(x: Tensor, event_dims: int) -> tuple[Tensor, tuple[int, ...]]:
    """Flatten all leading batch dims into one: (..., *event) -> (N, *event)."""
    lead = x.shape[: x.dim() - event_dims]
    return x.reshape(-1, *x.shape[x.dim() - event_dims :]), tuple(lead)


class LidarEncoder(nn.Module):
    """MLP over the scaled 1080-ray scan."""

    def __init__(self, rays: int, units: int, layers: int, out: int, act: str) -> None:
        super().__init__()
        self.net = mlp(rays, units, layers, out, act)
        self.out_dim = out

    def forward(self, lidar: Tensor) -> Tensor:
        """(..., 1080) meters -> (..., out)."""
        return self.net(scale_lidar(lidar))


class LidarDecoder(nn.Module):
    """MLP from the model state to the mean of a unit-variance Normal over the scaled scan."""

    def __init__(self, feat: int, hidden: list[int], rays: int, act: str) -> None:
        super().__init__()
        mods: list[nn.Module] = []
        for h in hidden:
            mods += [nn.Linear(feat, h), ACTIVATIONS[act]()]
            feat = h
        mods.append(nn.Linear(feat, rays))
        self.net = nn.Sequential(*mods)

    def forward(self, feat: Tensor) -> Tensor:
        """(..., F) -> (..., 1080) scaled-range mean."""
        return self.net(feat)


class CameraEncoder(nn.Module):
    """Dreamer's CNN: four 4x4 stride-2 convs, depth 1x/2x/4x/8x, on 64x64 RGB."""

    def __init__(self, depth: int, act: str) -> None:
        super().__init__()
        a = ACTIVATIONS[act]
        self.net = nn.Sequential(
            nn.Conv2d(3, depth, 4, 2),
            a(),  # 64 -> 31
            nn.Conv2d(depth, 2 * depth, 4, 2),
            a(),  # 31 -> 14
            nn.Conv2d(2 * depth, 4 * depth, 4, 2),
            a(),  # 14 -> 6
            nn.Conv2d(4 * depth, 8 * depth, 4, 2),
            a(),  # 6 -> 2
        )
        self.out_dim = 8 * depth * 2 * 2

    def forward(self, image: Tensor) -> Tensor:
        """(..., 64, 64, 3) uint8 pixels, or their (..., 3, 64, 64) `scale_image` -> (..., 32d)."""
        if image.dtype == torch.uint8:
            image = scale_image(image)  # (..., 3, 64, 64)
        x, lead = _fold(image, 3)  # (N, 3, 64, 64)
        x = self.net(x)  # (N, 8d, 2, 2)
        return x.reshape(*lead, self.out_dim)  # (..., 32d)


class ConvDecoder(nn.Module):
    """Dreamer's transposed CNN: Dense -> (C, 1, 1) -> kernels 5, 5, 6, 6 stride 2 -> 64 x 64.

    The first transposed conv sees a 1 x 1 input, so it is a matmul: out[n, c, i, j] =
    b[c] + sum_k x[n, k] W[k, c, i, j]; it runs as one (written channels-last when
    `channels_last`, the layout the following convs run fastest in on CPU).
    """

    def __init__(
        self,
        feat: int,
        channels: tuple[int, int, int, int],
        out: int,
        act: str,
        channels_last: bool = False,
    ) -> None:
        super().__init__()
        a = ACTIVATIONS[act]
        c0, c1, c2, c3 = channels
        self.c0 = c0
        self.channels_last = channels_last
        self.linear = nn.Linear(feat, c0)
        self.net = nn.Sequential(
            nn.ConvTranspose2d(c0, c1, 5, 2),
            a(),  # 1 -> 5
            nn.ConvTranspose2d(c1, c2, 5, 2),
            a(),  # 5 -> 13
            nn.ConvTranspose2d(c2, c3, 6, 2),
            a(),  # 13 -> 30
            nn.ConvTranspose2d(c3, out, 6, 2),  # 30 -> 64
        )

    def _first(self, x: Tensor) -> Tensor:
        """The first transposed conv as a matmul: (N, C0) -> (N, C1, k, k)."""
        conv = self.net[0]
        c1, k = conv.out_channels, conv.kernel_size[0]
        if self.channels_last:
            w = conv.weight.permute(0, 2, 3, 1).reshape(self.c0, k * k * c1)  # (C0, k k C1)
            y = torch.addmm(conv.bias.repeat(k * k), x, w)  # (N, k k C1)
            return y.view(-1, k, k, c1).permute(0, 3, 1, 2)  # (N, C1, k, k) channels-last
        w = conv.weight.reshape(self.c0, c1 * k * k)  # (C0, C1 k k)
        y = torch.addmm(conv.bias.repeat_interleave(k * k), x, w)  # (N, C1 k k)
        return y.view(-1, c1, k, k)  # (N, C1, k, k)

    def forward(self, feat: Tensor) -> Tensor:
        """(..., F) -> (..., out, 64, 64)."""
        x, lead = _fold(feat, 1)  # (N, F)
        x = self._first(self.linear(x))  # (N, C1, 5, 5)
        x = self.net[2:](self.net[1](x))  # (N, out, 64, 64)
        return x.reshape(*lead, *x.shape[1:])  # (..., out, 64, 64)


def camera_decoder(feat: int, depth: int, act: str, channels_last: bool = False) -> ConvDecoder:
    """Camera decoder: channels 32d, 4d, 2d, d -> 3 (mean of a unit-variance Normal)."""
    return ConvDecoder(feat, (32 * depth, 4 * depth, 2 * depth, depth), 3, act, channels_last)


def occupancy_decoder(feat: int, depth: int, act: str, channels_last: bool = False) -> ConvDecoder:
    """Occupancy decoder (racing_dreamer): transposed convs d, d/2, d/4, 1 -> Bernoulli logits."""
    channels = (4 * depth, depth, max(depth // 2, 1), max(depth // 4, 1))
    return ConvDecoder(feat, channels, 1, act, channels_last)


class DenseHead(nn.Module):
    """MLP to one scalar: reward mean, value, or continue logit."""

    def __init__(self, feat: int, units: int, layers: int, act: str) -> None:
        super().__init__()
        self.net = mlp(feat, units, layers, 1, act)

    def forward(self, feat: Tensor) -> Tensor:
        """(..., F) -> (...)."""
        return self.net(feat).squeeze(-1)


class Actor(nn.Module):
    """Tanh-transformed Gaussian policy on [-1, 1]^A (Dreamer v1's tanh_normal)."""

    def __init__(
        self,
        feat: int,
        act_dim: int,
        units: int,
        layers: int,
        act: str,
        init_std: float = 5.0,
        min_std: float = 1e-4,
        mean_scale: float = 5.0,
    ) -> None:
        super().__init__()
        self.net = mlp(feat, units, layers, 2 * act_dim, act)
        self.raw_init_std = math.log(math.exp(init_std) - 1.0)
        self.min_std, self.mean_scale = min_std, mean_scale

    def _mean_std(self, feat: Tensor) -> tuple[Tensor, Tensor]:
        """(..., F) -> pre-tanh Gaussian mean and std, (..., A) each."""
        mean, std = self.net(feat).chunk(2, -1)  # (..., A) each
        mean = self.mean_scale * torch.tanh(mean / self.mean_scale)
        # softplus of a strided view is ~10x slower than of a contiguous copy (same values).
        std = F.softplus(std.contiguous() + self.raw_init_std) + self.min_std
        return mean, std

    def forward(self, feat: Tensor) -> TransformedDistribution:
        """(..., F) -> distribution over (..., A) actions in (-1, 1)."""
        mean, std = self._mean_std(feat)
        base = Independent(Normal(mean, std, validate_args=False), 1)
        return TransformedDistribution(base, [TanhTransform(cache_size=1)], validate_args=False)

    def rsample(self, feat: Tensor, log_prob: bool = False) -> tuple[Tensor, Tensor | None]:
        """Reparameterized action tanh(mean + std * eps), (..., A), and optionally its log-prob.

        The same numbers as `forward(feat).rsample()` (and `.log_prob` of it) from the same
        random stream, without building distribution objects in the imagination loop.
        """
        mean, std = self._mean_std(feat)  # (..., A)
        eps = torch.empty_like(mean).normal_()  # what Normal.rsample draws
        x = mean + eps * std  # (..., A) pre-tanh sample
        action = torch.tanh(x)
        if not log_prob:
            return action, None
        # log N(x; mean, std) - log |d tanh(x) / dx|, the latter as TanhTransform computes it.
        normal = -((x - mean) ** 2) / (2 * std**2) - std.log() - 0.5 * math.log(2 * math.pi)
        log_det = 2.0 * (math.log(2.0) - x - F.softplus(-2.0 * x))
        return action, (normal - log_det).sum(-1)  # (...)

    def mode(self, feat: Tensor) -> Tensor:
        """Deterministic action: tanh of the Gaussian mean, (..., A)."""
        mean, _ = self.net(feat).chunk(2, -1)
        return torch.tanh(self.mean_scale * torch.tanh(mean / self.mean_scale))
