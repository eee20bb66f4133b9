//! Algorithm 1: the feasibility rule and budgets below every cost.

use super::*;

#[test]
fn the_feasibility_rule() {
    assert!(fits(2.0, 2.0));
    assert!(fits(2.0 + 0.5e-9, 2.0));
    assert!(!fits(2.0 + 2e-9, 2.0));
    let src = Source::from_rows(&[vec![1.0]]).unwrap();
    let cands = [0.1, 0.2, 0.3].map(|cost| Candidate { source: &src, cost });
    // Summed in index order whatever the order given.
    assert_eq!(
        total_cost(&cands, &[2, 0, 1]),
        total_cost(&cands, &[0, 1, 2])
    );
    assert_eq!(total_cost(&cands, &[]), 0.0);
    assert_eq!(total_cost(&cands, &[3]), f64::INFINITY);
}

#[test]
fn a_budget_below_every_cost_gives_the_empty_set() {
    let src = Source::from_rows(&[vec![0.9, 0.1], vec![0.1, 0.9]]).unwrap();
    let cands = [Candidate {
        source: &src,
        cost: 2.0,
    }];
    for budget in [0.0, 1.5, -3.0] {
        for select in [greedy_select, lazy_greedy_select] {
            let s = select(&[0.5, 0.5], &cands, budget, 1.0).unwrap();
            assert_eq!(s, Selection::empty());
        }
    }
}
