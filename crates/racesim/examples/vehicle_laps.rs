//! One hard lap of each vehicle model, for the README's lap comparison and friction circle:
//! pure pursuit asking for the top speed on a track from the grid, every physics step
//! recorded. `scripts/vehicle_laps.py` runs this and draws `docs/vehicle_laps.png` and
//! `docs/friction_circle.png`:
//! `cargo run --release -p racesim --example vehicle_laps -- OUT.json [TRACK] [TOP_SPEED_MPS]`
//! (default `training` at the car's 5 m/s).
//!
//! Runs: the kinematic car (the driver keeps 5 m/s: nothing limits its cornering), the
//! single-track car (the driver's 8 m/s^2 corner-speed profile), the drift car (the profile of
//! its friction limit, 80% of mu g), and the drift car driven like the kinematic one, flat out.
//! Accelerations are the change of the reference point's velocity over each physics step
//! (rear axle for the kinematic car, center of gravity for the others), in the car's frame.

use std::fmt::Write;
use std::sync::Arc;

use racesim::config::{VehicleParams, DT_S};
use racesim::drivers::{Driver, DriverInput, DriverKind, PurePursuitParams};
use racesim::env::{Env, EnvConfig, Sensors, World};
use racesim::scenario::{ScenarioConfig, ScenarioKind, StartMode};
use racesim::track::Track;
use racesim::vehicle::single_track_drift::SingleTrackDriftParams;
use racesim::vehicle::{CarState, VehicleModel};

/// A car's reference-point velocity (m/s, world frame).
fn velocity(c: &CarState, model: &VehicleModel) -> (f64, f64) {
    let heading = match model {
        VehicleModel::Kinematic => c.yaw,
        _ => c.yaw + c.slip,
    };
    (c.speed * heading.cos(), c.speed * heading.sin())
}

fn main() {
    let out = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "vehicle_laps.json".into());
    let track_name = std::env::args().nth(2).unwrap_or_else(|| "training".into());
    let top_speed: f32 = std::env::args()
        .nth(3)
        .map(|v| v.parse().expect("a top speed in m/s"))
        .unwrap_or(5.0);
    let track = Arc::new(Track::load(&track_name).expect("shipped track"));
    let drift = VehicleModel::SingleTrackDrift(SingleTrackDriftParams::default());
    let runs = [
        (
            "kinematic",
            VehicleModel::Kinematic,
            VehicleModel::Kinematic,
        ),
        (
            "single_track",
            VehicleModel::SingleTrack(Default::default()),
            VehicleModel::SingleTrack(Default::default()),
        ),
        ("single_track_drift", drift.clone(), drift.clone()),
        (
            "single_track_drift, flat out",
            drift,
            VehicleModel::Kinematic,
        ),
    ];
    let mut json =
        format!("{{\"track\": \"{track_name}\", \"top_speed_mps\": {top_speed}, \"runs\": [\n");
    for (k, (name, model, driver_model)) in runs.iter().enumerate() {
        let mut scenario = ScenarioConfig::preset(ScenarioKind::Single);
        scenario.start = StartMode::Grid;
        let cfg = EnvConfig {
            scenario,
            vehicle_model: model.clone(),
            sensors: Sensors {
                lidar: false,
                camera: false,
                occupancy: false,
            },
            max_episode_steps: 4000,
            vehicle: VehicleParams {
                max_speed_mps: top_speed,
                ..Default::default()
            },
            ..Default::default()
        };
        let world = World::new(track.clone(), cfg).expect("world");
        let mut env = Env::new(&world, 0, 0).expect("env");
        let mut driver = Driver::new(DriverKind::PurePursuit(PurePursuitParams {
            speed_mps: top_speed,
            ..Default::default()
        }));
        let (mut xs, mut ys, mut speeds, mut along, mut lateral, mut slips) =
            (vec![], vec![], vec![], vec![], vec![], vec![]);
        let outcome = loop {
            let before = env.cars()[0];
            let cfg = &world.cfg;
            // The flat-out run's driver plans as for the kinematic car (no corner speeds).
            let control = driver.act(&DriverInput {
                track: &world.track,
                car: &before,
                s_m: env.progress()[0].s_m(),
                scan: None,
                lidar: &cfg.lidar,
                vehicle: &cfg.vehicle,
                vehicle_model: driver_model,
                dt_s: DT_S as f32,
            });
            let step = match env.step(&world, control) {
                Ok(step) => step,
                Err(err) => {
                    break format!("{{\"lap_time_s\": null, \"ended\": {:?}}}", err.to_string())
                }
            };
            let after = env.cars()[0];
            let ((ax, ay), (bx, by)) = (velocity(&before, model), velocity(&after, model));
            let (gx, gy) = ((bx - ax) / DT_S, (by - ay) / DT_S);
            let (s, c) = after.yaw.sin_cos();
            xs.push(after.x);
            ys.push(after.y);
            speeds.push(after.speed);
            along.push(gx * c + gy * s);
            lateral.push(-gx * s + gy * c);
            slips.push(after.slip);
            let info = env.info(&world);
            if info.laps >= 1 {
                break format!("{{\"lap_time_s\": {}}}", info.last_lap_time_s);
            }
            if step.terminated || step.truncated {
                break format!(
                    "{{\"lap_time_s\": null, \"ended\": \"{}\", \"progress\": {}}}",
                    if step.terminated {
                        "collision"
                    } else {
                        "time limit"
                    },
                    info.progress
                );
            }
        };
        let arr = |v: &[f64]| {
            let mut s = String::from("[");
            for (i, x) in v.iter().enumerate() {
                let _ = write!(s, "{}{:.5}", if i > 0 { ", " } else { "" }, x);
            }
            s + "]"
        };
        let _ = writeln!(
            json,
            "{{\"name\": \"{name}\", \"outcome\": {outcome}, \"x\": {}, \"y\": {}, \"speed\": {}, \
             \"accel_long\": {}, \"accel_lat\": {}, \"slip\": {}}}{}",
            arr(&xs),
            arr(&ys),
            arr(&speeds),
            arr(&along),
            arr(&lateral),
            arr(&slips),
            if k + 1 < runs.len() { "," } else { "" }
        );
        eprintln!("{name}: {outcome}");
    }
    json.push_str("], \"walls\": [");
    for (i, w) in track.walls.iter().enumerate() {
        let pts: Vec<String> = w
            .points
            .iter()
            .map(|p| format!("[{:.3}, {:.3}]", p.x, p.y))
            .collect();
        let _ = write!(
            json,
            "{}[{}]",
            if i > 0 { ", " } else { "" },
            pts.join(", ")
        );
    }
    json.push_str("]}\n");
    std::fs::write(&out, json).expect("write the output");
    eprintln!("wrote {out}");
}
