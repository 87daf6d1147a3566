//! Points in f64 and the predicates on them that the once-per-track geometry uses
//! (wall offsets and loop removal, map contours, the LiDAR's cell lists and culling).

use parry2d::math::Vector;

/// A point in f64, meters.
pub type P64 = [f64; 2];

/// f64 point to the crate's f32 vector.
pub fn to_f32(p: P64) -> Vector {
    Vector::new(p[0] as f32, p[1] as f32)
}

/// The crate's f32 vector as an f64 point (exact).
pub fn to_p64(v: Vector) -> P64 {
    [v.x as f64, v.y as f64]
}

/// `a - b`.
pub fn sub(a: P64, b: P64) -> P64 {
    [a[0] - b[0], a[1] - b[1]]
}

/// 2D cross product (perp-dot) `a.x * b.y - a.y * b.x`.
pub fn cross(a: P64, b: P64) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

/// Orientation of `c` relative to the line `a -> b`: positive when `c` is on its left,
/// negative on its right, 0 on the line (twice the signed area of the triangle).
pub fn orient(a: P64, b: P64, c: P64) -> f64 {
    cross(sub(b, a), sub(c, a))
}

/// Distance from `p` to the segment `a-b` (to the point `a` when `a == b`).
pub fn point_segment_distance(p: P64, a: P64, b: P64) -> f64 {
    let e = [b[0] - a[0], b[1] - a[1]];
    let len2 = e[0] * e[0] + e[1] * e[1];
    let t = if len2 > 0.0 {
        (((p[0] - a[0]) * e[0] + (p[1] - a[1]) * e[1]) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p[0] - a[0] - t * e[0]).hypot(p[1] - a[1] - t * e[1])
}

/// Parameters `(t, u)` where segments `a-b` and `c-d` cross (`a + t (b - a) = c + u (d - c)`,
/// both in `[0, 1]`), if they do; parallel segments count as not crossing.
pub fn segment_crossing(a: P64, b: P64, c: P64, d: P64) -> Option<(f64, f64)> {
    let e = sub(b, a);
    let f = sub(d, c);
    let denom = cross(e, f);
    if denom == 0.0 {
        return None;
    }
    let ac = sub(c, a);
    let t = cross(ac, f) / denom;
    let u = cross(ac, e) / denom;
    ((0.0..=1.0).contains(&t) && (0.0..=1.0).contains(&u)).then_some((t, u))
}

/// Whether segments `a-b` and `c-d` touch or cross (collinear overlaps and shared
/// endpoints count, unlike [`segment_crossing`]).
pub fn segments_touch(a: P64, b: P64, c: P64, d: P64) -> bool {
    let (o1, o2) = (orient(a, b, c), orient(a, b, d));
    let (o3, o4) = (orient(c, d, a), orient(c, d, b));
    if o1 == 0.0 && o2 == 0.0 {
        // Collinear: overlap of the projections on the longer axis.
        let ax = if (b[0] - a[0]).abs() >= (b[1] - a[1]).abs() {
            0
        } else {
            1
        };
        let (l1, h1) = (a[ax].min(b[ax]), a[ax].max(b[ax]));
        let (l2, h2) = (c[ax].min(d[ax]), c[ax].max(d[ax]));
        return l1 <= h2 && l2 <= h1;
    }
    o1 * o2 <= 0.0 && o3 * o4 <= 0.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn point_segment_distance_to_the_interior_the_ends_and_a_point_segment() {
        let (a, b) = ([0.0, 0.0], [4.0, 0.0]);
        assert_eq!(point_segment_distance([1.0, 3.0], a, b), 3.0);
        assert_eq!(point_segment_distance([7.0, 4.0], a, b), 5.0); // beyond b: 3-4-5
        assert_eq!(point_segment_distance([-3.0, -4.0], a, b), 5.0); // before a
        assert_eq!(point_segment_distance([3.0, 4.0], a, a), 5.0);
    }

    #[test]
    fn segment_crossing_gives_both_parameters() {
        let x = segment_crossing([0.0, 0.0], [4.0, 0.0], [1.0, -1.0], [1.0, 3.0]);
        assert_eq!(x, Some((0.25, 0.25)));
        assert_eq!(
            segment_crossing([0.0, 0.0], [4.0, 0.0], [5.0, -1.0], [5.0, 3.0]),
            None
        );
        assert_eq!(
            segment_crossing([0.0, 0.0], [4.0, 0.0], [0.0, 1.0], [4.0, 1.0]),
            None
        );
    }

    #[test]
    fn touching_and_crossing_segments_are_detected() {
        assert!(segments_touch(
            [0.0, 0.0],
            [2.0, 2.0],
            [0.0, 2.0],
            [2.0, 0.0]
        ));
        assert!(segments_touch(
            [0.0, 0.0],
            [2.0, 0.0],
            [1.0, 0.0],
            [3.0, 0.0]
        ));
        assert!(segments_touch(
            [0.0, 0.0],
            [2.0, 0.0],
            [1.0, 0.0],
            [1.0, 5.0]
        ));
        assert!(!segments_touch(
            [0.0, 0.0],
            [2.0, 0.0],
            [0.0, 1.0],
            [2.0, 1.0]
        ));
        assert!(!segments_touch(
            [0.0, 0.0],
            [2.0, 0.0],
            [3.0, 0.0],
            [4.0, 0.0]
        ));
    }
}
