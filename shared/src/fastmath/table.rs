//! The logarithm's table and constants: 256 intervals of the significand
//! with `c ≈ 1/m` and `−ln c` in double-double, all computed at compile
//! time from an exact double-double `ln` near 1 (no constant typed in).

/// Index bits of the table: 256 intervals of `m`.
pub(super) const INDEX_BITS: u32 = 8;
pub(super) const N: usize = 1 << INDEX_BITS;

/// Offset in bit space: `t = bits(x) + D` has the biased exponent of `x`'s
/// `e` and its top mantissa bits index the table. `m` then lies in
/// `[1 − D/2^53, 2 − D/2^52) ≈ [0.706, 1.412)`, and `m = 1` is in the middle
/// of interval 150. Intervals 149 to 151 have `c = 1`.
pub(super) const D: u64 = (150 << (52 - INDEX_BITS)) | (1 << (51 - INDEX_BITS));
pub(super) const I_ONE: usize = 150;

/// `2^54`: scales subnormals into the normal range, exactly.
pub(super) const TWO_54: f64 = 18_014_398_509_481_984.0;
/// `2^52`: the bits `0x433 << 52 | n` read as `2^52 + n`.
pub(super) const TWO_52: f64 = 4_503_599_627_370_496.0;
pub(super) const TWO_52_BITS: u64 = 0x4330_0000_0000_0000;
/// Keeps the top 26 bits of a significand (clears the low 27).
pub(super) const HI_MASK: u64 = !((1 << 27) - 1);

/// One table entry: `c ≈ 1/m` over the interval, `−ln c = t_hi + t_lo`.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(32))]
pub(super) struct Entry {
    pub(super) c: f64,
    pub(super) t_hi: f64,
    pub(super) t_lo: f64,
}

// --- Double-double arithmetic, for the compile-time table (and the tests) ---

/// `a + b = s + e` exactly (Knuth).
pub(super) const fn two_sum(a: f64, b: f64) -> (f64, f64) {
    let s = a + b;
    let bb = s - a;
    (s, (a - (s - bb)) + (b - bb))
}

/// Veltkamp's split: `a = hi + lo`, each with at most 26 significant bits.
pub(super) const fn split(a: f64) -> (f64, f64) {
    let t = 134_217_729.0 * a;
    let hi = t - (t - a);
    (hi, a - hi)
}

/// `a b = p + e` exactly (Dekker), without FMA.
pub(super) const fn two_prod(a: f64, b: f64) -> (f64, f64) {
    let p = a * b;
    let (ah, al) = split(a);
    let (bh, bl) = split(b);
    (p, ((ah * bh - p) + ah * bl + al * bh) + al * bl)
}

/// Double-double `(hi, lo)` sum, renormalised.
pub(super) const fn dd_add(a: (f64, f64), b: (f64, f64)) -> (f64, f64) {
    let (s, e) = two_sum(a.0, b.0);
    let e = e + (a.1 + b.1);
    two_sum(s, e)
}

/// Double-double product.
pub(super) const fn dd_mul(a: (f64, f64), b: (f64, f64)) -> (f64, f64) {
    let (p, e) = two_prod(a.0, b.0);
    let e = e + (a.0 * b.1 + a.1 * b.0);
    two_sum(p, e)
}

/// Double-double quotient `a / d` for a double `d`.
pub(super) const fn dd_div(a: (f64, f64), d: f64) -> (f64, f64) {
    let q = a.0 / d;
    let (p, e) = two_prod(q, d);
    let r = ((a.0 - p) - e + a.1) / d;
    two_sum(q, r)
}

/// `ln y` as a double-double for `y ∈ [1/2, 2]` with `y − 1` and `y + 1`
/// exact: `2 atanh(s)`, `s = (y − 1)/(y + 1)`, `|s| ≤ 1/3`, summed until the
/// terms are below `2^-110` relative.
pub(super) const fn dd_ln_near_one(y: f64) -> (f64, f64) {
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
pub(super) const fn round_to_42_bits(x: f64) -> f64 {
    const SCALE: f64 = 4_398_046_511_104.0; // 2^42
    const ROUND: f64 = 6_755_399_441_055_744.0; // 1.5 · 2^52
    ((x * SCALE + ROUND) - ROUND) / SCALE
}

/// `ln 2` as a double-double.
pub(super) const LN2: (f64, f64) = dd_ln_near_one(2.0);
/// `ln 2` rounded to 42 bits, so that `e · LN2_HI` is exact for `|e| < 2^11`.
pub(super) const LN2_HI: f64 = round_to_42_bits(LN2.0);
pub(super) const LN2_LO: f64 = (LN2.0 - LN2_HI) + LN2.1;

/// The `m` interval of table entry `i`: `[lo, hi)`.
pub(super) const fn interval(i: usize) -> (f64, f64) {
    let base = 1023u64 << 52;
    let lo = f64::from_bits(base + ((i as u64) << (52 - INDEX_BITS)) - D);
    let hi = f64::from_bits(base + ((i as u64 + 1) << (52 - INDEX_BITS)) - D);
    (lo, hi)
}

pub(super) const fn build_table() -> [Entry; N] {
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

pub(super) static TABLE: [Entry; N] = build_table();
