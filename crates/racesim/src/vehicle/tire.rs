//! The Pacejka magic-formula tire (PAC2002, no camber, no turn slip) of the single-track drift
//! model: pure-slip longitudinal and lateral forces and their combined-slip reductions.
//!
//! A port of `vehiclemodels.utils.tire_model` in `commonroad-vehicle-models` 3.0.2
//! (`formula_longitudinal`, `formula_lateral`, `formula_longitudinal_comb`,
//! `formula_lateral_comb`), with the camber angle the single-track model passes (0) folded in:
//! every camber term (`p_dx3`, `p_dy3`, `p_hy1`/`p_hy3`, `p_vy1`/`p_vy3`, `r_vy3`) is multiplied
//! by the camber or by its sign and vanishes, so those coefficients are not kept. All scaling
//! factors `lambda` are 1, as in the reference. With `x` the shifted slip, `B`, `C`, `D`, `E`
//! the stiffness, shape, peak and curvature factors, the magic formula is
//!
//! ```text
//! F = D sin(C atan(B x - E (B x - atan(B x))))
//! ```
//!
//! and the combined-slip reductions are the same shape with `cos`, normalized to 1 at zero
//! slip of the other kind (Pacejka, "Tire and Vehicle Dynamics", 2012, section 4.3.2).
//!
//! Sign conventions are the reference's: the longitudinal slip `s = 1 - R omega / u` is
//! positive when braking and its pure-slip force is evaluated at `kappa = -s`; the slip angle
//! `alpha` of the single-track drift model is the negative of the usual one, and `p_ky1 < 0`
//! turns it into a force toward the inside of the turn. `cos(atan(x))` is computed as
//! `1 / sqrt(1 + x^2)` (the same number, without two transcendental calls). Written over
//! [`Real`], so the implicit integrator differentiates the same code it evaluates.

use crate::vehicle::dual::{Dual, Real};

/// PAC2002 coefficients (dimensionless) of one tire; the default is the ADAMS handbook set
/// that `commonroad-vehicle-models` 3.0.2 ships (`parameters/parameters_tire.yaml`).
#[derive(Clone, Debug, PartialEq)]
pub struct TireParams {
    /// Shape factor `C_x` of the longitudinal force.
    pub p_cx1: f64,
    /// Longitudinal friction `mu_x` at the nominal load (the peak of `F_x / F_z`).
    pub p_dx1: f64,
    /// Longitudinal curvature `E_x`.
    pub p_ex1: f64,
    /// Longitudinal slip stiffness `K_x / F_z` (per unit slip).
    pub p_kx1: f64,
    /// Horizontal shift `S_hx` of the longitudinal slip.
    pub p_hx1: f64,
    /// Vertical shift `S_vx / F_z`. The reference adds `S_vx` inside the sine rather than to
    /// the force (`D sin(C atan(..) + S_vx)`); this port does the same.
    pub p_vx1: f64,
    /// Slope factor of the combined-slip reduction of `F_x`.
    pub r_bx1: f64,
    /// Variation of that slope with the longitudinal slip.
    pub r_bx2: f64,
    /// Shape factor of the combined-slip reduction of `F_x`.
    pub r_cx1: f64,
    /// Curvature factor of the combined-slip reduction of `F_x`.
    pub r_ex1: f64,
    /// Slip-angle shift of the combined-slip reduction of `F_x`.
    pub r_hx1: f64,
    /// Shape factor `C_y` of the lateral force.
    pub p_cy1: f64,
    /// Lateral friction `mu_y` (the peak of `F_y / F_z`).
    pub p_dy1: f64,
    /// Lateral curvature `E_y`.
    pub p_ey1: f64,
    /// Cornering stiffness `K_y / F_z` (per radian; negative in the reference's convention).
    pub p_ky1: f64,
    /// Slope factor of the combined-slip reduction of `F_y`.
    pub r_by1: f64,
    /// Variation of that slope with the slip angle.
    pub r_by2: f64,
    /// Slip-angle shift in that slope.
    pub r_by3: f64,
    /// Shape factor of the combined-slip reduction of `F_y`.
    pub r_cy1: f64,
    /// Curvature factor of the combined-slip reduction of `F_y`.
    pub r_ey1: f64,
    /// Longitudinal-slip shift of the combined-slip reduction of `F_y`.
    pub r_hy1: f64,
    /// Slip-induced side force `S_vyk / (mu_y F_z)`.
    pub r_vy1: f64,
    /// Variation of that side force with the slip angle.
    pub r_vy4: f64,
    /// Variation of that side force with the longitudinal slip.
    pub r_vy5: f64,
    /// Variation of that side force with `atan` of the longitudinal slip.
    pub r_vy6: f64,
}

impl Default for TireParams {
    fn default() -> Self {
        TireParams {
            p_cx1: 1.6411,
            p_dx1: 1.1739,
            p_ex1: 0.46403,
            p_kx1: 22.303,
            p_hx1: 0.0012297,
            p_vx1: -8.8098e-06,
            r_bx1: 13.276,
            r_bx2: -13.778,
            r_cx1: 1.2568,
            r_ex1: 0.65225,
            r_hx1: 0.0050722,
            p_cy1: 1.3507,
            p_dy1: 1.0489,
            p_ey1: -0.0074722,
            p_ky1: -21.92,
            r_by1: 7.1433,
            r_by2: 9.1916,
            r_by3: -0.027856,
            r_cy1: 1.0719,
            r_ey1: -0.27572,
            r_hy1: 5.7448e-06,
            r_vy1: -0.027825,
            r_vy4: 12.12,
            r_vy5: 1.9,
            r_vy6: -10.704,
        }
    }
}

/// `atan(B x - E (B x - atan(B x)))`, the magic formula's inner angle.
#[inline]
fn inner<T: Real>(b: T, e: f64, x: T) -> T {
    let bx = b * x;
    (bx - (bx - bx.atan()) * e).atan()
}

/// Below this argument the normalizer's Taylor series of `atan` (to `x^17`) and `cos` (to
/// `x^14`, at twice the argument) are exact to rounding: their first omitted terms are below
/// 1e-17 of the result.
const SERIES_BELOW: f64 = 0.1;

/// `atan(x)` for `|x| <= SERIES_BELOW` (Horner).
#[inline]
fn atan_series<T: Real>(x: T) -> T {
    let x2 = x * x;
    let mut acc = T::cst(1.0 / 17.0);
    for k in (0..8).rev() {
        let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
        acc = acc * x2 + sign / (2 * k + 1) as f64;
    }
    x * acc
}

/// `cos(x)` for `|x| <= 2 SERIES_BELOW` (Horner).
#[inline]
fn cos_series<T: Real>(x: T) -> T {
    const INV_FACT: [f64; 8] = [
        1.0,
        -1.0 / 2.0,
        1.0 / 24.0,
        -1.0 / 720.0,
        1.0 / 40_320.0,
        -1.0 / 3_628_800.0,
        1.0 / 479_001_600.0,
        -1.0 / 87_178_291_200.0,
    ];
    let x2 = x * x;
    let mut acc = T::cst(INV_FACT[7]);
    for &c in INV_FACT[..7].iter().rev() {
        acc = acc * x2 + c;
    }
    acc
}

/// `cos(C atan(B S - E (B S - atan(B S))))`: the combined-slip normalizer at the shift `S`, by
/// the series where `B S` is small (with the ADAMS set: always, `B S` below 0.07), else by
/// `libm`. The shifts are small by design, so this saves three transcendental calls a tire.
#[inline]
fn normalizer<T: Real>(b: T, c: f64, e: f64, shift: f64) -> T {
    let bs = b * shift;
    if bs.val().abs() <= SERIES_BELOW {
        let inner = bs - (bs - atan_series(bs)) * e;
        if inner.val().abs() <= SERIES_BELOW {
            return cos_series(atan_series(inner) * c);
        }
    }
    (inner(b, e, T::cst(shift)) * c).cos()
}

/// `cos(atan(x))`.
#[inline]
fn cos_atan<T: Real>(x: T) -> T {
    T::cst(1.0) / (x * x + 1.0).sqrt()
}

/// Pure-slip longitudinal force, N, at longitudinal slip `s` (positive braking) and normal
/// load `fz_n` (> 0): the reference's `formula_longitudinal(s, 0, F_z)`.
pub fn longitudinal<T: Real>(s: T, fz_n: f64, p: &TireParams) -> T {
    let kappa_x = -s + p.p_hx1;
    let s_vx = fz_n * p.p_vx1;
    let d_x = p.p_dx1 * fz_n;
    let b_x = fz_n * p.p_kx1 / (p.p_cx1 * d_x);
    (inner(T::cst(b_x), p.p_ex1, kappa_x) * p.p_cx1 + s_vx).sin() * d_x
}

/// Pure-slip lateral force, N, at slip angle `alpha` (the reference's sign) and normal load
/// `fz_n` (> 0): the reference's `formula_lateral(alpha, 0, F_z)[0]` (its friction
/// `mu_y` is [`TireParams::p_dy1`] at zero camber).
pub fn lateral<T: Real>(alpha: T, fz_n: f64, p: &TireParams) -> T {
    let d_y = p.p_dy1 * fz_n;
    let b_y = fz_n * p.p_ky1 / (p.p_cy1 * d_y);
    (inner(T::cst(b_y), p.p_ey1, alpha) * p.p_cy1).sin() * d_y
}

/// Longitudinal force under combined slip, N: the pure-slip force `f0x_n` (from
/// [`longitudinal`] at the same `s`) reduced by the slip angle `alpha`; the reference's
/// `formula_longitudinal_comb(s, alpha, F0_x)`.
pub fn longitudinal_combined<T: Real>(s: T, alpha: T, f0x_n: T, p: &TireParams) -> T {
    let alpha_s = alpha + p.r_hx1;
    let b = cos_atan(s * p.r_bx2) * p.r_bx1;
    let d = f0x_n / normalizer(b, p.r_cx1, p.r_ex1, p.r_hx1);
    d * (inner(b, p.r_ex1, alpha_s) * p.r_cx1).cos()
}

/// Lateral force under combined slip, N: the pure-slip force `f0y_n` (from [`lateral`] at the
/// same `alpha` and load) reduced by the longitudinal slip `s`, plus the slip-induced side
/// force; the reference's `formula_lateral_comb(s, alpha, 0, mu_y, F_z, F0_y)`.
pub fn lateral_combined<T: Real>(s: T, alpha: T, fz_n: f64, f0y_n: T, p: &TireParams) -> T {
    let kappa_s = s + p.r_hy1;
    let b = cos_atan((alpha - p.r_by3) * p.r_by2) * p.r_by1;
    let d = f0y_n / normalizer(b, p.r_cy1, p.r_ey1, p.r_hy1);
    let d_vyk = cos_atan(alpha * p.r_vy4) * (p.p_dy1 * fz_n * p.r_vy1);
    let s_vyk = d_vyk * ((s * p.r_vy6).atan() * p.r_vy5).sin();
    d * (inner(b, p.r_ey1, kappa_s) * p.r_cy1).cos() + s_vyk
}

/// An axle's combined-slip forces `(F_x, F_y)`, N, at longitudinal slip `s`, slip angle
/// `alpha` and normal load `fz_n`: [`longitudinal_combined`] and [`lateral_combined`] of the
/// pure-slip forces.
pub fn forces<T: Real>(s: T, alpha: T, fz_n: f64, p: &TireParams) -> (T, T) {
    let f0x = longitudinal(s, fz_n, p);
    let f0y = lateral(alpha, fz_n, p);
    (
        longitudinal_combined(s, alpha, f0x, p),
        lateral_combined(s, alpha, fz_n, f0y, p),
    )
}

/// The numbers the drift model evaluates its tires with: [`forces`] for `f64`; for [`Dual`]
/// numbers the same forces differentiated along the two slips only and lifted to the `N`
/// directions by the chain rule (`dF = dF/ds ds + dF/dalpha dalpha`), the same derivatives
/// for a third of the arithmetic of carrying all `N` through the formulas.
pub trait TireReal: Real {
    /// [`forces`] at `s`, `alpha`.
    fn tire_forces(s: Self, alpha: Self, fz_n: f64, p: &TireParams) -> (Self, Self);
}

impl TireReal for f64 {
    fn tire_forces(s: f64, alpha: f64, fz_n: f64, p: &TireParams) -> (f64, f64) {
        forces(s, alpha, fz_n, p)
    }
}

impl<const N: usize> TireReal for Dual<N> {
    fn tire_forces(s: Self, alpha: Self, fz_n: f64, p: &TireParams) -> (Self, Self) {
        let (fx, fy) = forces(Dual::<2>::var(s.v, 0), Dual::<2>::var(alpha.v, 1), fz_n, p);
        let lift = |f: Dual<2>| Dual {
            v: f.v,
            d: std::array::from_fn(|k| f.d[0] * s.d[k] + f.d[1] * alpha.d[k]),
        };
        (lift(fx), lift(fy))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_normalizers_series_is_libms_value_to_rounding() {
        let p = TireParams::default();
        for k in 0..=200 {
            // Every slope factor the combined formulas can give: 0 to r_bx1 (and r_by1).
            let b = p.r_bx1 * k as f64 / 200.0;
            for (c, e, shift) in [
                (p.r_cx1, p.r_ex1, p.r_hx1),
                (p.r_cy1, p.r_ey1, p.r_hy1),
                (1.9, 0.9, SERIES_BELOW / p.r_bx1),
            ] {
                let series = normalizer(b, c, e, shift);
                let libm = (inner(b, e, shift) * c).cos();
                assert!(
                    (series - libm).abs() <= 2e-16,
                    "b {b} shift {shift}: {series} vs {libm}"
                );
            }
        }
    }

    #[test]
    fn lifted_dual_forces_are_the_full_duals() {
        let p = TireParams::default();
        for (s, alpha) in [(0.05, -0.1), (-0.3, 0.4), (0.9, 0.02), (0.0, 0.0)] {
            let full = forces(
                Dual::<3>::var(s, 0) * 2.0,
                Dual::<3>::var(alpha, 1) * 1.5,
                17.0,
                &p,
            );
            let lifted = Dual::<3>::tire_forces(
                Dual::<3>::var(s, 0) * 2.0,
                Dual::<3>::var(alpha, 1) * 1.5,
                17.0,
                &p,
            );
            for (a, b) in [(full.0, lifted.0), (full.1, lifted.1)] {
                assert_eq!(a.v, b.v);
                for k in 0..3 {
                    assert!(
                        (a.d[k] - b.d[k]).abs() <= 1e-9 * a.d[k].abs().max(1.0),
                        "{a:?} vs {b:?}"
                    );
                }
            }
        }
    }
}
