//! Wall contours of an occupancy grid: marching squares on the occupied/free boundary,
//! then Douglas-Peucker simplification.

use crate::geometry::p64::{point_segment_distance, P64};
use std::collections::HashMap;

/// Closed contours around the occupied cells of a `width x height` grid (`occupied[row *
/// width + col]`, row 0 at the top), in pixel coordinates `(col, height - 1 - row)` (y up),
/// each oriented with free space on its left. Samples sit at pixel centers; the grid is
/// padded with free cells, so every contour closes. Diagonally touching occupied pixels
/// are treated as connected (a wall has no gap at a saddle).
pub fn marching_squares(occupied: &[bool], width: usize, height: usize) -> Vec<Vec<P64>> {
    let (w2, h2) = (width + 2, height + 2);
    // Sample (x, y) of the padded, y-up grid is pixel (x - 1, height - y).
    let s = |x: usize, y: usize| -> bool {
        x >= 1 && x <= width && y >= 1 && y <= height && occupied[(height - y) * width + (x - 1)]
    };
    let h_edge = |x: usize, y: usize| 2 * (y * w2 + x) as u64;
    let v_edge = |x: usize, y: usize| 2 * (y * w2 + x) as u64 + 1;
    let mut next: HashMap<u64, u64> = HashMap::new();
    let mut starts: Vec<u64> = Vec::new();
    for y in 0..h2 - 1 {
        for x in 0..w2 - 1 {
            // Corners and edges counter-clockwise: BL, BR, TR, TL; edge k joins corner k and k+1.
            let c = [s(x, y), s(x + 1, y), s(x + 1, y + 1), s(x, y + 1)];
            if c.iter().all(|&v| v == c[0]) {
                continue;
            }
            let e = [
                h_edge(x, y),
                v_edge(x + 1, y),
                h_edge(x, y + 1),
                v_edge(x, y),
            ];
            for k in 0..4 {
                if !c[k] && c[(k + 1) % 4] {
                    // A contour enters here (free -> occupied going CCW) and leaves at the
                    // nearest occupied -> free edge clockwise from it, keeping free on its left.
                    for back in 1..4 {
                        let m = (k + 4 - back) % 4;
                        if c[m] && !c[(m + 1) % 4] {
                            next.insert(e[k], e[m]);
                            starts.push(e[k]);
                            break;
                        }
                    }
                }
            }
        }
    }
    let point = |id: u64| -> P64 {
        let cell = (id / 2) as usize;
        let (x, y) = ((cell % w2) as f64, (cell / w2) as f64);
        // Padded sample (x, y) is at pixel coordinates (x - 1, y - 1).
        if id.is_multiple_of(2) {
            [x - 0.5, y - 1.0]
        } else {
            [x - 1.0, y - 0.5]
        }
    };
    let mut contours = Vec::new();
    for &start in &starts {
        let Some(mut cur) = next.remove(&start) else {
            continue;
        };
        let mut pts = vec![point(start)];
        while cur != start {
            pts.push(point(cur));
            match next.remove(&cur) {
                Some(n) => cur = n,
                None => break,
            }
        }
        contours.push(pts);
    }
    contours
}

/// Perimeter of the closed polyline `pts`.
pub fn closed_perimeter(pts: &[P64]) -> f64 {
    let n = pts.len();
    (0..n)
        .map(|i| {
            let (a, b) = (pts[i], pts[(i + 1) % n]);
            (b[0] - a[0]).hypot(b[1] - a[1])
        })
        .sum()
}

/// Douglas-Peucker keep-flags for the open polyline `pts` (ends kept) at tolerance `eps`.
fn douglas_peucker_open(pts: &[P64], eps: f64, keep: &mut [bool]) {
    let n = pts.len();
    keep[0] = true;
    keep[n - 1] = true;
    let mut stack = vec![(0usize, n - 1)];
    while let Some((lo, hi)) = stack.pop() {
        if hi <= lo + 1 {
            continue;
        }
        let (mut far, mut far_d) = (lo, -1.0);
        for (k, &p) in pts.iter().enumerate().take(hi).skip(lo + 1) {
            let d = point_segment_distance(p, pts[lo], pts[hi]);
            if d > far_d {
                far = k;
                far_d = d;
            }
        }
        if far_d > eps {
            keep[far] = true;
            stack.push((lo, far));
            stack.push((far, hi));
        }
    }
}

/// Douglas-Peucker simplification of the closed polyline `pts` at tolerance `eps`: split at
/// the first vertex and the vertex farthest from it, simplify both halves.
pub fn simplify_closed(pts: &[P64], eps: f64) -> Vec<P64> {
    let n = pts.len();
    if n <= 3 {
        return pts.to_vec();
    }
    let d0 = |p: &P64| (p[0] - pts[0][0]).hypot(p[1] - pts[0][1]);
    let far = (1..n)
        .max_by(|&a, &b| d0(&pts[a]).total_cmp(&d0(&pts[b])))
        .unwrap_or(n / 2);
    let mut ring: Vec<P64> = pts.to_vec();
    ring.push(pts[0]);
    let mut keep = vec![false; n + 1];
    douglas_peucker_open(&ring[..=far], eps, &mut keep[..=far]);
    douglas_peucker_open(&ring[far..], eps, &mut keep[far..]);
    (0..n).filter(|&k| keep[k]).map(|k| pts[k]).collect()
}
