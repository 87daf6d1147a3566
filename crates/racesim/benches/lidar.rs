//! LiDAR scan benchmarks: one 1080-ray scan on one thread, cycling over 64
//! poses inside the track. Variants side by side (all exact, same results):
//! the default grid + culling (`scan_1080`), no culling, other cell sizes,
//! the sweep over every segment, and per-ray brute force.
//!
//! Run: `cargo bench -p racesim --bench lidar -- --warm-up-time 1 --measurement-time 3`
use criterion::{criterion_group, criterion_main, Criterion};
use racesim::config::LidarConfig;
use racesim::geometry::Obb;
use racesim::lidar::{Lidar, LidarOptions};
use racesim::rng::Rng;
use racesim::track::offset::Centerline;
use racesim::track::Track;
use racesim::Vector;
use std::f64::consts::TAU;
use std::hint::black_box;

/// Wavy circuit r = 12 + 2 sin(3 theta) (~80 m), 2 m wide, `n` points per wall
/// (walls offset by the track module, as for a centerline file).
fn wavy_track(n: usize) -> Track {
    let rows: Vec<[f64; 4]> = (0..n)
        .map(|i| {
            let th = TAU * i as f64 / n as f64;
            let r = 12.0 + 2.0 * (3.0 * th).sin();
            [r * th.cos(), r * th.sin(), 1.0, 1.0]
        })
        .collect();
    Centerline::from_rows(&rows, "bench")
        .and_then(|c| c.into_track("bench", "wavy bench track", true, Vec::new()))
        .expect("valid bench track")
}

fn poses(track: &Track) -> Vec<(Vector, f32)> {
    let mut rng = Rng::new(3, 0);
    (0..64)
        .map(|_| {
            let s = rng.range(0.0, track.length_m());
            let (p, heading) = track.pose_at(s);
            let lat = rng.range(-0.7, 0.7) as f32;
            let yaw = heading + rng.range(-0.3, 0.3) as f32;
            (p + Vector::new(-heading.sin(), heading.cos()) * lat, yaw)
        })
        .collect()
}

fn bench_variant(
    c: &mut Criterion,
    name: &str,
    track: &Track,
    opts: LidarOptions,
    cars: bool,
    brute: bool,
) {
    let lidar = Lidar::with_options(track, LidarConfig::default(), opts).unwrap();
    let poses = poses(track);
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
