//! Hostile and degenerate track inputs: loop removal against the plain O(n^2) algorithm,
//! circuits that cannot be driven, magnitudes at every track entry point, text encodings,
//! and parsers and projections fed extreme floats.

use proptest::prelude::*;
use racesim::geometry::p64::{segment_crossing, P64};
use racesim::progress::ProgressTracker;
use racesim::track::checks::{check_point, MAX_COORDINATE_M, MIN_LENGTH_M, MIN_TRACK_WIDTH_M};
use racesim::track::f1tenth::{load_map, parse_centerline_csv, parse_map_yaml};
use racesim::track::format::parse_toml;
use racesim::track::offset::{offset_curve, remove_loops, Centerline, Side};
use racesim::track::{list_shipped, Track};
use racesim::{TrackError, Vector};
use std::path::{Path, PathBuf};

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

fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("racesim-inputs-{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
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

#[test]
fn loop_removal_breaks_an_exact_tie_as_the_plain_algorithm_does() {
    // A bowtie whose two lobes have the same perimeter in exact arithmetic (hand-computed:
    // sqrt(3.25) + 4 + sqrt(11.25) m each): the crossing at (-1.5, 1) splits it into mirror
    // pieces, and which one is "longer" is decided by the rounding of the plain algorithm's
    // sums (in its order), which the linear one reproduces.
    let ring = vec![[-3.0, 0.0], [0.0, 2.0], [0.0, -2.0], [-3.0, 4.0]];
    let kept = remove_loops(ring.clone());
    assert!(
        kept == vec![[-1.5, 1.0], [0.0, 2.0], [0.0, -2.0]]
            || kept == vec![[-1.5, 1.0], [-3.0, 4.0], [-3.0, 0.0]],
        "{kept:?}"
    );
    assert_eq!(kept, plain_remove_loops(ring));
}

#[test]
fn loop_removal_finds_crossings_of_segments_made_from_near_parallel_cuts() {
    // Collinear runs (on a lattice) make near-parallel pairs whose rounding puts a crossing
    // point off one segment; the cut segment is then filed anew (proptest found this).
    let ring: Vec<P64> = [
        (3.0, 3.0),
        (-1.0, 0.0),
        (-4.0, 4.0),
        (1.0, 0.0),
        (1.0, 1.0),
        (0.0, -1.0),
        (2.0, 0.0),
        (-4.0, 1.0),
        (0.0, 0.0),
        (-2.0, -5.0),
        (0.0, -1.0),
        (0.0, 0.0),
        (0.0, 3.0),
    ]
    .iter()
    .map(|p| [p.0, p.1])
    .collect();
    let plain = plain_remove_loops(ring.clone());
    assert_eq!(plain.len(), 4);
    assert_eq!(remove_loops(ring), plain);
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

// ---------- what cannot be a circuit ----------

fn err_of(r: Result<Track, TrackError>) -> TrackError {
    match r {
        Ok(t) => panic!("track {:?} loaded", t.name),
        Err(e) => e,
    }
}

fn assert_refused(r: Result<Track, TrackError>, needles: &[&str]) -> TrackError {
    let e = err_of(r);
    let msg = e.to_string();
    for n in needles {
        assert!(msg.contains(n), "{msg:?} lacks {n:?}");
    }
    e
}

fn rows_toml(rows: &[[f64; 4]]) -> String {
    let body: Vec<String> = rows
        .iter()
        .map(|r| format!("[{:?}, {:?}, {:?}, {:?}]", r[0], r[1], r[2], r[3]))
        .collect();
    format!("centerline = [{}]\n", body.join(", "))
}

fn circle_rows(r: f64, n: usize, w: f64) -> Vec<[f64; 4]> {
    (0..n)
        .map(|i| {
            let a = std::f64::consts::TAU * i as f64 / n as f64;
            [r * a.cos(), r * a.sin(), w, w]
        })
        .collect()
}

#[test]
fn a_track_too_short_or_too_narrow_is_refused_naming_the_bound() {
    // A circle of radius 0.1 m is 0.63 m long (hand-computed 2 pi r, less for the polygon).
    let short = parse_toml(&rows_toml(&circle_rows(0.1, 16, 0.05)), "short");
    assert_refused(short, &["m long", &MIN_LENGTH_M.to_string()]);
    // The training track scaled down by 1000: 1 mm wide each side.
    let training = Track::shipped("training").unwrap();
    let rows: Vec<[f64; 4]> = (0..training.centerline.len())
        .map(|i| {
            let p = training.centerline[i];
            [
                p.x as f64 * 1e-3,
                p.y as f64 * 1e-3,
                training.width_right[i] as f64 * 1e-3,
                training.width_left[i] as f64 * 1e-3,
            ]
        })
        .collect();
    let tiny = parse_toml(&rows_toml(&rows), "tiny");
    assert_refused(tiny, &["wide", &MIN_TRACK_WIDTH_M.to_string()]);
    // Scaled to nothing: every point at the origin.
    let zero: Vec<[f64; 4]> = rows.iter().map(|r| [0.0, 0.0, r[2], r[3]]).collect();
    assert_refused(parse_toml(&rows_toml(&zero), "zero"), &["3"]);
}

#[test]
fn a_centerline_that_crosses_itself_is_refused_with_offset_walls() {
    // A figure eight (lemniscate of Gerono, x = sin 2t, y = sin t scaled): it crosses at the origin.
    let rows: Vec<[f64; 4]> = (0..200)
        .map(|i| {
            let t = std::f64::consts::TAU * i as f64 / 200.0;
            [20.0 * t.sin(), 10.0 * (2.0 * t).sin(), 0.5, 0.5]
        })
        .collect();
    let e = assert_refused(parse_toml(&rows_toml(&rows), "eight"), &["crosses itself"]);
    assert!(e.to_string().contains("0.000, 0.000)"), "{e}");
    // The same centerline with explicit walls (here its two offsets, crossing where it does)
    // is the user's business; walls far from it are not (walls_far_from_the_centerline_...).
    let points: Vec<P64> = rows.iter().map(|r| [r[0], r[1]]).collect();
    let mut walls = String::new();
    for side in [Side::Right, Side::Left] {
        let pts: Vec<String> = offset_curve(&points, &[0.5; 200], side)
            .iter()
            .map(|p| format!("[{}, {}]", p[0], p[1]))
            .collect();
        walls += &format!("[[wall]]\npoints = [{}]\nclosed = true\n", pts.join(", "));
    }
    let explicit = format!("walls = \"explicit\"\n{}{walls}", rows_toml(&rows));
    parse_toml(&explicit, "eight").unwrap();
}

#[test]
fn parts_closer_than_their_widths_are_refused() {
    // A long thin loop: two straights 1 m apart, each 0.8 m wide each side, so the walls of
    // one straight cross those of the other.
    let mut rows = Vec::new();
    for k in 0..40 {
        rows.push([k as f64, 0.0, 0.8, 0.8]);
    }
    rows.push([39.5, 0.5, 0.8, 0.8]);
    for k in (0..40).rev() {
        rows.push([k as f64, 1.0, 0.8, 0.8]);
    }
    rows.push([-0.5, 0.5, 0.8, 0.8]);
    let e = err_of(parse_toml(&rows_toml(&rows), "thin"));
    let msg = e.to_string();
    assert!(msg.contains("overlap"), "{msg}");
    // 0.3 m each side fits (the straights are 1 m apart).
    let narrow: Vec<[f64; 4]> = rows.iter().map(|r| [r[0], r[1], 0.3, 0.3]).collect();
    parse_toml(&rows_toml(&narrow), "thin").unwrap();
}

// ---------- maps ----------

const MAP_YAML: &str = "image: m.pgm\nresolution: 0.1\norigin: [-2.0, -3.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n";

/// A 40 x 30 map: a 2-pixel occupied frame and an occupied block at cols 12..=27, rows
/// 10..=19; `fill` sets every pixel instead.
fn map_pixels(fill: Option<u8>) -> (usize, usize, Vec<u8>) {
    let (w, h) = (40usize, 30usize);
    let mut px = vec![254u8; w * h];
    for r in 0..h {
        for c in 0..w {
            let frame = r < 2 || r >= h - 2 || c < 2 || c >= w - 2;
            let block = (10..=19).contains(&r) && (12..=27).contains(&c);
            if frame || block {
                px[r * w + c] = 0;
            }
        }
    }
    if let Some(v) = fill {
        px.fill(v);
    }
    (w, h, px)
}

/// Writes the map (PGM), its YAML with `yaml` and a rectangular centerline around the block
/// shifted by `(dx, dy)` meters; returns the YAML path.
fn write_map(dir: &Path, px: &(usize, usize, Vec<u8>), yaml: &str, dx: f64, dy: f64) -> PathBuf {
    let (w, h, px) = px;
    let mut pgm = format!("P5\n{w} {h}\n255\n").into_bytes();
    pgm.extend_from_slice(px);
    std::fs::write(dir.join("m.pgm"), pgm).unwrap();
    let path = dir.join("box_map.yaml");
    std::fs::write(&path, yaml).unwrap();
    // World x = -2 + col * 0.1, y = -3 + (29 - row) * 0.1: the free ring between the frame
    // and the block holds the rectangle through cols 7 and 32, rows 5 and 24.
    let (x0, x1, y0, y1) = (-1.3 + dx, 1.2 + dx, -2.5 + dy, -0.6 + dy);
    let mut rows = String::from("# x_m, y_m, w_tr_right_m, w_tr_left_m\n");
    for (a, b) in [
        ((x0, y0), (x1, y0)),
        ((x1, y0), (x1, y1)),
        ((x1, y1), (x0, y1)),
        ((x0, y1), (x0, y0)),
    ] {
        for k in 0..10 {
            let t = k as f64 / 10.0;
            rows += &format!(
                "{}, {}, 0.2, 0.2\n",
                a.0 + t * (b.0 - a.0),
                a.1 + t * (b.1 - a.1)
            );
        }
    }
    std::fs::write(dir.join("box_centerline.csv"), rows).unwrap();
    path
}

#[test]
fn the_synthetic_map_loads_with_its_centerline_in_free_space() {
    let dir = temp_dir("ok");
    load_map(&write_map(&dir, &map_pixels(None), MAP_YAML, 0.0, 0.0)).unwrap();
}

#[test]
fn an_all_occupied_map_is_refused() {
    let dir = temp_dir("rock");
    let e = err_of(load_map(&write_map(
        &dir,
        &map_pixels(Some(0)),
        MAP_YAML,
        0.0,
        0.0,
    )));
    assert!(matches!(e, TrackError::Geometry(_)));
    assert!(e.to_string().contains("every pixel is occupied"), "{e}");
}

#[test]
fn a_centerline_outside_its_map_or_through_its_walls_is_refused() {
    let dir = temp_dir("outside");
    // 100 m away: outside the 4 m x 3 m image.
    let e = err_of(load_map(&write_map(
        &dir,
        &map_pixels(None),
        MAP_YAML,
        100.0,
        0.0,
    )));
    assert!(e.to_string().contains("outside the map image"), "{e}");
    // Shifted 0.5 m up: the bottom straight (y = -2.0) runs through the block (rows 10..=19
    // are y = -2.0..=-1.1).
    let e = err_of(load_map(&write_map(
        &dir,
        &map_pixels(None),
        MAP_YAML,
        0.0,
        0.5,
    )));
    assert!(e.to_string().contains("occupied pixel"), "{e}");
}

#[test]
fn map_magnitudes_are_bounded() {
    let dir = temp_dir("mag");
    let px = map_pixels(None);
    for (from, to, needle) in [
        ("resolution: 0.1", "resolution: 1e30", "resolution"),
        ("resolution: 0.1", "resolution: 0", "resolution"),
        ("resolution: 0.1", "resolution: 1e-30", "resolution"),
        ("[-2.0, -3.0, 0.0]", "[1e30, -3.0, 0.0]", "origin"),
        ("[-2.0, -3.0, 0.0]", "[-2.0, -3.0, 1e30]", "yaw"),
        // In range by itself, but the image then reaches past the bound.
        ("[-2.0, -3.0, 0.0]", "[99999.0, -3.0, 0.0]", "reaches"),
    ] {
        let yaml = MAP_YAML.replace(from, to);
        assert!(yaml.contains(to));
        let e = err_of(load_map(&write_map(&dir, &px, &yaml, 0.0, 0.0)));
        assert!(e.to_string().contains(needle), "{to}: {e}");
        if needle != "reaches" {
            assert!(parse_map_yaml(&yaml, "m").is_err());
        }
    }
}

// ---------- magnitudes ----------

#[test]
fn coordinates_beyond_the_bound_are_refused_naming_the_value() {
    let mut rows = circle_rows(10.0, 40, 1.0);
    rows[3][0] = 1e30;
    let e = assert_refused(parse_toml(&rows_toml(&rows), "huge"), &["row 3", "1e30"]);
    assert!(matches!(e, TrackError::Parse { .. }));
    let csv: String = rows
        .iter()
        .map(|r| format!("{:?},{:?},{:?},{:?}\n", r[0], r[1], r[2], r[3]))
        .collect();
    assert!(parse_centerline_csv(&csv, "c").is_err());
    // Just inside the bound loads, just outside does not.
    let mut edge = circle_rows(10.0, 40, 1.0);
    for r in &mut edge {
        r[0] += MAX_COORDINATE_M - 20.0;
    }
    parse_toml(&rows_toml(&edge), "edge").unwrap();
    for r in &mut edge {
        r[0] += 30.0;
    }
    assert_refused(parse_toml(&rows_toml(&edge), "edge"), &["coordinates"]);
    // Widths that push a wall past the bound.
    let mut wide = circle_rows(10.0, 40, 1.0);
    wide[0][3] = 1e30;
    assert_refused(parse_toml(&rows_toml(&wide), "wide"), &["widths", "1e30"]);
    // An explicit wall far out.
    let text = format!(
        "{}[[wall]]\npoints = [[0, 0], [1e30, 0]]\n",
        rows_toml(&circle_rows(10.0, 40, 1.0))
    );
    assert_refused(parse_toml(&text, "w"), &["wall 0", "1e30"]);
    // from_parts checks the same bound.
    let t = Track::shipped("training").unwrap();
    let mut cl = t.centerline.clone();
    cl[0] = Vector::new(3e5, 0.0);
    let e = err_of(Track::from_parts(
        "p",
        "",
        cl,
        t.width_right.clone(),
        t.width_left.clone(),
        t.walls.clone(),
    ));
    assert!(matches!(e, TrackError::OutOfRange(_)), "{e}");
    assert!(e.to_string().contains("300000"), "{e}");
}

#[test]
fn check_point_names_the_value_and_the_bound() {
    check_point(MAX_COORDINATE_M, -MAX_COORDINATE_M, "p").unwrap();
    for (x, y) in [
        (1e20, 0.0),
        (0.0, f64::NAN),
        (f64::INFINITY, 0.0),
        (-1.0000001e5, 0.0),
    ] {
        let e = check_point(x, y, "position of car 0").unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("position of car 0"), "{msg}");
        assert!(msg.contains(&format!("{x:?}")), "{msg}");
        assert!(msg.contains("100000"), "{msg}");
    }
}

#[test]
fn a_huge_track_gets_a_coarser_collision_grid_instead_of_gigabytes() {
    // A 150 km x 150 km square ring with long diagonal-free walls, and a diagonal obstacle
    // across it: at 1 m cells the grid would hold 2.25e10 cells.
    let half = 0.75 * MAX_COORDINATE_M;
    let (x0, x1) = (-half, half);
    let text = format!(
        "centerline = [[{x0:?}, {x0:?}, 10, 10], [{x1:?}, {x0:?}, 10, 10], [{x1:?}, {x1:?}, 10, 10], [{x0:?}, {x1:?}, 10, 10]]\n\
         [[wall]]\npoints = [[{x0:?}, {x0:?}], [{x1:?}, {x1:?}]]\n"
    );
    let t = parse_toml(&text, "huge").unwrap();
    let g = t.grid();
    assert!(
        g.nx * g.ny <= racesim::track::checks::MAX_GRID_CELLS,
        "{} x {}",
        g.nx,
        g.ny
    );
    assert!(g.indices.len() <= racesim::track::checks::MAX_GRID_ENTRIES);
    // The grid still finds the walls: every segment is listed in the cell of its midpoint.
    for (k, s) in t.segments().iter().enumerate() {
        let c = g.cell_of((s.a + s.b) * 0.5).unwrap();
        assert!(g.cell(c).contains(&(k as u32)));
    }
}

// ---------- encodings ----------

#[test]
fn a_file_that_is_not_utf8_is_an_encoding_error_with_its_position() {
    let dir = temp_dir("utf8");
    let mut bytes = b"name = \"x\"\n# caf".to_vec();
    bytes.push(0xe9); // Latin-1 e-acute
    bytes.extend_from_slice(b"\ncenterline = []\n");
    for ext in ["toml", "csv", "yaml"] {
        let p = dir.join(format!("latin1.{ext}"));
        std::fs::write(&p, &bytes).unwrap();
        match Track::load(p.to_str().unwrap()) {
            Err(TrackError::Encoding {
                byte, line, column, ..
            }) => assert_eq!((byte, line, column), (0xe9, 2, 6), "{ext}"),
            other => panic!("{ext}: {other:?}"),
        }
    }
    // A map whose centerline CSV is not UTF-8.
    let yaml = write_map(&dir, &map_pixels(None), MAP_YAML, 0.0, 0.0);
    std::fs::write(dir.join("box_centerline.csv"), &bytes).unwrap();
    let e = err_of(load_map(&yaml));
    assert!(matches!(e, TrackError::Encoding { .. }), "{e}");
    assert!(e.to_string().contains("box_centerline.csv"), "{e}");
    // A missing file stays an I/O error.
    assert!(matches!(
        Track::load(dir.join("missing.toml").to_str().unwrap()),
        Err(TrackError::Io { .. })
    ));
}

// ---------- extreme floats never panic ----------

fn extreme_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        Just(f64::MAX),
        Just(f64::MIN_POSITIVE),
        Just(-0.0),
        Just(1e30),
        Just(-1e20),
        Just(MAX_COORDINATE_M),
        Just(1e-300),
        -1e6f64..1e6,
        any::<f64>(),
    ]
}

fn extreme_f32() -> impl Strategy<Value = f32> {
    prop_oneof![
        Just(f32::NAN),
        Just(f32::INFINITY),
        Just(f32::MAX),
        Just(-f32::MAX),
        Just(1e20),
        Just(f32::MIN_POSITIVE),
        -1e3f32..1e3,
        any::<f32>(),
    ]
}

/// A float as a TOML value (TOML spells non-finite values nan, inf, -inf).
fn toml_float(v: f64) -> String {
    if v.is_nan() {
        "nan".into()
    } else if v.is_infinite() {
        if v > 0.0 { "inf" } else { "-inf" }.into()
    } else {
        format!("{v:?}")
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(96))]

    #[test]
    fn parsers_given_extreme_floats_return_ok_or_an_error(
        base in proptest::collection::vec((-20.0f64..20.0, -20.0f64..20.0, 0.05f64..2.0, 0.05f64..2.0), 3..30),
        hits in proptest::collection::vec((0usize..30, 0usize..4, extreme_f64()), 1..4),
    ) {
        let mut rows: Vec<[f64; 4]> = base.iter().map(|r| [r.0, r.1, r.2, r.3]).collect();
        for &(i, k, v) in &hits {
            let i = i % rows.len();
            rows[i][k] = v;
        }
        let body: Vec<String> = rows
            .iter()
            .map(|r| format!("[{}]", r.iter().map(|&v| toml_float(v)).collect::<Vec<_>>().join(", ")))
            .collect();
        let toml = format!("centerline = [{}]\n", body.join(", "));
        if let Ok(t) = parse_toml(&toml, "p") {
            prop_assert!(t.length_m() >= MIN_LENGTH_M);
            prop_assert!(t.centerline.iter().all(|p| p.x.abs() as f64 <= MAX_COORDINATE_M && p.y.abs() as f64 <= MAX_COORDINATE_M));
        }
        let csv: String = rows.iter().map(|r| format!("{},{},{},{}\n", r[0], r[1], r[2], r[3])).collect();
        if let Ok(cl) = parse_centerline_csv(&csv, "p") {
            let _ = cl.into_track("p", "", true, vec![]);
        }
        let walls = format!(
            "{toml}walls = \"explicit\"\n[[wall]]\npoints = [[{}, {}], [{}, {}]]\n",
            toml_float(hits[0].2), toml_float(rows[0][1]), toml_float(rows[1][0]), toml_float(hits[hits.len() - 1].2)
        );
        let _ = parse_toml(&walls, "p");
    }

    #[test]
    fn map_yaml_and_image_given_extreme_floats_return_ok_or_an_error(
        res in extreme_f64(), ox in extreme_f64(), oy in extreme_f64(), yaw in extreme_f64(),
        case in 0u64..1_000_000,
    ) {
        let dir = temp_dir(&format!("prop{case}"));
        let yaml = format!(
            "image: m.pgm\nresolution: {res:?}\norigin: [{ox:?}, {oy:?}, {yaw:?}]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"
        );
        let _ = parse_map_yaml(&yaml, "p");
        let path = write_map(&dir, &map_pixels(None), &yaml, 0.0, 0.0);
        if let Ok(t) = load_map(&path) {
            prop_assert!(t.segments().iter().all(|s| s.a.is_finite() && s.b.is_finite()));
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn projections_and_poses_given_extreme_floats_never_panic(
        x in extreme_f32(), y in extreme_f32(), s in extreme_f64(), hint in any::<usize>(),
        window in 0usize..100, hx in extreme_f32(), hy in extreme_f32(), t in extreme_f64(),
    ) {
        let track = Track::shipped("oval_chicane").unwrap();
        let n = track.centerline.len();
        let p = Vector::new(x, y);
        let pr = track.project(p);
        prop_assert!(pr.segment < n);
        let pn = track.project_near(p, hint, window);
        prop_assert!(pn.segment < n);
        let (q, yaw) = track.pose_at(s);
        let (wr, wl) = track.widths_at(s);
        if s.is_finite() {
            prop_assert!(q.is_finite() && yaw.is_finite() && wr > 0.0 && wl > 0.0);
        }
        let mut tracker = ProgressTracker::new(&track, p);
        tracker.update(&track, Vector::new(hx, hy), Vector::new(1.0, 0.0), t);
        let _ = (tracker.track_fraction(&track), tracker.progress_laps(&track));
        if x.is_finite() && y.is_finite() && (x.abs() as f64) <= MAX_COORDINATE_M && (y.abs() as f64) <= MAX_COORDINATE_M {
            prop_assert!(pr.s_m >= 0.0 && pr.s_m < track.length_m(), "s {} for ({x}, {y})", pr.s_m);
        }
    }
}

#[test]
fn projection_of_a_far_point_matches_brute_force_in_f64() {
    // Within the bound the projection is exact: compare with an f64 scan of every segment.
    let track = Track::shipped("technical").unwrap();
    let n = track.centerline.len();
    for &(x, y) in &[(1e5f32, -1e5f32), (-3e4, 2e4), (5.0, 5.0), (0.0, 1e5)] {
        let p = [x as f64, y as f64];
        let mut best = (f64::INFINITY, 0usize);
        for i in 0..n {
            let (a, b) = (track.centerline[i], track.centerline[(i + 1) % n]);
            let (a, b) = ([a.x as f64, a.y as f64], [b.x as f64, b.y as f64]);
            let e = [b[0] - a[0], b[1] - a[1]];
            let t = (((p[0] - a[0]) * e[0] + (p[1] - a[1]) * e[1]) / (e[0] * e[0] + e[1] * e[1]))
                .clamp(0.0, 1.0);
            let d = (p[0] - a[0] - t * e[0]).hypot(p[1] - a[1] - t * e[1]);
            if d < best.0 {
                best = (d, i);
            }
        }
        let pr = track.project(Vector::new(x, y));
        let (a, b) = (
            track.centerline[pr.segment],
            track.centerline[(pr.segment + 1) % n],
        );
        let (a, b) = ([a.x as f64, a.y as f64], [b.x as f64, b.y as f64]);
        let e = [b[0] - a[0], b[1] - a[1]];
        let t = (((p[0] - a[0]) * e[0] + (p[1] - a[1]) * e[1]) / (e[0] * e[0] + e[1] * e[1]))
            .clamp(0.0, 1.0);
        let d = (p[0] - a[0] - t * e[0]).hypot(p[1] - a[1] - t * e[1]);
        assert!(
            (d - best.0).abs() <= 1e-6 * best.0.max(1.0),
            "({x}, {y}): {d} vs {}",
            best.0
        );
    }
}

// ---------- special files, size caps, allocations (issue 25, items 2 and 7) ----------

/// `f()` on another thread, which must return within `secs` (a hang fails the test; the
/// blocked thread is left behind).
fn within<T: Send + 'static>(secs: u64, f: impl FnOnce() -> T + Send + 'static) -> T {
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(f());
    });
    rx.recv_timeout(std::time::Duration::from_secs(secs))
        .expect("the read did not return: it hung")
}

fn mkfifo(path: &Path) {
    let ok = std::process::Command::new("mkfifo")
        .arg(path)
        .status()
        .expect("mkfifo runs")
        .success();
    assert!(ok, "mkfifo {}", path.display());
}

#[test]
fn special_files_are_refused_before_they_are_read() {
    let dir = temp_dir("special");
    let yaml = write_map(&dir, &map_pixels(None), MAP_YAML, 0.0, 0.0);
    // The map's image a FIFO (would block forever), /dev/zero (would read forever), a folder.
    std::fs::remove_file(dir.join("m.pgm")).unwrap();
    mkfifo(&dir.join("m.pgm"));
    for (image, kind) in [
        ("m.pgm", "a FIFO (named pipe), not a regular file"),
        ("/dev/zero", "a character device, not a regular file"),
        (".", "a directory, not a regular file"),
    ] {
        let text = MAP_YAML.replace("m.pgm", image);
        std::fs::write(&yaml, text).unwrap();
        let p = yaml.clone();
        let e = within(10, move || err_of(load_map(&p)));
        assert!(matches!(e, TrackError::Io { .. }), "{e}");
        assert!(e.to_string().contains(kind), "{e}");
    }
    // A FIFO as the track file itself, in every format.
    for name in ["t.toml", "t_centerline.csv", "t_map.yaml"] {
        let p = dir.join(name);
        mkfifo(&p);
        let shown = p.display().to_string();
        let e = within(10, move || err_of(Track::load(p.to_str().unwrap())));
        assert!(
            e.to_string().contains("FIFO") && e.to_string().contains(&shown),
            "{e}"
        );
    }
}

#[test]
fn files_larger_than_their_format_allows_are_refused_unread() {
    use racesim::track::checks::{MAX_MAP_IMAGE_BYTES, MAX_MAP_YAML_BYTES, MAX_TRACK_TEXT_BYTES};
    let dir = temp_dir("large");
    let yaml = write_map(&dir, &map_pixels(None), MAP_YAML, 0.0, 0.0);
    // Sparse files: their size is what counts, nothing is written.
    let sparse = |p: &Path, len: u64| {
        std::fs::File::create(p).unwrap().set_len(len).unwrap();
    };
    sparse(&dir.join("m.pgm"), MAX_MAP_IMAGE_BYTES + 1);
    let m = err_of(load_map(&yaml)).to_string();
    assert!(
        m.contains("map image") && m.contains(&MAX_MAP_IMAGE_BYTES.to_string()),
        "{m}"
    );
    sparse(&dir.join("big.toml"), MAX_TRACK_TEXT_BYTES + 1);
    let m = err_of(Track::load(dir.join("big.toml").to_str().unwrap())).to_string();
    assert!(m.contains("track TOML") && m.contains("at most"), "{m}");
    sparse(&yaml, MAX_MAP_YAML_BYTES + 1);
    let m = err_of(load_map(&yaml)).to_string();
    assert!(m.contains("map YAML"), "{m}");
}

#[test]
fn a_file_that_grows_while_it_is_read_is_cut_at_its_cap() {
    // /proc files report a size of 0 and then read on: a stream that grows past any stat.
    let e = racesim::track::read_capped(Path::new("/proc/self/maps"), 64, "map YAML")
        .expect_err("more than 64 bytes");
    assert!(e.to_string().contains("growing past"), "{e}");
    let ok = racesim::track::read_capped(Path::new("/proc/self/maps"), 1 << 24, "map YAML");
    assert!(!ok.unwrap().is_empty());
}

#[test]
fn a_centerline_beyond_the_point_cap_is_refused_before_it_is_indexed() {
    use racesim::track::checks::MAX_CENTERLINE_POINTS;
    let n = MAX_CENTERLINE_POINTS + 1;
    let rows = circle_rows(20_000.0, n, 1.0);
    let e = Centerline::from_rows(&rows, "huge").expect_err("refused");
    let m = e.to_string();
    assert!(m.contains(&n.to_string()) && m.contains("at most"), "{m}");
}

// ---------- walls and map YAMLs that say the wrong thing (issue 25, item 6) ----------

#[test]
fn walls_far_from_the_centerline_are_refused() {
    // A 20 m circle 2 m wide whose only walls are a box 500 m out: no car could touch them.
    let mut text = rows_toml(&circle_rows(20.0, 120, 1.0));
    text += "walls = \"explicit\"\n[[wall]]\npoints = [[-500.0, -500.0], [500.0, -500.0], \
             [500.0, 500.0], [-500.0, 500.0]]\nclosed = true\n";
    assert_refused(
        parse_toml(&text, "far"),
        &[
            "no wall comes within 4 m of centerline point 0",
            "do not bound this track",
        ],
    );
    // The same walls where the widths say, given explicitly: loads.
    let ring = |r: f64, rev: bool| {
        let mut pts: Vec<String> = (0..120)
            .map(|i| {
                let a = std::f64::consts::TAU * i as f64 / 120.0;
                format!("[{}, {}]", r * a.cos(), r * a.sin())
            })
            .collect();
        if rev {
            pts.reverse();
        }
        format!("[[wall]]\npoints = [{}]\nclosed = true\n", pts.join(", "))
    };
    let text = rows_toml(&circle_rows(20.0, 120, 1.0))
        + "walls = \"explicit\"\n"
        + &ring(21.0, false)
        + &ring(19.0, true);
    parse_toml(&text, "near").expect("walls where the widths say");
}

#[test]
fn every_real_track_has_its_walls_near_its_centerline() {
    // The shipped tracks here; the F1TENTH maps and centerlines in track_files.rs.
    for name in list_shipped() {
        Track::load(name).unwrap_or_else(|e| panic!("{name}: {e}"));
    }
    let Some(dir) = common::f1tenth_data_dir() else {
        return;
    };
    for name in ["Spielberg", "Catalunya"] {
        let yaml = dir.join(name).join(format!("{name}_map.yaml"));
        Track::load(yaml.to_str().unwrap()).unwrap_or_else(|e| panic!("{name}: {e}"));
    }
}

#[test]
fn map_yaml_in_other_valid_layouts_reads_the_same_and_nonsense_is_named() {
    let flat = parse_map_yaml(MAP_YAML, "flat").unwrap();
    let block = "image: m.pgm\nresolution: 0.1\norigin:\n  - -2.0\n  - -3.0\n  - 0.0\nnegate: 0\n\
                 occupied_thresh: 0.65\nfree_thresh: 0.196\n";
    assert_eq!(parse_map_yaml(block, "block").unwrap(), flat);
    let flow = "{image: m.pgm, resolution: 0.1, origin: [-2.0, -3.0, 0.0], negate: 0,\n \
                occupied_thresh: 0.65, free_thresh: 0.196}\n";
    assert_eq!(parse_map_yaml(flow, "flow").unwrap(), flat);
    let nested = "image: m.pgm\nmeta:\n  resolution: 0.1\n";
    let e = parse_map_yaml(nested, "nested").unwrap_err().to_string();
    assert!(
        e.contains("line 3") && e.contains("belongs to no key"),
        "{e}"
    );
    let swapped = MAP_YAML.replace("0.65", "0.1");
    let e = parse_map_yaml(&swapped, "swapped").unwrap_err().to_string();
    assert!(
        e.contains("`free_thresh` 0.196 must be below `occupied_thresh` 0.1"),
        "{e}"
    );
}

#[test]
fn a_build_the_machine_cannot_hold_is_refused_saying_how_much() {
    // 2^62 bytes: far beyond any machine's memory, and any address space's.
    let why = racesim::memory::allocatable(1 << 62).expect_err("refused");
    assert!(why.starts_with("about 4611.7 PB, more than"), "{why}");
    racesim::memory::allocatable(1 << 20).expect("a megabyte");
}
