"""KL with free nats against the analytic KL of unit Gaussians; RSSM resets at episode starts."""

import pytest
import torch

from dreamer.rssm import RSSM, kl_loss

torch.set_num_threads(1)


def _states(mean):
    ones = torch.ones_like(mean)
    post = {"mean": mean, "std": ones}
    prior = {"mean": torch.zeros_like(mean), "std": ones}
    return post, prior


def test_kl_below_free_nats_is_clamped_with_zero_gradient():
    mean = torch.full((4, 3), 0.5, requires_grad=True)  # KL = 0.5 * 3 * 0.25 = 0.375 per row
    post, prior = _states(mean)
    loss, raw = kl_loss(post, prior, free_nats=3.0)
    assert raw.item() == pytest.approx(0.375)
    assert loss.item() == pytest.approx(3.0)
    loss.backward()
    assert torch.count_nonzero(mean.grad) == 0


def test_kl_above_free_nats_is_analytic_with_analytic_gradient():
    mean = torch.full((4, 3), 2.0, requires_grad=True)  # KL = 0.5 * 3 * 4 = 6 per row
    post, prior = _states(mean)
    loss, _ = kl_loss(post, prior, free_nats=3.0)
    assert loss.item() == pytest.approx(6.0)
    loss.backward()
    # d/dm of mean over 4 rows of 0.5 * sum m^2 = m / 4.
    assert torch.allclose(mean.grad, torch.full((4, 3), 0.5))


def test_kl_of_unequal_stds_matches_formula():
    post = {"mean": torch.tensor([[1.0]]), "std": torch.tensor([[0.5]])}
    prior = {"mean": torch.tensor([[0.0]]), "std": torch.tensor([[2.0]])}
    # log(s2 / s1) + (s1^2 + (m1 - m2)^2) / (2 s2^2) - 1/2
    expected = torch.log(torch.tensor(4.0)) + (0.25 + 1.0) / 8.0 - 0.5
    assert RSSM.kl(post, prior).item() == pytest.approx(expected.item(), abs=1e-6)


def test_observe_resets_state_at_episode_start():
    torch.manual_seed(0)
    rssm = RSSM(stoch=4, deter=8, hidden=8, act_dim=2, embed=5, act="elu")
    embed = torch.randn(1, 6, 5)
    action = torch.randn(1, 6, 2)
    first = torch.tensor([[True, False, False, True, False, False]])
    post, _ = rssm.observe(embed, action, first)
    # Step 3 starts a new episode: its state ignores steps 0..2 (and the action a_2).
    post2, _ = rssm.observe(embed[:, 3:], torch.zeros(1, 3, 2), first[:, 3:])
    assert torch.allclose(post["deter"][:, 3], post2["deter"][:, 0], atol=1e-6)
    assert torch.allclose(post["mean"][:, 3], post2["mean"][:, 0], atol=1e-6)
    assert not torch.allclose(post["deter"][:, 2], post2["deter"][:, 0], atol=1e-3)
