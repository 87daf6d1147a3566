//! Prints hashes of the simulator's outputs: LiDAR scans, camera frames, occupancy grids,
//! top-down frames and 1000-step trajectories of several scenarios, on every shipped track.
//! Two builds that print the same lines behave bit-identically on these inputs, so a
//! refactor is checked by running this before and after it:
//! `cargo run --release -p racesim --example behaviour_hash`.
use std::sync::Arc;

use racesim::batch::{AutoReset, Batch, ObsBuffers, StepBuffers};
use racesim::camera::Camera;
use racesim::config::{CameraConfig, LidarConfig, OccupancyConfig, RenderConfig};
use racesim::drivers::DriverKind;
use racesim::env::{CollisionMode, EnvConfig, EnvInfo, Sensors, STATE_DIM};
use racesim::geometry::Obb;
use racesim::lidar::Lidar;
use racesim::occupancy::OccupancyMap;
use racesim::rng::Rng;
use racesim::scenario::{ScenarioConfig, ScenarioKind, StartMode};
use racesim::track::{list_shipped, Track};
use racesim::Vector;

/// FNV-1a over bytes, 64 bit.
struct Fnv(u64);

impl Fnv {
    fn new() -> Fnv {
        Fnv(0xcbf2_9ce4_8422_2325)
    }

    fn bytes(&mut self, b: &[u8]) {
        for &x in b {
            self.0 ^= x as u64;
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }

    fn f32s(&mut self, v: &[f32]) {
        for x in v {
            self.bytes(&x.to_bits().to_le_bytes());
        }
    }

    fn f64s(&mut self, v: &[f64]) {
        for x in v {
            self.bytes(&x.to_bits().to_le_bytes());
        }
    }
}

/// Random poses on and around `track`, and the other cars seen from each.
fn poses(track: &Track, rng: &mut Rng, n: usize) -> Vec<(Vector, f32, Vec<Obb>)> {
    (0..n)
        .map(|k| {
            let (p, h) = track.pose_at(rng.range(0.0, track.length_m()));
            let off = Vector::new(rng.range(-0.4, 0.4) as f32, rng.range(-0.4, 0.4) as f32);
            let o = if k % 5 == 4 { p + off * 20.0 } else { p + off };
            let yaw = h + rng.range(-0.6, 0.6) as f32;
            let (q, qh) = track.pose_at(rng.range(0.0, track.length_m()));
            let ahead = o + Vector::new(yaw.cos(), yaw.sin()) * rng.range(0.8, 4.0) as f32;
            let cars = vec![
                Obb::new(ahead, yaw + 0.3, 0.58, 0.31),
                Obb::new(q, qh, 0.58, 0.31),
            ];
            (o, yaw, cars)
        })
        .collect()
}

fn sensors(track: &Track) -> [u64; 3] {
    let mut rng = Rng::new(11, 0);
    let poses = poses(track, &mut rng, 200);
    let mut h = Fnv::new();
    for cfg in [
        LidarConfig::default(),
        LidarConfig {
            num_rays: 1000,
            fov_rad: std::f32::consts::TAU,
            ..LidarConfig::default()
        },
        LidarConfig {
            num_rays: 9,
            max_range_m: 4.0,
            ..LidarConfig::default()
        },
    ] {
        let lidar = Lidar::new(track, cfg.clone()).expect("lidar");
        let mut out = vec![0.0; cfg.num_rays];
        for (o, yaw, cars) in &poses {
            lidar.scan(*o, *yaw, cars, &mut out);
            h.f32s(&out);
        }
    }
    let lidar_hash = h.0;
    let mut h = Fnv::new();
    for cfg in [
        CameraConfig::default(),
        CameraConfig {
            width_px: 160,
            height_px: 90,
            ..CameraConfig::default()
        },
        // Bodies taller than the walls: seen above a wall behind them.
        CameraConfig {
            width_px: 96,
            height_px: 40,
            car_height_m: 0.8,
            ..CameraConfig::default()
        },
    ] {
        let cam = Camera::new(track, cfg.clone()).expect("camera");
        let mut out = vec![0u8; cfg.width_px * cfg.height_px * 3];
        let mut dist = vec![0.0; cfg.width_px];
        for (o, yaw, cars) in &poses {
            let bodies: Vec<(Obb, [u8; 3])> = cars.iter().map(|c| (*c, [200, 40, 40])).collect();
            cam.render(*o, *yaw, &bodies, &mut out);
            h.bytes(&out);
            cam.render(*o, *yaw, &[], &mut out);
            h.bytes(&out);
            cam.wall_distances(*o, *yaw, &mut dist);
            h.f32s(&dist);
        }
    }
    let camera_hash = h.0;
    let mut h = Fnv::new();
    let cfg = OccupancyConfig::default();
    let occ = OccupancyMap::new(track, cfg.clone()).expect("occupancy");
    let mut out = vec![0u8; cfg.size_cells * cfg.size_cells];
    for (o, yaw, cars) in &poses {
        occ.render(*o, *yaw, cars, &mut out);
        h.bytes(&out);
    }
    [lidar_hash, camera_hash, h.0]
}

fn trajectory(track: &Arc<Track>, name: &str, cfg: EnvConfig, n: usize, steps: usize) -> u64 {
    let mut b = Batch::new(track.clone(), cfg, n, 7, AutoReset::SameStep).expect("batch");
    let w = b.world();
    let mut lidar = vec![0.0; n * w.lidar_len()];
    let mut camera = vec![0u8; n * w.camera_len()];
    let mut occ = vec![0u8; n * w.occupancy_len()];
    let mut state = vec![0.0; n * STATE_DIM];
    let mut final_state = vec![0.0; n * STATE_DIM];
    let (mut r, mut te, mut tr) = (vec![0.0; n], vec![false; n], vec![false; n]);
    let mut info = vec![EnvInfo::default(); n];
    let mut final_info = vec![EnvInfo::default(); n];
    let mut rng = Rng::new(3, 0);
    let mut h = Fnv::new();
    for _ in 0..steps {
        let actions: Vec<f32> = (0..n)
            .flat_map(|_| [rng.range(0.2, 1.0) as f32, rng.range(-0.4, 0.4) as f32])
            .collect();
        b.step(
            &actions,
            StepBuffers {
                obs: ObsBuffers {
                    lidar: (!lidar.is_empty()).then_some(&mut lidar[..]),
                    camera: (!camera.is_empty()).then_some(&mut camera[..]),
                    occupancy: (!occ.is_empty()).then_some(&mut occ[..]),
                    state: Some(&mut state),
                },
                reward: &mut r,
                terminated: &mut te,
                truncated: &mut tr,
                info: &mut info,
                final_obs: ObsBuffers {
                    state: Some(&mut final_state),
                    ..ObsBuffers::default()
                },
                final_info: Some(&mut final_info),
            },
        )
        .expect("step");
        h.f32s(&lidar);
        h.bytes(&camera);
        h.bytes(&occ);
        h.f32s(&state);
        h.f32s(&final_state);
        h.f32s(&r);
        h.bytes(&te.iter().chain(&tr).map(|&x| x as u8).collect::<Vec<u8>>());
        for i in info.iter().chain(&final_info) {
            h.f64s(&[
                i.progress,
                i.track_fraction,
                i.last_lap_time_s,
                i.best_lap_time_s,
                i.time_s,
                i.episode_return,
            ]);
            h.bytes(&[i.laps as u8, i.collision as u8, i.wrong_way as u8]);
            h.bytes(format!("{:?}{}", i.race, i.agent_steps).as_bytes());
        }
    }
    let (frame, fw, fh) = b.render_topdown(0, &RenderConfig::default());
    h.bytes(&frame);
    h.bytes(&[fw as u8, fh as u8]);
    println!("{:<12} {name:<24} {:016x}", track.name, h.0);
    h.0
}

fn main() {
    let all = Sensors {
        lidar: true,
        camera: true,
        occupancy: true,
    };
    for name in list_shipped() {
        let track = Arc::new(Track::load(name).expect("shipped track"));
        let [l, c, o] = sensors(&track);
        println!(
            "{:<12} lidar {l:016x} camera {c:016x} occupancy {o:016x}",
            track.name
        );
        trajectory(&track, "single", EnvConfig::default(), 4, 1000);
        let obstacles = EnvConfig {
            scenario: ScenarioConfig::preset(ScenarioKind::Obstacles),
            sensors: all,
            action_repeat: 2,
            ..EnvConfig::default()
        };
        trajectory(&track, "obstacles", obstacles.clone(), 2, 300);
        trajectory(
            &track,
            "obstacles-contact",
            EnvConfig {
                collision: CollisionMode::Contact,
                ..obstacles
            },
            2,
            300,
        );
        let mut h2h = ScenarioConfig::preset(ScenarioKind::HeadToHead);
        h2h.start = StartMode::Grid; // the fixed race (the preset draws each race since 2026-12-19)
        h2h.opponents = vec![
            DriverKind::WaypointFollower(Default::default()),
            DriverKind::PurePursuit(Default::default()),
            DriverKind::FollowTheGap(Default::default()),
        ];
        let h2h = EnvConfig {
            scenario: h2h,
            action_repeat: 4,
            max_episode_steps: 1500,
            ..EnvConfig::default()
        };
        trajectory(&track, "head-to-head", h2h.clone(), 2, 1000);
        trajectory(
            &track,
            "head-to-head-contact",
            EnvConfig {
                collision: CollisionMode::Contact,
                ..h2h.clone()
            },
            2,
            1000,
        );
        let mut drawn = h2h;
        drawn.scenario.start = StartMode::Drawn;
        trajectory(&track, "head-to-head-drawn", drawn, 2, 1000);
    }
}
