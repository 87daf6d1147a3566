//! The environment's contract: names parse and round-trip, unknown names list the allowed
//! ones, options build the configuration the presets describe, the action map and the state
//! bounds.

mod common;

use racesim::batch::AutoReset;
use racesim::config::{CameraConfig, LidarConfig, RewardConfig, VehicleParams};
use racesim::drivers::DriverKind;
use racesim::env::{CollisionMode, EnvConfig, STATE_FIELDS};
use racesim::scenario::{ScenarioKind, StartMode};
use racesim::spec::{state_bounds, EnvOptions, Sensor};
use racesim::SimError;

/// Every name of `names` parses into a `T` whose own name is that name.
fn round_trips<T: std::str::FromStr<Err = SimError>>(names: &[&str], name_of: impl Fn(&T) -> &str) {
    for n in names {
        let v: T = n.parse().unwrap_or_else(|e| panic!("{n}: {e}"));
        assert_eq!(name_of(&v), *n);
    }
}

#[test]
fn every_name_type_parses_its_names_back() {
    round_trips::<ScenarioKind>(ScenarioKind::NAMES, |k| k.name());
    round_trips::<StartMode>(StartMode::NAMES, |k| k.name());
    round_trips::<Sensor>(Sensor::NAMES, |k| k.name());
    round_trips::<CollisionMode>(CollisionMode::NAMES, |k| k.name());
    round_trips::<DriverKind>(DriverKind::NAMES, |k| k.name());
    round_trips::<AutoReset>(AutoReset::NAMES, |k| k.name());
    // The spellings the names have always accepted.
    assert_eq!(
        "head-to-head".parse::<ScenarioKind>().unwrap(),
        ScenarioKind::HeadToHead
    );
    assert_eq!(
        "ftg".parse::<DriverKind>().unwrap().name(),
        "follow-the-gap"
    );
    assert_eq!(
        "pure_pursuit".parse::<DriverKind>().unwrap().name(),
        "pure-pursuit"
    );
}

#[test]
fn an_unknown_name_is_one_error_listing_the_allowed_ones() {
    let cases: [(String, &str); 6] = [
        (
            "drag_race".parse::<ScenarioKind>().unwrap_err().to_string(),
            r#"unknown scenario "drag_race"; allowed: single, obstacles, head_to_head"#,
        ),
        (
            "radar".parse::<Sensor>().unwrap_err().to_string(),
            r#"unknown sensor "radar"; allowed: lidar, camera, occupancy, state"#,
        ),
        (
            "autopilot".parse::<DriverKind>().unwrap_err().to_string(),
            r#"unknown driver "autopilot"; allowed: waypoint-follower, pure-pursuit, follow-the-gap"#,
        ),
        (
            "pole".parse::<StartMode>().unwrap_err().to_string(),
            r#"unknown start "pole"; allowed: grid, random, drawn"#,
        ),
        (
            "bounce".parse::<CollisionMode>().unwrap_err().to_string(),
            r#"unknown collision mode "bounce"; allowed: terminate, contact"#,
        ),
        (
            RewardConfig::default()
                .set("speed_bonus", 1.0)
                .unwrap_err()
                .to_string(),
            r#"unknown reward term "speed_bonus"; allowed: progress_scale, collision_penalty, steer_change_penalty"#,
        ),
    ];
    for (got, want) in cases {
        assert_eq!(got, want);
    }
}

#[test]
fn presets_give_the_papers_single_and_multi_agent_rewards() {
    let single = EnvConfig::preset(ScenarioKind::Single).reward;
    assert_eq!(
        (
            single.progress_scale,
            single.collision_penalty,
            single.steer_change_penalty
        ),
        (100.0, -1.0, 0.0)
    );
    // The multi-agent study trains on obstacles and races head-to-head: one reward for both.
    for kind in [ScenarioKind::Obstacles, ScenarioKind::HeadToHead] {
        let r = EnvConfig::preset(kind).reward;
        assert_eq!(
            (
                r.progress_scale,
                r.collision_penalty,
                r.steer_change_penalty
            ),
            (100.0, -1.0, 0.1),
            "{kind:?}"
        );
    }
    // The default options build the single preset; the scenario's options build its preset.
    assert_eq!(
        EnvConfig::from_options(&EnvOptions::default()).unwrap(),
        EnvConfig::preset(ScenarioKind::Single)
    );
    let h2h = EnvConfig::from_options(&EnvOptions {
        scenario: ScenarioKind::HeadToHead,
        ..Default::default()
    })
    .unwrap();
    assert_eq!(h2h, EnvConfig::preset(ScenarioKind::HeadToHead));
    assert_eq!(h2h.scenario.num_obstacles, 0);
    assert_eq!(h2h.scenario.opponents.len(), 1);
    assert_eq!(h2h.scenario.start, StartMode::Drawn); // each race drawn (issue 22)
}

#[test]
fn options_override_the_preset_and_bad_values_name_themselves() {
    let o = EnvOptions {
        scenario: ScenarioKind::Obstacles,
        sensors: vec![Sensor::Camera, Sensor::State],
        action_repeat: 4,
        num_obstacles: Some(2),
        start: Some(StartMode::Grid),
        reward: vec![
            ("steer_change_penalty".into(), 0.25),
            ("collision_penalty".into(), -3.0),
        ],
        lidar: vec![("num_rays".into(), 61.0), ("fov_deg".into(), 180.0)],
        colors: vec![("obstacle_rgb".into(), [1, 2, 3])],
        ..Default::default()
    };
    let cfg = EnvConfig::from_options(&o).unwrap();
    assert!(cfg.sensors.camera && !cfg.sensors.lidar && !cfg.sensors.occupancy);
    assert_eq!(cfg.action_repeat, 4);
    assert_eq!(cfg.scenario.num_obstacles, 2);
    assert_eq!(cfg.scenario.start, StartMode::Grid);
    assert_eq!(cfg.reward.steer_change_penalty, 0.25);
    assert_eq!(cfg.reward.collision_penalty, -3.0);
    assert_eq!(
        cfg.reward.progress_scale, 100.0,
        "not overridden: the preset's"
    );
    assert_eq!(cfg.lidar.num_rays, 61);
    assert_eq!(cfg.lidar.fov_rad, 180.0f32.to_radians());
    assert_eq!(cfg.camera.obstacle_rgb, [1, 2, 3]);
    assert_eq!(
        cfg.camera.opponent_rgb,
        [1, 2, 3],
        "opponents follow the obstacles' color"
    );
    // Built back from its own options, the configuration is the same.
    assert_eq!(EnvConfig::from_options(&cfg.options()).unwrap(), cfg);

    let err = |o: EnvOptions| EnvConfig::from_options(&o).unwrap_err().to_string();
    assert_eq!(
        err(EnvOptions {
            sensors: vec![],
            ..Default::default()
        }),
        "invalid config: sensors must name at least one of lidar, camera, occupancy, state"
    );
    assert_eq!(
        err(EnvOptions {
            reward: vec![("progress_scale".into(), f64::NAN)],
            ..Default::default()
        }),
        "invalid config: reward progress_scale must be in [0, 1000000], got NaN"
    );
    assert_eq!(
        err(EnvOptions {
            lidar: vec![("num_rays".into(), 10.5)],
            ..Default::default()
        }),
        "invalid config: lidar num_rays must be a whole number in 1..=65536, got 10.5"
    );
    assert_eq!(
        err(EnvOptions {
            lidar: vec![("beams".into(), 10.0)],
            ..Default::default()
        }),
        r#"unknown lidar option "beams"; allowed: num_rays, fov_deg, max_range_m, noise_std_m"#
    );
    assert_eq!(
        err(EnvOptions {
            colors: vec![("sky_rgb".into(), [0, 0, 0])],
            ..Default::default()
        }),
        r#"unknown color "sky_rgb"; allowed: obstacle_rgb, opponent_rgb"#
    );
    assert_eq!(
        err(EnvOptions {
            action_repeat: 0,
            ..Default::default()
        }),
        "invalid config: action_repeat must be in 1..=1000, got 0"
    );
}

#[test]
fn the_opponent_wears_the_obstacles_color_unless_told_otherwise() {
    let cam = CameraConfig::default();
    assert_eq!(cam.opponent_rgb, cam.obstacle_rgb);
    let blue = [30, 70, 230];
    let cfg = EnvConfig::from_options(&EnvOptions {
        scenario: ScenarioKind::HeadToHead,
        colors: vec![("opponent_rgb".into(), blue)],
        ..Default::default()
    })
    .unwrap();
    assert_eq!(cfg.camera.opponent_rgb, blue);
    assert_eq!(cfg.camera.obstacle_rgb, cam.obstacle_rgb);
}

#[test]
fn the_action_map_sends_the_unit_box_corners_onto_the_action_box() {
    let b = VehicleParams::default().action_box();
    assert_eq!(b.low, [0.005, -1.0]);
    assert_eq!(b.high, [1.0, 1.0]);
    assert_eq!(b.from_unit([-1.0, -1.0]), b.low);
    assert_eq!(b.from_unit([1.0, 1.0]), b.high);
    // The motor range's midpoint; steering (a symmetric axis) unchanged, bit for bit.
    assert_eq!(b.from_unit([0.0, 0.3]), [0.5025, 0.3]);
    // Out of the unit box: clamped onto its edge first.
    assert_eq!(b.from_unit([7.0, -7.0]), [1.0, -1.0]);
    assert!(
        b.from_unit([f32::NAN, 0.0])[0].is_nan(),
        "NaN passes through to the check"
    );
    // The inverse, from the action box back.
    assert_eq!(b.to_unit(b.low), [-1.0, -1.0]);
    assert_eq!(b.to_unit(b.high), [1.0, 1.0]);
    let mid = b.to_unit([0.5025, -0.3]);
    assert!(mid[0].abs() < 1e-7 && mid[1] == -0.3, "{mid:?}");
    for k in 0..=20 {
        let u = -1.0 + 0.1 * k as f32;
        let back = b.to_unit(b.from_unit([u, u]));
        assert!((back[0] - u).abs() < 1e-6 && back[1] == u, "{u}: {back:?}");
    }
}

#[test]
fn state_bounds_follow_the_vehicle_and_the_walls() {
    let track = common::ring(10.0, 1.5, 360);
    let cfg = EnvConfig::default();
    let b = state_bounds(&cfg, &track);
    assert_eq!(b.len(), STATE_FIELDS.len());
    let at = |name: &str| b[STATE_FIELDS.iter().position(|f| *f == name).unwrap()];
    // The outer wall has radius 11.5 m; positions get 50 m around it.
    let (lo, hi) = at("x_m");
    assert!(
        (lo + 61.5).abs() < 1e-5 && (hi - 61.5).abs() < 1e-5,
        "{lo} {hi}"
    );
    let v = VehicleParams::default();
    assert_eq!(at("speed_mps"), (0.0, 5.0));
    let steer = v.max_steer_rad as f64;
    assert_eq!(at("steer_rad"), (-steer, steer));
    // 5 m/s on the tightest circle, L / tan(24 deg) = 0.741 m: 6.745 rad/s.
    let yaw_rate = 5.0 * 24.0f64.to_radians().tan() / 0.33;
    let (lo, hi) = at("yaw_rate_radps");
    assert!(
        (hi - yaw_rate).abs() < 1e-5 && lo == -hi,
        "{hi} vs {yaw_rate}"
    );
    assert_eq!(at("track_fraction"), (0.0, 1.0));
}

#[test]
fn every_option_group_lists_the_names_it_takes() {
    let mut lidar = LidarConfig::default();
    for (name, v) in LidarConfig::default().values() {
        lidar.set(name, v).unwrap();
    }
    assert_eq!(lidar, LidarConfig::default());
    let names: Vec<&str> = LidarConfig::default().values().map(|(n, _)| n).to_vec();
    assert_eq!(names, LidarConfig::OPTIONS);
    let names: Vec<&str> = RewardConfig::default().terms().map(|(n, _)| n).to_vec();
    assert_eq!(names, RewardConfig::TERMS);
    let names: Vec<&str> = CameraConfig::default().colors().map(|(n, _)| n).to_vec();
    assert_eq!(names, CameraConfig::COLORS);
}
