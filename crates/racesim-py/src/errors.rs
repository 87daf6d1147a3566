//! Rust errors and panics as Python exceptions, and Ctrl-C during long Rust calls.

use std::cell::RefCell;
use std::io::ErrorKind;
use std::panic::{catch_unwind, AssertUnwindSafe};

use pyo3::exceptions::{
    PyFileNotFoundError, PyFloatingPointError, PyIsADirectoryError, PyKeyboardInterrupt, PyOSError,
    PyPermissionError, PyRuntimeError, PyValueError,
};
use pyo3::prelude::*;

use racesim::{interrupt, SimError, TrackError};

thread_local! {
    /// The exception a signal handler raised during an interruptible call (see
    /// [`interruptible`]), re-raised when the call returns `SimError::Interrupted`.
    static PENDING: RefCell<Option<PyErr>> = const { RefCell::new(None) };
}

/// A simulator error as a Python exception (a bad value or name: ValueError; a step that needs
/// a reset: gymnasium's ResetNeeded; a physics step whose state is not finite:
/// FloatingPointError; an interrupted build: the signal handler's exception, KeyboardInterrupt
/// for Ctrl-C).
pub(crate) fn sim_err(e: SimError) -> PyErr {
    match e {
        SimError::Track(t) => track_err(t),
        SimError::Interrupted => PENDING
            .with(|p| p.borrow_mut().take())
            .unwrap_or_else(|| PyKeyboardInterrupt::new_err(e.to_string())),
        SimError::ResetNeeded(_) => reset_needed(e.to_string()),
        SimError::NonFinite(_) => PyFloatingPointError::new_err(e.to_string()),
        other => PyValueError::new_err(other.to_string()),
    }
}

/// Gymnasium's `ResetNeeded` (the error for stepping an environment that must be reset first),
/// or a RuntimeError where gymnasium cannot be imported.
fn reset_needed(msg: String) -> PyErr {
    Python::attach(|py| {
        py.import("gymnasium.error")
            .and_then(|m| m.getattr("ResetNeeded"))
            .and_then(|cls| cls.call1((msg.clone(),)))
            .map(PyErr::from_value)
            .unwrap_or_else(|_| PyRuntimeError::new_err(msg))
    })
}

/// A track error as a Python exception: a file that cannot be read is the OSError of its
/// cause (FileNotFoundError, PermissionError, IsADirectoryError, else OSError); a bad value, a
/// file that is not UTF-8 or not a circuit is a ValueError.
pub(crate) fn track_err(e: TrackError) -> PyErr {
    let msg = e.to_string();
    match e {
        TrackError::Io { source, .. } => match source.kind() {
            ErrorKind::NotFound => PyFileNotFoundError::new_err(msg),
            ErrorKind::PermissionDenied => PyPermissionError::new_err(msg),
            ErrorKind::IsADirectory => PyIsADirectoryError::new_err(msg),
            _ => PyOSError::new_err(msg),
        },
        _ => PyValueError::new_err(msg),
    }
}

/// Runs `f` with the GIL released and Python's signal handlers polled from the long Rust
/// builds inside it ([`racesim::interrupt`]): Ctrl-C stops them within a poll interval and
/// raises KeyboardInterrupt (through [`sim_err`]) instead of waiting for the build to finish.
pub(crate) fn interruptible<T: Send>(
    py: Python<'_>,
    f: impl FnOnce() -> Result<T, SimError> + Send,
) -> Result<T, SimError> {
    PENDING.with(|p| p.borrow_mut().take());
    let check = || {
        Python::attach(|py| match py.check_signals() {
            Ok(()) => false,
            Err(e) => {
                PENDING.with(|p| *p.borrow_mut() = Some(e));
                true
            }
        })
    };
    py.detach(|| interrupt::with_check(check, f))
}

/// Runs `f`, turning a Rust panic into a Python RuntimeError instead of a crash (a last line of
/// defence: no input is meant to reach a panic).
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

/// The error for a call on an environment that another thread is stepping or resetting.
pub(crate) fn concurrent_call(what: &str) -> PyErr {
    PyRuntimeError::new_err(format!(
        "racesim env.{what}: this environment is being stepped or reset by another thread; \
         concurrent calls on one environment are not allowed (give each thread its own \
         environment, or serialize the calls with a lock)"
    ))
}
