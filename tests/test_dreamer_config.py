"""Config: the command line has exactly the documented flags, each setting its field; --help
shows the defaults; presets and flags compose in order; bad values raise errors naming them."""

import pytest

from dreamer.config import PRESETS, Config, build_parser, load_config, parse_config

# Every flag of `python -m dreamer.train` and the Config field it sets, by value type (written
# out: a renamed or dropped flag breaks scripts and sweep files, so it must fail here).
STR_FLAGS = {
    "--agent": "agent", "--preset": "preset", "--track": "track", "--eval-track": "eval_track",
    "--scenario": "scenario", "--logdir": "logdir", "--device": "device", "--act": "act",
    "--cnn-act": "cnn_act", "--vehicle-model": "vehicle_model", "--precision": "precision",
}  # fmt: skip
INT_FLAGS = {
    "--steps": "steps", "--num-envs": "num_envs", "--seed": "seed", "--threads": "threads",
    "--action-repeat": "action_repeat", "--max-episode-steps": "max_episode_steps",
    "--eval-max-episode-steps": "eval_max_episode_steps", "--deter": "deter",
    "--stoch": "stoch", "--hidden": "hidden", "--units": "units", "--cnn-depth": "cnn_depth",
    "--lidar-layers": "lidar_layers", "--lidar-embed": "lidar_embed",
    "--occ-depth": "occ_depth", "--z-pi": "z_pi", "--fusion-units": "fusion_units",
    "--reward-layers": "reward_layers", "--value-layers": "value_layers",
    "--actor-layers": "actor_layers", "--batch-size": "batch_size",
    "--batch-length": "batch_length", "--prefill": "prefill",
    "--replay-capacity": "replay_capacity", "--pretrain": "pretrain",
    "--train-every": "train_every", "--train-steps": "train_steps", "--horizon": "horizon",
    "--log-every": "log_every", "--eval-every": "eval_every",
    "--eval-episodes": "eval_episodes", "--video-frames": "video_frames",
    "--checkpoint-every": "checkpoint_every", "--select-every": "select_every",
    "--keep-every": "keep_every",
    "--select-episodes": "select_episodes",
}  # fmt: skip
FLOAT_FLAGS = {
    "--min-std": "min_std", "--free-nats": "free_nats", "--kl-scale": "kl_scale",
    "--beta-lidar": "beta_lidar", "--beta-camera": "beta_camera",
    "--beta-occupancy": "beta_occupancy", "--pcont-scale": "pcont_scale",
    "--model-lr": "model_lr", "--actor-lr": "actor_lr", "--value-lr": "value_lr",
    "--grad-clip": "grad_clip", "--adam-eps": "adam_eps", "--gamma": "gamma",
    "--lambda": "lambda_", "--actor-init-std": "actor_init_std",
    "--actor-entropy": "actor_entropy", "--expl-noise": "expl_noise", "--minutes": "minutes",
    "--progress-scale": "progress_scale", "--collision-penalty": "collision_penalty",
    "--steer-penalty": "steer_penalty",
}  # fmt: skip
BOOL_FLAGS = {
    "--resume": "resume", "--omp-passive": "omp_passive", "--compile": "compile",
    "--pcont": "pcont", "--mvae": "mvae", "--channels-last": "channels_last",
    "--prefetch": "prefetch", "--overlap": "overlap",
}  # fmt: skip
LIST_FLAGS = {"--lidar-dec-units": "lidar_dec_units"}


def test_the_command_line_has_exactly_the_documented_flags():
    parser = build_parser()
    options = {s for a in parser._actions for s in a.option_strings} - {"-h", "--help"}
    negations = {"--no-" + flag[2:] for flag in BOOL_FLAGS}
    documented = {**STR_FLAGS, **INT_FLAGS, **FLOAT_FLAGS, **BOOL_FLAGS, **LIST_FLAGS}
    assert options == set(documented) | negations
    fields = set(Config.__dataclass_fields__)
    assert set(documented.values()) == fields  # one flag per field, no field without a flag
    text = parser.format_help()
    for flag in sorted(options):
        assert flag in text, flag
    assert "(default: 6e-04)" in text or "(default: 0.0006)" in text


def test_every_flag_sets_its_own_field():
    parser = build_parser()
    for flag, name in STR_FLAGS.items():
        assert getattr(parser.parse_args([flag, "x"]), name) == "x", flag
    for flag, name in INT_FLAGS.items():
        assert getattr(parser.parse_args([flag, "7"]), name) == 7, flag
    for flag, name in FLOAT_FLAGS.items():
        assert getattr(parser.parse_args([flag, "0.25"]), name) == 0.25, flag
    for flag, name in BOOL_FLAGS.items():
        assert getattr(parser.parse_args([flag]), name) is True, flag
        assert getattr(parser.parse_args(["--no-" + flag[2:]]), name) is False, flag
        assert getattr(parser.parse_args([]), name) is None, flag  # unset: the preset decides
    for flag, name in LIST_FLAGS.items():
        assert getattr(parser.parse_args([flag, "3", "4"]), name) == [3, 4], flag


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
        (["--vehicle-model", "dynamic"], "vehicle_model"),
    ],
)
def test_bad_values_raise_errors_naming_them(argv, word):
    with pytest.raises(ValueError, match=word):
        parse_config(["--preset", "tiny", *argv])


def test_help_groups_every_flag_in_its_section_and_shows_choices_and_clean_metavars():
    """`dreamer.train --help`: the sections of HELP_GROUPS in Config's order, each flag in the
    section of the last group start before its field; choices as the metavar; `--lambda`
    reads LAMBDA (not the field's LAMBDA_)."""
    import dataclasses

    from dreamer.config import AGENTS, HELP_GROUPS, flag_of

    parser = build_parser()
    sections = {g.title: {a.dest for a in g._group_actions} for g in parser._action_groups}
    names = [f.name for f in dataclasses.fields(Config)]
    starts = [names.index(n) for n in HELP_GROUPS]
    assert starts == sorted(starts) and starts[0] == 0  # every field falls in a section
    for k, (first, title) in enumerate(HELP_GROUPS.items()):
        end = starts[k + 1] if k + 1 < len(starts) else len(names)
        assert sections[title] == set(names[names.index(first) : end]), title
    text = parser.format_help()
    assert "LAMBDA_" not in text and "--lambda LAMBDA" in text
    assert "--agent {" + ",".join(AGENTS) + "}" in text
    assert f"{flag_of('lambda_')} LAMBDA" in text
