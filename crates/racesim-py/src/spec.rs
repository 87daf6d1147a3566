//! The environment's contract as Python sees it: the allowed names, the defaults and scenario
//! presets, the action box and its map, and the conversion of Python arguments into
//! [`EnvOptions`]. Everything here is read from the Rust crate (`racesim::spec` and the
//! config structs); nothing is defined twice.

use numpy::{PyArray1, PyArrayDyn, PyArrayLikeDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use racesim::batch::AutoReset;
use racesim::config::{
    ActionBox, CameraConfig, LidarConfig, RewardConfig, SimToRealConfig, VehicleParams, DT_S,
};
use racesim::drivers::DriverKind;
use racesim::env::{CollisionMode, EnvConfig, STATE_FIELDS};
use racesim::scenario::{ScenarioKind, StartDraws, StartMode};
use racesim::spec::{EnvOptions, Sensor};
use racesim::vehicle::VehicleModel;
use racesim::SimError;

use crate::errors::sim_err;

/// Parses a Python name into one of the crate's name types (an unknown name: ValueError).
pub(crate) fn parse<T: std::str::FromStr<Err = SimError>>(name: &str) -> PyResult<T> {
    name.parse().map_err(sim_err)
}

/// A count from Python: a Python int (not a bool, not a float), else a TypeError; a negative
/// or too large one is a ValueError naming it (the configuration's own checks then decide
/// what range is allowed).
pub(crate) fn count<T: TryFrom<i64>>(name: &str, v: &Bound<'_, PyAny>) -> PyResult<T> {
    let not_int = || PyTypeError::new_err(format!("{name} must be an integer, got {v:?}"));
    if v.is_instance_of::<pyo3::types::PyBool>() {
        return Err(not_int());
    }
    let out_of_range = || {
        PyValueError::new_err(format!(
            "{name} must be a non-negative integer within range, got {v}"
        ))
    };
    if !v.is_instance_of::<pyo3::types::PyInt>() {
        return Err(not_int());
    }
    let n: i64 = v.extract().map_err(|_| out_of_range())?; // an int beyond 64 bits
    T::try_from(n).map_err(|_| out_of_range())
}

/// `(name, number)` pairs of a `{name: number}` dict, in its order; the names in `integers`
/// must be Python ints (a float is not truncated: it is a TypeError).
fn numbers(what: &str, d: &Bound<'_, PyDict>, integers: &[&str]) -> PyResult<Vec<(String, f64)>> {
    d.iter()
        .map(|(k, v)| {
            let k: String = k.extract().map_err(|_| {
                PyTypeError::new_err(format!("{what} keys must be strings, got {k:?}"))
            })?;
            if v.is_instance_of::<pyo3::types::PyBool>() {
                return Err(PyTypeError::new_err(format!(
                    "{what} {k} must be a number, got {v:?}"
                )));
            }
            if integers.contains(&k.as_str()) && !v.is_instance_of::<pyo3::types::PyInt>() {
                return Err(PyTypeError::new_err(format!(
                    "{what} {k} must be an integer, got {v:?}"
                )));
            }
            let x: f64 = v.extract().map_err(|_| {
                PyTypeError::new_err(format!("{what} {k} must be a number, got {v:?}"))
            })?;
            Ok((k, x))
        })
        .collect()
}

/// `(name, RGB)` pairs of a `{name: (r, g, b)}` dict, each channel an integer in 0..=255.
fn colors(d: &Bound<'_, PyDict>) -> PyResult<Vec<(String, [u8; 3])>> {
    d.iter()
        .map(|(k, v)| {
            let k: String = k.extract().map_err(|_| {
                PyTypeError::new_err(format!("color keys must be strings, got {k:?}"))
            })?;
            let bad = || {
                PyValueError::new_err(format!(
                    "color {k} must be 3 integers in 0..=255 (r, g, b), got {v:?}"
                ))
            };
            let c: Vec<i64> = v.extract().map_err(|_| bad())?;
            match c[..] {
                [r, g, b] if [r, g, b].iter().all(|x| (0..=255).contains(x)) => {
                    Ok((k, [r as u8, g as u8, b as u8]))
                }
                _ => Err(bad()),
            }
        })
        .collect()
}

/// Python's constructor arguments, each `None` where the caller left it to the default.
pub(crate) struct PyOptions<'py> {
    pub scenario: Option<String>,
    pub sensors: Option<Vec<String>>,
    pub action_repeat: Option<Bound<'py, PyAny>>,
    pub max_episode_steps: Option<Bound<'py, PyAny>>,
    pub collision: Option<String>,
    pub start: Option<String>,
    pub num_obstacles: Option<Bound<'py, PyAny>>,
    pub opponents: Option<Vec<String>>,
    pub opponent_gap_m: Option<f32>,
    pub opponent_speed_mps: Option<f32>,
    pub draws: Option<Bound<'py, PyDict>>,
    pub reward: Option<Bound<'py, PyDict>>,
    pub lidar: Option<Bound<'py, PyDict>>,
    pub colors: Option<Bound<'py, PyDict>>,
    pub vehicle_model: Option<String>,
    pub vehicle_params: Option<Bound<'py, PyDict>>,
    pub sim_to_real: Option<Bound<'py, PyDict>>,
}

impl PyOptions<'_> {
    /// The [`EnvOptions`] these arguments give: [`EnvOptions::default`] with each given one set.
    pub(crate) fn parse(&self) -> PyResult<EnvOptions> {
        let mut o = EnvOptions::default();
        if let Some(s) = &self.scenario {
            o.scenario = parse(s)?;
        }
        if let Some(names) = &self.sensors {
            o.sensors = names.iter().map(|n| parse(n)).collect::<PyResult<_>>()?;
        }
        if let Some(v) = &self.action_repeat {
            o.action_repeat = count("action_repeat", v)?;
        }
        if let Some(v) = &self.max_episode_steps {
            o.max_episode_steps = count("max_episode_steps", v)?;
        }
        if let Some(s) = &self.collision {
            o.collision = parse(s)?;
        }
        if let Some(s) = &self.start {
            o.start = Some(parse(s)?);
        }
        if let Some(v) = &self.num_obstacles {
            o.num_obstacles = Some(count("num_obstacles", v)?);
        }
        if let Some(names) = &self.opponents {
            o.opponents = Some(names.iter().map(|n| parse(n)).collect::<PyResult<_>>()?);
        }
        o.opponent_gap_m = self.opponent_gap_m;
        o.opponent_speed_mps = self.opponent_speed_mps;
        if let Some(d) = &self.draws {
            o.draws = numbers("draws option", d, StartDraws::INTEGER_OPTIONS)?;
        }
        if let Some(d) = &self.reward {
            o.reward = numbers("reward term", d, &[])?;
        }
        if let Some(d) = &self.lidar {
            o.lidar = numbers("lidar option", d, LidarConfig::INTEGER_OPTIONS)?;
        }
        if let Some(d) = &self.colors {
            o.colors = colors(d)?;
        }
        if let Some(s) = &self.vehicle_model {
            o.vehicle_model = parse(s)?;
        }
        if let Some(d) = &self.vehicle_params {
            o.vehicle_params = numbers("vehicle parameter", d, &[])?;
        }
        if let Some(d) = &self.sim_to_real {
            o.sim_to_real = numbers("sim_to_real option", d, &["actuator_delay_steps"])?;
        }
        Ok(o)
    }
}

/// `options` as the keyword arguments `RaceVectorEnv` takes (`None` where left to the preset).
pub(crate) fn options_dict<'py>(py: Python<'py>, o: &EnvOptions) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("scenario", o.scenario.name())?;
    let sensors: Vec<&str> = o.sensors.iter().map(|s| s.name()).collect();
    d.set_item("sensors", sensors)?;
    d.set_item("action_repeat", o.action_repeat)?;
    d.set_item("max_episode_steps", o.max_episode_steps)?;
    d.set_item("collision", o.collision.name())?;
    d.set_item("start", o.start.map(|s| s.name()))?;
    d.set_item("num_obstacles", o.num_obstacles)?;
    let opponents: Option<Vec<&str>> = o
        .opponents
        .as_ref()
        .map(|v| v.iter().map(|k| k.name()).collect());
    d.set_item("opponents", opponents)?;
    d.set_item("opponent_gap_m", o.opponent_gap_m)?;
    d.set_item("opponent_speed_mps", o.opponent_speed_mps)?;
    let group = |pairs: Vec<(&str, Bound<'py, PyAny>)>| -> PyResult<Bound<'py, PyDict>> {
        let g = PyDict::new(py);
        for (k, v) in pairs {
            g.set_item(k, v)?;
        }
        Ok(g)
    };
    let num = |v: f64| v.into_pyobject(py).map(|x| x.into_any());
    let reward: Vec<_> = o
        .reward
        .iter()
        .map(|(k, v)| Ok((k.as_str(), num(*v)?)))
        .collect::<PyResult<_>>()?;
    d.set_item("reward", group(reward)?)?;
    let draws: Vec<_> = o
        .draws
        .iter()
        .map(|(k, v)| {
            let v = if StartDraws::INTEGER_OPTIONS.contains(&k.as_str()) {
                (*v as i64).into_pyobject(py)?.into_any()
            } else {
                num(*v)?
            };
            Ok((k.as_str(), v))
        })
        .collect::<PyResult<_>>()?;
    d.set_item("draws", group(draws)?)?;
    let lidar: Vec<_> = o
        .lidar
        .iter()
        .map(|(k, v)| {
            let v = if k == "num_rays" {
                (*v as i64).into_pyobject(py)?.into_any()
            } else {
                num(*v)?
            };
            Ok((k.as_str(), v))
        })
        .collect::<PyResult<_>>()?;
    d.set_item("lidar", group(lidar)?)?;
    let colors: Vec<_> = o
        .colors
        .iter()
        .map(|(k, c)| Ok((k.as_str(), (c[0], c[1], c[2]).into_pyobject(py)?.into_any())))
        .collect::<PyResult<_>>()?;
    d.set_item("colors", group(colors)?)?;
    d.set_item("vehicle_model", o.vehicle_model.name())?;
    let vehicle_params: Vec<_> = o
        .vehicle_params
        .iter()
        .map(|(k, v)| Ok((k.as_str(), num(*v)?)))
        .collect::<PyResult<_>>()?;
    d.set_item("vehicle_params", group(vehicle_params)?)?;
    let sim_to_real: Vec<_> = o
        .sim_to_real
        .iter()
        .map(|(k, v)| {
            let v = if k == "actuator_delay_steps" {
                (*v as i64).into_pyobject(py)?.into_any()
            } else {
                num(*v)?
            };
            Ok((k.as_str(), v))
        })
        .collect::<PyResult<_>>()?;
    d.set_item("sim_to_real", group(sim_to_real)?)?;
    Ok(d)
}

/// The action box of `low`/`high` given from Python, or the default vehicle's.
fn action_box(low: Option<[f32; 2]>, high: Option<[f32; 2]>) -> PyResult<ActionBox> {
    let mut b = VehicleParams::default().action_box();
    if let Some(l) = low {
        b.low = l;
    }
    if let Some(h) = high {
        b.high = h;
    }
    for k in 0..2 {
        if !(b.low[k].is_finite() && b.high[k].is_finite() && b.low[k] < b.high[k]) {
            return Err(PyValueError::new_err(format!(
                "action box needs finite low < high on both axes, got low {:?} high {:?}",
                b.low, b.high
            )));
        }
    }
    Ok(b)
}

/// `f` of every (motor, steering) row of `actions` (shape (..., 2)), as a new float32 array.
fn map_rows<'py>(
    py: Python<'py>,
    actions: PyArrayLikeDyn<'py, f32, numpy::AllowTypeChange>,
    f: impl Fn([f32; 2]) -> [f32; 2],
) -> PyResult<Bound<'py, PyArrayDyn<f32>>> {
    let shape = actions.shape().to_vec();
    if shape.last() != Some(&2) {
        return Err(PyValueError::new_err(format!(
            "actions must have shape (..., 2) as (motor, steering), got {shape:?}"
        )));
    }
    let flat: Vec<f32> = actions.as_array().iter().copied().collect();
    if let Some(k) = flat.iter().position(|a| !a.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "actions must be finite, got {} at row {} ({}); finite values are clamped",
            flat[k],
            k / 2,
            if k % 2 == 0 { "motor" } else { "steering" }
        )));
    }
    let out: Vec<f32> = flat.chunks(2).flat_map(|r| f([r[0], r[1]])).collect();
    PyArray1::from_vec(py, out).reshape(shape)
}

/// Maps actions from the unit box [-1, 1]^2 onto the action box (`low`, `high`; default the
/// paper's: motor [0.005, 1], steering [-1, 1]), clamping into [-1, 1] first; NaN or infinite
/// values are a ValueError.
#[pyfunction]
#[pyo3(signature = (actions, low = None, high = None))]
pub(crate) fn unit_to_box<'py>(
    py: Python<'py>,
    actions: PyArrayLikeDyn<'py, f32, numpy::AllowTypeChange>,
    low: Option<[f32; 2]>,
    high: Option<[f32; 2]>,
) -> PyResult<Bound<'py, PyArrayDyn<f32>>> {
    let b = action_box(low, high)?;
    map_rows(py, actions, |u| b.from_unit(u))
}

/// Maps actions in the action box (`low`, `high`; default the paper's) onto the unit box
/// [-1, 1]^2, clamping into it: the inverse of `unit_to_box` (NaN or infinite values are a
/// ValueError).
#[pyfunction]
#[pyo3(signature = (actions, low = None, high = None))]
pub(crate) fn box_to_unit<'py>(
    py: Python<'py>,
    actions: PyArrayLikeDyn<'py, f32, numpy::AllowTypeChange>,
    low: Option<[f32; 2]>,
    high: Option<[f32; 2]>,
) -> PyResult<Bound<'py, PyArrayDyn<f32>>> {
    let b = action_box(low, high)?;
    map_rows(py, actions, |a| b.to_unit(a))
}

/// Adds the names, defaults, presets and the action box to the module.
pub(crate) fn add(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("SCENARIOS", ScenarioKind::NAMES.to_vec())?;
    m.add("SENSORS", Sensor::NAMES.to_vec())?;
    m.add("DRIVERS", DriverKind::NAMES.to_vec())?;
    m.add("STARTS", StartMode::NAMES.to_vec())?;
    m.add("DRAW_OPTIONS", StartDraws::OPTIONS.to_vec())?;
    m.add("COLLISION_MODES", CollisionMode::NAMES.to_vec())?;
    m.add("AUTORESET_MODES", AutoReset::NAMES.to_vec())?;
    m.add("REWARD_TERMS", RewardConfig::TERMS.to_vec())?;
    let ranges = PyDict::new(py);
    for (name, r) in RewardConfig::RANGES {
        ranges.set_item(name, (r.low, r.high, !r.low_open))?;
    }
    m.add("REWARD_RANGES", ranges)?;
    m.add("LIDAR_OPTIONS", LidarConfig::OPTIONS.to_vec())?;
    m.add("COLORS", CameraConfig::COLORS.to_vec())?;
    m.add("VEHICLE_MODELS", VehicleModel::NAMES.to_vec())?;
    let params = PyDict::new(py);
    for name in VehicleModel::NAMES {
        let model: VehicleModel = parse(name)?;
        params.set_item(name, model.options().to_vec())?;
    }
    m.add("VEHICLE_PARAMS", params)?;
    m.add("SIM_TO_REAL_OPTIONS", SimToRealConfig::OPTIONS.to_vec())?;
    m.add("STATE_FIELDS", STATE_FIELDS.to_vec())?;
    m.add("DT_S", DT_S)?;
    let needs = PyDict::new(py);
    for name in DriverKind::NAMES {
        let kind: DriverKind = parse(name)?;
        let sensors: Vec<&str> = if kind.needs_scan() {
            vec!["lidar"]
        } else {
            vec![]
        };
        needs.set_item(name, PyList::new(py, sensors)?)?;
    }
    m.add("DRIVER_SENSORS", needs)?;
    m.add("DEFAULTS", options_dict(py, &EnvOptions::default())?)?;
    let presets = PyDict::new(py);
    for name in ScenarioKind::NAMES {
        let kind: ScenarioKind = parse(name)?;
        presets.set_item(name, options_dict(py, &EnvConfig::preset(kind).options())?)?;
    }
    m.add("PRESETS", presets)?;
    let starts = PyDict::new(py);
    for name in ScenarioKind::NAMES {
        let kind: ScenarioKind = parse(name)?;
        starts.set_item(name, kind.evaluation_start().name())?;
    }
    m.add("EVALUATION_STARTS", starts)?;
    let b = VehicleParams::default().action_box();
    m.add("ACTION_LOW", b.low.to_vec())?;
    m.add("ACTION_HIGH", b.high.to_vec())?;
    m.add_function(wrap_pyfunction!(unit_to_box, m)?)?;
    m.add_function(wrap_pyfunction!(box_to_unit, m)?)?;
    Ok(())
}
