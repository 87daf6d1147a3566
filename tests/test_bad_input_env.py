"""Bad input against the racesim Python API (issue 16, the simulator side).

Every case runs in its own interpreter with a timeout (`conftest.run_python`), so an abort, a
panic reaching Python or a hang fails the test instead of taking pytest down. Each asserts the
exception type and that the message names the problem.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from conftest import run_python

TIMEOUT_S = 120
"""Per case: far more than any case needs, still a failure instead of a hang."""

SETUP = """
import numpy as np
import racesim
from racesim import RaceEnv, RaceVectorEnv, Track
"""


def expect_error(body: str, exc: str, *needles: str, timeout: float = TIMEOUT_S) -> dict:
    """Runs `body` (statements ending in an expression that should raise `exc`) and checks the
    exception's type (by name, anywhere in its MRO) and that its message holds every needle."""
    lines = textwrap.dedent(body).strip().splitlines()
    code = SETUP + "\n".join(lines[:-1]) + f"\nreport(lambda: {lines[-1]})\n"
    out = run_python(code, timeout=timeout)
    assert out["type"] is not None, f"no exception; returned {out.get('value')!r}"
    assert exc in out["mro"], f"{out['type']} (mro {out['mro']}), not {exc}: {out['message']}"
    for n in needles:
        assert n in out["message"], f"{n!r} not in {out['message']!r}"
    return out


# -- sizes are validated before anything is allocated (item 2) ----------------------------------
@pytest.mark.parametrize(
    "call, needles",
    [
        ("RaceVectorEnv(10**9)", ["num_envs = 1000000000", "needs about", "memory"]),
        (
            # 10**8 environments need about 11 TB: more than any machine this runs on.
            "gymnasium.make_vec('racesim/Race-v0', num_envs=10**8, "
            "vectorization_mode='vector_entry_point', sensors=['lidar', 'camera', 'occupancy'])",
            ["num_envs = 100000000", "needs about", "TB"],
        ),
        ("RaceVectorEnv(2, lidar={'num_rays': 2**40})", ["num_rays", "65536"]),
        ("RaceVectorEnv(2, lidar={'max_range_m': 1e30})", ["max_range_m", "100"]),
    ],
    ids=["num_envs_1e9", "make_vec_1e8", "num_rays_2e40", "max_range_1e30"],
)
def test_sizes_beyond_the_machine_or_the_bounds_are_value_errors(call: str, needles: list[str]):
    expect_error(f"import gymnasium\n{call}", "ValueError", *needles)


# -- magnitudes at every entry point (item 3) ---------------------------------------------------
@pytest.mark.parametrize(
    "body, needles",
    [
        ("Track.load('training').progress(1e20, 0.0)", ["1e20", "100000"]),
        ("Track.load('training').progress(0.0, float('nan'))", ["NaN"]),
        ("Track.load('training').pose_at(float('inf'))", ["inf"]),
        (
            "env = RaceVectorEnv(1)\nenv.reset(options={'poses': np.array([[[1e20, 0.0, 0.0]]])})",
            ["car 0", "1e20", "100000"],
        ),
        (
            "env = RaceEnv()\nenv.reset(options={'poses': np.array([[0.0, 0.0, np.inf]])})",
            ["finite"],
        ),
        (
            "env = RaceVectorEnv(1)\nenv.reset(options={'poses': np.array([[0.0, 0.0, 0.0]])})",
            ["(num_envs, num_cars, 3) = (1, num_cars, 3)", "got (1, 3)"],
        ),
    ],
    ids=[
        "progress_1e20",
        "progress_nan",
        "pose_at_inf",
        "reset_pose_1e20",
        "reset_yaw_inf",
        "reset_poses_2d",
    ],
)
def test_huge_or_non_finite_positions_are_value_errors(body: str, needles: list[str]):
    out = expect_error(body, "ValueError", *needles)
    assert "PanicException" not in out["mro"]


def _write(tmp_path: Path, name: str, text: str | bytes) -> str:
    p = tmp_path / name
    p.write_bytes(text if isinstance(text, bytes) else text.encode())
    return str(p)


def _circle_rows(n: int = 20, r: float = 10.0, w: float = 1.0) -> list[list[float]]:
    return [
        [r * math.cos(2 * math.pi * k / n), r * math.sin(2 * math.pi * k / n), w, w]
        for k in range(n)
    ]


def _toml(rows: list[list[float]]) -> str:
    return "centerline = [" + ", ".join(f"[{', '.join(repr(v) for v in r)}]" for r in rows) + "]\n"


MAP_YAML = (
    "image: m.pgm\nresolution: {res}\norigin: [-2.0, -3.0, 0.0]\nnegate: 0\n"
    "occupied_thresh: 0.65\nfree_thresh: 0.196\n"
)


def _map(tmp_path: Path, res: str, fill: int | None = None) -> str:
    w, h = 40, 30
    px = bytearray(254 for _ in range(w * h))
    for r in range(h):
        for c in range(w):
            if r < 2 or r >= h - 2 or c < 2 or c >= w - 2 or (10 <= r <= 19 and 12 <= c <= 27):
                px[r * w + c] = 0
    if fill is not None:
        px = bytearray(fill for _ in range(w * h))
    (tmp_path / "m.pgm").write_bytes(f"P5\n{w} {h}\n255\n".encode() + bytes(px))
    rows = []
    for (ax, ay), (bx, by) in [
        ((-1.3, -2.5), (1.2, -2.5)),
        ((1.2, -2.5), (1.2, -0.6)),
        ((1.2, -0.6), (-1.3, -0.6)),
        ((-1.3, -0.6), (-1.3, -2.5)),
    ]:
        rows += [
            f"{ax + k / 10 * (bx - ax)}, {ay + k / 10 * (by - ay)}, 0.2, 0.2" for k in range(10)
        ]
    (tmp_path / "box_centerline.csv").write_text("\n".join(rows) + "\n")
    return _write(tmp_path, "box_map.yaml", MAP_YAML.format(res=res))


@pytest.mark.parametrize(
    "kind, needles",
    [
        ("coords_1e30", ["row 3", "1e30", "100000"]),
        ("resolution_1e30", ["resolution", "1e30"]),
        ("all_occupied", ["every pixel is occupied"]),
        ("figure_eight", ["crosses itself"]),
        ("tiny", ["wide"]),
        ("latin1", ["not UTF-8", "line 2"]),
    ],
)
def test_track_files_that_cannot_be_a_circuit_are_value_errors(
    tmp_path: Path, kind: str, needles: list[str]
):
    if kind == "coords_1e30":
        rows = _circle_rows()
        rows[3][0] = 1e30
        path = _write(tmp_path, "t.toml", _toml(rows))
    elif kind == "resolution_1e30":
        path = _map(tmp_path, "1e30")
    elif kind == "all_occupied":
        path = _map(tmp_path, "0.1", fill=0)
    elif kind == "figure_eight":
        pts = [
            f"[{20 * math.sin(t):.6f}, {10 * math.sin(2 * t):.6f}, 0.5, 0.5]"
            for t in (k / 200 * 2 * math.pi for k in range(200))
        ]
        path = _write(tmp_path, "eight.toml", "centerline = [" + ", ".join(pts) + "]\n")
    elif kind == "tiny":
        path = _write(tmp_path, "t.toml", _toml(_circle_rows(w=0.001)))
    else:
        path = _write(
            tmp_path, "t.toml", b"name = 'x'\n# caf\xe9\n" + _toml(_circle_rows()).encode()
        )
    out = expect_error(f"Track.load({path!r})", "ValueError", *needles)
    assert out["type"] != "FileNotFoundError"


def test_a_missing_or_unreadable_track_file_is_the_matching_os_error(tmp_path: Path):
    expect_error(f"Track.load({str(tmp_path / 'missing.toml')!r})", "FileNotFoundError", "missing")
    (tmp_path / "dir.toml").mkdir()
    expect_error(f"Track.load({str(tmp_path / 'dir.toml')!r})", "OSError", "dir.toml")


# -- observations stay in their spaces (item 7) -------------------------------------------------
def test_an_unwrapped_yaw_gives_an_observation_inside_the_space():
    out = run_python(
        SETUP
        + """
env = RaceEnv(sensors=["lidar", "state"])
x, y, yaw = env.track.pose_at(5.0)
obs, _ = env.reset(seed=0, options={"poses": np.array([[x, y, yaw + 4 * np.pi]])})
obs2, *_ = env.step(np.array([0.3, 0.0], np.float32))
space = env.observation_space
report(lambda: [bool(space.contains(obs)), bool(space.contains(obs2)),
                float(obs["state"][racesim.STATE_FIELDS.index("yaw_rad")]), yaw])
"""
    )
    assert out["type"] is None, out
    inside, inside2, got, want = out["value"]
    assert inside and inside2
    assert abs(got - want) < 1e-5, (got, want)


def test_a_pose_off_the_track_is_refused_naming_how_far():
    expect_error(
        """
        env = RaceEnv()
        x, y, yaw = env.track.pose_at(0.0)
        env.reset(options={"poses": np.array([[x + 100.0, y + 100.0, yaw]])})
        """,
        "ValueError",
        "car 0",
        "outside the track",
    )


# -- lesser gaps (item 9) -----------------------------------------------------------------------
@pytest.mark.parametrize(
    "action, exc",
    [
        ("np.array([True, False])", "TypeError"),
        ("np.array([0.5 + 1j, 0.0])", "TypeError"),
        ("np.array(['0.5', '0.0'])", "TypeError"),
        ("['0.5', '0.0']", "TypeError"),
        ("np.array([0.5, np.nan], np.float32)", "ValueError"),
        ("np.zeros(3, np.float32)", "ValueError"),
    ],
    ids=["bool", "complex", "numeric_str_array", "numeric_str_list", "nan", "shape"],
)
@pytest.mark.parametrize("which", ["single", "vector"])
def test_one_action_validation_for_the_single_and_the_vector_env(action: str, exc: str, which: str):
    if which == "single":
        body = f"env = RaceEnv()\nenv.reset(seed=0)\nenv.step({action})"
    else:
        body = (
            f"env = RaceVectorEnv(1)\nenv.reset(seed=0)\n"
            f"env.step(np.asarray({action})[None] if np.asarray({action}).ndim == 1 else {action})"
        )
    expect_error(body, exc, "action")


def test_stepping_a_finished_single_env_without_reset_raises():
    expect_error(
        """
        env = RaceEnv(max_episode_steps=10, action_repeat=5)
        env.reset(seed=0)
        done = False
        while not done:
            _, _, term, trunc, _ = env.step(np.array([0.2, 0.0], np.float32))
            done = term or trunc
        env.step(np.array([0.2, 0.0], np.float32))
        """,
        "ResetNeeded",
        "finished their episode",
        "reset",
    )


def test_stepping_a_finished_env_of_a_vector_env_without_autoreset_raises():
    expect_error(
        """
        env = RaceVectorEnv(2, max_episode_steps=10, action_repeat=5, autoreset_mode="Disabled")
        env.reset(seed=0)
        a = np.tile(np.array([0.2, 0.0], np.float32), (2, 1))
        done = np.zeros(2, bool)
        while not done.all():
            _, _, term, trunc, _ = env.step(a)
            done |= term | trunc
        env.step(a)
        """,
        "ResetNeeded",
        "autoreset is disabled",
        "reset them",
    )


@pytest.mark.parametrize(
    "call, exc, needles",
    [
        ("RaceVectorEnv(-1)", "ValueError", ["num_envs", "-1"]),
        ("RaceVectorEnv(0)", "ValueError", ["num_envs", "0"]),
        ("RaceVectorEnv(2, action_repeat=-1)", "ValueError", ["action_repeat", "-1"]),
        ("RaceVectorEnv(2, max_episode_steps=-5)", "ValueError", ["max_episode_steps", "-5"]),
        ("RaceVectorEnv(2, num_obstacles=-1)", "ValueError", ["num_obstacles", "-1"]),
        ("RaceVectorEnv(2.5)", "TypeError", ["num_envs"]),
        ("RaceVectorEnv(2, lidar={'num_rays': 1080.5})", "TypeError", ["num_rays", "1080.5"]),
        ("RaceVectorEnv(2, lidar={'num_rays': 1080.0})", "TypeError", ["num_rays", "integer"]),
        ("RaceVectorEnv(2, lidar={'num_rays': True})", "TypeError", ["num_rays"]),
        ("RaceVectorEnv(2, num_obstacles=10**9)", "ValueError", ["num_obstacles"]),
    ],
    ids=[
        "num_envs_neg",
        "num_envs_0",
        "repeat_neg",
        "steps_neg",
        "obstacles_neg",
        "num_envs_float",
        "rays_float",
        "rays_whole_float",
        "rays_bool",
        "obstacles_1e9",
    ],
)
def test_counts_must_be_non_negative_integers_in_range(call: str, exc: str, needles: list[str]):
    expect_error(call, exc, *needles)


def test_concurrent_steps_of_one_env_are_refused_clearly():
    out = run_python(
        SETUP
        + """
import threading
env = RaceVectorEnv(64, sensors=["lidar", "camera"])
env.reset(seed=0)
a = np.tile(np.array([0.3, 0.0], np.float32), (64, 1))
errors = []
def run():
    try:
        for _ in range(200):
            env.step(a)
    except BaseException as e:
        errors.append((type(e).__name__, str(e)))
threads = [threading.Thread(target=run) for _ in range(3)]
for t in threads:
    t.start()
for t in threads:
    t.join()
report(lambda: errors)
"""
    )
    errors = out["value"]
    assert errors, "three threads stepping one env for 200 steps each never collided"
    for name, msg in errors:
        assert name == "RuntimeError", (name, msg)
        assert "another thread" in msg and "not allowed" in msg, msg


# -- interrupts (item 10) -----------------------------------------------------------------------
def test_ctrl_c_stops_a_long_camera_build(tmp_path: Path):
    # A 300 m radius circle, 6 m wide: its camera lists take far longer to build than the
    # second this test waits before sending SIGINT.
    track = _write(tmp_path, "big.toml", _toml(_circle_rows(n=2000, r=300.0, w=3.0)))
    code = SETUP + textwrap.dedent(
        f"""
        import signal, sys, time
        # Python keeps SIGINT ignored when it starts with it ignored (a suite started in the
        # background by a non-interactive shell, or under nohup): install Ctrl-C's handler,
        # as an interactive session has it.
        signal.signal(signal.SIGINT, signal.default_int_handler)
        t = Track.load({track!r})
        print("READY", flush=True)
        start = time.perf_counter()
        try:
            RaceVectorEnv(1, track=t, sensors=["camera"])
        except KeyboardInterrupt:
            print("INTERRUPTED", flush=True)
            sys.exit(0)
        print(f"BUILT {{time.perf_counter() - start:.1f}}", flush=True)
        """
    )
    proc = subprocess.Popen(
        [sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        assert proc.stdout.readline().strip() == "READY"
        time.sleep(1.0)
        sent = time.perf_counter()
        os.kill(proc.pid, signal.SIGINT)
        out, err = proc.communicate(timeout=TIMEOUT_S)
        latency = time.perf_counter() - sent
    finally:
        if proc.poll() is None:
            proc.kill()
    assert "INTERRUPTED" in out, f"not interrupted: {out!r} {err[-2000:]!r}"
    print(f"Ctrl-C latency {latency:.2f} s")


# -- issue 25: the second pass --------------------------------------------------------------------
def expect_errors(cases: dict[str, tuple[str, str, list[str]]], timeout: float = TIMEOUT_S):
    """Runs every case of `cases` (id -> (body, exception name, needles)) in one interpreter
    with one timeout, each body in a namespace of its own; checks each as `expect_error` does
    (the cases here raise at once, so sharing the interpreter keeps the suite fast)."""
    blocks = []
    for key, (body, _, _) in cases.items():
        lines = textwrap.dedent(body).strip().splitlines()
        setup = "\n".join(lines[:-1])
        blocks.append(
            f"def case_{key}():\n"
            + textwrap.indent(f"{setup}\nreturn {lines[-1]}", "    ")
            + f"\nresults[{key!r}] = case_{key}\n"
        )
    code = (
        SETUP
        + "results = {}\n"
        + "\n".join(blocks)
        + """
import json
out = {}
for key, fn in results.items():
    try:
        value = fn()
    except BaseException as err:
        out[key] = {"type": type(err).__name__, "mro": [c.__name__ for c in type(err).__mro__],
                    "message": str(err)}
    else:
        out[key] = {"type": None, "value": repr(value)[:200]}
report(lambda: out)
"""
    )
    got = run_python(code, timeout=timeout)["value"]
    for key, (_, exc, needles) in cases.items():
        r = got[key]
        assert r["type"] is not None, f"{key}: no exception; returned {r.get('value')}"
        assert exc in r["mro"], f"{key}: {r['type']} (mro {r['mro']}), not {exc}: {r['message']}"
        for n in needles:
            assert n in r["message"], f"{key}: {n!r} not in {r['message']!r}"


BLOCKED_START = (
    "centerline = ["
    + ", ".join(
        f"[{20 * math.cos(2 * math.pi * k / 120)!r}, {20 * math.sin(2 * math.pi * k / 120)!r},"
        " 1.5, 1.5]"
        for k in range(120)
    )
    + "]\n[[wall]]\npoints = [[18.0, 0.0], [22.0, 0.0]]\n"
)
"""A 20 m circle whose start line at (20, 0) a [[wall]] crosses."""


def test_values_that_make_no_sense_are_refused_by_the_simulator(tmp_path: Path):
    """Item 1 (parameters the model cannot integrate) and item 6 (nonsense tracks, scenarios
    and options), each a ValueError naming the value and the rule."""
    far = _write(
        tmp_path,
        "far.toml",
        _toml(_circle_rows(n=120, r=20.0))
        + 'walls = "explicit"\n[[wall]]\npoints = [[-500.0, -500.0], [500.0, -500.0], '
        "[500.0, 500.0], [-500.0, 500.0]]\nclosed = true\n",
    )
    blocked = _write(tmp_path, "blocked.toml", BLOCKED_START)
    small = _write(tmp_path, "small.toml", _toml(_circle_rows(n=60, r=5.0)))
    st = "RaceVectorEnv(1, vehicle_model='single_track', start='grid', vehicle_params="
    expect_errors(
        {
            "friction_30": (st + "{'friction': 30.0})", "ValueError", ["friction 30", "RK4"]),
            "friction_2": (st + "{'friction': 2.0})", "ValueError", ["kinematic_below_mps"]),
            "inertia": (st + "{'yaw_inertia_kgm2': 1e-4})", "ValueError", ["yaw_inertia"]),
            "switch_0_1": (st + "{'kinematic_below_mps': 0.1})", "ValueError", ["0.01 s"]),
            "far_walls": (f"Track.load({far!r})", "ValueError", ["do not bound this track"]),
            "wall_on_start": (
                f"RaceVectorEnv(1, track={blocked!r}, start='grid')",
                "ValueError",
                ["grid start", "touches a wall"],
            ),
            "gap_0": (
                "RaceVectorEnv(1, scenario='head_to_head', opponent_gap_m=0.0)",
                "ValueError",
                ["opponent_gap_m 0", "on top of each other"],
            ),
            "gap_1e30": (
                "RaceVectorEnv(1, scenario='head_to_head', opponent_gap_m=1e30)",
                "ValueError",
                ["opponent_gap_m", "at most"],
            ),
            "15_opponents": (
                f"RaceVectorEnv(1, track={small!r}, scenario='head_to_head', "
                "opponents=['waypoint-follower'] * 15)",
                "ValueError",
                ["16 cars", "lap of track"],
            ),
            "lidar_noise": (
                "RaceVectorEnv(1, lidar={'noise_std_m': 1e30})",
                "ValueError",
                ["noise_std_m", "[0, 15]"],
            ),
            "lidar_noise_unobserved": (
                "RaceVectorEnv(1, sensors=['camera'], lidar={'noise_std_m': 1e30})",
                "ValueError",
                ["noise_std_m"],
            ),
            "camera_noise": (
                "RaceVectorEnv(1, sim_to_real={'camera_noise_std': 1e30})",
                "ValueError",
                ["camera_noise_std", "[0, 255]"],
            ),
            "penalty_5": (
                "RaceVectorEnv(1, reward={'collision_penalty': 5})",
                "ValueError",
                ["collision_penalty", "in [-1000000, 0]"],
            ),
        }
    )


def test_accepted_single_track_parameters_drive_the_issue_manoeuvre_inside_the_space():
    """The issue's drive (full throttle, steering +-1 every 20 steps) at the largest friction
    the default car integrates stays finite and inside the observation space."""
    out = run_python(
        SETUP
        + """
env = RaceVectorEnv(1, vehicle_model="single_track", vehicle_params={"friction": 1.1},
                    start="grid", sensors=["lidar", "state"], collision="contact")
obs, _ = env.reset(seed=0)
space = env.single_observation_space
bad = []
for t in range(400):
    a = np.array([[1.0, 1.0 if (t // 20) % 2 == 0 else -1.0]], np.float32)
    obs, reward, term, trunc, info = env.step(a)
    one = {k: v[0] for k, v in obs.items()}
    if not (space.contains(one) and np.isfinite(reward).all()):
        bad.append((t, one["state"].tolist()))
report(lambda: bad[:3])
"""
    )
    assert out["type"] is None and out["value"] == [], out


def _map_files(tmp_path: Path, image: str, yaml: str | None = None) -> str:
    """The box map of `_map` at 0.1 m per pixel, its YAML `yaml` (default MAP_YAML) naming
    `image` as its image."""
    path = _map(tmp_path, "0.1")
    text = MAP_YAML.format(res="0.1") if yaml is None else yaml
    Path(path).write_text(text.replace("m.pgm", image))
    return path


@pytest.mark.parametrize("kind", ["fifo_image", "dev_zero_image", "fifo_track", "dir_image"])
def test_special_files_are_refused_without_blocking(tmp_path: Path, kind: str):
    """Item 2: a FIFO would block the read forever (and Ctrl-C with it), /dev/zero would read
    until memory runs out: both are refused before they are opened, within the timeout."""
    if kind == "fifo_track":
        os.mkfifo(tmp_path / "t.toml")
        path, needles = str(tmp_path / "t.toml"), ["FIFO", "t.toml"]
    else:
        image = {"fifo_image": "pipe.pgm", "dev_zero_image": "/dev/zero", "dir_image": "."}[kind]
        if kind == "fifo_image":
            os.mkfifo(tmp_path / "pipe.pgm")
        path = _map_files(tmp_path, image)
        needles = {
            "fifo_image": ["FIFO (named pipe), not a regular file"],
            "dev_zero_image": ["character device, not a regular file"],
            "dir_image": ["a directory, not a regular file"],
        }[kind]
    before = sorted(p.name for p in tmp_path.iterdir())
    out = expect_error(f"RaceVectorEnv(1, track={path!r})", "OSError", *needles, timeout=30)
    assert out["type"] != "FileNotFoundError"
    assert sorted(p.name for p in tmp_path.iterdir()) == before


@pytest.mark.parametrize(
    "kind, limit, needles",
    [
        ("points_2M", 1_200_000_000, ["2000001 centerline points", "at most 1048576"]),
        ("points_1M", 700_000_000, ["1000000 centerline points", "needs about 1.0 GB"]),
        ("image_64M_pixels", 1_200_000_000, ["8000 x 8000 pixels", "needs about 2.0 GB"]),
    ],
)
def test_builds_too_large_for_a_memory_limit_are_refused_not_aborted(
    tmp_path: Path, kind: str, limit: int, needles: list[str]
):
    """Item 7: under an address-space limit (ulimit -v), a 2M-point centerline (the issue's:
    it aborted in the crossing index's allocation), a 1M-point one (below the point cap) and a
    64M-pixel map image are ValueErrors saying how much they need, not aborts."""
    if kind.startswith("points"):
        n = 2_000_001 if kind == "points_2M" else 1_000_000
        path = tmp_path / "huge_centerline.csv"
        path.write_text("0.0, 0.0, 1.0, 1.0\n" * n)  # refused before the rows are checked
    else:
        path = Path(_map_files(tmp_path, "big.pgm"))
        (tmp_path / "big.pgm").write_bytes(b"P5\n8000 8000\n255\n" + bytes(64))
    out = run_python(
        SETUP
        + f"""
import resource
resource.setrlimit(resource.RLIMIT_AS, ({limit}, {limit}))
report(lambda: Track.load({str(path)!r}))
"""
    )
    assert out["type"] == "ValueError", out
    for n in needles:
        assert n in out["message"], (n, out["message"])


def test_map_yaml_written_in_other_valid_layouts_loads(tmp_path: Path):
    """Item 6: a block-list origin and a whole-file flow mapping are valid YAML of the same
    map; free_thresh above occupied_thresh is refused."""
    flat = MAP_YAML.format(res="0.1")
    block = flat.replace("origin: [-2.0, -3.0, 0.0]", "origin:\n  - -2.0\n  - -3.0\n  - 0.0")
    flow = (
        "{image: m.pgm, resolution: 0.1, origin: [-2.0, -3.0, 0.0], negate: 0,\n"
        "  occupied_thresh: 0.65, free_thresh: 0.196}\n"
    )
    paths = {}
    for name, text in (("flat", flat), ("block", block), ("flow", flow)):
        d = tmp_path / name
        d.mkdir()
        paths[name] = _map_files(d, "m.pgm", text)
    out = run_python(
        SETUP
        + f"""
paths = {paths!r}
report(lambda: {{k: [w.tolist() for w in Track.load(p).walls] for k, p in paths.items()}})
"""
    )
    assert out["type"] is None, out
    assert out["value"]["block"] == out["value"]["flat"] == out["value"]["flow"]
    swapped = _map_files(tmp_path / "flat", "m.pgm", flat.replace("0.196", "0.9"))
    expect_error(f"Track.load({swapped!r})", "ValueError", "free_thresh", "below")


def test_small_api_surprises_are_gone():
    """Item 9, each in its class: a closed env refuses, the single env needs a reset first,
    flags must be bools, poses real numbers, NaN is not clamped, arc lengths are bounded, and
    the messages name the argument."""
    closed = "env = {}\nenv.reset(seed=0)\nenv.close()\n"
    expect_errors(
        {
            "closed_step": (
                closed.format("RaceVectorEnv(1)") + "env.step(np.array([[0.5, 0.0]], np.float32))",
                "ClosedEnvironmentError",
                ["closed"],
            ),
            "closed_reset": (closed.format("RaceVectorEnv(1)") + "env.reset()", "Exception", []),
            "closed_render": (
                closed.format("RaceVectorEnv(1)") + "env.render_env(0)",
                "Exception",
                [],
            ),
            "closed_single": (
                closed.format("RaceEnv()") + "env.step(np.array([0.5, 0.0], np.float32))",
                "ClosedEnvironmentError",
                ["closed"],
            ),
            "step_before_reset": (
                "env = RaceEnv()\nenv.step(np.array([0.5, 0.0], np.float32))",
                "ResetNeeded",
                ["reset"],
            ),
            "normalized_no": (
                "RaceVectorEnv(1, normalized_actions='no')",
                "TypeError",
                ["normalized_actions", "'no'"],
            ),
            "copy_no": ("RaceVectorEnv(1, copy='no')", "TypeError", ["copy", "True or False"]),
            "complex_poses": (
                "env = RaceVectorEnv(1)\nx, y, yaw = env.track.pose_at(1.0)\n"
                "env.reset(options={'poses': np.array([[[x + 1j, y, yaw]]])})",
                "TypeError",
                ["poses", "complex"],
            ),
            "unit_nan": ("racesim.unit_to_box([[np.nan, 0.0]])", "ValueError", ["finite"]),
            "pose_at_1e300": ("Track.load('training').pose_at(1e300)", "ValueError", ["1e300"]),
            "sensors_5": ("RaceVectorEnv(1, sensors=5)", "TypeError", ["sensors", "lidar"]),
            "num_envs_2_64": ("RaceVectorEnv(2**64)", "ValueError", ["num_envs", "range"]),
        }
    )
    training = Path(__file__).resolve().parents[1] / "tracks" / "training.toml"
    out = run_python(
        SETUP
        + f"""
import pathlib, gymnasium
env = RaceVectorEnv(1, scenario="head_to_head", opponents="waypoint-follower")
path_env = RaceVectorEnv(1, track=pathlib.Path({str(training)!r}))
limited = gymnasium.make("racesim/Race-v0", max_episode_steps=5)
limited.reset(seed=0)
steps = 0
while True:
    *_, term, trunc, info = limited.step(np.array([0.3, 0.0], np.float32))
    steps += 1
    if term or trunc:
        break
report(lambda: [env.options["opponents"], path_env.track.name, steps])
"""
    )
    assert out["type"] is None, out
    # A str is one driver; a Path loads; gymnasium.make's limit counts agent steps (5 of
    # action_repeat 1 here: 0.05 s), the env's own counts physics steps (documented).
    assert out["value"] == [["waypoint-follower"], "training", 5]
