//! Where every tunable constant of the simulator lives: each configuration struct, with its
//! units and documented defaults, beside the code that uses it, and re-exported here so that
//! `racesim::config::X` finds any of them. An option given by name (Python's keyword arguments,
//! [`crate::spec::EnvOptions`]) reaches its struct through [`crate::env::EnvConfig`]:
//!
//! | struct | lives in | what it configures |
//! |---|---|---|
//! | [`VehicleParams`], [`ActionBox`] | [`crate::vehicle`] (`vehicle/params.rs`) | car geometry, the servos' limits, the action box |
//! | [`SingleTrackParams`] | [`crate::vehicle::single_track`] | the single-track model (the drift model's are in [`crate::vehicle::single_track_drift`]) |
//! | [`SimToRealConfig`] | [`crate::noise`] | actuator delay, LiDAR dropout, camera noise and gain |
//! | [`LidarConfig`] | [`crate::lidar`] (`lidar/config.rs`) | rays, field of view, range, range noise, mount |
//! | [`CameraConfig`] | [`crate::camera`] (`camera/config.rs`) | image size, field of view, mount, colors |
//! | [`OccupancyConfig`] | [`crate::occupancy`] | the egocentric grid |
//! | [`RenderConfig`] | [`crate::render`] | the top-down frames |
//! | [`RewardConfig`], [`Range`] | [`crate::reward`] | the reward terms and their ranges |
//! | `ScenarioConfig`, `StartDraws` | [`crate::scenario`] | starts, opponents, obstacles, drawn races |
//!
//! The constants of the physics itself are defined here.

pub use crate::camera::CameraConfig;
pub use crate::lidar::LidarConfig;
pub use crate::noise::SimToRealConfig;
pub use crate::occupancy::OccupancyConfig;
pub use crate::render::RenderConfig;
pub use crate::reward::{Range, RewardConfig, MAX_REWARD_TERM};
pub use crate::vehicle::single_track::SingleTrackParams;
pub use crate::vehicle::{ActionBox, VehicleParams};

/// `x` as the f64 of its shortest decimal form (`0.1f32` reads back as `0.1`, not
/// `0.10000000149011612`): how f32 settings are read back, so that a recorded value reads as it
/// was written and converts back to the same f32.
pub fn decimal_f64(x: f32) -> f64 {
    x.to_string().parse().unwrap_or(x as f64)
}

/// Gravitational acceleration used by the single-track models, m/s^2 (the CommonRoad value).
pub const GRAVITY_MPS2: f64 = 9.81;

/// Physics step, seconds (100 Hz).
pub const DT_S: f64 = 0.01;
