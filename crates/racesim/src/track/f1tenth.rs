//! Import of the F1TENTH racetracks format: centerline CSV (`# x_m, y_m, w_tr_right_m,
//! w_tr_left_m`) and ROS map_server maps (YAML + PNG/PGM image).

use super::checks::{
    coordinate_ok, MAX_COORDINATE_M, MAX_MAP_IMAGE_BYTES, MAX_MAP_RESOLUTION_M, MAX_MAP_YAML_BYTES,
    MAX_MAP_YAW_RAD, MAX_TRACK_TEXT_BYTES, MIN_MAP_RESOLUTION_M,
};
use super::contour::{closed_perimeter, marching_squares, simplify_closed};
use super::image::{decode, GrayImage};
use super::offset::{to_f32, Centerline, P64};
use super::{read_capped, read_text, Track, Wall};
use crate::error::TrackError;
use std::path::{Path, PathBuf};

/// Douglas-Peucker tolerance for map wall contours, pixels.
pub const SIMPLIFY_TOLERANCE_PX: f64 = 0.45;
/// Contours with a perimeter below this many pixels are specks and dropped.
pub const MIN_CONTOUR_PERIMETER_PX: f64 = 5.0;

fn parse_err(what: &str, message: impl Into<String>) -> TrackError {
    TrackError::Parse {
        what: what.to_string(),
        message: message.into(),
    }
}

/// Parses a centerline CSV: `#` comment lines, then rows `x_m, y_m, w_tr_right_m, w_tr_left_m`
/// (comma or semicolon separated), in driving order, implicitly closed.
///
/// # Errors
/// [`TrackError::Parse`] naming the line; the errors of
/// [`Centerline::from_rows`](crate::track::offset::Centerline::from_rows).
pub fn parse_centerline_csv(text: &str, what: &str) -> Result<Centerline, TrackError> {
    let mut rows = Vec::new();
    for (lineno, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = line.split([',', ';']).map(str::trim).collect();
        let values: Vec<Option<f64>> = fields.iter().map(|f| f.parse::<f64>().ok()).collect();
        if rows.is_empty() && values.iter().all(Option::is_none) {
            continue; // an uncommented header line
        }
        if fields.len() != 4 || values.iter().any(Option::is_none) {
            return Err(parse_err(
                what,
                format!(
                    "line {}: expected 4 numbers x_m, y_m, w_tr_right_m, w_tr_left_m, got {line:?}",
                    lineno + 1
                ),
            ));
        }
        let v: Vec<f64> = values.into_iter().flatten().collect();
        rows.push([v[0], v[1], v[2], v[3]]);
    }
    Centerline::from_rows(&rows, what)
}

/// Loads a centerline CSV as a track with walls offset from the centerline.
///
/// # Errors
/// [`TrackError::Io`] when the file cannot be read; the errors of [`parse_centerline_csv`] and
/// of building the track.
pub fn load_centerline_csv(path: &Path) -> Result<Track, TrackError> {
    let what = path.display().to_string();
    let cl = parse_centerline_csv(
        &read_text(path, MAX_TRACK_TEXT_BYTES, "centerline CSV")?,
        &what,
    )?;
    let name = stem(path).trim_end_matches("_centerline").to_string();
    cl.into_track(name, format!("F1TENTH centerline {what}"), true, Vec::new())
}

fn stem(path: &Path) -> String {
    path.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// The fields of a ROS map_server YAML file.
#[derive(Clone, Debug, PartialEq)]
pub struct MapYaml {
    /// Image file, relative to the YAML's folder unless absolute.
    pub image: String,
    /// Meters per pixel.
    pub resolution: f64,
    /// World pose of the image's lower-left pixel: x, y meters, yaw radians.
    pub origin: [f64; 3],
    /// Whether white means occupied.
    pub negate: bool,
    /// Occupancy probability above which a cell is occupied.
    pub occupied_thresh: f64,
    /// Occupancy probability below which a cell is free.
    pub free_thresh: f64,
}

fn unquote(v: &str) -> &str {
    let v = v.trim();
    for q in ['"', '\''] {
        if v.len() >= 2 && v.starts_with(q) && v.ends_with(q) {
            return &v[1..v.len() - 1];
        }
    }
    v
}

fn strip_comment(line: &str) -> &str {
    let mut quote = None;
    for (i, ch) in line.char_indices() {
        match (quote, ch) {
            (None, '"' | '\'') => quote = Some(ch),
            (Some(q), c) if c == q => quote = None,
            (None, '#') if i == 0 || line[..i].ends_with(char::is_whitespace) => {
                return &line[..i];
            }
            _ => {}
        }
    }
    line
}

/// Splits `text` at the commas outside brackets and quotes.
fn split_top_level(text: &str) -> Vec<&str> {
    let (mut parts, mut depth, mut quote, mut start) = (Vec::new(), 0i32, None, 0);
    for (i, ch) in text.char_indices() {
        match (quote, ch) {
            (None, '"' | '\'') => quote = Some(ch),
            (Some(q), c) if c == q => quote = None,
            (None, '[' | '{') => depth += 1,
            (None, ']' | '}') => depth -= 1,
            (None, ',') if depth == 0 => {
                parts.push(&text[start..i]);
                start = i + 1;
            }
            _ => {}
        }
    }
    parts.push(&text[start..]);
    parts
}

/// The `(key, value)` pairs of a ROS map YAML: the block form (`key: value` lines; a list
/// either in flow form `[x, y, yaw]` or as `- item` lines under its key) or a whole-document
/// flow mapping `{key: value, ...}`. Lists come back in flow form. Anything else (a nested
/// mapping, an item outside a key) is an error naming its line.
fn map_yaml_pairs(text: &str, what: &str) -> Result<Vec<(String, String)>, TrackError> {
    let lines: Vec<(usize, &str)> = text
        .lines()
        .enumerate()
        .map(|(i, raw)| (i + 1, strip_comment(raw).trim_end()))
        .filter(|(_, l)| !l.trim().is_empty() && !matches!(l.trim(), "---" | "..."))
        .collect();
    let pair = |item: &str, at: String| -> Result<(String, String), TrackError> {
        let (k, v) = item.split_once(':').ok_or_else(|| {
            parse_err(
                what,
                format!("{at}: expected `key: value`, got {:?}", item.trim()),
            )
        })?;
        Ok((unquote(k).to_string(), v.trim().to_string()))
    };
    let first = lines.first().map_or("", |(_, l)| l.trim_start());
    if first.starts_with('{') {
        let doc = lines
            .iter()
            .map(|(_, l)| l.trim())
            .collect::<Vec<_>>()
            .join(" ");
        let inner = doc
            .strip_prefix('{')
            .and_then(|d| d.strip_suffix('}'))
            .ok_or_else(|| {
                parse_err(
                    what,
                    "the flow mapping `{...}` that opens the file is not closed",
                )
            })?;
        return split_top_level(inner)
            .into_iter()
            .filter(|item| !item.trim().is_empty())
            .map(|item| pair(item, "flow mapping".into()))
            .collect();
    }
    let mut kv = Vec::new();
    let mut k = 0;
    while k < lines.len() {
        let (lineno, line) = lines[k];
        let item = line.trim();
        if item.starts_with('-') || line.starts_with(char::is_whitespace) {
            return Err(parse_err(
                what,
                format!(
                    "line {lineno}: {item:?} belongs to no key; a ROS map YAML is flat `key: \
                     value` lines, a list given as [x, y, yaw] or as `- item` lines right \
                     under its key (nested mappings are not part of the format)"
                ),
            ));
        }
        let (key, value) = pair(item, format!("line {lineno}"))?;
        k += 1;
        if value.is_empty() {
            let mut items = Vec::new();
            while k < lines.len() && lines[k].1.trim_start().starts_with('-') {
                items.push(lines[k].1.trim_start()[1..].trim().to_string());
                k += 1;
            }
            if !items.is_empty() {
                kv.push((key, format!("[{}]", items.join(", "))));
                continue;
            }
        }
        kv.push((key, value));
    }
    Ok(kv)
}

/// Parses a ROS map YAML (`map_yaml_pairs`: flat `key: value` lines with flow or block
/// lists, or one flow mapping); keys image, resolution, origin, negate, occupied_thresh,
/// free_thresh are required, others such as `mode` are ignored.
///
/// # Errors
/// [`TrackError::Parse`] naming a missing key or a value that cannot be read.
pub fn parse_map_yaml(text: &str, what: &str) -> Result<MapYaml, TrackError> {
    let kv = map_yaml_pairs(text, what)?;
    let get = |key: &str| -> Result<&str, TrackError> {
        kv.iter()
            .rev()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
            .ok_or_else(|| parse_err(what, format!("missing required key `{key}`")))
    };
    let number = |key: &str| -> Result<f64, TrackError> {
        let v = unquote(get(key)?);
        v.parse::<f64>()
            .ok()
            .filter(|x| x.is_finite())
            .ok_or_else(|| parse_err(what, format!("`{key}` must be a finite number, got {v:?}")))
    };
    let image = unquote(get("image")?).to_string();
    if image.is_empty() {
        return Err(parse_err(
            what,
            "`image` is empty; it must name the map image file",
        ));
    }
    let resolution = number("resolution")?;
    if !(MIN_MAP_RESOLUTION_M..=MAX_MAP_RESOLUTION_M).contains(&resolution) {
        return Err(parse_err(
            what,
            format!(
                "`resolution` must be {MIN_MAP_RESOLUTION_M} to {MAX_MAP_RESOLUTION_M} meters per pixel, got {resolution:?}"
            ),
        ));
    }
    let origin_text = get("origin")?;
    let inner = origin_text
        .trim()
        .strip_prefix('[')
        .and_then(|s| s.strip_suffix(']'))
        .ok_or_else(|| {
            parse_err(
                what,
                format!("`origin` must be a list [x, y, yaw], got {origin_text:?}"),
            )
        })?;
    let origin: Vec<f64> = inner
        .split(',')
        .map(|t| t.trim().parse::<f64>().ok().filter(|x| x.is_finite()))
        .collect::<Option<Vec<f64>>>()
        .filter(|v| v.len() == 3)
        .ok_or_else(|| {
            parse_err(
                what,
                format!("`origin` must be three finite numbers [x, y, yaw], got {origin_text:?}"),
            )
        })?;
    if !(coordinate_ok(origin[0]) && coordinate_ok(origin[1])) {
        return Err(parse_err(
            what,
            format!("`origin` x and y must be within +-{MAX_COORDINATE_M} m, got {origin_text:?}"),
        ));
    }
    if origin[2].abs() > MAX_MAP_YAW_RAD {
        return Err(parse_err(
            what,
            format!(
                "`origin` yaw must be within +-{MAX_MAP_YAW_RAD:.6} rad (2 pi), got {:?}",
                origin[2]
            ),
        ));
    }
    let negate = match unquote(get("negate")?) {
        "0" | "false" | "False" => false,
        "1" | "true" | "True" => true,
        v => {
            return Err(parse_err(
                what,
                format!("`negate` must be 0 or 1, got {v:?}"),
            ));
        }
    };
    let occupied_thresh = number("occupied_thresh")?;
    let free_thresh = number("free_thresh")?;
    for (key, t) in [
        ("occupied_thresh", occupied_thresh),
        ("free_thresh", free_thresh),
    ] {
        if !(0.0..=1.0).contains(&t) {
            return Err(parse_err(
                what,
                format!("`{key}` must be in [0, 1], got {t}"),
            ));
        }
    }
    if free_thresh >= occupied_thresh {
        return Err(parse_err(
            what,
            format!(
                "`free_thresh` {free_thresh} must be below `occupied_thresh` \
                 {occupied_thresh} (a cell cannot be both free and occupied)"
            ),
        ));
    }
    Ok(MapYaml {
        image,
        resolution,
        origin: [origin[0], origin[1], origin[2]],
        negate,
        occupied_thresh,
        free_thresh,
    })
}

/// Occupied cells per map_server's rule: `p = (1 - v)` (or `v` when negated), occupied if
/// `p > occupied_thresh`; row-major, row 0 at the top.
pub fn occupancy(img: &GrayImage, meta: &MapYaml) -> Vec<bool> {
    img.data
        .iter()
        .map(|&v| {
            let p = if meta.negate { v } else { 1.0 - v } as f64;
            p > meta.occupied_thresh
        })
        .collect()
}

/// World coordinates of pixel coordinates `(col, height - 1 - row)`:
/// `origin + R(yaw) * (p * resolution)`.
pub fn pixel_to_world(p: P64, meta: &MapYaml) -> P64 {
    let (s, c) = meta.origin[2].sin_cos();
    let (x, y) = (p[0] * meta.resolution, p[1] * meta.resolution);
    [
        meta.origin[0] + c * x - s * y,
        meta.origin[1] + s * x + c * y,
    ]
}

/// Pixel coordinates `(col, height - 1 - row)` of the world point `p`: the inverse of
/// [`pixel_to_world`].
pub fn world_to_pixel(p: P64, meta: &MapYaml) -> P64 {
    let (s, c) = meta.origin[2].sin_cos();
    let (dx, dy) = (p[0] - meta.origin[0], p[1] - meta.origin[1]);
    [
        (c * dx + s * dy) / meta.resolution,
        (-s * dx + c * dy) / meta.resolution,
    ]
}

/// Checks that the map's world extent lies within the coordinate bounds, that it has free
/// space, and that every centerline point lies inside the image on a pixel that is not
/// occupied; `what` names the map.
///
/// # Errors
/// [`TrackError::OutOfRange`] for a map outside the coordinate bounds; [`TrackError::Geometry`]
/// for a map without free space or a centerline point outside it or on an occupied pixel.
pub fn check_map_circuit(
    img: &GrayImage,
    occupied: &[bool],
    meta: &MapYaml,
    centerline: &Centerline,
    what: &str,
) -> Result<(), TrackError> {
    let (w, h) = (img.width as f64, img.height as f64);
    for corner in [
        [-0.5, -0.5],
        [w - 0.5, -0.5],
        [-0.5, h - 0.5],
        [w - 0.5, h - 0.5],
    ] {
        let q = pixel_to_world(corner, meta);
        if !(coordinate_ok(q[0]) && coordinate_ok(q[1])) {
            return Err(TrackError::OutOfRange(format!(
                "map {what}: the {} x {} pixel image at {:?} m per pixel from origin {:?} reaches ({:?}, {:?}); the whole map must lie within +-{MAX_COORDINATE_M} m",
                img.width, img.height, meta.resolution, meta.origin, q[0], q[1]
            )));
        }
    }
    if occupied.iter().all(|&o| o) {
        return Err(TrackError::Geometry(format!(
            "map {what}: every pixel is occupied (occupied_thresh {}, negate {}), so there is no free space to drive in",
            meta.occupied_thresh, meta.negate
        )));
    }
    for (i, p) in centerline.points.iter().enumerate() {
        let q = world_to_pixel(*p, meta);
        let (col, y) = (q[0].round(), q[1].round());
        if !(col >= 0.0 && col < w && y >= 0.0 && y < h) {
            return Err(TrackError::Geometry(format!(
                "map {what}: centerline point {i} at ({:.3}, {:.3}) lies outside the map image (pixel column {col}, row {} of a {} x {} image at {} m per pixel from origin {:?}); the centerline and the map do not belong together",
                p[0],
                p[1],
                h - 1.0 - y,
                img.width,
                img.height,
                meta.resolution,
                meta.origin
            )));
        }
        let (col, row) = (col as usize, img.height - 1 - y as usize);
        if occupied[row * img.width + col] {
            return Err(TrackError::Geometry(format!(
                "map {what}: centerline point {i} at ({:.3}, {:.3}) lies on an occupied pixel (column {col}, row {row}); the centerline must run through free space",
                p[0], p[1]
            )));
        }
    }
    Ok(())
}

/// Wall polylines of an occupancy map: marching-squares contours, simplified at
/// [`SIMPLIFY_TOLERANCE_PX`], specks under [`MIN_CONTOUR_PERIMETER_PX`] dropped, in world meters,
/// free space on the left.
pub fn map_walls(img: &GrayImage, meta: &MapYaml) -> Vec<Wall> {
    let occ = occupancy(img, meta);
    marching_squares(&occ, img.width, img.height)
        .into_iter()
        .filter(|c| closed_perimeter(c) >= MIN_CONTOUR_PERIMETER_PX)
        .map(|c| simplify_closed(&c, SIMPLIFY_TOLERANCE_PX))
        .filter(|c| c.len() >= 3)
        .map(|c| Wall {
            points: c.iter().map(|&p| to_f32(pixel_to_world(p, meta))).collect(),
            closed: true,
        })
        .collect()
}

/// The centerline CSV for the map `yaml_path`: `<base>_centerline.csv` beside it (where
/// `<base>` is the YAML stem without a trailing `_map`), else `<stem>_centerline.csv`, else
/// the first `*_centerline.csv` in the folder.
///
/// # Errors
/// [`TrackError::Geometry`] when no centerline CSV is found beside the map.
pub fn find_centerline(yaml_path: &Path) -> Result<PathBuf, TrackError> {
    let dir = yaml_path.parent().unwrap_or(Path::new("."));
    let stem = stem(yaml_path);
    let base = stem.strip_suffix("_map").unwrap_or(&stem);
    let wanted = dir.join(format!("{base}_centerline.csv"));
    for c in [wanted.clone(), dir.join(format!("{stem}_centerline.csv"))] {
        if c.is_file() {
            return Ok(c);
        }
    }
    let mut any: Vec<PathBuf> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            p.file_name()
                .is_some_and(|n| n.to_string_lossy().ends_with("_centerline.csv"))
        })
        .collect();
    any.sort();
    any.into_iter().next().ok_or_else(|| {
        TrackError::Geometry(format!(
            "map {} needs a centerline CSV (x_m, y_m, w_tr_right_m, w_tr_left_m): looked for {} and any *_centerline.csv in {}",
            yaml_path.display(),
            wanted.display(),
            dir.display()
        ))
    })
}

/// Loads a ROS map (YAML + image) with its centerline CSV: walls from the map's contours,
/// centerline and widths from the CSV.
///
/// # Errors
/// [`TrackError::Io`] when a file cannot be read; the errors of parsing the YAML, decoding the
/// image, finding and parsing the centerline and checking the circuit.
pub fn load_map(yaml_path: &Path) -> Result<Track, TrackError> {
    let what = yaml_path.display().to_string();
    let meta = parse_map_yaml(
        &read_text(yaml_path, MAX_MAP_YAML_BYTES, "map YAML")?,
        &what,
    )?;
    let dir = yaml_path.parent().unwrap_or(Path::new("."));
    let image_path = dir.join(&meta.image);
    let bytes = read_capped(&image_path, MAX_MAP_IMAGE_BYTES, "map image")?;
    let img = decode(&bytes, &image_path.display().to_string())?;
    let csv_path = find_centerline(yaml_path)?;
    let csv_what = csv_path.display().to_string();
    let cl = parse_centerline_csv(
        &read_text(&csv_path, MAX_TRACK_TEXT_BYTES, "centerline CSV")?,
        &csv_what,
    )?;
    check_map_circuit(&img, &occupancy(&img, &meta), &meta, &cl, &what)?;
    let walls = map_walls(&img, &meta);
    if walls.is_empty() {
        return Err(TrackError::Geometry(format!(
            "map image {} has no occupied cells forming walls (occupied_thresh {}, negate {})",
            image_path.display(),
            meta.occupied_thresh,
            meta.negate
        )));
    }
    let name = stem(yaml_path).trim_end_matches("_map").to_string();
    cl.into_track(
        name,
        format!("F1TENTH map {what} with centerline {csv_what}"),
        false,
        walls,
    )
}
