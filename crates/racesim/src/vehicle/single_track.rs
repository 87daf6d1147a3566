//! The dynamic single-track model: the CommonRoad model with linear tires.
//!
//! M. Althoff and G. Wuersching, "CommonRoad: Vehicle Models" (2020), section 7, as the
//! `commonroad-vehicle-models` 3.0.2 package implements it (`vehicle_dynamics_st`), the model
//! f1tenth_gym's dynamic car is derived from. State (reference point: the center of gravity),
//! in CommonRoad's order: `x`, `y` (m), steering angle `delta` (rad), speed `v` (m/s), yaw
//! `psi` (rad), yaw rate `r` (rad/s), slip angle `beta` (rad). Input, held over a step:
//! steering velocity (rad/s) and longitudinal acceleration (m/s^2), each clipped by the
//! reference's constraints at every evaluation ([`steering_constraint`],
//! [`acceleration_constraint`]).
//!
//! With `glr = g lr - a h` and `glf = g lf + a h` (the axle loads per unit mass times the
//! wheelbase `L = lf + lr`, shifted by the acceleration `a`):
//!
//! ```text
//! x'    = v cos(psi + beta)            y' = v sin(psi + beta)
//! delta' = u_steer                      v' = a            psi' = r
//! r'    = mu m / (I L) [ lf C_Sf glr delta + (lr C_Sr glf - lf C_Sf glr) beta
//!                        - (lf^2 C_Sf glr + lr^2 C_Sr glf) r / v ]
//! beta' = mu / (v L) [ C_Sf glr delta - (C_Sr glf + C_Sf glr) beta
//!                      + (C_Sr glf lr - C_Sf glr lf) r / v ] - r
//! ```
//!
//! Below [`SingleTrackParams::kinematic_below_mps`] (in absolute speed) the kinematic model
//! with its reference point at the center of gravity takes over, as in the reference: the
//! pose moves along `psi + beta_k` with `beta_k = atan(tan(delta) lr / L)` and yaw rate
//! `v cos(beta_k) tan(delta) / L`, while `r` and `beta` follow the time derivatives of those
//! kinematic values so both are continuous at the switch. One deliberate difference: the
//! reference's slip derivative there has `tan(delta)^2` where the derivative of `beta_k` has
//! `tan(delta)` (`(1 + (tan^2(delta) lr / L)^2)` in its denominator); this model uses the exact
//! derivative, as f1tenth_gym does. The two agree whenever the steering angle is constant.
//!
//! Integration: classic fourth-order Runge-Kutta over one physics step, the input held.
//! The car's [`CarState`] keeps the rear axle as its reference point (like the kinematic
//! car, so footprints, sensors and progress work unchanged); a step converts to the center
//! of gravity (`lr` ahead along the heading) and back, exactly.

use crate::config::{VehicleParams, GRAVITY_MPS2};
use crate::error::SimError;
use crate::vehicle::{wrap_angle, CarState, Control};

/// The single-track state in CommonRoad's order (reference point: the center of gravity).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SingleTrackState {
    /// Center-of-gravity x, meters.
    pub x: f64,
    /// Center-of-gravity y, meters.
    pub y: f64,
    /// Front-wheel steering angle, radians.
    pub steer: f64,
    /// Speed of the center of gravity, m/s.
    pub speed: f64,
    /// Heading, radians (not wrapped here).
    pub yaw: f64,
    /// Yaw rate, rad/s.
    pub yaw_rate: f64,
    /// Slip angle at the center of gravity, radians.
    pub slip: f64,
}

/// The model's input, held over one physics step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Input {
    /// Steering angle velocity of the front wheels, rad/s.
    pub steer_rate_radps: f64,
    /// Longitudinal acceleration, m/s^2.
    pub accel_mps2: f64,
}

/// The bounds the reference's input constraints enforce.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    /// Largest steering angle magnitude, radians (the box is symmetric).
    pub max_steer_rad: f64,
    /// Largest steering velocity magnitude, rad/s.
    pub max_steer_rate_radps: f64,
    /// Smallest speed: below it no further deceleration is applied, m/s.
    pub min_speed_mps: f64,
    /// Largest speed: above it no further acceleration is applied, m/s.
    pub max_speed_mps: f64,
}

impl Limits {
    /// The car's limits: its steering box and rate, speeds from 0 (no reverse) to the top speed.
    pub fn of(params: &VehicleParams) -> Limits {
        Limits {
            max_steer_rad: params.max_steer_rad as f64,
            max_steer_rate_radps: params.max_steer_rate_radps as f64,
            min_speed_mps: 0.0,
            max_speed_mps: params.max_speed_mps as f64,
        }
    }
}

/// CommonRoad's steering constraint: no steering further into a stop, the rate clipped.
pub fn steering_constraint(steer: f64, rate: f64, lim: &Limits) -> f64 {
    let (max, vmax) = (lim.max_steer_rad, lim.max_steer_rate_radps);
    if (steer <= -max && rate <= 0.0) || (steer >= max && rate >= 0.0) {
        0.0
    } else {
        rate.clamp(-vmax, vmax)
    }
}

/// CommonRoad's acceleration constraint: none past the speed range, `|a| <= a_max`, and
/// above `switch_speed_mps` the forward limit `a_max * v_switch / v` (limited power).
pub fn acceleration_constraint(speed: f64, accel: f64, p: &SingleTrackParams, lim: &Limits) -> f64 {
    limited_acceleration(speed, accel, p.accel_limit_mps2, p.switch_speed_mps, lim)
}

/// [`acceleration_constraint`] with its two parameters given: `a_max` (m/s^2) and `v_switch`
/// (m/s), for every model that shares CommonRoad's constraint.
pub fn limited_acceleration(
    speed: f64,
    accel: f64,
    accel_limit_mps2: f64,
    switch_speed_mps: f64,
    lim: &Limits,
) -> f64 {
    let pos_limit = if speed > switch_speed_mps {
        accel_limit_mps2 * switch_speed_mps / speed
    } else {
        accel_limit_mps2
    };
    if (speed <= lim.min_speed_mps && accel <= 0.0) || (speed >= lim.max_speed_mps && accel >= 0.0)
    {
        0.0
    } else if accel <= -accel_limit_mps2 {
        -accel_limit_mps2
    } else if accel >= pos_limit {
        pos_limit
    } else {
        accel
    }
}

/// The slip angle of the kinematic model at the center of gravity: `atan(tan(delta) lr / L)`.
pub fn kinematic_slip(steer: f64, p: &SingleTrackParams) -> f64 {
    (steer.tan() * p.cg_to_rear_m / p.wheelbase_m()).atan()
}

/// The right-hand side of the model's differential equations at `s` under `u`.
pub fn derivative(
    s: &SingleTrackState,
    u: Input,
    p: &SingleTrackParams,
    lim: &Limits,
) -> SingleTrackState {
    let sv = steering_constraint(s.steer, u.steer_rate_radps, lim);
    let a = acceleration_constraint(s.speed, u.accel_mps2, p, lim);
    let (lf, lr, v) = (p.cg_to_front_m, p.cg_to_rear_m, s.speed);
    let l = lf + lr;
    if v.abs() < p.kinematic_below_mps {
        let tan_d = s.steer.tan();
        let cos_d = s.steer.cos();
        let q = tan_d * lr / l;
        let beta_k = q.atan(); // kinematic_slip(delta)
        let (sin_h, cos_h) = (s.yaw + beta_k).sin_cos();
        let d_beta = lr * sv / (l * cos_d * cos_d * (1.0 + q * q));
        let (sin_b, cos_b) = s.slip.sin_cos();
        let dd_psi =
            (a * cos_b * tan_d - v * sin_b * d_beta * tan_d + v * cos_b * sv / (cos_d * cos_d)) / l;
        return SingleTrackState {
            x: v * cos_h,
            y: v * sin_h,
            steer: sv,
            speed: a,
            yaw: v * beta_k.cos() * tan_d / l,
            yaw_rate: dd_psi,
            slip: d_beta,
        };
    }
    let g = GRAVITY_MPS2;
    let (mu, m, h, i_z) = (p.friction, p.mass_kg, p.cg_height_m, p.yaw_inertia_kgm2);
    let (csf, csr) = (
        p.cornering_stiffness_front_per_rad,
        p.cornering_stiffness_rear_per_rad,
    );
    // Per unit mass, times the wheelbase: the front and rear axle loads.
    let glr = g * lr - a * h;
    let glf = g * lf + a * h;
    let front = csf * glr;
    let rear = csr * glf;
    let (r, beta, delta) = (s.yaw_rate, s.slip, s.steer);
    let (sin_h, cos_h) = (s.yaw + beta).sin_cos();
    let k_yaw = mu * m / (i_z * l);
    let dd_psi = k_yaw
        * (lf * front * delta + (lr * rear - lf * front) * beta
            - (lf * lf * front + lr * lr * rear) * r / v);
    let d_beta = mu / (v * l)
        * (front * delta - (rear + front) * beta + (rear * lr - front * lf) * r / v)
        - r;
    SingleTrackState {
        x: v * cos_h,
        y: v * sin_h,
        steer: sv,
        speed: a,
        yaw: r,
        yaw_rate: dd_psi,
        slip: d_beta,
    }
}

fn axpy(s: &SingleTrackState, k: f64, d: &SingleTrackState) -> SingleTrackState {
    SingleTrackState {
        x: s.x + k * d.x,
        y: s.y + k * d.y,
        steer: s.steer + k * d.steer,
        speed: s.speed + k * d.speed,
        yaw: s.yaw + k * d.yaw,
        yaw_rate: s.yaw_rate + k * d.yaw_rate,
        slip: s.slip + k * d.slip,
    }
}

/// One classic Runge-Kutta (RK4) step of `dt_s` seconds from `s` with `u` held.
pub fn rk4_step(
    s: &SingleTrackState,
    u: Input,
    p: &SingleTrackParams,
    lim: &Limits,
    dt_s: f64,
) -> SingleTrackState {
    let k1 = derivative(s, u, p, lim);
    let k2 = derivative(&axpy(s, 0.5 * dt_s, &k1), u, p, lim);
    let k3 = derivative(&axpy(s, 0.5 * dt_s, &k2), u, p, lim);
    let k4 = derivative(&axpy(s, dt_s, &k3), u, p, lim);
    let w = dt_s / 6.0;
    let mix = |a: f64, b: f64, c: f64, d: f64| w * (a + 2.0 * b + 2.0 * c + d);
    SingleTrackState {
        x: s.x + mix(k1.x, k2.x, k3.x, k4.x),
        y: s.y + mix(k1.y, k2.y, k3.y, k4.y),
        steer: s.steer + mix(k1.steer, k2.steer, k3.steer, k4.steer),
        speed: s.speed + mix(k1.speed, k2.speed, k3.speed, k4.speed),
        yaw: s.yaw + mix(k1.yaw, k2.yaw, k3.yaw, k4.yaw),
        yaw_rate: s.yaw_rate + mix(k1.yaw_rate, k2.yaw_rate, k3.yaw_rate, k4.yaw_rate),
        slip: s.slip + mix(k1.slip, k2.slip, k3.slip, k4.slip),
    }
}

/// The input the car's servos give for `control` (already clipped) over a step of `dt_s`:
/// the kinematic car's laws as rates. Steering moves toward its target angle at most at
/// `max_steer_rate_radps`, landing on it when it is within reach; the acceleration is the
/// speed servo's `(target - v) / speed_time_constant_s`, clipped to
/// `[-max_decel_mps2, max_accel_mps2]`, minus the drag, and never overshoots the target
/// speed within the step.
pub fn servo_input(car: &CarState, control: Control, params: &VehicleParams, dt_s: f64) -> Input {
    let steer_target = control.steer as f64 * params.max_steer_rad as f64;
    let max_rate = params.max_steer_rate_radps as f64;
    let steer_rate = ((steer_target - car.steer) / dt_s).clamp(-max_rate, max_rate);
    let v = car.speed;
    let v_target = control.motor as f64 * params.max_speed_mps as f64;
    let mut accel = ((v_target - v) / params.speed_time_constant_s as f64).clamp(
        -(params.max_decel_mps2 as f64),
        params.max_accel_mps2 as f64,
    ) - params.drag_per_m as f64 * v * v.abs();
    if (v - v_target) * (v + accel * dt_s - v_target) < 0.0 {
        accel = (v_target - v) / dt_s;
    }
    Input {
        steer_rate_radps: steer_rate,
        accel_mps2: accel,
    }
}

/// The car's single-track state (its rear-axle pose moved `lr` ahead to the center of gravity).
pub fn state_of(car: &CarState, p: &SingleTrackParams) -> SingleTrackState {
    let (sin_y, cos_y) = car.yaw.sin_cos();
    SingleTrackState {
        x: car.x + p.cg_to_rear_m * cos_y,
        y: car.y + p.cg_to_rear_m * sin_y,
        steer: car.steer,
        speed: car.speed,
        yaw: car.yaw,
        yaw_rate: car.yaw_rate,
        slip: car.slip,
    }
}

/// The car state of a single-track state (rear-axle reference, yaw wrapped to `(-pi, pi]`).
pub fn car_of(s: &SingleTrackState, p: &SingleTrackParams) -> CarState {
    let (sin_y, cos_y) = s.yaw.sin_cos();
    CarState {
        x: s.x - p.cg_to_rear_m * cos_y,
        y: s.y - p.cg_to_rear_m * sin_y,
        yaw: wrap_angle(s.yaw),
        speed: s.speed,
        steer: s.steer,
        yaw_rate: s.yaw_rate,
        slip: s.slip,
        ..CarState::default()
    }
}

/// Advances `car` one physics step of `dt_s` seconds under `control` (already clipped).
pub fn step(
    car: &mut CarState,
    control: Control,
    params: &VehicleParams,
    st: &SingleTrackParams,
    dt_s: f64,
) {
    let u = servo_input(car, control, params, dt_s);
    let next = rk4_step(&state_of(car, st), u, st, &Limits::of(params), dt_s);
    *car = car_of(&next, st);
}

// ---- what the model can integrate at its physics step ------------------------------------

/// Speeds sampled from [`SingleTrackParams::kinematic_below_mps`] to the top speed when
/// checking the model's modes (geometrically spaced, both ends included).
const CHECK_SPEEDS: usize = 32;
/// Accelerations sampled over the range the servos and the acceleration limit allow.
const CHECK_ACCELS: usize = 9;
/// Slack on "no growth" in [`mode_gain`]'s comparison (rounding of the eigenvalues).
const GAIN_SLACK: f64 = 1e-9;

/// The rates (eigenvalues, as (re, im) in 1/s) of the tire model's yaw-rate/slip dynamics at
/// speed `v` (m/s) and longitudinal acceleration `a` (m/s^2): the Jacobian of
/// [`derivative`]'s `(r', beta')` with respect to `(r, beta)`, exact for the model (which is
/// linear in `r` and `beta` at a given speed and acceleration),
///
/// ```text
/// J = [ -k (lf^2 F + lr^2 R) / v        k (lr R - lf F)
///       mu (lr R - lf F) / (v^2 L) - 1  -mu (R + F) / (v L) ]
/// ```
///
/// with `k = mu m / (I L)`, `F = C_Sf (g lr - a h)`, `R = C_Sr (g lf + a h)`.
pub fn lateral_modes(p: &SingleTrackParams, v: f64, a: f64) -> [(f64, f64); 2] {
    let (lf, lr, mu) = (p.cg_to_front_m, p.cg_to_rear_m, p.friction);
    let l = lf + lr;
    let front = p.cornering_stiffness_front_per_rad * (GRAVITY_MPS2 * lr - a * p.cg_height_m);
    let rear = p.cornering_stiffness_rear_per_rad * (GRAVITY_MPS2 * lf + a * p.cg_height_m);
    let k = mu * p.mass_kg / (p.yaw_inertia_kgm2 * l);
    let j00 = -k * (lf * lf * front + lr * lr * rear) / v;
    let j01 = k * (lr * rear - lf * front);
    let j10 = mu * (lr * rear - lf * front) / (v * v * l) - 1.0;
    let j11 = -mu * (rear + front) / (v * l);
    let half_trace = 0.5 * (j00 + j11);
    let disc = half_trace * half_trace - (j00 * j11 - j01 * j10);
    if disc >= 0.0 {
        let r = disc.sqrt();
        [(half_trace - r, 0.0), (half_trace + r, 0.0)]
    } else {
        let i = (-disc).sqrt();
        [(half_trace, -i), (half_trace, i)]
    }
}

/// How much one RK4 step of `dt_s` multiplies a mode of rate `lambda` (re, im), relative to
/// the exact solution's growth where the mode grows: `|R(z)| / max(1, e^Re z)` with
/// `z = lambda dt` and RK4's stability polynomial `R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24`
/// (Hairer and Wanner, "Solving ODEs II", IV.2). Above 1 the integration itself makes the
/// mode grow: the state blows up (to NaN within a few dozen steps) whatever the physics.
pub fn mode_gain(lambda: (f64, f64), dt_s: f64) -> f64 {
    let z = (lambda.0 * dt_s, lambda.1 * dt_s);
    let mul = |a: (f64, f64), b: (f64, f64)| (a.0 * b.0 - a.1 * b.1, a.0 * b.1 + a.1 * b.0);
    // Horner: 1 + z (1 + z/2 (1 + z/3 (1 + z/4))).
    let mut r = (1.0, 0.0);
    for k in [4.0, 3.0, 2.0, 1.0] {
        let t = mul(z, r);
        r = (1.0 + t.0 / k, t.1 / k);
    }
    r.0.hypot(r.1) / z.0.exp().max(1.0)
}

/// The worst [`mode_gain`] of the model over the speeds the tire model runs at (from
/// [`SingleTrackParams::kinematic_below_mps`] to the top speed) and the accelerations the
/// speed servo and [`acceleration_constraint`] allow: `(gain, speed, acceleration, rate)`;
/// `None` when the tire model never runs (the kinematic switch above the top speed). A NaN
/// gain (parameters so large that the rates overflow) counts as the worst.
pub fn worst_mode_gain(
    p: &SingleTrackParams,
    params: &VehicleParams,
    dt_s: f64,
) -> Option<(f64, f64, f64, (f64, f64))> {
    let (v0, v1) = (p.kinematic_below_mps, params.max_speed_mps as f64);
    if v0 >= v1 {
        return None;
    }
    let drag = params.drag_per_m as f64 * v1 * v1;
    let a_lo = -(params.max_decel_mps2 as f64 + drag).min(p.accel_limit_mps2);
    let a_hi = (params.max_accel_mps2 as f64).min(p.accel_limit_mps2);
    let mut worst: Option<(f64, f64, f64, (f64, f64))> = None;
    for i in 0..CHECK_SPEEDS {
        let v = v0 * (v1 / v0).powf(i as f64 / (CHECK_SPEEDS - 1) as f64);
        for j in 0..CHECK_ACCELS {
            let a = a_lo + (a_hi - a_lo) * j as f64 / (CHECK_ACCELS - 1) as f64;
            for lambda in lateral_modes(p, v, a) {
                let g = mode_gain(lambda, dt_s);
                // A NaN gain is the worst: it replaces anything.
                if worst.is_none_or(|w| g.is_nan() || g > w.0) {
                    worst = Some((g, v, a, lambda));
                }
            }
        }
    }
    worst
}

/// Checks that RK4 at `dt_s` integrates the model with `p` on cars with `params`'s limits:
/// no mode of the yaw-rate/slip dynamics may grow by the integration alone
/// ([`worst_mode_gain`] at most 1). The modes are stiffest at the lowest speed the tire model
/// runs at, so the error names the smallest `kinematic_below_mps` that would pass, if any.
///
/// Why it matters: at the F1TENTH parameters RK4 at 0.01 s damps the stiffest mode 0.43x per
/// step at 0.5 m/s; friction 30 makes it about 30x faster, RK4 then multiplies it by about
/// 10^6 per step, and the state is infinite within 15 steps and NaN soon after.
///
/// # Errors
/// [`SimError::Config`] naming the speed and acceleration where a mode would grow, and the
/// smallest `kinematic_below_mps` that would pass, if any.
pub fn check_integrable(
    p: &SingleTrackParams,
    params: &VehicleParams,
    dt_s: f64,
) -> Result<(), SimError> {
    let passes = |p: &SingleTrackParams| {
        worst_mode_gain(p, params, dt_s).is_none_or(|w| w.0 <= 1.0 + GAIN_SLACK)
    };
    if passes(p) {
        return Ok(());
    }
    let Some((gain, v, a, lambda)) = worst_mode_gain(p, params, dt_s) else {
        return Ok(());
    };
    // Bisection on the switch speed (the gain falls as the lowest tire-model speed rises).
    let (mut lo, mut hi) = (p.kinematic_below_mps, params.max_speed_mps as f64);
    let fix = if passes(&SingleTrackParams {
        kinematic_below_mps: hi,
        ..p.clone()
    }) {
        for _ in 0..40 {
            let mid = 0.5 * (lo + hi);
            if passes(&SingleTrackParams {
                kinematic_below_mps: mid,
                ..p.clone()
            }) {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        format!(
            ", or raise kinematic_below_mps from {} to at least {:.3} m/s",
            p.kinematic_below_mps,
            (hi * 1000.0).ceil() / 1000.0
        )
    } else {
        String::new()
    };
    Err(SimError::Config(format!(
        "single_track parameters {} cannot be integrated at the {dt_s} s physics step: at \
         {v:.3} m/s and {a:.2} m/s^2 a yaw-rate/slip mode has the rate {:.1}{:+.1}i /s, which \
         RK4 multiplies by {gain:.3} per step beyond its true growth (stable needs at most 1), \
         so the state would blow up to NaN; lower friction, the cornering stiffnesses or \
         mass_kg, raise yaw_inertia_kgm2{fix}",
        describe(p),
        lambda.0,
        lambda.1,
    )))
}

/// The parameters that differ from the F1TENTH defaults, as `name value` pairs.
fn describe(p: &SingleTrackParams) -> String {
    let d = SingleTrackParams::default().values();
    let changed: Vec<String> = p
        .values()
        .into_iter()
        .zip(d)
        .filter(|((_, v), (_, dv))| v != dv)
        .map(|((k, v), _)| format!("{k} {v}"))
        .collect();
    if changed.is_empty() {
        "(the defaults)".into()
    } else {
        format!("({})", changed.join(", "))
    }
}

/// Parameters of the dynamic single-track model ([`crate::vehicle::single_track`]), the
/// F1TENTH set that f1tenth_gym uses.
///
/// The model is the CommonRoad single-track model (Althoff and Wuersching, "CommonRoad: Vehicle
/// Models", 2020, section 7): a linear tire per axle whose lateral force is
/// `mu * C_S * F_z * alpha` (so `C_S` is a cornering stiffness per unit normal load), normal
/// loads shifted between the axles by the longitudinal acceleration
/// (`F_zf = m (g lr - a h) / (lf + lr)`, `F_zr = m (g lf + a h) / (lf + lr)`), and the kinematic
/// model below [`SingleTrackParams::kinematic_below_mps`]. Steering limits and rate, the top
/// speed and the speed servo that maps the motor command to an acceleration are the
/// kinematic car's ([`VehicleParams`]), so both models share one action interface. The
/// reference point of the dynamics is the center of gravity, `lr` ahead of the rear axle; the
/// model's wheelbase is `lf + lr` (0.3302 m, f1tenth_gym's; the kinematic car's
/// [`VehicleParams::wheelbase_m`] is 0.33 m).
///
/// A linear tire never saturates: `mu` scales the tire forces but does not cap them at
/// `mu * F_z`, so at large slip angles the model corners harder than `mu * g` (see the README).
///
/// Bounds: every value positive and finite (`cg_height_m` >= 0), no axle lifting at
/// `accel_limit_mps2` ([`SingleTrackParams::validate`]), and, jointly with the car's limits,
/// integrable at the 0.01 s physics step: RK4 must not amplify any mode of the yaw-rate/slip
/// dynamics at any speed the tire model runs at
/// ([`crate::vehicle::single_track::check_integrable`]). Those modes are fastest at the lowest
/// tire-model speed (`kinematic_below_mps`) and scale with `friction`, the cornering
/// stiffnesses and `mass_kg / yaw_inertia_kgm2`: friction 30 makes them about 30 times faster
/// than RK4 at 0.01 s can follow, and the state was infinite after 14 steps and NaN after 59.
/// With the other values at their defaults, friction up to about 1.15 integrates; a larger
/// value needs a higher `kinematic_below_mps` (the error says how high).
#[derive(Clone, Debug, PartialEq)]
pub struct SingleTrackParams {
    /// Friction coefficient `mu` (dimensionless).
    pub friction: f64,
    /// Front cornering stiffness `C_Sf`, lateral force per unit normal load per radian, 1/rad.
    pub cornering_stiffness_front_per_rad: f64,
    /// Rear cornering stiffness `C_Sr`, 1/rad.
    pub cornering_stiffness_rear_per_rad: f64,
    /// Center of gravity to the front axle `lf`, meters.
    pub cg_to_front_m: f64,
    /// Center of gravity to the rear axle `lr`, meters.
    pub cg_to_rear_m: f64,
    /// Height of the center of gravity `h` (load transfer), meters.
    pub cg_height_m: f64,
    /// Mass `m`, kilograms.
    pub mass_kg: f64,
    /// Moment of inertia about the vertical axis `I_z`, kg m^2.
    pub yaw_inertia_kgm2: f64,
    /// Largest longitudinal acceleration the drivetrain and brakes give, `a_max`, m/s^2
    /// (CommonRoad's acceleration constraint, applied after the speed servo).
    pub accel_limit_mps2: f64,
    /// Speed above which the forward acceleration limit falls as `a_max * v_switch / v`
    /// (CommonRoad's `v_switch`: no more wheel spin), m/s.
    pub switch_speed_mps: f64,
    /// Below this speed the kinematic model (center-of-gravity reference) replaces the tire
    /// model, m/s. CommonRoad uses 0.1; the default is f1tenth_gym's 0.5 because RK4 at
    /// dt = 0.01 s is unstable on the tire model's yaw-rate/slip modes of this small car below
    /// about 0.4 m/s (amplification per step 459x at 0.1 m/s, 0.99x at 0.4, 0.43x at 0.5).
    pub kinematic_below_mps: f64,
}

impl Default for SingleTrackParams {
    fn default() -> Self {
        SingleTrackParams {
            friction: 1.0489,
            cornering_stiffness_front_per_rad: 4.718,
            cornering_stiffness_rear_per_rad: 5.4562,
            cg_to_front_m: 0.15875,
            cg_to_rear_m: 0.17145,
            cg_height_m: 0.074,
            mass_kg: 3.74,
            yaw_inertia_kgm2: 0.04712,
            accel_limit_mps2: 9.51,
            switch_speed_mps: 7.319,
            kinematic_below_mps: 0.5,
        }
    }
}

impl SingleTrackParams {
    /// The parameters [`SingleTrackParams::set`] takes (the field names).
    pub const OPTIONS: &'static [&'static str] = &[
        "friction",
        "cornering_stiffness_front_per_rad",
        "cornering_stiffness_rear_per_rad",
        "cg_to_front_m",
        "cg_to_rear_m",
        "cg_height_m",
        "mass_kg",
        "yaw_inertia_kgm2",
        "accel_limit_mps2",
        "switch_speed_mps",
        "kinematic_below_mps",
    ];

    fn slot(&mut self, name: &str) -> Option<&mut f64> {
        Some(match name {
            "friction" => &mut self.friction,
            "cornering_stiffness_front_per_rad" => &mut self.cornering_stiffness_front_per_rad,
            "cornering_stiffness_rear_per_rad" => &mut self.cornering_stiffness_rear_per_rad,
            "cg_to_front_m" => &mut self.cg_to_front_m,
            "cg_to_rear_m" => &mut self.cg_to_rear_m,
            "cg_height_m" => &mut self.cg_height_m,
            "mass_kg" => &mut self.mass_kg,
            "yaw_inertia_kgm2" => &mut self.yaw_inertia_kgm2,
            "accel_limit_mps2" => &mut self.accel_limit_mps2,
            "switch_speed_mps" => &mut self.switch_speed_mps,
            "kinematic_below_mps" => &mut self.kinematic_below_mps,
            _ => return None,
        })
    }

    /// Sets parameter `name` (one of [`SingleTrackParams::OPTIONS`]) to `value` (ranges are
    /// checked by [`SingleTrackParams::validate`]).
    ///
    /// # Errors
    /// [`SimError::Config`] when `name` is not a parameter (the error lists them).
    pub fn set(&mut self, name: &str, value: f64) -> Result<(), SimError> {
        let slot = self
            .slot(name)
            .ok_or_else(|| SimError::unknown("single_track parameter", name, Self::OPTIONS))?;
        *slot = value;
        Ok(())
    }

    /// Every parameter as (name, value), in the order of [`SingleTrackParams::OPTIONS`].
    pub fn values(&self) -> Vec<(&'static str, f64)> {
        let mut p = self.clone();
        Self::OPTIONS
            .iter()
            .map(|&n| (n, *p.slot(n).expect("every option has a slot")))
            .collect()
    }

    /// The model's wheelbase `lf + lr`, meters.
    pub fn wheelbase_m(&self) -> f64 {
        self.cg_to_front_m + self.cg_to_rear_m
    }

    /// Checks every value: all positive and finite except `cg_height_m` (>= 0), and the
    /// center of gravity low enough that neither axle lifts at `accel_limit_mps2`
    /// (`g * lr > a_max * h` and `g * lf > a_max * h`).
    ///
    /// # Errors
    /// [`SimError::Config`] naming the first value out of its range, or the axle that would
    /// lift.
    pub fn validate(&self) -> Result<(), SimError> {
        for (name, x) in [
            ("friction", self.friction),
            (
                "cornering_stiffness_front_per_rad",
                self.cornering_stiffness_front_per_rad,
            ),
            (
                "cornering_stiffness_rear_per_rad",
                self.cornering_stiffness_rear_per_rad,
            ),
            ("cg_to_front_m", self.cg_to_front_m),
            ("cg_to_rear_m", self.cg_to_rear_m),
            ("mass_kg", self.mass_kg),
            ("yaw_inertia_kgm2", self.yaw_inertia_kgm2),
            ("accel_limit_mps2", self.accel_limit_mps2),
            ("switch_speed_mps", self.switch_speed_mps),
            ("kinematic_below_mps", self.kinematic_below_mps),
        ] {
            if !(x.is_finite() && x > 0.0) {
                return Err(SimError::Config(format!(
                    "single_track {name} must be positive and finite, got {x}"
                )));
            }
        }
        let h = self.cg_height_m;
        if !(h.is_finite() && h >= 0.0) {
            return Err(SimError::Config(format!(
                "single_track cg_height_m must be >= 0 and finite, got {h}"
            )));
        }
        let shift = self.accel_limit_mps2 * h;
        for (axle, arm) in [("front", self.cg_to_rear_m), ("rear", self.cg_to_front_m)] {
            if GRAVITY_MPS2 * arm <= shift {
                return Err(SimError::Config(format!(
                    "single_track cg_height_m {h} lifts the {axle} axle at accel_limit_mps2 {}: \
                     needs g * {} > accel_limit_mps2 * cg_height_m",
                    self.accel_limit_mps2,
                    if axle == "front" {
                        "cg_to_rear_m"
                    } else {
                        "cg_to_front_m"
                    },
                )));
            }
        }
        Ok(())
    }
}
