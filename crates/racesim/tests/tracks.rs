//! Track geometry: the shipped tracks and the walls offset from a centerline, checked
//! against f64 brute force and hand-computed geometry.

use proptest::prelude::*;
use racesim::track::offset::{offset_curve, remove_loops, Centerline, Side, P64};
use racesim::track::{list_shipped, Track};
use racesim::Vector;

mod common;
use common::walls::*;

// ---------- shipped tracks ----------

const SHIPPED: [(&str, f64, f64, f64, f64); 4] = [
    // name, min length, max length, min total width, max total width
    ("training", 80.0, 130.0, 1.9, 2.2),
    ("head_to_head", 70.0, 80.0, 3.5, 4.0),
    ("oval_chicane", 70.0, 110.0, 1.9, 2.2),
    ("technical", 70.0, 110.0, 1.9, 2.2),
];

#[test]
fn shipped_tracks_are_listed_and_load_by_name() {
    let names = list_shipped();
    assert_eq!(names, SHIPPED.iter().map(|s| s.0).collect::<Vec<_>>());
    for name in names {
        let t = Track::shipped(name).unwrap();
        assert_eq!(t.name, name);
        assert!(!t.description.is_empty() && !t.description.contains('\n'));
        let again = Track::load(name).unwrap();
        assert_eq!(again.centerline, t.centerline);
    }
}

#[test]
fn shipped_tracks_have_the_documented_length_and_width() {
    for (name, lo, hi, wlo, whi) in SHIPPED {
        let t = Track::shipped(name).unwrap();
        let n = t.centerline.len();
        // Independent f64 length of the closed centerline.
        let len: f64 = (0..n)
            .map(|i| {
                (v64(t.centerline[(i + 1) % n])[0] - v64(t.centerline[i])[0])
                    .hypot(v64(t.centerline[(i + 1) % n])[1] - v64(t.centerline[i])[1])
            })
            .sum();
        assert!(
            (len - t.length_m()).abs() < 1e-3,
            "{name}: {len} vs {}",
            t.length_m()
        );
        assert!(
            (lo..=hi).contains(&len),
            "{name}: length {len} outside {lo}..{hi}"
        );
        for i in 0..n {
            let w = (t.width_left[i] + t.width_right[i]) as f64;
            assert!((wlo..=whi).contains(&w), "{name}: width {w} at {i}");
        }
        // Closed: the closing gap is like any other step (0.1-0.2 m resampling).
        let gap = (t.centerline[0] - t.centerline[n - 1]).length();
        assert!((0.1..=0.2).contains(&gap), "{name}: closing gap {gap}");
        assert!(t.walls.iter().all(|w| w.closed) && t.walls.len() == 2);
    }
}

#[test]
fn shipped_tracks_have_no_corner_tighter_than_two_meters() {
    for (name, ..) in SHIPPED {
        let t = Track::shipped(name).unwrap();
        let n = t.centerline.len();
        let k = 3; // circumradius of points 3 steps apart (~0.45 m): rounding noise is far below the sagitta
        for i in 0..n {
            let (a, b, c) = (
                v64(t.centerline[(i + n - k) % n]),
                v64(t.centerline[i]),
                v64(t.centerline[(i + k) % n]),
            );
            let (ab, bc, ca) = (
                (b[0] - a[0]).hypot(b[1] - a[1]),
                (c[0] - b[0]).hypot(c[1] - b[1]),
                (a[0] - c[0]).hypot(a[1] - c[1]),
            );
            let area2 = orient(a, b, c).abs();
            let r = if area2 == 0.0 {
                f64::INFINITY
            } else {
                ab * bc * ca / (2.0 * area2)
            };
            assert!(r >= 1.9, "{name}: radius {r:.2} m at centerline point {i}");
        }
    }
}

#[test]
fn shipped_walls_do_not_intersect_themselves_or_each_other() {
    for (name, ..) in SHIPPED {
        assert_walls_simple(&Track::shipped(name).unwrap());
    }
}

#[test]
fn shipped_centerlines_stay_clear_of_the_walls() {
    for (name, ..) in SHIPPED {
        let t = Track::shipped(name).unwrap();
        let min_w = t
            .width_left
            .iter()
            .chain(&t.width_right)
            .fold(f32::MAX, |a, &b| a.min(b)) as f64;
        for (i, &p) in t.centerline.iter().enumerate() {
            let d = min_wall_distance(&t, v64(p));
            assert!(
                d >= 0.8 * min_w,
                "{name}: centerline point {i} only {d:.3} m from a wall"
            );
        }
    }
}

#[test]
fn shipped_walls_have_the_track_on_their_left() {
    for (name, ..) in SHIPPED {
        let t = Track::shipped(name).unwrap();
        // A point just left of each wall segment's midpoint is on the track: within the
        // widths of the centerline.
        for wall in &t.walls {
            let m = wall.points.len();
            for i in (0..m).step_by(7) {
                let (a, b) = (wall.points[i], wall.points[(i + 1) % m]);
                let e = (b - a).normalize();
                let probe = (a + b) * 0.5 + Vector::new(-e.y, e.x) * 0.05;
                let pr = t.project(probe);
                let (wr, wl) = t.widths_at(pr.s_m);
                assert!(
                    pr.lateral_m > -wr && pr.lateral_m < wl,
                    "{name}: probe {probe:?} lateral {} off track",
                    pr.lateral_m
                );
            }
        }
    }
}

#[test]
fn pose_at_projects_back_to_the_same_arc_length() {
    for (name, ..) in SHIPPED {
        let t = Track::shipped(name).unwrap();
        let len = t.length_m();
        for k in 0..200 {
            let s = len * (k as f64 + 0.37) / 200.0;
            let (p, yaw) = t.pose_at(s);
            let pr = t.project(p);
            let ds = (pr.s_m - s + len / 2.0).rem_euclid(len) - len / 2.0;
            assert!(ds.abs() < 2e-3, "{name}: s {s} projects to {}", pr.s_m);
            assert!(pr.lateral_m.abs() < 1e-3);
            let t_yaw = pr.tangent.y.atan2(pr.tangent.x);
            let dyaw = (t_yaw - yaw + std::f32::consts::PI).rem_euclid(std::f32::consts::TAU)
                - std::f32::consts::PI;
            assert!(
                dyaw.abs() < 1e-3,
                "{name}: heading {yaw} vs tangent {t_yaw}"
            );
        }
    }
}

// ---------- offset walls ----------

fn circle(r: f64, n: usize, w: f64) -> Centerline {
    let rows: Vec<[f64; 4]> = (0..n)
        .map(|i| {
            let a = std::f64::consts::TAU * i as f64 / n as f64;
            [r * a.cos(), r * a.sin(), w, w]
        })
        .collect();
    Centerline::from_rows(&rows, "circle").unwrap()
}

#[test]
fn offset_walls_of_a_circle_are_concentric_circles_with_the_track_on_the_left() {
    // Counter-clockwise circle of radius 5, widths 1: right wall radius 6 traversed CCW,
    // left wall radius 4 traversed CW (reversed), so the ring is on the left of both.
    let cl = circle(5.0, 400, 1.0);
    let right = cl.wall(Side::Right);
    let left = cl.wall(Side::Left);
    for p in &right {
        assert!((p[0].hypot(p[1]) - 6.0).abs() < 1e-9);
    }
    for p in &left {
        assert!((p[0].hypot(p[1]) - 4.0).abs() < 1e-9);
    }
    let ring_area = |r: f64| {
        std::f64::consts::PI
            * r
            * r
            * (400.0 / std::f64::consts::TAU * (std::f64::consts::TAU / 400.0).sin())
    };
    assert!((signed_area(&right) - ring_area(6.0)).abs() < 1e-6);
    assert!((signed_area(&left) + ring_area(4.0)).abs() < 1e-6);
}

#[test]
fn mirrored_centerline_gives_mirrored_walls() {
    // Mirroring x -> -x reverses the turning direction: the right wall of the mirror is
    // the mirror of the left wall (reversed again by the mirroring of orientation).
    let t = Track::shipped("technical").unwrap();
    let rows: Vec<[f64; 4]> = t
        .centerline
        .iter()
        .zip(t.width_right.iter().zip(&t.width_left))
        .map(|(p, (&r, &l))| [p.x as f64, p.y as f64, r as f64, l as f64])
        .collect();
    let cl = Centerline::from_rows(&rows, "t").unwrap();
    let mirrored: Vec<[f64; 4]> = rows.iter().map(|r| [-r[0], r[1], r[3], r[2]]).collect();
    let cm = Centerline::from_rows(&mirrored, "m").unwrap();
    let left = cl.wall(Side::Left);
    let mut right_m: Vec<P64> = cm.wall(Side::Right).iter().map(|p| [-p[0], p[1]]).collect();
    right_m.reverse();
    assert_eq!(left.len(), right_m.len());
    for (a, b) in left.iter().zip(&right_m) {
        assert!(
            (a[0] - b[0]).abs() < 1e-9 && (a[1] - b[1]).abs() < 1e-9,
            "{a:?} vs {b:?}"
        );
    }
}

/// A counter-clockwise triangle with rounded corners (radius `r[k]` at corner `k`),
/// sampled every ~`step` meters, as centerline points.
fn rounded_triangle(corners: [P64; 3], radii: [f64; 3], step: f64) -> Vec<P64> {
    let mut pts = Vec::new();
    let mut arcs = Vec::new();
    for k in 0..3 {
        let (p, prev, next) = (corners[k], corners[(k + 2) % 3], corners[(k + 1) % 3]);
        let u = normalize([prev[0] - p[0], prev[1] - p[1]]);
        let v = normalize([next[0] - p[0], next[1] - p[1]]);
        let theta = (u[0] * v[0] + u[1] * v[1]).acos(); // interior angle
        let bis = normalize([u[0] + v[0], u[1] + v[1]]);
        let r = radii[k];
        let c = [
            p[0] + bis[0] * r / (theta / 2.0).sin(),
            p[1] + bis[1] * r / (theta / 2.0).sin(),
        ];
        let t_in = [
            p[0] + u[0] * r / (theta / 2.0).tan(),
            p[1] + u[1] * r / (theta / 2.0).tan(),
        ];
        let t_out = [
            p[0] + v[0] * r / (theta / 2.0).tan(),
            p[1] + v[1] * r / (theta / 2.0).tan(),
        ];
        arcs.push((c, t_in, t_out, r));
    }
    for k in 0..3 {
        let (c, t_in, t_out, r) = arcs[k];
        let a0 = (t_in[1] - c[1]).atan2(t_in[0] - c[0]);
        let mut a1 = (t_out[1] - c[1]).atan2(t_out[0] - c[0]);
        while a1 < a0 {
            a1 += std::f64::consts::TAU;
        }
        let na = (((a1 - a0) * r / step).ceil() as usize).max(2);
        for j in 0..na {
            let a = a0 + (a1 - a0) * j as f64 / na as f64;
            pts.push([c[0] + r * a.cos(), c[1] + r * a.sin()]);
        }
        let next_in = arcs[(k + 1) % 3].1;
        let len = (next_in[0] - t_out[0]).hypot(next_in[1] - t_out[1]);
        let ns = ((len / step).ceil() as usize).max(1);
        for j in 0..ns {
            let t = j as f64 / ns as f64;
            pts.push([
                t_out[0] + t * (next_in[0] - t_out[0]),
                t_out[1] + t * (next_in[1] - t_out[1]),
            ]);
        }
    }
    pts
}

fn normalize(v: P64) -> P64 {
    let l = v[0].hypot(v[1]);
    [v[0] / l, v[1] / l]
}

fn polyline_distance(p: P64, ring: &[P64]) -> f64 {
    ring_segments(ring)
        .iter()
        .map(|&(a, b)| point_segment_distance(p, a, b))
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn hairpin_tighter_than_the_width_folds_and_the_loop_is_cut_out() {
    // Corner 0 is a 23-degree hairpin of radius 0.4 m; the track is 1 m wide each side, so
    // the inner (left, for a CCW circuit) offset folds over itself there.
    let corners = [[0.0, 0.0], [20.0, -4.0], [20.0, 4.0]];
    let cl_pts = rounded_triangle(corners, [0.4, 3.0, 3.0], 0.05);
    let w = 1.0;
    let raw = offset_curve(&cl_pts, &vec![w; cl_pts.len()], Side::Left);
    assert!(
        !ring_crossings(&raw).is_empty(),
        "the raw inner offset must fold at the hairpin"
    );
    let kept = remove_loops(raw.clone());
    assert!(
        ring_crossings(&kept).is_empty(),
        "loops left: {:?}",
        ring_crossings(&kept)
    );
    assert!(kept.len() < raw.len());
    // Outer envelope: every kept vertex is (about) a full width from the whole centerline;
    // the raw fold had vertices much closer.
    let raw_min = raw
        .iter()
        .map(|&p| polyline_distance(p, &cl_pts))
        .fold(f64::INFINITY, f64::min);
    assert!(raw_min < 0.5 * w, "raw fold min distance {raw_min}");
    for &p in &kept {
        let d = polyline_distance(p, &cl_pts);
        assert!(
            d > 0.99 * w,
            "kept vertex {p:?} only {d} from the centerline"
        );
    }
    // Hand-computed apex: the two offset edges of corner 0 meet on its bisector at
    // w / sin(theta / 2) from the corner.
    let half = (4.0f64 / 20.0).atan(); // half of the interior angle at corner 0
    let apex = [w / half.sin(), 0.0];
    let nearest = kept
        .iter()
        .map(|p| (p[0] - apex[0]).hypot(p[1] - apex[1]))
        .fold(f64::INFINITY, f64::min);
    assert!(
        nearest < 1e-3,
        "no kept vertex at the apex {apex:?} (nearest {nearest})"
    );
    // The right (outer) offset never folds.
    let outer = offset_curve(&cl_pts, &vec![w; cl_pts.len()], Side::Right);
    let oc = ring_crossings(&outer);
    assert!(
        oc.is_empty(),
        "outer crossings {:?} at {:?}",
        oc,
        oc.iter()
            .map(|&(i, j)| (outer[i], outer[j]))
            .collect::<Vec<_>>()
    );
    // And the full track builds with simple walls.
    let rows: Vec<[f64; 4]> = cl_pts.iter().map(|p| [p[0], p[1], w, w]).collect();
    let t = Centerline::from_rows(&rows, "hairpin")
        .unwrap()
        .into_track("hairpin", "", true, vec![])
        .unwrap();
    assert_walls_simple(&t);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn loop_removal_always_leaves_a_simple_ring(pts in proptest::collection::vec((-5.0f64..5.0, -5.0f64..5.0), 3..25)) {
        let ring: Vec<P64> = pts.iter().map(|p| [p.0, p.1]).collect();
        let kept = remove_loops(ring);
        prop_assert!(ring_crossings(&kept).is_empty() || kept.len() < 4);
    }
}
