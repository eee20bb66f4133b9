//! Mutual information and the selection policies against their references:
//! the textbook enumeration of equation (7) on raw likelihood matrices (the
//! random ones a source is built from, the paper's UAVs written from the
//! scenario), the greedy subsets against the textbook greedy's (random costs
//! and `β` too), Lemma 1 (f(∅) = 0, monotone, submodular), Theorem 1's bound
//! against brute force, lazy = greedy (also with more than 32 candidates),
//! the budget, random-k's uniformity, ties and the paper's 12 UAVs.
//!
//! Property tests use a fixed seed and no failure files, so every run is the
//! same whatever the environment.

#![allow(clippy::unwrap_used)]

use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, RngSeed};
use rand::RngExt;
use shared::grid::GridWorld;
use shared::mi::{self, JointReadings};
use shared::rng::{ChaCha8Rng, Stream, stream_rng};
use shared::scenario::Scenario;
use shared::select::{
    self, Candidate, Selection, SelectionPolicy, fits, greedy_select, lazy_greedy_select,
    optimal_select, random_select, total_cost,
};
use shared::source::Source;
use shared::textbook;
use shared::textbook::mi::Likelihood;

fn config(cases: u32) -> Config {
    Config {
        cases,
        rng_algorithm: RngAlgorithm::ChaCha,
        rng_seed: RngSeed::Fixed(0x005e_1ec7),
        failure_persistence: None,
        ..Config::default()
    }
}

fn rng(id: u64) -> ChaCha8Rng {
    stream_rng(2019, Stream::Test, id, 0, 0)
}

/// A random source over `n_states` states with duplicated readings (equal
/// rows), duplicated columns (shared atoms) and zero likelihoods: the lumped
/// `Source` and the raw matrix it was built from (the textbook's input).
fn random_source(r: &mut ChaCha8Rng, n_states: usize) -> (Source, Likelihood) {
    let n_groups = r.random_range(1..=3usize);
    let group_of: Vec<usize> = (0..r.random_range(n_groups..=5))
        .map(|o| {
            if o < n_groups {
                o
            } else {
                r.random_range(0..n_groups)
            }
        })
        .collect();
    let size: Vec<usize> = (0..n_groups)
        .map(|g| group_of.iter().filter(|&&x| x == g).count())
        .collect();
    let mut columns: Vec<Vec<f64>> = Vec::new();
    for s in 0..n_states {
        if s > 0 && r.random_range(0..3) == 0 {
            let copy = columns[r.random_range(0..s)].clone();
            columns.push(copy);
            continue;
        }
        let mut w: Vec<f64> = (0..n_groups)
            .map(|_| {
                if r.random_range(0..3) == 0 {
                    0.0
                } else {
                    r.random_range(0.05..1.0)
                }
            })
            .collect();
        if w.iter().all(|&x| x == 0.0) {
            w[0] = 1.0;
        }
        let total: f64 = w.iter().sum();
        columns.push(
            group_of
                .iter()
                .map(|&g| w[g] / total / size[g] as f64)
                .collect(),
        );
    }
    let p = |o: usize, s: usize| columns[s][o];
    (
        Source::from_fn(group_of.len(), n_states, p).unwrap(),
        Likelihood::from_fn(group_of.len(), n_states, p),
    )
}

/// A random belief with some zero entries.
fn random_belief(r: &mut ChaCha8Rng, n: usize) -> Vec<f64> {
    let mut b: Vec<f64> = (0..n)
        .map(|_| {
            if r.random_range(0..4) == 0 {
                0.0
            } else {
                r.random_range(0.01..1.0)
            }
        })
        .collect();
    if b.iter().all(|&x| x == 0.0) {
        b[0] = 1.0;
    }
    let total: f64 = b.iter().sum();
    b.iter_mut().for_each(|x| *x /= total);
    b
}

/// A random instance: belief, `n` sources (some exact copies of others).
fn instance(seed: u64, n: usize) -> (Vec<f64>, Vec<Source>) {
    let (b, sources, _) = instance_raw(seed, n);
    (b, sources)
}

/// [`instance`] with the raw likelihood matrices of its sources.
fn instance_raw(seed: u64, n: usize) -> (Vec<f64>, Vec<Source>, Vec<Likelihood>) {
    let mut r = rng(seed);
    let n_states = r.random_range(1..=7);
    let b = random_belief(&mut r, n_states);
    let mut sources: Vec<(Source, Likelihood)> = Vec::new();
    for i in 0..n {
        if i > 0 && r.random_range(0..4) == 0 {
            let copy = sources[r.random_range(0..i)].clone();
            sources.push(copy);
        } else {
            sources.push(random_source(&mut r, n_states));
        }
    }
    let (sources, raw) = sources.into_iter().unzip();
    (b, sources, raw)
}

/// The textbook likelihoods of the paper's 12 UAVs at step `t`, from the
/// scenario's definitions (not from `GridWorld`'s sources).
fn paper_likelihoods(t: usize) -> Vec<Likelihood> {
    let scenario = Scenario::paper();
    (0..scenario.uavs.len())
        .map(|k| Likelihood::scenario_uav(&scenario, k, t))
        .collect()
}

/// The textbook's `f(set)`.
fn f_tb(b: &[f64], raw: &[Likelihood], set: &[usize]) -> f64 {
    let chosen: Vec<&Likelihood> = set.iter().map(|&i| &raw[i]).collect();
    textbook::mi::mutual_information(b, &chosen)
}

fn candidates<'a>(sources: &'a [Source], costs: &[f64]) -> Vec<Candidate<'a>> {
    sources
        .iter()
        .zip(costs)
        .map(|(source, &cost)| Candidate { source, cost })
        .collect()
}

fn f(b: &[f64], sources: &[Source], set: &[usize]) -> f64 {
    let chosen: Vec<&Source> = set.iter().map(|&i| &sources[i]).collect();
    mi::mutual_information(b, &chosen)
}

// --- Equations 5 to 7: lumped and incremental MI against the textbook ---

#[test]
fn lumped_mi_matches_the_textbook_enumeration() {
    for seed in 0..400 {
        let (b, sources, raw) = instance_raw(seed, 4);
        let k = (seed % 5) as usize;
        let set: Vec<&Source> = sources.iter().take(k).collect();
        let raw: Vec<&Likelihood> = raw.iter().take(k).collect();
        let fast = mi::mutual_information(&b, &set);
        let slow = textbook::mi::mutual_information(&b, &raw);
        assert!(
            (fast - slow).abs() <= 1e-12,
            "seed {seed}, k {k}: {fast} vs {slow}"
        );
        assert!(fast >= 0.0);
        let h = mi::conditional_entropy(&b, &set);
        let h_slow = textbook::mi::conditional_entropy(&b, &raw);
        assert!((h - h_slow).abs() <= 1e-12, "seed {seed}: {h} vs {h_slow}");
        // The incremental evaluator, set by set.
        let mut joint = JointReadings::new(&b);
        for (i, src) in set.iter().enumerate() {
            let with = joint.value_with(src);
            let slow = textbook::mi::mutual_information(&b, &raw[..=i]);
            assert!(
                (with - slow).abs() <= 1e-12,
                "seed {seed}: {with} vs {slow}"
            );
            joint.push(src);
            assert_eq!(joint.value().to_bits(), with.to_bits());
        }
    }
}

#[test]
fn mi_of_the_paper_uavs_matches_the_textbook() {
    let world = GridWorld::new(&Scenario::paper()).unwrap();
    let sources = world.uav_sources_at(0);
    let raw = paper_likelihoods(0);
    let b = mid_episode_belief(&world);
    for set in [vec![0], vec![0, 4], vec![1, 6], vec![3, 8]] {
        let chosen: Vec<&Source> = set.iter().map(|&i| &sources[i]).collect();
        let fast = mi::mutual_information(&b, &chosen);
        let slow = f_tb(&b, &raw, &set);
        assert!((fast - slow).abs() <= 1e-12, "{set:?}: {fast} vs {slow}");
    }
}

#[test]
fn incremental_evaluator_with_batched_logs_matches_the_textbook_on_the_paper_uavs() {
    // JointReadings takes its logarithms with shared::fastmath (within 1 ulp
    // of f64::ln); the value stays within 1e-12 of the textbook's.
    let world = GridWorld::new(&Scenario::paper()).unwrap();
    let b = mid_episode_belief(&world);
    for t in [0, 3, 7] {
        let sources = world.uav_sources_at(t);
        let raw = paper_likelihoods(t);
        for set in [vec![2], vec![5, 9], vec![0, 6, 11]] {
            let mut joint = JointReadings::new(&b);
            for (i, &k) in set.iter().enumerate() {
                let with = joint.value_with(&sources[k]);
                let slow = f_tb(&b, &raw, &set[..=i]);
                assert!(
                    (with - slow).abs() <= 1e-12,
                    "t {t}, {set:?}: {with} vs {slow}"
                );
                joint.push(&sources[k]);
            }
        }
    }
}

#[test]
fn batched_evaluations_equal_single_ones_bit_for_bit_after_pushes() {
    // values_with_batch (one ln pass for many candidates, the state-major
    // joint classes) gives exactly value_with's bits for every candidate,
    // whatever the batch, on random sources (some with multi-state small
    // atoms) and on the paper's UAVs, for |A| = 0 to 3.
    let world = GridWorld::new(&Scenario::paper()).unwrap();
    let b = mid_episode_belief(&world);
    let uavs = world.uav_sources_at(5);
    let uavs_raw = paper_likelihoods(5);
    let (rb, random, random_raw) = instance_raw(77, 7);
    for (b, sources, raw) in [(&b, &uavs, &uavs_raw), (&rb, &random, &random_raw)] {
        let mut joint = JointReadings::new(b);
        let refs: Vec<&Source> = sources.iter().collect();
        for k in 0..4 {
            let single: Vec<f64> = refs.iter().map(|s| joint.value_with(s)).collect();
            let mut noises = vec![f64::NAN; refs.len()];
            let mut values = vec![0.0; refs.len()];
            let mut scratch = mi::Scratch::default();
            joint.values_with_batch(&refs, &mut noises, &mut values, &mut scratch);
            for (i, (&x, &y)) in values.iter().zip(&single).enumerate() {
                assert_eq!(x.to_bits(), y.to_bits(), "|A| = {k}, candidate {i}");
            }
            // A batch of one, reusing the noises, again the same bits.
            let mut one = [0.0];
            joint.values_with_batch(&refs[1..2], &mut noises[1..2], &mut one, &mut scratch);
            assert_eq!(one[0].to_bits(), single[1].to_bits());
            // Up to three sources the textbook enumeration itself is
            // accurate to 1e-12 (with four, its own cancellation is ~1e-11).
            if k < 3 {
                let chosen: Vec<usize> = (0..=k).collect();
                let slow = f_tb(b, raw, &chosen);
                assert!((single[k] - slow).abs() <= 1e-12, "{} vs {slow}", single[k]);
            }
            joint.push(refs[k]);
        }
    }
}

// --- Lemma 1 ---

proptest! {
    #![proptest_config(config(256))]

    #[test]
    fn f_is_zero_on_the_empty_set_monotone_and_submodular(seed in 0u64..1 << 40, mask in 0u32..1 << 5, extra in 0u32..1 << 5, i in 0usize..6) {
        let (b, sources) = instance(seed, 6);
        prop_assert_eq!(f(&b, &sources, &[]), 0.0);
        // A ⊆ B ⊆ {0..5} \ {i}.
        let a: Vec<usize> = (0..6).filter(|&x| x != i && mask >> (x % 5) & 1 == 1 && extra >> (x % 5) & 1 == 1).collect();
        let bb: Vec<usize> = (0..6).filter(|&x| x != i && mask >> (x % 5) & 1 == 1).collect();
        let with = |set: &[usize]| { let mut s = set.to_vec(); s.push(i); s };
        let (fa, fb) = (f(&b, &sources, &a), f(&b, &sources, &bb));
        prop_assert!(fa <= fb + 1e-12, "monotone: f(A) {} > f(B) {}", fa, fb);
        let gain_a = f(&b, &sources, &with(&a)) - fa;
        let gain_b = f(&b, &sources, &with(&bb)) - fb;
        prop_assert!(gain_a >= gain_b - 1e-12, "submodular: {} < {}", gain_a, gain_b);
    }

    // --- Theorem 1, and brute force as the upper reference ---

    #[test]
    fn greedy_is_within_one_minus_one_over_root_e_of_optimal(seed in 0u64..1 << 40, n in 1usize..7) {
        let (b, sources) = instance(seed, n);
        let mut r = rng(seed ^ 0xc057);
        let costs: Vec<f64> = (0..n).map(|_| r.random_range(0.2..2.0)).collect();
        let budget = r.random_range(0.0..4.0);
        let cands = candidates(&sources, &costs);
        let g = greedy_select(&b, &cands, budget, 1.0).unwrap();
        let opt = optimal_select(&b, &cands, budget).unwrap();
        let bound = 1.0 - 1.0 / std::f64::consts::E.sqrt();
        prop_assert!(g.mutual_information >= bound * opt.mutual_information - 1e-12,
            "greedy {} < bound x optimal {}", g.mutual_information, opt.mutual_information);
        prop_assert!(opt.mutual_information >= g.mutual_information - 1e-12);
        // The reported value is f of the reported set.
        prop_assert!((g.mutual_information - f(&b, &sources, &g.chosen)).abs() <= 1e-12);
        prop_assert!((opt.mutual_information - f(&b, &sources, &opt.chosen)).abs() <= 1e-12);
    }

    #[test]
    fn branch_and_bound_finds_the_brute_force_optimum(seed in 0u64..1 << 40, n in 0usize..9, unit in any::<bool>()) {
        let (b, sources) = instance(seed, n);
        let mut r = rng(seed ^ 0xbb00);
        let costs: Vec<f64> = (0..n).map(|_| if unit { 1.0 } else { r.random_range(0.2..2.0) }).collect();
        let budget = r.random_range(0.0..5.0);
        let cands = candidates(&sources, &costs);
        let opt = optimal_select(&b, &cands, budget).unwrap();
        let v = select::optimal_value(&b, &cands, budget).unwrap();
        prop_assert!((v - opt.mutual_information).abs() <= 1e-12 * opt.mutual_information.max(1.0),
            "branch and bound {} vs brute force {}", v, opt.mutual_information);
    }

    #[test]
    fn lazy_greedy_returns_exactly_greedys_selection(seed in 0u64..1 << 40, n in 0usize..9, beta_index in 0usize..4, unit in any::<bool>()) {
        let (b, sources) = instance(seed, n);
        let mut r = rng(seed ^ 0x1a27);
        let costs: Vec<f64> = (0..n).map(|_| if unit { 1.0 } else { r.random_range(0.2..2.0) }).collect();
        let budget = r.random_range(0.0..5.0);
        let beta = [0.0, 0.5, 1.0, 2.0][beta_index];
        let cands = candidates(&sources, &costs);
        let g = greedy_select(&b, &cands, budget, beta).unwrap();
        let l = lazy_greedy_select(&b, &cands, budget, beta).unwrap();
        prop_assert_eq!(&g.chosen, &l.chosen);
        prop_assert_eq!(g.mutual_information.to_bits(), l.mutual_information.to_bits());
        prop_assert!(l.evaluations <= g.evaluations);
    }

    #[test]
    fn no_policy_ever_exceeds_the_budget(seed in 0u64..1 << 40, n in 0usize..8, budget_kind in 0usize..4) {
        let (b, sources) = instance(seed, n);
        let mut r = rng(seed ^ 0xb0d6);
        let costs: Vec<f64> = (0..n).map(|_| r.random_range(0.1..3.0)).collect();
        let min_cost = costs.iter().copied().fold(f64::INFINITY, f64::min);
        let budget = match budget_kind {
            0 => 0.0,
            1 => -1.0,
            2 => min_cost * 0.999,
            _ => r.random_range(0.0..6.0),
        };
        let cands = candidates(&sources, &costs);
        let policies = [
            SelectionPolicy::None,
            SelectionPolicy::Random { k: 1 },
            SelectionPolicy::Random { k: 3 },
            SelectionPolicy::Greedy { beta: 1.0 },
            SelectionPolicy::Greedy { beta: 0.0 },
            SelectionPolicy::LazyGreedy { beta: 1.0 },
            SelectionPolicy::Optimal,
        ];
        for policy in policies {
            let s = policy.select(&b, &cands, budget, &mut r).unwrap();
            let spent = total_cost(&cands, &s.chosen);
            prop_assert!(s.chosen.is_empty() || fits(spent, budget), "{}: cost {} > budget {}", policy, spent, budget);
            if budget < min_cost {
                prop_assert!(s.chosen.is_empty());
            }
            let mut sorted = s.chosen.clone();
            sorted.sort_unstable();
            sorted.dedup();
            prop_assert_eq!(sorted.len(), s.chosen.len(), "{} repeats a source", policy);
        }
    }
}

// --- Greedy against brute force ---

#[test]
fn greedy_with_one_unit_is_optimal() {
    for seed in 0..200 {
        let (b, sources) = instance(seed, 6);
        let cands = candidates(&sources, &[1.0; 6]);
        let g = greedy_select(&b, &cands, 1.0, 1.0).unwrap();
        let opt = optimal_select(&b, &cands, 1.0).unwrap();
        assert_eq!(g.mutual_information, opt.mutual_information, "seed {seed}");
        if opt.mutual_information > 0.0 {
            assert_eq!(g.chosen, opt.chosen, "seed {seed}");
        }
        assert_eq!(g.evaluations, 6);
    }
}

#[test]
fn optimal_is_at_least_greedy_with_unit_costs() {
    for seed in 0..100 {
        let (b, sources) = instance(seed, 7);
        let cands = candidates(&sources, &[1.0; 7]);
        for budget in [2.0, 3.0] {
            let g = greedy_select(&b, &cands, budget, 1.0).unwrap();
            let opt = optimal_select(&b, &cands, budget).unwrap();
            assert!(opt.mutual_information >= g.mutual_information - 1e-12);
            assert!(g.chosen.len() <= budget as usize);
        }
    }
}

// --- Ties ---

#[test]
fn identical_sources_tie_to_the_lower_index() {
    let a = Source::from_rows(&[vec![0.9, 0.2, 0.5], vec![0.1, 0.8, 0.5]]).unwrap();
    let weak = Source::from_rows(&[vec![0.6, 0.5, 0.4], vec![0.4, 0.5, 0.6]]).unwrap();
    let b = [0.3, 0.3, 0.4];
    let sources = [weak.clone(), a.clone(), a.clone(), weak];
    let cands = candidates(&sources, &[1.0; 4]);
    for policy in ["greedy", "lazy", "optimal"] {
        let policy: SelectionPolicy = policy.parse().unwrap();
        let s = policy.select(&b, &cands, 1.0, &mut rng(0)).unwrap();
        assert_eq!(s.chosen, vec![1], "{policy}");
    }
    let g = greedy_select(&b, &cands, 2.0, 1.0).unwrap();
    assert_eq!(g.chosen[0], 1);
    assert_eq!(
        g,
        lazy_greedy_select(&b, &cands, 2.0, 1.0)
            .map(|mut l| {
                l.evaluations = g.evaluations;
                l
            })
            .unwrap()
    );
}

// --- Random-k ---

/// Pearson's chi-square of `counts` against the uniform distribution.
fn chi_square(counts: &[usize]) -> f64 {
    let total: usize = counts.iter().sum();
    let expected = total as f64 / counts.len() as f64;
    counts
        .iter()
        .map(|&c| (c as f64 - expected).powi(2) / expected)
        .sum()
}

fn random_k_frequencies(
    costs: &[f64],
    budget: f64,
    k: usize,
    draws: usize,
) -> Vec<(Vec<usize>, usize)> {
    let src = Source::from_rows(&[vec![0.7, 0.2], vec![0.3, 0.8]]).unwrap();
    let sources = vec![src; costs.len()];
    let cands = candidates(&sources, costs);
    let mut r = rng(77);
    let mut counts: std::collections::BTreeMap<Vec<usize>, usize> = Default::default();
    for _ in 0..draws {
        let s = random_select(&[0.5, 0.5], &cands, budget, k, &mut r).unwrap();
        assert!(fits(total_cost(&cands, &s.chosen), budget));
        *counts.entry(s.chosen).or_default() += 1;
    }
    counts.into_iter().collect()
}

#[test]
fn random_k_is_uniform_over_the_feasible_subsets() {
    // Five candidates, pairs: {3, 4} (cost 4) does not fit, the other 9 do.
    let freq = random_k_frequencies(&[1.0, 1.0, 1.0, 2.0, 2.0], 3.0, 2, 18_000);
    assert_eq!(freq.len(), 9);
    assert!(
        freq.iter()
            .all(|(set, _)| set.len() == 2 && set != &vec![3, 4])
    );
    let counts: Vec<usize> = freq.iter().map(|&(_, c)| c).collect();
    // 8 degrees of freedom: P(chi² > 26.1) = 0.001.
    assert!(chi_square(&counts) < 26.1, "{freq:?}");
}

#[test]
fn random_k_exact_fallback_is_uniform() {
    // 14 candidates, only the 4 cheap ones can form a triple (4 triples of
    // 364): rejection almost always fails and the exact count decides.
    let mut costs = vec![10.0; 14];
    for i in [2, 5, 9, 13] {
        costs[i] = 1.0;
    }
    let freq = random_k_frequencies(&costs, 3.0, 3, 4_000);
    assert_eq!(freq.len(), 4, "{freq:?}");
    let counts: Vec<usize> = freq.iter().map(|&(_, c)| c).collect();
    // 3 degrees of freedom: P(chi² > 16.3) = 0.001.
    assert!(chi_square(&counts) < 16.3, "{freq:?}");
}

#[test]
fn random_k_shrinks_when_no_k_subset_fits() {
    let freq = random_k_frequencies(&[1.0, 1.5, 2.5], 2.0, 2, 600);
    // No pair fits (cheapest pair costs 2.5): singletons {0} and {1}.
    assert_eq!(
        freq.iter().map(|(s, _)| s.clone()).collect::<Vec<_>>(),
        vec![vec![0], vec![1]]
    );
    let freq = random_k_frequencies(&[5.0, 5.0], 2.0, 2, 10);
    assert_eq!(freq, vec![(vec![], 10)]);
}

// --- The paper's scenario ---

/// A belief a few steps into a greedy-2 episode of the paper's scenario
/// (fixed seed; equations 1 and 4).
fn mid_episode_belief(world: &GridWorld) -> Vec<f64> {
    use shared::belief::Belief;
    use shared::grid::Action;
    let mut b = Belief::initial(world.pomdp());
    let mut cell = world.start();
    let mut r = rng(4242);
    for t in 0..4 {
        let action = [Action::Up, Action::Right][t % 2];
        cell = world.sample_motion(cell, action, shared::rng::uniform01(&mut r));
        let o = world.sample_robot_reading(cell, shared::rng::uniform01(&mut r));
        b.update(world.pomdp(), action.index(), o).unwrap();
        let sources = world.uav_sources_at(t);
        let cands = candidates(&sources, &[1.0; 12]);
        let s = greedy_select(b.as_slice(), &cands, 2.0, 1.0).unwrap();
        for &i in &s.chosen {
            let reading = sources[i].reading_for_uniform(cell, shared::rng::uniform01(&mut r));
            b.fold_likelihood(sources[i].likelihood(reading)).unwrap();
        }
    }
    b.as_slice().to_vec()
}

#[test]
fn paper_uavs_at_t0_greedy_two_picks_a_lowest_index_pair() {
    let world = GridWorld::new(&Scenario::paper()).unwrap();
    let sources = world.uav_sources_at(0);
    assert_eq!(
        sources[0], sources[4],
        "UAVs 0 and 4 share the bottom-left view at t = 0"
    );
    let b = vec![1.0 / 64.0; 64];
    let cands = candidates(&sources, &[1.0; 12]);
    let single = |i: usize| f(&b, &sources, &[i]);
    assert_eq!(single(0), single(4));
    let g = greedy_select(&b, &cands, 2.0, 1.0).unwrap();
    assert_eq!(g.chosen.len(), 2);
    // The first pick is the lowest index among the best singletons.
    let best = (0..12).map(single).fold(f64::NEG_INFINITY, f64::max);
    let first = (0..12)
        .find(|&i| (single(i) - best).abs() <= 1e-12)
        .unwrap();
    assert_eq!(g.chosen[0], first);
    assert!(!g.chosen.contains(&4) || !g.chosen.contains(&0));
    let l = lazy_greedy_select(&b, &cands, 2.0, 1.0).unwrap();
    assert_eq!(g.chosen, l.chosen);
    assert!(l.evaluations < g.evaluations);
    let opt = optimal_select(&b, &cands, 2.0).unwrap();
    assert!(opt.mutual_information >= g.mutual_information - 1e-12);
    // The textbook greedy, from the scenario's definitions, picks the same
    // subset (both break ties by the lowest index).
    let raw = paper_likelihoods(0);
    let all: Vec<&Likelihood> = raw.iter().collect();
    let tb = textbook::mi::greedy_select(&b, &all, &[1.0; 12], 2.0, 1.0);
    assert_eq!(tb, g.chosen);
    let slow = f_tb(&b, &raw, &tb);
    assert!(
        (slow - g.mutual_information).abs() <= 1e-12,
        "{slow} vs {}",
        g.mutual_information
    );
}

#[test]
fn branch_and_bound_matches_brute_force_on_the_paper_uavs() {
    let world = GridWorld::new(&Scenario::paper()).unwrap();
    let b = mid_episode_belief(&world);
    let uniform = vec![1.0 / 64.0; 64];
    for t in [0, 2, 7] {
        let sources = world.uav_sources_at(t);
        let cands = candidates(&sources, &[1.0; 12]);
        for belief in [&b, &uniform] {
            for budget in [1.0, 2.0, 3.0] {
                let opt = optimal_select(belief, &cands, budget).unwrap();
                let v = select::optimal_value(belief, &cands, budget).unwrap();
                assert!(
                    (v - opt.mutual_information).abs() <= 1e-12,
                    "t {t} budget {budget}: {v} vs {}",
                    opt.mutual_information
                );
            }
        }
    }
}

#[test]
fn paper_uavs_mid_episode_lazy_matches_greedy() {
    let world = GridWorld::new(&Scenario::paper()).unwrap();
    let b = mid_episode_belief(&world);
    for t in 0..6 {
        let sources = world.uav_sources_at(t);
        let cands = candidates(&sources, &[1.0; 12]);
        for budget in [1.0, 2.0, 3.0] {
            let g = greedy_select(&b, &cands, budget, 1.0).unwrap();
            let l = lazy_greedy_select(&b, &cands, budget, 1.0).unwrap();
            assert_eq!(
                (&g.chosen, g.mutual_information.to_bits()),
                (&l.chosen, l.mutual_information.to_bits())
            );
        }
    }
}

/// A symmetry of the square in `(row, col)` coordinates, given the side.
type SquareMap = fn(usize, usize, usize) -> (usize, usize);

/// The 8 symmetries of the square map, as maps on cells.
fn square_symmetries(world: &GridWorld) -> Vec<Vec<usize>> {
    let n = world.width();
    assert_eq!(n, world.height());
    let maps: [SquareMap; 8] = [
        |r, c, _| (r, c),
        |r, c, n| (r, n - 1 - c),
        |r, c, n| (n - 1 - r, c),
        |r, c, n| (n - 1 - r, n - 1 - c),
        |r, c, _| (c, r),
        |r, c, n| (c, n - 1 - r),
        |r, c, n| (n - 1 - c, r),
        |r, c, n| (n - 1 - c, n - 1 - r),
    ];
    maps.iter()
        .map(|m| {
            (0..n * n)
                .map(|cell| {
                    let (r, c) = m(cell / n, cell % n, n);
                    world.cell(r, c)
                })
                .collect()
        })
        .collect()
}

#[test]
fn mirror_image_uav_views_tie_exactly_under_the_uniform_belief() {
    // Under the uniform belief, two UAVs whose views are images of each other
    // under a symmetry of the map have equal singleton values mathematically;
    // the evaluator must make them bit-identical, so that the lowest index
    // wins the tie (Algorithm 1, line 5).
    let world = GridWorld::new(&Scenario::paper()).unwrap();
    let b = vec![1.0 / 64.0; 64];
    let syms = square_symmetries(&world);
    let mut mirrored_pairs = 0;
    for t in 0..28 {
        let sources = world.uav_sources_at(t);
        let views: Vec<Vec<usize>> = (0..world.uav_count())
            .map(|k| world.uav_view(world.uav_position(k, t), world.uav_sensor(k).fov))
            .collect();
        let joint = JointReadings::new(&b);
        let values: Vec<f64> = sources.iter().map(|s| joint.value_with(s)).collect();
        for i in 0..views.len() {
            for j in i + 1..views.len() {
                let image = |m: &Vec<usize>| {
                    let mut v: Vec<usize> = views[i].iter().map(|&c| m[c]).collect();
                    v.sort_unstable();
                    v
                };
                if syms.iter().any(|m| image(m) == views[j]) {
                    if views[i] != views[j] {
                        mirrored_pairs += 1;
                    }
                    assert_eq!(
                        values[i].to_bits(),
                        values[j].to_bits(),
                        "t = {t}: UAVs {i} and {j}: {} vs {}",
                        values[i],
                        values[j]
                    );
                }
            }
        }
        if t == 0 {
            assert!(
                mirrored_pairs > 0,
                "some UAVs see mirror-image views at t = 0"
            );
        }
    }
    // The greedy picks the lowest index among the tied best singletons.
    let sources = world.uav_sources_at(0);
    let cands = candidates(&sources, &[1.0; 12]);
    let joint = JointReadings::new(&b);
    let values: Vec<f64> = sources.iter().map(|s| joint.value_with(s)).collect();
    let best = values.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let first = values.iter().position(|&v| v == best).unwrap();
    for select in [greedy_select, lazy_greedy_select] {
        assert_eq!(select(&b, &cands, 1.0, 1.0).unwrap().chosen, vec![first]);
    }
}

#[test]
fn policies_parse_and_print() {
    for s in [
        "none",
        "random-1",
        "random-12",
        "greedy",
        "greedy-beta=0.5",
        "lazy",
        "lazy-beta=0",
        "optimal",
    ] {
        let p: SelectionPolicy = s.parse().unwrap();
        assert_eq!(p.to_string(), s);
    }
    assert_eq!(
        "greedy".parse::<SelectionPolicy>().unwrap(),
        SelectionPolicy::Greedy { beta: 1.0 }
    );
    let err = "greedy2"
        .parse::<SelectionPolicy>()
        .unwrap_err()
        .to_string();
    assert_eq!(
        err,
        "unknown selection policy 'greedy2'; expected one of: none, random-K (K >= 1), greedy, greedy-beta=B, lazy, lazy-beta=B, optimal (B in [0, 10])"
    );
    for bad in [
        "random-0",
        "random-",
        "random-+2",
        "random-02",
        "greedy-beta=-1",
        "greedy-beta=nan",
        "lazy-beta=",
        "Greedy",
        "",
    ] {
        assert!(bad.parse::<SelectionPolicy>().is_err(), "{bad}");
    }
}

#[test]
fn bad_inputs_are_errors_not_panics() {
    let src = Source::from_rows(&[vec![0.7, 0.2], vec![0.3, 0.8]]).unwrap();
    let b = [0.5, 0.5];
    let mut r = rng(1);
    for cost in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let cands = [Candidate { source: &src, cost }];
        let err = SelectionPolicy::Greedy { beta: 1.0 }
            .select(&b, &cands, 1.0, &mut r)
            .unwrap_err();
        assert!(
            matches!(err, select::SelectError::Cost { index: 0, .. }),
            "{err}"
        );
    }
    let cands = [Candidate {
        source: &src,
        cost: 1.0,
    }];
    assert!(greedy_select(&b, &cands, f64::NAN, 1.0).is_err());
    assert!(greedy_select(&b, &cands, 1.0, -1.0).is_err());
    assert!(greedy_select(&[0.2, 0.2], &cands, 1.0, 1.0).is_err());
    assert!(greedy_select(&[1.0], &cands, 1.0, 1.0).is_err());
    let many = vec![
        Candidate {
            source: &src,
            cost: 1.0
        };
        21
    ];
    assert_eq!(
        optimal_select(&b, &many, 1.0).unwrap_err().to_string(),
        "optimal selection enumerates every subset: 21 candidates, at most 20 allowed"
    );
    assert!(mi::mutual_information(&[1.0], &[&src]).is_nan());
    // An infinite budget takes everyone that helps; no candidates is fine.
    assert_eq!(
        greedy_select(&b, &cands, f64::INFINITY, 1.0)
            .unwrap()
            .chosen,
        vec![0]
    );
    assert!(greedy_select(&b, &[], 1.0, 1.0).unwrap().chosen.is_empty());
}

#[test]
fn pushing_keeps_exactly_the_joint_readings_whose_products_do_not_underflow() {
    // Reading 1 has likelihood 1e-30 on states 1 and 2 (one atom): with
    // b = (1, 1e-300, x) its products are 1e-330 (underflows to 0) and
    // 1e-30 x, so the class survives iff some product of its atom is nonzero.
    let src =
        Source::from_rows(&[vec![1.0, 1.0 - 1e-30, 1.0 - 1e-30], vec![0.0, 1e-30, 1e-30]]).unwrap();
    let other = Source::from_rows(&[vec![0.5, 0.25, 0.75], vec![0.5, 0.75, 0.25]]).unwrap();
    for x in [1e-290, 1e-300, 1e-293, 0.0] {
        let b = [1.0, 1e-300, x];
        let expect = 1 + usize::from((0..3).any(|s| b[s] * src.likelihood(1)[s] != 0.0));
        let mut joint = JointReadings::new(&b);
        joint.push(&src);
        assert_eq!(joint.n_classes(), expect, "x = {x:e}");
        let v = joint.value_with(&other);
        assert!((v - mi::mutual_information(&b, &[&src, &other])).abs() < 1e-12);
    }
}

// --- The log-free upper bound that the lazy greedy starts from ---

#[test]
fn the_log_free_bound_is_never_below_the_mutual_information() {
    // Random sources and beliefs (with zeros, impossible readings and
    // repeated columns), then beliefs concentrated on one state or one atom.
    for seed in 0..2000 {
        let (b, sources) = instance(seed, 3);
        for src in &sources {
            let f = mi::mutual_information(&b, &[src]);
            let bound = mi::mutual_information_bound(&b, src);
            assert!(bound >= f, "seed {seed}: bound {bound} < f {f}");
        }
    }
    let world = GridWorld::new(&Scenario::paper()).unwrap();
    let sources = world.uav_sources_at(3);
    let mut r = rng(31);
    for trial in 0..500 {
        // Most of the mass on one random cell, the rest spread at random.
        let mut b: Vec<f64> = (0..64).map(|_| r.random_range(0.0..1.0)).collect();
        let peak = r.random_range(0..64);
        let rest: f64 = b.iter().sum();
        let share = [0.5, 0.9, 0.99, 0.999][trial % 4];
        b.iter_mut().for_each(|x| *x *= (1.0 - share) / rest);
        b[peak] += share;
        for src in &sources {
            let f = mi::mutual_information(&b, &[src]);
            let bound = mi::mutual_information_bound(&b, src);
            assert!(bound >= f, "trial {trial}: bound {bound} < f {f}");
            // The slack of the bound is D(P(ω) ‖ P(· | a*)): small when one
            // atom holds almost everything.
            if share == 0.999 {
                assert!(bound <= 1.1 * f + 1e-6, "trial {trial}: {bound} vs {f}");
            }
        }
    }
    // All the mass on one atom: nothing to learn, and the bound knows it.
    let mut b = vec![0.0; 64];
    b[27] = 1.0;
    for src in &sources {
        assert!(mi::mutual_information(&b, &[src]) < 1e-14);
        assert!(mi::mutual_information_bound(&b, src) <= 1e-11);
    }
}

#[test]
fn the_lazy_greedy_evaluates_only_the_candidates_whose_bound_can_win() {
    // The benchmark's belief: two steps from the uniform one, concentrated
    // on one cell. Lazy returns greedy's pick with a couple of evaluations.
    let world = GridWorld::new(&Scenario::paper()).unwrap();
    let mut b = shared::belief::Belief::initial(world.pomdp());
    let mut cell = world.start();
    let mut r = stream_rng(2019, Stream::Test, 4242, 0, 0);
    for t in 0..2 {
        let action = [shared::grid::Action::Up, shared::grid::Action::Right][t % 2];
        cell = world.sample_motion(cell, action, shared::rng::uniform01(&mut r));
        let o = world.sample_robot_reading(cell, shared::rng::uniform01(&mut r));
        b.update(world.pomdp(), action.index(), o).unwrap();
        let sources = world.uav_sources_at(t);
        let cands = candidates(&sources, &[1.0; 12]);
        let s = greedy_select(b.as_slice(), &cands, 2.0, 1.0).unwrap();
        for &i in &s.chosen {
            let reading = sources[i].reading_for_uniform(cell, shared::rng::uniform01(&mut r));
            b.fold_likelihood(sources[i].likelihood(reading)).unwrap();
        }
    }
    let sources = world.uav_sources_at(4);
    let cands = candidates(&sources, &[1.0; 12]);
    let g = greedy_select(b.as_slice(), &cands, 2.0, 1.0).unwrap();
    let l = lazy_greedy_select(b.as_slice(), &cands, 2.0, 1.0).unwrap();
    assert_eq!(
        g,
        Selection {
            evaluations: g.evaluations,
            ..l.clone()
        }
    );
    assert_eq!(g.evaluations, 23);
    // One singleton (the UAV over the likely cell) and one pair.
    assert_eq!(l.evaluations, 2, "{l:?}");
}

// --- Greedy against the textbook greedy, on the chosen subsets ---

/// Ratios this close are ties whichever side's rounding decides them: the
/// textbook's [`textbook::mi::GREEDY_TIE`] plus room for the optimised
/// evaluator's own rounding.
const REPLAY_TIE: f64 = 1e-9;

/// Runs the optimised greedy and the textbook greedy (from the raw matrices)
/// and compares the chosen subsets. Both break ties by the lowest index, so
/// they must pick the same subset in the same order (`Ok(true)`), except
/// where two ratios tie in real arithmetic and rounding decides differently.
/// Then (`Ok(false)`) the optimised subset must still be a greedy subset by
/// the textbook's values: every pick a maximiser of the ratio within
/// `REPLAY_TIE` given the picks before it, and nothing else fitting at the
/// end (or, for Algorithm 1's line 13, a best singleton within the tie).
/// Either way the optimised value must be the textbook's `f` of its subset.
fn greedy_vs_textbook(
    b: &[f64],
    sources: &[Source],
    raw: &[Likelihood],
    costs: &[f64],
    budget: f64,
    beta: f64,
) -> Result<bool, String> {
    let cands = candidates(sources, costs);
    let g = greedy_select(b, &cands, budget, beta).unwrap();
    let refs: Vec<&Likelihood> = raw.iter().collect();
    let t = textbook::mi::greedy_select(b, &refs, costs, budget, beta);
    let slow = f_tb(b, raw, &g.chosen);
    if (g.mutual_information - slow).abs() > 1e-11 {
        return Err(format!(
            "f({:?}) = {} vs textbook {slow}",
            g.chosen, g.mutual_information
        ));
    }
    if g.chosen == t {
        return Ok(true);
    }
    let tied = |ratios: &[(usize, f64, f64)], j: usize| {
        let max = ratios.iter().map(|r| r.1).fold(f64::NEG_INFINITY, f64::max);
        ratios
            .iter()
            .any(|r| r.0 == j && r.1 >= max - REPLAY_TIE * max.abs().max(1.0))
    };
    let path_ok = (0..g.chosen.len()).all(|i| {
        let ratios = textbook::mi::greedy_ratios(b, &refs, costs, budget, beta, &g.chosen[..i]);
        tied(&ratios, g.chosen[i])
    }) && textbook::mi::greedy_ratios(b, &refs, costs, budget, beta, &g.chosen)
        .is_empty();
    let singleton_ok = g.chosen.len() == 1
        && tied(
            &textbook::mi::greedy_ratios(b, &refs, costs, budget, 0.0, &[]),
            g.chosen[0],
        );
    if path_ok || singleton_ok {
        Ok(false)
    } else {
        Err(format!(
            "greedy {:?} (f = {}) vs textbook {t:?} (f = {})",
            g.chosen,
            g.mutual_information,
            f_tb(b, raw, &t)
        ))
    }
}

/// Random costs (unit ones half the time), budget and `β` for `n` candidates.
fn random_terms(seed: u64, n: usize, max_budget: f64) -> (Vec<f64>, f64, f64) {
    let mut r = rng(seed ^ 0x7e47);
    let unit = r.random_range(0..2) == 0;
    let costs: Vec<f64> = (0..n)
        .map(|_| if unit { 1.0 } else { r.random_range(0.5..2.0) })
        .collect();
    let budget = r.random_range(0.0..max_budget);
    let beta = [0.0, 0.5, 1.0, 2.0][r.random_range(0..4)];
    (costs, budget, beta)
}

#[test]
fn greedy_picks_the_textbook_greedys_subset_with_random_costs() {
    let (mut exact, mut cases) = (0, 0);
    for seed in 0..300 {
        let n = (seed % 7) as usize;
        let (b, sources, raw) = instance_raw(seed, n);
        let (costs, budget, beta) = random_terms(seed, n, 3.5);
        match greedy_vs_textbook(&b, &sources, &raw, &costs, budget, beta) {
            Ok(same) => exact += usize::from(same),
            Err(e) => panic!("seed {seed}, budget {budget}, beta {beta}, costs {costs:?}: {e}"),
        }
        cases += 1;
    }
    // Differences decided by rounding alone are rare.
    assert!(exact * 100 >= cases * 97, "{exact} of {cases} identical");
}

proptest! {
    #![proptest_config(config(96))]

    #[test]
    fn greedy_subsets_match_the_textbook_on_random_instances(seed in 0u64..1 << 40, n in 0usize..7) {
        let (b, sources, raw) = instance_raw(seed, n);
        let (costs, budget, beta) = random_terms(seed, n, 3.5);
        let result = greedy_vs_textbook(&b, &sources, &raw, &costs, budget, beta);
        prop_assert!(result.is_ok(), "{:?}", result);
    }
}

#[test]
fn greedy_picks_the_textbook_greedys_subset_on_the_paper_uavs() {
    let world = GridWorld::new(&Scenario::paper()).unwrap();
    let mid = mid_episode_belief(&world);
    let uniform = vec![1.0 / 64.0; 64];
    for t in [0, 3, 9, 20] {
        let sources = world.uav_sources_at(t);
        let raw = paper_likelihoods(t);
        for b in [&mid, &uniform] {
            for budget in [1.0, 2.0] {
                let same = greedy_vs_textbook(b, &sources, &raw, &[1.0; 12], budget, 1.0);
                assert_eq!(same, Ok(true), "t {t}, budget {budget}");
            }
        }
    }
}

#[test]
fn grid_uav_sources_are_the_textbook_likelihoods_entry_by_entry() {
    // The lumped sources of `GridWorld` against the scenario's definitions,
    // every reading and state, every UAV, every step of the longest ring.
    let scenario = Scenario::paper();
    let world = GridWorld::new(&scenario).unwrap();
    for t in 0..28 {
        for k in 0..world.uav_count() {
            let src = world.uav_source_at(k, t);
            let raw = Likelihood::scenario_uav(&scenario, k, t);
            assert_eq!((src.n_readings(), src.n_states()), (64, 64));
            for o in 0..64 {
                assert_eq!(src.likelihood(o), raw.row(o), "t {t}, UAV {k}, reading {o}");
            }
        }
    }
}

// --- The lazy greedy with more than 32 candidates (grouped by sorting) ---

#[test]
fn lazy_greedy_with_many_candidates_is_greedy_and_the_textbook_greedy() {
    for seed in 0..24 {
        let n = 33 + (seed as usize * 7) % 40;
        let (b, sources, raw) = instance_raw(seed, n);
        let (costs, budget, beta) = random_terms(seed, n, 2.5);
        let cands = candidates(&sources, &costs);
        let g = greedy_select(&b, &cands, budget, beta).unwrap();
        let l = lazy_greedy_select(&b, &cands, budget, beta).unwrap();
        assert_eq!(
            (&g.chosen, g.mutual_information.to_bits()),
            (&l.chosen, l.mutual_information.to_bits()),
            "seed {seed}, n {n}"
        );
        let same = greedy_vs_textbook(&b, &sources, &raw, &costs, budget, beta);
        assert!(same.is_ok(), "seed {seed}, n {n}: {same:?}");
    }
    // The paper's UAVs at steps 0 to 3 together (48 candidates, many equal).
    let world = GridWorld::new(&Scenario::paper()).unwrap();
    let b = mid_episode_belief(&world);
    let sources: Vec<Source> = (0..4).flat_map(|t| world.uav_sources_at(t)).collect();
    let raw: Vec<Likelihood> = (0..4).flat_map(paper_likelihoods).collect();
    let cands = candidates(&sources, &[1.0; 48]);
    for budget in [1.0, 2.0, 3.0] {
        let g = greedy_select(&b, &cands, budget, 1.0).unwrap();
        let l = lazy_greedy_select(&b, &cands, budget, 1.0).unwrap();
        assert_eq!(
            (&g.chosen, g.mutual_information.to_bits()),
            (&l.chosen, l.mutual_information.to_bits()),
            "budget {budget}"
        );
        assert!(l.evaluations < g.evaluations);
        if budget <= 2.0 {
            let same = greedy_vs_textbook(&b, &sources, &raw, &[1.0; 48], budget, 1.0);
            assert_eq!(same, Ok(true), "budget {budget}");
        }
    }
    // Every step's UAVs of the longest ring at once: 336 candidates.
    let sources: Vec<Source> = (0..28).flat_map(|t| world.uav_sources_at(t)).collect();
    let cands = candidates(&sources, &[1.0; 336]);
    for budget in [1.0, 2.0, 3.0] {
        let g = greedy_select(&b, &cands, budget, 1.0).unwrap();
        let l = lazy_greedy_select(&b, &cands, budget, 1.0).unwrap();
        assert_eq!(
            (&g.chosen, g.mutual_information.to_bits()),
            (&l.chosen, l.mutual_information.to_bits())
        );
    }
}
