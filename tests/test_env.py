"""Gymnasium semantics of racesim's vector and single environments."""

from __future__ import annotations

import itertools
import json
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode

import racesim
from racesim.vector import RaceVectorEnv

FAST = dict(lidar={"num_rays": 109})  # a coarse scan keeps these tests quick
CRASH = np.array([1.0, 1.0], np.float32)  # full throttle, full left: into a wall within seconds
CREEP = np.array([0.005, 0.0], np.float32)


def crash_actions(n: int) -> np.ndarray:
    return np.tile(CRASH, (n, 1))


def run_until_done(env: RaceVectorEnv, actions: np.ndarray, limit: int = 400):
    for _ in range(limit):
        out = env.step(actions)
        if np.any(out[2] | out[3]):
            return out
    raise AssertionError("no episode ended")


@pytest.mark.parametrize(
    "sensors",
    [
        c
        for r in range(1, 5)
        for c in itertools.combinations(("lidar", "camera", "occupancy", "state"), r)
    ],
)
def test_spaces_match_observations(sensors):
    env = RaceVectorEnv(3, sensors=sensors, seed=1, **FAST)
    obs, info = env.reset(seed=1)
    assert set(obs) == set(sensors)
    assert env.observation_space.contains(obs)
    for k, space in env.single_observation_space.items():
        assert obs[k].shape == (3, *space.shape) and obs[k].dtype == space.dtype
    obs, *_ = env.step(env.action_space.sample())
    assert env.observation_space.contains(obs)
    assert env.single_action_space.low.tolist() == [pytest.approx(0.005), -1.0]
    assert env.single_action_space.high.tolist() == [1.0, 1.0]


def test_lidar_geometry_is_exposed():
    env = RaceVectorEnv(1)
    a = env.lidar_angles
    assert a.shape == (1080,)
    assert a[0] == pytest.approx(-np.deg2rad(135)) and a[-1] == pytest.approx(np.deg2rad(135))
    assert np.allclose(np.diff(a), np.deg2rad(270) / 1079, atol=1e-6)
    assert 0.1 < env.lidar_offset < 0.5  # at the front of the car, not at the rear axle
    assert env.single_observation_space["lidar"].high.max() == pytest.approx(15.0)


def test_next_step_autoreset_returns_reset_observation_and_ignores_action():
    env = RaceVectorEnv(2, sensors=("lidar", "state"), seed=3, **FAST)
    env.reset(seed=3)
    _, _, term, trunc, info = run_until_done(env, crash_actions(2))
    done = term | trunc
    assert term[done].all() and not trunc.any(), "a crash terminates, it does not truncate"
    assert info["collision"][done].all()
    obs, reward, term2, trunc2, info2 = env.step(crash_actions(2))
    assert np.all(reward[done] == 0.0)
    assert not term2[done].any() and not trunc2[done].any()
    assert np.all(info2["agent_steps"][done] == 0)
    speed = racesim.STATE_FIELDS.index("speed_mps")
    assert np.all(obs["state"][done, speed] == 0.0), "the action was ignored: the car is at rest"


def test_same_step_autoreset_puts_final_observation_in_infos():
    env = RaceVectorEnv(
        2, sensors=("lidar", "state"), seed=4, autoreset_mode=AutoresetMode.SAME_STEP, **FAST
    )
    assert env.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    env.reset(seed=4)
    obs, _, term, trunc, info = run_until_done(env, crash_actions(2))
    done = term | trunc
    assert np.array_equal(info["_final_obs"], done) and np.array_equal(info["_final_info"], done)
    for i in np.flatnonzero(done):
        final = info["final_obs"][i]
        assert env.single_observation_space.contains(final)
        assert not np.array_equal(final["state"], obs["state"][i]), "main obs is the reset one"
        assert info["final_info"]["collision"][i]
        assert info["final_info"]["agent_steps"][i] > 0
        assert info["agent_steps"][i] == 0
    for i in np.flatnonzero(~done):
        assert info["final_obs"][i] is None


def test_disabled_autoreset_with_reset_mask_resets_only_masked_envs():
    env = RaceVectorEnv(3, sensors=("state",), seed=5, autoreset_mode="disabled")
    env.reset(seed=5)
    for _ in range(10):
        env.step(np.tile(CREEP, (3, 1)))
    before = env.car_states()
    mask = np.array([True, False, True])
    obs, info = env.reset(options={"reset_mask": mask})
    after = env.car_states()
    assert np.array_equal(info["_agent_steps"], mask)
    assert np.array_equal(after[1], before[1]), "unmasked env untouched"
    assert info["agent_steps"][1] == 10 and info["agent_steps"][0] == 0


def test_time_limit_truncates_not_terminates():
    env = RaceVectorEnv(2, sensors=("state",), max_episode_steps=40, action_repeat=4, seed=0)
    env.reset(seed=0)
    for t in range(1, 11):
        _, _, term, trunc, info = env.step(np.tile(CREEP, (2, 1)))
        assert trunc.all() == (t == 10) and not term.any()
    assert info["time"][0] == pytest.approx(0.4)


def test_same_seed_same_trajectory_bit_for_bit():
    def rollout(seed):
        env = RaceVectorEnv(4, scenario="obstacles", sensors=("lidar", "state"), seed=seed, **FAST)
        obs, _ = env.reset(seed=seed)
        rng = np.random.default_rng(0)
        traj = [obs["lidar"].copy()]
        for _ in range(60):
            a = np.stack([rng.uniform(0.2, 1, 4), rng.uniform(-1, 1, 4)], 1).astype(np.float32)
            obs, r, *_ = env.step(a)
            traj += [obs["lidar"].copy(), obs["state"].copy(), r.copy()]
        return traj

    a, b, c = rollout(7), rollout(7), rollout(8)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert not all(np.array_equal(x, y) for x, y in zip(a, c, strict=True))


def test_returned_observations_are_copies_unless_copy_false():
    env = RaceVectorEnv(1, sensors=("state",))
    obs, _ = env.reset(seed=0)
    kept = obs["state"]
    snapshot = kept.copy()
    env.step(np.array([[1.0, 0.0]], np.float32))
    assert np.array_equal(kept, snapshot)
    fast = RaceVectorEnv(1, sensors=("state",), copy=False)
    obs, _ = fast.reset(seed=0)
    kept = obs["state"]
    obs2, *_ = fast.step(np.array([[1.0, 0.0]], np.float32))
    assert obs2["state"] is kept, "copy=False hands out the simulator's own buffer"


def test_steps_into_fresh_arrays_match_the_internal_buffers_for_every_sensor():
    """copy=True writes each step into new uninitialized arrays: every element must be
    written (garbage-filled buffers give the same observations), bit for bit."""
    sensors = ("lidar", "camera", "occupancy", "state")
    kw = dict(scenario="obstacles", sensors=sensors, seed=3, **FAST)
    a, b = RaceVectorEnv(3, copy=True, **kw), RaceVectorEnv(3, copy=False, **kw)
    a.reset(seed=3)
    b.reset(seed=3)
    rng = np.random.default_rng(1)
    for t in range(40):
        act = np.stack([rng.uniform(0.3, 1, 3), rng.uniform(-1, 1, 3)], 1).astype(np.float32)
        out = {k: np.full_like(v, 77) for k, v in a._batch.obs_arrays().items()}
        a._batch.step(a._check_actions(act), out)
        obs_b, *_ = b.step(act)
        for k in sensors:
            assert np.array_equal(out[k], obs_b[k]), f"step {t}: {k} differs"
    obs_a, *_ = a.step(act)
    obs_b, *_ = b.step(act)
    assert all(np.array_equal(obs_a[k], obs_b[k]) for k in sensors)
    assert not any(np.shares_memory(obs_a[k], v) for k in sensors for v in a._obs.values())


def test_stepping_from_other_threads_gives_the_main_threads_results():
    """The stepping thread joins the batch thread pool; envs stepped from other threads
    (one at a time or concurrently) must still finish and agree bit for bit."""
    import threading

    def rollout(env):
        env.reset(seed=5)
        rng = np.random.default_rng(2)
        traj = []
        for _ in range(30):
            a = np.stack([rng.uniform(0.2, 1, 8), rng.uniform(-1, 1, 8)], 1).astype(np.float32)
            obs, r, *_ = env.step(a)
            traj += [obs["lidar"], r]
        return traj

    make = lambda: RaceVectorEnv(8, scenario="obstacles", seed=5, **FAST)  # noqa: E731
    main = rollout(make())
    results: list = [None] * 3

    def work(i):
        results[i] = rollout(make())

    work_threads = [threading.Thread(target=work, args=(i,)) for i in range(3)]
    for t in work_threads:
        t.start()
    for t in work_threads:
        t.join(timeout=120)
    assert not any(t.is_alive() for t in work_threads), "a stepping thread hung"
    for r in results:
        assert all(np.array_equal(x, y) for x, y in zip(main, r, strict=True))


@pytest.mark.parametrize("mode", ["next_step", "same_step"])
def test_copying_and_non_copying_steps_return_the_same_values(mode):
    """copy=True builds every returned array fresh in Rust; copy=False hands out the
    internal ones: same values, dtypes and info keys, through episode ends and resets."""
    kw = dict(sensors=("lidar", "state"), seed=4, autoreset_mode=mode, **FAST)
    a, b = RaceVectorEnv(3, copy=True, **kw), RaceVectorEnv(3, copy=False, **kw)
    a.reset(seed=4)
    b.reset(seed=4)
    act = np.array([[1.0, 1.0], [0.6, -0.2], [0.9, 0.6]], np.float32)
    ends = 0
    for _ in range(150):
        oa, ra, ta, ua, ia = a.step(act)
        ob, rb, tb, ub, ib = b.step(act)
        ends += int(ta.sum() + ua.sum())
        assert all(np.array_equal(oa[k], ob[k]) for k in ob)
        for x, y in [(ra, rb), (ta, tb), (ua, ub)]:
            assert x.dtype == y.dtype and np.array_equal(x, y)
        assert set(ia) == set(ib)
        for k, v in ib.items():
            if k in ("final_obs", "final_info"):
                continue
            assert ia[k].dtype == v.dtype and np.array_equal(ia[k], v), k
    assert ends > 0, "the wall-bound car must end episodes"


def test_bad_out_buffers_raise_naming_the_key():
    env = RaceVectorEnv(2, sensors=("lidar", "state"), **FAST)
    env.reset(seed=0)
    act = env._check_actions(np.tile(CREEP, (2, 1)))
    good = {k: np.empty_like(v) for k, v in env._batch.obs_arrays().items()}
    cases = [
        ({"state": good["state"]}, ValueError, "lidar"),
        ({**good, "lidar": np.empty((2, 108), np.float32)}, ValueError, "shape"),
        ({**good, "lidar": np.empty((2, 109), np.float64)}, TypeError, "dtype"),
        ({**good, "lidar": np.empty((109, 2), np.float32).T}, ValueError, "contiguous"),
        ({**good, "state": good["state"][:, :]}, None, None),
    ]
    readonly = good["lidar"].copy()
    readonly.flags.writeable = False
    cases.append(({**good, "lidar": readonly}, ValueError, "lidar"))
    for out, exc, word in cases:
        if exc is None:
            env._batch.step(act, out)
            continue
        with pytest.raises(exc, match=word):
            env._batch.step(act, out)
    env._batch.step(act, good)  # still usable after the errors


def test_poses_option_places_cars():
    env = RaceVectorEnv(2, scenario="head_to_head", sensors=("state",))
    track = env.track
    x0, y0, yaw0 = track.pose_at(10.0)
    x1, y1, yaw1 = track.pose_at(14.0)
    poses = np.array([[[x0, y0, yaw0], [x1, y1, yaw1]]] * 2)
    obs, _ = env.reset(seed=0, options={"poses": poses})
    states = env.car_states()
    assert np.allclose(states[:, :, :3], poses, atol=1e-9)
    assert np.allclose(obs["state"][:, :2], [[x0, y0]] * 2, atol=1e-4)
    with pytest.raises(ValueError, match=r"poses must have shape \(num_envs, num_cars, 3\)"):
        env.reset(options={"poses": poses[:, :1]})


def test_a_collision_says_what_it_touched():
    # env 0 rear-ends an opponent parked 1 m ahead; env 1 turns into the wall with the
    # opponent 20 m away. The footprints say independently which one each should report.
    env = RaceVectorEnv(2, scenario="head_to_head", sensors=("state",))
    track = env.track
    ego, near, far = (track.pose_at(s) for s in (10.0, 11.0, 30.0))
    env.reset(seed=0, options={"poses": np.array([[ego, near], [ego, far]])})
    actions = np.array([[1.0, 0.0], [1.0, 0.3]], np.float32)  # straight on; a 30% left turn
    touched = [None, None]
    for _ in range(300):
        live = np.array([t is None for t in touched])
        _, _, term, _, info = env.step(np.where(live[:, None], actions, 0.0))
        kinds = {k: info[f"collision_{k}"] for k in ("wall", "car", "obstacle")}
        assert (info["collision"] == (kinds["wall"] | kinds["car"] | kinds["obstacle"])).all()
        for i in np.flatnonzero(term & live):
            touched[i] = {k for k, v in kinds.items() if v[i]}
        if all(t is not None for t in touched):
            break
    assert touched == [{"car"}, {"wall"}]


def test_single_env_passes_gymnasium_checker_without_warnings():
    sensors = ("lidar", "camera", "occupancy", "state")
    env = gym.make(
        "racesim/Race-v0",
        sensors=sensors,
        scenario="obstacles",
        normalized_actions=True,
        render_mode="rgb_array",
        **FAST,
    ).unwrapped
    assert env.action_space.low.tolist() == [-1.0, -1.0]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env)
    # The paper's action box (motor from 0.005) draws only the checker's recommendation to
    # use a symmetric box, nothing else.
    paper = gym.make("racesim/Race-v0", sensors=sensors, scenario="obstacles", **FAST).unwrapped
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(paper)
    assert [str(w.message) for w in caught if "symmetric" not in str(w.message)] == []


def test_normalized_actions_map_onto_the_motor_range():
    env = RaceVectorEnv(2, sensors=("state",), normalized_actions=True, start="grid", seed=0)
    env.reset(seed=0)
    for _ in range(40):
        env.step(np.array([[1.0, 0.0], [-1.0, 0.0]], np.float32))
    speed = env.car_states()[:, 0, 3]
    # Full motor accelerates at the 7.5 m/s^2 limit for 0.4 s.
    assert speed[0] == pytest.approx(3.0, abs=1e-6), "action +1 is full motor"
    # Action -1 is the minimum motor: the servo approaches 0.005 * 5 m/s with time constant
    # 0.25 s (explicit Euler at 10 ms): v_n = v_target * (1 - (1 - 0.01 / 0.25) ** n).
    assert speed[1] == pytest.approx(0.025 * (1 - 0.96**40), rel=1e-6)


@pytest.mark.parametrize("normalized", [False, True])
def test_single_env_steps_as_the_one_env_vector_env_does(normalized):
    """The single env's one-call step (new arrays and Python scalars built in Rust) returns
    what the vector env of one environment returns, bit for bit, with the same types."""
    sensors = ("lidar", "camera", "occupancy", "state")
    kw = dict(sensors=sensors, scenario="obstacles", seed=6, normalized_actions=normalized, **FAST)
    single = racesim.RaceEnv(**kw)
    vec = RaceVectorEnv(1, autoreset_mode=AutoresetMode.DISABLED, **kw)
    single.reset(seed=6)
    vec.reset(seed=6)
    rng = np.random.default_rng(3)
    for _ in range(60):
        a = rng.uniform(-1, 1, 2).astype(np.float32)
        o1, r1, te1, tr1, i1 = single.step(a)
        o2, r2, te2, tr2, i2 = vec.step(a[None])
        assert set(o1) == set(sensors)
        for k in sensors:
            assert o1[k].shape == o2[k].shape[1:] and o1[k].dtype == o2[k].dtype
            assert np.array_equal(o1[k], o2[k][0])
        assert (type(r1), type(te1), type(tr1)) == (float, bool, bool)
        assert (r1, te1, tr1) == (r2[0], te2[0], tr2[0])
        assert i1 == {k: v[0].item() for k, v in i2.items() if not k.startswith("_")}
        assert all(type(i1[k]) is type(i2[k][0].item()) for k in i1)
        if te1 or tr1:
            single.reset()
            vec.reset()
    kept = o1["lidar"].copy()
    single.step(a)
    assert np.array_equal(o1["lidar"], kept), "returned arrays are the caller's own"


def test_registered_ids_make_and_make_vec():
    env = gym.make("racesim/Race-v0", sensors=("lidar",))
    assert isinstance(env.unwrapped, racesim.RaceEnv)
    obs, _ = env.reset(seed=0)
    assert obs["lidar"].shape == (1080,)
    venv = gym.make_vec("racesim/Race-v0", num_envs=5, sensors=("state",))
    assert isinstance(venv, RaceVectorEnv) and venv.num_envs == 5


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        (dict(track="no_such_track"), ValueError, r"unknown track \"no_such_track\".*training"),
        (dict(sensors=("lidar", "radar")), ValueError, r"unknown sensor \"radar\"; allowed: lidar"),
        (dict(sensors=()), ValueError, r"sensors must name at least one of lidar, camera"),
        (
            dict(scenario="drag_race"),
            ValueError,
            r"unknown scenario \"drag_race\"; allowed: single, obstacles, head_to_head",
        ),
        (dict(start="pole"), ValueError, r"unknown start \"pole\"; allowed: grid, random, drawn"),
        (
            dict(collision="bounce"),
            ValueError,
            r"unknown collision mode \"bounce\"; allowed: terminate, contact",
        ),
        (dict(action_repeat=0), ValueError, r"action_repeat must be in 1..=1000, got 0"),
        (dict(action_repeat=-4), ValueError, r"action_repeat must be a non-negative integer"),
        (dict(num_envs=0), ValueError, r"num_envs must be at least 1, got 0"),
        (dict(num_envs=True), TypeError, r"num_envs must be an integer, got True"),
        (dict(max_episode_steps=2.5), TypeError, r"max_episode_steps must be an integer, got 2.5"),
        (
            dict(opponents=["banana"], scenario="head_to_head"),
            ValueError,
            r"unknown driver \"banana\"; allowed: waypoint-follower, pure-pursuit, follow-the-gap",
        ),
        (
            dict(reward={"speed_bonus": 1.0}),
            ValueError,
            r"unknown reward term \"speed_bonus\"; allowed: progress_scale, collision_penalty, "
            r"steer_change_penalty",
        ),
        (
            dict(reward={"progress_scale": float("nan")}),
            ValueError,
            r"reward progress_scale must be in \[0, 1000000\], got NaN",
        ),
        (
            dict(reward={"collision_penalty": "high"}),
            TypeError,
            r"reward term collision_penalty must be a number, got 'high'",
        ),
        (dict(lidar={"num_rays": 0}), ValueError, r"num_rays"),
        (dict(lidar={"num_rays": 10.5}), TypeError, r"num_rays must be an integer, got 10.5"),
        (
            dict(lidar={"beams": 10}),
            ValueError,
            r"unknown lidar option \"beams\"; allowed: num_rays",
        ),
        (
            dict(colors={"sky_rgb": (0, 0, 0)}),
            ValueError,
            r"unknown color \"sky_rgb\"; allowed: obstacle_rgb, opponent_rgb",
        ),
        (
            dict(colors={"opponent_rgb": (0, 0, 256)}),
            ValueError,
            r"color opponent_rgb must be 3 integers in 0..=255",
        ),
        (dict(track="/nonexistent/dir/map.yaml"), OSError, r"/nonexistent/dir/map.yaml"),
    ],
)
def test_bad_construction_raises_clear_errors(kwargs, error, match):
    kwargs = {"num_envs": 1, **kwargs}
    with pytest.raises(error, match=match):
        RaceVectorEnv(**kwargs)


def test_bad_actions_raise_clear_errors():
    env = RaceVectorEnv(2, sensors=("state",))
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(num_envs, 2\) = \(2, 2\).*got \(2,\)"):
        env.step(np.zeros(2, np.float32))
    with pytest.raises(TypeError, match="numeric array"):
        env.step(np.array([["a", "b"], ["c", "d"]]))
    with pytest.raises(ValueError, match=r"env 1 steering is NaN"):
        env.step(np.array([[0.5, 0.0], [0.5, np.nan]], np.float32))
    with pytest.raises(ValueError, match="reset_mask must be a bool array"):
        env.reset(options={"reset_mask": [1, 0]})
    with pytest.raises(ValueError, match="unknown reset options"):
        env.reset(options={"teleport": True})
    with pytest.raises(ValueError, match="seed must be an integer"):
        env.reset(seed=-1)
    # Finite out-of-range actions are clipped, not rejected.
    env.step(np.array([[7.0, -7.0], [-7.0, 7.0]], np.float32))
    states = env.car_states()
    assert np.all(np.abs(states[:, 0, 4]) <= np.deg2rad(24) + 1e-9)


def test_track_api():
    names = racesim.list_tracks()
    assert {"training", "head_to_head"} <= set(names) and len(names) >= 4
    t = racesim.Track.load("training")
    assert t.name == "training" and t.length_m >= 80
    assert all(w.ndim == 2 and w.shape[1] == 2 and w.dtype == np.float64 for w in t.walls)
    c, w = t.centerline, t.widths
    assert c.shape[1] == 2 and w.shape == c.shape
    for s in (0.0, 12.5, 40.0, t.length_m - 1.0):
        x, y, _ = t.pose_at(s)
        assert t.progress(x, y) == pytest.approx(s / t.length_m, abs=1e-4)


def test_bench_smoke_prints_json(capsys):
    from racesim import bench
    from racesim.cpu import HOW_TO_READ, cpu_info

    args = ["--configs", "lidar", "--num-envs", "1,2", "--seconds", "0.05", "--json"]
    assert bench.main([*args, "--single-env", "--rounds", "3"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [r["num_envs"] for r in out["results"]] == [1, 2, 1]
    assert [r.get("single_env", False) for r in out["results"]] == [False, False, True]
    assert all(r["config"] == "lidar" and r["env_steps_per_s"] > 0 for r in out["results"])
    assert all(r["rust_batch_env_steps_per_s"] > 0 and r["ratio"] > 0 for r in out["results"])
    # Each number is the median over the rounds, beside their min and max.
    for r in out["results"]:
        for key in ("env_steps_per_s", "rust_batch_env_steps_per_s", "ratio"):
            rounds = r[f"{key}_rounds"]
            assert len(rounds) == 3 and r[key] == sorted(rounds)[1]
            assert (r[f"{key}_min"], r[f"{key}_max"]) == (min(rounds), max(rounds))
    assert out["rounds"] == 3 and out["how_to_read"] == HOW_TO_READ
    assert out["cpu"] == cpu_info().as_dict() and set(out["cpu"]["flags"]) <= {
        "avx2", "avx512f", "avx512_bf16", "amx"
    }  # fmt: skip


def test_bench_rates_count_env_steps_of_every_environment(monkeypatch):
    """On a clock that advances 1 ms per vector-env step and 0.25 ms per bare batch step, 4
    envs make 4,000 and 16,000 env-steps/s, a ratio of 1/4 (independent of the machine)."""
    from racesim import bench

    clock = [0.0]

    def advance(seconds):
        def step():
            clock[0] += seconds

        return step

    monkeypatch.setattr(bench.time, "perf_counter", lambda: clock[0])
    cell = bench.Cell("lidar", 4, False, {"env": advance(1e-3), "batch": advance(2.5e-4)}, None)
    bench.measure_round(cell, seconds=0.2, pairs=4)
    assert cell.env == [pytest.approx(4000)] and cell.batch == [pytest.approx(16_000)]
    assert cell.ratio == [pytest.approx(0.25)]


def test_bench_table_names_the_cpu_and_how_to_read_it(capsys):
    from racesim import bench
    from racesim.cpu import HOW_TO_READ, cpu_info

    args = ["--configs", "lidar", "--num-envs", "2", "--seconds", "0.02", "--rounds", "2"]
    assert bench.main(args) == 0
    lines = capsys.readouterr().out.splitlines()
    assert f"cpu: {cpu_info().describe()}" in lines and HOW_TO_READ in lines
    row = lines[-1].split()
    assert row[:2] == ["lidar", "2"] and len(row) == 8  # median and min-max of each column


@pytest.mark.parametrize("driver", ["waypoint-follower", "pure-pursuit"])
def test_rule_based_driver_actions_lap_the_track_without_collision(driver):
    env = RaceVectorEnv(
        2,
        track="head_to_head",
        sensors=("state",),
        start="grid",
        max_episode_steps=4000,
        action_repeat=4,
        seed=0,
    )
    env.reset(seed=0)
    for _ in range(1000):
        _, _, term, trunc, info = env.step(env.driver_actions(driver))
        assert not term.any(), "the driver never crashes alone"
        if info["laps"].min() >= 1:
            break
    assert np.all(info["laps"] >= 1)
    # Its lap time matches the track length at its cruise speed (3.4-3.5 m/s) plus the start.
    assert np.all((info["best_lap_time"] > 76.5 / 3.5) & (info["best_lap_time"] < 76.5 / 3.4 + 2))


def test_driver_actions_reject_unknown_drivers():
    env = RaceVectorEnv(1, sensors=("state",))
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"unknown driver \"autopilot\"; allowed: waypoint"):
        env.driver_actions("autopilot")
    with pytest.raises(ValueError, match="follow-the-gap needs a LiDAR"):
        env.driver_actions("follow-the-gap")


def test_contact_mode_bumps_instead_of_ending_the_episode():
    """collision="contact": the car hits the wall, is penalized, stays on the track, goes on."""
    env = RaceVectorEnv(2, sensors=("state",), collision="contact", seed=5, **FAST)
    assert env.reward_terms == {
        "progress_scale": 100.0,
        "collision_penalty": -1.0,
        "steer_change_penalty": 0.0,
    }
    _, info = env.reset(seed=5)
    center = env.track.centerline  # (M, 2)
    half_width = env.track.widths.max()  # meters from the centerline to a wall
    before = info["progress"].copy()  # (2,) laps
    hits = 0
    for _ in range(300):
        _, reward, term, trunc, info = env.step(crash_actions(2))
        assert not term.any(), "contact never terminates"
        hits += int(info["collision"].sum())
        # Exactly the reward's formula in float64 (the simulator's), rounded to float32:
        # 100 per lap of progress, -1 on each step with a contact (the steering is constant
        # after the first step and unweighted here).
        want = 100.0 * (info["progress"] - before) - 1.0 * info["collision"]  # (2,)
        assert np.array_equal(reward, want.astype(np.float32).astype(np.float64))
        before = info["progress"].copy()
        xy = env.car_states()[:, 0, :2]  # (2, 2) rear axles
        off = np.linalg.norm(xy[:, None, :] - center[None], axis=-1).min(1)  # (2,)
        assert np.all(off < half_width), "the car stays between the walls"
    assert hits > 0


def _ego_on_the_start_line(env: RaceVectorEnv) -> np.ndarray:
    """Reset poses (num_envs, 1, 3): the rear axle on centerline vertex 0, heading along the
    first segment of the training track (0.15 m long)."""
    (x0, y0), (x1, y1) = env.track.centerline[:2]
    return np.array([[[x0, y0, np.arctan2(y1 - y0, x1 - x0)]]] * env.num_envs)


def test_a_step_of_known_progress_earns_100_per_lap():
    env = RaceVectorEnv(1, sensors=("state",), action_repeat=4, **FAST)
    env.reset(seed=0, options={"poses": _ego_on_the_start_line(env)})
    _, reward, *_ = env.step(np.array([[1.0, 0.0]], np.float32))
    # From rest at the 7.5 m/s^2 acceleration limit for 4 x 10 ms, straight along the first
    # segment: 0.5 * 7.5 * 0.04^2 = 6 mm of progress.
    want = 100.0 * 0.006 / env.track.length_m
    assert reward[0] == pytest.approx(want, rel=1e-5)


def test_a_collision_step_costs_the_collision_penalty():
    """Progress weighted 0: every step's reward is 0 but the collision step's, -2.5."""
    env = RaceVectorEnv(
        1,
        sensors=("state",),
        reward={"progress_scale": 0.0, "collision_penalty": -2.5},
        autoreset_mode="disabled",
        **FAST,
    )
    env.reset(seed=0)
    rewards = []
    for _ in range(400):
        _, reward, term, _, info = env.step(crash_actions(1))
        rewards.append(float(reward[0]))
        if term[0]:
            break
    assert term[0] and info["collision"][0]
    assert rewards[-1] == -2.5
    assert len(rewards) > 1 and set(rewards[:-1]) == {0.0}


def test_a_steering_change_costs_a_tenth_per_unit_in_the_multi_agent_reward():
    """The paper's multi-agent term, -0.1 |steer_t - steer_t-1| of the normalized command."""
    env = RaceVectorEnv(
        1,
        scenario="obstacles",
        sensors=("state",),
        reward={"progress_scale": 0.0},
        start="grid",
        num_obstacles=0,
        **FAST,
    )
    assert env.reward_terms["steer_change_penalty"] == 0.1
    env.reset(seed=0, options={"poses": _ego_on_the_start_line(env)})
    # From 0 at the start; 3.0 is clipped to 1 before the change is taken.
    for steer, want in [(0.5, -0.05), (-0.25, -0.075), (3.0, -0.125), (1.0, 0.0)]:
        _, reward, term, _, _ = env.step(np.array([[0.005, steer]], np.float32))
        assert not term[0]
        assert reward[0] == pytest.approx(want, abs=1e-8), steer


def test_the_multi_agent_study_trains_and_races_on_one_reward():
    paper_multi = {"progress_scale": 100.0, "collision_penalty": -1.0}
    for scenario in ("obstacles", "head_to_head"):
        terms = RaceVectorEnv(1, scenario=scenario, sensors=("state",)).reward_terms
        assert terms == {**paper_multi, "steer_change_penalty": 0.1}, scenario
        assert racesim.PRESETS[scenario]["reward"] == terms
    single = RaceVectorEnv(1, sensors=("state",)).reward_terms
    assert single == {**paper_multi, "steer_change_penalty": 0.0}
    # Through gymnasium.make too, and an override is read back.
    env = gym.make(
        "racesim/Race-v0",
        scenario="head_to_head",
        sensors=("state",),
        reward={"collision_penalty": -5},
    ).unwrapped
    assert env.reward_terms["collision_penalty"] == -5.0
    assert env.options["scenario"] == "head_to_head"


def test_options_read_back_and_rebuild_the_same_env():
    env = RaceVectorEnv(
        2,
        scenario="obstacles",
        sensors=("camera", "state"),
        num_obstacles=3,
        reward={"steer_change_penalty": 0.2},
        lidar={"num_rays": 61},
        colors={"obstacle_rgb": (10, 200, 10)},
    )
    o = env.options
    assert o["scenario"] == "obstacles" and o["sensors"] == ["camera", "state"]
    assert o["num_obstacles"] == 3 and o["start"] == "random" and o["opponents"] == []
    assert o["reward"]["steer_change_penalty"] == 0.2
    assert o["lidar"] == {"num_rays": 61, "fov_deg": 270.0, "max_range_m": 15.0, "noise_std_m": 0.0}
    assert o["lidar"]["num_rays"] == 61
    assert o["colors"] == {"obstacle_rgb": (10, 200, 10), "opponent_rgb": (10, 200, 10)}
    assert RaceVectorEnv(2, **o).options == o
    # The defaults of every option and the scenario presets come from the simulator.
    assert racesim.DEFAULTS["scenario"] == "single" and racesim.DEFAULTS["start"] is None
    assert RaceVectorEnv(1).options == racesim.PRESETS["single"]


def test_the_contract_names_are_exported():
    """Against the written lists: these names are the public contract."""
    assert racesim.SCENARIOS == ["single", "obstacles", "head_to_head"]
    assert racesim.SENSORS == ["lidar", "camera", "occupancy", "state"]
    assert racesim.DRIVERS == ["waypoint-follower", "pure-pursuit", "follow-the-gap"]
    assert racesim.DRIVER_SENSORS == {
        "waypoint-follower": [],
        "pure-pursuit": [],
        "follow-the-gap": ["lidar"],
    }
    assert racesim.STARTS == ["grid", "random", "drawn"]
    assert racesim.DRAW_OPTIONS == [
        "gap_jitter_m", "lateral_jitter_m", "yaw_jitter_deg", "pace_jitter", "decision_phase_steps",
    ]  # fmt: skip
    assert racesim.EVALUATION_STARTS == {"single": "grid", "obstacles": "grid",
                                         "head_to_head": "drawn"}  # fmt: skip
    assert racesim.COLLISION_MODES == ["terminate", "contact"]
    assert racesim.AUTORESET_MODES == ["disabled", "next_step", "same_step"]
    assert racesim.REWARD_TERMS == ["progress_scale", "collision_penalty", "steer_change_penalty"]
    assert racesim.LIDAR_OPTIONS == ["num_rays", "fov_deg", "max_range_m", "noise_std_m"]
    assert racesim.COLORS == ["obstacle_rgb", "opponent_rgb"]
    assert racesim.DT_S == 0.01
    assert racesim.ACTION_LOW == [pytest.approx(0.005), -1.0] and racesim.ACTION_HIGH == [1, 1]
    assert racesim.PRESETS["head_to_head"]["opponents"] == ["waypoint-follower"]
    assert racesim.PRESETS["head_to_head"]["start"] == "drawn"
    assert racesim.PRESETS["obstacles"]["num_obstacles"] == 5


def test_the_action_map_is_the_envs_and_inverts():
    u = np.array([[-1.0, -1.0], [1.0, 1.0], [0.0, 0.3], [7.0, -7.0]], np.float32)
    a = racesim.unit_to_box(u)
    assert a.dtype == np.float32 and a.shape == (4, 2)
    assert np.array_equal(a, np.array([[0.005, -1], [1, 1], [0.5025, 0.3], [1, -1]], np.float32))
    assert np.allclose(racesim.box_to_unit(a), np.clip(u, -1, 1), atol=1e-6)
    # Any box, e.g. a normalized env's own space (the identity).
    assert np.array_equal(racesim.unit_to_box(u[:3], [-1, -1], [1, 1]), u[:3])
    with pytest.raises(ValueError, match=r"shape \(\.\.\., 2\)"):
        racesim.unit_to_box(np.zeros(3))
    with pytest.raises(ValueError, match="low < high"):
        racesim.unit_to_box(u, [1, 0], [0, 1])
    # A normalized env steps exactly as the paper's box does with the mapped actions.
    kw = dict(sensors=("state",), start="grid", seed=2)
    norm, paper = RaceVectorEnv(2, normalized_actions=True, **kw), RaceVectorEnv(2, **kw)
    norm.reset(seed=2)
    paper.reset(seed=2)
    rng = np.random.default_rng(0)
    for _ in range(30):
        u = rng.uniform(-1, 1, (2, 2)).astype(np.float32)
        o1, r1, *_ = norm.step(u)
        o2, r2, *_ = paper.step(racesim.unit_to_box(u))
        assert np.array_equal(o1["state"], o2["state"]) and np.array_equal(r1, r2)
    d = norm.driver_actions("pure-pursuit")
    assert np.allclose(racesim.unit_to_box(d), paper.driver_actions("pure-pursuit"), atol=1e-6)


def test_the_head_to_head_opponent_is_painted_like_the_training_obstacles():
    """The camera sees the opponent in the obstacles' red by default, blue only on request."""

    def frame(**kw):
        env = RaceVectorEnv(
            1, track="head_to_head", scenario="head_to_head", sensors=("camera",), **kw
        )
        obs, _ = env.reset(seed=0)
        return obs["camera"][0].astype(np.int64)  # (64, 64, 3)

    red, blue = frame(), frame(colors={"opponent_rgb": (30, 70, 230)})
    same = frame(
        colors={"opponent_rgb": tuple(racesim.PRESETS["head_to_head"]["colors"]["obstacle_rgb"])}
    )
    assert np.array_equal(red, same)
    opponent = np.any(red != blue, axis=-1)  # (64, 64) the pixels the opponent covers
    assert opponent.sum() >= 6, "the opponent 3 m ahead is in view (a few pixels at 64 x 64)"
    r, g, b = red[opponent].T  # shaded (220, 30, 30): the red of the obstacles
    assert np.all(r > 4 * g) and np.all(r > 4 * b)
    r, g, b = blue[opponent].T
    assert np.all(b > 2 * r)
