//! Algorithm 1 exactly: every remaining candidate evaluated every round
//! (lines 4 to 10), then the best singleton (lines 12 and 13).
//! [`greedy_select`] and [`Selector::greedy`], with the greedy's own state.

use super::common::{best_of, insert_sorted};
use super::selector::{Selector, with_selector};
use super::{Candidate, SelectError, Selection, validate, validate_beta};
use crate::limits;

/// What the greedy keeps between rounds.
#[derive(Clone, Debug, Default)]
pub(super) struct GreedyState {
    /// Per candidate: `H(ω^j | s)`, NaN until known.
    noise: Vec<f64>,
    /// The noises and values of one round's evaluations, in `remaining`
    /// order.
    batch_noise: Vec<f64>,
    batch_value: Vec<f64>,
}

/// The generalized greedy scheme, Algorithm 1, exactly.
///
/// Each round (lines 4 to 10) picks
/// `j* = argmax_j (f(ι̃ ∪ {j}) − f(ι̃)) / c_j^β` over the remaining candidates
/// that still fit and adds it (candidates that do not fit now never fit
/// later, since the remaining budget only shrinks, so Algorithm 1 would only
/// discard them). Then `j_1* = argmax_{c_j ≤ c̄} f({j})` (line 12) and the
/// better of `ι̃` and `{j_1*}` is returned (line 13; `ι̃` unless the singleton
/// is better by more than about `1e-10` nats of rounding). With `β = 1` the
/// result is within `1 − 1/√e` of the optimum (Theorem 1); `β = 0` uses the
/// plain gain. Ties go to the lowest index. A budget below every cost gives
/// the empty set.
///
/// Every remaining candidate is evaluated every round; [`lazy_greedy_select`]
/// returns the same selection with fewer evaluations. [`Selector::greedy`]
/// is the same with reusable buffers.
///
/// **Cap.** The set stops growing before its joint-readings table would pass
/// [`limits::MAX_JOINT_ENTRIES`]: a candidate `j` is considered only while
/// `|S| × Π_{i ∈ ι̃} |classes(i)| × |classes(j)|` is at most the cap (as if
/// it did not fit the budget), and the candidates of a round are evaluated
/// in batches of at most `MAX_JOINT_ENTRIES / |S|` terms. So one selection
/// holds at most two tables of the cap and one batch, whatever the budget
/// and the costs (e.g. UAVs that join a run with tiny costs). Below the cap
/// nothing changes; a scenario that passes
/// [`crate::scenario::Scenario::validate`] never reaches it.
pub fn greedy_select(
    b: &[f64],
    candidates: &[Candidate<'_>],
    budget: f64,
    beta: f64,
) -> Result<Selection, SelectError> {
    with_selector(|selector| selector.greedy(b, candidates, budget, beta))
}

impl Selector {
    /// [`greedy_select`] with these buffers.
    pub fn greedy(
        &mut self,
        b: &[f64],
        candidates: &[Candidate<'_>],
        budget: f64,
        beta: f64,
    ) -> Result<Selection, SelectError> {
        let b_mass = validate(b, candidates, budget)?;
        validate_beta(beta)?;
        self.round.start(b, b_mass, candidates, beta);
        self.greedy.noise.clear();
        self.greedy.noise.resize(candidates.len(), f64::NAN);
        let mut chosen: Vec<usize> = Vec::new();
        let mut value = 0.0;
        let mut evaluations = 0;
        loop {
            self.round.retain_fitting(candidates, budget);
            self.round.retain_within_cap(candidates);
            if self.round.remaining.is_empty() {
                break;
            }
            // The previous round's pick joins A only now that someone may
            // follow (Algorithm 1, line 7).
            if let Some(&last) = chosen.last()
                && self.round.joint.len() < chosen.len()
            {
                let noise = self.greedy.noise[last];
                self.round
                    .push_pick(candidates[last].source, last, value, noise);
            }
            // Line 5: the best ratio over the remaining feasible candidates.
            let last = self.evaluate_remaining(candidates);
            let first = chosen.is_empty();
            let Some((r, v)) = self.best_ratio(value, first, &mut evaluations) else {
                break;
            };
            // `scratch` holds the terms of the last batch.
            self.round.held.clear();
            self.round
                .held
                .extend_from_slice(&self.round.remaining[last..]);
            let j = self.round.remaining.remove(r);
            chosen.push(j);
            insert_sorted(&mut self.round.sorted, j);
            self.round.count_classes(candidates, j);
            value = v;
        }
        Ok(best_of(chosen, value, &self.round.singles, b, evaluations))
    }

    /// `f(ι̃ ∪ {j})` for every remaining candidate into `batch_value` (and
    /// their noises into `batch_noise`), in batches of at most
    /// `MAX_JOINT_ENTRIES / |S|` terms (one batch below that: bit for bit
    /// one evaluation each, whatever the batches). Returns where the last
    /// batch starts (the evaluations whose terms `scratch` then holds).
    fn evaluate_remaining(&mut self, candidates: &[Candidate<'_>]) -> usize {
        let round = &mut self.round;
        let state = &mut self.greedy;
        state.batch_noise.clear();
        state
            .batch_noise
            .extend(round.remaining.iter().map(|&j| state.noise[j]));
        state.batch_value.clear();
        state.batch_value.resize(round.remaining.len(), 0.0);
        let limit = (limits::MAX_JOINT_ENTRIES / round.n_states).max(1);
        let na = round.joint.n_classes();
        let (mut start, mut last) = (0, 0);
        while start < round.remaining.len() {
            let (mut end, mut terms) = (start, 0usize);
            while end < round.remaining.len() {
                let t = na.saturating_mul(candidates[round.remaining[end]].source.n_classes());
                if end > start && terms.saturating_add(t) > limit {
                    break;
                }
                terms = terms.saturating_add(t);
                end += 1;
            }
            let remaining = &round.remaining[start..end];
            round.joint.values_with_batch_by(
                |r| candidates[remaining[r]].source,
                &mut state.batch_noise[start..end],
                &mut state.batch_value[start..end],
                &mut round.scratch,
            );
            (last, start) = (start, end);
        }
        last
    }

    /// Line 5's `argmax_j (f(ι̃ ∪ {j}) − f(ι̃)) / c_j^β` over this round's
    /// evaluations (the first on ties: the lowest index), as `(position in
    /// remaining, f(ι̃ ∪ {j*}))`; records the noises, counts the
    /// evaluations and, in the first round, the singletons (line 12).
    fn best_ratio(
        &mut self,
        value: f64,
        first: bool,
        evaluations: &mut usize,
    ) -> Option<(usize, f64)> {
        let round = &mut self.round;
        let state = &mut self.greedy;
        let mut best: Option<(usize, f64, f64)> = None;
        for (r, &j) in round.remaining.iter().enumerate() {
            state.noise[j] = state.batch_noise[r];
            let v = state.batch_value[r];
            *evaluations += 1;
            if first {
                round.singles.push((j, v));
            }
            let ratio = round.ratio(v - value, j);
            if best.is_none_or(|(_, best_ratio, _)| ratio > best_ratio) {
                best = Some((r, ratio, v));
            }
        }
        best.map(|(r, _, v)| (r, v))
    }
}
