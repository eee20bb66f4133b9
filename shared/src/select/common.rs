//! What both greedy variants share (Algorithm 1): whether `ι̃ ∪ {j}` fits
//! (line 6, by the one rule [`fits`]), the rounding slacks within which
//! values are not trusted to differ, and the end of the algorithm, the best
//! singleton against `ι̃` (lines 12 and 13).

use super::{Candidate, Selection, fits};
use crate::mi::entropy;

/// Whether `sorted ∪ {j}` fits: exactly [`fits`]`(`[`total_cost`]`(..))`,
/// the costs summed in increasing index order, without allocating. `sorted`
/// must be in increasing order.
pub(super) fn fits_with(
    candidates: &[Candidate<'_>],
    sorted: &[usize],
    j: usize,
    budget: f64,
) -> bool {
    let cost = |i: usize| candidates.get(i).map_or(f64::INFINITY, |c| c.cost);
    let mut sum = 0.0;
    let mut placed = false;
    for &i in sorted {
        if !placed && j < i {
            sum += cost(j);
            placed = true;
        }
        sum += cost(i);
    }
    if !placed {
        sum += cost(j);
    }
    fits(sum, budget)
}

/// Inserts `j` into the increasing list `sorted`.
pub(super) fn insert_sorted(sorted: &mut Vec<usize>, j: usize) {
    let at = sorted.partition_point(|&i| i < j);
    sorted.insert(at, j);
}

/// Slack, in nats, within which a rounded value is not trusted to differ:
/// the best singleton must beat the greedy set by more than it (Algorithm 1,
/// line 13).
pub(super) fn value_slack(b: &[f64]) -> f64 {
    1e-10 * (1.0 + entropy(b))
}

/// The slack that inflates the lazy greedy's stale bounds: at least
/// [`value_slack`], since `H(b) ≤ ln |S|`, without computing `H(b)` (or a
/// logarithm). Any
/// slack above the rounding error keeps the pick greedy's; a larger one can
/// only cost re-evaluations.
pub(super) fn stale_slack(b: &[f64]) -> f64 {
    // ln |S| ≤ ln 2 × (bits of |S|): no logarithm per selection.
    let bits = usize::BITS - b.len().max(1).leading_zeros();
    1e-10 * (2.0 + f64::from(bits) * std::f64::consts::LN_2)
}

/// The end of Algorithm 1 (lines 12 and 13): `{j_1*}`, the best affordable
/// singleton, if it beats `ι̃` by more than [`value_slack`]; `ι̃` otherwise.
/// `H(b)` (for the slack) is computed only if the singleton is better at all.
pub(super) fn best_of(
    chosen: Vec<usize>,
    value: f64,
    singles: &[(usize, f64)],
    b: &[f64],
    evaluations: usize,
) -> Selection {
    let mut best: Option<(usize, f64)> = None;
    for &(j, v) in singles {
        if best.is_none_or(|(_, bv)| v > bv) {
            best = Some((j, v));
        }
    }
    match best {
        Some((j, v)) if v > value && v > value + value_slack(b) => Selection {
            chosen: vec![j],
            mutual_information: v,
            evaluations,
        },
        _ => Selection {
            chosen,
            mutual_information: value,
            evaluations,
        },
    }
}
