//! The scan's inner loops written with AVX2 intrinsics.
//!
//! Same algorithm as the portable sweep in `sweep.rs`, and the same IEEE
//! operations in the same order (multiplies and adds, never fused), so both give
//! bit-identical scans (`dispatched_scan_equals_portable_scan_bitwise`). What this
//! version saves is the bookkeeping around the arithmetic, which the compiler
//! cannot vectorize on its own:
//! - a lane of 8 segments gives its ray ranges in registers, and a bit mask
//!   (`movemask`) of the segments that meet the fan: only those are visited, with
//!   no per-segment branch;
//! - a lane of 8 runs gives each run's integer ray range at once, so the occlusion
//!   test of a run is one masked compare per 8 rays;
//! - the collinear case of the ray test (a ray along a segment's line) is left to
//!   a rare path taken only when a lane contains one.

use super::runs::Run;
use super::sweep::{hit_one, Frame, BLOCK, VLANES};
use super::Lidar;
use std::arch::x86_64::*;
use std::f32::consts::{FRAC_PI_2, PI};

/// Eight f32 lanes from a fixed-size array (bounds by type).
#[inline]
#[target_feature(enable = "avx2")]
fn load(v: &[f32; 8]) -> __m256 {
    // SAFETY: `v` holds 8 contiguous f32; the load is unaligned.
    unsafe { _mm256_loadu_ps(v.as_ptr()) }
}

#[inline]
#[target_feature(enable = "avx2")]
fn store(v: &mut [f32; 8], x: __m256) {
    // SAFETY: `v` holds 8 contiguous f32; the store is unaligned.
    unsafe { _mm256_storeu_ps(v.as_mut_ptr(), x) }
}

#[inline]
#[target_feature(enable = "avx2")]
fn store_i(v: &mut [i32; 8], x: __m256i) {
    // SAFETY: `v` holds 8 contiguous i32; the store is unaligned.
    unsafe { _mm256_storeu_si256(v.as_mut_ptr().cast(), x) }
}

/// The 8 values of `s` from `o` as a lane (panics if out of bounds, never reads past).
#[inline(always)]
fn lane(s: &[f32], o: usize) -> &[f32; 8] {
    s[o..o + 8].try_into().expect("lane")
}

#[inline(always)]
fn lane_mut(s: &mut [f32], o: usize) -> &mut [f32; 8] {
    (&mut s[o..o + 8]).try_into().expect("lane")
}

/// `if c { a } else { b }` per lane (`c` a compare mask).
#[inline]
#[target_feature(enable = "avx2")]
fn sel(c: __m256, a: __m256, b: __m256) -> __m256 {
    _mm256_blendv_ps(b, a, c)
}

/// Vector [`atan2_approx`](super::sweep::atan2_approx): the same operations lane by lane (`max`/`min`
/// agree with Rust's for the finite `y` given here, and for NaN in `x`).
#[inline]
#[target_feature(enable = "avx2")]
fn atan2(y: __m256, x: __m256) -> __m256 {
    let sign = _mm256_set1_ps(-0.0);
    let zero = _mm256_setzero_ps();
    let ax = _mm256_andnot_ps(sign, x);
    let ay = _mm256_andnot_ps(sign, y);
    let mx = _mm256_max_ps(ax, ay);
    let mn = _mm256_min_ps(ax, ay);
    let a = _mm256_and_ps(_mm256_div_ps(mn, mx), _mm256_cmp_ps::<_CMP_GT_OQ>(mx, zero));
    let s = _mm256_mul_ps(a, a);
    let c = |v: f32| _mm256_set1_ps(v);
    let p = c(-0.011_721_2_f32);
    let p = _mm256_add_ps(_mm256_mul_ps(p, s), c(0.052_653_32));
    let p = _mm256_sub_ps(_mm256_mul_ps(p, s), c(0.116_432_87));
    let p = _mm256_add_ps(_mm256_mul_ps(p, s), c(0.193_543_46));
    let p = _mm256_sub_ps(_mm256_mul_ps(p, s), c(0.332_623_47));
    let p = _mm256_add_ps(_mm256_mul_ps(p, s), c(0.999_977_26));
    let r = _mm256_mul_ps(p, a);
    let r = sel(
        _mm256_cmp_ps::<_CMP_GT_OQ>(ay, ax),
        _mm256_sub_ps(c(FRAC_PI_2), r),
        r,
    );
    let r = sel(
        _mm256_cmp_ps::<_CMP_LT_OQ>(x, zero),
        _mm256_sub_ps(c(PI), r),
        r,
    );
    sel(
        _mm256_cmp_ps::<_CMP_LT_OQ>(y, zero),
        _mm256_xor_ps(r, sign),
        r,
    )
}

/// Vector [`ray_range_lane`](super::sweep::ray_range_lane): rays `k0..=k1` of `[a, b]`, empty when `k0 > k1`.
#[inline]
#[target_feature(enable = "avx2")]
fn ray_range(a: __m256, b: __m256, last: f32) -> (__m256i, __m256i) {
    // `max_ps(x, 0)` gives 0 and `min_ps(x, last)` gives `last` for NaN `x`, as Rust's do.
    let a = _mm256_min_ps(
        _mm256_max_ps(a, _mm256_setzero_ps()),
        _mm256_set1_ps(last + 1.0),
    );
    let b = _mm256_max_ps(_mm256_min_ps(b, _mm256_set1_ps(last)), _mm256_set1_ps(-1.0));
    let ta = _mm256_cvttps_epi32(a);
    let tb = _mm256_cvttps_epi32(b);
    let up = _mm256_castps_si256(_mm256_cmp_ps::<_CMP_LT_OQ>(_mm256_cvtepi32_ps(ta), a));
    let k0 = _mm256_sub_epi32(ta, up); // ceil for a >= 0 (the mask is -1)
    let none = _mm256_or_si256(
        _mm256_castps_si256(_mm256_cmp_ps::<_CMP_GT_OQ>(a, b)),
        _mm256_cmpgt_epi32(_mm256_setzero_si256(), tb),
    );
    let k1 = _mm256_or_si256(tb, none); // -1 where empty
    (k0, k1)
}

/// Bit `i` set where lane `i` of `k0 <= k1`.
#[inline]
#[target_feature(enable = "avx2")]
fn nonempty(k0: __m256i, k1: __m256i) -> u32 {
    let empty = _mm256_cmpgt_epi32(k0, k1);
    (!_mm256_movemask_ps(_mm256_castsi256_ps(empty)) & 0xff) as u32
}

#[inline]
#[target_feature(enable = "avx2")]
fn bits(m: __m256) -> u32 {
    _mm256_movemask_ps(m) as u32
}

/// Mask of the lowest `n` (at most 8) bits.
#[inline(always)]
fn low_bits(n: usize) -> u32 {
    (1u32 << n.min(8)) - 1
}

/// Whether any of rays `k0..=k1` of `out` is beyond `d` (`out.len() >= 8`).
#[inline]
#[target_feature(enable = "avx2")]
fn any_above(out: &[f32], k0: usize, k1: usize, d: f32) -> bool {
    let n = out.len();
    let dv = _mm256_set1_ps(d);
    if k1 + 1 - k0 < 8 {
        // One lane, ending at the last ray when near the end; rays outside k0..=k1 masked.
        let j = k0.min(n - 8);
        let m = bits(_mm256_cmp_ps::<_CMP_GT_OQ>(load(lane(out, j)), dv));
        let want = low_bits(k1 + 1 - k0) << (k0 - j);
        return m & want != 0;
    }
    let mut k = k0;
    loop {
        let j = k.min(k1 + 1 - 8); // the last lane slides back to end at k1
        if bits(_mm256_cmp_ps::<_CMP_GT_OQ>(load(lane(out, j)), dv)) != 0 {
            return true;
        }
        if k + 8 > k1 {
            return false;
        }
        k += 8;
    }
}

/// The sweep of every run of `runs` (the cell's list), then of nothing else; the
/// obstacles are swept by the caller with [`sweep_chain`].
#[target_feature(enable = "avx2")]
pub(super) fn sweep_runs(l: &Lidar, runs: &[Run], f: Frame, out: &mut [f32]) {
    let max_r = l.cfg.max_range_m;
    let last = (l.cfg.num_rays - 1) as f32;
    let period = l.period_u;
    for lane_runs in runs.chunks(VLANES) {
        // How each run's bounding circle appears: as the portable `run_views`.
        let (mut cx, mut cy, mut cr) = ([0.0f32; 8], [0.0f32; 8], [0.0f32; 8]);
        for i in 0..VLANES {
            let r = lane_runs.get(i).unwrap_or(&lane_runs[0]);
            (cx[i], cy[i], cr[i]) = (r.cx, r.cy, r.r);
        }
        let (cxv, cyv, crv) = (load(&cx), load(&cy), load(&cr));
        let dx = _mm256_sub_ps(cxv, _mm256_set1_ps(f.ox));
        let dy = _mm256_sub_ps(cyv, _mm256_set1_ps(f.oy));
        let d2 = _mm256_add_ps(_mm256_mul_ps(dx, dx), _mm256_mul_ps(dy, dy));
        let rr = _mm256_mul_ps(crv, crv);
        let (c, s) = (_mm256_set1_ps(f.c), _mm256_set1_ps(f.s));
        let x = _mm256_add_ps(_mm256_mul_ps(c, dx), _mm256_mul_ps(s, dy));
        let y = _mm256_sub_ps(_mm256_mul_ps(c, dy), _mm256_mul_ps(s, dx));
        let inv_step = _mm256_set1_ps(l.inv_step);
        let uc = _mm256_add_ps(_mm256_mul_ps(atan2(y, x), inv_step), _mm256_set1_ps(l.u0));
        let half = _mm256_add_ps(
            _mm256_mul_ps(atan2(crv, _mm256_sqrt_ps(_mm256_sub_ps(d2, rr))), inv_step),
            _mm256_set1_ps(l.margin_u),
        );
        let inside = bits(_mm256_cmp_ps::<_CMP_LE_OQ>(
            d2,
            _mm256_mul_ps(rr, _mm256_set1_ps(1.0001)),
        ));
        let dmin = _mm256_sub_ps(_mm256_sqrt_ps(d2), crv);
        let a = _mm256_sub_ps(uc, half);
        let b = _mm256_add_ps(uc, half);
        let (k0v, k1v) = ray_range(a, b, last);
        let pv = _mm256_set1_ps(period);
        let wraps = bits(_mm256_or_ps(
            _mm256_cmp_ps::<_CMP_GE_OQ>(b, pv),
            _mm256_cmp_ps::<_CMP_LE_OQ>(_mm256_add_ps(a, pv), _mm256_set1_ps(last)),
        ));
        let (mut dm, mut aa, mut bb) = ([0.0f32; 8], [0.0f32; 8], [0.0f32; 8]);
        let (mut k0, mut k1) = ([0i32; 8], [0i32; 8]);
        store(&mut dm, dmin);
        store(&mut aa, a);
        store(&mut bb, b);
        store_i(&mut k0, k0v);
        store_i(&mut k1, k1v);
        for (i, r) in lane_runs.iter().enumerate() {
            // Hidden: beyond range, or behind the hits so far on every ray it subtends.
            let visible = inside >> i & 1 != 0
                || dm[i] <= max_r
                    && ((k0[i] <= k1[i] && any_above(out, k0[i] as usize, k1[i] as usize, dm[i]))
                        || wraps >> i & 1 != 0 && l.wrapped_above(aa[i], bb[i], dm[i], out));
            if visible {
                let (s, n) = (r.start as usize, (r.end - r.start) as usize + 1);
                sweep_chain(l, &l.vx[s..], &l.vy[s..], n, f, out);
            }
        }
    }
}

/// As the portable `sweep_chain`: the polyline of the first `n` vertices of `xs, ys`,
/// block by block (`xs`, `ys` hold at least `n + VLANES - 1` values).
#[inline]
#[target_feature(enable = "avx2")]
pub(super) fn sweep_chain(l: &Lidar, xs: &[f32], ys: &[f32], n: usize, f: Frame, out: &mut [f32]) {
    let mut j = 0;
    while j + 1 < n {
        let k = (n - j).min(BLOCK);
        sweep_block(l, &xs[j..], &ys[j..], k, f, out);
        j += k - 1;
    }
}

#[inline]
#[target_feature(enable = "avx2")]
fn sweep_block(l: &Lidar, xs: &[f32], ys: &[f32], m: usize, f: Frame, out: &mut [f32]) {
    let m = m.min(BLOCK);
    let groups = m.div_ceil(VLANES);
    let mut lx = [0.0f32; BLOCK + VLANES];
    let mut ly = [0.0f32; BLOCK + VLANES];
    let mut lu = [0.0f32; BLOCK + VLANES];
    let (c, s) = (_mm256_set1_ps(f.c), _mm256_set1_ps(f.s));
    let (ox, oy) = (_mm256_set1_ps(f.ox), _mm256_set1_ps(f.oy));
    let (inv_step, u0) = (_mm256_set1_ps(l.inv_step), _mm256_set1_ps(l.u0));
    for g in 0..groups {
        let o = g * VLANES;
        let dx = _mm256_sub_ps(load(lane(xs, o)), ox);
        let dy = _mm256_sub_ps(load(lane(ys, o)), oy);
        let x = _mm256_add_ps(_mm256_mul_ps(c, dx), _mm256_mul_ps(s, dy));
        let y = _mm256_sub_ps(_mm256_mul_ps(c, dy), _mm256_mul_ps(s, dx));
        store(lane_mut(&mut lx, o), x);
        store(lane_mut(&mut ly, o), y);
        store(
            lane_mut(&mut lu, o),
            _mm256_add_ps(_mm256_mul_ps(atan2(y, x), inv_step), u0),
        );
    }
    let last = (l.cfg.num_rays - 1) as f32;
    let max_r = l.cfg.max_range_m * 1.001;
    let max_r2 = _mm256_set1_ps(max_r * max_r);
    let period = _mm256_set1_ps(l.period_u);
    let margin = _mm256_set1_ps(l.margin_u);
    let zero = _mm256_setzero_ps();
    let lastv = _mm256_set1_ps(last);
    let segs = m - 1;
    for o in (0..segs).step_by(VLANES) {
        let (px, py, pu) = (load(lane(&lx, o)), load(lane(&ly, o)), load(lane(&lu, o)));
        let (qx, qy, qu) = (
            load(lane(&lx, o + 1)),
            load(lane(&ly, o + 1)),
            load(lane(&lu, o + 1)),
        );
        let cr = _mm256_sub_ps(_mm256_mul_ps(px, qy), _mm256_mul_ps(py, qx));
        let (ex, ey) = (_mm256_sub_ps(qx, px), _mm256_sub_ps(qy, py));
        let far = _mm256_cmp_ps::<_CMP_GT_OQ>(
            _mm256_mul_ps(cr, cr),
            _mm256_mul_ps(
                max_r2,
                _mm256_add_ps(_mm256_mul_ps(ex, ex), _mm256_mul_ps(ey, ey)),
            ),
        );
        let pos = _mm256_cmp_ps::<_CMP_GT_OQ>(cr, zero);
        let neg = _mm256_cmp_ps::<_CMP_LT_OQ>(cr, zero);
        let lo = sel(pos, pu, sel(neg, qu, zero));
        let hi = sel(pos, qu, pu);
        let span = sel(_mm256_or_ps(pos, neg), _mm256_sub_ps(hi, lo), period);
        let span = sel(
            _mm256_cmp_ps::<_CMP_LT_OQ>(span, zero),
            _mm256_add_ps(span, period),
            span,
        );
        let a = _mm256_sub_ps(lo, margin);
        let b = _mm256_add_ps(_mm256_add_ps(lo, span), margin);
        let (k0v, k1v) = ray_range(a, b, last);
        let k1v = _mm256_or_si256(k1v, _mm256_castps_si256(far)); // -1 where far
        let valid = low_bits(segs - o);
        let active = nonempty(k0v, k1v) & valid;
        let wraps = bits(_mm256_andnot_ps(
            far,
            _mm256_or_ps(
                _mm256_cmp_ps::<_CMP_GE_OQ>(b, period),
                _mm256_cmp_ps::<_CMP_LE_OQ>(_mm256_add_ps(a, period), lastv),
            ),
        )) & valid;
        if active | wraps == 0 {
            continue;
        }
        let (mut k0, mut k1) = ([0i32; 8], [0i32; 8]);
        store_i(&mut k0, k0v);
        store_i(&mut k1, k1v);
        let mut bitset = active;
        while bitset != 0 {
            let i = bitset.trailing_zeros() as usize;
            bitset &= bitset - 1;
            let seg = [lx[o + i], ly[o + i], lx[o + i + 1], ly[o + i + 1]];
            hit_rays(seg, k0[i] as usize, k1[i] as usize, &l.dir_x, &l.dir_y, out);
        }
        if wraps != 0 {
            let (mut ua, mut ub) = ([0.0f32; 8], [0.0f32; 8]);
            store(&mut ua, a);
            store(&mut ub, b);
            let mut bitset = wraps;
            while bitset != 0 {
                let i = bitset.trailing_zeros() as usize;
                bitset &= bitset - 1;
                let seg = [lx[o + i], ly[o + i], lx[o + i + 1], ly[o + i + 1]];
                for (r0, r1) in l.wrapped_ranges(ua[i], ub[i]) {
                    hit_rays(seg, r0, r1, &l.dir_x, &l.dir_y, out);
                }
            }
        }
    }
}

/// As the portable `hit_rays`: segment `seg` (sensor frame) against rays `k0..=k1`.
#[inline]
#[target_feature(enable = "avx2")]
fn hit_rays(seg: [f32; 4], k0: usize, k1: usize, dx: &[f32], dy: &[f32], out: &mut [f32]) {
    let [px, py, qx, qy] = seg;
    let n = out.len();
    let (dx, dy) = (&dx[..n], &dy[..n]);
    if n < 8 {
        for k in k0..=k1 {
            out[k] = hit_one(px, py, qx, qy, dx[k], dy[k], out[k]);
        }
        return;
    }
    let s = [
        _mm256_set1_ps(px),
        _mm256_set1_ps(py),
        _mm256_set1_ps(qx),
        _mm256_set1_ps(qy),
    ];
    let mut k = k0.min(n - 8);
    loop {
        let o = lane_mut(out, k);
        let r = hit_lane(s, load(lane(dx, k)), load(lane(dy, k)), load(o));
        store(o, r);
        if k + 8 > k1 {
            break;
        }
        k = (k + 8).min(k1 + 1 - 8).min(n - 8);
    }
}

/// Vector [`hit_one`] for one lane of rays `(x, y)` with current ranges `cur`.
#[inline]
#[target_feature(enable = "avx2")]
fn hit_lane(seg: [__m256; 4], x: __m256, y: __m256, cur: __m256) -> __m256 {
    let [px, py, qx, qy] = seg;
    let zero = _mm256_setzero_ps();
    let sa = _mm256_sub_ps(_mm256_mul_ps(px, y), _mm256_mul_ps(py, x));
    let sb = _mm256_sub_ps(_mm256_mul_ps(qx, y), _mm256_mul_ps(qy, x));
    let ta = _mm256_add_ps(_mm256_mul_ps(px, x), _mm256_mul_ps(py, y));
    let tb = _mm256_add_ps(_mm256_mul_ps(qx, x), _mm256_mul_ps(qy, y));
    let miss = _mm256_or_ps(
        _mm256_and_ps(
            _mm256_cmp_ps::<_CMP_GT_OQ>(sa, zero),
            _mm256_cmp_ps::<_CMP_GT_OQ>(sb, zero),
        ),
        _mm256_and_ps(
            _mm256_cmp_ps::<_CMP_LT_OQ>(sa, zero),
            _mm256_cmp_ps::<_CMP_LT_OQ>(sb, zero),
        ),
    );
    let denom = _mm256_sub_ps(sa, sb);
    let t_gen = _mm256_add_ps(
        ta,
        _mm256_mul_ps(_mm256_div_ps(sa, denom), _mm256_sub_ps(tb, ta)),
    );
    // denom == 0 without a miss means sa == sb == 0: the ray runs along the segment's line.
    let collinear = _mm256_andnot_ps(miss, _mm256_cmp_ps::<_CMP_EQ_OQ>(denom, zero));
    let t = if bits(collinear) == 0 {
        t_gen
    } else {
        let (a_ok, b_ok) = (
            _mm256_cmp_ps::<_CMP_GE_OQ>(ta, zero),
            _mm256_cmp_ps::<_CMP_GE_OQ>(tb, zero),
        );
        let t_min = sel(_mm256_cmp_ps::<_CMP_LT_OQ>(ta, tb), ta, tb);
        let t_col = sel(
            _mm256_and_ps(a_ok, b_ok),
            t_min,
            sel(_mm256_or_ps(a_ok, b_ok), zero, _mm256_set1_ps(-1.0)),
        );
        sel(_mm256_cmp_ps::<_CMP_EQ_OQ>(denom, zero), t_col, t_gen)
    };
    let hit = _mm256_andnot_ps(
        miss,
        _mm256_and_ps(
            _mm256_cmp_ps::<_CMP_GE_OQ>(t, zero),
            _mm256_cmp_ps::<_CMP_LT_OQ>(t, cur),
        ),
    );
    sel(hit, t, cur)
}

#[cfg(test)]
mod tests {
    //! Each vector piece against its scalar original in the parent module, bit for bit,
    //! on random inputs and on the edge cases each one has to get right.
    use super::*;
    use crate::lidar::sweep::{atan2_approx, ray_range_lane};
    use crate::rng::Rng;

    fn have_avx2() -> bool {
        let ok = std::arch::is_x86_feature_detected!("avx2");
        if !ok {
            eprintln!("skipped: this CPU has no AVX2");
        }
        ok
    }

    fn lanes(v: __m256) -> [f32; 8] {
        let mut o = [0.0; 8];
        // SAFETY: only called after `have_avx2`.
        unsafe { store(&mut o, v) };
        o
    }

    fn lanes_i(v: __m256i) -> [i32; 8] {
        let mut o = [0; 8];
        // SAFETY: only called after `have_avx2`.
        unsafe { store_i(&mut o, v) };
        o
    }

    fn same(a: f32, b: f32) -> bool {
        a.to_bits() == b.to_bits()
    }

    #[test]
    fn atan2_is_the_scalar_approximation_bitwise() {
        if !have_avx2() {
            return;
        }
        let mut rng = Rng::new(11, 0);
        let specials = [0.0, -0.0, 1e-30, -1e-30, 1.0, -1.0, 3.5, -3.5, 1e6];
        let mut ys = Vec::new();
        let mut xs = Vec::new();
        for &y in &specials {
            for &x in specials.iter().chain(&[f32::NAN]) {
                ys.push(y);
                xs.push(x);
            }
        }
        for _ in 0..20_000 {
            ys.push(rng.range(-20.0, 20.0) as f32);
            xs.push(rng.range(-20.0, 20.0) as f32);
        }
        for (y, x) in ys.chunks_exact(8).zip(xs.chunks_exact(8)) {
            let (y8, x8): (&[f32; 8], &[f32; 8]) = (y.try_into().unwrap(), x.try_into().unwrap());
            // SAFETY: AVX2 checked above.
            let got = lanes(unsafe { atan2(load(y8), load(x8)) });
            for i in 0..8 {
                let want = atan2_approx(y8[i], x8[i]);
                assert!(
                    same(got[i], want),
                    "atan2({}, {}): {} vs {want}",
                    y8[i],
                    x8[i],
                    got[i]
                );
            }
        }
    }

    #[test]
    fn ray_range_is_the_scalar_range_bitwise() {
        if !have_avx2() {
            return;
        }
        let mut rng = Rng::new(12, 0);
        let last = 1079.0;
        let mut ab: Vec<(f32, f32)> = vec![
            (f32::NAN, 3.0),
            (3.0, f32::NAN),
            (-5.0, -0.5),
            (-0.5, 0.0),
            (0.0, 0.0),
            (1079.0, 1079.0),
            (1079.5, 1090.0),
            (1080.0, 2000.0),
            (2.0, 1.0),
            (-1e9, 1e9),
            (f32::NEG_INFINITY, f32::INFINITY),
            (3.25, 3.75),
            (3.0, 4.0),
        ];
        for _ in 0..8_000 {
            let a = rng.range(-50.0, 1130.0) as f32;
            ab.push((a, a + rng.range(-2.0, 40.0) as f32));
        }
        while !ab.len().is_multiple_of(8) {
            ab.push((0.0, 0.0));
        }
        for c in ab.chunks_exact(8) {
            let a: [f32; 8] = std::array::from_fn(|i| c[i].0);
            let b: [f32; 8] = std::array::from_fn(|i| c[i].1);
            // SAFETY: AVX2 checked above.
            let (k0, k1) = unsafe { ray_range(load(&a), load(&b), last) };
            let (k0, k1) = (lanes_i(k0), lanes_i(k1));
            for i in 0..8 {
                let (w0, w1) = ray_range_lane(a[i], b[i], last);
                if w0 <= w1 {
                    assert_eq!((k0[i], k1[i]), (w0, w1), "[{}, {}]", a[i], b[i]);
                } else {
                    assert!(k0[i] > k1[i], "[{}, {}] must be empty", a[i], b[i]);
                }
            }
        }
    }

    #[test]
    fn ray_test_is_the_scalar_test_bitwise_including_collinear_rays() {
        if !have_avx2() {
            return;
        }
        let mut rng = Rng::new(13, 0);
        let mut r = |lo: f64, hi: f64| rng.range(lo, hi) as f32;
        // Segments: random, through the sensor, along the ray's line (ahead, behind,
        // around the sensor), zero-length, and ending exactly on a ray.
        let mut cases: Vec<[f32; 4]> = vec![
            [2.0, 0.0, 3.0, 0.0],
            [-3.0, 0.0, -2.0, 0.0],
            [-1.0, 0.0, 2.0, 0.0],
            [0.0, 0.0, 0.0, 0.0],
            [1.0, 1.0, 1.0, 1.0],
            [1.0, -1.0, 1.0, 1.0],
            [1.0, 0.0, 1.0, 1.0],
            [0.0, 0.0, 1.0, 1.0],
        ];
        for _ in 0..4_000 {
            cases.push([r(-5.0, 5.0), r(-5.0, 5.0), r(-5.0, 5.0), r(-5.0, 5.0)]);
        }
        for seg in cases {
            // Rays: the x axis both ways, the diagonal, and random unit vectors.
            let mut x = [
                1.0f32,
                -1.0,
                0.0,
                0.0,
                std::f32::consts::FRAC_1_SQRT_2,
                0.6,
                0.0,
                0.0,
            ];
            let mut y = [
                0.0f32,
                0.0,
                1.0,
                -1.0,
                std::f32::consts::FRAC_1_SQRT_2,
                0.8,
                0.0,
                0.0,
            ];
            for i in 6..8 {
                let t = r(-3.2, 3.2);
                (x[i], y[i]) = (t.cos(), t.sin());
            }
            let cur: [f32; 8] =
                std::array::from_fn(|i| if i % 3 == 0 { 15.0 } else { r(0.0, 6.0) });
            // SAFETY: AVX2 checked above.
            let got = lanes(unsafe {
                let s = seg.map(|v| _mm256_set1_ps(v));
                hit_lane(s, load(&x), load(&y), load(&cur))
            });
            for i in 0..8 {
                let [px, py, qx, qy] = seg;
                let want = hit_one(px, py, qx, qy, x[i], y[i], cur[i]);
                assert!(
                    same(got[i], want),
                    "seg {seg:?} ray ({}, {}): {} vs {want}",
                    x[i],
                    y[i],
                    got[i]
                );
            }
        }
    }

    #[test]
    fn any_above_matches_a_plain_check_on_every_range() {
        if !have_avx2() {
            return;
        }
        for n in [8usize, 9, 15, 16, 17, 40] {
            let out: Vec<f32> = (0..n).map(|i| ((i * 7) % 11) as f32).collect();
            for k0 in 0..n {
                for k1 in k0..n {
                    for d in [-1.0, 3.5, 9.5, 10.0] {
                        let want = out[k0..=k1].iter().any(|&v| v > d);
                        // SAFETY: AVX2 checked above.
                        let got = unsafe { any_above(&out, k0, k1, d) };
                        assert_eq!(got, want, "n {n} rays {k0}..={k1} d {d}");
                    }
                }
            }
        }
    }
}
