//! Where back-face culling is exact: the walls form closed chains that never cross,
//! and the sensor lies in a fine cell that no wall touches and whose region is
//! drivable (every probe ray from it first hits a wall's front face).

use super::grid::GridGeom;
use crate::error::SimError;
use crate::geometry::p64::{point_segment_distance, segments_touch, to_p64};
use crate::geometry::{flood_fill, Segment};
use crate::interrupt;
use crate::track::Track;

/// Edge of the fine cells that decide where back-face culling is exact, meters.
pub const FLAG_CELL_M: f32 = 0.1;

/// Whether any two non-adjacent wall segments touch or cross (then the
/// drivable side is ambiguous and culling is switched off); [`SimError::Interrupted`] when
/// the caller interrupts.
pub(super) fn walls_cross(track: &Track) -> Result<bool, SimError> {
    let segs = track.segments();
    let grid = track.grid();
    for c in 0..grid.nx * grid.ny {
        interrupt::poll()?;
        let list = grid.cell(c);
        for (k, &i) in list.iter().enumerate() {
            for &j in &list[k + 1..] {
                let (s, t) = (&segs[i as usize], &segs[j as usize]);
                // Chain neighbours share exactly one vertex by construction.
                if s.b == t.a || t.b == s.a {
                    continue;
                }
                if segments_touch(to_p64(s.a), to_p64(s.b), to_p64(t.a), to_p64(t.b)) {
                    return Ok(true);
                }
            }
        }
    }
    Ok(false)
}

/// Marks the fine cells where culling is exact: no wall touches the cell, and
/// its connected wall-free region is drivable (probe rays first hit front faces).
/// [`SimError::Interrupted`] when the caller interrupts.
pub(super) fn classify_fine_cells(segs: &[Segment], g: &GridGeom) -> Result<Vec<bool>, SimError> {
    let (nx, ny) = (g.nx, g.ny);
    let c = g.cell_m as f64;
    let margin = 1e-3;
    let half_diag = 0.5 * std::f64::consts::SQRT_2 * c + margin;
    let mut touched = vec![false; nx * ny];
    let clampi = |v: f64, n: usize| (v.floor().max(0.0) as usize).min(n - 1);
    for (k, s) in segs.iter().enumerate() {
        if k % 256 == 0 {
            interrupt::poll()?;
        }
        let a = [s.a.x as f64, s.a.y as f64];
        let b = [s.b.x as f64, s.b.y as f64];
        let (ox, oy) = (g.origin.x as f64, g.origin.y as f64);
        let x0 = clampi((a[0].min(b[0]) - margin - ox) / c, nx);
        let x1 = clampi((a[0].max(b[0]) + margin - ox) / c, nx);
        let y0 = clampi((a[1].min(b[1]) - margin - oy) / c, ny);
        let y1 = clampi((a[1].max(b[1]) + margin - oy) / c, ny);
        for cy in y0..=y1 {
            for cx in x0..=x1 {
                let (ctr, _) = g.cell_box(cx, cy);
                if point_segment_distance(ctr, a, b) <= half_diag {
                    touched[cy * nx + cx] = true;
                }
            }
        }
    }
    let mut ok = vec![false; nx * ny];
    let mut seen = vec![false; nx * ny];
    let mut members = Vec::new();
    for start in 0..nx * ny {
        if touched[start] || seen[start] {
            continue;
        }
        interrupt::poll()?;
        members.clear();
        flood_fill(nx, ny, [start], |j| {
            let enter = !touched[j] && !seen[j];
            if enter {
                seen[j] = true;
                members.push(j);
            }
            enter
        });
        let (ctr, _) = g.cell_box(start % nx, start / nx);
        if region_is_drivable(segs, ctr) {
            for &i in &members {
                ok[i] = true;
            }
        }
    }
    Ok(ok)
}

/// Probe rays from `p` (f64 brute force): drivable when every unambiguous
/// probe first hits a wall from its front (left) side and at least 3 do.
fn region_is_drivable(segs: &[Segment], p: [f64; 2]) -> bool {
    let mut votes = 0;
    for k in 0..16 {
        let ang = 0.1234 + k as f64 * (std::f64::consts::TAU / 16.0 + 0.0137);
        let d = [ang.cos(), ang.sin()];
        let mut best: Option<(f64, f64, bool, f64)> = None; // (t, w, front, |sin|)
        for s in segs {
            let a = [s.a.x as f64 - p[0], s.a.y as f64 - p[1]];
            let b = [s.b.x as f64 - p[0], s.b.y as f64 - p[1]];
            let sa = a[0] * d[1] - a[1] * d[0];
            let sb = b[0] * d[1] - b[1] * d[0];
            if (sa > 0.0 && sb > 0.0) || (sa < 0.0 && sb < 0.0) || sa == sb {
                continue;
            }
            let w = sa / (sa - sb);
            let t = (a[0] + w * (b[0] - a[0])) * d[0] + (a[1] + w * (b[1] - a[1])) * d[1];
            if t <= 0.0 || best.is_some_and(|b| b.0 <= t) {
                continue;
            }
            let e = [b[0] - a[0], b[1] - a[1]];
            let len = (e[0] * e[0] + e[1] * e[1]).sqrt();
            // Sensor (the frame origin) on the left of a -> b.
            let front = e[0] * (-a[1]) - e[1] * (-a[0]) > 0.0;
            let sin = (e[0] * d[1] - e[1] * d[0]).abs() / len;
            best = Some((t, w, front, sin));
        }
        match best {
            None => return false, // escapes to infinity: outside every wall
            Some((_, w, front, sin)) => {
                if !(1e-6..=1.0 - 1e-6).contains(&w) || sin < 1e-6 {
                    continue; // through a vertex or grazing: no vote
                }
                if !front {
                    return false;
                }
                votes += 1;
            }
        }
    }
    votes >= 3
}
