//! Progress, laps and rewards: one lap forward counts once and backward never; a step of known
//! progress earns its share of the progress scale, a collision its penalty, a steering change
//! its weight.

mod common;

use std::sync::Arc;

use racesim::config::RewardConfig;
use racesim::env::{Env, EnvConfig, Sensors, World};
use racesim::progress::ProgressTracker;
use racesim::vehicle::{CarState, Control};
use racesim::Vector;

#[test]
fn one_lap_forward_counts_once_backward_counts_never() {
    let track = common::ring(10.0, 1.0, 720);
    let len = track.length_m();
    let at = |s: f64| {
        let (p, yaw) = track.pose_at(s);
        (p, Vector::new(yaw.cos(), yaw.sin()))
    };
    // Forward: exactly one lap after driving the centerline length once.
    let (p0, _) = at(3.0);
    let mut t = ProgressTracker::new(&track, p0);
    let steps = 2000;
    let mut laps_at = Vec::new();
    for k in 1..=steps + 10 {
        let (p, h) = at(3.0 + len * k as f64 / steps as f64);
        if t.update(&track, p, h, k as f64 * 0.01) {
            laps_at.push(k);
        }
    }
    assert_eq!(t.laps(), 1);
    assert_eq!(
        laps_at,
        vec![steps],
        "the lap completes when the full length is driven"
    );
    assert!((t.last_lap_s() - steps as f64 * 0.01).abs() < 1e-9);
    assert!(!t.wrong_way());

    // Backward over the start line: no lap, wrong-way flagged, negative progress.
    let (p0, _) = at(1.0);
    let mut b = ProgressTracker::new(&track, p0);
    for k in 1..=4000 {
        let (p, h) = at(1.0 - len * 1.5 * k as f64 / 4000.0);
        b.update(&track, p, -h, k as f64 * 0.01);
    }
    assert_eq!(b.laps(), 0);
    assert!(b.wrong_way());
    assert!((b.progress_laps(&track) + 1.5).abs() < 1e-3);

    // Back and forth across the start line many times: never a lap.
    let (p0, _) = at(len - 0.5);
    let mut j = ProgressTracker::new(&track, p0);
    for k in 0..5000 {
        let s = len - 0.5 + (k as f64 * 0.05).sin();
        let (p, h) = at(s);
        j.update(&track, p, h, k as f64 * 0.01);
    }
    assert_eq!(j.laps(), 0);
}

/// A world on the ring (radius 10 m, 1.5 m each side) with `reward`, no sensors, and the
/// ego's rear axle placed on centerline vertex 0 heading along the first segment (+y).
fn reward_world(reward: RewardConfig) -> (World, Env) {
    let track = Arc::new(common::ring(10.0, 1.5, 720));
    let cfg = EnvConfig {
        reward,
        action_repeat: 4,
        sensors: Sensors {
            lidar: false,
            camera: false,
            occupancy: false,
        },
        ..Default::default()
    };
    let world = World::new(track, cfg).unwrap();
    let mut env = Env::new(&world, 0, 0).unwrap();
    let (p0, p1) = (world.track.centerline[0], world.track.centerline[1]);
    let yaw = (p1.y as f64 - p0.y as f64).atan2(p1.x as f64 - p0.x as f64);
    env.reset(&world, Some(&[CarState::at(p0.x as f64, p0.y as f64, yaw)]))
        .unwrap();
    (world, env)
}

#[test]
fn a_step_of_known_progress_earns_progress_scale_per_lap() {
    let (world, mut env) = reward_world(RewardConfig::single_agent());
    let out = env
        .step(
            &world,
            Control {
                motor: 1.0,
                steer: 0.0,
            },
        )
        .expect("finite state");
    // From rest at the 7.5 m/s^2 acceleration limit (the servo asks for (5 - v) / 0.25 s >
    // 18 m/s^2) for 4 x 10 ms, straight: 0.5 * 7.5 * 0.04^2 = 6 mm along the first segment
    // (87 mm long), so 6 mm of progress: 100 * 0.006 / L.
    let want = 100.0 * 0.006 / world.track.length_m();
    assert!(
        (out.reward as f64 - want).abs() < 1e-5 * want,
        "reward {} vs 100 * 0.006 m / {} m = {want}",
        out.reward,
        world.track.length_m()
    );
    assert!(!out.terminated && !out.truncated);
}

#[test]
fn a_collision_step_adds_the_collision_penalty() {
    // Progress weighted 0: the only reward is the collision's, exactly.
    let reward = RewardConfig {
        progress_scale: 0.0,
        collision_penalty: -2.5,
        steer_change_penalty: 0.0,
    };
    let (world, mut env) = reward_world(reward);
    // Turn the car to face the outer wall (+x, about 1 m from its bumper) and drive into it.
    let outward = CarState::at(10.0, 0.0, 0.0);
    env.reset(&world, Some(&[outward])).unwrap();
    let full = Control {
        motor: 1.0,
        steer: 0.0,
    };
    let mut steps = 0;
    loop {
        let out = env.step(&world, full).expect("finite state");
        steps += 1;
        if out.terminated {
            assert!(env.info(&world).collision);
            assert_eq!(out.reward, -2.5);
            break;
        }
        assert_eq!(out.reward, 0.0, "step {steps}: no collision, no reward");
        assert!(steps < 100, "the car reaches the wall");
    }
    assert!(steps > 1);

    // With the single-agent reward the collision step is its progress plus -1.
    let (world, mut env) = reward_world(RewardConfig::single_agent());
    env.reset(&world, Some(&[outward])).unwrap();
    let mut before = env.info(&world).progress;
    loop {
        let out = env.step(&world, full).expect("finite state");
        let after = env.info(&world).progress;
        let progress = 100.0 * (after - before);
        if out.terminated {
            assert!(
                (out.reward as f64 - (progress - 1.0)).abs() < 1e-6,
                "reward {} vs 100 * {} - 1",
                out.reward,
                after - before
            );
            break;
        }
        assert!((out.reward as f64 - progress).abs() < 1e-6);
        before = after;
    }
}

#[test]
fn a_steering_change_costs_its_weight_per_unit_of_normalized_steering() {
    // Progress weighted 0: the only reward is the steering change's.
    let reward = RewardConfig {
        progress_scale: 0.0,
        collision_penalty: -1.0,
        steer_change_penalty: 0.1,
    };
    let (world, mut env) = reward_world(reward);
    // The command starts from 0 at the episode's start; 3.0 is clipped to 1 first.
    let steers = [0.5f32, -0.25, 3.0, 1.0, 1.0];
    let want = [-0.05f32, -0.075, -0.125, 0.0, 0.0];
    for (steer, want) in steers.into_iter().zip(want) {
        let out = env
            .step(
                &world,
                Control {
                    motor: 0.005,
                    steer,
                },
            )
            .expect("finite state");
        assert!(!out.terminated);
        assert!(
            (out.reward - want).abs() < 1e-8,
            "steer {steer}: reward {} vs {want}",
            out.reward
        );
    }
    // A reset starts the steering history again from 0.
    let c = env.cars()[0];
    env.reset(&world, Some(&[CarState::at(c.x, c.y, c.yaw)]))
        .unwrap();
    let out = env
        .step(
            &world,
            Control {
                motor: 0.005,
                steer: -1.0,
            },
        )
        .expect("finite state");
    assert!((out.reward + 0.1).abs() < 1e-8, "reward {}", out.reward);
}
