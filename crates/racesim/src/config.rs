//! Every tunable constant of the simulator, with its unit and documented default.
//!
//! A magic number appears once: here.

use crate::error::SimError;

/// `x` as the f64 of its shortest decimal form (`0.1f32` reads back as `0.1`, not
/// `0.10000000149011612`): how f32 settings are read back, so that a recorded value reads as it
/// was written and converts back to the same f32.
pub fn decimal_f64(x: f32) -> f64 {
    x.to_string().parse().unwrap_or(x as f64)
}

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

// ---- vehicle dynamics and sim-to-real options (issue 17) ---------------------------------

/// Gravitational acceleration used by the single-track model, m/s^2 (the CommonRoad value).
pub const GRAVITY_MPS2: f64 = 9.81;

/// Parameters of the dynamic single-track model ([`crate::vehicle::single_track`]), the
/// F1TENTH set that f1tenth_gym uses.
///
/// The model is the CommonRoad single-track model (Althoff and Wuersching, "CommonRoad: Vehicle
/// Models", 2020, section 7): a linear tire per axle whose lateral force is
/// `mu * C_S * F_z * alpha` (so `C_S` is a cornering stiffness per unit normal load), normal
/// loads shifted between the axles by the longitudinal acceleration
/// (`F_zf = m (g lr - a h) / (lf + lr)`, `F_zr = m (g lf + a h) / (lf + lr)`), and the kinematic
/// model below [`SingleTrackParams::kinematic_below_mps`]. Steering limits and rate, the top
/// speed and the speed servo that maps the motor command to an acceleration are the
/// kinematic car's ([`VehicleParams`]), so both models share one action interface. The
/// reference point of the dynamics is the center of gravity, `lr` ahead of the rear axle; the
/// model's wheelbase is `lf + lr` (0.3302 m, f1tenth_gym's; the kinematic car's
/// [`VehicleParams::wheelbase_m`] is 0.33 m).
///
/// A linear tire never saturates: `mu` scales the tire forces but does not cap them at
/// `mu * F_z`, so at large slip angles the model corners harder than `mu * g` (see the README).
///
/// Bounds: every value positive and finite (`cg_height_m` >= 0), no axle lifting at
/// `accel_limit_mps2` ([`SingleTrackParams::validate`]), and, jointly with the car's limits,
/// integrable at the 0.01 s physics step: RK4 must not amplify any mode of the yaw-rate/slip
/// dynamics at any speed the tire model runs at
/// ([`crate::vehicle::single_track::check_integrable`]). Those modes are fastest at the lowest
/// tire-model speed (`kinematic_below_mps`) and scale with `friction`, the cornering
/// stiffnesses and `mass_kg / yaw_inertia_kgm2`: friction 30 makes them about 30 times faster
/// than RK4 at 0.01 s can follow, and the state was infinite after 14 steps and NaN after 59.
/// With the other values at their defaults, friction up to about 1.15 integrates; a larger
/// value needs a higher `kinematic_below_mps` (the error says how high).
#[derive(Clone, Debug, PartialEq)]
pub struct SingleTrackParams {
    /// Friction coefficient `mu` (dimensionless).
    pub friction: f64,
    /// Front cornering stiffness `C_Sf`, lateral force per unit normal load per radian, 1/rad.
    pub cornering_stiffness_front_per_rad: f64,
    /// Rear cornering stiffness `C_Sr`, 1/rad.
    pub cornering_stiffness_rear_per_rad: f64,
    /// Center of gravity to the front axle `lf`, meters.
    pub cg_to_front_m: f64,
    /// Center of gravity to the rear axle `lr`, meters.
    pub cg_to_rear_m: f64,
    /// Height of the center of gravity `h` (load transfer), meters.
    pub cg_height_m: f64,
    /// Mass `m`, kilograms.
    pub mass_kg: f64,
    /// Moment of inertia about the vertical axis `I_z`, kg m^2.
    pub yaw_inertia_kgm2: f64,
    /// Largest longitudinal acceleration the drivetrain and brakes give, `a_max`, m/s^2
    /// (CommonRoad's acceleration constraint, applied after the speed servo).
    pub accel_limit_mps2: f64,
    /// Speed above which the forward acceleration limit falls as `a_max * v_switch / v`
    /// (CommonRoad's `v_switch`: no more wheel spin), m/s.
    pub switch_speed_mps: f64,
    /// Below this speed the kinematic model (center-of-gravity reference) replaces the tire
    /// model, m/s. CommonRoad uses 0.1; the default is f1tenth_gym's 0.5 because RK4 at
    /// dt = 0.01 s is unstable on the tire model's yaw-rate/slip modes of this small car below
    /// about 0.4 m/s (amplification per step 459x at 0.1 m/s, 0.99x at 0.4, 0.43x at 0.5).
    pub kinematic_below_mps: f64,
}

impl Default for SingleTrackParams {
    fn default() -> Self {
        SingleTrackParams {
            friction: 1.0489,
            cornering_stiffness_front_per_rad: 4.718,
            cornering_stiffness_rear_per_rad: 5.4562,
            cg_to_front_m: 0.15875,
            cg_to_rear_m: 0.17145,
            cg_height_m: 0.074,
            mass_kg: 3.74,
            yaw_inertia_kgm2: 0.04712,
            accel_limit_mps2: 9.51,
            switch_speed_mps: 7.319,
            kinematic_below_mps: 0.5,
        }
    }
}

impl SingleTrackParams {
    /// The parameters [`SingleTrackParams::set`] takes (the field names).
    pub const OPTIONS: &'static [&'static str] = &[
        "friction",
        "cornering_stiffness_front_per_rad",
        "cornering_stiffness_rear_per_rad",
        "cg_to_front_m",
        "cg_to_rear_m",
        "cg_height_m",
        "mass_kg",
        "yaw_inertia_kgm2",
        "accel_limit_mps2",
        "switch_speed_mps",
        "kinematic_below_mps",
    ];

    fn slot(&mut self, name: &str) -> Option<&mut f64> {
        Some(match name {
            "friction" => &mut self.friction,
            "cornering_stiffness_front_per_rad" => &mut self.cornering_stiffness_front_per_rad,
            "cornering_stiffness_rear_per_rad" => &mut self.cornering_stiffness_rear_per_rad,
            "cg_to_front_m" => &mut self.cg_to_front_m,
            "cg_to_rear_m" => &mut self.cg_to_rear_m,
            "cg_height_m" => &mut self.cg_height_m,
            "mass_kg" => &mut self.mass_kg,
            "yaw_inertia_kgm2" => &mut self.yaw_inertia_kgm2,
            "accel_limit_mps2" => &mut self.accel_limit_mps2,
            "switch_speed_mps" => &mut self.switch_speed_mps,
            "kinematic_below_mps" => &mut self.kinematic_below_mps,
            _ => return None,
        })
    }

    /// Sets parameter `name` (one of [`SingleTrackParams::OPTIONS`]) to `value` (ranges are
    /// checked by [`SingleTrackParams::validate`]).
    ///
    /// # Errors
    /// [`SimError::Config`] when `name` is not a parameter (the error lists them).
    pub fn set(&mut self, name: &str, value: f64) -> Result<(), SimError> {
        let slot = self
            .slot(name)
            .ok_or_else(|| SimError::unknown("single_track parameter", name, Self::OPTIONS))?;
        *slot = value;
        Ok(())
    }

    /// Every parameter as (name, value), in the order of [`SingleTrackParams::OPTIONS`].
    pub fn values(&self) -> Vec<(&'static str, f64)> {
        let mut p = self.clone();
        Self::OPTIONS
            .iter()
            .map(|&n| (n, *p.slot(n).expect("every option has a slot")))
            .collect()
    }

    /// The model's wheelbase `lf + lr`, meters.
    pub fn wheelbase_m(&self) -> f64 {
        self.cg_to_front_m + self.cg_to_rear_m
    }

    /// Checks every value: all positive and finite except `cg_height_m` (>= 0), and the
    /// center of gravity low enough that neither axle lifts at `accel_limit_mps2`
    /// (`g * lr > a_max * h` and `g * lf > a_max * h`).
    ///
    /// # Errors
    /// [`SimError::Config`] naming the first value out of its range, or the axle that would
    /// lift.
    pub fn validate(&self) -> Result<(), SimError> {
        for (name, x) in [
            ("friction", self.friction),
            (
                "cornering_stiffness_front_per_rad",
                self.cornering_stiffness_front_per_rad,
            ),
            (
                "cornering_stiffness_rear_per_rad",
                self.cornering_stiffness_rear_per_rad,
            ),
            ("cg_to_front_m", self.cg_to_front_m),
            ("cg_to_rear_m", self.cg_to_rear_m),
            ("mass_kg", self.mass_kg),
            ("yaw_inertia_kgm2", self.yaw_inertia_kgm2),
            ("accel_limit_mps2", self.accel_limit_mps2),
            ("switch_speed_mps", self.switch_speed_mps),
            ("kinematic_below_mps", self.kinematic_below_mps),
        ] {
            if !(x.is_finite() && x > 0.0) {
                return Err(SimError::Config(format!(
                    "single_track {name} must be positive and finite, got {x}"
                )));
            }
        }
        let h = self.cg_height_m;
        if !(h.is_finite() && h >= 0.0) {
            return Err(SimError::Config(format!(
                "single_track cg_height_m must be >= 0 and finite, got {h}"
            )));
        }
        let shift = self.accel_limit_mps2 * h;
        for (axle, arm) in [("front", self.cg_to_rear_m), ("rear", self.cg_to_front_m)] {
            if GRAVITY_MPS2 * arm <= shift {
                return Err(SimError::Config(format!(
                    "single_track cg_height_m {h} lifts the {axle} axle at accel_limit_mps2 {}: \
                     needs g * {} > accel_limit_mps2 * cg_height_m",
                    self.accel_limit_mps2,
                    if axle == "front" {
                        "cg_to_rear_m"
                    } else {
                        "cg_to_front_m"
                    },
                )));
            }
        }
        Ok(())
    }
}

/// Sim-to-real perturbations of the ego car, all off by default (the LiDAR's range noise is
/// [`LidarConfig::noise_std_m`], beside these).
///
/// Every random draw comes from the environment's own noise stream
/// ([`crate::noise::noise_rng`]), separate from the scenario's, so turning noise on changes no
/// start pose and results never depend on the thread count.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct SimToRealConfig {
    /// The ego's commands take effect this many physics steps after they are given (0 = at
    /// once); until then the car holds the command given before (at a reset: motor at its
    /// minimum, steering straight).
    pub actuator_delay_steps: u32,
    /// Probability that a LiDAR ray drops out and reports the maximum range, per ray and scan.
    pub lidar_dropout_prob: f32,
    /// Standard deviation of additive Gaussian noise per camera pixel and channel, in 0-255
    /// intensity units (0 = exact).
    pub camera_noise_std: f32,
    /// Half-width of the per-episode camera brightness gain: every pixel is multiplied by one
    /// gain drawn uniformly from `[1 - spread, 1 + spread]` at each reset (0 = gain 1).
    pub camera_gain_spread: f32,
}

impl SimToRealConfig {
    /// Largest actuator delay, physics steps (10 s at 100 Hz).
    pub const MAX_DELAY_STEPS: u32 = 1000;
    /// Largest camera noise standard deviation, 0-255 intensity units (the whole range).
    pub const MAX_CAMERA_NOISE_STD: f32 = 255.0;

    /// The options [`SimToRealConfig::set`] takes (the field names).
    pub const OPTIONS: &'static [&'static str] = &[
        "actuator_delay_steps",
        "lidar_dropout_prob",
        "camera_noise_std",
        "camera_gain_spread",
    ];

    /// Sets option `name` (one of [`SimToRealConfig::OPTIONS`]) to `value`;
    /// `actuator_delay_steps` must be a whole number (ranges are checked by
    /// [`SimToRealConfig::validate`]).
    ///
    /// # Errors
    /// [`SimError::Config`] when `name` is not an option (the error lists them) or
    /// `actuator_delay_steps` is not a whole number.
    pub fn set(&mut self, name: &str, value: f64) -> Result<(), SimError> {
        match name {
            "actuator_delay_steps" => {
                if !(value.fract() == 0.0 && (0.0..=u32::MAX as f64).contains(&value)) {
                    return Err(SimError::Config(format!(
                        "actuator_delay_steps must be a whole number >= 0, got {value}"
                    )));
                }
                self.actuator_delay_steps = value as u32;
            }
            "lidar_dropout_prob" => self.lidar_dropout_prob = value as f32,
            "camera_noise_std" => self.camera_noise_std = value as f32,
            "camera_gain_spread" => self.camera_gain_spread = value as f32,
            _ => return Err(SimError::unknown("sim_to_real option", name, Self::OPTIONS)),
        }
        Ok(())
    }

    /// Every option as (name, value), in the order of [`SimToRealConfig::OPTIONS`].
    pub fn values(&self) -> [(&'static str, f64); 4] {
        [
            ("actuator_delay_steps", self.actuator_delay_steps as f64),
            ("lidar_dropout_prob", self.lidar_dropout_prob as f64),
            ("camera_noise_std", self.camera_noise_std as f64),
            ("camera_gain_spread", self.camera_gain_spread as f64),
        ]
    }

    /// Checks every value: delay at most [`Self::MAX_DELAY_STEPS`], the camera's standard
    /// deviation in `[0, MAX_CAMERA_NOISE_STD]`, the dropout probability in `[0, 1]`, the gain
    /// spread in `[0, 1]`.
    ///
    /// # Errors
    /// [`SimError::Config`] naming the first value out of its range.
    pub fn validate(&self) -> Result<(), SimError> {
        if self.actuator_delay_steps > Self::MAX_DELAY_STEPS {
            return Err(SimError::Config(format!(
                "actuator_delay_steps must be in 0..={}, got {}",
                Self::MAX_DELAY_STEPS,
                self.actuator_delay_steps
            )));
        }
        let x = self.camera_noise_std;
        if !(0.0..=Self::MAX_CAMERA_NOISE_STD).contains(&x) {
            return Err(SimError::Config(format!(
                "camera_noise_std must be in [0, {}] (0-255 intensity units; a wider noise, \
                 clipped into 0..255, leaves no image), got {x}",
                Self::MAX_CAMERA_NOISE_STD
            )));
        }
        for (name, x) in [
            ("lidar_dropout_prob", self.lidar_dropout_prob),
            ("camera_gain_spread", self.camera_gain_spread),
        ] {
            if !(0.0..=1.0).contains(&x) {
                return Err(SimError::Config(format!(
                    "{name} must be in [0, 1], got {x}"
                )));
            }
        }
        Ok(())
    }
}

// ---- end of the vehicle dynamics and sim-to-real block ------------------------------------

/// The 2D scanning LiDAR.
#[derive(Clone, Debug, PartialEq)]
pub struct LidarConfig {
    /// Number of rays, evenly spaced over the field of view (first and last on its edges).
    pub num_rays: usize,
    /// Field of view, radians (270 degrees); rays from -fov/2 to +fov/2 around the heading.
    pub fov_rad: f32,
    /// Maximum range, meters; a ray that hits nothing reports this value.
    pub max_range_m: f32,
    /// Mount point ahead of the rear axle along the heading, meters (front of the car).
    pub mount_offset_m: f32,
    /// Standard deviation of additive Gaussian range noise, meters (0 = exact; f1tenth_gym
    /// uses 0.01). Drawn from the environment's noise stream ([`crate::noise`]); noisy ranges
    /// are clipped to `[0, max_range_m]`.
    pub noise_std_m: f32,
}

impl Default for LidarConfig {
    fn default() -> Self {
        LidarConfig {
            num_rays: 1080,
            fov_rad: 270.0_f32.to_radians(),
            max_range_m: 15.0,
            mount_offset_m: 0.275,
            noise_std_m: 0.0,
        }
    }
}

impl LidarConfig {
    /// The options [`LidarConfig::set`] takes.
    pub const OPTIONS: &'static [&'static str] =
        &["num_rays", "fov_deg", "max_range_m", "noise_std_m"];
    /// The options that are counts (integers, not floats).
    pub const INTEGER_OPTIONS: &'static [&'static str] = &["num_rays"];
    /// Most rays a LiDAR may have.
    pub const MAX_RAYS: usize = 1 << 16;
    /// Longest range a LiDAR may have, meters (its per-cell lists hold every wall within range).
    pub const MAX_RANGE_M: f32 = 100.0;

    /// Sets option `name` (one of [`LidarConfig::OPTIONS`]; `fov_deg` in degrees) to `value`;
    /// `num_rays` must be a whole number (the ranges of every value are checked when the
    /// environment is built).
    ///
    /// # Errors
    /// [`SimError::Config`] when `name` is not an option (the error lists them) or `num_rays`
    /// is not a whole number.
    pub fn set(&mut self, name: &str, value: f64) -> Result<(), SimError> {
        match name {
            "num_rays" => {
                if !(value.fract() == 0.0 && (1.0..=Self::MAX_RAYS as f64).contains(&value)) {
                    return Err(SimError::Config(format!(
                        "lidar num_rays must be a whole number in 1..={}, got {value}",
                        Self::MAX_RAYS
                    )));
                }
                self.num_rays = value as usize;
            }
            "fov_deg" => self.fov_rad = (value as f32).to_radians(),
            "max_range_m" => self.max_range_m = value as f32,
            "noise_std_m" => self.noise_std_m = value as f32,
            _ => return Err(SimError::unknown("lidar option", name, Self::OPTIONS)),
        }
        Ok(())
    }

    /// Every option as (name, value), in the order of [`LidarConfig::OPTIONS`].
    pub fn values(&self) -> [(&'static str, f64); 4] {
        [
            ("num_rays", self.num_rays as f64),
            (
                "fov_deg",
                decimal_f64((self.fov_rad as f64).to_degrees() as f32),
            ),
            ("max_range_m", decimal_f64(self.max_range_m)),
            ("noise_std_m", decimal_f64(self.noise_std_m)),
        ]
    }

    /// Checks every value: `num_rays` in 1..=[`LidarConfig::MAX_RAYS`], the field of view in
    /// (0, 2 pi], `max_range_m` in (0, [`LidarConfig::MAX_RANGE_M`]], `noise_std_m` in
    /// [0, `max_range_m`] (a wider noise, clipped into [0, max_range_m], only says "0 or the
    /// maximum" at random: no range is left in the scan), a finite mount offset.
    ///
    /// # Errors
    /// [`SimError::Config`] naming the first value out of its range.
    pub fn validate(&self) -> Result<(), SimError> {
        if !(1..=Self::MAX_RAYS).contains(&self.num_rays) {
            return Err(SimError::Config(format!(
                "lidar num_rays is {}; it must be in 1..={}",
                self.num_rays,
                Self::MAX_RAYS
            )));
        }
        let tau = std::f32::consts::TAU;
        if !(self.fov_rad.is_finite() && self.fov_rad > 0.0 && self.fov_rad <= tau * (1.0 + 1e-6)) {
            return Err(SimError::Config(format!(
                "lidar fov_rad is {}; it must be in (0, 2*pi] (fov_deg in (0, 360])",
                self.fov_rad
            )));
        }
        if !(self.max_range_m > 0.0 && self.max_range_m <= Self::MAX_RANGE_M) {
            return Err(SimError::Config(format!(
                "lidar max_range_m is {}; it must be in (0, {}] meters",
                self.max_range_m,
                Self::MAX_RANGE_M
            )));
        }
        if !(0.0..=self.max_range_m).contains(&self.noise_std_m) {
            return Err(SimError::Config(format!(
                "lidar noise_std_m is {}; it must be in [0, max_range_m] = [0, {}] meters (a \
                 noise wider than the range leaves no range in the scan)",
                self.noise_std_m, self.max_range_m
            )));
        }
        if !self.mount_offset_m.is_finite() {
            return Err(SimError::Config(format!(
                "lidar mount_offset_m is {}; it must be finite",
                self.mount_offset_m
            )));
        }
        Ok(())
    }

    /// Angle of ray `i` relative to the car's heading, radians.
    pub fn ray_angle(&self, i: usize) -> f32 {
        if self.num_rays == 1 {
            return 0.0;
        }
        -0.5 * self.fov_rad + self.fov_rad * i as f32 / (self.num_rays - 1) as f32
    }
}

/// Reward terms (the seed paper's, all configurable).
///
/// `reward = progress_scale * (P_t - P_{t-1}) + collision_penalty * [collided]
///           - steer_change_penalty * |steer_t - steer_{t-1}|`
/// where `P` is the cumulative progress in laps and `steer` the normalized steering command
/// in `[-1, 1]` (after clipping; `steer_{-1} = 0` at an episode's start). The paper writes an
/// absolute value around the progress difference, which would reward driving backwards; we
/// use the signed difference. Each scenario picks [`RewardConfig::single_agent`] or
/// [`RewardConfig::multi_agent`] (see `ScenarioKind::reward`).
#[derive(Clone, Debug, PartialEq)]
pub struct RewardConfig {
    /// Reward per lap of progress (100 * delta progress).
    pub progress_scale: f32,
    /// Added once on the step the ego car collides (negative).
    pub collision_penalty: f32,
    /// Weight of the steering-change penalty (0.1 in the paper's multi-agent setup, 0 alone).
    pub steer_change_penalty: f32,
}

/// An interval of allowed values, `[low, high]`, or `(low, high]` when `low_open`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Range {
    /// Lower end.
    pub low: f64,
    /// Upper end (included).
    pub high: f64,
    /// Whether `low` itself is excluded.
    pub low_open: bool,
}

impl Range {
    /// Whether `x` lies in the interval (NaN never does).
    pub fn contains(&self, x: f64) -> bool {
        (if self.low_open {
            x > self.low
        } else {
            x >= self.low
        }) && x <= self.high
    }

    /// The interval in words: `in (0, 1000000]`.
    pub fn describe(&self) -> String {
        format!(
            "in {}{}, {}]",
            if self.low_open { "(" } else { "[" },
            self.low,
            self.high
        )
    }
}

/// Largest magnitude of a reward term: 10^4 times the paper's progress scale (100). A larger
/// term is a typo, not a reward design, and keeps f32 rewards and f64 returns finite.
pub const MAX_REWARD_TERM: f64 = 1e6;

impl RewardConfig {
    /// The names of the terms, as [`RewardConfig::set`] takes them (the field names).
    pub const TERMS: &'static [&'static str] = &[
        "progress_scale",
        "collision_penalty",
        "steer_change_penalty",
    ];

    /// The allowed values of each term, in the order of [`RewardConfig::TERMS`], defined once
    /// here (the Dreamer command line reads them through `racesim.REWARD_RANGES`): progress
    /// rewarded or not counted (a scale >= 0; a negative one rewards driving backwards), a
    /// collision penalized (<= 0), a steering change penalized (a weight >= 0), each at most
    /// [`MAX_REWARD_TERM`] in magnitude. (A zero term isolates the others.)
    pub const RANGES: [(&'static str, Range); 3] = [
        (
            "progress_scale",
            Range {
                low: 0.0,
                high: MAX_REWARD_TERM,
                low_open: false,
            },
        ),
        (
            "collision_penalty",
            Range {
                low: -MAX_REWARD_TERM,
                high: 0.0,
                low_open: false,
            },
        ),
        (
            "steer_change_penalty",
            Range {
                low: 0.0,
                high: MAX_REWARD_TERM,
                low_open: false,
            },
        ),
    ];

    /// Checks every term lies in its range ([`RewardConfig::RANGES`]).
    ///
    /// # Errors
    /// [`SimError::Config`] naming the first term out of its range.
    pub fn validate(&self) -> Result<(), SimError> {
        for ((name, v), (_, range)) in self.terms().into_iter().zip(Self::RANGES) {
            if !range.contains(v as f64) {
                return Err(SimError::Config(format!(
                    "reward {name} must be {}, got {v}",
                    range.describe()
                )));
            }
        }
        Ok(())
    }

    /// The seed paper's single-agent reward: 100 per lap of progress, -1 on a collision.
    pub fn single_agent() -> Self {
        RewardConfig {
            progress_scale: 100.0,
            collision_penalty: -1.0,
            steer_change_penalty: 0.0,
        }
    }

    /// The seed paper's multi-agent reward: the single-agent terms and -0.1 per unit of
    /// change of the normalized steering command.
    pub fn multi_agent() -> Self {
        RewardConfig {
            steer_change_penalty: 0.1,
            ..Self::single_agent()
        }
    }

    /// Every term as (name, value), in the order of [`RewardConfig::TERMS`].
    pub fn terms(&self) -> [(&'static str, f32); 3] {
        [
            ("progress_scale", self.progress_scale),
            ("collision_penalty", self.collision_penalty),
            ("steer_change_penalty", self.steer_change_penalty),
        ]
    }

    /// Sets the term `name` (one of [`RewardConfig::TERMS`]) to `value`, which must lie in
    /// the term's range ([`RewardConfig::RANGES`]).
    ///
    /// # Errors
    /// [`SimError::Config`] when `name` is not a term (the error lists them) or `value` is out
    /// of its range.
    pub fn set(&mut self, name: &str, value: f64) -> Result<(), SimError> {
        let slot = match name {
            "progress_scale" => &mut self.progress_scale,
            "collision_penalty" => &mut self.collision_penalty,
            "steer_change_penalty" => &mut self.steer_change_penalty,
            _ => return Err(SimError::unknown("reward term", name, Self::TERMS)),
        };
        let range = Self::RANGES
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, r)| r)
            .expect("every term has a range");
        if !range.contains(value) {
            return Err(SimError::Config(format!(
                "reward {name} must be {}, got {value}",
                range.describe()
            )));
        }
        *slot = value as f32;
        Ok(())
    }
}

impl Default for RewardConfig {
    /// The single-agent reward.
    fn default() -> Self {
        Self::single_agent()
    }
}

/// Physics step, seconds (100 Hz).
pub const DT_S: f64 = 0.01;

/// The first-person RGB camera (a 2.5D world: vertical walls, box cars, flat floor, sky).
///
/// Pinhole model with square pixels: focal length `f = (width_px / 2) / tan(fov_horizontal_rad / 2)`
/// pixels, horizon at row `height_px / 2`; a point at height `h` and forward depth `z` projects to
/// row `height_px / 2 - f * (h - mount_height_m) / z` (row 0 = top).
#[derive(Clone, Debug, PartialEq)]
pub struct CameraConfig {
    /// Image width, pixels (64).
    pub width_px: usize,
    /// Image height, pixels (64).
    pub height_px: usize,
    /// Horizontal field of view, radians (90 degrees).
    pub fov_horizontal_rad: f32,
    /// Eye position ahead of the rear axle along the heading, meters (0.2).
    pub mount_offset_m: f32,
    /// Eye height above the floor, meters (0.15); must be below the wall tops.
    pub mount_height_m: f32,
    /// Height of every wall, meters (0.5).
    pub wall_height_m: f32,
    /// Height of every car and obstacle box, meters (`VehicleParams::default().height_m`, 0.2).
    pub car_height_m: f32,
    /// Nearest depth drawn, meters (0.01); anything closer is clipped.
    pub near_m: f32,
    /// Distance at which brightness has fallen to half, meters (8.0): `shade = 1 / (1 + d / shade_distance_m)`.
    pub shade_distance_m: f32,
    /// Sky color, RGB (light blue).
    pub sky_rgb: [u8; 3],
    /// Floor checker color of the even tiles, RGB.
    pub floor_rgb: [u8; 3],
    /// Floor checker color of the odd tiles, RGB.
    pub floor_alt_rgb: [u8; 3],
    /// Edge of a floor checker tile, meters (0.5).
    pub floor_tile_m: f32,
    /// Wall base color, RGB (light gray).
    pub wall_rgb: [u8; 3],
    /// Color of the wall's alternate stripes, RGB (darker gray).
    pub wall_stripe_rgb: [u8; 3],
    /// Width of one wall stripe along the wall, meters (0.5; 0 disables the stripes).
    pub wall_stripe_m: f32,
    /// Color the environment gives static obstacles, RGB (red).
    pub obstacle_rgb: [u8; 3],
    /// Color the environment gives opponent cars, RGB (the obstacles' red: the seed paper's
    /// opponent is a dynamic obstacle, and a camera agent trained among red obstacles never saw
    /// another color).
    pub opponent_rgb: [u8; 3],
    /// Cell edge of the camera's precomputed per-cell lists of potentially visible walls, meters (1.0).
    pub visibility_cell_m: f32,
    /// Rays cast from each sample point when building those lists (2048).
    pub visibility_rays: usize,
    /// Sample points per cell edge when building those lists (4).
    pub visibility_samples_per_edge: usize,
}

/// The obstacles' (and by default the opponents') red.
const OBSTACLE_RGB: [u8; 3] = [220, 30, 30];

impl CameraConfig {
    /// The colors [`CameraConfig::set_color`] takes.
    pub const COLORS: &'static [&'static str] = &["obstacle_rgb", "opponent_rgb"];

    /// Every color as (name, RGB), in the order of [`CameraConfig::COLORS`].
    pub fn colors(&self) -> [(&'static str, [u8; 3]); 2] {
        [
            ("obstacle_rgb", self.obstacle_rgb),
            ("opponent_rgb", self.opponent_rgb),
        ]
    }

    /// Sets color `name` (one of [`CameraConfig::COLORS`]) to `rgb`.
    ///
    /// # Errors
    /// [`SimError::Config`] when `name` is not a color (the error lists them).
    pub fn set_color(&mut self, name: &str, rgb: [u8; 3]) -> Result<(), SimError> {
        match name {
            "obstacle_rgb" => self.obstacle_rgb = rgb,
            "opponent_rgb" => self.opponent_rgb = rgb,
            _ => return Err(SimError::unknown("color", name, Self::COLORS)),
        }
        Ok(())
    }
}

impl Default for CameraConfig {
    fn default() -> Self {
        CameraConfig {
            width_px: 64,
            height_px: 64,
            fov_horizontal_rad: 90.0_f32.to_radians(),
            mount_offset_m: 0.2,
            mount_height_m: 0.15,
            wall_height_m: 0.5,
            car_height_m: VehicleParams::default().height_m,
            near_m: 0.01,
            shade_distance_m: 8.0,
            sky_rgb: [135, 190, 235],
            floor_rgb: [96, 96, 100],
            floor_alt_rgb: [64, 64, 68],
            floor_tile_m: 0.5,
            wall_rgb: [235, 235, 225],
            wall_stripe_rgb: [150, 150, 140],
            wall_stripe_m: 0.5,
            obstacle_rgb: OBSTACLE_RGB,
            opponent_rgb: OBSTACLE_RGB,
            visibility_cell_m: 1.0,
            visibility_rays: 2048,
            visibility_samples_per_edge: 4,
        }
    }
}

/// The egocentric bird's-eye occupancy grid of the drivable area.
///
/// The grid is rotated with the car's heading, the rear axle at its center,
/// row 0 = farthest ahead, column 0 = farthest left; 1 = drivable, 0 = not.
#[derive(Clone, Debug, PartialEq)]
pub struct OccupancyConfig {
    /// Cells per side (64).
    pub size_cells: usize,
    /// Side of the square covered, meters (10.0, so 0.156 m per cell).
    pub extent_m: f32,
    /// Cell edge of the precomputed global raster of the drivable area, meters (0.05).
    pub raster_m: f32,
}

impl Default for OccupancyConfig {
    fn default() -> Self {
        OccupancyConfig {
            size_cells: 64,
            extent_m: 10.0,
            raster_m: 0.05,
        }
    }
}

/// The top-down debug rendering of a whole track.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderConfig {
    /// Pixels along the image's longer side (600).
    pub long_side_px: usize,
    /// Empty border around the walls' bounding box, meters (1.0).
    pub margin_m: f32,
    /// Background (off-track) color, RGB.
    pub background_rgb: [u8; 3],
    /// Drivable floor color, RGB.
    pub floor_rgb: [u8; 3],
    /// Wall color, RGB.
    pub wall_rgb: [u8; 3],
    /// Wall line thickness, pixels (2).
    pub wall_px: usize,
    /// Color of the heading mark drawn on every car, RGB.
    pub heading_rgb: [u8; 3],
    /// LiDAR ray color, RGB.
    pub lidar_rgb: [u8; 3],
    /// LiDAR hit-point color, RGB.
    pub lidar_hit_rgb: [u8; 3],
    /// Text color, RGB.
    pub text_rgb: [u8; 3],
    /// Text scale: pixels per font dot (2; the font is 3x5 dots).
    pub text_scale: usize,
    /// Fill color of the ego car, RGB.
    pub ego_rgb: [u8; 3],
}

impl Default for RenderConfig {
    fn default() -> Self {
        RenderConfig {
            long_side_px: 600,
            margin_m: 1.0,
            background_rgb: [30, 70, 35],
            floor_rgb: [110, 110, 115],
            wall_rgb: [245, 245, 245],
            wall_px: 2,
            heading_rgb: [255, 255, 0],
            lidar_rgb: [255, 170, 60],
            lidar_hit_rgb: [255, 60, 0],
            text_rgb: [255, 255, 255],
            text_scale: 2,
            ego_rgb: [40, 200, 60],
        }
    }
}
