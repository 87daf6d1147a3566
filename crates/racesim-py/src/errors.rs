//! Rust errors and panics as Python exceptions.

use std::panic::{catch_unwind, AssertUnwindSafe};

use pyo3::exceptions::{PyFileNotFoundError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;

use racesim::{SimError, TrackError};

/// A simulator error as a Python exception (a bad value or name: ValueError).
pub(crate) fn sim_err(e: SimError) -> PyErr {
    match e {
        SimError::Track(t) => track_err(t),
        other => PyValueError::new_err(other.to_string()),
    }
}

/// A track error as a Python exception (a missing file: FileNotFoundError).
pub(crate) fn track_err(e: TrackError) -> PyErr {
    match e {
        TrackError::Io { .. } => PyFileNotFoundError::new_err(e.to_string()),
        other => PyValueError::new_err(other.to_string()),
    }
}

/// Runs `f`, turning a Rust panic into a Python RuntimeError instead of a crash.
pub(crate) fn guarded<T>(what: &str, f: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(p) => {
            let msg = p
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "unknown panic".into());
            Err(PyRuntimeError::new_err(format!(
                "internal error in racesim {what}: {msg} (please report this)"
            )))
        }
    }
}
