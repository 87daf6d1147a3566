//! Track files: TOML, centerline CSV and ROS map (YAML + PGM/PNG) import, the real
//! F1TENTH data when present, and parsers that never panic on bad input.

use proptest::prelude::*;
use racesim::track::f1tenth::{load_map, parse_centerline_csv, parse_map_yaml, MapYaml};
use racesim::track::image::decode;
use racesim::track::offset::P64;
use racesim::track::{format::parse_toml, list_shipped, Track};
use racesim::TrackError;
use std::path::{Path, PathBuf};

mod common;
use common::f1tenth_data_dir;
use common::walls::*;

fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("racesim-tracks-{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

// ---------- TOML format ----------

#[test]
fn toml_with_explicit_walls_and_name_hint() {
    let text = r#"
description = "a square"
walls = "explicit"
centerline = [[0, 0, 1, 1], [10, 0, 1, 1], [10, 10, 1, 1], [0, 10, 1, 1]]
[[wall]]
points = [[-1, -1], [11, -1], [11, 11], [-1, 11]]
closed = true
[[wall]]
points = [[1, 1], [1, 9]]
"#;
    let t = parse_toml(text, "square").unwrap();
    assert_eq!(t.name, "square");
    assert_eq!(t.description, "a square");
    assert_eq!(t.walls.len(), 2);
    assert!(t.walls[0].closed && !t.walls[1].closed);
    assert_eq!(t.segments().len(), 4 + 1);
    assert!((t.length_m() - 40.0).abs() < 1e-9);
    // The default mode adds the two offset walls to the extra ones.
    let t2 = parse_toml(&text.replace("walls = \"explicit\"", "name = \"sq\""), "x").unwrap();
    assert_eq!(t2.name, "sq");
    assert_eq!(t2.walls.len(), 4);
}

fn expect_parse_err(r: Result<Track, TrackError>, needle: &str) {
    match r {
        Err(e) => {
            let msg = e.to_string();
            assert!(
                msg.contains(needle),
                "error {msg:?} does not mention {needle:?}"
            );
        }
        Ok(t) => panic!(
            "expected an error mentioning {needle:?}, got track {}",
            t.name
        ),
    }
}

#[test]
fn bad_toml_is_an_error_naming_the_problem() {
    let ok = "[0, 0, 1, 1], [10, 0, 1, 1], [10, 10, 1, 1], [0, 10, 1, 1]";
    let mk = |rows: &str| format!("centerline = [{rows}]");
    expect_parse_err(
        parse_toml(&mk("[0, 0, 1, 1], [1, 0, 1, 1]"), "t"),
        "at least 3",
    );
    expect_parse_err(
        parse_toml(&mk(&ok.replace("[10, 0, 1, 1]", "[nan, 0, 1, 1]")), "t"),
        "non-finite",
    );
    expect_parse_err(
        parse_toml(&mk(&ok.replace("[10, 0, 1, 1]", "[10, 0, -1, 1]")), "t"),
        "-1",
    );
    expect_parse_err(
        parse_toml(&mk(&ok.replace("[10, 0, 1, 1]", "[10, 0, 1]")), "t"),
        "centerline",
    );
    // An open path: 20 points along a line, the last 19 m from the first.
    let open: Vec<String> = (0..20).map(|i| format!("[{i}, 0, 1, 1]")).collect();
    expect_parse_err(parse_toml(&mk(&open.join(",")), "t"), "not closed");
    expect_parse_err(parse_toml(&format!("{}\nbogus = 1", mk(ok)), "t"), "bogus");
    expect_parse_err(parse_toml("name = \"x\"", "t"), "centerline");
    expect_parse_err(
        parse_toml(&format!("walls = \"sideways\"\n{}", mk(ok)), "t"),
        "sideways",
    );
    expect_parse_err(
        parse_toml(&format!("walls = \"explicit\"\n{}", mk(ok)), "t"),
        "no [[wall]]",
    );
    expect_parse_err(
        parse_toml(&format!("{}\n[[wall]]\npoints = [[0, 0]]", mk(ok)), "t"),
        "at least 2",
    );
}

#[test]
fn unknown_track_names_list_the_shipped_ones() {
    match Track::load("monza") {
        Err(TrackError::UnknownTrack { name, available }) => {
            assert_eq!(name, "monza");
            for n in list_shipped() {
                assert!(available.contains(n));
            }
        }
        other => panic!("expected UnknownTrack, got {other:?}"),
    }
    assert!(matches!(
        Track::load("/nonexistent/x.toml"),
        Err(TrackError::Io { .. })
    ));
    assert!(matches!(
        Track::load("/nonexistent/x.csv"),
        Err(TrackError::Io { .. })
    ));
    assert!(matches!(
        Track::load("/nonexistent/x.yaml"),
        Err(TrackError::Io { .. })
    ));
}

#[test]
fn load_reads_toml_and_csv_files() {
    let dir = temp_dir("load");
    let toml_path = dir.join("mine.toml");
    std::fs::write(
        &toml_path,
        racesim::track::shipped::shipped_source("technical")
            .unwrap()
            .replace("name = \"technical\"\n", ""),
    )
    .unwrap();
    let t = Track::load(toml_path.to_str().unwrap()).unwrap();
    assert_eq!(t.name, "mine");
    // The same rows as the TOML's centerline, as CSV lines.
    let csv: String = racesim::track::shipped::shipped_source("technical")
        .unwrap()
        .lines()
        .filter(|l| l.trim_start().starts_with('['))
        .map(|l| {
            format!(
                "{}\n",
                l.trim()
                    .trim_start_matches('[')
                    .trim_end_matches(',')
                    .trim_end_matches(']')
            )
        })
        .collect();
    let csv_path = dir.join("Mine_centerline.csv");
    std::fs::write(
        &csv_path,
        format!("# x_m, y_m, w_tr_right_m, w_tr_left_m\n{csv}"),
    )
    .unwrap();
    let c = Track::load(csv_path.to_str().unwrap()).unwrap();
    assert_eq!(c.name, "Mine");
    assert_eq!(c.centerline, t.centerline);
    assert_eq!(c.walls, t.walls);
}

// ---------- CSV ----------

#[test]
fn centerline_csv_accepts_comments_headers_and_semicolons_and_drops_a_repeated_start() {
    let text = "# comment\nx_m,y_m,w_r,w_l\n0,0,1,1\n10;0;1;1\n10, 10, 1, 1\n0,10,1.5,1\n0,0,1,1\n";
    let cl = parse_centerline_csv(text, "t").unwrap();
    assert_eq!(
        cl.points,
        vec![[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]]
    );
    assert_eq!(cl.width_right, vec![1.0, 1.0, 1.0, 1.5]);
}

#[test]
fn bad_csv_is_an_error_naming_the_line() {
    let base = "0,0,1,1\n10,0,1,1\n10,10,1,1\n0,10,1,1\n";
    for (text, needle) in [
        ("0,0,1,1\n1,0,1,1\n", "at least 3"),
        (&base.replace("10,0,1,1", "10,0,1") as &str, "line 2"),
        (&base.replace("10,0,1,1", "10,x,1,1"), "line 2"),
        (&base.replace("10,0,1,1", "NaN,0,1,1"), "non-finite"),
        (&base.replace("10,0,1,1", "10,0,0,1"), "positive"),
        ("", "at least 3"),
    ] {
        match parse_centerline_csv(text, "t") {
            Err(e) => assert!(e.to_string().contains(needle), "{e} lacks {needle:?}"),
            Ok(_) => panic!("{text:?} parsed"),
        }
    }
}

// ---------- ROS maps ----------

const YAML: &str = "image: m.pgm\nresolution: 0.1\norigin: [-2.0, -3.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n";

#[test]
fn map_yaml_parses_and_each_missing_key_is_named() {
    let m = parse_map_yaml(
        &format!("# a map\n{YAML}mode: trinary  # ignored\n"),
        "m.yaml",
    )
    .unwrap();
    assert_eq!(
        m,
        MapYaml {
            image: "m.pgm".into(),
            resolution: 0.1,
            origin: [-2.0, -3.0, 0.0],
            negate: false,
            occupied_thresh: 0.65,
            free_thresh: 0.196
        }
    );
    for key in [
        "image",
        "resolution",
        "origin",
        "negate",
        "occupied_thresh",
        "free_thresh",
    ] {
        let text: String = YAML
            .lines()
            .filter(|l| !l.starts_with(key))
            .map(|l| format!("{l}\n"))
            .collect();
        let e = parse_map_yaml(&text, "m.yaml").unwrap_err().to_string();
        assert!(e.contains(key), "{e}");
    }
    for (bad, needle) in [
        ("resolution: 0.1", "resolution: -1"),
        ("origin: [-2.0, -3.0, 0.0]", "origin: [1, 2]"),
        ("negate: 0", "negate: maybe"),
        ("occupied_thresh: 0.65", "occupied_thresh: 2"),
    ] {
        let text = YAML.replace(bad, needle);
        assert!(parse_map_yaml(&text, "m.yaml").is_err(), "{text}");
    }
    assert!(parse_map_yaml("just words\n", "m.yaml").is_err());
}

/// A 40 x 30 map: free everywhere except a 2-pixel frame, and a block at
/// cols 12..=27, rows 10..=19 (inclusive).
fn synthetic_map() -> (usize, usize, Vec<u8>) {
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
    (w, h, px)
}

fn pgm_p5(w: usize, h: usize, px: &[u8]) -> Vec<u8> {
    let mut out = format!("P5\n# synthetic\n{w} {h}\n255\n").into_bytes();
    out.extend_from_slice(px);
    out
}

fn encode_png(
    w: usize,
    h: usize,
    px: &[u8],
    color: png::ColorType,
    depth: png::BitDepth,
) -> Vec<u8> {
    let mut data = Vec::new();
    for &v in px {
        let channels = match color {
            png::ColorType::Grayscale => 1,
            png::ColorType::GrayscaleAlpha => 2,
            png::ColorType::Rgb => 3,
            _ => 4,
        };
        for ch in 0..channels {
            let is_alpha = matches!(color, png::ColorType::GrayscaleAlpha | png::ColorType::Rgba)
                && ch == channels - 1;
            let s = if is_alpha { 255 } else { v };
            if depth == png::BitDepth::Sixteen {
                data.extend_from_slice(&(s as u16 * 257).to_be_bytes());
            } else {
                data.push(s);
            }
        }
    }
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, w as u32, h as u32);
        enc.set_color(color);
        enc.set_depth(depth);
        let mut wr = enc.write_header().unwrap();
        wr.write_image_data(&data).unwrap();
    }
    out
}

/// Writes map files and a centerline around the block (inside the frame) into `dir`.
fn write_map(dir: &Path, image_name: &str, bytes: &[u8]) -> PathBuf {
    std::fs::write(dir.join(image_name), bytes).unwrap();
    let yaml = dir.join("box_map.yaml");
    std::fs::write(&yaml, YAML.replace("m.pgm", image_name)).unwrap();
    // World: x = -2 + col * 0.1, y = -3 + (29 - row) * 0.1. Free ring between the frame
    // (cols 2..=37 free) and the block: a rectangle through cols 7 and 32, rows 5 and 24.
    let (x0, x1, y0, y1) = (-2.0 + 0.7, -2.0 + 3.2, -3.0 + 0.5, -3.0 + 2.4);
    let mut rows = String::from("# x_m, y_m, w_tr_right_m, w_tr_left_m\n");
    let n = 10;
    for (a, b) in [
        ((x0, y0), (x1, y0)),
        ((x1, y0), (x1, y1)),
        ((x1, y1), (x0, y1)),
        ((x0, y1), (x0, y0)),
    ] {
        for k in 0..n {
            let t = k as f64 / n as f64;
            rows += &format!(
                "{}, {}, 0.2, 0.2\n",
                a.0 + t * (b.0 - a.0),
                a.1 + t * (b.1 - a.1)
            );
        }
    }
    std::fs::write(dir.join("box_centerline.csv"), rows).unwrap();
    yaml
}

#[test]
fn map_walls_follow_the_occupied_boundary_with_free_space_on_the_left() {
    let (w, h, px) = synthetic_map();
    let dir = temp_dir("map");
    let t = load_map(&write_map(&dir, "m.pgm", &pgm_p5(w, h, &px))).unwrap();
    assert_eq!(t.name, "box");
    // Three contours: outside of the frame (free padding beyond the image), inside of the
    // frame, around the block.
    assert_eq!(
        t.walls.len(),
        3,
        "{:?}",
        t.walls.iter().map(|w| w.points.len()).collect::<Vec<_>>()
    );
    let (ox, oy, res) = (-2.0f64, -3.0f64, 0.1f64);
    let to_world = |col: f64, row: f64| [ox + col * res, oy + (h as f64 - 1.0 - row) * res];
    let bbox = |pts: &[P64]| {
        pts.iter()
            .fold([f64::MAX, f64::MAX, f64::MIN, f64::MIN], |b, p| {
                [
                    b[0].min(p[0]),
                    b[1].min(p[1]),
                    b[2].max(p[0]),
                    b[3].max(p[1]),
                ]
            })
    };
    let mut found = [false; 3];
    for wall in &t.walls {
        let pts: Vec<P64> = wall.points.iter().map(|&p| v64(p)).collect();
        let b = bbox(&pts);
        let area = signed_area(&pts);
        let close = |e: [f64; 4]| (0..4).all(|k| (b[k] - e[k]).abs() < 1e-4);
        // Contours run half a pixel outside the occupied pixel centers.
        let block_lo = to_world(12.0 - 0.5, 19.0 + 0.5);
        let block_hi = to_world(27.0 + 0.5, 10.0 - 0.5);
        let inner_lo = to_world(2.0 - 0.5, (h - 3) as f64 + 0.5);
        let inner_hi = to_world((w - 3) as f64 + 0.5, 2.0 - 0.5);
        let outer_lo = to_world(-0.5, h as f64 - 0.5);
        let outer_hi = to_world(w as f64 - 0.5, -0.5);
        if close([block_lo[0], block_lo[1], block_hi[0], block_hi[1]]) {
            // Free outside the block on the left: clockwise, area of the 16 x 10 px block
            // minus the four cut corners (2 * 0.5 * 0.5 * 0.5 px^2 each).
            let expected = (16.0 * 10.0 - 4.0 * 0.125) * res * res;
            assert!(
                (area + expected).abs() < 1e-4,
                "block area {area} vs -{expected}"
            );
            found[0] = true;
        } else if close([inner_lo[0], inner_lo[1], inner_hi[0], inner_hi[1]]) {
            assert!(area > 0.0, "inner frame contour must run counter-clockwise");
            found[1] = true;
        } else if close([outer_lo[0], outer_lo[1], outer_hi[0], outer_hi[1]]) {
            assert!(area < 0.0, "outer frame contour must run clockwise");
            found[2] = true;
        } else {
            panic!("unexpected contour with bbox {b:?}");
        }
    }
    assert_eq!(found, [true; 3]);
    // Simplification keeps straight runs as single segments: the block is an octagon
    // (four sides plus four cut corners).
    assert!(t.walls.iter().any(|w| w.points.len() == 8));
    assert_walls_simple(&t);
}

#[test]
fn png_and_pgm_encodings_of_one_map_give_the_same_walls() {
    let (w, h, px) = synthetic_map();
    let dir = temp_dir("enc");
    let reference = load_map(&write_map(&dir, "m.pgm", &pgm_p5(w, h, &px))).unwrap();
    let ascii: String = format!("P2\n{w} {h}\n255\n")
        + &px
            .iter()
            .map(|v| v.to_string())
            .collect::<Vec<_>>()
            .join(" ");
    let mut encodings = vec![("a.pgm", ascii.into_bytes())];
    for (name, color, depth) in [
        ("g8.png", png::ColorType::Grayscale, png::BitDepth::Eight),
        ("g16.png", png::ColorType::Grayscale, png::BitDepth::Sixteen),
        (
            "ga.png",
            png::ColorType::GrayscaleAlpha,
            png::BitDepth::Eight,
        ),
        ("rgb.png", png::ColorType::Rgb, png::BitDepth::Eight),
        ("rgba16.png", png::ColorType::Rgba, png::BitDepth::Sixteen),
    ] {
        encodings.push((name, encode_png(w, h, &px, color, depth)));
    }
    // 16-bit PGM.
    let mut p16 = format!("P5\n{w} {h}\n65535\n").into_bytes();
    for &v in &px {
        p16.extend_from_slice(&(v as u16 * 257).to_be_bytes());
    }
    encodings.push(("p16.pgm", p16));
    for (name, bytes) in encodings {
        let t = load_map(&write_map(&dir, name, &bytes)).unwrap();
        assert_eq!(t.walls, reference.walls, "{name}");
    }
}

#[test]
fn negate_swaps_occupied_and_free() {
    let (w, h, px) = synthetic_map();
    let inverted: Vec<u8> = px.iter().map(|v| 255 - v).collect();
    let dir = temp_dir("neg");
    let reference = load_map(&write_map(&dir, "m.pgm", &pgm_p5(w, h, &px))).unwrap();
    let yaml = write_map(&dir, "n.pgm", &pgm_p5(w, h, &inverted));
    std::fs::write(
        &yaml,
        YAML.replace("m.pgm", "n.pgm")
            .replace("negate: 0", "negate: 1"),
    )
    .unwrap();
    assert_eq!(load_map(&yaml).unwrap().walls, reference.walls);
}

#[test]
fn bad_map_inputs_are_errors() {
    let (w, h, px) = synthetic_map();
    let dir = temp_dir("badmap");
    let yaml = write_map(&dir, "m.pgm", &pgm_p5(w, h, &px));
    // Missing centerline: the error names the file it looked for.
    std::fs::remove_file(dir.join("box_centerline.csv")).unwrap();
    let e = load_map(&yaml).unwrap_err().to_string();
    assert!(
        e.contains("box_centerline.csv") && e.contains("centerline CSV"),
        "{e}"
    );
    // Any *_centerline.csv in the folder is accepted as a fallback.
    write_map(&dir, "m.pgm", &pgm_p5(w, h, &px));
    std::fs::rename(
        dir.join("box_centerline.csv"),
        dir.join("other_centerline.csv"),
    )
    .unwrap();
    assert!(load_map(&yaml).is_ok());
    // Bad images.
    for bytes in [
        b"GIF89a".to_vec(),
        pgm_p5(w, h, &px[..px.len() - 1]),
        b"\x89PNG\r\n\x1a\ngarbage".to_vec(),
        b"P5\n0 0\n255\n".to_vec(),
    ] {
        std::fs::write(dir.join("m.pgm"), &bytes).unwrap();
        assert!(
            matches!(load_map(&yaml), Err(TrackError::Parse { .. })),
            "{:?}",
            &bytes[..6]
        );
    }
    // Missing image file.
    std::fs::remove_file(dir.join("m.pgm")).unwrap();
    assert!(matches!(load_map(&yaml), Err(TrackError::Io { .. })));
    // An all-free image has no walls.
    std::fs::write(dir.join("m.pgm"), pgm_p5(w, h, &vec![254u8; w * h])).unwrap();
    assert!(matches!(load_map(&yaml), Err(TrackError::Geometry(_))));
}

// ---------- real F1TENTH files ----------

#[test]
fn f1tenth_centerline_csv_loads_with_simple_walls() {
    let Some(dir) = f1tenth_data_dir() else {
        return;
    };
    for name in ["Spielberg", "Catalunya"] {
        let path = dir.join(name).join(format!("{name}_centerline.csv"));
        let text = std::fs::read_to_string(&path).unwrap();
        let rows: Vec<Vec<f64>> = text
            .lines()
            .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
            .map(|l| l.split(',').map(|f| f.trim().parse().unwrap()).collect())
            .collect();
        let t = Track::load(path.to_str().unwrap()).unwrap();
        assert_eq!(t.name, name);
        assert_eq!(t.centerline.len(), rows.len());
        let n = rows.len();
        let len: f64 = (0..n)
            .map(|i| (rows[(i + 1) % n][0] - rows[i][0]).hypot(rows[(i + 1) % n][1] - rows[i][1]))
            .sum();
        assert!(
            (t.length_m() - len).abs() < 1e-4 * len,
            "{name}: {} vs {len}",
            t.length_m()
        );
        eprintln!("{name}: centerline {} points, {:.1} m", n, len);
        assert_walls_simple(&t);
    }
}

#[test]
fn f1tenth_maps_load_with_plausible_walls_and_the_centerline_in_free_space() {
    let Some(dir) = f1tenth_data_dir() else {
        return;
    };
    for name in ["Spielberg", "Catalunya"] {
        let yaml = dir.join(name).join(format!("{name}_map.yaml"));
        let meta = parse_map_yaml(&std::fs::read_to_string(&yaml).unwrap(), "y").unwrap();
        let img = decode(
            &std::fs::read(dir.join(name).join(&meta.image)).unwrap(),
            "img",
        )
        .unwrap();
        let t = Track::load(yaml.to_str().unwrap()).unwrap();
        let segs = t.segments().len();
        eprintln!("{name}: {} walls, {segs} segments", t.walls.len());
        assert!(
            (2..=200).contains(&t.walls.len()),
            "{name}: {} walls",
            t.walls.len()
        );
        // The walls' bounding box lies within the image's world extent and contains the centerline.
        let (ox, oy, res) = (meta.origin[0], meta.origin[1], meta.resolution);
        let (wx, wy) = (img.width as f64 * res, img.height as f64 * res);
        let mut b = [f64::MAX, f64::MAX, f64::MIN, f64::MIN];
        for s in t.segments() {
            for p in [s.a, s.b] {
                let p = v64(p);
                b = [
                    b[0].min(p[0]),
                    b[1].min(p[1]),
                    b[2].max(p[0]),
                    b[3].max(p[1]),
                ];
            }
        }
        assert!(
            b[0] >= ox - res && b[1] >= oy - res && b[2] <= ox + wx && b[3] <= oy + wy,
            "{name}: bbox {b:?}"
        );
        for p in &t.centerline {
            let p = v64(*p);
            assert!(p[0] > b[0] && p[0] < b[2] && p[1] > b[1] && p[1] < b[3]);
            // Independent pixel lookup: col = (x - ox) / res, row = h - 1 - (y - oy) / res.
            let col = ((p[0] - ox) / res).round() as usize;
            let row = img.height - 1 - ((p[1] - oy) / res).round() as usize;
            let v = img.get(col, row) as f64;
            assert!(
                1.0 - v <= meta.occupied_thresh,
                "{name}: centerline point {p:?} on an occupied pixel"
            );
            assert!(
                min_wall_distance(&t, p) > 2.0 * res,
                "{name}: centerline point {p:?} touches a wall"
            );
        }
    }
}

// ---------- parsers never panic ----------

fn png_sample() -> Vec<u8> {
    let (w, h, px) = synthetic_map();
    encode_png(w, h, &px, png::ColorType::Grayscale, png::BitDepth::Eight)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn toml_parser_never_panics(text in "\\PC{0,200}", cut in 0usize..4000) {
        let _ = parse_toml(&text, "p");
        let src = racesim::track::shipped::shipped_source("head_to_head").unwrap();
        let mut cut = cut.min(src.len());
        while !src.is_char_boundary(cut) {
            cut -= 1;
        }
        let _ = parse_toml(&src[..cut], "p");
    }

    #[test]
    fn csv_parser_never_panics(text in "[0-9 ,.;#eE+\\-naNinf\n]{0,300}", rows in proptest::collection::vec((-50.0f64..50.0, -50.0f64..50.0, -1.0f64..3.0, -1.0f64..3.0), 0..40)) {
        let _ = parse_centerline_csv(&text, "p");
        let csv: String = rows.iter().map(|r| format!("{},{},{},{}\n", r.0, r.1, r.2, r.3)).collect();
        if let Ok(cl) = parse_centerline_csv(&csv, "p") {
            let _ = cl.into_track("p", "", true, vec![]);
        }
    }

    #[test]
    fn yaml_parser_never_panics(text in "[a-z_: \\[\\],.0-9#\"'\n-]{0,200}", cut in 0usize..200) {
        let _ = parse_map_yaml(&text, "p");
        let _ = parse_map_yaml(&YAML[..cut.min(YAML.len())], "p");
    }

    #[test]
    fn image_decoder_never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..300), cut in 0usize..2000, flip in 0usize..2000, val in any::<u8>()) {
        let _ = decode(&bytes, "p");
        let mut p5 = b"P5\n".to_vec();
        p5.extend_from_slice(&bytes);
        let _ = decode(&p5, "p");
        let mut p2 = b"P2 ".to_vec();
        p2.extend_from_slice(&bytes);
        let _ = decode(&p2, "p");
        let png = png_sample();
        let _ = decode(&png[..cut.min(png.len())], "p");
        let mut flipped = png.clone();
        let k = flip % flipped.len();
        flipped[k] = val;
        let _ = decode(&flipped, "p");
    }
}
