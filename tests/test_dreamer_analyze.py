"""`python -m dreamer.analyze`: learning curves, turn detection, reconstruction metrics and the
figures, checked against known progress laws, hand-computed track geometry and identities."""

import json
import math
import re

import numpy as np
import pytest
from conftest import make_tiny_run

from dreamer.analyze import cli
from dreamer.analyze.curves import bin_curves, read_metrics, resolve_runs
from dreamer.analyze.inputs import AnalyzeError, lidar_spec, load_track
from dreamer.analyze.points import nearest_steps, parse_points
from dreamer.analyze.reconstruction import METRIC_KEYS, point_metrics
from dreamer.analyze.turns import find_turns


def _read_png(path):
    import matplotlib.image

    return matplotlib.image.imread(path)  # (H, W, 4) float in [0, 1]


# -- curves ---------------------------------------------------------------------------------------
def test_curves_binned_mean_and_band_follow_the_known_progress_law(tmp_path):
    # make_tiny_run's episodes: progress = seed * 0.01 + step / 10_000, steps 1000 .. 12000
    for seed in (0, 1):
        make_tiny_run(tmp_path / f"lidar_s{seed}", "lidar", seed=seed, episodes=12)
    png, js = tmp_path / "out" / "curves.png", tmp_path / "out" / "curves.json"
    cli.main(
        ["curves", "--run", f"lidar={tmp_path}/lidar_s*", "--bins", "12", "--out", str(png)]
        + ["--json", str(js)]
    )
    binned = json.loads(js.read_text())
    v = binned["variants"]["lidar"]
    assert len(v["runs"]) == 2
    edges = np.array(binned["bin_edges"])
    width = edges[1] - edges[0]
    assert edges[-1] == 12000 and len(edges) == 13
    assert v["n"][0] == 0 and v["mean"][0] is None  # no episode before step 1000
    for x, n, mean, lo, hi in zip(binned["x"], v["n"], v["mean"], v["min"], v["max"], strict=True):
        if n == 0:
            continue
        assert n == 2
        # binned at the bin center: the law's value there, within half a bin of its slope
        assert abs(mean - (0.005 + x / 10_000)) <= 0.5 * width / 10_000 + 1e-12
        assert abs(lo - (0.00 + x / 10_000)) <= 0.5 * width / 10_000 + 1e-12
        assert hi - lo == pytest.approx(0.01, abs=1e-12)  # the seeds differ by exactly 0.01
        assert mean == pytest.approx(0.5 * (lo + hi), abs=1e-12)
    img = _read_png(png)
    assert img.shape[:2] == (500, 800)  # figsize (8, 5) at 100 dpi
    assert img[..., :3].std() > 0.01  # something is drawn


def test_curves_band_is_the_95_percent_bootstrap_interval_over_the_seeds(tmp_path):
    """Per bin, the band is the mean's exact 95% bootstrap interval over the runs with data
    there: five seeds at 0, 1, 2, 3, 4 give [0.8, 3.2] (the resample means' 2.5% and 97.5%
    quantiles, hand-checked below), narrower than their [0, 4] range; one seed, no band."""
    for seed in range(5):
        run = tmp_path / f"s{seed}"
        run.mkdir()
        steps = range(100, 1001, 100) if seed else range(100, 401, 100)  # s0 stops at 400
        rows = [{"kind": "episode", "step": s, "time_s": 1.0, "progress": float(seed)}
                for s in steps]  # fmt: skip
        (run / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    binned = bin_curves({"v": [tmp_path / f"s{k}" for k in range(5)]}, bins=2)
    v = binned["variants"]["v"]
    assert v["n"] == [5, 4] and v["min"][0] == 0.0 and v["max"][0] == 4.0
    # the exact bootstrap of the mean of [0, 1, 2, 3, 4]: 5^5 equally likely resamples; the
    # sum S of 5 draws has P(S <= 3) = C(8, 5) / 3125 = 0.018 < 0.025 <= P(S <= 4) = C(9, 5) /
    # 3125 = 0.040, so the 2.5% quantile of the mean is 4 / 5 = 0.8, by symmetry 97.5%: 3.2
    assert (v["ci_lo"][0], v["ci_hi"][0]) == pytest.approx((0.8, 3.2))
    assert v["ci_lo"][1] > 1.0 - 1e-12 and v["ci_hi"][1] < 4.0  # s1-s4 in the second bin
    alone = bin_curves({"v": [tmp_path / "s3"]}, bins=2)["variants"]["v"]
    assert alone["ci_lo"] == [None, None] and alone["mean"] == [3.0, 3.0]


def test_curves_of_different_lengths_count_only_runs_with_data(tmp_path):
    make_tiny_run(tmp_path / "a", "lidar", seed=0, episodes=12)  # steps up to 12000
    make_tiny_run(tmp_path / "b", "lidar", seed=1, episodes=6)  # steps up to 6000
    binned = bin_curves(resolve_runs([], [tmp_path / "a", tmp_path / "b"]), bins=12)
    v = binned["variants"]["lidar"]  # grouped by config.json "agent"
    x = np.array(binned["x"])
    long_only = x > 7000
    assert all(n == 1 for n in np.array(v["n"])[long_only])
    for xi, mean in zip(x[long_only], np.array(v["mean"])[long_only], strict=True):
        assert abs(mean - xi / 10_000) <= 0.05 + 1e-12  # seed 0 alone
    assert v["n"][3] == 2


def test_curves_against_minutes_sum_the_invocations_of_a_resumed_run(tmp_path):
    # Two invocations: the first logs rows at 60 s and 120 s, a kill, a resume (time_s starts
    # again from 0), then rows at 30 s and 90 s of the second: 1, 2, then 2.5 and 3.5 minutes.
    run = tmp_path / "run"
    run.mkdir()
    rows = [
        {"kind": "episode", "step": 100, "time_s": 60.0, "progress": 0.1},
        {"kind": "train", "step": 150, "time_s": 120.0, "model_loss": 1.0},
        {"kind": "episode", "step": 200, "time_s": 120.0, "progress": 0.2},
        {"kind": "resume", "step": 200, "time_s": 0.0},
        {"kind": "episode", "step": 300, "time_s": 30.0, "progress": 0.3},
        {"kind": "episode", "step": 400, "time_s": 90.0, "progress": 0.4},
    ]
    (run / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    minutes, values = read_metrics(run, "episode", "progress", x="minutes")
    np.testing.assert_allclose(minutes, [1.0, 2.0, 2.5, 3.5])
    np.testing.assert_allclose(values, [0.1, 0.2, 0.3, 0.4])
    steps, _ = read_metrics(run, "episode", "progress")
    assert steps.tolist() == [100, 200, 300, 400]
    binned = bin_curves({"run": [run]}, bins=7, x="minutes")  # 0.5-minute bins over [0, 3.5]
    assert binned["x_axis"] == "minutes" and binned["bin_edges"][-1] == 3.5
    assert binned["variants"]["run"]["n"] == [0, 0, 1, 0, 1, 1, 1]
    with pytest.raises(AnalyzeError, match=r"--x must be one of \['minutes', 'steps'\], got 'h'"):
        read_metrics(run, "episode", "progress", x="h")


def test_a_torn_metrics_line_is_skipped_with_a_warning_naming_the_file(tmp_path):
    run = make_tiny_run(tmp_path / "run", "lidar", episodes=4)  # steps 1000 .. 4000
    path = run / "metrics.jsonl"
    with path.open("a") as f:  # dreamer.train killed with SIGKILL in the middle of a write
        f.write('{"kind": "episode", "step": 5000, "progr')
    with pytest.warns(UserWarning, match=re.escape(f"{path}: line 5 is incomplete")):
        steps, values = read_metrics(run, "episode", "progress")
    assert steps.tolist() == [1000, 2000, 3000, 4000]
    np.testing.assert_allclose(values, steps / 10_000)
    # The run resumed and appended: its first row is glued to the torn one (that line is
    # lost, naming its number), the rows after it count again.
    rows = [{"kind": "episode", "step": s, "progress": s / 10_000} for s in (5000, 6000)]
    with path.open("a") as f:
        f.write("".join(json.dumps(r) + "\n" for r in rows))
    with pytest.warns(UserWarning, match=re.escape(f"{path}: line 5 is not a JSON object")):
        steps, _ = read_metrics(run, "episode", "progress")
    assert steps.tolist() == [1000, 2000, 3000, 4000, 6000]
    # The command line draws the curves all the same.
    with pytest.warns(UserWarning, match="ignored"):
        cli.main(["curves", str(run), "--out", str(tmp_path / "c.png")])
    assert (tmp_path / "c.png").stat().st_size > 0


# -- turns ----------------------------------------------------------------------------------------
STRAIGHT_M, RADIUS_M = 20.0, 5.0


def _stadium(path, start_m: float = 0.0, spacing: float = 0.1):
    """A stadium: 20 m straight along +x from (0, 0), a left semicircle of radius 5 m, the back
    straight, a second semicircle; vertex 0 at arc length `start_m`. Returns its length."""
    arc = math.pi * RADIUS_M
    length = 2 * STRAIGHT_M + 2 * arc

    def point(s):
        s %= length
        if s < STRAIGHT_M:
            return s, 0.0
        if s < STRAIGHT_M + arc:
            a = (s - STRAIGHT_M) / RADIUS_M - math.pi / 2
            return STRAIGHT_M + RADIUS_M * math.cos(a), RADIUS_M + RADIUS_M * math.sin(a)
        if s < 2 * STRAIGHT_M + arc:
            return STRAIGHT_M - (s - STRAIGHT_M - arc), 2 * RADIUS_M
        a = (s - 2 * STRAIGHT_M - arc) / RADIUS_M + math.pi / 2
        return RADIUS_M * math.cos(a), RADIUS_M + RADIUS_M * math.sin(a)

    n = round(length / spacing)
    rows = [point(start_m + length * i / n) for i in range(n)]
    body = ",\n".join(f"  [{x:.6f}, {y:.6f}, 1.0, 1.0]" for x, y in rows)
    path.write_text(f'name = "stadium"\ncenterline = [\n{body}\n]\n')
    return length


def test_turns_of_a_stadium_are_the_middles_of_its_semicircles(tmp_path):
    import racesim

    length = _stadium(tmp_path / "stadium.toml")
    turns = find_turns(racesim.Track.load(str(tmp_path / "stadium.toml")))
    assert len(turns) == 2
    arc = math.pi * RADIUS_M
    expected = [(STRAIGHT_M + arc / 2) / length, (2 * STRAIGHT_M + 1.5 * arc) / length]
    for turn, want in zip(turns, expected, strict=True):
        assert turn.fraction == pytest.approx(want, abs=0.05 / length)  # within 5 cm
        assert turn.angle_deg == pytest.approx(180.0, abs=1.0)
        assert turn.min_radius_m == pytest.approx(RADIUS_M, rel=0.05)
    points, labels = parse_points("turns", racesim.Track.load(str(tmp_path / "stadium.toml")))
    assert points == [round(f, 4) for f in expected] and labels == ["turn 1", "turn 2"]


def test_a_turn_across_the_start_line_is_one_turn(tmp_path):
    import racesim

    arc = math.pi * RADIUS_M
    start = 2 * STRAIGHT_M + 1.25 * arc  # a quarter into the second semicircle
    length = _stadium(tmp_path / "shifted.toml", start_m=start)
    turns = find_turns(racesim.Track.load(str(tmp_path / "shifted.toml")))
    assert len(turns) == 2
    # the second semicircle's middle is now 0.25 arc after the start; the first one's follows
    expected = [0.25 * arc / length, (STRAIGHT_M + 0.5 * arc - start) % length / length]
    for turn, want in zip(turns, expected, strict=True):
        assert turn.fraction == pytest.approx(want, abs=0.05 / length)
        assert turn.angle_deg == pytest.approx(180.0, abs=1.0)
    assert turns[0].start > turns[0].end  # spans the start line


def test_training_track_turns_are_the_sweeper_then_the_hairpin():
    turns = find_turns(load_track("training"))
    # tracks/generate.py: 14 m straight, L R10 90 deg, 4 m straight, L R3 180 deg, ...
    assert [round(t.angle_deg / 90) for t in turns[:2]] == [1, 2]
    assert 8.0 < turns[0].min_radius_m < 11.0 and 2.5 < turns[1].min_radius_m < 3.5
    assert [math.copysign(1, t.angle_deg) for t in turns] == [1, 1, -1, -1, 1, 1]


# -- reconstruction metrics -----------------------------------------------------------------------
def _lidar_range_m() -> float:
    """The LiDAR's maximum range: the upper bound of racesim's observation space."""
    import racesim

    env = racesim.RaceVectorEnv(1, sensors=("lidar",))
    high = env.single_observation_space["lidar"].high
    env.close()
    return float(high.max())


def _observation(rng):
    return {
        "lidar": rng.uniform(0.5, _lidar_range_m(), 1080).astype(np.float32),
        "camera": rng.integers(0, 256, (64, 64, 3), dtype=np.uint8),
        "occupancy": rng.integers(0, 2, (64, 64), dtype=np.uint8),
    }


def test_reconstruction_equal_to_the_truth_scores_one():
    truth = _observation(np.random.default_rng(0))
    recon = {**truth, "occupancy": truth["occupancy"].astype(np.float32)}
    m = point_metrics(truth, recon, _lidar_range_m())
    assert set(m) == set(METRIC_KEYS)
    for key in METRIC_KEYS:
        assert m[key] == pytest.approx(1.0, abs=1e-12), key


def test_point_metrics_match_scikit_image_and_skip_what_is_not_decoded():
    from skimage.metrics import structural_similarity

    rng = np.random.default_rng(1)
    truth, other = _observation(rng), _observation(rng)
    recon = {"lidar": 2.0 * truth["lidar"], "camera": other["camera"]}
    range_m = _lidar_range_m()
    m = point_metrics(truth, recon, range_m)
    kw = dict(gaussian_weights=True, sigma=1.5, use_sample_covariance=True)
    t, r = truth["lidar"].astype(np.float64), recon["lidar"].astype(np.float64)
    assert m["lidar_ssim"] == pytest.approx(structural_similarity(t, r, data_range=range_m, **kw))
    assert m["lidar_cosine"] == pytest.approx(1.0)  # a scaled scan points the same way
    ref = structural_similarity(
        truth["camera"].astype(np.float64),
        other["camera"].astype(np.float64),
        data_range=255.0,
        channel_axis=-1,
        **kw,
    )
    assert m["camera_ssim"] == pytest.approx(ref)
    assert m["occupancy_iou"] is None and m["occupancy_ssim"] is None


def test_occupancy_iou_by_hand():
    truth = {"occupancy": np.zeros((64, 64), np.uint8)}
    truth["occupancy"][:32] = 1  # 2048 drivable cells
    pred = np.zeros((64, 64), np.float32)
    pred[16:48] = 0.9  # 2048 predicted, 1024 of them right
    m = point_metrics(truth, {"occupancy": pred}, _lidar_range_m())
    assert m["occupancy_iou"] == pytest.approx(1024 / 3072)


def test_lidar_spec_is_the_envs_lidar():
    import racesim

    angles, range_m = lidar_spec("training")
    env = racesim.RaceVectorEnv(1, sensors=("lidar",))
    obs, _ = env.reset(seed=0)
    assert angles.shape == obs["lidar"].shape[1:] == (1080,)
    np.testing.assert_allclose(angles[[0, -1]], np.radians([-135.0, 135.0]), atol=1e-6)
    assert range_m == env.single_observation_space["lidar"].high.max()
    assert 0.0 < obs["lidar"].max() <= range_m
    env.close()


def test_nearest_steps_need_the_point_to_be_reached():
    # driving from 0.95 across the start line to 0.10 in steps of 0.01
    frac = (0.95 + 0.01 * np.arange(16)) % 1.0
    assert list(nearest_steps(frac, 0.02, 3)) == [6, 7, 8]  # 0.01, 0.02, 0.03
    assert list(nearest_steps(frac, 0.97, 1)) == [2]
    assert nearest_steps(frac, 0.5, 3) is None
    assert nearest_steps(frac, 0.2, 3) is None  # crashed before it


def test_reconstruction_on_the_tiny_run(tiny_multimodal_run, tmp_path, capsys):
    js, md = tmp_path / "r" / "recon.json", tmp_path / "r" / "recon.md"
    result = cli.main(
        ["reconstruction", "--agent", f"mm={tiny_multimodal_run}", "--driver", "waypoint-follower"]
        + ["--max-steps", "160", "--points", "0.005,0.01,0.5", "--window", "3"]
        + ["--out", str(js), "--markdown", str(md)]
    )
    data = json.loads(js.read_text())
    assert data == json.loads(json.dumps(result))
    assert data["track"] == "training" and data["points"] == [0.005, 0.01, 0.5]
    per_point = data["agents"]["mm"]
    assert set(per_point) == {"0.005", "0.01", "0.5"}
    for p in ("0.005", "0.01"):
        for key in ("lidar_ssim", "lidar_cosine", "camera_ssim", "camera_cosine"):
            assert -1.0 <= per_point[p][key] <= 1.0
        assert per_point[p]["occupancy_iou"] is None  # multimodal decodes no map
    assert all(v is None for v in per_point["0.5"].values())  # 1.6 s never reaches half a lap
    table = md.read_text()
    assert "| mm @ 0.5 | n/a | n/a | n/a | n/a | no |" in table
    assert table in capsys.readouterr().out


# -- figures --------------------------------------------------------------------------------------
def _pixels_of(img, color, tol: float = 0.05) -> int:
    """Pixels of an (H, W, 3|4) image within `tol` of a matplotlib color in every channel."""
    from matplotlib.colors import to_rgb

    return int((np.abs(img[..., :3] - np.array(to_rgb(color))).max(-1) < tol).sum())


def _drawn(img) -> float:
    """Fraction of the pixels that are not white."""
    return float((img[..., :3].min(-1) < 0.95).mean())


def _capture_figures(monkeypatch, module) -> list:
    """Record every figure `module` saves (it is still saved as usual)."""
    figures = []
    save = module.save_figure

    def record(fig, path):
        figures.append(fig)
        save(fig, path)

    monkeypatch.setattr(module, "save_figure", record)
    return figures


def test_curves_png_draws_one_colored_line_per_variant(tmp_path):
    # three variants, two seeds each, whose progress laws are 0.3 laps apart (make_tiny_run)
    for label, base in (("a", 0), ("b", 30), ("c", 60)):
        for seed in (base, base + 1):
            make_tiny_run(tmp_path / f"{label}_s{seed}", "lidar", seed=seed, episodes=12)
    png = tmp_path / "curves.png"
    cli.main(["curves", "--bins", "12", "--out", str(png)]
             + [f"--run={v}={tmp_path}/{v}_s*" for v in "abc"])  # fmt: skip
    img = _read_png(png)
    assert img.shape[:2] == (500, 800)  # figsize (8, 5) at 100 dpi
    assert _drawn(img) > 0.02
    # each line (and its legend entry) in its own color of the default cycle, no other color
    cycle = [f"C{k}" for k in range(10) if k != 7]  # C7 is grey, as antialiased text is
    drawn = {c for c in cycle if _pixels_of(img, c) > 100}
    assert drawn == {"C0", "C1", "C2"}


def test_latent_map_png_with_clamped_perplexity(tiny_multimodal_run, tmp_path, capsys, monkeypatch):
    from dreamer.analyze import latent_map

    figures = _capture_figures(monkeypatch, latent_map)
    png = tmp_path / "fig" / "latent.png"
    info = cli.main(
        ["latent-map", "--agent", f"mm={tiny_multimodal_run}", "--driver", "waypoint-follower"]
        + ["--max-steps", "120", "--out", str(png)]
    )
    assert info["states"] == 30  # 120 physics steps / action repeat 4
    assert info["perplexity"] == pytest.approx(29 / 3)
    assert "clamped" in capsys.readouterr().err
    img = _read_png(png)
    assert img.shape[:2] == (550, 1200)
    left, right = img[:, :480], img[:, 480:]
    assert _drawn(left) > 0.01 and _drawn(right) > 0.05  # the points; the track and colorbar
    (fig,) = figures
    embedding, track_ax = fig.axes[:2]
    (points,) = embedding.collections  # one series: the states, colored by track fraction
    assert points.get_offsets().shape == (30, 2) and np.ptp(points.get_offsets(), 0).min() > 0
    fractions = points.get_array()
    assert fractions.shape == (30,) and 0.0 <= fractions.min() and fractions.max() < 0.1
    (centerline,) = track_ax.collections  # the centerline colored from 0 to 1 along the lap
    track = load_track("training")
    assert len(centerline.get_segments()) == len(track.centerline)
    assert centerline.get_array().min() == 0.0 and centerline.get_array().max() > 0.99
    # the walls in grey and the driven path
    assert len(track_ax.lines) == len(track.walls) + 1


def test_recon_grid_png(tiny_multimodal_run, tmp_path, monkeypatch):
    from dreamer.analyze import recon_grid

    figures = _capture_figures(monkeypatch, recon_grid)
    png = tmp_path / "grid.png"
    info = cli.main(
        ["recon-grid", "--agent", f"mm={tiny_multimodal_run}", "--driver", "waypoint-follower"]
        + ["--max-steps", "120", "--points", "0.01,0.5", "--out", str(png)]
    )
    assert info["steps"][1] is None and info["steps"][0] is not None
    img = _read_png(png)
    assert img.shape[:2] == (900, 640)  # 3 rows (camera truth, recon, LiDAR) x 2 points
    reached, missed = img[60:, :320], img[60:, 330:]
    assert _drawn(reached) > 0.4 and _drawn(missed) < 0.05  # the second point: text only
    assert _pixels_of(reached, "tab:red") > 100 and _pixels_of(reached, "k") > 100
    (fig,) = figures
    axes = np.array(fig.axes).reshape(3, 2)
    assert [len(ax.images) for ax in axes[:2, 0]] == [1, 1]  # camera truth, reconstruction
    truth, recon = axes[2, 0].collections  # two LiDAR series: truth and reconstruction
    assert truth.get_offsets().shape == recon.get_offsets().shape == (1080, 2)
    for ax in axes[:, 1]:
        assert not ax.images and not ax.collections and ax.texts[0].get_text() == "not reached"


# -- command-line errors --------------------------------------------------------------------------
CLI_ERRORS = {
    "malformed --agent": (lambda run, bare: ["reconstruction", "--agent", "lidar60"], "'lidar60'"),
    "unknown agent path": (
        lambda run, bare: ["reconstruction", "--agent", "x=/nonexistent/run"],
        "/nonexistent/run",
    ),
    "point outside [0, 1)": (
        lambda run, bare: [
            "recon-grid",
            "--agent",
            f"mm={run}",
            "--points",
            "1.5",
            "--out",
            "g.png",
        ],
        "1.5",
    ),
    "glob matching nothing": (
        lambda run, bare: ["curves", "--run", "a=/nonexistent/run_s*", "--out", "c.png"],
        "/nonexistent/run_s*",
    ),
    "run without metrics.jsonl": (
        lambda run, bare: ["curves", "--run", f"a={bare}", "--out", "c.png"],
        "metrics.jsonl",
    ),
}


@pytest.mark.parametrize("case", list(CLI_ERRORS))
def test_cli_user_errors_exit_2_with_the_value(tiny_multimodal_run, tmp_path, capsys, case):
    bare = tmp_path / "bare_run"
    bare.mkdir()
    make_args, needle = CLI_ERRORS[case]
    with pytest.raises(SystemExit) as exc:
        cli.main(make_args(tiny_multimodal_run, bare))
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err
