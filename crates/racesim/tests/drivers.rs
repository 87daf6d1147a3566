//! Rule-based drivers driven through the real environment on every shipped track.

use std::sync::Arc;

use racesim::config::{LidarConfig, VehicleParams};
use racesim::drivers::{
    pure_pursuit_steer_rad, Driver, DriverInput, DriverKind, FollowTheGapParams, PurePursuitParams,
    WaypointParams,
};
use racesim::env::{Env, EnvConfig, Sensors, World};
use racesim::scenario::{ScenarioConfig, ScenarioKind, StartMode};
use racesim::track::{list_shipped, Track, Wall};
use racesim::vehicle::{CarState, VehicleModel};
use racesim::Vector;

/// Physics steps allowed for one lap (40 s, the seed paper's evaluation episode).
const LAP_BUDGET_STEPS: u32 = 4000;

/// Physics steps per driver decision for follow-the-gap (25 Hz, the LiDAR's rate).
const FTG_REPEAT: u32 = 4;

/// How one solo run ended.
#[derive(Debug)]
struct Run {
    laps: u32,
    crashed: bool,
    lap_time_s: f64,
    physics_steps: u32,
    states: Vec<CarState>,
}

fn world(track: &str, kind: &DriverKind, scenario: ScenarioKind, start: StartMode) -> World {
    let mut sc = ScenarioConfig::preset(scenario);
    sc.opponents = vec![];
    sc.start = start;
    let cfg = EnvConfig {
        scenario: sc,
        sensors: Sensors {
            lidar: kind.needs_scan(),
            camera: false,
            occupancy: false,
        },
        action_repeat: if kind.needs_scan() { FTG_REPEAT } else { 1 },
        max_episode_steps: LAP_BUDGET_STEPS,
        ..Default::default()
    };
    World::new(Arc::new(Track::shipped(track).unwrap()), cfg).unwrap()
}

/// Drives the ego with `kind` until its first lap, a crash or the time limit.
fn drive(world: &World, kind: &DriverKind, seed: u64) -> Run {
    let mut env = Env::new(world, seed, 0).unwrap();
    let mut driver = Driver::new(kind.clone());
    let cfg = &world.cfg;
    let dt_s = (racesim::config::DT_S * cfg.action_repeat as f64) as f32;
    let mut states = Vec::new();
    loop {
        // as the env drives its opponents: the driver's own scan when it needs one
        let control = env.decide(world, 0, &mut driver, dt_s);
        let out = env.step(world, control).expect("finite state");
        states.push(env.cars()[0]);
        let info = env.info(world);
        if out.terminated || out.truncated || info.laps >= 1 {
            return Run {
                laps: info.laps,
                crashed: info.collision,
                lap_time_s: info.last_lap_time_s,
                physics_steps: (info.time_s / racesim::config::DT_S).round() as u32,
                states,
            };
        }
    }
}

fn drivers() -> [DriverKind; 3] {
    [
        DriverKind::WaypointFollower(WaypointParams::default()),
        DriverKind::PurePursuit(PurePursuitParams::default()),
        DriverKind::FollowTheGap(FollowTheGapParams::default()),
    ]
}

fn assert_laps(
    kind: &DriverKind,
    track: &str,
    scenario: ScenarioKind,
    start: StartMode,
    seed: u64,
) {
    let w = world(track, kind, scenario, start);
    let r = drive(&w, kind, seed);
    assert!(
        r.laps >= 1 && !r.crashed,
        "{kind:?} on {track} ({scenario:?}, {start:?}, seed {seed}): laps {}, crashed {}, \
         after {} physics steps",
        r.laps,
        r.crashed,
        r.physics_steps
    );
}

/// Grid start plus `random` random starts on every shipped track, alone.
fn laps_everywhere(kind: DriverKind, random: u64) {
    for track in list_shipped() {
        assert_laps(&kind, track, ScenarioKind::Single, StartMode::Grid, 0);
        for seed in 1..=random {
            assert_laps(&kind, track, ScenarioKind::Single, StartMode::Random, seed);
        }
    }
}

#[test]
fn waypoint_follower_laps_every_shipped_track_without_collision() {
    laps_everywhere(DriverKind::WaypointFollower(WaypointParams::default()), 4);
}

#[test]
fn pure_pursuit_laps_every_shipped_track_without_collision() {
    laps_everywhere(DriverKind::PurePursuit(PurePursuitParams::default()), 4);
}

#[test]
fn follow_the_gap_laps_every_shipped_track_without_collision() {
    laps_everywhere(DriverKind::FollowTheGap(FollowTheGapParams::default()), 2);
}

#[test]
fn follow_the_gap_laps_among_static_obstacles() {
    // Follow-the-gap is a reactive heuristic: on the 2 m wide training track it can
    // commit to a slit beside an obstacle that closes as it gets near (training seed 1
    // here; 15 of seeds 0..16 lap there, 16 of 16 on head_to_head). So this asserts a
    // rate, at most one miss in six random episodes per track, and names the misses.
    let kind = DriverKind::FollowTheGap(FollowTheGapParams::default());
    for track in ["training", "head_to_head"] {
        let w = world(track, &kind, ScenarioKind::Obstacles, StartMode::Random);
        let misses: Vec<(u64, bool, u32)> = (0..6)
            .map(|seed| (seed, drive(&w, &kind, seed)))
            .filter(|(_, r)| r.laps < 1 || r.crashed)
            .map(|(seed, r)| (seed, r.crashed, r.physics_steps))
            .collect();
        assert!(
            misses.len() <= 1,
            "{track}: (seed, crashed, physics steps) of the episodes without a clean lap: {misses:?}"
        );
    }
}

#[test]
fn waypoint_follower_cruises_at_its_set_speed() {
    // Lap time = standing start + length at the cruise speed (the seed paper's opponent
    // lapped ~75 m in 22.5 s, 3.3-3.4 m/s). The follower cuts corners a little, so its
    // path is at most a few percent shorter than the centerline.
    let p = WaypointParams::default();
    let kind = DriverKind::WaypointFollower(p.clone());
    for track in list_shipped() {
        let w = world(track, &kind, ScenarioKind::Single, StartMode::Grid);
        let r = drive(&w, &kind, 0);
        let ideal = w.track.length_m() / p.speed_mps as f64;
        assert!(
            r.lap_time_s > 0.95 * ideal && r.lap_time_s < ideal + 1.0,
            "{track}: lap {:.2} s, length / speed {ideal:.2} s",
            r.lap_time_s
        );
        let cruise = &r.states[r.states.len() / 2];
        assert!(
            (cruise.speed - p.speed_mps as f64).abs() < 1e-3,
            "{}",
            cruise.speed
        );
    }
}

#[test]
fn drivers_are_deterministic() {
    for kind in drivers() {
        let scenario = if kind.needs_scan() {
            ScenarioKind::Obstacles
        } else {
            ScenarioKind::Single
        };
        let w = world("training", &kind, scenario, StartMode::Random);
        let a = drive(&w, &kind, 5);
        let b = drive(&w, &kind, 5);
        assert_eq!(a.states.len(), b.states.len());
        for (x, y) in a.states.iter().zip(&b.states) {
            for (u, v) in [
                (x.x, y.x),
                (x.y, y.y),
                (x.yaw, y.yaw),
                (x.speed, y.speed),
                (x.steer, y.steer),
            ] {
                assert_eq!(u.to_bits(), v.to_bits(), "{kind:?}");
            }
        }
        // A different start is a different run (the comparison above can fail).
        let c = drive(&w, &kind, 6);
        assert_ne!(a.states[10], c.states[10]);
    }
}

#[test]
fn pure_pursuit_steering_law_hand_computed() {
    // Car at the origin heading +x, target (1, 1): alpha = 45 deg, ld = sqrt(2),
    // steer = atan(2 L sin(alpha) / ld) = atan(2 * 0.33 * (sqrt(2)/2) / sqrt(2)) = atan(0.33).
    let v = VehicleParams::default();
    let car = CarState::at(0.0, 0.0, 0.0);
    let want = 0.33f64.atan();
    let got = pure_pursuit_steer_rad(&car, Vector::new(1.0, 1.0), v.wheelbase_m);
    assert!((got as f64 - want).abs() < 1e-6, "{got} vs {want}");
    // Mirrored target: mirrored steer.
    let got = pure_pursuit_steer_rad(&car, Vector::new(1.0, -1.0), v.wheelbase_m);
    assert!((got as f64 + want).abs() < 1e-6);

    // Through the driver: a diamond centerline (0,0) -> (1,1) -> (0,2) -> (-1,1) puts the
    // look-ahead point sqrt(2) m along it exactly on its vertex (1, 1).
    let center = vec![
        Vector::new(0.0, 0.0),
        Vector::new(1.0, 1.0),
        Vector::new(0.0, 2.0),
        Vector::new(-1.0, 1.0),
    ];
    // A box around it (the driver never looks at walls; a track must have some near).
    let wall = Wall {
        points: vec![
            Vector::new(-2.5, -1.0),
            Vector::new(2.5, -1.0),
            Vector::new(2.5, 3.0),
            Vector::new(-2.5, 3.0),
        ],
        closed: true,
    };
    let track = Track::from_parts(
        "diamond",
        "",
        center,
        vec![0.5; 4],
        vec![0.5; 4],
        vec![wall],
    )
    .unwrap();
    let params = PurePursuitParams {
        speed_mps: 2.0,
        lookahead_m: std::f32::consts::SQRT_2,
        lookahead_per_mps_s: 0.25,
    };
    let mut driver = Driver::new(DriverKind::PurePursuit(params));
    let control = driver.act(&DriverInput {
        track: &track,
        car: &car, // at rest: the look-ahead is lookahead_m
        s_m: 0.0,
        scan: None,
        lidar: &LidarConfig::default(),
        vehicle: &v,
        vehicle_model: &VehicleModel::Kinematic,
        dt_s: 0.01,
    });
    assert!((control.steer as f64 * v.max_steer_rad as f64 - want).abs() < 1e-5);
    assert!((control.motor - 2.0 / v.max_speed_mps).abs() < 1e-6);
}

/// A scan of 1 m everywhere except 10 m within `half_width_deg` of `center_deg`.
fn opening_scan(lidar: &LidarConfig, center_deg: f32, half_width_deg: f32) -> Vec<f32> {
    (0..lidar.num_rays)
        .map(|i| {
            let a = lidar.ray_angle(i).to_degrees();
            if (a - center_deg).abs() <= half_width_deg {
                10.0
            } else {
                1.0
            }
        })
        .collect()
}

#[test]
fn follow_the_gap_aims_into_the_only_opening_and_mirrors() {
    // Walls at 1 m all round except an opening 50 deg wide centered 15 deg left. The
    // opening's edges are inflated by asin(0.3 / 1) = 17.5 deg each, which leaves a
    // symmetric free stretch from 7.5 to 22.5 deg (0.31 m wide at the 1.2 m free range,
    // above the 0.2 m minimum gap) around 15 deg: the target. First decision (no
    // derivative): steer = kp * 15 deg = 21 deg. Speed: the ray straight ahead is 1 m, so the headway cap gives
    // 1 m / 0.5 s = 2 m/s, above the 1.5 m/s floor and below the steering-cut speed.
    let v = VehicleParams::default();
    let lidar = LidarConfig::default();
    let p = FollowTheGapParams::default();
    let track = Track::shipped("head_to_head").unwrap();
    let car = CarState::at(0.0, 0.0, 0.0);
    let mut steer = [0.0f32; 2];
    for (k, sign) in [1.0f32, -1.0].into_iter().enumerate() {
        let scan = opening_scan(&lidar, sign * 15.0, 25.0);
        let mut driver = Driver::new(DriverKind::FollowTheGap(p.clone()));
        let c = driver.act(&DriverInput {
            track: &track,
            car: &car,
            s_m: 0.0,
            scan: Some(&scan),
            lidar: &lidar,
            vehicle: &v,
            vehicle_model: &VehicleModel::Kinematic,
            dt_s: 0.04,
        });
        let step_deg = lidar.fov_rad.to_degrees() / (lidar.num_rays - 1) as f32;
        let want = p.kp * (sign * 15.0f32).to_radians();
        steer[k] = c.steer * v.max_steer_rad;
        assert!(
            (steer[k] - want).abs() <= p.kp * step_deg.to_radians(),
            "steer {} want {want}",
            steer[k]
        );
        assert!(
            (c.motor - 2.0 / v.max_speed_mps).abs() < 1e-5,
            "motor {}",
            c.motor
        );
    }
    assert!(
        (steer[0] + steer[1]).abs() < 1e-5,
        "mirrored scan, mirrored steer: {steer:?}"
    );
}
