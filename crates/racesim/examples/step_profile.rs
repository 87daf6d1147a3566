//! Runs batch steps of a config for profiling: `cargo run --release --example step_profile -- lidar 64 200`.
use std::sync::Arc;

use racesim::batch::{AutoReset, Batch, ObsBuffers, StepBuffers};
use racesim::env::{EnvConfig, EnvInfo, Sensors, STATE_DIM};
use racesim::scenario::{ScenarioConfig, ScenarioKind};
use racesim::track::Track;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let config = args.get(1).map(String::as_str).unwrap_or("lidar");
    let n: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(64);
    let steps: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(200);
    let track = Arc::new(Track::load("training").expect("track"));
    let cfg = match config {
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
        _ => EnvConfig::default(),
    };
    let mut b = Batch::new(track, cfg, n, 0, AutoReset::NextStep).expect("batch");
    let w = b.world();
    let (mut lidar, mut camera) = (vec![0.0; n * w.lidar_len()], vec![0u8; n * w.camera_len()]);
    let mut state = vec![0.0; n * STATE_DIM];
    let (mut r, mut te, mut tr) = (vec![0.0; n], vec![false; n], vec![false; n]);
    let mut info = vec![EnvInfo::default(); n];
    let actions: Vec<f32> = (0..n)
        .flat_map(|i| [0.4 + 0.05 * (i % 10) as f32, 0.05])
        .collect();
    let t0 = std::time::Instant::now();
    for _ in 0..steps {
        b.step(
            &actions,
            StepBuffers {
                obs: ObsBuffers {
                    lidar: (!lidar.is_empty()).then_some(&mut lidar[..]),
                    camera: (!camera.is_empty()).then_some(&mut camera[..]),
                    occupancy: None,
                    state: Some(&mut state),
                },
                reward: &mut r,
                terminated: &mut te,
                truncated: &mut tr,
                info: &mut info,
                final_obs: ObsBuffers::default(),
                final_info: None,
            },
        )
        .expect("step");
    }
    let dt = t0.elapsed().as_secs_f64();
    println!(
        "{config}: {:.0} env-steps/s ({n} envs x {steps} steps)",
        (n * steps) as f64 / dt
    );
}
