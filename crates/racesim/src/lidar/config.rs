//! The LiDAR's configuration: rays, field of view, range, noise, mount.

use crate::config::decimal_f64;
use crate::error::SimError;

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
