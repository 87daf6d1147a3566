"""Config: --help lists every option with its default; presets and flags compose in order."""

import dataclasses

import pytest

from dreamer.config import PRESETS, Config, build_parser, load_config, parse_config


def test_help_lists_every_option_and_default():
    text = build_parser().format_help()
    for f in dataclasses.fields(Config):
        flag = "--" + f.name.rstrip("_").replace("_", "-")
        assert flag in text, flag
    assert "(default: 6e-04)" in text or "(default: 0.0006)" in text


def test_preset_then_explicit_flags_override_defaults(tmp_path):
    cfg = parse_config(["--preset", "cpu", "--batch-size", "7", "--agent", "lidar", "--no-pcont"])
    assert cfg.batch_size == 7  # explicit flag beats the preset
    assert cfg.batch_length == PRESETS["cpu"]["batch_length"]
    assert cfg.model_lr == Config.model_lr  # untouched by the preset
    assert cfg.pcont is False and cfg.resolved_action_repeat() == 8
    assert parse_config(["--preset", "auto"], cuda_available=False).preset == "cpu"
    assert parse_config(["--preset", "auto"], cuda_available=True).preset == "paper"
    assert parse_config(["--agent", "camera", "--preset", "paper"]).resolved_action_repeat() == 4
    path = tmp_path / "config.json"
    path.write_text(cfg.to_json())
    assert load_config(path) == cfg


@pytest.mark.parametrize(
    "argv, word",
    [
        (["--agent", "sonar"], "sonar"),
        (["--device", "tpu"], "tpu"),
        (["--batch-size", "0"], "batch_size"),
        (["--gamma", "1.5"], "gamma"),
    ],
)
def test_bad_values_raise_errors_naming_them(argv, word):
    with pytest.raises(ValueError, match=word):
        parse_config(["--preset", "tiny", *argv])
