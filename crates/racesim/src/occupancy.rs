//! Egocentric bird's-eye occupancy grid of the drivable area (the seed paper's
//! occupancy target: a 10 m x 10 m crop around the car, rotated to its heading).
//!
//! Built once per track: a global raster of the drivable area (walls rasterized
//! as 4-connected barriers, then a 4-connected flood fill from the centerline).
//! Per call: each output cell samples the raster at its center; cells whose
//! center lies inside another car or obstacle are cleared.

use crate::error::SimError;
use crate::geometry::{flood_fill, Obb};
use crate::track::Track;
use parry2d::math::Vector;

/// Largest global raster accepted, cells (a 0.05 m raster of a 1 km x 1 km area would be 400 M).
const MAX_RASTER_CELLS: usize = 64 << 20;

/// The occupancy sensor of one track; built once, shared via `Arc`.
#[derive(Clone, Debug)]
pub struct OccupancyMap {
    cfg: OccupancyConfig,
    origin: Vector,
    nx: usize,
    ny: usize,
    /// Blocks per raster row (`ceil(nx / 8)`).
    nbx: usize,
    /// The raster as 8 x 8-cell blocks, one bit per cell (1 = drivable), bit `8 * (y % 8) + x % 8`:
    /// a 10 m crop then touches a few kB instead of a few hundred (cache-friendly lookups).
    blocks: Vec<u64>,
}

impl OccupancyMap {
    /// Validates `cfg` and rasterizes the drivable area of `track`.
    ///
    /// # Errors
    /// [`SimError::Config`] naming the value when `cfg` is out of its ranges.
    pub fn new(track: &Track, cfg: OccupancyConfig) -> Result<OccupancyMap, SimError> {
        if cfg.size_cells == 0 || cfg.size_cells > 4096 {
            return Err(SimError::Config(format!(
                "occupancy size_cells must be in 1..=4096, got {}",
                cfg.size_cells
            )));
        }
        for (name, v) in [("extent_m", cfg.extent_m), ("raster_m", cfg.raster_m)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(SimError::Config(format!(
                    "occupancy {name} must be positive and finite, got {v}"
                )));
            }
        }
        let segments = track.segments();
        let (mut lo, mut hi) = (Vector::splat(f32::MAX), Vector::splat(f32::MIN));
        for s in segments {
            lo = lo.min(s.a).min(s.b);
            hi = hi.max(s.a).max(s.b);
        }
        let r = cfg.raster_m;
        let origin = lo - Vector::splat(2.0 * r);
        let nx = ((hi.x - origin.x) / r).ceil() as usize + 2;
        let ny = ((hi.y - origin.y) / r).ceil() as usize + 2;
        if nx.saturating_mul(ny) > MAX_RASTER_CELLS {
            return Err(SimError::Config(format!(
                "occupancy raster_m {r} gives a {nx} x {ny} raster of the track; the most allowed is {MAX_RASTER_CELLS} cells"
            )));
        }
        const WALL: u8 = 2;
        let mut raster = vec![0u8; nx * ny];
        let cell_of = |p: Vector| -> (i64, i64) {
            let q = (p - origin) / r;
            (q.x.floor() as i64, q.y.floor() as i64)
        };
        let mark = |x: i64, y: i64, raster: &mut Vec<u8>| {
            if x >= 0 && y >= 0 && (x as usize) < nx && (y as usize) < ny {
                raster[y as usize * nx + x as usize] = WALL;
            }
        };
        for s in segments {
            let steps = ((s.b - s.a).length() / (0.25 * r)).ceil() as usize + 1;
            let mut prev = cell_of(s.a);
            mark(prev.0, prev.1, &mut raster);
            for k in 1..=steps {
                let cur = cell_of(s.a + (s.b - s.a) * (k as f32 / steps as f32));
                if cur != prev {
                    // A diagonal step gets both side cells, so the barrier stays 4-connected.
                    if cur.0 != prev.0 && cur.1 != prev.1 {
                        mark(cur.0, prev.1, &mut raster);
                        mark(prev.0, cur.1, &mut raster);
                    }
                    mark(cur.0, cur.1, &mut raster);
                    prev = cur;
                }
            }
        }
        let seeds = track.centerline.iter().filter_map(|&p| {
            let (x, y) = cell_of(p);
            (x >= 0 && y >= 0 && (x as usize) < nx && (y as usize) < ny)
                .then(|| y as usize * nx + x as usize)
        });
        flood_fill(nx, ny, seeds, |c| {
            let enter = raster[c] == 0;
            if enter {
                raster[c] = 1;
            }
            enter
        });
        let nbx = nx.div_ceil(8);
        let mut blocks = vec![0u64; nbx * ny.div_ceil(8)];
        for (c, &v) in raster.iter().enumerate() {
            if v == 1 {
                let (x, y) = (c % nx, c / nx);
                blocks[(y / 8) * nbx + x / 8] |= 1u64 << (8 * (y % 8) + x % 8);
            }
        }
        Ok(OccupancyMap {
            cfg,
            origin,
            nx,
            ny,
            nbx,
            blocks,
        })
    }

    /// The configuration this map was built with.
    pub fn config(&self) -> &OccupancyConfig {
        &self.cfg
    }

    /// Whether the world point `p` is drivable in the global raster (walls and the outside are not).
    pub fn drivable_at(&self, p: Vector) -> bool {
        let q = (p - self.origin) / self.cfg.raster_m;
        if !(q.x >= 0.0 && q.y >= 0.0 && q.x < self.nx as f32 && q.y < self.ny as f32) {
            return false;
        }
        self.bit(q.x as usize, q.y as usize) == 1
    }

    #[inline(always)]
    fn bit(&self, x: usize, y: usize) -> u8 {
        let word = self.blocks[(y >> 3) * self.nbx + (x >> 3)];
        ((word >> (((y & 7) << 3) | (x & 7))) & 1) as u8
    }

    /// Writes the `size_cells^2` grid (u8 0/1, row-major, row 0 = farthest ahead, column 0 =
    /// farthest left) around the car whose rear axle is at `car_pos` with heading `yaw`;
    /// cells whose centers lie in any of `bodies` are 0. No allocation per call.
    ///
    /// # Panics
    /// If `out.len() != size_cells^2` (the caller's buffer is validated upstream).
    pub fn render(&self, car_pos: Vector, yaw: f32, bodies: &[Obb], out: &mut [u8]) {
        let n = self.cfg.size_cells;
        assert_eq!(
            out.len(),
            n * n,
            "occupancy buffer must hold size_cells^2 = {} bytes",
            n * n
        );
        let cell = self.cfg.extent_m / n as f32;
        let (s, c) = yaw.sin_cos();
        let fwd = Vector::new(c, s);
        let left = Vector::new(-s, c);
        let inv_r = 1.0 / self.cfg.raster_m;
        let half = 0.5 * n as f32;
        // Raster coordinates step linearly across a row: start + col * d_col.
        let d_col = -left * (cell * inv_r);
        let (nxf, nyf) = (self.nx as f32, self.ny as f32);
        for row in 0..n {
            let ahead = (half - (row as f32 + 0.5)) * cell;
            let lateral0 = (half - 0.5) * cell;
            let start = (car_pos + fwd * ahead + left * lateral0 - self.origin) * inv_r;
            let out_row = &mut out[row * n..(row + 1) * n];
            for (col, o) in out_row.iter_mut().enumerate() {
                let q = start + d_col * col as f32;
                // In range, so the i32 casts (cheaper than f32 -> usize) are exact floors.
                *o = if q.x >= 0.0 && q.y >= 0.0 && q.x < nxf && q.y < nyf {
                    self.bit(q.x as i32 as usize, q.y as i32 as usize)
                } else {
                    0
                };
            }
        }
        for b in bodies {
            // Cell centers inside the body: test the cells covering its bounding circle.
            let rel = b.center - car_pos;
            let ahead = rel.dot(fwd);
            let lateral = rel.dot(left);
            let reach = b.bounding_radius() / cell + 1.0;
            let row_c = half - ahead / cell - 0.5;
            let col_c = half - lateral / cell - 0.5;
            let r0 = (row_c - reach).floor().max(0.0);
            let r1 = (row_c + reach).ceil().min(n as f32 - 1.0);
            let c0 = (col_c - reach).floor().max(0.0);
            let c1 = (col_c + reach).ceil().min(n as f32 - 1.0);
            if !(r0 <= r1 && c0 <= c1) {
                continue;
            }
            let n_axis = b.normal();
            for row in r0 as usize..=r1 as usize {
                let a = (half - (row as f32 + 0.5)) * cell;
                for col in c0 as usize..=c1 as usize {
                    let l = (half - (col as f32 + 0.5)) * cell;
                    let d = car_pos + fwd * a + left * l - b.center;
                    if d.dot(b.axis).abs() <= b.half_length && d.dot(n_axis).abs() <= b.half_width {
                        out[row * n + col] = 0;
                    }
                }
            }
        }
    }
}

/// The egocentric bird's-eye occupancy grid of the drivable area.
///
/// The grid is rotated with the car's heading, the rear axle at its center,
/// row 0 = farthest ahead, column 0 = farthest left; 1 = drivable, 0 = not.
#[derive(Clone, Debug, PartialEq)]
pub struct OccupancyConfig {
    /// Cells per side (64).
    pub size_cells: usize,
    /// Side of the square covered, meters (10.0, so 0.156 m per cell).
    pub extent_m: f32,
    /// Cell edge of the precomputed global raster of the drivable area, meters (0.05).
    pub raster_m: f32,
}

impl Default for OccupancyConfig {
    fn default() -> Self {
        OccupancyConfig {
            size_cells: 64,
            extent_m: 10.0,
            raster_m: 0.05,
        }
    }
}
