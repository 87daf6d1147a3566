//! The LiDAR batch of each vehicle model, interleaved: `cargo run --release -p racesim --example
//! vehicle_ab`. The benchmark's configurations (`benches/common`: `lidar`,
//! `lidar_single_track`, `lidar_single_track_drift`, the bench's actions) step in turns of a
//! few milliseconds, 25 rounds at N = 64 and 1024, so a noisy machine slows all three alike;
//! each model's throughput is printed as its median (min, max) and its ratio to the kinematic
//! car's as the median (quartiles, min, max) of the rounds' ratios.

#[path = "../benches/common/mod.rs"]
mod common;

use racesim::batch::{AutoReset, Batch};
use racesim::track::Track;
use std::sync::Arc;
use std::time::Instant;

/// Sorted copy of `v`.
fn sorted(v: &[f64]) -> Vec<f64> {
    let mut v = v.to_vec();
    v.sort_by(|a, b| a.total_cmp(b));
    v
}

fn main() {
    let configs = ["lidar", "lidar_single_track", "lidar_single_track_drift"];
    let track = Arc::new(Track::load("training").expect("shipped track"));
    for n in [64usize, 1024] {
        let mut sims: Vec<(Batch, common::Buffers)> = configs
            .iter()
            .map(|c| {
                let cfg = common::batch_config(c).expect("a benchmarked configuration");
                let b = Batch::new(track.clone(), cfg, n, 0, AutoReset::NextStep).expect("batch");
                let o = common::Buffers::new(b.world(), n);
                (b, o)
            })
            .collect();
        let actions: Vec<f32> = (0..n)
            .flat_map(|i| [0.4 + 0.5 * ((i * 37) % 11) as f32 / 11.0, 0.1])
            .collect();
        for (b, o) in sims.iter_mut() {
            for _ in 0..100 {
                b.step(&actions, o.step()).expect("step");
            }
        }
        let steps = if n == 64 { 200 } else { 15 };
        let mut rates = vec![Vec::new(); configs.len()];
        for _ in 0..25 {
            for (k, (b, o)) in sims.iter_mut().enumerate() {
                let t = Instant::now();
                for _ in 0..steps {
                    b.step(&actions, o.step()).expect("step");
                }
                rates[k].push((steps * n) as f64 / t.elapsed().as_secs_f64());
            }
        }
        for (k, c) in configs.iter().enumerate() {
            let v = sorted(&rates[k]);
            println!(
                "N={n} {c}: median {:.0} env-steps/s (min {:.0}, max {:.0})",
                v[v.len() / 2],
                v[0],
                v[v.len() - 1]
            );
        }
        for (k, c) in configs.iter().enumerate().skip(1) {
            let ratios: Vec<f64> = rates[k].iter().zip(&rates[0]).map(|(a, b)| a / b).collect();
            let v = sorted(&ratios);
            println!(
                "N={n} {c} / lidar: median {:.3} (quartiles {:.3}-{:.3}, min {:.3}, max {:.3})",
                v[v.len() / 2],
                v[v.len() / 4],
                v[3 * v.len() / 4],
                v[0],
                v[v.len() - 1]
            );
        }
    }
}
