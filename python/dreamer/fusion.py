"""Product of Gaussian experts (PoE) with a standard-normal prior expert: the multimodal fusion."""

from __future__ import annotations

import torch
from torch import Tensor


def product_of_experts(
    means: Tensor, stds: Tensor, present: Tensor | None = None, prior_expert: bool = True
) -> tuple[Tensor, Tensor]:
    """Fuse K diagonal Gaussian experts by precision.

    means, stds: (K, ..., D); present: (K, ...) bool (False drops that expert, e.g. a missing
    sensor). With precisions T_i = 1 / sigma_i^2 (the prior expert N(0, 1) has T = 1, mu = 0):
    mu = sum(mu_i T_i) / sum(T_i), sigma^2 = 1 / sum(T_i). Returns (mean, std), each (..., D).
    """
    precision = stds.pow(-2)  # (K, ..., D)
    if present is not None:
        precision = precision * present.unsqueeze(-1).to(precision.dtype)
    weighted = (means * precision).sum(0)  # (..., D)
    total = precision.sum(0)  # (..., D)
    if prior_expert:
        total = total + 1.0
    mean = weighted / total  # (..., D)
    std = total.rsqrt()  # (..., D)
    return mean, std


def stack_experts(experts: list[tuple[Tensor, Tensor]]) -> tuple[Tensor, Tensor]:
    """[(mean, std)] * K -> (K, ..., D) means and stds."""
    return torch.stack([m for m, _ in experts]), torch.stack([s for _, s in experts])
