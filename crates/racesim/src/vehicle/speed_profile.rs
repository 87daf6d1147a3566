//! A lateral-acceleration-limited speed profile along a path, for the rule-based drivers.
//!
//! On a path of curvature `k` a car at speed `v` needs the lateral acceleration `v^2 |k|`;
//! holding it under `a_lat` caps the speed at `v_corner(k) = sqrt(a_lat / |k|)`. A car that
//! can brake at `a_brake` may be at `sqrt(v_corner^2 + 2 a_brake d)` now for a corner `d`
//! meters ahead, so the speed limit now is the smallest of those over the look-ahead
//! horizon (the backward pass of the usual forward-backward profile, evaluated where the
//! car is). Curvature is that of the circle through three path points a window apart, which
//! smooths the polyline's vertices (the centerlines of real maps are digitized from images).

use crate::track::Track;

/// How the speed profile is computed.
#[derive(Clone, Debug, PartialEq)]
pub struct SpeedProfileParams {
    /// Largest lateral acceleration the profile allows, m/s^2.
    pub lateral_accel_mps2: f64,
    /// Deceleration assumed for braking into a corner, m/s^2.
    pub brake_decel_mps2: f64,
    /// Half-length of the window over which curvature is measured, meters.
    pub curvature_half_window_m: f64,
    /// Spacing of the curvature samples over the look-ahead horizon, meters.
    pub sample_spacing_m: f64,
}

impl SpeedProfileParams {
    /// Share of a friction-limited car's grip the profile plans to use (the rest is margin for
    /// the controller's errors and for braking while turning).
    pub const FRICTION_USE: f64 = 0.8;

    /// The profile for a car whose tires give at most `limit_mps2` of lateral acceleration:
    /// lateral and braking accelerations at most [`SpeedProfileParams::FRICTION_USE`] of it
    /// (braking also at most the default's), the default curvature sampling.
    pub fn for_friction_limit(limit_mps2: f64) -> Self {
        let d = SpeedProfileParams::default();
        let usable = Self::FRICTION_USE * limit_mps2;
        SpeedProfileParams {
            lateral_accel_mps2: usable,
            brake_decel_mps2: d.brake_decel_mps2.min(usable),
            ..d
        }
    }
}

impl Default for SpeedProfileParams {
    fn default() -> Self {
        SpeedProfileParams {
            lateral_accel_mps2: 8.0,
            brake_decel_mps2: 6.0,
            curvature_half_window_m: 0.5,
            sample_spacing_m: 0.1,
        }
    }
}

/// The speed at which a path of curvature `curvature_per_m` needs `lateral_accel_mps2`,
/// capped at `max_speed_mps` (a straight gives the cap).
pub fn corner_speed(curvature_per_m: f64, lateral_accel_mps2: f64, max_speed_mps: f64) -> f64 {
    let k = curvature_per_m.abs();
    if k * max_speed_mps * max_speed_mps <= lateral_accel_mps2 {
        max_speed_mps
    } else {
        (lateral_accel_mps2 / k).sqrt()
    }
}

/// The speed limit now, given `(distance ahead m, curvature 1/m)` samples of the path ahead:
/// `min(max_speed, min over samples of sqrt(v_corner^2 + 2 a_brake d))`.
pub fn speed_limit_ahead(
    samples: impl IntoIterator<Item = (f64, f64)>,
    max_speed_mps: f64,
    params: &SpeedProfileParams,
) -> f64 {
    let mut limit = max_speed_mps;
    for (d, k) in samples {
        let v = corner_speed(k, params.lateral_accel_mps2, max_speed_mps);
        limit = limit.min((v * v + 2.0 * params.brake_decel_mps2 * d.max(0.0)).sqrt());
    }
    limit
}

/// Signed curvature (1/m, + turning left) of the track's centerline at arc length `s_m`:
/// the Menger curvature (one over the circumradius) of the centerline points at `s - w`, `s`
/// and `s + w`.
pub fn centerline_curvature(track: &Track, s_m: f64, half_window_m: f64) -> f64 {
    let p = |s: f64| {
        let (q, _) = track.pose_at(s);
        (q.x as f64, q.y as f64)
    };
    let (a, b, c) = (p(s_m - half_window_m), p(s_m), p(s_m + half_window_m));
    let cross = (b.0 - a.0) * (c.1 - a.1) - (b.1 - a.1) * (c.0 - a.0);
    let lengths =
        (a.0 - b.0).hypot(a.1 - b.1) * (b.0 - c.0).hypot(b.1 - c.1) * (c.0 - a.0).hypot(c.1 - a.1);
    if lengths == 0.0 {
        0.0
    } else {
        2.0 * cross / lengths
    }
}

/// The speed limit at arc length `s_m` of the track's centerline: curvature sampled every
/// `sample_spacing_m` from `s_m` over the distance needed to brake from `max_speed_mps`
/// to a standstill.
pub fn centerline_speed_limit(
    track: &Track,
    s_m: f64,
    max_speed_mps: f64,
    params: &SpeedProfileParams,
) -> f64 {
    let horizon = max_speed_mps * max_speed_mps / (2.0 * params.brake_decel_mps2);
    let n = (horizon / params.sample_spacing_m).ceil() as usize + 1;
    let samples = (0..n).map(|i| {
        let d = i as f64 * params.sample_spacing_m;
        (
            d,
            centerline_curvature(track, s_m + d, params.curvature_half_window_m),
        )
    });
    speed_limit_ahead(samples, max_speed_mps, params)
}
