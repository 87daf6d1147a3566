//! The per-cell candidate lists: for every cell of the grid, the runs of wall
//! segments within range of the cell, sorted near to far, and the same runs without
//! the segments that face away from the whole cell.

use super::runs::{push_runs, Run};
use super::Lidar;
use crate::error::SimError;
use crate::geometry::p64::point_segment_distance;
use crate::interrupt;

/// The per-cell candidate runs, unculled and culled, as CSR arrays.
pub(super) struct CellLists {
    pub(super) full_off: Vec<u32>,
    pub(super) full_runs: Vec<Run>,
    pub(super) cull_off: Vec<u32>,
    pub(super) cull_runs: Vec<Run>,
}

impl CellLists {
    /// [`SimError::Interrupted`] when the caller interrupts (polled every row of cells).
    pub(super) fn build(lidar: &Lidar, chains: &[(u32, u32)]) -> Result<CellLists, SimError> {
        const BLK: usize = 16;
        let g = &lidar.grid;
        let (vx, vy) = (&lidar.vx, &lidar.vy);
        let mut lists = CellLists {
            full_off: vec![0],
            full_runs: Vec::new(),
            cull_off: vec![0],
            cull_runs: Vec::new(),
        };
        // Bounding boxes of blocks of BLK segments per chain, to skip far blocks quickly.
        struct Blk {
            s0: usize,
            s1: usize,
            lo: [f64; 2],
            hi: [f64; 2],
        }
        let mut blocks = Vec::new();
        for &(cs, ce) in chains {
            let (cs, ce) = (cs as usize, ce as usize - 1); // segments cs..ce
            let mut s = cs;
            while s < ce {
                let e = (s + BLK).min(ce);
                let mut lo = [f64::MAX; 2];
                let mut hi = [f64::MIN; 2];
                for v in s..=e {
                    lo[0] = lo[0].min(vx[v] as f64);
                    lo[1] = lo[1].min(vy[v] as f64);
                    hi[0] = hi[0].max(vx[v] as f64);
                    hi[1] = hi[1].max(vy[v] as f64);
                }
                blocks.push(Blk {
                    s0: s,
                    s1: e,
                    lo,
                    hi,
                });
                s = e;
            }
        }
        let half_diag = 0.5 * std::f64::consts::SQRT_2 * g.cell_m as f64;
        let reach = lidar.cfg.max_range_m as f64 + half_diag + 1e-3;
        let c = g.cell_m as f64;
        const CULL_MARGIN_M: f64 = 1e-4;
        let mut full_mask = Vec::new();
        let mut cull_mask = Vec::new();
        for cy in 0..g.ny {
            interrupt::poll()?;
            for cx in 0..g.nx {
                let (ctr, lo) = g.cell_box(cx, cy);
                let corners = [
                    lo,
                    [lo[0] + c, lo[1]],
                    [lo[0] + c, lo[1] + c],
                    [lo[0], lo[1] + c],
                ];
                full_mask.clear();
                full_mask.resize(vx.len(), false);
                cull_mask.clear();
                cull_mask.resize(vx.len(), false);
                for bk in &blocks {
                    let dx = (bk.lo[0] - ctr[0]).max(ctr[0] - bk.hi[0]).max(0.0);
                    let dy = (bk.lo[1] - ctr[1]).max(ctr[1] - bk.hi[1]).max(0.0);
                    if dx * dx + dy * dy > reach * reach {
                        continue;
                    }
                    for s in bk.s0..bk.s1 {
                        let a = [vx[s] as f64, vy[s] as f64];
                        let b = [vx[s + 1] as f64, vy[s + 1] as f64];
                        if point_segment_distance(ctr, a, b) > reach {
                            continue;
                        }
                        full_mask[s] = true;
                        let e = [b[0] - a[0], b[1] - a[1]];
                        let len = (e[0] * e[0] + e[1] * e[1]).sqrt();
                        let back = corners.iter().all(|p| {
                            (e[0] * (p[1] - a[1]) - e[1] * (p[0] - a[0])) / len < -CULL_MARGIN_M
                        });
                        cull_mask[s] = !back;
                    }
                }
                // Near to far from the cell center, for the occlusion skip.
                let key = |r: &Run| {
                    let (dx, dy) = (r.cx as f64 - ctr[0], r.cy as f64 - ctr[1]);
                    (dx * dx + dy * dy).sqrt() - r.r as f64
                };
                let n0 = lists.full_runs.len();
                push_runs(&full_mask, vx, vy, &mut lists.full_runs);
                lists.full_runs[n0..].sort_by(|a, b| key(a).total_cmp(&key(b)));
                lists.full_off.push(lists.full_runs.len() as u32);
                let n0 = lists.cull_runs.len();
                push_runs(&cull_mask, vx, vy, &mut lists.cull_runs);
                lists.cull_runs[n0..].sort_by(|a, b| key(a).total_cmp(&key(b)));
                lists.cull_off.push(lists.cull_runs.len() as u32);
            }
        }
        Ok(lists)
    }
}
