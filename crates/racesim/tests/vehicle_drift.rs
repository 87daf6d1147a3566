//! The single-track drift model (and the single-track model) driven through the environment
//! against `commonroad-vehicle-models` (`tests/vehicle_env_reference.py` writes
//! `tests/data/vehicle_env_reference.toml`), and its physics against independent references:
//! the friction limit, the linear bicycle at small slip, mirror symmetry, standstill, the
//! exact Jacobian, parameter bounds.

mod common;

use std::sync::Arc;

use racesim::config::{SingleTrackParams, VehicleParams, DT_S, GRAVITY_MPS2};
use racesim::env::{Env, EnvConfig, Sensors, World};
use racesim::scenario::{ScenarioConfig, ScenarioKind, StartMode};
use racesim::vehicle::single_track::{self, Limits};
use racesim::vehicle::single_track_drift::{
    self as drift, derivative, state_bound, DriftState, SingleTrackDriftParams,
};
use racesim::vehicle::{wrap_angle, CarState, Control, VehicleModel};

fn reference() -> toml::Table {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/vehicle_env_reference.toml"
    ))
    .expect("golden file");
    text.parse().expect("valid TOML")
}

fn f64s(v: &toml::Value) -> Vec<f64> {
    v.as_array()
        .expect("an array")
        .iter()
        .map(|x| x.as_float().expect("a float"))
        .collect()
}

fn variant(doc: &toml::Table, name: &str) -> SingleTrackDriftParams {
    let mut p = SingleTrackDriftParams::default();
    let v = doc["drift_variant"]
        .as_array()
        .unwrap()
        .iter()
        .find(|v| v["name"].as_str() == Some(name))
        .unwrap_or_else(|| panic!("variant {name}"));
    for (k, x) in v["overrides"].as_table().unwrap() {
        p.set(k, x.as_float().unwrap()).unwrap();
    }
    p.validate().unwrap();
    p
}

// ------------------------------------------------------------- the package, exactly

/// Largest relative difference allowed between the model's right-hand side and the package's
/// (rounding only: the same formulas, evaluated in a different order in places).
const DERIVATIVE_TOL: f64 = 1e-9;

#[test]
fn drift_derivative_is_commonroads_over_its_domain() {
    let doc = reference();
    let lim = Limits::of(&VehicleParams::default());
    let samples = doc["drift_derivative"].as_array().unwrap();
    assert_eq!(samples.len(), 64);
    let mut worst = 0.0f64;
    for (k, s) in samples.iter().enumerate() {
        let p = variant(&doc, s["variant"].as_str().unwrap());
        let x = f64s(&s["state"]);
        let u = f64s(&s["input"]);
        let want = f64s(&s["derivative"]);
        let state = DriftState::from_array(std::array::from_fn(|i| x[i]));
        let got = derivative(&state, u[0], u[1], &p, &lim).to_array();
        for i in 0..9 {
            let e = (got[i] - want[i]).abs() / want[i].abs().max(1.0);
            assert!(
                e < DERIVATIVE_TOL,
                "sample {k} component {i}: {} vs {} (state {x:?}, input {u:?})",
                got[i],
                want[i]
            );
            worst = worst.max(e);
        }
    }
    eprintln!("largest relative difference {worst:.1e}");
}

/// A ring of radius 60 m, 25 m to each side: the reference drives never reach a wall.
fn open_world(model: VehicleModel) -> World {
    let mut scenario = ScenarioConfig::preset(ScenarioKind::Single);
    scenario.start = StartMode::Grid;
    let cfg = EnvConfig {
        scenario,
        vehicle_model: model,
        sensors: Sensors {
            lidar: false,
            camera: false,
            occupancy: false,
        },
        max_episode_steps: 100_000,
        ..Default::default()
    };
    World::new(Arc::new(common::ring(60.0, 25.0, 720)), cfg).unwrap()
}

/// The errors `[position, steer, speed, yaw, yaw rate, slip, wheels]` of `got` against `want`
/// (center-of-gravity states in CommonRoad's order).
fn errors(got: &[f64], want: &[f64]) -> Vec<f64> {
    let mut e = vec![
        (got[0] - want[0]).hypot(got[1] - want[1]),
        (got[2] - want[2]).abs(),
        (got[3] - want[3]).abs(),
        wrap_angle(got[4] - want[4]).abs(),
        (got[5] - want[5]).abs(),
        wrap_angle(got[6] - want[6]).abs(),
    ];
    if want.len() == 9 {
        e.push((got[7] - want[7]).abs().max((got[8] - want[8]).abs()));
    }
    e
}

/// Drives `world`'s env from the reference's initial state with its commands (the env's public
/// step, its servos included) and returns the ego's center-of-gravity state after each step.
fn drive(
    world: &World,
    initial: &[f64],
    commands: &[toml::Value],
    cg: impl Fn(&CarState) -> Vec<f64>,
    lr: f64,
) -> Vec<Vec<f64>> {
    let mut env = Env::new(world, 0, 0).unwrap();
    let (s, c) = initial[4].sin_cos();
    let start = CarState {
        x: initial[0] - lr * c,
        y: initial[1] - lr * s,
        yaw: initial[4],
        speed: initial[3],
        steer: initial[2],
        yaw_rate: initial[5],
        slip: initial[6],
        wheel_speed_front_radps: initial.get(7).copied().unwrap_or(0.0),
        wheel_speed_rear_radps: initial.get(8).copied().unwrap_or(0.0),
    };
    env.reset(world, Some(&[start])).unwrap();
    commands
        .iter()
        .map(|cmd| {
            let c = f64s(cmd);
            let out = env
                .step(
                    world,
                    Control {
                        motor: c[0] as f32,
                        steer: c[1] as f32,
                    },
                )
                .expect("a finite state inside its bounds");
            assert!(
                !out.terminated && !out.truncated,
                "the drive stays on the ring"
            );
            cg(&env.cars()[0])
        })
        .collect()
}

/// Largest errors `[position m, steer rad, speed m/s, yaw rad, yaw rate rad/s, slip rad, wheel
/// rad/s]` allowed against the package's drift trajectories (integrated with RK4 at 0.16 ms):
/// ROS2's error at 0.01 s (measured with the same model integrated at 0.16 ms: at most 3 mm,
/// 0.05 rad/s of yaw rate and 2.5 rad/s of wheel spin over these drives) plus the model's
/// documented low-speed differences from the package, which act only below its `v_min` (0.1
/// m/s) at the start from rest and at the stop (a few millimeters).
const DRIFT_TOL: [f64; 7] = [0.01, 1e-9, 0.01, 0.005, 0.1, 0.005, 5.0];

#[test]
fn drift_env_matches_commonroad_drives() {
    let doc = reference();
    let p = SingleTrackDriftParams::default();
    let world = open_world(VehicleModel::SingleTrackDrift(p.clone()));
    let drives = doc["drift"].as_array().unwrap();
    assert_eq!(drives.len(), 6);
    let mut failures = Vec::new();
    for d in drives {
        let name = d["name"].as_str().unwrap();
        let states = d["states"].as_array().unwrap();
        let got = drive(
            &world,
            &f64s(&d["initial"]),
            d["commands"].as_array().unwrap(),
            |c| drift::state_of(c, &p).to_array().to_vec(),
            p.cg_to_rear_m,
        );
        let mut worst = [0.0f64; 7];
        let mut first_failure = None;
        for (k, (g, w)) in got.iter().zip(states).enumerate() {
            let e = errors(g, &f64s(w));
            for i in 0..7 {
                if e[i] > DRIFT_TOL[i] && first_failure.is_none() {
                    first_failure = Some(format!(
                        "{name} step {k}: errors {e:?}\nours {g:?}\npackage {w:?}"
                    ));
                }
                worst[i] = worst[i].max(e[i]);
            }
        }
        let worst: Vec<String> = worst.iter().map(|x| format!("{x:.1e}")).collect();
        eprintln!("drift {name}: largest errors {}", worst.join(" "));
        failures.extend(first_failure);
    }
    assert!(failures.is_empty(), "over {DRIFT_TOL:?}: {failures:#?}");
}

/// Largest error against the package's single-track trajectories: both integrate the same
/// equations with RK4 at 0.01 s, so only rounding differs.
const SINGLE_TRACK_TOL: f64 = 1e-9;

#[test]
fn single_track_env_matches_commonroad_drives_with_f1tenth_gym_parameters() {
    let doc = reference();
    let drives = doc["single_track"].as_array().unwrap();
    assert_eq!(drives.len(), 6);
    for d in drives {
        let name = d["name"].as_str().unwrap();
        let cs = d["stiffness_per_rad"].as_float().unwrap();
        // f1tenth_gym v1.0.0's set (the shipped default, its 0.5 m/s switch included) with
        // both axles at one stiffness, as the package requires.
        let p = SingleTrackParams {
            cornering_stiffness_front_per_rad: cs,
            cornering_stiffness_rear_per_rad: cs,
            ..Default::default()
        };
        assert_eq!(p.kinematic_below_mps, 0.5);
        let world = open_world(VehicleModel::SingleTrack(p.clone()));
        let got = drive(
            &world,
            &f64s(&d["initial"]),
            d["commands"].as_array().unwrap(),
            |c| {
                let s = single_track::state_of(c, &p);
                vec![s.x, s.y, s.steer, s.speed, s.yaw, s.yaw_rate, s.slip]
            },
            p.cg_to_rear_m,
        );
        let mut worst = 0.0f64;
        for (k, (g, w)) in got.iter().zip(d["states"].as_array().unwrap()).enumerate() {
            let e = errors(g, &f64s(w));
            let m = e.iter().cloned().fold(0.0, f64::max);
            assert!(m < SINGLE_TRACK_TOL, "{name} step {k}: errors {e:?}");
            worst = worst.max(m);
        }
        eprintln!("single_track {name}: largest error {worst:.1e}");
    }
}

// ------------------------------------------------------------------------------ physics

/// The ego's center-of-gravity velocity, m/s (world frame).
fn velocity(c: &CarState) -> (f64, f64) {
    let h = c.yaw + c.slip;
    (c.speed * h.cos(), c.speed * h.sin())
}

/// `(longitudinal, lateral)` accelerations, m/s^2, in the car's frame at `b`, of the change
/// of center-of-gravity velocity from `a` to `b` over one physics step.
fn accel(a: &CarState, b: &CarState) -> (f64, f64) {
    let ((ax, ay), (bx, by)) = (velocity(a), velocity(b));
    let (gx, gy) = ((bx - ax) / DT_S, (by - ay) / DT_S);
    let (s, c) = b.yaw.sin_cos();
    (gx * c + gy * s, -gx * s + gy * c)
}

/// A car at `(0, 0)` heading +x at `speed`, its wheels rolling.
fn rolling(speed: f64, p: &SingleTrackDriftParams) -> CarState {
    CarState {
        speed,
        wheel_speed_front_radps: speed / p.wheel_radius_m,
        wheel_speed_rear_radps: speed / p.wheel_radius_m,
        ..CarState::at(0.0, 0.0, 0.0)
    }
}

/// Runs `steps` physics steps of the drift model from `car` under `control(k)` (the model's
/// public step with the servos: [`CarState::advance`]), returning every state.
fn run(
    p: &SingleTrackDriftParams,
    mut car: CarState,
    steps: usize,
    control: impl Fn(usize) -> Control,
) -> Vec<CarState> {
    let model = VehicleModel::SingleTrackDrift(p.clone());
    let vehicle = VehicleParams::default();
    let mut out = vec![car];
    for k in 0..steps {
        car.advance(&model, control(k), &vehicle, DT_S);
        out.push(car);
    }
    out
}

#[test]
fn full_lock_at_5_mps_stays_within_the_friction_limit_and_slides() {
    let p = SingleTrackDriftParams::default();
    let mu_g = p.tire.p_dy1 * GRAVITY_MPS2;
    let full_lock = |_| Control {
        motor: 1.0,
        steer: 1.0,
    };
    let states = run(&p, rolling(5.0, &p), 200, full_lock);
    let lateral: Vec<f64> = states.windows(2).map(|w| accel(&w[0], &w[1]).1).collect();
    let peak = lateral.iter().cloned().fold(0.0, f64::max);
    eprintln!(
        "full lock at 5 m/s: peak lateral {peak:.2} m/s^2 = {:.3} mu g; end speed {:.2} m/s, \
         slip {:.2} rad, yaw rate {:.2} rad/s",
        peak / mu_g,
        states[200].speed,
        states[200].slip,
        states[200].yaw_rate
    );
    assert!(peak <= 1.1 * mu_g, "peak lateral {peak} over 1.1 mu g");
    // The kinematic car would turn on its 0.74 m circle at 5 m/s, 33.7 m/s^2; this one cannot
    // hold the turn: its front tires slide past their peak (about 0.15 rad of slip), the path is
    // far wider than the steering's, and the car scrubs speed.
    let vehicle = VehicleParams::default();
    let kinematic_ay = 25.0 * (vehicle.max_steer_rad as f64).tan() / p.wheelbase_m();
    assert!(peak < 0.35 * kinematic_ay, "{peak} vs {kinematic_ay}");
    let end = &states[200];
    let front_slip = {
        let s = drift::state_of(end, &p);
        let (vx, vy) = (
            s.speed * s.slip.cos(),
            s.speed * s.slip.sin() + s.yaw_rate * p.cg_to_front_m,
        );
        vy.atan2(vx) - s.steer
    };
    assert!(
        front_slip.abs() > 0.2,
        "the front tires slide: {front_slip}"
    );
    let radius = end.speed / end.yaw_rate.abs();
    let kinematic_radius = p.wheelbase_m() / (vehicle.max_steer_rad as f64).tan();
    eprintln!("front slip {front_slip:.3} rad, radius {radius:.2} m vs {kinematic_radius:.2} m");
    assert!(
        radius > 2.5 * kinematic_radius,
        "the car runs wide: radius {radius} vs the steering's {kinematic_radius}"
    );
}

#[test]
fn aggressive_driving_stays_inside_the_friction_circle() {
    let p = SingleTrackDriftParams::default();
    // The tires' peaks: lateral mu_y g and (the larger) longitudinal mu_x g. PAC2002's combined
    // slip is not an exact friction circle (its shifts and slip-induced side force add a few
    // percent), hence "about".
    let (lateral_limit, limit) = (p.tire.p_dy1 * GRAVITY_MPS2, p.tire.p_dx1 * GRAVITY_MPS2);
    let mut rng = racesim::rng::Rng::new(5, 0);
    let commands: Vec<Control> = (0..40)
        .map(|_| Control {
            motor: rng.range(0.005, 1.0) as f32,
            steer: rng.range(-1.0, 1.0) as f32,
        })
        .collect();
    let states = run(&p, rolling(4.0, &p), 2000, |k| commands[k / 50]);
    let (mut peak, mut peak_lateral) = (0.0f64, 0.0f64);
    for w in states.windows(2) {
        let (ax, ay) = accel(&w[0], &w[1]);
        peak = peak.max(ax.hypot(ay));
        peak_lateral = peak_lateral.max(ay.abs());
        assert!(w[1].speed.is_finite() && w[1].yaw_rate.is_finite());
    }
    eprintln!(
        "random driving: peak acceleration {peak:.2} m/s^2 (mu_x g {limit:.2}), peak lateral \
         {peak_lateral:.2} (mu_y g {lateral_limit:.2})"
    );
    assert!(peak <= 1.1 * limit, "{peak} over {limit}");
    assert!(
        peak_lateral <= 1.1 * lateral_limit,
        "{peak_lateral} over {lateral_limit}"
    );
}

/// The tire with the terms that make it asymmetric or give it force at zero slip removed
/// (horizontal and vertical shifts, the slip-induced side force, the shift of the combined-slip
/// slope): a tire whose small-slip behaviour is its cornering stiffness alone.
fn symmetric() -> SingleTrackDriftParams {
    let mut p = SingleTrackDriftParams::default();
    let t = &mut p.tire;
    (t.p_hx1, t.p_vx1, t.r_hx1, t.r_hy1, t.r_by3, t.r_vy1) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    p
}

#[test]
fn small_slip_steady_turn_is_the_linear_bicycle_with_the_tires_cornering_stiffness() {
    let p = symmetric();
    let lim = Limits::of(&VehicleParams::default());
    let bound = drift::state_bound(&VehicleParams::default(), &p);
    let g = GRAVITY_MPS2;
    let (lf, lr, m) = (p.cg_to_front_m, p.cg_to_rear_m, p.mass_kg);
    let l = lf + lr;
    for (v, delta) in [(2.0, 0.004), (3.5, 0.003), (5.0, -0.002)] {
        let mut s = DriftState {
            steer: delta,
            speed: v,
            wheel_front: v / p.wheel_radius_m,
            wheel_rear: v / p.wheel_radius_m,
            ..Default::default()
        };
        let hold = single_track::Input::default();
        for _ in 0..300 {
            s = drift::step_state(&s, hold, &p, &lim, &bound, DT_S);
        }
        // Linear bicycle: F_y = C_a alpha with C_a = -p_ky1 F_z per axle (static loads).
        let caf = -p.tire.p_ky1 * m * g * lr / l;
        let car = -p.tire.p_ky1 * m * g * lf / l;
        let (a11, a12, b1) = (
            -(caf + car),
            (-caf * lf + car * lr) / v - m * v,
            -caf * delta,
        );
        let (a21, a22, b2) = (
            -(lf * caf - lr * car),
            -(lf * lf * caf + lr * lr * car) / v,
            -lf * caf * delta,
        );
        let det = a11 * a22 - a12 * a21;
        let (beta, r) = ((b1 * a22 - a12 * b2) / det, (a11 * b2 - b1 * a21) / det);
        assert!(
            (s.yaw_rate / r - 1.0).abs() < 2e-3 && (s.slip - beta).abs() < 2e-3 * beta.abs() + 1e-7,
            "v {v} delta {delta}: yaw rate {} vs {r}, slip {} vs {beta}",
            s.yaw_rate,
            s.slip
        );
        assert!(
            (s.speed - v).abs() < 1e-3 * v,
            "the speed holds: {}",
            s.speed
        );
    }
}

#[test]
fn mirrored_steering_mirrors_the_motion() {
    let p = symmetric();
    let command = |k: usize, sign: f32| Control {
        motor: if k < 150 { 0.9 } else { 0.3 },
        steer: sign * [0.3, 1.0, -0.6, 0.8][(k / 60) % 4],
    };
    let left = run(&p, rolling(3.0, &p), 400, |k| command(k, 1.0));
    let right = run(&p, rolling(3.0, &p), 400, |k| command(k, -1.0));
    for (k, (a, b)) in left.iter().zip(&right).enumerate() {
        let pairs = [
            (a.x, b.x),
            (a.y, -b.y),
            (a.yaw, -b.yaw),
            (a.speed, b.speed),
            (a.steer, -b.steer),
            (a.yaw_rate, -b.yaw_rate),
            (a.slip, -b.slip),
            (a.wheel_speed_front_radps, b.wheel_speed_front_radps),
            (a.wheel_speed_rear_radps, b.wheel_speed_rear_radps),
        ];
        for (i, (x, y)) in pairs.into_iter().enumerate() {
            assert!(
                (x - y).abs() <= 1e-9 * x.abs().max(1.0),
                "step {k} field {i}: {x} vs {y}"
            );
        }
    }
    assert!(left[400].y.abs() > 1.0, "the drive turns: {:?}", left[400]);
}

#[test]
fn starts_from_rest_stops_and_sits_still_without_creep_or_oscillation() {
    let p = SingleTrackDriftParams::default();
    // Accelerate from rest turning (through the low-speed blend), brake to a stop (the model's
    // own command 0: the servo's target 0 m/s), then sit for 5 s.
    let control = |k: usize| Control {
        motor: if k < 150 { 0.7 } else { 0.0 },
        steer: 0.5,
    };
    let states = run(&p, CarState::at(0.0, 0.0, 0.0), 1000, control);
    for (k, c) in states.iter().enumerate() {
        let f = [c.x, c.y, c.yaw, c.speed, c.steer, c.yaw_rate, c.slip];
        assert!(f.iter().all(|x| x.is_finite()), "step {k}: {c:?}");
        assert!(
            c.speed >= 0.0 && c.wheel_speed_front_radps >= 0.0 && c.wheel_speed_rear_radps >= 0.0
        );
    }
    assert!(states[150].speed > 3.0, "it drives: {:?}", states[150]);
    // The servo's target is 0: the speed falls monotonically (no oscillation through the blend)
    // and the car comes to rest.
    for w in states[151..].windows(2) {
        assert!(w[1].speed <= w[0].speed + 1e-12, "{:?} -> {:?}", w[0], w[1]);
    }
    let still = &states[500];
    assert!(still.speed < 1e-6, "{still:?}");
    // Then it sits: over the last 5 s it moves less than a tenth of a millimeter, with no yaw
    // rate, slip or spin left.
    let last = &states[1000];
    assert!(
        (last.x - still.x).hypot(last.y - still.y) < 1e-4,
        "{still:?} -> {last:?}"
    );
    assert!(
        last.yaw_rate.abs() < 1e-9 && last.slip.abs() < 0.25,
        "{last:?}"
    );
    assert!(last.wheel_speed_front_radps < 1e-6 && last.wheel_speed_rear_radps < 1e-6);
}

#[test]
fn the_idle_command_creeps_at_the_idle_speed_without_oscillation() {
    // Through the environment: the action box's smallest motor (0.005) asks for 0.025 m/s.
    let p = SingleTrackDriftParams::default();
    let world = open_world(VehicleModel::SingleTrackDrift(p));
    let mut env = Env::new(&world, 0, 0).unwrap();
    let idle = Control {
        motor: 0.0,
        steer: 0.0,
    };
    let mut speeds = Vec::new();
    for _ in 0..500 {
        env.step(&world, idle).unwrap();
        speeds.push(env.cars()[0].speed);
    }
    let idle_speed = 0.005 * 5.0;
    assert!(
        speeds.windows(2).all(|w| w[1] >= w[0] - 1e-12),
        "no overshoot and back"
    );
    assert!(
        (speeds[499] / idle_speed - 1.0).abs() < 2e-3,
        "{}",
        speeds[499]
    );
    let c = env.cars()[0];
    assert!(c.yaw_rate.abs() < 1e-6 && c.slip.abs() < 1e-6, "{c:?}");
}

#[test]
fn a_spin_stays_bounded_and_friction_only_takes_energy() {
    // Full lock and hard braking at 5 m/s: the rear locks, the car spins past 90 degrees of
    // slip (backwards over its tires) and slides to a stop. Braking, the kinetic energy
    // (translation, yaw and wheels) never grows, and the state stays within its bounds.
    let p = SingleTrackDriftParams::default();
    let vehicle = VehicleParams::default();
    let bound = state_bound(&vehicle, &p);
    let brake_at_lock = |k: usize| Control {
        motor: if k < 30 { 1.0 } else { 0.0 },
        steer: 1.0,
    };
    let states = run(&p, rolling(5.0, &p), 400, brake_at_lock);
    let energy = |c: &CarState| {
        0.5 * p.mass_kg * c.speed * c.speed
            + 0.5 * p.yaw_inertia_kgm2 * c.yaw_rate * c.yaw_rate
            + 0.5
                * p.wheel_inertia_kgm2
                * (c.wheel_speed_front_radps.powi(2) + c.wheel_speed_rear_radps.powi(2))
    };
    let max_slip = states.iter().map(|c| c.slip.abs()).fold(0.0, f64::max);
    eprintln!(
        "spin: largest slip {max_slip:.2} rad, largest yaw rate {:.2} rad/s, below 1 mm/s at \
         step {:?}",
        states.iter().map(|c| c.yaw_rate.abs()).fold(0.0, f64::max),
        states.iter().position(|c| c.speed < 1e-3)
    );
    assert!(
        max_slip > std::f64::consts::FRAC_PI_2,
        "it spins: {max_slip}"
    );
    for w in states[31..].windows(2) {
        assert!(
            energy(&w[1]) <= energy(&w[0]) * (1.0 + 1e-9) + 1e-9,
            "{:?} -> {:?}",
            w[0],
            w[1]
        );
    }
    for c in &states {
        assert!(c.speed <= bound.speed_mps && c.yaw_rate.abs() < 0.5 * bound.yaw_rate_radps);
    }
    assert!(states[400].speed < 1e-3, "it stops: {:?}", states[400]);
}

// ------------------------------------------------------------------------- integrator

#[test]
fn dual_jacobian_of_the_model_matches_central_differences() {
    use racesim::vehicle::dual::{Dual, Real};
    let lim = Limits::of(&VehicleParams::default());
    let p = SingleTrackDriftParams::default();
    let mut rng = racesim::rng::Rng::new(11, 0);
    let dirs = [3usize, 5, 6, 7, 8, 2];
    for case in 0..40 {
        // Inside the model's smooth pieces: moving, wheels off zero, within the blend or not.
        let v = rng.range(0.15, 5.0);
        let x: [f64; 9] = [
            rng.range(-5.0, 5.0),
            rng.range(-5.0, 5.0),
            rng.range(-0.4, 0.4),
            v,
            rng.range(-3.0, 3.0),
            rng.range(-4.0, 4.0),
            rng.range(-0.5, 0.5),
            v / p.wheel_radius_m * rng.range(0.3, 2.0),
            v / p.wheel_radius_m * rng.range(0.3, 2.0),
        ];
        let (sv, a) = (rng.range(-3.0, 3.0), rng.range(-9.0, 7.0));
        let seeded: [Dual<6>; 9] =
            std::array::from_fn(|i| match dirs.iter().position(|&k| k == i) {
                Some(k) => Dual::var(x[i], k),
                None => Dual::cst(x[i]),
            });
        let d = derivative(&DriftState::from_array(seeded), sv, a, &p, &lim).to_array();
        let f = |y: [f64; 9]| derivative(&DriftState::from_array(y), sv, a, &p, &lim).to_array();
        for (k, &j) in dirs.iter().enumerate() {
            let h = 1e-6 * x[j].abs().max(1.0);
            let (mut xp, mut xm) = (x, x);
            xp[j] += h;
            xm[j] -= h;
            let (fp, fm) = (f(xp), f(xm));
            for i in 0..9 {
                let fd = (fp[i] - fm[i]) / (2.0 * h);
                let tol = 1e-5 * fd.abs().max(1.0) + 1e-6 * f(x)[i].abs();
                assert!(
                    (d[i].d[k] - fd).abs() < tol,
                    "case {case}: d f[{i}] / d x[{j}] = {} vs {fd}",
                    d[i].d[k]
                );
            }
        }
    }
}

/// The model's own right-hand side integrated finely: RK4 at 64 substeps of 0.16 ms per
/// physics step, with the servo input of each step held, wheel spin and speed kept >= 0.
fn fine(
    s: &DriftState,
    u: single_track::Input,
    p: &SingleTrackDriftParams,
    lim: &Limits,
) -> DriftState {
    let sv = single_track::steering_constraint(s.steer, u.steer_rate_radps, lim);
    let f =
        |x: &[f64; 9]| derivative(&DriftState::from_array(*x), sv, u.accel_mps2, p, lim).to_array();
    let mut x = s.to_array();
    let h = DT_S / 64.0;
    for _ in 0..64 {
        let ax = |a: &[f64; 9], k: f64, b: &[f64; 9]| -> [f64; 9] {
            std::array::from_fn(|i| a[i] + k * b[i])
        };
        let k1 = f(&x);
        let k2 = f(&ax(&x, 0.5 * h, &k1));
        let k3 = f(&ax(&x, 0.5 * h, &k2));
        let k4 = f(&ax(&x, h, &k3));
        x = std::array::from_fn(|i| x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
        (x[3], x[7], x[8]) = (x[3].max(0.0), x[7].max(0.0), x[8].max(0.0));
        x[6] = wrap_angle(x[6]);
    }
    DriftState::from_array(x)
}

/// ROS2's error at 0.01 s on the reference drives: the same commands, servos and model, one
/// run stepped by the simulator, the other integrated finely (`fine`). This is the integrator's
/// share of `DRIFT_TOL`; the rest is the model's documented low-speed differences from the
/// package.
const INTEGRATOR_TOL: [f64; 7] = [0.01, 1e-12, 0.005, 0.005, 0.1, 0.005, 3.0];

#[test]
fn ros2_at_10_ms_follows_the_finely_integrated_model() {
    let doc = reference();
    let p = SingleTrackDriftParams::default();
    let vehicle = VehicleParams::default();
    let (lim, bound) = (Limits::of(&vehicle), state_bound(&vehicle, &p));
    for d in doc["drift"].as_array().unwrap() {
        let name = d["name"].as_str().unwrap();
        let x0 = f64s(&d["initial"]);
        let start = DriftState::from_array(std::array::from_fn(|i| x0[i]));
        let (mut a, mut b) = (start, start);
        let mut worst = [0.0f64; 7];
        for c in d["commands"].as_array().unwrap() {
            let c = f64s(c);
            let control = Control {
                motor: c[0] as f32,
                steer: c[1] as f32,
            };
            let input = |s: &DriftState| {
                single_track::servo_input(&drift::car_of(s, &p), control, &vehicle, DT_S)
            };
            a = drift::step_state(&a, input(&a), &p, &lim, &bound, DT_S);
            b = fine(&b, input(&b), &p, &lim);
            let e = errors(&a.to_array(), &b.to_array());
            for i in 0..7 {
                worst[i] = worst[i].max(e[i]);
            }
        }
        let shown: Vec<String> = worst.iter().map(|x| format!("{x:.1e}")).collect();
        eprintln!("ros2 vs fine {name}: {}", shown.join(" "));
        for i in 0..7 {
            assert!(
                worst[i] <= INTEGRATOR_TOL[i],
                "{name}: {worst:?} over {INTEGRATOR_TOL:?}"
            );
        }
    }
}

// -------------------------------------------------------------------------- parameters

#[test]
fn every_parameter_is_bounded_by_name_with_its_range() {
    SingleTrackDriftParams::default().validate().unwrap();
    for &(name, lo, hi, why) in SingleTrackDriftParams::BOUNDS {
        for bad in [
            lo - 1e-3 * (hi - lo) - 1e-9,
            hi * 1.001 + 1e-9,
            f64::NAN,
            f64::INFINITY,
        ] {
            let mut p = SingleTrackDriftParams::default();
            p.set(name, bad).unwrap();
            let msg = p.validate().unwrap_err().to_string();
            assert!(
                msg.contains(name) && msg.contains(&format!("[{lo}, {hi}]")) && msg.contains(why),
                "{name} = {bad}: {msg}"
            );
        }
        // Both ends are allowed (unless the axle-lift check forbids the combination).
        for ok in [lo, hi] {
            let mut p = SingleTrackDriftParams::default();
            p.set(name, ok).unwrap();
            if let Err(e) = p.validate() {
                assert!(e.to_string().contains("lifts"), "{name} = {ok}: {e}");
            }
        }
    }
    // The cases: negative mass, zero friction, a friction of 30, an absurd stiffness.
    for (name, value) in [
        ("mass_kg", -3.74),
        ("friction", 0.0),
        ("friction", 30.0),
        ("cornering_stiffness_per_rad", 1e6),
        ("slip_stiffness", 0.0),
        ("wheel_inertia_kgm2", 0.0),
    ] {
        let mut p = SingleTrackDriftParams::default();
        p.set(name, value).unwrap();
        assert!(
            p.validate().unwrap_err().to_string().contains(name),
            "{name} = {value}"
        );
    }
    let mut p = SingleTrackDriftParams::default();
    p.set("cg_height_m", 0.3).unwrap();
    assert!(p
        .validate()
        .unwrap_err()
        .to_string()
        .contains("lifts the front axle"));
    let mut p = SingleTrackDriftParams::default();
    p.tire.p_ey1 = 1.5;
    assert!(p.validate().unwrap_err().to_string().contains("p_ey1"));
    // Named access: every option round-trips, friction scales the tire, an unknown name lists
    // the allowed ones.
    let mut p = SingleTrackDriftParams::default();
    for (k, (name, value)) in SingleTrackDriftParams::default()
        .values()
        .into_iter()
        .enumerate()
    {
        p.set(name, value * 1.01).unwrap();
        assert!(
            (p.values()[k].1 / (value * 1.01) - 1.0).abs() < 1e-12,
            "{name}"
        );
    }
    let mut p = SingleTrackDriftParams::default();
    let before = p.clone();
    p.set("friction", 0.5).unwrap();
    let k = 0.5 / before.tire.p_dy1;
    assert!((p.tire.p_dx1 - k * before.tire.p_dx1).abs() < 1e-15);
    assert!(
        (p.get("cornering_stiffness_per_rad").unwrap()
            - before.get("cornering_stiffness_per_rad").unwrap())
        .abs()
            < 1e-12
    );
    let msg = p.set("mu", 1.0).unwrap_err().to_string();
    assert!(
        msg.contains("\"mu\"") && msg.contains("wheel_inertia_kgm2"),
        "{msg}"
    );
    let msg = VehicleModel::from_name("drift").unwrap_err().to_string();
    assert!(msg.contains("single_track_drift"), "{msg}");
    assert_eq!(
        VehicleModel::from_name("single-track-drift")
            .unwrap()
            .name(),
        "single_track_drift"
    );
}

#[test]
fn parameters_at_the_corners_of_their_bounds_never_give_a_non_finite_state() {
    // Every corner of the box of the parameters that set the stiffness and the load (mass,
    // inertia, stiffnesses, friction, wheel inertia), driven hard with random commands from
    // rest and from speed: the state stays finite and within its bounds.
    let names = [
        "mass_kg",
        "yaw_inertia_kgm2",
        "cornering_stiffness_per_rad",
        "slip_stiffness",
        "friction",
        "wheel_inertia_kgm2",
    ];
    let range = |n: &str| {
        let b = SingleTrackDriftParams::BOUNDS
            .iter()
            .find(|b| b.0 == n)
            .unwrap();
        (b.1, b.2)
    };
    let vehicle = VehicleParams::default();
    let mut rng = racesim::rng::Rng::new(3, 0);
    for corner in 0..(1 << names.len()) {
        let mut p = SingleTrackDriftParams::default();
        for (i, n) in names.iter().enumerate() {
            let (lo, hi) = range(n);
            p.set(n, if corner & (1 << i) == 0 { lo } else { hi })
                .unwrap();
        }
        p.validate().unwrap();
        let bound = state_bound(&vehicle, &p);
        let commands: Vec<Control> = (0..8)
            .map(|_| Control {
                motor: rng.range(0.0, 1.0) as f32,
                steer: rng.range(-1.0, 1.0) as f32,
            })
            .collect();
        for start in [CarState::at(0.0, 0.0, 0.0), rolling(5.0, &p)] {
            for c in run(&p, start, 200, |k| commands[k / 25]) {
                let f = [c.x, c.y, c.yaw, c.speed, c.steer, c.yaw_rate, c.slip];
                assert!(
                    f.iter().all(|x| x.is_finite())
                        && c.speed <= bound.speed_mps
                        && c.yaw_rate.abs() <= bound.yaw_rate_radps,
                    "corner {corner:06b}: {c:?}"
                );
            }
        }
    }
}

// ------------------------------------------------------------------- in the environment

#[test]
fn drift_batch_is_bit_identical_across_thread_counts() {
    use racesim::batch::{AutoReset, Batch, ObsBuffers, StepBuffers};
    use racesim::env::{EnvInfo, STATE_DIM};
    let rollout = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut scenario = ScenarioConfig::preset(ScenarioKind::Single);
            scenario.start = StartMode::Random;
            let cfg = EnvConfig {
                scenario,
                vehicle_model: VehicleModel::SingleTrackDrift(Default::default()),
                action_repeat: 4,
                ..Default::default()
            };
            let n = 13;
            let track = Arc::new(common::ring(10.0, 1.5, 720));
            let mut b = Batch::new(track, cfg, n, 77, AutoReset::NextStep).unwrap();
            let mut lidar = vec![0.0f32; n * b.world().lidar_len()];
            let mut state = vec![0.0f32; n * STATE_DIM];
            let (mut reward, mut term, mut trunc) = (vec![0.0; n], vec![false; n], vec![false; n]);
            let mut info = vec![EnvInfo::default(); n];
            let mut out = Vec::new();
            for t in 0..150 {
                let actions: Vec<f32> = (0..n)
                    .flat_map(|i| {
                        let x = ((i * 7919 + t * 104729) % 1000) as f32 / 1000.0;
                        [0.3 + 0.7 * x, (x * 6.0).sin()]
                    })
                    .collect();
                b.step(
                    &actions,
                    StepBuffers {
                        obs: ObsBuffers {
                            lidar: Some(&mut lidar),
                            state: Some(&mut state),
                            ..Default::default()
                        },
                        reward: &mut reward,
                        terminated: &mut term,
                        truncated: &mut trunc,
                        info: &mut info,
                        final_obs: ObsBuffers::default(),
                        final_info: None,
                    },
                )
                .unwrap();
                out.extend_from_slice(&state);
                out.extend(info.iter().map(|i| i.wheel_speed_rear_radps as f32));
            }
            out
        })
    };
    let one = rollout(1);
    assert!(one == rollout(2), "1 vs 2 threads");
    assert!(one == rollout(3), "1 vs 3 threads");
}

#[test]
fn a_raw_brake_command_at_a_crawl_stops_the_car_without_reversing_it() {
    // The model's own step with a brake command the servo would never give this close to
    // rest (-9.5 m/s^2 at 0.01 m/s): the speed lands on 0 and stays there, the wheels too.
    let p = SingleTrackDriftParams::default();
    let vehicle = VehicleParams::default();
    let (lim, bound) = (Limits::of(&vehicle), state_bound(&vehicle, &p));
    let brake = single_track::Input {
        steer_rate_radps: 0.0,
        accel_mps2: -9.5,
    };
    for v0 in [0.01, 0.05, 0.15, 0.3] {
        let mut s = DriftState {
            speed: v0,
            wheel_front: v0 / p.wheel_radius_m,
            wheel_rear: v0 / p.wheel_radius_m,
            ..Default::default()
        };
        for _ in 0..20 {
            s = drift::step_state(&s, brake, &p, &lim, &bound, DT_S);
            assert!(
                s.speed >= 0.0 && s.wheel_front >= 0.0 && s.wheel_rear >= 0.0,
                "{v0}: {s:?}"
            );
        }
        assert_eq!(s.speed, 0.0, "{v0}: {s:?}");
    }
}

#[test]
fn a_contact_bump_keeps_the_drift_cars_wheels_rolling_with_it() {
    // Contact mode on a 10 m ring: the car drives head-on into the outer wall and bumps off it
    // again and again; its wheels are scaled with the speed each bump leaves, so they keep
    // rolling with the car (no wheel left spinning at the speed before the bump), and nothing
    // blows up.
    use racesim::env::CollisionMode;
    let p = SingleTrackDriftParams::default();
    let mut scenario = ScenarioConfig::preset(ScenarioKind::Single);
    scenario.start = StartMode::Grid;
    let cfg = EnvConfig {
        scenario,
        vehicle_model: VehicleModel::SingleTrackDrift(p.clone()),
        collision: CollisionMode::Contact,
        sensors: Sensors {
            lidar: false,
            camera: false,
            occupancy: false,
        },
        ..Default::default()
    };
    let world = World::new(Arc::new(common::ring(10.0, 1.5, 720)), cfg).unwrap();
    let mut env = Env::new(&world, 0, 0).unwrap();
    // On the ring's centerline, heading straight out at the wall 1.5 m away.
    env.reset(&world, Some(&[CarState::at(10.0, 0.0, 0.0)]))
        .unwrap();
    let mut bumps = 0;
    for _ in 0..600 {
        env.step(
            &world,
            Control {
                motor: 0.8,
                steer: 0.0,
            },
        )
        .unwrap();
        let info = env.info(&world);
        let c = env.cars()[0];
        assert!(
            [c.x, c.y, c.speed, c.yaw_rate, c.slip]
                .iter()
                .all(|x| x.is_finite()),
            "{c:?}"
        );
        if info.collision {
            bumps += 1;
            let rim = c.wheel_speed_rear_radps * p.wheel_radius_m;
            assert!(rim <= 1.2 * c.speed + 0.05, "after a bump: {c:?}");
        }
    }
    assert!(bumps > 0, "the car reaches the wall");
}
