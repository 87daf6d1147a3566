//! Test tracks built from analytic shapes or read from the F1TENTH data, with walls placed
//! by the tests' own offsetting (independent of the track module's).
#![allow(dead_code)]

use racesim::track::{Track, Wall};
use racesim::{TrackError, Vector};
use std::f64::consts::{PI, TAU};
use std::path::PathBuf;

pub mod walls;

/// A circular track: centerline radius `r` m driven counter-clockwise, `half_width` m each side.
pub fn ring(r: f32, half_width: f32, n: usize) -> Track {
    let pts = |rad: f32| -> Vec<Vector> {
        (0..n)
            .map(|i| {
                let a = std::f32::consts::TAU * i as f32 / n as f32;
                Vector::new(rad * a.cos(), rad * a.sin())
            })
            .collect()
    };
    let center = pts(r);
    let outer = pts(r + half_width); // right of the driving direction, CCW: track on its left
    let mut inner = pts(r - half_width); // left of the driving direction, reversed
    inner.reverse();
    Track::from_parts(
        "ring",
        "test ring",
        center,
        vec![half_width; n],
        vec![half_width; n],
        vec![
            Wall {
                points: outer,
                closed: true,
            },
            Wall {
                points: inner,
                closed: true,
            },
        ],
    )
    .expect("valid ring")
}

/// Closed track from centerline rows `[x, y, w_right, w_left]` (meters), walls by plain
/// offsetting along each vertex's normal (f64, no loop removal: a corner tighter than its
/// width folds the wall): the right wall keeps the centerline order, the left wall is
/// reversed, so the drivable area is on each wall's left.
pub fn offset_track(name: &str, rows: &[[f64; 4]]) -> Result<Track, TrackError> {
    let n = rows.len();
    let mut right = Vec::with_capacity(n);
    let mut left = Vec::with_capacity(n);
    for i in 0..n {
        let (p, q, c) = (rows[(i + n - 1) % n], rows[(i + 1) % n], rows[i]);
        let (tx, ty) = (q[0] - p[0], q[1] - p[1]);
        let l = (tx * tx + ty * ty).sqrt();
        let (nx, ny) = (-ty / l, tx / l); // left normal
        right.push(Vector::new(
            (c[0] - c[2] * nx) as f32,
            (c[1] - c[2] * ny) as f32,
        ));
        left.push(Vector::new(
            (c[0] + c[3] * nx) as f32,
            (c[1] + c[3] * ny) as f32,
        ));
    }
    left.reverse();
    Track::from_parts(
        name,
        "offset test track",
        rows.iter()
            .map(|r| Vector::new(r[0] as f32, r[1] as f32))
            .collect(),
        rows.iter().map(|r| r[2] as f32).collect(),
        rows.iter().map(|r| r[3] as f32).collect(),
        vec![
            Wall {
                points: right,
                closed: true,
            },
            Wall {
                points: left,
                closed: true,
            },
        ],
    )
}

/// [`offset_track`] of the centerline `center` with `w` meters to each side.
pub fn constant_width_track(name: &str, center: &[[f64; 2]], w: f64) -> Track {
    let rows: Vec<[f64; 4]> = center.iter().map(|c| [c[0], c[1], w, w]).collect();
    offset_track(name, &rows).expect("valid test track")
}

/// Wavy circuit r(theta) = 20 + 3 sin(3 theta), `n` points, 2 m wide.
pub fn wavy_track(n: usize) -> Track {
    let c: Vec<[f64; 2]> = (0..n)
        .map(|i| {
            let th = TAU * i as f64 / n as f64;
            let r = 20.0 + 3.0 * (3.0 * th).sin();
            [r * th.cos(), r * th.sin()]
        })
        .collect();
    constant_width_track("wavy", &c, 1.0)
}

/// A closed wavy loop of 240 points without any mirror symmetry, `half_w` to each side.
pub fn lopsided_track(half_w: f64) -> Track {
    let c: Vec<[f64; 2]> = (0..240)
        .map(|i| {
            let th = TAU * i as f64 / 240.0;
            let r = 12.0 + 2.0 * (3.0 * th).sin() + 1.0 * (5.0 * th + 0.7).cos();
            [1.3 * r * th.cos() + 3.0, r * th.sin() - 2.0]
        })
        .collect();
    constant_width_track("lopsided", &c, half_w)
}

/// Hairpin-ish circuit: two 25 m straights joined by tight 2.2 m-radius turns,
/// with a dent in one straight (concave wall sections).
pub fn hairpin_track() -> Track {
    let mut c = Vec::new();
    let (len, r) = (25.0, 2.2);
    let ds = 0.15;
    let ns = (len / ds) as usize;
    for i in 0..ns {
        let x = len * i as f64 / ns as f64;
        let dent = 1.2 * (-((x - 12.5) / 2.5f64).powi(2)).exp();
        c.push([x, -r + dent]);
    }
    let na = (PI * r / ds) as usize;
    for i in 0..na {
        let a = -PI / 2.0 + PI * i as f64 / na as f64;
        c.push([len + r * a.cos(), r * a.sin()]);
    }
    for i in 0..ns {
        c.push([len - len * i as f64 / ns as f64, r]);
    }
    for i in 0..na {
        let a = PI / 2.0 + PI * i as f64 / na as f64;
        c.push([r * a.cos(), r * a.sin()]);
    }
    constant_width_track("hairpin", &c, 1.0)
}

/// Squared-off box track: outer rectangle (counter-clockwise) and inner
/// rectangle (clockwise), walls meeting at right-angle vertices, edges cut
/// into `piece_m` segments (collinear vertices along the straights).
pub fn box_track(piece_m: f32) -> Track {
    fn rect(x0: f32, y0: f32, x1: f32, y1: f32, piece: f32, ccw: bool) -> Vec<Vector> {
        let corners = [
            Vector::new(x0, y0),
            Vector::new(x1, y0),
            Vector::new(x1, y1),
            Vector::new(x0, y1),
        ];
        let mut pts = Vec::new();
        for k in 0..4 {
            let (a, b) = (corners[k], corners[(k + 1) % 4]);
            let m = ((b - a).length() / piece).round().max(1.0) as usize;
            for i in 0..m {
                pts.push(a + (b - a) * (i as f32 / m as f32));
            }
        }
        if !ccw {
            pts.reverse();
        }
        pts
    }
    let center = rect(1.0, 1.0, 19.0, 11.0, 0.5, true);
    let n = center.len();
    Track::from_parts(
        "box",
        "squared-off test track",
        center,
        vec![1.0; n],
        vec![1.0; n],
        vec![
            Wall {
                points: rect(0.0, 0.0, 20.0, 12.0, piece_m, true),
                closed: true,
            },
            Wall {
                points: rect(2.0, 2.0, 18.0, 10.0, piece_m, false),
                closed: true,
            },
        ],
    )
    .expect("valid box track")
}

/// Square ring: outer walls on `|x|, |y| = outer`, inner on `|x|, |y| = inner`,
/// counter-clockwise driving; outer wall counter-clockwise, inner clockwise (drivable on the left).
pub fn square_ring(outer: f32, inner: f32) -> Track {
    let mid = 0.5 * (outer + inner);
    let half_w = 0.5 * (outer - inner);
    let centerline = vec![
        Vector::new(mid, -mid),
        Vector::new(mid, mid),
        Vector::new(-mid, mid),
        Vector::new(-mid, -mid),
    ];
    let sq = |r: f32| {
        vec![
            Vector::new(r, -r),
            Vector::new(r, r),
            Vector::new(-r, r),
            Vector::new(-r, -r),
        ]
    };
    let outer_w = Wall {
        points: sq(outer),
        closed: true,
    };
    let mut inner_pts = sq(inner);
    inner_pts.reverse();
    let inner_w = Wall {
        points: inner_pts,
        closed: true,
    };
    Track::from_parts(
        "square",
        "square ring",
        centerline,
        vec![half_w; 4],
        vec![half_w; 4],
        vec![outer_w, inner_w],
    )
    .unwrap()
}

/// The same track mirrored about the x axis (y -> -y), walls re-reversed so the
/// drivable area stays on their left.
pub fn mirror_track(t: &Track) -> Track {
    let m = |p: &Vector| Vector::new(p.x, -p.y);
    let walls = t
        .walls
        .iter()
        .map(|w| {
            let mut points: Vec<Vector> = w.points.iter().map(m).collect();
            points.reverse();
            Wall {
                points,
                closed: w.closed,
            }
        })
        .collect();
    Track::from_parts(
        "mirrored",
        "mirrored",
        t.centerline.iter().map(m).collect(),
        t.width_left.clone(),
        t.width_right.clone(),
        walls,
    )
    .unwrap()
}

/// Every shipped track.
pub fn shipped_tracks() -> Vec<Track> {
    racesim::track::list_shipped()
        .iter()
        .map(|n| Track::load(n).expect("shipped track loads"))
        .collect()
}

/// The F1TENTH racetracks folder (`RACESIM_F1TENTH_DATA`, else `shared/data/f1tenth_racetracks`
/// beside the repository), when present; a note on stderr when not (the tests skip).
pub fn f1tenth_data_dir() -> Option<PathBuf> {
    let dir = std::env::var("RACESIM_F1TENTH_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|_| {
            PathBuf::from(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../../../shared/data/f1tenth_racetracks"
            ))
        });
    if dir.join("Spielberg").is_dir() {
        Some(dir)
    } else {
        eprintln!(
            "note: F1TENTH racetracks not found at {} (set RACESIM_F1TENTH_DATA); skipping",
            dir.display()
        );
        None
    }
}

/// A real F1TENTH centerline (`x, y, w_right, w_left` CSV) with walls by [`offset_track`]
/// (they may self-cross at tight corners); `None` when the data is absent.
pub fn f1tenth_track(name: &str) -> Option<Track> {
    let dir = f1tenth_data_dir()?;
    let text =
        std::fs::read_to_string(dir.join(name).join(format!("{name}_centerline.csv"))).ok()?;
    let rows: Vec<[f64; 4]> = text
        .lines()
        .filter(|l| !l.trim_start().starts_with('#') && !l.trim().is_empty())
        .filter_map(|l| {
            let v: Vec<f64> = l.split(',').filter_map(|x| x.trim().parse().ok()).collect();
            (v.len() == 4).then(|| [v[0], v[1], v[2], v[3]])
        })
        .collect();
    offset_track(name, &rows).ok()
}
