//! First-person camera (placeholder until the camera room lands).
use crate::config::CameraConfig;
use crate::error::SimError;
use crate::geometry::Obb;
use crate::track::Track;
use parry2d::math::Vector;

/// Camera bound to a track.
pub struct Camera {
    cfg: CameraConfig,
}

impl Camera {
    /// Builds the camera.
    pub fn new(_track: &Track, cfg: CameraConfig) -> Result<Camera, SimError> {
        Ok(Camera { cfg })
    }
    /// Config.
    pub fn config(&self) -> &CameraConfig {
        &self.cfg
    }
    /// Renders a frame.
    pub fn render(&self, _car_pos: Vector, _yaw: f32, _bodies: &[(Obb, [u8; 3])], out: &mut [u8]) {
        out.fill(0);
    }
}
