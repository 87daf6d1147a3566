//! `racesim._racesim.Batch`: a Rust batch with the numpy arrays it writes into.
//!
//! A [`PyBatch`] owns its output arrays (numpy, allocated once); `step` validates the actions,
//! releases the GIL and lets the Rust batch write straight into them.

use std::collections::HashMap;

use numpy::{
    PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray3, PyUntypedArrayMethods,
};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use racesim::batch::{AutoReset, Batch, StepBuffers};
use racesim::config::{decimal_f64, ActionBox, RenderConfig};
use racesim::drivers::{Driver, DriverKind};
use racesim::env::{EnvConfig, EnvInfo, STATE_FIELDS};
use racesim::spec::state_bounds;
use racesim::vehicle::CarState;

use crate::errors::{concurrent_call, guarded, interruptible, sim_err};
use crate::info::{fresh_info_dict, Field, InfoArrays, INFO_FIELDS};
use crate::obs::{rw, ObsArrays, ObsViews};
use crate::spec::{count, options_dict, parse, PyOptions};
use crate::track::PyTrack;

/// What a step into caller buffers returns: reward, terminated, truncated, infos (all new).
type StepResult<'py> = (
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyDict>,
);

/// What a single env's step returns: obs, reward, terminated, truncated, info.
type SingleStep<'py> = (Bound<'py, PyDict>, f64, bool, bool, Bound<'py, PyDict>);

/// A batch of racing environments stepped together in Rust.
#[pyclass(name = "Batch", module = "racesim._racesim")]
pub(crate) struct PyBatch {
    batch: Batch,
    /// Actions come in (and driver actions go out) in the unit box, mapped by `action_box`.
    normalized_actions: bool,
    /// The vehicle's action box (motor, steering).
    action_box: ActionBox,
    obs: ObsArrays,
    final_obs: ObsArrays,
    reward: Py<PyArray1<f32>>,
    terminated: Py<PyArray1<bool>>,
    truncated: Py<PyArray1<bool>>,
    info: InfoArrays,
    final_info: InfoArrays,
    infos: Vec<EnvInfo>,
    final_infos: Vec<EnvInfo>,
    /// The rule-based drivers `driver_actions` steers the ego cars with, by driver name: one
    /// per environment, each keeping its controller state from call to call.
    ego_drivers: HashMap<&'static str, Vec<Driver>>,
}

#[pymethods]
impl PyBatch {
    /// Builds `num_envs` environments; see `racesim.RaceVectorEnv` for the meaning of each
    /// option. An option left `None` takes the Rust default or the scenario's preset.
    #[new]
    #[pyo3(signature = (
        track, num_envs, *, seed, scenario = None, sensors = None, action_repeat = None,
        max_episode_steps = None, autoreset = None, collision = None, start = None,
        num_obstacles = None, opponents = None, opponent_gap_m = None,
        opponent_speed_mps = None, draws = None, reward = None, lidar = None, colors = None, vehicle_model = None, vehicle_params = None,
        sim_to_real = None, normalized_actions = false
    ))]
    #[allow(clippy::too_many_arguments)]
    fn new<'py>(
        py: Python<'py>,
        track: &PyTrack,
        num_envs: Bound<'py, PyAny>,
        seed: u64,
        scenario: Option<String>,
        sensors: Option<Vec<String>>,
        action_repeat: Option<Bound<'py, PyAny>>,
        max_episode_steps: Option<Bound<'py, PyAny>>,
        autoreset: Option<String>,
        collision: Option<String>,
        start: Option<String>,
        num_obstacles: Option<Bound<'py, PyAny>>,
        opponents: Option<Vec<String>>,
        opponent_gap_m: Option<f32>,
        opponent_speed_mps: Option<f32>,
        draws: Option<Bound<'py, PyDict>>,
        reward: Option<Bound<'py, PyDict>>,
        lidar: Option<Bound<'py, PyDict>>,
        colors: Option<Bound<'py, PyDict>>,
        vehicle_model: Option<String>,
        vehicle_params: Option<Bound<'py, PyDict>>,
        sim_to_real: Option<Bound<'py, PyDict>>,
        normalized_actions: bool,
    ) -> PyResult<Self> {
        let options = PyOptions {
            scenario,
            sensors,
            action_repeat,
            max_episode_steps,
            collision,
            start,
            num_obstacles,
            opponents,
            opponent_gap_m,
            opponent_speed_mps,
            draws,
            reward,
            lidar,
            colors,
            vehicle_model,
            vehicle_params,
            sim_to_real,
        }
        .parse()?;
        let num_envs: usize = count("num_envs", &num_envs)?;
        let autoreset = match autoreset {
            Some(s) => parse(&s)?,
            None => AutoReset::default(),
        };
        let cfg = EnvConfig::from_options(&options).map_err(sim_err)?;
        let action_box = cfg.vehicle.action_box();
        let track = track.inner.clone();
        let batch = guarded("Batch()", || {
            interruptible(py, || Batch::new(track, cfg, num_envs, seed, autoreset)).map_err(sim_err)
        })?;
        // A Ctrl-C that came as the build ended is raised here, not inside numpy's calls below.
        py.check_signals()?;
        let n = batch.num_envs();
        Ok(PyBatch {
            obs: ObsArrays::new(py, &batch),
            final_obs: ObsArrays::new(py, &batch),
            reward: PyArray1::zeros(py, n, false).unbind(),
            terminated: PyArray1::from_vec(py, vec![false; n]).unbind(),
            truncated: PyArray1::from_vec(py, vec![false; n]).unbind(),
            info: InfoArrays::new(py, n),
            final_info: InfoArrays::new(py, n),
            infos: vec![EnvInfo::default(); n],
            final_infos: vec![EnvInfo::default(); n],
            ego_drivers: HashMap::new(),
            normalized_actions,
            action_box,
            batch,
        })
    }

    /// Number of environments.
    #[getter]
    fn num_envs(&self) -> usize {
        self.batch.num_envs()
    }

    /// Cars per environment (ego first).
    #[getter]
    fn num_cars(&self) -> usize {
        self.batch.world().num_cars()
    }

    /// LiDAR ray angles relative to the car's heading, radians.
    #[getter]
    fn lidar_angles<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        let c = &self.batch.world().cfg.lidar;
        PyArray1::from_vec(py, (0..c.num_rays).map(|i| c.ray_angle(i)).collect())
    }

    /// LiDAR mount point ahead of the car's reference point (the rear axle center), meters.
    #[getter]
    fn lidar_offset(&self) -> f32 {
        self.batch.world().cfg.lidar.mount_offset_m
    }

    /// LiDAR maximum range, meters.
    #[getter]
    fn lidar_range(&self) -> f32 {
        self.batch.world().cfg.lidar.max_range_m
    }

    /// Camera image (height, width).
    #[getter]
    fn camera_shape(&self) -> (usize, usize) {
        let c = &self.batch.world().cfg.camera;
        (c.height_px, c.width_px)
    }

    /// Occupancy grid cells per side.
    #[getter]
    fn occupancy_cells(&self) -> usize {
        self.batch.world().cfg.occupancy.size_cells
    }

    /// Names of the `state` observation's values.
    #[getter]
    fn state_fields(&self) -> Vec<&'static str> {
        STATE_FIELDS.to_vec()
    }

    /// Lower corner of the action box the batch takes (motor, steering): the unit box's
    /// with `normalized_actions`, else the vehicle's.
    #[getter]
    fn action_low(&self) -> [f32; 2] {
        if self.normalized_actions {
            [-1.0, -1.0]
        } else {
            self.action_box.low
        }
    }

    /// Upper corner of the action box the batch takes (motor, steering).
    #[getter]
    fn action_high(&self) -> [f32; 2] {
        if self.normalized_actions {
            [1.0, 1.0]
        } else {
            self.action_box.high
        }
    }

    /// Whether actions are taken in the unit box and mapped onto the vehicle's.
    #[getter]
    fn normalized_actions(&self) -> bool {
        self.normalized_actions
    }

    /// Bounds (low, high) of each value of the `state` observation, in `state_fields` order.
    #[getter]
    fn state_bounds(&self) -> Vec<(f64, f64)> {
        let w = self.batch.world();
        state_bounds(&w.cfg, &w.track).to_vec()
    }

    /// The options this batch runs with (every one given), as `RaceVectorEnv`'s keyword
    /// arguments; `sensors` lists the computed ones (without "state").
    #[getter]
    fn options<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        options_dict(py, &self.batch.world().cfg.options())
    }

    /// The reward terms in effect, by name.
    #[getter]
    fn reward_terms(&self) -> Vec<(&'static str, f64)> {
        let terms = self.batch.world().cfg.reward.terms();
        terms.iter().map(|&(k, v)| (k, decimal_f64(v))).collect()
    }

    /// Episode time limit, physics steps.
    #[getter]
    fn max_episode_steps(&self) -> u32 {
        self.batch.world().cfg.max_episode_steps
    }

    /// The scenario's name.
    #[getter]
    fn scenario(&self) -> &'static str {
        self.batch.world().cfg.scenario.kind.name()
    }

    /// Physics steps per agent step.
    #[getter]
    fn action_repeat(&self) -> u32 {
        self.batch.world().cfg.action_repeat
    }

    /// The track.
    #[getter]
    fn track(&self) -> PyTrack {
        PyTrack {
            inner: self.batch.world().track.clone(),
        }
    }

    /// The internal observation arrays (overwritten by every step/reset).
    fn obs_arrays<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        self.obs.dict(py)
    }

    /// The internal final-observation arrays (SAME_STEP autoreset).
    fn final_obs_arrays<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        self.final_obs.dict(py)
    }

    /// The internal info arrays.
    fn info_arrays<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        self.info.dict(py)
    }

    /// The internal final-info arrays (SAME_STEP autoreset).
    fn final_info_arrays<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        self.final_info.dict(py)
    }

    /// The internal (reward, terminated, truncated) arrays.
    #[allow(clippy::type_complexity)]
    fn step_arrays<'py>(
        &self,
        py: Python<'py>,
    ) -> (
        Bound<'py, PyArray1<f32>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<bool>>,
    ) {
        (
            self.reward.bind(py).clone(),
            self.terminated.bind(py).clone(),
            self.truncated.bind(py).clone(),
        )
    }

    /// Resets environments (all, or where `mask` is true); `poses` is (num_envs, num_cars, 3) float64.
    #[pyo3(signature = (seed = None, mask = None, poses = None))]
    fn reset(
        slf: &Bound<'_, Self>,
        py: Python<'_>,
        seed: Option<u64>,
        mask: Option<PyReadonlyArray1<'_, bool>>,
        poses: Option<PyReadonlyArray3<'_, f64>>,
    ) -> PyResult<()> {
        let mut this = slf.try_borrow_mut().map_err(|_| concurrent_call("reset"))?;
        let this = &mut *this;
        let n = this.batch.num_envs();
        let cars = this.batch.world().num_cars();
        let mask_vec: Option<Vec<bool>> = mask
            .as_ref()
            .map(|m| m.as_array().iter().copied().collect());
        let pose_vec: Option<Vec<CarState>> = match &poses {
            Some(p) => {
                let shape = p.shape();
                if shape != [n, cars, 3] {
                    return Err(PyValueError::new_err(format!(
                        "poses must have shape (num_envs, num_cars, 3) = ({n}, {cars}, 3), got {shape:?}"
                    )));
                }
                let a = p.as_array();
                Some(
                    a.outer_iter()
                        .flat_map(|env| {
                            env.outer_iter()
                                .map(|c| CarState::at(c[0], c[1], c[2]))
                                .collect::<Vec<_>>()
                        })
                        .collect(),
                )
            }
            None => None,
        };
        let mut views = ObsViews::new(py, &this.obs)?;
        let obs = views.buffers()?;
        let batch = &mut this.batch;
        let infos = &mut this.infos;
        guarded("reset", || {
            py.detach(|| batch.reset(seed, mask_vec.as_deref(), pose_vec.as_deref(), obs, infos))
                .map_err(sim_err)
        })?;
        drop(views);
        this.info.fill(py, &this.infos)
    }

    /// Steps all environments with `actions`, a (num_envs, 2) float32 array (motor, steering).
    ///
    /// Without `out`, everything goes into the internal arrays (`obs_arrays()`,
    /// `step_arrays()`, `info_arrays()`) and the call returns None. With `out`, a dict with
    /// one array per key of `obs_arrays()` (same dtype and shape), the observations go there
    /// (every element is written, so `numpy.empty_like` buffers are fine) and the call returns
    /// new arrays `(reward float64, terminated, truncated, infos)`, the infos in Gymnasium's
    /// layout (each key and its all-true `_key` mask); `info_arrays()` is then not updated.
    #[pyo3(signature = (actions, out=None))]
    fn step<'py>(
        slf: &Bound<'py, Self>,
        py: Python<'py>,
        actions: numpy::PyReadonlyArray2<'py, f32>,
        out: Option<Bound<'py, PyDict>>,
    ) -> PyResult<Option<StepResult<'py>>> {
        let mut this = slf.try_borrow_mut().map_err(|_| concurrent_call("step"))?;
        this.step_impl(py, actions, out, true)
    }

    /// One step of a one-env batch for the single `gymnasium.Env`, in new Python objects only:
    /// `(obs, reward, terminated, truncated, info)` with `obs` a dict of arrays without the batch
    /// axis (the observed sensors, and "state" if `with_state`) and `info` of Python scalars.
    fn step_one<'py>(
        slf: &Bound<'py, Self>,
        py: Python<'py>,
        actions: numpy::PyReadonlyArray2<'py, f32>,
        with_state: bool,
    ) -> PyResult<SingleStep<'py>> {
        let mut this = slf.try_borrow_mut().map_err(|_| concurrent_call("step"))?;
        let this = &mut *this;
        if this.batch.num_envs() != 1 {
            return Err(PyValueError::new_err(format!(
                "step_one needs a batch of one environment, this one has {}",
                this.batch.num_envs()
            )));
        }
        this.step_impl(py, actions, None, false)?;
        /// A new array of env 0's row of `a`, without the batch axis.
        fn one<'py, T: numpy::Element + Copy, D: numpy::ndarray::Dimension>(
            py: Python<'py>,
            a: &Py<numpy::PyArray<T, D>>,
        ) -> PyResult<Bound<'py, PyAny>> {
            let a = a.bind(py);
            let shape = a.shape()[1..].to_vec();
            let flat = PyArray1::from_slice(py, a.readonly().as_slice()?);
            Ok(flat.reshape(shape)?.into_any())
        }
        let obs = PyDict::new(py);
        if let Some(a) = &this.obs.lidar {
            obs.set_item(pyo3::intern!(py, "lidar"), one(py, a)?)?;
        }
        if let Some(a) = &this.obs.camera {
            obs.set_item(pyo3::intern!(py, "camera"), one(py, a)?)?;
        }
        if let Some(a) = &this.obs.occupancy {
            obs.set_item(pyo3::intern!(py, "occupancy"), one(py, a)?)?;
        }
        if with_state {
            obs.set_item(pyo3::intern!(py, "state"), one(py, &this.obs.state)?)?;
        }
        let info = PyDict::new(py);
        let i = &this.infos[0];
        for &(name, _, field) in &INFO_FIELDS {
            match field {
                Field::F64(f) => info.set_item(name, f(i))?,
                Field::I64(f) => info.set_item(name, f(i))?,
                Field::Bool(f) => info.set_item(name, f(i))?,
            }
        }
        let reward = this.reward.bind(py).readonly().as_slice()?[0] as f64;
        let terminated = this.terminated.bind(py).readonly().as_slice()?[0];
        let truncated = this.truncated.bind(py).readonly().as_slice()?[0];
        Ok((obs, reward, terminated, truncated, info))
    }

    /// The actions of rule-based driver `name` for every ego car now: (num_envs, 2) float32 in
    /// the batch's action box (the unit box with `normalized_actions`). Each environment keeps
    /// its own driver of that name, whose controller state carries from call to call and is
    /// cleared at the environment's episode start.
    fn driver_actions<'py>(
        slf: &Bound<'py, Self>,
        py: Python<'py>,
        name: &str,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let mut this = slf
            .try_borrow_mut()
            .map_err(|_| concurrent_call("driver_actions"))?;
        let this = &mut *this;
        let kind: DriverKind = parse(name)?;
        let n = this.batch.num_envs();
        let drivers = this
            .ego_drivers
            .entry(kind.name())
            .or_insert_with(|| (0..n).map(|_| Driver::new(kind.clone())).collect());
        let mut out = vec![0.0f32; 2 * n];
        let batch = &mut this.batch;
        guarded("driver_actions", || {
            py.detach(|| batch.driver_actions(drivers, &mut out))
                .map_err(sim_err)
        })?;
        if this.normalized_actions {
            for a in out.chunks_mut(2) {
                let u = this.action_box.to_unit([a[0], a[1]]);
                a.copy_from_slice(&u);
            }
        }
        PyArray1::from_vec(py, out).reshape([n, 2])
    }

    /// Top-down RGB frame (H, W, 3) uint8 of environment `index`.
    fn render<'py>(
        slf: &Bound<'py, Self>,
        py: Python<'py>,
        index: usize,
    ) -> PyResult<Bound<'py, numpy::PyArray3<u8>>> {
        let mut this = slf
            .try_borrow_mut()
            .map_err(|_| concurrent_call("render"))?;
        let this = &mut *this;
        let n = this.batch.num_envs();
        if index >= n {
            return Err(PyValueError::new_err(format!(
                "env index {index} out of range for num_envs = {n}"
            )));
        }
        let (px, w, h) = guarded("render", || {
            Ok(this.batch.render_topdown(index, &RenderConfig::default()))
        })?;
        let flat = PyArray1::from_vec(py, px);
        flat.reshape([h, w, 3])
    }

    /// Per-car state of every environment: (num_envs, num_cars, 5) float64 of (x, y, yaw, speed, steer).
    fn car_states<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, numpy::PyArray3<f64>>> {
        let rows: Vec<Vec<Vec<f64>>> = self
            .batch
            .envs()
            .iter()
            .map(|e| {
                e.cars()
                    .iter()
                    .map(|c| vec![c.x, c.y, c.yaw, c.speed, c.steer])
                    .collect()
            })
            .collect();
        numpy::PyArray3::from_vec3(py, &rows).map_err(|e| PyValueError::new_err(e.to_string()))
    }

    /// The car's geometry and limits (`VehicleParams`), by field name: meters, m/s, m/s^2,
    /// radians, seconds as each name says.
    #[getter]
    fn vehicle<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let v = &self.batch.world().cfg.vehicle;
        let d = PyDict::new(py);
        for (k, x) in [
            ("wheelbase_m", v.wheelbase_m),
            ("length_m", v.length_m),
            ("width_m", v.width_m),
            ("rear_overhang_m", v.rear_overhang_m),
            ("max_speed_mps", v.max_speed_mps),
            ("max_steer_rad", v.max_steer_rad),
        ] {
            d.set_item(k, decimal_f64(x))?;
        }
        Ok(d)
    }

    /// What each environment's episode drew beside the poses: `opponent_speed_mps`
    /// (num_envs, num_opponents) float32, each opponent's cruise speed this episode, and
    /// `decision_phase_steps` (num_envs,) int64, the physics step of the opponents' first
    /// decision.
    fn race_draws<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let envs = self.batch.envs();
        let speeds: Vec<Vec<f32>> = envs.iter().map(|e| e.opponent_speeds_mps()).collect();
        let phases: Vec<i64> = envs
            .iter()
            .map(|e| e.decision_phase_steps() as i64)
            .collect();
        let d = PyDict::new(py);
        let opponents = speeds.first().map_or(0, Vec::len);
        let flat: Vec<f32> = speeds.into_iter().flatten().collect();
        d.set_item(
            "opponent_speed_mps",
            numpy::PyArray1::from_vec(py, flat).reshape([envs.len(), opponents])?,
        )?;
        d.set_item(
            "decision_phase_steps",
            numpy::PyArray1::from_vec(py, phases),
        )?;
        Ok(d)
    }

    /// Per-car progress of every environment: (num_envs, num_cars, 4) float64 of
    /// (cumulative progress in laps, completed laps, last lap time s, best lap time s).
    fn car_progress<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, numpy::PyArray3<f64>>> {
        let track = &self.batch.world().track;
        let rows: Vec<Vec<Vec<f64>>> = self
            .batch
            .envs()
            .iter()
            .map(|e| {
                e.progress()
                    .iter()
                    .map(|p| {
                        vec![
                            p.progress_laps(track),
                            p.laps() as f64,
                            p.last_lap_s(),
                            p.best_lap_s(),
                        ]
                    })
                    .collect()
            })
            .collect();
        numpy::PyArray3::from_vec3(py, &rows).map_err(|e| PyValueError::new_err(e.to_string()))
    }

    /// Static obstacles of environment `index`: (K, 5) float64 of (x, y, yaw, length, width).
    fn obstacles<'py>(&self, py: Python<'py>, index: usize) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let env = self.batch.envs().get(index).ok_or_else(|| {
            PyValueError::new_err(format!(
                "env index {index} out of range for num_envs = {}",
                self.batch.num_envs()
            ))
        })?;
        let rows: Vec<Vec<f64>> = env
            .obstacles()
            .iter()
            .map(|o| {
                vec![
                    o.center.x as f64,
                    o.center.y as f64,
                    o.axis.y.atan2(o.axis.x) as f64,
                    2.0 * o.half_length as f64,
                    2.0 * o.half_width as f64,
                ]
            })
            .collect();
        if rows.is_empty() {
            return Ok(PyArray2::zeros(py, [0, 5], false));
        }
        PyArray2::from_vec2(py, &rows).map_err(|e| PyValueError::new_err(e.to_string()))
    }
}

impl PyBatch {
    /// [`PyBatch::step`]; `fill_info`: update the internal info arrays when writing into them.
    fn step_impl<'py>(
        &mut self,
        py: Python<'py>,
        actions: numpy::PyReadonlyArray2<'py, f32>,
        out: Option<Bound<'py, PyDict>>,
        fill_info: bool,
    ) -> PyResult<Option<StepResult<'py>>> {
        let n = self.batch.num_envs();
        if actions.shape() != [n, 2] {
            return Err(PyValueError::new_err(format!(
                "actions must have shape (num_envs, 2) = ({n}, 2), got {:?}",
                actions.shape()
            )));
        }
        let given = actions
            .as_slice()
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        let mapped: Vec<f32>;
        let acts = if self.normalized_actions {
            let b = self.action_box;
            mapped = given
                .chunks(2)
                .flat_map(|u| b.from_unit([u[0], u[1]]))
                .collect();
            &mapped[..]
        } else {
            given
        };
        let mut views = match &out {
            Some(d) => ObsViews::from_dict(py, d, &self.obs)?,
            None => ObsViews::new(py, &self.obs)?,
        };
        let mut final_views = ObsViews::new(py, &self.final_obs)?;
        let mut reward = rw(py, &self.reward)?;
        let mut terminated = rw(py, &self.terminated)?;
        let mut truncated = rw(py, &self.truncated)?;
        let bufs = StepBuffers {
            obs: views.buffers()?,
            reward: reward
                .as_slice_mut()
                .map_err(|e| PyRuntimeError::new_err(e.to_string()))?,
            terminated: terminated
                .as_slice_mut()
                .map_err(|e| PyRuntimeError::new_err(e.to_string()))?,
            truncated: truncated
                .as_slice_mut()
                .map_err(|e| PyRuntimeError::new_err(e.to_string()))?,
            info: &mut self.infos,
            final_obs: final_views.buffers()?,
            final_info: Some(&mut self.final_infos),
        };
        let batch = &mut self.batch;
        guarded("step", || {
            py.detach(|| batch.step(acts, bufs)).map_err(sim_err)
        })?;
        if self.batch.autoreset() == AutoReset::SameStep {
            self.final_info.fill(py, &self.final_infos)?;
        }
        if out.is_none() {
            drop((views, final_views, reward, terminated, truncated));
            if fill_info {
                self.info.fill(py, &self.infos)?;
            }
            return Ok(None);
        }
        let as_f64 = reward.as_slice_mut()?.iter().map(|&r| r as f64);
        let mask = PyArray1::from_vec(py, vec![true; n]).into_any();
        Ok(Some((
            PyArray1::from_iter(py, as_f64),
            PyArray1::from_slice(py, terminated.as_slice_mut()?),
            PyArray1::from_slice(py, truncated.as_slice_mut()?),
            fresh_info_dict(py, &self.infos, &mask)?,
        )))
    }
}
