//! Every tunable constant of the simulator, with its unit and documented default.
//!
//! A magic number appears once: here.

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
}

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
    /// Standard deviation of additive Gaussian range noise, meters (0 = exact).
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
/// where `P` is the cumulative progress in laps. The paper writes an absolute
/// value around the progress difference, which would reward driving backwards;
/// we use the signed difference.
#[derive(Clone, Debug, PartialEq)]
pub struct RewardConfig {
    /// Reward per lap of progress (100 * delta progress).
    pub progress_scale: f32,
    /// Added once on the step the ego car collides (negative).
    pub collision_penalty: f32,
    /// Weight of the steering-change penalty (0.1 in the paper's multi-agent setup, 0 alone).
    pub steer_change_penalty: f32,
}

impl Default for RewardConfig {
    fn default() -> Self {
        RewardConfig {
            progress_scale: 100.0,
            collision_penalty: -1.0,
            steer_change_penalty: 0.0,
        }
    }
}

/// Physics step, seconds (100 Hz).
pub const DT_S: f64 = 0.01;

/// First-person camera (placeholder until the camera room lands).
#[derive(Clone, Debug, PartialEq)]
pub struct CameraConfig {
    /// Image width, pixels.
    pub width: usize,
    /// Image height, pixels.
    pub height: usize,
}

impl Default for CameraConfig {
    fn default() -> Self {
        CameraConfig {
            width: 64,
            height: 64,
        }
    }
}

/// Egocentric occupancy grid (placeholder until the camera room lands).
#[derive(Clone, Debug, PartialEq)]
pub struct OccupancyConfig {
    /// Cells per side.
    pub cells: usize,
}

impl Default for OccupancyConfig {
    fn default() -> Self {
        OccupancyConfig { cells: 64 }
    }
}
