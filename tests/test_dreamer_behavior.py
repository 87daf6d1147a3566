"""Lambda-returns against a hand-computed recursion; the actor improves on a trivial model."""

import pytest
import torch

from dreamer.behavior import Behavior, lambda_returns
from dreamer.config import PRESETS, Config

torch.set_num_threads(1)


def _col(*xs):
    return torch.tensor(xs, dtype=torch.float64)[:, None]  # (H + 1, 1)


def test_lambda_returns_hand_computed():
    # States 0..2: r = [-, 1, 2], v = [-, 3, 4], d = [-, 0.5, 0.9], lambda 0.5.
    reward, value, disc = _col(9.0, 1.0, 2.0), _col(9.0, 3.0, 4.0), _col(9.0, 0.5, 0.9)
    # R_2 = v_2 = 4; R_1 = 2 + 0.9 (0.5 * 4 + 0.5 * 4) = 5.6; R_0 = 1 + 0.5 (1.5 + 2.8) = 3.15.
    ret = lambda_returns(reward, value, disc, 0.5)
    assert ret[:, 0].tolist() == pytest.approx([3.15, 5.6])
    # lambda = 1: discounted Monte-Carlo sum bootstrapped with v_H: 1 + 0.5 (2 + 0.9 * 4).
    assert lambda_returns(reward, value, disc, 1.0)[0, 0].item() == pytest.approx(3.8)
    # lambda = 0: one-step TD target r_1 + d_1 v_1.
    assert lambda_returns(reward, value, disc, 0.0)[0, 0].item() == pytest.approx(2.5)


class _ActionIsState:
    """A trivial world model: the next state is the action; reward -|s - target|^2."""

    target = torch.tensor([0.5, -0.3])

    def img_step(self, state, action):
        return {"stoch": action}

    def feat(self, state):
        return state["stoch"]

    def reward(self, feat):
        return -(feat - self.target).pow(2).sum(-1)

    def cont(self, feat):
        return torch.ones(feat.shape[:-1])


def test_actor_improves_on_trivial_world_model():
    torch.manual_seed(0)
    cfg = Config(
        **{
            **PRESETS["tiny"],
            "units": 32,
            "actor_layers": 2,
            "horizon": 3,
            "actor_init_std": 1.0,
            "gamma": 0.5,
        }
    )
    beh = Behavior(cfg, feat_dim=2, act_dim=2)
    actor_opt = torch.optim.Adam(beh.actor.parameters(), 3e-3)
    value_opt = torch.optim.Adam(beh.value.parameters(), 3e-3)
    dyn = _ActionIsState()
    start = {"stoch": torch.zeros(64, 2)}

    def expected_reward():
        with torch.no_grad():
            return dyn.reward(beh.actor(torch.zeros(4096, 2)).sample()).mean().item()

    before = expected_reward()
    for _ in range(150):
        beh.update(start, dyn, actor_opt, value_opt)
    after = expected_reward()
    assert after > before + 0.2
    mode = beh.actor.mode(torch.zeros(1, 2))[0]
    assert torch.allclose(mode, dyn.target, atol=0.1)
