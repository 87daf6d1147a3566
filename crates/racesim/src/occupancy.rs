//! Occupancy grid (placeholder until the camera room lands).
use crate::config::OccupancyConfig;
use crate::error::SimError;
use crate::geometry::Obb;
use crate::track::Track;
use parry2d::math::Vector;

/// Occupancy map bound to a track.
pub struct OccupancyMap {
    cfg: OccupancyConfig,
}

impl OccupancyMap {
    /// Builds the map.
    pub fn new(_track: &Track, cfg: OccupancyConfig) -> Result<OccupancyMap, SimError> {
        Ok(OccupancyMap { cfg })
    }
    /// Config.
    pub fn config(&self) -> &OccupancyConfig {
        &self.cfg
    }
    /// Renders the grid.
    pub fn render(&self, _car_pos: Vector, _yaw: f32, _bodies: &[Obb], out: &mut [u8]) {
        out.fill(0);
    }
}
