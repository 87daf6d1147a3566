//! The info table: every per-env info field the Python layer sees, by key, and its arrays.

use numpy::PyArray1;
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use racesim::env::{EnvInfo, RaceResult};

use crate::obs::rw;

/// 0 before the first completed lap (NaN would break equality checks on infos).
fn or_zero(t: f64) -> f64 {
    if t.is_nan() {
        0.0
    } else {
        t
    }
}

/// How one info field reads its value from an environment's [`EnvInfo`].
#[derive(Clone, Copy)]
pub(crate) enum Field {
    F64(fn(&EnvInfo) -> f64),
    I64(fn(&EnvInfo) -> i64),
    Bool(fn(&EnvInfo) -> bool),
}

/// Every per-env info field the Python layer sees, by key (and the key of its Gymnasium
/// `_key` mask): the one list that the internal arrays, their fill and the fresh arrays of a
/// copying step all follow.
pub(crate) const INFO_FIELDS: [(&str, &str, Field); 16] = [
    ("progress", "_progress", Field::F64(|i| i.progress)),
    (
        "track_fraction",
        "_track_fraction",
        Field::F64(|i| i.track_fraction),
    ),
    ("laps", "_laps", Field::I64(|i| i.laps as i64)),
    (
        "last_lap_time",
        "_last_lap_time",
        Field::F64(|i| or_zero(i.last_lap_time_s)),
    ),
    (
        "best_lap_time",
        "_best_lap_time",
        Field::F64(|i| or_zero(i.best_lap_time_s)),
    ),
    ("collision", "_collision", Field::Bool(|i| i.collision)),
    // What the collision touched (several may be true; all false without one).
    (
        "collision_wall",
        "_collision_wall",
        Field::Bool(|i| i.contact.wall),
    ),
    (
        "collision_car",
        "_collision_car",
        Field::Bool(|i| i.contact.car),
    ),
    (
        "collision_obstacle",
        "_collision_obstacle",
        Field::Bool(|i| i.contact.obstacle),
    ),
    ("wrong_way", "_wrong_way", Field::Bool(|i| i.wrong_way)),
    ("time", "_time", Field::F64(|i| i.time_s)),
    (
        "agent_steps",
        "_agent_steps",
        Field::I64(|i| i.agent_steps as i64),
    ),
    (
        "episode_return",
        "_episode_return",
        Field::F64(|i| i.episode_return),
    ),
    (
        "race_result",
        "_race_result",
        Field::I64(|i| match i.race {
            RaceResult::Undecided => 0,
            RaceResult::Won => 1,
            RaceResult::Lost => -1,
        }),
    ),
    // The drift model's wheel spin rates, rad/s (0 for the models without wheels).
    (
        "wheel_speed_front",
        "_wheel_speed_front",
        Field::F64(|i| i.wheel_speed_front_radps),
    ),
    (
        "wheel_speed_rear",
        "_wheel_speed_rear",
        Field::F64(|i| i.wheel_speed_rear_radps),
    ),
];

/// One info field's array.
enum InfoArray {
    F64(Py<PyArray1<f64>>),
    I64(Py<PyArray1<i64>>),
    Bool(Py<PyArray1<bool>>),
}

impl InfoArray {
    /// A new array of `field` over `infos`.
    fn of(py: Python<'_>, field: Field, infos: &[EnvInfo]) -> InfoArray {
        match field {
            Field::F64(f) => InfoArray::F64(PyArray1::from_iter(py, infos.iter().map(f)).unbind()),
            Field::I64(f) => InfoArray::I64(PyArray1::from_iter(py, infos.iter().map(f)).unbind()),
            Field::Bool(f) => {
                InfoArray::Bool(PyArray1::from_iter(py, infos.iter().map(f)).unbind())
            }
        }
    }

    fn bind<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        match self {
            InfoArray::F64(a) => a.bind(py).clone().into_any(),
            InfoArray::I64(a) => a.bind(py).clone().into_any(),
            InfoArray::Bool(a) => a.bind(py).clone().into_any(),
        }
    }
}

/// Overwrites `a` with `f` of every env.
fn put<T: numpy::Element>(
    py: Python<'_>,
    a: &Py<PyArray1<T>>,
    infos: &[EnvInfo],
    f: fn(&EnvInfo) -> T,
) -> PyResult<()> {
    let mut rw = rw(py, a)?;
    let s = rw
        .as_slice_mut()
        .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    for (o, i) in s.iter_mut().zip(infos) {
        *o = f(i);
    }
    Ok(())
}

/// Per-env info arrays (one per [`INFO_FIELDS`] entry, in its order), allocated once.
pub(crate) struct InfoArrays(Vec<InfoArray>);

impl InfoArrays {
    pub(crate) fn new(py: Python<'_>, n: usize) -> Self {
        let blank = vec![EnvInfo::default(); n];
        InfoArrays(
            INFO_FIELDS
                .iter()
                .map(|&(_, _, f)| InfoArray::of(py, f, &blank))
                .collect(),
        )
    }

    pub(crate) fn fill(&self, py: Python<'_>, infos: &[EnvInfo]) -> PyResult<()> {
        for ((_, _, field), a) in INFO_FIELDS.iter().zip(&self.0) {
            match (field, a) {
                (Field::F64(f), InfoArray::F64(a)) => put(py, a, infos, *f)?,
                (Field::I64(f), InfoArray::I64(a)) => put(py, a, infos, *f)?,
                (Field::Bool(f), InfoArray::Bool(a)) => put(py, a, infos, *f)?,
                _ => unreachable!("built from INFO_FIELDS"),
            }
        }
        Ok(())
    }

    pub(crate) fn dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for ((name, _, _), a) in INFO_FIELDS.iter().zip(&self.0) {
            d.set_item(name, a.bind(py))?;
        }
        Ok(d)
    }
}

/// New info arrays of `infos` in Gymnasium's layout: each key, and `_key` -> `mask`.
pub(crate) fn fresh_info_dict<'py>(
    py: Python<'py>,
    infos: &[EnvInfo],
    mask: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for &(name, mask_key, field) in &INFO_FIELDS {
        d.set_item(name, InfoArray::of(py, field, infos).bind(py))?;
        d.set_item(mask_key, mask)?;
    }
    Ok(d)
}
