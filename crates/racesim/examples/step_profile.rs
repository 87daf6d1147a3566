//! Runs batch steps of a benchmarked configuration (`lidar`, `multimodal`, `head_to_head`)
//! for profiling: `cargo run --release --example step_profile -- lidar 64 200`.
use std::sync::Arc;

use common::{batch_config, Buffers, BATCH_CONFIGS};
use racesim::batch::{AutoReset, Batch};
use racesim::track::Track;

#[path = "../benches/common/mod.rs"]
mod common;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let config = args.get(1).map(String::as_str).unwrap_or("lidar");
    let n: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(64);
    let steps: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(200);
    let Some(cfg) = batch_config(config) else {
        eprintln!("unknown configuration {config:?}; expected one of {BATCH_CONFIGS:?}");
        std::process::exit(2);
    };
    let track = Arc::new(Track::load("training").expect("track"));
    let mut b = Batch::new(track, cfg, n, 0, AutoReset::NextStep).expect("batch");
    let mut bufs = Buffers::new(b.world(), n);
    let actions: Vec<f32> = (0..n)
        .flat_map(|i| [0.4 + 0.05 * (i % 10) as f32, 0.05])
        .collect();
    let t0 = std::time::Instant::now();
    for _ in 0..steps {
        b.step(&actions, bufs.step()).expect("step");
    }
    let dt = t0.elapsed().as_secs_f64();
    println!(
        "{config}: {:.0} env-steps/s ({n} envs x {steps} steps)",
        (n * steps) as f64 / dt
    );
}
