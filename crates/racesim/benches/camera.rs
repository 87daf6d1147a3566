//! Criterion benchmarks of the image sensors: the 64x64 camera and the 64x64 occupancy grid.
use common::{car_ahead, lopsided_track, poses, Spacing};
use criterion::{criterion_group, criterion_main, Criterion};
use racesim::camera::Camera;
use racesim::config::{CameraConfig, OccupancyConfig};
use racesim::geometry::Obb;
use racesim::occupancy::OccupancyMap;
use racesim::Vector;
use std::hint::black_box;

mod common;

fn bench_sensors(c: &mut Criterion) {
    let track = lopsided_track(1.0);
    let cam = Camera::new(&track, CameraConfig::default()).unwrap();
    let occ = OccupancyMap::new(&track, OccupancyConfig::default()).unwrap();
    // 64 poses evenly spaced on the centerline, each with an opponent 2 m ahead.
    let poses: Vec<(Vector, f32, Obb)> = poses(&track, 64, 0, Spacing::Even, 0.0, 0.0)
        .iter()
        .map(|p| (p.position, p.yaw, car_ahead(&track, p.s_m, 2.0)))
        .collect();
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
