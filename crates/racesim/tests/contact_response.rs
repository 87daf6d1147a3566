//! `collision = contact`: rapier2d resolves car-wall and car-car contacts. Checked against the
//! geometry of a ring track (walls at known radii) and the exact SAT footprint tests.
mod common;

use std::f64::consts::FRAC_PI_2;
use std::sync::Arc;

use racesim::batch::{AutoReset, Batch, ObsBuffers, StepBuffers};
use racesim::contact_response::tolerant_footprint;
use racesim::env::{CollisionMode, Env, EnvConfig, EnvInfo, Sensors, World, STATE_DIM};
use racesim::geometry::Obb;
use racesim::overlap::car_contacts;
use racesim::scenario::{ScenarioConfig, ScenarioKind};
use racesim::vehicle::{CarState, Control};

const R_CENTER: f64 = 10.0;
const HALF_WIDTH: f32 = 1.5;

fn world(scenario: ScenarioKind) -> World {
    let track = Arc::new(common::ring(R_CENTER as f32, HALF_WIDTH, 720));
    let cfg = EnvConfig {
        scenario: ScenarioConfig::preset(scenario),
        collision: CollisionMode::Contact,
        action_repeat: 1,
        sensors: Sensors {
            lidar: false,
            camera: false,
            occupancy: false,
        },
        ..Default::default()
    };
    World::new(track, cfg).expect("world")
}

/// A car on the ring at polar angle `theta`, radius `r`, heading `tangent + turn` (rad).
fn car_on_ring(r: f64, theta: f64, turn: f64, speed: f64) -> CarState {
    CarState {
        x: r * theta.cos(),
        y: r * theta.sin(),
        yaw: theta + FRAC_PI_2 + turn,
        speed,
        steer: 0.0,
        ..Default::default()
    }
}

/// Footprints shrunk by the 1 mm penetration tolerance of contact mode.
fn footprints(w: &World, env: &Env) -> Vec<Obb> {
    env.cars()
        .iter()
        .map(|c| tolerant_footprint(c, &w.cfg.vehicle))
        .collect()
}

fn overlaps_anything(w: &World, env: &Env, i: usize) -> bool {
    car_contacts(&w.track, &footprints(w, env), i, env.obstacles()).any()
}

/// Farthest footprint corner from the ring's center, meters.
fn outer_reach(w: &World, env: &Env) -> f64 {
    let fp = env.cars()[0].footprint(&w.cfg.vehicle);
    fp.corners()
        .iter()
        .map(|c| (c.x as f64).hypot(c.y as f64))
        .fold(0.0, f64::max)
}

#[test]
fn head_on_into_the_wall_stops_the_car_at_the_wall() {
    let w = world(ScenarioKind::Single);
    let mut env = Env::new(&w, 0, 0).unwrap();
    // Heading straight out at the outer wall (radius 11.5 m), 1.4 m from the front bumper.
    env.reset(&w, Some(&[car_on_ring(R_CENTER, 0.3, -FRAC_PI_2, 3.0)]))
        .unwrap();
    let full = Control {
        motor: 1.0,
        steer: 0.0,
    };
    let mut first_contact = None;
    for t in 0..300 {
        let out = env.step(&w, full).expect("finite state");
        assert!(!out.terminated, "contact mode never ends the episode");
        assert!(
            !overlaps_anything(&w, &env, 0),
            "step {t}: the car is over 1 mm inside the wall"
        );
        let info = env.info(&w);
        if info.collision && first_contact.is_none() {
            first_contact = Some(t);
            assert!(
                out.reward < 0.0,
                "the collision penalty applies: {}",
                out.reward
            );
        }
    }
    let t0 = first_contact.expect("the car reaches the wall");
    assert!(
        t0 < 100,
        "1.4 m at 3+ m/s takes under 1 s, contact at step {t0}"
    );
    let car = env.cars()[0];
    assert!(
        car.speed < 0.2,
        "pressed against the wall it cannot move: {}",
        car.speed
    );
    // It rests against the wall: its outer corners are within 5 cm of radius 11.5 m.
    let reach = outer_reach(&w, &env);
    let wall = R_CENTER + HALF_WIDTH as f64;
    assert!(
        reach <= wall + 1e-3 && reach > wall - 0.05,
        "outer corner at {reach}"
    );
}

#[test]
fn a_glancing_hit_slides_along_the_wall_and_keeps_speed() {
    let w = world(ScenarioKind::Single);
    let mut env = Env::new(&w, 0, 0).unwrap();
    // 10 degrees off the tangent towards the outer wall (radius 11.5 m), steering along a
    // 13 m circle: it touches the wall at a shallow angle and keeps pressing against it.
    env.reset(&w, Some(&[car_on_ring(R_CENTER + 0.6, 0.0, -0.175, 3.0)]))
        .unwrap();
    let steer_rad = (w.cfg.vehicle.wheelbase_m as f64 / 13.0).atan();
    let cruise = Control {
        motor: 0.6,
        steer: (steer_rad / w.cfg.vehicle.max_steer_rad as f64) as f32,
    };
    let mut contacts = 0;
    let mut theta_prev = 0.0;
    for t in 0..200 {
        env.step(&w, cruise).expect("finite state");
        assert!(!overlaps_anything(&w, &env, 0), "step {t}: inside the wall");
        let c = env.cars()[0];
        let theta = c.y.atan2(c.x);
        assert!(
            theta >= theta_prev - 1e-6,
            "step {t}: it keeps going along the track"
        );
        theta_prev = theta;
        contacts += env.info(&w).collision as usize;
    }
    assert!(contacts > 0, "it hits the wall");
    let c = env.cars()[0];
    assert!(
        c.speed > 1.0,
        "a glancing hit slows the car, it does not stop it: {}",
        c.speed
    );
    assert!(
        c.speed < 3.0 + 1e-9,
        "contact never adds speed: {}",
        c.speed
    );
    // 200 steps at up to 3 m/s along a ~11 m radius: it has travelled well along the wall.
    assert!(theta_prev > 0.2, "angle travelled {theta_prev}");
}

#[test]
fn a_car_rear_ending_another_slows_down_and_never_overlaps_it() {
    let w = world(ScenarioKind::HeadToHead);
    let mut env = Env::new(&w, 0, 0).unwrap();
    // The opponent 0.8 m ahead (0.22 m between the bumpers) and standing; the ego at 5 m/s.
    let theta_gap = 0.8 / R_CENTER;
    let ego = car_on_ring(R_CENTER, 0.0, 0.0, 5.0);
    let opp = car_on_ring(R_CENTER, theta_gap, 0.0, 0.0);
    env.reset(&w, Some(&[ego, opp])).unwrap();
    let full = Control {
        motor: 1.0,
        steer: 0.0,
    };
    let mut hit_at = None;
    let mut speed_before = 0.0;
    for t in 0..100 {
        speed_before = if hit_at.is_none() {
            env.cars()[0].speed
        } else {
            speed_before
        };
        let out = env.step(&w, full).expect("finite state");
        assert!(!out.terminated);
        let fps = footprints(&w, &env);
        assert!(
            !fps[0].intersects_obb(&fps[1]),
            "step {t}: the cars overlap"
        );
        if env.info(&w).collision && hit_at.is_none() {
            hit_at = Some(t);
            assert!(
                env.cars()[0].speed < speed_before - 0.5,
                "the impact costs the ego speed: {} -> {}",
                speed_before,
                env.cars()[0].speed
            );
        }
    }
    assert!(hit_at.expect("the ego catches the standing car") < 20);
    // The opponent was pushed or drove on: it is still ahead of the ego along the ring.
    let angle = |c: &CarState| c.y.atan2(c.x);
    assert!(angle(&env.cars()[1]) > angle(&env.cars()[0]));
}

fn contact_rollout(threads: usize) -> (Vec<f32>, Vec<f32>) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let track = Arc::new(common::ring(10.0, 1.5, 720));
        let cfg = EnvConfig {
            scenario: ScenarioConfig::preset(ScenarioKind::Obstacles),
            collision: CollisionMode::Contact,
            action_repeat: 4,
            sensors: Sensors {
                lidar: false,
                camera: false,
                occupancy: false,
            },
            ..Default::default()
        };
        let n = 13;
        let mut b = Batch::new(track, cfg, n, 7, AutoReset::NextStep).unwrap();
        let mut state = vec![0.0; n * STATE_DIM];
        let (mut r, mut te, mut tr) = (vec![0.0; n], vec![false; n], vec![false; n]);
        let mut info = vec![EnvInfo::default(); n];
        let mut rewards = Vec::new();
        for t in 0..300 {
            let actions: Vec<f32> = (0..n)
                .flat_map(|i| [1.0, ((i * 31 + t * 7) as f32 * 0.1).sin()])
                .collect();
            b.step(
                &actions,
                StepBuffers {
                    obs: ObsBuffers {
                        state: Some(&mut state),
                        ..Default::default()
                    },
                    reward: &mut r,
                    terminated: &mut te,
                    truncated: &mut tr,
                    info: &mut info,
                    final_obs: ObsBuffers::default(),
                    final_info: None,
                },
            )
            .unwrap();
            rewards.extend_from_slice(&r);
        }
        (state, rewards)
    })
}

#[test]
fn contact_mode_is_bit_identical_across_thread_counts() {
    let one = contact_rollout(1);
    let two = contact_rollout(2);
    assert!(
        one.1.iter().any(|&r| r < 0.0),
        "the wiggling cars do hit things"
    );
    assert_eq!(
        one.0.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
        two.0.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
    );
    assert_eq!(
        one.1.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
        two.1.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
    );
}
