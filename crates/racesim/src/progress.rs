//! Progress along the centerline, lap counting, lap times and the wrong-way flag.
//!
//! Progress is the arc-length projection onto the centerline. Each physics step
//! the signed change of arc length (wrapped into half a lap) is accumulated into
//! an unwrapped distance driven since the episode's start, so crossing the start
//! line is handled without special cases. A lap is counted when that distance
//! first exceeds a new whole multiple of the track length: driving back and forth
//! across a line, or backwards over the start, can never add a lap.

use crate::track::Track;
use parry2d::math::Vector;

/// Segments searched either side of the previous projection each update.
const SEARCH_WINDOW: usize = 12;

/// Per-car progress bookkeeping.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ProgressTracker {
    segment: usize,
    s_m: f64,
    start_s_m: f64,
    driven_m: f64,
    laps: u32,
    lap_start_s: f64,
    last_lap_s: f64,
    best_lap_s: f64,
    wrong_way: bool,
}

impl ProgressTracker {
    /// Starts tracking a car at `pos` (global projection onto the centerline).
    pub fn new(track: &Track, pos: Vector) -> Self {
        let p = track.project(pos);
        ProgressTracker {
            segment: p.segment,
            s_m: p.s_m,
            start_s_m: p.s_m,
            last_lap_s: f64::NAN,
            best_lap_s: f64::NAN,
            ..Default::default()
        }
    }

    /// Updates with the car's new position and heading at episode time `time_s`.
    /// Returns true when this update completed a lap.
    pub fn update(&mut self, track: &Track, pos: Vector, heading: Vector, time_s: f64) -> bool {
        let p = track.project_near(pos, self.segment, SEARCH_WINDOW);
        let len = track.length_m();
        let mut ds = p.s_m - self.s_m;
        if ds > 0.5 * len {
            ds -= len;
        } else if ds < -0.5 * len {
            ds += len;
        }
        self.segment = p.segment;
        self.s_m = p.s_m;
        self.driven_m += ds;
        self.wrong_way = heading.dot(p.tangent) < 0.0;
        if self.driven_m >= (self.laps as f64 + 1.0) * len {
            self.laps += 1;
            let lap = time_s - self.lap_start_s;
            self.last_lap_s = lap;
            if self.best_lap_s.is_nan() || lap < self.best_lap_s {
                self.best_lap_s = lap;
            }
            self.lap_start_s = time_s;
            return true;
        }
        false
    }

    /// Position on the track as a fraction of a lap from the start line, in `[0, 1)`.
    pub fn track_fraction(&self, track: &Track) -> f64 {
        lap_fraction(track, self.s_m)
    }

    /// Laps driven since the episode's start (unwrapped, may be negative): completed laps plus
    /// the fraction of the current one. The reward is 100 times its change.
    pub fn progress_laps(&self, track: &Track) -> f64 {
        self.driven_m / track.length_m()
    }

    /// Signed distance driven along the centerline since the episode's start, meters.
    pub fn driven_m(&self) -> f64 {
        self.driven_m
    }

    /// Completed laps since the episode's start.
    pub fn laps(&self) -> u32 {
        self.laps
    }

    /// Duration of the last completed lap, seconds (NaN before the first).
    pub fn last_lap_s(&self) -> f64 {
        self.last_lap_s
    }

    /// Fastest completed lap, seconds (NaN before the first).
    pub fn best_lap_s(&self) -> f64 {
        self.best_lap_s
    }

    /// Whether the car faces against the driving direction (more than 90 degrees off the centerline tangent).
    pub fn wrong_way(&self) -> bool {
        self.wrong_way
    }

    /// Arc length where this episode started, meters.
    pub fn start_s_m(&self) -> f64 {
        self.start_s_m
    }

    /// Current arc length along the centerline, meters.
    pub fn s_m(&self) -> f64 {
        self.s_m
    }
}

/// Arc length `s_m` along `track`'s centerline as a fraction of a lap from the start line,
/// clamped into `[0, 1)`.
pub fn lap_fraction(track: &Track, s_m: f64) -> f64 {
    (s_m / track.length_m()).clamp(0.0, 1.0 - f64::EPSILON)
}
