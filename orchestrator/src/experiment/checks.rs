//! What the study concludes from its runs: the paired comparisons it
//! reports and the checks it makes on itself. Pure: no processes, no files.

use std::collections::BTreeMap;

use shared::select::SelectionPolicy;

use super::ArmResult;
use super::summary::{self, Paired};

/// The paired comparisons the issue asks for, where both arms ran: greedy-2
/// vs none, greedy-2 vs random-2, greedy-1 vs random-1; and, for a beta
/// sweep, each beta against plain greedy (beta = 0) and against the random
/// arms at the same budget.
pub(super) fn comparisons(results: &[ArmResult]) -> Vec<Paired> {
    let by_label: BTreeMap<&str, &ArmResult> =
        results.iter().map(|r| (r.arm.label.as_str(), r)).collect();
    let mut pairs: Vec<(&str, &str)> = vec![
        ("greedy-2", "none"),
        ("greedy-2", "random-2"),
        ("greedy-1", "random-1"),
        ("greedy-1", "none"),
        ("greedy-1", "random-2"),
        ("random-2", "none"),
        ("greedy-2", "greedy-1"),
    ];
    let sweep: Vec<&ArmResult> = results
        .iter()
        .filter(|r| r.arm.label.starts_with("greedy-beta="))
        .collect();
    let plain = sweep
        .iter()
        .find(|r| r.arm.policy == SelectionPolicy::Greedy { beta: 0.0 });
    for r in &sweep {
        if let Some(p) = plain
            && p.arm.label != r.arm.label
        {
            pairs.push((r.arm.label.as_str(), p.arm.label.as_str()));
        }
        for other in results {
            if matches!(
                other.arm.policy,
                SelectionPolicy::Random { .. } | SelectionPolicy::None
            ) && (other.arm.budget == r.arm.budget || other.arm.policy == SelectionPolicy::None)
            {
                pairs.push((r.arm.label.as_str(), other.arm.label.as_str()));
            }
        }
    }
    let mut out: Vec<Paired> = Vec::new();
    for (a, b) in pairs {
        if out.iter().any(|p| p.a == a && p.b == b) {
            continue;
        }
        if let (Some(ra), Some(rb)) = (by_label.get(a), by_label.get(b))
            && let Some(p) = summary::paired((a, &ra.episodes), (b, &rb.episodes))
        {
            out.push(p);
        }
    }
    out
}

/// A check the study makes on itself.
#[derive(Clone, Debug, serde::Serialize)]
pub(super) struct Check {
    pub what: String,
    pub passed: bool,
}

/// Built-in policies are never refused, miss no reading and never exceed
/// their budget; lazy greedy reproduces greedy exactly; no policy beats the
/// optimum's mutual information; greedy stays above Theorem 1's
/// 1 - 1/sqrt(e).
pub(super) fn checks(results: &[ArmResult]) -> Vec<Check> {
    let mut out = Vec::new();
    for r in results {
        let s = &r.summary;
        out.push(Check {
            what: format!(
                "{}: no refusals, no missing readings, at most {} spent per step (spent at most {})",
                s.arm, s.budget, s.max_spent
            ),
            passed: s.refusals == 0
                && shared::select::fits(s.max_spent, s.budget)
                && s.missing == 0,
        });
        // A stall would be a step without progress for over a second. The
        // lost wake-ups recovered are measured, not checked: they depend on
        // the machine's timing, so they go with the wall time (the table's
        // last line, results.json's `lost_wakeups_recovered`), never in a
        // check's text, which one seed reproduces byte for byte.
        out.push(Check {
            what: format!(
                "{}: no stalled step and no step over budget in the processes (stalls {}, steps over budget {})",
                s.arm, r.run.stalls, r.run.steps_over_budget,
            ),
            passed: r.run.stalls == 0 && r.run.steps_over_budget == 0,
        });
        if let SelectionPolicy::Random { k } = r.arm.policy {
            out.push(Check {
                what: format!(
                    "{}: at most {k} UAV(s) per step (asked at most {})",
                    s.arm, s.max_uavs
                ),
                passed: s.max_uavs <= k,
            });
        }
        if let Some(min) = s.mi_ratio_min {
            out.push(Check {
                what: format!(
                    "{}: mutual information never above the optimum's (max ratio within 1e-9)",
                    s.arm
                ),
                passed: r.episodes.iter().flat_map(|e| &e.steps).all(|st| {
                    st.optimal_mutual_information
                        .is_none_or(|opt| st.record.mutual_information <= opt + 1e-9)
                }),
            });
            if matches!(r.arm.policy, SelectionPolicy::Greedy { beta } | SelectionPolicy::LazyGreedy { beta } if beta == 1.0)
            {
                out.push(Check {
                    what: format!(
                        "{}: greedy / optimal >= 1 - 1/sqrt(e) = 0.393 at every step (min {min:.3})",
                        s.arm
                    ),
                    passed: min >= 1.0 - (-0.5f64).exp() - 1e-12,
                });
            }
        }
    }
    for lazy in results {
        if let SelectionPolicy::LazyGreedy { beta } = lazy.arm.policy
            && let Some(greedy) = results.iter().find(|g| {
                g.arm.policy == SelectionPolicy::Greedy { beta } && g.arm.budget == lazy.arm.budget
            })
        {
            out.push(Check {
                what: format!(
                    "{} reproduces {} exactly (same UAVs, readings, paths and returns)",
                    lazy.arm.label, greedy.arm.label
                ),
                passed: summary::identical(&lazy.episodes, &greedy.episodes),
            });
        }
    }
    out
}
