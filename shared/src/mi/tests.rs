//! Mutual information: a channel by hand, the lazy bounds, joint-reading bookkeeping.

use super::*;

/// A random `m`-reading likelihood over `n` states, with zeros (every
/// state's column sums to 1).
fn random_source(r: &mut rand_chacha::ChaCha8Rng, n: usize, m: usize) -> Source {
    use rand::RngExt;
    let cols: Vec<Vec<f64>> = (0..n)
        .map(|_| {
            let mut c: Vec<f64> = (0..m)
                .map(|_| r.random_range(0..4) as f64 * r.random_range(0.0..1.0))
                .collect();
            if c.iter().all(|&x| x == 0.0) {
                c[0] = 1.0;
            }
            let t: f64 = c.iter().sum();
            c.iter().map(|x| x / t).collect()
        })
        .collect();
    Source::from_fn(m, n, |o, s| cols[s][o]).unwrap()
}

/// A random belief over `n` states, with zeros.
fn random_belief(r: &mut rand_chacha::ChaCha8Rng, n: usize) -> Vec<f64> {
    use rand::RngExt;
    let mut b: Vec<f64> = (0..n)
        .map(|_| r.random_range(0..3) as f64 * r.random_range(0.0..1.0))
        .collect();
    if b.iter().all(|&x| x == 0.0) {
        b[0] = 1.0;
    }
    let t: f64 = b.iter().sum();
    b.iter_mut().for_each(|x| *x /= t);
    b
}

#[test]
fn a_binary_symmetric_channel_by_hand() {
    // Uniform binary state, reading flips with 0.1: I = ln 2 − H(0.1).
    let src = Source::from_rows(&[vec![0.9, 0.1], vec![0.1, 0.9]]).unwrap();
    let h01 = -(0.1f64 * 0.1f64.ln() + 0.9 * 0.9f64.ln());
    let expect = 2f64.ln() - h01;
    let b = [0.5, 0.5];
    assert!((mutual_information(&b, &[&src]) - expect).abs() < 1e-15);
    assert!((JointReadings::new(&b).value_with(&src) - expect).abs() < 1e-15);
    assert!((conditional_entropy(&b, &[&src]) - h01).abs() < 1e-15);
    // A certain belief learns nothing; the empty set gives nothing.
    assert!(mutual_information(&[1.0, 0.0], &[&src, &src]) < 1e-15);
    assert_eq!(mutual_information(&b, &[]), 0.0);
}

#[test]
fn both_bounds_of_the_lazy_greedy_hold() {
    // Random sources (some zero likelihoods: infinite divergences) and
    // beliefs (some zero entries), the quick and the refined bound.
    use rand::{RngExt, SeedableRng};
    let mut r = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    for trial in 0..3000 {
        let (n, m) = (r.random_range(1..8usize), r.random_range(1..5usize));
        let src = random_source(&mut r, n, m);
        let b = random_belief(&mut r, n);
        let f = mutual_information(&b, &[&src]);
        let quick = quick_bound(&b, &src);
        let refined = single_bound(&b, belief_mass(&b), &src, &mut Vec::new());
        assert!(quick >= f && refined >= f, "{trial}: {quick} {refined} {f}");
    }
}

#[test]
fn pushing_keeps_only_possible_joint_readings() {
    // A perfect sensor: after one push, two classes remain (of 2); after
    // a second copy, still two (the mixed readings are impossible).
    let src = Source::from_rows(&[vec![1.0, 0.0], vec![0.0, 1.0]]).unwrap();
    let mut joint = JointReadings::new(&[0.5, 0.5]);
    joint.push(&src);
    joint.push(&src);
    assert_eq!(joint.n_classes(), 2);
    assert_eq!(joint.len(), 2);
    assert!((joint.value() - 2f64.ln()).abs() < 1e-15);
    let other = Source::from_rows(&[vec![1.0, 0.0, 0.5], vec![0.0, 1.0, 0.5]]).unwrap();
    assert!(joint.value_with(&other).is_nan());
}

/// Every value an evaluation can give, for `sources` under `b`: `f(A)`,
/// `f(A ∪ {j})` one by one and batched, and the noise, after pushing the
/// first zero, one and two sources.
fn all_values(b: &[f64], sources: &[&Source]) -> Vec<u64> {
    let mut out = Vec::new();
    let mut joint = JointReadings::new(b);
    let mut scratch = Scratch::default();
    for pushed in 0..3.min(sources.len()) {
        out.push(joint.value().to_bits());
        for src in sources {
            let noise = joint.source_noise(src, &mut scratch);
            out.push(noise.to_bits());
            out.push(joint.value_with_scratch(src, noise, &mut scratch).to_bits());
            out.push(joint.value_with(src).to_bits());
        }
        let (mut noises, mut values) = (vec![0.0; sources.len()], vec![0.0; sources.len()]);
        joint.values_with_batch(sources, &mut noises, &mut values, &mut scratch);
        out.extend(noises.iter().chain(&values).map(|x| x.to_bits()));
        joint.push(sources[pushed]);
    }
    out.push(mutual_information(b, &sources[..3.min(sources.len())]).to_bits());
    out
}

/// [`all_values`] through the SSE2 kernels and through their scalar twins.
fn both_ways(b: &[f64], sources: &[&Source]) -> (Vec<u64>, Vec<u64>) {
    use super::kernels::SCALAR_ONLY;
    let vector = all_values(b, sources);
    SCALAR_ONLY.with(|s| s.set(true));
    let scalar = all_values(b, sources);
    SCALAR_ONLY.with(|s| s.set(false));
    (vector, scalar)
}

#[test]
fn the_sse2_kernels_are_their_scalar_twins_bit_for_bit() {
    // The grid's UAV sources (the dense kernel's shape: one or two
    // exceptions per class) under random beliefs with zeros, and random
    // small sources (every length modulo four in the term sums).
    use rand::{RngExt, SeedableRng};
    let mut r = rand_chacha::ChaCha8Rng::seed_from_u64(23);
    let grid = crate::grid::GridWorld::new(&crate::scenario::Scenario::paper()).unwrap();
    let n = grid.pomdp().n_states();
    for t in 0..6 {
        let sources = grid.uav_sources_at(t);
        let sources: Vec<&Source> = sources.iter().collect();
        for _ in 0..4 {
            let b = random_belief(&mut r, n);
            let (vector, scalar) = both_ways(&b, &sources);
            assert_eq!(vector, scalar, "grid step {t}");
        }
    }
    for trial in 0..300 {
        let (n, m) = (r.random_range(1..12usize), r.random_range(1..7usize));
        let sources: Vec<Source> = (0..3).map(|_| random_source(&mut r, n, m)).collect();
        let sources: Vec<&Source> = sources.iter().collect();
        let b = random_belief(&mut r, n);
        let (vector, scalar) = both_ways(&b, &sources);
        assert_eq!(vector, scalar, "trial {trial}");
    }
}
