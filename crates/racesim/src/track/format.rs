//! racesim's own track format (TOML), documented in `tracks/README.md`.
//!
//! ```toml
//! name = "training"
//! description = "One line about the circuit."
//! walls = "offset"            # optional: "offset" (default) or "explicit"
//! centerline = [              # [x_m, y_m, w_right_m, w_left_m], driving order, implicitly closed
//!     [0.0, 0.0, 1.0, 1.0],
//!     # ...
//! ]
//! [[wall]]                    # optional extra walls (obstacles, pit wall), drivable area on the left
//! points = [[1.0, 2.0], [3.0, 2.0]]
//! closed = false
//! ```

use super::checks::{check_allocatable, coordinate_ok, MAX_COORDINATE_M, TOML_BYTES_PER_BYTE};
use super::offset::{to_f32, Centerline};
use super::{Track, Wall};
use crate::error::TrackError;
use serde::Deserialize;

/// How the walls of a TOML track are made.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum WallMode {
    /// Offset the centerline by its widths (plus any `[[wall]]` tables).
    #[default]
    Offset,
    /// Only the `[[wall]]` tables.
    Explicit,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TrackFile {
    name: Option<String>,
    #[serde(default)]
    description: String,
    #[serde(default)]
    walls: WallMode,
    centerline: Vec<[f64; 4]>,
    #[serde(default)]
    wall: Vec<WallTable>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct WallTable {
    points: Vec<[f64; 2]>,
    #[serde(default)]
    closed: bool,
}

/// Parses a TOML track; `name_hint` names it when the file has no `name` key and is used in
/// error messages.
///
/// # Errors
/// [`TrackError::Parse`] for TOML that is not a track file; the errors of building the track.
pub fn parse_toml(text: &str, name_hint: &str) -> Result<Track, TrackError> {
    let what = format!("track TOML {name_hint:?}");
    check_allocatable(
        TOML_BYTES_PER_BYTE * text.len() as u64,
        &format!("parsing {what} ({} bytes)", text.len()),
    )?;
    let file: TrackFile = toml::from_str(text).map_err(|e| TrackError::Parse {
        what: what.clone(),
        message: e.to_string(),
    })?;
    let centerline = Centerline::from_rows(&file.centerline, &what)?;
    let mut walls = Vec::with_capacity(file.wall.len());
    for (k, w) in file.wall.iter().enumerate() {
        if let Some(p) = w
            .points
            .iter()
            .find(|p| !(coordinate_ok(p[0]) && coordinate_ok(p[1])))
        {
            return Err(TrackError::Parse {
                what: what.clone(),
                message: format!(
                    "wall {k} has the point {p:?}; coordinates must be finite and within +-{MAX_COORDINATE_M} m"
                ),
            });
        }
        if w.points.len() < 2 {
            return Err(TrackError::Parse {
                what: what.clone(),
                message: format!(
                    "wall {k} has {} points; a wall needs at least 2",
                    w.points.len()
                ),
            });
        }
        walls.push(Wall {
            points: w.points.iter().map(|&p| to_f32(p)).collect(),
            closed: w.closed,
        });
    }
    if file.walls == WallMode::Explicit && walls.is_empty() {
        return Err(TrackError::Parse {
            what,
            message: "walls = \"explicit\" but the file has no [[wall]] tables".into(),
        });
    }
    let name = file.name.unwrap_or_else(|| name_hint.to_string());
    centerline.into_track(
        name,
        file.description,
        file.walls == WallMode::Offset,
        walls,
    )
}
