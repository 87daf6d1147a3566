//! The camera's exact ray queries: a ray against a wall segment (symmetric in its
//! endpoints), the nearest wall by grid traversal, a ray through a box.

use crate::geometry::{cross, Obb, Segment, SegmentGrid};
use parry2d::math::Vector;

/// Distance along the unit ray `origin + t * dir` to `seg`, symmetric in the
/// segment's endpoints: swapping `a` and `b` gives a bit-identical result, so a
/// mirrored world (whose walls are re-reversed) renders as the exact mirror image.
#[inline(always)]
pub(super) fn ray_segment_sym(origin: Vector, dir: Vector, seg: &Segment) -> Option<f32> {
    let pa = seg.a - origin;
    let pb = seg.b - origin;
    let sa = cross(pa, dir);
    let sb = cross(pb, dir);
    if (sa > 0.0 && sb > 0.0) || (sa < 0.0 && sb < 0.0) || sa == sb {
        return None;
    }
    let ta = pa.dot(dir);
    let tb = pb.dot(dir);
    // Hit point a + w (b - a) with w = sa / (sa - sb): t = (ta sb - tb sa) / (sb - sa).
    let t = (ta * sb - tb * sa) / (sb - sa);
    (t >= 0.0).then_some(t)
}

/// Exact nearest hit of the ray on the walls listed in `grid` (Amanatides-Woo traversal).
pub(super) fn cast_grid(
    grid: &SegmentGrid,
    segments: &[Segment],
    origin: Vector,
    dir: Vector,
) -> Option<(f32, u32)> {
    let cell = grid.cell_m;
    let lo = grid.origin;
    let hi = lo + Vector::new(grid.nx as f32 * cell, grid.ny as f32 * cell);
    // Clip the ray to the grid's box.
    let (mut t0, mut t1) = (0.0f32, f32::INFINITY);
    for (o, d, l, h) in [(origin.x, dir.x, lo.x, hi.x), (origin.y, dir.y, lo.y, hi.y)] {
        if d.abs() < 1e-12 {
            if o < l || o > h {
                return None;
            }
        } else {
            let (a, b) = ((l - o) / d, (h - o) / d);
            t0 = t0.max(a.min(b));
            t1 = t1.min(a.max(b));
        }
    }
    if t0 > t1 {
        return None;
    }
    let p = origin + dir * t0;
    let (mut cx, mut cy) = grid.cell_clamped(p);
    let step_x: isize = if dir.x >= 0.0 { 1 } else { -1 };
    let step_y: isize = if dir.y >= 0.0 { 1 } else { -1 };
    let next_boundary = |c: usize, step: isize, o: f32| -> f32 {
        let k = if step > 0 { c + 1 } else { c };
        o + k as f32 * cell
    };
    let inv = |d: f32| {
        if d.abs() < 1e-12 {
            f32::INFINITY
        } else {
            1.0 / d
        }
    };
    let (ix, iy) = (inv(dir.x), inv(dir.y));
    let mut tmax_x = if ix.is_finite() {
        (next_boundary(cx, step_x, lo.x) - origin.x) * ix
    } else {
        f32::INFINITY
    };
    let mut tmax_y = if iy.is_finite() {
        (next_boundary(cy, step_y, lo.y) - origin.y) * iy
    } else {
        f32::INFINITY
    };
    let (dtx, dty) = (cell * ix.abs(), cell * iy.abs());
    let mut best: Option<(f32, u32)> = None;
    loop {
        for &i in grid.cell(cy * grid.nx + cx) {
            if let Some(t) = ray_segment_sym(origin, dir, &segments[i as usize]) {
                if best.is_none_or(|(bt, _)| t < bt) {
                    best = Some((t, i));
                }
            }
        }
        let t_exit = tmax_x.min(tmax_y);
        if let Some((bt, _)) = best {
            if bt <= t_exit {
                return best;
            }
        }
        if t_exit > t1 {
            return best;
        }
        if tmax_x < tmax_y {
            let n = cx as isize + step_x;
            if n < 0 || n >= grid.nx as isize {
                return best;
            }
            cx = n as usize;
            tmax_x += dtx;
        } else {
            let n = cy as isize + step_y;
            if n < 0 || n >= grid.ny as isize {
                return best;
            }
            cy = n as usize;
            tmax_y += dty;
        }
    }
}

/// Exact ray/rectangle slab test: `(t_in, t_out, entered_through_a_side_face)`.
#[inline]
pub(super) fn ray_obb(origin: Vector, dir: Vector, obb: &Obb) -> Option<(f32, f32, bool)> {
    let rel = origin - obb.center;
    let n = obb.normal();
    let mut t_in = f32::NEG_INFINITY;
    let mut t_out = f32::INFINITY;
    let mut side = false;
    for (k, (axis, half)) in [(obb.axis, obb.half_length), (n, obb.half_width)]
        .into_iter()
        .enumerate()
    {
        let o = rel.dot(axis);
        let d = dir.dot(axis);
        if d.abs() < 1e-12 {
            if o.abs() > half {
                return None;
            }
            continue;
        }
        let (a, b) = ((-half - o) / d, (half - o) / d);
        let (lo, hi) = (a.min(b), a.max(b));
        if lo > t_in {
            t_in = lo;
            side = k == 1;
        }
        t_out = t_out.min(hi);
    }
    (t_in <= t_out && t_out > 0.0).then_some((t_in, t_out, side))
}
