//! Criterion benchmarks of the image sensors: the 64x64 camera and the 64x64 occupancy grid.
use criterion::{criterion_group, criterion_main, Criterion};
use racesim::camera::Camera;
use racesim::config::{CameraConfig, OccupancyConfig};
use racesim::geometry::Obb;
use racesim::occupancy::OccupancyMap;
use racesim::track::offset::Centerline;
use racesim::track::Track;
use racesim::Vector;
use std::hint::black_box;

/// A closed wavy loop (~90 m) with walls offset +-1 m (by the track module).
fn wavy_track() -> Track {
    let n = 240;
    let rows: Vec<[f64; 4]> = (0..n)
        .map(|i| {
            let th = std::f64::consts::TAU * i as f64 / n as f64;
            let r = 12.0 + 2.0 * (3.0 * th).sin() + (5.0 * th + 0.7).cos();
            [1.3 * r * th.cos(), r * th.sin(), 1.0, 1.0]
        })
        .collect();
    Centerline::from_rows(&rows, "bench")
        .and_then(|c| c.into_track("wavy", "bench", true, Vec::new()))
        .expect("valid bench track")
}

/// Poses around the track, each with an opponent 2 m ahead on the centerline.
fn poses(track: &Track) -> Vec<(Vector, f32, Obb)> {
    (0..64)
        .map(|i| {
            let s = track.length_m() * i as f64 / 64.0;
            let (p, yaw) = track.pose_at(s);
            let (q, qyaw) = track.pose_at(s + 2.0);
            (p, yaw, Obb::new(q, qyaw, 0.58, 0.31))
        })
        .collect()
}

fn bench_sensors(c: &mut Criterion) {
    let track = wavy_track();
    let cam = Camera::new(&track, CameraConfig::default()).unwrap();
    let occ = OccupancyMap::new(&track, OccupancyConfig::default()).unwrap();
    let poses = poses(&track);
    let mut img = vec![0u8; 64 * 64 * 3];
    let mut grid = vec![0u8; 64 * 64];
    let mut k = 0usize;
    c.bench_function("camera_64x64", |b| {
        b.iter(|| {
            let (p, yaw, opp) = poses[k % poses.len()];
            k += 1;
            cam.render(
                black_box(p),
                black_box(yaw),
                &[(opp, [30, 70, 230])],
                &mut img,
            );
            black_box(&img);
        })
    });
    let mut dist = vec![0f32; 64];
    c.bench_function("camera_walls_only_64", |b| {
        b.iter(|| {
            let (p, yaw, _) = poses[k % poses.len()];
            k += 1;
            cam.wall_distances(black_box(p), black_box(yaw), &mut dist);
            black_box(&dist);
        })
    });
    c.bench_function("occupancy_64x64", |b| {
        b.iter(|| {
            let (p, yaw, opp) = poses[k % poses.len()];
            k += 1;
            occ.render(black_box(p), black_box(yaw), &[opp], &mut grid);
            black_box(&grid);
        })
    });
}

criterion_group!(benches, bench_sensors);
criterion_main!(benches);
