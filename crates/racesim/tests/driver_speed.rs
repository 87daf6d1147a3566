//! The centerline drivers' speed profile (hand cases, a ring's `sqrt(a_lat R)`) and the drivers
//! on every vehicle model: each laps every shipped track, and on a friction-limited car they
//! plan their corner speeds for its grip.

mod common;

use racesim::config::{LidarConfig, SingleTrackParams, VehicleParams, DT_S};
use racesim::vehicle::speed_profile::{
    centerline_speed_limit, corner_speed, speed_limit_ahead, SpeedProfileParams,
};
use racesim::vehicle::{CarState, VehicleModel};

// ------------------------------------------------------------------------ speed profile

#[test]
fn speed_profile_caps_lateral_acceleration_and_brakes_ahead() {
    // Hand cases: a 2 m radius at 2 m/s^2 allows 2 m/s; a straight gives the cap.
    assert!((corner_speed(0.5, 2.0, 5.0) - 2.0).abs() < 1e-12);
    assert_eq!(corner_speed(0.0, 2.0, 5.0), 5.0);
    assert_eq!(corner_speed(-0.5, 2.0, 5.0), corner_speed(0.5, 2.0, 5.0));
    let p = SpeedProfileParams {
        lateral_accel_mps2: 1.0,
        brake_decel_mps2: 6.0,
        ..Default::default()
    };
    // A 1 m radius corner (1 m/s) 2 m ahead: sqrt(1 + 2 * 6 * 2) = 5 m/s now.
    let limit = speed_limit_ahead([(0.0, 0.0), (2.0, 1.0)], 10.0, &p);
    assert!((limit - 5.0).abs() < 1e-12, "{limit}");
    // On a ring of radius 5 m: sqrt(a_lat R).
    let ring = common::ring(5.0, 1.0, 400);
    let p = SpeedProfileParams {
        lateral_accel_mps2: 2.0,
        ..Default::default()
    };
    for s in [0.0, 7.3, 20.0] {
        let v = centerline_speed_limit(&ring, s, 5.0, &p);
        assert!((v / 10f64.sqrt() - 1.0).abs() < 0.005, "s {s}: {v}");
    }
}

// ------------------------------------------------------------------- drivers on every model

mod laps_helpers {
    use super::*;
    use racesim::drivers::{Driver, DriverKind};
    use racesim::env::{Env, EnvConfig, Sensors, World};
    use racesim::scenario::{ScenarioConfig, ScenarioKind, StartMode};
    use racesim::track::Track;
    use std::sync::Arc;

    /// One lap from the grid with `kind` driving the ego (deciding every physics step, with a
    /// LiDAR scan when it needs one): the lap time, or why there is none.
    pub fn lap(track: &Arc<Track>, kind: &DriverKind, model: &VehicleModel) -> Result<f64, String> {
        let mut scenario = ScenarioConfig::preset(ScenarioKind::Single);
        scenario.start = StartMode::Grid;
        let cfg = EnvConfig {
            scenario,
            vehicle_model: model.clone(),
            sensors: Sensors {
                lidar: kind.needs_scan(),
                camera: false,
                occupancy: false,
            },
            max_episode_steps: 4000,
            ..Default::default()
        };
        let world = World::new(track.clone(), cfg).unwrap();
        let mut env = Env::new(&world, 0, 0).unwrap();
        let mut driver = Driver::new(kind.clone());
        loop {
            let control = env.decide(&world, 0, &mut driver, DT_S as f32);
            let out = env.step(&world, control).expect("finite state");
            let info = env.info(&world);
            if info.laps >= 1 {
                return Ok(info.last_lap_time_s);
            }
            if out.terminated {
                return Err(format!("collision at {:.0}%", 100.0 * info.progress));
            }
            if out.truncated {
                return Err(format!("no lap in 40 s ({:.0}%)", 100.0 * info.progress));
            }
        }
    }
}

mod laps {
    use super::laps_helpers::lap;
    use super::*;
    use racesim::drivers::DriverKind;
    use racesim::track::{list_shipped, Track};
    use std::sync::Arc;

    #[test]
    fn drivers_lap_every_shipped_track_with_every_model() {
        let models = [
            VehicleModel::Kinematic,
            VehicleModel::SingleTrack(SingleTrackParams::default()),
            VehicleModel::SingleTrackDrift(Default::default()),
        ];
        let mut failures = Vec::new();
        for name in list_shipped() {
            let track = Arc::new(Track::shipped(name).unwrap());
            for driver in ["pure-pursuit", "waypoint-follower", "follow-the-gap"] {
                let kind: DriverKind = driver.parse().unwrap();
                let times: Vec<String> = models
                    .iter()
                    .map(|m| match lap(&track, &kind, m) {
                        Ok(t) => format!("{t:.2} s"),
                        Err(e) => {
                            failures.push(format!("{name} {driver} {}: {e}", m.name()));
                            e
                        }
                    })
                    .collect();
                eprintln!("| {name} | {driver} | {} |", times.join(" | "));
            }
        }
        assert!(failures.is_empty(), "{failures:#?}");
    }
}

mod low_grip {
    use super::laps_helpers::lap;
    use super::*;
    use racesim::drivers::{Driver, DriverInput, DriverKind, PurePursuitParams};
    use racesim::track::{list_shipped, Track};
    use racesim::vehicle::single_track_drift::SingleTrackDriftParams;
    use racesim::vehicle::speed_profile::centerline_curvature;
    use std::sync::Arc;

    fn drift(friction: f64) -> VehicleModel {
        let mut p = SingleTrackDriftParams::default();
        p.set("friction", friction).unwrap();
        VehicleModel::SingleTrackDrift(p)
    }

    #[test]
    fn centerline_drivers_plan_corner_speeds_for_the_drift_cars_friction() {
        // Pure pursuit asking for 5 m/s, 1 m before the tightest corner of `training`: the
        // kinematic car keeps 5 m/s (and so does the dry drift car: 80% of its mu g allows it
        // there); the drift car's driver plans the corner for 80% of its tires' mu g, so on a
        // damp (friction 0.7) and a wet (0.4) track it asks for what the profile of that
        // friction limit allows, less on the wetter one.
        let track = Track::shipped("training").unwrap();
        let s_corner = (0..2000)
            .map(|i| track.length_m() * i as f64 / 2000.0)
            .max_by(|a, b| {
                let k = |s: f64| centerline_curvature(&track, s, 0.5).abs();
                k(*a).total_cmp(&k(*b))
            })
            .unwrap();
        let s = s_corner - 1.0;
        let (q, yaw) = track.pose_at(s);
        let car = CarState {
            speed: 5.0,
            ..CarState::at(q.x as f64, q.y as f64, yaw as f64)
        };
        let vehicle = VehicleParams::default();
        let lidar = LidarConfig::default();
        let kind = DriverKind::PurePursuit(PurePursuitParams {
            speed_mps: 5.0,
            ..Default::default()
        });
        let motor = |model: &VehicleModel| {
            Driver::new(kind.clone())
                .act(&DriverInput {
                    track: &track,
                    car: &car,
                    s_m: s,
                    scan: None,
                    lidar: &lidar,
                    vehicle: &vehicle,
                    vehicle_model: model,
                    dt_s: DT_S as f32,
                })
                .motor
        };
        let planned = |friction: f64| {
            let mu_g = friction * racesim::config::GRAVITY_MPS2;
            centerline_speed_limit(
                &track,
                s,
                5.0,
                &SpeedProfileParams::for_friction_limit(mu_g),
            ) as f32
                / 5.0
        };
        let (kinematic, dry, damp, wet) = (
            motor(&VehicleModel::Kinematic),
            motor(&drift(1.0489)),
            motor(&drift(0.7)),
            motor(&drift(0.4)),
        );
        eprintln!(
            "motor before the corner: kinematic {kinematic}, dry {dry}, damp {damp}, wet {wet}"
        );
        assert_eq!((kinematic, dry), (1.0, 1.0));
        assert!(wet < 0.8 * damp && damp < 1.0, "damp {damp}, wet {wet}");
        assert!((damp - planned(0.7)).abs() < 1e-6 && (wet - planned(0.4)).abs() < 1e-6);
    }

    #[test]
    fn centerline_drivers_lap_every_shipped_track_on_a_wet_drift_car() {
        let (wet, dry) = (drift(0.4), drift(1.0489));
        let mut failures = Vec::new();
        for name in list_shipped() {
            let track = Arc::new(Track::shipped(name).unwrap());
            for driver in ["pure-pursuit", "waypoint-follower"] {
                let kind: DriverKind = driver.parse().unwrap();
                match (lap(&track, &kind, &wet), lap(&track, &kind, &dry)) {
                    (Ok(w), Ok(d)) => {
                        eprintln!("{name} {driver}: wet {w:.2} s, dry {d:.2} s");
                        if w <= d {
                            failures.push(format!("{name} {driver}: wet {w} s, dry {d} s"));
                        }
                    }
                    (w, d) => failures.push(format!("{name} {driver}: wet {w:?}, dry {d:?}")),
                }
            }
        }
        assert!(failures.is_empty(), "{failures:#?}");
    }
}
