//! Whole-simulator benchmarks: one physics step of each vehicle model, and batch steps for
//! N = 1, 64, 1024.
//!
//! Throughput (env-steps/s) = N / (time per batch step); criterion reports elements/s.

use std::sync::Arc;

use common::{batch_config, Buffers, BATCH_CONFIGS};
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use racesim::batch::{AutoReset, Batch};
use racesim::config::{SingleTrackParams, VehicleParams, DT_S};
use racesim::track::Track;
use racesim::vehicle::{CarState, Control, VehicleModel};

mod common;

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
    // The single-track model on the same command (a steady turn at 3.5 m/s, tire branch).
    let model = VehicleModel::SingleTrack(SingleTrackParams::default());
    let mut car = CarState::at(0.0, 0.0, 0.0);
    c.bench_function("physics_step_single_track", |b| {
        b.iter(|| {
            car.advance(&model, std::hint::black_box(u), &p, DT_S);
            std::hint::black_box(&car);
        })
    });
    // The single-track drift model on the same command (a steady turn at 3.5 m/s near 0.7 mu g).
    let model = VehicleModel::SingleTrackDrift(Default::default());
    let mut car = CarState::at(0.0, 0.0, 0.0);
    c.bench_function("physics_step_single_track_drift", |b| {
        b.iter(|| {
            car.advance(&model, std::hint::black_box(u), &p, DT_S);
            std::hint::black_box(&car);
        })
    });
}

fn make(config: &str, n: usize) -> (Batch, Buffers) {
    let track = Arc::new(Track::load("training").expect("shipped track"));
    let cfg = batch_config(config).expect("a benchmarked configuration");
    let b = Batch::new(track, cfg, n, 0, AutoReset::NextStep).expect("batch");
    let bufs = Buffers::new(b.world(), n);
    (b, bufs)
}

fn batch_steps(c: &mut Criterion) {
    for config in BATCH_CONFIGS {
        let mut group = c.benchmark_group(format!("batch_step_{config}"));
        group.sample_size(20);
        for n in [1usize, 64, 1024] {
            let (mut batch, mut o) = make(config, n);
            let actions: Vec<f32> = (0..n)
                .flat_map(|i| [0.4 + 0.5 * ((i * 37) % 11) as f32 / 11.0, 0.1])
                .collect();
            group.throughput(Throughput::Elements(n as u64));
            group.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
                b.iter(|| batch.step(&actions, o.step()).expect("step"))
            });
        }
        group.finish();
    }
}

criterion_group!(benches, physics_step, batch_steps);
criterion_main!(benches);
