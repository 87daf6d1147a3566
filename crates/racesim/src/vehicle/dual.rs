//! Forward-mode automatic differentiation: the numbers the drift model's right-hand side is
//! written over, so that one implementation gives both its value ([`f64`]) and its exact
//! Jacobian ([`Dual`]) for the implicit integrator.
//!
//! A [`Dual<N>`] is `value + sum_k d[k] eps_k` with `eps_j eps_k = 0`: every operation
//! applies the chain rule to the `N` partial derivatives it carries. Branches (`max`, `abs`,
//! comparisons) follow the value, so a piecewise formula differentiates the piece it is on.

use std::ops::{Add, Div, Mul, Neg, Sub};

/// A real number the drift model's formulas are written over: [`f64`] or [`Dual`].
pub trait Real:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + Add<f64, Output = Self>
    + Sub<f64, Output = Self>
    + Mul<f64, Output = Self>
    + Div<f64, Output = Self>
{
    /// A constant (all derivatives 0).
    fn cst(x: f64) -> Self;
    /// The value.
    fn val(self) -> f64;
    /// Sine and cosine.
    fn sin_cos(self) -> (Self, Self);
    /// Sine.
    fn sin(self) -> Self {
        self.sin_cos().0
    }
    /// Cosine.
    fn cos(self) -> Self {
        self.sin_cos().1
    }
    /// Tangent.
    fn tan(self) -> Self;
    /// Arc tangent.
    fn atan(self) -> Self;
    /// Four-quadrant arc tangent of `self / x`.
    fn atan2(self, x: Self) -> Self;
    /// Hyperbolic tangent.
    fn tanh(self) -> Self;
    /// Square root (of a positive number).
    fn sqrt(self) -> Self;
    /// Absolute value (the derivative's sign follows the value's; +1 at 0).
    fn abs(self) -> Self {
        if self.val() < 0.0 {
            -self
        } else {
            self
        }
    }
    /// The larger of `self` and the constant `c` (`self` on a tie).
    fn max_c(self, c: f64) -> Self {
        if self.val() >= c {
            self
        } else {
            Self::cst(c)
        }
    }
}

impl Real for f64 {
    fn cst(x: f64) -> f64 {
        x
    }
    fn val(self) -> f64 {
        self
    }
    fn sin_cos(self) -> (f64, f64) {
        f64::sin_cos(self)
    }
    fn sin(self) -> f64 {
        f64::sin(self)
    }
    fn cos(self) -> f64 {
        f64::cos(self)
    }
    fn tan(self) -> f64 {
        f64::tan(self)
    }
    fn atan(self) -> f64 {
        f64::atan(self)
    }
    fn atan2(self, x: f64) -> f64 {
        f64::atan2(self, x)
    }
    fn tanh(self) -> f64 {
        f64::tanh(self)
    }
    fn sqrt(self) -> f64 {
        f64::sqrt(self)
    }
    fn abs(self) -> f64 {
        f64::abs(self)
    }
    fn max_c(self, c: f64) -> f64 {
        if self >= c {
            self
        } else {
            c
        }
    }
}

/// A value with its partial derivatives along `N` directions.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dual<const N: usize> {
    /// The value.
    pub v: f64,
    /// The partial derivatives.
    pub d: [f64; N],
}

impl<const N: usize> Dual<N> {
    /// The independent variable `k` (derivative 1 along direction `k`) at `value`.
    pub fn var(value: f64, k: usize) -> Self {
        let mut d = [0.0; N];
        d[k] = 1.0;
        Dual { v: value, d }
    }

    /// `f(self)` with `f'(self) = slope`.
    #[inline]
    fn chain(self, value: f64, slope: f64) -> Self {
        Dual {
            v: value,
            d: self.d.map(|x| slope * x),
        }
    }
}

impl<const N: usize> Add for Dual<N> {
    type Output = Self;
    #[inline]
    fn add(self, o: Self) -> Self {
        Dual {
            v: self.v + o.v,
            d: std::array::from_fn(|k| self.d[k] + o.d[k]),
        }
    }
}

impl<const N: usize> Sub for Dual<N> {
    type Output = Self;
    #[inline]
    fn sub(self, o: Self) -> Self {
        Dual {
            v: self.v - o.v,
            d: std::array::from_fn(|k| self.d[k] - o.d[k]),
        }
    }
}

// The product and quotient rules add and subtract: not a typo for the operator.
#[allow(clippy::suspicious_arithmetic_impl)]
impl<const N: usize> Mul for Dual<N> {
    type Output = Self;
    #[inline]
    fn mul(self, o: Self) -> Self {
        Dual {
            v: self.v * o.v,
            d: std::array::from_fn(|k| self.d[k] * o.v + self.v * o.d[k]),
        }
    }
}

#[allow(clippy::suspicious_arithmetic_impl)]
impl<const N: usize> Div for Dual<N> {
    type Output = Self;
    #[inline]
    fn div(self, o: Self) -> Self {
        let q = self.v / o.v;
        Dual {
            v: q,
            d: std::array::from_fn(|k| (self.d[k] - q * o.d[k]) / o.v),
        }
    }
}

impl<const N: usize> Neg for Dual<N> {
    type Output = Self;
    #[inline]
    fn neg(self) -> Self {
        Dual {
            v: -self.v,
            d: self.d.map(|x| -x),
        }
    }
}

impl<const N: usize> Add<f64> for Dual<N> {
    type Output = Self;
    #[inline]
    fn add(self, c: f64) -> Self {
        Dual {
            v: self.v + c,
            d: self.d,
        }
    }
}

impl<const N: usize> Sub<f64> for Dual<N> {
    type Output = Self;
    #[inline]
    fn sub(self, c: f64) -> Self {
        Dual {
            v: self.v - c,
            d: self.d,
        }
    }
}

impl<const N: usize> Mul<f64> for Dual<N> {
    type Output = Self;
    #[inline]
    fn mul(self, c: f64) -> Self {
        Dual {
            v: self.v * c,
            d: self.d.map(|x| x * c),
        }
    }
}

impl<const N: usize> Div<f64> for Dual<N> {
    type Output = Self;
    #[inline]
    fn div(self, c: f64) -> Self {
        Dual {
            v: self.v / c,
            d: self.d.map(|x| x / c),
        }
    }
}

impl<const N: usize> Real for Dual<N> {
    fn cst(x: f64) -> Self {
        Dual { v: x, d: [0.0; N] }
    }
    fn val(self) -> f64 {
        self.v
    }
    fn sin_cos(self) -> (Self, Self) {
        let (s, c) = self.v.sin_cos();
        (self.chain(s, c), self.chain(c, -s))
    }
    fn tan(self) -> Self {
        let t = self.v.tan();
        self.chain(t, 1.0 + t * t)
    }
    fn atan(self) -> Self {
        self.chain(self.v.atan(), 1.0 / (1.0 + self.v * self.v))
    }
    fn atan2(self, x: Self) -> Self {
        // d atan2(y, x) = (x dy - y dx) / (x^2 + y^2); 0 at the origin.
        let r2 = x.v * x.v + self.v * self.v;
        let inv = if r2 > 0.0 { 1.0 / r2 } else { 0.0 };
        Dual {
            v: self.v.atan2(x.v),
            d: std::array::from_fn(|k| (x.v * self.d[k] - self.v * x.d[k]) * inv),
        }
    }
    fn tanh(self) -> Self {
        let t = self.v.tanh();
        self.chain(t, 1.0 - t * t)
    }
    fn sqrt(self) -> Self {
        let s = self.v.sqrt();
        self.chain(s, 0.5 / s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A formula over every operation, differentiated by duals and by central differences.
    fn formula<T: Real>(x: T, y: T) -> T {
        let (s, c) = (x * y).sin_cos();
        let a = (x / (y + 2.0)).atan() + y.atan2(x - 0.3) + (x * 0.5).tanh();
        let b = (x * x + 1.0).sqrt() * (y * 0.2).tan() - (x - y).abs() + x.max_c(0.1);
        s * a - c / (b + 3.0) + -x * 2.0
    }

    #[test]
    fn dual_derivatives_match_central_differences() {
        for &(x, y) in &[(0.7, -0.4), (-1.3, 0.9), (2.2, 1.7), (0.05, -2.5)] {
            let d = formula(Dual::<2>::var(x, 0), Dual::<2>::var(y, 1));
            assert_eq!(
                d.v,
                formula(x, y),
                "the value is the f64 formula's, bit for bit"
            );
            let h = 1e-6;
            let dx = (formula(x + h, y) - formula(x - h, y)) / (2.0 * h);
            let dy = (formula(x, y + h) - formula(x, y - h)) / (2.0 * h);
            assert!(
                (d.d[0] - dx).abs() < 1e-6 * dx.abs().max(1.0),
                "{x} {y}: {} vs {dx}",
                d.d[0]
            );
            assert!(
                (d.d[1] - dy).abs() < 1e-6 * dy.abs().max(1.0),
                "{x} {y}: {} vs {dy}",
                d.d[1]
            );
        }
    }
}
