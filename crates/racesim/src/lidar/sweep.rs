//! The portable sweep: every run's bounding circle seen from the sensor, the runs that
//! can still change the scan swept segment by segment into the fan of rays, with the
//! exact perp-dot test per ray. `avx2.rs` does the same operations with intrinsics.

use super::runs::{Run, PIECE_SEGMENTS};
use super::Lidar;
use std::f32::consts::{FRAC_PI_2, PI};

/// Vertices (and segments) per lane of the sweep's first two passes.
pub(super) const VLANES: usize = 8;

/// Rays per lane of [`hit_rays`].
const LANES: usize = 8;

/// Vertices processed per block of the sweep (stack scratch, no allocation): a
/// multiple of [`VLANES`] that holds a whole run piece ([`PIECE_SEGMENTS`] + 1
/// vertices) or an obstacle (5), so runs are never split.
pub(super) const BLOCK: usize = (PIECE_SEGMENTS + 1).div_ceil(VLANES) * VLANES;

/// Upper bound on the error of [`atan2_approx`], radians (measured ~1e-6 rad).
const ATAN_ERR_RAD: f32 = 1e-4;

/// Widening of every ray interval (segment or run), in ray units, for `num_rays`
/// rays `inv_step` rays per radian apart and one turn = `period_u` rays.
///
/// Why it never drops a ray the exact test could hit: [`hit_one`] reports a hit
/// only when the f32 side values `sa`, `sb` of the two endpoints are not of the
/// same strict sign. A sign computed in f32 differs from the exact sign of the
/// rounded inputs only when the angle between the ray and the endpoint is below
/// ~2^-22 rad, and the ray's f32 direction is within ~1e-7 rad of
/// `ray_angle(k)`, itself within a few f32 ulps of pi (~1e-6 rad) of the exact
/// `k * step - fov / 2`: together far below `ANGLE_SLACK_RAD`. So a hit ray lies
/// in the endpoints' exact angular interval widened by that slack on each side.
/// Each endpoint's ray coordinate `u` is off by at most `ATAN_ERR_RAD` (the fast
/// `atan2`) times `inv_step`, plus the f32 rounding of a handful of operations on
/// values below `period_u + num_rays`, each at most 2^-24 of it relative:
/// `U_SLACK_REL` covers that with two orders of magnitude to spare.
/// For 1080 rays over 270 deg this is ~0.05 rays (was a full ray).
pub(super) fn margin_rays(num_rays: usize, inv_step: f32, period_u: f32) -> f32 {
    const ANGLE_SLACK_RAD: f32 = 1e-5;
    const U_SLACK_REL: f32 = 1e-5;
    (ATAN_ERR_RAD + ANGLE_SLACK_RAD) * inv_step + U_SLACK_REL * (period_u + num_rays as f32)
}

/// Per-scan sensor frame: origin, rotation into the frame.
#[derive(Clone, Copy)]
pub(super) struct Frame {
    pub(super) ox: f32,
    pub(super) oy: f32,
    pub(super) c: f32,
    pub(super) s: f32,
}

/// A lane of runs' bounding circles seen from the sensor: whether the sensor may
/// be inside each, its nearest distance (meters) and its widened ray interval `[a, b]`.
struct RunViews {
    inside: [bool; VLANES],
    dmin: [f32; VLANES],
    a: [f32; VLANES],
    b: [f32; VLANES],
}

impl Lidar {
    /// The portable sweep of a cell's runs: a lane of run views up front (vectorized),
    /// the occlusion test against the scan so far just before each run's sweep.
    pub(super) fn sweep_runs(&self, runs: &[Run], frame: Frame, out: &mut [f32]) {
        for runs in runs.chunks(VLANES) {
            let views = self.run_views(runs, frame);
            for (i, r) in runs.iter().enumerate() {
                if self.hidden(&views, i, out) {
                    continue;
                }
                let (a, n) = (r.start as usize, (r.end - r.start) as usize + 1);
                self.sweep_chain(&self.vx[a..], &self.vy[a..], n, frame, out);
            }
        }
    }

    /// How each of up to [`VLANES`] runs appears from the sensor (a whole lane
    /// at a time, so it vectorizes; lanes past `runs.len()` repeat the first run).
    #[inline(always)]
    fn run_views(&self, runs: &[Run], f: Frame) -> RunViews {
        let mut cx = [0.0f32; VLANES];
        let mut cy = [0.0f32; VLANES];
        let mut cr = [0.0f32; VLANES];
        for i in 0..VLANES {
            let r = runs.get(i).unwrap_or(&runs[0]);
            (cx[i], cy[i], cr[i]) = (r.cx, r.cy, r.r);
        }
        let mut v = RunViews {
            inside: [false; VLANES],
            dmin: [0.0; VLANES],
            a: [0.0; VLANES],
            b: [0.0; VLANES],
        };
        for i in 0..VLANES {
            let dx = cx[i] - f.ox;
            let dy = cy[i] - f.oy;
            let d2 = dx * dx + dy * dy;
            let rr = cr[i] * cr[i];
            let x = f.c * dx + f.s * dy;
            let y = f.c * dy - f.s * dx;
            let uc = atan2_approx(y, x) * self.inv_step + self.u0;
            let half = atan2_approx(cr[i], (d2 - rr).sqrt()) * self.inv_step + self.margin_u;
            v.inside[i] = d2 <= rr * 1.0001;
            v.dmin[i] = d2.sqrt() - cr[i];
            v.a[i] = uc - half;
            v.b[i] = uc + half;
        }
        v
    }

    /// Whether run `i` of the lane seen as `v` cannot change the scan: its bounding
    /// circle is beyond range, outside the field of view, or behind hits already found
    /// on every ray it subtends (lists are sorted near to far, so this is common).
    #[inline(always)]
    fn hidden(&self, v: &RunViews, i: usize, out: &[f32]) -> bool {
        if v.inside[i] {
            return false; // the sensor may be inside the circle
        }
        let dmin = v.dmin[i];
        if dmin > self.cfg.max_range_m {
            return true;
        }
        let last = (self.cfg.num_rays - 1) as f32;
        let (a, b) = (v.a[i], v.b[i]);
        if let Some((k0, k1)) = ray_range(a, b, last) {
            if any_above(&out[k0..=k1], dmin) {
                return false;
            }
        }
        !self.wrapped_above(a, b, dmin, out)
    }

    /// Rays of `[a, b]` (ray units) shifted by a turn back or ahead, where that meets
    /// the fan: the part of an interval that crosses the +-180 deg seam.
    #[inline(always)]
    pub(super) fn wrapped_ranges(&self, a: f32, b: f32) -> impl Iterator<Item = (usize, usize)> {
        let (p, last) = (self.period_u, (self.cfg.num_rays - 1) as f32);
        [(-p, b >= p), (p, a + p <= last)]
            .into_iter()
            .filter_map(move |(s, ok)| {
                if ok {
                    ray_range(a + s, b + s, last)
                } else {
                    None
                }
            })
    }

    /// Whether any ray of [`Lidar::wrapped_ranges`]`(a, b)` has a range beyond `d`.
    #[inline(always)]
    pub(super) fn wrapped_above(&self, a: f32, b: f32, d: f32, out: &[f32]) -> bool {
        self.wrapped_ranges(a, b)
            .any(|(k0, k1)| any_above(&out[k0..=k1], d))
    }

    /// Sweeps the polyline of the first `n` vertices of `xs, ys` (segments between
    /// consecutive vertices) into the fan of rays, block by block of [`BLOCK`] vertices.
    /// `xs` and `ys` hold at least `n + VLANES - 1` values (whole lanes are read).
    #[inline(always)]
    pub(super) fn sweep_chain(&self, xs: &[f32], ys: &[f32], n: usize, f: Frame, out: &mut [f32]) {
        let mut j = 0;
        while j + 1 < n {
            let k = (n - j).min(BLOCK);
            self.sweep_block(&xs[j..], &ys[j..], k, f, out);
            j += k - 1; // blocks overlap by one vertex (recomputed bit-identically)
        }
    }

    /// One block of `m <= BLOCK` vertices in three passes: every vertex into the sensor
    /// frame with its ray coordinate, every segment's ray range (both a lane of
    /// [`VLANES`] at a time, so they vectorize), then the exact tests of each range.
    #[inline(always)]
    fn sweep_block(&self, xs: &[f32], ys: &[f32], m: usize, f: Frame, out: &mut [f32]) {
        let m = m.min(BLOCK);
        let groups = m.div_ceil(VLANES);
        let mut lx = [0.0f32; BLOCK + VLANES];
        let mut ly = [0.0f32; BLOCK + VLANES];
        let mut lu = [0.0f32; BLOCK + VLANES];
        for g in 0..groups {
            let o = g * VLANES;
            let gx: &[f32; VLANES] = xs[o..o + VLANES].try_into().expect("lane");
            let gy: &[f32; VLANES] = ys[o..o + VLANES].try_into().expect("lane");
            for i in 0..VLANES {
                let dx = gx[i] - f.ox;
                let dy = gy[i] - f.oy;
                let x = f.c * dx + f.s * dy;
                let y = f.c * dy - f.s * dx;
                lx[o + i] = x;
                ly[o + i] = y;
                lu[o + i] = atan2_approx(y, x) * self.inv_step + self.u0;
            }
        }
        let n_rays = self.cfg.num_rays;
        let last = (n_rays - 1) as f32;
        let max_r = self.cfg.max_range_m * 1.001;
        let max_r2 = max_r * max_r;
        let period = self.period_u;
        // Per segment: rays k0..=k1 without a shift (empty when k0 > k1), the widened
        // interval [a, b] in ray units, and whether a shift by a turn can also meet the fan.
        let mut k0 = [0i32; BLOCK];
        let mut k1 = [0i32; BLOCK];
        let mut ua = [0.0f32; BLOCK];
        let mut ub = [0.0f32; BLOCK];
        let mut wrap = [false; BLOCK];
        for g in 0..groups {
            let o = g * VLANES;
            // Whole lanes, no bounds checks and selects only, so the pass vectorizes.
            let px: &[f32; VLANES] = lx[o..o + VLANES].try_into().expect("lane");
            let py: &[f32; VLANES] = ly[o..o + VLANES].try_into().expect("lane");
            let pu: &[f32; VLANES] = lu[o..o + VLANES].try_into().expect("lane");
            let qx: &[f32; VLANES] = lx[o + 1..o + 1 + VLANES].try_into().expect("lane");
            let qy: &[f32; VLANES] = ly[o + 1..o + 1 + VLANES].try_into().expect("lane");
            let qu: &[f32; VLANES] = lu[o + 1..o + 1 + VLANES].try_into().expect("lane");
            let gk0: &mut [i32; VLANES] = (&mut k0[o..o + VLANES]).try_into().expect("lane");
            let gk1: &mut [i32; VLANES] = (&mut k1[o..o + VLANES]).try_into().expect("lane");
            let gua: &mut [f32; VLANES] = (&mut ua[o..o + VLANES]).try_into().expect("lane");
            let gub: &mut [f32; VLANES] = (&mut ub[o..o + VLANES]).try_into().expect("lane");
            let gwrap: &mut [bool; VLANES] = (&mut wrap[o..o + VLANES]).try_into().expect("lane");
            for i in 0..VLANES {
                let cr = px[i] * qy[i] - py[i] * qx[i];
                let (ex, ey) = (qx[i] - px[i], qy[i] - py[i]);
                // Distance from the sensor to the segment's line exceeds the range.
                let far = cr * cr > max_r2 * (ex * ex + ey * ey);
                // Counter-clockwise from `lo` to `hi`; on the segment's line
                // (cr == 0): every ray (rare, exact).
                let (pos, neg) = (cr > 0.0, cr < 0.0);
                let lo = select(pos, pu[i], select(neg, qu[i], 0.0));
                let hi = select(pos, qu[i], pu[i]);
                let span = select(pos | neg, hi - lo, period);
                let span = if span < 0.0 { span + period } else { span };
                let a = lo - self.margin_u;
                let b = lo + span + self.margin_u;
                let (r0, r1) = ray_range_lane(a, b, last);
                gk0[i] = r0;
                gk1[i] = if far { -1 } else { r1 };
                gua[i] = a;
                gub[i] = b;
                gwrap[i] = !far & ((b >= period) | (a + period <= last));
            }
        }
        for i in 0..m - 1 {
            let wraps = wrap[i];
            if k0[i] > k1[i] && !wraps {
                continue;
            }
            let seg = [lx[i], ly[i], lx[i + 1], ly[i + 1]];
            if k0[i] <= k1[i] {
                hit_rays(
                    seg,
                    k0[i] as usize,
                    k1[i] as usize,
                    &self.dir_x,
                    &self.dir_y,
                    out,
                );
            }
            if wraps {
                for (r0, r1) in self.wrapped_ranges(ua[i], ub[i]) {
                    hit_rays(seg, r0, r1, &self.dir_x, &self.dir_y, out);
                }
            }
        }
    }
}

/// Whether any value of `v` exceeds `d`, a lane of 8 at a time (vectorizes,
/// exits at the first lane that does); a ragged tail is read as the last 8 values.
#[inline(always)]
fn any_above(v: &[f32], d: f32) -> bool {
    let lane = |c: &[f32]| c.iter().fold(false, |m, &x| m | (x > d));
    if v.len() < 8 {
        return lane(v);
    }
    let mut chunks = v.chunks_exact(8);
    for c in &mut chunks {
        if lane(c) {
            return true;
        }
    }
    !chunks.remainder().is_empty() && lane(&v[v.len() - 8..])
}

/// [`ray_range`] without branches, for whole lanes: `(k0, k1)`, empty when `k0 > k1`.
#[inline(always)]
pub(super) fn ray_range_lane(a: f32, b: f32, last: f32) -> (i32, i32) {
    // Clamped into [0, last + 1] and [-1, last] (NaN to 0 and last, as in `ray_range`),
    // so the integer casts below are in range; an empty interval stays empty.
    let a = a.max(0.0).min(last + 1.0);
    let b = b.min(last).max(-1.0);
    // SAFETY: both values are finite and within [-1, last + 1], far inside i32.
    let (ta, tb) = unsafe { (a.to_int_unchecked::<i32>(), b.to_int_unchecked::<i32>()) };
    let k0 = ta + ((ta as f32) < a) as i32; // ceil for a >= 0
    let k1 = if a > b { -1 } else { tb }; // truncation is floor for b >= 0
    (k0, if tb < 0 { -1 } else { k1 })
}

/// Ray indices `k` with `a <= k <= b`, clipped to `[0, last]` (None if empty).
/// Integer rounding by hand: without SSE4.1, `ceil`/`floor` are library calls.
#[inline(always)]
fn ray_range(a: f32, b: f32, last: f32) -> Option<(usize, usize)> {
    let a = a.max(0.0);
    let b = b.min(last);
    if a > b {
        return None;
    }
    let mut k0 = a as usize; // a >= 0: truncation is floor
    if (k0 as f32) < a {
        k0 += 1;
    }
    let k1 = b as usize;
    (k0 <= k1).then_some((k0, k1))
}

/// The exact perp-dot test of one segment (sensor-frame endpoints `seg = [px, py, qx, qy]`)
/// against rays `k0..=k1`, with min-update. Same semantics as
/// [`crate::geometry::ray_hit_from_sides`]. Runs in whole lanes of [`LANES`]
/// rays, the last lane slid back to end at `k1` (or rays past `k1` tested):
/// re-testing a ray or testing an extra one is exact, so results are unchanged.
#[inline(always)]
fn hit_rays(seg: [f32; 4], k0: usize, k1: usize, dx: &[f32], dy: &[f32], out: &mut [f32]) {
    let [px, py, qx, qy] = seg;
    let n = out.len();
    // All three of length `n`, so one bounds check per lane covers them.
    let (dx, dy) = (&dx[..n], &dy[..n]);
    if n < LANES {
        for k in k0..=k1 {
            out[k] = hit_one(px, py, qx, qy, dx[k], dy[k], out[k]);
        }
        return;
    }
    let mut k = k0.min(n - LANES);
    loop {
        let x: &[f32; LANES] = dx[k..k + LANES].try_into().expect("lane");
        let y: &[f32; LANES] = dy[k..k + LANES].try_into().expect("lane");
        let o: &mut [f32; LANES] = (&mut out[k..k + LANES]).try_into().expect("lane");
        *o = hit_lane(seg, *x, *y, *o);
        if k + LANES > k1 {
            break;
        }
        k = (k + LANES).min(k1 + 1 - LANES).min(n - LANES);
    }
}

/// [`hit_one`] over one lane of rays, by value (kept straight-line so it vectorizes).
#[inline(always)]
fn hit_lane(seg: [f32; 4], x: [f32; LANES], y: [f32; LANES], o: [f32; LANES]) -> [f32; LANES] {
    let [px, py, qx, qy] = seg;
    std::array::from_fn(|i| hit_one(px, py, qx, qy, x[i], y[i], o[i]))
}

/// `if c { a } else { b }` by bit masks: keeps the choice between two loaded
/// values a data select, so whole lanes of it vectorize.
#[inline(always)]
fn select(c: bool, a: f32, b: f32) -> f32 {
    let m = (c as u32).wrapping_neg();
    f32::from_bits((a.to_bits() & m) | (b.to_bits() & !m))
}

/// One ray (`x, y`) against one segment: the smaller of `cur` and the hit distance.
#[inline(always)]
pub(super) fn hit_one(px: f32, py: f32, qx: f32, qy: f32, x: f32, y: f32, cur: f32) -> f32 {
    let sa = px * y - py * x;
    let sb = qx * y - qy * x;
    let ta = px * x + py * y;
    let tb = qx * x + qy * y;
    let miss = ((sa > 0.0) & (sb > 0.0)) | ((sa < 0.0) & (sb < 0.0));
    let denom = sa - sb;
    let t_gen = ta + (sa / denom) * (tb - ta);
    // Collinear with the ray: nearest point ahead, 0 if the sensor is on it.
    let (a_ok, b_ok) = (ta >= 0.0, tb >= 0.0);
    let t_min = if ta < tb { ta } else { tb };
    let t_col = if a_ok & b_ok {
        t_min
    } else if a_ok | b_ok {
        0.0
    } else {
        -1.0
    };
    let t = if denom == 0.0 { t_col } else { t_gen };
    if !miss & (t >= 0.0) & (t < cur) {
        t
    } else {
        cur
    }
}

/// `atan2(y, x)` by an odd minimax polynomial on [0, 1] plus octant folding;
/// absolute error below `ATAN_ERR_RAD` (tested against f64), 0 at the origin.
#[inline(always)]
pub fn atan2_approx(y: f32, x: f32) -> f32 {
    let ax = x.abs();
    let ay = y.abs();
    let mx = ax.max(ay);
    let mn = ax.min(ay);
    let a = if mx > 0.0 { mn / mx } else { 0.0 };
    let s = a * a;
    let p = -0.011_721_2_f32;
    let p = p * s + 0.052_653_32;
    let p = p * s - 0.116_432_87;
    let p = p * s + 0.193_543_46;
    let p = p * s - 0.332_623_47;
    let p = p * s + 0.999_977_26;
    let r = p * a;
    let r = if ay > ax { FRAC_PI_2 - r } else { r };
    let r = if x < 0.0 { PI - r } else { r };
    if y < 0.0 {
        -r
    } else {
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atan2_approx_matches_f64_within_bound() {
        let mut worst = 0.0f64;
        let n = 20_000;
        for i in 0..n {
            let th = -std::f64::consts::PI + std::f64::consts::TAU * i as f64 / n as f64;
            for r in [1e-3, 1.0, 37.0] {
                let (y, x) = ((r * th.sin()) as f32, (r * th.cos()) as f32);
                let exact = (y as f64).atan2(x as f64);
                let mut err = (atan2_approx(y, x) as f64 - exact).abs();
                if err > std::f64::consts::PI {
                    err = std::f64::consts::TAU - err; // +-pi are the same angle
                }
                worst = worst.max(err);
            }
        }
        assert!(
            worst < ATAN_ERR_RAD as f64 / 10.0,
            "worst atan2 error {worst}"
        );
    }

    #[test]
    fn any_above_matches_a_plain_scan_for_every_length() {
        let v: Vec<f32> = (0..40).map(|i| ((i * 7) % 11) as f32).collect();
        for len in 1..=v.len() {
            for start in 0..v.len() - len + 1 {
                let w = &v[start..start + len];
                for d in [-1.0, 3.5, 9.5, 10.0] {
                    assert_eq!(
                        any_above(w, d),
                        w.iter().any(|&x| x > d),
                        "{start} {len} {d}"
                    );
                }
            }
        }
    }

    #[test]
    fn ray_range_rounds_inward_and_clips() {
        assert_eq!(ray_range(0.5, 3.0, 10.0), Some((1, 3)));
        assert_eq!(ray_range(-2.0, 0.0, 10.0), Some((0, 0)));
        assert_eq!(ray_range(9.2, 14.0, 10.0), Some((10, 10)));
        assert_eq!(ray_range(2.2, 2.8, 10.0), None);
        assert_eq!(ray_range(-5.0, -1.0, 10.0), None);
    }
}
