//! Scenarios: obstacle placement, head-to-head starts, race results and car-car collisions.

mod common;

use std::sync::Arc;

use racesim::config::{VehicleParams, DT_S};
use racesim::drivers::{Driver, DriverKind, WaypointParams};
use racesim::env::{Env, EnvConfig, ObsSlot, RaceResult, Sensors, World};
use racesim::geometry::Obb;
use racesim::overlap::{bodies_overlap, hits_wall, Contact};
use racesim::rng::Rng;
use racesim::scenario::{centerline_car, place, ScenarioConfig, ScenarioKind, StartMode};
use racesim::spec::{EnvOptions, Sensor};
use racesim::track::{list_shipped, Track};
use racesim::vehicle::{CarState, Control};
use racesim::Vector;

fn shipped(name: &str) -> Arc<Track> {
    Arc::new(Track::shipped(name).unwrap())
}

/// Whether `p` lies inside `body` (f64, from the rectangle's own axes).
fn inside(body: &Obb, p: Vector) -> bool {
    let d = (
        p.x as f64 - body.center.x as f64,
        p.y as f64 - body.center.y as f64,
    );
    let (ax, ay) = (body.axis.x as f64, body.axis.y as f64);
    let along = d.0 * ax + d.1 * ay;
    let across = -d.0 * ay + d.1 * ax;
    along.abs() <= body.half_length as f64 && across.abs() <= body.half_width as f64
}

/// Longest free stretch of the cross-section at arc length `s_m` (from the right
/// width to the left width, sampled every 5 mm), meters.
fn widest_free_passage(track: &Track, s_m: f64, bodies: &[Obb]) -> f64 {
    const STEP_M: f64 = 0.005;
    let (c, heading) = track.pose_at(s_m);
    let normal = Vector::new(-heading.sin(), heading.cos());
    let (wr, wl) = track.widths_at(s_m);
    let samples = ((wr + wl) as f64 / STEP_M) as usize;
    let (mut best, mut run) = (0usize, 0usize);
    for k in 0..=samples {
        let lateral = -(wr as f64) + k as f64 * STEP_M;
        let p = c + normal * lateral as f32;
        if bodies.iter().any(|b| inside(b, p)) {
            run = 0;
        } else {
            run += 1;
            best = best.max(run);
        }
    }
    best.saturating_sub(1) as f64 * STEP_M
}

#[test]
fn obstacles_never_overlap_each_other_the_ego_or_walls_and_never_block() {
    let vehicle = VehicleParams::default();
    for name in list_shipped() {
        let track = shipped(name);
        for start in [StartMode::Grid, StartMode::Random] {
            let mut cfg = ScenarioConfig::preset(ScenarioKind::Obstacles);
            cfg.start = start;
            let mut rng = Rng::new(7, 0);
            for episode in 0..200 {
                let p = place(&track, &cfg, &vehicle, None, &mut rng).unwrap();
                assert_eq!(p.obstacles.len(), cfg.num_obstacles);
                let ego = p.cars[0].footprint(&vehicle);
                let ego_s = track.project(p.cars[0].position()).s_m;
                for (i, o) in p.obstacles.iter().enumerate() {
                    let ctx = format!("{name} {start:?} episode {episode} obstacle {i}");
                    assert!(!bodies_overlap(o, &ego), "{ctx} overlaps the ego");
                    assert!(!hits_wall(&track, o), "{ctx} touches a wall");
                    for (j, q) in p.obstacles.iter().enumerate().skip(i + 1) {
                        assert!(!bodies_overlap(o, q), "{ctx} overlaps obstacle {j}");
                    }
                    // Far enough along the track from the ego's start.
                    let s = track.project(o.center).s_m;
                    let len = track.length_m();
                    let d = (s - ego_s).rem_euclid(len);
                    let along = d.min(len - d);
                    assert!(
                        along >= cfg.obstacle_clearance_m as f64 - 0.05,
                        "{ctx} is {along:.2} m from the ego's start"
                    );
                    // A free passage of the required width exists at its cross-section,
                    // against every obstacle's footprint (2 cm sampling/curvature tolerance).
                    let free = widest_free_passage(&track, s, &p.obstacles);
                    assert!(
                        free >= cfg.obstacle_min_passage_m as f64 - 0.02,
                        "{ctx}: widest free passage {free:.3} m < {} m",
                        cfg.obstacle_min_passage_m
                    );
                }
            }
        }
    }
}

#[test]
fn the_cross_section_sampler_sees_a_blocking_obstacle() {
    // The independent checker itself: a car across the ring's middle leaves two halves.
    let track = shipped("head_to_head");
    let (c, heading) = track.pose_at(5.0);
    let across = Obb::new(c, heading + std::f32::consts::FRAC_PI_2, 2.0, 0.3);
    let free = widest_free_passage(&track, 5.0, &[across]);
    // 3.6 m wide, a 2 m body centered: 0.8 m either side.
    assert!((free - 0.8).abs() < 0.011, "free {free}");
    assert!((widest_free_passage(&track, 5.0, &[]) - 3.6).abs() < 0.011);
}

#[test]
fn impossible_obstacle_constraints_are_an_error_naming_them() {
    let track = shipped("training");
    let mut cfg = ScenarioConfig::preset(ScenarioKind::Obstacles);
    cfg.num_obstacles = 60; // 60 * 2.5 m spacing > 106 m of track
    let e = place(
        &track,
        &cfg,
        &VehicleParams::default(),
        None,
        &mut Rng::new(0, 0),
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("could not place obstacle") && e.contains("of 60"),
        "{e}"
    );
    cfg.obstacle_spacing_m = f32::NAN;
    let e = cfg.validate().unwrap_err().to_string();
    assert!(e.contains("obstacle_spacing_m") && e.contains("NaN"), "{e}");
}

#[test]
fn head_to_head_opponents_start_the_gap_ahead_along_the_centerline() {
    let vehicle = VehicleParams::default();
    for name in list_shipped() {
        let track = shipped(name);
        let len = track.length_m();
        for (start, gap_m, opponents) in [
            (StartMode::Grid, 3.0f32, 1usize),
            (StartMode::Random, 3.0, 1),
            (StartMode::Random, 4.5, 3),
        ] {
            let mut cfg = ScenarioConfig::preset(ScenarioKind::HeadToHead);
            cfg.start = start;
            cfg.opponent_gap_m = gap_m;
            cfg.opponents =
                vec![DriverKind::WaypointFollower(WaypointParams::default()); opponents];
            let mut rng = Rng::new(3, 1);
            for _ in 0..20 {
                let p = place(&track, &cfg, &vehicle, None, &mut rng).unwrap();
                assert_eq!(p.cars.len(), 1 + opponents);
                let s: Vec<f64> = p
                    .cars
                    .iter()
                    .map(|c| track.project(c.position()).s_m)
                    .collect();
                if start == StartMode::Grid {
                    assert!(
                        s[0].min(len - s[0]) < 1e-3,
                        "{name}: grid start at s = {}",
                        s[0]
                    );
                }
                for (k, sk) in s.iter().enumerate().skip(1) {
                    let ahead = (sk - s[0]).rem_euclid(len);
                    let want = k as f64 * gap_m as f64;
                    assert!(
                        (ahead - want).abs() < 2e-3,
                        "{name} {start:?}: car {k} is {ahead:.4} m ahead, want {want}"
                    );
                    // Every car stands on the centerline, heading along it.
                    let pr = track.project(p.cars[k].position());
                    assert!(pr.lateral_m.abs() < 1e-3);
                    let h = p.cars[k].heading();
                    assert!(h.dot(pr.tangent) > 0.999);
                }
            }
        }
    }
}

/// Signed angle from `b` to `a`, wrapped into (-pi, pi].
fn angle_diff(a: f64, b: f64) -> f64 {
    racesim::vehicle::wrap_angle(a - b)
}

#[test]
fn drawn_starts_fill_their_bands_and_keep_every_car_on_the_track() {
    let vehicle = VehicleParams::default();
    for name in list_shipped() {
        let track = shipped(name);
        let len = track.length_m();
        let mut cfg = ScenarioConfig::preset(ScenarioKind::HeadToHead);
        assert_eq!(
            cfg.start,
            StartMode::Drawn,
            "head_to_head races are drawn by default"
        );
        cfg.opponents = vec![DriverKind::WaypointFollower(WaypointParams::default()); 2];
        let d = cfg.draws.clone();
        let mut rng = Rng::new(11, 4);
        let (mut gaps, mut laterals, mut yaws, mut paces, mut starts) =
            (vec![], vec![], vec![], vec![], vec![]);
        let mut phases = [0usize; 4];
        for _ in 0..400 {
            let p = place(&track, &cfg, &vehicle, None, &mut rng).unwrap();
            let pr: Vec<_> = p.cars.iter().map(|c| track.project(c.position())).collect();
            starts.push(pr[0].s_m);
            for k in 0..p.cars.len() {
                if k > 0 {
                    gaps.push((pr[k].s_m - pr[k - 1].s_m).rem_euclid(len));
                }
                laterals.push(pr[k].lateral_m as f64);
                let body = p.cars[k].footprint(&vehicle);
                assert!(
                    !hits_wall(&track, &body),
                    "{name}: car {k} starts in a wall"
                );
            }
            paces.extend(p.pace.iter().map(|&x| x as f64));
            phases[p.decision_phase_steps as usize] += 1;
        }
        // The yaw offsets against the centerline's heading at the car's arc length, drawn
        // without lateral offsets (an offset car near a vertex of the centerline polyline
        // projects onto the next segment, whose heading differs by the vertex's angle).
        let mut straight = cfg.clone();
        straight.draws.lateral_jitter_m = 0.0;
        for _ in 0..400 {
            let p = place(&track, &straight, &vehicle, None, &mut rng).unwrap();
            for c in &p.cars {
                let heading = track.pose_at(track.project(c.position()).s_m).1 as f64;
                yaws.push(angle_diff(c.yaw, heading).to_degrees());
            }
        }
        let span = |v: &[f64]| {
            let lo = v.iter().cloned().fold(f64::INFINITY, f64::min);
            let hi = v.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            (lo, hi)
        };
        let g = cfg.opponent_gap_m as f64;
        let jitter = d.gap_jitter_m as f64;
        // Within the band (the arc length between projections agrees with the drawn gap to a
        // few mm where the lateral offsets bend it) and filling it.
        let (lo, hi) = span(&gaps);
        assert!(
            lo > g - jitter - 0.02 && hi < g + jitter + 0.02,
            "{name}: gaps {lo}..{hi}"
        );
        assert!(
            lo < g - 0.8 * jitter && hi > g + 0.8 * jitter,
            "{name}: gaps {lo}..{hi}"
        );
        let (lo, hi) = span(&laterals);
        let lj = d.lateral_jitter_m as f64;
        assert!(
            lo >= -lj - 1e-3 && hi <= lj + 1e-3,
            "{name}: laterals {lo}..{hi}"
        );
        assert!(
            lo < -0.8 * lj && hi > 0.8 * lj,
            "{name}: laterals {lo}..{hi}"
        );
        let (lo, hi) = span(&yaws);
        let yj = d.yaw_jitter_deg as f64;
        assert!(
            lo >= -yj - 0.01 && hi <= yj + 0.01,
            "{name}: yaw offsets {lo}..{hi} deg"
        );
        assert!(
            lo < -0.8 * yj && hi > 0.8 * yj,
            "{name}: yaw offsets {lo}..{hi} deg"
        );
        let (lo, hi) = span(&paces);
        let pj = d.pace_jitter as f64;
        assert!(
            lo >= 1.0 - pj - 1e-6 && hi <= 1.0 + pj + 1e-6,
            "{name}: paces {lo}..{hi}"
        );
        assert!(
            lo < 1.0 - 0.8 * pj && hi > 1.0 + 0.8 * pj,
            "{name}: paces {lo}..{hi}"
        );
        assert!(phases.iter().all(|&n| n > 60), "{name}: phases {phases:?}");
        // The start is uniform over the lap: every tenth of it is visited.
        let mut tenths = [0usize; 10];
        for s in &starts {
            tenths[((s / len * 10.0) as usize).min(9)] += 1;
        }
        assert!(
            tenths.iter().all(|&n| n > 15),
            "{name}: starts per tenth {tenths:?}"
        );
    }
}

#[test]
fn a_drawn_race_depends_on_its_seed_and_index_alone() {
    let world = World::new(
        shipped("head_to_head"),
        EnvConfig::from_options(&EnvOptions {
            scenario: ScenarioKind::HeadToHead,
            sensors: vec![Sensor::State],
            ..Default::default()
        })
        .unwrap(),
    )
    .unwrap();
    let first = |seed, index| {
        let env = Env::new(&world, seed, index).unwrap();
        (
            env.cars().to_vec(),
            env.opponent_speeds_mps(),
            env.decision_phase_steps(),
        )
    };
    let a = first(5, 3);
    assert_eq!(a, first(5, 3));
    // A used environment reseeded to (5, 3) draws the same race again.
    let mut env = Env::new(&world, 9, 0).unwrap();
    for _ in 0..3 {
        env.reset(&world, None).unwrap();
    }
    env.reseed(5, 3);
    env.reset(&world, None).unwrap();
    assert_eq!(
        (
            env.cars().to_vec(),
            env.opponent_speeds_mps(),
            env.decision_phase_steps()
        ),
        a
    );
    // Another index or seed: another race (negative control).
    assert_ne!(first(5, 4).0, a.0);
    assert_ne!(first(6, 3).0, a.0);
    // 30 races of one seed: 30 different starts, paces spread around the preset's 3.4 m/s.
    let races: Vec<_> = (0..30).map(|i| first(0, i)).collect();
    let mut s: Vec<f64> = races
        .iter()
        .map(|r| world.track.project(r.0[0].position()).s_m)
        .collect();
    s.sort_by(f64::total_cmp);
    s.dedup_by(|a, b| (*a - *b).abs() < 0.01);
    assert_eq!(s.len(), 30);
    for r in &races {
        assert!((r.1[0] - 3.4).abs() <= 3.4 * 0.05 + 1e-6, "pace {:?}", r.1);
    }
}

#[test]
fn the_opponent_first_decides_at_its_drawn_phase_and_cruises_at_its_drawn_pace() {
    for speed in [None, Some(4.0f32)] {
        let cfg = EnvConfig::from_options(&EnvOptions {
            scenario: ScenarioKind::HeadToHead,
            sensors: vec![Sensor::State],
            opponent_speed_mps: speed,
            action_repeat: 1,
            ..Default::default()
        })
        .unwrap();
        let world = World::new(shipped("head_to_head"), cfg).unwrap();
        let mut seen = [false; 4];
        for index in 0..40 {
            let mut env = Env::new(&world, 1, index).unwrap();
            let phase = env.decision_phase_steps();
            seen[phase as usize] = true;
            let cruise = env.opponent_speeds_mps()[0];
            let base = speed.unwrap_or(3.4);
            assert!(
                (cruise / base - 1.0).abs() <= 0.05 + 1e-6,
                "{cruise} vs {base}"
            );
            let start = env.cars()[1];
            // Before its first decision the opponent holds the zero command and stays put;
            // the step of that decision moves it.
            for step in 0..=phase {
                assert_eq!(env.cars()[1].speed, 0.0, "index {index} step {step}");
                env.step(&world, Control::default()).unwrap();
            }
            assert!(env.cars()[1].speed > 0.0, "index {index}: phase {phase}");
            assert_ne!(env.cars()[1], start);
            // It settles at its drawn cruise speed, not at the driver's preset (on the
            // kinematic car the waypoint follower does not brake for corners).
            let mut top = 0.0f64;
            for _ in 0..400 {
                env.step(&world, Control::default()).unwrap();
                top = top.max(env.cars()[1].speed);
            }
            assert!(
                (top - cruise as f64).abs() < 0.02,
                "index {index}: opponent reached {top} m/s, its pace is {cruise}"
            );
        }
        assert!(seen.iter().all(|&s| s), "phases seen {seen:?}");
    }
}

/// A head-to-head world on `track` with one opponent driven by `opponent`.
fn duel(track: &str, opponent: WaypointParams) -> World {
    let mut sc = ScenarioConfig::preset(ScenarioKind::HeadToHead);
    sc.start = StartMode::Grid; // the fixed race: its gap is exactly opponent_gap_m
    sc.opponents = vec![DriverKind::WaypointFollower(opponent)];
    let cfg = EnvConfig {
        scenario: sc,
        sensors: Sensors {
            lidar: false,
            camera: false,
            occupancy: false,
        },
        max_episode_steps: 6000,
        ..Default::default()
    };
    World::new(shipped(track), cfg).unwrap()
}

/// Races the ego (a waypoint follower with `ego`, started `opponent_gap_m` ahead of the
/// opponent when `ego_ahead`) against the world's opponent until 2 s after the race is
/// decided; returns the result, the physics step it was decided and the ego's laps.
fn race(world: &World, ego: WaypointParams, ego_ahead: bool) -> (RaceResult, u32, u32) {
    let mut env = Env::new(world, 0, 0).unwrap();
    if ego_ahead {
        let gap = world.cfg.scenario.opponent_gap_m as f64;
        let poses = [
            centerline_car(&world.track, gap),
            centerline_car(&world.track, 0.0),
        ];
        env.reset(world, Some(&poses)).unwrap();
    }
    let mut driver = Driver::new(DriverKind::WaypointFollower(ego));
    let cfg = &world.cfg;
    let mut decided = None;
    for step in 1..=cfg.max_episode_steps {
        let control = env.decide(world, 0, &mut driver, DT_S as f32);
        let out = env.step(world, control).expect("finite state");
        assert!(
            !out.terminated,
            "no collision in a clean race (step {step}, cars {:?})",
            env.cars()
        );
        let info = env.info(world);
        if decided.is_none() && info.race != RaceResult::Undecided {
            decided = Some((info.race, step));
            // The finish line is the ego's start: the winner has just driven its race
            // distance (a lap minus its head start), the loser has not.
            let len = world.track.length_m();
            let gap = cfg.scenario.opponent_gap_m as f64;
            let (ego_need, opp_need) = if ego_ahead {
                (len, len + gap)
            } else {
                (len, len - gap)
            };
            let driven: Vec<f64> = env.progress().iter().map(|p| p.driven_m()).collect();
            let step_m = 0.06; // at most one physics step of driving past the line
            if info.race == RaceResult::Won {
                assert!(
                    driven[0] >= ego_need && driven[0] < ego_need + step_m,
                    "{driven:?}"
                );
                assert!(driven[1] < opp_need, "{driven:?}");
            } else {
                let starts: Vec<f64> = env.progress().iter().map(|p| p.start_s_m()).collect();
                assert!(
                    driven[1] >= opp_need && driven[1] < opp_need + step_m,
                    "{driven:?} need {opp_need} starts {starts:?} len {len}"
                );
                assert!(driven[0] < ego_need, "{driven:?}");
            }
        }
        if let Some((r, at)) = decided {
            assert_eq!(info.race, r, "the result never changes once decided");
            if step > at + 200 {
                break;
            }
        }
        if out.truncated {
            break;
        }
    }
    let (r, step) = decided.expect("someone finished a lap");
    (r, step, env.info(world).laps)
}

#[test]
fn a_faster_ego_wins_and_a_slower_one_loses() {
    let slow = WaypointParams {
        speed_mps: 2.0,
        ..Default::default()
    };
    let fast = WaypointParams::default();
    let len = shipped("head_to_head").length_m();
    // The ego starts 3 m ahead (poses) and is faster: it finishes first, at about
    // len / speed seconds (the cruise speed plus the standing start).
    let world = duel("head_to_head", slow.clone());
    let (result, step, laps) = race(&world, fast.clone(), true);
    assert_eq!(result, RaceResult::Won);
    assert!(laps >= 1);
    let t = step as f64 * DT_S;
    let ideal = len / fast.speed_mps as f64;
    assert!(
        t > ideal && t < ideal + 1.5,
        "won after {t:.2} s, ideal {ideal:.2} s"
    );

    // The preset start (opponent 3 m ahead) against a slower ego: lost.
    let world = duel("head_to_head", fast);
    let (result, _, _) = race(&world, slow, false);
    assert_eq!(result, RaceResult::Lost);
}

#[test]
fn without_opponents_the_race_stays_undecided() {
    let mut sc = ScenarioConfig::preset(ScenarioKind::Single);
    sc.start = StartMode::Grid;
    let cfg = EnvConfig {
        scenario: sc,
        sensors: Sensors {
            lidar: false,
            camera: false,
            occupancy: false,
        },
        max_episode_steps: 4000,
        ..Default::default()
    };
    let world = World::new(shipped("head_to_head"), cfg).unwrap();
    let mut env = Env::new(&world, 0, 0).unwrap();
    let mut driver = Driver::new(DriverKind::WaypointFollower(Default::default()));
    loop {
        let control = env.decide(&world, 0, &mut driver, DT_S as f32);
        if env.step(&world, control).expect("finite state").truncated {
            break;
        }
    }
    let info = env.info(&world);
    assert!(info.laps >= 1);
    assert_eq!(info.race, RaceResult::Undecided);
}

/// A `head_to_head` duel reset with the ego at the start line and an opponent that creeps
/// (motor at its floor) `gap_m` ahead along the centerline: the world, the env, the poses.
fn creeping_opponent_ahead(gap_m: f64) -> (World, Env, [CarState; 2]) {
    let creep = WaypointParams {
        speed_mps: 0.0,
        ..Default::default()
    };
    let world = duel("head_to_head", creep);
    let poses = [
        centerline_car(&world.track, 0.0),
        centerline_car(&world.track, gap_m),
    ];
    let mut env = Env::new(&world, 0, 0).unwrap();
    env.reset(&world, Some(&poses)).unwrap();
    (world, env, poses)
}

#[test]
fn an_ego_that_rear_ends_the_opponent_collides_and_terminates() {
    // The opponent creeps (motor at its floor) 1.0 m ahead on the start straight; the
    // bumpers are 1.0 - 0.58 = 0.42 m apart.
    let (world, mut env, poses) = creeping_opponent_ahead(1.0);
    let track = &world.track;
    let vehicle = &world.cfg.vehicle;
    let bumper_gap = 1.0 - vehicle.length_m as f64;
    let full = Control {
        motor: 1.0,
        steer: 0.0,
    };
    let (x0, y0) = (env.cars()[0].x, env.cars()[0].y);
    let mut terminated_at = None;
    for step in 1..=200 {
        let out = env.step(&world, full).expect("finite state");
        if out.terminated {
            terminated_at = Some((step, out.reward));
            break;
        }
    }
    let (step, reward) = terminated_at.expect("the ego hits the opponent");
    let info = env.info(&world);
    assert!(info.collision);
    // It touched the car and nothing else (the footprints say so independently).
    let only_car = Contact {
        wall: false,
        car: true,
        obstacle: false,
    };
    assert_eq!(info.contact, only_car);
    assert!(!hits_wall(track, &env.cars()[0].footprint(vehicle)));
    // The collision penalty (-1) outweighs the last step's few centimeters of progress.
    assert!(reward < -0.5, "reward {reward}");
    // It stopped where the bumpers met: the ego drove the gap plus what the opponent crept.
    let ego = env.cars()[0];
    let driven = ((ego.x - x0).powi(2) + (ego.y - y0).powi(2)).sqrt();
    let crept = (track.project(env.cars()[1].position()).s_m - 1.0).max(0.0);
    assert!(
        driven >= bumper_gap + crept - 1e-3 && driven <= bumper_gap + crept + 0.06,
        "drove {driven:.3} m, gap {bumper_gap:.3} + crept {crept:.3}, step {step}"
    );
    assert!(bodies_overlap(
        &ego.footprint(vehicle),
        &env.cars()[1].footprint(vehicle)
    ));

    // The control: an ego that stays put never collides.
    env.reset(&world, Some(&poses)).unwrap();
    let stay = Control {
        motor: 0.0,
        steer: 0.0,
    };
    for _ in 0..200 {
        assert!(!env.step(&world, stay).expect("finite state").terminated);
    }
}

#[test]
fn an_ego_that_steers_into_the_wall_reports_the_wall_alone() {
    let (world, mut env, _) = creeping_opponent_ahead(20.0);
    let track = &world.track;
    let vehicle = &world.cfg.vehicle;
    // A 30% left turn: a circle of ~5 m diameter, wider than the 3.6 m track (full lock would
    // circle within it).
    let turn = Control {
        motor: 1.0,
        steer: 0.3,
    };
    let mut ended = false;
    for _ in 0..200 {
        let out = env.step(&world, turn).expect("finite state");
        let info = env.info(&world);
        assert_eq!(info.collision, info.contact.any());
        if out.terminated {
            ended = true;
            break;
        }
    }
    assert!(ended, "the turn leaves the 3.6 m wide track");
    let info = env.info(&world);
    let only_wall = Contact {
        wall: true,
        car: false,
        obstacle: false,
    };
    assert_eq!(info.contact, only_wall);
    let ego = env.cars()[0].footprint(vehicle);
    assert!(hits_wall(track, &ego));
    assert!(!bodies_overlap(&ego, &env.cars()[1].footprint(vehicle)));
}

/// A head-to-head world on the ring with camera `colors`, its environment at the start of an
/// episode, and the ego's camera frame there.
fn duel_frames(colors: Vec<(String, [u8; 3])>) -> (World, Env, Vec<u8>) {
    let cfg = EnvConfig::from_options(&EnvOptions {
        scenario: ScenarioKind::HeadToHead,
        sensors: vec![Sensor::Camera],
        colors,
        ..Default::default()
    })
    .unwrap();
    let world = World::new(Arc::new(common::ring(10.0, 1.5, 720)), cfg).unwrap();
    let mut env = Env::new(&world, 0, 0).unwrap();
    let mut frame = vec![0u8; world.camera_len()];
    env.observe(
        &world,
        ObsSlot {
            lidar: &mut [],
            camera: &mut frame,
            occupancy: &mut [],
            state: &mut [],
        },
    );
    (world, env, frame)
}

/// What the world's camera shows from the ego's pose with only `bodies` on the track.
fn painted(world: &World, env: &Env, bodies: &[(Obb, [u8; 3])]) -> Vec<u8> {
    let ego = env.cars()[0];
    let mut img = vec![0u8; world.camera_len()];
    let cam = world.camera.as_ref().unwrap();
    cam.render(ego.position(), ego.yaw as f32, bodies, &mut img);
    img
}

#[test]
fn the_head_to_head_opponent_looks_like_a_training_obstacle() {
    // Grid start: the opponent 3 m ahead along the ring, in the middle of the camera's view.
    let (world, env, frame) = duel_frames(vec![]);
    let opponent = env.cars()[1].footprint(&world.cfg.vehicle);
    let obstacle_rgb = world.cfg.camera.obstacle_rgb;
    assert_eq!(obstacle_rgb, [220, 30, 30], "the obstacles' red");
    // The frame is the one of a static obstacle standing where the opponent is.
    assert_eq!(frame, painted(&world, &env, &[(opponent, obstacle_rgb)]));
    assert_ne!(frame, painted(&world, &env, &[]), "the opponent is in view");

    // Painted in another color on request, it shows in that color.
    let blue = [30, 70, 230];
    let (world, env, frame) = duel_frames(vec![("opponent_rgb".into(), blue)]);
    assert_eq!(frame, painted(&world, &env, &[(opponent, blue)]));
    assert_ne!(frame, painted(&world, &env, &[(opponent, obstacle_rgb)]));
}
