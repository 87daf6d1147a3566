//! Error types. Every message names the offending value and what is allowed.

use thiserror::Error;

/// A track file or track description that cannot be turned into a valid circuit.
/// Non-exhaustive: new kinds of failure may be added; match with a wildcard arm.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum TrackError {
    /// The file could not be read.
    #[error("cannot read track file {path}: {source}")]
    Io {
        /// Path that failed.
        path: String,
        /// Underlying I/O error.
        source: std::io::Error,
    },
    /// The file is not UTF-8 text.
    #[error("cannot read track file {path}: it is not UTF-8 text (invalid byte 0x{byte:02x} at line {line}, column {column}); save it as UTF-8")]
    Encoding {
        /// Path of the file.
        path: String,
        /// The first byte that is not valid UTF-8.
        byte: u8,
        /// 1-based line of that byte.
        line: usize,
        /// 1-based column (in bytes) of that byte.
        column: usize,
    },
    /// The file's content does not follow its format.
    #[error("cannot parse {what}: {message}")]
    Parse {
        /// What was being parsed (a file name or a format name).
        what: String,
        /// What was wrong, with the offending value.
        message: String,
    },
    /// The geometry is parsed but not a valid closed circuit.
    #[error("invalid track geometry: {0}")]
    Geometry(String),
    /// A coordinate or magnitude outside its documented bound (see [`crate::track::checks`]).
    #[error("out of range: {0}")]
    OutOfRange(String),
    /// No shipped track has this name.
    #[error("unknown track {name:?}; shipped tracks are: {available}")]
    UnknownTrack {
        /// The name asked for.
        name: String,
        /// Comma-separated list of the names that exist.
        available: String,
    },
}

/// An invalid configuration, action or call on the simulator.
/// Non-exhaustive: new kinds of failure may be added; match with a wildcard arm.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum SimError {
    /// A track error surfaced while building a simulator.
    #[error(transparent)]
    Track(#[from] TrackError),
    /// A configuration value outside its allowed range.
    #[error("invalid config: {0}")]
    Config(String),
    /// An action that cannot be applied (NaN, infinite, wrong length).
    #[error("invalid action: {0}")]
    Action(String),
    /// A step of an environment whose episode ended, with autoreset disabled.
    #[error("reset needed: {0}")]
    ResetNeeded(String),
    /// A long build stopped because its caller asked (Ctrl-C; see [`crate::interrupt`]).
    #[error("interrupted while building the simulator")]
    Interrupted,
    /// A caller-provided buffer or array of the wrong size.
    #[error("invalid buffer: {0}")]
    Buffer(String),
    /// A physics step left a car's state outside the range the simulator represents (a NaN,
    /// an infinity, or a value outside the bounds of the `state` observation): the step is
    /// refused and its episode is over. The message names the environment, the car and its
    /// state.
    #[error("state not finite: {0}")]
    NonFinite(String),
    /// A name (scenario, sensor, driver, start, collision mode, option key...) that is not one
    /// of the allowed ones.
    #[error("unknown {what} {name:?}; allowed: {}", allowed.join(", "))]
    UnknownName {
        /// What kind of name it is ("scenario", "sensor", "reward term"...).
        what: &'static str,
        /// The name given.
        name: String,
        /// Every name accepted.
        allowed: &'static [&'static str],
    },
}

impl SimError {
    /// This error as raised by environment `index` of a batch: a [`SimError::NonFinite`]
    /// message gets the environment's index in front; other errors are unchanged.
    pub fn in_env(self, index: usize) -> SimError {
        match self {
            SimError::NonFinite(m) => SimError::NonFinite(format!("env {index}: {m}")),
            other => other,
        }
    }

    /// The error for `name`, which is not one of the `allowed` names of a `what`.
    pub fn unknown(what: &'static str, name: &str, allowed: &'static [&'static str]) -> SimError {
        SimError::UnknownName {
            what,
            name: name.to_string(),
            allowed,
        }
    }
}
