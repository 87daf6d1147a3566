//! The environment's contract, defined once: the names a user may type, the named options an
//! [`EnvConfig`] is built from, and the spaces that configuration implies.
//!
//! EnvPool's lesson: the spec (names, defaults, presets, ranges) lives in the native crate and
//! the Python layer only reads it. The bindings convert Python arguments into an
//! [`EnvOptions`] and call [`EnvConfig::from_options`]; they hold no default of their own.
//! Every name type parses with [`FromStr`], and an unknown name is a
//! [`SimError::UnknownName`] listing the allowed ones.

use std::str::FromStr;

use crate::config::decimal_f64;
use crate::drivers::DriverKind;
use crate::env::{CollisionMode, EnvConfig, Sensors, STATE_DIM, STATE_FIELDS};
use crate::error::SimError;
use crate::scenario::{ScenarioConfig, ScenarioKind, StartMode};
use crate::track::Track;
use crate::vehicle::VehicleModel;

/// One observation an environment can return.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Sensor {
    /// The ego's 2D LiDAR scan, meters.
    Lidar,
    /// The ego's first-person RGB camera.
    Camera,
    /// The ego-centric bird's-eye occupancy grid.
    Occupancy,
    /// The ego's state vector (see [`STATE_FIELDS`]), always computed.
    State,
}

impl Sensor {
    /// The names [`Sensor`] parses from, in the order of its variants.
    pub const NAMES: &'static [&'static str] = &["lidar", "camera", "occupancy", "state"];

    /// This sensor's name (its observation key).
    pub fn name(self) -> &'static str {
        match self {
            Sensor::Lidar => "lidar",
            Sensor::Camera => "camera",
            Sensor::Occupancy => "occupancy",
            Sensor::State => "state",
        }
    }

    /// The computed sensors of a list of observed ones (`State` is always computed).
    pub fn flags(observed: &[Sensor]) -> Sensors {
        Sensors {
            lidar: observed.contains(&Sensor::Lidar),
            camera: observed.contains(&Sensor::Camera),
            occupancy: observed.contains(&Sensor::Occupancy),
        }
    }

    /// The sensors `flags` computes, in the order of [`Sensor::NAMES`] (without `State`).
    pub fn observed(flags: Sensors) -> Vec<Sensor> {
        [
            (flags.lidar, Sensor::Lidar),
            (flags.camera, Sensor::Camera),
            (flags.occupancy, Sensor::Occupancy),
        ]
        .into_iter()
        .filter_map(|(on, s)| on.then_some(s))
        .collect()
    }
}

impl FromStr for Sensor {
    type Err = SimError;

    /// `lidar`, `camera`, `occupancy` or `state`.
    fn from_str(name: &str) -> Result<Self, SimError> {
        match name {
            "lidar" => Ok(Sensor::Lidar),
            "camera" => Ok(Sensor::Camera),
            "occupancy" => Ok(Sensor::Occupancy),
            "state" => Ok(Sensor::State),
            _ => Err(SimError::unknown("sensor", name, Sensor::NAMES)),
        }
    }
}

impl CollisionMode {
    /// The names [`CollisionMode`] parses from, in the order of its variants.
    pub const NAMES: &'static [&'static str] = &["terminate", "contact"];

    /// This mode's name.
    pub fn name(self) -> &'static str {
        match self {
            CollisionMode::Terminate => "terminate",
            CollisionMode::Contact => "contact",
        }
    }
}

impl FromStr for CollisionMode {
    type Err = SimError;

    /// `terminate` or `contact`.
    fn from_str(name: &str) -> Result<Self, SimError> {
        match name {
            "terminate" => Ok(CollisionMode::Terminate),
            "contact" => Ok(CollisionMode::Contact),
            _ => Err(SimError::unknown(
                "collision mode",
                name,
                CollisionMode::NAMES,
            )),
        }
    }
}

/// What a user chooses about an environment, by name; everything left out takes the default
/// ([`EnvOptions::default`]) or the scenario's preset ([`EnvConfig::preset`]).
#[derive(Clone, Debug, PartialEq)]
pub struct EnvOptions {
    /// The scenario, whose preset fills everything below that is `None` or not listed.
    pub scenario: ScenarioKind,
    /// Observed sensors (at least one).
    pub sensors: Vec<Sensor>,
    /// Physics steps per agent step.
    pub action_repeat: u32,
    /// Episode time limit in physics steps.
    pub max_episode_steps: u32,
    /// Collision handling.
    pub collision: CollisionMode,
    /// Ego start mode (`None`: the scenario's).
    pub start: Option<StartMode>,
    /// Static obstacles per episode (`None`: the scenario's).
    pub num_obstacles: Option<usize>,
    /// The opponents' drivers (`None`: the scenario's).
    pub opponents: Option<Vec<DriverKind>>,
    /// Arc-length gap between consecutive cars at the start, meters (`None`: the scenario's).
    pub opponent_gap_m: Option<f32>,
    /// Every opponent's cruise speed, m/s (`None`: each driver's own).
    pub opponent_speed_mps: Option<f32>,
    /// What a `drawn` start draws, by name ([`crate::scenario::StartDraws::OPTIONS`]).
    pub draws: Vec<(String, f64)>,
    /// Reward terms to override, by name ([`crate::config::RewardConfig::TERMS`]).
    pub reward: Vec<(String, f64)>,
    /// LiDAR options to override, by name ([`crate::config::LidarConfig::OPTIONS`]).
    pub lidar: Vec<(String, f64)>,
    /// Camera colors to override, by name ([`crate::config::CameraConfig::COLORS`]). The
    /// opponents take the obstacles' color unless `opponent_rgb` is given.
    pub colors: Vec<(String, [u8; 3])>,
    /// The vehicle model (its parameters the defaults; `vehicle_params` overrides them).
    pub vehicle_model: VehicleModel,
    /// The vehicle model's parameters to override, by name ([`VehicleModel::options`]: none
    /// for the kinematic car).
    pub vehicle_params: Vec<(String, f64)>,
    /// Sim-to-real options to override, by name ([`crate::config::SimToRealConfig::OPTIONS`]).
    pub sim_to_real: Vec<(String, f64)>,
}

impl Default for EnvOptions {
    /// The `single` scenario with [`EnvConfig::default`]'s sensors, repeat, limit and collisions.
    fn default() -> Self {
        let d = EnvConfig::default();
        EnvOptions {
            scenario: d.scenario.kind,
            sensors: Sensor::observed(d.sensors),
            action_repeat: d.action_repeat,
            max_episode_steps: d.max_episode_steps,
            collision: d.collision,
            start: None,
            num_obstacles: None,
            opponents: None,
            opponent_gap_m: None,
            opponent_speed_mps: None,
            draws: Vec::new(),
            reward: Vec::new(),
            lidar: Vec::new(),
            colors: Vec::new(),
            vehicle_model: d.vehicle_model,
            vehicle_params: Vec::new(),
            sim_to_real: Vec::new(),
        }
    }
}

impl EnvConfig {
    /// The preset of scenario `kind`: its cars, obstacles and start
    /// ([`ScenarioConfig::preset`]) and its reward ([`ScenarioKind::reward`]); everything
    /// else as [`EnvConfig::default`].
    pub fn preset(kind: ScenarioKind) -> EnvConfig {
        EnvConfig {
            scenario: ScenarioConfig::preset(kind),
            reward: kind.reward(),
            ..EnvConfig::default()
        }
    }

    /// The configuration `options` describe, validated: the scenario's preset with every
    /// given option applied. An unknown option name or a value out of range is an error
    /// naming it.
    ///
    /// # Errors
    /// [`SimError::Config`] naming an unknown option or scenario, or a value out of its range.
    pub fn from_options(options: &EnvOptions) -> Result<EnvConfig, SimError> {
        let o = options;
        let mut cfg = EnvConfig::preset(o.scenario);
        if o.sensors.is_empty() {
            return Err(SimError::Config(format!(
                "sensors must name at least one of {}",
                Sensor::NAMES.join(", ")
            )));
        }
        cfg.sensors = Sensor::flags(&o.sensors);
        cfg.action_repeat = o.action_repeat;
        cfg.max_episode_steps = o.max_episode_steps;
        cfg.collision = o.collision;
        let sc = &mut cfg.scenario;
        if let Some(s) = o.start {
            sc.start = s;
        }
        if let Some(k) = o.num_obstacles {
            sc.num_obstacles = k;
        }
        if let Some(d) = &o.opponents {
            sc.opponents = d.clone();
        }
        if let Some(g) = o.opponent_gap_m {
            sc.opponent_gap_m = g;
        }
        if let Some(v) = o.opponent_speed_mps {
            sc.opponent_speed_mps = Some(v);
        }
        for (name, v) in &o.draws {
            sc.draws.set(name, *v)?;
        }
        for (name, v) in &o.reward {
            cfg.reward.set(name, *v)?;
        }
        for (name, v) in &o.lidar {
            cfg.lidar.set(name, *v)?;
        }
        for (name, rgb) in &o.colors {
            cfg.camera.set_color(name, *rgb)?;
        }
        if !o.colors.iter().any(|(name, _)| name == "opponent_rgb") {
            cfg.camera.opponent_rgb = cfg.camera.obstacle_rgb;
        }
        cfg.vehicle_model = o.vehicle_model.clone();
        for (name, v) in &o.vehicle_params {
            cfg.vehicle_model.set(name, *v)?;
        }
        for (name, v) in &o.sim_to_real {
            cfg.sim_to_real.set(name, *v)?;
        }
        cfg.validate()?;
        Ok(cfg)
    }
}

impl EnvConfig {
    /// The options that build this configuration back (every one given, none left to the
    /// preset), for recording what an environment runs. Settings that have no option (the
    /// vehicle, the camera's geometry...) are not in it.
    pub fn options(&self) -> EnvOptions {
        let sc = &self.scenario;
        EnvOptions {
            scenario: sc.kind,
            sensors: Sensor::observed(self.sensors),
            action_repeat: self.action_repeat,
            max_episode_steps: self.max_episode_steps,
            collision: self.collision,
            start: Some(sc.start),
            num_obstacles: Some(sc.num_obstacles),
            opponents: Some(sc.opponents.clone()),
            opponent_gap_m: Some(sc.opponent_gap_m),
            opponent_speed_mps: sc.opponent_speed_mps,
            draws: named(sc.draws.values()),
            reward: named(self.reward.terms().map(|(k, v)| (k, decimal_f64(v)))),
            lidar: named(self.lidar.values()),
            colors: named(self.camera.colors()),
            vehicle_model: self.vehicle_model.with_defaults(),
            vehicle_params: self
                .vehicle_model
                .values()
                .into_iter()
                .map(|(k, v)| (k.to_string(), v))
                .collect(),
            sim_to_real: named(self.sim_to_real.values().map(|(k, v)| {
                // f32 options read back as their shortest decimals, like the LiDAR's.
                let v = if k == "actuator_delay_steps" {
                    v
                } else {
                    decimal_f64(v as f32)
                };
                (k, v)
            })),
        }
    }
}

/// `(name, value)` pairs with owned names.
fn named<T, const N: usize>(pairs: [(&str, T); N]) -> Vec<(String, T)> {
    pairs.into_iter().map(|(k, v)| (k.to_string(), v)).collect()
}

/// Margin around the walls' bounding box in the bounds of the state's position, meters (a car
/// placed off the track by a reset pose still lies inside them).
pub const STATE_POSITION_MARGIN_M: f64 = 50.0;

/// Finite bounds `(low, high)` of each value of the `state` observation (in the order of
/// [`STATE_FIELDS`]) for `cfg` on `track`: the position within the walls' bounding box plus
/// [`STATE_POSITION_MARGIN_M`], the yaw in `[-pi, pi]`, speed and steering within the vehicle's
/// limits, the yaw rate within [`crate::config::VehicleParams::max_yaw_rate_radps`] (twice that
/// with the single-track model, whose yaw rate overshoots the steady turn under braking), the
/// slip angle within `[-pi/2, pi/2]` (the velocity never points backwards), the track fraction
/// in `[0, 1]`. The single-track drift model can slide and spin: its bounds are those of
/// [`crate::vehicle::single_track_drift::state_bound`] and a slip angle in `[-pi, pi]`.
pub fn state_bounds(cfg: &EnvConfig, track: &Track) -> [(f64, f64); STATE_DIM] {
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in track.walls.iter().flat_map(|w| &w.points) {
        for (k, x) in [p.x as f64, p.y as f64].into_iter().enumerate() {
            lo[k] = lo[k].min(x);
            hi[k] = hi[k].max(x);
        }
    }
    let m = STATE_POSITION_MARGIN_M;
    let v = &cfg.vehicle;
    let pi = std::f64::consts::PI;
    let (speed, steer, yaw_rate, slip) = match &cfg.vehicle_model {
        VehicleModel::Kinematic => (
            v.max_speed_mps as f64,
            v.max_steer_rad as f64,
            v.max_yaw_rate_radps(),
            0.5 * pi,
        ),
        VehicleModel::SingleTrack(_) => (
            v.max_speed_mps as f64,
            v.max_steer_rad as f64,
            2.0 * v.max_yaw_rate_radps(),
            0.5 * pi,
        ),
        VehicleModel::SingleTrackDrift(p) => {
            let b = crate::vehicle::single_track_drift::state_bound(v, p);
            (b.speed_mps, v.max_steer_rad as f64, b.yaw_rate_radps, pi)
        }
    };
    let bounds: [(&str, (f64, f64)); STATE_DIM] = [
        ("x_m", (lo[0] - m, hi[0] + m)),
        ("y_m", (lo[1] - m, hi[1] + m)),
        ("yaw_rad", (-pi, pi)),
        ("speed_mps", (0.0, speed)),
        ("steer_rad", (-steer, steer)),
        ("yaw_rate_radps", (-yaw_rate, yaw_rate)),
        ("slip_rad", (-slip, slip)),
        ("track_fraction", (0.0, 1.0)),
    ];
    debug_assert!(bounds.iter().map(|b| b.0).eq(STATE_FIELDS));
    bounds.map(|b| b.1)
}
