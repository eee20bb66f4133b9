//! The perception policies: which sources to ask, under a budget
//! (Problem 1, equation 8).
//!
//! Every policy is a [`SelectionPolicy`] and answers through
//! [`SelectionPolicy::select`] with a [`Selection`]: the chosen candidate
//! indices, `f(ι)` ([`crate::mi`]) and the number of objective evaluations.
//!
//! - [`greedy_select`]: the paper's generalized greedy, Algorithm 1, exactly.
//! - [`lazy_greedy_select`]: the same subset, in the same order, with fewer
//!   evaluations (Minoux's lazy evaluation, plus one evaluation per group of
//!   identical sources).
//! - [`random_select`]: a uniformly random feasible subset of size `k`.
//! - [`optimal_select`]: brute force over every feasible subset (a reference
//!   for small instances).
//! - [`SelectionPolicy::None`]: ask nobody.
//!
//! **Feasibility.** A set `ι` fits the budget `c̄` iff
//! [`fits`]`(`[`total_cost`]`(ι), c̄)`: the costs summed in increasing index
//! order are at most `c̄ + `[`BUDGET_TOLERANCE`]. Every policy, and whoever
//! checks a request against the budget, uses this one rule.
//!
//! **Ties.** On exactly equal computed scores the lowest candidate index
//! wins (the paper's scenario has exact ties: UAVs with identical views).
//!
//! ## Reference
//! M. Ghasemi and U. Topcu, "Online Active Perception for Partially Observable
//! Markov Decision Processes with Limited Budget", CDC 2019, Section III.
//! M. Minoux, "Accelerated greedy algorithms for maximizing submodular set
//! functions", 1978.
//!
//! The files: [`greedy`](greedy_select) and [`lazy`](lazy_greedy_select)
//! (each with its own state, beside the round state both keep in
//! [`Selector`]), `grouping` (the lazy greedy's groups of identical
//! sources), `common` (what both share: feasibility of `ι̃ ∪ {j}`, the
//! rounding slacks, lines 12 and 13), `random`, `optimal` (brute force and
//! the branch and bound of [`optimal_value`]) and `policy`
//! ([`SelectionPolicy`] and its names).

use crate::distribution::validate_distribution;
use crate::source::Source;

mod common;
mod greedy;
mod grouping;
mod lazy;
mod optimal;
mod policy;
mod random;
mod request;
mod selector;

pub use greedy::greedy_select;
pub use lazy::lazy_greedy_select;
pub use optimal::{optimal_select, optimal_value};
pub use policy::{ParsePolicyError, SelectionPolicy};
pub use random::random_select;
pub use request::{RequestFault, check_request, request_cost};
pub use selector::Selector;

/// Slack on the budget: a set fits if its total cost is at most
/// `budget + BUDGET_TOLERANCE`.
pub const BUDGET_TOLERANCE: f64 = 1e-9;

/// Most candidates [`optimal_select`] accepts (it visits up to `2^n` sets).
pub const MAX_OPTIMAL_CANDIDATES: usize = 20;

/// The one feasibility rule (Algorithm 1, line 6; equation 8):
/// `total_cost ≤ budget + BUDGET_TOLERANCE`.
#[inline]
pub fn fits(total_cost: f64, budget: f64) -> bool {
    total_cost <= budget + BUDGET_TOLERANCE
}

/// `Σ_{i∈ι} c_i`, summed in increasing index order whatever the order of
/// `chosen` (so the same set always has the same total). An index out of
/// range makes the total infinite (it never fits).
pub fn total_cost(candidates: &[Candidate<'_>], chosen: &[usize]) -> f64 {
    let mut sorted = chosen.to_vec();
    sorted.sort_unstable();
    sorted.iter().fold(0.0, |sum, &i| {
        sum + candidates.get(i).map_or(f64::INFINITY, |c| c.cost)
    })
}

/// An information source offered at this step, with its cost `c_t^i`.
#[derive(Clone, Copy, Debug)]
pub struct Candidate<'a> {
    /// The source's likelihood.
    pub source: &'a Source,
    /// Its cost: finite and `> 0`.
    pub cost: f64,
}

/// What a policy chose.
#[derive(Clone, Debug, PartialEq)]
pub struct Selection {
    /// Candidate indices, in the order picked (increasing for random-k and
    /// optimal).
    pub chosen: Vec<usize>,
    /// `f(ι) = I(s; ω^ι)` of the chosen set, in nats.
    pub mutual_information: f64,
    /// How many times the objective `f` was evaluated.
    pub evaluations: usize,
}

impl Selection {
    /// Nothing chosen.
    pub fn empty() -> Self {
        Selection {
            chosen: Vec::new(),
            mutual_information: 0.0,
            evaluations: 0,
        }
    }
}

/// Why a selection could not be made.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SelectError {
    /// A cost that is not finite and positive.
    #[error("candidate {index} has cost {cost}; costs must be finite and > 0")]
    Cost {
        /// The candidate.
        index: usize,
        /// Its cost.
        cost: f64,
    },
    /// A budget that is NaN.
    #[error("the budget is {0}; it must be a number")]
    Budget(f64),
    /// A cost exponent `β` that is not finite and `≥ 0`.
    #[error("beta is {0}; it must be finite and >= 0")]
    Beta(f64),
    /// A source over a different number of states than the belief.
    #[error("candidate {index} has {states} states, the belief has {belief}")]
    States {
        /// The candidate.
        index: usize,
        /// Its number of states.
        states: usize,
        /// The belief's.
        belief: usize,
    },
    /// The belief is not a distribution.
    #[error("not a belief: {0}")]
    Belief(String),
    /// Too many candidates for brute force.
    #[error("optimal selection enumerates every subset: {n} candidates, at most {max} allowed")]
    TooManyForOptimal {
        /// Number of candidates.
        n: usize,
        /// [`MAX_OPTIMAL_CANDIDATES`].
        max: usize,
    },
    /// A joint reading distribution too large to enumerate.
    #[error(
        "the joint readings of {sources} sources need a table of more than {max} entries (limits::MAX_JOINT_ENTRIES)"
    )]
    TooManyReadings {
        /// The size of the set whose table would pass the cap.
        sources: usize,
        /// The cap, [`limits::MAX_JOINT_ENTRIES`].
        max: usize,
    },
    /// Random-k could not sample exactly within its work cap.
    #[error("random-{k}: too many subsets to sample exactly within the work cap")]
    RandomTooHard {
        /// The requested size.
        k: usize,
    },
}

/// Checks the belief, the candidates and the budget; returns `Σ_s b(s)`
/// (as [`crate::mi::belief_mass`] sums it).
pub(super) fn validate(
    b: &[f64],
    candidates: &[Candidate<'_>],
    budget: f64,
) -> Result<f64, SelectError> {
    if budget.is_nan() {
        return Err(SelectError::Budget(budget));
    }
    // One pass for the common, valid case; the full check (and its message)
    // only if something is off.
    let in_range = b.iter().fold(true, |ok, &x| ok & (0.0..=1.0).contains(&x));
    let mass = crate::mi::belief_mass(b);
    if !in_range || (mass - 1.0).abs() > 1e-9 {
        validate_distribution(b, b.len()).map_err(SelectError::Belief)?;
    }
    for (index, c) in candidates.iter().enumerate() {
        if !(c.cost.is_finite() && c.cost > 0.0) {
            return Err(SelectError::Cost {
                index,
                cost: c.cost,
            });
        }
        if c.source.n_states() != b.len() {
            return Err(SelectError::States {
                index,
                states: c.source.n_states(),
                belief: b.len(),
            });
        }
    }
    Ok(mass)
}

pub(super) fn validate_beta(beta: f64) -> Result<(), SelectError> {
    if beta.is_finite() && beta >= 0.0 {
        Ok(())
    } else {
        Err(SelectError::Beta(beta))
    }
}

#[cfg(test)]
mod tests;
