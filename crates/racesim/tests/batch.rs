//! Batch semantics on the ring: bit-identical across thread counts, seeds and starts, the
//! progress reward of a lap and the collision that ends an episode, time limits and both
//! autoreset modes, bad input as errors, obstacle layouts that never overlap.

mod common;

use std::sync::Arc;

use racesim::batch::{AutoReset, Batch, ObsBuffers, StepBuffers};
use racesim::env::{EnvConfig, EnvInfo, Sensors, STATE_DIM};
use racesim::overlap::{bodies_overlap, hits_wall};
use racesim::scenario::{ScenarioConfig, ScenarioKind};
use racesim::SimError;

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
