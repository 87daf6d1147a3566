"""Product of Gaussian experts against hand-computed and brute-force (f64 grid) products."""

import numpy as np
import pytest
import torch

from dreamer.fusion import product_of_experts

torch.set_num_threads(1)


def _grid_product(mus, sigmas, prior=True):
    """Mean and variance of the normalized product of 1-D Gaussian densities, f64 on a grid."""
    x = np.linspace(-12.0, 12.0, 400_001)
    logp = np.zeros_like(x)
    for m, s in zip(mus, sigmas, strict=True):
        logp += -0.5 * ((x - m) / s) ** 2
    if prior:
        logp += -0.5 * x**2
    p = np.exp(logp - logp.max())
    p /= p.sum()
    mean = (p * x).sum()
    return mean, (p * (x - mean) ** 2).sum()


def test_two_experts_and_prior_match_hand_computed_precision_weighting():
    # N(1, 1), N(2, 0.5^2), prior N(0, 1): precisions 1, 4, 1 -> mean (1 + 8 + 0) / 6, var 1/6.
    means = torch.tensor([[1.0], [2.0]])
    stds = torch.tensor([[1.0], [0.5]])
    mean, std = product_of_experts(means, stds)
    assert mean.item() == pytest.approx(1.5, abs=1e-6)
    assert std.item() ** 2 == pytest.approx(1.0 / 6.0, abs=1e-6)
    grid_mean, grid_var = _grid_product([1.0, 2.0], [1.0, 0.5])
    assert mean.item() == pytest.approx(grid_mean, abs=1e-5)
    assert std.item() ** 2 == pytest.approx(grid_var, abs=1e-5)


def test_missing_modality_drops_its_expert():
    means = torch.tensor([[1.0], [2.0]])
    stds = torch.tensor([[1.0], [0.5]])
    present = torch.tensor([True, False])
    mean, std = product_of_experts(means, stds, present)
    # N(1, 1) with the prior N(0, 1): mean 0.5, var 0.5.
    assert mean.item() == pytest.approx(0.5, abs=1e-6)
    assert std.item() ** 2 == pytest.approx(0.5, abs=1e-6)
    none = torch.tensor([False, False])
    mean, std = product_of_experts(means, stds, none)
    assert mean.item() == pytest.approx(0.0, abs=1e-7)
    assert std.item() == pytest.approx(1.0, abs=1e-7)


def test_without_prior_expert_and_random_batches_match_grid():
    gen = torch.Generator().manual_seed(0)
    means = torch.randn(3, 5, 1, generator=gen, dtype=torch.float64)
    stds = 0.3 + torch.rand(3, 5, 1, generator=gen, dtype=torch.float64)
    mean, std = product_of_experts(means, stds, prior_expert=False)
    for b in range(5):
        grid_mean, grid_var = _grid_product(
            means[:, b, 0].tolist(), stds[:, b, 0].tolist(), prior=False
        )
        assert mean[b, 0].item() == pytest.approx(grid_mean, abs=1e-5)
        assert std[b, 0].item() ** 2 == pytest.approx(grid_var, abs=1e-5)


def test_sigma_weighting_would_differ_from_precision_weighting():
    # The paper's typo (weights 1 / sigma) gives a different mean; we implement precisions.
    means = torch.tensor([[1.0], [2.0]])
    stds = torch.tensor([[1.0], [0.5]])
    wrong = (1.0 / 1.0 * 1.0 + 1.0 / 0.5 * 2.0) / (1.0 + 1.0 / 0.5 + 1.0)
    mean, _ = product_of_experts(means, stds)
    assert abs(mean.item() - wrong) > 0.2
