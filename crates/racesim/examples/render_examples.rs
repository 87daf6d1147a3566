//! Writes the example images of the camera, the occupancy grid and the top-down view into
//! `docs/` (run from the repository root: `cargo run -p racesim --release --example render_examples`),
//! and prints each sensor's on-CPU time per frame (this thread's schedstat, so it is not
//! inflated by other processes sharing the cores, unlike wall-clock benches on a busy machine).
use racesim::camera::Camera;
use racesim::config::{CameraConfig, OccupancyConfig, RenderConfig, VehicleParams};
use racesim::geometry::{ray_segment, Obb};
use racesim::occupancy::OccupancyMap;
use racesim::render::{render_topdown, upscale_nearest, write_png, CarView, LidarView};
use racesim::Vector;

#[path = "../benches/common/mod.rs"]
mod common;

/// This thread's on-CPU time, nanoseconds (Linux), if available.
fn cpu_ns() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    s.split_whitespace().next()?.parse().ok()
}

fn time_per_call(n: usize, mut f: impl FnMut(usize)) -> Option<f64> {
    let t0 = cpu_ns()?;
    for i in 0..n {
        f(i);
    }
    Some((cpu_ns()? - t0) as f64 / n as f64 / 1000.0)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let track = common::lopsided_track(1.1);
    let vp = VehicleParams::default();
    let cam_cfg = CameraConfig::default();
    let cam = Camera::new(&track, cam_cfg.clone())?;
    let occ = OccupancyMap::new(&track, OccupancyConfig::default())?;
    let footprint = |s: f64, lateral: f32| {
        let (p, yaw) = track.pose_at(s);
        let nrm = Vector::new(-yaw.sin(), yaw.cos());
        let axle = p + nrm * lateral;
        let fwd = Vector::new(yaw.cos(), yaw.sin());
        (
            axle,
            yaw,
            Obb::new(
                axle + fwd * vp.center_offset_m(),
                yaw,
                vp.length_m,
                vp.width_m,
            ),
        )
    };
    let (ego_pos, ego_yaw, ego_box) = footprint(5.0, -0.2);
    let (_, _, opp_box) = footprint(7.2, 0.35);
    let obstacle = Obb::new(track.pose_at(10.5).0, 0.6, 0.4, 0.4);
    let bodies = [
        (opp_box, cam_cfg.opponent_rgb),
        (obstacle, cam_cfg.obstacle_rgb),
    ];
    std::fs::create_dir_all("docs")?;

    let (w, h) = (cam_cfg.width_px, cam_cfg.height_px);
    let mut img = vec![0u8; w * h * 3];
    cam.render(ego_pos, ego_yaw, &bodies, &mut img);
    write_png(
        "docs/camera_example.png",
        &upscale_nearest(&img, w, h, 8),
        w * 8,
        h * 8,
    )?;

    let n = occ.config().size_cells;
    let mut grid = vec![0u8; n * n];
    occ.render(ego_pos, ego_yaw, &[opp_box, obstacle], &mut grid);
    let gray: Vec<u8> = grid.iter().flat_map(|&v| [v * 255; 3]).collect();
    write_png(
        "docs/occupancy_example.png",
        &upscale_nearest(&gray, n, n, 8),
        n * 8,
        n * 8,
    )?;

    // LiDAR rays for the picture, cast by brute force (the LiDAR room is not used here).
    let lidar_origin = ego_pos + Vector::new(ego_yaw.cos(), ego_yaw.sin()) * 0.275;
    let angles: Vec<f32> = (0..108)
        .map(|i| (-135.0 + 2.5 * i as f32).to_radians())
        .collect();
    let ranges: Vec<f32> = angles
        .iter()
        .map(|a| {
            let d = Vector::new((ego_yaw + a).cos(), (ego_yaw + a).sin());
            track
                .segments()
                .iter()
                .filter_map(|s| ray_segment(lidar_origin, d, s))
                .chain(bodies.iter().flat_map(|(b, _)| {
                    b.edges()
                        .into_iter()
                        .filter_map(move |e| ray_segment(lidar_origin, d, &e))
                }))
                .fold(15.0f32, f32::min)
        })
        .collect();
    let cars = [
        CarView {
            footprint: ego_box,
            color: [255, 0, 255],
        },
        CarView {
            footprint: opp_box,
            color: cam_cfg.opponent_rgb,
        },
        CarView {
            footprint: obstacle,
            color: cam_cfg.obstacle_rgb,
        },
    ];
    let text = vec![
        "LAP 1/2  PROGRESS 5.6%".to_string(),
        "TIME 0:01.25  EGO 2/2".to_string(),
    ];
    let mut top = Vec::new();
    let lidar = LidarView {
        origin: lidar_origin,
        yaw: ego_yaw,
        ranges: &ranges,
        angles: &angles,
    };
    let (tw, th) = render_topdown(
        &track,
        &cars,
        Some(lidar),
        &text,
        &RenderConfig::default(),
        &mut top,
    );
    write_png("docs/topdown_example.png", &top, tw, th)?;
    println!("wrote docs/camera_example.png, docs/occupancy_example.png, docs/topdown_example.png");

    let poses: Vec<_> = (0..64)
        .map(|i| footprint(track.length_m() * i as f64 / 64.0, 0.0))
        .collect();
    let cam_us = time_per_call(20_000, |i| {
        let (p, yaw, _) = poses[i % 64];
        let (_, _, opp) = poses[(i + 1) % 64];
        cam.render(p, yaw, &[(opp, cam_cfg.opponent_rgb)], &mut img);
    });
    let occ_us = time_per_call(20_000, |i| {
        let (p, yaw, _) = poses[i % 64];
        let (_, _, opp) = poses[(i + 1) % 64];
        occ.render(p, yaw, &[opp], &mut grid);
    });
    if let (Some(c), Some(o)) = (cam_us, occ_us) {
        println!("on-CPU time per frame: camera 64x64 {c:.2} us, occupancy 64x64 {o:.2} us");
    }
    Ok(())
}
