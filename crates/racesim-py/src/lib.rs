//! Python bindings for racesim: `racesim._racesim`.
//!
//! One file per concept: [`track`] (the circuit), [`batch`] (the stepped environments),
//! [`obs`] (their observation buffers), [`info`] (the info table), [`spec`] (the names,
//! defaults, presets and action map read from the Rust crate), [`errors`] (Rust errors and
//! panics as Python exceptions). The Python layer (`python/racesim`) wraps this in
//! Gymnasium's vector API.

// An extension module, not a library: its modules are private and its docs are its developers'
// (`cargo doc --document-private-items -p racesim-py`), where these links resolve.
#![allow(rustdoc::private_intra_doc_links)]

mod batch;
mod errors;
mod info;
mod obs;
mod spec;
mod track;

use pyo3::prelude::*;

#[pymodule]
fn _racesim(m: &Bound<'_, PyModule>) -> PyResult<()> {
    // numpy's C API is imported on first use, running Python code: a Ctrl-C pending then
    // would make rust-numpy panic. Import it now, while importing the module may fail.
    numpy::PyArray1::<f32>::zeros(m.py(), 0, false);
    // The one definition of the version: the Cargo workspace's, which maturin also writes
    // into the Python package's metadata.
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<track::PyTrack>()?;
    m.add_class::<batch::PyBatch>()?;
    m.add_function(wrap_pyfunction!(track::list_tracks, m)?)?;
    spec::add(m)
}
