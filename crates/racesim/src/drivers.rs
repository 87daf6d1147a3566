//! Rule-based drivers: opponents for head-to-head races and standalone baselines.
//!
//! All are deterministic functions of what they observe plus a little PID state.
//! - [`DriverKind::WaypointFollower`]: the seed paper's opponent. Follows waypoints on the
//!   centerline (equidistant between the walls) at a fixed speed, steering by a PID
//!   on the heading error to a look-ahead waypoint (which folds in the cross-track error).
//! - [`DriverKind::PurePursuit`]: the geometric pure-pursuit law on the centerline.
//! - [`DriverKind::FollowTheGap`]: the classic F1TENTH gap follower on the LiDAR scan
//!   (racing_dreamer's expert), needs a scan. Each decision: median filter, clip to the
//!   look-ahead, inflate every return by a disc of `inflate_m` (so each ray reads how far
//!   the car could go along it), take the gap that reaches deepest, aim at the middle of
//!   its widest contiguous deepest stretch, PD steering, slow down when steering hard or
//!   when the way straight ahead is short.
//!
//! Defaults are tuned so each driver laps every shipped track alone, from any start, in
//! under 40 s, and follow-the-gap laps among the `obstacles` scenario's five static cars
//! (see `tests/drivers.rs`).

use std::str::FromStr;

use crate::config::{LidarConfig, VehicleParams};
use crate::error::SimError;
use crate::track::Track;
use crate::vehicle::speed_profile::{centerline_speed_limit, SpeedProfileParams};
use crate::vehicle::{wrap_angle, CarState, Control, VehicleModel};
use parry2d::math::Vector;

/// Waypoint follower parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct WaypointParams {
    /// Cruise speed, m/s.
    pub speed_mps: f32,
    /// Look-ahead distance along the centerline at zero speed, meters.
    pub lookahead_m: f32,
    /// Extra look-ahead per m/s of speed, seconds.
    pub lookahead_per_mps_s: f32,
    /// Proportional gain on the heading error (steer radians per radian).
    pub kp: f32,
    /// Integral gain (per radian-second).
    pub ki: f32,
    /// Derivative gain (radians per radian/s).
    pub kd: f32,
}

impl Default for WaypointParams {
    fn default() -> Self {
        WaypointParams {
            speed_mps: 3.4,
            lookahead_m: 0.6,
            lookahead_per_mps_s: 0.2,
            kp: 1.0,
            ki: 0.0,
            kd: 0.02,
        }
    }
}

/// Pure-pursuit parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct PurePursuitParams {
    /// Cruise speed, m/s.
    pub speed_mps: f32,
    /// Look-ahead distance at zero speed, meters.
    pub lookahead_m: f32,
    /// Extra look-ahead per m/s of speed, seconds.
    pub lookahead_per_mps_s: f32,
}

impl Default for PurePursuitParams {
    fn default() -> Self {
        PurePursuitParams {
            speed_mps: 3.5,
            lookahead_m: 0.5,
            lookahead_per_mps_s: 0.25,
        }
    }
}

/// Follow-the-gap parameters.
///
/// Field of view, look-ahead, gains, minimum gap and the speed rule follow racing_dreamer's
/// real-car node. Changed for the simulator: a 1 deg median window (10 deg erased whole
/// obstacle cars from the noise-free scan), a 0.3 m inflation (the car's half width plus
/// 0.15 m: 0.4 m closed the 0.8 m passages the obstacle scenario guarantees), and a
/// headway speed cap (at 4 m/s the steering-only speed cut reacted too late to obstacles).
#[derive(Clone, Debug, PartialEq)]
pub struct FollowTheGapParams {
    /// Only rays within +-this angle of the heading are used, radians.
    pub half_fov_rad: f32,
    /// Ranges are clipped to this look-ahead, meters.
    pub lookahead_m: f32,
    /// Every return is inflated by a disc of this radius (the car's half width plus a margin), meters.
    pub inflate_m: f32,
    /// Width of the median filter over the ranges, radians.
    pub median_window_rad: f32,
    /// A ray is free when its inflated range exceeds this, meters.
    pub free_range_m: f32,
    /// Gaps narrower than this (arc width at the free range) are ignored, meters.
    pub min_gap_m: f32,
    /// Rays of the chosen gap within this of its deepest range count as "farthest", meters.
    pub far_tolerance_m: f32,
    /// Proportional steering gain.
    pub kp: f32,
    /// Derivative steering gain, seconds.
    pub kd: f32,
    /// Top speed, m/s.
    pub max_speed_mps: f32,
    /// Slowest speed, m/s.
    pub min_speed_mps: f32,
    /// Steering angle beyond which the speed is cut, radians.
    pub slow_steer_rad: f32,
    /// Largest fractional speed cut when steering hard.
    pub max_speed_cut: f32,
    /// Speed is capped at the free range straight ahead divided by this, seconds.
    pub headway_s: f32,
}

impl Default for FollowTheGapParams {
    fn default() -> Self {
        FollowTheGapParams {
            half_fov_rad: 90.0_f32.to_radians(),
            lookahead_m: 5.9,
            inflate_m: 0.3,
            median_window_rad: 1.0_f32.to_radians(),
            free_range_m: 1.2,
            min_gap_m: 0.2,
            far_tolerance_m: 0.5,
            kp: 1.4,
            kd: 0.1,
            max_speed_mps: 4.0,
            min_speed_mps: 1.5,
            slow_steer_rad: 5.0_f32.to_radians(),
            max_speed_cut: 0.3,
            headway_s: 0.5,
        }
    }
}

/// Which rule-based driver, with its parameters.
#[derive(Clone, Debug, PartialEq)]
pub enum DriverKind {
    /// Centerline waypoints, fixed speed, PID steering.
    WaypointFollower(WaypointParams),
    /// Pure pursuit on the centerline.
    PurePursuit(PurePursuitParams),
    /// Gap following on the LiDAR scan.
    FollowTheGap(FollowTheGapParams),
}

impl DriverKind {
    /// The names [`DriverKind`] parses from (`_` may stand for `-`; `waypoint` and `ftg` are
    /// short forms), in the order of its variants.
    pub const NAMES: &'static [&'static str] =
        &["waypoint-follower", "pure-pursuit", "follow-the-gap"];

    /// This driver's name.
    pub fn name(&self) -> &'static str {
        match self {
            DriverKind::WaypointFollower(_) => "waypoint-follower",
            DriverKind::PurePursuit(_) => "pure-pursuit",
            DriverKind::FollowTheGap(_) => "follow-the-gap",
        }
    }

    /// Whether this driver needs a LiDAR scan.
    pub fn needs_scan(&self) -> bool {
        matches!(self, DriverKind::FollowTheGap(_))
    }

    /// The speed this driver cruises at where nothing slows it, m/s (follow-the-gap: its top
    /// speed).
    pub fn cruise_speed_mps(&self) -> f32 {
        match self {
            DriverKind::WaypointFollower(p) => p.speed_mps,
            DriverKind::PurePursuit(p) => p.speed_mps,
            DriverKind::FollowTheGap(p) => p.max_speed_mps,
        }
    }

    /// The same driver cruising at `speed_mps` (see [`DriverKind::cruise_speed_mps`]).
    pub fn with_cruise_speed(&self, speed_mps: f32) -> DriverKind {
        let mut kind = self.clone();
        match &mut kind {
            DriverKind::WaypointFollower(p) => p.speed_mps = speed_mps,
            DriverKind::PurePursuit(p) => p.speed_mps = speed_mps,
            DriverKind::FollowTheGap(p) => p.max_speed_mps = speed_mps,
        }
        kind
    }
}

impl FromStr for DriverKind {
    type Err = SimError;

    /// A driver with its default parameters: `waypoint-follower`, `pure-pursuit` or
    /// `follow-the-gap`.
    fn from_str(name: &str) -> Result<Self, SimError> {
        match name.replace('_', "-").as_str() {
            "waypoint-follower" | "waypoint" => {
                Ok(DriverKind::WaypointFollower(Default::default()))
            }
            "pure-pursuit" => Ok(DriverKind::PurePursuit(Default::default())),
            "follow-the-gap" | "ftg" => Ok(DriverKind::FollowTheGap(Default::default())),
            _ => Err(SimError::unknown("driver", name, DriverKind::NAMES)),
        }
    }
}

/// What a driver sees at a decision.
pub struct DriverInput<'a> {
    /// The track (centerline waypoints).
    pub track: &'a Track,
    /// The driven car.
    pub car: &'a CarState,
    /// Arc length of the car's rear axle along the centerline, meters.
    pub s_m: f64,
    /// The car's LiDAR scan (needed by follow-the-gap).
    pub scan: Option<&'a [f32]>,
    /// The LiDAR's geometry.
    pub lidar: &'a LidarConfig,
    /// Vehicle limits.
    pub vehicle: &'a VehicleParams,
    /// The vehicle model (with a dynamic model the centerline drivers brake for corners).
    pub vehicle_model: &'a VehicleModel,
    /// Time until the next decision, seconds.
    pub dt_s: f32,
}

/// A rule-based driver with its controller state (the PID integral and last error, which
/// carry from one decision to the next: a driver is not stateless; [`Driver::reset`] clears
/// it at an episode start).
#[derive(Clone, Debug)]
pub struct Driver {
    kind: DriverKind,
    integral: f32,
    prev_error: Option<f32>,
    filtered: Vec<f32>,
    inflated: Vec<f32>,
    window: Vec<f32>,
}

impl Driver {
    /// A fresh driver.
    pub fn new(kind: DriverKind) -> Self {
        Driver {
            kind,
            integral: 0.0,
            prev_error: None,
            filtered: Vec::new(),
            inflated: Vec::new(),
            window: Vec::new(),
        }
    }

    /// The driver's kind and parameters.
    pub fn kind(&self) -> &DriverKind {
        &self.kind
    }

    /// Clears the controller state (at an episode reset).
    pub fn reset(&mut self) {
        self.integral = 0.0;
        self.prev_error = None;
    }

    /// Clears the controller state and drives as `kind` from now on (an episode reset with
    /// a drawn pace; the scratch buffers are kept).
    pub fn restart(&mut self, kind: DriverKind) {
        self.kind = kind;
        self.reset();
    }

    /// The next command.
    pub fn act(&mut self, input: &DriverInput) -> Control {
        let (steer_rad, speed) = match self.kind.clone() {
            DriverKind::WaypointFollower(p) => self.waypoint(&p, input),
            DriverKind::PurePursuit(p) => pure_pursuit(&p, input),
            DriverKind::FollowTheGap(p) => self.follow_the_gap(&p, input),
        };
        let v = input.vehicle;
        Control {
            motor: speed / v.max_speed_mps,
            steer: steer_rad / v.max_steer_rad,
        }
        .clipped(v)
    }

    fn pid(&mut self, error: f32, kp: f32, ki: f32, kd: f32, dt: f32) -> f32 {
        self.integral = (self.integral + error * dt).clamp(-1.0, 1.0);
        let d = self.prev_error.map_or(0.0, |e| (error - e) / dt.max(1e-6));
        self.prev_error = Some(error);
        kp * error + ki * self.integral + kd * d
    }

    fn waypoint(&mut self, p: &WaypointParams, input: &DriverInput) -> (f32, f32) {
        let car = input.car;
        let look = p.lookahead_m + p.lookahead_per_mps_s * car.speed as f32;
        let front = input.vehicle.wheelbase_m as f64;
        let (target, _) = input.track.pose_at(input.s_m + front + look as f64);
        let fx = car.x + front * car.yaw.cos();
        let fy = car.y + front * car.yaw.sin();
        let bearing = (target.y as f64 - fy).atan2(target.x as f64 - fx);
        let error = wrap_angle(bearing - car.yaw) as f32;
        let steer = self.pid(error, p.kp, p.ki, p.kd, input.dt_s);
        (steer, corner_limited(p.speed_mps, input))
    }

    fn follow_the_gap(&mut self, p: &FollowTheGapParams, input: &DriverInput) -> (f32, f32) {
        let lidar = input.lidar;
        let Some(scan) = input.scan else {
            return (0.0, p.min_speed_mps);
        };
        let n = scan.len().min(lidar.num_rays);
        // Rays within the used field of view: [first, first + m).
        let Some(first) = (0..n).find(|&i| lidar.ray_angle(i) >= -p.half_fov_rad) else {
            return (0.0, p.min_speed_mps);
        };
        let last = (first..n)
            .rev()
            .find(|&i| lidar.ray_angle(i) <= p.half_fov_rad)
            .unwrap_or(first);
        let m = last + 1 - first;
        let step = if lidar.num_rays > 1 {
            lidar.fov_rad / (lidar.num_rays - 1) as f32
        } else {
            1.0
        };
        let scan = &scan[first..=last];

        // Median filter, then clip to the look-ahead.
        let half_w = (0.5 * p.median_window_rad / step) as usize;
        self.filtered.clear();
        for k in 0..m {
            let lo = k.saturating_sub(half_w);
            let hi = (k + half_w).min(m - 1);
            self.window.clear();
            self.window.extend_from_slice(&scan[lo..=hi]);
            let mid = self.window.len() / 2;
            let (_, med, _) = self
                .window
                .select_nth_unstable_by(mid, |a, b| a.total_cmp(b));
            self.filtered.push(med.min(p.lookahead_m));
        }

        // Inflate every return by `inflate_m`: the ray at each angle then reads how far a
        // disc of that radius could travel along it (a disparity extender on every point).
        self.inflated.clear();
        self.inflated.extend_from_slice(&self.filtered);
        for k in 0..m {
            let r = self.filtered[k];
            if r >= p.lookahead_m {
                continue;
            }
            let half = if r > p.inflate_m {
                (p.inflate_m / r).asin()
            } else {
                std::f32::consts::FRAC_PI_2
            };
            let spread = (half / step) as usize;
            let lo = k.saturating_sub(spread);
            let hi = (k + spread).min(m - 1);
            for v in &mut self.inflated[lo..=hi] {
                *v = v.min(r);
            }
        }

        // The gaps: consecutive rays free beyond `free_range_m`, at least `min_gap_m` wide
        // there. Take the one reaching deepest (ties: the wider). Not the widest by angle:
        // a wide opening close by would beat the real passage beside an obstacle ahead.
        let mut gap: Option<(usize, usize, f32)> = None;
        for (a, b) in runs(&self.inflated, 0, m, |r| r > p.free_range_m) {
            let width = (b - a) as f32 * step * p.free_range_m;
            if width < p.min_gap_m {
                continue;
            }
            let depth = self.inflated[a..b].iter().copied().fold(0.0f32, f32::max);
            let better = gap.is_none_or(|(ga, gb, gd)| {
                depth > gd + p.far_tolerance_m
                    || (depth >= gd - p.far_tolerance_m && b - a > gb - ga)
            });
            if better {
                gap = Some((a, b, depth));
            }
        }
        let target_angle = match gap {
            Some((a, b, far)) => {
                // Inside it, the widest contiguous stretch within `far_tolerance_m` of the
                // gap's deepest range; aim at that stretch's middle. (The middle of all deep
                // rays together could lie between two stretches: on an obstacle.)
                let cutoff = far - p.far_tolerance_m;
                let mut best = (a, a + 1);
                for (lo, hi) in runs(&self.inflated, a, b, |r| r >= cutoff) {
                    if hi - lo > best.1 - best.0 {
                        best = (lo, hi);
                    }
                }
                0.5 * (lidar.ray_angle(first + best.0) + lidar.ray_angle(first + best.1 - 1))
            }
            None => 0.0,
        };
        let max_steer = input.vehicle.max_steer_rad;
        let steer = self
            .pid(target_angle, p.kp, 0.0, p.kd, input.dt_s)
            .clamp(-max_steer, max_steer);
        let excess = ((steer.abs() - p.slow_steer_rad) / (max_steer - p.slow_steer_rad).max(1e-6))
            .clamp(0.0, 1.0);
        // Slow down when the way straight ahead is short (inflated range at heading 0).
        let ahead = self.inflated[(0..m)
            .min_by(|&i, &j| {
                lidar
                    .ray_angle(first + i)
                    .abs()
                    .total_cmp(&lidar.ray_angle(first + j).abs())
            })
            .unwrap_or(0)];
        let speed = (p.max_speed_mps * (1.0 - p.max_speed_cut * excess))
            .min(ahead / p.headway_s)
            .max(p.min_speed_mps);
        (steer, speed)
    }
}

/// Maximal runs `[lo, hi)` of consecutive indices in `[a, b)` whose values satisfy `pred`.
fn runs<'a>(
    values: &'a [f32],
    a: usize,
    b: usize,
    pred: impl Fn(f32) -> bool + 'a,
) -> impl Iterator<Item = (usize, usize)> + 'a {
    let mut k = a;
    std::iter::from_fn(move || {
        while k < b && !pred(values[k]) {
            k += 1;
        }
        if k >= b {
            return None;
        }
        let lo = k;
        while k < b && pred(values[k]) {
            k += 1;
        }
        Some((lo, k))
    })
}

fn pure_pursuit(p: &PurePursuitParams, input: &DriverInput) -> (f32, f32) {
    let car = input.car;
    let look = (p.lookahead_m + p.lookahead_per_mps_s * car.speed as f32) as f64;
    // The centerline point `look` meters ahead of the rear axle's projection.
    let (target, _) = input.track.pose_at(input.s_m + look);
    let steer = pure_pursuit_steer_rad(car, target, input.vehicle.wheelbase_m);
    (steer, corner_limited(p.speed_mps, input))
}

/// The centerline drivers' speed: the cruise speed, and with a dynamic model (whose tires,
/// unlike the kinematic car, have a cornering limit to respect) at most the
/// lateral-acceleration-limited speed of the centerline ahead
/// ([`crate::vehicle::speed_profile`]): with `single_track` (linear tires, no friction limit)
/// the default [`SpeedProfileParams`], with `single_track_drift` the profile for its tires'
/// friction limit ([`SpeedProfileParams::for_friction_limit`]). The kinematic car keeps its
/// cruise speed, as before the single-track models existed.
fn corner_limited(speed_mps: f32, input: &DriverInput) -> f32 {
    let params = match input.vehicle_model {
        VehicleModel::Kinematic => return speed_mps,
        VehicleModel::SingleTrack(_) => SpeedProfileParams::default(),
        VehicleModel::SingleTrackDrift(p) => {
            SpeedProfileParams::for_friction_limit(p.max_lateral_accel_mps2())
        }
    };
    centerline_speed_limit(input.track, input.s_m, speed_mps as f64, &params) as f32
}

/// The pure-pursuit steering angle (radians, + is left) that puts the rear axle of `car`
/// on a circle through `target`: `atan(2 L sin(alpha) / ld)`, with `alpha` the target's
/// bearing from the heading and `ld` its distance (Coulter 1992).
pub fn pure_pursuit_steer_rad(car: &CarState, target: Vector, wheelbase_m: f32) -> f32 {
    let dx = target.x as f64 - car.x;
    let dy = target.y as f64 - car.y;
    let ld = (dx * dx + dy * dy).sqrt().max(1e-3);
    let alpha = wrap_angle(dy.atan2(dx) - car.yaw);
    (2.0 * wheelbase_m as f64 * alpha.sin() / ld).atan() as f32
}
