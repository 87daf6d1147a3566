//! The vehicle models against independent references: CommonRoad's single-track and kinematic
//! models (trajectories from `commonroad-vehicle-models`, see `tests/vehicle_reference.py`), the
//! textbook linear bicycle's steady state and the kinematic bicycle's circle; their servos, state
//! conversions and parameter validation. The sim-to-real options are in `sim_to_real.rs`, the
//! drivers' speed profile on each model in `driver_speed.rs`, the drift model in
//! `vehicle_drift.rs`.

mod common;

use racesim::config::{SimToRealConfig, SingleTrackParams, VehicleParams, DT_S};
use racesim::vehicle::single_track::{
    car_of, kinematic_slip, rk4_step, state_of, Input, Limits, SingleTrackState,
};
use racesim::vehicle::{wrap_angle, CarState, Control, VehicleModel};

// ------------------------------------------------------- CommonRoad reference trajectories

/// Largest error allowed at any step of a reference trajectory (meters, radians, m/s, rad/s).
/// The issue asks for 1e-4 after 2 s; the two implementations of one formula differ only by
/// rounding, so this is far tighter.
const REFERENCE_TOL: f64 = 1e-9;
/// The same for the kinematic car, which moves on the exact arc of each step: the bound is
/// the reference's RK4 truncation error (about 1e-9 after 2 s here).
const KINEMATIC_TOL: f64 = 1e-8;

fn f64s(v: &toml::Value) -> Vec<f64> {
    v.as_array()
        .expect("an array")
        .iter()
        .map(|x| x.as_float().expect("a float"))
        .collect()
}

fn state_from(v: &[f64]) -> SingleTrackState {
    SingleTrackState {
        x: v[0],
        y: v[1],
        steer: v[2],
        speed: v[3],
        yaw: v[4],
        yaw_rate: v[5],
        slip: v[6],
    }
}

fn reference() -> toml::Table {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/vehicle_reference.toml"
    ))
    .expect("golden file");
    text.parse().expect("valid TOML")
}

#[test]
fn single_track_matches_commonroad_reference_trajectories() {
    let doc = reference();
    let dt = doc["dt_s"].as_float().unwrap();
    assert_eq!(
        dt, DT_S,
        "the reference is integrated at the simulator's physics step"
    );
    let scenarios = doc["scenario"].as_array().unwrap();
    assert_eq!(scenarios.len(), 5);
    for sc in scenarios {
        let name = sc["name"].as_str().unwrap();
        let f = |k: &str| sc[k].as_float().unwrap_or_else(|| panic!("{name}: {k}"));
        let cs = f("cornering_stiffness_per_rad");
        let p = SingleTrackParams {
            friction: f("friction"),
            cornering_stiffness_front_per_rad: cs,
            cornering_stiffness_rear_per_rad: cs,
            cg_to_front_m: f("cg_to_front_m"),
            cg_to_rear_m: f("cg_to_rear_m"),
            cg_height_m: f("cg_height_m"),
            mass_kg: f("mass_kg"),
            yaw_inertia_kgm2: f("yaw_inertia_kgm2"),
            accel_limit_mps2: f("accel_limit_mps2"),
            switch_speed_mps: f("switch_speed_mps"),
            kinematic_below_mps: f("kinematic_below_mps"),
        };
        p.validate().unwrap();
        let lim = Limits {
            max_steer_rad: f("max_steer_rad"),
            max_steer_rate_radps: f("max_steer_rate_radps"),
            min_speed_mps: f("min_speed_mps"),
            max_speed_mps: f("max_speed_mps"),
        };
        let inputs = sc["inputs"].as_array().unwrap();
        let states = sc["states"].as_array().unwrap();
        assert_eq!(inputs.len(), 200, "{name}: 2 s of inputs");
        let mut s = state_from(&f64s(&sc["initial"]));
        let mut worst = 0.0f64;
        for (k, (u, want)) in inputs.iter().zip(states).enumerate() {
            let u = f64s(u);
            s = rk4_step(
                &s,
                Input {
                    steer_rate_radps: u[0],
                    accel_mps2: u[1],
                },
                &p,
                &lim,
                dt,
            );
            let w = state_from(&f64s(want));
            let errs = [
                (s.x - w.x).hypot(s.y - w.y),
                (s.steer - w.steer).abs(),
                (s.speed - w.speed).abs(),
                wrap_angle(s.yaw - w.yaw).abs(),
                (s.yaw_rate - w.yaw_rate).abs(),
                (s.slip - w.slip).abs(),
            ];
            let e = errs.iter().cloned().fold(0.0, f64::max);
            assert!(
                e < REFERENCE_TOL,
                "{name} step {k}: errors [pos, steer, speed, yaw, yaw rate, slip] {errs:?}\n\
                 ours {s:?}\nreference {w:?}"
            );
            worst = worst.max(e);
        }
        eprintln!("{name}: largest error over 2 s {worst:.1e}");
    }
}

#[test]
fn kinematic_car_matches_commonroad_ks_with_the_steering_held_per_step() {
    let doc = reference();
    let p = VehicleParams::default();
    let scenarios = doc["kinematic"].as_array().unwrap();
    assert_eq!(scenarios.len(), 2);
    for sc in scenarios {
        let name = sc["name"].as_str().unwrap();
        let init = f64s(&sc["initial"]);
        let mut car = CarState {
            steer: init[2],
            speed: init[3],
            ..CarState::at(init[0], init[1], init[4])
        };
        let mut worst = 0.0f64;
        let commands = sc["commands"].as_array().unwrap();
        for (k, (c, want)) in commands
            .iter()
            .zip(sc["states"].as_array().unwrap())
            .enumerate()
        {
            let c = f64s(c);
            car.step(
                Control {
                    motor: c[0] as f32,
                    steer: c[1] as f32,
                },
                &p,
                DT_S,
            );
            let w = f64s(want);
            let errs = [
                (car.x - w[0]).hypot(car.y - w[1]),
                (car.steer - w[2]).abs(),
                (car.speed - w[3]).abs(),
                wrap_angle(car.yaw - w[4]).abs(),
            ];
            let e = errs.iter().cloned().fold(0.0, f64::max);
            assert!(
                e < KINEMATIC_TOL,
                "{name} step {k}: errors [pos, steer, speed, yaw] {errs:?}"
            );
            worst = worst.max(e);
        }
        eprintln!("{name}: largest error over 2 s {worst:.1e}");
    }
}

// ---------------------------------------------------------------------- physics sanity

/// Runs the tire model at constant steering angle and speed until it settles.
fn settle(p: &SingleTrackParams, v: f64, delta: f64) -> SingleTrackState {
    let lim = Limits::of(&VehicleParams::default());
    let mut s = SingleTrackState {
        steer: delta,
        speed: v,
        ..Default::default()
    };
    for _ in 0..1000 {
        s = rk4_step(&s, Input::default(), p, &lim, DT_S);
    }
    s
}

/// Steady state of the textbook linear bicycle (forces `C_a * alpha`, one tire per axle),
/// `C_af = mu C_Sf m g lr / L`, `C_ar = mu C_Sr m g lf / L`: (slip angle, yaw rate) solving
/// `m v r = F_yf + F_yr` and `lf F_yf = lr F_yr` by Cramer's rule.
fn textbook_steady_state(p: &SingleTrackParams, v: f64, delta: f64) -> (f64, f64) {
    let (lf, lr, m) = (p.cg_to_front_m, p.cg_to_rear_m, p.mass_kg);
    let l = lf + lr;
    let g = racesim::config::GRAVITY_MPS2;
    let caf = p.friction * p.cornering_stiffness_front_per_rad * m * g * lr / l;
    let car = p.friction * p.cornering_stiffness_rear_per_rad * m * g * lf / l;
    // alpha_f = delta - beta - lf r / v, alpha_r = -beta + lr r / v.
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
    ((b1 * a22 - a12 * b2) / det, (a11 * b2 - b1 * a21) / det)
}

#[test]
fn steady_cornering_matches_the_linear_bicycle_and_stays_under_mu_g_in_the_linear_range() {
    let p = SingleTrackParams::default();
    let g = racesim::config::GRAVITY_MPS2;
    let mut linear_cases = 0;
    for v in [1.0, 2.0, 3.5, 5.0] {
        for delta in [0.02, 0.08, 0.2, 0.4] {
            let s = settle(&p, v, delta);
            let (beta, r) = textbook_steady_state(&p, v, delta);
            assert!(
                (s.yaw_rate - r).abs() < 1e-9 * r.abs().max(1.0),
                "v {v} delta {delta}: yaw rate {} vs {r}",
                s.yaw_rate
            );
            assert!((s.slip - beta).abs() < 1e-9, "v {v} delta {delta}");
            // Lateral acceleration and the tires' slip angles at the steady state.
            let a_y = v * s.yaw_rate;
            let alpha_f = delta - s.slip - p.cg_to_front_m * s.yaw_rate / v;
            let alpha_r = -s.slip + p.cg_to_rear_m * s.yaw_rate / v;
            // A linear tire reaches mu F_z at alpha = 1 / C_S; inside that range the car
            // cannot corner harder than mu g.
            if alpha_f.abs() <= 1.0 / p.cornering_stiffness_front_per_rad
                && alpha_r.abs() <= 1.0 / p.cornering_stiffness_rear_per_rad
            {
                linear_cases += 1;
                assert!(
                    a_y <= p.friction * g * (1.0 + 1e-9),
                    "v {v} delta {delta}: a_y {a_y}"
                );
            }
            // Everywhere: exactly what the two linear tires give (rear axle: m a_y lf / L).
            let l = p.wheelbase_m();
            let rear_force_per_mass =
                p.friction * p.cornering_stiffness_rear_per_rad * g * p.cg_to_front_m / l * alpha_r;
            assert!(
                (a_y * p.cg_to_front_m / l - rear_force_per_mass).abs() < 1e-9 * a_y.max(1.0),
                "v {v} delta {delta}"
            );
        }
    }
    assert!(
        linear_cases >= 8,
        "{linear_cases} cases in the linear range"
    );
}

#[test]
fn low_speed_recovers_the_kinematic_circle() {
    let vehicle = VehicleParams::default();
    let st = SingleTrackParams::default();
    let model = VehicleModel::SingleTrack(st.clone());
    let control = |motor| Control { motor, steer: 0.5 };
    let delta = 0.5f32 as f64 * vehicle.max_steer_rad as f64;
    let radius = st.wheelbase_m() / delta.tan();
    // 0.4 m/s: below the switch (exact kinematic model); 1 m/s: tires, nearly kinematic.
    for (motor, tol) in [(0.08f32, 1e-6), (0.2, 0.02)] {
        let mut car = CarState::at(0.0, 0.0, 0.0);
        for _ in 0..400 {
            car.advance(&model, control(motor), &vehicle, DT_S);
        }
        // Fit the circle through three rear-axle points 0.5 s apart.
        let mut pts = Vec::new();
        for _ in 0..3 {
            pts.push((car.x, car.y));
            for _ in 0..50 {
                car.advance(&model, control(motor), &vehicle, DT_S);
            }
        }
        let r = circumradius(pts[0], pts[1], pts[2]);
        assert!(
            (r / radius - 1.0).abs() < tol,
            "motor {motor}: rear-axle radius {r} vs kinematic {radius}"
        );
    }
}

fn circumradius(a: (f64, f64), b: (f64, f64), c: (f64, f64)) -> f64 {
    let (ab, bc, ca) = (
        (a.0 - b.0).hypot(a.1 - b.1),
        (b.0 - c.0).hypot(b.1 - c.1),
        (c.0 - a.0).hypot(c.1 - a.1),
    );
    let cross = (b.0 - a.0) * (c.1 - a.1) - (b.1 - a.1) * (c.0 - a.0);
    ab * bc * ca / (2.0 * cross.abs())
}

#[test]
fn single_track_steering_and_speed_follow_the_kinematic_cars_servos() {
    let vehicle = VehicleParams::default();
    let model = VehicleModel::SingleTrack(SingleTrackParams::default());
    let mut rng = racesim::rng::Rng::new(3, 0);
    let mut kin = CarState::at(0.0, 0.0, 0.0);
    let mut dynamic = kin;
    for k in 0..600 {
        // Hold each random command for 0.3 s.
        if k % 30 == 0 {
            let c = Control {
                motor: rng.range(0.005, 1.0) as f32,
                steer: rng.range(-1.0, 1.0) as f32,
            };
            for _ in 0..30 {
                kin.step(c, &vehicle, DT_S);
                dynamic.advance(&model, c, &vehicle, DT_S);
                assert!((kin.steer - dynamic.steer).abs() < 1e-12, "step {k}");
                assert!((kin.speed - dynamic.speed).abs() < 1e-12, "step {k}");
            }
        }
    }
}

#[test]
fn braking_in_a_turn_stays_bounded_with_the_default_switch_and_not_with_commonroads() {
    let vehicle = VehicleParams::default();
    let run = |switch: f64| {
        let model = VehicleModel::SingleTrack(SingleTrackParams {
            kinematic_below_mps: switch,
            ..Default::default()
        });
        let mut car = CarState::at(0.0, 0.0, 0.0);
        let mut worst: f64 = 0.0;
        for k in 0..500 {
            let motor = if k < 150 { 0.6 } else { 0.0 };
            let c = Control { motor, steer: 0.4 }.clipped(&vehicle);
            car.advance(&model, c, &vehicle, DT_S);
            worst = worst.max(car.yaw_rate.abs());
        }
        (worst, car)
    };
    let (worst, car) = run(SingleTrackParams::default().kinematic_below_mps);
    // Braking shifts load to the front axle and the car yaws harder than in the steady turn
    // (about 1.4 rad/s at 3 m/s), but never twice the kinematic car's 1.54 rad/s.
    let kinematic = 3.0 * (0.4f64 * vehicle.max_steer_rad as f64).tan() / 0.33;
    assert!(worst < 2.0 * kinematic, "{worst}");
    assert!(
        (car.speed - 0.025).abs() < 1e-3,
        "stops at the idle speed: {car:?}"
    );
    let (worst_cr, _) = run(0.1);
    assert!(
        worst_cr.is_nan() || worst_cr >= 100.0,
        "RK4 at 0.01 s is expected to blow up between 0.1 and 0.4 m/s: {worst_cr}"
    );
}

#[test]
fn rear_axle_and_center_of_gravity_convert_exactly() {
    let p = SingleTrackParams::default();
    let car = CarState {
        speed: 2.0,
        steer: 0.1,
        yaw_rate: 0.5,
        slip: -0.02,
        ..CarState::at(3.0, -1.0, 2.9)
    };
    let s = state_of(&car, &p);
    assert!((s.x - (3.0 + p.cg_to_rear_m * 2.9f64.cos())).abs() < 1e-15);
    let back = car_of(&s, &p);
    for (a, b) in [
        (back.x, car.x),
        (back.y, car.y),
        (back.yaw, car.yaw),
        (back.speed, car.speed),
        (back.steer, car.steer),
        (back.yaw_rate, car.yaw_rate),
        (back.slip, car.slip),
    ] {
        assert!((a - b).abs() < 1e-14, "{back:?} vs {car:?}");
    }
}

#[test]
fn kinematic_branch_slip_rate_is_the_derivative_of_the_kinematic_slip() {
    // Below the switch with the steering moving: beta follows d/dt atan(tan(delta) lr / L).
    let p = SingleTrackParams::default();
    let lim = Limits::of(&VehicleParams::default());
    let mut s = SingleTrackState {
        speed: 0.2,
        ..Default::default()
    };
    let u = Input {
        steer_rate_radps: 2.0,
        accel_mps2: 0.0,
    };
    for _ in 0..20 {
        s = rk4_step(&s, u, &p, &lim, DT_S);
        assert!(
            (s.slip - kinematic_slip(s.steer, &p)).abs() < 1e-9,
            "{} vs {}",
            s.slip,
            kinematic_slip(s.steer, &p)
        );
    }
    assert!((s.steer - 0.4).abs() < 1e-12);
}

#[test]
fn single_track_parameters_are_validated_by_name() {
    type Breaker = fn(&mut SingleTrackParams);
    let cases: [(&str, Breaker); 6] = [
        ("friction", |p| p.friction = 0.0),
        ("cornering_stiffness_rear_per_rad", |p| {
            p.cornering_stiffness_rear_per_rad = f64::NAN
        }),
        ("mass_kg", |p| p.mass_kg = -1.0),
        ("kinematic_below_mps", |p| p.kinematic_below_mps = 0.0),
        ("cg_height_m", |p| p.cg_height_m = -0.1),
        ("lifts the front axle", |p| p.cg_height_m = 0.5),
    ];
    for (name, break_it) in cases {
        let mut p = SingleTrackParams::default();
        break_it(&mut p);
        let msg = p.validate().unwrap_err().to_string();
        assert!(msg.contains(name), "{name}: {msg}");
    }
    SingleTrackParams::default().validate().unwrap();
    // Named overrides: every name round-trips, an unknown one lists the allowed.
    let mut p = SingleTrackParams::default();
    for (k, (name, value)) in SingleTrackParams::default()
        .values()
        .into_iter()
        .enumerate()
    {
        p.set(name, value + k as f64).unwrap();
        assert_eq!(p.values()[k], (name, value + k as f64));
    }
    let msg = p.set("mu", 1.0).unwrap_err().to_string();
    assert!(msg.contains("\"mu\"") && msg.contains("friction"), "{msg}");
    let mut s = SimToRealConfig::default();
    for (k, (name, _)) in SimToRealConfig::default().values().into_iter().enumerate() {
        s.set(name, 1.0).unwrap();
        assert_eq!(s.values()[k], (name, 1.0));
    }
    assert!(s.set("actuator_delay_steps", 2.5).is_err());
    assert!(s
        .set("lidar_dropout", 0.1)
        .unwrap_err()
        .to_string()
        .contains("lidar_dropout_prob"));
    let msg = VehicleModel::from_name("dynamic").unwrap_err().to_string();
    assert!(
        msg.contains("\"dynamic\"") && msg.contains("single_track"),
        "{msg}"
    );
    assert_eq!(
        VehicleModel::from_name("single-track").unwrap().name(),
        "single_track"
    );
}

// ------------------------------------------------------------------- the kinematic car

#[test]
fn constant_steer_traces_the_bicycle_circle() {
    let p = VehicleParams::default();
    for steer_cmd in [0.3f32, -0.7, 1.0] {
        let delta = steer_cmd as f64 * p.max_steer_rad as f64;
        // Exactly representable target speed: motor 0.5 of 5 m/s.
        let speed = 0.5f32 as f64 * p.max_speed_mps as f64;
        let mut car = CarState {
            speed,
            steer: delta,
            ..CarState::at(1.0, -2.0, 0.4)
        };
        let radius = p.wheelbase_m as f64 / delta.tan();
        // Center of the circle: to the left of the heading by the signed radius.
        let (cx, cy) = (
            car.x - radius * car.yaw.sin(),
            car.y + radius * car.yaw.cos(),
        );
        let control = Control {
            motor: 0.5,
            steer: steer_cmd,
        };
        for step in 1..=3000 {
            car.step(control, &p, DT_S);
            let r = ((car.x - cx).powi(2) + (car.y - cy).powi(2)).sqrt();
            assert!(
                (r - radius.abs()).abs() < 1e-6,
                "step {step}: radius {r} vs L/tan(delta) = {}",
                radius.abs()
            );
        }
        // Arc length driven = speed * time, so the heading turned by v t / R.
        let expected_yaw = 0.4 + speed * 3000.0 * DT_S / radius;
        let d = racesim::vehicle::wrap_angle(car.yaw - expected_yaw);
        assert!(d.abs() < 1e-6, "heading off by {d}");
    }
}

#[test]
fn speed_and_steering_respect_their_limits() {
    let p = VehicleParams::default();
    let mut car = CarState::at(0.0, 0.0, 0.0);
    let full = Control {
        motor: 1.0,
        steer: 1.0,
    };
    let mut prev = car;
    for _ in 0..500 {
        car.step(full, &p, DT_S);
        let dv = car.speed - prev.speed;
        assert!(dv <= p.max_accel_mps2 as f64 * DT_S + 1e-12);
        let ds = car.steer - prev.steer;
        assert!(ds.abs() <= p.max_steer_rate_radps as f64 * DT_S + 1e-12);
        assert!(car.speed <= p.max_speed_mps as f64 + 1e-12);
        prev = car;
    }
    assert!(
        (car.speed - 5.0).abs() < 1e-3,
        "reaches top speed, got {}",
        car.speed
    );
    assert!((car.steer - p.max_steer_rad as f64).abs() < 1e-9);
    // Steering from 0 to 24 degrees takes max_steer / rate seconds.
    let mut c = CarState::at(0.0, 0.0, 0.0);
    let steps_needed = (p.max_steer_rad / (p.max_steer_rate_radps * DT_S as f32)).ceil() as usize;
    for _ in 0..steps_needed - 1 {
        c.step(full, &p, DT_S);
    }
    assert!(c.steer < p.max_steer_rad as f64);
    c.step(full, &p, DT_S);
    assert!((c.steer - p.max_steer_rad as f64).abs() < 1e-9);
    // Out-of-range commands are clipped.
    let clipped = Control {
        motor: -3.0,
        steer: 7.0,
    }
    .clipped(&p);
    assert_eq!(clipped.motor, p.min_motor);
    assert_eq!(clipped.steer, 1.0);
}
