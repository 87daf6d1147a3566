//! Sensor noise for sim-to-real training: pure functions of a reading and a random stream.
//!
//! - LiDAR: each ray drops out with probability `p` (it then reports the maximum range, as a
//!   real scanner does for a lost return) or gets additive Gaussian noise of standard
//!   deviation `sigma`, clipped to `[0, max_range]`.
//! - Camera: one brightness gain per episode, uniform in `[1 - s, 1 + s]`, then additive
//!   Gaussian noise per pixel and channel; rounded and clipped to `[0, 255]`.
//!
//! The draws come from a stream of their own per environment ([`noise_rng`]), so noise never
//! changes where the scenario places the cars, and a batch gives the same readings whatever
//! its thread count. The configuration is [`LidarConfig::noise_std_m`] and
//! [`SimToRealConfig`].

use crate::config::LidarConfig;
use crate::error::SimError;
use crate::rng::Rng;

/// Mixed into the master seed for the noise streams (ASCII "noise"), so they differ from the
/// scenario streams of the same seed and environment index.
const NOISE_SEED_TAG: u64 = 0x6e_6f_69_73_65;

/// The noise stream of environment `env_index` under master seed `seed`.
pub fn noise_rng(seed: u64, env_index: u64) -> Rng {
    Rng::new(seed ^ NOISE_SEED_TAG, env_index)
}

/// Two independent standard normal samples (Box-Muller, both halves).
fn normal_pair(rng: &mut Rng) -> (f64, f64) {
    let u1 = rng.uniform().max(f64::MIN_POSITIVE);
    let u2 = rng.uniform();
    let r = (-2.0 * u1.ln()).sqrt();
    let (s, c) = (std::f64::consts::TAU * u2).sin_cos();
    (r * c, r * s)
}

/// LiDAR range noise and dropout.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LidarNoise {
    /// Standard deviation of the additive range noise, meters.
    pub std_m: f32,
    /// Per-ray dropout probability.
    pub dropout_prob: f32,
    /// The LiDAR's maximum range, meters (dropouts report it; noisy ranges are clipped to it).
    pub max_range_m: f32,
}

impl LidarNoise {
    /// The noise of the LiDAR `lidar` with the dropout of `cfg`.
    pub fn new(lidar: &LidarConfig, cfg: &SimToRealConfig) -> Self {
        LidarNoise {
            std_m: lidar.noise_std_m,
            dropout_prob: cfg.lidar_dropout_prob,
            max_range_m: lidar.max_range_m,
        }
    }

    /// Whether this adds nothing (sigma and dropout both 0).
    pub fn is_off(&self) -> bool {
        self.std_m == 0.0 && self.dropout_prob == 0.0
    }

    /// Perturbs `ranges` in place (nothing drawn when [`LidarNoise::is_off`]).
    pub fn apply(&self, ranges: &mut [f32], rng: &mut Rng) {
        if self.is_off() {
            return;
        }
        let (std, p, max_r) = (
            self.std_m as f64,
            self.dropout_prob as f64,
            self.max_range_m,
        );
        if p == 0.0 {
            for pair in ranges.chunks_mut(2) {
                let (a, b) = normal_pair(rng);
                for (r, z) in pair.iter_mut().zip([a, b]) {
                    *r = ((*r as f64 + std * z) as f32).clamp(0.0, max_r);
                }
            }
            return;
        }
        for r in ranges.iter_mut() {
            if rng.uniform() < p {
                *r = max_r;
            } else if std > 0.0 {
                *r = ((*r as f64 + std * rng.normal()) as f32).clamp(0.0, max_r);
            }
        }
    }
}

/// Camera brightness gain and pixel noise.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraNoise {
    /// Standard deviation of the additive pixel noise, 0-255 units.
    pub std: f32,
    /// Half-width of the per-episode gain's range.
    pub gain_spread: f32,
}

impl CameraNoise {
    /// The camera noise `cfg` configures.
    pub fn new(cfg: &SimToRealConfig) -> Self {
        CameraNoise {
            std: cfg.camera_noise_std,
            gain_spread: cfg.camera_gain_spread,
        }
    }

    /// Whether this changes nothing (sigma and spread both 0).
    pub fn is_off(&self) -> bool {
        self.std == 0.0 && self.gain_spread == 0.0
    }

    /// An episode's brightness gain, uniform in `[1 - spread, 1 + spread]` (exactly 1, with
    /// nothing drawn, when the spread is 0).
    pub fn episode_gain(&self, rng: &mut Rng) -> f32 {
        if self.gain_spread == 0.0 {
            return 1.0;
        }
        let s = self.gain_spread as f64;
        rng.range(1.0 - s, 1.0 + s) as f32
    }

    /// Scales `pixels` by `gain` and adds the pixel noise, in place (nothing drawn without
    /// pixel noise; nothing changed when the gain is 1 too).
    pub fn apply(&self, pixels: &mut [u8], gain: f32, rng: &mut Rng) {
        let std = self.std as f64;
        if std == 0.0 {
            if gain != 1.0 {
                for p in pixels.iter_mut() {
                    *p = (*p as f32 * gain).round().clamp(0.0, 255.0) as u8;
                }
            }
            return;
        }
        let g = gain as f64;
        for pair in pixels.chunks_mut(2) {
            let (a, b) = normal_pair(rng);
            for (p, z) in pair.iter_mut().zip([a, b]) {
                *p = (*p as f64 * g + std * z).round().clamp(0.0, 255.0) as u8;
            }
        }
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
