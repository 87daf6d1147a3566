//! 2D scanning LiDAR: exact ray casts against the track walls and the
//! footprints of the other cars and obstacles.
//!
//! **Mount point.** The sensor origin passed to [`Lidar::scan`] is the point
//! [`LidarConfig::mount_offset_m`] ahead of the rear axle along the heading (the
//! front of the car, not the rear axle as in f1tenth_gym); the env computes it.
//! Ray `i` leaves at angle [`LidarConfig::ray_angle`]`(i)` relative to the heading.
//!
//! **Algorithm (angular sweep over precomputed cell lists).** Built once per
//! track: a uniform grid of `cell_m` cells, each listing, as runs of
//! consecutive wall vertices sorted near to far, the wall segments within
//! `max_range_m` of the cell; a second list drops the segments that face away
//! from the whole cell (back faces can never be the first hit from a point on
//! the drivable side) (`cell_lists.rs`). Runs are cut into pieces of at most `PIECE_SEGMENTS` (32)
//! segments and `PIECE_EXTENT_M` (4 m), each with a bounding circle (`runs.rs`).
//! Per scan, a lane of `VLANES` (8) runs at a time: every run's bounding circle is
//! first seen from the sensor in one vectorized pass (distance, ray interval by a
//! fast `atan2`, error far below a ray spacing); then, run by run, a run is
//! skipped when every ray it subtends already hit nearer than its circle, else
//! swept. The sweep of a run moves each vertex into the sensor frame once with
//! its ray coordinate `u`, computes every segment's ray interval (endpoints'
//! rays widened by a provable error bound of ~0.05 ray, wrapped at +-180 deg,
//! clipped to the field of view), both
//! passes branch-free over whole lanes so they vectorize, then runs the exact
//! perp-dot test of [`crate::geometry::ray_hit_from_sides`] with a min-update over
//! each interval, 8 rays at a time. Per-vertex side values are computed once per
//! vertex and shared by both segments that meet there, so a ray through a vertex
//! cannot slip through (`sweep.rs`).
//!
//! **Two kernels, one result.** On x86-64 CPUs with AVX2 the sweep runs the
//! intrinsics in `lidar/avx2.rs` (per lane of segments, a bit mask of those that meet
//! the fan, so no per-segment branch); elsewhere the portable code in `lidar/sweep.rs`. Both
//! do the same IEEE operations in the same order (no fused multiply-add), so the
//! scans are bit-identical (tested), and so are results across machines.
//!
//! **When culling is used.** Only where it is exact: the walls form closed
//! chains that never cross, and the sensor lies in a fine cell (`FLAG_CELL_M`)
//! that no wall touches and whose region was classified drivable (every probe
//! ray from it first hits a wall's front face). Elsewhere (near a wall, outside
//! the track) the unculled list is used, and outside the grid every segment
//! (`culling.rs`).

use crate::error::SimError;
use crate::geometry::{ray_segment, Obb, Segment};
use crate::track::Track;
use cell_lists::CellLists;
use culling::{classify_fine_cells, walls_cross};
use grid::GridGeom;
use parry2d::math::Vector;
use runs::{chains_of, push_pieces, Run};
use std::f32::consts::TAU;
use sweep::{margin_rays, Frame, VLANES};

#[cfg(target_arch = "x86_64")]
mod avx2;
mod cell_lists;
mod config;
mod culling;
mod grid;
mod runs;
mod sweep;

pub use config::LidarConfig;
pub use culling::FLAG_CELL_M;
pub use sweep::atan2_approx;

/// Which implementation of the sweep runs; both give bit-identical scans.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Kernel {
    /// Written with AVX2 intrinsics (x86-64 CPUs that have AVX2, at least 8 rays).
    #[cfg(target_arch = "x86_64")]
    Avx2,
    /// Plain Rust, for any target.
    Portable,
}

impl Kernel {
    /// The fastest kernel this CPU runs for `num_rays` rays (AVX2 works in whole lanes of 8).
    #[inline]
    fn best(num_rays: usize) -> Kernel {
        #[cfg(target_arch = "x86_64")]
        if num_rays >= 8 && std::arch::is_x86_feature_detected!("avx2") {
            return Kernel::Avx2;
        }
        Kernel::Portable
    }
}

thread_local! {
    /// Per-thread range buffer of [`Lidar::scan`].
    static SCAN_SCRATCH: std::cell::RefCell<Vec<f32>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// Build options of [`Lidar`]; every choice gives the same exact scan, only speed differs.
#[derive(Clone, Debug, PartialEq)]
pub struct LidarOptions {
    /// Use the precomputed per-cell candidate lists (else sweep every segment).
    pub use_grid: bool,
    /// Drop back-facing segments where that is exact (needs `use_grid`).
    pub cull_back_faces: bool,
    /// Edge of the candidate-list cells, meters.
    pub cell_m: f32,
}

impl Default for LidarOptions {
    fn default() -> Self {
        LidarOptions {
            use_grid: true,
            cull_back_faces: true,
            cell_m: 1.0,
        }
    }
}

/// The LiDAR of one track: configuration plus the track's precomputed
/// acceleration structure. Built once, shared (`Arc`) by every environment.
#[derive(Clone, Debug)]
pub struct Lidar {
    cfg: LidarConfig,
    opts: LidarOptions,
    /// Per-ray direction in the sensor frame (cos, sin of the ray angle).
    dir_x: Vec<f32>,
    dir_y: Vec<f32>,
    /// Ray coordinate `u = theta * inv_step + u0` puts ray `i` at `u = i`.
    inv_step: f32,
    u0: f32,
    /// One full turn in ray units.
    period_u: f32,
    /// Widening of each segment's ray interval, rays.
    margin_u: f32,
    /// Wall vertices, chain after chain (a closed chain repeats its first vertex).
    vx: Vec<f32>,
    vy: Vec<f32>,
    /// Every chain as one run (the fallback outside the grid).
    all_runs: Vec<Run>,
    grid: GridGeom,
    /// CSR over cells: unculled runs `runs[off[c]..off[c + 1]]`.
    full_off: Vec<u32>,
    full_runs: Vec<Run>,
    /// CSR over cells: runs without the segments back-facing from the whole cell.
    cull_off: Vec<u32>,
    cull_runs: Vec<Run>,
    /// Fine grid: `true` where culling is exact for any sensor position in the cell.
    flags: GridGeom,
    cull_ok: Vec<bool>,
    /// Whether the walls allow culling at all (closed chains, no crossings).
    walls_cullable: bool,
}

/// Most candidate-list cells; a larger track gets coarser cells (the scans stay exact).
pub const MAX_LIST_CELLS: usize = 1 << 20;
/// Most fine culling cells; a larger track scans without back-face culling (as exact).
pub const MAX_FLAG_CELLS: usize = 1 << 24;

fn opts_error(opts: &LidarOptions) -> Option<String> {
    if !(opts.cell_m.is_finite() && opts.cell_m > 0.0) {
        return Some(format!(
            "lidar cell_m is {}; it must be positive and finite",
            opts.cell_m
        ));
    }
    None
}

impl Lidar {
    /// Validates `cfg` ([`LidarConfig::validate`]) and precomputes the track's lists.
    ///
    /// # Errors
    /// [`SimError::Config`] from [`LidarConfig::validate`]; [`SimError::Interrupted`] when an
    /// interrupt stops the build.
    pub fn new(track: &Track, cfg: LidarConfig) -> Result<Lidar, SimError> {
        Self::with_options(track, cfg, LidarOptions::default())
    }

    /// As [`Lidar::new`] with explicit build options (benchmarks compare them).
    ///
    /// # Errors
    /// As [`Lidar::new`].
    pub fn with_options(
        track: &Track,
        cfg: LidarConfig,
        opts: LidarOptions,
    ) -> Result<Lidar, SimError> {
        cfg.validate()?;
        if let Some(msg) = opts_error(&opts) {
            return Err(SimError::Config(msg));
        }
        let n = cfg.num_rays;
        let mut dir_x = Vec::with_capacity(n);
        let mut dir_y = Vec::with_capacity(n);
        for i in 0..n {
            let a = cfg.ray_angle(i) as f64;
            dir_x.push(a.cos() as f32);
            dir_y.push(a.sin() as f32);
        }
        let step = if n > 1 {
            cfg.fov_rad / (n - 1) as f32
        } else {
            1.0
        };
        let inv_step = 1.0 / step;
        let u0 = if n > 1 {
            0.5 * cfg.fov_rad * inv_step
        } else {
            0.0
        };

        let (vx, vy, chains, closed) = chains_of(track.segments());
        let mut all_runs = Vec::new();
        for &(s, e) in &chains {
            push_pieces(s as usize, e as usize - 1, &vx, &vy, &mut all_runs);
        }
        let (mut lo, mut hi) = (Vector::splat(f32::MAX), Vector::splat(f32::MIN));
        for s in track.segments() {
            lo = lo.min(s.a).min(s.b);
            hi = hi.max(s.a).max(s.b);
        }
        let pad = Vector::splat(1.0);
        let (lo, hi) = (lo - pad, hi + pad);
        let flags = GridGeom::new(lo, hi, FLAG_CELL_M);
        let walls_cullable = opts.cull_back_faces
            && flags.nx.saturating_mul(flags.ny) <= MAX_FLAG_CELLS
            && closed.iter().all(|&c| c)
            && !walls_cross(track)?;
        let cells = |c: f32| {
            let g = GridGeom::new(lo, hi, c);
            g.nx.saturating_mul(g.ny)
        };
        let mut cell_m = opts.cell_m;
        while cells(cell_m) > MAX_LIST_CELLS {
            cell_m *= 2.0;
        }

        let mut lidar = Lidar {
            dir_x,
            dir_y,
            inv_step,
            u0,
            period_u: TAU * inv_step,
            margin_u: margin_rays(n, inv_step, TAU * inv_step),
            vx,
            vy,
            all_runs,
            grid: GridGeom::new(lo, hi, cell_m),
            full_off: vec![0],
            full_runs: Vec::new(),
            cull_off: vec![0],
            cull_runs: Vec::new(),
            flags,
            cull_ok: Vec::new(),
            walls_cullable,
            cfg,
            opts,
        };
        if lidar.opts.use_grid {
            let lists = CellLists::build(&lidar, &chains)?;
            lidar.full_off = lists.full_off;
            lidar.full_runs = lists.full_runs;
            lidar.cull_off = lists.cull_off;
            lidar.cull_runs = lists.cull_runs;
            if walls_cullable {
                lidar.cull_ok = classify_fine_cells(track.segments(), &lidar.flags)?;
            }
        }
        // Padding, so the sweep can read whole lanes of vertices past a run's end.
        lidar.vx.extend([0.0; VLANES]);
        lidar.vy.extend([0.0; VLANES]);
        Ok(lidar)
    }

    /// The configuration this LiDAR was built with.
    pub fn config(&self) -> &LidarConfig {
        &self.cfg
    }

    /// Angle of every ray relative to the heading, radians (for the Python layer).
    pub fn ray_angles(&self) -> Vec<f32> {
        (0..self.cfg.num_rays)
            .map(|i| self.cfg.ray_angle(i))
            .collect()
    }

    /// Exact scan from sensor position `origin` with heading `yaw` (radians);
    /// `others` = footprints of every OTHER car and obstacle; writes
    /// `cfg.num_rays` ranges (meters, at most `max_range_m`) into `out`.
    /// A non-finite pose reports `max_range_m` on every ray.
    pub fn scan(&self, origin: Vector, yaw: f32, others: &[Obb], out: &mut [f32]) {
        // The sweep updates the ranges in angular order segment by segment: it runs on a
        // per-thread scratch that stays in cache, and `out` (often cold: one of many envs'
        // rows) is written once, sequentially.
        SCAN_SCRATCH.with(|scratch| {
            let mut scratch = scratch.borrow_mut();
            scratch.resize(out.len(), 0.0);
            self.scan_into(origin, yaw, others, &mut scratch, Kernel::best(out.len()));
            out.copy_from_slice(&scratch);
        });
    }

    /// [`Lidar::scan`] straight into `out` with the given kernel.
    fn scan_into(&self, origin: Vector, yaw: f32, others: &[Obb], out: &mut [f32], k: Kernel) {
        debug_assert_eq!(out.len(), self.cfg.num_rays);
        let max_r = self.cfg.max_range_m;
        out.fill(max_r);
        if !(origin.is_finite() && yaw.is_finite()) {
            return;
        }
        let frame = Frame {
            ox: origin.x,
            oy: origin.y,
            c: yaw.cos(),
            s: yaw.sin(),
        };
        let runs = self.runs_for(origin);
        let obstacles = others.iter().filter_map(|obb| {
            let d = obb.center - origin;
            let reach = max_r + obb.bounding_radius();
            if d.length_squared() > reach * reach {
                return None;
            }
            let c = obb.corners();
            let mut xs = [0.0f32; 5 + VLANES];
            let mut ys = [0.0f32; 5 + VLANES];
            for (k, v) in [c[0], c[1], c[2], c[3], c[0]].into_iter().enumerate() {
                xs[k] = v.x;
                ys[k] = v.y;
            }
            Some((xs, ys))
        });
        match k {
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx2 => {
                // SAFETY: `Kernel::best` picks AVX2 only where the CPU has it.
                unsafe { avx2::sweep_runs(self, runs, frame, out) };
                for (xs, ys) in obstacles {
                    // SAFETY: as above.
                    unsafe { avx2::sweep_chain(self, &xs, &ys, 5, frame, out) };
                }
            }
            Kernel::Portable => {
                self.sweep_runs(runs, frame, out);
                for (xs, ys) in obstacles {
                    self.sweep_chain(&xs, &ys, 5, frame, out);
                }
            }
        }
    }

    /// Reference scan: every ray against every segment with
    /// [`crate::geometry::ray_segment`] (slow; for tests and benchmarks).
    pub fn scan_per_ray(
        &self,
        track: &Track,
        origin: Vector,
        yaw: f32,
        others: &[Obb],
        out: &mut [f32],
    ) {
        debug_assert_eq!(out.len(), self.cfg.num_rays);
        let edges: Vec<Segment> = others.iter().flat_map(|o| o.edges()).collect();
        for (i, o) in out.iter_mut().enumerate() {
            let a = yaw + self.cfg.ray_angle(i);
            let dir = Vector::new(a.cos(), a.sin());
            let mut best = self.cfg.max_range_m;
            for s in track.segments().iter().chain(&edges) {
                if let Some(t) = ray_segment(origin, dir, s) {
                    best = best.min(t);
                }
            }
            *o = best;
        }
    }

    /// Whether a sensor at `origin` uses the back-face-culled list (diagnostics).
    pub fn culls_at(&self, origin: Vector) -> bool {
        self.opts.use_grid
            && self.walls_cullable
            && self.grid.cell_of(origin).is_some()
            && self.flags.cell_of(origin).is_some_and(|f| self.cull_ok[f])
    }

    fn runs_for(&self, origin: Vector) -> &[Run] {
        if !self.opts.use_grid {
            return &self.all_runs;
        }
        let Some(c) = self.grid.cell_of(origin) else {
            return &self.all_runs;
        };
        if self.culls_at(origin) {
            &self.cull_runs[self.cull_off[c] as usize..self.cull_off[c + 1] as usize]
        } else {
            &self.full_runs[self.full_off[c] as usize..self.full_off[c + 1] as usize]
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    #[test]
    fn dispatched_scan_equals_portable_scan_bitwise() {
        use crate::track::Wall;
        let n = 400;
        let ring = |r: f32, rev: bool| {
            let mut v: Vec<Vector> = (0..n)
                .map(|i| {
                    let t = TAU * i as f32 / n as f32;
                    let rr = r + 1.5 * (3.0 * t).sin();
                    Vector::new(rr * t.cos(), rr * t.sin())
                })
                .collect();
            if rev {
                v.reverse();
            }
            v
        };
        let track = Track::from_parts(
            "t",
            "t",
            ring(10.0, false),
            vec![1.0; n],
            vec![1.0; n],
            vec![
                Wall {
                    points: ring(11.0, false),
                    closed: true,
                },
                Wall {
                    points: ring(9.0, true),
                    closed: true,
                },
            ],
        )
        .unwrap();
        let configs = [
            LidarConfig::default(),
            // A full turn: intervals cross the +-180 deg seam.
            LidarConfig {
                num_rays: 1000,
                fov_rad: TAU,
                ..LidarConfig::default()
            },
            // Few rays: lanes slide back over the last ray, short occlusion ranges.
            LidarConfig {
                num_rays: 9,
                ..LidarConfig::default()
            },
            LidarConfig {
                num_rays: 13,
                fov_rad: 1.0,
                max_range_m: 4.0,
                ..LidarConfig::default()
            },
        ];
        let tracks = [track, Track::load("training").unwrap()];
        let mut rng = Rng::new(5, 0);
        for track in &tracks {
            for cfg in &configs {
                let lidar = Lidar::new(track, cfg.clone()).unwrap();
                let n = cfg.num_rays;
                let (mut a, mut b) = (vec![0.0; n], vec![0.0; n]);
                for k in 0..100 {
                    // Half on the track (culled lists), half anywhere (full lists, outside).
                    let (o, yaw) = if k % 2 == 0 {
                        let (p, h) = track.pose_at(rng.range(0.0, track.length_m()));
                        (p, h + rng.range(-0.5, 0.5) as f32)
                    } else {
                        let o = Vector::new(
                            rng.range(-14.0, 14.0) as f32,
                            rng.range(-14.0, 14.0) as f32,
                        );
                        (o, rng.range(-3.2, 3.2) as f32)
                    };
                    let car = [Obb::new(o + Vector::new(1.0, 0.5), 0.3, 0.58, 0.31)];
                    lidar.scan(o, yaw, &car, &mut a);
                    lidar.scan_into(o, yaw, &car, &mut b, Kernel::Portable);
                    assert!(
                        a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()),
                        "{} rays over {} rad at {o:?}, yaw {yaw}",
                        n,
                        cfg.fov_rad
                    );
                }
            }
        }
    }
}
