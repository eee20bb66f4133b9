//! The fast logarithm: its table, special arguments and accuracy against libm, batch against scalar.

use super::table::*;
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
        stats.count, stats.max_libm_ulps, stats.differ, stats.max_ref_ulps, stats.max_libm_ref_ulps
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
        stats.count, stats.max_libm_ulps, stats.differ, stats.max_ref_ulps, stats.max_libm_ref_ulps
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
