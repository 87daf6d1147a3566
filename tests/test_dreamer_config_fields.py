"""Config fields: every option has a checked range, the paper preset is racing_dreamer's, old
config.json files load as they ran, and the reward weights are recorded."""

from __future__ import annotations

import dataclasses
import json

import pytest
import torch
from torch import nn

import racesim
from dreamer.agent import Agent
from dreamer.config import PRESETS, Config, load_config, parse_config


def _kind(f: dataclasses.Field) -> type:
    default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
    return f.metadata["kind"] or type(default)


NUMERIC = [f for f in dataclasses.fields(Config) if _kind(f) in (int, float, list)]
"""Every numeric option (lidar_dec_units: a list of integers)."""


def _bad_value(f: dataclasses.Field):
    """A value just outside the field's declared range."""
    meta = f.metadata
    if meta["ge"] is not None:
        return meta["ge"] - 1
    if meta["gt"] is not None:
        return meta["gt"]
    return meta["le"] + 1


def test_every_numeric_option_declares_its_range():
    unbounded = [f.name for f in NUMERIC if all(f.metadata[k] is None for k in ("ge", "gt", "le"))]
    assert unbounded == []


@pytest.mark.parametrize("f", NUMERIC, ids=lambda f: f.name)
def test_every_numeric_option_rejects_values_outside_its_range(f):
    base = Config(**PRESETS["tiny"])
    bad = _bad_value(f)
    value = [bad] if f.name == "lidar_dec_units" else bad
    with pytest.raises(ValueError, match=f"^{f.name} ") as err:
        dataclasses.replace(base, **{f.name: value}).validate()
    assert f"got {bad!r}" in str(err.value) and "must be" in str(err.value)
    with pytest.raises(ValueError, match=f"^{f.name} .*must be"):
        dataclasses.replace(base, **{f.name: "3"}).validate()  # a string is not a number
    if f.name not in ("lidar_dec_units",):
        with pytest.raises(ValueError, match=f"^{f.name} .*must be"):
            dataclasses.replace(base, **{f.name: True}).validate()  # nor is a bool


def test_paper_preset_is_racing_dreamers_and_the_cpu_presets_keep_their_measured_choices():
    paper = parse_config(["--preset", "paper"])
    assert paper.grad_clip == 1.0 and paper.cnn_act == "relu" and paper.act == "elu"
    for name in ("cpu", "tiny"):
        cfg = parse_config(["--preset", name])
        assert cfg.grad_clip == 100.0 and cfg.cnn_act == "elu" and cfg.act == "elu"
    small = {**PRESETS["tiny"], "agent": "multimodal-map", "cnn_act": "relu", "act": "elu"}
    agent = Agent(Config(**small))
    cnn_acts = {type(m) for name in ("camera",) for m in agent.wm.encoders[name].modules()}
    cnn_acts |= {type(m) for d in ("occupancy",) for m in agent.wm.decoders[d].net.modules()}
    dense_acts = {type(m) for m in agent.wm.encoders["lidar"].modules()}
    dense_acts |= {type(m) for m in agent.behavior.actor.modules()}
    assert nn.ReLU in cnn_acts and nn.ELU not in cnn_acts
    assert nn.ELU in dense_acts and nn.ReLU not in dense_acts
    camera = Agent(Config(**{**small, "agent": "camera"}))
    assert nn.ReLU in {type(m) for m in camera.wm.decoders["camera"].net.modules()}


def test_a_config_json_from_before_the_new_fields_loads_as_that_run_ran(tmp_path):
    cfg = parse_config(["--preset", "cpu", "--act", "silu"])
    old = json.loads(cfg.to_json())
    for name in ("cnn_act", "select_every", "select_episodes", "steer_penalty"):
        del old[name]
    path = tmp_path / "config.json"
    path.write_text(json.dumps(old))
    loaded = load_config(path)
    assert loaded.cnn_act == "silu"  # the CNNs used `act` before cnn_act existed
    assert loaded.select_every == PRESETS["cpu"]["select_every"]  # the run's preset's value
    assert loaded.select_episodes == Config.select_episodes and loaded.steer_penalty is None


def test_reward_weights_default_to_the_scenario_and_are_recorded(tmp_path):
    assert parse_config(["--preset", "tiny"]).reward_overrides() == {}
    cfg = parse_config(
        [
            "--preset",
            "tiny",
            "--steer-penalty",
            "0.1",
            "--collision-penalty",
            "-2",
            "--progress-scale",
            "50",
        ]
    )
    overrides = cfg.reward_overrides()
    assert overrides == {
        "progress_scale": 50.0,
        "collision_penalty": -2.0,
        "steer_change_penalty": 0.1,
    }
    path = tmp_path / "config.json"
    path.write_text(cfg.to_json())
    assert load_config(path) == cfg and json.loads(path.read_text())["steer_penalty"] == 0.1
    env = racesim.RaceVectorEnv(1, reward=overrides)  # racesim's own names for the terms
    assert env.reward_terms == overrides  # and they are the terms the env scores with
    env.close()


def test_torch_is_not_imported_by_parsing():
    """config.py parses before torch is loaded (OMP_WAIT_POLICY must precede it)."""
    import subprocess
    import sys

    code = (
        "import sys; from dreamer.config import parse_config; parse_config([]); "
        "print('torch' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.stdout.strip() == "False", out.stderr
    assert torch.__version__  # (this process has it; the child must not)
