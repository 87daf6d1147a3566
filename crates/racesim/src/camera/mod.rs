//! First-person RGB camera: an exact pinhole view of a 2.5D world.
//!
//! The world: a vertical wall of `wall_height_m` on every wall segment (seen from
//! the drivable side only), every other car or obstacle as a box of
//! `car_height_m`, a flat checkered floor and a plain sky. One ray per column
//! through the column's pixel center finds the nearest wall exactly; each body
//! is intersected exactly (slab test) in every column it can cover; rows are
//! then filled front to back, so a wall shows above a nearer, lower car, and a
//! car roof shows when the eye is above it. Floor rows are floor-cast per pixel.
//!
//! Speed: walls are found by an angular sweep over a per-cell list of the wall
//! segments potentially visible from that cell (built once per track by casting
//! rays from points on each cell's boundary: a line of sight from inside a cell
//! leaves it through its boundary), each segment projected to the columns it
//! spans and tested exactly there. A column the sweep leaves empty (or an eye
//! outside every listed cell) falls back to an exact grid traversal.
//!
//! Files: `visibility.rs` builds and caches the per-cell lists, `rays.rs` holds the
//! exact ray queries, `walls.rs` finds every column's wall, `fill.rs` writes the rows
//! (sky, wall, floor) and `bodies.rs` paints the cars and obstacles over them. On
//! x86-64 CPUs with AVX2 the whole frame is compiled for AVX2 once more: the same IEEE
//! operations (no fused multiply-add), so the same image (tested).

use crate::error::SimError;
use crate::geometry::{Obb, Segment, SegmentGrid};
use crate::track::Track;
use fill::rgb_u32;
use parry2d::math::Vector;
use std::sync::Arc;
use visibility::{cached_visibility, VisibilityLists};

mod bodies;
mod config;
mod fill;
mod rays;
mod visibility;
mod walls;

pub use config::CameraConfig;

/// Widest image [`Camera`] accepts, pixels (per-column scratch lives on the stack).
pub const MAX_WIDTH_PX: usize = 512;

/// Widths up to this use small per-frame scratch arrays, pixels.
const SMALL_WIDTH_PX: usize = 64;

/// The first-person camera of one track; built once, shared via `Arc`.
#[derive(Clone, Debug)]
pub struct Camera {
    cfg: CameraConfig,
    segments: Vec<Segment>,
    /// Per segment: stripes measured along x (`false`) or y (`true`), whichever it spans more.
    stripe_along_y: Vec<bool>,
    grid: SegmentGrid,
    /// Shared with every camera of the same track and settings (see [`cached_visibility`]).
    vis: Arc<VisibilityLists>,
    focal_px: f32,
    /// Per column: lateral tangent `u_c = (W/2 - c - 0.5) / f` of its ray (positive = left).
    col_u: Vec<f32>,
    /// Per column: `1 / sqrt(1 + u_c^2)`, forward depth per unit of ray length.
    col_cos: Vec<f32>,
    /// Per row: forward depth of the floor seen at the row's pixel center (infinite above the horizon).
    row_floor_z: Vec<f32>,
    /// Per row: the two floor tile colors shaded by that row's forward depth.
    row_floor_rgb: Vec<[[u8; 3]; 2]>,
    /// The same two colors packed by [`rgb_u32`], for the row-major fill.
    row_floor_u32: Vec<[u32; 2]>,
    /// First row below the horizon (the first whose pixel center sees the floor).
    floor_start_row: usize,
}

fn check_positive(name: &str, v: f32) -> Result<(), SimError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(SimError::Config(format!(
            "camera {name} must be positive and finite, got {v}"
        )))
    }
}

impl Camera {
    /// Validates `cfg` and precomputes the per-cell visibility lists of `track`.
    ///
    /// # Errors
    /// [`SimError::Config`] naming the value when `cfg` is out of its ranges
    /// ([`CameraConfig`]).
    pub fn new(track: &Track, cfg: CameraConfig) -> Result<Camera, SimError> {
        if cfg.width_px == 0 || cfg.width_px > MAX_WIDTH_PX {
            return Err(SimError::Config(format!(
                "camera width_px must be in 1..={MAX_WIDTH_PX}, got {}",
                cfg.width_px
            )));
        }
        if cfg.height_px == 0 || cfg.height_px > 4096 {
            return Err(SimError::Config(format!(
                "camera height_px must be in 1..=4096, got {}",
                cfg.height_px
            )));
        }
        if !(cfg.fov_horizontal_rad > 0.0 && cfg.fov_horizontal_rad < 3.0) {
            return Err(SimError::Config(format!(
                "camera fov_horizontal_rad must be in (0, 3.0) radians, got {}",
                cfg.fov_horizontal_rad
            )));
        }
        if !cfg.mount_offset_m.is_finite() {
            return Err(SimError::Config(format!(
                "camera mount_offset_m must be finite, got {}",
                cfg.mount_offset_m
            )));
        }
        check_positive("mount_height_m", cfg.mount_height_m)?;
        check_positive("wall_height_m", cfg.wall_height_m)?;
        check_positive("car_height_m", cfg.car_height_m)?;
        check_positive("near_m", cfg.near_m)?;
        check_positive("shade_distance_m", cfg.shade_distance_m)?;
        check_positive("floor_tile_m", cfg.floor_tile_m)?;
        check_positive("visibility_cell_m", cfg.visibility_cell_m)?;
        if cfg.mount_height_m >= cfg.wall_height_m {
            return Err(SimError::Config(format!(
                "camera mount_height_m ({}) must be below wall_height_m ({}): walls behind the nearest one are not drawn",
                cfg.mount_height_m, cfg.wall_height_m
            )));
        }
        if !(cfg.wall_stripe_m.is_finite() && cfg.wall_stripe_m >= 0.0) {
            return Err(SimError::Config(format!(
                "camera wall_stripe_m must be >= 0 (0 disables stripes), got {}",
                cfg.wall_stripe_m
            )));
        }
        if cfg.visibility_rays < 8 || cfg.visibility_samples_per_edge == 0 {
            return Err(SimError::Config(format!(
                "camera visibility_rays must be >= 8 and visibility_samples_per_edge >= 1, got {} and {}",
                cfg.visibility_rays, cfg.visibility_samples_per_edge
            )));
        }
        let segments = track.segments().to_vec();
        let grid = track.grid().clone();
        let stripe_along_y = segments
            .iter()
            .map(|s| (s.b.y - s.a.y).abs() > (s.b.x - s.a.x).abs())
            .collect();
        let vis = cached_visibility(track, &segments, &grid, &cfg)?;
        let (w, h) = (cfg.width_px, cfg.height_px);
        let focal_px = 0.5 * w as f32 / (0.5 * cfg.fov_horizontal_rad).tan();
        let col_u: Vec<f32> = (0..w)
            .map(|c| (0.5 * w as f32 - (c as f32 + 0.5)) / focal_px)
            .collect();
        let col_cos = col_u.iter().map(|u| 1.0 / (1.0 + u * u).sqrt()).collect();
        let row_floor_z: Vec<f32> = (0..h)
            .map(|r| {
                let below = r as f32 + 0.5 - 0.5 * h as f32;
                if below > 0.0 {
                    focal_px * cfg.mount_height_m / below
                } else {
                    f32::INFINITY
                }
            })
            .collect();
        let shade = |rgb: [u8; 3], d: f32| {
            let k = 1.0 / (1.0 + d / cfg.shade_distance_m);
            rgb.map(|v| (v as f32 * k) as u8)
        };
        let row_floor_rgb: Vec<[[u8; 3]; 2]> = row_floor_z
            .iter()
            .map(|&z: &f32| {
                let z = if z.is_finite() { z } else { f32::MAX };
                [shade(cfg.floor_rgb, z), shade(cfg.floor_alt_rgb, z)]
            })
            .collect();
        Ok(Camera {
            cfg,
            segments,
            stripe_along_y,
            grid,
            vis,
            focal_px,
            col_u,
            col_cos,
            floor_start_row: row_floor_z.iter().position(|z| z.is_finite()).unwrap_or(h),
            row_floor_u32: row_floor_rgb
                .iter()
                .map(|c: &[[u8; 3]; 2]| c.map(rgb_u32))
                .collect(),
            row_floor_rgb,
            row_floor_z,
        })
    }

    /// The configuration this camera was built with.
    pub fn config(&self) -> &CameraConfig {
        &self.cfg
    }

    /// Focal length in pixels, `(W / 2) / tan(fov / 2)`.
    pub fn focal_px(&self) -> f32 {
        self.focal_px
    }

    /// Eye position and unit heading for a car at `car_pos` with heading `yaw`.
    fn eye(&self, car_pos: Vector, yaw: f32) -> (Vector, Vector, Vector) {
        let (s, c) = yaw.sin_cos();
        let fwd = Vector::new(c, s);
        let left = Vector::new(-s, c);
        (car_pos + fwd * self.cfg.mount_offset_m, fwd, left)
    }

    /// Distance from the eye to the nearest wall along each column's ray, meters
    /// (infinite where the ray meets no wall); writes `width_px` values into `out`.
    pub fn wall_distances(&self, car_pos: Vector, yaw: f32, out: &mut [f32]) {
        let w = self.cfg.width_px;
        assert_eq!(out.len(), w, "wall_distances needs width_px = {w} values");
        let (eye, fwd, left) = self.eye(car_pos, yaw);
        let mut seg = [0u32; MAX_WIDTH_PX];
        self.wall_hits::<MAX_WIDTH_PX>(eye, fwd, left, out, &mut seg);
    }

    /// Renders from the car whose rear axle is at `car_pos` with heading `yaw`; the eye is
    /// `mount_offset_m` ahead at `mount_height_m`; `bodies` = every other car/obstacle
    /// footprint with its color; writes `H * W * 3` u8 (row-major, row 0 = top, RGB) into
    /// `out`. No allocation per call.
    ///
    /// # Panics
    /// If `out.len() != height_px * width_px * 3` (the caller's buffer is validated upstream).
    pub fn render(&self, car_pos: Vector, yaw: f32, bodies: &[(Obb, [u8; 3])], out: &mut [u8]) {
        let (w, h) = (self.cfg.width_px, self.cfg.height_px);
        assert_eq!(
            out.len(),
            w * h * 3,
            "camera frame buffer must hold height_px * width_px * 3 = {} bytes",
            w * h * 3
        );
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2 (checked just above).
            unsafe { self.render_avx2(car_pos, yaw, bodies, out) };
            return;
        }
        self.render_portable(car_pos, yaw, bodies, out);
    }

    /// [`Camera::render`] compiled for AVX2 (same IEEE operations, no FMA: same image).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn render_avx2(
        &self,
        car_pos: Vector,
        yaw: f32,
        bodies: &[(Obb, [u8; 3])],
        out: &mut [u8],
    ) {
        self.render_portable(car_pos, yaw, bodies, out);
    }

    /// [`Camera::render`] for the baseline target.
    #[inline(always)]
    fn render_portable(
        &self,
        car_pos: Vector,
        yaw: f32,
        bodies: &[(Obb, [u8; 3])],
        out: &mut [u8],
    ) {
        if self.cfg.width_px <= SMALL_WIDTH_PX {
            self.render_n::<SMALL_WIDTH_PX>(car_pos, yaw, bodies, out);
        } else {
            self.render_n::<MAX_WIDTH_PX>(car_pos, yaw, bodies, out);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    /// `render` takes the AVX2 build of the frame where the CPU has it; it must write the
    /// portable build's image byte for byte (trivially equal on a CPU without AVX2).
    #[test]
    fn dispatched_render_equals_portable_render_bitwise() {
        let configs = [
            CameraConfig::default(),
            // Wider than SMALL_WIDTH_PX (the other scratch size), odd sizes, no stripes.
            CameraConfig {
                width_px: 97,
                height_px: 31,
                wall_stripe_m: 0.0,
                ..CameraConfig::default()
            },
            // Bodies taller than the walls: columns repainted far to near.
            CameraConfig {
                width_px: 160,
                height_px: 90,
                car_height_m: 0.6,
                wall_height_m: 0.5,
                mount_height_m: 0.2,
                ..CameraConfig::default()
            },
        ];
        let track = Track::load("training").unwrap();
        let mut rng = Rng::new(9, 0);
        for cfg in &configs {
            let cam = Camera::new(&track, cfg.clone()).unwrap();
            let n = cfg.width_px * cfg.height_px * 3;
            let (mut a, mut b) = (vec![0u8; n], vec![0u8; n]);
            for k in 0..60 {
                // Mostly on the track, some anywhere (outside every listed cell).
                let (p, h) = track.pose_at(rng.range(0.0, track.length_m()));
                let (eye, yaw) = if k % 6 == 5 {
                    let o =
                        Vector::new(rng.range(-30.0, 30.0) as f32, rng.range(-30.0, 30.0) as f32);
                    (o, rng.range(-3.2, 3.2) as f32)
                } else {
                    (p, h + rng.range(-0.5, 0.5) as f32)
                };
                // A few bodies ahead; every tenth pose more than are culled per column range.
                let count = if k % 10 == 0 { 70 } else { k % 4 };
                let bodies: Vec<(Obb, [u8; 3])> = (0..count)
                    .map(|j| {
                        let d = rng.range(0.3, 6.0) as f32;
                        let a = yaw + rng.range(-1.0, 1.0) as f32;
                        let c = eye + Vector::new(a.cos(), a.sin()) * d;
                        let rgb = [(40 * j % 256) as u8, 200, 90];
                        (Obb::new(c, rng.range(-3.2, 3.2) as f32, 0.58, 0.31), rgb)
                    })
                    .collect();
                cam.render(eye, yaw, &bodies, &mut a);
                cam.render_portable(eye, yaw, &bodies, &mut b);
                assert!(
                    a == b,
                    "{} x {} pixels at {eye:?}, yaw {yaw}, {count} bodies",
                    cfg.width_px,
                    cfg.height_px
                );
            }
        }
    }
}
