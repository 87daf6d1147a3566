//! The sim-to-real options against their definitions: the actuator delay line, the LiDAR and
//! camera noise statistics, their validation, and the same options through the environment
//! (bit-identical defaults, delayed commands, noise that moves nothing, thread counts).

mod common;

use racesim::config::{LidarConfig, SimToRealConfig, SingleTrackParams, VehicleParams, DT_S};
use racesim::noise::{noise_rng, CameraNoise, LidarNoise};
use racesim::vehicle::delay::ActuatorDelay;
use racesim::vehicle::{CarState, Control, VehicleModel};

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
