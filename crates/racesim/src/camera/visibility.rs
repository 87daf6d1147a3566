//! Per-cell lists of the wall segments potentially visible from the cell, built once
//! per track by casting rays from points on each cell's boundary (a line of sight from
//! inside a cell leaves it through its boundary), and cached per process by their exact
//! inputs.

use super::rays::cast_grid;
use crate::config::CameraConfig;
use crate::error::SimError;
use crate::geometry::{Segment, SegmentGrid};
use crate::interrupt;
use crate::track::Track;
use parry2d::math::Vector;
use rayon::prelude::*;
use std::collections::HashMap;
use std::sync::{Arc, Mutex};

/// Most cells of the visibility grid (about 10 bytes each before any list).
pub const MAX_VISIBILITY_CELLS: usize = 1 << 24;

/// Cells whose boundary rays are cast between two polls for an interrupt (a few ms of work).
const POLL_CHUNK_CELLS: usize = 16;

/// Wall-chain neighbours added either side of every sampled visible segment.
const CHAIN_DILATION: usize = 3;

/// Per-cell lists of potentially visible wall segments (CSR), over the drivable corridor.
#[derive(Clone, Debug)]
pub(super) struct VisibilityLists {
    origin: Vector,
    cell_m: f32,
    nx: usize,
    ny: usize,
    /// `u32::MAX` for a cell without a list, else the start of its list in `indices`.
    offsets: Vec<u32>,
    ends: Vec<u32>,
    indices: Vec<u32>,
}

impl VisibilityLists {
    pub(super) fn list(&self, p: Vector) -> Option<&[u32]> {
        let q = (p - self.origin) / self.cell_m;
        if !(q.x >= 0.0 && q.y >= 0.0 && q.x < self.nx as f32 && q.y < self.ny as f32) {
            return None;
        }
        let c = q.y as usize * self.nx + q.x as usize;
        let start = self.offsets[c];
        (start != u32::MAX).then(|| &self.indices[start as usize..self.ends[c] as usize])
    }
}

/// Everything [`build_visibility`] reads, as exact bits: equal keys give equal lists.
#[derive(PartialEq)]
struct VisKey {
    segments: Vec<u32>,
    centerline: Vec<u32>,
    widths: Vec<u32>,
    grid: [u32; 5],
    cell_m: u32,
    rays: usize,
    samples: usize,
}

impl VisKey {
    fn of(track: &Track, segments: &[Segment], grid: &SegmentGrid, cfg: &CameraConfig) -> VisKey {
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<u32>>();
        VisKey {
            segments: segments
                .iter()
                .flat_map(|s| [s.a.x, s.a.y, s.b.x, s.b.y])
                .map(f32::to_bits)
                .collect(),
            centerline: track
                .centerline
                .iter()
                .flat_map(|p| [p.x.to_bits(), p.y.to_bits()])
                .collect(),
            widths: [bits(&track.width_right), bits(&track.width_left)].concat(),
            grid: [
                grid.origin.x.to_bits(),
                grid.origin.y.to_bits(),
                grid.cell_m.to_bits(),
                grid.nx as u32,
                grid.ny as u32,
            ],
            cell_m: cfg.visibility_cell_m.to_bits(),
            rays: cfg.visibility_rays,
            samples: cfg.visibility_samples_per_edge,
        }
    }
}

/// Visibility lists built in this process, newest last (at most [`VIS_CACHE_ENTRIES`]).
static VIS_CACHE: Mutex<Vec<(VisKey, Arc<VisibilityLists>)>> = Mutex::new(Vec::new());

/// Tracks x camera settings whose lists are kept (a few MB each).
const VIS_CACHE_ENTRIES: usize = 8;

/// [`build_visibility`], once per process for the same inputs: building the lists takes
/// most of a second, and evaluations, sweeps and tests build many cameras of one track.
pub(super) fn cached_visibility(
    track: &Track,
    segments: &[Segment],
    grid: &SegmentGrid,
    cfg: &CameraConfig,
) -> Result<Arc<VisibilityLists>, SimError> {
    let key = VisKey::of(track, segments, grid, cfg);
    // A poisoned lock only means another build panicked: the entries are still whole.
    let mut cache = VIS_CACHE.lock().unwrap_or_else(|e| e.into_inner());
    if let Some(i) = cache.iter().position(|(k, _)| *k == key) {
        let entry = cache.remove(i);
        let vis = Arc::clone(&entry.1);
        cache.push(entry);
        return Ok(vis);
    }
    drop(cache); // build without holding the lock (it runs in parallel)
    let vis = Arc::new(build_visibility(track, segments, grid, cfg)?);
    let mut cache = VIS_CACHE.lock().unwrap_or_else(|e| e.into_inner());
    if !cache.iter().any(|(k, _)| *k == key) {
        if cache.len() == VIS_CACHE_ENTRIES {
            cache.remove(0);
        }
        cache.push((key, Arc::clone(&vis)));
    }
    Ok(vis)
}

/// Builds the per-cell potentially-visible wall lists over the drivable corridor;
/// [`SimError::Interrupted`] when the caller interrupts (see [`interrupt`]).
pub(super) fn build_visibility(
    track: &Track,
    segments: &[Segment],
    grid: &SegmentGrid,
    cfg: &CameraConfig,
) -> Result<VisibilityLists, SimError> {
    let cell = cfg.visibility_cell_m;
    let origin = grid.origin;
    let nx = ((grid.nx as f32 * grid.cell_m / cell).ceil() as usize).max(1);
    let ny = ((grid.ny as f32 * grid.cell_m / cell).ceil() as usize).max(1);
    let cell_index = |p: Vector| -> Option<(usize, usize)> {
        let q = (p - origin) / cell;
        (q.x >= 0.0 && q.y >= 0.0 && q.x < nx as f32 && q.y < ny as f32)
            .then_some((q.x as usize, q.y as usize))
    };
    if nx.saturating_mul(ny) > MAX_VISIBILITY_CELLS {
        return Err(SimError::Config(format!(
            "the camera's visibility grid over this track would have {nx} x {ny} cells of \
             visibility_cell_m = {cell} m (the track spans {:.0} x {:.0} m); the most is \
             {MAX_VISIBILITY_CELLS}: use larger cells or a smaller track",
            grid.nx as f32 * grid.cell_m,
            grid.ny as f32 * grid.cell_m
        )));
    }
    // Cells an eye can be in: the corridor between the walls, grown by one cell.
    let mut relevant = vec![false; nx * ny];
    let n = track.centerline.len();
    let step = 0.25 * cell;
    for i in 0..n {
        let (a, b) = (track.centerline[i], track.centerline[(i + 1) % n]);
        let e = b - a;
        let len = e.length();
        let tangent = e / len;
        let normal = Vector::new(-tangent.y, tangent.x);
        let along = (len / step).ceil() as usize;
        let (wr, wl) = (
            track.width_right[i].max(track.width_right[(i + 1) % n]),
            track.width_left[i].max(track.width_left[(i + 1) % n]),
        );
        let across = ((wr + wl) / step).ceil() as usize;
        for k in 0..=along {
            let p = a + e * (k as f32 / along as f32);
            for m in 0..=across {
                let q = p + normal * (-wr + (wr + wl) * m as f32 / across as f32);
                if let Some((cx, cy)) = cell_index(q) {
                    relevant[cy * nx + cx] = true;
                }
            }
        }
    }
    let grown: Vec<bool> = (0..nx * ny)
        .map(|c| {
            let (cx, cy) = (c % nx, c / nx);
            (cy.saturating_sub(1)..=(cy + 1).min(ny - 1)).any(|y| {
                (cx.saturating_sub(1)..=(cx + 1).min(nx - 1)).any(|x| relevant[y * nx + x])
            })
        })
        .collect();
    // Lattice points owned by cell (x, y): its bottom edge (k points, corner first) and
    // its left edge (k - 1 more). A cell's boundary is its own points, the bottom points
    // of the cell above, the left points and corner of the cell to the right, and the
    // corner of the cell diagonally up-right.
    let k = cfg.visibility_samples_per_edge;
    let owners: Vec<usize> = (0..nx * ny)
        .filter(|&c| {
            let (cx, cy) = (c % nx, c / nx);
            grown[c]
                || (cx > 0 && grown[c - 1])
                || (cy > 0 && grown[c - nx])
                || (cx > 0 && cy > 0 && grown[c - nx - 1])
        })
        .collect();
    let point = |c: usize, j: usize| -> Vector {
        let corner = origin + Vector::new((c % nx) as f32 * cell, (c / nx) as f32 * cell);
        if j < k {
            corner + Vector::new(cell * j as f32 / k as f32, 0.0)
        } else {
            corner + Vector::new(0.0, cell * (j - k + 1) as f32 / k as f32)
        }
    };
    let rays = cfg.visibility_rays;
    // In chunks, polling for an interrupt between them (the results are in order either way).
    let mut point_lists: Vec<Vec<u32>> = Vec::with_capacity(owners.len() * (2 * k - 1));
    for chunk in owners.chunks(POLL_CHUNK_CELLS) {
        interrupt::poll()?;
        point_lists.par_extend(
            chunk
                .par_iter()
                .flat_map_iter(|&c| (0..2 * k - 1).map(move |j| (c, j)))
                .map(|(c, j)| {
                    let p = point(c, j);
                    let mut seen: Vec<u32> = (0..rays)
                        .filter_map(|r| {
                            // Half-step offset keeps rays off the lattice's axis-aligned lines.
                            let a = std::f32::consts::TAU * (r as f32 + 0.5) / rays as f32;
                            cast_grid(grid, segments, p, Vector::new(a.cos(), a.sin())).map(|h| h.1)
                        })
                        .collect();
                    seen.sort_unstable();
                    seen.dedup();
                    seen
                }),
        );
    }
    interrupt::poll()?;
    let mut owner_slot = vec![usize::MAX; nx * ny];
    for (o, &c) in owners.iter().enumerate() {
        owner_slot[c] = o;
    }
    let pts_per_owner = 2 * k - 1;
    let (next, prev) = chain_neighbours(segments);
    let list_of = |c: usize| -> Option<Vec<u32>> {
        if !grown[c] {
            return None;
        }
        let (cx, cy) = (c % nx, c / nx);
        let mut set: Vec<u32> = Vec::new();
        let mut take = |cell: Option<usize>, js: &mut dyn Iterator<Item = usize>| {
            if let Some(o) = cell.map(|cc| owner_slot[cc]).filter(|&o| o != usize::MAX) {
                for j in js {
                    set.extend_from_slice(&point_lists[o * pts_per_owner + j]);
                }
            }
        };
        let right = (cx + 1 < nx).then_some(c + 1);
        let up = (cy + 1 < ny).then_some(c + nx);
        let diag = (cx + 1 < nx && cy + 1 < ny).then_some(c + nx + 1);
        take(Some(c), &mut (0..pts_per_owner));
        take(up, &mut (0..k));
        take(right, &mut std::iter::once(0).chain(k..pts_per_owner));
        take(diag, &mut std::iter::once(0));
        // Walls inside or touching the cell are seen without leaving it.
        let lo = origin + Vector::new(cx as f32 * cell, cy as f32 * cell);
        let hi = lo + Vector::splat(cell);
        let pad = Vector::splat(grid.cell_m.min(cell) * 0.5);
        grid.for_each_in_box(lo - pad, hi + pad, |i| set.push(i));
        // Chain neighbours close sampling gaps along a wall.
        let sampled = set.len();
        for idx in 0..sampled {
            let (mut a, mut b) = (set[idx], set[idx]);
            for _ in 0..CHAIN_DILATION {
                a = next[a as usize];
                b = prev[b as usize];
                set.push(a);
                set.push(b);
            }
        }
        set.sort_unstable();
        set.dedup();
        Some(set)
    };
    let mut lists: Vec<Option<Vec<u32>>> = Vec::with_capacity(nx * ny);
    for start in (0..nx * ny).step_by(POLL_CHUNK_CELLS * 64) {
        interrupt::poll()?;
        let end = (start + POLL_CHUNK_CELLS * 64).min(nx * ny);
        lists.par_extend((start..end).into_par_iter().map(list_of));
    }
    let mut offsets = vec![u32::MAX; nx * ny];
    let mut ends = vec![0u32; nx * ny];
    let mut indices = Vec::new();
    for (c, l) in lists.into_iter().enumerate() {
        if let Some(l) = l {
            offsets[c] = indices.len() as u32;
            indices.extend_from_slice(&l);
            ends[c] = indices.len() as u32;
        }
    }
    Ok(VisibilityLists {
        origin,
        cell_m: cell,
        nx,
        ny,
        offsets,
        ends,
        indices,
    })
}

/// Next and previous segment along each wall chain (a segment is its own neighbour at an open end).
fn chain_neighbours(segments: &[Segment]) -> (Vec<u32>, Vec<u32>) {
    let key = |p: Vector| (p.x.to_bits(), p.y.to_bits());
    let starts: HashMap<(u32, u32), u32> = segments
        .iter()
        .enumerate()
        .map(|(i, s)| (key(s.a), i as u32))
        .collect();
    let ends: HashMap<(u32, u32), u32> = segments
        .iter()
        .enumerate()
        .map(|(i, s)| (key(s.b), i as u32))
        .collect();
    let next = (0..segments.len())
        .map(|i| *starts.get(&key(segments[i].b)).unwrap_or(&(i as u32)))
        .collect();
    let prev = (0..segments.len())
        .map(|i| *ends.get(&key(segments[i].a)).unwrap_or(&(i as u32)))
        .collect();
    (next, prev)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::Camera;
    use crate::track::offset::Centerline;

    fn circle(r: f64, bump: f64) -> Track {
        let rows: Vec<[f64; 4]> = (0..200)
            .map(|i| {
                let th = std::f64::consts::TAU * i as f64 / 200.0;
                let rr = r + if i == 7 { bump } else { 0.0 };
                [rr * th.cos(), rr * th.sin(), 1.0, 1.0]
            })
            .collect();
        Centerline::from_rows(&rows, "c")
            .and_then(|c| c.into_track("c", "circle", true, Vec::new()))
            .expect("valid circle")
    }

    #[test]
    fn visibility_lists_are_shared_only_between_identical_inputs() {
        let cfg = CameraConfig::default();
        let track = circle(8.0, 0.0);
        let a = Camera::new(&track, cfg.clone()).unwrap();
        let b = Camera::new(&circle(8.0, 0.0), cfg.clone()).unwrap();
        assert!(
            Arc::ptr_eq(&a.vis, &b.vis),
            "same track and settings: one build"
        );
        let moved = Camera::new(&circle(8.0, 1e-3), cfg.clone()).unwrap();
        assert!(
            !Arc::ptr_eq(&a.vis, &moved.vis),
            "a vertex moved by 1 mm: its own lists"
        );
        let other = CameraConfig {
            visibility_rays: cfg.visibility_rays + 8,
            ..cfg.clone()
        };
        let c = Camera::new(&track, other).unwrap();
        assert!(
            !Arc::ptr_eq(&a.vis, &c.vis),
            "other visibility settings: their own lists"
        );
        // A shared camera draws what one with freshly built lists draws.
        let fresh = Camera {
            vis: Arc::new(build_visibility(&track, &a.segments, &a.grid, &cfg).unwrap()),
            ..a.clone()
        };
        let n = cfg.width_px * cfg.height_px * 3;
        let (mut x, mut y) = (vec![0u8; n], vec![0u8; n]);
        for k in 0..12 {
            let th = k as f32 * 0.5;
            let p = Vector::new(8.0 * th.cos(), 8.0 * th.sin());
            let yaw = th + std::f32::consts::FRAC_PI_2;
            b.render(p, yaw, &[], &mut x);
            fresh.render(p, yaw, &[], &mut y);
            assert_eq!(x, y, "pose {k}");
        }
    }
}
