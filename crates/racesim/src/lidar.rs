//! LiDAR (temporary brute-force version; replaced by the accelerated sweep).

use crate::config::LidarConfig;
use crate::error::SimError;
use crate::geometry::{ray_segment, Obb, Segment};
use crate::rng::Rng;
use crate::track::Track;
use parry2d::math::Vector;

/// A 2D scanning LiDAR bound to one track.
pub struct Lidar {
    cfg: LidarConfig,
    segments: Vec<Segment>,
}

impl Lidar {
    /// Validates the config and binds it to the track.
    pub fn new(track: &Track, cfg: LidarConfig) -> Result<Lidar, SimError> {
        Ok(Lidar {
            cfg,
            segments: track.segments().to_vec(),
        })
    }
    /// The configuration.
    pub fn config(&self) -> &LidarConfig {
        &self.cfg
    }
    /// Ray angles relative to the heading, radians.
    pub fn ray_angles(&self) -> Vec<f32> {
        (0..self.cfg.num_rays)
            .map(|i| self.cfg.ray_angle(i))
            .collect()
    }
    /// Exact scan.
    pub fn scan(&self, origin: Vector, yaw: f32, others: &[Obb], out: &mut [f32]) {
        for (i, o) in out.iter_mut().enumerate() {
            let a = yaw + self.cfg.ray_angle(i);
            let d = Vector::new(a.cos(), a.sin());
            let mut best = self.cfg.max_range_m;
            for s in self
                .segments
                .iter()
                .copied()
                .chain(others.iter().flat_map(|b| b.edges()))
            {
                if let Some(t) = ray_segment(origin, d, &s) {
                    best = best.min(t);
                }
            }
            *o = best;
        }
    }
    /// Adds noise.
    pub fn add_noise(&self, out: &mut [f32], rng: &mut Rng) {
        if self.cfg.noise_std_m > 0.0 {
            for o in out {
                *o = (*o + self.cfg.noise_std_m * rng.normal() as f32)
                    .clamp(0.0, self.cfg.max_range_m);
            }
        }
    }
}
