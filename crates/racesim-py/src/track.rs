//! `racesim.Track`: a loaded circuit, shared with the batches built on it.

use std::sync::Arc;

use numpy::PyArray2;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use racesim::progress::lap_fraction;
use racesim::track::checks::{check_point, MAX_ARC_LENGTH_M};
use racesim::track::Track;
use racesim::Vector;

use crate::errors::{guarded, track_err};

/// A racing circuit.
#[pyclass(name = "Track", module = "racesim._racesim", frozen)]
pub(crate) struct PyTrack {
    pub(crate) inner: Arc<Track>,
}

#[pymethods]
impl PyTrack {
    /// Loads a shipped track by name, or a track file (.toml, F1TENTH centerline .csv or map .yaml).
    #[staticmethod]
    fn load(name_or_path: &str) -> PyResult<PyTrack> {
        let t = guarded("Track.load", || {
            Track::load(name_or_path).map_err(track_err)
        })?;
        Ok(PyTrack { inner: Arc::new(t) })
    }

    /// Track name.
    #[getter]
    fn name(&self) -> String {
        self.inner.name.clone()
    }

    /// One-line description.
    #[getter]
    fn description(&self) -> String {
        self.inner.description.clone()
    }

    /// Centerline length, meters.
    #[getter]
    fn length_m(&self) -> f64 {
        self.inner.length_m()
    }

    /// Wall polylines: a list of (K, 2) float64 arrays, world meters (closed walls repeat no vertex).
    #[getter]
    fn walls<'py>(&self, py: Python<'py>) -> PyResult<Vec<Bound<'py, PyArray2<f64>>>> {
        self.inner
            .walls
            .iter()
            .map(|w| {
                let rows: Vec<Vec<f64>> = w
                    .points
                    .iter()
                    .map(|p| vec![p.x as f64, p.y as f64])
                    .collect();
                PyArray2::from_vec2(py, &rows).map_err(|e| PyValueError::new_err(e.to_string()))
            })
            .collect()
    }

    /// Whether each wall polyline is closed.
    #[getter]
    fn walls_closed(&self) -> Vec<bool> {
        self.inner.walls.iter().map(|w| w.closed).collect()
    }

    /// Centerline vertices in driving order, (N, 2) float64 meters.
    #[getter]
    fn centerline<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let rows: Vec<Vec<f64>> = self
            .inner
            .centerline
            .iter()
            .map(|p| vec![p.x as f64, p.y as f64])
            .collect();
        PyArray2::from_vec2(py, &rows).map_err(|e| PyValueError::new_err(e.to_string()))
    }

    /// Widths at each centerline vertex, (N, 2) float64 meters: (right, left).
    #[getter]
    fn widths<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let rows: Vec<Vec<f64>> = self
            .inner
            .width_right
            .iter()
            .zip(&self.inner.width_left)
            .map(|(r, l)| vec![*r as f64, *l as f64])
            .collect();
        PyArray2::from_vec2(py, &rows).map_err(|e| PyValueError::new_err(e.to_string()))
    }

    /// Track position of (x, y) as a fraction of a lap from the start line, in [0, 1); x and y
    /// must be finite and within the coordinate bounds (+-100 km).
    fn progress(&self, x: f64, y: f64) -> PyResult<f64> {
        check_point(x, y, "Track.progress point").map_err(track_err)?;
        let p = self.inner.project(Vector::new(x as f32, y as f32));
        Ok(lap_fraction(&self.inner, p.s_m))
    }

    /// Point (x, y) and heading (radians) on the centerline at arc length `s_m` (wrapped
    /// into the lap; finite and within +-MAX_ARC_LENGTH_M).
    fn pose_at(&self, s_m: f64) -> PyResult<(f64, f64, f64)> {
        if !(s_m.is_finite() && s_m.abs() <= MAX_ARC_LENGTH_M) {
            return Err(PyValueError::new_err(format!(
                "s_m must be finite and within +-{MAX_ARC_LENGTH_M:e} m (beyond, f64 cannot \
                 place it within a lap), got {s_m:?}"
            )));
        }
        let (p, yaw) = self.inner.pose_at(s_m);
        Ok((p.x as f64, p.y as f64, yaw as f64))
    }

    fn __repr__(&self) -> String {
        format!(
            "Track(name={:?}, length_m={:.2}, walls={})",
            self.inner.name,
            self.inner.length_m(),
            self.inner.walls.len()
        )
    }
}

/// Names of the tracks shipped with racesim.
#[pyfunction]
pub(crate) fn list_tracks() -> Vec<String> {
    racesim::track::list_shipped()
        .iter()
        .map(|s| s.to_string())
        .collect()
}
