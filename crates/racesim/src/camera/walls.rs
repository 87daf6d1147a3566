//! Walls: the nearest wall in every column by an angular sweep over the eye cell's
//! visibility list (each segment projected to the columns it spans and tested exactly
//! there, an exact grid traversal for a column the sweep leaves empty), and the
//! column's wall span and shaded, striped color.

use super::rays::{cast_grid, ray_segment_sym};
use super::Camera;
use crate::geometry::cross;
use parry2d::math::Vector;

impl Camera {
    /// Nearest wall per column: distance along the column's unit ray (infinite when none)
    /// and the segment hit. Writes the first `width_px` entries of `t` and `seg`.
    /// `N >= width_px` sizes the stack scratch (small images do not clear 512 entries).
    #[inline(always)]
    pub(super) fn wall_hits<const N: usize>(
        &self,
        eye: Vector,
        fwd: Vector,
        left: Vector,
        t: &mut [f32],
        seg: &mut [u32],
    ) {
        let w = self.cfg.width_px;
        let half_w = 0.5 * w as f32;
        let f = self.focal_px;
        let mut dirs = [Vector::ZERO; N];
        for c in 0..w {
            dirs[c] = (fwd + left * self.col_u[c]) * self.col_cos[c];
            t[c] = f32::INFINITY;
            seg[c] = u32::MAX;
        }
        if let Some(list) = self.vis.list(eye) {
            let near = self.cfg.near_m;
            for &i in list {
                let s = &self.segments[i as usize];
                // Back faces (eye on the wall's non-drivable side) are never the first hit.
                if cross(s.b - s.a, eye - s.a) <= 0.0 {
                    continue;
                }
                let (ra, rb) = (s.a - eye, s.b - eye);
                let (za, xa) = (ra.dot(fwd), ra.dot(left));
                let (zb, xb) = (rb.dot(fwd), rb.dot(left));
                let (umin, umax) = match (za > near, zb > near) {
                    (true, true) => {
                        let (ua, ub) = (xa / za, xb / zb);
                        (ua.min(ub), ua.max(ub))
                    }
                    (false, false) => continue,
                    (front_a, _) => {
                        // One end behind the near plane: the span runs off one image edge.
                        let k = (near - za) / (zb - za);
                        let x_clip = xa + k * (xb - xa);
                        let u_in = if front_a { xa / za } else { xb / zb };
                        if x_clip > 0.0 {
                            (u_in, f32::INFINITY)
                        } else {
                            (f32::NEG_INFINITY, u_in)
                        }
                    }
                };
                let c0 = (half_w - f * umax - 0.5).ceil() - 1.0;
                let c1 = (half_w - f * umin - 0.5).floor() + 1.0;
                if c1 < 0.0 || c0 >= w as f32 {
                    continue;
                }
                let c0 = c0.max(0.0) as usize;
                let c1 = (c1 as usize).min(w - 1);
                for c in c0..=c1 {
                    if let Some(d) = ray_segment_sym(eye, dirs[c], s) {
                        if d < t[c] {
                            t[c] = d;
                            seg[c] = i;
                        }
                    }
                }
            }
        }
        for c in 0..w {
            if seg[c] == u32::MAX {
                if let Some((d, i)) = cast_grid(&self.grid, &self.segments, eye, dirs[c]) {
                    t[c] = d;
                    seg[c] = i;
                }
            }
        }
    }

    /// The wall span `[r0, r1)` of column `c` and its shaded, striped color
    /// (`(0, 0, _)` when the column sees no wall).
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub(super) fn wall_span(
        &self,
        eye: Vector,
        fwd: Vector,
        left: Vector,
        c: usize,
        tw: f32,
        seg: u32,
        top_of: &impl Fn(f32, f32) -> f32,
        bottom_of: &impl Fn(f32) -> f32,
        row_of: &impl Fn(f32) -> usize,
    ) -> (usize, usize, [u8; 3]) {
        let cfg = &self.cfg;
        if !tw.is_finite() {
            return (0, 0, cfg.sky_rgb);
        }
        let cosc = self.col_cos[c];
        let dir = (fwd + left * self.col_u[c]) * cosc;
        let z = (tw * cosc).max(cfg.near_m);
        let hit = eye + dir * tw;
        let i = seg as usize;
        let along = if self.stripe_along_y[i] { hit.y } else { hit.x };
        let striped =
            cfg.wall_stripe_m > 0.0 && ((along.abs() / cfg.wall_stripe_m) as u64) % 2 == 1;
        let base = if striped {
            cfg.wall_stripe_rgb
        } else {
            cfg.wall_rgb
        };
        (
            row_of(top_of(cfg.wall_height_m, z)),
            row_of(bottom_of(z)),
            self.shade(base, tw),
        )
    }

    #[inline]
    pub(super) fn shade(&self, rgb: [u8; 3], dist: f32) -> [u8; 3] {
        let k = 1.0 / (1.0 + dist / self.cfg.shade_distance_m);
        [
            (rgb[0] as f32 * k) as u8,
            (rgb[1] as f32 * k) as u8,
            (rgb[2] as f32 * k) as u8,
        ]
    }
}
