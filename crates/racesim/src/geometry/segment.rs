//! Wall segments and the exact ray test against them.

use parry2d::math::Vector;

/// 2D cross product (perp-dot) `a.x * b.y - a.y * b.x`.
#[inline(always)]
pub fn cross(a: Vector, b: Vector) -> f32 {
    a.x * b.y - a.y * b.x
}

/// A wall segment from `a` to `b`, meters, drivable area on its left.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Segment {
    /// Start point.
    pub a: Vector,
    /// End point.
    pub b: Vector,
}

impl Segment {
    /// Segment from `a` to `b`.
    pub fn new(a: Vector, b: Vector) -> Self {
        Segment { a, b }
    }

    /// Length in meters.
    pub fn length(&self) -> f32 {
        (self.b - self.a).length()
    }

    /// Squared distance from `p` to the nearest point of the segment, m^2.
    pub fn distance_squared(&self, p: Vector) -> f32 {
        let e = self.b - self.a;
        let len2 = e.length_squared();
        let t = if len2 > 0.0 {
            ((p - self.a).dot(e) / len2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        (self.a + e * t - p).length_squared()
    }
}

/// Distance along the unit-direction ray `origin + t * dir` to `seg`, if it hits.
///
/// Robust form: the side of the ray each endpoint lies on is computed from that
/// endpoint alone (`cross(p - origin, dir)`), so two segments sharing a vertex
/// evaluate it bit-identically and a ray through the vertex cannot slip between
/// them (parry's closest-point form can, in f32). The hit point is then a convex
/// combination of the endpoints, which stays accurate at grazing angles.
#[inline(always)]
pub fn ray_segment(origin: Vector, dir: Vector, seg: &Segment) -> Option<f32> {
    let pa = seg.a - origin;
    let pb = seg.b - origin;
    let sa = cross(pa, dir);
    let sb = cross(pb, dir);
    let ta = pa.dot(dir);
    let tb = pb.dot(dir);
    ray_hit_from_sides(sa, sb, ta, tb)
}

/// Core of [`ray_segment`], from the endpoints' side values `sa`, `sb` and their
/// projections `ta`, `tb` on the ray direction.
#[inline(always)]
pub fn ray_hit_from_sides(sa: f32, sb: f32, ta: f32, tb: f32) -> Option<f32> {
    if (sa > 0.0 && sb > 0.0) || (sa < 0.0 && sb < 0.0) {
        return None;
    }
    let denom = sa - sb;
    let t = if denom == 0.0 {
        // Collinear with the ray (both sides zero): the nearest point ahead, if any.
        if ta >= 0.0 && tb >= 0.0 {
            ta.min(tb)
        } else if ta >= 0.0 || tb >= 0.0 {
            0.0
        } else {
            return None;
        }
    } else {
        let w = sa / denom; // in [0, 1]: weight of b
        ta + w * (tb - ta)
    };
    (t >= 0.0).then_some(t)
}
