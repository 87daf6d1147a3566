//! Bodies (the other cars and the obstacles) painted over the filled frame: each one
//! intersected exactly in every column it can cover, nearest first, in painter's order
//! with the wall (a wall shows above a nearer, lower car; a roof shows from above).

use super::rays::ray_obb;
use super::Camera;
use crate::geometry::Obb;
use parry2d::math::Vector;
use std::cmp::Ordering::Less;

/// Most bodies nearer than the wall drawn in one column (the nearest are kept).
const MAX_COLUMN_BODIES: usize = 16;

/// Most bodies whose column ranges are culled per frame; further bodies test every column.
const MAX_CULLED_BODIES: usize = 64;

/// One body hit in one column: entry/exit distances along the ray, and its face color.
#[derive(Clone, Copy)]
struct BodyHit {
    t_in: f32,
    t_out: f32,
    side: [u8; 3],
    roof: [u8; 3],
}

impl Camera {
    /// Paints the bodies over the sky/wall/floor image, column by column, far to near;
    /// a column where a body lies behind its wall is repainted whole in painter's order.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub(super) fn paint_bodies(
        &self,
        eye: Vector,
        fwd: Vector,
        left: Vector,
        bodies: &[(Obb, [u8; 3])],
        wall_t: &[f32],
        wall_seg: &[u32],
        out: &mut [u8],
    ) {
        let cfg = &self.cfg;
        let (w, h) = (cfg.width_px, cfg.height_px);
        // Column range each body can cover (conservative; the slab test is exact).
        let half_w = 0.5 * w as f32;
        let f = self.focal_px;
        let mut ranges = [(0usize, 0usize); MAX_CULLED_BODIES];
        let (mut any_c0, mut any_c1) = (usize::MAX, 0usize);
        for (k, (obb, _)) in bodies.iter().take(MAX_CULLED_BODIES).enumerate() {
            let mut umin = f32::INFINITY;
            let mut umax = f32::NEG_INFINITY;
            let mut all_front = true;
            let mut any_front = false;
            for p in obb.corners() {
                let r = p - eye;
                let z = r.dot(fwd);
                if z > cfg.near_m {
                    any_front = true;
                    let u = r.dot(left) / z;
                    umin = umin.min(u);
                    umax = umax.max(u);
                } else {
                    all_front = false;
                }
            }
            ranges[k] = if all_front {
                let c0 = (half_w - f * umax - 0.5).ceil() - 1.0;
                let c1 = (half_w - f * umin - 0.5).floor() + 1.0;
                if c1 < 0.0 || c0 >= w as f32 {
                    (1, 0)
                } else {
                    (c0.max(0.0) as usize, (c1 as usize).min(w - 1))
                }
            } else if any_front {
                (0, w - 1)
            } else {
                (1, 0)
            };
            if ranges[k].0 <= ranges[k].1 {
                any_c0 = any_c0.min(ranges[k].0);
                any_c1 = any_c1.max(ranges[k].1);
            }
        }
        if bodies.len() > MAX_CULLED_BODIES {
            (any_c0, any_c1) = (0, w - 1);
        }
        if any_c0 > any_c1 {
            return;
        }

        let eye_h = cfg.mount_height_m;
        let horizon = 0.5 * h as f32;
        let top_of = |height: f32, z: f32| horizon - f * (height - eye_h) / z;
        let bottom_of = |z: f32| horizon + f * eye_h / z;
        let row_of = |y: f32| (y - 0.5).ceil().clamp(0.0, h as f32) as usize;
        let row_stride = w * 3;
        for c in any_c0..=any_c1 {
            let dir = (fwd + left * self.col_u[c]) * self.col_cos[c];
            let cosc = self.col_cos[c];
            let tw = wall_t[c];
            // Bodies hit in this column, nearest first.
            let mut hits = [BodyHit {
                t_in: 0.0,
                t_out: 0.0,
                side: [0; 3],
                roof: [0; 3],
            }; MAX_COLUMN_BODIES];
            let mut n_hits = 0usize;
            for (k, (obb, rgb)) in bodies.iter().enumerate() {
                if k < MAX_CULLED_BODIES && (c < ranges[k].0 || c > ranges[k].1) {
                    continue;
                }
                let Some((t_in, t_out, side_face)) = ray_obb(eye, dir, obb) else {
                    continue;
                };
                // A body behind the wall can only show above it when it is taller.
                if t_in >= tw && cfg.car_height_m <= cfg.wall_height_m {
                    continue;
                }
                let d = t_in.max(cfg.near_m);
                let face = if side_face { 1.0 } else { 0.8 };
                let base = [
                    (rgb[0] as f32 * face) as u8,
                    (rgb[1] as f32 * face) as u8,
                    (rgb[2] as f32 * face) as u8,
                ];
                let roof = [
                    rgb[0].saturating_add(40),
                    rgb[1].saturating_add(40),
                    rgb[2].saturating_add(40),
                ];
                let hit = BodyHit {
                    t_in: d,
                    t_out: t_out.max(d),
                    side: self.shade(base, d),
                    roof: self.shade(roof, d),
                };
                // Insertion into the sorted list, dropping the farthest when full.
                let mut j = n_hits.min(MAX_COLUMN_BODIES - 1);
                if n_hits == MAX_COLUMN_BODIES && hits[j].t_in <= d {
                    continue;
                }
                while j > 0 && hits[j - 1].t_in > d {
                    hits[j] = hits[j - 1];
                    j -= 1;
                }
                hits[j] = hit;
                n_hits = (n_hits + 1).min(MAX_COLUMN_BODIES);
            }
            if n_hits == 0 {
                continue;
            }
            // The row-major fill already painted sky, floor and wall. Bodies nearer than
            // the wall paint over it in painter's order; a body behind the wall (shown
            // above it only when taller) needs the whole column repainted far to near.
            let mut wall_pending = None;
            if hits[..n_hits]
                .iter()
                .any(|hit| hit.t_in.partial_cmp(&tw) != Some(Less))
            {
                let (r0, r1, rgb) = self.wall_span(
                    eye,
                    fwd,
                    left,
                    c,
                    tw,
                    wall_seg[c],
                    &top_of,
                    &bottom_of,
                    &row_of,
                );
                let floor_from = r1.max(self.floor_start_row);
                paint(out, row_stride, c, 0, floor_from, cfg.sky_rgb);
                let ray = fwd + left * self.col_u[c]; // floor point = eye + z * ray
                let inv_tile = 1.0 / cfg.floor_tile_m;
                for r in floor_from..h {
                    let p = eye + ray * self.row_floor_z[r];
                    let tx = (p.x.abs() * inv_tile) as i32;
                    let ty = (p.y.abs() * inv_tile) as i32;
                    let rgb = self.row_floor_rgb[r][((tx + ty) & 1) as usize];
                    let o = r * row_stride + c * 3;
                    out[o..o + 3].copy_from_slice(&rgb);
                }
                wall_pending = tw.is_finite().then_some((r0, r1, rgb));
            }
            for hit in hits[..n_hits].iter().rev() {
                if hit.t_in < tw {
                    if let Some((r0, r1, rgb)) = wall_pending.take() {
                        paint(out, row_stride, c, r0, r1, rgb);
                    }
                }
                let z_in = hit.t_in * cosc;
                let z_out = hit.t_out.max(hit.t_in) * cosc;
                let side_top = top_of(cfg.car_height_m, z_in);
                let roof_top = side_top.min(top_of(cfg.car_height_m, z_out));
                let (r_roof, r_side, r_bottom) =
                    (row_of(roof_top), row_of(side_top), row_of(bottom_of(z_in)));
                paint(out, row_stride, c, r_roof, r_side, hit.roof);
                paint(out, row_stride, c, r_side, r_bottom, hit.side);
            }
            if let Some((r0, r1, rgb)) = wall_pending {
                paint(out, row_stride, c, r0, r1, rgb);
            }
        }
    }
}

/// Writes `rgb` into rows `r0..r1` of column `c`.
#[inline]
fn paint(out: &mut [u8], row_stride: usize, c: usize, r0: usize, r1: usize, rgb: [u8; 3]) {
    for r in r0..r1 {
        let o = r * row_stride + c * 3;
        out[o..o + 3].copy_from_slice(&rgb);
    }
}
