//! Golden tests of the LiDAR: every ray within 1 mm of an f64 brute-force
//! ray/segment reference (the same f32 endpoints converted to f64, every wall
//! segment plus every other car's edges, closest hit) over random and
//! constructed poses on several tracks.

use racesim::config::LidarConfig;
use racesim::geometry::{Obb, Segment};
use racesim::lidar::{Lidar, LidarOptions};
use racesim::rng::Rng;
use racesim::track::{Track, Wall};
use racesim::{SimError, Vector};
use std::f64::consts::PI;

mod common;
use common::{box_track, f1tenth_track, hairpin_track, shipped_tracks, wavy_track};

const TOL_M: f64 = 1e-3;

// ---------------------------------------------------------------- reference

/// f64 brute force: the same f32 inputs converted to f64, closest hit over
/// every wall segment and every Obb edge, perp-dot test with per-vertex sides.
fn reference_scan(
    segs: &[Segment],
    cfg: &LidarConfig,
    origin: Vector,
    yaw: f32,
    others: &[Obb],
) -> Vec<f64> {
    reference_scan_turned(segs, cfg, origin, yaw, others, 0.0)
}

/// [`reference_scan`] with every ray turned by `turn_rad` more.
fn reference_scan_turned(
    segs: &[Segment],
    cfg: &LidarConfig,
    origin: Vector,
    yaw: f32,
    others: &[Obb],
    turn_rad: f64,
) -> Vec<f64> {
    let mut all: Vec<[f64; 4]> = segs
        .iter()
        .map(|s| [s.a.x as f64, s.a.y as f64, s.b.x as f64, s.b.y as f64])
        .collect();
    for o in others {
        for e in o.edges() {
            all.push([e.a.x as f64, e.a.y as f64, e.b.x as f64, e.b.y as f64]);
        }
    }
    let (ox, oy) = (origin.x as f64, origin.y as f64);
    let max_r = cfg.max_range_m as f64;
    (0..cfg.num_rays)
        .map(|i| {
            let ang = yaw as f64 + cfg.ray_angle(i) as f64 + turn_rad;
            let (dx, dy) = (ang.cos(), ang.sin());
            let mut best = max_r;
            for s in &all {
                let (ax, ay, bx, by) = (s[0] - ox, s[1] - oy, s[2] - ox, s[3] - oy);
                let sa = ax * dy - ay * dx;
                let sb = bx * dy - by * dx;
                if (sa > 0.0 && sb > 0.0) || (sa < 0.0 && sb < 0.0) {
                    continue;
                }
                let ta = ax * dx + ay * dy;
                let tb = bx * dx + by * dy;
                let t = if sa == sb {
                    if ta >= 0.0 && tb >= 0.0 {
                        ta.min(tb)
                    } else if ta >= 0.0 || tb >= 0.0 {
                        0.0
                    } else {
                        continue;
                    }
                } else {
                    ta + sa / (sa - sb) * (tb - ta)
                };
                if t >= 0.0 {
                    best = best.min(t);
                }
            }
            best
        })
        .collect()
}

/// Scans with `lidar` and asserts every ray is within [`TOL_M`] of the reference.
fn assert_golden(
    lidar: &Lidar,
    track: &Track,
    origin: Vector,
    yaw: f32,
    others: &[Obb],
    what: &str,
) {
    assert_golden_except(lidar, track, origin, yaw, others, what, None);
}

/// As [`assert_golden`], skipping ray `skip` (an ill-conditioned tangent ray).
fn assert_golden_except(
    lidar: &Lidar,
    track: &Track,
    origin: Vector,
    yaw: f32,
    others: &[Obb],
    what: &str,
    skip: Option<usize>,
) {
    let cfg = lidar.config();
    let mut out = vec![f32::NAN; cfg.num_rays];
    lidar.scan(origin, yaw, others, &mut out);
    let reference = reference_scan(track.segments(), cfg, origin, yaw, others);
    for (i, (&got, &want)) in out.iter().zip(&reference).enumerate() {
        let err = (got as f64 - want).abs();
        assert!(
            err <= TOL_M || skip == Some(i),
            "{what} on {}: ray {i} at origin ({}, {}) yaw {yaw}: got {got}, reference {want} (err {err}), {} others",
            track.name,
            origin.x,
            origin.y,
            others.len()
        );
    }
}

/// Backward-stable check for poses within millimetres of a wall, where a ray
/// grazing the wall is ill-conditioned beyond f32 (range error = t^2 * angle
/// error / distance): every ray must lie within [`TOL_M`] of the reference
/// range of some direction within `ANGLE_EPS_RAD` of the nominal one.
fn assert_backward_stable(lidar: &Lidar, track: &Track, origin: Vector, yaw: f32, what: &str) {
    const ANGLE_EPS_RAD: f64 = 2e-7;
    let cfg = lidar.config();
    let mut out = vec![f32::NAN; cfg.num_rays];
    lidar.scan(origin, yaw, &[], &mut out);
    let segs = track.segments();
    let refs: Vec<Vec<f64>> = [-ANGLE_EPS_RAD, 0.0, ANGLE_EPS_RAD]
        .iter()
        .map(|&d| reference_scan_turned(segs, cfg, origin, yaw, &[], d))
        .collect();
    for (i, &got) in out.iter().enumerate() {
        let lo = refs.iter().map(|r| r[i]).fold(f64::MAX, f64::min);
        let hi = refs.iter().map(|r| r[i]).fold(f64::MIN, f64::max);
        let g = got as f64;
        assert!(
            g >= lo - TOL_M && g <= hi + TOL_M,
            "{what} on {}: ray {i} at ({}, {}) yaw {yaw}: got {got}, reference range [{lo}, {hi}]",
            track.name,
            origin.x,
            origin.y
        );
    }
}

// ---------------------------------------------------------------- poses

fn random_inside_pose(track: &Track, rng: &mut Rng, margin_m: f32) -> (Vector, f32) {
    loop {
        let s = rng.range(0.0, track.length_m());
        let (p, heading) = track.pose_at(s);
        let (wr, wl) = track.widths_at(s);
        let lat = rng.range(-(wr - margin_m) as f64, (wl - margin_m) as f64) as f32;
        let n = Vector::new(-heading.sin(), heading.cos());
        let q = p + n * lat;
        // Keep the pose truly inside: at least margin from every wall.
        let near = track
            .segments()
            .iter()
            .any(|sg| dist_point_segment(q, sg) < margin_m * 0.5);
        if !near {
            let yaw = rng.range(-PI, PI) as f32;
            return (q, yaw);
        }
    }
}

fn dist_point_segment(p: Vector, s: &Segment) -> f32 {
    let e = s.b - s.a;
    let t = ((p - s.a).dot(e) / e.length_squared()).clamp(0.0, 1.0);
    (p - (s.a + e * t)).length()
}

/// 0 to 3 car footprints near `origin`: ahead, behind, beside, some
/// overlapping each other (partial occlusion) or the walls.
fn random_cars(origin: Vector, yaw: f32, rng: &mut Rng) -> Vec<Obb> {
    let k = rng.below(4);
    (0..k)
        .map(|_| {
            let dist = rng.range(0.4, 8.0) as f32;
            let bearing = yaw + rng.range(-PI, PI) as f32;
            let c = origin + Vector::new(bearing.cos(), bearing.sin()) * dist;
            Obb::new(c, rng.range(-PI, PI) as f32, 0.58, 0.31)
        })
        .collect()
}

fn bbox(track: &Track) -> (Vector, Vector) {
    let (mut lo, mut hi) = (Vector::splat(f32::MAX), Vector::splat(f32::MIN));
    for s in track.segments() {
        lo = lo.min(s.a).min(s.b);
        hi = hi.max(s.a).max(s.b);
    }
    (lo, hi)
}

fn test_tracks() -> Vec<Track> {
    let mut v = vec![
        wavy_track(600),
        hairpin_track(),
        box_track(0.25),
        box_track(100.0),
    ];
    v.extend(shipped_tracks());
    v
}

// ---------------------------------------------------------------- tests

#[test]
fn random_poses_inside_match_reference() {
    let cfg = LidarConfig::default();
    for (t, track) in test_tracks().iter().enumerate() {
        let lidar = Lidar::new(track, cfg.clone()).unwrap();
        let mut rng = Rng::new(7, t as u64);
        let mut culled = 0;
        let n = 150;
        for k in 0..n {
            let (o, yaw) = random_inside_pose(track, &mut rng, 0.2);
            culled += lidar.culls_at(o) as usize;
            let cars = if k % 2 == 0 {
                random_cars(o, yaw, &mut rng)
            } else {
                Vec::new()
            };
            assert_golden(&lidar, track, o, yaw, &cars, "inside pose");
        }
        // The fast (culled) path is the one exercised on these closed, clean tracks.
        assert!(
            culled > n * 9 / 10,
            "{}: only {culled}/{n} poses culled",
            track.name
        );
    }
}

#[test]
fn poses_outside_and_near_grid_edge_match_reference() {
    let cfg = LidarConfig::default();
    for (t, track) in test_tracks().iter().enumerate() {
        let lidar = Lidar::new(track, cfg.clone()).unwrap();
        let mut rng = Rng::new(11, t as u64);
        let (lo, hi) = bbox(track);
        for _ in 0..60 {
            // Anywhere in the bounding box grown by 3 m: outside the track,
            // in the island, beyond the grid's 1 m padding.
            let o = Vector::new(
                rng.range(lo.x as f64 - 3.0, hi.x as f64 + 3.0) as f32,
                rng.range(lo.y as f64 - 3.0, hi.y as f64 + 3.0) as f32,
            );
            let yaw = rng.range(-PI, PI) as f32;
            let cars = random_cars(o, yaw, &mut rng);
            assert_golden(&lidar, track, o, yaw, &cars, "outside pose");
        }
        // Right on the walls, both sides, and on wall vertices.
        for _ in 0..60 {
            let s = &track.segments()[rng.below(track.segments().len())];
            let e = s.b - s.a;
            let n = Vector::new(-e.y, e.x) / e.length();
            // (Exactly on a segment is ill-posed: hit at 0 or not flips with rounding.)
            let side = [-1e-3f32, 1e-3, 0.05, -0.05][rng.below(4)];
            let o = s.a + e * (rng.uniform() as f32) + n * side;
            assert_backward_stable(&lidar, track, o, rng.range(-PI, PI) as f32, "on-wall pose");
            assert_golden(
                &lidar,
                track,
                s.a,
                rng.range(-PI, PI) as f32,
                &[],
                "on-vertex pose",
            );
        }
    }
}

#[test]
fn rays_through_wall_vertices_do_not_leak() {
    let cfg = LidarConfig::default();
    let mut exercised = 0;
    for (t, track) in test_tracks().iter().enumerate() {
        let lidar = Lidar::new(track, cfg.clone()).unwrap();
        let segs = track.segments();
        let mut rng = Rng::new(13, t as u64);
        let mut out = vec![0.0f32; cfg.num_rays];
        for _ in 0..300 {
            let (o, _) = random_inside_pose(track, &mut rng, 0.2);
            // A vertex shared by two consecutive segments, within range.
            let j = rng.below(segs.len());
            let (prev, next) = (segs[j], segs[(j + 1) % segs.len()]);
            if prev.b != next.a {
                continue;
            }
            let v = prev.b;
            let dv = v - o;
            let dist = (dv.x as f64).hypot(dv.y as f64);
            if dist > 14.0 {
                continue;
            }
            let k = rng.below(cfg.num_rays);
            let yaw = ((dv.y as f64).atan2(dv.x as f64) - cfg.ray_angle(k) as f64) as f32;
            // A ray tangent to the wall at the vertex (both neighbours on one
            // side) is ill-conditioned: hit or miss flips with the last bit.
            let ang = yaw as f64 + cfg.ray_angle(k) as f64;
            let side =
                |p: Vector| ((p.x - o.x) as f64) * ang.sin() - ((p.y - o.y) as f64) * ang.cos();
            let crossing = side(prev.a) * side(next.b) < 0.0;
            let skip = (!crossing).then_some(k);
            assert_golden_except(&lidar, track, o, yaw, &[], "vertex ray", skip);
            // Rays the wall truly crosses at the vertex and that reach it are leak checks.
            let reference = reference_scan(segs, &cfg, o, yaw, &[]);
            if crossing && (reference[k] - dist).abs() < 1e-3 {
                lidar.scan(o, yaw, &[], &mut out);
                assert!(
                    (out[k] as f64) <= dist + TOL_M,
                    "leak through vertex ({}, {}) on {}: {} > {dist}",
                    v.x,
                    v.y,
                    track.name,
                    out[k]
                );
                exercised += 1;
            }
        }
    }
    assert!(
        exercised > 200,
        "only {exercised} vertex rays reached their vertex"
    );
}

#[test]
fn box_track_corners_and_grazing_rays() {
    let cfg = LidarConfig::default();
    for piece in [0.25, 100.0] {
        let track = box_track(piece);
        let lidar = Lidar::new(&track, cfg.clone()).unwrap();
        let mut out = vec![0.0f32; cfg.num_rays];
        // Ray `center` points along +x when yaw = -ray_angle(center).
        let center = cfg.num_rays / 2;
        let yaw0 = -cfg.ray_angle(center);
        // Grazing along the inner wall's bottom edge (y = 2, x in [2, 18]).
        for (dy, want) in [(-1e-4f32, 15.0f32), (-1e-2, 15.0), (1e-4, 1.0), (1e-2, 1.0)] {
            let o = Vector::new(1.0, 2.0 + dy);
            lidar.scan(o, yaw0, &[], &mut out);
            assert!(
                (out[center] - want).abs() < 1e-3,
                "graze dy {dy}: got {}, want {want}",
                out[center]
            );
            assert_golden(&lidar, &track, o, yaw0, &[], "grazing pose");
        }
        // Shallow hit on the outer bottom wall (y = 0): from height h at angle
        // -a the ray lands at h / tan(a).
        let (h, a) = (0.3f32, 0.05f32);
        lidar.scan(Vector::new(1.0, h), yaw0 - a, &[], &mut out);
        let want = (h as f64 / (a as f64).sin()) as f32;
        assert!(
            (out[center] - want).abs() < 1e-3,
            "shallow: {} vs {want}",
            out[center]
        );
        // Poses near every corner, all headings.
        let mut rng = Rng::new(17, piece as u64);
        for c in [
            [0.0, 0.0],
            [20.0, 0.0],
            [20.0, 12.0],
            [0.0, 12.0],
            [2.0, 2.0],
            [18.0, 2.0],
            [18.0, 10.0],
            [2.0, 10.0],
        ] {
            for _ in 0..12 {
                let o = Vector::new(
                    (c[0] + rng.range(-0.6, 0.6)) as f32,
                    (c[1] + rng.range(-0.6, 0.6)) as f32,
                );
                let yaw = rng.range(-PI, PI) as f32;
                assert_golden(
                    &lidar,
                    &track,
                    o,
                    yaw,
                    &random_cars(o, yaw, &mut rng),
                    "corner pose",
                );
            }
        }
        // Aimed exactly at each corner from inside the track: hits at its distance.
        for (o, c) in [
            ([1.0f32, 1.0f32], [0.0f32, 0.0f32]),
            ([1.0, 1.0], [2.0, 2.0]),
            ([19.0, 11.0], [18.0, 10.0]),
        ] {
            let (o, c) = (Vector::new(o[0], o[1]), Vector::new(c[0], c[1]));
            let d = c - o;
            lidar.scan(o, d.y.atan2(d.x) + yaw0, &[], &mut out);
            assert!(
                (out[center] - d.length()).abs() < 1e-3,
                "corner ray {}",
                out[center]
            );
        }
    }
}

#[test]
fn cars_ahead_behind_and_occluded() {
    let track = box_track(0.25);
    let cfg = LidarConfig::default();
    let lidar = Lidar::new(&track, cfg.clone()).unwrap();
    let o = Vector::new(5.0, 1.0);
    let mut out = vec![0.0f32; cfg.num_rays];
    let center = cfg.num_rays / 2;
    let yaw0 = -cfg.ray_angle(center); // ray `center` along +x
    let ahead = Obb::new(Vector::new(8.0, 1.0), 0.0, 0.58, 0.31);
    // Same car further on, hidden behind the first one except its edges.
    let hidden = Obb::new(Vector::new(10.0, 1.0), 0.0, 0.58, 0.4);
    let behind = Obb::new(Vector::new(4.0, 0.5), 0.0, 0.58, 0.31);
    let cars = [ahead, hidden, behind];
    lidar.scan(o, yaw0, &cars, &mut out);
    // Ahead: the rear bumper at x = 8 - 0.29.
    assert!((out[center] - 2.71).abs() < 1e-4, "ahead {}", out[center]);
    assert_golden(&lidar, &track, o, 0.0, &cars, "cars");
    assert_golden(&lidar, &track, o, PI as f32, &cars, "cars reversed");
    // Without the front car, the hidden one is seen at its rear bumper.
    lidar.scan(o, yaw0, &[hidden], &mut out);
    assert!((out[center] - 4.71).abs() < 1e-4, "hidden {}", out[center]);
    assert_golden(&lidar, &track, o, 2.5, &cars, "cars behind");
}

#[test]
fn build_options_all_match_reference() {
    let track = hairpin_track();
    let mut rng = Rng::new(23, 0);
    let poses: Vec<(Vector, f32)> = (0..40)
        .map(|_| random_inside_pose(&track, &mut rng, 0.2))
        .collect();
    for opts in [
        LidarOptions {
            use_grid: false,
            cull_back_faces: false,
            cell_m: 1.0,
        },
        LidarOptions {
            use_grid: true,
            cull_back_faces: false,
            cell_m: 1.0,
        },
        LidarOptions {
            use_grid: true,
            cull_back_faces: true,
            cell_m: 0.5,
        },
        LidarOptions {
            use_grid: true,
            cull_back_faces: true,
            cell_m: 2.0,
        },
    ] {
        let lidar = Lidar::with_options(&track, LidarConfig::default(), opts.clone()).unwrap();
        for &(o, yaw) in &poses {
            assert_golden(&lidar, &track, o, yaw, &[], &format!("{opts:?}"));
        }
    }
}

#[test]
fn other_fields_of_view_and_ray_counts_match_reference() {
    let track = wavy_track(600);
    let mut rng = Rng::new(29, 0);
    for (num_rays, fov_deg, range) in [
        (1usize, 270.0f32, 15.0f32),
        (7, 20.0, 15.0),
        (360, 360.0, 30.0),
        (2000, 359.0, 5.0),
        (64, 90.0, 0.5),
    ] {
        let cfg = LidarConfig {
            num_rays,
            fov_rad: fov_deg.to_radians(),
            max_range_m: range,
            ..LidarConfig::default()
        };
        let lidar = Lidar::new(&track, cfg).unwrap();
        for _ in 0..20 {
            let (o, yaw) = random_inside_pose(&track, &mut rng, 0.2);
            let cars = random_cars(o, yaw, &mut rng);
            assert_golden(
                &lidar,
                &track,
                o,
                yaw,
                &cars,
                &format!("{num_rays} rays {fov_deg} deg"),
            );
        }
    }
}

#[test]
fn dense_track_and_real_maps_match_reference() {
    let mut tracks = vec![wavy_track(5000)];
    tracks.extend(
        ["Spielberg", "Catalunya"]
            .iter()
            .filter_map(|n| f1tenth_track(n)),
    );
    for (t, track) in tracks.iter().enumerate() {
        let lidar = Lidar::new(track, LidarConfig::default()).unwrap();
        let mut rng = Rng::new(31, t as u64);
        for _ in 0..25 {
            let (o, yaw) = random_inside_pose(track, &mut rng, 0.2);
            let cars = random_cars(o, yaw, &mut rng);
            assert_golden(&lidar, track, o, yaw, &cars, "dense/real");
        }
    }
}

#[test]
fn self_crossing_walls_disable_culling_and_stay_exact() {
    // A figure-eight-ish wall crossing itself: culling would be unsafe.
    let pts = vec![
        Vector::new(0.0, 0.0),
        Vector::new(10.0, 5.0),
        Vector::new(10.0, 0.0),
        Vector::new(0.0, 5.0),
    ];
    let n = pts.len();
    let track = Track::from_parts(
        "crossed",
        "self-crossing wall",
        pts.clone(),
        vec![1.0; n],
        vec![1.0; n],
        vec![Wall {
            points: pts,
            closed: true,
        }],
    )
    .unwrap();
    let lidar = Lidar::new(&track, LidarConfig::default()).unwrap();
    let mut rng = Rng::new(37, 0);
    for _ in 0..40 {
        let o = Vector::new(rng.range(-1.0, 11.0) as f32, rng.range(-1.0, 6.0) as f32);
        assert!(!lidar.culls_at(o));
        assert_golden(
            &lidar,
            &track,
            o,
            rng.range(-PI, PI) as f32,
            &[],
            "crossed walls",
        );
    }
}

#[test]
fn ray_angles_span_the_field_of_view() {
    let track = box_track(100.0);
    let lidar = Lidar::new(&track, LidarConfig::default()).unwrap();
    let a = lidar.ray_angles();
    assert_eq!(a.len(), 1080);
    assert!((a[0] as f64 + 135f64.to_radians()).abs() < 1e-6);
    assert!((a[1079] as f64 - 135f64.to_radians()).abs() < 1e-6);
    let step = 270f64.to_radians() / 1079.0;
    for w in a.windows(2) {
        assert!(((w[1] - w[0]) as f64 - step).abs() < 1e-6);
    }
}

#[test]
fn invalid_configs_are_rejected_with_the_value() {
    let track = box_track(100.0);
    let base = LidarConfig::default();
    let cases: Vec<(LidarConfig, &str)> = vec![
        (
            LidarConfig {
                num_rays: 0,
                ..base.clone()
            },
            "num_rays is 0",
        ),
        (
            LidarConfig {
                fov_rad: 0.0,
                ..base.clone()
            },
            "fov_rad is 0",
        ),
        (
            LidarConfig {
                fov_rad: 7.0,
                ..base.clone()
            },
            "fov_rad is 7",
        ),
        (
            LidarConfig {
                fov_rad: f32::NAN,
                ..base.clone()
            },
            "fov_rad is NaN",
        ),
        (
            LidarConfig {
                max_range_m: -1.0,
                ..base.clone()
            },
            "max_range_m is -1",
        ),
        (
            LidarConfig {
                max_range_m: f32::INFINITY,
                ..base.clone()
            },
            "max_range_m is inf",
        ),
        (
            LidarConfig {
                noise_std_m: -0.1,
                ..base.clone()
            },
            "noise_std_m is -0.1",
        ),
        (
            LidarConfig {
                noise_std_m: f32::NAN,
                ..base.clone()
            },
            "noise_std_m is NaN",
        ),
    ];
    for (cfg, msg) in cases {
        match Lidar::new(&track, cfg) {
            Err(SimError::Config(m)) => assert!(m.contains(msg), "{m:?} lacks {msg:?}"),
            other => panic!("expected a config error containing {msg:?}, got {other:?}"),
        }
    }
    let full = LidarConfig {
        fov_rad: 360f32.to_radians(),
        ..base
    };
    assert!(Lidar::new(&track, full).is_ok());
}
