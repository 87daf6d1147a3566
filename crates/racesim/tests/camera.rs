//! Camera, occupancy grid and top-down rendering, checked against geometry:
//! pinhole projection formulas, symmetry, mirrored worlds, f64 brute force.

use racesim::camera::Camera;
use racesim::config::{CameraConfig, OccupancyConfig, RenderConfig};
use racesim::geometry::Obb;
use racesim::occupancy::OccupancyMap;
use racesim::render::{render_topdown, write_png, CarView, LidarView};
use racesim::track::Track;
use racesim::Vector;

mod common;
use common::{f1tenth_track, lopsided_track, mirror_track, square_ring};

/// Colors chosen so each pixel's class can be read back whatever the distance shading.
fn probe_config() -> CameraConfig {
    CameraConfig {
        sky_rgb: [0, 0, 255],
        floor_rgb: [0, 200, 0],
        floor_alt_rgb: [0, 120, 0],
        wall_rgb: [250, 250, 250],
        wall_stripe_rgb: [180, 180, 180],
        ..CameraConfig::default()
    }
}

#[derive(Debug, PartialEq, Clone, Copy)]
enum Px {
    Sky,
    Floor,
    Wall,
    Car,
}

fn classify(p: &[u8]) -> Px {
    match (p[0], p[1], p[2]) {
        (0, 0, 255) => Px::Sky,
        (0, g, 0) if g > 0 => Px::Floor,
        (r, g, b) if r == g && g == b => Px::Wall,
        (_, 0, 0) => Px::Car,
        other => panic!("unexpected pixel color {other:?}"),
    }
}

fn column(img: &[u8], w: usize, h: usize, c: usize) -> Vec<Px> {
    (0..h)
        .map(|r| classify(&img[(r * w + c) * 3..(r * w + c) * 3 + 3]))
        .collect()
}

/// First pixel row whose center `r + 0.5` is at or below the continuous row `y`.
fn first_row_at(y: f64) -> i64 {
    (y - 0.5).ceil() as i64
}

fn focal(cfg: &CameraConfig) -> f64 {
    0.5 * cfg.width_px as f64 / (0.5 * cfg.fov_horizontal_rad as f64).tan()
}

#[test]
fn wall_straight_ahead_occupies_pinhole_rows() {
    let track = square_ring(10.0, 6.0);
    let cfg = probe_config();
    let cam = Camera::new(&track, cfg.clone()).unwrap();
    let (w, h) = (cfg.width_px, cfg.height_px);
    let f = focal(&cfg);
    let mut img = vec![0u8; w * h * 3];
    for d in [0.8f64, 1.5, 2.5, 4.0] {
        // Bottom corridor, heading +x toward the outer wall x = 10; eye at 10 - d.
        let eye_x = 10.0 - d;
        let pos = Vector::new((eye_x - cfg.mount_offset_m as f64) as f32, -8.0);
        cam.render(pos, 0.0, &[], &mut img);
        // A wall perpendicular to the heading has forward depth d in every column;
        // the columns whose rays reach it within the corridor (|lateral| < 2 m):
        let top = h as f64 / 2.0 - f * (cfg.wall_height_m - cfg.mount_height_m) as f64 / d;
        let bottom = h as f64 / 2.0 + f * cfg.mount_height_m as f64 / d;
        let mut checked = 0;
        for c in 0..w {
            let u = (w as f64 / 2.0 - (c as f64 + 0.5)) / f;
            if (u * d).abs() > 1.9 {
                continue;
            }
            let col = column(&img, w, h, c);
            let first_wall = col.iter().position(|&p| p == Px::Wall).unwrap() as i64;
            let first_floor = col.iter().position(|&p| p == Px::Floor).unwrap_or(h) as i64;
            assert!(
                (first_wall - first_row_at(top).max(0)).abs() <= 1,
                "d {d} column {c}: wall starts at row {first_wall}, expected {}",
                first_row_at(top)
            );
            assert!(
                (first_floor - first_row_at(bottom).min(h as f64 as i64)).abs() <= 1,
                "d {d} column {c}: floor starts at row {first_floor}, expected {}",
                first_row_at(bottom)
            );
            // Above the wall only sky, below it only floor.
            assert!(col[..first_wall as usize].iter().all(|&p| p == Px::Sky));
            assert!(col[first_floor as usize..].iter().all(|&p| p == Px::Floor));
            checked += 1;
        }
        assert!(checked >= 8, "d {d}: only {checked} columns checked");
    }
}

#[test]
fn car_dead_ahead_is_centered_and_wall_shows_above_it() {
    let track = square_ring(10.0, 6.0);
    let cfg = probe_config();
    let cam = Camera::new(&track, cfg.clone()).unwrap();
    let (w, h) = (cfg.width_px, cfg.height_px);
    let f = focal(&cfg);
    let mut img = vec![0u8; w * h * 3];
    // Eye 4 m from the outer wall, so the wall's top shows 2+ rows above the car's.
    let pos = Vector::new(5.8, -8.0);
    let eye_x = 5.8 + cfg.mount_offset_m as f64;
    // Opponent 2.5 m ahead (rear face), aligned with the heading.
    let rear_face = eye_x + 2.5;
    let (len, wid) = (0.58f32, 0.31f32);
    let car = Obb::new(
        Vector::new((rear_face + 0.5 * len as f64) as f32, -8.0),
        0.0,
        len,
        wid,
    );
    cam.render(pos, 0.0, &[(car, [200, 0, 0])], &mut img);
    let car_cols: Vec<usize> = (0..w)
        .filter(|&c| column(&img, w, h, c).contains(&Px::Car))
        .collect();
    assert!(!car_cols.is_empty(), "the car is not visible");
    let mirrored: Vec<usize> = car_cols.iter().rev().map(|c| w - 1 - c).collect();
    assert_eq!(
        car_cols, mirrored,
        "car columns not symmetric about the image center"
    );
    // Its width in columns: the rear face spans lateral +-wid/2 at depth 2.5 m.
    let expected = f * (wid as f64) / 2.5;
    assert!(
        (car_cols.len() as f64 - expected).abs() <= 1.0,
        "car spans {} columns, expected {expected:.2}",
        car_cols.len()
    );
    // Two layers: sky, wall above the car's top, car, floor.
    let d_wall = 10.0 - eye_x;
    let d_car = 2.5;
    let wall_top = h as f64 / 2.0 - f * (cfg.wall_height_m - cfg.mount_height_m) as f64 / d_wall;
    let car_top = h as f64 / 2.0 - f * (cfg.car_height_m - cfg.mount_height_m) as f64 / d_car;
    let car_bottom = h as f64 / 2.0 + f * cfg.mount_height_m as f64 / d_car;
    for &c in &car_cols {
        let col = column(&img, w, h, c);
        let first_wall = col.iter().position(|&p| p == Px::Wall).unwrap() as i64;
        let first_car = col.iter().position(|&p| p == Px::Car).unwrap() as i64;
        let first_floor = col.iter().position(|&p| p == Px::Floor).unwrap() as i64;
        assert!(
            (first_wall - first_row_at(wall_top)).abs() <= 1,
            "column {c}"
        );
        assert!((first_car - first_row_at(car_top)).abs() <= 1, "column {c}");
        assert!(
            (first_floor - first_row_at(car_bottom)).abs() <= 1,
            "column {c}"
        );
        assert!(first_wall < first_car && first_car < first_floor);
        assert!(col[first_wall as usize..first_car as usize]
            .iter()
            .all(|&p| p == Px::Wall));
    }
}

/// Poses spread around a track, off the centerline and off its heading.
fn poses(track: &Track, n: usize) -> Vec<(Vector, f32)> {
    (0..n)
        .map(|i| {
            let s = track.length_m() * i as f64 / n as f64;
            let (p, yaw) = track.pose_at(s);
            let nrm = Vector::new(-yaw.sin(), yaw.cos());
            let lateral = 0.6 * ((i as f32 * 1.7).sin());
            let dyaw = 0.5 * ((i as f32 * 2.3).cos());
            (p + nrm * lateral, yaw + dyaw)
        })
        .collect()
}

#[test]
fn mirrored_pose_on_mirrored_track_renders_the_mirror_image() {
    // Patterns are kept on: floor tiles and wall stripes are functions of |x| and |y|
    // of the hit point, so they are invariant under the mirror y -> -y.
    let track = lopsided_track(1.0);
    let mirror = mirror_track(&track);
    let cfg = CameraConfig::default();
    let cam = Camera::new(&track, cfg.clone()).unwrap();
    let cam_m = Camera::new(&mirror, cfg.clone()).unwrap();
    let (w, h) = (cfg.width_px, cfg.height_px);
    let mut a = vec![0u8; w * h * 3];
    let mut b = vec![0u8; w * h * 3];
    let m = |p: Vector| Vector::new(p.x, -p.y);
    for (i, (pos, yaw)) in poses(&track, 60).into_iter().enumerate() {
        let (s2, _) = track.pose_at(track.length_m() * (i as f64 + 0.3) / 60.0 + 1.5);
        let body = Obb::new(s2, yaw + 0.4, 0.58, 0.31);
        let body_m = Obb {
            center: m(body.center),
            axis: m(body.axis),
            ..body
        };
        cam.render(pos, yaw, &[(body, cfg.opponent_rgb)], &mut a);
        cam_m.render(m(pos), -yaw, &[(body_m, cfg.opponent_rgb)], &mut b);
        for r in 0..h {
            for c in 0..w {
                let pa = &a[(r * w + c) * 3..(r * w + c) * 3 + 3];
                let pb = &b[(r * w + (w - 1 - c)) * 3..(r * w + (w - 1 - c)) * 3 + 3];
                assert_eq!(pa, pb, "pose {i}: pixel ({r}, {c}) differs from its mirror");
            }
        }
    }
}

/// Nearest wall along a ray, brute force over every segment in f64. Walls are seen
/// from their drivable (left) side only, as in the camera: offset walls can fold
/// into small self-intersecting loops at tight corners, whose back faces are skipped.
fn brute_force_distance(track: &Track, o: (f64, f64), d: (f64, f64)) -> f64 {
    let mut best = f64::INFINITY;
    for s in track.segments() {
        let (ax, ay) = (s.a.x as f64 - o.0, s.a.y as f64 - o.1);
        let (ex, ey) = ((s.b.x - s.a.x) as f64, (s.b.y - s.a.y) as f64);
        if ex * (-ay) - ey * (-ax) <= 0.0 {
            continue;
        }
        let den = d.0 * ey - d.1 * ex;
        if den.abs() < 1e-15 {
            continue;
        }
        let t = (ax * ey - ay * ex) / den;
        let u = (ax * d.1 - ay * d.0) / den;
        if t >= 0.0 && (-1e-9..=1.0 + 1e-9).contains(&u) {
            best = best.min(t);
        }
    }
    best
}

fn check_against_brute_force(track: &Track, n_poses: usize) {
    let cfg = CameraConfig::default();
    let cam = Camera::new(track, cfg.clone()).unwrap();
    let w = cfg.width_px;
    let f = focal(&cfg);
    let mut dist = vec![0f32; w];
    let mut worst = 0f64;
    for (i, (pos, yaw)) in poses(track, n_poses).into_iter().enumerate() {
        cam.wall_distances(pos, yaw, &mut dist);
        let (yaw64, off) = (yaw as f64, cfg.mount_offset_m as f64);
        let fwd = (yaw64.cos(), yaw64.sin());
        let left = (-fwd.1, fwd.0);
        let eye = (pos.x as f64 + fwd.0 * off, pos.y as f64 + fwd.1 * off);
        for (c, &got) in dist.iter().enumerate() {
            let u = (w as f64 / 2.0 - (c as f64 + 0.5)) / f;
            let n = (1.0 + u * u).sqrt();
            let d = ((fwd.0 + left.0 * u) / n, (fwd.1 + left.1 * u) / n);
            let want = brute_force_distance(track, eye, d);
            let err = (got as f64 - want).abs();
            worst = worst.max(err);
            assert!(
                err <= 1e-3 * want.max(1.0),
                "pose {i} column {c}: camera wall at {got} m, brute force {want} m"
            );
        }
    }
    eprintln!("{}: worst wall distance error {worst:.2e} m", track.name);
}

#[test]
fn wall_distances_match_f64_brute_force_on_a_wavy_track() {
    check_against_brute_force(&lopsided_track(1.0), 400);
}

#[test]
fn wall_distances_match_f64_brute_force_on_spielberg() {
    let Some(track) = f1tenth_track("Spielberg") else {
        return;
    };
    check_against_brute_force(&track, 300);
}

#[test]
fn invalid_camera_configs_are_rejected_with_the_value() {
    let track = square_ring(10.0, 6.0);
    let bad = [
        CameraConfig {
            width_px: 0,
            ..CameraConfig::default()
        },
        CameraConfig {
            fov_horizontal_rad: f32::NAN,
            ..CameraConfig::default()
        },
        CameraConfig {
            mount_height_m: 0.6,
            ..CameraConfig::default()
        },
        CameraConfig {
            near_m: -1.0,
            ..CameraConfig::default()
        },
    ];
    let expect = ["0", "NaN", "0.6", "-1"];
    for (cfg, val) in bad.into_iter().zip(expect) {
        let err = Camera::new(&track, cfg).unwrap_err().to_string();
        assert!(err.contains(val), "error {err:?} does not name {val}");
    }
}

/// Whether a point is inside the square ring's drivable area, and not within `margin` of a wall.
fn in_square_ring(p: Vector, outer: f32, inner: f32, margin: f32) -> Option<bool> {
    let m = p.x.abs().max(p.y.abs());
    if (m - outer).abs() < margin || (m - inner).abs() < margin {
        return None;
    }
    Some(m < outer && m > inner)
}

#[test]
fn occupancy_grid_matches_the_analytic_ring() {
    let track = square_ring(10.0, 6.0);
    let cfg = OccupancyConfig::default();
    let occ = OccupancyMap::new(&track, cfg.clone()).unwrap();
    let n = cfg.size_cells;
    let cell = cfg.extent_m / n as f32;
    let mut out = vec![0u8; n * n];
    for (pos, yaw) in [
        (Vector::new(0.0, -7.0), 0.0f32),
        (Vector::new(-3.0, -8.5), 0.3),
        (Vector::new(8.0, 7.5), 2.0),
        (Vector::new(-8.0, 0.0), -1.4),
    ] {
        occ.render(pos, yaw, &[], &mut out);
        let fwd = Vector::new(yaw.cos(), yaw.sin());
        let left = Vector::new(-yaw.sin(), yaw.cos());
        let mut checked = 0;
        for r in 0..n {
            for c in 0..n {
                let ahead = (n as f32 / 2.0 - (r as f32 + 0.5)) * cell;
                let lateral = (n as f32 / 2.0 - (c as f32 + 0.5)) * cell;
                let p = pos + fwd * ahead + left * lateral;
                if let Some(want) = in_square_ring(p, 10.0, 6.0, 0.12) {
                    assert_eq!(
                        out[r * n + c],
                        want as u8,
                        "pose {pos:?}: cell ({r}, {c}) at {p:?}"
                    );
                    checked += 1;
                }
            }
        }
        assert!(checked > n * n * 9 / 10);
    }
}

#[test]
fn occupancy_wall_left_obstacle_ahead() {
    let track = square_ring(10.0, 6.0);
    let cfg = OccupancyConfig::default();
    let occ = OccupancyMap::new(&track, cfg.clone()).unwrap();
    let n = cfg.size_cells;
    let cell = cfg.extent_m / n as f32;
    let mut out = vec![0u8; n * n];
    // Heading +x at y = -7: the inner wall (y = -6) is 1 m to the left, the outer 3 m right.
    let pos = Vector::new(0.0, -7.0);
    let obstacle = Obb::new(Vector::new(2.5, -7.0), 0.0, 0.5, 0.5);
    occ.render(pos, 0.0, &[obstacle], &mut out);
    let at = |ahead: f32, lateral: f32| {
        let r = (n as f32 / 2.0 - ahead / cell) as usize;
        let c = (n as f32 / 2.0 - lateral / cell) as usize;
        out[r * n + c]
    };
    assert_eq!(at(0.05, 0.05), 1, "cell under the car");
    assert_eq!(at(0.0, 0.7), 1, "between the car and the left wall");
    assert_eq!(at(0.0, 1.4), 0, "beyond the left wall");
    assert_eq!(at(0.0, -2.5), 1, "toward the right wall");
    assert_eq!(at(0.0, -3.4), 0, "beyond the right wall");
    assert_eq!(at(2.5, 0.05), 0, "obstacle ahead");
    assert_eq!(at(1.5, 0.05), 1, "before the obstacle");
    assert_eq!(at(-2.5, 0.05), 1, "behind the car, no obstacle");
    // The left wall is on the grid's left half: row through the car, 0s only at small columns.
    let row = n / 2;
    let zeros: Vec<usize> = (0..n).filter(|&c| out[row * n + c] == 0).collect();
    let left_zeros = zeros.iter().filter(|&&c| c < n / 2).count();
    let expected_left = ((5.0 - 1.0) / cell).round() as usize;
    assert!((left_zeros as i64 - expected_left as i64).abs() <= 1);
}

#[test]
fn topdown_shows_cars_and_track_and_png_round_trips() {
    let track = square_ring(10.0, 6.0);
    let cfg = RenderConfig::default();
    let ego = CarView {
        footprint: Obb::new(Vector::new(0.0, -8.0), 0.0, 0.58, 0.31),
        color: [255, 0, 255],
    };
    let ranges = [2.0f32, 1.5];
    let angles = [1.5707964f32, -1.5707964];
    let mut img = Vec::new();
    let (w, h) = render_topdown(
        &track,
        &[ego],
        Some(LidarView {
            origin: Vector::new(0.0, -8.0),
            yaw: 0.0,
            ranges: &ranges,
            angles: &angles,
        }),
        &["LAP 1/3 12.5% 0:21.64".into()],
        &cfg,
        &mut img,
    );
    assert_eq!(w.max(h), cfg.long_side_px);
    assert_eq!(img.len(), w * h * 3);
    // World -> pixel: 22 m square (20 + 2 margin) onto 600 px.
    let s = cfg.long_side_px as f32 / (20.0 + 2.0 * cfg.margin_m);
    let px = |p: Vector| {
        let x = ((p.x + 10.0 + cfg.margin_m) * s) as usize;
        let y = (h as f32 - (p.y + 10.0 + cfg.margin_m) * s) as usize;
        let o = (y * w + x) * 3;
        [img[o], img[o + 1], img[o + 2]]
    };
    assert_eq!(
        px(Vector::new(-0.2, -8.0)),
        ego.color,
        "rear of the ego car"
    );
    assert_eq!(px(Vector::new(0.2, -8.0)), cfg.heading_rgb, "heading mark");
    assert_eq!(px(Vector::new(5.0, -8.0)), cfg.floor_rgb, "corridor floor");
    assert_eq!(
        px(Vector::new(0.0, 0.0)),
        cfg.background_rgb,
        "inside the inner square"
    );
    let wall_near = (-2..=2).any(|k| px(Vector::new(0.0, -10.0 + k as f32 / s)) == cfg.wall_rgb);
    assert!(wall_near, "outer wall");
    assert_eq!(
        px(Vector::new(0.0, -9.0)),
        cfg.lidar_rgb,
        "a LiDAR ray to the right"
    );
    // Text is drawn in the top-left corner.
    let text_px = (0..20 * w)
        .filter(|i| img[i * 3..i * 3 + 3] == cfg.text_rgb)
        .count();
    assert!(text_px > 50);

    let path = std::env::temp_dir().join(format!("racesim_topdown_{}.png", std::process::id()));
    write_png(&path, &img, w, h).unwrap();
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0u8; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!((info.width as usize, info.height as usize), (w, h));
    assert_eq!(&buf[..info.buffer_size()], &img[..]);
    std::fs::remove_file(&path).ok();
    assert!(write_png(&path, &img[..10], w, h).is_err());
}
