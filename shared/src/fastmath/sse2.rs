//! [`ln_scaled`] on four arguments at a time, as two SSE2 vectors whose
//! operations are interleaved (the dependency chain of one argument is long;
//! two independent chains keep the floating-point pipes busy). The same
//! operations in the same order as the scalar code, so the same bits.

use super::{
    D, HI_MASK, INDEX_BITS, LN_IN_PLACE_MAX, LN2_HI, LN2_LO, N, TABLE, TWO_52, TWO_52_BITS, TWO_54,
};
use std::arch::x86_64::*;

/// Two SSE2 vectors: four lanes.
type V = [__m128d; 2];

#[inline(always)]
fn splat(x: f64) -> V {
    // SAFETY: SSE2 is part of the x86_64 baseline.
    unsafe { [_mm_set1_pd(x), _mm_set1_pd(x)] }
}

#[inline(always)]
fn splat_bits(x: u64) -> __m128i {
    // SAFETY: SSE2 is part of the x86_64 baseline.
    unsafe { _mm_set1_epi64x(x as i64) }
}

macro_rules! lanes {
        ($f:ident($($a:expr),*)) => {
            [$f($($a[0]),*), $f($($a[1]),*)]
        };
    }

#[inline(always)]
fn add(a: V, b: V) -> V {
    // SAFETY: SSE2 is part of the x86_64 baseline.
    unsafe { lanes!(_mm_add_pd(a, b)) }
}

#[inline(always)]
fn sub(a: V, b: V) -> V {
    // SAFETY: SSE2 is part of the x86_64 baseline.
    unsafe { lanes!(_mm_sub_pd(a, b)) }
}

#[inline(always)]
fn mul(a: V, b: V) -> V {
    // SAFETY: SSE2 is part of the x86_64 baseline.
    unsafe { lanes!(_mm_mul_pd(a, b)) }
}

/// `[c, t_hi, t_lo]` of the table entries of four indices, as vectors.
#[inline(always)]
fn gather(idx: [__m128i; 2]) -> (V, V, V) {
    // SAFETY: SSE2 is part of the x86_64 baseline.
    unsafe {
        let lane = |v: __m128i, hi: bool| {
            let v = if hi { _mm_unpackhi_epi64(v, v) } else { v };
            &TABLE[(_mm_cvtsi128_si64(v) as usize) & (N - 1)]
        };
        let e = [
            (lane(idx[0], false), lane(idx[0], true)),
            (lane(idx[1], false), lane(idx[1], true)),
        ];
        let pick = |f: fn(&super::table::Entry) -> f64| -> V {
            [
                _mm_set_pd(f(e[0].1), f(e[0].0)),
                _mm_set_pd(f(e[1].1), f(e[1].0)),
            ]
        };
        (pick(|x| x.c), pick(|x| x.t_hi), pick(|x| x.t_lo))
    }
}

/// `ln` of four arguments in `(0, LN_IN_PLACE_MAX]`.
#[inline(always)]
fn ln4(x: V) -> V {
    // SAFETY: SSE2 is part of the x86_64 baseline.
    unsafe {
        let xs = mul(x, splat(TWO_54));
        let ix = lanes!(_mm_castpd_si128(xs));
        let d = splat_bits(D);
        let t = [_mm_add_epi64(ix[0], d), _mm_add_epi64(ix[1], d)];
        let biased = [_mm_srli_epi64::<52>(t[0]), _mm_srli_epi64::<52>(t[1])];
        let idx = [
            _mm_srli_epi64::<{ 52 - INDEX_BITS as i32 }>(t[0]),
            _mm_srli_epi64::<{ 52 - INDEX_BITS as i32 }>(t[1]),
        ];
        let (c, t_hi, t_lo) = gather(idx);
        let one_exp = splat_bits(1023 << 52);
        let m = [
            _mm_castsi128_pd(_mm_add_epi64(
                _mm_sub_epi64(ix[0], _mm_slli_epi64::<52>(biased[0])),
                one_exp,
            )),
            _mm_castsi128_pd(_mm_add_epi64(
                _mm_sub_epi64(ix[1], _mm_slli_epi64::<52>(biased[1])),
                one_exp,
            )),
        ];
        let magic = splat_bits(TWO_52_BITS);
        let e = sub(
            [
                _mm_castsi128_pd(_mm_or_si128(biased[0], magic)),
                _mm_castsi128_pd(_mm_or_si128(biased[1], magic)),
            ],
            splat(TWO_52 + 1023.0 + 54.0),
        );
        let hi_mask = _mm_castsi128_pd(splat_bits(HI_MASK));
        let m_hi = [_mm_and_pd(m[0], hi_mask), _mm_and_pd(m[1], hi_mask)];
        let m_lo = sub(m, m_hi);
        let r = add(sub(mul(m_hi, c), splat(1.0)), mul(m_lo, c));
        let h = add(mul(e, splat(LN2_HI)), t_hi);
        let s = add(h, r);
        let s_err = sub(r, sub(s, h));
        let small = add(add(mul(e, splat(LN2_LO)), t_lo), tail(r));
        add(s, add(s_err, small))
    }
}

/// [`super::log1p_tail`], the same operations.
#[inline(always)]
fn tail(r: V) -> V {
    let r2 = mul(r, r);
    let r4 = mul(r2, r2);
    let p23 = add(splat(-0.5), mul(splat(1.0 / 3.0), r));
    let p45 = add(splat(-0.25), mul(splat(1.0 / 5.0), r));
    let p67 = add(splat(-1.0 / 6.0), mul(splat(1.0 / 7.0), r));
    let low = add(p23, mul(r2, p45));
    let high = sub(p67, mul(splat(0.125), r2));
    mul(r2, add(low, mul(r4, high)))
}

/// [`super::ln_of_positive_into`] on the leading multiple of four
/// elements; returns the rest of both slices.
pub(super) fn ln_of_positive_by_four<'a, 'b>(
    xs: &'a [f64],
    out: &'b mut [f64],
) -> (&'a [f64], &'b mut [f64]) {
    let split = xs.len() - xs.len() % 4;
    let (xs, xs_rest) = xs.split_at(split);
    let (out, out_rest) = out.split_at_mut(split);
    for (x, y) in xs.chunks_exact(4).zip(out.chunks_exact_mut(4)) {
        // SAFETY: SSE2 is part of the x86_64 baseline; both chunks hold
        // four f64s, and loadu/storeu have no alignment requirement.
        unsafe {
            let one = _mm_set1_pd(1.0);
            let zero = _mm_setzero_pd();
            let p = x.as_ptr();
            let v = [_mm_loadu_pd(p), _mm_loadu_pd(p.add(2))];
            // x > 0 ? x : 1 (a NaN compares false and becomes 1).
            let keep = [_mm_cmpgt_pd(v[0], zero), _mm_cmpgt_pd(v[1], zero)];
            let v = [
                _mm_or_pd(_mm_and_pd(keep[0], v[0]), _mm_andnot_pd(keep[0], one)),
                _mm_or_pd(_mm_and_pd(keep[1], v[1]), _mm_andnot_pd(keep[1], one)),
            ];
            let r = ln4(v);
            let q = y.as_mut_ptr();
            _mm_storeu_pd(q, r[0]);
            _mm_storeu_pd(q.add(2), r[1]);
        }
    }
    (xs_rest, out_rest)
}

/// Takes the logarithms of the leading multiple of four elements and
/// returns the rest.
pub(super) fn ln_in_place_by_four(xs: &mut [f64]) -> &mut [f64] {
    let mut chunks = xs.chunks_exact_mut(4);
    for chunk in &mut chunks {
        debug_assert!(chunk.iter().all(|&x| x > 0.0 && x <= LN_IN_PLACE_MAX));
        // SAFETY: SSE2 is part of the x86_64 baseline; `chunk` holds
        // four f64s, and loadu/storeu have no alignment requirement.
        unsafe {
            let p = chunk.as_mut_ptr();
            let y = ln4([_mm_loadu_pd(p), _mm_loadu_pd(p.add(2))]);
            _mm_storeu_pd(p, y[0]);
            _mm_storeu_pd(p.add(2), y[1]);
        }
    }
    chunks.into_remainder()
}
