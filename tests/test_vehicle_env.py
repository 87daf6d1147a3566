"""The vehicle model and the sim-to-real options on the Python entry points."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import racesim
from racesim.vector import RaceVectorEnv

FAST = dict(lidar={"num_rays": 109})
TURN = np.array([0.6, 0.3], np.float32)


def drive(env: RaceVectorEnv, steps: int, action: np.ndarray = TURN) -> np.ndarray:
    """The state observations of `steps` steps under a constant action, (steps, N, 8)."""
    out = []
    for _ in range(steps):
        obs, *_ = env.step(np.tile(action, (env.num_envs, 1)))
        out.append(obs["state"].copy())
    return np.stack(out)


def test_names_and_defaults_come_from_the_simulator() -> None:
    assert racesim.VEHICLE_MODELS == ["kinematic", "single_track", "single_track_drift"]
    assert sorted(racesim.VEHICLE_PARAMS) == sorted(racesim.VEHICLE_MODELS)
    assert racesim.VEHICLE_PARAMS["kinematic"] == []
    assert "cornering_stiffness_rear_per_rad" in racesim.VEHICLE_PARAMS["single_track"]
    assert {"friction", "wheel_inertia_kgm2"} <= set(racesim.VEHICLE_PARAMS["single_track_drift"])
    assert racesim.SIM_TO_REAL_OPTIONS == [
        "actuator_delay_steps",
        "lidar_dropout_prob",
        "camera_noise_std",
        "camera_gain_spread",
    ]
    assert racesim.DEFAULTS["vehicle_model"] == "kinematic"
    assert racesim.DEFAULTS["sim_to_real"] == {}
    assert racesim.STATE_FIELDS.index("slip_rad") == 6
    assert racesim.STATE_FIELDS[-1] == "track_fraction"


def test_single_track_runs_and_records_its_options() -> None:
    env = RaceVectorEnv(
        2,
        sensors=("lidar", "state"),
        vehicle_model="single_track",
        vehicle_params={"friction": 0.8},
        sim_to_real={"actuator_delay_steps": 3, "lidar_dropout_prob": 0.1},
        seed=1,
        **FAST,
    )
    env.reset(seed=1)
    states = drive(env, 60)  # (60, 2, 8)
    assert np.isfinite(states).all()
    slip = states[..., racesim.STATE_FIELDS.index("slip_rad")]
    assert np.abs(slip).max() > 0.0
    opts = env.options
    assert opts["vehicle_model"] == "single_track"
    assert opts["vehicle_params"]["friction"] == 0.8
    assert opts["vehicle_params"]["mass_kg"] == 3.74
    assert opts["sim_to_real"]["actuator_delay_steps"] == 3
    assert opts["sim_to_real"]["lidar_dropout_prob"] == pytest.approx(0.1)
    # The recorded options build the same environment again.
    again = RaceVectorEnv(2, seed=1, **{k: v for k, v in opts.items() if v is not None})
    again.reset(seed=1)
    np.testing.assert_array_equal(drive(again, 60), states)
    env.close()
    again.close()


def test_kinematic_state_has_zero_slip_and_is_unchanged_by_default() -> None:
    a = RaceVectorEnv(1, sensors=("state",), seed=3)
    b = RaceVectorEnv(1, sensors=("state",), seed=3, vehicle_model="kinematic", sim_to_real={})
    a.reset(seed=3)
    b.reset(seed=3)
    sa, sb = drive(a, 50), drive(b, 50)
    np.testing.assert_array_equal(sa, sb)
    assert (sa[..., racesim.STATE_FIELDS.index("slip_rad")] == 0).all()


def test_actuator_delay_holds_the_car_for_n_physics_steps() -> None:
    delayed = RaceVectorEnv(1, sensors=("state",), seed=2, sim_to_real={"actuator_delay_steps": 5})
    delayed.reset(seed=2)
    speed = racesim.STATE_FIELDS.index("speed_mps")
    s = drive(delayed, 6, np.array([1.0, 0.0], np.float32))[:, 0, speed]
    # The first five physics steps apply the idle command (motor 0.005: at most 0.025 m/s).
    assert (s[:5] <= 0.025 + 1e-6).all() and s[5] > 0.05


@pytest.mark.parametrize(
    ("kwargs", "error", "needle"),
    [
        (dict(vehicle_model="dynamic"), ValueError, "single_track"),
        (dict(vehicle_model="single_track", vehicle_params={"mu": 1.0}), ValueError, "friction"),
        (
            dict(vehicle_model="single_track", vehicle_params={"friction": -1.0}),
            ValueError,
            "friction",
        ),
        (dict(vehicle_params={"friction": 1.0}), ValueError, "vehicle_model is kinematic"),
        (
            dict(vehicle_model="single_track_drift", vehicle_params={"kinematic_below_mps": 0.5}),
            ValueError,
            "blend_speed_mps",  # the error lists the drift model's own parameters
        ),
        (
            dict(vehicle_model="single_track_drift", vehicle_params={"mass_kg": -3.0}),
            ValueError,
            r"mass_kg must be in \[1, 50\].*got -3",
        ),
        (
            dict(vehicle_model="single_track_drift", vehicle_params={"friction": 0.0}),
            ValueError,
            r"friction must be in \[0.1, 2\]",
        ),
        (
            dict(vehicle_model="single_track_drift", vehicle_params={"friction": 30.0}),
            ValueError,
            r"friction must be in \[0.1, 2\]",
        ),
        (
            dict(vehicle_model="single_track_drift", vehicle_params={"friction": float("nan")}),
            ValueError,
            "friction must be in",
        ),
        (
            dict(
                vehicle_model="single_track_drift",
                vehicle_params={"cornering_stiffness_per_rad": 1e6},
            ),
            ValueError,
            r"cornering_stiffness_per_rad must be in \[2, 50\]",
        ),
        (dict(sim_to_real={"delay": 1}), ValueError, "actuator_delay_steps"),
        (dict(sim_to_real={"lidar_dropout_prob": 2.0}), ValueError, "lidar_dropout_prob"),
        (
            dict(sim_to_real={"actuator_delay_steps": 1.5}),
            TypeError,  # a count given a float, as for every integer option
            "actuator_delay_steps must be an integer, got 1.5",
        ),
    ],
)
def test_bad_vehicle_options_raise_naming_the_value(kwargs: dict, error: type, needle: str) -> None:
    with pytest.raises(error, match=needle):
        RaceVectorEnv(1, **kwargs)


def test_noise_is_seeded_and_leaves_the_motion_alone() -> None:
    noisy = dict(
        sensors=("lidar", "camera", "state"),
        lidar={"num_rays": 109, "noise_std_m": 0.01},
        sim_to_real={"camera_noise_std": 4.0, "camera_gain_spread": 0.2},
    )
    a, b = RaceVectorEnv(2, seed=5, **noisy), RaceVectorEnv(2, seed=5, **noisy)
    quiet = RaceVectorEnv(2, seed=5, sensors=("lidar", "camera", "state"), **FAST)
    oa, _ = a.reset(seed=5)
    ob, _ = b.reset(seed=5)
    oq, _ = quiet.reset(seed=5)
    for k in oa:
        np.testing.assert_array_equal(oa[k], ob[k])
    np.testing.assert_array_equal(oa["state"], oq["state"])
    assert not np.array_equal(oa["lidar"], oq["lidar"])
    assert not np.array_equal(oa["camera"], oq["camera"])


def test_single_track_single_env_passes_the_gymnasium_checker() -> None:
    env = gym.make(
        "racesim/Race-v0",
        sensors=("lidar", "state"),
        vehicle_model="single_track",
        normalized_actions=True,
        **FAST,
    ).unwrapped
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env)


def test_drift_model_runs_records_its_options_and_reports_its_wheels() -> None:
    env = RaceVectorEnv(
        2,
        sensors=("lidar", "state"),
        vehicle_model="single_track_drift",
        vehicle_params={"friction": 0.7, "drive_split_front": 0.0},
        seed=4,
        **FAST,
    )
    env.reset(seed=4)
    out, info = [], {}
    straight = np.array([0.6, 0.0], np.float32)
    for _ in range(80):
        obs, _, _, _, info = env.step(np.tile(straight, (2, 1)))
        out.append(obs["state"].copy())
    states = np.stack(out)  # (80, 2, 8)
    assert np.isfinite(states).all()
    f = racesim.STATE_FIELDS.index
    speed, slip = states[-1, :, f("speed_mps")], states[..., f("slip_rad")]
    assert np.abs(slip).max() > 0.0
    # Rear drive on low grip: the rear wheels spin (burnout) faster than the car, but the
    # drive stops at the top speed (5 m/s of rim speed, give or take a step's overshoot); the
    # undriven front wheels are never faster than the car (the burnout may yaw it: then they
    # roll slower than its speed).
    radius = 0.049
    rear, front = info["wheel_speed_rear"] * radius, info["wheel_speed_front"] * radius
    assert (rear > 1.2 * speed).all() and (rear < 1.05 * 5.0).all(), (rear, speed)
    assert (front < 1.05 * speed).all() and (front > 0.0).all(), (front, speed)
    assert "_wheel_speed_front" in info and "_wheel_speed_rear" in info
    opts = env.options
    assert opts["vehicle_model"] == "single_track_drift"
    assert opts["vehicle_params"]["friction"] == 0.7
    assert opts["vehicle_params"]["drive_split_front"] == 0.0
    assert opts["vehicle_params"]["mass_kg"] == 3.74
    again = RaceVectorEnv(2, seed=4, **{k: v for k, v in opts.items() if v is not None})
    again.reset(seed=4)
    np.testing.assert_array_equal(drive(again, 80, straight), states)
    env.close()
    again.close()


def test_other_models_report_no_wheel_spin() -> None:
    env = RaceVectorEnv(1, sensors=("state",), vehicle_model="single_track", seed=0)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([TURN]))
    assert info["wheel_speed_front"][0] == 0.0 and info["wheel_speed_rear"][0] == 0.0


def test_drift_single_env_passes_the_gymnasium_checker() -> None:
    env = gym.make(
        "racesim/Race-v0",
        sensors=("lidar", "state"),
        vehicle_model="single_track_drift",
        normalized_actions=True,
        **FAST,
    ).unwrapped
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env)
