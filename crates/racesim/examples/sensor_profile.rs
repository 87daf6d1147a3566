//! Runs N LiDAR scans or N camera frames on a shipped track along its centerline, for
//! instruction-count profiling (valgrind callgrind, `perf stat -e instructions`). To compare
//! two builds' outputs bit for bit, run the `behaviour_hash` example on both.
//!
//! ```text
//! cargo build -p racesim --release --example sensor_profile
//! valgrind --tool=callgrind target/release/examples/sensor_profile lidar 2000
//! target/release/examples/sensor_profile camera 2000 [track]
//! target/release/examples/sensor_profile build [track]            # Lidar::new wall time
//! ```
use common::{car_ahead, Pose, Spacing};
use racesim::camera::Camera;
use racesim::config::{CameraConfig, LidarConfig};
use racesim::geometry::Obb;
use racesim::lidar::Lidar;
use racesim::track::Track;
use std::hint::black_box;
use std::time::Instant;

#[path = "../benches/common/mod.rs"]
mod common;

/// `n` poses spread evenly along the centerline, up to 0.4 m off it and 0.2 rad turned.
fn poses(track: &Track, n: usize, seed: u64) -> Vec<Pose> {
    common::poses(track, n, seed, Spacing::Even, 0.4, 0.2)
}

fn run_lidar(track: &Track, n: usize) {
    let lidar = Lidar::new(track, LidarConfig::default()).expect("default lidar config");
    let ps = poses(track, 256, 1);
    let mut out = vec![0.0f32; lidar.config().num_rays];
    let mut sum = 0.0f64;
    let t0 = Instant::now();
    for k in 0..n {
        let p = ps[k % ps.len()];
        lidar.scan(black_box(p.position), p.yaw, &[], &mut out);
        sum += out[k % out.len()] as f64;
    }
    let us = t0.elapsed().as_secs_f64() * 1e6 / n as f64;
    println!("lidar: {n} scans, {us:.2} us/scan (wall clock), checksum {sum:.3}");
}

fn run_camera(track: &Track, n: usize) {
    let cam = Camera::new(track, CameraConfig::default()).expect("default camera config");
    let ps = poses(track, 256, 2);
    let cfg = cam.config();
    let mut img = vec![0u8; cfg.width_px * cfg.height_px * 3];
    let bodies: Vec<(Obb, [u8; 3])> = ps
        .iter()
        .map(|p| (car_ahead(track, p.s_m, 2.0), cfg.opponent_rgb))
        .collect();
    let mut sum = 0u64;
    let t0 = Instant::now();
    for k in 0..n {
        let p = ps[k % ps.len()];
        cam.render(
            black_box(p.position),
            p.yaw,
            &bodies[k % ps.len()..][..1],
            &mut img,
        );
        sum += img[k % img.len()] as u64;
    }
    let us = t0.elapsed().as_secs_f64() * 1e6 / n as f64;
    println!("camera: {n} frames, {us:.2} us/frame (wall clock), checksum {sum}");
}

/// Wall time of `Lidar::new` (the per-track precomputation) on every shipped track, or on
/// the track at `path` (a shipped name, `.toml`, centerline `.csv` or map `.yaml`).
fn run_build(path: Option<&str>) {
    let names: Vec<String> = match path {
        Some(p) => vec![p.to_string()],
        None => racesim::track::list_shipped()
            .iter()
            .map(|s| s.to_string())
            .collect(),
    };
    for name in names {
        let track = Track::load(&name).expect("track");
        let t0 = Instant::now();
        let lidar = Lidar::new(&track, LidarConfig::default()).expect("default lidar config");
        let ms = t0.elapsed().as_secs_f64() * 1e3;
        black_box(&lidar);
        println!(
            "build {name}: {} segments, Lidar::new {ms:.1} ms",
            track.segments().len()
        );
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let usage = "usage: sensor_profile (lidar|camera) N [track] | build [track]";
    let mode = args.get(1).map(String::as_str).unwrap_or("");
    if mode == "build" {
        run_build(args.get(2).map(String::as_str));
        return;
    }
    let n: usize = args
        .get(2)
        .and_then(|s| s.parse().ok())
        .expect("N must be a positive integer");
    let name = args.get(3).map(String::as_str).unwrap_or("training");
    let track = Track::load(name).expect("track");
    match mode {
        "lidar" => run_lidar(&track, n),
        "camera" => run_camera(&track, n),
        _ => eprintln!("{usage}"),
    }
}
