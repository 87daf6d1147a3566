//! Exact 2D primitives shared by the sensors and the collision checks.
//!
//! Walls are line segments in f32 (parry's [`Vector`]). By convention every wall
//! segment `a -> b` has the drivable area on its *left* (counter-clockwise
//! normal `perp(b - a)` points into the track); sensors use this to cull back faces.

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

/// Uniform grid over the walls' bounding box listing, per cell, the segments
/// that touch it. Broad phase for collisions and sensors; built once per track.
#[derive(Clone, Debug)]
pub struct SegmentGrid {
    /// World coordinates of the grid's lower-left corner, meters.
    pub origin: Vector,
    /// Cell edge length, meters.
    pub cell_m: f32,
    /// Number of cells along x.
    pub nx: usize,
    /// Number of cells along y.
    pub ny: usize,
    /// CSR offsets: cell `c`'s segments are `indices[offsets[c]..offsets[c + 1]]`.
    pub offsets: Vec<u32>,
    /// Segment indices, grouped by cell.
    pub indices: Vec<u32>,
}

impl SegmentGrid {
    /// Grid of `cell_m` cells over `segments`, padded by `pad_m` on every side.
    /// A segment is listed in every cell its bounding box overlaps grown by `reach_m`
    /// (0 for "touches the cell").
    pub fn new(segments: &[Segment], cell_m: f32, pad_m: f32, reach_m: f32) -> Self {
        let (mut lo, mut hi) = (Vector::splat(f32::MAX), Vector::splat(f32::MIN));
        for s in segments {
            lo = lo.min(s.a).min(s.b);
            hi = hi.max(s.a).max(s.b);
        }
        if segments.is_empty() {
            lo = Vector::ZERO;
            hi = Vector::ZERO;
        }
        let origin = lo - Vector::splat(pad_m);
        let span = hi - lo + Vector::splat(2.0 * pad_m);
        let nx = ((span.x / cell_m).ceil() as usize).max(1);
        let ny = ((span.y / cell_m).ceil() as usize).max(1);
        let mut buckets: Vec<Vec<u32>> = vec![Vec::new(); nx * ny];
        let mut grid = SegmentGrid {
            origin,
            cell_m,
            nx,
            ny,
            offsets: Vec::new(),
            indices: Vec::new(),
        };
        for (i, s) in segments.iter().enumerate() {
            let smin = s.a.min(s.b) - Vector::splat(reach_m);
            let smax = s.a.max(s.b) + Vector::splat(reach_m);
            let (x0, y0) = grid.cell_clamped(smin);
            let (x1, y1) = grid.cell_clamped(smax);
            for cy in y0..=y1 {
                for cx in x0..=x1 {
                    buckets[cy * nx + cx].push(i as u32);
                }
            }
        }
        grid.offsets.push(0);
        for b in &buckets {
            grid.indices.extend_from_slice(b);
            grid.offsets.push(grid.indices.len() as u32);
        }
        grid
    }

    /// Cell coordinates of `p`, clamped into the grid.
    #[inline]
    pub fn cell_clamped(&self, p: Vector) -> (usize, usize) {
        let q = (p - self.origin) / self.cell_m;
        let cx = (q.x.max(0.0) as usize).min(self.nx - 1);
        let cy = (q.y.max(0.0) as usize).min(self.ny - 1);
        (cx, cy)
    }

    /// Cell index of `p` if it lies inside the grid.
    #[inline]
    pub fn cell_of(&self, p: Vector) -> Option<usize> {
        let q = (p - self.origin) / self.cell_m;
        if q.x < 0.0 || q.y < 0.0 || q.x >= self.nx as f32 || q.y >= self.ny as f32 {
            return None;
        }
        Some(q.y as usize * self.nx + q.x as usize)
    }

    /// Segment indices listed in cell `c`.
    #[inline]
    pub fn cell(&self, c: usize) -> &[u32] {
        &self.indices[self.offsets[c] as usize..self.offsets[c + 1] as usize]
    }

    /// Calls `f` with each segment index in the cells overlapping the box
    /// `[lo, hi]` (indices may repeat across cells).
    pub fn for_each_in_box(&self, lo: Vector, hi: Vector, mut f: impl FnMut(u32)) {
        let (x0, y0) = self.cell_clamped(lo);
        let (x1, y1) = self.cell_clamped(hi);
        for cy in y0..=y1 {
            for cx in x0..=x1 {
                for &i in self.cell(cy * self.nx + cx) {
                    f(i);
                }
            }
        }
    }
}

/// 4-connected flood fill over an `nx` x `ny` grid of cells indexed `y * nx + x`, from
/// `seeds`. `enter(c)` decides whether the fill enters cell `c` and must mark it entered
/// (so it is entered once); the fill spreads from every entered cell to its 4 neighbours.
pub fn flood_fill(
    nx: usize,
    ny: usize,
    seeds: impl IntoIterator<Item = usize>,
    mut enter: impl FnMut(usize) -> bool,
) {
    let mut stack: Vec<usize> = seeds.into_iter().filter(|&c| enter(c)).collect();
    while let Some(c) = stack.pop() {
        let (x, y) = (c % nx, c / nx);
        if x > 0 && enter(c - 1) {
            stack.push(c - 1);
        }
        if x + 1 < nx && enter(c + 1) {
            stack.push(c + 1);
        }
        if y > 0 && enter(c - nx) {
            stack.push(c - nx);
        }
        if y + 1 < ny && enter(c + nx) {
            stack.push(c + nx);
        }
    }
}
