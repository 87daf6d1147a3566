//! Runs: consecutive wall vertices swept together, each with a bounding circle.
//!
//! The walls are stored as vertex chains (a closed chain repeats its first vertex);
//! every candidate list of the LiDAR is a list of runs of consecutive segments, cut
//! into pieces short enough that one bounding circle culls them well.

use crate::geometry::Segment;
use parry2d::math::Vector;

/// A run of consecutive wall vertices `start..=end` (segments `start..end`)
/// with a bounding circle (center `cx, cy`, radius `r`, meters).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Run {
    pub(super) start: u32,
    pub(super) end: u32,
    pub(super) cx: f32,
    pub(super) cy: f32,
    pub(super) r: f32,
}

/// Longest piece a run is cut into: segments, and extent from its first vertex, meters.
pub(super) const PIECE_SEGMENTS: usize = 32;
const PIECE_EXTENT_M: f32 = 4.0;

/// Appends vertex range `start..=end` to `out`, cut into pieces of at most
/// [`PIECE_SEGMENTS`] segments and [`PIECE_EXTENT_M`], each with its bounding circle.
pub(super) fn push_pieces(start: usize, end: usize, vx: &[f32], vy: &[f32], out: &mut Vec<Run>) {
    let mut s = start;
    while s < end {
        let mut e = s + 1;
        let p0 = Vector::new(vx[s], vy[s]);
        while e < end
            && e - s < PIECE_SEGMENTS
            && (Vector::new(vx[e + 1], vy[e + 1]) - p0).length() <= PIECE_EXTENT_M
        {
            e += 1;
        }
        let (mut lo, mut hi) = (Vector::splat(f32::MAX), Vector::splat(f32::MIN));
        for v in s..=e {
            let p = Vector::new(vx[v], vy[v]);
            lo = lo.min(p);
            hi = hi.max(p);
        }
        let c = (lo + hi) * 0.5;
        let r = (s..=e)
            .map(|v| (Vector::new(vx[v], vy[v]) - c).length())
            .fold(0.0f32, f32::max);
        out.push(Run {
            start: s as u32,
            end: e as u32,
            cx: c.x,
            cy: c.y,
            r: r * (1.0 + 1e-5) + 1e-5,
        });
        s = e;
    }
}

/// Appends the runs of consecutive `true` segments of `mask` to `runs`, in pieces.
pub(super) fn push_runs(mask: &[bool], vx: &[f32], vy: &[f32], runs: &mut Vec<Run>) {
    let mut s = 0;
    while s < mask.len() {
        if mask[s] {
            let start = s;
            while s < mask.len() && mask[s] {
                s += 1;
            }
            push_pieces(start, s, vx, vy, runs);
        } else {
            s += 1;
        }
    }
}

/// Splits the segment list into chains of consecutive segments (`b` of one is
/// `a` of the next). Returns vertex coordinates, each chain's vertex range
/// `start..end`, and whether it is closed (last vertex equals the first).
#[allow(clippy::type_complexity)]
pub(super) fn chains_of(segs: &[Segment]) -> (Vec<f32>, Vec<f32>, Vec<(u32, u32)>, Vec<bool>) {
    let mut vx = Vec::with_capacity(segs.len() + 8);
    let mut vy = Vec::with_capacity(segs.len() + 8);
    let mut chains = Vec::new();
    let mut start = 0usize;
    for (i, s) in segs.iter().enumerate() {
        if i == 0 || segs[i - 1].b != s.a {
            if i > 0 {
                chains.push((start as u32, vx.len() as u32));
            }
            start = vx.len();
            vx.push(s.a.x);
            vy.push(s.a.y);
        }
        vx.push(s.b.x);
        vy.push(s.b.y);
    }
    if !segs.is_empty() {
        chains.push((start as u32, vx.len() as u32));
    }
    let closed = chains
        .iter()
        .map(|&(s, e)| {
            let (s, e) = (s as usize, e as usize - 1);
            e > s + 1 && vx[s] == vx[e] && vy[s] == vy[e]
        })
        .collect();
    (vx, vy, chains, closed)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn push_runs_groups_consecutive_segments() {
        let mut runs = Vec::new();
        let vx: Vec<f32> = (0..8).map(|i| i as f32 * 0.1).collect();
        let vy = vec![0.0; 8];
        push_runs(
            &[true, true, false, true, false, false, true],
            &vx,
            &vy,
            &mut runs,
        );
        let ranges: Vec<(u32, u32)> = runs.iter().map(|r| (r.start, r.end)).collect();
        assert_eq!(ranges, vec![(0, 2), (3, 4), (6, 7)]);
        // Bounding circle of vertices 0.0..=0.2 on the x axis.
        assert!((runs[0].cx - 0.1).abs() < 1e-6 && (runs[0].r - 0.1).abs() < 1e-4);
    }
}
