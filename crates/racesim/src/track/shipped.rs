//! Tracks shipped inside the binary (`tracks/*.toml`, embedded with `include_str!`).

use super::format::parse_toml;
use super::Track;
use crate::error::TrackError;

/// Name and TOML text of every shipped track.
const SHIPPED: [(&str, &str); 4] = [
    ("training", include_str!("../../../../tracks/training.toml")),
    (
        "head_to_head",
        include_str!("../../../../tracks/head_to_head.toml"),
    ),
    (
        "oval_chicane",
        include_str!("../../../../tracks/oval_chicane.toml"),
    ),
    (
        "technical",
        include_str!("../../../../tracks/technical.toml"),
    ),
];

/// Names of the shipped tracks.
pub fn list_shipped() -> Vec<&'static str> {
    SHIPPED.iter().map(|(n, _)| *n).collect()
}

/// TOML source of the shipped track `name`, if there is one.
pub fn shipped_source(name: &str) -> Option<&'static str> {
    SHIPPED.iter().find(|(n, _)| *n == name).map(|(_, t)| *t)
}

impl Track {
    /// The shipped track `name`; [`TrackError::UnknownTrack`] lists the names that exist.
    ///
    /// # Errors
    /// [`TrackError::UnknownTrack`] for a name that is not shipped.
    pub fn shipped(name: &str) -> Result<Track, TrackError> {
        match shipped_source(name) {
            Some(text) => parse_toml(text, name),
            None => Err(TrackError::UnknownTrack {
                name: name.to_string(),
                available: list_shipped().join(", "),
            }),
        }
    }
}
