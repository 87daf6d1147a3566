//! Bad input to the simulator's entry points (reset poses, builds under interruption), checked
//! against hand-computed cases and, with extreme floats, for never panicking.

mod common;

use std::f64::consts::{FRAC_PI_2, PI, TAU};
use std::sync::Arc;

use proptest::prelude::*;
use racesim::batch::{AutoReset, Batch, ObsBuffers, StepBuffers};
use racesim::camera::Camera;
use racesim::config::{CameraConfig, LidarConfig};
use racesim::env::{
    Env, EnvConfig, EnvInfo, Sensors, World, POSE_OFF_TRACK_TOLERANCE_M, STATE_DIM,
};
use racesim::interrupt;
use racesim::lidar::Lidar;
use racesim::track::checks::MAX_COORDINATE_M;
use racesim::track::format::parse_toml;
use racesim::vehicle::CarState;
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
