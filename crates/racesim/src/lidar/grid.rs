//! The uniform grids the LiDAR precomputes over a track: the candidate-list cells and
//! the fine cells that say where culling is exact.

use parry2d::math::Vector;

/// Uniform grid geometry (lower-left corner, cell edge, cell counts).
#[derive(Clone, Debug)]
pub(super) struct GridGeom {
    pub(super) origin: Vector,
    pub(super) cell_m: f32,
    pub(super) nx: usize,
    pub(super) ny: usize,
}

impl GridGeom {
    /// Cells of `cell_m` meters from `lo`, enough to cover `hi`.
    pub(super) fn new(lo: Vector, hi: Vector, cell_m: f32) -> Self {
        let span = hi - lo;
        GridGeom {
            origin: lo,
            cell_m,
            nx: ((span.x / cell_m).ceil() as usize).max(1),
            ny: ((span.y / cell_m).ceil() as usize).max(1),
        }
    }

    /// Index of the cell that holds `p`, if inside the grid.
    #[inline]
    pub(super) fn cell_of(&self, p: Vector) -> Option<usize> {
        let q = (p - self.origin) / self.cell_m;
        // Written so that NaN fails every comparison and lands outside.
        if q.x >= 0.0 && q.y >= 0.0 && q.x < self.nx as f32 && q.y < self.ny as f32 {
            Some(q.y as usize * self.nx + q.x as usize)
        } else {
            None
        }
    }

    /// Center and lower-left corner of cell `(cx, cy)`, f64.
    pub(super) fn cell_box(&self, cx: usize, cy: usize) -> ([f64; 2], [f64; 2]) {
        let c = self.cell_m as f64;
        let lo = [
            self.origin.x as f64 + cx as f64 * c,
            self.origin.y as f64 + cy as f64 * c,
        ];
        ([lo[0] + 0.5 * c, lo[1] + 0.5 * c], lo)
    }
}
