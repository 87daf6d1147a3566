//! racesim: a vectorized F1TENTH-scale racing simulator.
//!
//! One step of one environment flows one way through the rooms of this crate:
//! actions -> [`vehicle`] integrates every car -> [`overlap`] checks footprints (with
//! `collision="contact"`, [`contact_response`] bumps the cars off instead) ->
//! [`progress`] and [`reward`] score the step -> sensors ([`lidar`], [`camera`],
//! [`occupancy`]) observe -> [`batch`] writes the caller's buffers.
//! Static geometry ([`track::Track`], the sensors' acceleration structures) is
//! built once and shared between environments behind an `Arc`.
//!
//! The environment's contract (names, named options, scenario presets, spaces) is defined
//! once, in [`spec`] and the config structs it builds ([`config`], [`scenario`]); the Python
//! bindings only convert arguments and read it back.

// Every public function that returns a Result says when it fails, under `# Errors`.
#![warn(clippy::missing_errors_doc)]

pub mod batch;
pub mod camera;
pub mod config;
pub mod contact_response;
pub mod drivers;
pub mod env;
pub mod error;
pub mod geometry;
pub mod interrupt;
pub mod lidar;
pub mod memory;
pub mod noise;
pub mod occupancy;
pub mod overlap;
pub mod progress;
pub mod render;
pub mod reward;
pub mod rng;
pub mod scenario;
pub mod spec;
pub mod track;
pub mod vehicle;

pub use error::{SimError, TrackError};
pub use parry2d::math::{Pose, Vector};
