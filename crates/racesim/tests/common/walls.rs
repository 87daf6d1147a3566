//! Independent f64 checks of track walls: crossings, distances, orientation.

use racesim::track::offset::P64;
use racesim::track::Track;
use racesim::Vector;

pub fn v64(p: Vector) -> P64 {
    [p.x as f64, p.y as f64]
}

pub fn orient(a: P64, b: P64, c: P64) -> f64 {
    (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
}

pub fn on_box(a: P64, b: P64, p: P64) -> bool {
    p[0] >= a[0].min(b[0])
        && p[0] <= a[0].max(b[0])
        && p[1] >= a[1].min(b[1])
        && p[1] <= a[1].max(b[1])
}

/// Closed-segment intersection by orientation tests (touching counts).
pub fn segments_touch(a: P64, b: P64, c: P64, d: P64) -> bool {
    let (o1, o2, o3, o4) = (
        orient(a, b, c),
        orient(a, b, d),
        orient(c, d, a),
        orient(c, d, b),
    );
    if ((o1 > 0.0 && o2 < 0.0) || (o1 < 0.0 && o2 > 0.0))
        && ((o3 > 0.0 && o4 < 0.0) || (o3 < 0.0 && o4 > 0.0))
    {
        return true;
    }
    (o1 == 0.0 && on_box(a, b, c))
        || (o2 == 0.0 && on_box(a, b, d))
        || (o3 == 0.0 && on_box(c, d, a))
        || (o4 == 0.0 && on_box(c, d, b))
}

pub fn point_segment_distance(p: P64, a: P64, b: P64) -> f64 {
    let e = [b[0] - a[0], b[1] - a[1]];
    let l2 = e[0] * e[0] + e[1] * e[1];
    let t = (((p[0] - a[0]) * e[0] + (p[1] - a[1]) * e[1]) / l2).clamp(0.0, 1.0);
    (p[0] - a[0] - t * e[0]).hypot(p[1] - a[1] - t * e[1])
}

/// Segments of a closed polyline.
pub fn ring_segments(pts: &[P64]) -> Vec<(P64, P64)> {
    (0..pts.len())
        .map(|i| (pts[i], pts[(i + 1) % pts.len()]))
        .collect()
}

/// Pairs `(i, j)` of non-adjacent segments of the closed polyline that intersect.
pub fn ring_crossings(pts: &[P64]) -> Vec<(usize, usize)> {
    let s = ring_segments(pts);
    let n = s.len();
    let mut out = Vec::new();
    for i in 0..n {
        for j in i + 2..n {
            if i == 0 && j == n - 1 {
                continue;
            }
            if segments_touch(s[i].0, s[i].1, s[j].0, s[j].1) {
                out.push((i, j));
            }
        }
    }
    out
}

/// Every wall segment with its wall index and position, in f64.
pub fn wall_segments(track: &Track) -> Vec<(usize, usize, usize, P64, P64)> {
    let mut out = Vec::new();
    for (w, wall) in track.walls.iter().enumerate() {
        let m = wall.points.len();
        let count = if wall.closed { m } else { m - 1 };
        for i in 0..count {
            out.push((
                w,
                i,
                count,
                v64(wall.points[i]),
                v64(wall.points[(i + 1) % m]),
            ));
        }
    }
    out
}

/// Asserts no two wall segments intersect except neighbours on the same wall.
pub fn assert_walls_simple(track: &Track) {
    let segs = wall_segments(track);
    for (k, &(w1, i1, c1, a, b)) in segs.iter().enumerate() {
        for &(w2, i2, c2, c, d) in &segs[k + 1..] {
            let closed = track.walls[w1].closed;
            let adjacent = w1 == w2 && (i2 == i1 + 1 || (closed && i1 == 0 && i2 == c1 - 1));
            if adjacent {
                continue;
            }
            assert!(
                !segments_touch(a, b, c, d),
                "{}: wall {w1} segment {i1}/{c1} {a:?}-{b:?} meets wall {w2} segment {i2}/{c2} {c:?}-{d:?}",
                track.name
            );
        }
    }
}

pub fn min_wall_distance(track: &Track, p: P64) -> f64 {
    wall_segments(track)
        .iter()
        .map(|&(_, _, _, a, b)| point_segment_distance(p, a, b))
        .fold(f64::INFINITY, f64::min)
}

pub fn signed_area(pts: &[P64]) -> f64 {
    ring_segments(pts)
        .iter()
        .map(|(a, b)| a[0] * b[1] - b[0] * a[1])
        .sum::<f64>()
        / 2.0
}
