//! Runs N LiDAR scans or N camera frames on a shipped track along its centerline, for
//! instruction-count profiling (valgrind callgrind, `perf stat -e instructions`), and dumps
//! sensor outputs for bitwise comparison between two builds.
//!
//! ```text
//! cargo build -p racesim --release --example sensor_profile
//! valgrind --tool=callgrind target/release/examples/sensor_profile lidar 2000
//! target/release/examples/sensor_profile camera 2000 [track]
//! target/release/examples/sensor_profile dump /tmp/sensors.bin   # then `cmp` two dumps
//! target/release/examples/sensor_profile build [track]            # Lidar::new wall time
//! ```
use racesim::camera::Camera;
use racesim::config::{CameraConfig, LidarConfig};
use racesim::geometry::Obb;
use racesim::lidar::Lidar;
use racesim::rng::Rng;
use racesim::track::Track;
use racesim::Vector;
use std::hint::black_box;
use std::io::Write;
use std::time::Instant;

/// Poses spread along the centerline with small lateral and heading offsets.
fn poses(track: &Track, n: usize, seed: u64) -> Vec<(Vector, f32)> {
    let mut rng = Rng::new(seed, 0);
    (0..n)
        .map(|i| {
            let s = track.length_m() * i as f64 / n as f64;
            let (p, heading) = track.pose_at(s);
            let lat = rng.range(-0.4, 0.4) as f32;
            let yaw = heading + rng.range(-0.2, 0.2) as f32;
            (p + Vector::new(-heading.sin(), heading.cos()) * lat, yaw)
        })
        .collect()
}

/// An opponent 2 m ahead along the track from the pose at arc length `s`.
fn opponent(track: &Track, s: f64) -> Obb {
    let (q, qyaw) = track.pose_at(s + 2.0);
    Obb::new(q, qyaw, 0.58, 0.31)
}

fn run_lidar(track: &Track, n: usize) {
    let lidar = Lidar::new(track, LidarConfig::default()).expect("default lidar config");
    let ps = poses(track, 256, 1);
    let mut out = vec![0.0f32; lidar.config().num_rays];
    let mut sum = 0.0f64;
    let t0 = Instant::now();
    for k in 0..n {
        let (p, yaw) = ps[k % ps.len()];
        lidar.scan(black_box(p), yaw, &[], &mut out);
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
    let bodies: Vec<(Obb, [u8; 3])> = (0..ps.len())
        .map(|i| {
            let s = track.length_m() * i as f64 / ps.len() as f64;
            (opponent(track, s), cfg.opponent_rgb)
        })
        .collect();
    let mut sum = 0u64;
    let t0 = Instant::now();
    for k in 0..n {
        let (p, yaw) = ps[k % ps.len()];
        cam.render(black_box(p), yaw, &bodies[k % ps.len()..][..1], &mut img);
        sum += img[k % img.len()] as u64;
    }
    let us = t0.elapsed().as_secs_f64() * 1e6 / n as f64;
    println!("camera: {n} frames, {us:.2} us/frame (wall clock), checksum {sum}");
}

/// Writes, for every shipped track, LiDAR scans (with and without cars) and camera frames
/// (no body, one opponent, several bodies near the eye) at many poses, as raw bytes.
fn dump(path: &str) -> std::io::Result<()> {
    let mut f = std::io::BufWriter::new(std::fs::File::create(path)?);
    for name in racesim::track::list_shipped() {
        let track = Track::load(name).expect("shipped track");
        let lidar = Lidar::new(&track, LidarConfig::default()).expect("lidar");
        let cam = Camera::new(&track, CameraConfig::default()).expect("camera");
        let cfg = cam.config().clone();
        let mut scan = vec![0.0f32; lidar.config().num_rays];
        let mut img = vec![0u8; cfg.width_px * cfg.height_px * 3];
        let mut rng = Rng::new(9, 0);
        let ps = poses(&track, 400, 3);
        for (i, &(p, yaw)) in ps.iter().enumerate() {
            let s = track.length_m() * i as f64 / ps.len() as f64;
            let opp = opponent(&track, s);
            let near = Obb::new(
                p + Vector::new(rng.range(-1.0, 1.0) as f32, rng.range(-1.0, 1.0) as f32),
                rng.range(-3.2, 3.2) as f32,
                0.58,
                0.31,
            );
            let behind = Obb::new(p - Vector::new(yaw.cos(), yaw.sin()) * 1.5, yaw, 0.58, 0.31);
            let sets: [&[Obb]; 3] = [&[], &[opp], &[opp, near, behind]];
            for others in sets {
                lidar.scan(p, yaw, others, &mut scan);
                for v in &scan {
                    f.write_all(&v.to_le_bytes())?;
                }
                let bodies: Vec<(Obb, [u8; 3])> = others
                    .iter()
                    .enumerate()
                    .map(|(k, o)| (*o, [30 + 60 * k as u8, 70, 230 - 50 * k as u8]))
                    .collect();
                cam.render(p, yaw, &bodies, &mut img);
                f.write_all(&img)?;
            }
            // Off-track and odd poses: outside the walls, on a wall, far away.
            let q = p + Vector::new(rng.range(-6.0, 6.0) as f32, rng.range(-6.0, 6.0) as f32);
            lidar.scan(q, yaw, &[], &mut scan);
            for v in &scan {
                f.write_all(&v.to_le_bytes())?;
            }
            cam.render(q, yaw, &[(opp, cfg.obstacle_rgb)], &mut img);
            f.write_all(&img)?;
        }
    }
    // Bodies taller than the walls (seen above a wall behind them), a wider image.
    let track = Track::load("training").expect("shipped track");
    let cfg = CameraConfig {
        car_height_m: 0.8,
        width_px: 96,
        height_px: 40,
        ..CameraConfig::default()
    };
    let cam = Camera::new(&track, cfg.clone()).expect("camera");
    let mut img = vec![0u8; cfg.width_px * cfg.height_px * 3];
    for (i, &(p, yaw)) in poses(&track, 200, 4).iter().enumerate() {
        let s = track.length_m() * i as f64 / 200.0;
        let bodies = [
            (opponent(&track, s), cfg.opponent_rgb),
            (opponent(&track, s + 3.0), cfg.obstacle_rgb),
            (opponent(&track, s + 9.0), [200, 200, 0]),
        ];
        cam.render(p, yaw, &bodies, &mut img);
        f.write_all(&img)?;
    }
    f.flush()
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
    let usage = "usage: sensor_profile (lidar|camera) N [track] | dump PATH | build [track]";
    let mode = args.get(1).map(String::as_str).unwrap_or("");
    if mode == "build" {
        run_build(args.get(2).map(String::as_str));
        return;
    }
    if mode == "dump" {
        let path = args.get(2).expect(usage);
        dump(path).expect("write dump");
        println!("wrote {path}");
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
