//! Tracks: a closed centerline with widths, and the walls that bound it.
//!
//! Built once, then shared read-only (`Arc<Track>`) by every environment.

use crate::error::TrackError;
use crate::geometry::{Segment, SegmentGrid};
use parry2d::math::Vector;

/// Cell size of the track's collision broad-phase grid, meters.
pub const GRID_CELL_M: f32 = 1.0;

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
    /// Builds a track from its parts, validating them (finite, closed, widths positive, walls present).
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
        for (i, p) in centerline.iter().enumerate() {
            if !p.is_finite() {
                return Err(TrackError::Geometry(format!(
                    "centerline point {i} is not finite: ({}, {})",
                    p.x, p.y
                )));
            }
        }
        for (i, (&r, &l)) in width_right.iter().zip(&width_left).enumerate() {
            if !(r.is_finite() && l.is_finite() && r > 0.0 && l > 0.0) {
                return Err(TrackError::Geometry(format!(
                    "widths at centerline point {i} must be positive and finite, got right {r}, left {l}"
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
        let mut segments = Vec::new();
        for (w, wall) in walls.iter().enumerate() {
            let m = wall.points.len();
            if m < 2 {
                return Err(TrackError::Geometry(format!(
                    "wall {w} has {m} points; a wall needs at least 2"
                )));
            }
            if let Some(p) = wall.points.iter().find(|p| !p.is_finite()) {
                return Err(TrackError::Geometry(format!(
                    "wall {w} has a non-finite point ({}, {})",
                    p.x, p.y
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
        let grid = SegmentGrid::new(&segments, GRID_CELL_M, 1.0, 0.0);
        Ok(Track {
            name: name.into(),
            description: description.into(),
            centerline,
            width_right,
            width_left,
            walls,
            segments,
            grid,
            cum_s,
        })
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

    /// Projects `p` onto the centerline (the nearest point, searching every segment).
    pub fn project(&self, p: Vector) -> Projection {
        let mut best = (f32::MAX, None);
        for i in 0..self.centerline.len() {
            let (d2, pr) = self.project_on_segment(p, i);
            if d2 < best.0 {
                best = (d2, Some(pr));
            }
        }
        best.1.expect("a track has at least 3 centerline segments")
    }

    /// Projects `p` onto the centerline searching only `window` segments either
    /// side of `hint` (the previous step's segment): O(window) per call, and it
    /// cannot jump to a nearby but distant part of the circuit.
    pub fn project_near(&self, p: Vector, hint: usize, window: usize) -> Projection {
        let n = self.centerline.len();
        if 2 * window + 1 >= n {
            return self.project(p);
        }
        let mut best = (f32::MAX, None);
        for k in 0..=2 * window {
            let i = (hint + n + k - window) % n;
            let (d2, pr) = self.project_on_segment(p, i);
            if d2 < best.0 {
                best = (d2, Some(pr));
            }
        }
        best.1.expect("window is non-empty")
    }

    /// Point and heading (radians) on the centerline at arc length `s_m` (wrapped).
    pub fn pose_at(&self, s_m: f64) -> (Vector, f32) {
        let len = self.length_m();
        let s = s_m.rem_euclid(len);
        let n = self.centerline.len();
        let i = match self.cum_s.binary_search_by(|v| v.partial_cmp(&s).unwrap()) {
            Ok(i) => i.min(n - 1),
            Err(i) => i.saturating_sub(1).min(n - 1),
        };
        let a = self.centerline[i];
        let b = self.centerline[(i + 1) % n];
        let seg = self.cum_s[i + 1] - self.cum_s[i];
        let t = ((s - self.cum_s[i]) / seg) as f32;
        let e = b - a;
        (a + e * t, e.y.atan2(e.x))
    }

    /// Right and left widths at arc length `s_m`, interpolated, meters.
    pub fn widths_at(&self, s_m: f64) -> (f32, f32) {
        let len = self.length_m();
        let s = s_m.rem_euclid(len);
        let n = self.centerline.len();
        let i = match self.cum_s.binary_search_by(|v| v.partial_cmp(&s).unwrap()) {
            Ok(i) => i.min(n - 1),
            Err(i) => i.saturating_sub(1).min(n - 1),
        };
        let t = ((s - self.cum_s[i]) / (self.cum_s[i + 1] - self.cum_s[i])) as f32;
        let j = (i + 1) % n;
        (
            self.width_right[i] + t * (self.width_right[j] - self.width_right[i]),
            self.width_left[i] + t * (self.width_left[j] - self.width_left[i]),
        )
    }
}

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
                let text = std::fs::read_to_string(path).map_err(|source| TrackError::Io {
                    path: name_or_path.to_string(),
                    source,
                })?;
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
