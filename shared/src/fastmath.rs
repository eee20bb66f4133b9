//! A batched natural logarithm as accurate as the platform's `f64::ln`.
//!
//! [`ln_in_place`] replaces every element of a buffer by its natural
//! logarithm. Its variant `ln_of_positive_into` (the same bits, `0` for
//! non-positive entries, into a second buffer) is what [`crate::mi`] uses
//! for the `p ln p` terms of `H(ω^ι)`: an evaluation collects all its
//! probabilities into one buffer and takes their logarithms in one pass,
//! four at a time with SSE2 (part of
//! the default x86-64 target: no FMA, no other target feature, no
//! fast-math; other architectures run the same code one element at a time),
//! instead of one libm call per probability.
//!
//! **It is not an approximation beyond libm's.** It is the classical
//! table-driven reduction, with every step but the last exact:
//!
//! 1. `x = 2^e m`, `m ∈ [0.706, 1.412)`, by integer operations on the bits
//!    (subnormals are first scaled by `2^54`, exactly).
//! 2. A 256-entry table, indexed by the leading bits of `m`, gives `c ≈ 1/m`
//!    with 9 significant bits and `−ln c = t_hi + t_lo` as a double-double
//!    (computed at compile time by a double-double `atanh` series);
//!    `r = m c − 1` is computed **exactly** (`m` split into 26 + 27 bits, so
//!    both partial products are exact, `m_hi c − 1` is exact by Sterbenz,
//!    and their sum is exact because `|r| < 2^-8` is a multiple of `2^-61`).
//!    The three intervals around `m = 1` have `c = 1`: there `r = m − 1`.
//! 3. `ln(1 + r) − r = −r²/2 + r³/3 − … − r⁸/8`: the Taylor series, whose
//!    remainder `|r|⁹/9` is below `2^-62 |r|` (`|r| < 0.006` where `c = 1`;
//!    elsewhere below `2^-70` absolute, where `|ln x| > 0.005`).
//! 4. `ln x = h + r + [e ln2_lo + t_lo + tail]` with `h = e ln2_hi + t_hi`
//!    exact (`ln2_hi` and `t_hi` are multiples of `2^-42`, `|h| < 2^10`) and
//!    `h + r = s + s_err` exact (Fast2Sum: `h = 0` or `|h| ≥ |r|`, checked
//!    for every table entry): one final rounding, plus errors of a few
//!    thousandths of an ulp in the bracket.
//!
//! So the result is within about 0.502 ulp of the true logarithm; glibc's
//! `log` is within about 0.52. The tests (`tests::*` below) check, over
//! millions of deterministic random arguments spanning every binade of the
//! positive normal range, the subnormals, every exact power of two, 1.0 and
//! 20,000 neighbours on each side, values near 1, the edges of every table
//! interval in several binades and the smallest and largest normals, that
//! the result is never more than **1 ulp** from `f64::ln` (measured: at most
//! 1 ulp, and identical bits on about 99.97% of arguments), and never more
//! than **0.51 ulp** from an independent double-double reference logarithm
//! (measured maximum 0.5021 ulp; glibc's `f64::ln` on the same arguments:
//! 0.5171). It is deterministic: every operation is a correctly rounded IEEE
//! operation in a fixed order (Rust never contracts to FMA), so the scalar
//! and the vectorised code give the same bits, on every machine.
//!
//! Domain: [`ln`] takes any positive finite argument, [`ln_in_place`]
//! arguments in `(0, 2^969]` (probabilities, with room to spare). Zero,
//! negative, infinite or NaN arguments give unspecified (but memory-safe)
//! results; the callers never pass them.

/// Index bits of the table: 256 intervals of `m`.
const INDEX_BITS: u32 = 8;
const N: usize = 1 << INDEX_BITS;

/// Offset in bit space: `t = bits(x) + D` has the biased exponent of `x`'s
/// `e` and its top mantissa bits index the table. `m` then lies in
/// `[1 − D/2^53, 2 − D/2^52) ≈ [0.706, 1.412)`, and `m = 1` is in the middle
/// of interval 150. Intervals 149 to 151 have `c = 1`.
const D: u64 = (150 << (52 - INDEX_BITS)) | (1 << (51 - INDEX_BITS));
const I_ONE: usize = 150;

/// `2^54`: scales subnormals into the normal range, exactly.
const TWO_54: f64 = 18_014_398_509_481_984.0;
/// `2^52`: the bits `0x433 << 52 | n` read as `2^52 + n`.
const TWO_52: f64 = 4_503_599_627_370_496.0;
const TWO_52_BITS: u64 = 0x4330_0000_0000_0000;
/// Keeps the top 26 bits of a significand (clears the low 27).
const HI_MASK: u64 = !((1 << 27) - 1);

/// One table entry: `c ≈ 1/m` over the interval, `−ln c = t_hi + t_lo`.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(32))]
struct Entry {
    c: f64,
    t_hi: f64,
    t_lo: f64,
}

// --- Double-double arithmetic, for the compile-time table (and the tests) ---

/// `a + b = s + e` exactly (Knuth).
const fn two_sum(a: f64, b: f64) -> (f64, f64) {
    let s = a + b;
    let bb = s - a;
    (s, (a - (s - bb)) + (b - bb))
}

/// Veltkamp's split: `a = hi + lo`, each with at most 26 significant bits.
const fn split(a: f64) -> (f64, f64) {
    let t = 134_217_729.0 * a;
    let hi = t - (t - a);
    (hi, a - hi)
}

/// `a b = p + e` exactly (Dekker), without FMA.
const fn two_prod(a: f64, b: f64) -> (f64, f64) {
    let p = a * b;
    let (ah, al) = split(a);
    let (bh, bl) = split(b);
    (p, ((ah * bh - p) + ah * bl + al * bh) + al * bl)
}

/// Double-double `(hi, lo)` sum, renormalised.
const fn dd_add(a: (f64, f64), b: (f64, f64)) -> (f64, f64) {
    let (s, e) = two_sum(a.0, b.0);
    let e = e + (a.1 + b.1);
    two_sum(s, e)
}

/// Double-double product.
const fn dd_mul(a: (f64, f64), b: (f64, f64)) -> (f64, f64) {
    let (p, e) = two_prod(a.0, b.0);
    let e = e + (a.0 * b.1 + a.1 * b.0);
    two_sum(p, e)
}

/// Double-double quotient `a / d` for a double `d`.
const fn dd_div(a: (f64, f64), d: f64) -> (f64, f64) {
    let q = a.0 / d;
    let (p, e) = two_prod(q, d);
    let r = ((a.0 - p) - e + a.1) / d;
    two_sum(q, r)
}

/// `ln y` as a double-double for `y ∈ [1/2, 2]` with `y − 1` and `y + 1`
/// exact: `2 atanh(s)`, `s = (y − 1)/(y + 1)`, `|s| ≤ 1/3`, summed until the
/// terms are below `2^-110` relative.
const fn dd_ln_near_one(y: f64) -> (f64, f64) {
    let s = dd_div((y - 1.0, 0.0), y + 1.0);
    let s2 = dd_mul(s, s);
    let mut term = s;
    let mut sum = (0.0, 0.0);
    let mut k = 0;
    while k < 40 {
        sum = dd_add(sum, dd_div(term, (2 * k + 1) as f64));
        term = dd_mul(term, s2);
        k += 1;
    }
    (2.0 * sum.0, 2.0 * sum.1)
}

/// `x` rounded to a multiple of `2^-42` (for `|x| < 2^9`).
const fn round_to_42_bits(x: f64) -> f64 {
    const SCALE: f64 = 4_398_046_511_104.0; // 2^42
    const ROUND: f64 = 6_755_399_441_055_744.0; // 1.5 · 2^52
    ((x * SCALE + ROUND) - ROUND) / SCALE
}

/// `ln 2` as a double-double.
const LN2: (f64, f64) = dd_ln_near_one(2.0);
/// `ln 2` rounded to 42 bits, so that `e · LN2_HI` is exact for `|e| < 2^11`.
const LN2_HI: f64 = round_to_42_bits(LN2.0);
const LN2_LO: f64 = (LN2.0 - LN2_HI) + LN2.1;

/// The `m` interval of table entry `i`: `[lo, hi)`.
const fn interval(i: usize) -> (f64, f64) {
    let base = 1023u64 << 52;
    let lo = f64::from_bits(base + ((i as u64) << (52 - INDEX_BITS)) - D);
    let hi = f64::from_bits(base + ((i as u64 + 1) << (52 - INDEX_BITS)) - D);
    (lo, hi)
}

const fn build_table() -> [Entry; N] {
    let mut table = [Entry {
        c: 1.0,
        t_hi: 0.0,
        t_lo: 0.0,
    }; N];
    let mut i = 0;
    while i < N {
        if i + 1 < I_ONE || i > I_ONE + 1 {
            let (lo, hi) = interval(i);
            // 1 / midpoint, rounded to 9 significant bits (a multiple of
            // 2^-9 below 1, of 2^-8 above).
            let c = 1.0 / (0.5 * (lo + hi));
            let scale = if c < 1.0 { 512.0 } else { 256.0 };
            const ROUND: f64 = 6_755_399_441_055_744.0;
            let c = ((c * scale + ROUND) - ROUND) / scale;
            let ln_c = dd_ln_near_one(c);
            let t = (-ln_c.0, -ln_c.1);
            let t_hi = round_to_42_bits(t.0);
            table[i] = Entry {
                c,
                t_hi,
                t_lo: (t.0 - t_hi) + t.1,
            };
        }
        i += 1;
    }
    table
}

static TABLE: [Entry; N] = build_table();

/// `ln(1 + r) − r` for `|r| < 2^-8`: the Taylor series to degree 8
/// (remainder below `|r|⁹/9 < 2^-75`), evaluated by Estrin's scheme (short
/// dependency chains, so that consecutive arguments overlap).
#[inline(always)]
fn log1p_tail(r: f64) -> f64 {
    const C3: f64 = 1.0 / 3.0;
    const C5: f64 = 1.0 / 5.0;
    const C6: f64 = -1.0 / 6.0;
    const C7: f64 = 1.0 / 7.0;
    let r2 = r * r;
    let r4 = r2 * r2;
    let p23 = -0.5 + C3 * r;
    let p45 = -0.25 + C5 * r;
    let p67 = C6 + C7 * r;
    let low = p23 + r2 * p45;
    let high = p67 - 0.125 * r2;
    r2 * (low + r4 * high)
}

/// The core, for `xs = x 2^k` already in the normal range.
#[inline(always)]
fn ln_scaled(xs: f64, k: f64) -> f64 {
    let ix = xs.to_bits();
    let t = ix.wrapping_add(D);
    let biased = t >> 52;
    let i = ((t >> (52 - INDEX_BITS)) as usize) & (N - 1);
    let m = f64::from_bits(ix.wrapping_sub(biased << 52).wrapping_add(1023 << 52));
    let e = f64::from_bits(biased | TWO_52_BITS) - (TWO_52 + 1023.0 + k);
    let entry = &TABLE[i];
    // r = m c − 1, exactly: m_hi c and m_lo c are exact (26 + 9 and 27 + 9
    // bits), so is m_hi c − 1 (Sterbenz), and so is their sum, since
    // |r| < 2^-8 and r is a multiple of 2^-61 (c = 1: r = m − 1, Sterbenz).
    let m_hi = f64::from_bits(m.to_bits() & HI_MASK);
    let m_lo = m - m_hi;
    let r = (m_hi * entry.c - 1.0) + m_lo * entry.c;
    // h = e ln2_hi + t_hi is exact (both multiples of 2^-42, below 2^10),
    // and h = 0 or |h| ≥ |r|, so Fast2Sum makes h + r = s + s_err exact.
    let h = e * LN2_HI + entry.t_hi;
    let s = h + r;
    let s_err = r - (s - h);
    let small = (e * LN2_LO + entry.t_lo) + log1p_tail(r);
    s + (s_err + small)
}

/// `ln x` for any positive finite `x`, normal or subnormal (see the module
/// docs). Bit-identical to [`ln_in_place`] where both apply.
#[inline(always)]
pub fn ln(x: f64) -> f64 {
    let tiny = x < f64::MIN_POSITIVE;
    let xs = if tiny { x * TWO_54 } else { x };
    let k = if tiny { 54.0 } else { 0.0 };
    ln_scaled(xs, k)
}

/// Largest argument of [`ln_in_place`]: `2^969` (about `2.0e291`).
pub const LN_IN_PLACE_MAX: f64 = f64::from_bits((969 + 1023) << 52);

/// Replaces every `x` of `xs` by `ln x`, for `0 < x ≤ `[`LN_IN_PLACE_MAX`]
/// (probabilities, with room to spare; see the module docs), two at a time
/// with SSE2. Every argument is scaled by `2^54` (exact in that range), so
/// subnormals need no special case. Bit-identical to [`ln`] element by
/// element.
pub fn ln_in_place(xs: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    let xs = sse2::ln_in_place_by_four(xs);
    for x in xs {
        debug_assert!(*x > 0.0 && *x <= LN_IN_PLACE_MAX, "ln_in_place({x})");
        *x = ln_scaled(*x * TWO_54, 54.0);
    }
}

/// `out[k] = ln xs[k]` for `0 < xs[k] ≤ `[`LN_IN_PLACE_MAX`], and `ln 1 = 0`
/// (exactly) where `xs[k]` is not positive: [`ln_in_place`] of the
/// arguments with every non-positive one replaced by 1, in one pass, the
/// same bits. `out` must be as long as `xs`.
pub(crate) fn ln_of_positive_into(xs: &[f64], out: &mut [f64]) {
    assert_eq!(xs.len(), out.len());
    #[cfg(target_arch = "x86_64")]
    let (xs, out) = {
        let (xs, out) = sse2::ln_of_positive_by_four(xs, out);
        if !xs.is_empty() {
            // The last one to three, padded with ones into a vector of four
            // (the same operations per element as the scalar code).
            let mut pad = [1.0; 4];
            let mut logs = [0.0; 4];
            pad[..xs.len()].copy_from_slice(xs);
            sse2::ln_of_positive_by_four(&pad, &mut logs);
            out.copy_from_slice(&logs[..xs.len()]);
        }
        (&xs[..0], &mut out[..0])
    };
    for (y, &x) in out.iter_mut().zip(xs) {
        let x = if x > 0.0 { x } else { 1.0 };
        debug_assert!(x <= LN_IN_PLACE_MAX, "ln_of_positive_into({x})");
        *y = ln_scaled(x * TWO_54, 54.0);
    }
}

/// [`ln_scaled`] on four arguments at a time, as two SSE2 vectors whose
/// operations are interleaved (the dependency chain of one argument is long;
/// two independent chains keep the floating-point pipes busy). The same
/// operations in the same order as the scalar code, so the same bits.
#[cfg(target_arch = "x86_64")]
mod sse2 {
    use super::{
        D, HI_MASK, INDEX_BITS, LN_IN_PLACE_MAX, LN2_HI, LN2_LO, N, TABLE, TWO_52, TWO_52_BITS,
        TWO_54,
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
            let pick = |f: fn(&super::Entry) -> f64| -> V {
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
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A double-double reference `ln x`, independent of the table and the
    /// polynomial: `e ln 2 + 2 atanh((m − 1)/(m + 1))` with `m ∈ [1/√2, √2)`,
    /// entirely in double-double.
    fn reference(x: f64) -> (f64, f64) {
        let (mut m, mut e) = (x, 0i32);
        while m < f64::MIN_POSITIVE {
            m *= TWO_54;
            e -= 54;
        }
        let bits = m.to_bits();
        e += ((bits >> 52) as i32) - 1023;
        m = f64::from_bits((bits & ((1 << 52) - 1)) | (1023 << 52));
        if m > std::f64::consts::SQRT_2 {
            m /= 2.0;
            e += 1;
        }
        // m − 1 and m + 1 are not exact here in general: split them.
        let (num, num_lo) = two_sum(m, -1.0);
        let (den, den_lo) = two_sum(m, 1.0);
        // s = (num + num_lo) / (den + den_lo) in double-double.
        let q = num / den;
        let (p, pe) = two_prod(q, den);
        let r = (((num - p) - pe) + num_lo - q * den_lo) / den;
        let s = two_sum(q, r);
        let s2 = dd_mul(s, s);
        let mut term = s;
        let mut sum = (0.0, 0.0);
        for k in 0..40 {
            sum = dd_add(sum, dd_div(term, (2 * k + 1) as f64));
            term = dd_mul(term, s2);
        }
        let atanh2 = (2.0 * sum.0, 2.0 * sum.1);
        let e_ln2 = dd_mul(LN2, (f64::from(e), 0.0));
        dd_add(e_ln2, atanh2)
    }

    fn ulp(y: f64) -> f64 {
        let a = y.abs();
        if a == 0.0 {
            return f64::from_bits(1);
        }
        let next = f64::from_bits(a.to_bits() + 1);
        next - a
    }

    /// Error of `y` against the double-double reference, in ulps of `y`.
    fn error_ulps(x: f64, y: f64) -> f64 {
        let (hi, lo) = reference(x);
        let diff = (y - hi) - lo;
        (diff / ulp(hi)).abs()
    }

    /// Distance in ulps between two finite doubles of the same sign (or
    /// zeros).
    fn ulp_distance(a: f64, b: f64) -> u64 {
        let key = |v: f64| {
            let bits = v.to_bits() as i64;
            if bits < 0 { i64::MIN - bits } else { bits }
        };
        key(a).abs_diff(key(b))
    }

    struct Stats {
        count: usize,
        max_libm_ulps: u64,
        differ: usize,
        max_ref_ulps: f64,
        max_libm_ref_ulps: f64,
    }

    impl Stats {
        fn new() -> Self {
            Stats {
                count: 0,
                max_libm_ulps: 0,
                differ: 0,
                max_ref_ulps: 0.0,
                max_libm_ref_ulps: 0.0,
            }
        }

        fn check(&mut self, x: f64, with_reference: bool) {
            if with_reference {
                self.max_libm_ref_ulps = self.max_libm_ref_ulps.max(error_ulps(x, x.ln()));
            }
            let y = ln(x);
            let libm = x.ln();
            let d = ulp_distance(y, libm);
            assert!(d <= 1, "ln({x:e}) = {y:e}, f64::ln = {libm:e}: {d} ulps");
            self.count += 1;
            self.max_libm_ulps = self.max_libm_ulps.max(d);
            self.differ += usize::from(d != 0);
            if with_reference {
                let err = error_ulps(x, y);
                assert!(
                    err <= 0.51,
                    "ln({x:e}) = {y:e}: {err} ulps from the reference"
                );
                self.max_ref_ulps = self.max_ref_ulps.max(err);
            }
        }
    }

    fn m_lo(m: f64, m_hi: f64) -> f64 {
        m - m_hi
    }

    #[test]
    fn the_table_is_consistent() {
        for (i, entry) in TABLE.iter().enumerate() {
            let (lo, hi) = interval(i);
            assert!(lo < hi && lo > 0.70 && hi < 1.42, "interval {i}");
            // r = m c − 1 is monotone in m: its extremes are at the ends.
            let ends = [lo, f64::from_bits(hi.to_bits() - 1)];
            let r_max = ends
                .iter()
                .map(|&m| (m * entry.c - 1.0).abs())
                .fold(0.0, f64::max);
            if entry.c == 1.0 {
                // r = m − 1 exactly; the tail's remainder |r|⁹/9 stays
                // below 2^-62 |r|.
                assert!((I_ONE - 1..=I_ONE + 1).contains(&i), "entry {i}");
                assert!(r_max < 0.006, "entry {i}: |r| up to {r_max}");
            } else {
                // |r| < 2^-8 makes r exact (below), and Fast2Sum needs
                // |h| ≥ |r| (e = 0; for e ≠ 0, |h| > 0.3).
                assert!(r_max < 1.0 / 256.0, "entry {i}: |r| up to {r_max}");
                assert!(entry.t_hi.abs() >= r_max, "entry {i}: {r_max}");
            }
            // c has at most 9 significant bits, so m_hi c and m_lo c are exact.
            assert_eq!(entry.c.to_bits() & ((1 << 44) - 1), 0, "entry {i}");
            // And r = (m_hi c − 1) + m_lo c is computed exactly.
            let mut rng = ChaCha8Rng::seed_from_u64(i as u64);
            for _ in 0..20_000 {
                let m = f64::from_bits(rng.random_range(lo.to_bits()..hi.to_bits()));
                let m_hi = f64::from_bits(m.to_bits() & HI_MASK);
                let (a, b) = (m_hi * entry.c - 1.0, m_lo(m, m_hi) * entry.c);
                let (_, err) = two_sum(a, b);
                assert_eq!(err, 0.0, "entry {i}, m = {m}");
                let (p, p_err) = two_prod(m_hi, entry.c);
                assert_eq!(p_err, 0.0);
                assert_eq!(two_prod(m_lo(m, m_hi), entry.c).1, 0.0);
                assert!(p - 1.0 == a && two_sum(p, -1.0).1 == 0.0);
            }
            // −ln c to double-double precision: against f64::ln within 1 ulp.
            let t = entry.t_hi + entry.t_lo;
            assert!(ulp_distance(t, -entry.c.ln()) <= 1, "entry {i}");
            // t_hi is a multiple of 2^-42.
            let scaled = entry.t_hi * 4_398_046_511_104.0;
            assert_eq!(scaled, scaled.round(), "entry {i}");
        }
        assert_eq!(TABLE.iter().filter(|e| e.c == 1.0).count(), 3);
        let (lo, hi) = interval(I_ONE);
        assert!(lo < 1.0 && 1.0 < hi);
        // ln 2 against the standard library's constant.
        assert_eq!(LN2.0, std::f64::consts::LN_2);
        assert!(LN2.1.abs() < 1e-16);
    }

    #[test]
    fn special_arguments() {
        assert_eq!(ln(1.0).to_bits(), 0.0f64.to_bits());
        let mut stats = Stats::new();
        // Exact powers of two, subnormal and normal.
        for k in -1074..1024 {
            let x = if k < -1022 {
                f64::from_bits(1 << (k + 1074))
            } else {
                f64::from_bits(((k + 1023) as u64) << 52)
            };
            stats.check(x, true);
        }
        // Around 1, the extremes and every subnormal binade's edges.
        let mut x = 1.0f64;
        let mut y = 1.0f64;
        for _ in 0..20_000 {
            x = f64::from_bits(x.to_bits() + 1);
            y = f64::from_bits(y.to_bits() - 1);
            stats.check(x, true);
            stats.check(y, true);
        }
        for x in [
            f64::MIN_POSITIVE,
            f64::from_bits(f64::MIN_POSITIVE.to_bits() - 1),
            f64::from_bits(f64::MIN_POSITIVE.to_bits() + 1),
            f64::MAX,
            f64::from_bits(f64::MAX.to_bits() - 1),
            f64::from_bits(1),
            f64::from_bits(2),
            f64::from_bits(3),
            std::f64::consts::E,
            std::f64::consts::SQRT_2,
            std::f64::consts::FRAC_1_SQRT_2,
            0.5,
            1.0 - 1e-9,
            1.0 + 1e-9,
        ] {
            stats.check(x, true);
        }
        // The edges of every table interval, in several binades.
        for i in 0..N {
            let (lo, _) = interval(i);
            for scale in [1.0, 0.5, 2.0, 2f64.powi(-600), 2f64.powi(700)] {
                for x in [lo, f64::from_bits(lo.to_bits() - 1)] {
                    stats.check(x * scale, true);
                }
            }
        }
        eprintln!(
            "{} special arguments: max {} ulp from f64::ln ({} differ), max {:.4} ulp from the reference (f64::ln: {:.4})",
            stats.count,
            stats.max_libm_ulps,
            stats.differ,
            stats.max_ref_ulps,
            stats.max_libm_ref_ulps
        );
        assert!(stats.max_ref_ulps <= 0.51);
    }

    /// Random arguments, uniform in the bits over the whole positive finite
    /// range (every binade equally), uniform in `(0, 1]` (the probabilities
    /// of the selection), near 1, and subnormal.
    fn random_arguments(seed: u64, n: usize, mut each: impl FnMut(f64)) {
        let mut r = ChaCha8Rng::seed_from_u64(seed);
        for i in 0..n {
            let x = match i % 4 {
                0 => f64::from_bits(r.random_range(1..0x7FF0_0000_0000_0000u64)),
                1 => 1.0 - r.random::<f64>(),
                2 => 1.0 + (r.random::<f64>() - 0.5) * 2f64.powi(-r.random_range(0..40)),
                _ => f64::from_bits(r.random_range(1..1u64 << 52)),
            };
            each(x);
        }
    }

    #[test]
    fn within_one_ulp_of_libm_over_millions_of_arguments() {
        let mut stats = Stats::new();
        random_arguments(0x106e_5eed, 4_000_000, |x| stats.check(x, false));
        eprintln!(
            "{} arguments: max {} ulp from f64::ln, {} differ",
            stats.count, stats.max_libm_ulps, stats.differ
        );
        assert_eq!(stats.count, 4_000_000);
        assert!(stats.max_libm_ulps <= 1);
        // Both are nearly correctly rounded: they rarely differ.
        assert!(
            stats.differ * 1000 < stats.count,
            "{} of {} differ",
            stats.differ,
            stats.count
        );
    }

    #[test]
    fn within_half_an_ulp_and_a_bit_of_the_true_logarithm() {
        let mut stats = Stats::new();
        random_arguments(0xacc_0ac7, 1_000_000, |x| stats.check(x, true));
        eprintln!(
            "{} arguments: max {} ulp from f64::ln ({} differ), max {:.4} ulp from the reference (f64::ln: {:.4})",
            stats.count,
            stats.max_libm_ulps,
            stats.differ,
            stats.max_ref_ulps,
            stats.max_libm_ref_ulps
        );
        assert!(stats.max_ref_ulps <= 0.51, "{}", stats.max_ref_ulps);
        // And the reference itself agrees with libm.
        random_arguments(7, 10_000, |x| {
            let (hi, _) = reference(x);
            assert!(ulp_distance(hi, x.ln()) <= 1, "{x:e}");
        });
    }

    #[test]
    fn the_batch_is_the_scalar_bit_for_bit() {
        let mut xs = Vec::new();
        random_arguments(99, 1_000_007, |x| {
            if x <= LN_IN_PLACE_MAX {
                xs.push(x);
            }
        });
        xs.extend([LN_IN_PLACE_MAX, f64::from_bits(1), f64::MIN_POSITIVE, 1.0]);
        let mut ys = xs.clone();
        ln_in_place(&mut ys);
        for (x, y) in xs.iter().zip(&ys) {
            assert_eq!(y.to_bits(), ln(*x).to_bits(), "{x:e}");
        }
    }

    #[test]
    fn logs_of_the_positive_entries_are_the_batch_and_zero_elsewhere() {
        // Every length up to 13 (the SSE2 chunks and every remainder), with
        // zeros, negative zeros and negatives among the arguments.
        let mut args = Vec::new();
        random_arguments(5, 1000, |x| {
            if x <= LN_IN_PLACE_MAX {
                args.push(x);
            }
        });
        for (k, x) in args.iter_mut().enumerate() {
            match k % 5 {
                1 => *x = 0.0,
                3 => *x = -0.0,
                4 if k % 10 == 4 => *x = -*x,
                _ => {}
            }
        }
        for len in 0..14 {
            for xs in args.chunks(len.max(1)).filter(|c| c.len() == len) {
                let mut out = vec![f64::NAN; len];
                ln_of_positive_into(xs, &mut out);
                for (x, y) in xs.iter().zip(&out) {
                    let expect = if *x > 0.0 { ln(*x) } else { 0.0 };
                    assert_eq!(y.to_bits(), expect.to_bits(), "{x:e}");
                }
            }
        }
    }
}
