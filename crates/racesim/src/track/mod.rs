//! Tracks: a closed centerline with widths, and the walls that bound it.
//!
//! Built once, then shared read-only (`Arc<Track>`) by every environment.

use crate::error::TrackError;
use crate::geometry::{Segment, SegmentGrid};
use checks::{
    coordinate_ok, point_bound_message, MAX_COORDINATE_M, MAX_GRID_CELLS, MAX_GRID_ENTRIES,
    MAX_TRACK_TEXT_BYTES, MIN_LENGTH_M, MIN_TRACK_WIDTH_M,
};
use parry2d::math::Vector;
use std::path::Path;

/// Cell size of the track's collision broad-phase grid, meters (coarser for a track so large
/// that the grid would pass [`checks::MAX_GRID_CELLS`] or [`checks::MAX_GRID_ENTRIES`]).
pub const GRID_CELL_M: f32 = 1.0;
/// Padding of that grid around the walls, meters.
const GRID_PAD_M: f32 = 1.0;

/// The grid cell size for `segments`: [`GRID_CELL_M`], doubled until the grid's cells and
/// (cell, segment) entries fit their bounds.
fn grid_cell_m(segments: &[Segment]) -> f32 {
    let (mut lo, mut hi) = (Vector::splat(f32::MAX), Vector::splat(f32::MIN));
    for s in segments {
        lo = lo.min(s.a).min(s.b);
        hi = hi.max(s.a).max(s.b);
    }
    let span = (hi - lo).max(Vector::ZERO) + Vector::splat(2.0 * GRID_PAD_M);
    let mut cell = GRID_CELL_M as f64;
    loop {
        let cells = ((span.x as f64 / cell).ceil() + 1.0) * ((span.y as f64 / cell).ceil() + 1.0);
        let entries: f64 = segments
            .iter()
            .map(|s| {
                let d = s.b - s.a;
                ((d.x.abs() as f64 / cell).ceil() + 1.0) * ((d.y.abs() as f64 / cell).ceil() + 1.0)
            })
            .sum();
        if (cells <= MAX_GRID_CELLS as f64 && entries <= MAX_GRID_ENTRIES as f64) || cell > 1e9 {
            return cell as f32;
        }
        cell *= 2.0;
    }
}

/// Reads the file at `path` (`what` names its kind in errors, e.g. "map image"), the one
/// reader of every track file: it must be a regular file (a FIFO, a device such as
/// /dev/zero, a socket or a directory is refused before it is opened, so nothing blocks or
/// reads forever) of at most `max_bytes` (checked before reading and again while reading,
/// for a file that grows).
///
/// # Errors
/// [`TrackError::Io`] when the file is missing, unreadable or not a regular file;
/// [`TrackError::OutOfRange`] when it is larger than `max_bytes`.
pub fn read_capped(path: &Path, max_bytes: u64, what: &str) -> Result<Vec<u8>, TrackError> {
    use std::io::Read;
    let io = |source: std::io::Error| TrackError::Io {
        path: path.display().to_string(),
        source,
    };
    let too_large = |size: String| {
        TrackError::OutOfRange(format!(
            "{what} {} is {size}; a {what} is at most {max_bytes} bytes",
            path.display()
        ))
    };
    let kind = std::fs::metadata(path).map_err(io)?.file_type();
    if !kind.is_file() {
        return Err(io(std::io::Error::new(
            if kind.is_dir() {
                std::io::ErrorKind::IsADirectory
            } else {
                std::io::ErrorKind::InvalidInput
            },
            format!("it is {}, not a regular file", file_kind(&kind)),
        )));
    }
    let file = std::fs::File::open(path).map_err(io)?;
    let size = file.metadata().map_err(io)?.len();
    if size > max_bytes {
        return Err(too_large(format!("{size} bytes")));
    }
    let mut bytes = Vec::new();
    bytes
        .try_reserve_exact(size as usize)
        .map_err(|e| io(std::io::Error::new(std::io::ErrorKind::OutOfMemory, e)))?;
    file.take(max_bytes + 1)
        .read_to_end(&mut bytes)
        .map_err(io)?;
    if bytes.len() as u64 > max_bytes {
        return Err(too_large("growing past that while it is read".into()));
    }
    Ok(bytes)
}

/// What a file that is not a regular file is, in words.
fn file_kind(kind: &std::fs::FileType) -> &'static str {
    use std::os::unix::fs::FileTypeExt;
    if kind.is_dir() {
        "a directory"
    } else if kind.is_fifo() {
        "a FIFO (named pipe)"
    } else if kind.is_char_device() {
        "a character device"
    } else if kind.is_block_device() {
        "a block device"
    } else if kind.is_socket() {
        "a socket"
    } else {
        "not a regular file"
    }
}

/// Reads a text file (at most `max_bytes`, see [`read_capped`]), telling a missing or
/// unreadable file (I/O) from one that is not UTF-8.
///
/// # Errors
/// The errors of [`read_capped`]; [`TrackError::Encoding`] when the file is not UTF-8.
pub fn read_text(path: &Path, max_bytes: u64, what: &str) -> Result<String, TrackError> {
    let bytes = read_capped(path, max_bytes, what)?;
    String::from_utf8(bytes).map_err(|e| {
        let at = e.utf8_error().valid_up_to();
        let bytes = e.as_bytes();
        let before = &bytes[..at];
        let line = before.iter().filter(|&&b| b == b'\n').count() + 1;
        let line_start = before
            .iter()
            .rposition(|&b| b == b'\n')
            .map_or(0, |k| k + 1);
        TrackError::Encoding {
            path: path.display().to_string(),
            byte: bytes[at],
            line,
            column: at - line_start + 1,
        }
    })
}

/// A wall polyline, meters, oriented with the drivable area on its left.
#[derive(Clone, Debug, PartialEq)]
pub struct Wall {
    /// Vertices in order.
    pub points: Vec<Vector>,
    /// Whether the last vertex connects back to the first.
    pub closed: bool,
}

/// The projection of a point onto the centerline.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Projection {
    /// Arc length from the start line along the centerline, meters, in `[0, length)`.
    pub s_m: f64,
    /// Signed distance from the centerline (positive = left of the driving direction), meters.
    pub lateral_m: f32,
    /// Index of the centerline segment the point projects onto.
    pub segment: usize,
    /// Unit tangent of the centerline there (driving direction).
    pub tangent: Vector,
}

/// A closed racing circuit.
#[derive(Clone, Debug)]
pub struct Track {
    /// Short name (file stem for shipped tracks).
    pub name: String,
    /// One-line description.
    pub description: String,
    /// Centerline vertices in driving order; implicitly closed (last connects to first).
    pub centerline: Vec<Vector>,
    /// Distance from the centerline to the right wall at each vertex, meters.
    pub width_right: Vec<f32>,
    /// Distance from the centerline to the left wall at each vertex, meters.
    pub width_left: Vec<f32>,
    /// Wall polylines.
    pub walls: Vec<Wall>,
    segments: Vec<Segment>,
    grid: SegmentGrid,
    /// Cumulative arc length at each centerline vertex (`cum_s[0] == 0`), plus the total at the end.
    cum_s: Vec<f64>,
}

impl Track {
    /// Builds a track from its parts, validating them: at least 3 points, coordinates finite
    /// and within ±[`checks::MAX_COORDINATE_M`], no coinciding neighbours, widths positive with
    /// a total of at least [`checks::MIN_TRACK_WIDTH_M`], a length of at least
    /// [`checks::MIN_LENGTH_M`], and walls present, near every centerline point
    /// ([`checks::check_walls_near`]).
    ///
    /// # Errors
    /// [`TrackError::Geometry`] or [`TrackError::OutOfRange`] naming the first part that fails.
    pub fn from_parts(
        name: impl Into<String>,
        description: impl Into<String>,
        centerline: Vec<Vector>,
        width_right: Vec<f32>,
        width_left: Vec<f32>,
        walls: Vec<Wall>,
    ) -> Result<Track, TrackError> {
        let n = centerline.len();
        if n < 3 {
            return Err(TrackError::Geometry(format!(
                "centerline has {n} points; a closed circuit needs at least 3"
            )));
        }
        if width_right.len() != n || width_left.len() != n {
            return Err(TrackError::Geometry(format!(
                "centerline has {n} points but {} right widths and {} left widths",
                width_right.len(),
                width_left.len()
            )));
        }
        let in_bounds = |p: &Vector| coordinate_ok(p.x as f64) && coordinate_ok(p.y as f64);
        if let Some((i, p)) = centerline.iter().enumerate().find(|(_, p)| !in_bounds(p)) {
            return Err(TrackError::OutOfRange(point_bound_message(
                &format!("centerline point {i}"),
                p.x as f64,
                p.y as f64,
            )));
        }
        for (i, (&r, &l)) in width_right.iter().zip(&width_left).enumerate() {
            let ok = |w: f32| w.is_finite() && w > 0.0 && w as f64 <= MAX_COORDINATE_M;
            if !(ok(r) && ok(l)) {
                return Err(TrackError::Geometry(format!(
                    "widths at centerline point {i} must be positive, finite and at most {MAX_COORDINATE_M} m, got right {r:?}, left {l:?}"
                )));
            }
            if ((r + l) as f64) < MIN_TRACK_WIDTH_M {
                return Err(TrackError::Geometry(format!(
                    "the track is {} m wide at centerline point {i} (right {r} + left {l}); a drivable track is at least {MIN_TRACK_WIDTH_M} m wide",
                    r + l
                )));
            }
        }
        let mut cum_s = Vec::with_capacity(n + 1);
        cum_s.push(0.0f64);
        for i in 0..n {
            let d = (centerline[(i + 1) % n] - centerline[i]).length() as f64;
            if d <= 0.0 {
                return Err(TrackError::Geometry(format!(
                    "centerline points {i} and {} coincide at ({}, {})",
                    (i + 1) % n,
                    centerline[i].x,
                    centerline[i].y
                )));
            }
            cum_s.push(cum_s[i] + d);
        }
        if cum_s[n] < MIN_LENGTH_M {
            return Err(TrackError::Geometry(format!(
                "the centerline is {} m long; a drivable circuit is at least {MIN_LENGTH_M} m long",
                cum_s[n]
            )));
        }
        let mut segments = Vec::new();
        for (w, wall) in walls.iter().enumerate() {
            let m = wall.points.len();
            if m < 2 {
                return Err(TrackError::Geometry(format!(
                    "wall {w} has {m} points; a wall needs at least 2"
                )));
            }
            if let Some((i, p)) = wall.points.iter().enumerate().find(|(_, p)| !in_bounds(p)) {
                return Err(TrackError::OutOfRange(point_bound_message(
                    &format!("point {i} of wall {w}"),
                    p.x as f64,
                    p.y as f64,
                )));
            }
            let count = if wall.closed { m } else { m - 1 };
            for i in 0..count {
                let (a, b) = (wall.points[i], wall.points[(i + 1) % m]);
                if a != b {
                    segments.push(Segment::new(a, b));
                }
            }
        }
        if segments.is_empty() {
            return Err(TrackError::Geometry("track has no wall segments".into()));
        }
        let grid = SegmentGrid::new(&segments, grid_cell_m(&segments), GRID_PAD_M, 0.0);
        let track = Track {
            name: name.into(),
            description: description.into(),
            centerline,
            width_right,
            width_left,
            walls,
            segments,
            grid,
            cum_s,
        };
        checks::check_walls_near(&track)?;
        Ok(track)
    }

    /// Centerline length, meters.
    pub fn length_m(&self) -> f64 {
        self.cum_s[self.centerline.len()]
    }

    /// All wall segments (the walls flattened).
    pub fn segments(&self) -> &[Segment] {
        &self.segments
    }

    /// Broad-phase grid over [`Track::segments`].
    pub fn grid(&self) -> &SegmentGrid {
        &self.grid
    }

    /// Arc length at centerline vertex `i`, meters.
    pub fn vertex_s(&self, i: usize) -> f64 {
        self.cum_s[i]
    }

    fn project_on_segment(&self, p: Vector, i: usize) -> (f32, Projection) {
        let n = self.centerline.len();
        let a = self.centerline[i];
        let b = self.centerline[(i + 1) % n];
        let e = b - a;
        let len = e.length();
        let t = ((p - a).dot(e) / (len * len)).clamp(0.0, 1.0);
        let q = a + e * t;
        let tangent = e / len;
        let d = p - q;
        let lateral = tangent.x * d.y - tangent.y * d.x;
        let s = self.cum_s[i] + (t * len) as f64;
        let s = if s >= self.length_m() {
            s - self.length_m()
        } else {
            s
        };
        (
            d.length_squared(),
            Projection {
                s_m: s,
                lateral_m: lateral,
                segment: i,
                tangent,
            },
        )
    }

    /// Projects `p` onto the centerline (the nearest point, searching every segment). Never
    /// panics: a non-finite point, or one so far out that squared distances overflow f32, gets
    /// segment 0; callers validate positions with [`checks::check_point`].
    pub fn project(&self, p: Vector) -> Projection {
        let mut best = self.project_on_segment(p, 0);
        for i in 1..self.centerline.len() {
            let (d2, pr) = self.project_on_segment(p, i);
            if d2 < best.0 {
                best = (d2, pr);
            }
        }
        best.1
    }

    /// Projects `p` onto the centerline searching only `window` segments either
    /// side of `hint` (the previous step's segment): O(window) per call, and it
    /// cannot jump to a nearby but distant part of the circuit.
    pub fn project_near(&self, p: Vector, hint: usize, window: usize) -> Projection {
        let n = self.centerline.len();
        if window >= n / 2 {
            return self.project(p);
        }
        // Segments hint - window ..= hint + window, mod n (n > 2 window here).
        let first = (hint % n + n - window) % n;
        let mut best = self.project_on_segment(p, first);
        for k in 1..=2 * window {
            let (d2, pr) = self.project_on_segment(p, (first + k) % n);
            if d2 < best.0 {
                best = (d2, pr);
            }
        }
        best.1
    }

    /// Index of the centerline segment holding arc length `s` (in `[0, length]`), found by
    /// bisection; a non-finite `s` gives segment 0.
    fn segment_at(&self, s: f64) -> usize {
        let n = self.centerline.len();
        match self.cum_s.binary_search_by(|v| v.total_cmp(&s)) {
            Ok(i) => i.min(n - 1),
            Err(i) => i.saturating_sub(1).min(n - 1),
        }
    }

    /// `s_m` wrapped into `[0, length)`; 0 for a non-finite `s_m`.
    fn wrap_s(&self, s_m: f64) -> f64 {
        if s_m.is_finite() {
            s_m.rem_euclid(self.length_m())
        } else {
            0.0
        }
    }

    /// Point and heading (radians) on the centerline at arc length `s_m` (wrapped; a
    /// non-finite `s_m` gives the start line).
    pub fn pose_at(&self, s_m: f64) -> (Vector, f32) {
        let s = self.wrap_s(s_m);
        let n = self.centerline.len();
        let i = self.segment_at(s);
        let a = self.centerline[i];
        let b = self.centerline[(i + 1) % n];
        let seg = self.cum_s[i + 1] - self.cum_s[i];
        let t = ((s - self.cum_s[i]) / seg) as f32;
        let e = b - a;
        (a + e * t, e.y.atan2(e.x))
    }

    /// How far `p` lies outside the track's edges, meters (0 on the track): its distance from
    /// the centerline beyond the width on its side at its projection (the nearest centerline
    /// point), and the projection.
    pub fn outside_m(&self, p: Vector) -> (f32, Projection) {
        let pr = self.project(p);
        let (wr, wl) = self.widths_at(pr.s_m);
        let beyond = if pr.lateral_m >= 0.0 {
            pr.lateral_m - wl
        } else {
            -pr.lateral_m - wr
        };
        (beyond.max(0.0), pr)
    }

    /// Right and left widths at arc length `s_m`, interpolated, meters (wrapped; a non-finite
    /// `s_m` gives the start line).
    pub fn widths_at(&self, s_m: f64) -> (f32, f32) {
        let s = self.wrap_s(s_m);
        let n = self.centerline.len();
        let i = self.segment_at(s);
        let t = ((s - self.cum_s[i]) / (self.cum_s[i + 1] - self.cum_s[i])) as f32;
        let j = (i + 1) % n;
        (
            self.width_right[i] + t * (self.width_right[j] - self.width_right[i]),
            self.width_left[i] + t * (self.width_left[j] - self.width_left[i]),
        )
    }
}

pub mod checks;
pub mod contour;
pub mod crossing;
pub mod f1tenth;
pub mod format;
pub mod image;
pub mod loops;
pub mod offset;
pub mod shipped;

pub use shipped::list_shipped;

impl Track {
    /// Loads a track from a shipped name, a `.toml` track file, a `.csv` centerline
    /// (F1TENTH `x_m, y_m, w_tr_right_m, w_tr_left_m`) or a `.yaml` ROS map.
    ///
    /// # Errors
    /// [`TrackError::UnknownTrack`] for a name that is neither shipped nor a file of these
    /// kinds (it lists the shipped ones); the errors of reading and parsing the file.
    pub fn load(name_or_path: &str) -> Result<Track, TrackError> {
        if let Some(text) = shipped::shipped_source(name_or_path) {
            return format::parse_toml(text, name_or_path);
        }
        let path = std::path::Path::new(name_or_path);
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase());
        match ext.as_deref() {
            Some("toml") => {
                let text = read_text(path, MAX_TRACK_TEXT_BYTES, "track TOML")?;
                let stem = path
                    .file_stem()
                    .map(|s| s.to_string_lossy().into_owned())
                    .unwrap_or_default();
                format::parse_toml(&text, &stem)
            }
            Some("csv") => f1tenth::load_centerline_csv(path),
            Some("yaml" | "yml") => f1tenth::load_map(path),
            _ => Err(TrackError::UnknownTrack {
                name: name_or_path.to_string(),
                available: format!(
                    "{} (or a path to a .toml, .csv or .yaml file)",
                    list_shipped().join(", ")
                ),
            }),
        }
    }
}
