//! The fast simulation against its oracle: every way of finding the best
//! vector against the first maximum of every `sparse::dot` (ties, near
//! ties, wide and narrow supports, masses down to `1e-300`), and
//! [`returns`] against [`returns_reference`] bit for bit on random models
//! with absorbing states, the maze and Tag, whole, in chunks and with trees
//! too small to hold much.

use proptest::prelude::*;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::best::{BestVector, HEAVY};
use super::update::Update;
use super::*;
use crate::models::definition::build;
use crate::models::{maze::Maze, tag::Tag};
use crate::pbvi::{AlphaVector, policy_from_alpha_vectors};
use crate::pomdp::PomdpBuilder;
use crate::solver::sparse::{Scratch, dot, successors};

/// The reference's choice as an index: the first vector with the largest
/// `sparse::dot` above `-∞`.
fn first_best(vectors: &[AlphaVector], b: &[(u32, f64)]) -> Option<usize> {
    let mut best = (None, f64::NEG_INFINITY);
    for (i, alpha) in vectors.iter().enumerate() {
        let v = dot(&alpha.values, b);
        if v > best.1 {
            best = (Some(i), v);
        }
    }
    best.0
}

/// `n` vectors over `n_states` states made to tie: fresh values, exact
/// copies (with another action), copies moved by a few ulps at one state,
/// constant vectors, and copies raised to their maximum at some states (a
/// bound without slack there).
fn vectors(r: &mut ChaCha8Rng, n: usize, n_states: usize) -> Vec<AlphaVector> {
    let mut out: Vec<AlphaVector> = Vec::with_capacity(n);
    for _ in 0..n {
        let action = r.random_range(0..4);
        let kind = if out.is_empty() {
            0
        } else {
            r.random_range(0..5)
        };
        let mut values: Vec<f64> = match kind {
            0 => (0..n_states).map(|_| r.random_range(-50.0..50.0)).collect(),
            3 => vec![r.random_range(-5.0..5.0); n_states],
            _ => out[r.random_range(0..out.len())].values.clone(),
        };
        let s = r.random_range(0..n_states);
        match kind {
            2 => {
                let ulps = r.random_range(-3i64..=3);
                values[s] = f64::from_bits((values[s].to_bits() as i64 + ulps) as u64);
            }
            4 => {
                let hi = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                for v in values.iter_mut().skip(s) {
                    if r.random_bool(0.5) {
                        *v = hi;
                    }
                }
            }
            _ => {}
        }
        out.push(AlphaVector { action, values });
    }
    out
}

/// A sparse belief over `n_states` states: a random support, a few heavy
/// entries and a tail of masses from `1e-1` down to `1e-300`, normalised.
fn belief(r: &mut ChaCha8Rng, n_states: usize) -> Vec<(u32, f64)> {
    let k = r.random_range(1..=n_states);
    let mut states: Vec<u32> = (0..n_states as u32).collect();
    for i in 0..k {
        let j = r.random_range(i..n_states);
        states.swap(i, j);
    }
    states.truncate(k);
    states.sort_unstable();
    let heavy = r.random_range(1..=HEAVY + 2);
    let mut b: Vec<(u32, f64)> = states
        .iter()
        .map(|&s| {
            let p = if r.random_range(0..k) < heavy {
                r.random_range(0.1..1.0)
            } else {
                10f64.powf(-r.random_range(1.0..300.0))
            };
            (s, p)
        })
        .collect();
    let total: f64 = b.iter().map(|&(_, p)| p).sum();
    b.iter_mut().for_each(|e| e.1 /= total);
    b.retain(|&(_, p)| p > 0.0);
    b
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

    // By state, bounded (whatever the tail), by vector and the choice
    // among them all pick the reference's vector.
    #[test]
    fn every_way_finds_the_first_best_vector(
        seed in any::<u64>(),
        n_states in 1usize..=64,
        n in 1usize..=48,
    ) {
        let mut r = ChaCha8Rng::seed_from_u64(seed);
        let vs = vectors(&mut r, n, n_states);
        let mut best = BestVector::new(&vs, n_states);
        for _ in 0..4 {
            let b = belief(&mut r, n_states);
            let want = first_best(&vs, &b);
            prop_assert!(want.is_some());
            let ways = best.every_way(&b);
            if let Some((estimated, _)) = ways.estimated {
                prop_assert_eq!(estimated, want, "{:?}", b);
            }
            prop_assert_eq!(ways.by_vector, want);
            if let Some((bounded, _)) = ways.bounded {
                prop_assert_eq!(bounded, want, "{:?}", b);
            }
            prop_assert_eq!(best.action(&b), vs[want.unwrap_or(0)].action);
        }
    }
}

/// A belief of `HEAVY` states of mass `heavy` each and 16 more sharing
/// the rest `m_L`, and 20 vectors that cannot win (0 on `H`, `1 / (2 m_L)`
/// on the rest: a value and a bound of 1/2, below the winners' 1).
fn tie_case(heavy: f64) -> (Vec<(u32, f64)>, Vec<AlphaVector>) {
    let n_states = HEAVY + 16;
    let tail = (1.0 - heavy * HEAVY as f64) / 16.0;
    let b = (0..n_states as u32)
        .map(|s| (s, if (s as usize) < HEAVY { heavy } else { tail }))
        .collect();
    let far = (0..n_states).map(|s| if s < HEAVY { 0.0 } else { 0.5 / (16.0 * tail) });
    let losers = (0..20)
        .map(|_| AlphaVector {
            action: 2,
            values: far.clone().collect(),
        })
        .collect();
    (b, losers)
}

// Exact ties (dyadic masses and small integers: every sum exact). Vector
// 1, 0 or 2 in turn, has the highest bound, so it is the vector the others'
// bounds are held against; vector 0, constant 1, has the same value 1 and
// a bound of exactly 1 before the margin, and must win. The bound keeps
// only those two of the 22.
#[test]
fn the_bounded_scan_breaks_ties_as_the_reference() {
    let n_states = HEAVY + 16;
    let alternate: Vec<f64> = (0..n_states).map(|s| 2.0 * (s % 2) as f64).collect();
    // Masses 7/64 on H and 1/128 on the rest (m_L = 1/8; vector 1's bound
    // 9/8), then 1/16 and 1/32 (m_L = 1/2; its bound 3/2).
    for heavy in [7.0 / 64.0, 1.0 / 16.0] {
        let (b, losers) = tie_case(heavy);
        let winners = [
            AlphaVector {
                action: 0,
                values: vec![1.0; n_states],
            },
            AlphaVector {
                action: 1,
                values: alternate.clone(),
            },
        ];
        let vs = [winners.to_vec(), losers].concat();
        assert_eq!(dot(&vs[0].values, &b), 1.0);
        assert_eq!(dot(&vs[1].values, &b), 1.0);
        let mut best = BestVector::new(&vs, n_states);
        let ways = best.every_way(&b);
        assert_eq!(ways.bounded, Some((Some(0), 2)), "{heavy}");
        assert_eq!(ways.estimated.map(|w| w.0), Some(Some(0)));
        assert_eq!(ways.by_vector, Some(0));
        assert_eq!(best.action(&b), 0);
    }
}

// Two vectors single precision cannot tell apart (both round to 1): their
// estimates tie and the first is the first of the best, but the second is
// higher by 2^-40 and must win, from its exact sum. Twenty-two vectors far
// below are left out.
#[test]
fn the_estimate_keeps_what_single_precision_cannot_tell_apart() {
    let n_states = 32;
    let c = 1.0 + 2f64.powi(-30);
    let mut vs = vec![
        AlphaVector {
            action: 0,
            values: vec![c; n_states],
        },
        AlphaVector {
            action: 1,
            values: vec![c + 2f64.powi(-40); n_states],
        },
    ];
    vs.extend((0..22).map(|_| AlphaVector {
        action: 2,
        values: vec![0.5; n_states],
    }));
    // Over 25 states of mass 1/25 the single-precision sums come to
    // 0.99999994, under `C_0`.
    let b: Vec<(u32, f64)> = (0..25).map(|s| (s, 1.0 / 25.0)).collect();
    assert!(dot(&vs[1].values, &b) > dot(&vs[0].values, &b));
    assert!(dot(&vs[0].values, &b) > 1.0);
    let mut best = BestVector::new(&vs, n_states);
    let ways = best.every_way(&b);
    assert_eq!(ways.estimated, Some((Some(1), 2)));
    assert_eq!(ways.by_vector, Some(1));
    assert_eq!(best.action(&b), 1);
}

// The argmax with the lower estimate: over 25 states of mass 1/25,
// vector 0's values round down in single precision and vector 1's up (but
// at its last state, lower by 2^-30 than vector 0's and rounding to the
// same), so vector 1 has the best estimate by two units in the last place
// while vector 0's dot product is the higher. Only the margin keeps
// vector 0.
#[test]
fn the_estimate_keeps_the_argmax_it_ranks_second() {
    let n_states = 32;
    let mid = 1.0 + 2f64.powi(-24);
    let (mut first, mut second) = (vec![1.0; n_states], vec![1.0; n_states]);
    for s in 0..24 {
        (first[s], second[s]) = (mid - 2f64.powi(-40), mid + 2f64.powi(-40));
    }
    second[24] = 1.0 - 2f64.powi(-30);
    let mut vs = vec![
        AlphaVector {
            action: 0,
            values: first,
        },
        AlphaVector {
            action: 1,
            values: second,
        },
    ];
    // Two more far below: four vectors, the columns' full groups of four.
    vs.extend((0..2).map(|_| AlphaVector {
        action: 2,
        values: vec![0.5; n_states],
    }));
    let b: Vec<(u32, f64)> = (0..25).map(|s| (s, 1.0 / 25.0)).collect();
    assert!(dot(&vs[0].values, &b) > dot(&vs[1].values, &b));
    let rounded = |v: &AlphaVector| [0, 24].map(|s| v.values[s] as f32);
    assert_eq!(rounded(&vs[0]), [1.0, 1.0]);
    assert_eq!(rounded(&vs[1]), [1.0 + f32::EPSILON, 1.0]);
    let mut best = BestVector::new(&vs, n_states);
    let ways = best.every_way(&b);
    assert_eq!(ways.estimated, Some((Some(0), 2)));
    assert_eq!(best.action(&b), 0);
}

/// A random model of up to 40 states: sparse transitions, noisy
/// observations (so that beliefs keep wide supports), some states
/// absorbing, a random start belief.
fn random_model(r: &mut ChaCha8Rng) -> Pomdp {
    let n = r.random_range(2..=40);
    let (n_a, n_o) = (r.random_range(1..=3), r.random_range(1..=5));
    let mut m = PomdpBuilder::new(n, n_a, n_o);
    for s in 0..n {
        let absorbing = r.random_bool(0.15);
        for a in 0..n_a {
            if absorbing {
                m.transition(s, a, s, 1.0);
                continue;
            }
            let mut targets: Vec<(usize, f64)> = (0..r.random_range(1..=3))
                .map(|_| (r.random_range(0..n), r.random_range(0.1..1.0)))
                .collect();
            targets.sort_unstable_by_key(|t| t.0);
            targets.dedup_by_key(|t| t.0);
            let total: f64 = targets.iter().map(|t| t.1).sum();
            for (s2, p) in targets {
                m.transition(s, a, s2, p / total);
            }
            m.reward(s, a, r.random_range(-10.0..10.0));
        }
    }
    for s2 in 0..n {
        for a in 0..n_a {
            let q: Vec<f64> = (0..n_o).map(|_| r.random_range(0.0..1.0)).collect();
            let total: f64 = q.iter().sum();
            for (o, q) in q.into_iter().enumerate() {
                m.observation(s2, a, o, q / total);
            }
        }
    }
    let b0: Vec<f64> = (0..n).map(|_| r.random_range(0.0..1.0)).collect();
    let total: f64 = b0.iter().sum();
    m.initial_belief(b0.into_iter().map(|p| p / total).collect());
    m.gamma([0.5, 0.9, 0.95][r.random_range(0..3)]);
    m.build().expect("a valid model")
}

/// A policy of `vectors` random vectors (some tying) for `m`.
fn random_policy(r: &mut ChaCha8Rng, m: &Pomdp, n: usize) -> Policy {
    let mut vs = vectors(r, n, m.n_states());
    vs.iter_mut()
        .for_each(|v| v.action = r.random_range(0..m.n_actions()));
    policy_from_alpha_vectors(m, vs).expect("fits the model")
}

/// `returns` of `episodes`, whole, in two chunks and with small trees, all
/// equal to the reference's.
fn check_returns(m: &Pomdp, p: &Policy, episodes: u64, seed: u64) -> Result<(), TestCaseError> {
    let want = returns_reference(m, p, 0..episodes, seed);
    prop_assert_eq!(&returns(m, p, 0..episodes, seed), &want);
    let split = episodes / 3;
    let chunks = [
        returns(m, p, 0..split, seed),
        returns(m, p, split..episodes, seed),
    ]
    .concat();
    prop_assert_eq!(&chunks, &want);
    for max_entries in [0, 40] {
        prop_assert_eq!(&returns_with(m, p, 0..episodes, seed, max_entries), &want);
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    // Random models (absorbing states, wide beliefs) and policies (ties):
    // the returns are the reference's, bit for bit.
    #[test]
    fn returns_are_the_reference_on_random_models(seed in any::<u64>()) {
        let mut r = ChaCha8Rng::seed_from_u64(seed);
        let m = random_model(&mut r);
        let n = r.random_range(1..=40);
        let p = random_policy(&mut r, &m, n);
        check_returns(&m, &p, 12, seed)?;
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 32, ..ProptestConfig::default() })]

    // The update is the reference's successor for the observation, bit
    // for bit: on models of up to 40 states (the bitmap read back) and of
    // up to 3000 with transitions far apart (the states sorted).
    #[test]
    fn the_update_is_the_reference_successor(seed in any::<u64>()) {
        let mut r = ChaCha8Rng::seed_from_u64(seed);
        let m = if r.random_bool(0.5) { random_model(&mut r) } else { wide_model(&mut r) };
        let mut update = Update::new(m.n_states());
        let mut scratch = Scratch::new(m.n_states());
        let mut out = Vec::new();
        for _ in 0..8 {
            let b = belief(&mut r, m.n_states().min(64));
            let b: Vec<(u32, f64)> = b
                .into_iter()
                .map(|(s, p)| ((s as usize * m.n_states() / 64.min(m.n_states())) as u32, p))
                .collect();
            for a in 0..m.n_actions() {
                let all = successors(&m, &b, a, &mut scratch);
                for o in 0..m.n_observations() {
                    let p = update.successor(&m, &b, a, o, &mut out);
                    match all.iter().find(|x| x.observation == o) {
                        Some(x) => {
                            prop_assert_eq!(p.to_bits(), x.probability.to_bits());
                            prop_assert_eq!(&out, &x.belief);
                        }
                        None => prop_assert!(p == 0.0 && out.is_empty()),
                    }
                }
            }
        }
    }
}

/// A model of 1000 to 3000 states whose transitions go anywhere (the
/// states an update reaches spread over many bitmap words).
fn wide_model(r: &mut ChaCha8Rng) -> Pomdp {
    let n = r.random_range(1000..=3000);
    let mut m = PomdpBuilder::new(n, 2, 3);
    for s in 0..n {
        for a in 0..2 {
            let far = r.random_range(0..n);
            let p = r.random_range(0.1..0.9);
            if far == s {
                m.transition(s, a, s, 1.0);
            } else {
                m.transition(s, a, s, p).transition(s, a, far, 1.0 - p);
            }
            let q = r.random_range(0.0..1.0);
            m.observation(s, a, 0, q).observation(s, a, 1 + a, 1.0 - q);
        }
    }
    m.build().expect("a valid model")
}

/// The benchmark's maze of 92 free cells.
const MAZE_92: [&str; 10] = [
    "..#..#..#..#...",
    "......#........",
    ".####.#.######.",
    ".#....#......#.",
    ".#.####.####.#.",
    ".#......#....#.",
    ".######.#.####.",
    "...#....#......",
    ".#.#.####.####.",
    ".#...#.......#G",
];

// The maze of 92 states (its goal absorbing, beliefs over nearly every
// cell with most mass on a few) and Tag (870 states, a start belief over
// 841, then the robot's cell known) with random policies, over seeds.
#[test]
fn returns_are_the_reference_on_the_maze_and_tag() {
    let maze = build(&Maze::with_map(&MAZE_92).expect("a valid map"));
    let tag = build(&Tag);
    for (m, n) in [(&maze, 60), (&tag, 30)] {
        for seed in 0..3 {
            let mut r = ChaCha8Rng::seed_from_u64(seed);
            let p = random_policy(&mut r, m, n);
            check_returns(m, &p, 10, seed).expect("the reference's returns");
        }
    }
}
