//! The solver against independent references: Tiger's known value, and
//! brute-force finite-horizon expectimax on random small models.

use std::cell::Cell;

use proptest::prelude::*;

use super::*;
use crate::models::tiger;
use crate::pomdp::PomdpBuilder;

fn run(model: &Pomdp, config: &SolverConfig) -> (Solved, Vec<Progress>) {
    let mut seen = Vec::new();
    let solved = solve(model, config, &mut |p| seen.push(*p), &|| None).expect("solves");
    (solved, seen)
}

// Tiger's optimal value at the uniform belief is 19.37 (SARSOP: 19.371 to
// 19.372): both bounds close on it, the lower bound never falls and the
// upper never rises, and the policy earns its lower bound when simulated.
#[test]
fn tiger_closes_on_its_known_value() {
    let m = tiger();
    let config = SolverConfig {
        precision: 1e-3,
        ..SolverConfig::default()
    };
    let (solved, seen) = run(&m, &config);
    let p = solved.progress;
    assert_eq!(solved.stop, Stop::Precision, "{p:?}");
    assert!(p.gap() <= 1e-3 && p.gap() >= -1e-12, "{p:?}");
    assert!(p.lower <= 19.3725 && p.upper >= 19.371, "{p:?}");
    for w in seen.windows(2) {
        assert!(w[1].lower >= w[0].lower - 1e-12, "{w:?}");
        assert!(w[1].upper <= w[0].upper + 1e-12, "{w:?}");
    }
    let check = simulate::evaluate(&m, &solved.policy, 4000, 1);
    assert!(check.mean >= p.lower - 3.0 * check.se, "{check:?} vs {p:?}");
    // And the simulation is seeded.
    let all = simulate::returns(&m, &solved.policy, 0..20, 9);
    assert_eq!(all, simulate::returns(&m, &solved.policy, 0..20, 9));
    let halves = [
        simulate::returns(&m, &solved.policy, 0..7, 9),
        simulate::returns(&m, &solved.policy, 7..20, 9),
    ]
    .concat();
    assert_eq!(all, halves);
}

#[test]
fn every_stop_leaves_valid_bounds() {
    let m = tiger();
    // Time up at once: the initial bounds.
    let solved = solve(&m, &SolverConfig::default(), &mut |_| {}, &|| {
        Some(Stop::Timeout)
    })
    .expect("solves");
    assert_eq!((solved.stop, solved.progress.trial), (Stop::Timeout, 0));
    assert!(solved.progress.lower <= 19.3725 && solved.progress.upper >= 19.371);

    // Ctrl-C after two trials.
    let trials = Cell::new(0);
    let solved = solve(
        &m,
        &SolverConfig::default(),
        &mut |p| trials.set(p.trial),
        &|| (trials.get() >= 2).then_some(Stop::Interrupted),
    )
    .expect("solves");
    assert_eq!(solved.stop, Stop::Interrupted);
    assert_eq!(solved.progress.trial, 2);
    assert!(solved.progress.lower <= 19.3725 && solved.progress.upper >= 19.371);

    let tiny = SolverConfig {
        max_floats: 10,
        ..SolverConfig::default()
    };
    assert_eq!(run(&m, &tiny).0.stop, Stop::Memory);
    assert!(matches!(
        solve(
            &m,
            &SolverConfig {
                precision: 0.0,
                ..SolverConfig::default()
            },
            &mut |_| {},
            &|| None
        ),
        Err(SolverError::Precision(_))
    ));
}

/// A dense belief's successor under `(a, o)` and its probability, from the
/// definitions (equation 1).
fn next(m: &Pomdp, b: &[f64], a: usize, o: usize) -> (f64, Vec<f64>) {
    let n = m.n_states();
    let mut out: Vec<f64> = (0..n)
        .map(|s2| {
            m.observation(s2, a, o) * (0..n).map(|s| m.transition(s, a, s2) * b[s]).sum::<f64>()
        })
        .collect();
    let p: f64 = out.iter().sum();
    if p > 0.0 {
        out.iter_mut().for_each(|x| *x /= p);
    }
    (p, out)
}

/// The optimal `depth`-step discounted value at `b` by exhaustive
/// expectimax over actions and observations.
fn expectimax(m: &Pomdp, b: &[f64], depth: usize) -> f64 {
    if depth == 0 {
        return 0.0;
    }
    (0..m.n_actions())
        .map(|a| {
            let r: f64 = (0..m.n_states()).map(|s| b[s] * m.reward(s, a)).sum();
            let future: f64 = (0..m.n_observations())
                .map(|o| {
                    let (p, b2) = next(m, b, a, o);
                    if p > 0.0 {
                        p * expectimax(m, &b2, depth - 1)
                    } else {
                        0.0
                    }
                })
                .sum();
            r + m.gamma() * future
        })
        .fold(f64::NEG_INFINITY, f64::max)
}

/// A random model: `n` states, 2 actions, 2 observations, `γ = 0.5`.
fn model(n: usize, t: &[f64], o: &[f64], r: &[f64]) -> Pomdp {
    let mut m = PomdpBuilder::new(n, 2, 2);
    for a in 0..2 {
        for s in 0..n {
            let row: Vec<f64> = (0..n).map(|s2| t[(a * n + s) * n + s2] + 0.05).collect();
            let total: f64 = row.iter().sum();
            for (s2, p) in row.iter().enumerate() {
                m.transition(s, a, s2, p / total);
            }
            let hit = o[a * n + s];
            m.observation(s, a, 0, hit).observation(s, a, 1, 1.0 - hit);
            m.reward(s, a, r[a * n + s]);
        }
    }
    m.gamma(0.5);
    m.build().expect("a valid model")
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    // V* lies within γ^d max|R| / (1 - γ) of the d-step optimum; the bounds,
    // closed to 1e-7, must lie in that bracket.
    #[test]
    fn the_bounds_bracket_brute_force(
        n in 2usize..=3,
        t in proptest::collection::vec(0.0f64..1.0, 18),
        o in proptest::collection::vec(0.0f64..=1.0, 6),
        r in proptest::collection::vec(-10.0f64..10.0, 6),
    ) {
        let m = model(n, &t, &o, &r);
        let config = SolverConfig { precision: 1e-7, ..SolverConfig::default() };
        let (solved, _) = run(&m, &config);
        let p = solved.progress;
        prop_assert_eq!(solved.stop, Stop::Precision);
        let depth = 10;
        let vd = expectimax(&m, m.initial_belief(), depth);
        let tail = m.gamma().powi(depth as i32) / (1.0 - m.gamma());
        let (lo, hi) = (vd + tail * m.min_reward(), vd + tail * m.max_reward());
        prop_assert!(p.lower <= hi + 1e-9 && p.upper >= lo - 1e-9, "{:?} vs [{}, {}]", p, lo, hi);
        prop_assert!(p.lower <= p.upper + 1e-9);
    }
}

// The simulation that stops in an absorbing state and updates the belief
// for the observed reading only gives the returns of the reference (every
// step to the horizon, every successor computed), bit for bit: Tiger (no
// absorbing state), the maze (its goal absorbing) and Tag (its tagged
// state), with the policies of a few trials.
#[test]
fn the_fast_simulation_is_the_reference_bit_for_bit() {
    use crate::models::{definition::build, maze::Maze, tag::Tag};
    let maze = build(&Maze::new());
    let tag = build(&Tag);
    assert_eq!(
        simulate::absorbing(&maze).iter().filter(|&&a| a).count(),
        1,
        "the maze's goal"
    );
    assert!(!simulate::absorbing(&tiger()).contains(&true));
    for (name, m) in [("tiger", tiger()), ("maze", maze), ("tag", tag)] {
        let trials = Cell::new(0);
        let solved = solve(
            &m,
            &SolverConfig::default(),
            &mut |p| trials.set(p.trial),
            &|| (trials.get() >= 5).then_some(Stop::Interrupted),
        )
        .expect("solves");
        let fast = simulate::returns(&m, &solved.policy, 0..20, 3);
        let reference = simulate::returns_reference(&m, &solved.policy, 0..20, 3);
        assert_eq!(fast, reference, "{name}");
    }
}
