//! Set-up shared by the benchmarks and the examples (an example includes this file with
//! `#[path = "../benches/common/mod.rs"] mod common;`): synthetic tracks, poses along a
//! track, a car ahead on the centerline, and the benchmarked batch configurations with
//! their output buffers.
#![allow(dead_code)]

use racesim::batch::{ObsBuffers, StepBuffers};
use racesim::config::VehicleParams;
use racesim::env::{EnvConfig, EnvInfo, Sensors, World, STATE_DIM};
use racesim::geometry::Obb;
use racesim::rng::Rng;
use racesim::scenario::{ScenarioConfig, ScenarioKind};
use racesim::track::offset::Centerline;
use racesim::track::Track;
use racesim::vehicle::VehicleModel;
use racesim::Vector;
use std::f64::consts::TAU;

/// A closed loop through `n` points `center(theta)`, theta evenly spaced over one turn,
/// with walls offset `half_width_m` to each side by the track module (as for a
/// centerline file).
pub fn loop_track(
    name: &str,
    n: usize,
    half_width_m: f64,
    center: impl Fn(f64) -> [f64; 2],
) -> Track {
    let rows: Vec<[f64; 4]> = (0..n)
        .map(|i| {
            let [x, y] = center(TAU * i as f64 / n as f64);
            [x, y, half_width_m, half_width_m]
        })
        .collect();
    Centerline::from_rows(&rows, name)
        .and_then(|c| c.into_track(name, "synthetic loop", true, Vec::new()))
        .expect("valid synthetic track")
}

/// Wavy loop `r = 12 + 2 sin(3 theta)` (~80 m), 2 m wide, `n` points per wall: the LiDAR
/// benchmarks' track.
pub fn wavy_track(n: usize) -> Track {
    loop_track("wavy", n, 1.0, |th| {
        let r = 12.0 + 2.0 * (3.0 * th).sin();
        [r * th.cos(), r * th.sin()]
    })
}

/// Lopsided wavy loop (~90 m, no mirror symmetry) of 240 points, `half_width_m` to each
/// side: the camera benchmarks' and the example images' track.
pub fn lopsided_track(half_width_m: f64) -> Track {
    loop_track("lopsided", 240, half_width_m, |th| {
        let r = 12.0 + 2.0 * (3.0 * th).sin() + (5.0 * th + 0.7).cos();
        [1.3 * r * th.cos(), r * th.sin()]
    })
}

/// A pose on a track.
#[derive(Clone, Copy, Debug)]
pub struct Pose {
    /// Arc length of the centerline point it was drawn from, meters.
    pub s_m: f64,
    /// Position, meters.
    pub position: Vector,
    /// Heading, radians.
    pub yaw: f32,
}

/// Where [`poses`] draws its arc lengths.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Spacing {
    /// Uniformly random over the lap.
    Random,
    /// Evenly spaced from the start line.
    Even,
}

/// `n` poses on the centerline of `track`, each moved sideways by up to `lateral_m` and
/// turned by up to `yaw_rad` (uniform draws from stream 0 of `seed`).
pub fn poses(
    track: &Track,
    n: usize,
    seed: u64,
    spacing: Spacing,
    lateral_m: f64,
    yaw_rad: f64,
) -> Vec<Pose> {
    let mut rng = Rng::new(seed, 0);
    (0..n)
        .map(|i| {
            let s_m = match spacing {
                Spacing::Random => rng.range(0.0, track.length_m()),
                Spacing::Even => track.length_m() * i as f64 / n as f64,
            };
            let (p, heading) = track.pose_at(s_m);
            let lat = rng.range(-lateral_m, lateral_m) as f32;
            let yaw = heading + rng.range(-yaw_rad, yaw_rad) as f32;
            Pose {
                s_m,
                position: p + Vector::new(-heading.sin(), heading.cos()) * lat,
                yaw,
            }
        })
        .collect()
}

/// The footprint of a default car on the centerline `gap_m` ahead of arc length `s_m`,
/// heading along it.
pub fn car_ahead(track: &Track, s_m: f64, gap_m: f64) -> Obb {
    let v = VehicleParams::default();
    let (q, yaw) = track.pose_at(s_m + gap_m);
    Obb::new(q, yaw, v.length_m, v.width_m)
}

/// The names of the benchmarked batch configurations (see [`batch_config`]).
pub const BATCH_CONFIGS: [&str; 5] = [
    "lidar",
    "lidar_single_track",
    "lidar_single_track_drift",
    "multimodal",
    "head_to_head",
];

/// A benchmarked batch configuration: `lidar` (the default environment),
/// `lidar_single_track` and `lidar_single_track_drift` (the same with the single-track and the
/// single-track drift vehicle models), `multimodal`
/// (LiDAR and camera among obstacles, action repeat 4) or `head_to_head` (one opponent,
/// action repeat 4); `None` for another name.
pub fn batch_config(name: &str) -> Option<EnvConfig> {
    Some(match name {
        "lidar" => EnvConfig::default(),
        "lidar_single_track" => EnvConfig {
            vehicle_model: VehicleModel::SingleTrack(Default::default()),
            ..Default::default()
        },
        "lidar_single_track_drift" => EnvConfig {
            vehicle_model: VehicleModel::SingleTrackDrift(Default::default()),
            ..Default::default()
        },
        "multimodal" => EnvConfig {
            scenario: ScenarioConfig::preset(ScenarioKind::Obstacles),
            sensors: Sensors {
                lidar: true,
                camera: true,
                occupancy: false,
            },
            action_repeat: 4,
            ..Default::default()
        },
        "head_to_head" => EnvConfig {
            scenario: ScenarioConfig::preset(ScenarioKind::HeadToHead),
            action_repeat: 4,
            ..Default::default()
        },
        _ => return None,
    })
}

/// Output buffers of `n` environments of `world`: the observed LiDAR and camera, the
/// state, and the step's scalars.
pub struct Buffers {
    lidar: Vec<f32>,
    camera: Vec<u8>,
    state: Vec<f32>,
    reward: Vec<f32>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    info: Vec<EnvInfo>,
}

impl Buffers {
    /// Buffers for `n` environments of `world`.
    pub fn new(world: &World, n: usize) -> Buffers {
        Buffers {
            lidar: vec![0.0; n * world.lidar_len()],
            camera: vec![0; n * world.camera_len()],
            state: vec![0.0; n * STATE_DIM],
            reward: vec![0.0; n],
            terminated: vec![false; n],
            truncated: vec![false; n],
            info: vec![EnvInfo::default(); n],
        }
    }

    /// The buffers as one step's outputs (no final observations).
    pub fn step(&mut self) -> StepBuffers<'_> {
        StepBuffers {
            obs: ObsBuffers {
                lidar: (!self.lidar.is_empty()).then_some(&mut self.lidar[..]),
                camera: (!self.camera.is_empty()).then_some(&mut self.camera[..]),
                occupancy: None,
                state: Some(&mut self.state),
            },
            reward: &mut self.reward,
            terminated: &mut self.terminated,
            truncated: &mut self.truncated,
            info: &mut self.info,
            final_obs: ObsBuffers::default(),
            final_info: None,
        }
    }
}
