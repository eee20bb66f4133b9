//! The selection cap (`limits::MAX_JOINT_ENTRIES`): greedy and lazy greedy
//! stop growing a set before its joint-readings table would pass it, and
//! agree with each other there; below it nothing changes.

#![allow(clippy::unwrap_used)]

use shared::limits::MAX_JOINT_ENTRIES;
use shared::select::{Candidate, greedy_select, lazy_greedy_select};
use shared::source::Source;

/// A perfect sensor over `n` states: reading `o` iff the state is `o` (`n`
/// reading classes). Joint readings of several are as few as the states
/// (the others are impossible), so an uncapped greedy grows its set without
/// running out of memory, and the cap, which counts `Π |classes|`, is what
/// stops it.
fn perfect(n: usize) -> Source {
    let rows: Vec<Vec<f64>> = (0..n)
        .map(|o| (0..n).map(|s| if s == o { 1.0 } else { 0.0 }).collect())
        .collect();
    Source::from_rows(&rows).unwrap()
}

/// Twelve UAVs with sensor `src`, each of cost 1.
fn twelve_at_cost_one(src: &Source) -> Vec<Candidate<'_>> {
    (0..12)
        .map(|_| Candidate {
            source: src,
            cost: 1.0,
        })
        .collect()
}

#[test]
fn greedy_and_lazy_stop_growing_at_the_joint_table_cap() {
    let n = 64;
    let src = perfect(n);
    assert_eq!(src.n_classes(), n);
    let candidates = twelve_at_cost_one(&src);
    let b = vec![1.0 / n as f64; n];
    // The largest set within the cap: |S| × n^k ≤ MAX_JOINT_ENTRIES.
    let mut most = 0;
    while n * n.pow(most as u32 + 1) <= MAX_JOINT_ENTRIES {
        most += 1;
    }
    assert!(most < candidates.len(), "the budget must reach the cap");
    let greedy = greedy_select(&b, &candidates, 12.0, 1.0).unwrap();
    let lazy = lazy_greedy_select(&b, &candidates, 12.0, 1.0).unwrap();
    assert_eq!(
        greedy.chosen.len(),
        most,
        "greedy chose {:?}; the cap allows {most}",
        greedy.chosen
    );
    assert_eq!(lazy.chosen, greedy.chosen);
    assert_eq!(
        lazy.mutual_information.to_bits(),
        greedy.mutual_information.to_bits()
    );
    // The first one already tells everything: ln n nats.
    assert!((greedy.mutual_information - (n as f64).ln()).abs() < 1e-9);
}

#[test]
fn below_the_cap_the_budget_decides() {
    let n = 64;
    let src = perfect(n);
    let candidates = twelve_at_cost_one(&src);
    let b = vec![1.0 / n as f64; n];
    for budget in 0..=2 {
        let greedy = greedy_select(&b, &candidates, budget as f64, 1.0).unwrap();
        assert_eq!(greedy.chosen, (0..budget).collect::<Vec<_>>());
        let lazy = lazy_greedy_select(&b, &candidates, budget as f64, 1.0).unwrap();
        assert_eq!(lazy.chosen, greedy.chosen);
    }
}
