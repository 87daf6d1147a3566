//! Core behaviour: vehicle model, collisions, progress and laps, rewards, batch semantics.

mod common;

use std::sync::Arc;

use racesim::batch::{AutoReset, Batch, ObsBuffers, StepBuffers};
use racesim::collision::{bodies_overlap, hits_wall};
use racesim::config::{RewardConfig, VehicleParams, DT_S};
use racesim::env::{Env, EnvConfig, EnvInfo, Sensors, World, STATE_DIM};
use racesim::geometry::{Obb, Segment};
use racesim::progress::ProgressTracker;
use racesim::scenario::{ScenarioConfig, ScenarioKind};
use racesim::vehicle::{CarState, Control};
use racesim::{SimError, Vector};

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

#[test]
fn footprint_against_segments_hand_built() {
    // A 0.58 x 0.31 car centered at the origin facing +x.
    let car = Obb::new(Vector::ZERO, 0.0, 0.58, 0.31);
    let wall =
        |ax: f32, ay: f32, bx: f32, by: f32| Segment::new(Vector::new(ax, ay), Vector::new(bx, by));
    // Vertical wall just touching / 1 mm past the front bumper.
    assert!(car.intersects_segment(&wall(0.29, -1.0, 0.29, 1.0)));
    assert!(!car.intersects_segment(&wall(0.291, -1.0, 0.291, 1.0)));
    // Diagonal wall near a corner: the corner (0.29, 0.155) lies on x + y = 0.445.
    assert!(car.intersects_segment(&wall(0.0, 0.444, 0.444, 0.0)));
    assert!(!car.intersects_segment(&wall(0.0, 0.446, 0.446, 0.0)));
    // A segment entirely inside the footprint.
    assert!(car.intersects_segment(&wall(-0.1, 0.0, 0.1, 0.0)));
    // Rotated 90 degrees: now 0.155 m half-extent along x.
    let turned = Obb::new(Vector::ZERO, std::f32::consts::FRAC_PI_2, 0.58, 0.31);
    assert!(!turned.intersects_segment(&wall(0.16, -1.0, 0.16, 1.0)));
    assert!(turned.intersects_segment(&wall(0.15, -1.0, 0.15, 1.0)));
}

#[test]
fn footprints_against_each_other_hand_built() {
    let a = Obb::new(Vector::ZERO, 0.0, 0.58, 0.31);
    // Side by side with a 1 cm gap, then touching.
    assert!(!bodies_overlap(
        &a,
        &Obb::new(Vector::new(0.0, 0.32), 0.0, 0.58, 0.31)
    ));
    assert!(bodies_overlap(
        &a,
        &Obb::new(Vector::new(0.0, 0.30), 0.0, 0.58, 0.31)
    ));
    // Rotated 45 degrees near the front-left corner: bounding boxes overlap, rectangles do not.
    let b = Obb::new(
        Vector::new(0.52, 0.38),
        std::f32::consts::FRAC_PI_4,
        0.58,
        0.31,
    );
    let (bmin, _) = b
        .corners()
        .iter()
        .fold((Vector::splat(f32::MAX), 0), |(m, _), c| (m.min(*c), 0));
    assert!(bmin.x < 0.29 && bmin.y < 0.155, "AABBs overlap");
    assert!(!bodies_overlap(&a, &b));
    let b2 = Obb::new(
        Vector::new(0.45, 0.30),
        std::f32::consts::FRAC_PI_4,
        0.58,
        0.31,
    );
    assert!(bodies_overlap(&a, &b2));
}

#[test]
fn walls_are_hit_exactly_on_the_ring() {
    let track = common::ring(10.0, 1.0, 720);
    let p = VehicleParams::default();
    // A car on the centerline, tangent, is clear; pushed outward until its corner reaches r = 11.
    let clear = Obb::new(
        Vector::new(10.0, 0.0),
        std::f32::consts::FRAC_PI_2,
        p.length_m,
        p.width_m,
    );
    assert!(!hits_wall(&track, &clear));
    let near = Obb::new(
        Vector::new(10.8, 0.0),
        std::f32::consts::FRAC_PI_2,
        p.length_m,
        p.width_m,
    );
    assert!(
        !hits_wall(&track, &near),
        "outer edge at 10.955 < 11 - sagitta"
    );
    let touching = Obb::new(
        Vector::new(10.9, 0.0),
        std::f32::consts::FRAC_PI_2,
        p.length_m,
        p.width_m,
    );
    assert!(hits_wall(&track, &touching), "outer edge at 11.055 > 11");
}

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

fn ring_batch(n: usize, scenario: ScenarioKind, autoreset: AutoReset, seed: u64) -> Batch {
    ring_batch_with(n, scenario, autoreset, seed, |_| {})
}

/// [`ring_batch`] with `edit` applied to its configuration.
fn ring_batch_with(
    n: usize,
    scenario: ScenarioKind,
    autoreset: AutoReset,
    seed: u64,
    edit: impl FnOnce(&mut EnvConfig),
) -> Batch {
    let track = Arc::new(common::ring(10.0, 1.5, 720));
    let mut cfg = EnvConfig {
        scenario: ScenarioConfig::preset(scenario),
        action_repeat: 4,
        ..Default::default()
    };
    cfg.sensors = Sensors {
        lidar: true,
        camera: false,
        occupancy: false,
    };
    cfg.lidar.num_rays = 61;
    edit(&mut cfg);
    Batch::new(track, cfg, n, seed, autoreset).expect("batch")
}

struct Out {
    lidar: Vec<f32>,
    state: Vec<f32>,
    reward: Vec<f32>,
    term: Vec<bool>,
    trunc: Vec<bool>,
    info: Vec<EnvInfo>,
    final_lidar: Vec<f32>,
    final_info: Vec<EnvInfo>,
}

impl Out {
    fn new(b: &Batch) -> Out {
        let n = b.num_envs();
        let rays = b.world().lidar_len();
        Out {
            lidar: vec![0.0; n * rays],
            state: vec![0.0; n * STATE_DIM],
            reward: vec![0.0; n],
            term: vec![false; n],
            trunc: vec![false; n],
            info: vec![EnvInfo::default(); n],
            final_lidar: vec![0.0; n * rays],
            final_info: vec![EnvInfo::default(); n],
        }
    }
    fn reset(&mut self, b: &mut Batch, seed: Option<u64>) {
        b.reset(
            seed,
            None,
            None,
            ObsBuffers {
                lidar: Some(&mut self.lidar),
                state: Some(&mut self.state),
                ..Default::default()
            },
            &mut self.info,
        )
        .unwrap();
    }
    fn step(&mut self, b: &mut Batch, actions: &[f32]) -> Result<(), SimError> {
        b.step(
            actions,
            StepBuffers {
                obs: ObsBuffers {
                    lidar: Some(&mut self.lidar),
                    state: Some(&mut self.state),
                    ..Default::default()
                },
                reward: &mut self.reward,
                terminated: &mut self.term,
                truncated: &mut self.trunc,
                info: &mut self.info,
                final_obs: ObsBuffers {
                    lidar: Some(&mut self.final_lidar),
                    ..Default::default()
                },
                final_info: Some(&mut self.final_info),
            },
        )
    }
}

/// Deterministic pseudo-random actions.
fn actions(n: usize, t: usize) -> Vec<f32> {
    (0..n)
        .flat_map(|i| {
            let x = ((i * 7919 + t * 104729) % 1000) as f32 / 1000.0;
            [0.3 + 0.7 * x, (x * 6.0).sin()]
        })
        .collect()
}

fn rollout(threads: usize) -> (Vec<f32>, Vec<f32>, Vec<f32>) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let mut b = ring_batch(37, ScenarioKind::Obstacles, AutoReset::NextStep, 1234);
        let mut o = Out::new(&b);
        o.reset(&mut b, Some(99));
        let mut rewards = Vec::new();
        for t in 0..150 {
            o.step(&mut b, &actions(37, t)).unwrap();
            rewards.extend_from_slice(&o.reward);
        }
        (o.lidar, o.state, rewards)
    })
}

#[test]
fn batch_is_bit_identical_across_thread_counts() {
    let one = rollout(1);
    let two = rollout(2);
    let three = rollout(3);
    assert!(one
        .0
        .iter()
        .zip(&two.0)
        .all(|(a, b)| a.to_bits() == b.to_bits()));
    assert!(one
        .1
        .iter()
        .zip(&two.1)
        .all(|(a, b)| a.to_bits() == b.to_bits()));
    assert!(one
        .2
        .iter()
        .zip(&two.2)
        .all(|(a, b)| a.to_bits() == b.to_bits()));
    assert_eq!(one.2.len(), three.2.len());
    assert!(one
        .2
        .iter()
        .zip(&three.2)
        .all(|(a, b)| a.to_bits() == b.to_bits()));
    // And the rollout actually went somewhere: progress rewards are not all zero.
    assert!(one.2.iter().any(|r| *r > 0.1));
}

#[test]
fn same_seed_same_episode_different_seed_different_start() {
    let mut a = ring_batch(4, ScenarioKind::Obstacles, AutoReset::NextStep, 5);
    let mut b = ring_batch(4, ScenarioKind::Obstacles, AutoReset::NextStep, 6);
    let (mut oa, mut ob) = (Out::new(&a), Out::new(&b));
    oa.reset(&mut a, Some(7));
    ob.reset(&mut b, Some(7));
    assert_eq!(
        oa.state, ob.state,
        "reset(seed) overrides the construction seed"
    );
    ob.reset(&mut b, Some(8));
    assert_ne!(oa.state, ob.state);
}

#[test]
fn progress_reward_sums_to_100_per_lap_and_collision_terminates() {
    // Drive the ring with a steering law that keeps the car centered; one lap's rewards sum to
    // ~100. The lap takes about 31 s at 2 m/s: the time limit is raised past it (with autoreset
    // disabled, a step past the limit is an error).
    let mut b = ring_batch_with(1, ScenarioKind::Single, AutoReset::Disabled, 0, |c| {
        c.max_episode_steps = 10_000
    });
    let mut o = Out::new(&b);
    o.reset(&mut b, Some(0));
    let track_len = b.world().track.length_m();
    let mut total = 0.0f64;
    let wheelbase = b.world().cfg.vehicle.wheelbase_m as f64;
    let max_steer = b.world().cfg.vehicle.max_steer_rad as f64;
    let steer = ((wheelbase / 10.0).atan() / max_steer) as f32;
    let mut steps = 0;
    while b.envs()[0].progress()[0].laps() < 1 && steps < 5000 {
        o.step(&mut b, &[0.4, steer]).unwrap();
        assert!(!o.term[0], "a centered car on the ring does not crash");
        total += o.reward[0] as f64;
        steps += 1;
    }
    let p = o.info[0].progress;
    assert!(p >= 1.0);
    assert!(
        (total - 100.0 * p).abs() < 1e-3,
        "rewards {total} vs 100 * progress {p}"
    );
    assert!(o.info[0].last_lap_time_s > 0.9 * track_len / 2.0);

    // Full steering left on the ring drives into the inner wall: terminated with the penalty.
    let mut b = ring_batch(1, ScenarioKind::Single, AutoReset::Disabled, 0);
    let mut o = Out::new(&b);
    o.reset(&mut b, Some(0));
    let mut terminated = false;
    for _ in 0..500 {
        o.step(&mut b, &[1.0, 1.0]).unwrap();
        if o.term[0] {
            terminated = true;
            assert!(o.info[0].collision);
            assert!(
                o.reward[0] < 0.0,
                "collision penalty applied: {}",
                o.reward[0]
            );
            assert!(!o.trunc[0]);
            break;
        }
    }
    assert!(terminated);
}

#[test]
fn time_limit_truncates_and_next_step_autoreset_resets() {
    let mut b = ring_batch(2, ScenarioKind::Single, AutoReset::NextStep, 3);
    let mut o = Out::new(&b);
    o.reset(&mut b, Some(3));
    // 2000 physics steps at action_repeat 4 = 500 agent steps; creep slowly to avoid crashing.
    let creep = [0.005, 0.0, 0.005, 0.0];
    for t in 1..=500 {
        o.step(&mut b, &creep).unwrap();
        assert_eq!(o.trunc[0], t == 500, "step {t}");
        assert!(!o.term[0]);
    }
    assert!((o.info[0].time_s - 20.0).abs() < 1e-9);
    // Next step: reset observation, reward 0, flags false, action ignored.
    o.step(&mut b, &[1.0, 1.0, 1.0, 1.0]).unwrap();
    assert_eq!(o.reward, vec![0.0, 0.0]);
    assert_eq!(o.trunc, vec![false, false]);
    assert_eq!(o.info[0].agent_steps, 0);
    assert_eq!(
        o.state[3], 0.0,
        "reset car is at rest: the action was ignored"
    );
}

#[test]
fn same_step_autoreset_writes_final_observation() {
    let mut b = ring_batch(1, ScenarioKind::Single, AutoReset::SameStep, 3);
    let mut o = Out::new(&b);
    o.reset(&mut b, Some(3));
    for _ in 0..500 {
        o.step(&mut b, &[1.0, 1.0]).unwrap();
        if o.term[0] {
            assert!(o.final_info[0].collision);
            assert!(o.final_info[0].agent_steps > 0);
            assert_eq!(o.info[0].agent_steps, 0, "main buffers hold the reset env");
            assert_ne!(o.final_lidar, o.lidar);
            return;
        }
    }
    panic!("expected a crash");
}

#[test]
fn bad_input_is_an_error_naming_the_problem() {
    let mut b = ring_batch(2, ScenarioKind::Single, AutoReset::NextStep, 0);
    let mut o = Out::new(&b);
    o.reset(&mut b, None);
    let e = o
        .step(&mut b, &[0.5, 0.0, f32::NAN, 0.0])
        .unwrap_err()
        .to_string();
    assert!(e.contains("env 1 motor is NaN"), "{e}");
    let e = o
        .step(&mut b, &[0.5, f32::INFINITY, 0.5, 0.0])
        .unwrap_err()
        .to_string();
    assert!(e.contains("env 0 steering is inf"), "{e}");
    let e = o.step(&mut b, &[0.5, 0.0]).unwrap_err().to_string();
    assert!(e.contains("expected 4 values"), "{e}");
    // Out-of-range but finite actions are clipped, not rejected.
    o.step(&mut b, &[9.0, -9.0, -9.0, 9.0]).unwrap();

    let track = Arc::new(common::ring(10.0, 1.5, 100));
    let cfg = EnvConfig {
        action_repeat: 0,
        ..Default::default()
    };
    let e = Batch::new(track.clone(), cfg, 1, 0, AutoReset::NextStep)
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("action_repeat must be in 1..=1000, got 0"),
        "{e}"
    );
    let e = Batch::new(
        track.clone(),
        EnvConfig::default(),
        0,
        0,
        AutoReset::NextStep,
    )
    .err()
    .unwrap()
    .to_string();
    assert!(e.contains("num_envs"), "{e}");
    let mut cfg = EnvConfig::default();
    cfg.vehicle.wheelbase_m = f32::NAN;
    let e = Batch::new(track, cfg, 1, 0, AutoReset::NextStep)
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("wheelbase_m must be positive and finite, got NaN"),
        "{e}"
    );
    // Wrongly sized buffers.
    let mut small = vec![0.0f32; 3];
    let mut info = vec![EnvInfo::default(); 2];
    let e = b
        .reset(
            None,
            None,
            None,
            ObsBuffers {
                lidar: Some(&mut small),
                ..Default::default()
            },
            &mut info,
        )
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("lidar buffer has 3 elements, expected 122"),
        "{e}"
    );
}

#[test]
fn obstacles_never_overlap_the_ego_each_other_or_walls() {
    let mut b = ring_batch(64, ScenarioKind::Obstacles, AutoReset::NextStep, 11);
    let mut o = Out::new(&b);
    for seed in 0..5 {
        o.reset(&mut b, Some(seed));
        for env in b.envs() {
            let obs = env.obstacles();
            assert_eq!(obs.len(), 5);
            let ego = env.cars()[0].footprint(&b.world().cfg.vehicle);
            for (i, a) in obs.iter().enumerate() {
                assert!(!bodies_overlap(a, &ego));
                assert!(!hits_wall(&b.world().track, a));
                for c in &obs[i + 1..] {
                    assert!(!bodies_overlap(a, c));
                }
            }
        }
    }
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
