"""Every agent variant learns: on one fixed batch of real racesim episodes, a few world-model
updates lower its loss, and each decoder's own reconstruction term and the reward term with it."""

import numpy as np
import pytest
import torch

from dreamer.agent import Agent
from dreamer.config import AGENTS, DECODED_TARGETS, PRESETS, Config

torch.set_num_threads(1)

UPDATES = 10
"""World-model updates on the fixed batch, measured after every half."""
MODEL_LR = 3e-3
"""The tiny preset with a learning rate at which a few updates show (at its default 6e-4 the
occupancy decoders move by ~0.1% in ten updates)."""


@pytest.mark.parametrize("agent", AGENTS)
def test_world_model_loss_and_each_reconstruction_fall_on_a_fixed_batch(agent, dreamer_replay):
    torch.manual_seed(0)
    ag = Agent(Config(**{**PRESETS["tiny"], "agent": agent, "model_lr": MODEL_LR}))
    data = ag.to_tensors(dreamer_replay.sample(4, 8, np.random.default_rng(0)))  # (4, 8, ...)

    def measure() -> dict[str, float]:
        torch.manual_seed(1)  # the same posterior and PoE samples at every measurement
        with torch.no_grad():
            _, _, metrics = ag.wm.loss(data)
        return {k: float(v) for k, v in metrics.items()}

    history = [measure()]
    for update in range(1, UPDATES + 1):
        loss, _, _ = ag.wm.loss(data)
        ag.model_opt.zero_grad(set_to_none=True)
        loss.backward()
        ag.model_opt.step()
        if update % (UPDATES // 2) == 0:
            history.append(measure())
    model = [h["model_loss"] for h in history]
    assert model[0] > model[1] > model[2], model
    before, after = history[0], history[-1]
    for key in [f"{t}_loss" for t in DECODED_TARGETS[agent]] + ["reward_loss"]:
        assert after[key] < before[key], (key, before[key], after[key])
