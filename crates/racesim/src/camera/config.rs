//! The first-person camera's configuration: size, field of view, mount, colors.

use crate::config::VehicleParams;
use crate::error::SimError;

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
