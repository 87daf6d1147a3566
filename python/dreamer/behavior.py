"""Actor-critic learned in imagination: lambda-returns backpropagated through the dynamics."""

from __future__ import annotations

from typing import Protocol

import torch
from torch import Tensor, nn

from dreamer.config import Config
from dreamer.networks import Actor, DenseHead, bf16_autocast, full_precision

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


class Behavior(nn.Module):
    """Tanh-Gaussian actor and value critic; with `amp` the value head on the imagined states
    runs in bf16 autocast (fp32 out), the rollout and the losses in fp32."""

    def __init__(self, cfg: Config, feat_dim: int, act_dim: int, amp: bool = False) -> None:
        super().__init__()
        self.cfg = cfg
        self.amp = amp
        self.actor = Actor(
            feat_dim, act_dim, cfg.units, cfg.actor_layers, cfg.act, init_std=cfg.actor_init_std
        )
        self.value = DenseHead(feat_dim, cfg.units, cfg.value_layers, cfg.act)

    @staticmethod
    def starts(post: State) -> State:
        """Every posterior state (B, T, ...) as an imagination start (B T, ...), detached."""
        return {k: v.detach().reshape(-1, v.shape[-1]) for k, v in post.items()}

    def imagine(self, start: State, dyn: Dynamics, horizon: int) -> tuple[Tensor, Tensor]:
        """Roll the actor through the dynamics: features (H + 1, N, F), log-probs (H, N)."""
        state = start
        feats = [dyn.feat(state)]  # [(N, F)]
        logps = []
        for _ in range(horizon):
            action, logp = self.actor.rsample(feats[-1].detach(), bool(self.cfg.actor_entropy))
            if logp is not None:
                logps.append(logp)  # (N,)
            state = dyn.img_step(state, action)  # action (N, A)
            feats.append(dyn.feat(state))
        logp = torch.stack(logps) if logps else feats[0].new_zeros(horizon, 1)
        return torch.stack(feats), logp  # (H + 1, N, F), (H, N)

    def update(
        self,
        start: State,
        dyn: Dynamics,
        actor_opt: torch.optim.Optimizer,
        value_opt: torch.optim.Optimizer,
    ) -> dict[str, Tensor]:
        """One actor and one value step from (N, ...) start states; returns metrics."""
        metrics = self.gradients(start, dyn)
        metrics.update(self.step(actor_opt, value_opt))
        return metrics

    def gradients(self, start: State, dyn: Dynamics) -> dict[str, Tensor]:
        """The actor's and the value's gradients (set as their `.grad`) from (N, ...) start
        states; returns the loss metrics. Reads the dynamics' parameters and writes no gradient
        of theirs (`torch.autograd.grad` on the actor's and the value's parameters only), so it
        may run while another thread backpropagates the world model's loss (`Agent.update`).

        The returns read reward and continue at the imagined states 1..H only, so the heads
        skip the start states. One value forward over states 0..H serves both losses: the
        actor's gradient reaches it through states 1..H (the value's parameters are not asked
        for), the value's through its parameters at states 0..H-1 (the path into the dynamics
        is not asked for), so each backward computes exactly what two separate forwards would.
        """
        cfg = self.cfg
        feats, logp = self.imagine(start, dyn, cfg.horizon)  # (H + 1, N, F)
        ahead = feats[1:]  # (H, N, F) the imagined states
        reward = dyn.reward(ahead)  # (H, N)
        discount = cfg.gamma * dyn.cont(ahead)  # (H, N)
        with bf16_autocast(self.amp and torch.is_grad_enabled(), feats.device):
            value = full_precision(self.value(feats))  # (H + 1, N)
        pad = torch.zeros_like(reward[:1])  # (1, N): state 0's reward and discount are unread
        returns = lambda_returns(
            torch.cat([pad, reward]), value, torch.cat([pad, discount]), cfg.lambda_
        )  # (H, N)
        ones = torch.ones_like(discount[:1])
        weights = torch.cumprod(torch.cat([ones, discount[:-1]], 0), 0).detach()  # (H, N)
        actor_loss = -(weights * returns).mean()
        if cfg.actor_entropy:
            actor_loss = actor_loss + cfg.actor_entropy * (weights * logp).mean()
        value_loss = (weights * 0.5 * (value[:-1] - returns.detach()).pow(2)).mean()
        actor_params = list(self.actor.parameters())
        value_params = list(self.value.parameters())
        actor_grads = torch.autograd.grad(actor_loss, actor_params, retain_graph=True)
        value_grads = torch.autograd.grad(value_loss, value_params)
        for params, grads in ((actor_params, actor_grads), (value_params, value_grads)):
            for p, g in zip(params, grads, strict=True):
                p.grad = g
        return {
            "actor_loss": actor_loss.detach(),
            "value_loss": value_loss.detach(),
            "imag_return": returns.mean().detach(),
            "imag_reward": reward.mean().detach(),  # over the imagined states 1..H
        }

    def step(
        self, actor_opt: torch.optim.Optimizer, value_opt: torch.optim.Optimizer
    ) -> dict[str, Tensor]:
        """Clip the gradients `gradients` set and step both optimizers; returns the norms."""
        actor_norm = nn.utils.clip_grad_norm_(self.actor.parameters(), self.cfg.grad_clip)
        actor_opt.step()
        value_norm = nn.utils.clip_grad_norm_(self.value.parameters(), self.cfg.grad_clip)
        value_opt.step()
        return {"actor_grad_norm": actor_norm, "value_grad_norm": value_norm}
