"""Output shapes of every variant; the world-model loss falls on a fixed batch."""

import numpy as np
import pytest
import torch

from dreamer.agent import Agent
from dreamer.config import AGENTS, PRESETS, Config

torch.set_num_threads(1)

B, T = 2, 6


def _cfg(agent, **kw):
    return Config(**{**PRESETS["tiny"], "agent": agent, **kw})


@pytest.mark.parametrize("agent", AGENTS)
def test_variant_output_shapes(agent, dreamer_replay):
    torch.manual_seed(0)
    cfg = _cfg(agent)
    ag = Agent(cfg)
    data = ag.to_tensors(dreamer_replay.sample(B, T, np.random.default_rng(0)))
    wm = ag.wm
    embed = wm.embed(data)
    expected_embed = (
        cfg.z_pi
        if agent in ("multimodal", "multimodal-map")
        else (
            ("lidar" in wm.sensors) * cfg.lidar_embed
            + ("camera" in wm.sensors) * 32 * cfg.cnn_depth
        )
    )
    assert embed.shape == (B, T, expected_embed)
    post, prior = wm.rssm.observe(embed, data["action"], data["is_first"])
    for s in (post, prior):
        assert s["stoch"].shape == (B, T, cfg.stoch)
        assert s["deter"].shape == (B, T, cfg.deter)
        assert (s["std"] >= cfg.min_std).all()
    feat = wm.feat(post)
    assert feat.shape == (B, T, cfg.stoch + cfg.deter)
    shapes = {"lidar": (B, T, 1080), "camera": (B, T, 3, 64, 64), "occupancy": (B, T, 1, 64, 64)}
    decoded = {name: dec(feat).shape for name, dec in wm.decoders.items()}
    assert decoded == {name: shapes[name] for name in wm.targets}
    assert wm.reward(feat).shape == (B, T)
    assert ((wm.cont(feat) > 0) & (wm.cont(feat) < 1)).all()
    loss, _, metrics = wm.loss(data)
    assert loss.shape == () and torch.isfinite(loss)
    assert metrics["kl"] >= 0
    # Policy: N envs -> actions in [-1, 1]^2.
    obs = {k: dreamer_replay.episodes[0][k][:3] for k in wm.sensors}
    action, state = ag.policy(obs, None, np.ones(3, bool), explore=True)
    assert action.shape == (3, 2) and np.abs(action).max() <= 1.0
    action, _ = ag.policy(obs, state, np.zeros(3, bool), explore=False)
    assert action.shape == (3, 2) and np.abs(action).max() < 1.0


def test_poe_embed_with_a_missing_modality_ignores_that_sensor(dreamer_replay):
    torch.manual_seed(0)
    wm = Agent(_cfg("multimodal")).wm
    data = Agent(_cfg("multimodal")).to_tensors(
        dreamer_replay.sample(B, T, np.random.default_rng(1))
    )
    means, stds = wm.experts_of(data)
    assert means.shape == (2, B, T, 8)
    blank = dict(data, camera=torch.zeros_like(data["camera"]))
    torch.manual_seed(3)
    z1 = wm.embed(data, only=("lidar",))
    torch.manual_seed(3)
    z2 = wm.embed(blank, only=("lidar",))
    assert torch.allclose(z1, z2)  # the camera expert is dropped, so its input is irrelevant


def test_mvae_adds_one_elbo_per_modality(dreamer_replay):
    torch.manual_seed(0)
    wm = Agent(_cfg("multimodal", mvae=True)).wm
    data = {
        k: torch.as_tensor(v)
        for k, v in dreamer_replay.sample(B, T, np.random.default_rng(2)).items()
    }
    _, _, metrics = wm.loss(data)
    assert {"mvae_lidar_loss", "mvae_camera_loss"} <= set(metrics)
    full = metrics["model_loss"] - metrics["mvae_lidar_loss"] - metrics["mvae_camera_loss"]
    assert full > 0
    with pytest.raises(ValueError, match="mvae"):
        _cfg("lidar", mvae=True).validate()


@pytest.mark.parametrize("agent", ["lidar", "multimodal"])
def test_world_model_loss_falls_on_a_fixed_batch(agent, dreamer_replay):
    torch.manual_seed(0)
    cfg = _cfg(
        agent,
        units=64,
        deter=32,
        stoch=8,
        hidden=32,
        lidar_embed=64,
        z_pi=16,
        fusion_units=32,
        lidar_dec_units=[64],
        cnn_depth=4,
        free_nats=0.0,
    )
    ag = Agent(cfg)
    data = ag.to_tensors(dreamer_replay.sample(4, 10, np.random.default_rng(0)))
    losses = []
    for _ in range(40):
        loss, _, _ = ag.wm.loss(data)
        ag.model_opt.zero_grad()
        loss.backward()
        ag.model_opt.step()
        losses.append(loss.item())
    assert np.mean(losses[-5:]) < 0.75 * np.mean(losses[:3])
