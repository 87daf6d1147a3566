//! Oriented rectangles (car and obstacle footprints) and their exact overlap tests.

use super::Segment;
use parry2d::math::Vector;

/// An oriented rectangle (a car footprint): center, unit heading, half extents.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Obb {
    /// Center, meters.
    pub center: Vector,
    /// Unit vector along the length (the car's heading).
    pub axis: Vector,
    /// Half length along `axis`, meters.
    pub half_length: f32,
    /// Half width across `axis`, meters.
    pub half_width: f32,
}

impl Obb {
    /// Rectangle of the given full `length` x `width` centered at `center` with heading `yaw`.
    pub fn new(center: Vector, yaw: f32, length: f32, width: f32) -> Self {
        Obb {
            center,
            axis: Vector::new(yaw.cos(), yaw.sin()),
            half_length: 0.5 * length,
            half_width: 0.5 * width,
        }
    }

    /// Unit vector across the length (heading rotated +90 degrees).
    #[inline]
    pub fn normal(&self) -> Vector {
        Vector::new(-self.axis.y, self.axis.x)
    }

    /// Corners in counter-clockwise order: front-right, front-left, rear-left, rear-right.
    pub fn corners(&self) -> [Vector; 4] {
        let l = self.axis * self.half_length;
        let w = self.normal() * self.half_width;
        [
            self.center + l - w,
            self.center + l + w,
            self.center - l + w,
            self.center - l - w,
        ]
    }

    /// The four edges, counter-clockwise (outside on the right of each edge).
    pub fn edges(&self) -> [Segment; 4] {
        let c = self.corners();
        [
            Segment::new(c[0], c[1]),
            Segment::new(c[1], c[2]),
            Segment::new(c[2], c[3]),
            Segment::new(c[3], c[0]),
        ]
    }

    /// Radius of the circumscribed circle.
    pub fn bounding_radius(&self) -> f32 {
        (self.half_length * self.half_length + self.half_width * self.half_width).sqrt()
    }

    /// Exact separating-axis test against a segment (touching counts as intersecting).
    pub fn intersects_segment(&self, seg: &Segment) -> bool {
        let n = self.normal();
        let pa = seg.a - self.center;
        let pb = seg.b - self.center;
        // Box axes.
        for (axis, half) in [(self.axis, self.half_length), (n, self.half_width)] {
            let a = pa.dot(axis);
            let b = pb.dot(axis);
            if a.min(b) > half || a.max(b) < -half {
                return false;
            }
        }
        // Segment normal.
        let e = seg.b - seg.a;
        let sn = Vector::new(-e.y, e.x);
        let d = pa.dot(sn);
        let r = self.half_length * self.axis.dot(sn).abs() + self.half_width * n.dot(sn).abs();
        d.abs() <= r
    }

    /// Exact separating-axis test against another rectangle.
    pub fn intersects_obb(&self, other: &Obb) -> bool {
        let d = other.center - self.center;
        let axes = [self.axis, self.normal(), other.axis, other.normal()];
        for axis in axes {
            let ra = self.half_length * self.axis.dot(axis).abs()
                + self.half_width * self.normal().dot(axis).abs();
            let rb = other.half_length * other.axis.dot(axis).abs()
                + other.half_width * other.normal().dot(axis).abs();
            if d.dot(axis).abs() > ra + rb {
                return false;
            }
        }
        true
    }
}
