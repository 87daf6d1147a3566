//! One racing environment: its configuration, the static world it lives in, and its state.
//!
//! A step flows one way: the ego's action and the opponents' drivers give controls ->
//! every car integrates `action_repeat` physics steps -> collisions -> progress,
//! laps and race result -> reward -> (after the last physics step) the sensors observe.

use std::sync::Arc;

use crate::camera::Camera;
use crate::config::{
    CameraConfig, LidarConfig, OccupancyConfig, RenderConfig, RewardConfig, SimToRealConfig,
    VehicleParams, DT_S,
};
use crate::contact_response::ContactSlot;
use crate::drivers::{Driver, DriverInput};
use crate::error::SimError;
use crate::geometry::Obb;
use crate::lidar::Lidar;
use crate::noise::{noise_rng, CameraNoise, LidarNoise};
use crate::occupancy::OccupancyMap;
use crate::overlap::Contact;
use crate::progress::ProgressTracker;
use crate::render::{render_topdown, CarView, LidarView, Overlay};
use crate::rng::Rng;
use crate::scenario::{place, ScenarioConfig, ScenarioKind, StartMode};
use crate::track::checks::check_point;
use crate::track::Track;
use crate::vehicle::delay::ActuatorDelay;
use crate::vehicle::{wrap_angle, CarState, Control, VehicleModel};

mod step;

/// Which sensors are computed (only observed sensors cost time).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Sensors {
    /// The 2D LiDAR scan of the ego car.
    pub lidar: bool,
    /// The ego's first-person RGB camera.
    pub camera: bool,
    /// The ego-centric occupancy grid.
    pub occupancy: bool,
}

/// What happens when a car touches a wall or another body.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CollisionMode {
    /// The seed paper's rule: an ego collision terminates the episode.
    Terminate,
    /// Contact: rapier2d resolves the contact (see [`crate::contact_response`]): the car bumps off the
    /// wall, obstacle or other car and loses speed instead of passing through; the collision
    /// penalty still applies and the episode continues.
    Contact,
}

/// Number of values in the `state` observation: see [`STATE_FIELDS`].
pub const STATE_DIM: usize = 8;
/// Names (with units) of the `state` observation's values, by index: 0 `x_m`, 1 `y_m` (rear
/// axle, meters), 2 `yaw_rad` (heading, (-pi, pi]), 3 `speed_mps` (kinematic: along the heading;
/// single-track: of the center of gravity), 4 `steer_rad` (front wheels), 5 `yaw_rate_radps`
/// (kinematic: `speed tan(steer) / wheelbase`; single-track: its state), 6 `slip_rad` (slip
/// angle at the center of gravity; 0 for the kinematic car), 7 `track_fraction` (of a lap from
/// the start line, [0, 1)).
pub const STATE_FIELDS: [&str; STATE_DIM] = [
    "x_m",
    "y_m",
    "yaw_rad",
    "speed_mps",
    "steer_rad",
    "yaw_rate_radps",
    "slip_rad",
    "track_fraction",
];

/// Full configuration of an environment. Start from a scenario's preset
/// ([`EnvConfig::preset`], its reward included) or from named options
/// ([`EnvConfig::from_options`]); both are defined in [`crate::spec`].
#[derive(Clone, Debug, PartialEq)]
pub struct EnvConfig {
    /// Car geometry, limits and servos (all cars share them).
    pub vehicle: VehicleParams,
    /// Which model moves the cars (all cars share it): kinematic by default.
    pub vehicle_model: VehicleModel,
    /// The ego's sim-to-real perturbations (actuator delay, LiDAR dropout, camera noise).
    pub sim_to_real: SimToRealConfig,
    /// LiDAR geometry.
    pub lidar: LidarConfig,
    /// Camera.
    pub camera: CameraConfig,
    /// Occupancy grid.
    pub occupancy: OccupancyConfig,
    /// Reward terms.
    pub reward: RewardConfig,
    /// Who is on the track and where they start.
    pub scenario: ScenarioConfig,
    /// Observed sensors.
    pub sensors: Sensors,
    /// Physics steps per agent step (action held, sensors computed once at the end).
    pub action_repeat: u32,
    /// Episode time limit in physics steps (truncation).
    pub max_episode_steps: u32,
    /// Collision handling.
    pub collision: CollisionMode,
    /// Rule-based opponents decide every this many physics steps (4 = 25 Hz), independent
    /// of the ego's action repeat.
    pub driver_period_steps: u32,
}

impl Default for EnvConfig {
    fn default() -> Self {
        EnvConfig {
            vehicle: VehicleParams::default(),
            vehicle_model: VehicleModel::default(),
            sim_to_real: SimToRealConfig::default(),
            lidar: LidarConfig::default(),
            camera: CameraConfig::default(),
            occupancy: OccupancyConfig::default(),
            reward: RewardConfig::default(),
            scenario: ScenarioConfig::preset(ScenarioKind::Single),
            sensors: Sensors {
                lidar: true,
                camera: false,
                occupancy: false,
            },
            action_repeat: 1,
            max_episode_steps: 2000,
            collision: CollisionMode::Terminate,
            driver_period_steps: 4,
        }
    }
}

impl EnvConfig {
    /// Checks every value is in its allowed range.
    ///
    /// # Errors
    /// [`SimError::Config`] naming the first value out of its range (the vehicle, its model,
    /// the sensors, the reward, the scenario and the drawn starts).
    pub fn validate(&self) -> Result<(), SimError> {
        if self.action_repeat == 0 || self.action_repeat > 1000 {
            return Err(SimError::Config(format!(
                "action_repeat must be in 1..=1000, got {}",
                self.action_repeat
            )));
        }
        if self.driver_period_steps == 0 || self.driver_period_steps > 1000 {
            return Err(SimError::Config(format!(
                "driver_period_steps must be in 1..=1000, got {}",
                self.driver_period_steps
            )));
        }
        if self.max_episode_steps == 0 {
            return Err(SimError::Config(
                "max_episode_steps must be at least 1 physics step, got 0".into(),
            ));
        }
        let v = &self.vehicle;
        for (name, x) in [
            ("wheelbase_m", v.wheelbase_m),
            ("length_m", v.length_m),
            ("width_m", v.width_m),
            ("max_speed_mps", v.max_speed_mps),
            ("max_accel_mps2", v.max_accel_mps2),
            ("max_decel_mps2", v.max_decel_mps2),
            ("speed_time_constant_s", v.speed_time_constant_s),
            ("max_steer_rad", v.max_steer_rad),
            ("max_steer_rate_radps", v.max_steer_rate_radps),
        ] {
            if !(x.is_finite() && x > 0.0) {
                return Err(SimError::Config(format!(
                    "vehicle {name} must be positive and finite, got {x}"
                )));
            }
        }
        if v.max_steer_rad >= std::f32::consts::FRAC_PI_2 {
            return Err(SimError::Config(format!(
                "vehicle max_steer_rad must be below pi/2, got {}",
                v.max_steer_rad
            )));
        }
        if !(0.0..1.0).contains(&v.min_motor) {
            return Err(SimError::Config(format!(
                "vehicle min_motor must be in [0, 1), got {}",
                v.min_motor
            )));
        }
        // The collision test looks at each physics step's end pose: a car that moved more
        // than its own length in one step could pass through a wall (a zero-thick segment).
        if v.max_speed_mps as f64 * DT_S > v.length_m as f64 {
            return Err(SimError::Config(format!(
                "vehicle max_speed_mps {} moves a car farther than its length_m {} in one \
                 {DT_S} s physics step, so it could pass through walls: it must be at most {:.2}",
                v.max_speed_mps,
                v.length_m,
                v.length_m as f64 / DT_S
            )));
        }
        self.vehicle_model.validate()?;
        self.vehicle_model.check_step(&self.vehicle, DT_S)?;
        self.sim_to_real.validate()?;
        self.lidar.validate()?; // also when only the drivers or nobody scans
        self.reward.validate()?;
        self.scenario.validate()?;
        let sc = &self.scenario;
        if let Some(speed) = sc.opponent_speed_mps {
            if speed > v.max_speed_mps {
                return Err(SimError::Config(format!(
                    "opponent_speed_mps must be at most the vehicle's top speed ({} m/s), got \
                     {speed}",
                    v.max_speed_mps
                )));
            }
        }
        if sc.start == StartMode::Drawn && sc.draws.decision_phase_steps >= self.driver_period_steps
        {
            return Err(SimError::Config(format!(
                "draws decision_phase_steps must be below the opponents' decision period ({} \
                 physics steps), got {}",
                self.driver_period_steps, sc.draws.decision_phase_steps
            )));
        }
        let cars = self.scenario.num_cars();
        if cars > 1 && self.scenario.opponent_gap_m < v.length_m {
            return Err(SimError::Config(format!(
                "opponent_gap_m {} is shorter than a car (length_m {}): the cars would start \
                 on top of each other; it must be at least {}",
                self.scenario.opponent_gap_m, v.length_m, v.length_m
            )));
        }
        let closest = self.scenario.opponent_gap_m - self.scenario.draws.gap_jitter_m;
        if cars > 1 && self.scenario.start == StartMode::Drawn && closest < v.length_m {
            return Err(SimError::Config(format!(
                "draws gap_jitter_m {} lets a drawn gap reach {closest} m, shorter than a car \
                 (length_m {}): it must be at most opponent_gap_m - length_m = {}",
                self.scenario.draws.gap_jitter_m,
                v.length_m,
                self.scenario.opponent_gap_m - v.length_m
            )));
        }
        Ok(())
    }
}

/// Static, shared world: the track and the sensors' per-track structures.
pub struct World {
    /// The circuit.
    pub track: Arc<Track>,
    /// The configuration every environment of this world uses.
    pub cfg: EnvConfig,
    /// LiDAR (built when observed or when a driver needs scans).
    pub lidar: Option<Lidar>,
    /// Camera (built when observed).
    pub camera: Option<Camera>,
    /// Occupancy grid (built when observed).
    pub occupancy: Option<OccupancyMap>,
    /// The limits (low, high) every car's state is kept in, in the order of [`STATE_FIELDS`]:
    /// the `state` observation's bounds ([`crate::spec::state_bounds`]) widened by a rounding's
    /// slack ([`STATE_SLACK`]); a physics step that leaves them is refused
    /// ([`SimError::NonFinite`]).
    pub state_bounds: [(f64, f64); STATE_DIM],
}

impl World {
    /// Validates `cfg` and builds the sensors it needs.
    ///
    /// # Errors
    /// [`SimError::Config`] from [`EnvConfig::validate`] or a sensor's build;
    /// [`SimError::Interrupted`] when an interrupt stops the build.
    pub fn new(track: Arc<Track>, cfg: EnvConfig) -> Result<World, SimError> {
        cfg.validate()?;
        cfg.scenario.check_fits(&track, &cfg.vehicle)?;
        let needs_lidar =
            cfg.sensors.lidar || cfg.scenario.opponents.iter().any(|d| d.needs_scan());
        let lidar = if needs_lidar {
            Some(Lidar::new(&track, cfg.lidar.clone())?)
        } else {
            None
        };
        let camera = if cfg.sensors.camera {
            Some(Camera::new(&track, cfg.camera.clone())?)
        } else {
            None
        };
        let occupancy = if cfg.sensors.occupancy {
            Some(OccupancyMap::new(&track, cfg.occupancy.clone())?)
        } else {
            None
        };
        Ok(World {
            state_bounds: state_limits(&cfg, &track),
            track,
            cfg,
            lidar,
            camera,
            occupancy,
        })
    }

    /// Number of cars per environment (ego first).
    pub fn num_cars(&self) -> usize {
        self.cfg.scenario.num_cars()
    }

    /// Floats per LiDAR observation (0 when not observed).
    pub fn lidar_len(&self) -> usize {
        if self.cfg.sensors.lidar {
            self.cfg.lidar.num_rays
        } else {
            0
        }
    }

    /// Bytes per camera frame (0 when not observed).
    pub fn camera_len(&self) -> usize {
        if self.cfg.sensors.camera {
            self.cfg.camera.width_px * self.cfg.camera.height_px * 3
        } else {
            0
        }
    }

    /// Cells per occupancy grid (0 when not observed).
    pub fn occupancy_len(&self) -> usize {
        if self.cfg.sensors.occupancy {
            self.cfg.occupancy.size_cells * self.cfg.occupancy.size_cells
        } else {
            0
        }
    }
}

/// Relative slack of the state limits ([`World::state_bounds`]): rounding at a bound (a speed
/// of -1e-17 m/s) is not a state leaving it.
pub const STATE_SLACK: f64 = 1e-6;

/// The limits every car's state is kept in on `track` ([`World::state_bounds`]).
pub fn state_limits(cfg: &EnvConfig, track: &Track) -> [(f64, f64); STATE_DIM] {
    crate::spec::state_bounds(cfg, track).map(|(lo, hi)| {
        let slack = STATE_SLACK * (1.0 + (hi - lo).abs());
        (lo - slack, hi + slack)
    })
}

/// Outcome of a head-to-head race so far.
///
/// The race is one lap to a common finish line at the ego's start: a car that starts `d`
/// meters ahead of it along the centerline (signed, within half a lap) finishes when it has
/// driven `L - d` (an opponent 3 m ahead needs `L - 3`, one 3 m behind `L + 3`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum RaceResult {
    /// Nobody has finished the first lap yet (or there are no opponents).
    #[default]
    Undecided,
    /// The ego crossed the finish line strictly before every opponent.
    Won,
    /// An opponent crossed the finish line first (or at the same physics step).
    Lost,
}

/// Per-environment summary after a step or reset (the ego car's view).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EnvInfo {
    /// Cumulative progress since the episode's start, laps (completed laps + fraction).
    pub progress: f64,
    /// Position on the track as a fraction of a lap from the start line, `[0, 1)`.
    pub track_fraction: f64,
    /// Completed laps this episode.
    pub laps: u32,
    /// Last completed lap's time, seconds (NaN before the first).
    pub last_lap_time_s: f64,
    /// Best lap time this episode, seconds (NaN before the first).
    pub best_lap_time_s: f64,
    /// The ego collided during this step (`contact.any()`).
    pub collision: bool,
    /// What the ego touched during this step: a wall, another car, a static obstacle (all
    /// false without a collision; several when it touched several in the step's physics steps).
    pub contact: Contact,
    /// The ego faces against the driving direction.
    pub wrong_way: bool,
    /// Simulated time since the episode's start, seconds.
    pub time_s: f64,
    /// Agent steps taken this episode.
    pub agent_steps: u32,
    /// Sum of rewards this episode.
    pub episode_return: f64,
    /// Head-to-head race result.
    pub race: RaceResult,
    /// The ego's front axle spin rate, rad/s (a state of the single-track drift model; 0 for
    /// the other models).
    pub wheel_speed_front_radps: f64,
    /// The ego's rear axle spin rate, rad/s (as the front's).
    pub wheel_speed_rear_radps: f64,
}

/// Scalar outcome of one agent step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepOutcome {
    /// The step's reward.
    pub reward: f32,
    /// The episode ended by a collision (terminate mode).
    pub terminated: bool,
    /// The episode hit its time limit.
    pub truncated: bool,
}

/// Where one environment's observation goes (empty slices for sensors not observed).
pub struct ObsSlot<'a> {
    /// `num_rays` floats.
    pub lidar: &'a mut [f32],
    /// `H * W * 3` bytes.
    pub camera: &'a mut [u8],
    /// `cells * cells` bytes.
    pub occupancy: &'a mut [u8],
    /// [`STATE_DIM`] floats.
    pub state: &'a mut [f32],
}

/// Most cars in one environment: the ego plus the at most
/// [`crate::scenario::MAX_OPPONENTS`] opponents [`ScenarioConfig::validate`] allows
/// (per-step scratch lives on the stack).
const MAX_CARS: usize = crate::scenario::MAX_OPPONENTS + 1;

/// The mutable state of one environment.
#[derive(Clone, Debug)]
pub struct Env {
    cars: Vec<CarState>,
    crashed: Vec<bool>,
    drivers: Vec<Driver>,
    driver_controls: Vec<Control>,
    race_distance_m: Vec<f64>,
    progress: Vec<ProgressTracker>,
    obstacles: Vec<Obb>,
    rng: Rng,
    /// The sensor noise's own stream ([`noise_rng`]).
    noise_rng: Rng,
    /// The ego's commands on their way to the actuators.
    ego_delay: ActuatorDelay,
    /// This episode's camera brightness gain.
    camera_gain: f32,
    /// The opponents decide at the physics steps `phase, phase + period, ...` of an episode.
    decision_phase_steps: u32,
    physics_steps: u32,
    agent_steps: u32,
    prev_steer: f32,
    /// What the ego touched during the current agent step.
    ego_contact: Contact,
    episode_return: f64,
    race: RaceResult,
    scratch_bodies: Vec<Obb>,
    scratch_colored: Vec<(Obb, [u8; 3])>,
    scratch_scan: Vec<f32>,
    contact: ContactSlot,
}

/// How far outside the track's edges a reset pose may lie, meters (a car may be placed
/// touching or overlapping a wall, not off the circuit).
pub const POSE_OFF_TRACK_TOLERANCE_M: f32 = 0.5;

/// Reset poses validated and normalized: finite, within the coordinate bounds, on the track
/// (at most [`POSE_OFF_TRACK_TOLERANCE_M`] outside its edges), speed and steering within the
/// vehicle's limits, yaw wrapped into (-pi, pi].
fn checked_poses(
    track: &Track,
    vehicle: &VehicleParams,
    poses: &[CarState],
) -> Result<Vec<CarState>, SimError> {
    poses
        .iter()
        .enumerate()
        .map(|(k, c)| {
            if !c.yaw.is_finite() {
                return Err(SimError::Config(format!(
                    "reset pose of car {k} has yaw {:?}; it must be finite",
                    c.yaw
                )));
            }
            let (v, d) = (vehicle.max_speed_mps as f64, vehicle.max_steer_rad as f64);
            if !(c.speed.abs() <= v && c.steer.abs() <= d) {
                return Err(SimError::Config(format!(
                    "reset state of car {k} has speed {:?} m/s and steer {:?} rad; allowed are \
                     |speed| <= {v} m/s and |steer| <= {d} rad (the vehicle's limits)",
                    c.speed, c.steer
                )));
            }
            check_point(c.x, c.y, &format!("reset position of car {k}"))?;
            let (outside, pr) = track.outside_m(c.position());
            if outside > POSE_OFF_TRACK_TOLERANCE_M {
                let (wr, wl) = track.widths_at(pr.s_m);
                return Err(SimError::Config(format!(
                    "reset position of car {k} ({}, {}) is {outside:.2} m outside the track: {:.2} m \
                     {} of the centerline at s = {:.2} m, where the track reaches {:.2} m that way; \
                     a pose must lie on the track (at most {POSE_OFF_TRACK_TOLERANCE_M} m beyond its edges)",
                    c.x,
                    c.y,
                    pr.lateral_m.abs(),
                    if pr.lateral_m >= 0.0 { "left" } else { "right" },
                    pr.s_m,
                    if pr.lateral_m >= 0.0 { wl } else { wr },
                )));
            }
            Ok(CarState {
                yaw: wrap_angle(c.yaw),
                ..*c
            })
        })
        .collect()
}

impl Env {
    /// A new environment with its own random stream (`seed`, `index`), placed for its first episode.
    ///
    /// # Errors
    /// [`SimError::Config`] when the first episode cannot be placed
    /// ([`crate::scenario::place`]).
    pub fn new(world: &World, seed: u64, index: u64) -> Result<Env, SimError> {
        let mut env = Env {
            cars: Vec::new(),
            crashed: Vec::new(),
            drivers: world
                .cfg
                .scenario
                .opponents
                .iter()
                .map(|k| Driver::new(k.clone()))
                .collect(),
            driver_controls: Vec::new(),
            race_distance_m: Vec::new(),
            progress: Vec::new(),
            obstacles: Vec::new(),
            rng: Rng::new(seed, index),
            noise_rng: noise_rng(seed, index),
            ego_delay: ActuatorDelay::new(
                world.cfg.sim_to_real.actuator_delay_steps,
                &world.cfg.vehicle,
            ),
            camera_gain: 1.0,
            decision_phase_steps: 0,
            physics_steps: 0,
            agent_steps: 0,
            prev_steer: 0.0,
            ego_contact: Contact::default(),
            episode_return: 0.0,
            race: RaceResult::Undecided,
            scratch_bodies: Vec::new(),
            scratch_colored: Vec::new(),
            scratch_scan: vec![0.0; world.cfg.lidar.num_rays],
            contact: ContactSlot::default(),
        };
        env.reset(world, None)?;
        Ok(env)
    }

    /// Restarts this environment's random streams (the scenario's and the noise's).
    pub fn reseed(&mut self, seed: u64, index: u64) {
        self.rng = Rng::new(seed, index);
        self.noise_rng = noise_rng(seed, index);
    }

    /// Starts a new episode; `poses` places every car (ego first) instead of the scenario's start.
    ///
    /// # Errors
    /// [`SimError::Config`] when `poses` does not give every car, or the scenario cannot place
    /// the cars or obstacles.
    pub fn reset(&mut self, world: &World, poses: Option<&[CarState]>) -> Result<(), SimError> {
        let cfg = &world.cfg;
        if let Some(p) = poses {
            if p.len() != cfg.scenario.num_cars() {
                return Err(SimError::Config(format!(
                    "reset poses give {} cars but the scenario has {} (ego + {} opponents)",
                    p.len(),
                    cfg.scenario.num_cars(),
                    cfg.scenario.opponents.len()
                )));
            }
        }
        let poses = poses
            .map(|p| checked_poses(&world.track, &cfg.vehicle, p))
            .transpose()?;
        let placement = place(
            &world.track,
            &cfg.scenario,
            &cfg.vehicle,
            poses.as_deref(),
            &mut self.rng,
        )?;
        for (k, d) in self.drivers.iter_mut().enumerate() {
            let kind = &cfg.scenario.opponents[k];
            let cruise = cfg
                .scenario
                .opponent_speed_mps
                .unwrap_or(kind.cruise_speed_mps());
            d.restart(kind.with_cruise_speed(cruise * placement.pace[k]));
        }
        self.decision_phase_steps = placement.decision_phase_steps;
        self.cars = placement.cars;
        self.obstacles = placement.obstacles;
        self.contact.reset(&self.obstacles);
        self.crashed = vec![false; self.cars.len()];
        self.progress = self
            .cars
            .iter()
            .map(|c| ProgressTracker::new(&world.track, c.position()))
            .collect();
        let len = world.track.length_m();
        let ego_start = self.progress[0].start_s_m();
        self.race_distance_m = self
            .progress
            .iter()
            .map(|p| {
                let mut d = (p.start_s_m() - ego_start).rem_euclid(len);
                if d > 0.5 * len {
                    d -= len;
                }
                len - d
            })
            .collect();
        self.driver_controls = vec![Control::default(); self.drivers.len()];
        self.ego_delay.reset(&cfg.vehicle);
        self.camera_gain = CameraNoise::new(&cfg.sim_to_real).episode_gain(&mut self.noise_rng);
        self.physics_steps = 0;
        self.agent_steps = 0;
        self.prev_steer = 0.0;
        self.ego_contact = Contact::default();
        self.episode_return = 0.0;
        self.race = RaceResult::Undecided;
        Ok(())
    }

    /// The cars, ego first.
    pub fn cars(&self) -> &[CarState] {
        &self.cars
    }

    /// Each car's progress tracker, ego first.
    pub fn progress(&self) -> &[ProgressTracker] {
        &self.progress
    }

    /// The static obstacles of this episode.
    pub fn obstacles(&self) -> &[Obb] {
        &self.obstacles
    }

    /// Each opponent's cruise speed this episode, m/s (its driver's, or the scenario's
    /// `opponent_speed_mps`, times its drawn pace).
    pub fn opponent_speeds_mps(&self) -> Vec<f32> {
        self.drivers
            .iter()
            .map(|d| d.kind().cruise_speed_mps())
            .collect()
    }

    /// The physics step of the opponents' first decision this episode (their clock's phase).
    pub fn decision_phase_steps(&self) -> u32 {
        self.decision_phase_steps
    }

    /// Whether each car has crashed this episode (in terminate mode a crashed opponent stops where it is).
    pub fn crashed(&self) -> &[bool] {
        &self.crashed
    }

    /// One agent step with the ego's `action` (clipped into the action box): `action_repeat`
    /// physics steps, each through the phases in order (see `env/step.rs`), then the
    /// agent step's reward.
    ///
    /// A physics step that leaves any car's state non-finite or outside the bounds of the
    /// `state` observation ([`World::state_bounds`]) is refused: [`SimError::NonFinite`] names
    /// the car and its state, and the episode is over (reset the environment before stepping
    /// it again).
    ///
    /// # Errors
    /// [`SimError::NonFinite`] as above.
    pub fn step(&mut self, world: &World, action: Control) -> Result<StepOutcome, SimError> {
        let ego = action.clipped(&world.cfg.vehicle);
        let progress_before = self.progress[0].progress_laps(&world.track);
        let mut out = StepOutcome::default();
        self.ego_contact = Contact::default();
        for _ in 0..world.cfg.action_repeat {
            let controls = self.drive(world, ego);
            let before = self.integrate(world, &controls);
            self.check_states(world)?;
            if self.collide(world, &before) {
                self.check_states(world)?; // contact mode moved cars
            }
            self.advance_progress(world);
            (out.terminated, out.truncated) = self.episode_end(world);
            if out.terminated || out.truncated {
                break;
            }
        }
        out.reward = self.reward(world, ego, progress_before);
        Ok(out)
    }

    /// The command `driver` gives car `i` now (computing that car's LiDAR scan if it needs one);
    /// `dt_s` is the time until its next decision.
    pub fn decide(&mut self, world: &World, i: usize, driver: &mut Driver, dt_s: f32) -> Control {
        let cfg = &world.cfg;
        let needs_scan = driver.kind().needs_scan() && world.lidar.is_some();
        if needs_scan {
            self.scan_from(world, i);
        }
        let input = DriverInput {
            track: &world.track,
            car: &self.cars[i],
            s_m: self.progress[i].s_m(),
            scan: needs_scan.then_some(&self.scratch_scan[..]),
            lidar: &cfg.lidar,
            vehicle: &cfg.vehicle,
            vehicle_model: &cfg.vehicle_model,
            dt_s,
        };
        driver.act(&input)
    }

    /// The LiDAR scan of car `i` (others and obstacles as targets) into the scratch buffer.
    fn scan_from(&mut self, world: &World, i: usize) {
        let Some(lidar) = &world.lidar else { return };
        self.scratch_bodies.clear();
        for (j, c) in self.cars.iter().enumerate() {
            if j != i {
                self.scratch_bodies.push(c.footprint(&world.cfg.vehicle));
            }
        }
        self.scratch_bodies.extend_from_slice(&self.obstacles);
        let car = &self.cars[i];
        let origin = car.point_ahead(lidar.config().mount_offset_m);
        lidar.scan(
            origin,
            car.yaw as f32,
            &self.scratch_bodies,
            &mut self.scratch_scan,
        );
    }

    /// Computes the observed sensors of the ego car into `slot`.
    pub fn observe(&mut self, world: &World, slot: ObsSlot) {
        let vehicle = &world.cfg.vehicle;
        let (opponent_rgb, obstacle_rgb) =
            (world.cfg.camera.opponent_rgb, world.cfg.camera.obstacle_rgb);
        let ego = self.cars[0];
        self.scratch_bodies.clear();
        self.scratch_colored.clear();
        for c in self.cars.iter().skip(1) {
            let f = c.footprint(vehicle);
            self.scratch_bodies.push(f);
            self.scratch_colored.push((f, opponent_rgb));
        }
        for o in &self.obstacles {
            self.scratch_bodies.push(*o);
            self.scratch_colored.push((*o, obstacle_rgb));
        }
        let yaw = ego.yaw as f32;
        if !slot.lidar.is_empty() {
            if let Some(lidar) = &world.lidar {
                let origin = ego.point_ahead(lidar.config().mount_offset_m);
                lidar.scan(origin, yaw, &self.scratch_bodies, slot.lidar);
                LidarNoise::new(&world.cfg.lidar, &world.cfg.sim_to_real)
                    .apply(slot.lidar, &mut self.noise_rng);
            }
        }
        if !slot.camera.is_empty() {
            if let Some(cam) = &world.camera {
                cam.render(ego.position(), yaw, &self.scratch_colored, slot.camera);
                let noise = CameraNoise::new(&world.cfg.sim_to_real);
                if !noise.is_off() {
                    noise.apply(slot.camera, self.camera_gain, &mut self.noise_rng);
                }
            }
        }
        if !slot.occupancy.is_empty() {
            if let Some(occ) = &world.occupancy {
                occ.render(ego.position(), yaw, &self.scratch_bodies, slot.occupancy);
            }
        }
        if slot.state.len() == STATE_DIM {
            let yaw_rate = match world.cfg.vehicle_model {
                VehicleModel::Kinematic => ego.speed * ego.steer.tan() / vehicle.wheelbase_m as f64,
                VehicleModel::SingleTrack(_) | VehicleModel::SingleTrackDrift(_) => ego.yaw_rate,
            };
            let values = [
                ego.x,
                ego.y,
                ego.yaw,
                ego.speed,
                ego.steer,
                yaw_rate,
                ego.slip,
                self.progress[0].track_fraction(&world.track),
            ];
            for (o, v) in slot.state.iter_mut().zip(values) {
                *o = v as f32;
            }
        }
    }

    /// The ego's summary.
    pub fn info(&self, world: &World) -> EnvInfo {
        let p = &self.progress[0];
        EnvInfo {
            progress: p.progress_laps(&world.track),
            track_fraction: p.track_fraction(&world.track),
            laps: p.laps(),
            last_lap_time_s: p.last_lap_s(),
            best_lap_time_s: p.best_lap_s(),
            collision: self.ego_contact.any(),
            contact: self.ego_contact,
            wrong_way: p.wrong_way(),
            time_s: self.physics_steps as f64 * DT_S,
            agent_steps: self.agent_steps,
            episode_return: self.episode_return,
            race: self.race,
            wheel_speed_front_radps: self.cars[0].wheel_speed_front_radps,
            wheel_speed_rear_radps: self.cars[0].wheel_speed_rear_radps,
        }
    }
}

impl Env {
    /// A top-down RGB frame of this environment (row-major, row 0 at the top) and its
    /// (width, height): the track, every car (the ego in `cfg.ego_rgb`), the obstacles,
    /// the ego's LiDAR rays when a LiDAR exists, and progress and lap times as text.
    pub fn render_topdown(&mut self, world: &World, cfg: &RenderConfig) -> (Vec<u8>, usize, usize) {
        let vehicle = &world.cfg.vehicle;
        let cam = &world.cfg.camera;
        let mut cars: Vec<CarView> = self
            .obstacles
            .iter()
            .map(|o| CarView {
                footprint: *o,
                color: cam.obstacle_rgb,
            })
            .collect();
        for (i, c) in self.cars.iter().enumerate().rev() {
            cars.push(CarView {
                footprint: c.footprint(vehicle),
                color: if i == 0 {
                    cfg.ego_rgb
                } else {
                    cam.opponent_rgb
                },
            });
        }
        let mut ranges = Vec::new();
        let mut angles = Vec::new();
        let mut lidar_view = None;
        if let Some(lidar) = &world.lidar {
            self.scan_from(world, 0);
            ranges = self.scratch_scan.clone();
            angles = lidar.ray_angles();
            let ego = &self.cars[0];
            lidar_view = Some((
                ego.point_ahead(lidar.config().mount_offset_m),
                ego.yaw as f32,
            ));
        }
        let info = self.info(world);
        let text = Overlay {
            track_name: &world.track.name,
            time_s: info.time_s,
            laps: info.laps,
            progress_laps: info.progress,
            last_lap_time_s: info.last_lap_time_s,
            best_lap_time_s: info.best_lap_time_s,
            race_won: match info.race {
                RaceResult::Won => Some(true),
                RaceResult::Lost => Some(false),
                RaceResult::Undecided => None,
            },
        }
        .lines();
        let view = lidar_view.map(|(origin, yaw)| LidarView {
            origin,
            yaw,
            ranges: &ranges,
            angles: &angles,
        });
        let mut out = Vec::new();
        let (w, h) = render_topdown(&world.track, &cars, view, &text, cfg, &mut out);
        (out, w, h)
    }
}
