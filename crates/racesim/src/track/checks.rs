//! What a drivable circuit is: the bounds on magnitudes at every track entry point, and the
//! checks that refuse what cannot be driven, naming why (documented in `tracks/README.md`).

use super::crossing::{crossing, lerp, CellIndex};
use super::offset::{offset_curve, Side, P64};
use super::Track;
use crate::error::TrackError;
use parry2d::math::Vector;

/// Largest coordinate magnitude accepted anywhere on a track (centerline and wall points,
/// map origins and extents, positions asked of a track), meters. The simulator is f32, which
/// still resolves 8 mm at this distance from the origin.
pub const MAX_COORDINATE_M: f64 = 1e5;
/// Largest arc length magnitude a pose may be asked at, meters: 10,000 laps of a 100 km
/// circuit, where f64 still resolves 0.2 um (at 1e300 m it resolves nothing within a lap).
pub const MAX_ARC_LENGTH_M: f64 = 1e9;
/// Shortest centerline accepted, meters: a shorter loop cannot hold a car.
pub const MIN_LENGTH_M: f64 = 1.0;
/// Narrowest total width (right plus left) accepted at any centerline point, meters:
/// narrower than any car racesim models (the F1TENTH car is 0.31 m wide).
pub const MIN_TRACK_WIDTH_M: f64 = 0.1;
/// Finest map resolution accepted, meters per pixel (finer collapses to f32 rounding).
pub const MIN_MAP_RESOLUTION_M: f64 = 1e-4;
/// Coarsest map resolution accepted, meters per pixel (F1TENTH maps use 0.05; a coarser
/// value is almost always a typo that would blow a small map up to kilometers).
pub const MAX_MAP_RESOLUTION_M: f64 = 1.0;
/// Largest magnitude of a map origin's yaw, radians.
pub const MAX_MAP_YAW_RAD: f64 = std::f64::consts::TAU;
/// Most cells of a track's collision broad-phase grid; a larger track gets coarser cells.
pub const MAX_GRID_CELLS: usize = 1 << 20;
/// Most (cell, segment) entries of that grid; long diagonal walls get coarser cells.
pub const MAX_GRID_ENTRIES: usize = 1 << 24;
/// Most centerline points a track may have: a 50 km circuit at 5 cm spacing (the F1TENTH
/// centerlines have 500 to 3,000). Loading builds several indexes per point, so this also
/// bounds what loading a track allocates.
pub const MAX_CENTERLINE_POINTS: usize = 1 << 20;
/// Memory loading a track needs per centerline point at its peak, bytes: measured 540 (a 1M
/// point centerline peaked at 580 MB: offsets, loop removal, crossing indexes, the track),
/// doubled. Loading asks for this much first ([`crate::memory::allocatable`]).
pub const TRACK_BYTES_PER_POINT: u64 = 1024;
/// Memory parsing a track TOML needs per byte of text, bytes: measured 17.5 (the parsed
/// document), doubled.
pub const TOML_BYTES_PER_BYTE: u64 = 36;
/// Memory decoding a map image and tracing its walls needs per pixel, bytes: the decoded rows
/// (up to 8, 16-bit RGBA), the gray values (4), the occupancy (1) and the contours, with room.
pub const IMAGE_BYTES_PER_PIXEL: u64 = 32;

/// Refuses a build of `bytes` that cannot be allocated now ([`crate::memory::allocatable`]);
/// `what` says what needs it.
///
/// # Errors
/// [`TrackError::OutOfRange`] saying what needs the memory and why it cannot be had.
pub fn check_allocatable(bytes: u64, what: &str) -> Result<(), TrackError> {
    crate::memory::allocatable(bytes)
        .map_err(|why| TrackError::OutOfRange(format!("{what} needs {why}")))
}
/// Largest track text file read (TOML track, centerline CSV), bytes: room for
/// [`MAX_CENTERLINE_POINTS`] rows of four 25-digit numbers with comments.
pub const MAX_TRACK_TEXT_BYTES: u64 = 128 << 20;
/// Largest map YAML read, bytes: a ROS map YAML is six short keys (about 200 bytes).
pub const MAX_MAP_YAML_BYTES: u64 = 1 << 20;
/// Largest map image file read, bytes: the largest image [`super::image::MAX_PIXELS`]
/// allows as uncompressed 16-bit RGBA (8 bytes per pixel).
pub const MAX_MAP_IMAGE_BYTES: u64 = 8 * super::image::MAX_PIXELS as u64;

/// Whether `v` is a finite coordinate within ±[`MAX_COORDINATE_M`].
pub fn coordinate_ok(v: f64) -> bool {
    v.is_finite() && v.abs() <= MAX_COORDINATE_M
}

/// The message for a point outside the bounds: `what` names it.
pub fn point_bound_message(what: &str, x: f64, y: f64) -> String {
    format!(
        "{what} ({x:?}, {y:?}) is outside the coordinate bounds: x and y must be finite and within \
         +-{MAX_COORDINATE_M} m"
    )
}

/// Checks that `(x, y)` is finite and within ±[`MAX_COORDINATE_M`]; `what` names it in the
/// error (for example "position of car 0").
///
/// # Errors
/// [`TrackError::OutOfRange`] naming the point.
pub fn check_point(x: f64, y: f64, what: &str) -> Result<(), TrackError> {
    if coordinate_ok(x) && coordinate_ok(y) {
        Ok(())
    } else {
        Err(TrackError::OutOfRange(point_bound_message(what, x, y)))
    }
}

fn ring_segments(pts: &[P64]) -> Vec<(P64, P64)> {
    let n = pts.len();
    (0..n).map(|i| (pts[i], pts[(i + 1) % n])).collect()
}

fn fmt_point(p: P64) -> String {
    format!("({:.3}, {:.3})", p[0], p[1])
}

/// The first crossing (in order of `a`'s segments) of a segment of `a` with one of `index`'s
/// `b` segments: `(i, j, point)`; `skip(i, j)` excludes pairs.
fn first_crossing(
    a: &[(P64, P64)],
    b: &[(P64, P64)],
    index: &mut CellIndex,
    skip: impl Fn(usize, usize) -> bool,
) -> Option<(usize, usize, P64)> {
    let mut candidates = Vec::new();
    for (i, &(p, q)) in a.iter().enumerate() {
        let mut best: Option<(f64, usize)> = None;
        index.candidates(p, q, &mut candidates);
        for &j in &candidates {
            let j = j as usize;
            if skip(i, j) {
                continue;
            }
            let (c, d) = b[j];
            if let Some(t) = crossing(p, q, c, d) {
                if best.is_none_or(|(bt, bj)| t < bt || (t == bt && j < bj)) {
                    best = Some((t, j));
                }
            }
        }
        if let Some((t, j)) = best {
            return Some((i, j, lerp(p, q, t)));
        }
    }
    None
}

/// Fraction of its width by which a wall must clear each centerline point, measured along the
/// point's normal, on a track with offset walls.
pub const MIN_CLEARANCE_WIDTHS: f64 = 0.5;

/// Checks a circuit whose two walls are offset from its centerline (`right` and `left`, loops
/// already removed; `width_right`, `width_left` per centerline point): the centerline does not
/// cross itself, the walls do not cross each other, the centerline crosses neither, and along
/// each point's normal no wall comes closer than [`MIN_CLEARANCE_WIDTHS`] of the width there
/// (which two parts of the track closer than their widths fail). Near-linear in the points.
///
/// # Errors
/// [`TrackError::Geometry`] naming the crossing or the point where a wall comes too close.
pub fn check_offset_circuit(
    centerline: &[P64],
    width_right: &[f64],
    width_left: &[f64],
    right: &[P64],
    left: &[P64],
) -> Result<(), TrackError> {
    let cl = ring_segments(centerline);
    let n = cl.len();
    let mut index = CellIndex::new(&cl);
    if let Some((i, j, x)) = first_crossing(&cl, &cl, &mut index, |i, j| {
        j <= i + 1 || (i == 0 && j == n - 1)
    }) {
        return Err(TrackError::Geometry(format!(
            "the centerline crosses itself at {} (its segments {i} and {j}); offset walls would \
             cut through the track there (a circuit that crosses itself needs walls = \"explicit\")",
            fmt_point(x)
        )));
    }
    let (rs, ls) = (ring_segments(right), ring_segments(left));
    let mut left_index = CellIndex::new(&ls);
    if let Some((i, j, x)) = first_crossing(&rs, &ls, &mut left_index, |_, _| false) {
        return Err(TrackError::Geometry(format!(
            "the right and left walls cross at {} (right wall segment {i}, left wall segment {j}): \
             two parts of the track are closer than their widths there",
            fmt_point(x)
        )));
    }
    let walls: Vec<(P64, P64)> = rs.iter().chain(&ls).copied().collect();
    let mut wall_index = CellIndex::new(&walls);
    if let Some((i, j, x)) = first_crossing(&cl, &walls, &mut wall_index, |_, _| false) {
        let side = if j < rs.len() { "right" } else { "left" };
        return Err(TrackError::Geometry(format!(
            "the centerline crosses the {side} wall at {} (centerline segment {i}): the widths of \
             another part of the track reach over it",
            fmt_point(x)
        )));
    }
    // Ribs are far longer than wall segments: file the walls in cells of a quarter rib.
    let mean_width = width_right.iter().chain(width_left).sum::<f64>() / (2 * n).max(1) as f64;
    let mut rib_index = CellIndex::with_min_cell(&walls, 0.25 * MIN_CLEARANCE_WIDTHS * mean_width);
    for (side, widths) in [(Side::Right, width_right), (Side::Left, width_left)] {
        let reach: Vec<f64> = widths.iter().map(|w| MIN_CLEARANCE_WIDTHS * w).collect();
        let mut ends = offset_curve(centerline, &reach, side);
        if side == Side::Left {
            ends.reverse();
        }
        let ribs: Vec<(P64, P64)> = centerline.iter().copied().zip(ends).collect();
        if let Some((i, _, x)) = first_crossing(&ribs, &walls, &mut rib_index, |_, _| false) {
            let p = centerline[i];
            return Err(TrackError::Geometry(format!(
                "a wall comes within {:.3} m of centerline point {i} at {} on its {} side, less \
                 than {MIN_CLEARANCE_WIDTHS} of the width there ({} m): two parts of the track \
                 overlap",
                (x[0] - p[0]).hypot(x[1] - p[1]),
                fmt_point(p),
                if side == Side::Right { "right" } else { "left" },
                widths[i]
            )));
        }
    }
    Ok(())
}

/// Farthest the nearest wall may be from a centerline point, in track widths (right plus left
/// width there). Any corridor the widths describe has a wall within one width of its
/// centerline, the crossing of a figure eight 0.71 widths from its center; walls farther than
/// two widths away are not this track's walls (or the widths do not describe them), and a
/// car could never touch them.
pub const MAX_WALL_DISTANCE_WIDTHS: f64 = 2.0;

/// Whether a wall segment comes within `reach` of `p`: the grid cells in rings of growing
/// distance around `p`'s cell, so a near wall is found after a few cells.
fn wall_within(track: &Track, p: Vector, reach: f32) -> bool {
    let grid = track.grid();
    let (cx, cy) = grid.cell_clamped(p);
    let (cx, cy, nx, ny) = (cx as i64, cy as i64, grid.nx as i64, grid.ny as i64);
    let hit = |x: i64, y: i64| {
        (0..nx).contains(&x)
            && (0..ny).contains(&y)
            && grid
                .cell((y * nx + x) as usize)
                .iter()
                .any(|&k| track.segments()[k as usize].distance_squared(p) <= reach * reach)
    };
    let rings = ((reach / grid.cell_m).ceil() as i64 + 1).min(nx.max(ny));
    for r in 0..=rings {
        let row = |y: i64| (cx - r..=cx + r).any(|x| hit(x, y));
        let column = |x: i64| (cy - r + 1..cy + r).any(|y| hit(x, y));
        if row(cy - r) || (r > 0 && (row(cy + r) || column(cx - r) || column(cx + r))) {
            return true;
        }
    }
    false
}

/// Checks that a wall lies within [`MAX_WALL_DISTANCE_WIDTHS`] track widths of every
/// centerline point (walls given explicitly, or a map's, can be anywhere).
///
/// # Errors
/// [`TrackError::Geometry`] naming the first centerline point with no wall near it.
pub fn check_walls_near(track: &Track) -> Result<(), TrackError> {
    for (i, &p) in track.centerline.iter().enumerate() {
        let width = (track.width_right[i] + track.width_left[i]) as f64;
        let reach = (MAX_WALL_DISTANCE_WIDTHS * width) as f32;
        if !wall_within(track, p, reach) {
            return Err(TrackError::Geometry(format!(
                "no wall comes within {reach} m of centerline point {i} at ({:.3}, {:.3}), \
                 {MAX_WALL_DISTANCE_WIDTHS} times the track's width there ({width} m): the \
                 walls do not bound this track (a car could never touch them), or its widths \
                 do not describe them",
                p.x, p.y
            )));
        }
    }
    Ok(())
}
