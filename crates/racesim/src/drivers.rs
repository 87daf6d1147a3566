//! Rule-based drivers: opponents for head-to-head races and standalone baselines.
//!
//! All are deterministic functions of what they observe plus a little PID state.
//! - [`DriverKind::WaypointFollower`]: the seed paper's opponent. Follows waypoints on the
//!   centerline (equidistant between the walls) at a fixed speed, steering by a PID
//!   on the heading error to a look-ahead waypoint (which folds in the cross-track error).
//! - [`DriverKind::PurePursuit`]: the geometric pure-pursuit law on the centerline.
//! - [`DriverKind::FollowTheGap`]: the classic F1TENTH gap follower on the LiDAR scan
//!   (racing_dreamer's expert), needs a scan.

use crate::config::{LidarConfig, VehicleParams};
use crate::track::Track;
use crate::vehicle::{wrap_angle, CarState, Control};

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
            speed_mps: 3.3,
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

/// Follow-the-gap parameters (defaults from racing_dreamer's real-car node).
#[derive(Clone, Debug, PartialEq)]
pub struct FollowTheGapParams {
    /// Only rays within +-this angle of the heading are used, radians.
    pub half_fov_rad: f32,
    /// Ranges are clipped to this look-ahead, meters.
    pub lookahead_m: f32,
    /// Obstacles are inflated by this radius (about the car's width), meters.
    pub inflate_m: f32,
    /// Width of the median filter, radians.
    pub median_window_rad: f32,
    /// A ray is free when its inflated range exceeds this, meters.
    pub free_range_m: f32,
    /// Gaps narrower than this (arc width at the free range) are ignored, meters.
    pub min_gap_m: f32,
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
}

impl Default for FollowTheGapParams {
    fn default() -> Self {
        FollowTheGapParams {
            half_fov_rad: 90.0_f32.to_radians(),
            lookahead_m: 5.9,
            inflate_m: 0.4,
            median_window_rad: 10.0_f32.to_radians(),
            free_range_m: 1.2,
            min_gap_m: 0.2,
            kp: 1.4,
            kd: 0.1,
            max_speed_mps: 4.0,
            min_speed_mps: 1.5,
            slow_steer_rad: 5.0_f32.to_radians(),
            max_speed_cut: 0.3,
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
    /// Parses a driver name: `waypoint-follower`, `pure-pursuit` or `follow-the-gap` (defaults).
    pub fn from_name(name: &str) -> Option<DriverKind> {
        match name.replace('_', "-").as_str() {
            "waypoint-follower" | "waypoint" => {
                Some(DriverKind::WaypointFollower(Default::default()))
            }
            "pure-pursuit" => Some(DriverKind::PurePursuit(Default::default())),
            "follow-the-gap" | "ftg" => Some(DriverKind::FollowTheGap(Default::default())),
            _ => None,
        }
    }

    /// The names [`DriverKind::from_name`] accepts.
    pub const NAMES: [&'static str; 3] = ["waypoint-follower", "pure-pursuit", "follow-the-gap"];

    /// Whether this driver needs a LiDAR scan.
    pub fn needs_scan(&self) -> bool {
        matches!(self, DriverKind::FollowTheGap(_))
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
    /// Time until the next decision, seconds.
    pub dt_s: f32,
}

/// A rule-based driver with its controller state.
#[derive(Clone, Debug)]
pub struct Driver {
    kind: DriverKind,
    integral: f32,
    prev_error: Option<f32>,
    filtered: Vec<f32>,
    inflated: Vec<f32>,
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
        (steer, p.speed_mps)
    }

    fn follow_the_gap(&mut self, p: &FollowTheGapParams, input: &DriverInput) -> (f32, f32) {
        let Some(scan) = input.scan else {
            return (0.0, p.min_speed_mps);
        };
        let lidar = input.lidar;
        let n = scan.len();
        let step = if n > 1 {
            lidar.fov_rad / (n - 1) as f32
        } else {
            1.0
        };
        // Rays within the used field of view.
        let first = (0..n)
            .find(|&i| lidar.ray_angle(i) >= -p.half_fov_rad)
            .unwrap_or(0);
        let last = (0..n)
            .rev()
            .find(|&i| lidar.ray_angle(i) <= p.half_fov_rad)
            .unwrap_or(n - 1);
        let m = last + 1 - first;
        // Median filter over the window, then clip to the look-ahead.
        let half_w = (0.5 * p.median_window_rad / step) as usize;
        self.filtered.clear();
        let mut window: Vec<f32> = Vec::with_capacity(2 * half_w + 1);
        for k in 0..m {
            window.clear();
            let lo = k.saturating_sub(half_w);
            let hi = (k + half_w).min(m - 1);
            window.extend_from_slice(&scan[first + lo..=first + hi]);
            let mid = window.len() / 2;
            let (_, med, _) = window.select_nth_unstable_by(mid, |a, b| a.total_cmp(b));
            self.filtered.push(med.min(p.lookahead_m));
        }
        // Inflate every obstacle point by the car's width.
        self.inflated.clear();
        self.inflated.extend_from_slice(&self.filtered);
        for k in 0..m {
            let r = self.filtered[k];
            if r >= p.lookahead_m {
                continue;
            }
            let half = (p.inflate_m / r.max(1e-3)).atan();
            let spread = (half / step) as usize;
            let lo = k.saturating_sub(spread);
            let hi = (k + spread).min(m - 1);
            for v in &mut self.inflated[lo..=hi] {
                *v = v.min(r);
            }
        }
        // Widest free gap (arc width at the free range).
        let mut best: Option<(usize, usize)> = None;
        let mut k = 0;
        while k < m {
            if self.inflated[k] > p.free_range_m {
                let start = k;
                while k < m && self.inflated[k] > p.free_range_m {
                    k += 1;
                }
                let width = (k - start) as f32 * step * p.free_range_m;
                if width >= p.min_gap_m && best.is_none_or(|(a, b)| k - start > b - a) {
                    best = Some((start, k));
                }
            } else {
                k += 1;
            }
        }
        let target_angle = match best {
            Some((a, b)) => {
                // Aim at the middle of the farthest stretch of the gap.
                let far = self.inflated[a..b].iter().cloned().fold(0.0f32, f32::max);
                let cutoff = far - 0.1;
                let (mut lo, mut hi) = (b, a);
                for i in a..b {
                    if self.inflated[i] >= cutoff {
                        lo = lo.min(i);
                        hi = hi.max(i);
                    }
                }
                lidar.ray_angle(first + (lo + hi) / 2)
            }
            None => 0.0,
        };
        let steer = self
            .pid(target_angle, p.kp, 0.0, p.kd, input.dt_s)
            .clamp(-input.vehicle.max_steer_rad, input.vehicle.max_steer_rad);
        let excess = ((steer.abs() - p.slow_steer_rad)
            / (input.vehicle.max_steer_rad - p.slow_steer_rad).max(1e-6))
        .clamp(0.0, 1.0);
        let speed = (p.max_speed_mps * (1.0 - p.max_speed_cut * excess)).max(p.min_speed_mps);
        (steer, speed)
    }
}

fn pure_pursuit(p: &PurePursuitParams, input: &DriverInput) -> (f32, f32) {
    let car = input.car;
    let look = (p.lookahead_m + p.lookahead_per_mps_s * car.speed as f32) as f64;
    // Find the centerline point about `look` meters from the rear axle, ahead along the track.
    let (target, _) = input.track.pose_at(input.s_m + look);
    let dx = target.x as f64 - car.x;
    let dy = target.y as f64 - car.y;
    let ld = (dx * dx + dy * dy).sqrt().max(1e-3);
    let alpha = wrap_angle(dy.atan2(dx) - car.yaw);
    let steer = (2.0 * input.vehicle.wheelbase_m as f64 * alpha.sin() / ld).atan() as f32;
    (steer, p.speed_mps)
}
