"""`dreamer.evaluate`: metric bookkeeping on hand-made and scripted episodes, the harness on the
rule-based drivers, the JSON / Markdown outputs, agents from checkpoints, and the video."""

import json

import numpy as np
import pytest
from conftest import Scripted

from dreamer.harness import DriverController, Episode, EvalSpec, play
from dreamer.metrics import cosine_similarity, markdown_table, ssim, summarize

racesim = pytest.importorskip("racesim")


def _ep(progress, laps=(), collided=False, reward=0.0, race=None, steps=4000):
    return Episode(progress, list(laps), collided, reward, race, steps)


# -- metrics against hand-computed cases -----------------------------------------------------------
def test_summarize_hand_computed_single_agent():
    eps = [
        _ep(1.5, [30.0], reward=150.0),
        _ep(0.25, [], collided=True, reward=24.0),
        _ep(2.0, [28.0, 26.0], reward=200.0),
    ]
    row = summarize(eps)
    assert row["episodes"] == 3
    assert row["mean_progress_laps"] == pytest.approx((1.5 + 0.25 + 2.0) / 3)
    assert row["min_progress_pct"] == pytest.approx(25.0)
    assert row["max_progress_pct"] == pytest.approx(200.0)
    assert row["mean_lap_time_s"] == pytest.approx((30 + 28 + 26) / 3)
    assert row["best_lap_time_s"] == pytest.approx(26.0)
    assert row["mean_reward"] == pytest.approx((150 + 24 + 200) / 3)
    assert row["collisions_pct"] == pytest.approx(100 / 3)
    assert row["race_wins_pct"] is None  # no race


def test_summarize_race_caps_progress_and_counts_wins():
    eps = [
        _ep(1.0, [21.0], race=1),
        _ep(1.0, [22.0], race=-1),
        _ep(0.5, [], collided=True, race=0),
        _ep(1.0, [20.5], race=1),
    ]
    row = summarize(eps, race_laps=1)
    assert row["mean_progress_pct"] == pytest.approx((100 + 100 + 50 + 100) / 4)
    assert row["race_wins_pct"] == pytest.approx(50.0)
    assert row["collisions_pct"] == pytest.approx(25.0)
    assert row["best_lap_time_s"] == pytest.approx(20.5)
    # No lap completed at all: lap times do not apply.
    assert summarize([_ep(0.3, collided=True)])["mean_lap_time_s"] is None
    with pytest.raises(ValueError, match="at least one episode"):
        summarize([])


def test_summarize_race_diagnostics_hand_computed():
    """What the races did, per run: a race is finished at exactly its distance, solo laps and
    following are means, the smallest gap a median, passes and passed-back counts sums (over
    the duels: a race the opponent never met has none)."""
    import dataclasses

    def duel(progress, race, solo, gap, follow, passes, passed, collided=False):
        return dataclasses.replace(
            _ep(progress, [22.0] if progress >= 1 else [], collided, race=race),
            solo_lap_time_s=solo, min_gap_m=gap, follow_time_s=follow, passes=passes,
            passed=passed,
        )  # fmt: skip

    eps = [
        duel(1.0, 1, 20.0, 0.5, 2.0, 1, 0),  # finished at exactly one lap: a finish
        duel(1.0, -1, 23.0, 1.5, 9.0, 2, 2),
        duel(0.999, 0, 21.0, -0.2, 0.0, 0, 0, collided=True),
        duel(1.0, 1, 30.0, 3.0, 1.0, 3, 1),
        _ep(1.0, [25.0], race=-1),  # never met the opponent: no duel figures, still a finish
    ]
    row = summarize(eps, race_laps=1)
    assert row["finishes_pct"] == pytest.approx(80.0)  # 4 of 5 reached 1.0 lap
    assert row["mean_solo_lap_time_s"] == pytest.approx((20 + 23 + 21 + 30) / 4)  # median 22
    assert row["median_min_gap_m"] == pytest.approx(1.0)  # (0.5 + 1.5) / 2; the mean is 1.2
    assert row["mean_follow_time_s"] == pytest.approx(3.0)
    assert (row["passes"], row["passed"]) == (6, 3)
    assert row["race_wins_pct"] == pytest.approx(40.0)
    assert row["collisions_pct"] == pytest.approx(20.0)
    alone = summarize([_ep(1.0, [25.0], race=-1)], race_laps=1)
    assert alone["median_min_gap_m"] is None and alone["passes"] is None


def test_markdown_table_marks_missing_figures():
    text = markdown_table({"a": {"x": 1.234, "y": None}}, (("x", "X", ".1f"), ("y", "Y", ".1f")))
    assert text.splitlines()[2] == "| a | 1.2 | n/a |"


def test_ssim_known_cases():
    rng = np.random.default_rng(0)
    a = rng.uniform(0, 15, 1080)
    assert ssim(a, a, 15.0) == pytest.approx(1.0)
    # Constant signals: variances and covariance vanish, so SSIM = (2 m n + C1) / (m^2 + n^2 + C1).
    c1 = (0.01 * 15.0) ** 2
    m, n = 4.0, 6.0
    expected = (2 * m * n + c1) / (m * m + n * n + c1)
    assert ssim(np.full(64, m), np.full(64, n), 15.0) == pytest.approx(expected)
    # A sign-flipped pattern around the same mean is anti-correlated: SSIM < 0.
    x = np.tile([1.0, -1.0], 32) + 5.0
    assert ssim(x, 10.0 - x, 15.0) < 0.0
    with pytest.raises(ValueError, match="equal shapes"):
        ssim(a, a[:-1], 15.0)


def test_ssim_matches_scikit_image():
    skm = pytest.importorskip("skimage.metrics")
    rng = np.random.default_rng(1)
    img = rng.integers(0, 256, (64, 64, 3)).astype(np.uint8)
    noisy = np.clip(img + rng.normal(0, 25, img.shape), 0, 255).astype(np.uint8)
    ref = skm.structural_similarity(
        img, noisy, data_range=255, channel_axis=-1, gaussian_weights=True, sigma=1.5,
        use_sample_covariance=True,
    )  # fmt: skip
    assert ssim(img, noisy, 255.0, channel_axis=-1) == pytest.approx(ref, abs=1e-9)


def test_cosine_similarity_hand_computed():
    assert cosine_similarity([1, 0], [1, 1]) == pytest.approx(1 / np.sqrt(2))
    assert cosine_similarity([1, 2, 3], [2, 4, 6]) == pytest.approx(1.0)
    assert cosine_similarity([1, 0], [-1, 0]) == pytest.approx(-1.0)
    with pytest.raises(ValueError, match="zero vector"):
        cosine_similarity([0, 0], [1, 1])


# -- the harness on scripted and rule-based drivers ----------------------------------------------


def _length(track_name):
    """Length of a track's closed centerline, meters."""
    c = racesim.Track.load(track_name).centerline
    return float(np.sum(np.linalg.norm(np.roll(c, -1, axis=0) - c, axis=1)))


def test_waypoint_follower_alone_completes_laps_without_collision():
    length = _length("training")
    eps, _ = play(DriverController("waypoint-follower"), EvalSpec(track="training", episodes=2))
    row = summarize(eps)
    assert row["collisions_pct"] == 0.0
    assert row["min_progress_pct"] >= 100.0  # at least one full lap in 40 s
    # It cruises at 3.4 m/s along the centerline: one lap takes about length / 3.4.
    assert row["mean_lap_time_s"] == pytest.approx(length / 3.4, rel=0.05)
    # 40 s of driving at 3.4 m/s (corners cut a little, the start from standstill costs a little).
    assert row["mean_progress_laps"] == pytest.approx(40.0 * 3.4 / length, rel=0.05)


def test_race_bookkeeping_scripted_races():
    length = _length("head_to_head")
    wf = DriverController("waypoint-follower")
    base = EvalSpec(
        track="head_to_head", scenario="head_to_head", episodes=2, race_laps=1, start="grid"
    )  # the fixed race: its gap is exactly 3 m, the opponent's pace exactly 3.4 m/s
    # Same driver, starting 3 m behind the opponent: it never catches up, every race is lost.
    behind = summarize(play(wf, base)[0], race_laps=1)
    assert behind["race_wins_pct"] == 0.0 and behind["mean_progress_pct"] == 100.0
    # The opponent 3 m behind the ego (a gap of a lap less 3 m): every race is won.
    ahead_spec = EvalSpec(**{**base.__dict__, "opponent_gap_m": length - 3.0})
    ahead = summarize(play(wf, ahead_spec)[0], race_laps=1)
    assert ahead["race_wins_pct"] == 100.0 and ahead["collisions_pct"] == 0.0
    # The race ends when the ego is home: one lap, and its lap time is the one it drives alone.
    alone = summarize(play(wf, EvalSpec(track="head_to_head", episodes=1))[0])
    assert ahead["mean_lap_time_s"] == pytest.approx(alone["mean_lap_time_s"], abs=0.05)
    # A car that stands still never finishes and never wins. The waypoint follower does not avoid
    # cars: a lap later it runs into the standing ego from behind, just short of the line.
    still_eps = play(Scripted(0.005, 0.0), base)[0]
    assert all(e.race_result in (0, -1) and e.collided for e in still_eps)
    still = summarize(still_eps, race_laps=1)
    assert still["race_wins_pct"] == 0.0 and still["mean_lap_time_s"] is None
    assert still["mean_progress_pct"] < 5.0


def test_collision_rate_of_a_car_steering_into_the_wall():
    eps, _ = play(Scripted(1.0, 1.0), EvalSpec(track="training", episodes=3))
    row = summarize(eps)
    assert row["collisions_pct"] == 100.0
    assert all(e.physics_steps < 4000 for e in eps)  # ended early, on the collision


# -- the command line ---------------------------------------------------------------------
def test_cli_json_layout_and_markdown(tmp_path, capsys):
    from dreamer.evaluate import main

    out, md = tmp_path / "r.json", tmp_path / "r.md"
    main(
        ["--policy", "waypoint-follower", "--policy", "follow-the-gap", "--episodes", "2",
         "--max-episode-steps", "600", "--out", str(out), "--markdown", str(md)]
    )  # fmt: skip
    results = json.loads(out.read_text())
    assert set(results["agents"]) == {"waypoint-follower", "follow-the-gap"}
    row = results["agents"]["waypoint-follower"]
    for key in (
        "episodes", "mean_progress_pct", "min_progress_pct", "max_progress_pct",
        "mean_lap_time_s", "best_lap_time_s", "mean_reward", "race_wins_pct", "collisions_pct",
    ):  # fmt: skip
        assert key in row
    assert row["race_wins_pct"] is None  # single agent: no race
    assert row["mean_lap_time_s"] is None  # 6 s is too short for a lap
    assert row["tracks"]["training"]["episodes"] == 2
    assert "| waypoint-follower |" in md.read_text()
    assert "| follow-the-gap |" in capsys.readouterr().out


def test_a_drivers_only_evaluation_never_imports_torch(tmp_path):
    """The rule-based drivers are evaluated without loading torch (a second of startup, not
    four): a fresh process evaluating one never has torch in sys.modules, and writes the same
    results as this process, which has torch loaded."""
    import subprocess
    import sys

    argv = ["--policy", "pure-pursuit", "--episodes", "2", "--max-episode-steps", "300"]
    script = (
        "import sys; from dreamer.evaluate import main; "
        f"main([*{argv!r}, '--out', sys.argv[1]]); print('TORCH', 'torch' in sys.modules)"
    )
    out = tmp_path / "fresh.json"
    proc = subprocess.run(
        [sys.executable, "-c", script, str(out)], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "TORCH False" in proc.stdout
    from dreamer.evaluate import main

    main([*argv, "--out", str(tmp_path / "here.json")])
    fresh, here = (json.loads(p.read_text()) for p in (out, tmp_path / "here.json"))
    assert fresh["agents"] == here["agents"]
    assert fresh["agents"]["pure-pursuit"]["tracks"]["training"]["episodes"] == 2


def test_cli_accepts_an_f1tenth_centerline_csv(tmp_path):
    from dreamer.evaluate import main

    theta = np.linspace(0, 2 * np.pi, 200, endpoint=False)
    rows = np.stack([12 * np.cos(theta), 12 * np.sin(theta), np.full(200, 1.2), np.full(200, 1.2)])
    path = tmp_path / "circle.csv"
    np.savetxt(path, rows.T, delimiter=",", header="x_m,y_m,w_tr_right_m,w_tr_left_m")
    results = main(["--policy", "waypoint-follower", "--episodes", "1", "--track", str(path)])
    row = results["agents"]["waypoint-follower"]
    # 40 s at 3.4 m/s on a 75.4 m circle: about 1.8 laps (less the start from standstill).
    assert row["mean_progress_laps"] == pytest.approx(40 * 3.4 / (2 * np.pi * 12), rel=0.05)
    assert row["collisions_pct"] == 0.0


def test_cli_errors_exit_2_with_the_reason(tmp_path, capsys):
    from dreamer.evaluate import main

    with pytest.raises(SystemExit) as err:
        main(["--agent", "x=" + str(tmp_path / "missing")])
    assert err.value.code == 2 and "no checkpoint" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main([])
    assert "at least one --agent or --policy" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["--policy", "waypoint-follower", "--video", str(tmp_path / "v.avi")])
    assert ".mp4 or .gif" in capsys.readouterr().err


def test_agent_checkpoint_with_dropout_planning_and_video(tiny_multimodal_run, tmp_path):
    import imageio_ffmpeg

    from dreamer.evaluate import main

    video = tmp_path / "ep.mp4"
    results = main(
        ["--agent", f"mm={tiny_multimodal_run}", "--episodes", "2", "--max-episode-steps", "200",
         "--sensor-dropout", "camera", "--plan-samples", "4", "--horizon", "3",
         "--video", str(video)]
    )  # fmt: skip
    row = results["agents"]["mm"]
    assert row["episodes"] == 2  # what the flags change: test_plan_samples_change_the_actions
    assert results["settings"]["sensor_dropout"] == "camera"
    assert results["settings"]["plan_samples"] == 4
    frames = results["video"]["frames"]
    reader = imageio_ffmpeg.read_frames(str(video))
    meta = next(reader)
    assert sum(1 for _ in reader) == frames >= 1
    assert meta["size"][1] == 256  # every frame is 256 pixels high


def test_video_frames_follow_the_episode(tmp_path):
    """A driver's 400-step episode at action repeat 4 is 100 agent steps: 100 GIF frames."""
    from PIL import Image

    from dreamer.evaluate import main

    video = tmp_path / "wf.gif"
    main(["--policy", "waypoint-follower", "--episodes", "1", "--max-episode-steps", "400",
          "--video", str(video)])  # fmt: skip
    with Image.open(video) as gif:
        assert gif.n_frames == 100
        assert gif.info["duration"] == 40  # 25 frames/s = real time at 4 x 10 ms


def test_sensor_dropout_needs_a_multimodal_agent(tmp_path, capsys):
    from conftest import make_tiny_run

    from dreamer.evaluate import main

    run = make_tiny_run(tmp_path / "lidar", "lidar")
    with pytest.raises(SystemExit):
        main(["--agent", f"l={run}", "--sensor-dropout", "camera"])
    assert "needs a multimodal agent" in capsys.readouterr().err


# -- planning and sensor dropout change what the agent does ---------------------------------------
def _controller(run, *flags):
    """The AgentController `python -m dreamer.evaluate --agent mm=RUN FLAGS` builds."""
    from dreamer.evaluate import build_parser, make_controllers

    args = build_parser().parse_args(["--agent", f"mm={run}", "--checkpoint", "last", *flags])
    (controller,), _ = make_controllers(args)
    return controller


def _first_actions(controller, env, seed=0, steps=3):
    """(steps, N, 2) actions of `controller` from the env's reset, torch reseeded before each
    step (the PoE sample and planning's draws then match between controllers)."""
    import torch

    obs, _ = env.reset(seed=0)
    controller.reset(env.num_envs)
    actions, first = [], np.ones(env.num_envs, bool)
    for t in range(steps):
        torch.manual_seed(seed + t)
        action = controller.act(env, obs, first)
        actions.append(action)
        obs, *_ = env.step(action)
        first = np.zeros(env.num_envs, bool)
    return np.stack(actions)


@pytest.fixture(scope="module")
def four_envs():
    env = racesim.RaceVectorEnv(4, sensors=("lidar", "camera"), action_repeat=4, seed=0)
    yield env
    env.close()


def test_plan_samples_change_the_actions(tiny_multimodal_run, four_envs):
    direct = _first_actions(_controller(tiny_multimodal_run), four_envs)
    # One sample is the actor's mode alone: planning then takes exactly the direct action.
    one = _first_actions(_controller(tiny_multimodal_run, "--plan-samples", "1"), four_envs)
    np.testing.assert_allclose(one, direct, atol=1e-6)
    # With 8 imagined sequences the best-scored first action is mostly not the mode's.
    planned = _first_actions(
        _controller(tiny_multimodal_run, "--plan-samples", "8", "--horizon", "3"), four_envs
    )
    differs = np.abs(planned - direct).max(-1) > 1e-3  # (steps, N)
    assert differs.sum() >= differs.size // 2, differs


def test_sensor_dropout_changes_the_actions(tiny_multimodal_run, four_envs):
    direct = _first_actions(_controller(tiny_multimodal_run), four_envs)
    for sensor in ("camera", "lidar"):
        dropped = _controller(tiny_multimodal_run, "--sensor-dropout", sensor)
        assert dropped.drop == (sensor,)
        actions = _first_actions(dropped, four_envs)
        assert np.abs(actions - direct).max() > 1e-3, sensor


@pytest.mark.parametrize("variant", ["multimodal", "multimodal-map", "multi-rssm"])
@pytest.mark.parametrize("sensor", ["camera", "lidar"])
def test_a_dropped_sensor_has_no_influence_on_the_posterior(variant, sensor, dreamer_replay):
    """Perturbing the dropped sensor's input leaves the posterior bit for bit the same (the
    same torch seed draws the same PoE sample); without dropout the same perturbation moves it."""
    import torch

    from dreamer.agent import Agent
    from dreamer.config import PRESETS, Config

    torch.manual_seed(0)
    agent = Agent(Config(**{**PRESETS["tiny"], "agent": variant}))
    episode = dreamer_replay.episodes[0]
    steps = [{k: episode[k][t : t + 3] for k in agent.wm.sensors} for t in range(3)]  # N = 3
    env = racesim.RaceVectorEnv(3, sensors=(sensor,))
    space = env.observation_space[sensor]  # (3, ...): random readings the sensor could give
    env.close()
    space.seed(1)

    def perturbed(obs):
        return {**obs, sensor: space.sample()}

    def posterior(observations, drop):
        torch.manual_seed(7)
        state, first = None, np.ones(3, bool)
        for obs in observations:
            _, state = agent.policy(obs, state, first, explore=False, drop=drop)
            first = np.zeros(3, bool)
        return state[0]  # {"mean", "std", "stoch", "deter"} of the posterior

    other = [perturbed(obs) for obs in steps]
    same = posterior(steps, (sensor,)), posterior(other, (sensor,))
    for key in same[0]:
        assert torch.equal(same[0][key], same[1][key]), key
    moved = posterior(steps, ()), posterior(other, ())
    assert not torch.allclose(moved[0]["mean"], moved[1]["mean"])


def test_an_agents_results_do_not_depend_on_the_agents_evaluated_before_it(tiny_multimodal_run):
    """Each controller's episodes start from torch's generator seeded with the evaluation seed:
    evaluating A alone and A after B (same process) gives the same episodes."""
    from dreamer.evaluate import main

    common = ["--episodes", "2", "--max-episode-steps", "120", "--checkpoint", "last"]
    alone = main(["--agent", f"a={tiny_multimodal_run}", *common])
    after = main(["--agent", f"b={tiny_multimodal_run}", "--agent", f"a={tiny_multimodal_run}",
                  *common])  # fmt: skip
    runs = lambda r: r["agents"]["a"]["tracks"]["training"]["runs"]  # noqa: E731
    assert runs(alone) == runs(after)


def test_run_and_agent_are_one_flag_of_trained_runs():
    """`--run NAME=PATH` names what it takes (a trained run); `--agent` stays the same flag,
    so both append to one list in the order given."""
    from dreamer.evaluate import build_parser

    args = build_parser().parse_args(["--run", "a=runs/x", "--agent", "b=runs/y/best.pt"])
    assert args.agent == ["a=runs/x", "b=runs/y/best.pt"]
