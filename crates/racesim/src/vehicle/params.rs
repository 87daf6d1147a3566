//! The car's geometry, its kinematic limits and the action box (F1TENTH scale).

/// Car geometry and the limits of the kinematic bicycle (F1TENTH scale).
///
/// Longitudinal model: a speed servo with bounded acceleration and drag. The
/// motor command `m` in `[min_motor, 1]` sets the target speed `m * max_speed_mps`;
/// the car accelerates toward it at `(target - v) / speed_time_constant_s`,
/// clipped to `[-max_decel_mps2, max_accel_mps2]`, minus a quadratic drag
/// `drag_per_m * v^2`. Steering: the command `s` in `[-1, 1]` sets the target
/// angle `s * max_steer_rad`, approached at most at `max_steer_rate_radps`.
#[derive(Clone, Debug, PartialEq)]
pub struct VehicleParams {
    /// Distance between the axles, meters.
    pub wheelbase_m: f32,
    /// Footprint length (bumper to bumper), meters.
    pub length_m: f32,
    /// Footprint width, meters.
    pub width_m: f32,
    /// Distance from the rear axle (the car's reference point) back to the rear bumper, meters.
    pub rear_overhang_m: f32,
    /// Car body height (for the camera), meters.
    pub height_m: f32,
    /// Top speed, m/s.
    pub max_speed_mps: f32,
    /// Largest forward acceleration, m/s^2.
    pub max_accel_mps2: f32,
    /// Largest braking deceleration, m/s^2.
    pub max_decel_mps2: f32,
    /// Time constant of the speed servo, seconds.
    pub speed_time_constant_s: f32,
    /// Quadratic drag coefficient, 1/m (deceleration = drag_per_m * v^2).
    pub drag_per_m: f32,
    /// Largest steering angle, radians (24 degrees).
    pub max_steer_rad: f32,
    /// Largest steering rate, rad/s.
    pub max_steer_rate_radps: f32,
    /// Smallest motor command (the seed paper's action space starts at 0.005).
    pub min_motor: f32,
}

impl Default for VehicleParams {
    fn default() -> Self {
        VehicleParams {
            wheelbase_m: 0.33,
            length_m: 0.58,
            width_m: 0.31,
            rear_overhang_m: 0.125,
            height_m: 0.2,
            max_speed_mps: 5.0,
            max_accel_mps2: 7.5,
            max_decel_mps2: 9.5,
            speed_time_constant_s: 0.25,
            drag_per_m: 0.0,
            max_steer_rad: 24.0_f32.to_radians(),
            max_steer_rate_radps: 3.2,
            min_motor: 0.005,
        }
    }
}

impl VehicleParams {
    /// Distance from the rear axle forward to the footprint's center, meters.
    pub fn center_offset_m(&self) -> f32 {
        0.5 * self.length_m - self.rear_overhang_m
    }

    /// Largest yaw rate the kinematic bicycle reaches, rad/s: top speed on the tightest
    /// circle, `max_speed_mps * tan(max_steer_rad) / wheelbase_m`.
    pub fn max_yaw_rate_radps(&self) -> f64 {
        self.max_speed_mps as f64 * (self.max_steer_rad as f64).tan() / self.wheelbase_m as f64
    }

    /// The agent's action box: motor in `[min_motor, 1]`, steering in `[-1, 1]`.
    pub fn action_box(&self) -> ActionBox {
        ActionBox {
            low: [self.min_motor, -1.0],
            high: [1.0, 1.0],
        }
    }
}

/// A box of (motor, steering) actions and its affine map onto and from the unit box
/// `[-1, 1]^2` (the symmetric space RL libraries expect): `a = mid + half * u` per axis with
/// `mid = (low + high) / 2`, `half = (high - low) / 2`.
///
/// The one implementation of that map: the environment's `normalized_actions` option and the
/// agents' action conversion both use it. Computed in f64, so the box's corners map exactly
/// (`u = -1` gives `low`, `u = 1` gives `high`) and a symmetric axis (steering) is the identity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ActionBox {
    /// Lower corner (motor, steering).
    pub low: [f32; 2],
    /// Upper corner (motor, steering).
    pub high: [f32; 2],
}

impl ActionBox {
    /// The action for unit-box coordinates `u`, clamped into `[-1, 1]` first (NaN stays NaN).
    pub fn from_unit(&self, u: [f32; 2]) -> [f32; 2] {
        std::array::from_fn(|k| {
            let (lo, hi) = (self.low[k] as f64, self.high[k] as f64);
            let u = (u[k] as f64).clamp(-1.0, 1.0);
            (0.5 * (lo + hi) + 0.5 * (hi - lo) * u) as f32
        })
    }

    /// The unit-box coordinates of action `a`, clamped into `[-1, 1]` (NaN stays NaN).
    pub fn to_unit(&self, a: [f32; 2]) -> [f32; 2] {
        std::array::from_fn(|k| {
            let (lo, hi) = (self.low[k] as f64, self.high[k] as f64);
            ((a[k] as f64 - 0.5 * (lo + hi)) / (0.5 * (hi - lo))).clamp(-1.0, 1.0) as f32
        })
    }
}
