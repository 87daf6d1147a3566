"""Actor-critic learned in imagination: lambda-returns backpropagated through the dynamics."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from typing import Protocol

import torch
from torch import Tensor, nn

from dreamer.config import Config
from dreamer.networks import Actor, DenseHead

State = dict[str, Tensor]
"""Latent state of the dynamics (see rssm.State)."""


class Dynamics(Protocol):
    """What behavior learning needs from a world model."""

    def img_step(self, state: State, action: Tensor) -> State:
        """Next imagined state from (N, ...) state and (N, A) action."""
        ...

    def feat(self, state: State) -> Tensor:
        """(N, F) features of a state."""
        ...

    def reward(self, feat: Tensor) -> Tensor:
        """(...) predicted reward."""
        ...

    def cont(self, feat: Tensor) -> Tensor:
        """(...) probability the episode continues."""
        ...


def lambda_returns(reward: Tensor, value: Tensor, discount: Tensor, lam: float) -> Tensor:
    """TD(lambda) returns over imagined states 0..H (inputs (H + 1, N), output (H, N)).

    R_t = r_{t+1} + d_{t+1} [(1 - lambda) v_{t+1} + lambda R_{t+1}],  R_H = v_H,
    where d = gamma * continue (Dreamer v1, eq. 6).
    """
    horizon = reward.shape[0] - 1
    ret = value[-1]  # (N,)
    out = []
    for t in reversed(range(horizon)):
        ret = reward[t + 1] + discount[t + 1] * ((1.0 - lam) * value[t + 1] + lam * ret)
        out.append(ret)
    return torch.stack(out[::-1])  # (H, N)


@contextlib.contextmanager
def _no_param_grads(*modules: nn.Module) -> Iterator[None]:
    params = [p for m in modules for p in m.parameters()]
    flags = [p.requires_grad for p in params]
    for p in params:
        p.requires_grad_(False)
    try:
        yield
    finally:
        for p, f in zip(params, flags, strict=True):
            p.requires_grad_(f)


class Behavior(nn.Module):
    """Tanh-Gaussian actor and value critic."""

    def __init__(self, cfg: Config, feat_dim: int, act_dim: int) -> None:
        super().__init__()
        self.cfg = cfg
        self.actor = Actor(
            feat_dim, act_dim, cfg.units, cfg.actor_layers, cfg.act, init_std=cfg.actor_init_std
        )
        self.value = DenseHead(feat_dim, cfg.units, cfg.value_layers, cfg.act)

    def imagine(self, start: State, dyn: Dynamics, horizon: int) -> tuple[Tensor, Tensor]:
        """Roll the actor through the dynamics: features (H + 1, N, F), log-probs (H, N)."""
        state = start
        feats = [dyn.feat(state)]  # [(N, F)]
        logps = []
        for _ in range(horizon):
            dist = self.actor(feats[-1].detach())
            action = dist.rsample()  # (N, A)
            if self.cfg.actor_entropy:
                logps.append(dist.log_prob(action))
            state = dyn.img_step(state, action)
            feats.append(dyn.feat(state))
        logp = torch.stack(logps) if logps else torch.zeros(horizon, 1)
        return torch.stack(feats), logp  # (H + 1, N, F), (H, N)

    def update(
        self,
        start: State,
        dyn: Dynamics,
        actor_opt: torch.optim.Optimizer,
        value_opt: torch.optim.Optimizer,
    ) -> dict[str, Tensor]:
        """One actor and one value step from (N, ...) start states; returns metrics."""
        cfg = self.cfg
        modules = [m for m in (dyn,) if isinstance(m, nn.Module)]
        with _no_param_grads(*modules, self.value):
            feats, logp = self.imagine(start, dyn, cfg.horizon)  # (H + 1, N, F)
            reward = dyn.reward(feats)  # (H + 1, N)
            discount = cfg.gamma * dyn.cont(feats)  # (H + 1, N)
            value = self.value(feats)  # (H + 1, N)
            returns = lambda_returns(reward, value, discount, cfg.lambda_)  # (H, N)
            ones = torch.ones_like(discount[:1])
            weights = torch.cumprod(torch.cat([ones, discount[1:-1]], 0), 0).detach()  # (H, N)
            actor_loss = -(weights * returns).mean()
            if cfg.actor_entropy:
                actor_loss = actor_loss + cfg.actor_entropy * (weights * logp).mean()
        actor_opt.zero_grad(set_to_none=True)
        actor_loss.backward()
        actor_norm = nn.utils.clip_grad_norm_(self.actor.parameters(), cfg.grad_clip)
        actor_opt.step()
        pred = self.value(feats[:-1].detach())  # (H, N)
        value_loss = (weights * 0.5 * (pred - returns.detach()).pow(2)).mean()
        value_opt.zero_grad(set_to_none=True)
        value_loss.backward()
        value_norm = nn.utils.clip_grad_norm_(self.value.parameters(), cfg.grad_clip)
        value_opt.step()
        return {
            "actor_loss": actor_loss.detach(),
            "value_loss": value_loss.detach(),
            "actor_grad_norm": actor_norm,
            "value_grad_norm": value_norm,
            "imag_return": returns.mean().detach(),
            "imag_reward": reward.mean().detach(),
        }
