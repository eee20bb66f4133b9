//! Algorithm 1 with lazy evaluations (Minoux), the same subset as the
//! greedy's in the same order: log-free upper bounds on `f({j})` first
//! ([`crate::mi::mutual_information_bound`]), stale gains as bounds by
//! submodularity (Lemma 1), one evaluation per group of identical sources
//! (lines 4 to 10), and line 12's singletons only where they could win.
//! [`lazy_greedy_select`] and [`Selector::lazy`], with the lazy greedy's own
//! state.

use super::common::{best_of, insert_sorted, stale_slack};
use super::grouping::Grouping;
use super::selector::{Selector, with_selector};
use super::{Candidate, SelectError, Selection, validate, validate_beta};
use crate::mi::{quick_bound, single_bound};

/// What the lazy greedy keeps between rounds.
#[derive(Clone, Debug, Default)]
pub(super) struct LazyState {
    /// Candidate -> group, group -> representative.
    grouping: Grouping,
    /// Per group, what is known of it.
    groups: Vec<GroupState>,
    /// The score of each remaining candidate, in `remaining` order.
    scores: Vec<f64>,
    /// The candidates affordable on their own (Algorithm 1, line 12).
    affordable: Vec<usize>,
    /// Atom masses for the bounds.
    masses: Vec<f64>,
}

/// Algorithm 1 with lazy evaluations: the same selection as
/// [`greedy_select`], bit for bit and in the same order, with fewer
/// evaluations of `f`.
///
/// - **Identical sources.** Candidates with equal [`Source`]s have equal
///   marginal gains given the same set, so `f` is evaluated once per group
///   of equal sources per round (grouped by [`Source::fingerprint`], confirmed
///   by equality).
/// - **Bounds before values.** Every candidate starts from an upper bound on
///   `f({j})` that needs no logarithm ([`crate::mi::mutual_information_bound`]
///   and a cheaper first form of it, with the big atom as the reference):
///   only candidates whose bound can beat the best value found are evaluated
///   (2 evaluations instead of 13 for 12 UAVs on a concentrated belief), and
///   line 12's best singleton is evaluated only where its bound exceeds
///   `f(ι̃)`. A bound is a valid stale gain in every later round (Lemma 1).
/// - **Stale bounds (Minoux).** By submodularity (Lemma 1) a gain computed in
///   an earlier round bounds the current one from above. Each round the
///   candidate with the best score is re-evaluated until the best score is a
///   fresh one; stale bounds are inflated by a rounding slack (about
///   `1e-10 (2 + ln |S|)` nats) first, so that a bound within rounding of the
///   best is re-evaluated rather than trusted. The pick is then greedy's,
///   ties included.
///
/// The first round evaluates every group (its values give `j_1*`, line 12).
/// [`Selector::lazy`] is the same with reusable buffers. The set stops
/// growing at the cap [`limits::MAX_JOINT_ENTRIES`] by the same rule as
/// [`greedy_select`]'s (so the two still agree).
pub fn lazy_greedy_select(
    b: &[f64],
    candidates: &[Candidate<'_>],
    budget: f64,
    beta: f64,
) -> Result<Selection, SelectError> {
    with_selector(|selector| selector.lazy(b, candidates, budget, beta))
}

impl Selector {
    /// [`lazy_greedy_select`] with these buffers.
    pub fn lazy(
        &mut self,
        b: &[f64],
        candidates: &[Candidate<'_>],
        budget: f64,
        beta: f64,
    ) -> Result<Selection, SelectError> {
        let b_mass = validate(b, candidates, budget)?;
        validate_beta(beta)?;
        self.round.start(b, b_mass, candidates, beta);
        let slack = stale_slack(b);
        self.lazy.grouping.group(candidates);
        self.lazy.groups.clear();
        self.lazy.groups.extend(
            self.lazy
                .grouping
                .reps
                .iter()
                .map(|&rep| GroupState::new(rep)),
        );
        self.lazy.affordable.clear();
        let mut chosen: Vec<usize> = Vec::new();
        let mut value = 0.0;
        let mut evaluations = 0;
        let mut round = 0;
        loop {
            self.round.retain_fitting(candidates, budget);
            self.round.retain_within_cap(candidates);
            if self.round.remaining.is_empty() {
                break;
            }
            if let Some(&last) = chosen.last()
                && self.round.joint.len() < chosen.len()
            {
                let g = self.lazy.grouping.group_of[last];
                let noise = self.lazy.groups[g].noise;
                self.round
                    .push_pick(candidates[last].source, g, value, noise);
            }
            if round == 0 {
                self.initial_bounds(b, candidates);
            }
            // Every score is stale at the start of a round: inflated.
            self.lazy.scores.clear();
            for &j in &self.round.remaining {
                let gain = self.lazy.groups[self.lazy.grouping.group_of[j]].gain;
                self.lazy.scores.push(self.round.ratio(gain + slack, j));
            }
            let step = Step {
                b,
                b_mass,
                value,
                round,
                slack,
            };
            let Some(r) = self.pick(&step, candidates, &mut evaluations) else {
                break;
            };
            let j = self.round.remaining.remove(r);
            value = self.lazy.groups[self.lazy.grouping.group_of[j]].value;
            chosen.push(j);
            insert_sorted(&mut self.round.sorted, j);
            self.round.count_classes(candidates, j);
            round += 1;
        }
        self.exact_singles(candidates, value, &mut evaluations);
        Ok(best_of(chosen, value, &self.round.singles, b, evaluations))
    }

    /// Every group starts from an upper bound on f({j}) (no logarithm,
    /// `mutual_information_bound`), stale: the pick loop evaluates only
    /// groups whose bound can win.
    fn initial_bounds(&mut self, b: &[f64], candidates: &[Candidate<'_>]) {
        // Every group starts from an upper bound on f({j}) (no
        // logarithm, `mutual_information_bound`), stale: the pick
        // loop evaluates only groups whose bound can win.
        self.lazy.affordable.clone_from(&self.round.remaining);
        for &j in &self.round.remaining {
            let state = &mut self.lazy.groups[self.lazy.grouping.group_of[j]];
            if state.bound == f64::INFINITY {
                state.bound = quick_bound(b, candidates[state.rep].source);
                state.gain = state.bound;
            }
        }
    }

    /// One round's pick (line 5): the candidate of the best score, once that
    /// score is fresh. Stale scores are refined (round 0) or re-evaluated
    /// best first, until the best is a value of this round; its position in
    /// `remaining`, or `None` if none is left.
    fn pick(
        &mut self,
        step: &Step<'_>,
        candidates: &[Candidate<'_>],
        evaluations: &mut usize,
    ) -> Option<usize> {
        let Step {
            b,
            b_mass,
            value,
            round,
            slack,
        } = *step;
        loop {
            // The best score (the first on ties: the lowest index).
            let mut r = (!self.lazy.scores.is_empty()).then_some(0)?;
            for (i, &score) in self.lazy.scores.iter().enumerate().skip(1) {
                if score > self.lazy.scores[r] {
                    r = i;
                }
            }
            let g = self.lazy.grouping.group_of[self.round.remaining[r]];
            let state = self.lazy.groups[g];
            if state.round == round {
                return Some(r);
            }
            let src = candidates[state.rep].source;
            let state = &mut self.lazy.groups[g];
            if round == 0 && !state.refined {
                // A tighter bound first (the reference atom of the most
                // mass), still without a logarithm.
                state.refined = true;
                let refined = single_bound(b, b_mass, src, &mut self.lazy.masses);
                if refined < state.bound {
                    state.bound = refined;
                    state.gain = refined;
                    self.rescore(g, slack, false);
                    continue;
                }
            }
            let (mut noise, mut v) = ([state.noise], [0.0]);
            self.round.joint.values_with_batch_by(
                |_| src,
                &mut noise,
                &mut v,
                &mut self.round.scratch,
            );
            let state = &mut self.lazy.groups[g];
            state.noise = noise[0];
            state.value = v[0];
            if round == 0 {
                state.single = v[0];
            }
            state.gain = v[0] - value;
            state.round = round;
            self.rescore(g, slack, true);
            self.round.held.clear();
            self.round.held.push(g);
            *evaluations += 1;
        }
    }

    /// Line 12 needs f({j}) exactly only where it could beat ι̃: a group
    /// never evaluated alone whose bound is at most f(ι̃) cannot. Collects
    /// the affordable singletons' values into `singles`.
    fn exact_singles(&mut self, candidates: &[Candidate<'_>], value: f64, evaluations: &mut usize) {
        // Line 12 needs f({j}) exactly only where it could beat ι̃: a group
        // never evaluated alone whose bound is at most f(ι̃) cannot.
        for &j in &self.lazy.affordable {
            let g = self.lazy.grouping.group_of[j];
            let state = self.lazy.groups[g];
            if state.single.is_nan() && state.bound > value {
                let src = candidates[state.rep].source;
                let (mut noise, mut v) = ([state.noise], [0.0]);
                self.round.joint.values_alone_batch_by(
                    |_| src,
                    &mut noise,
                    &mut v,
                    &mut self.round.scratch,
                );
                self.lazy.groups[g].noise = noise[0];
                self.lazy.groups[g].single = v[0];
                self.round.held.clear();
                *evaluations += 1;
            }
            let single = self.lazy.groups[g].single;
            if !single.is_nan() {
                self.round.singles.push((j, single));
            }
        }
    }

    /// The scores of the remaining members of group `g` after its gain
    /// changed: exact if `fresh`, inflated by `slack` if not.
    fn rescore(&mut self, g: usize, slack: f64, fresh: bool) {
        let gain = self.lazy.groups[g].gain;
        let gain = if fresh { gain } else { gain + slack };
        for r in 0..self.round.remaining.len() {
            let j = self.round.remaining[r];
            if self.lazy.grouping.group_of[j] == g {
                self.lazy.scores[r] = self.round.ratio(gain, j);
            }
        }
    }
}

/// What [`Selector::pick`] needs of the round: the belief and its mass,
/// `f(ι̃)`, the round's number and the slack of stale scores.
struct Step<'b> {
    b: &'b [f64],
    b_mass: f64,
    value: f64,
    round: usize,
    slack: f64,
}

/// What the lazy greedy knows of one group of equal sources.
#[derive(Clone, Copy, Debug)]
struct GroupState {
    /// The group's lowest candidate.
    rep: usize,
    /// `H(ω^j | s)`, NaN until known.
    noise: f64,
    /// The last computed `f(A ∪ {j})`, its gain over `f(A)` then (or an
    /// upper bound on the gain), and the round it was computed in.
    value: f64,
    gain: f64,
    round: usize,
    /// `f({j})` exactly, NaN until evaluated alone.
    single: f64,
    /// An upper bound on `f({j})` (`mutual_information_bound`), and
    /// whether it is the refined one.
    bound: f64,
    refined: bool,
}

impl GroupState {
    fn new(rep: usize) -> Self {
        GroupState {
            rep,
            noise: f64::NAN,
            value: f64::INFINITY,
            gain: f64::INFINITY,
            round: usize::MAX,
            single: f64::NAN,
            bound: f64::INFINITY,
            refined: false,
        }
    }
}
