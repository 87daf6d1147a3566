//! Rule-based drivers driven through the real environment on every shipped track.

use std::sync::Arc;

use racesim::config::VehicleParams;
use racesim::drivers::{
    Driver, DriverInput, DriverKind, FollowTheGapParams, PurePursuitParams, WaypointParams,
};
use racesim::env::{Env, EnvConfig, ObsSlot, Sensors, World};
use racesim::scenario::{ScenarioConfig, ScenarioKind, StartMode};
use racesim::track::{list_shipped, Track};
use racesim::vehicle::CarState;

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
    let mut scan = vec![0.0f32; world.lidar_len()];
    let cfg = &world.cfg;
    let mut states = Vec::new();
    loop {
        env.observe(
            world,
            ObsSlot {
                lidar: &mut scan,
                camera: &mut [],
                occupancy: &mut [],
                state: &mut [],
            },
        );
        let control = driver.act(&DriverInput {
            track: &world.track,
            car: &env.cars()[0],
            s_m: env.progress()[0].s_m(),
            scan: kind.needs_scan().then_some(&scan[..]),
            lidar: &cfg.lidar,
            vehicle: &cfg.vehicle,
            dt_s: (racesim::config::DT_S * cfg.action_repeat as f64) as f32,
        });
        let out = env.step(world, control);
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

#[test]
#[ignore = "prints the lap-time table for the report"]
fn lap_table() {
    for kind in drivers() {
        for track in list_shipped() {
            let w = world(track, &kind, ScenarioKind::Single, StartMode::Grid);
            let r = drive(&w, &kind, 0);
            println!(
                "{:?} {track}: laps {} crashed {} lap {:.2} s steps {}",
                std::mem::discriminant(&kind),
                r.laps,
                r.crashed,
                r.lap_time_s,
                r.physics_steps
            );
        }
    }
    let _ = VehicleParams::default();
}

fn min_clearance(track: &Track, states: &[CarState]) -> f32 {
    let mut m = f32::MAX;
    for c in states {
        let p = track.project(c.position());
        let (wr, wl) = track.widths_at(p.s_m);
        m = m.min(wl - p.lateral_m).min(wr + p.lateral_m);
    }
    m
}

#[test]
#[ignore = "exploration"]
fn sweep() {
    let kinds: Vec<usize> = std::env::var("KINDS")
        .unwrap_or("0,1,2".into())
        .split(',')
        .map(|s| s.parse().unwrap())
        .collect();
    let seeds: u64 = std::env::var("SEEDS").map_or(10, |s| s.parse().unwrap());
    let obst = std::env::var("OBST").is_ok();
    for k in kinds {
        let kind = drivers()[k].clone();
        for track in list_shipped() {
            if obst && !(track == "training" || track == "head_to_head") {
                continue;
            }
            let sk = if obst { ScenarioKind::Obstacles } else { ScenarioKind::Single };
            let w = world(track, &kind, sk, StartMode::Random);
            let mut fails = vec![];
            let mut clear = f32::MAX;
            let mut times = vec![];
            for seed in 0..seeds {
                let r = drive(&w, &kind, seed);
                if r.laps < 1 {
                    fails.push((seed, r.crashed, r.physics_steps));
                } else {
                    times.push(r.lap_time_s);
                }
                clear = clear.min(min_clearance(&w.track, &r.states));
            }
            println!("k{k} {track}: fails {fails:?} min axle clearance {clear:.3} times {times:.1?}");
        }
    }
}

#[test]
#[ignore = "exploration"]
fn diag() {
    let track = std::env::var("TRACK").unwrap_or("training".into());
    let seed: u64 = std::env::var("SEED").map_or(0, |s| s.parse().unwrap());
    let kind = drivers()[2].clone();
    let w = world(&track, &kind, ScenarioKind::Obstacles, StartMode::Random);
    let env = Env::new(&w, seed, 0).unwrap();
    let r = drive(&w, &kind, seed);
    let last = r.states.last().unwrap();
    let fp = last.footprint(&w.cfg.vehicle);
    println!("crashed {} steps {} car {:?} s {:.2} wall {}", r.crashed, r.physics_steps, last, w.track.project(last.position()).s_m, racesim::collision::hits_wall(&w.track, &fp));
    let start = env.cars()[0];
    println!("start s {:.2}", w.track.project(start.position()).s_m);
    for o in env.obstacles() {
        let p = w.track.project(o.center);
        let d = o.center - last.position();
        let (s, c) = (last.yaw as f32).sin_cos();
        println!("  obstacle s {:.2} lat {:.2} yaw {:.2} rel ({:.2}, {:.2}) hit {}", p.s_m, p.lateral_m, o.axis.y.atan2(o.axis.x), c * d.x + s * d.y, -s * d.x + c * d.y, racesim::collision::bodies_overlap(o, &fp));
    }
    let n = r.states.len();
    for st in &r.states[n.saturating_sub(12)..] {
        let p = w.track.project(st.position());
        println!("  s {:.2} lat {:.2} yaw-tan {:.2} v {:.2} steer {:.3}", p.s_m, p.lateral_m, racesim::vehicle::wrap_angle(st.yaw - (p.tangent.y.atan2(p.tangent.x)) as f64), st.speed, st.steer);
    }
}
