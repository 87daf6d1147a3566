//! Observation buffers: the numpy arrays a batch owns, and views of them (or of a caller's
//! `out` arrays) as the slices the Rust batch writes into.

use numpy::{PyArray2, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::{PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use racesim::batch::{Batch, ObsBuffers};
use racesim::env::STATE_DIM;

/// Preallocated numpy arrays for one set of observations.
pub(crate) struct ObsArrays {
    pub(crate) lidar: Option<Py<PyArray2<f32>>>,
    pub(crate) camera: Option<Py<numpy::PyArray4<u8>>>,
    pub(crate) occupancy: Option<Py<numpy::PyArray3<u8>>>,
    pub(crate) state: Py<PyArray2<f32>>,
}

impl ObsArrays {
    pub(crate) fn new(py: Python<'_>, batch: &Batch) -> Self {
        let n = batch.num_envs();
        let w = batch.world();
        let cfg = &w.cfg;
        ObsArrays {
            lidar: cfg
                .sensors
                .lidar
                .then(|| PyArray2::zeros(py, [n, cfg.lidar.num_rays], false).unbind()),
            camera: cfg.sensors.camera.then(|| {
                numpy::PyArray4::zeros(py, [n, cfg.camera.height_px, cfg.camera.width_px, 3], false)
                    .unbind()
            }),
            occupancy: cfg.sensors.occupancy.then(|| {
                numpy::PyArray3::zeros(
                    py,
                    [n, cfg.occupancy.size_cells, cfg.occupancy.size_cells],
                    false,
                )
                .unbind()
            }),
            state: PyArray2::zeros(py, [n, STATE_DIM], false).unbind(),
        }
    }

    pub(crate) fn dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        if let Some(a) = &self.lidar {
            d.set_item("lidar", a.bind(py))?;
        }
        if let Some(a) = &self.camera {
            d.set_item("camera", a.bind(py))?;
        }
        if let Some(a) = &self.occupancy {
            d.set_item("occupancy", a.bind(py))?;
        }
        d.set_item("state", self.state.bind(py))?;
        Ok(d)
    }
}

/// An internal array borrowed for writing (fails if a caller's `out` array is this one).
pub(crate) fn rw<'py, T: numpy::Element, D: numpy::ndarray::Dimension>(
    py: Python<'py>,
    a: &Py<numpy::PyArray<T, D>>,
) -> PyResult<numpy::PyReadwriteArray<'py, T, D>> {
    a.bind(py).try_readwrite().map_err(|e| {
        PyValueError::new_err(format!(
            "an internal buffer is in use ({e}): do not pass the env's own arrays as `out`"
        ))
    })
}

/// `out[key]` borrowed for writing, checked against the internal array `like`.
fn out_array<'py, T: numpy::Element, D: numpy::ndarray::Dimension>(
    py: Python<'py>,
    out: &Bound<'py, PyDict>,
    key: &str,
    like: &Py<numpy::PyArray<T, D>>,
) -> PyResult<numpy::PyReadwriteArray<'py, T, D>> {
    let like = like.bind(py);
    let dtype = like.dtype();
    let want = like.shape();
    let item = out.get_item(key)?.ok_or_else(|| {
        PyValueError::new_err(format!(
            "out has no {key:?} array; it needs one array per observation key"
        ))
    })?;
    let arr: Bound<'py, numpy::PyArray<T, D>> = item.extract().map_err(|_| {
        PyTypeError::new_err(format!(
            "out[{key:?}] must be a numpy array of dtype {dtype} and shape {want:?}"
        ))
    })?;
    if arr.shape() != want {
        return Err(PyValueError::new_err(format!(
            "out[{key:?}] has shape {:?}, expected {want:?}",
            arr.shape()
        )));
    }
    if !arr.is_c_contiguous() {
        return Err(PyValueError::new_err(format!(
            "out[{key:?}] must be C-contiguous"
        )));
    }
    arr.try_readwrite().map_err(|e| {
        PyValueError::new_err(format!(
            "out[{key:?}] cannot be written ({e}): pass a writeable array not shared with another key"
        ))
    })
}

/// Borrows the arrays mutably for the duration of a call and exposes them as slices.
pub(crate) struct ObsViews<'py> {
    lidar: Option<numpy::PyReadwriteArray2<'py, f32>>,
    camera: Option<numpy::PyReadwriteArray4<'py, u8>>,
    occupancy: Option<numpy::PyReadwriteArray3<'py, u8>>,
    state: numpy::PyReadwriteArray2<'py, f32>,
}

impl<'py> ObsViews<'py> {
    pub(crate) fn new(py: Python<'py>, a: &ObsArrays) -> PyResult<Self> {
        Ok(ObsViews {
            lidar: a.lidar.as_ref().map(|x| rw(py, x)).transpose()?,
            camera: a.camera.as_ref().map(|x| rw(py, x)).transpose()?,
            occupancy: a.occupancy.as_ref().map(|x| rw(py, x)).transpose()?,
            state: rw(py, &a.state)?,
        })
    }

    /// Views of caller-supplied arrays: `out` holds one array per key of `like`, each
    /// of the same dtype and shape, C-contiguous and writeable.
    pub(crate) fn from_dict(
        py: Python<'py>,
        out: &Bound<'py, PyDict>,
        like: &ObsArrays,
    ) -> PyResult<Self> {
        Ok(ObsViews {
            lidar: like
                .lidar
                .as_ref()
                .map(|l| out_array(py, out, "lidar", l))
                .transpose()?,
            camera: like
                .camera
                .as_ref()
                .map(|l| out_array(py, out, "camera", l))
                .transpose()?,
            occupancy: like
                .occupancy
                .as_ref()
                .map(|l| out_array(py, out, "occupancy", l))
                .transpose()?,
            state: out_array(py, out, "state", &like.state)?,
        })
    }

    pub(crate) fn buffers(&mut self) -> PyResult<ObsBuffers<'_>> {
        let e = |e: numpy::AsSliceError| PyRuntimeError::new_err(e.to_string());
        Ok(ObsBuffers {
            lidar: match &mut self.lidar {
                Some(x) => Some(x.as_slice_mut().map_err(e)?),
                None => None,
            },
            camera: match &mut self.camera {
                Some(x) => Some(x.as_slice_mut().map_err(e)?),
                None => None,
            },
            occupancy: match &mut self.occupancy {
                Some(x) => Some(x.as_slice_mut().map_err(e)?),
                None => None,
            },
            state: Some(self.state.as_slice_mut().map_err(e)?),
        })
    }
}
