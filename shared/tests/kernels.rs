//! The SSE2 kernels against their scalar twins, bit for bit, through the
//! public API.
//!
//! `fastmath::ln_in_place` takes four logarithms at a time with SSE2 on
//! x86_64 and the rest with the scalar code that `fastmath::ln` runs, so
//! every length from 0 to 17 at every offset puts each argument once in a
//! vector lane and once through the scalar path. (The kernels of `mi`,
//! `terms_by_four` and `dense_terms`, have scalar twins that no public entry
//! reaches on x86_64: `mi`'s unit tests switch to them and compare every
//! value bit for bit.)

#![allow(clippy::unwrap_used)]

use rand::RngExt;
use shared::fastmath::{LN_IN_PLACE_MAX, ln, ln_in_place};
use shared::rng::{Stream, stream_rng};

/// Probabilities and beyond: uniform in `[0, 1)`, log-uniform down to the
/// subnormals, values next to 1, and the edges of the domain.
fn arguments() -> Vec<f64> {
    let mut r = stream_rng(17, Stream::Test, 0, 0, 0);
    let mut xs = vec![
        f64::from_bits(1),
        f64::MIN_POSITIVE,
        f64::MIN_POSITIVE * (1.0 - f64::EPSILON),
        1.0,
        1.0 - f64::EPSILON / 2.0,
        1.0 + f64::EPSILON,
        0.5,
        2.0,
        LN_IN_PLACE_MAX,
    ];
    for k in 0..20_000 {
        let x = match k % 4 {
            0 => r.random_range(f64::MIN_POSITIVE..1.0),
            1 => 2f64.powf(-r.random_range(0.0..1074.0)),
            2 => 1.0 + r.random_range(-1e-6..1e-6),
            _ => r.random_range(1.0..1e6),
        };
        if x > 0.0 && x <= LN_IN_PLACE_MAX {
            xs.push(x);
        }
    }
    xs
}

#[test]
fn the_batched_logarithm_is_the_scalar_one_at_every_length_and_offset() {
    let xs = arguments();
    for len in 0..=17 {
        for offset in 0..4 {
            for chunk in xs[offset..].chunks(len.max(1)).take(300) {
                let mut ys = chunk.to_vec();
                ln_in_place(&mut ys);
                for (x, y) in chunk.iter().zip(&ys) {
                    assert_eq!(y.to_bits(), ln(*x).to_bits(), "len {len}: ln({x:e})");
                }
            }
        }
    }
}

#[test]
fn the_scalar_logarithm_is_within_one_ulp_of_libm() {
    for x in arguments() {
        let (ours, libm) = (ln(x), x.ln());
        let ulps = (ours.to_bits() as i64 - libm.to_bits() as i64).unsigned_abs();
        assert!(
            ulps <= 1 || (ours == 0.0 && libm == 0.0),
            "ln({x:e}) = {ours} vs {libm}"
        );
    }
}
