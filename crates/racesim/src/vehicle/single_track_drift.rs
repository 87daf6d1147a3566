//! The single-track drift model: a friction-limited car with Pacejka tires and wheel spin.
//!
//! CommonRoad's single-track drift model (G. Wuersching's `vehicle_dynamics_std` in
//! `commonroad-vehicle-models` 3.0.2; M. Althoff and G. Wuersching, "CommonRoad: Vehicle
//! Models", 2020): the single-track chassis of [`super::single_track`] plus one spinning wheel
//! per axle, longitudinal and lateral slip per axle, and the PAC2002 magic-formula tire with
//! combined slip ([`super::tire`]), so the tires saturate: the car cannot corner, brake or
//! accelerate harder than the friction circle allows, and beyond it slides or spins.
//!
//! State (reference point: the center of gravity), in CommonRoad's order: `x`, `y` (m),
//! steering angle `delta` (rad), speed `v` (m/s), yaw `psi` (rad), yaw rate `r` (rad/s), slip
//! angle `beta` (rad), front and rear wheel spin rates `omega_f`, `omega_r` (rad/s). Input, held
//! over a physics step: the steering rate and the acceleration command of the servos shared
//! with the other models ([`super::single_track::servo_input`]).
//!
//! Per axle, with `u` the wheel's forward speed and `u_lat` its sideways speed in the wheel's
//! frame: slip angle `alpha = atan2(u_lat, |u|)` (the reference's sign: the negative of the
//! usual one), longitudinal slip `s = (u - R_w omega) / max(|u|, v_min)` (positive braking),
//! normal load `F_zf = m (g lr - a h) / L`, `F_zr = m (g lf + a h) / L` (`a` the acceleration
//! command, `L = lf + lr`), tire forces `F_x(s, alpha)`, `F_y(s, alpha)` ([`super::tire`]),
//! and
//!
//! ```text
//! v'       = ( -F_yf sin(delta - beta) + F_yr sin(beta) + F_xr cos(beta) + F_xf cos(delta - beta)) / m
//! r'       = (  F_yf cos(delta) lf - F_yr lr + F_xf sin(delta) lf ) / I_z
//! beta'    = -r + ( F_yf cos(delta - beta) + F_yr cos(beta) - F_xr sin(beta) + F_xf sin(delta - beta)) / (m v)
//! omega_f' = ( -R_w F_xf + T_sb T_brake + T_se T_drive ) / I_w
//! omega_r' = ( -R_w F_xr + (1 - T_sb) T_brake + (1 - T_se) T_drive ) / I_w
//! ```
//!
//! **The throttle.** The servo's acceleration command `a` (m/s^2, [`Input::accel_mps2`]) is a
//! wheel torque, as in the reference: `T = m R_w a` (N m), a drive torque `T_drive` when
//! `a > 0` (split `T_se` front, `1 - T_se` rear) and a brake torque `T_brake` when `a < 0`
//! (split `T_sb` / `1 - T_sb`); the torque that would give the car `a` if no tire slipped and
//! the wheels had no inertia ([`SingleTrackDriftParams::wheel_torque_nm`]).
//!
//! **Low speed.** As in the reference, the tire model is blended into the kinematic model at
//! the center of gravity below a speed: weight `w = 0.5 (tanh((v - v_s) / v_b) + 1)` on the
//! tire model, `1 - w` on the kinematic one (whose wheels roll, `omega -> u / R_w` with the
//! time constant `tau_k`), here renormalized to `(w - w(0)) / (1 - w(0))` so that a car at rest
//! is purely kinematic and cannot creep.
//!
//! **Differences from the reference.** Above the blend (`v >= v_s + 20 v_b`, 1.2 m/s, where
//! the weight is exactly 1), while both tires roll forward and no driven wheel spins past the
//! top speed, there are none: the model is the reference to rounding (`cargo test -p racesim
//! --test vehicle_drift`). Elsewhere:
//! - the blend weight is renormalized (above: by at most `w(0)`, 3e-4);
//! - the slips use `|u|` and `atan2` (Pacejka's definitions): the reference clamps `u` at 0
//!   and takes `atan(u_lat / u)`, so a tire moving backwards (a car spun past 90 degrees of
//!   slip) is pushed along its slide and a spinning car speeds up while braking; and below
//!   `v_min` it gives a rolling wheel a braking slip `1 - u / v_min`;
//! - in the kinematic model (where its weight is not 0) the yaw rate and slip angle relax to
//!   their kinematic values with `tau_k` (the reference only follows their time derivatives,
//!   so a car that stops spinning keeps its last yaw rate forever), and the slip rate is the
//!   exact derivative of `atan(tan(delta) lr / L)` (the reference has `tan(delta)^2`, as
//!   noted in [`super::single_track`]);
//! - the drive torque is cut when a wheel's rim speed, not only the car's speed, reaches the
//!   top speed (the acceleration constraint evaluated at the faster of the two): the reference
//!   drives a spinning wheel with the full torque while the car lags, so under wheel spin
//!   (rear drive, low grip) it spins up without bound;
//! - the speed and the wheel spin rates stay >= 0 (the reference forbids negative spin by
//!   zeroing the derivative, which traps a wheel that overshoots below 0), and the slip angle
//!   is wrapped into `(-pi, pi]` (a car may spin).
//!
//! **Integration.** The tire model is stiff: the wheel spin modes decay at about
//! `R_w^2 K_x / (I_w u)`, 700 /s at 5 m/s and 10^4 /s near the blend with the default
//! parameters, the yaw and slip modes at a few hundred /s below 2 m/s: RK4 at 0.01 s is stable
//! only to 278 /s. A physics step is one step of ROS2, the L-stable two-stage
//! Rosenbrock method of Verwer et al. (SIAM J. Sci. Comput. 20, 1999; second order for any
//! Jacobian, `gamma = 1 + 1 / sqrt(2)`), with the exact Jacobian with respect to `v`, `r`,
//! `beta`, `omega_f`, `omega_r` and `delta` from forward-mode differentiation of the same
//! right-hand side ([`super::dual`]). Its embedded first-order solution bounds the step's error;
//! a step whose estimate exceeds [`SingleTrackDriftParams::STEP_ERROR_SCALE`] (or is not
//! finite) is split in two halves, recursively, at most [`SingleTrackDriftParams::MAX_HALVINGS`]
//! times (in ordinary driving never; in a launch through the blend or a spin a few times).
//! The steering moves exactly linearly over the step (its rate is constant and within the box).

use crate::config::{VehicleParams, GRAVITY_MPS2};
use crate::error::SimError;
use crate::vehicle::dual::{Dual, Real};
use crate::vehicle::single_track::{
    limited_acceleration, servo_input, steering_constraint, Input, Limits,
};
use crate::vehicle::tire::{TireParams, TireReal};
use crate::vehicle::{wrap_angle, CarState, Control};

/// Parameters of the single-track drift model: F1TENTH geometry, mass and inertia (the set
/// f1tenth_gym uses), the ADAMS-handbook PAC2002 tire that `commonroad-vehicle-models` ships,
/// and the wheels of a 1:10 car.
///
/// Steering limits and rate, the top speed and the speed servo are the kinematic car's
/// ([`VehicleParams`]), so all models share one action interface; the model's wheelbase is
/// `lf + lr` (0.3302 m, f1tenth_gym's).
///
/// The tire coefficients are dimensionless, so pairing the full-size ADAMS set with a 3.74 kg
/// car is a choice, not a published F1TENTH tire (none with longitudinal and combined-slip
/// coefficients is published; the on-track identifications of F1TENTH cars fit a lateral-only
/// simplified magic formula). Its lateral friction `p_dy1` is f1tenth_gym's `mu` (1.0489), and
/// it peaks at about 0.15 rad of slip where the linear tire f1tenth_gym identified
/// (`C_S` 4.718 / 5.4562 per rad) reaches `mu F_z` at about 0.2 rad.
///
/// Every value is checked by [`SingleTrackDriftParams::validate`] against the range in
/// [`SingleTrackDriftParams::BOUNDS`].
#[derive(Clone, Debug, PartialEq)]
pub struct SingleTrackDriftParams {
    /// Center of gravity to the front axle `lf`, meters (f1tenth_gym).
    pub cg_to_front_m: f64,
    /// Center of gravity to the rear axle `lr`, meters (f1tenth_gym).
    pub cg_to_rear_m: f64,
    /// Height of the center of gravity `h_s` (load transfer), meters (f1tenth_gym).
    pub cg_height_m: f64,
    /// Mass `m`, kilograms (f1tenth_gym).
    pub mass_kg: f64,
    /// Yaw moment of inertia `I_z`, kg m^2 (f1tenth_gym).
    pub yaw_inertia_kgm2: f64,
    /// Effective rolling radius `R_w`, meters: 0.049, the value Gym-Khana (TeoIlie/Gym-Khana,
    /// `f1tenth_std.yaml`) estimates for an F1TENTH car's tires (a Traxxas 1:10 wheel is about
    /// 0.1 m across).
    pub wheel_radius_m: f64,
    /// Spin inertia of one axle (the single-track model's wheel is an axle), kg m^2: two
    /// wheels of 107.5 g (Gym-Khana's F1TENTH wheel mass) as uniform discs of radius 0.05 m,
    /// `2 * m r^2 / 2 = 2.7e-4`. (Gym-Khana's own 0.0017 is 12.6 times its stated formula.)
    pub wheel_inertia_kgm2: f64,
    /// Share of the brake torque on the front axle `T_sb` (0.5: an F1TENTH car brakes all four
    /// wheels through its motor and drivetrain).
    pub brake_split_front: f64,
    /// Share of the drive torque on the front axle `T_se` (0.5: four-wheel drive).
    pub drive_split_front: f64,
    /// Largest acceleration command magnitude `a_max`, m/s^2 (CommonRoad's acceleration
    /// constraint, applied after the speed servo; f1tenth_gym's 9.51).
    pub accel_limit_mps2: f64,
    /// Speed above which the forward acceleration limit falls as `a_max v_switch / v`, m/s
    /// (f1tenth_gym's 7.319).
    pub switch_speed_mps: f64,
    /// Center `v_s` of the blend into the kinematic model, m/s (CommonRoad's 0.2); the slips'
    /// smallest denominator `v_min` is half of it.
    pub blend_speed_mps: f64,
    /// Width `v_b` of that blend, m/s (CommonRoad's 0.05).
    pub blend_width_mps: f64,
    /// Time constant `tau_k` with which the kinematic model's wheels (and here also its yaw
    /// rate and slip angle) follow their kinematic values, seconds (CommonRoad's 0.02).
    pub kinematic_time_constant_s: f64,
    /// The tires' PAC2002 coefficients (the same tire on both axles, as in the reference).
    pub tire: TireParams,
}

impl Default for SingleTrackDriftParams {
    fn default() -> Self {
        SingleTrackDriftParams {
            cg_to_front_m: 0.15875,
            cg_to_rear_m: 0.17145,
            cg_height_m: 0.074,
            mass_kg: 3.74,
            yaw_inertia_kgm2: 0.04712,
            wheel_radius_m: 0.049,
            wheel_inertia_kgm2: 2.7e-4,
            brake_split_front: 0.5,
            drive_split_front: 0.5,
            accel_limit_mps2: 9.51,
            switch_speed_mps: 7.319,
            blend_speed_mps: 0.2,
            blend_width_mps: 0.05,
            kinematic_time_constant_s: 0.02,
            tire: TireParams::default(),
        }
    }
}

impl SingleTrackDriftParams {
    /// The parameters [`SingleTrackDriftParams::set`] takes. `friction` is the tires' peak
    /// lateral friction `mu_y = p_dy1`; setting it scales every tire force at every slip by the
    /// same factor (`p_dx1`, `p_kx1`, `p_ky1` with it), so the longitudinal peak stays
    /// `p_dx1 / p_dy1` (1.119) times it. `cornering_stiffness_per_rad` is CommonRoad's `C_S =
    /// -p_ky1 / p_dy1` (small-slip lateral force `mu C_S F_z alpha`, as in `single_track`) and
    /// `slip_stiffness` is `p_kx1 / p_dx1` (small-slip longitudinal force `mu_x C_x F_z s`).
    pub const OPTIONS: &'static [&'static str] = &[
        "friction",
        "cornering_stiffness_per_rad",
        "slip_stiffness",
        "cg_to_front_m",
        "cg_to_rear_m",
        "cg_height_m",
        "mass_kg",
        "yaw_inertia_kgm2",
        "wheel_radius_m",
        "wheel_inertia_kgm2",
        "brake_split_front",
        "drive_split_front",
        "accel_limit_mps2",
        "switch_speed_mps",
        "blend_speed_mps",
        "blend_width_mps",
        "kinematic_time_constant_s",
    ];

    /// The allowed range `[low, high]` of each parameter of [`SingleTrackDriftParams::OPTIONS`]
    /// and why: the span of small (1:10 to 1:5) cars and real tire-road pairs. Inside it the
    /// integrator keeps every state finite and bounded at 0.01 s (`tests/vehicle_drift.rs`
    /// drives every corner of the box of the parameters that set the stiffness and the load);
    /// its accuracy is measured at the default set.
    pub const BOUNDS: &'static [(&'static str, f64, f64, &'static str)] = &[
        (
            "friction",
            0.1,
            2.0,
            "tire-road friction from ice (0.1) to racing slicks (2)",
        ),
        (
            "cornering_stiffness_per_rad",
            2.0,
            50.0,
            "F1TENTH's identified linear tire has 4.7-5.5 per rad, the ADAMS tire 20.9",
        ),
        ("slip_stiffness", 2.0, 50.0, "the ADAMS tire has 19.0"),
        ("cg_to_front_m", 0.05, 1.0, "a small car"),
        ("cg_to_rear_m", 0.05, 1.0, "a small car"),
        (
            "cg_height_m",
            0.0,
            0.5,
            "a small car (and neither axle may lift, below)",
        ),
        (
            "mass_kg",
            1.0,
            50.0,
            "1:10 (3.74 kg) to 1:5 (15 kg) cars with margin",
        ),
        (
            "yaw_inertia_kgm2",
            0.005,
            5.0,
            "1:10 (0.047) to 1:5 (0.64) cars with margin",
        ),
        ("wheel_radius_m", 0.02, 0.2, "a small car"),
        (
            "wheel_inertia_kgm2",
            1e-5,
            1e-2,
            "a 1:10 axle has about 3e-4",
        ),
        ("brake_split_front", 0.0, 1.0, "a share"),
        ("drive_split_front", 0.0, 1.0, "a share"),
        ("accel_limit_mps2", 0.5, 30.0, "at most three times g"),
        ("switch_speed_mps", 0.5, 100.0, "a speed"),
        (
            "blend_speed_mps",
            0.1,
            2.0,
            "the tire model needs a blend below it; above 2 m/s it would hide the car's slip",
        ),
        (
            "blend_width_mps",
            0.02,
            0.5,
            "a blend over 0.04 m/s to 1 m/s",
        ),
        (
            "kinematic_time_constant_s",
            0.005,
            1.0,
            "relaxation of the kinematic states, from half a physics step to 1 s",
        ),
    ];

    /// Largest error of one step, per state (m, m, rad, m/s, rad, rad/s, rad, rad/s, rad/s, in
    /// CommonRoad's order), as ROS2's embedded first-order solution estimates it, before the
    /// step is split in two: one step changes the speed by 0.05 m/s, the yaw rate by 0.2 rad/s,
    /// the slip angle by 0.02 rad or a wheel by 5 rad/s (0.25 m/s of rim speed) more than its
    /// first-order estimate only when the tires' linearization over the step has broken down
    /// (a spin, a launch through the blend). The pose and steering are not checked: they
    /// follow from the others.
    pub const STEP_ERROR_SCALE: [f64; 9] = [
        f64::INFINITY,
        f64::INFINITY,
        f64::INFINITY,
        0.05,
        f64::INFINITY,
        0.2,
        0.02,
        5.0,
        5.0,
    ];

    /// Most halvings of a physics step (64 substeps of 0.16 ms at most).
    pub const MAX_HALVINGS: u32 = 6;

    fn slot(&mut self, name: &str) -> Option<&mut f64> {
        Some(match name {
            "cg_to_front_m" => &mut self.cg_to_front_m,
            "cg_to_rear_m" => &mut self.cg_to_rear_m,
            "cg_height_m" => &mut self.cg_height_m,
            "mass_kg" => &mut self.mass_kg,
            "yaw_inertia_kgm2" => &mut self.yaw_inertia_kgm2,
            "wheel_radius_m" => &mut self.wheel_radius_m,
            "wheel_inertia_kgm2" => &mut self.wheel_inertia_kgm2,
            "brake_split_front" => &mut self.brake_split_front,
            "drive_split_front" => &mut self.drive_split_front,
            "accel_limit_mps2" => &mut self.accel_limit_mps2,
            "switch_speed_mps" => &mut self.switch_speed_mps,
            "blend_speed_mps" => &mut self.blend_speed_mps,
            "blend_width_mps" => &mut self.blend_width_mps,
            "kinematic_time_constant_s" => &mut self.kinematic_time_constant_s,
            _ => return None,
        })
    }

    /// The value of parameter `name` (one of [`SingleTrackDriftParams::OPTIONS`]).
    pub fn get(&self, name: &str) -> Option<f64> {
        let t = &self.tire;
        Some(match name {
            "friction" => t.p_dy1,
            "cornering_stiffness_per_rad" => -t.p_ky1 / t.p_dy1,
            "slip_stiffness" => t.p_kx1 / t.p_dx1,
            _ => *self.clone().slot(name)?,
        })
    }

    /// Sets parameter `name` (one of [`SingleTrackDriftParams::OPTIONS`]) to `value` (ranges
    /// are checked by [`SingleTrackDriftParams::validate`]).
    ///
    /// # Errors
    /// [`SimError::Config`] when `name` is not a parameter (the error lists them).
    pub fn set(&mut self, name: &str, value: f64) -> Result<(), SimError> {
        let t = &mut self.tire;
        match name {
            "friction" => {
                let k = value / t.p_dy1;
                t.p_dy1 = value;
                t.p_dx1 *= k;
                t.p_kx1 *= k;
                t.p_ky1 *= k;
            }
            "cornering_stiffness_per_rad" => t.p_ky1 = -value * t.p_dy1,
            "slip_stiffness" => t.p_kx1 = value * t.p_dx1,
            _ => {
                *self.slot(name).ok_or_else(|| {
                    SimError::unknown("single_track_drift parameter", name, Self::OPTIONS)
                })? = value
            }
        }
        Ok(())
    }

    /// Every parameter as (name, value), in the order of [`SingleTrackDriftParams::OPTIONS`].
    pub fn values(&self) -> Vec<(&'static str, f64)> {
        Self::OPTIONS
            .iter()
            .map(|&n| (n, self.get(n).expect("every option has a value")))
            .collect()
    }

    /// The model's wheelbase `lf + lr`, meters.
    pub fn wheelbase_m(&self) -> f64 {
        self.cg_to_front_m + self.cg_to_rear_m
    }

    /// The wheel torque of an acceleration command `accel_mps2`, N m (all axles together):
    /// `m R_w a`, drive for `a > 0` and brake for `a < 0` (the reference's mapping).
    pub fn wheel_torque_nm(&self, accel_mps2: f64) -> f64 {
        self.mass_kg * self.wheel_radius_m * accel_mps2
    }

    /// The largest lateral acceleration the tires can give in a steady turn, m/s^2: the peak
    /// of the lateral magic formula, `mu_y g` (`p_dy1 g`; the longitudinal peak is higher).
    pub fn max_lateral_accel_mps2(&self) -> f64 {
        self.tire.p_dy1 * GRAVITY_MPS2
    }

    /// Checks every value against [`SingleTrackDriftParams::BOUNDS`] (a NaN is out of every
    /// range), the tire's shape coefficients (finite; `C` in `(0, 2]`, `E < 1`, positive
    /// slopes), and that neither axle lifts at `accel_limit_mps2`
    /// (`g lr > a_max h` and `g lf > a_max h`).
    ///
    /// # Errors
    /// [`SimError::Config`] naming the first value out of its range, or the axle that would
    /// lift.
    pub fn validate(&self) -> Result<(), SimError> {
        for &(name, lo, hi, why) in Self::BOUNDS {
            let x = self.get(name).expect("every bounded name is an option");
            // friction and the stiffnesses are read back from the tire's coefficients, a
            // rounding away from the value set: the bounds allow that much.
            let slack = 1e-12 * hi;
            if !(x >= lo - slack && x <= hi + slack) {
                return Err(SimError::Config(format!(
                    "single_track_drift {name} must be in [{lo}, {hi}] ({why}), got {x}"
                )));
            }
        }
        let t = &self.tire;
        let coefficients = [
            ("p_cx1", t.p_cx1),
            ("p_ex1", t.p_ex1),
            ("p_hx1", t.p_hx1),
            ("p_vx1", t.p_vx1),
            ("r_bx1", t.r_bx1),
            ("r_bx2", t.r_bx2),
            ("r_cx1", t.r_cx1),
            ("r_ex1", t.r_ex1),
            ("r_hx1", t.r_hx1),
            ("p_cy1", t.p_cy1),
            ("p_ey1", t.p_ey1),
            ("r_by1", t.r_by1),
            ("r_by2", t.r_by2),
            ("r_by3", t.r_by3),
            ("r_cy1", t.r_cy1),
            ("r_ey1", t.r_ey1),
            ("r_hy1", t.r_hy1),
            ("r_vy1", t.r_vy1),
            ("r_vy4", t.r_vy4),
            ("r_vy5", t.r_vy5),
            ("r_vy6", t.r_vy6),
        ];
        for (name, x) in coefficients {
            let ok = x.is_finite()
                && match name {
                    "p_cx1" | "p_cy1" | "r_cx1" | "r_cy1" => x > 0.0 && x <= 2.0,
                    "p_ex1" | "p_ey1" | "r_ex1" | "r_ey1" => x < 1.0,
                    "r_bx1" | "r_by1" => x > 0.0,
                    _ => true,
                };
            if !ok {
                return Err(SimError::Config(format!(
                    "single_track_drift tire {name} must be finite, a shape factor C in (0, 2], \
                     a curvature E below 1 and a slope r_b*1 positive; got {x}"
                )));
            }
        }
        let h = self.cg_height_m;
        let shift = self.accel_limit_mps2 * h;
        for (axle, arm, name) in [
            ("front", self.cg_to_rear_m, "cg_to_rear_m"),
            ("rear", self.cg_to_front_m, "cg_to_front_m"),
        ] {
            if GRAVITY_MPS2 * arm <= shift {
                return Err(SimError::Config(format!(
                    "single_track_drift cg_height_m {h} lifts the {axle} axle at accel_limit_mps2 \
                     {}: needs g * {name} > accel_limit_mps2 * cg_height_m",
                    self.accel_limit_mps2
                )));
            }
        }
        Ok(())
    }
}

/// The drift model's state in CommonRoad's order (reference point: the center of gravity),
/// over `f64` or, for the Jacobian, [`Dual`] numbers.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DriftState<T = f64> {
    /// Center-of-gravity x, meters.
    pub x: T,
    /// Center-of-gravity y, meters.
    pub y: T,
    /// Front-wheel steering angle, radians.
    pub steer: T,
    /// Speed of the center of gravity, m/s (>= 0).
    pub speed: T,
    /// Heading, radians (not wrapped here).
    pub yaw: T,
    /// Yaw rate, rad/s.
    pub yaw_rate: T,
    /// Slip angle at the center of gravity, radians.
    pub slip: T,
    /// Front axle spin rate, rad/s (>= 0).
    pub wheel_front: T,
    /// Rear axle spin rate, rad/s (>= 0).
    pub wheel_rear: T,
}

impl<T: Copy> DriftState<T> {
    /// As an array in CommonRoad's order.
    pub fn to_array(&self) -> [T; 9] {
        [
            self.x,
            self.y,
            self.steer,
            self.speed,
            self.yaw,
            self.yaw_rate,
            self.slip,
            self.wheel_front,
            self.wheel_rear,
        ]
    }

    /// From an array in CommonRoad's order.
    pub fn from_array(a: [T; 9]) -> DriftState<T> {
        DriftState {
            x: a[0],
            y: a[1],
            steer: a[2],
            speed: a[3],
            yaw: a[4],
            yaw_rate: a[5],
            slip: a[6],
            wheel_front: a[7],
            wheel_rear: a[8],
        }
    }
}

/// The blend weight on the tire model at speed `v`: CommonRoad's
/// `0.5 (tanh((v - v_s) / v_b) + 1)`, renormalized to be 0 at rest; exactly 1 from
/// `v_s + 20 v_b` (where `tanh` is 1 in double precision).
pub fn tire_weight<T: Real>(v: T, p: &SingleTrackDriftParams) -> T {
    let x = (v - p.blend_speed_mps) / p.blend_width_mps;
    if x.val() >= 20.0 {
        return T::cst(1.0);
    }
    let w0 = 0.5 * (-p.blend_speed_mps / p.blend_width_mps).tanh() + 0.5;
    (x.tanh() * 0.5 + (0.5 - w0)) / (1.0 - w0)
}

/// The right-hand side at `s` with the steering rate `steer_rate_radps` (already within the
/// steering constraint: the step applies it once) and the acceleration command `accel_mps2`
/// (CommonRoad's acceleration constraint is applied here, at the state's speed).
pub fn derivative<T: TireReal>(
    s: &DriftState<T>,
    steer_rate_radps: f64,
    accel_mps2: f64,
    p: &SingleTrackDriftParams,
    lim: &Limits,
) -> DriftState<T> {
    let a = limited_acceleration(
        s.speed.val(),
        accel_mps2,
        p.accel_limit_mps2,
        p.switch_speed_mps,
        lim,
    );
    let (sin_b, cos_b) = s.slip.sin_cos();
    let (sin_d, cos_d) = s.steer.sin_cos();
    let trig = Trig {
        sin_b,
        cos_b,
        sin_d,
        cos_d,
    };
    // The blend: each model is evaluated only where its weight is not zero.
    let w = tire_weight(s.speed, p);
    let zero = DriftState::from_array([T::cst(0.0); 9]);
    let dynamic = if w.val() > 0.0 {
        tire_model(s, &trig, steer_rate_radps, accel_mps2, a, p, lim)
    } else {
        zero
    };
    let wk = T::cst(1.0) - w;
    let kinematic = if wk.val() > 0.0 {
        kinematic_model(s, &trig, steer_rate_radps, a, p)
    } else {
        zero
    };
    let (sin_h, cos_h) = (s.slip + s.yaw).sin_cos();
    let blend = |d: T, k: T| w * d + wk * k;
    DriftState {
        x: s.speed * cos_h,
        y: s.speed * sin_h,
        steer: T::cst(steer_rate_radps),
        speed: blend(dynamic.speed, kinematic.speed),
        yaw: blend(dynamic.yaw, kinematic.yaw),
        yaw_rate: blend(dynamic.yaw_rate, kinematic.yaw_rate),
        slip: blend(dynamic.slip, kinematic.slip),
        wheel_front: blend(dynamic.wheel_front, kinematic.wheel_front),
        wheel_rear: blend(dynamic.wheel_rear, kinematic.wheel_rear),
    }
}

/// Sines and cosines of the slip angle and the steering angle.
struct Trig<T> {
    sin_b: T,
    cos_b: T,
    sin_d: T,
    cos_d: T,
}

/// The tire model's rates of the speed, yaw, yaw rate, slip and wheels (the pose and
/// steering fields are unused); `a` is the constrained acceleration command.
fn tire_model<T: TireReal>(
    s: &DriftState<T>,
    t: &Trig<T>,
    steer_rate_radps: f64,
    accel_mps2: f64,
    a: f64,
    p: &SingleTrackDriftParams,
    lim: &Limits,
) -> DriftState<T> {
    let _ = steer_rate_radps;
    let g = GRAVITY_MPS2;
    let (lf, lr) = (p.cg_to_front_m, p.cg_to_rear_m);
    let lwb = lf + lr;
    let (m, i_z, h) = (p.mass_kg, p.yaw_inertia_kgm2, p.cg_height_m);
    let (r_w, i_w) = (p.wheel_radius_m, p.wheel_inertia_kgm2);
    let v_min = 0.5 * p.blend_speed_mps;
    let (v, r) = (s.speed, s.yaw_rate);
    let (sin_b, cos_b, sin_d, cos_d) = (t.sin_b, t.cos_b, t.sin_d, t.cos_d);
    let moving = v.val() > v_min;
    // Axle velocities in the body frame (forward vx, left vy) and the front one in its wheel's.
    let vx = v * cos_b;
    let (vy_f, vy_r) = (v * sin_b + r * lf, v * sin_b - r * lr);
    let u_f = vx * cos_d + vy_f * sin_d;
    let lat_f = vy_f * cos_d - vx * sin_d;
    let zero = T::cst(0.0);
    let (alpha_f, alpha_r) = if moving {
        (lat_f.atan2(u_f.abs()), vy_r.atan2(vx.abs()))
    } else {
        (zero, zero)
    };
    let fz_f = m * (-a * h + g * lr) / lwb;
    let fz_r = m * (a * h + g * lf) / lwb;
    let s_f = (u_f - s.wheel_front * r_w) / u_f.abs().max_c(v_min);
    let s_r = (vx - s.wheel_rear * r_w) / vx.abs().max_c(v_min);
    let (fx_f, fy_f) = T::tire_forces(s_f, alpha_f, fz_f, &p.tire);
    let (fx_r, fy_r) = T::tire_forces(s_r, alpha_r, fz_r, &p.tire);
    let (front_torque, rear_torque) = if a > 0.0 {
        // The drive cannot push a wheel past the top speed: the acceleration constraint at
        // the faster of the car and the wheel's rim (the car's alone while the wheel rolls).
        let drive = |omega: T| {
            let rim = (omega * r_w).val().max(s.speed.val());
            let a =
                limited_acceleration(rim, accel_mps2, p.accel_limit_mps2, p.switch_speed_mps, lim);
            p.wheel_torque_nm(a)
        };
        (
            p.drive_split_front * drive(s.wheel_front),
            (1.0 - p.drive_split_front) * drive(s.wheel_rear),
        )
    } else {
        let torque = p.wheel_torque_nm(a);
        (
            p.brake_split_front * torque,
            (1.0 - p.brake_split_front) * torque,
        )
    };
    // sin and cos of (delta - beta).
    let sin_db = sin_d * cos_b - cos_d * sin_b;
    let cos_db = cos_d * cos_b + sin_d * sin_b;
    let d_v = (-fy_f * sin_db + fy_r * sin_b + fx_r * cos_b + fx_f * cos_db) / m;
    let dd_psi = (fy_f * cos_d * lf - fy_r * lr + fx_f * sin_d * lf) / i_z;
    let d_beta = if moving {
        -r + (fy_f * cos_db + fy_r * cos_b - fx_r * sin_b + fx_f * sin_db) / (v * m)
    } else {
        zero
    };
    let d_omega_f = if s.wheel_front.val() >= 0.0 {
        (fx_f * -r_w + front_torque) / i_w
    } else {
        zero
    };
    let d_omega_r = if s.wheel_rear.val() >= 0.0 {
        (fx_r * -r_w + rear_torque) / i_w
    } else {
        zero
    };
    DriftState {
        x: zero,
        y: zero,
        steer: zero,
        speed: d_v,
        yaw: r,
        yaw_rate: dd_psi,
        slip: d_beta,
        wheel_front: d_omega_f,
        wheel_rear: d_omega_r,
    }
}

/// The kinematic model at the center of gravity (pose and steering fields unused): its speed
/// follows the command `a`, its wheels roll, and its yaw rate and slip angle follow the
/// kinematic ones (relaxing to them with `tau_k`).
fn kinematic_model<T: Real>(
    s: &DriftState<T>,
    t: &Trig<T>,
    steer_rate_radps: f64,
    a: f64,
    p: &SingleTrackDriftParams,
) -> DriftState<T> {
    let (lf, lr) = (p.cg_to_front_m, p.cg_to_rear_m);
    let lwb = lf + lr;
    let (v, r, beta) = (s.speed, s.yaw_rate, s.slip);
    let (sin_b, cos_b, sin_d, cos_d) = (t.sin_b, t.cos_b, t.sin_d, t.cos_d);
    let sv = steer_rate_radps;
    let tau = p.kinematic_time_constant_s;
    let tan_d = sin_d / cos_d;
    let q = tan_d * (lr / lwb);
    let beta_k = q.atan();
    let cos_beta_k = T::cst(1.0) / (q * q + 1.0).sqrt();
    let yaw_rate_k = v * cos_beta_k * tan_d / lwb;
    let d_beta_k = T::cst(sv) / ((q * q + 1.0) * (cos_d * cos_d) * (lwb / lr));
    let dd_psi_k =
        (tan_d * cos_b * a - v * sin_b * d_beta_k * tan_d + v * cos_b * sv / (cos_d * cos_d)) / lwb;
    let wrap = |x: T| x - std::f64::consts::TAU * (x.val() / std::f64::consts::TAU).round();
    // The front wheel's forward speed: v cos(beta) cos(delta) + (v sin(beta) + lf r) sin(delta).
    let u_f = v * cos_b * cos_d + (v * sin_b + r * lf) * sin_d;
    let u_r = v * cos_b;
    let zero = T::cst(0.0);
    DriftState {
        x: zero,
        y: zero,
        steer: zero,
        speed: T::cst(a),
        yaw: yaw_rate_k,
        yaw_rate: dd_psi_k + (yaw_rate_k - r) / tau,
        slip: d_beta_k + wrap(beta_k - beta) / tau,
        wheel_front: (u_f.max_c(0.0) / p.wheel_radius_m - s.wheel_front.max_c(0.0)) / tau,
        wheel_rear: (u_r.max_c(0.0) / p.wheel_radius_m - s.wheel_rear.max_c(0.0)) / tau,
    }
}

/// Directions of the Jacobian: speed, yaw rate, slip angle, the two wheels, steering.
const DIRECTIONS: [usize; 6] = [3, 5, 6, 7, 8, 2];
/// The stiff block of the Jacobian (the first five directions) in CommonRoad's indices.
const STIFF: [usize; 5] = [3, 5, 6, 7, 8];
/// ROS2's `gamma`.
const GAMMA: f64 = 1.0 + std::f64::consts::FRAC_1_SQRT_2;

/// The right-hand side at `s` as an array, and its Jacobian's columns along [`DIRECTIONS`].
fn derivative_and_jacobian(
    s: &[f64; 9],
    steer_rate: f64,
    accel: f64,
    p: &SingleTrackDriftParams,
    lim: &Limits,
) -> ([f64; 9], [[f64; 6]; 9]) {
    let seeded: [Dual<6>; 9] =
        std::array::from_fn(|i| match DIRECTIONS.iter().position(|&k| k == i) {
            Some(k) => Dual::var(s[i], k),
            None => Dual::cst(s[i]),
        });
    let d = derivative(&DriftState::from_array(seeded), steer_rate, accel, p, lim).to_array();
    (d.map(|x| x.v), d.map(|x| x.d))
}

/// LU factors (partial pivoting) of the stiff block `I - gamma dt J_ss`.
struct Lu {
    a: [[f64; 5]; 5],
    perm: [usize; 5],
}

impl Lu {
    fn new(mut a: [[f64; 5]; 5]) -> Lu {
        let mut perm = [0, 1, 2, 3, 4];
        for c in 0..5 {
            let mut piv = c;
            for r in c + 1..5 {
                if a[r][c].abs() > a[piv][c].abs() {
                    piv = r;
                }
            }
            a.swap(c, piv);
            perm.swap(c, piv);
            for r in c + 1..5 {
                let f = a[r][c] / a[c][c];
                a[r][c] = f;
                for k in c + 1..5 {
                    a[r][k] -= f * a[c][k];
                }
            }
        }
        Lu { a, perm }
    }

    fn solve(&self, b: [f64; 5]) -> [f64; 5] {
        let mut x: [f64; 5] = std::array::from_fn(|i| b[self.perm[i]]);
        for r in 1..5 {
            for k in 0..r {
                x[r] -= self.a[r][k] * x[k];
            }
        }
        for r in (0..5).rev() {
            for k in r + 1..5 {
                x[r] -= self.a[r][k] * x[k];
            }
            x[r] /= self.a[r][r];
        }
        x
    }
}

/// Solves `(I - gamma dt J) k = b` for the structure of the drift model's Jacobian: only the
/// [`DIRECTIONS`] columns are nonzero, the steering row is zero (its rate is an input).
fn solve_w(lu: &Lu, jac: &[[f64; 6]; 9], gdt: f64, b: &[f64; 9]) -> [f64; 9] {
    let mut k = [0.0; 9];
    k[2] = b[2];
    let rhs: [f64; 5] = std::array::from_fn(|i| b[STIFF[i]] + gdt * jac[STIFF[i]][5] * k[2]);
    let ks = lu.solve(rhs);
    for (i, &row) in STIFF.iter().enumerate() {
        k[row] = ks[i];
    }
    for row in [0, 1, 4] {
        let mut acc = b[row] + gdt * jac[row][5] * k[2];
        for (i, &col) in STIFF.iter().enumerate() {
            acc += gdt * jac[row][i] * k[col];
        }
        k[row] = acc;
    }
    k
}

/// Bounds the drift model's state never leaves (the `state` observation's, too).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StateBound {
    /// Largest speed, m/s: twice the top speed (the servo never commands more than the top
    /// speed; the tires can overshoot it only slightly).
    pub speed_mps: f64,
    /// Largest yaw rate magnitude, rad/s: the yaw rate at which the car's rotational energy
    /// equals its kinetic energy at [`StateBound::speed_mps`], `speed_mps sqrt(m / I_z)` (a
    /// spin converts speed into yaw, and friction only takes energy away).
    pub yaw_rate_radps: f64,
    /// Largest wheel spin rate, rad/s: a rim speed of 20 times the top speed (a wheel spinning
    /// up under full drive torque on no grip).
    pub wheel_radps: f64,
}

/// The [`StateBound`] of a car with `vehicle`'s limits and the drift model's `p`.
pub fn state_bound(vehicle: &VehicleParams, p: &SingleTrackDriftParams) -> StateBound {
    let speed = 2.0 * vehicle.max_speed_mps as f64;
    StateBound {
        speed_mps: speed,
        yaw_rate_radps: speed * (p.mass_kg / p.yaw_inertia_kgm2).sqrt(),
        wheel_radps: 10.0 * speed / p.wheel_radius_m,
    }
}

/// The state after a step, kept within `b`: speed and wheel spin at least 0 and at most their
/// bounds, the yaw rate within its bound, the slip angle wrapped into `(-pi, pi]`.
fn project(mut y: [f64; 9], b: &StateBound) -> [f64; 9] {
    y[3] = y[3].clamp(0.0, b.speed_mps);
    y[5] = y[5].clamp(-b.yaw_rate_radps, b.yaw_rate_radps);
    y[6] = wrap_angle(y[6]);
    y[7] = y[7].clamp(0.0, b.wheel_radps);
    y[8] = y[8].clamp(0.0, b.wheel_radps);
    y
}

/// One ROS2 step of `dt_s` from `y`: the new state and its error estimate relative to
/// [`SingleTrackDriftParams::STEP_ERROR_SCALE`] (above 1: too large; infinite if not finite).
fn ros2(
    y: &[f64; 9],
    steer_rate: f64,
    accel: f64,
    p: &SingleTrackDriftParams,
    lim: &Limits,
    dt_s: f64,
) -> ([f64; 9], f64) {
    let (f0, jac) = derivative_and_jacobian(y, steer_rate, accel, p, lim);
    let gdt = GAMMA * dt_s;
    let w: [[f64; 5]; 5] = std::array::from_fn(|i| {
        std::array::from_fn(|k| f64::from(i == k) - gdt * jac[STIFF[i]][k])
    });
    let lu = Lu::new(w);
    let k1 = solve_w(&lu, &jac, gdt, &f0);
    let y1: [f64; 9] = std::array::from_fn(|i| y[i] + dt_s * k1[i]);
    let f1 = derivative(&DriftState::from_array(y1), steer_rate, accel, p, lim).to_array();
    let b2: [f64; 9] = std::array::from_fn(|i| f1[i] - 2.0 * k1[i]);
    let k2 = solve_w(&lu, &jac, gdt, &b2);
    let next: [f64; 9] = std::array::from_fn(|i| y[i] + dt_s * (1.5 * k1[i] + 0.5 * k2[i]));
    let mut err = 0.0f64;
    for i in 0..9 {
        err = err.max(
            (0.5 * dt_s * (k1[i] + k2[i]) / SingleTrackDriftParams::STEP_ERROR_SCALE[i]).abs(),
        );
    }
    if !next.iter().all(|x| x.is_finite()) || err.is_nan() {
        err = f64::INFINITY;
    }
    (next, err)
}

/// Advances `y` by `dt_s` with ROS2, halving the step while its error estimate is too large.
#[allow(clippy::too_many_arguments)]
fn integrate(
    y: &[f64; 9],
    steer_rate: f64,
    accel: f64,
    p: &SingleTrackDriftParams,
    lim: &Limits,
    bound: &StateBound,
    dt_s: f64,
    halvings: u32,
) -> [f64; 9] {
    let (next, err) = ros2(y, steer_rate, accel, p, lim, dt_s);
    if err <= 1.0 || halvings >= SingleTrackDriftParams::MAX_HALVINGS {
        return project(next, bound);
    }
    let half = integrate(
        y,
        steer_rate,
        accel,
        p,
        lim,
        bound,
        0.5 * dt_s,
        halvings + 1,
    );
    integrate(
        &half,
        steer_rate,
        accel,
        p,
        lim,
        bound,
        0.5 * dt_s,
        halvings + 1,
    )
}

/// The car's drift state (its rear-axle pose moved `lr` ahead to the center of gravity).
pub fn state_of(car: &CarState, p: &SingleTrackDriftParams) -> DriftState {
    let (sin_y, cos_y) = car.yaw.sin_cos();
    DriftState {
        x: car.x + p.cg_to_rear_m * cos_y,
        y: car.y + p.cg_to_rear_m * sin_y,
        steer: car.steer,
        speed: car.speed,
        yaw: car.yaw,
        yaw_rate: car.yaw_rate,
        slip: car.slip,
        wheel_front: car.wheel_speed_front_radps,
        wheel_rear: car.wheel_speed_rear_radps,
    }
}

/// The car state of a drift state (rear-axle reference, yaw wrapped to `(-pi, pi]`).
pub fn car_of(s: &DriftState, p: &SingleTrackDriftParams) -> CarState {
    let (sin_y, cos_y) = s.yaw.sin_cos();
    CarState {
        x: s.x - p.cg_to_rear_m * cos_y,
        y: s.y - p.cg_to_rear_m * sin_y,
        yaw: wrap_angle(s.yaw),
        speed: s.speed,
        steer: s.steer,
        yaw_rate: s.yaw_rate,
        slip: s.slip,
        wheel_speed_front_radps: s.wheel_front,
        wheel_speed_rear_radps: s.wheel_rear,
    }
}

/// One physics step of `dt_s` seconds of the model from `s` under the servo input `u`
/// (steering constraint applied once, then the adaptive ROS2 step), within `bound`.
pub fn step_state(
    s: &DriftState,
    u: Input,
    p: &SingleTrackDriftParams,
    lim: &Limits,
    bound: &StateBound,
    dt_s: f64,
) -> DriftState {
    let sv = steering_constraint(s.steer, u.steer_rate_radps, lim);
    let y = integrate(&s.to_array(), sv, u.accel_mps2, p, lim, bound, dt_s, 0);
    DriftState::from_array(y)
}

/// Advances `car` one physics step of `dt_s` seconds under `control` (already clipped).
pub fn step(
    car: &mut CarState,
    control: Control,
    params: &VehicleParams,
    p: &SingleTrackDriftParams,
    dt_s: f64,
) {
    let u = servo_input(car, control, params, dt_s);
    let bound = state_bound(params, p);
    let next = step_state(&state_of(car, p), u, p, &Limits::of(params), &bound, dt_s);
    *car = car_of(&next, p);
}
