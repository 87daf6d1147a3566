//! The vehicle models against independent references: CommonRoad's single-track and kinematic
//! models (trajectories from `commonroad-vehicle-models`, see `tests/vehicle_reference.py`), the
//! textbook linear bicycle's steady state, the kinematic bicycle's circle, and the
//! sim-to-real pieces (delay line, sensor noise) against their definitions.

mod common;

use racesim::config::{LidarConfig, SimToRealConfig, SingleTrackParams, VehicleParams, DT_S};
use racesim::noise::{noise_rng, CameraNoise, LidarNoise};
use racesim::vehicle::delay::ActuatorDelay;
use racesim::vehicle::single_track::{
    car_of, kinematic_slip, rk4_step, state_of, Input, Limits, SingleTrackState,
};
use racesim::vehicle::speed_profile::{
    centerline_speed_limit, corner_speed, speed_limit_ahead, SpeedProfileParams,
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

// ------------------------------------------------------------------------ delay line

#[test]
fn actuator_delay_applies_each_command_n_steps_later() {
    let p = VehicleParams::default();
    let c = |i: usize| Control {
        motor: 0.1 * i as f32,
        steer: -0.05 * i as f32,
    };
    let idle = ActuatorDelay::idle(&p);
    for n in [0u32, 1, 3] {
        let mut d = ActuatorDelay::new(n, &p);
        for round in 0..2 {
            let out: Vec<Control> = (1..=8).map(|i| d.push(c(i))).collect();
            for (k, o) in out.iter().enumerate() {
                let want = if k < n as usize {
                    idle
                } else {
                    c(k + 1 - n as usize)
                };
                assert_eq!(*o, want, "delay {n} round {round} step {k}");
            }
            d.reset(&p);
        }
    }
}

// ------------------------------------------------------------------------ sensor noise

fn mean_std(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    (
        m,
        (v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1.0)).sqrt(),
    )
}

#[test]
fn lidar_noise_has_the_configured_mean_sigma_and_dropout() {
    let lidar = |std| LidarConfig {
        noise_std_m: std,
        ..Default::default()
    };
    let cfg = SimToRealConfig {
        lidar_dropout_prob: 0.1,
        ..Default::default()
    };
    let noise = LidarNoise::new(&lidar(0.05), &cfg);
    assert_eq!(LidarConfig::default().max_range_m, 15.0);
    let n = 200_000;
    let mut ranges = vec![4.0f32; n];
    noise.apply(&mut ranges, &mut noise_rng(7, 0));
    let dropped = ranges.iter().filter(|&&r| r == 15.0).count() as f64;
    // Binomial: 5 standard deviations.
    let sd = (n as f64 * 0.1 * 0.9).sqrt();
    assert!((dropped - 0.1 * n as f64).abs() < 5.0 * sd, "{dropped}");
    let kept: Vec<f64> = ranges
        .iter()
        .filter(|&&r| r != 15.0)
        .map(|&r| r as f64)
        .collect();
    let (m, s) = mean_std(&kept);
    let k = kept.len() as f64;
    assert!((m - 4.0).abs() < 5.0 * 0.05 / k.sqrt(), "mean {m}");
    assert!((s / 0.05 - 1.0).abs() < 0.01, "sigma {s}");
    // Without dropout (the paired normal path): same statistics, no max-range rays.
    let noise = LidarNoise::new(&lidar(0.05), &SimToRealConfig::default());
    let mut ranges = vec![4.0f32; n];
    noise.apply(&mut ranges, &mut noise_rng(7, 0));
    let v: Vec<f64> = ranges.iter().map(|&r| r as f64).collect();
    let (m, s) = mean_std(&v);
    assert!((m - 4.0).abs() < 5.0 * 0.05 / (n as f64).sqrt(), "mean {m}");
    assert!((s / 0.05 - 1.0).abs() < 0.01, "sigma {s}");
    // Noise near the ends of the range is clipped into it.
    let mut edge = vec![0.0f32, 15.0, 0.01, 14.99];
    noise.apply(&mut edge, &mut noise_rng(1, 0));
    assert!(edge.iter().all(|r| (0.0..=15.0).contains(r)), "{edge:?}");
    // Off by default: nothing drawn, nothing changed.
    let off = LidarNoise::new(&LidarConfig::default(), &SimToRealConfig::default());
    assert!(off.is_off());
    let (mut clean, mut rng) = (vec![3.0f32; 1080], noise_rng(1, 0));
    off.apply(&mut clean, &mut rng);
    assert!(clean.iter().all(|&r| r == 3.0));
    assert_eq!(rng.next_u64(), noise_rng(1, 0).next_u64());
}

#[test]
fn noise_is_identical_for_a_seed_and_independent_across_envs_and_thread_counts() {
    use rayon::prelude::*;
    let cfg = SimToRealConfig {
        lidar_dropout_prob: 0.02,
        camera_noise_std: 4.0,
        camera_gain_spread: 0.2,
        ..Default::default()
    };
    let lidar_cfg = LidarConfig {
        noise_std_m: 0.01,
        ..Default::default()
    };
    let lidar = LidarNoise::new(&lidar_cfg, &cfg);
    let camera = CameraNoise::new(&cfg);
    let run = |threads: usize| -> Vec<(Vec<f32>, Vec<u8>)> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            (0..16u64)
                .into_par_iter()
                .map(|env| {
                    let mut rng = noise_rng(42, env);
                    let gain = camera.episode_gain(&mut rng);
                    let mut scan = vec![3.0f32; 1080];
                    let mut img = vec![100u8; 64 * 64 * 3];
                    for _ in 0..3 {
                        lidar.apply(&mut scan, &mut rng);
                        camera.apply(&mut img, gain, &mut rng);
                    }
                    (scan, img)
                })
                .collect()
        })
    };
    let one = run(1);
    assert_eq!(one, run(2));
    assert_eq!(one, run(1), "same seed, same noise");
    assert_ne!(one[0], one[1], "every environment has its own stream");
    // The noise stream is not the scenario stream of the same seed and environment.
    assert_ne!(
        noise_rng(42, 0).next_u64(),
        racesim::rng::Rng::new(42, 0).next_u64()
    );
}

#[test]
fn camera_gain_and_pixel_noise_have_the_configured_statistics() {
    let cam = CameraNoise::new(&SimToRealConfig {
        camera_noise_std: 6.0,
        camera_gain_spread: 0.25,
        ..Default::default()
    });
    let mut rng = noise_rng(9, 3);
    let gains: Vec<f64> = (0..20_000)
        .map(|_| cam.episode_gain(&mut rng) as f64)
        .collect();
    assert!(gains.iter().all(|g| (0.75..=1.25).contains(g)));
    let (m, s) = mean_std(&gains);
    // Uniform on [0.75, 1.25]: mean 1, sigma 0.5 / sqrt(12).
    assert!((m - 1.0).abs() < 0.005, "{m}");
    assert!((s / (0.5 / 12f64.sqrt()) - 1.0).abs() < 0.02, "{s}");
    // Pixel noise on mid-gray at gain 1.1: mean 110, variance 36 plus rounding's 1/12.
    let mut img = vec![100u8; 300_000];
    cam.apply(&mut img, 1.1, &mut rng);
    let v: Vec<f64> = img.iter().map(|&p| p as f64).collect();
    let (m, s) = mean_std(&v);
    assert!((m - 110.0).abs() < 0.05, "{m}");
    assert!(
        (s / (36.0f64 + 1.0 / 12.0).sqrt() - 1.0).abs() < 0.01,
        "{s}"
    );
    // Clipped to the byte range; gain alone is deterministic.
    let off = CameraNoise::new(&SimToRealConfig {
        camera_gain_spread: 0.5,
        ..Default::default()
    });
    let mut px = vec![0u8, 100, 200, 255];
    off.apply(&mut px, 1.5, &mut rng);
    assert_eq!(px, vec![0, 150, 255, 255]);
    assert!(CameraNoise::new(&SimToRealConfig::default()).is_off());
}

#[test]
fn sim_to_real_options_are_validated_by_name() {
    let cases: [(&str, SimToRealConfig); 4] = [
        (
            "actuator_delay_steps",
            SimToRealConfig {
                actuator_delay_steps: 5000,
                ..Default::default()
            },
        ),
        (
            "camera_noise_std",
            SimToRealConfig {
                camera_noise_std: -0.1,
                ..Default::default()
            },
        ),
        (
            "lidar_dropout_prob",
            SimToRealConfig {
                lidar_dropout_prob: 1.5,
                ..Default::default()
            },
        ),
        (
            "camera_gain_spread",
            SimToRealConfig {
                camera_gain_spread: f32::NAN,
                ..Default::default()
            },
        ),
    ];
    for (name, cfg) in cases {
        let msg = cfg.validate().unwrap_err().to_string();
        assert!(msg.contains(name), "{name}: {msg}");
    }
    SimToRealConfig::default().validate().unwrap();
}

// ------------------------------------------------------------------------ speed profile

#[test]
fn speed_profile_caps_lateral_acceleration_and_brakes_ahead() {
    // Hand cases: a 2 m radius at 2 m/s^2 allows 2 m/s; a straight gives the cap.
    assert!((corner_speed(0.5, 2.0, 5.0) - 2.0).abs() < 1e-12);
    assert_eq!(corner_speed(0.0, 2.0, 5.0), 5.0);
    assert_eq!(corner_speed(-0.5, 2.0, 5.0), corner_speed(0.5, 2.0, 5.0));
    let p = SpeedProfileParams {
        lateral_accel_mps2: 1.0,
        brake_decel_mps2: 6.0,
        ..Default::default()
    };
    // A 1 m radius corner (1 m/s) 2 m ahead: sqrt(1 + 2 * 6 * 2) = 5 m/s now.
    let limit = speed_limit_ahead([(0.0, 0.0), (2.0, 1.0)], 10.0, &p);
    assert!((limit - 5.0).abs() < 1e-12, "{limit}");
    // On a ring of radius 5 m: sqrt(a_lat R).
    let ring = common::ring(5.0, 1.0, 400);
    let p = SpeedProfileParams {
        lateral_accel_mps2: 2.0,
        ..Default::default()
    };
    for s in [0.0, 7.3, 20.0] {
        let v = centerline_speed_limit(&ring, s, 5.0, &p);
        assert!((v / 10f64.sqrt() - 1.0).abs() < 0.005, "s {s}: {v}");
    }
}

// ------------------------------------------------------------------ in the environment

mod env_level {
    use super::*;
    use racesim::batch::{AutoReset, Batch, ObsBuffers, StepBuffers};
    use racesim::env::{Env, EnvConfig, EnvInfo, ObsSlot, Sensors, World, STATE_DIM};
    use racesim::scenario::{ScenarioConfig, ScenarioKind, StartMode};
    use std::sync::Arc;

    fn ring_config(model: VehicleModel, s2r: SimToRealConfig) -> EnvConfig {
        let mut scenario = ScenarioConfig::preset(ScenarioKind::Single);
        scenario.start = StartMode::Random;
        let mut cfg = EnvConfig {
            scenario,
            vehicle_model: model,
            sim_to_real: s2r,
            sensors: Sensors {
                lidar: true,
                camera: true,
                occupancy: false,
            },
            ..Default::default()
        };
        cfg.lidar.num_rays = 61;
        cfg.lidar.noise_std_m = 0.0;
        cfg
    }

    fn world(cfg: EnvConfig) -> World {
        World::new(Arc::new(common::ring(10.0, 1.5, 720)), cfg).expect("world")
    }

    fn noisy() -> SimToRealConfig {
        SimToRealConfig {
            actuator_delay_steps: 3,
            lidar_dropout_prob: 0.05,
            camera_noise_std: 5.0,
            camera_gain_spread: 0.2,
        }
    }

    /// Drives one env with `controls`, returning the ego after each agent step.
    fn drive(world: &World, seed: u64, controls: &[Control]) -> Vec<CarState> {
        let mut env = Env::new(world, seed, 0).unwrap();
        controls
            .iter()
            .map(|&c| {
                let out = env.step(world, c).expect("finite state");
                assert!(!out.terminated, "the car stays on the ring");
                env.cars()[0]
            })
            .collect()
    }

    /// Commands that keep a car on the 10 m ring (its curvature needs a steering command
    /// of about 0.08) while speed and steering keep changing.
    fn commands(n: usize) -> Vec<Control> {
        (0..n)
            .map(|k| Control {
                motor: 0.4 + 0.2 * (k as f32 * 0.01).sin(),
                steer: 0.08 + 0.06 * (k as f32 * 0.05).cos(),
            })
            .collect()
    }

    #[test]
    fn default_environment_moves_the_kinematic_car_bit_for_bit() {
        let cfg = ring_config(VehicleModel::Kinematic, SimToRealConfig::default());
        assert_eq!(EnvConfig::default().vehicle_model, VehicleModel::Kinematic);
        assert_eq!(EnvConfig::default().sim_to_real, SimToRealConfig::default());
        let w = world(cfg.clone());
        let env = Env::new(&w, 5, 0).unwrap();
        let mut car = env.cars()[0];
        let cmds = commands(300);
        for (c, got) in cmds.iter().zip(drive(&w, 5, &cmds)) {
            car.step(c.clipped(&cfg.vehicle), &cfg.vehicle, DT_S);
            assert_eq!(car, got, "the env's car is CarState::step's, bit for bit");
        }
    }

    #[test]
    fn actuator_delay_shifts_the_commands_by_n_physics_steps() {
        let n = 7;
        let delayed = world(ring_config(
            VehicleModel::SingleTrack(SingleTrackParams::default()),
            SimToRealConfig {
                actuator_delay_steps: n,
                ..Default::default()
            },
        ));
        let plain = world(ring_config(
            VehicleModel::SingleTrack(SingleTrackParams::default()),
            SimToRealConfig::default(),
        ));
        let cmds = commands(200);
        let mut shifted = vec![ActuatorDelay::idle(&VehicleParams::default()); n as usize];
        shifted.extend_from_slice(&cmds);
        // The delayed car at step k applies the command of step k - n (idle before).
        let a = drive(&delayed, 3, &cmds);
        let b = drive(&plain, 3, &shifted);
        assert_eq!(a[..], b[..cmds.len()]);
        assert_ne!(a, drive(&plain, 3, &cmds));
    }

    fn observe(env: &mut Env, w: &World, lidar: &mut [f32], camera: &mut [u8]) {
        env.observe(
            w,
            ObsSlot {
                lidar,
                camera,
                occupancy: &mut [],
                state: &mut [],
            },
        );
    }

    #[test]
    fn noise_changes_no_start_and_no_motion() {
        let model = VehicleModel::SingleTrack(SingleTrackParams::default());
        let quiet = world(ring_config(model.clone(), SimToRealConfig::default()));
        let mut noisy_cfg = ring_config(
            model,
            SimToRealConfig {
                actuator_delay_steps: 0,
                ..noisy()
            },
        );
        noisy_cfg.lidar.noise_std_m = 0.01;
        let loud = world(noisy_cfg);
        let (mut a, mut b) = (
            Env::new(&quiet, 8, 2).unwrap(),
            Env::new(&loud, 8, 2).unwrap(),
        );
        let (mut la, mut ca) = (vec![0.0f32; 61], vec![0u8; 64 * 64 * 3]);
        let (mut lb, mut cb) = (la.clone(), ca.clone());
        for episode in 0..3 {
            assert_eq!(a.cars(), b.cars(), "episode {episode}: same start");
            for c in commands(50) {
                a.step(&quiet, c).expect("finite state");
                b.step(&loud, c).expect("finite state");
                observe(&mut a, &quiet, &mut la, &mut ca);
                observe(&mut b, &loud, &mut lb, &mut cb);
            }
            assert_eq!(a.cars(), b.cars(), "episode {episode}: same motion");
            assert!(la != lb && ca != cb, "the noisy sensors differ");
            a.reset(&quiet, None).unwrap();
            b.reset(&loud, None).unwrap();
        }
    }

    #[test]
    fn single_track_state_reports_its_yaw_rate() {
        let w = world(ring_config(
            VehicleModel::SingleTrack(SingleTrackParams::default()),
            SimToRealConfig::default(),
        ));
        let mut env = Env::new(&w, 1, 0).unwrap();
        for c in commands(100) {
            env.step(&w, c).expect("finite state");
        }
        let mut state = vec![0.0f32; STATE_DIM];
        env.observe(
            &w,
            ObsSlot {
                lidar: &mut vec![0.0; 61],
                camera: &mut vec![0u8; 64 * 64 * 3],
                occupancy: &mut [],
                state: &mut state,
            },
        );
        let car = env.cars()[0];
        assert_eq!(state[5], car.yaw_rate as f32);
        assert!(car.yaw_rate.abs() > 0.1 && car.slip != 0.0, "{car:?}");
    }

    fn rollout(threads: usize) -> (Vec<f32>, Vec<u8>, Vec<f32>, Vec<f32>) {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut cfg = ring_config(
                VehicleModel::SingleTrack(SingleTrackParams::default()),
                noisy(),
            );
            cfg.lidar.noise_std_m = 0.01;
            cfg.action_repeat = 4;
            let n = 13;
            let mut b = Batch::new(
                Arc::new(common::ring(10.0, 1.5, 720)),
                cfg,
                n,
                77,
                AutoReset::NextStep,
            )
            .unwrap();
            let (mut lidar, mut camera, mut state) = (
                vec![0.0f32; n * 61],
                vec![0u8; n * 64 * 64 * 3],
                vec![0.0f32; n * STATE_DIM],
            );
            let (mut reward, mut term, mut trunc) = (vec![0.0; n], vec![false; n], vec![false; n]);
            let mut info = vec![EnvInfo::default(); n];
            let mut rewards = Vec::new();
            for t in 0..120 {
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
                            camera: Some(&mut camera),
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
                rewards.extend_from_slice(&reward);
            }
            (lidar, camera, state, rewards)
        })
    }

    #[test]
    fn single_track_with_noise_and_delay_is_bit_identical_across_thread_counts() {
        let one = rollout(1);
        assert!(one == rollout(2), "1 vs 2 threads");
        assert!(one == rollout(3), "1 vs 3 threads");
    }
}

// ------------------------------------------------------------------- drivers on every model

mod laps_helpers {
    use super::*;
    use racesim::drivers::{Driver, DriverKind};
    use racesim::env::{Env, EnvConfig, Sensors, World};
    use racesim::scenario::{ScenarioConfig, ScenarioKind, StartMode};
    use racesim::track::Track;
    use std::sync::Arc;

    /// One lap from the grid with `kind` driving the ego (deciding every physics step, with a
    /// LiDAR scan when it needs one): the lap time, or why there is none.
    pub fn lap(track: &Arc<Track>, kind: &DriverKind, model: &VehicleModel) -> Result<f64, String> {
        let mut scenario = ScenarioConfig::preset(ScenarioKind::Single);
        scenario.start = StartMode::Grid;
        let cfg = EnvConfig {
            scenario,
            vehicle_model: model.clone(),
            sensors: Sensors {
                lidar: kind.needs_scan(),
                camera: false,
                occupancy: false,
            },
            max_episode_steps: 4000,
            ..Default::default()
        };
        let world = World::new(track.clone(), cfg).unwrap();
        let mut env = Env::new(&world, 0, 0).unwrap();
        let mut driver = Driver::new(kind.clone());
        loop {
            let control = env.decide(&world, 0, &mut driver, DT_S as f32);
            let out = env.step(&world, control).expect("finite state");
            let info = env.info(&world);
            if info.laps >= 1 {
                return Ok(info.last_lap_time_s);
            }
            if out.terminated {
                return Err(format!("collision at {:.0}%", 100.0 * info.progress));
            }
            if out.truncated {
                return Err(format!("no lap in 40 s ({:.0}%)", 100.0 * info.progress));
            }
        }
    }
}

mod laps {
    use super::laps_helpers::lap;
    use super::*;
    use racesim::drivers::DriverKind;
    use racesim::track::{list_shipped, Track};
    use std::sync::Arc;

    #[test]
    fn drivers_lap_every_shipped_track_with_every_model() {
        let models = [
            VehicleModel::Kinematic,
            VehicleModel::SingleTrack(SingleTrackParams::default()),
            VehicleModel::SingleTrackDrift(Default::default()),
        ];
        let mut failures = Vec::new();
        for name in list_shipped() {
            let track = Arc::new(Track::shipped(name).unwrap());
            for driver in ["pure-pursuit", "waypoint-follower", "follow-the-gap"] {
                let kind: DriverKind = driver.parse().unwrap();
                let times: Vec<String> = models
                    .iter()
                    .map(|m| match lap(&track, &kind, m) {
                        Ok(t) => format!("{t:.2} s"),
                        Err(e) => {
                            failures.push(format!("{name} {driver} {}: {e}", m.name()));
                            e
                        }
                    })
                    .collect();
                eprintln!("| {name} | {driver} | {} |", times.join(" | "));
            }
        }
        assert!(failures.is_empty(), "{failures:#?}");
    }
}

mod low_grip {
    use super::laps_helpers::lap;
    use super::*;
    use racesim::drivers::{Driver, DriverInput, DriverKind, PurePursuitParams};
    use racesim::track::{list_shipped, Track};
    use racesim::vehicle::single_track_drift::SingleTrackDriftParams;
    use racesim::vehicle::speed_profile::centerline_curvature;
    use std::sync::Arc;

    fn drift(friction: f64) -> VehicleModel {
        let mut p = SingleTrackDriftParams::default();
        p.set("friction", friction).unwrap();
        VehicleModel::SingleTrackDrift(p)
    }

    #[test]
    fn centerline_drivers_plan_corner_speeds_for_the_drift_cars_friction() {
        // Pure pursuit asking for 5 m/s, 1 m before the tightest corner of `training`: the
        // kinematic car keeps 5 m/s (and so does the dry drift car: 80% of its mu g allows it
        // there); the drift car's driver plans the corner for 80% of its tires' mu g, so on a
        // damp (friction 0.7) and a wet (0.4) track it asks for what the profile of that
        // friction limit allows, less on the wetter one.
        let track = Track::shipped("training").unwrap();
        let s_corner = (0..2000)
            .map(|i| track.length_m() * i as f64 / 2000.0)
            .max_by(|a, b| {
                let k = |s: f64| centerline_curvature(&track, s, 0.5).abs();
                k(*a).total_cmp(&k(*b))
            })
            .unwrap();
        let s = s_corner - 1.0;
        let (q, yaw) = track.pose_at(s);
        let car = CarState {
            speed: 5.0,
            ..CarState::at(q.x as f64, q.y as f64, yaw as f64)
        };
        let vehicle = VehicleParams::default();
        let lidar = LidarConfig::default();
        let kind = DriverKind::PurePursuit(PurePursuitParams {
            speed_mps: 5.0,
            ..Default::default()
        });
        let motor = |model: &VehicleModel| {
            Driver::new(kind.clone())
                .act(&DriverInput {
                    track: &track,
                    car: &car,
                    s_m: s,
                    scan: None,
                    lidar: &lidar,
                    vehicle: &vehicle,
                    vehicle_model: model,
                    dt_s: DT_S as f32,
                })
                .motor
        };
        let planned = |friction: f64| {
            let mu_g = friction * racesim::config::GRAVITY_MPS2;
            centerline_speed_limit(
                &track,
                s,
                5.0,
                &SpeedProfileParams::for_friction_limit(mu_g),
            ) as f32
                / 5.0
        };
        let (kinematic, dry, damp, wet) = (
            motor(&VehicleModel::Kinematic),
            motor(&drift(1.0489)),
            motor(&drift(0.7)),
            motor(&drift(0.4)),
        );
        eprintln!(
            "motor before the corner: kinematic {kinematic}, dry {dry}, damp {damp}, wet {wet}"
        );
        assert_eq!((kinematic, dry), (1.0, 1.0));
        assert!(wet < 0.8 * damp && damp < 1.0, "damp {damp}, wet {wet}");
        assert!((damp - planned(0.7)).abs() < 1e-6 && (wet - planned(0.4)).abs() < 1e-6);
    }

    #[test]
    fn centerline_drivers_lap_every_shipped_track_on_a_wet_drift_car() {
        let (wet, dry) = (drift(0.4), drift(1.0489));
        let mut failures = Vec::new();
        for name in list_shipped() {
            let track = Arc::new(Track::shipped(name).unwrap());
            for driver in ["pure-pursuit", "waypoint-follower"] {
                let kind: DriverKind = driver.parse().unwrap();
                match (lap(&track, &kind, &wet), lap(&track, &kind, &dry)) {
                    (Ok(w), Ok(d)) => {
                        eprintln!("{name} {driver}: wet {w:.2} s, dry {d:.2} s");
                        if w <= d {
                            failures.push(format!("{name} {driver}: wet {w} s, dry {d} s"));
                        }
                    }
                    (w, d) => failures.push(format!("{name} {driver}: wet {w:?}, dry {d:?}")),
                }
            }
        }
        assert!(failures.is_empty(), "{failures:#?}");
    }
}
