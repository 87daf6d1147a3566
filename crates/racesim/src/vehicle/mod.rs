//! The cars' motion: the model choice, the kinematic bicycle (here), the dynamic
//! single-track model ([`single_track`]) and the friction-limited single-track drift model
//! ([`single_track_drift`], with its Pacejka tire [`tire`] and the forward-mode derivatives
//! [`dual`] its integrator uses), plus the actuator delay line ([`delay`]) and the
//! lateral-acceleration-limited speed profile ([`speed_profile`]).
//!
//! All models share one state ([`CarState`], reference point the center of the rear axle)
//! and one action interface ([`Control`]: motor to a target speed, steering to a target
//! angle, approached under the limits of [`VehicleParams`]).
//!
//! Kinematic bicycle. State: `x`, `y` (meters), `yaw` (radians), `speed` (m/s, along the
//! heading), `steer` (radians).
//! Per physics step of `dt`: steering and speed first move toward their
//! commanded targets under the limits of [`VehicleParams`]; the pose then
//! follows the exact arc of a bicycle with that speed and steering angle
//! (turn radius `L / tan(steer)`), so constant inputs trace an exact circle.

pub mod delay;
pub mod dual;
pub mod single_track;
pub mod single_track_drift;
pub mod speed_profile;
pub mod tire;

mod params;

use crate::error::SimError;
use crate::geometry::Obb;
pub use params::{ActionBox, VehicleParams};
use parry2d::math::Vector;
pub use single_track::SingleTrackParams;
use single_track_drift::SingleTrackDriftParams;

/// The state of one car.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CarState {
    /// Rear-axle x, meters.
    pub x: f64,
    /// Rear-axle y, meters.
    pub y: f64,
    /// Heading, radians (wrapped to (-pi, pi]).
    pub yaw: f64,
    /// Longitudinal speed, m/s.
    pub speed: f64,
    /// Front-wheel steering angle, radians.
    pub steer: f64,
    /// Yaw rate, rad/s: a state of the single-track models only (the kinematic car leaves it
    /// at 0; its yaw rate is `speed * tan(steer) / wheelbase_m`).
    pub yaw_rate: f64,
    /// Slip angle at the center of gravity (between the heading and the velocity there),
    /// radians: a state of the single-track models only (0 for the kinematic car).
    pub slip: f64,
    /// Front axle spin rate, rad/s: a state of the single-track drift model only (0 for the
    /// other models).
    pub wheel_speed_front_radps: f64,
    /// Rear axle spin rate, rad/s: a state of the single-track drift model only (0 for the
    /// other models).
    pub wheel_speed_rear_radps: f64,
}

/// Which model moves the cars.
// The drift model's parameters (its tire's coefficients) are most of the size; a model is
// configuration, held once per world and read by reference, so it is not boxed.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug, Default, PartialEq)]
pub enum VehicleModel {
    /// The kinematic bicycle (no tires: the default and the seed paper's car).
    #[default]
    Kinematic,
    /// The CommonRoad single-track model with linear tires and load transfer.
    SingleTrack(SingleTrackParams),
    /// The CommonRoad single-track drift model: Pacejka tires with combined slip and wheel
    /// spin, so the car is friction-limited.
    SingleTrackDrift(SingleTrackDriftParams),
}

impl VehicleModel {
    /// The names [`VehicleModel::from_name`] accepts.
    pub const NAMES: &'static [&'static str] = &["kinematic", "single_track", "single_track_drift"];

    /// Parses a name of [`VehicleModel::NAMES`] (with default parameters; `-` for `_` allowed).
    ///
    /// # Errors
    /// [`SimError::Config`] for a name that is not a model (the error lists them).
    pub fn from_name(name: &str) -> Result<VehicleModel, SimError> {
        name.parse()
    }

    /// This model's name (one of [`VehicleModel::NAMES`]).
    pub fn name(&self) -> &'static str {
        match self {
            VehicleModel::Kinematic => Self::NAMES[0],
            VehicleModel::SingleTrack(_) => Self::NAMES[1],
            VehicleModel::SingleTrackDrift(_) => Self::NAMES[2],
        }
    }

    /// The same model with its default parameters.
    pub fn with_defaults(&self) -> VehicleModel {
        match self {
            VehicleModel::Kinematic => VehicleModel::Kinematic,
            VehicleModel::SingleTrack(_) => VehicleModel::SingleTrack(Default::default()),
            VehicleModel::SingleTrackDrift(_) => VehicleModel::SingleTrackDrift(Default::default()),
        }
    }

    /// The names of this model's parameters, as [`VehicleModel::set`] takes them (none for
    /// the kinematic car).
    pub fn options(&self) -> &'static [&'static str] {
        match self {
            VehicleModel::Kinematic => &[],
            VehicleModel::SingleTrack(_) => SingleTrackParams::OPTIONS,
            VehicleModel::SingleTrackDrift(_) => SingleTrackDriftParams::OPTIONS,
        }
    }

    /// Sets this model's parameter `name` (one of [`VehicleModel::options`]) to `value`.
    ///
    /// # Errors
    /// [`SimError::Config`] when the model has no parameter `name` (the kinematic car has
    /// none).
    pub fn set(&mut self, name: &str, value: f64) -> Result<(), SimError> {
        match self {
            VehicleModel::Kinematic => Err(SimError::Config(format!(
                "vehicle_params ({name}, ...) set a dynamic model's parameters, but \
                 vehicle_model is kinematic, which has none"
            ))),
            VehicleModel::SingleTrack(p) => p.set(name, value),
            VehicleModel::SingleTrackDrift(p) => p.set(name, value),
        }
    }

    /// Every parameter of this model as (name, value), in the order of
    /// [`VehicleModel::options`].
    pub fn values(&self) -> Vec<(&'static str, f64)> {
        match self {
            VehicleModel::Kinematic => Vec::new(),
            VehicleModel::SingleTrack(p) => p.values(),
            VehicleModel::SingleTrackDrift(p) => p.values(),
        }
    }

    /// Checks the model's parameters.
    ///
    /// # Errors
    /// [`SimError::Config`] naming the first parameter out of its range.
    pub fn validate(&self) -> Result<(), SimError> {
        match self {
            VehicleModel::Kinematic => Ok(()),
            VehicleModel::SingleTrack(p) => p.validate(),
            VehicleModel::SingleTrackDrift(p) => p.validate(),
        }
    }

    /// Checks that the model integrates cars with `vehicle`'s limits at the physics step
    /// `dt_s`: the kinematic bicycle moves along an exact arc per step, so any positive,
    /// finite parameters give a finite state; the single-track model's RK4 must not amplify
    /// any mode of its tire dynamics ([`single_track::check_integrable`]); the drift model's
    /// ROS2 step is L-stable for any stiffness of its modes (and halves itself where the
    /// tires' linearization breaks down), so its parameters need no bound of this kind.
    ///
    /// # Errors
    /// [`SimError::Config`] from [`single_track::check_integrable`].
    pub fn check_step(&self, vehicle: &VehicleParams, dt_s: f64) -> Result<(), SimError> {
        match self {
            VehicleModel::Kinematic | VehicleModel::SingleTrackDrift(_) => Ok(()),
            VehicleModel::SingleTrack(p) => single_track::check_integrable(p, vehicle, dt_s),
        }
    }
}

/// A normalized command: motor in `[min_motor, 1]`, steering in `[-1, 1]`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Control {
    /// Motor command (target speed as a fraction of the top speed).
    pub motor: f32,
    /// Steering command (target angle as a fraction of the largest angle; + is left).
    pub steer: f32,
}

impl Control {
    /// Clips the command into the action box (documented: out-of-range actions are clipped).
    pub fn clipped(self, params: &VehicleParams) -> Control {
        Control {
            motor: self.motor.clamp(params.min_motor, 1.0),
            steer: self.steer.clamp(-1.0, 1.0),
        }
    }
}

impl std::str::FromStr for VehicleModel {
    type Err = SimError;

    /// A name of [`VehicleModel::NAMES`] (with default parameters; `-` for `_` allowed).
    fn from_str(name: &str) -> Result<Self, SimError> {
        match name.replace('-', "_").as_str() {
            "kinematic" => Ok(VehicleModel::Kinematic),
            "single_track" => Ok(VehicleModel::SingleTrack(SingleTrackParams::default())),
            "single_track_drift" => Ok(VehicleModel::SingleTrackDrift(Default::default())),
            _ => Err(SimError::unknown("vehicle_model", name, Self::NAMES)),
        }
    }
}

impl CarState {
    /// A car at rest at `(x, y)` with heading `yaw`.
    pub fn at(x: f64, y: f64, yaw: f64) -> Self {
        CarState {
            x,
            y,
            yaw,
            ..Default::default()
        }
    }

    /// Rear-axle position as an f32 vector.
    pub fn position(&self) -> Vector {
        Vector::new(self.x as f32, self.y as f32)
    }

    /// Unit heading vector.
    pub fn heading(&self) -> Vector {
        Vector::new(self.yaw.cos() as f32, self.yaw.sin() as f32)
    }

    /// The point `offset_m` ahead of the rear axle along the heading.
    pub fn point_ahead(&self, offset_m: f32) -> Vector {
        let o = offset_m as f64;
        Vector::new(
            (self.x + o * self.yaw.cos()) as f32,
            (self.y + o * self.yaw.sin()) as f32,
        )
    }

    /// The car's footprint rectangle.
    pub fn footprint(&self, params: &VehicleParams) -> Obb {
        Obb::new(
            self.point_ahead(params.center_offset_m()),
            self.yaw as f32,
            params.length_m,
            params.width_m,
        )
    }

    /// Advances one physics step of `dt_s` seconds under `control` (already clipped) with
    /// `model`.
    pub fn advance(
        &mut self,
        model: &VehicleModel,
        control: Control,
        params: &VehicleParams,
        dt_s: f64,
    ) {
        match model {
            VehicleModel::Kinematic => self.step(control, params, dt_s),
            VehicleModel::SingleTrack(st) => single_track::step(self, control, params, st, dt_s),
            VehicleModel::SingleTrackDrift(p) => {
                single_track_drift::step(self, control, params, p, dt_s)
            }
        }
    }

    /// Advances the kinematic bicycle one physics step of `dt_s` seconds under `control`
    /// (already clipped).
    pub fn step(&mut self, control: Control, params: &VehicleParams, dt_s: f64) {
        // Steering: rate-limited toward the target angle.
        let steer_target = control.steer as f64 * params.max_steer_rad as f64;
        let max_dsteer = params.max_steer_rate_radps as f64 * dt_s;
        self.steer += (steer_target - self.steer).clamp(-max_dsteer, max_dsteer);

        // Speed: first-order servo toward the target, bounded acceleration, drag.
        let v_target = control.motor as f64 * params.max_speed_mps as f64;
        let accel = ((v_target - self.speed) / params.speed_time_constant_s as f64).clamp(
            -(params.max_decel_mps2 as f64),
            params.max_accel_mps2 as f64,
        ) - params.drag_per_m as f64 * self.speed * self.speed.abs();
        let v0 = self.speed;
        let mut v1 = v0 + accel * dt_s;
        // The servo never overshoots its target within a step.
        if (v0 - v_target) * (v1 - v_target) < 0.0 {
            v1 = v_target;
        }
        self.speed = v1.clamp(0.0, params.max_speed_mps as f64);

        // Pose: exact arc at the step's mean speed and the new steering angle.
        let v = 0.5 * (v0 + self.speed);
        let dist = v * dt_s;
        let curvature = self.steer.tan() / params.wheelbase_m as f64;
        let dyaw = dist * curvature;
        if dyaw.abs() < 1e-9 {
            let mid = self.yaw + 0.5 * dyaw;
            self.x += dist * mid.cos();
            self.y += dist * mid.sin();
        } else {
            let r = 1.0 / curvature;
            self.x += r * ((self.yaw + dyaw).sin() - self.yaw.sin());
            self.y -= r * ((self.yaw + dyaw).cos() - self.yaw.cos());
        }
        self.yaw = wrap_angle(self.yaw + dyaw);
    }
}

/// Wraps an angle to `(-pi, pi]`.
pub fn wrap_angle(a: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    let w = (a + PI).rem_euclid(TAU) - PI;
    if w == -PI {
        PI
    } else {
        w
    }
}
