//! Scenarios: who is on the track and where everyone starts.
//!
//! - `single`: the ego car alone.
//! - `obstacles`: the ego car and K static car-shaped obstacles at random poses.
//! - `head_to_head`: the ego car and rule-based opponents started ahead of it.
//!
//! Start poses are a grid start (the ego on the start line), a random start uniformly along
//! the centerline with the heading along it (for training, so agents do not overfit to one
//! segment), or a drawn start: a random start whose gaps, lateral offsets, yaws, the
//! opponents' pace and their decision-clock phase are drawn too ([`StartDraws`]), so that
//! the races of an evaluation differ from each other while race i of every agent played with
//! the same seed is the same race (each environment draws from its own seeded stream).
//!
//! Each scenario's preset (who is on the track, where they start, and its reward, see
//! [`ScenarioKind::reward`]) is defined here once; `EnvConfig::preset` and
//! `EnvConfig::from_options` build on it, and the Python bindings only read it.

use std::str::FromStr;

use crate::config::{RewardConfig, VehicleParams};
use crate::drivers::DriverKind;
use crate::error::SimError;
use crate::geometry::Obb;
use crate::overlap::{bodies_overlap, hits_wall};
use crate::rng::Rng;
use crate::track::Track;
use crate::vehicle::CarState;
use parry2d::math::Vector;

/// Where the ego car starts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StartMode {
    /// On the start line (arc length 0), heading along the centerline.
    Grid,
    /// Uniformly random arc length, on the centerline, heading along it.
    Random,
    /// A random start with everything in [`StartDraws`] drawn per episode.
    Drawn,
}

impl StartMode {
    /// The names [`StartMode`] parses from, in the order of its variants.
    pub const NAMES: &'static [&'static str] = &["grid", "random", "drawn"];

    /// This mode's name.
    pub fn name(self) -> &'static str {
        match self {
            StartMode::Grid => "grid",
            StartMode::Random => "random",
            StartMode::Drawn => "drawn",
        }
    }
}

impl FromStr for StartMode {
    type Err = SimError;

    /// `grid`, `random` or `drawn`.
    fn from_str(name: &str) -> Result<Self, SimError> {
        match name {
            "grid" => Ok(StartMode::Grid),
            "random" => Ok(StartMode::Random),
            "drawn" => Ok(StartMode::Drawn),
            _ => Err(SimError::unknown("start", name, StartMode::NAMES)),
        }
    }
}

/// How a [`StartMode::Drawn`] start varies from one episode to the next. Every value is drawn
/// uniformly at the reset from the environment's own stream (seed, index), in a fixed order,
/// so the draw of an environment depends on nothing but its seed and index.
///
/// The defaults follow the seed paper's race: the opponent "approximately 3 m ahead" (a band
/// of +-0.5 m around [`ScenarioConfig::opponent_gap_m`]), "opportunities to overtake at various
/// points along the track" (the start uniform over the lap), and small perturbations of the
/// cars' poses and the opponent's pace and timing, so no two races are one race repeated.
#[derive(Clone, Debug, PartialEq)]
pub struct StartDraws {
    /// Each gap between consecutive cars is drawn in `opponent_gap_m +- gap_jitter_m`, meters.
    pub gap_jitter_m: f32,
    /// Each car's lateral offset from the centerline is drawn in +-this, meters (narrowed
    /// where the track is too narrow to keep the car on it).
    pub lateral_jitter_m: f32,
    /// Each car's heading offset from the centerline's is drawn in +-this, degrees.
    pub yaw_jitter_deg: f32,
    /// Each opponent's cruise speed is its driver's times a factor drawn in `1 +- pace_jitter`,
    /// constant within the episode.
    pub pace_jitter: f32,
    /// The opponents' decision clock starts at a phase drawn in `0..=decision_phase_steps`
    /// physics steps (their first decision waits that long); below the decision period.
    pub decision_phase_steps: u32,
}

impl Default for StartDraws {
    fn default() -> Self {
        StartDraws {
            gap_jitter_m: 0.5,
            lateral_jitter_m: 0.2,
            yaw_jitter_deg: 3.0,
            pace_jitter: 0.05,
            decision_phase_steps: 3,
        }
    }
}

impl StartDraws {
    /// The option names [`StartDraws::set`] takes, in the order of [`StartDraws::values`].
    pub const OPTIONS: &'static [&'static str] = &[
        "gap_jitter_m",
        "lateral_jitter_m",
        "yaw_jitter_deg",
        "pace_jitter",
        "decision_phase_steps",
    ];
    /// The options that take integers.
    pub const INTEGER_OPTIONS: &'static [&'static str] = &["decision_phase_steps"];

    /// Largest value each option takes (`gap_jitter_m` also stays below the gap itself).
    const MAX: [f64; 5] = [10.0, 2.0, 45.0, 0.5, 1000.0];

    /// Sets option `name` (one of [`StartDraws::OPTIONS`]); a value out of its range is an
    /// error naming it.
    ///
    /// # Errors
    /// [`SimError::Config`] when `name` is not an option (the error lists them) or `v` is out
    /// of its range.
    pub fn set(&mut self, name: &str, v: f64) -> Result<(), SimError> {
        let k = Self::OPTIONS
            .iter()
            .position(|&o| o == name)
            .ok_or_else(|| SimError::unknown("draws option", name, Self::OPTIONS))?;
        let integer = Self::INTEGER_OPTIONS.contains(&name);
        if !(v.is_finite() && (0.0..=Self::MAX[k]).contains(&v)) || (integer && v.fract() != 0.0) {
            return Err(SimError::Config(format!(
                "draws {name} must be {} in [0, {}], got {v}",
                if integer { "an integer" } else { "a number" },
                Self::MAX[k]
            )));
        }
        match name {
            "gap_jitter_m" => self.gap_jitter_m = v as f32,
            "lateral_jitter_m" => self.lateral_jitter_m = v as f32,
            "yaw_jitter_deg" => self.yaw_jitter_deg = v as f32,
            "pace_jitter" => self.pace_jitter = v as f32,
            _ => self.decision_phase_steps = v as u32,
        }
        Ok(())
    }

    /// Every option's value, in the order of [`StartDraws::OPTIONS`].
    pub fn values(&self) -> [(&'static str, f64); 5] {
        [
            (
                "gap_jitter_m",
                crate::config::decimal_f64(self.gap_jitter_m),
            ),
            (
                "lateral_jitter_m",
                crate::config::decimal_f64(self.lateral_jitter_m),
            ),
            (
                "yaw_jitter_deg",
                crate::config::decimal_f64(self.yaw_jitter_deg),
            ),
            ("pace_jitter", crate::config::decimal_f64(self.pace_jitter)),
            ("decision_phase_steps", self.decision_phase_steps as f64),
        ]
    }
}

/// The preset scenario families.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ScenarioKind {
    /// The ego car alone.
    Single,
    /// The ego car among static obstacles.
    Obstacles,
    /// The ego car racing rule-based opponents.
    HeadToHead,
}

impl ScenarioKind {
    /// The names [`ScenarioKind`] parses from (`-` may stand for `_`), in the order of its variants.
    pub const NAMES: &'static [&'static str] = &["single", "obstacles", "head_to_head"];

    /// This scenario's name.
    pub fn name(self) -> &'static str {
        match self {
            ScenarioKind::Single => "single",
            ScenarioKind::Obstacles => "obstacles",
            ScenarioKind::HeadToHead => "head_to_head",
        }
    }

    /// Where an evaluation of this scenario starts its episodes: on the grid alone and among
    /// obstacles (the seed paper's and racing_dreamer's evaluation; obstacles are redrawn each
    /// episode), drawn races head-to-head (so the 30 races are 30 races, not one repeated).
    pub fn evaluation_start(self) -> StartMode {
        match self {
            ScenarioKind::Single | ScenarioKind::Obstacles => StartMode::Grid,
            ScenarioKind::HeadToHead => StartMode::Drawn,
        }
    }

    /// The scenario's reward: the seed paper's single-agent reward alone, its multi-agent
    /// reward (with the steering-change term) among obstacles and in head-to-head races. The
    /// multi-agent study trains on `obstacles` and races on `head_to_head`, so both score alike.
    pub fn reward(self) -> RewardConfig {
        match self {
            ScenarioKind::Single => RewardConfig::single_agent(),
            ScenarioKind::Obstacles | ScenarioKind::HeadToHead => RewardConfig::multi_agent(),
        }
    }
}

impl FromStr for ScenarioKind {
    type Err = SimError;

    /// `single`, `obstacles` or `head_to_head` (or `head-to-head`).
    fn from_str(name: &str) -> Result<Self, SimError> {
        match name.replace('-', "_").as_str() {
            "single" => Ok(ScenarioKind::Single),
            "obstacles" => Ok(ScenarioKind::Obstacles),
            "head_to_head" => Ok(ScenarioKind::HeadToHead),
            _ => Err(SimError::unknown("scenario", name, ScenarioKind::NAMES)),
        }
    }
}

/// Everything that decides who is on the track and where they start.
#[derive(Clone, Debug, PartialEq)]
pub struct ScenarioConfig {
    /// Preset family (informational; the fields below decide).
    pub kind: ScenarioKind,
    /// Number of static obstacles placed at every reset.
    pub num_obstacles: usize,
    /// The opponents' drivers, one per opponent car.
    pub opponents: Vec<DriverKind>,
    /// Arc-length gap between consecutive cars at the start (opponents ahead of the ego), meters.
    pub opponent_gap_m: f32,
    /// Ego start mode.
    pub start: StartMode,
    /// What a [`StartMode::Drawn`] start draws (unused by the other modes).
    pub draws: StartDraws,
    /// Every opponent's cruise speed, m/s, in place of its driver's own (`None`: the
    /// driver's; see [`DriverKind::cruise_speed_mps`]).
    pub opponent_speed_mps: Option<f32>,
    /// Obstacles keep at least this arc-length distance from the ego's start, meters.
    pub obstacle_clearance_m: f32,
    /// Obstacles keep at least this arc-length distance from each other, so at most one
    /// stands in any cross-section of the track, meters.
    pub obstacle_spacing_m: f32,
    /// Free width an obstacle must leave beside it (to one wall or the other), meters.
    pub obstacle_min_passage_m: f32,
    /// Obstacles keep this clearance from the walls, meters.
    pub obstacle_wall_margin_m: f32,
}

impl ScenarioConfig {
    /// The preset for `kind`: 0 obstacles / 5 obstacles / one waypoint-follower opponent about
    /// 3 m ahead, each race drawn ([`StartMode::Drawn`]; `grid` gives the one fixed race).
    pub fn preset(kind: ScenarioKind) -> Self {
        let mut cfg = ScenarioConfig {
            kind,
            num_obstacles: 0,
            opponents: Vec::new(),
            opponent_gap_m: 3.0,
            start: StartMode::Random,
            draws: StartDraws::default(),
            opponent_speed_mps: None,
            obstacle_clearance_m: 4.0,
            obstacle_spacing_m: 2.5,
            obstacle_min_passage_m: 0.8,
            obstacle_wall_margin_m: 0.05,
        };
        match kind {
            ScenarioKind::Single => {}
            ScenarioKind::Obstacles => cfg.num_obstacles = 5,
            ScenarioKind::HeadToHead => {
                cfg.opponents = vec![DriverKind::WaypointFollower(Default::default())];
                cfg.start = StartMode::Drawn;
            }
        }
        cfg
    }

    /// Number of cars (the ego plus the opponents).
    pub fn num_cars(&self) -> usize {
        1 + self.opponents.len()
    }

    /// Checks the values are usable.
    ///
    /// # Errors
    /// [`SimError::Config`] naming the first value out of its range.
    pub fn validate(&self) -> Result<(), SimError> {
        for (name, v) in [
            ("opponent_gap_m", self.opponent_gap_m),
            ("obstacle_clearance_m", self.obstacle_clearance_m),
            ("obstacle_spacing_m", self.obstacle_spacing_m),
            ("obstacle_min_passage_m", self.obstacle_min_passage_m),
            ("obstacle_wall_margin_m", self.obstacle_wall_margin_m),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(SimError::Config(format!(
                    "scenario {name} must be finite and >= 0, got {v}"
                )));
            }
        }
        if self.num_obstacles > 64 {
            return Err(SimError::Config(format!(
                "num_obstacles must be at most 64, got {}",
                self.num_obstacles
            )));
        }
        if let Some(v) = self.opponent_speed_mps {
            if !(v.is_finite() && v > 0.0) {
                return Err(SimError::Config(format!(
                    "opponent_speed_mps must be finite and > 0 (at most the vehicle's top \
                     speed), got {v}"
                )));
            }
        }
        if self.opponents.len() > MAX_OPPONENTS {
            return Err(SimError::Config(format!(
                "at most {MAX_OPPONENTS} opponents are supported, got {}",
                self.opponents.len()
            )));
        }
        Ok(())
    }

    /// Checks the start grid fits on `track`: the cars, `opponent_gap_m` apart along the
    /// centerline, take less than one lap, the last at least a car length behind the ego
    /// around it (else they would wrap onto each other, or anywhere for a huge gap).
    ///
    /// # Errors
    /// [`SimError::Config`] saying how long the grid is against the lap.
    pub fn check_fits(&self, track: &Track, vehicle: &VehicleParams) -> Result<(), SimError> {
        let cars = self.num_cars();
        if cars < 2 {
            return Ok(());
        }
        let (len, gap, car) = (
            track.length_m(),
            self.opponent_gap_m as f64,
            vehicle.length_m as f64,
        );
        let span = (cars - 1) as f64 * gap;
        if len - span < car {
            return Err(SimError::Config(format!(
                "{cars} cars {gap} m apart (opponent_gap_m) need {:.2} m of centerline, more \
                 than the {len:.2} m lap of track {:?} less one car length ({car} m): lower \
                 opponent_gap_m to at most {:.2} m or use fewer opponents",
                span,
                track.name,
                (len - car) / (cars - 1) as f64
            )));
        }
        Ok(())
    }
}

/// Most opponents in one environment (the per-step scratch of the cars lives on the stack).
pub const MAX_OPPONENTS: usize = 15;

/// Initial placement of one episode.
#[derive(Clone, Debug, PartialEq)]
pub struct Placement {
    /// Cars, the ego first.
    pub cars: Vec<CarState>,
    /// Static obstacles.
    pub obstacles: Vec<Obb>,
    /// Each opponent's pace factor on its cruise speed (1 unless drawn).
    pub pace: Vec<f32>,
    /// The opponents' decision-clock phase, physics steps (0 unless drawn).
    pub decision_phase_steps: u32,
}

/// Clearance a drawn lateral offset keeps between a car's side and the track's edge, meters.
const DRAWN_EDGE_MARGIN_M: f32 = 0.05;

/// The cars of a [`StartMode::Drawn`] start, with their pace factors and decision phase, drawn
/// from `rng` in a fixed order: the ego's arc length, then per car its gap to the car ahead of
/// it in the line (none for the ego), lateral offset and yaw offset, then per opponent its
/// pace, then the phase.
fn drawn_cars(
    track: &Track,
    cfg: &ScenarioConfig,
    vehicle: &VehicleParams,
    rng: &mut Rng,
) -> (Vec<CarState>, Vec<f32>, u32) {
    let d = &cfg.draws;
    let mut s = rng.range(0.0, track.length_m());
    let mut cars = Vec::with_capacity(cfg.num_cars());
    for i in 0..cfg.num_cars() {
        if i > 0 {
            let jitter = d.gap_jitter_m as f64;
            s += cfg.opponent_gap_m as f64 + rng.range(-jitter, jitter);
        }
        let (c, heading) = track.pose_at(s);
        let (wr, wl) = track.widths_at(s);
        let half = 0.5 * vehicle.width_m + DRAWN_EDGE_MARGIN_M;
        let (lo, hi) = (
            (-d.lateral_jitter_m).max(half - wr),
            d.lateral_jitter_m.min(wl - half),
        );
        let lateral = rng.range(-d.lateral_jitter_m as f64, d.lateral_jitter_m as f64) as f32;
        let lateral = if lo <= hi { lateral.clamp(lo, hi) } else { 0.0 };
        let yaw_jitter = (d.yaw_jitter_deg as f64).to_radians();
        let yaw = heading as f64 + rng.range(-yaw_jitter, yaw_jitter);
        let p = c + Vector::new(-heading.sin(), heading.cos()) * lateral;
        cars.push(CarState::at(
            p.x as f64,
            p.y as f64,
            crate::vehicle::wrap_angle(yaw),
        ));
    }
    let pace = (1..cfg.num_cars())
        .map(|_| 1.0 + rng.range(-d.pace_jitter as f64, d.pace_jitter as f64) as f32)
        .collect();
    let phase = rng.below(d.decision_phase_steps as usize + 1) as u32;
    (cars, pace, phase)
}

/// Pose of a car whose rear axle is at arc length `s_m` on the centerline, heading along it.
pub fn centerline_car(track: &Track, s_m: f64) -> CarState {
    let (p, yaw) = track.pose_at(s_m);
    CarState::at(p.x as f64, p.y as f64, yaw as f64)
}

/// Tries per obstacle (and per random start) before giving up.
const PLACEMENT_TRIES: usize = 2000;

/// Why the start `cars` cannot race, if they cannot: a car's footprint touches a wall, or
/// overlaps another car's.
fn start_blocked(track: &Track, vehicle: &VehicleParams, cars: &[CarState]) -> Option<String> {
    let footprints: Vec<Obb> = cars.iter().map(|c| c.footprint(vehicle)).collect();
    for (i, f) in footprints.iter().enumerate() {
        let who = if i == 0 {
            "the ego".to_string()
        } else {
            format!("opponent {i}")
        };
        let (x, y) = (cars[i].x, cars[i].y);
        if hits_wall(track, f) {
            return Some(format!(
                "car {i} ({who}) at ({x:.2}, {y:.2}) touches a wall"
            ));
        }
        if let Some(j) = footprints[..i].iter().position(|g| bodies_overlap(g, f)) {
            return Some(format!(
                "car {i} ({who}) at ({x:.2}, {y:.2}) overlaps car {j}"
            ));
        }
    }
    None
}

/// Places the cars (unless `poses` gives them) and the obstacles for a new episode.
///
/// # Errors
/// [`SimError::Config`] when a start is blocked (a grid start, or every random or drawn one
/// tried) or the obstacles cannot be placed.
pub fn place(
    track: &Track,
    cfg: &ScenarioConfig,
    vehicle: &VehicleParams,
    poses: Option<&[CarState]>,
    rng: &mut Rng,
) -> Result<Placement, SimError> {
    let len = track.length_m();
    let grid = |s0: f64| -> Vec<CarState> {
        (0..cfg.num_cars())
            .map(|i| centerline_car(track, s0 + i as f64 * cfg.opponent_gap_m as f64))
            .collect()
    };
    let (mut pace, mut decision_phase_steps) = (vec![1.0; cfg.opponents.len()], 0);
    let cars: Vec<CarState> = match poses {
        Some(p) => p.to_vec(),
        None => match cfg.start {
            StartMode::Grid => {
                let cars = grid(0.0);
                if let Some(why) = start_blocked(track, vehicle, &cars) {
                    return Err(SimError::Config(format!(
                        "the grid start on track {:?} is blocked: {why}; every episode would \
                         end at its first step (move the wall off the start line, or start \
                         \"random\")",
                        track.name
                    )));
                }
                cars
            }
            // A start whose cars touch something is drawn again (a wall across the track).
            StartMode::Random | StartMode::Drawn => {
                let mut tries = 1;
                loop {
                    let cars = if cfg.start == StartMode::Drawn {
                        let (cars, p, phase) = drawn_cars(track, cfg, vehicle, rng);
                        (pace, decision_phase_steps) = (p, phase);
                        cars
                    } else {
                        grid(rng.range(0.0, len))
                    };
                    match start_blocked(track, vehicle, &cars) {
                        None => break cars,
                        Some(_) if tries < PLACEMENT_TRIES => tries += 1,
                        Some(why) => {
                            return Err(SimError::Config(format!(
                                "no {} start on track {:?} is clear after \
                                 {PLACEMENT_TRIES} tries (the last: {why}): the cars do not \
                                 fit between its walls",
                                cfg.start.name(),
                                track.name
                            )))
                        }
                    }
                }
            }
        },
    };
    let ego_s = track.project(cars[0].position()).s_m;
    let footprints: Vec<Obb> = cars.iter().map(|c| c.footprint(vehicle)).collect();
    let mut obstacles: Vec<Obb> = Vec::with_capacity(cfg.num_obstacles);
    let mut obstacle_s: Vec<f64> = Vec::with_capacity(cfg.num_obstacles);
    let arc_dist = |a: f64, b: f64| {
        let d = (a - b).rem_euclid(len);
        d.min(len - d)
    };
    for k in 0..cfg.num_obstacles {
        let mut placed = false;
        for _ in 0..PLACEMENT_TRIES {
            let s = rng.range(0.0, len);
            if arc_dist(s, ego_s) < cfg.obstacle_clearance_m as f64 {
                continue;
            }
            if obstacle_s
                .iter()
                .any(|&o| arc_dist(s, o) < cfg.obstacle_spacing_m as f64)
            {
                continue;
            }
            let (wr, wl) = track.widths_at(s);
            let lateral = rng.range(-(wr as f64), wl as f64) as f32;
            let yaw = rng.range(-std::f64::consts::PI, std::f64::consts::PI) as f32;
            let (c, heading) = track.pose_at(s);
            let normal = Vector::new(-heading.sin(), heading.cos());
            let body = Obb::new(c + normal * lateral, yaw, vehicle.length_m, vehicle.width_m);
            let grown = Obb {
                half_length: body.half_length + cfg.obstacle_wall_margin_m,
                half_width: body.half_width + cfg.obstacle_wall_margin_m,
                ..body
            };
            if hits_wall(track, &grown) {
                continue;
            }
            // Never block the track: the footprint's lateral extent must leave a passage
            // of the required width to one of the walls.
            let (mut lo, mut hi) = (f32::MAX, f32::MIN);
            for q in body.corners() {
                let l = (q - c).dot(normal);
                lo = lo.min(l);
                hi = hi.max(l);
            }
            let passage = (lo + wr).max(wl - hi);
            if passage < cfg.obstacle_min_passage_m {
                continue;
            }
            if footprints.iter().any(|f| bodies_overlap(f, &body))
                || obstacles.iter().any(|o| bodies_overlap(o, &body))
            {
                continue;
            }
            obstacles.push(body);
            obstacle_s.push(s);
            placed = true;
            break;
        }
        if !placed {
            return Err(SimError::Config(format!(
                "could not place obstacle {} of {} on track {:?} after {PLACEMENT_TRIES} tries; \
                 lower num_obstacles or the spacing/clearance constraints",
                k + 1,
                cfg.num_obstacles,
                track.name
            )));
        }
    }
    Ok(Placement {
        cars,
        obstacles,
        pace,
        decision_phase_steps,
    })
}
