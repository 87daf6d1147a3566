"""Reference trajectories of both vehicle models, from `commonroad-vehicle-models`.

Single-track: integrates the reference's `vehicle_dynamics_st` (CommonRoad's single-track
model, the one `racesim`'s `single_track` vehicle implements) with classic RK4 at the
simulator's physics step, the input held over each step, from fixed initial states under fixed
input sequences.

Kinematic: the simulator's kinematic car turns its commands into a steering angle and an
acceleration per step (the servo laws documented on `VehicleParams`, restated in
`kinematic_servo` below) and holds both over the step; the reference integrates its
`vehicle_dynamics_ks` (rear-axle kinematic bicycle) with RK4 from the same steering angle,
held (zero steering velocity), and the same acceleration.

Both go to `crates/racesim/tests/data/vehicle_reference.toml`. The Rust test
`crates/racesim/tests/vehicle.rs` compares the simulator's models to that file on every run;
`tests/test_vehicle_reference.py` checks that the file is still what the installed
reference produces.

Parameters: the F1TENTH set (f1tenth_gym's), with two differences the reference imposes. Its
`vehicle_dynamics_st` derives one cornering stiffness for both axles from its tire
parameters (`C_S = -p_ky1 / p_dy1`), so each scenario uses equal front and rear stiffness;
and it switches to the kinematic model below 0.1 m/s (the simulator's switch speed is a
parameter, set to 0.1 here).

Regenerate: `.venv/bin/python tests/vehicle_reference.py`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

DT_S = 0.01
STEPS = 200  # 2 s
GOLDEN = (
    Path(__file__).resolve().parent.parent
    / "crates"
    / "racesim"
    / "tests"
    / "data"
    / "vehicle_reference.toml"
)
REFERENCE_SWITCH_MPS = 0.1  # hard-coded in vehicle_dynamics_st
# The simulator's steering box: 24 degrees as an f32 (VehicleParams::max_steer_rad).
MAX_STEER_RAD = 0.4188790321350098


@dataclass(frozen=True)
class Scenario:
    """One reference run: initial state, input sequence and the parameters that differ."""

    name: str
    initial: tuple[float, float, float, float, float, float, float]  # x y delta v psi r beta
    inputs: Callable[[int], tuple[float, float]]  # step -> (steering velocity, acceleration)
    cornering_stiffness_per_rad: float


F1TENTH = {
    "friction": 1.0489,
    "cg_to_front_m": 0.15875,
    "cg_to_rear_m": 0.17145,
    "cg_height_m": 0.074,
    "mass_kg": 3.74,
    "yaw_inertia_kgm2": 0.04712,
    "accel_limit_mps2": 9.51,
    "switch_speed_mps": 7.319,
    "kinematic_below_mps": REFERENCE_SWITCH_MPS,
    "max_steer_rad": MAX_STEER_RAD,
    "max_steer_rate_radps": 3.2,
    "min_speed_mps": 0.0,
    "max_speed_mps": 5.0,
}


def _slalom(k: int) -> tuple[float, float]:
    omega = 2.0 * math.pi * 1.0  # one full left-right cycle per second
    return (0.25 * omega * math.cos(omega * k * DT_S), 0.5)


SCENARIOS = [
    # From standstill through the low-speed switch, then at constant speed.
    Scenario(
        "straight_acceleration",
        (0.0, 0.0, 0.0, 0.0, 0.3, 0.0, 0.0),
        lambda k: (0.0, 3.0 if k < 150 else 0.0),
        4.718,
    ),
    # Steer in at 1 rad/s to 0.25 rad, then hold: settles into a steady circle.
    Scenario(
        "constant_steer",
        (1.0, -2.0, 0.0, 3.0, 0.0, 0.0, 0.0),
        lambda k: (1.0 if k < 25 else 0.0, 0.0),
        4.718,
    ),
    # Full steering rate into the stop at 5 m/s: slip angles far past the tires' linear range.
    Scenario(
        "step_steer_5mps",
        (0.0, 0.0, 0.0, 5.0, -1.0, 0.0, 0.0),
        lambda k: (3.2, 0.0),
        5.4562,
    ),
    # Sinusoidal steering (0.25 rad, 1 Hz) while speeding up from 4 m/s.
    Scenario("slalom", (0.0, 0.0, 0.0, 4.0, 0.0, 0.0, 0.0), _slalom, 5.4562),
    # Braking at 4 m/s^2 from 3 m/s to a standstill, through the switch, then held.
    Scenario(
        "braking_to_standstill",
        (2.0, 1.0, 0.0, 3.0, 2.5, 0.0, 0.0),
        lambda k: (0.0, -4.0),
        4.718,
    ),
]


def reference_parameters(scenario: Scenario):  # -> vehiclemodels VehicleParameters
    """The reference's parameter object for `scenario`."""
    from vehiclemodels.vehicle_parameters import VehicleParameters

    p = VehicleParameters()
    p.a, p.b = F1TENTH["cg_to_front_m"], F1TENTH["cg_to_rear_m"]
    p.h_s, p.m, p.I_z = F1TENTH["cg_height_m"], F1TENTH["mass_kg"], F1TENTH["yaw_inertia_kgm2"]
    p.tire.p_dy1 = F1TENTH["friction"]
    p.tire.p_ky1 = -scenario.cornering_stiffness_per_rad * F1TENTH["friction"]
    p.steering.min, p.steering.max = -MAX_STEER_RAD, MAX_STEER_RAD
    p.steering.v_min = -F1TENTH["max_steer_rate_radps"]
    p.steering.v_max = F1TENTH["max_steer_rate_radps"]
    p.longitudinal.v_min = F1TENTH["min_speed_mps"]
    p.longitudinal.v_max = F1TENTH["max_speed_mps"]
    p.longitudinal.v_switch = F1TENTH["switch_speed_mps"]
    p.longitudinal.a_max = F1TENTH["accel_limit_mps2"]
    return p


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


def trajectory(scenario: Scenario) -> tuple[list[tuple[float, float]], list[list[float]]]:
    """The inputs and the reference's states after each of the `STEPS` steps."""
    from vehiclemodels.vehicle_dynamics_st import vehicle_dynamics_st

    p = reference_parameters(scenario)
    x = [float(v) for v in scenario.initial]
    inputs, states = [], []
    for k in range(STEPS):
        u = scenario.inputs(k)
        x = rk4(lambda s, u=u: [float(v) for v in vehicle_dynamics_st(s, list(u), p)], x, DT_S)
        inputs.append(u)
        states.append(x)
    return inputs, states


# The kinematic car's servo constants as the simulator stores them (f32, VehicleParams).
KINEMATIC = {
    "wheelbase_m": 0.33,
    "max_speed_mps": 5.0,
    "max_accel_mps2": 7.5,
    "max_decel_mps2": 9.5,
    "speed_time_constant_s": 0.25,
    "max_steer_rad": math.radians(24.0),
    "max_steer_rate_radps": 3.2,
}


def _f32(x: float) -> float:
    """`x` rounded to the nearest f32, as the simulator stores its parameters."""
    import numpy as np

    return float(np.float32(x))


def kinematic_servo(
    steer: float, speed: float, command: tuple[float, float]
) -> tuple[float, float]:
    """The kinematic car's new steering angle and its acceleration over one step.

    VehicleParams' servo laws: the steering moves toward `steer_cmd * max_steer_rad` by at
    most `max_steer_rate_radps * dt`; the speed accelerates toward `motor * max_speed_mps` at
    `(target - v) / speed_time_constant_s`, clipped to `[-max_decel, max_accel]`, never past
    the target within a step, kept in `[0, max_speed]` (no drag by default).
    """
    k = {key: _f32(v) for key, v in KINEMATIC.items()}
    motor, steer_cmd = (_f32(c) for c in command)
    target = steer_cmd * k["max_steer_rad"]
    reach = k["max_steer_rate_radps"] * DT_S
    new_steer = steer + min(max(target - steer, -reach), reach)
    v_target = motor * k["max_speed_mps"]
    accel = min(
        max((v_target - speed) / k["speed_time_constant_s"], -k["max_decel_mps2"]),
        k["max_accel_mps2"],
    )
    v1 = speed + accel * DT_S
    if (speed - v_target) * (v1 - v_target) < 0.0:
        v1 = v_target
    v1 = min(max(v1, 0.0), k["max_speed_mps"])
    return new_steer, (v1 - speed) / DT_S


@dataclass(frozen=True)
class KinematicScenario:
    """One kinematic run: initial rear-axle state and the normalized commands per step."""

    name: str
    initial: tuple[float, float, float, float, float]  # x y delta v psi (rear axle)
    commands: Callable[[int], tuple[float, float]]  # step -> (motor, steer), f32-exact


KINEMATIC_SCENARIOS = [
    # From rest: speed up to 4 m/s and turn in and out (steering at its rate limit).
    KinematicScenario(
        "kinematic_accelerate_and_turn",
        (0.0, 0.0, 0.0, 0.0, 0.0),
        lambda k: (0.8, 0.75 if 40 <= k < 140 else -0.25),
    ),
    # A 1 Hz slalom of the steering command at 3 m/s, then braking to the idle speed.
    KinematicScenario(
        "kinematic_slalom_and_brake",
        (1.0, 2.0, 0.0, 3.0, -2.0),
        lambda k: (0.6 if k < 120 else 0.005, [0.5, 0.25, -0.5, -1.0][(k // 25) % 4]),
    ),
]


def kinematic_trajectory(
    scenario: KinematicScenario,
) -> tuple[list[tuple[float, float]], list[list[float]]]:
    """The commands and the reference's rear-axle states `[x, y, steer, v, yaw]` per step."""
    from vehiclemodels.vehicle_dynamics_ks import vehicle_dynamics_ks
    from vehiclemodels.vehicle_parameters import VehicleParameters

    p = VehicleParameters()
    # Only the wheelbase a + b matters to vehicle_dynamics_ks; its constraints are opened
    # wide, since the servo above already applies the kinematic car's limits.
    p.a, p.b = _f32(KINEMATIC["wheelbase_m"]) / 2.0, _f32(KINEMATIC["wheelbase_m"]) / 2.0
    p.steering.min, p.steering.max, p.steering.v_min, p.steering.v_max = -1.5, 1.5, -1e9, 1e9
    p.longitudinal.v_min, p.longitudinal.v_max = -1e9, 1e9
    p.longitudinal.v_switch, p.longitudinal.a_max = 1e9, 1e9
    x = [float(v) for v in scenario.initial]
    commands, states = [], []
    for k in range(STEPS):
        command = scenario.commands(k)
        steer, accel = kinematic_servo(x[2], x[3], command)
        x = [x[0], x[1], steer, x[3], x[4]]
        u = [0.0, accel]
        x = rk4(lambda s, u=u: [float(v) for v in vehicle_dynamics_ks(s, u, p)], x, DT_S)
        commands.append(command)
        states.append(x)
    return commands, states


def _row(values) -> str:
    return "[" + ", ".join(repr(float(v)) for v in values) + "]"


def render() -> str:
    """The golden file's text."""
    from importlib.metadata import version

    lines = [
        "# Generated by tests/vehicle_reference.py from commonroad-vehicle-models "
        f"{version('commonroad-vehicle-models')}: vehicle_dynamics_st and "
        "vehicle_dynamics_ks integrated with RK4.",
        "# states: [x, y, steer, speed, yaw, yaw_rate, slip] after each step (center of gravity).",
        f"dt_s = {DT_S!r}",
        "",
    ]
    for sc in SCENARIOS:
        inputs, states = trajectory(sc)
        lines.append("[[scenario]]")
        lines.append(f'name = "{sc.name}"')
        for key, value in F1TENTH.items():
            lines.append(f"{key} = {float(value)!r}")
        lines.append(f"cornering_stiffness_per_rad = {sc.cornering_stiffness_per_rad!r}")
        lines.append(f"initial = {_row(sc.initial)}")
        lines.append("inputs = [")
        lines.extend(f"  {_row(u)}," for u in inputs)
        lines.append("]")
        lines.append("states = [")
        lines.extend(f"  {_row(s)}," for s in states)
        lines.append("]")
        lines.append("")
    lines.append("# kinematic states: [x, y, steer, speed, yaw] after each step (rear axle).")
    for sc in KINEMATIC_SCENARIOS:
        commands, states = kinematic_trajectory(sc)
        lines.append("[[kinematic]]")
        lines.append(f'name = "{sc.name}"')
        lines.append(f"initial = {_row(sc.initial)}")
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
