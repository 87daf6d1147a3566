"""Reference data for the dynamic vehicle models driven through the environment, from
`commonroad-vehicle-models`.

Three parts, written to `crates/racesim/tests/data/vehicle_env_reference.toml` and checked by
`crates/racesim/tests/vehicle_drift.rs` on every `cargo test` (and by
`tests/test_vehicle_env_reference.py` against the installed package):

1. `drift_derivative`: the right-hand side of the package's single-track drift model
   (`vehicle_dynamics_std`) at states sampled over its domain (both axles rolling forward
   faster than its `v_min`, 1 to 5 m/s, wheels from locked to spinning, slip angles up to 0.7
   rad, every steering rate and acceleration command; no driven wheel past the top speed,
   where the simulator cuts the drive), for the simulator's `single_track_drift` parameters
   and three variants.
2. `drift`: closed-loop drives of the drift model through the environment. Every 0.01 s the
   commands (motor, steering) pass through the simulator's servos (`servo` below restates
   `racesim::vehicle::single_track::servo_input`, from the state at the step's start, with the
   simulator's f32 constants); the steering rate is limited to the steering box once per step
   (as the simulator does) and the acceleration command by the package's constraint at every
   evaluation; the package's right-hand side is integrated with classic RK4 at 64 substeps per
   step (0.16 ms: RK4's stability bound with the stiffest wheel mode, about 1.2e4 /s near the
   low-speed blend, and converged: 128 substeps change no state by more than 1e-9). The
   simulator integrates its own model with adaptive ROS2 at 0.01 s; the Rust test's tolerance
   is that integrator's error plus the documented low-speed differences of the model.
3. `single_track`: the same closed loop for the `single_track` model with f1tenth_gym's
   (v1.0.0) F1TENTH parameters and its 0.5 m/s switch, against the package's
   `vehicle_dynamics_st` integrated with RK4 at 0.01 s, as the simulator does. The package
   takes one cornering stiffness for both axles (`C_S = -p_ky1 / p_dy1`), so each run has equal
   stiffnesses (front 4.718 in some runs, rear 5.4562 in others); and its switch to the
   kinematic model is at 0.1 m/s, so the runs that pass below 0.5 m/s do it straight (where
   both branches give `r' = beta' = 0` and `v' = a`). The shipped pair 4.718 / 5.4562 stays
   textbook-only (`steady_cornering_matches_the_linear_bicycle...` in `tests/vehicle.rs`), as
   does turning below 0.5 m/s (`low_speed_recovers_the_kinematic_circle`).

Regenerate: `.venv/bin/python tests/vehicle_env_reference.py` (about a minute).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

DT_S = 0.01
GOLDEN = (
    Path(__file__).resolve().parent.parent
    / "crates"
    / "racesim"
    / "tests"
    / "data"
    / "vehicle_env_reference.toml"
)
DRIFT_SUBSTEPS = 64


def _f32(x: float) -> float:
    """`x` rounded to the nearest f32, as the simulator stores its servo parameters."""
    import numpy as np

    return float(np.float32(x))


# The kinematic car's servo constants (VehicleParams, f32) shared by every model.
SERVO = {
    "max_speed_mps": _f32(5.0),
    "max_accel_mps2": _f32(7.5),
    "max_decel_mps2": _f32(9.5),
    "speed_time_constant_s": _f32(0.25),
    "max_steer_rad": _f32(math.radians(24.0)),
    "max_steer_rate_radps": _f32(3.2),
}

# single_track_drift's defaults (racesim::vehicle::single_track_drift::SingleTrackDriftParams).
DRIFT = {
    "cg_to_front_m": 0.15875,
    "cg_to_rear_m": 0.17145,
    "cg_height_m": 0.074,
    "mass_kg": 3.74,
    "yaw_inertia_kgm2": 0.04712,
    "wheel_radius_m": 0.049,
    "wheel_inertia_kgm2": 2.7e-4,
    "brake_split_front": 0.5,
    "drive_split_front": 0.5,
    "accel_limit_mps2": 9.51,
    "switch_speed_mps": 7.319,
}
# The variants the derivative is also sampled with (named overrides of the simulator's).
DRIFT_VARIANTS = {
    "default": {},
    "rear_drive_low_grip": {"drive_split_front": 0.0, "friction": 0.6},
    "heavy_tall_soft": {
        "mass_kg": 6.0,
        "cg_height_m": 0.12,
        "cornering_stiffness_per_rad": 8.0,
        "slip_stiffness": 10.0,
    },
    "front_brakes_light_wheels": {"brake_split_front": 0.8, "wheel_inertia_kgm2": 5e-5},
}

# single_track's defaults (f1tenth_gym v1.0.0's F1TENTH set; SingleTrackParams).
SINGLE_TRACK = {
    "friction": 1.0489,
    "cg_to_front_m": 0.15875,
    "cg_to_rear_m": 0.17145,
    "cg_height_m": 0.074,
    "mass_kg": 3.74,
    "yaw_inertia_kgm2": 0.04712,
    "accel_limit_mps2": 9.51,
    "switch_speed_mps": 7.319,
    "kinematic_below_mps": 0.5,
}


def drift_parameters(overrides: dict[str, float]):  # -> vehiclemodels VehicleParameters
    """The package's parameters for the simulator's drift defaults with `overrides` (by the
    simulator's names; friction and the two stiffnesses map onto the PAC2002 coefficients as
    `SingleTrackDriftParams::set` does)."""
    from vehiclemodels.vehicle_parameters import setup_vehicle_parameters

    p = setup_vehicle_parameters(vehicle_id=2)  # its tire is the ADAMS set the simulator uses
    d = {**DRIFT, **{k: v for k, v in overrides.items() if k in DRIFT}}
    p.a, p.b, p.h_s = d["cg_to_front_m"], d["cg_to_rear_m"], d["cg_height_m"]
    p.m, p.I_z = d["mass_kg"], d["yaw_inertia_kgm2"]
    p.R_w, p.I_y_w = d["wheel_radius_m"], d["wheel_inertia_kgm2"]
    p.T_sb, p.T_se = d["brake_split_front"], d["drive_split_front"]
    t = p.tire
    if "friction" in overrides:
        k = overrides["friction"] / t.p_dy1
        t.p_dy1, t.p_dx1, t.p_kx1, t.p_ky1 = (
            overrides["friction"],
            t.p_dx1 * k,
            t.p_kx1 * k,
            t.p_ky1 * k,
        )
    if "cornering_stiffness_per_rad" in overrides:
        t.p_ky1 = -overrides["cornering_stiffness_per_rad"] * t.p_dy1
    if "slip_stiffness" in overrides:
        t.p_kx1 = overrides["slip_stiffness"] * t.p_dx1
    # The environment limits the steering rate to the box once per step; the package's own
    # box is opened so that it never changes that (linear) steering within the step.
    p.steering.min, p.steering.max, p.steering.v_min, p.steering.v_max = -1.5, 1.5, -1e9, 1e9
    p.longitudinal.v_min, p.longitudinal.v_max = 0.0, SERVO["max_speed_mps"]
    p.longitudinal.v_switch, p.longitudinal.a_max = d["switch_speed_mps"], d["accel_limit_mps2"]
    return p


def single_track_parameters(stiffness_per_rad: float):  # -> vehiclemodels VehicleParameters
    """The package's parameters for f1tenth_gym's set with both axles at `stiffness_per_rad`."""
    from vehiclemodels.vehicle_parameters import VehicleParameters

    s = SINGLE_TRACK
    p = VehicleParameters()
    p.a, p.b, p.h_s, p.m, p.I_z = (
        s["cg_to_front_m"],
        s["cg_to_rear_m"],
        s["cg_height_m"],
        s["mass_kg"],
        s["yaw_inertia_kgm2"],
    )
    p.tire.p_dy1 = s["friction"]
    p.tire.p_ky1 = -stiffness_per_rad * s["friction"]
    # The single-track model applies CommonRoad's steering constraint at every evaluation, as
    # the package does: the same box.
    p.steering.min, p.steering.max = -SERVO["max_steer_rad"], SERVO["max_steer_rad"]
    p.steering.v_min = -SERVO["max_steer_rate_radps"]
    p.steering.v_max = SERVO["max_steer_rate_radps"]
    p.longitudinal.v_min, p.longitudinal.v_max = 0.0, SERVO["max_speed_mps"]
    p.longitudinal.v_switch, p.longitudinal.a_max = s["switch_speed_mps"], s["accel_limit_mps2"]
    return p


def steering_rate(steer: float, rate: float) -> float:
    """CommonRoad's steering constraint with the car's box (applied once per step)."""
    smax, vmax = SERVO["max_steer_rad"], SERVO["max_steer_rate_radps"]
    if (steer <= -smax and rate <= 0.0) or (steer >= smax and rate >= 0.0):
        return 0.0
    return min(max(rate, -vmax), vmax)


def servo(steer: float, speed: float, command: tuple[float, float]) -> tuple[float, float]:
    """The servos' (steering rate, acceleration command) over one step from `steer`, `speed`
    under the normalized `command` (motor, steering): `servo_input` of the simulator."""
    k = SERVO
    motor, steer_cmd = (_f32(c) for c in command)
    target = steer_cmd * k["max_steer_rad"]
    rate = min(max((target - steer) / DT_S, -k["max_steer_rate_radps"]), k["max_steer_rate_radps"])
    v_target = motor * k["max_speed_mps"]
    accel = min(
        max((v_target - speed) / k["speed_time_constant_s"], -k["max_decel_mps2"]),
        k["max_accel_mps2"],
    )
    if (speed - v_target) * (speed + accel * DT_S - v_target) < 0.0:
        accel = (v_target - speed) / DT_S
    return rate, accel


def rk4(f: Callable[[list[float]], list[float]], x: list[float], dt: float) -> list[float]:
    """One classic Runge-Kutta step of x' = f(x)."""

    def ax(a: list[float], k: float, b: list[float]) -> list[float]:
        return [ai + k * bi for ai, bi in zip(a, b, strict=True)]

    k1 = f(x)
    k2 = f(ax(x, 0.5 * dt, k1))
    k3 = f(ax(x, 0.5 * dt, k2))
    k4 = f(ax(x, dt, k3))
    w = dt / 6.0
    return [
        xi + w * (a + 2.0 * b + 2.0 * c + d)
        for xi, a, b, c, d in zip(x, k1, k2, k3, k4, strict=True)
    ]


@dataclass(frozen=True)
class Drive:
    """One closed-loop drive: initial center-of-gravity state and the commands per step."""

    name: str
    initial: tuple[float, ...]  # x y delta v psi r beta (+ omega_f omega_r for the drift model)
    commands: Callable[[int], tuple[float, float]]  # step -> (motor, steer), f32-exact
    steps: int = 200
    stiffness_per_rad: float = 0.0  # single_track only
    notes: str = ""
    meta: dict = field(default_factory=dict)


def _rolling(v: float) -> tuple[float, float]:
    r = DRIFT["wheel_radius_m"]
    return v / r, v / r


def _sine(k: int, amplitude: float, motor: float) -> tuple[float, float]:
    # 1 Hz steering, f32-exact so the simulator reads the same command.
    return motor, _f32(amplitude * math.sin(2.0 * math.pi * k * DT_S))


# Start pose: the rear axle at (60, 0) m heading +y, on the ring the Rust test builds (radius
# 60 m, 25 m to each side: no wall within reach of these drives); both models have the same
# lr, so the center of gravity starts at the same point.
PSI0 = math.pi / 2


def _cg(v: float) -> tuple[float, float]:
    lr = DRIFT["cg_to_rear_m"]
    return 60.0 + lr * math.cos(PSI0), 0.0 + lr * math.sin(PSI0)


DRIFT_DRIVES = [
    # Full motor from rest: through the low-speed blend, wheel torque limited by the front
    # axle's grip (four-wheel drive, load moved to the rear).
    Drive(
        "straight_acceleration",
        (*_cg(0.0), 0.0, 0.0, PSI0, 0.0, 0.0, 0.0, 0.0),
        lambda k: (1.0, 0.0),
    ),
    # From 4 m/s the motor ramps down to its minimum over 1 s: the servo brakes at about
    # 4 m/s^2 (no wheel locks), the car stops through the low-speed blend and creeps at the
    # idle speed. (Harder braking locks the lightly loaded rear axle, and straight-line braking
    # on a locked axle is unstable in yaw: any asymmetry grows into a spin, a test of its own.)
    Drive(
        "braking_to_standstill",
        (*_cg(4.0), 0.0, 4.0, PSI0, 0.0, 0.0, *_rolling(4.0)),
        lambda k: (_f32(max(0.005, 0.8 - 0.008 * k)), 0.0),
    ),
    # Steer in to half lock at 3 m/s and hold: a steady turn near 0.7 mu g.
    Drive(
        "constant_steer",
        (*_cg(3.0), 0.0, 3.0, PSI0, 0.0, 0.0, *_rolling(3.0)),
        lambda k: (0.6, 0.5),
    ),
    # Full lock at the steering rate limit at 5 m/s: the front saturates and the car
    # understeers and slows, sliding (1 s: the chaotic part of the slide is not compared).
    Drive(
        "step_steer_5mps",
        (*_cg(5.0), 0.0, 5.0, PSI0, 0.0, 0.0, *_rolling(5.0)),
        lambda k: (1.0, 0.0 if k < 10 else 1.0),
        steps=100,
    ),
    # A 1 Hz slalom of +-0.6 of full lock at 4 m/s.
    Drive(
        "slalom",
        (*_cg(4.0), 0.0, 4.0, PSI0, 0.0, 0.0, *_rolling(4.0)),
        lambda k: _sine(k, 0.6, 0.8),
    ),
    # Lift off and brake in a turn: 4 m/s at 0.4 of full lock, then the motor drops to 0.5 (the
    # servo brakes at 8 m/s^2): the rear unloads, the car tightens its line (lift-off
    # oversteer) and slows without spinning.
    Drive(
        "brake_in_turn",
        (*_cg(4.0), 0.0, 4.0, PSI0, 0.0, 0.0, *_rolling(4.0)),
        lambda k: (0.8 if k < 50 else 0.5, 0.4),
    ),
]

SINGLE_TRACK_DRIVES = [
    Drive(
        "st_straight_acceleration",
        (*_cg(0.0), 0.0, 0.0, PSI0, 0.0, 0.0),
        lambda k: (1.0, 0.0),
        stiffness_per_rad=4.718,
    ),
    Drive(
        "st_braking_to_standstill",
        (*_cg(4.0), 0.0, 4.0, PSI0, 0.0, 0.0),
        lambda k: (_f32(max(0.005, 0.8 - 0.008 * k)), 0.0),
        stiffness_per_rad=5.4562,
    ),
    Drive(
        "st_constant_steer",
        (*_cg(3.0), 0.0, 3.0, PSI0, 0.0, 0.0),
        lambda k: (0.6, 0.5),
        stiffness_per_rad=4.718,
    ),
    Drive(
        "st_step_steer_5mps",
        (*_cg(5.0), 0.0, 5.0, PSI0, 0.0, 0.0),
        lambda k: (1.0, 0.0 if k < 10 else 1.0),
        stiffness_per_rad=5.4562,
    ),
    Drive(
        "st_slalom",
        (*_cg(4.0), 0.0, 4.0, PSI0, 0.0, 0.0),
        lambda k: _sine(k, 0.6, 0.8),
        stiffness_per_rad=5.4562,
    ),
    Drive(
        "st_brake_in_turn",
        (*_cg(4.0), 0.0, 4.0, PSI0, 0.0, 0.0),
        lambda k: (0.8 if k < 50 else 0.5, 0.4),
        stiffness_per_rad=4.718,
    ),
]


def drift_drive(d: Drive, steps: int | None = None):
    """The commands and the package's drift states `[x .. omega_r]` after each step."""
    from vehiclemodels.vehicle_dynamics_std import vehicle_dynamics_std

    p = drift_parameters({})
    x = [float(v) for v in d.initial]
    commands, states = [], []
    for k in range(d.steps if steps is None else steps):
        command = d.commands(k)
        rate, accel = servo(x[2], x[3], command)
        u = [steering_rate(x[2], rate), accel]

        def f(s, u=u):
            return [float(v) for v in vehicle_dynamics_std(list(s), u, p)]

        for _ in range(DRIFT_SUBSTEPS):
            x = rk4(f, x, DT_S / DRIFT_SUBSTEPS)
        commands.append(command)
        states.append(x)
    return commands, states


def single_track_drive(d: Drive, steps: int | None = None):
    """The commands and the package's single-track states `[x .. beta]` after each step."""
    from vehiclemodels.vehicle_dynamics_st import vehicle_dynamics_st

    p = single_track_parameters(d.stiffness_per_rad)
    switch = SINGLE_TRACK["kinematic_below_mps"]
    x = [float(v) for v in d.initial]
    commands, states = [], []
    for k in range(d.steps if steps is None else steps):
        command = d.commands(k)
        u = list(servo(x[2], x[3], command))
        # Below the simulator's 0.5 m/s switch only straight: there the package's dynamic
        # branch (its switch is at 0.1 m/s) and the kinematic one both give r' = beta' = 0,
        # v' = a and the straight pose.
        straight = x[2] == 0.0 and u[0] == 0.0 and x[5] == 0.0 and x[6] == 0.0
        assert abs(x[3]) >= switch or straight, (d.name, k, x)
        x = rk4(lambda s, u=u: [float(v) for v in vehicle_dynamics_st(list(s), u, p)], x, DT_S)
        commands.append(command)
        states.append(x)
    return commands, states


def derivative_samples() -> list[dict]:
    """States over the drift model's domain and the package's right-hand side there."""
    import random

    from vehiclemodels.vehicle_dynamics_std import vehicle_dynamics_std

    rng = random.Random(24)
    out = []
    for variant, overrides in DRIFT_VARIANTS.items():
        p = drift_parameters(overrides)
        lf, r_w = p.a, p.R_w
        v_min = 0.1  # the package's v_s / 2
        n = 0
        while n < 16:
            v = rng.uniform(1.0, 5.0)
            beta = rng.uniform(-0.7, 0.7)
            r = rng.uniform(-5.0, 5.0)
            delta = rng.uniform(-0.41, 0.41)
            vx = v * math.cos(beta)
            u_f = vx * math.cos(delta) + (v * math.sin(beta) + lf * r) * math.sin(delta)
            if min(u_f, vx) < 2.0 * v_min:
                continue  # outside the package's domain (an axle near standstill or backwards)
            # Wheels from locked to spinning three times faster than rolling.
            wf = max(0.0, u_f / r_w * rng.choice([0.0, rng.uniform(0.5, 1.5), 3.0]))
            wr = max(0.0, vx / r_w * rng.choice([0.0, rng.uniform(0.5, 1.5), 3.0]))
            sv = rng.uniform(-3.2, 3.2)
            a = rng.choice([rng.uniform(-9.5, 7.5), 0.0, -9.5, 7.5])
            if a > 0.0 and max(wf, wr) * r_w >= SERVO["max_speed_mps"]:
                continue  # the simulator cuts the drive of a wheel spinning past the top speed
            x = [rng.uniform(-50, 50), rng.uniform(-50, 50), delta, v, rng.uniform(-4, 4), r, beta]
            x += [wf, wr]
            f = [float(y) for y in vehicle_dynamics_std(list(x), [sv, a], p)]
            out.append({"variant": variant, "state": x, "input": [sv, a], "derivative": f})
            n += 1
    return out


def _row(values) -> str:
    return "[" + ", ".join(repr(float(v)) for v in values) + "]"


def render() -> str:
    """The golden file's text."""
    from importlib.metadata import version

    lines = [
        "# Generated by tests/vehicle_env_reference.py from commonroad-vehicle-models "
        f"{version('commonroad-vehicle-models')}: vehicle_dynamics_std and vehicle_dynamics_st "
        "driven through the simulator's servos.",
        "# states: [x, y, steer, speed, yaw, yaw_rate, slip(, wheel_front, wheel_rear)] after "
        "each step (center of gravity).",
        f"dt_s = {DT_S!r}",
        f"drift_substeps = {DRIFT_SUBSTEPS}",
        "",
    ]
    for name, overrides in DRIFT_VARIANTS.items():
        lines.append("[[drift_variant]]")
        lines.append(f'name = "{name}"')
        pairs = ", ".join(f"{k} = {v!r}" for k, v in overrides.items())
        lines.append("overrides = {" + pairs + "}")
        lines.append("")
    for s in derivative_samples():
        lines.append("[[drift_derivative]]")
        lines.append(f'variant = "{s["variant"]}"')
        lines.append(f"state = {_row(s['state'])}")
        lines.append(f"input = {_row(s['input'])}")
        lines.append(f"derivative = {_row(s['derivative'])}")
        lines.append("")
    for table, drives, run in (
        ("drift", DRIFT_DRIVES, drift_drive),
        ("single_track", SINGLE_TRACK_DRIVES, single_track_drive),
    ):
        for d in drives:
            commands, states = run(d)
            lines.append(f"[[{table}]]")
            lines.append(f'name = "{d.name}"')
            if table == "single_track":
                lines.append(f"stiffness_per_rad = {d.stiffness_per_rad!r}")
            lines.append(f"initial = {_row(d.initial)}")
            lines.append("commands = [")
            lines.extend(f"  {_row(c)}," for c in commands)
            lines.append("]")
            lines.append("states = [")
            lines.extend(f"  {_row(s)}," for s in states)
            lines.append("]")
            lines.append("")
    return "\n".join(lines)


if __name__ == "__main__":
    GOLDEN.parent.mkdir(parents=True, exist_ok=True)
    GOLDEN.write_text(render())
    print(f"wrote {GOLDEN}")
