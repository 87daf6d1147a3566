//! Whole-simulator benchmarks: one physics step, and batch steps for N = 1, 64, 1024.
//!
//! Throughput (env-steps/s) = N / (time per batch step); criterion reports elements/s.

use std::sync::Arc;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use racesim::batch::{AutoReset, Batch, ObsBuffers, StepBuffers};
use racesim::config::{VehicleParams, DT_S};
use racesim::env::{EnvConfig, EnvInfo, Sensors, STATE_DIM};
use racesim::scenario::{ScenarioConfig, ScenarioKind};
use racesim::track::Track;
use racesim::vehicle::{CarState, Control};

fn physics_step(c: &mut Criterion) {
    let p = VehicleParams::default();
    let mut car = CarState::at(0.0, 0.0, 0.0);
    let u = Control {
        motor: 0.7,
        steer: 0.3,
    };
    c.bench_function("physics_step", |b| {
        b.iter(|| {
            car.step(std::hint::black_box(u), &p, DT_S);
            std::hint::black_box(&car);
        })
    });
}

struct Buffers {
    lidar: Vec<f32>,
    camera: Vec<u8>,
    state: Vec<f32>,
    reward: Vec<f32>,
    term: Vec<bool>,
    trunc: Vec<bool>,
    info: Vec<EnvInfo>,
}

fn make(config: &str, n: usize) -> (Batch, Buffers) {
    let track = Arc::new(Track::load("training").expect("shipped track"));
    let cfg = match config {
        "lidar" => EnvConfig::default(),
        "multimodal" => EnvConfig {
            scenario: ScenarioConfig::preset(ScenarioKind::Obstacles),
            sensors: Sensors {
                lidar: true,
                camera: true,
                occupancy: false,
            },
            action_repeat: 4,
            ..Default::default()
        },
        "head_to_head" => EnvConfig {
            scenario: ScenarioConfig::preset(ScenarioKind::HeadToHead),
            action_repeat: 4,
            ..Default::default()
        },
        _ => unreachable!(),
    };
    let b = Batch::new(track, cfg, n, 0, AutoReset::NextStep).expect("batch");
    let w = b.world();
    let bufs = Buffers {
        lidar: vec![0.0; n * w.lidar_len()],
        camera: vec![0; n * w.camera_len()],
        state: vec![0.0; n * STATE_DIM],
        reward: vec![0.0; n],
        term: vec![false; n],
        trunc: vec![false; n],
        info: vec![EnvInfo::default(); n],
    };
    (b, bufs)
}

fn batch_steps(c: &mut Criterion) {
    for config in ["lidar", "multimodal", "head_to_head"] {
        let mut group = c.benchmark_group(format!("batch_step_{config}"));
        group.sample_size(20);
        for n in [1usize, 64, 1024] {
            let (mut batch, mut o) = make(config, n);
            let actions: Vec<f32> = (0..n)
                .flat_map(|i| [0.4 + 0.5 * ((i * 37) % 11) as f32 / 11.0, 0.1])
                .collect();
            group.throughput(Throughput::Elements(n as u64));
            group.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
                b.iter(|| {
                    batch
                        .step(
                            &actions,
                            StepBuffers {
                                obs: ObsBuffers {
                                    lidar: (!o.lidar.is_empty()).then_some(&mut o.lidar[..]),
                                    camera: (!o.camera.is_empty()).then_some(&mut o.camera[..]),
                                    occupancy: None,
                                    state: Some(&mut o.state),
                                },
                                reward: &mut o.reward,
                                terminated: &mut o.term,
                                truncated: &mut o.trunc,
                                info: &mut o.info,
                                final_obs: ObsBuffers::default(),
                                final_info: None,
                            },
                        )
                        .expect("step")
                })
            });
        }
        group.finish();
    }
}

criterion_group!(benches, physics_step, batch_steps);
criterion_main!(benches);
