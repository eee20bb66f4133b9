//! Equations (1) and (4) keep the belief a distribution: after every update,
//! with one or several UAV readings, the belief sums to 1 within 1e-9 and
//! has no negative or NaN entry; and equation (4) equals the textbook product
//! `b(s) Π_i P(ω_i | s) / Σ_{s'} …` computed from the raw likelihoods.

#![allow(clippy::unwrap_used)]

use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, RngSeed};
use rand::RngExt;
use shared::belief::Belief;
use shared::grid::{Action, GridWorld};
use shared::rng::{ChaCha8Rng, Stream, stream_rng, uniform01};
use shared::scenario::Scenario;
use shared::textbook::mi::Likelihood;

fn config(cases: u32) -> Config {
    Config {
        cases,
        rng_algorithm: RngAlgorithm::ChaCha,
        rng_seed: RngSeed::Fixed(0x0be1_1ef5),
        failure_persistence: None,
        ..Config::default()
    }
}

/// Sum 1 within 1e-9, every entry finite and in [0, 1].
fn assert_distribution(b: &[f64], what: &str) {
    assert!(
        b.iter().all(|x| x.is_finite() && (0.0..=1.0).contains(x)),
        "{what}: {b:?}"
    );
    let sum: f64 = b.iter().sum();
    assert!((sum - 1.0).abs() <= 1e-9, "{what}: sum {sum}");
}

/// A random belief over `n` states, some entries exactly zero.
fn random_belief(r: &mut ChaCha8Rng, n: usize) -> Vec<f64> {
    let mut b: Vec<f64> = (0..n)
        .map(|_| {
            if r.random_range(0..3) == 0 {
                0.0
            } else {
                r.random_range(0.0..1.0)
            }
        })
        .collect();
    if b.iter().all(|&x| x == 0.0) {
        b[r.random_range(0..n)] = 1.0;
    }
    let total: f64 = b.iter().sum();
    b.iter_mut().for_each(|x| *x /= total);
    b
}

/// A state drawn from `b`.
fn draw(b: &[f64], u: f64) -> usize {
    let mut acc = 0.0;
    for (s, &p) in b.iter().enumerate() {
        acc += p;
        if u < acc {
            return s;
        }
    }
    b.iter().rposition(|&p| p > 0.0).unwrap()
}

proptest! {
    #![proptest_config(config(128))]

    #[test]
    fn every_update_of_the_paper_robot_keeps_a_distribution(seed in any::<u64>(), steps in 1usize..12) {
        let scenario = Scenario::paper();
        let world = GridWorld::new(&scenario).unwrap();
        let mut r = stream_rng(seed, Stream::Test, 0, 0, 0);
        let start = random_belief(&mut r, 64);
        let mut cell = draw(&start, uniform01(&mut r));
        let mut b = Belief::from_probabilities(start).unwrap();
        for t in 0..steps {
            // Equation (1): a random action and the robot's own reading.
            let action = Action::ALL[r.random_range(0..5)];
            cell = world.sample_motion(cell, action, uniform01(&mut r));
            let o = world.sample_robot_reading(cell, uniform01(&mut r));
            b.update(world.pomdp(), action.index(), o).unwrap();
            assert_distribution(b.as_slice(), "after equation (1)");
            // Equation (4): 0 to 4 UAV readings of the true cell at once.
            let k = r.random_range(0..=4);
            let uavs: Vec<usize> = (0..k).map(|_| r.random_range(0..12)).collect();
            let readings: Vec<usize> = uavs
                .iter()
                .map(|&u| world.uav_source_at(u, t).reading_for_uniform(cell, uniform01(&mut r)))
                .collect();
            let before = b.as_slice().to_vec();
            b.fold_likelihoods(uavs.iter().zip(&readings).map(|(&u, &o)| world.uav_source_at(u, t).likelihood(o)))
                .unwrap();
            assert_distribution(b.as_slice(), "after equation (4)");
            // The textbook product from the scenario's raw likelihoods.
            let mut expect = before;
            for (&u, &o) in uavs.iter().zip(&readings) {
                let raw = Likelihood::scenario_uav(&scenario, u, t);
                expect.iter_mut().zip(raw.row(o)).for_each(|(x, p)| *x *= p);
            }
            let total: f64 = expect.iter().sum();
            for (x, y) in b.as_slice().iter().zip(&expect) {
                prop_assert!((x - y / total).abs() <= 1e-12, "{} vs {}", x, y / total);
            }
        }
    }

    #[test]
    fn folding_arbitrary_likelihoods_keeps_a_distribution_or_changes_nothing(
        seed in any::<u64>(),
        n in 1usize..9,
        k in 1usize..6,
    ) {
        // Likelihood vectors with zeros and entries down to 1e-300, so that
        // products can underflow: each fold either leaves a distribution or
        // reports an impossible reading and leaves the belief unchanged.
        let mut r = stream_rng(seed, Stream::Test, 1, 0, 0);
        let mut b = Belief::from_probabilities(random_belief(&mut r, n)).unwrap();
        for _ in 0..k {
            let l: Vec<f64> = (0..n)
                .map(|_| match r.random_range(0..4) {
                    0 => 0.0,
                    1 => 10f64.powi(-r.random_range(1..300)),
                    _ => r.random_range(0.0..1.0),
                })
                .collect();
            let before = b.clone();
            match b.fold_likelihood(&l) {
                Ok(()) => assert_distribution(b.as_slice(), "after a fold"),
                Err(_) => prop_assert_eq!(&b, &before),
            }
        }
    }
}

// A subnormal evidence (the sum below about 5.6e-309): `1 / sum` overflows.
// `normalise` used to multiply by it and return `[inf, NaN]` as `Ok`; the
// property test above draws no such evidence.
#[test]
fn a_subnormal_evidence_still_gives_a_distribution() {
    let mut b = Belief::from_probabilities(vec![0.5, 0.5]).unwrap();
    b.fold_likelihood(&[1e-310, 0.0]).unwrap();
    assert_distribution(b.as_slice(), "after a subnormal evidence");
    assert_eq!(b.as_slice(), &[1.0, 0.0]);
    let mut c = Belief::from_probabilities(vec![0.25, 0.75]).unwrap();
    c.fold_likelihood(&[3e-310, 1e-310]).unwrap();
    assert_distribution(c.as_slice(), "after a subnormal evidence");
    assert!((c.as_slice()[0] - 0.5).abs() < 1e-9, "{:?}", c.as_slice());
}
