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

//!
//! The files: `table` (the table and its constants, built at compile time),
//! `sse2` (four arguments at a time on x86_64; the scalar code below is its
//! twin, operation for operation).

#[cfg(target_arch = "x86_64")]
mod sse2;
pub(crate) mod sum;
mod table;

pub(crate) use sum::Sum;
use table::{D, HI_MASK, INDEX_BITS, LN2_HI, LN2_LO, N, TABLE, TWO_52, TWO_52_BITS, TWO_54};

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

#[cfg(test)]
mod tests;
