//! Hostile and degenerate track inputs: loop removal against the plain O(n^2) algorithm.

use proptest::prelude::*;
use racesim::geometry::p64::{segment_crossing, P64};
use racesim::track::f1tenth::parse_centerline_csv;
use racesim::track::offset::{offset_curve, remove_loops, Centerline, Side};
use racesim::track::{list_shipped, Track};

mod common;

// ---------- the plain loop removal, as it was before the linear one ----------

fn arc_len(pts: &[P64]) -> f64 {
    pts.windows(2)
        .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
        .sum()
}

/// First crossing of two non-adjacent segments, scanning segment `i` in order and taking the
/// crossing nearest its start: `(i, j, point)`, `i < j`. Brute force over all pairs.
fn plain_first_self_crossing(pts: &[P64]) -> Option<(usize, usize, P64)> {
    let n = pts.len();
    if n < 4 {
        return None;
    }
    for i in 0..n {
        let (a, b) = (pts[i], pts[(i + 1) % n]);
        let (lo, hi) = (
            [a[0].min(b[0]), a[1].min(b[1])],
            [a[0].max(b[0]), a[1].max(b[1])],
        );
        let mut best: Option<(f64, usize, P64)> = None;
        for j in i + 2..n {
            if i == 0 && j == n - 1 {
                continue;
            }
            let (c, d) = (pts[j], pts[(j + 1) % n]);
            if c[0].max(d[0]) < lo[0]
                || c[0].min(d[0]) > hi[0]
                || c[1].max(d[1]) < lo[1]
                || c[1].min(d[1]) > hi[1]
            {
                continue;
            }
            if let Some((t, _)) = segment_crossing(a, b, c, d) {
                if best.is_none_or(|(bt, _, _)| t < bt) {
                    let x = [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
                    best = Some((t, j, x));
                }
            }
        }
        if let Some((_, j, x)) = best {
            return Some((i, j, x));
        }
    }
    None
}

/// The plain algorithm: rebuild the ring at every crossing, keep the longer piece.
fn plain_remove_loops(mut pts: Vec<P64>) -> Vec<P64> {
    pts.dedup();
    while pts.len() > 1 && pts[0] == pts[pts.len() - 1] {
        pts.pop();
    }
    while let Some((i, j, x)) = plain_first_self_crossing(&pts) {
        let n = pts.len();
        let mut a = vec![x];
        a.extend_from_slice(&pts[i + 1..=j]);
        a.push(x);
        let mut b = vec![x];
        b.extend_from_slice(&pts[j + 1..]);
        b.extend_from_slice(&pts[..=i]);
        b.push(x);
        let mut kept = if arc_len(&a) > arc_len(&b) { a } else { b };
        kept.pop();
        kept.dedup();
        while kept.len() > 1 && kept[0] == kept[kept.len() - 1] {
            kept.pop();
        }
        if kept.len() >= n {
            break;
        }
        pts = kept;
    }
    pts
}

fn centerline_of(track: &Track) -> Centerline {
    let rows: Vec<[f64; 4]> = (0..track.centerline.len())
        .map(|i| {
            let p = track.centerline[i];
            [
                p.x as f64,
                p.y as f64,
                track.width_right[i] as f64,
                track.width_left[i] as f64,
            ]
        })
        .collect();
    Centerline::from_rows(&rows, "test").unwrap()
}

fn assert_same_as_plain(raw: Vec<P64>, what: &str) {
    let plain = plain_remove_loops(raw.clone());
    let fast = remove_loops(raw);
    assert_eq!(
        fast, plain,
        "{what}: linear loop removal differs from the plain one"
    );
}

#[test]
fn loop_removal_matches_the_plain_algorithm_on_the_shipped_tracks() {
    for name in list_shipped() {
        let cl = centerline_of(&Track::shipped(name).unwrap());
        for side in [Side::Right, Side::Left] {
            let w = match side {
                Side::Right => &cl.width_right,
                Side::Left => &cl.width_left,
            };
            // The shipped widths, and widths so large that most corners fold.
            for scale in [1.0, 3.0, 8.0] {
                let widths: Vec<f64> = w.iter().map(|v| v * scale).collect();
                let raw = offset_curve(&cl.points, &widths, side);
                assert_same_as_plain(raw, &format!("{name} {side:?} x{scale}"));
            }
        }
    }
}

#[test]
fn loop_removal_matches_the_plain_algorithm_on_the_f1tenth_centerlines() {
    let Some(dir) = common::f1tenth_data_dir() else {
        return;
    };
    for name in ["Spielberg", "Catalunya"] {
        let path = dir.join(name).join(format!("{name}_centerline.csv"));
        let text = std::fs::read_to_string(&path).unwrap();
        let cl = parse_centerline_csv(&text, name).unwrap();
        for side in [Side::Right, Side::Left] {
            let w = match side {
                Side::Right => &cl.width_right,
                Side::Left => &cl.width_left,
            };
            for scale in [1.0, 4.0] {
                let widths: Vec<f64> = w.iter().map(|v| v * scale).collect();
                let raw = offset_curve(&cl.points, &widths, side);
                assert_same_as_plain(raw, &format!("{name} {side:?} x{scale}"));
            }
        }
    }
}

/// A circle of `n` points with radial jitter (deterministic), offset by `w`: most vertices
/// fold into small loops.
fn jittered_circle(n: usize, jitter: f64, seed: u64) -> Vec<P64> {
    let mut s = seed;
    (0..n)
        .map(|i| {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let u = (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
            let a = std::f64::consts::TAU * i as f64 / n as f64;
            let r = 20.0 + jitter * u;
            [r * a.cos(), r * a.sin()]
        })
        .collect()
}

#[test]
fn loop_removal_matches_the_plain_algorithm_on_noisy_rings() {
    for (seed, jitter) in [(1, 0.05), (2, 0.2), (3, 1.0)] {
        let pts = jittered_circle(600, jitter, seed);
        for side in [Side::Right, Side::Left] {
            let raw = offset_curve(&pts, &vec![1.5; pts.len()], side);
            let n = raw.len();
            let kept = remove_loops(raw.clone());
            assert!(kept.len() < n, "jitter {jitter}: no loop was cut");
            assert_same_as_plain(raw, &format!("jitter {jitter} {side:?}"));
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn loop_removal_matches_the_plain_algorithm_on_random_rings(
        pts in proptest::collection::vec((-5.0f64..5.0, -5.0f64..5.0), 3..40),
        grid in any::<bool>(),
    ) {
        // On a coarse lattice, points repeat and crossings fall on vertices (the dedup paths).
        let ring: Vec<P64> = pts
            .iter()
            .map(|p| if grid { [p.0.round(), p.1.round()] } else { [p.0, p.1] })
            .collect();
        prop_assert_eq!(remove_loops(ring.clone()), plain_remove_loops(ring));
    }
}
