"""Recurrent state-space model with Gaussian latents (Dreamer v1 / racing_dreamer)."""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn
from torch.distributions import Independent, Normal, kl_divergence

from dreamer.networks import ACTIVATIONS

State = dict[str, Tensor]
"""RSSM state: mean, std, stoch (B, S) and deter (B, D)."""


class RSSM(nn.Module):
    """h_t = GRU(h_{t-1}, [s_{t-1}, a_{t-1}]); prior q(s_t | h_t); posterior p(s_t | h_t, e_t)."""

    def __init__(
        self,
        stoch: int,
        deter: int,
        hidden: int,
        act_dim: int,
        embed: int,
        act: str,
        min_std: float = 0.1,
        post_hidden: int | None = None,
    ) -> None:
        super().__init__()
        a = ACTIVATIONS[act]
        self.stoch, self.deter, self.min_std = stoch, deter, min_std
        self.img_in = nn.Sequential(nn.Linear(stoch + act_dim, hidden), a())
        self.cell = nn.GRUCell(hidden, deter)
        self.img_out = nn.Sequential(nn.Linear(deter, hidden), a(), nn.Linear(hidden, 2 * stoch))
        # The posterior network; for the PoE agents it is the paper's second encoder fusing
        # z_pi with h_t (post_hidden = fusion_units).
        ph = post_hidden or hidden
        self.obs_out = nn.Sequential(nn.Linear(deter + embed, ph), a(), nn.Linear(ph, 2 * stoch))

    @property
    def feat_dim(self) -> int:
        """Size of the model state fed to decoders and heads: stoch + deter."""
        return self.stoch + self.deter

    def initial(self, batch: int, device: torch.device | str) -> State:
        """All-zero state for `batch` sequences."""
        z = torch.zeros(batch, self.stoch, device=device)
        return {
            "mean": z,
            "std": z + 1.0,
            "stoch": z,
            "deter": torch.zeros(batch, self.deter, device=device),
        }

    def _stats(self, x: Tensor) -> tuple[Tensor, Tensor]:
        mean, std = x.chunk(2, -1)  # (B, S) each
        return mean, F.softplus(std) + self.min_std

    def img_step(self, prev: State, action: Tensor, sample: bool = True) -> State:
        """Prior step: (B, S) state and (B, A) action -> next prior state."""
        x = self.img_in(torch.cat([prev["stoch"], action], -1))  # (B, H)
        deter = self.cell(x, prev["deter"])  # (B, D)
        mean, std = self._stats(self.img_out(deter))  # (B, S)
        stoch = mean + std * torch.randn_like(std) if sample else mean
        return {"mean": mean, "std": std, "stoch": stoch, "deter": deter}

    def obs_step(self, prev: State, action: Tensor, embed: Tensor) -> tuple[State, State]:
        """Posterior step: also conditions on the (B, E) observation embedding."""
        prior = self.img_step(prev, action)
        mean, std = self._stats(self.obs_out(torch.cat([prior["deter"], embed], -1)))
        stoch = mean + std * torch.randn_like(std)  # (B, S)
        return {"mean": mean, "std": std, "stoch": stoch, "deter": prior["deter"]}, prior

    def observe(
        self, embed: Tensor, action: Tensor, is_first: Tensor, state: State | None = None
    ) -> tuple[State, State]:
        """Filter a sequence: embed (B, T, E), action (B, T, A) = a_{t-1}, is_first (B, T).

        Where is_first, the state and the previous action are reset to zero (episode start).
        Returns posterior and prior states stacked to (B, T, ...).
        """
        b, t = embed.shape[:2]
        if state is None:
            state = self.initial(b, embed.device)
        posts, priors = [], []
        for i in range(t):
            keep = (1.0 - is_first[:, i].float()).unsqueeze(-1)  # (B, 1)
            state = {k: v * keep for k, v in state.items()}
            state["std"] = state["std"] + (1.0 - keep)  # the reset state has std 1
            post, prior = self.obs_step(state, action[:, i] * keep, embed[:, i])
            posts.append(post)
            priors.append(prior)
            state = post
        stack = lambda xs: {k: torch.stack([x[k] for x in xs], 1) for k in xs[0]}  # noqa: E731
        return stack(posts), stack(priors)  # (B, T, ...)

    @staticmethod
    def feat(state: State) -> Tensor:
        """(..., S + D) model state."""
        return torch.cat([state["stoch"], state["deter"]], -1)

    @staticmethod
    def kl(post: State, prior: State) -> Tensor:
        """KL(posterior || prior) summed over latent dims, (...)."""
        p = Independent(Normal(post["mean"], post["std"]), 1)
        q = Independent(Normal(prior["mean"], prior["std"]), 1)
        return kl_divergence(p, q)


def kl_loss(post: State, prior: State, free_nats: float) -> tuple[Tensor, Tensor]:
    """Dreamer v1 KL term: max(mean KL, free_nats); zero gradient while below the free nats.

    Returns (clamped loss, raw mean KL).
    """
    kl = RSSM.kl(post, prior).mean()
    return torch.clamp(kl, min=free_nats), kl
