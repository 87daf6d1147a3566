//! Criterion benchmarks for the simulator (filled in as rooms land).
use criterion::{criterion_group, criterion_main, Criterion};

fn lidar_placeholder(c: &mut Criterion) {
    c.bench_function("noop", |b| b.iter(|| 1 + 1));
}

criterion_group!(benches, lidar_placeholder);
criterion_main!(benches);
