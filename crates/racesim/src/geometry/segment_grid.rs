//! The uniform-grid broad phase over a track's wall segments.

use super::Segment;
use parry2d::math::Vector;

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
