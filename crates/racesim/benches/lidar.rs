//! LiDAR scan benchmarks: one 1080-ray scan on one thread, cycling over 64
//! poses inside the track. Variants side by side (all exact, same results):
//! the default grid + culling (`scan_1080`), no culling, other cell sizes,
//! the sweep over every segment, and per-ray brute force.
//!
//! Run: `cargo bench -p racesim --bench lidar -- --warm-up-time 1 --measurement-time 3`
use common::{poses, wavy_track, Spacing};
use criterion::{criterion_group, criterion_main, Criterion};
use racesim::config::LidarConfig;
use racesim::geometry::Obb;
use racesim::lidar::{Lidar, LidarOptions};
use racesim::track::Track;
use racesim::Vector;
use std::hint::black_box;

mod common;

fn bench_variant(
    c: &mut Criterion,
    name: &str,
    track: &Track,
    opts: LidarOptions,
    cars: bool,
    brute: bool,
) {
    let lidar = Lidar::with_options(track, LidarConfig::default(), opts).unwrap();
    // 64 poses inside the track: up to 0.7 m off the centerline, turned by up to 0.3 rad.
    let poses: Vec<(Vector, f32)> = poses(track, 64, 3, Spacing::Random, 0.7, 0.3)
        .iter()
        .map(|p| (p.position, p.yaw))
        .collect();
    let mut out = vec![0.0f32; 1080];
    let mut k = 0;
    c.bench_function(name, |b| {
        b.iter(|| {
            let (o, yaw) = poses[k % poses.len()];
            k += 1;
            // Two cars 3 m ahead and behind along the heading.
            let others = if cars {
                let d = Vector::new(yaw.cos(), yaw.sin()) * 3.0;
                vec![
                    Obb::new(o + d, yaw, 0.58, 0.31),
                    Obb::new(o - d, yaw, 0.58, 0.31),
                ]
            } else {
                Vec::new()
            };
            if brute {
                lidar.scan_per_ray(track, black_box(o), yaw, &others, &mut out);
            } else {
                lidar.scan(black_box(o), yaw, &others, &mut out);
            }
            black_box(&out);
        })
    });
}

fn lidar_benches(c: &mut Criterion) {
    let track = wavy_track(600); // ~1200 segments of ~0.13 m
    let dense = wavy_track(5000); // ~10k segments of ~0.016 m
    let d = LidarOptions::default;
    let no_cull = LidarOptions {
        cull_back_faces: false,
        ..d()
    };
    bench_variant(c, "scan_1080", &track, d(), false, false);
    bench_variant(c, "scan_1080_two_cars", &track, d(), true, false);
    bench_variant(
        c,
        "scan_1080_no_cull",
        &track,
        no_cull.clone(),
        false,
        false,
    );
    for cell_m in [0.5, 2.0] {
        let o = LidarOptions { cell_m, ..d() };
        bench_variant(
            c,
            &format!("scan_1080_cell_{cell_m}m"),
            &track,
            o,
            false,
            false,
        );
    }
    let all = LidarOptions {
        use_grid: false,
        cull_back_faces: false,
        ..d()
    };
    bench_variant(c, "scan_1080_sweep_all_segments", &track, all, false, false);
    bench_variant(c, "scan_1080_10k_segments", &dense, d(), false, false);
    bench_variant(
        c,
        "scan_1080_10k_segments_no_cull",
        &dense,
        no_cull,
        false,
        false,
    );
    bench_variant(c, "scan_1080_per_ray_brute_force", &track, d(), false, true);
}

criterion_group!(benches, lidar_benches);
criterion_main!(benches);
