//! Walls from a centerline: offset by the widths, then cut out the loops a tight
//! corner folds into the offset curve. All math in f64.

use super::checks::{
    check_allocatable, check_offset_circuit, coordinate_ok, MAX_CENTERLINE_POINTS,
    MAX_COORDINATE_M, TRACK_BYTES_PER_POINT,
};
use super::{Track, Wall};
use crate::error::TrackError;
use crate::geometry::p64::sub;
pub use crate::geometry::p64::{to_f32, P64};

/// A closing gap larger than this many median spacings means the points do not form a loop.
pub const MAX_CLOSING_GAP_SPACINGS: f64 = 5.0;

/// Which side of the driving direction an offset curve lies on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    /// Right of the driving direction (keeps the centerline order).
    Right,
    /// Left of the driving direction (reversed, so the track stays on its left).
    Left,
}

/// Validated centerline rows: points with right and left widths, implicitly closed.
#[derive(Clone, Debug, PartialEq)]
pub struct Centerline {
    /// Points in driving order, meters.
    pub points: Vec<P64>,
    /// Distance to the right wall at each point, meters.
    pub width_right: Vec<f64>,
    /// Distance to the left wall at each point, meters.
    pub width_left: Vec<f64>,
}

impl Centerline {
    /// Validates rows `[x_m, y_m, w_right_m, w_left_m]` from `what` (a file or format name):
    /// finite, widths positive, at least 3 distinct points, and closed (a final point that
    /// repeats the first is dropped; a closing gap over [`MAX_CLOSING_GAP_SPACINGS`] median
    /// spacings is an error).
    ///
    /// # Errors
    /// [`TrackError::Parse`] naming the row, or [`TrackError::OutOfRange`] for a coordinate
    /// outside the bounds.
    pub fn from_rows(rows: &[[f64; 4]], what: &str) -> Result<Centerline, TrackError> {
        let parse = |message: String| TrackError::Parse {
            what: what.to_string(),
            message,
        };
        if rows.len() > MAX_CENTERLINE_POINTS {
            return Err(TrackError::OutOfRange(format!(
                "{what} has {} centerline points; a track has at most {MAX_CENTERLINE_POINTS} \
                 (a 50 km circuit at 5 cm spacing): resample the centerline",
                rows.len()
            )));
        }
        check_allocatable(
            TRACK_BYTES_PER_POINT * rows.len() as u64,
            &format!("loading {what}, {} centerline points,", rows.len()),
        )?;
        for (i, r) in rows.iter().enumerate() {
            if r.iter().any(|v| !v.is_finite()) {
                return Err(parse(format!(
                    "centerline row {i} has a non-finite value: {r:?}; all values must be finite numbers"
                )));
            }
            if !(coordinate_ok(r[0]) && coordinate_ok(r[1])) {
                return Err(parse(format!(
                    "centerline row {i} has x = {:?}, y = {:?}; coordinates must be within +-{MAX_COORDINATE_M} m",
                    r[0], r[1]
                )));
            }
            if r[2] > MAX_COORDINATE_M || r[3] > MAX_COORDINATE_M {
                return Err(parse(format!(
                    "centerline row {i} has widths right {:?} and left {:?}; widths must be at most {MAX_COORDINATE_M} m",
                    r[2], r[3]
                )));
            }
            if r[2] <= 0.0 || r[3] <= 0.0 {
                return Err(parse(format!(
                    "centerline row {i} has widths right {} and left {}; widths must be positive meters",
                    r[2], r[3]
                )));
            }
        }
        let mut rows: Vec<[f64; 4]> = rows.to_vec();
        rows.dedup_by(|b, a| a[0] == b[0] && a[1] == b[1]);
        while rows.len() > 1 {
            let (f, l) = (rows[0], rows[rows.len() - 1]);
            if f[0] == l[0] && f[1] == l[1] {
                rows.pop();
            } else {
                break;
            }
        }
        let n = rows.len();
        if n < 3 {
            return Err(parse(format!(
                "centerline has {n} distinct points; a closed circuit needs at least 3"
            )));
        }
        let dist = |a: &[f64; 4], b: &[f64; 4]| (a[0] - b[0]).hypot(a[1] - b[1]);
        let mut spacing: Vec<f64> = rows.windows(2).map(|w| dist(&w[0], &w[1])).collect();
        spacing.sort_by(f64::total_cmp);
        let median = spacing[spacing.len() / 2];
        let gap = dist(&rows[n - 1], &rows[0]);
        if gap > MAX_CLOSING_GAP_SPACINGS * median {
            return Err(parse(format!(
                "centerline is not closed: the last point ({}, {}) is {gap:.3} m from the first ({}, {}), \
                 more than {MAX_CLOSING_GAP_SPACINGS} x the median spacing {median:.3} m; list a closed loop in driving order",
                rows[n - 1][0], rows[n - 1][1], rows[0][0], rows[0][1]
            )));
        }
        Ok(Centerline {
            points: rows.iter().map(|r| [r[0], r[1]]).collect(),
            width_right: rows.iter().map(|r| r[2]).collect(),
            width_left: rows.iter().map(|r| r[3]).collect(),
        })
    }

    /// Offset curve on `side`, loops removed (see [`offset_curve`] and [`remove_loops`]).
    pub fn wall(&self, side: Side) -> Vec<P64> {
        let widths = match side {
            Side::Right => &self.width_right,
            Side::Left => &self.width_left,
        };
        remove_loops(offset_curve(&self.points, widths, side))
    }

    /// Builds a [`Track`] with the two offset walls plus `extra_walls`.
    ///
    /// # Errors
    /// [`TrackError::Geometry`] when the walls cross the centerline or each other, or come too
    /// close to it ([`crate::track::checks::check_offset_circuit`]).
    pub fn into_track(
        self,
        name: impl Into<String>,
        description: impl Into<String>,
        offset: bool,
        extra_walls: Vec<Wall>,
    ) -> Result<Track, TrackError> {
        let mut walls = Vec::with_capacity(2 + extra_walls.len());
        if offset {
            let mut sides = Vec::with_capacity(2);
            for side in [Side::Right, Side::Left] {
                let pts = self.wall(side);
                if pts.len() < 3 {
                    return Err(TrackError::Geometry(format!(
                        "the {side:?} wall collapsed to {} points after removing its loops; the widths are too large for the corners",
                        pts.len()
                    )));
                }
                walls.push(Wall {
                    points: pts.iter().map(|p| to_f32(*p)).collect(),
                    closed: true,
                });
                sides.push(pts);
            }
            check_offset_circuit(
                &self.points,
                &self.width_right,
                &self.width_left,
                &sides[0],
                &sides[1],
            )?;
        }
        walls.extend(extra_walls);
        Track::from_parts(
            name,
            description,
            self.points.iter().map(|p| to_f32(*p)).collect(),
            self.width_right.iter().map(|&w| w as f32).collect(),
            self.width_left.iter().map(|&w| w as f32).collect(),
            walls,
        )
    }
}

/// Raw offset of the closed polyline `points` by `widths` on `side`, along each vertex's
/// normal (perpendicular to the central difference `p[i+1] - p[i-1]`). The right curve keeps
/// the driving order, the left one is reversed, so the track lies on the left of both.
pub fn offset_curve(points: &[P64], widths: &[f64], side: Side) -> Vec<P64> {
    let n = points.len();
    let sign = match side {
        Side::Right => -1.0,
        Side::Left => 1.0,
    };
    let mut out: Vec<P64> = (0..n)
        .map(|i| {
            let t = sub(points[(i + 1) % n], points[(i + n - 1) % n]);
            let len = t[0].hypot(t[1]).max(f64::MIN_POSITIVE);
            let normal_left = [-t[1] / len, t[0] / len];
            let w = sign * widths[i];
            [
                points[i][0] + normal_left[0] * w,
                points[i][1] + normal_left[1] * w,
            ]
        })
        .collect();
    if side == Side::Left {
        out.reverse();
    }
    out
}

pub use super::loops::remove_loops;
