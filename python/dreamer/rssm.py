"""Recurrent state-space model with Gaussian latents (Dreamer v1 / racing_dreamer).

Standard Dreamer notation: deterministic state h_t = f(h_{t-1}, s_{t-1}, a_{t-1}) (a GRU), prior
(transition) p(s_t | h_t), posterior (representation) q(s_t | h_t, e_t) with e_t the observation
embedding; the world model's KL term is KL(q || p).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn
from torch.distributions import Independent, Normal, kl_divergence

from dreamer.networks import ACTIVATIONS

State = dict[str, Tensor]
"""RSSM state: mean, std, stoch (B, S) and deter (B, D)."""


class RSSM(nn.Module):
    """h_t = GRU(h_{t-1}, [s_{t-1}, a_{t-1}]); prior p(s_t | h_t); posterior q(s_t | h_t, e_t)."""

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
        self.act_dim, self.embed_dim = act_dim, embed
        self.img_in = nn.Sequential(nn.Linear(stoch + act_dim, hidden), a())
        self.cell = nn.GRUCell(hidden, deter)
        # Prior head: h_t -> (mean, std) of p(s_t | h_t).
        self.img_out = nn.Sequential(nn.Linear(deter, hidden), a(), nn.Linear(hidden, 2 * stoch))
        # Posterior head on [h_t, e_t]; for the PoE agents it is the paper's second encoder
        # fusing z_pi with h_t (post_hidden = fusion_units).
        ph = post_hidden or hidden
        self.obs_out = nn.Sequential(nn.Linear(deter + embed, ph), a(), nn.Linear(ph, 2 * stoch))

    @property
    def feat_dim(self) -> int:
        """Size of the model state fed to decoders and heads: stoch + deter."""
        return self.stoch + self.deter

    def initial(
        self, batch: int, device: torch.device | str, dtype: torch.dtype = torch.float32
    ) -> State:
        """All-zero state for `batch` sequences."""
        z = torch.zeros(batch, self.stoch, device=device, dtype=dtype)
        return {
            "mean": z,
            "std": z + 1.0,
            "stoch": z,
            "deter": torch.zeros(batch, self.deter, device=device, dtype=dtype),
        }

    def _stats(self, x: Tensor) -> tuple[Tensor, Tensor]:
        """(..., 2 S) head output -> mean and std = softplus + min_std, (..., S) each."""
        mean, std = x.chunk(2, -1)  # (..., S) each, strided views
        # softplus of a strided view runs ~10x slower than of a contiguous copy (same values).
        return mean, F.softplus(std.contiguous()) + self.min_std

    def img_step(self, prev: State, action: Tensor, sample: bool = True) -> State:
        """Prior step: (B, S) state and (B, A) action -> the next state under p(s_t | h_t)."""
        x = self.img_in(torch.cat([prev["stoch"], action], -1))  # (B, H)
        deter = self.cell(x, prev["deter"])  # (B, D)
        mean, std = self._stats(self.img_out(deter))  # (B, S)
        stoch = mean + std * torch.randn_like(std) if sample else mean
        return {"mean": mean, "std": std, "stoch": stoch, "deter": deter}

    def obs_step(self, prev: State, action: Tensor, embed: Tensor) -> tuple[State, State]:
        """Posterior step: also conditions on the (B, E) observation embedding.

        Returns (posterior q(s_t | h_t, e_t), prior p(s_t | h_t)) states.
        """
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

        The same computation as T calls of `obs_step`, drawing the same random numbers in the
        same order, but with the work that is off the recurrent path done once for all T steps:
        the action's and the embedding's parts of the first layers (a Linear of a concatenation
        is the sum of Linears of its parts), and the whole prior head (p(s_t | h_t) only feeds
        the KL, never the next step). The loop keeps h_{t-1}, s_{t-1} -> h_t -> q(s_t) only.
        """
        if state is None:
            state = self.initial(embed.shape[0], embed.device, embed.dtype)
        keep = (1.0 - is_first.float()).t().unsqueeze(-1)  # (T, B, 1)
        img_lin, img_act = self.img_in[0], self.img_in[1]
        w_stoch, w_action = img_lin.weight.split([self.stoch, self.act_dim], 1)
        action_in = F.linear(action.transpose(0, 1) * keep, w_action, img_lin.bias)  # (T, B, H)
        obs_lin, obs_act, obs_head = self.obs_out
        w_deter, w_embed = obs_lin.weight.split([self.deter, self.embed_dim], 1)
        embed_in = F.linear(embed.transpose(0, 1), w_embed, obs_lin.bias)  # (T, B, Hq)
        stoch, deter = state["stoch"], state["deter"]  # (B, S), (B, D)
        deters, means, stds, stochs, prior_noise = [], [], [], [], []
        # unbind, not indexing: its backward stacks the T gradients once (indexing would add T
        # zero-padded (T, B, H) gradients).
        steps = zip(keep.unbind(0), action_in.unbind(0), embed_in.unbind(0), strict=True)
        for keep_t, action_t, embed_t in steps:
            stoch, deter = stoch * keep_t, deter * keep_t  # reset at episode starts
            x = img_act(F.linear(stoch, w_stoch) + action_t)  # (B, H)
            deter = self.cell(x, deter)  # (B, D) h_t
            prior_noise.append(torch.randn_like(stoch))  # drawn where img_step draws it
            hidden = obs_act(F.linear(deter, w_deter) + embed_t)  # (B, Hq)
            mean, std = self._stats(obs_head(hidden))  # (B, S) each
            stoch = mean + std * torch.randn_like(std)  # (B, S) s_t ~ q(s_t | h_t, e_t)
            deters.append(deter)
            means.append(mean)
            stds.append(std)
            stochs.append(stoch)
        deter = torch.stack(deters, 1)  # (B, T, D)
        post = {
            "mean": torch.stack(means, 1),
            "std": torch.stack(stds, 1),
            "stoch": torch.stack(stochs, 1),
            "deter": deter,
        }  # (B, T, ...)
        prior_mean, prior_std = self._stats(self.img_out(deter))  # (B, T, S) each
        prior_stoch = prior_mean + prior_std * torch.stack(prior_noise, 1)  # (B, T, S)
        prior = {"mean": prior_mean, "std": prior_std, "stoch": prior_stoch, "deter": deter}
        return post, prior

    @staticmethod
    def feat(state: State) -> Tensor:
        """(..., S + D) model state."""
        return torch.cat([state["stoch"], state["deter"]], -1)

    @staticmethod
    def kl(post: State, prior: State) -> Tensor:
        """KL(q || p) of the posterior q from the prior p, summed over latent dims, (...)."""
        q = Independent(Normal(post["mean"], post["std"], validate_args=False), 1)
        p = Independent(Normal(prior["mean"], prior["std"], validate_args=False), 1)
        return kl_divergence(q, p)


def kl_loss(post: State, prior: State, free_nats: float) -> tuple[Tensor, Tensor]:
    """Dreamer v1 KL term: max(mean KL(q || p), free_nats); zero gradient below the free nats.

    Returns (clamped loss, raw mean KL).
    """
    kl = RSSM.kl(post, prior).mean()
    return torch.clamp(kl, min=free_nats), kl
