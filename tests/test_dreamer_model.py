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
    # ... and the sensor that remains still decides the embedding
    mirrored = dict(data, lidar=15.0 - data["lidar"])
    torch.manual_seed(3)
    z3 = wm.embed(mirrored, only=("lidar",))
    assert (z3 - z1).abs().max() > 1e-3


def test_mvae_loss_is_the_full_elbo_plus_each_modality_alone(dreamer_replay):
    # MVAE subsampled training (Wu & Goodman 2018): ELBO(all) + ELBO(lidar) + ELBO(camera),
    # each subset with the absent experts dropped from the product. The reference: the three
    # ELBOs computed one by one with the same random draws (the posterior samples, in order).
    torch.manual_seed(0)
    wm = Agent(_cfg("multimodal", mvae=True)).wm
    data = {
        k: torch.as_tensor(v)
        for k, v in dreamer_replay.sample(B, T, np.random.default_rng(2)).items()
    }
    torch.manual_seed(5)
    full = wm.elbo_terms(data)[0]
    lidar = wm.elbo_terms(data, only=("lidar",))[0]
    camera = wm.elbo_terms(data, only=("camera",))[0]
    torch.manual_seed(5)
    loss, _, metrics = wm.loss(data)
    assert metrics["mvae_lidar_loss"] == lidar and metrics["mvae_camera_loss"] == camera
    assert loss == metrics["model_loss"]
    assert loss.item() == pytest.approx((full + lidar + camera).item(), rel=1e-6)
    # the three terms differ (a subset that kept both experts would give the full ELBO)
    assert len({full.item(), lidar.item(), camera.item()}) == 3
    with pytest.raises(ValueError, match="mvae"):
        _cfg("lidar", mvae=True).validate()


@pytest.mark.parametrize("agent", AGENTS)
def test_each_variants_embedding_depends_on_exactly_the_sensors_it_encodes(agent, dreamer_replay):
    # Perturb one sensor's input at one step: the embedding at that step must change for every
    # sensor the variant encodes (a fused embedding that ignored an input would not), and stay
    # bit for bit the same for a sensor it does not encode; other steps never change.
    torch.manual_seed(0)
    ag = Agent(_cfg(agent))
    data = ag.to_tensors(dreamer_replay.sample(B, T, np.random.default_rng(4)))
    torch.manual_seed(1)
    base = ag.wm.embed(data)  # (B, T, E)
    for sensor in ("lidar", "camera"):
        changed = dict(data)
        x = data[sensor].clone()
        if sensor == "lidar":
            x[0, 2] = 15.0 - x[0, 2]  # (1080,) mirrored ranges
        else:
            x[0, 2] = 255 - x[0, 2]  # (64, 64, 3) inverted pixels
        changed[sensor] = x
        torch.manual_seed(1)
        out = ag.wm.embed(changed)
        others = torch.ones(B, T, dtype=torch.bool)
        others[0, 2] = False
        assert torch.equal(out[others], base[others]), sensor
        if sensor in ag.wm.sensors:
            assert (out[0, 2] - base[0, 2]).abs().max() > 1e-3, f"{agent} ignores its {sensor}"
        else:
            assert torch.equal(out[0, 2], base[0, 2]), f"{agent} reads {sensor} it does not encode"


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
