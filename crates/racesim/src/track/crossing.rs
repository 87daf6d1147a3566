//! A uniform hash grid of segments for finding crossings in near-linear time (f64).

use crate::geometry::p64::{segment_crossing, P64};
use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

/// Grid cells are this many mean segment lengths wide.
const CELL_MEAN_LENGTHS: f64 = 2.0;
/// Cells are padded by this fraction of their width, so rounding cannot hide a crossing
/// that lies on a cell boundary.
const CELL_PAD_FRACTION: f64 = 1e-3;
/// Cells are at least this fraction of the segments' extent (bounds the cell indices).
const MIN_CELL_EXTENT_FRACTION: f64 = 1e-9;

/// Calls `f(cx, cy)` for every grid cell of width `cell` within `pad` of the segment `a-b`
/// (about three cells per cell length of the segment, not its bounding box).
pub fn for_cells(a: P64, b: P64, cell: f64, pad: f64, mut f: impl FnMut(i64, i64)) {
    // Walk columns along the major axis k; the minor axis spans at most one cell per column.
    let k = if (b[0] - a[0]).abs() >= (b[1] - a[1]).abs() {
        0
    } else {
        1
    };
    let m = 1 - k;
    let (u0, u1) = (a[k].min(b[k]), a[k].max(b[k]));
    let (v0, v1) = (a[m].min(b[m]), a[m].max(b[m]));
    if !(u0 <= u1 && v0 <= v1) {
        return; // a non-finite endpoint
    }
    let du = b[k] - a[k];
    let slope = if du != 0.0 { (b[m] - a[m]) / du } else { 0.0 };
    let minor_at = |u: f64| (a[m] + (u - a[k]) * slope).clamp(v0, v1);
    let c0 = ((u0 - pad) / cell).floor() as i64;
    let c1 = ((u1 + pad) / cell).floor() as i64;
    for cu in c0..=c1 {
        let lo = (cu as f64 * cell).clamp(u0, u1);
        let hi = ((cu + 1) as f64 * cell).clamp(u0, u1);
        let (p, q) = (minor_at(lo), minor_at(hi));
        let r0 = ((p.min(q) - pad) / cell).floor() as i64;
        let r1 = ((p.max(q) + pad) / cell).floor() as i64;
        for cv in r0..=r1 {
            if k == 0 {
                f(cu, cv);
            } else {
                f(cv, cu);
            }
        }
    }
}

/// A multiply-rotate hash for cell coordinates (rustc's Fx hash, with murmur3's final mix so
/// the low bits that pick a bucket depend on every input bit): cell keys are not
/// attacker-chosen, and SipHash would be most of the index's cost.
#[derive(Default)]
struct CellHasher(u64);

impl Hasher for CellHasher {
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u64(b as u64);
        }
    }

    fn write_u64(&mut self, v: u64) {
        self.0 = (self.0.rotate_left(5) ^ v).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }

    fn write_i64(&mut self, v: i64) {
        self.write_u64(v as u64);
    }

    fn finish(&self) -> u64 {
        let mut h = self.0;
        h ^= h >> 33;
        h = h.wrapping_mul(0xff51_afd7_ed55_8ccd);
        h ^ (h >> 33)
    }
}

/// Cell -> range of [`CellIndex::filed`].
type CellMap = HashMap<(i64, i64), (u32, u32), BuildHasherDefault<CellHasher>>;

/// Segments filed by the grid cells they pass through: built at once, then added one by one.
pub struct CellIndex {
    cells: CellMap,
    /// Segment indices grouped by cell, ascending within a cell.
    filed: Vec<u32>,
    /// Segments filed after the build, by cell.
    added: HashMap<(i64, i64), Vec<u32>, BuildHasherDefault<CellHasher>>,
    cell: f64,
    pad: f64,
    seen: Vec<u32>,
    stamp: u32,
}

impl CellIndex {
    /// Files `segments` (index `k` for the `k`-th) in cells of about two mean segment lengths.
    pub fn new(segments: &[(P64, P64)]) -> CellIndex {
        CellIndex::with_min_cell(segments, 0.0)
    }

    /// As [`CellIndex::new`], with cells at least `min_cell` wide (for queries by segments
    /// much longer than the filed ones: they then visit a few cells, not hundreds).
    pub fn with_min_cell(segments: &[(P64, P64)], min_cell: f64) -> CellIndex {
        let n = segments.len().max(1);
        let total: f64 = segments.iter().map(|&(a, b)| hyp(a, b)).sum();
        let extent = segments.iter().fold(0.0f64, |e, (a, b)| {
            e.max(a[0].abs())
                .max(a[1].abs())
                .max(b[0].abs())
                .max(b[1].abs())
        });
        let mut cell = (CELL_MEAN_LENGTHS * total / n as f64)
            .max(MIN_CELL_EXTENT_FRACTION * extent)
            .max(min_cell);
        if !(cell.is_finite() && cell > 0.0) {
            cell = 1.0;
        }
        let pad = CELL_PAD_FRACTION * cell;
        let mut pairs: Vec<((i64, i64), u32)> = Vec::with_capacity(4 * segments.len());
        for (k, &(a, b)) in segments.iter().enumerate() {
            for_cells(a, b, cell, pad, |cx, cy| pairs.push(((cx, cy), k as u32)));
        }
        pairs.sort_unstable();
        let mut cells = CellMap::default();
        let mut start = 0;
        while start < pairs.len() {
            let key = pairs[start].0;
            let mut end = start + 1;
            while end < pairs.len() && pairs[end].0 == key {
                end += 1;
            }
            cells.insert(key, (start as u32, end as u32));
            start = end;
        }
        CellIndex {
            cells,
            filed: pairs.into_iter().map(|(_, k)| k).collect(),
            added: HashMap::default(),
            cell,
            pad,
            seen: vec![0; segments.len()],
            stamp: 0,
        }
    }

    /// Files one more segment `a-b` as index `k` (beyond those it was built with).
    pub fn file(&mut self, k: u32, a: P64, b: P64) {
        if k as usize >= self.seen.len() {
            self.seen.resize(k as usize + 1, 0);
        }
        let added = &mut self.added;
        for_cells(a, b, self.cell, self.pad, |cx, cy| {
            added.entry((cx, cy)).or_default().push(k);
        });
    }

    /// How far beyond a filed segment its cells surely reach, meters.
    pub fn reach(&self) -> f64 {
        self.pad
    }

    /// Replaces `out` with the filed segments that may touch the segment `a-b`, each once, in
    /// a deterministic order (every segment that touches it is among them).
    pub fn candidates(&mut self, a: P64, b: P64, out: &mut Vec<u32>) {
        out.clear();
        self.stamp = self.stamp.wrapping_add(1);
        if self.stamp == 0 {
            self.seen.fill(0);
            self.stamp = 1;
        }
        let (cells, filed, added) = (&self.cells, &self.filed, &self.added);
        let (seen, stamp) = (&mut self.seen, self.stamp);
        for_cells(a, b, self.cell, self.pad, |cx, cy| {
            let built = match cells.get(&(cx, cy)) {
                Some(&(lo, hi)) => &filed[lo as usize..hi as usize],
                None => &[],
            };
            let more = added.get(&(cx, cy)).map_or(&[][..], Vec::as_slice);
            for &k in built.iter().chain(more) {
                if seen[k as usize] != stamp {
                    seen[k as usize] = stamp;
                    out.push(k);
                }
            }
        });
    }
}

/// Length of the segment `a-b`.
pub fn hyp(a: P64, b: P64) -> f64 {
    (b[0] - a[0]).hypot(b[1] - a[1])
}

/// Whether the bounding boxes of `a-b` and `c-d` overlap (touching counts).
pub fn boxes_overlap(a: P64, b: P64, c: P64, d: P64) -> bool {
    !(c[0].max(d[0]) < a[0].min(b[0])
        || c[0].min(d[0]) > a[0].max(b[0])
        || c[1].max(d[1]) < a[1].min(b[1])
        || c[1].min(d[1]) > a[1].max(b[1]))
}

/// The crossing of `a-b` and `c-d` (bounding boxes first, then [`segment_crossing`]): the
/// parameter along `a-b`.
pub fn crossing(a: P64, b: P64, c: P64, d: P64) -> Option<f64> {
    if !boxes_overlap(a, b, c, d) {
        return None;
    }
    segment_crossing(a, b, c, d).map(|(t, _)| t)
}

/// The point at parameter `t` along `a-b`.
pub fn lerp(a: P64, b: P64, t: f64) -> P64 {
    [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]
}
