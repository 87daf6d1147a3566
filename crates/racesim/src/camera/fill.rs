//! The row-major fill of a frame: per column the wall span and the first floor row, then
//! every row written left to right as sky, wall or checkered floor (floor-cast per pixel).

use super::Camera;
use crate::geometry::Obb;
use parry2d::math::Vector;

impl Camera {
    /// [`Camera::render`] with `N >= width_px` columns of scratch: per-column spans, then a
    /// row-major fill of sky, wall and floor, then the bodies painted over their columns.
    #[inline(always)]
    pub(super) fn render_n<const N: usize>(
        &self,
        car_pos: Vector,
        yaw: f32,
        bodies: &[(Obb, [u8; 3])],
        out: &mut [u8],
    ) {
        let cfg = &self.cfg;
        let (w, h) = (cfg.width_px, cfg.height_px);
        let (eye, fwd, left) = self.eye(car_pos, yaw);
        let mut wall_t = [0f32; N];
        let mut wall_seg = [0u32; N];
        self.wall_hits::<N>(eye, fwd, left, &mut wall_t, &mut wall_seg);

        let f = self.focal_px;
        let eye_h = cfg.mount_height_m;
        let horizon = 0.5 * h as f32;
        let top_of = |height: f32, z: f32| horizon - f * (height - eye_h) / z;
        let bottom_of = |z: f32| horizon + f * eye_h / z;
        // Pixel row r (center r + 0.5) shows a span [top, bottom) when top <= r + 0.5 < bottom.
        let row_of = |y: f32| (y - 0.5).ceil().clamp(0.0, h as f32) as usize;

        // Per column: the wall span [r0, r1) and its color, the first floor row, the ray.
        let mut col_r0 = [0u32; N];
        let mut col_r1 = [0u32; N];
        let mut col_floor = [0u32; N];
        let mut col_wall = [0u32; N];
        let mut ray_x = [0f32; N];
        let mut ray_y = [0f32; N];
        for c in 0..w {
            let ray = fwd + left * self.col_u[c]; // floor point = eye + z * ray
            ray_x[c] = ray.x;
            ray_y[c] = ray.y;
            let (r0, r1, rgb) = self.wall_span(
                eye,
                fwd,
                left,
                c,
                wall_t[c],
                wall_seg[c],
                &top_of,
                &bottom_of,
                &row_of,
            );
            col_r0[c] = r0 as u32;
            col_r1[c] = r1 as u32;
            col_wall[c] = rgb_u32(rgb);
            col_floor[c] = r1.max(self.floor_start_row) as u32;
        }
        let sky = rgb_u32(cfg.sky_rgb);
        let inv_tile = 1.0 / cfg.floor_tile_m;
        let row_stride = w * 3;
        let mut px = [0u32; N];
        for (r, row) in out.chunks_exact_mut(row_stride).enumerate() {
            let ri = r as u32;
            if r < self.floor_start_row {
                for c in 0..w {
                    let in_wall = (col_r0[c] <= ri) & (ri < col_r1[c]);
                    px[c] = if in_wall { col_wall[c] } else { sky };
                }
            } else {
                let z = self.row_floor_z[r];
                let [even, odd] = self.row_floor_u32[r];
                for c in 0..w {
                    let x = eye.x + ray_x[c] * z;
                    let y = eye.y + ray_y[c] * z;
                    // Shaded by forward depth (per row), not ray length, to stay cheap.
                    let odd_tile =
                        (tile_parity(x.abs() * inv_tile) ^ tile_parity(y.abs() * inv_tile)) != 0;
                    let floor = if odd_tile { odd } else { even };
                    let in_wall = (col_r0[c] <= ri) & (ri < col_r1[c]);
                    let below = ri >= col_floor[c];
                    px[c] = if in_wall {
                        col_wall[c]
                    } else if below {
                        floor
                    } else {
                        sky
                    };
                }
            }
            write_row(row, &px[..w]);
        }
        if !bodies.is_empty() {
            self.paint_bodies(eye, fwd, left, bodies, &wall_t, &wall_seg, out);
        }
    }
}

/// Parity (0 or 1) of `v as i32` for `v >= 0` or NaN, as the saturating cast gives it
/// (`i32::MAX`, odd, from 2^31 up; 0 for NaN), in a form that vectorizes.
#[inline(always)]
fn tile_parity(v: f32) -> i32 {
    // The largest f32 below 2^31 (even); `min` maps NaN to it too (even, like NaN as i32 = 0).
    const BELOW_2_31: f32 = 2_147_483_520.0;
    let clamped = v.min(BELOW_2_31);
    // SAFETY: `clamped` is finite and in [0, 2^31), so it fits an i32.
    let t = unsafe { clamped.to_int_unchecked::<i32>() };
    (t | (v >= 2_147_483_648.0) as i32) & 1
}

/// Packs an RGB color into the low three bytes of a `u32` (little-endian byte order).
#[inline(always)]
pub(super) fn rgb_u32(rgb: [u8; 3]) -> u32 {
    u32::from_le_bytes([rgb[0], rgb[1], rgb[2], 0])
}

/// Writes the packed colors `px` as RGB bytes into `row` (`3 * px.len()` bytes): one
/// unaligned 4-byte store per pixel, each overwriting the spare byte of the one before.
#[inline(always)]
fn write_row(row: &mut [u8], px: &[u32]) {
    let Some((last, head)) = px.split_last() else {
        return;
    };
    assert_eq!(row.len(), 3 * px.len(), "row holds 3 bytes per pixel");
    let base = row.as_mut_ptr();
    for (c, &v) in head.iter().enumerate() {
        // SAFETY: c < px.len() - 1, so bytes 3c..3c + 4 lie within row (3 * px.len() bytes).
        unsafe {
            base.add(3 * c)
                .cast::<[u8; 4]>()
                .write_unaligned(v.to_le_bytes())
        };
    }
    let o = 3 * head.len();
    row[o..o + 3].copy_from_slice(&last.to_le_bytes()[..3]);
}
