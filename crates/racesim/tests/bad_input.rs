//! Bad input to the simulator's entry points (reset poses, builds under interruption, physics
//! that cannot be integrated, scenarios and options that make no sense), checked against
//! hand-computed cases and, with extreme floats or parameters, for never panicking and never
//! returning a state that is not finite.

mod common;

use std::f64::consts::{FRAC_PI_2, PI, TAU};
use std::sync::Arc;

use proptest::prelude::*;
use racesim::batch::{AutoReset, Batch, ObsBuffers, StepBuffers};
use racesim::camera::Camera;
use racesim::config::{CameraConfig, LidarConfig, RewardConfig, SingleTrackParams};
use racesim::drivers::DriverKind;
use racesim::env::{
    CollisionMode, Env, EnvConfig, EnvInfo, Sensors, World, POSE_OFF_TRACK_TOLERANCE_M, STATE_DIM,
};
use racesim::interrupt;
use racesim::lidar::Lidar;
use racesim::scenario::{ScenarioConfig, ScenarioKind, StartMode};
use racesim::track::checks::MAX_COORDINATE_M;
use racesim::track::format::parse_toml;
use racesim::track::Track;
use racesim::vehicle::{CarState, Control, VehicleModel};
use racesim::SimError;
use racesim::Vector;

const R: f64 = 10.0;
const HALF_WIDTH: f32 = 1.5;

fn world() -> World {
    let track = Arc::new(common::ring(R as f32, HALF_WIDTH, 360));
    let cfg = EnvConfig {
        sensors: Sensors {
            lidar: false,
            camera: false,
            occupancy: false,
        },
        ..Default::default()
    };
    World::new(track, cfg).expect("world")
}

/// A car at rest at polar angle `theta` and radius `r` on the ring, heading `yaw`.
fn car(r: f64, theta: f64, yaw: f64) -> CarState {
    CarState::at(r * theta.cos(), r * theta.sin(), yaw)
}

fn reset_err(w: &World, c: CarState) -> String {
    let mut env = Env::new(w, 0, 0).unwrap();
    match env.reset(w, Some(&[c])) {
        Err(e) => e.to_string(),
        Ok(()) => panic!("{c:?} was accepted"),
    }
}

#[test]
fn a_pose_off_the_track_is_refused_naming_how_far() {
    let w = world();
    // The ring's outer edge is at 11.5 m: 11.9 m is within the tolerance, 13 m is 1.5 m out.
    let mut env = Env::new(&w, 0, 0).unwrap();
    env.reset(&w, Some(&[car(R + 1.9, 0.0, FRAC_PI_2)]))
        .unwrap();
    let m = reset_err(&w, car(R + 3.0, 0.0, FRAC_PI_2));
    assert!(
        m.contains("car 0") && m.contains("outside the track"),
        "{m}"
    );
    assert!(m.contains("1.50 m outside"), "{m}");
    assert!(m.contains(&POSE_OFF_TRACK_TOLERANCE_M.to_string()), "{m}");
    // The infield, inside the inner wall at 8.5 m.
    let m = reset_err(&w, car(5.0, 1.0, 0.0));
    assert!(m.contains("3.50 m outside"), "{m}");
}

#[test]
fn poses_beyond_the_coordinate_bound_or_not_finite_are_refused() {
    let w = world();
    for (x, needle) in [(1e20, "1e20"), (-2.0 * MAX_COORDINATE_M, "-200000")] {
        let m = reset_err(&w, CarState::at(x, 0.0, 0.0));
        assert!(m.contains(needle) && m.contains("100000"), "{m}");
    }
    assert!(reset_err(&w, CarState::at(f64::NAN, 0.0, 0.0)).contains("NaN"));
    assert!(reset_err(&w, car(R, 0.0, f64::INFINITY)).contains("yaw inf"));
    let mut fast = car(R, 0.0, FRAC_PI_2);
    fast.speed = 1e30;
    let m = reset_err(&w, fast);
    assert!(
        m.contains("speed 1e30") && m.contains("top speed") || m.contains("limits"),
        "{m}"
    );
}

#[test]
fn reset_wraps_the_yaw_into_the_half_open_circle() {
    let w = world();
    let mut env = Env::new(&w, 0, 0).unwrap();
    for (yaw, wrapped) in [
        (4.0 * PI + 0.25, 0.25),
        (-3.0 * PI, PI),
        (PI, PI),
        (-PI + 0.5, -PI + 0.5),
        (
            1e6,
            1e6f64.rem_euclid(TAU)
                - if 1e6f64.rem_euclid(TAU) > PI {
                    TAU
                } else {
                    0.0
                },
        ),
    ] {
        env.reset(&w, Some(&[car(R, 0.0, yaw)])).unwrap();
        let got = env.cars()[0].yaw;
        assert!((-PI..=PI).contains(&got), "{yaw} -> {got}");
        assert!(
            (got - wrapped).abs() < 1e-9,
            "{yaw} -> {got}, expected {wrapped}"
        );
    }
}

fn extreme_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        Just(f64::MAX),
        Just(1e20),
        Just(-0.0),
        Just(MAX_COORDINATE_M),
        -20.0f64..20.0,
        any::<f64>(),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    #[test]
    fn reset_poses_with_extreme_floats_are_refused_or_give_a_finite_state(
        x in extreme_f64(), y in extreme_f64(), yaw in extreme_f64(), speed in extreme_f64(),
    ) {
        let w = world();
        let mut env = Env::new(&w, 0, 0).unwrap();
        let c = CarState { speed, ..CarState::at(x, y, yaw) };
        if env.reset(&w, Some(&[c])).is_ok() {
            let s = env.cars()[0];
            prop_assert!(s.x.is_finite() && s.y.is_finite() && (-PI..=PI).contains(&s.yaw));
        }
    }
}

// ---------- interrupting long builds ----------

#[test]
fn an_interrupt_stops_the_camera_and_lidar_builds() {
    let track = common::ring(R as f32, HALF_WIDTH, 360);
    // A camera setting no other test builds, so the per-process cache cannot answer it.
    let cfg = CameraConfig {
        visibility_rays: 77,
        ..Default::default()
    };
    let r = interrupt::with_check(|| true, || Camera::new(&track, cfg.clone()));
    assert!(matches!(r, Err(SimError::Interrupted)), "{:?}", r.err());
    let r = interrupt::with_check(|| true, || Lidar::new(&track, LidarConfig::default()));
    assert!(matches!(r, Err(SimError::Interrupted)), "{:?}", r.err());
    // Without an interrupt both build, and an interrupted build left nothing behind.
    let calls = std::rc::Rc::new(std::cell::Cell::new(0));
    let c = calls.clone();
    let cam = interrupt::with_check(
        move || {
            c.set(c.get() + 1);
            false
        },
        || Camera::new(&track, cfg),
    );
    assert!(cam.is_ok());
    assert!(calls.get() >= 1, "the camera build polled");
    Lidar::new(&track, LidarConfig::default()).unwrap();
}

// ---------- sizes ----------

#[test]
fn a_batch_too_large_for_the_machine_is_refused_saying_how_much() {
    let track = Arc::new(common::ring(R as f32, HALF_WIDTH, 360));
    let e = Batch::new(
        track,
        EnvConfig::default(),
        1_000_000_000,
        0,
        AutoReset::NextStep,
    )
    .err()
    .expect("a billion environments do not fit");
    let m = e.to_string();
    assert!(m.contains("num_envs = 1000000000 needs about"), "{m}");
    assert!(m.contains("TB") && m.contains("memory"), "{m}");
}

#[test]
fn lidar_sizes_beyond_their_bounds_are_refused() {
    let track = common::ring(R as f32, HALF_WIDTH, 360);
    for (cfg, needle) in [
        (
            LidarConfig {
                num_rays: 1 << 40,
                ..Default::default()
            },
            "1..=65536",
        ),
        (
            LidarConfig {
                max_range_m: 1e30,
                ..Default::default()
            },
            "max_range_m",
        ),
        (
            LidarConfig {
                max_range_m: f32::NAN,
                ..Default::default()
            },
            "max_range_m",
        ),
    ] {
        let e = Lidar::new(&track, cfg).expect_err("refused");
        assert!(e.to_string().contains(needle), "{e}");
    }
}

/// A square circuit 150 km on a side, 20 m wide (10 m each side of the centerline).
fn huge_square() -> racesim::track::Track {
    let h = 0.75 * MAX_COORDINATE_M;
    parse_toml(
        &format!(
            "centerline = [[{:?}, {:?}, 10, 10], [{h:?}, {:?}, 10, 10], [{h:?}, {h:?}, 10, 10], [{:?}, {h:?}, 10, 10]]\n",
            -h, -h, -h, -h
        ),
        "huge",
    )
    .unwrap()
}

#[test]
fn a_huge_track_gets_an_exact_lidar_on_coarser_cells_and_a_clear_camera_refusal() {
    let track = huge_square();
    let lidar = Lidar::new(&track, LidarConfig::default()).unwrap();
    // Mid-straight on the bottom side heading +x. The offset walls put each corner 10 m out
    // along the corner's diagonal normal, so the straight walls run 10 cos(45 deg) = 7.07 m
    // to the left and right (hand-computed; the rays at +-90 degrees are perpendicular).
    let y = -0.75 * MAX_COORDINATE_M as f32;
    let mut out = vec![0.0f32; lidar.config().num_rays];
    lidar.scan(Vector::new(0.0, y), 0.0, &[], &mut out);
    let angles = lidar.ray_angles();
    let side = 10.0 * std::f32::consts::FRAC_1_SQRT_2;
    for (target, expected) in [(FRAC_PI_2 as f32, side), (-FRAC_PI_2 as f32, side)] {
        let i = angles
            .iter()
            .enumerate()
            .min_by(|a, b| (a.1 - target).abs().total_cmp(&(b.1 - target).abs()))
            .unwrap()
            .0;
        let off = (angles[i] - target).abs();
        // Off the exact perpendicular by `off`: the range is 10 / cos(off).
        let want = expected / off.cos();
        assert!(
            (out[i] - want).abs() < 0.02,
            "ray {i}: {} vs {want}",
            out[i]
        );
    }
    let e = Camera::new(&track, CameraConfig::default()).expect_err("refused");
    assert!(e.to_string().contains("visibility grid"), "{e}");
}

// ---------- stepping past the end of an episode ----------

fn step_all(b: &mut Batch, state: &mut [f32], out: &mut StepOut) -> Result<(), SimError> {
    let n = b.num_envs();
    b.step(
        &vec![0.3f32; 2 * n],
        StepBuffers {
            obs: ObsBuffers {
                state: Some(state),
                ..Default::default()
            },
            reward: &mut out.reward,
            terminated: &mut out.term,
            truncated: &mut out.trunc,
            info: &mut out.info,
            final_obs: ObsBuffers::default(),
            final_info: None,
        },
    )
}

struct StepOut {
    reward: Vec<f32>,
    term: Vec<bool>,
    trunc: Vec<bool>,
    info: Vec<EnvInfo>,
}

#[test]
fn with_autoreset_disabled_a_finished_environment_must_be_reset_before_stepping() {
    let track = Arc::new(common::ring(R as f32, HALF_WIDTH, 360));
    let cfg = EnvConfig {
        max_episode_steps: 10,
        action_repeat: 5,
        sensors: Sensors {
            lidar: false,
            camera: false,
            occupancy: false,
        },
        ..Default::default()
    };
    let mut b = Batch::new(track, cfg, 2, 0, AutoReset::Disabled).unwrap();
    let mut state = vec![0.0f32; 2 * STATE_DIM];
    let mut out = StepOut {
        reward: vec![0.0; 2],
        term: vec![false; 2],
        trunc: vec![false; 2],
        info: vec![EnvInfo::default(); 2],
    };
    // Two agent steps of 5 physics steps reach the 10-step limit.
    step_all(&mut b, &mut state, &mut out).unwrap();
    step_all(&mut b, &mut state, &mut out).unwrap();
    assert_eq!(out.trunc, vec![true, true]);
    let before: Vec<CarState> = b.envs().iter().map(|e| e.cars()[0]).collect();
    let e = step_all(&mut b, &mut state, &mut out).expect_err("stepping a finished episode");
    assert!(matches!(e, SimError::ResetNeeded(_)), "{e}");
    assert!(e.to_string().contains("2 environment(s)") && e.to_string().contains("0, 1"));
    let after: Vec<CarState> = b.envs().iter().map(|e| e.cars()[0]).collect();
    assert_eq!(before, after, "a refused step moves nothing");
    // Resetting env 0 only: env 1 still blocks the step, naming it alone.
    let mut info = vec![EnvInfo::default(); 2];
    b.reset(
        None,
        Some(&[true, false]),
        None,
        ObsBuffers {
            state: Some(&mut state),
            ..Default::default()
        },
        &mut info,
    )
    .unwrap();
    let e = step_all(&mut b, &mut state, &mut out).expect_err("env 1 is still finished");
    assert!(
        e.to_string()
            .contains("1 environment(s) finished their episode (1)"),
        "{e}"
    );
    b.reset(
        None,
        None,
        None,
        ObsBuffers {
            state: Some(&mut state),
            ..Default::default()
        },
        &mut info,
    )
    .unwrap();
    step_all(&mut b, &mut state, &mut out).unwrap();
}

// ---------- physics that cannot be integrated (issue 25, item 1) ----------

/// The single-track model with `params` overridden, on the default car.
fn single_track(params: &[(&str, f64)]) -> EnvConfig {
    let mut p = SingleTrackParams::default();
    for (name, v) in params {
        p.set(name, *v).unwrap();
    }
    EnvConfig {
        vehicle_model: VehicleModel::SingleTrack(p),
        sensors: Sensors {
            lidar: false,
            camera: false,
            occupancy: false,
        },
        collision: CollisionMode::Contact,
        ..Default::default()
    }
}

/// The drive: full throttle, steering +1 and -1 in turn every 20 agent steps.
fn weave(t: usize) -> Control {
    Control {
        motor: 1.0,
        steer: if (t / 20).is_multiple_of(2) {
            1.0
        } else {
            -1.0
        },
    }
}

#[test]
fn single_track_parameters_that_rk4_cannot_integrate_are_refused_naming_the_fix() {
    let track = Arc::new(common::ring(100.0, 40.0, 720));
    // The friction 30, and other members of the class: each makes a tire mode too
    // fast for RK4 at 0.01 s (or, for the switch speed, runs the tire model where it is).
    for (params, named) in [
        (vec![("friction", 30.0)], "friction 30"),
        (vec![("friction", 2.0)], "friction 2"),
        (vec![("yaw_inertia_kgm2", 1e-4)], "yaw_inertia_kgm2 0.0001"),
        (
            vec![("cornering_stiffness_front_per_rad", 80.0)],
            "front_per_rad 80",
        ),
        (vec![("mass_kg", 1e300)], "mass_kg"),
        (
            vec![("kinematic_below_mps", 0.1)],
            "kinematic_below_mps 0.1",
        ),
    ] {
        let e = World::new(track.clone(), single_track(&params))
            .err()
            .unwrap_or_else(|| panic!("{params:?} was accepted"));
        let m = e.to_string();
        for needle in [named, "cannot be integrated", "0.01 s", "RK4", "per step"] {
            assert!(m.contains(needle), "{needle:?} not in {m}");
        }
    }
    // Where raising the switch speed helps, the message says how far; that value passes.
    let m = World::new(track.clone(), single_track(&[("friction", 2.0)]))
        .err()
        .unwrap()
        .to_string();
    let at = m.find("to at least ").expect("a switch speed") + "to at least ".len();
    let v: f64 = m[at..].split(' ').next().unwrap().parse().unwrap();
    assert!(v > 0.5 && v < 5.0, "{m}");
    World::new(
        track.clone(),
        single_track(&[("friction", 2.0), ("kinematic_below_mps", v)]),
    )
    .expect("the suggested switch speed integrates");
    // The F1TENTH defaults and the documented range pass.
    World::new(track.clone(), single_track(&[])).expect("defaults");
    World::new(track, single_track(&[("friction", 1.1)])).expect("friction 1.1");
}

#[test]
fn the_kinematic_car_may_not_outrun_the_collision_test() {
    let track = Arc::new(common::ring(100.0, 40.0, 720));
    let mut cfg = EnvConfig::default();
    cfg.vehicle.max_speed_mps = 100.0; // 1 m per physics step, longer than the 0.58 m car
    let m = World::new(track, cfg).err().expect("refused").to_string();
    assert!(
        m.contains("max_speed_mps 100") && m.contains("at most 58"),
        "{m}"
    );
}

/// A world built without validation (its fields are public): what a model that diverges does
/// to a step, whatever the checks before it.
fn unchecked_world(cfg: EnvConfig) -> World {
    let track = Arc::new(Track::load("training").unwrap());
    World {
        state_bounds: racesim::env::state_limits(&cfg, &track),
        track,
        cfg,
        lidar: None,
        camera: None,
        occupancy: None,
    }
}

#[test]
fn a_step_whose_state_is_not_finite_is_an_error_naming_the_car_and_the_state() {
    // The case, the parameter check bypassed: the ego blows up within 60 steps.
    let w = unchecked_world(single_track(&[("friction", 30.0)]));
    let mut env = Env::new(&w, 0, 0).unwrap();
    let mut failed = None;
    for t in 0..200 {
        match env.step(&w, weave(t)) {
            Ok(out) => assert!(!out.terminated && !out.truncated, "ended at step {t}"),
            Err(e) => {
                failed = Some((t, e));
                break;
            }
        }
        let c = env.cars()[0];
        assert!(
            c.yaw_rate.abs() < 100.0 && c.slip.abs() < 2.0,
            "step {t} returned {c:?}"
        );
    }
    let (t, e) = failed.expect("the state never left the finite range");
    assert!(t < 60, "refused only at step {t}");
    assert!(matches!(e, SimError::NonFinite(_)), "{e}");
    let m = e.to_string();
    for needle in [
        "car 0 (the ego",
        "single_track",
        "is outside [",
        "slip_rad",
        "reset it",
    ] {
        assert!(m.contains(needle), "{needle:?} not in {m}");
    }
    let inner = m.strip_prefix("state not finite: ").unwrap();
    assert_eq!(
        e.in_env(3).to_string(),
        format!("state not finite: env 3: {inner}")
    );
}

#[test]
fn an_opponent_whose_state_is_not_finite_is_named() {
    // The ego creeps (0.025 m/s, the kinematic branch); the waypoint follower speeds up
    // through the tire model, which blows up with friction 30.
    let w = unchecked_world(EnvConfig {
        scenario: ScenarioConfig::preset(ScenarioKind::HeadToHead),
        ..single_track(&[("friction", 30.0)])
    });
    let mut env = Env::new(&w, 0, 0).unwrap();
    let creep = Control {
        motor: 0.005,
        steer: 0.0,
    };
    let e = (0..500)
        .find_map(|_| env.step(&w, creep).err())
        .expect("the opponent's state never left the finite range");
    let m = e.to_string();
    assert!(m.contains("car 1 (opponent 1"), "{m}");
}

#[test]
fn a_batch_ends_the_episode_an_error_ended() {
    // Batch::new validates, so the batch's part is checked on what it does with the error:
    // SimError::in_env names the environment, NonFinite only.
    let e = SimError::NonFinite("car 0 ...".into()).in_env(7);
    assert_eq!(e.to_string(), "state not finite: env 7: car 0 ...");
    let other = SimError::Config("x".into()).in_env(7);
    assert_eq!(other.to_string(), "invalid config: x");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// Any single-track parameters the checks accept integrate the hard manoeuvres, every
    /// state returned inside the observation's bounds; a car the model itself lets leave them
    /// (a linear tire sliding sideways on ice) is refused, naming it, never returned.
    #[test]
    fn accepted_single_track_parameters_never_return_a_state_outside_its_bounds(
        friction in 0.05f64..3.0,
        csf in 0.5f64..30.0,
        csr in 0.5f64..30.0,
        mass in 0.5f64..20.0,
        inertia in 0.005f64..0.5,
        switch in 0.05f64..3.0,
    ) {
        let cfg = single_track(&[
            ("friction", friction),
            ("cornering_stiffness_front_per_rad", csf),
            ("cornering_stiffness_rear_per_rad", csr),
            ("mass_kg", mass),
            ("yaw_inertia_kgm2", inertia),
            ("kinematic_below_mps", switch),
        ]);
        let track = Arc::new(common::ring(100.0, 40.0, 720));
        if let Ok(w) = World::new(track, cfg) {
            for pattern in 0..4 {
                let mut env = Env::new(&w, pattern, 0).unwrap();
                let mut rng = racesim::rng::Rng::new(pattern, 1);
                for t in 0..300 {
                    match env.step(&w, manoeuvre(pattern, t, &mut rng)) {
                        Ok(_) => {
                            let c = env.cars()[0];
                            let v = [c.x, c.y, c.yaw, c.speed, c.steer, c.yaw_rate, c.slip];
                            for (k, x) in v.into_iter().enumerate() {
                                let (lo, hi) = w.state_bounds[k];
                                prop_assert!(x >= lo && x <= hi, "{k}: {c:?}");
                            }
                        }
                        // A car the model lets spin out (a linear tire on ice): refused, named.
                        Err(e) => {
                            let m = e.to_string();
                            prop_assert!(m.contains("car 0 (the ego") && m.contains("is outside"));
                            env.reset(&w, None).unwrap();
                        }
                    }
                }
            }
        }
    }
}

// ---------- nonsense scenarios and options (issue 25, item 6) ----------

#[test]
fn scenario_and_sensor_values_that_make_no_sense_are_refused() {
    let track = Arc::new(Track::load("training").unwrap());
    let small = Arc::new(common::ring(5.0, 1.0, 120)); // a 31 m lap
    let h2h = || EnvConfig::preset(ScenarioKind::HeadToHead);
    let cases: Vec<(EnvConfig, &[&str])> = vec![
        (
            EnvConfig {
                scenario: ScenarioConfig {
                    opponent_gap_m: 0.0,
                    ..h2h().scenario
                },
                ..h2h()
            },
            &["opponent_gap_m 0", "on top of each other", "at least 0.58"],
        ),
        (
            EnvConfig {
                scenario: ScenarioConfig {
                    opponent_gap_m: 1e30,
                    ..h2h().scenario
                },
                ..h2h()
            },
            &["opponent_gap_m", "lap of track", "at most"],
        ),
        (
            EnvConfig {
                scenario: ScenarioConfig {
                    opponents: vec![DriverKind::WaypointFollower(Default::default()); 15],
                    opponent_gap_m: 3.0,
                    ..h2h().scenario
                },
                ..h2h()
            },
            &["16 cars 3 m apart", "lap of track"],
        ),
        (
            EnvConfig {
                lidar: LidarConfig {
                    noise_std_m: 1e30,
                    ..Default::default()
                },
                sensors: Sensors {
                    lidar: false,
                    camera: true,
                    occupancy: false,
                },
                ..Default::default()
            },
            &["noise_std_m", "[0, 15]"],
        ),
        (
            EnvConfig {
                sim_to_real: racesim::config::SimToRealConfig {
                    camera_noise_std: 1e30,
                    ..Default::default()
                },
                ..Default::default()
            },
            &["camera_noise_std", "[0, 255]"],
        ),
        (
            // 1.0 m - 0.5 m: a drawn gap could put the cars 0.5 m apart, less than a car
            EnvConfig {
                scenario: ScenarioConfig {
                    opponent_gap_m: 1.0,
                    ..h2h().scenario
                },
                ..h2h()
            },
            &[
                "gap_jitter_m 0.5",
                "reach 0.5 m",
                "at most opponent_gap_m - length_m = 0.42",
            ],
        ),
    ];
    for (k, (cfg, needles)) in cases.into_iter().enumerate() {
        let on = if k == 2 { small.clone() } else { track.clone() };
        let m = World::new(on, cfg)
            .err()
            .unwrap_or_else(|| panic!("case {k} accepted"));
        let m = m.to_string();
        for n in needles {
            assert!(m.contains(n), "{n:?} not in {m}");
        }
    }
}

#[test]
fn reward_terms_follow_one_rule_and_the_same_rule_reads_back() {
    let mut r = RewardConfig::default();
    for (name, v, needle) in [
        ("collision_penalty", 5.0, "in [-1000000, 0]"),
        ("progress_scale", -1.0, "in [0, 1000000]"),
        ("progress_scale", 1e30, "in [0, 1000000]"),
        ("steer_change_penalty", -0.1, "in [0, 1000000]"),
        ("collision_penalty", f64::NAN, "collision_penalty"),
    ] {
        let m = r.set(name, v).expect_err("refused").to_string();
        assert!(m.contains(name) && m.contains(needle), "{m}");
    }
    r.set("collision_penalty", -5.0).unwrap();
    let bad = EnvConfig {
        reward: RewardConfig {
            collision_penalty: 5.0,
            ..Default::default()
        },
        ..Default::default()
    };
    assert!(bad
        .validate()
        .unwrap_err()
        .to_string()
        .contains("collision_penalty"));
}

#[test]
fn a_wall_across_the_start_line_is_refused_for_a_grid_start_and_avoided_by_random_ones() {
    let rows: Vec<String> = (0..120)
        .map(|i| {
            let a = TAU * i as f64 / 120.0;
            format!("[{}, {}, 1.5, 1.5]", 20.0 * a.cos(), 20.0 * a.sin())
        })
        .collect();
    // The start line is at (20, 0): a wall across the track there.
    let text = format!(
        "centerline = [{}]\n[[wall]]\npoints = [[18.0, 0.0], [22.0, 0.0]]\n",
        rows.join(", ")
    );
    let track = Arc::new(parse_toml(&text, "blocked").unwrap());
    let grid = EnvConfig {
        scenario: ScenarioConfig {
            start: StartMode::Grid,
            ..ScenarioConfig::preset(ScenarioKind::Single)
        },
        ..Default::default()
    };
    let w = World::new(track.clone(), grid).unwrap();
    let m = Env::new(&w, 0, 0).expect_err("refused").to_string();
    for n in [
        "grid start",
        "blocked",
        "car 0 (the ego)",
        "touches a wall",
        "first step",
    ] {
        assert!(m.contains(n), "{n:?} not in {m}");
    }
    let w = World::new(track.clone(), EnvConfig::default()).unwrap(); // random starts
    for seed in 0..200 {
        let env = Env::new(&w, seed, 0).unwrap();
        let f = env.cars()[0].footprint(&w.cfg.vehicle);
        assert!(
            !racesim::overlap::hits_wall(&track, &f),
            "seed {seed}: {:?}",
            env.cars()[0]
        );
    }
}

/// Hard manoeuvres at full throttle and full lock: the weave, brake-and-turn, random
/// commands, and lock-to-lock at 7 Hz.
fn manoeuvre(pattern: u64, t: usize, rng: &mut racesim::rng::Rng) -> Control {
    let (fast, slow) = (1.0, 0.005);
    match pattern {
        0 => weave(t),
        1 => Control {
            motor: if (t / 150).is_multiple_of(2) {
                fast
            } else {
                slow
            },
            steer: if (t / 75).is_multiple_of(2) {
                1.0
            } else {
                -1.0
            },
        },
        2 => Control {
            motor: rng.range(0.0, 1.0) as f32,
            steer: rng.range(-1.0, 1.0) as f32,
        },
        _ => Control {
            motor: if (t / 100).is_multiple_of(2) {
                fast
            } else {
                slow
            },
            steer: if (t / 7).is_multiple_of(2) { 1.0 } else { -1.0 },
        },
    }
}

#[test]
fn valid_single_track_cars_stay_well_inside_the_state_bounds_the_step_enforces() {
    // The check refuses a step outside the observation's bounds: valid parameters must never
    // come near them (measured: 64% of the yaw-rate bound and 37% of the slip bound at most).
    let track = Arc::new(common::ring(100.0, 40.0, 720));
    for params in [vec![], vec![("friction", 1.1)]] {
        let w = World::new(track.clone(), single_track(&params)).unwrap();
        let (yaw_rate, slip) = (w.state_bounds[5].1, w.state_bounds[6].1);
        let mut worst = (0.0f64, 0.0f64);
        for pattern in 0..4 {
            let mut env = Env::new(&w, pattern, 0).unwrap();
            let mut rng = racesim::rng::Rng::new(pattern, 1);
            for t in 0..3000 {
                env.step(&w, manoeuvre(pattern, t, &mut rng)).unwrap();
                let s = env.cars()[0];
                worst.0 = worst.0.max(s.yaw_rate.abs() / yaw_rate);
                worst.1 = worst.1.max(s.slip.abs() / slip);
            }
        }
        assert!(
            worst.0 < 0.75 && worst.1 < 0.5,
            "{params:?}: {worst:?} of the bounds"
        );
    }
}
