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

use std::fmt;
use std::str::FromStr;

use rand::RngExt;

use crate::belief::validate_distribution;
use crate::limits;
use crate::mi::{JointReadings, Scratch, entropy, mutual_information, quick_bound, single_bound};
use crate::source::Source;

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
    fn empty() -> Self {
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
fn validate(b: &[f64], candidates: &[Candidate<'_>], budget: f64) -> Result<f64, SelectError> {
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

fn validate_beta(beta: f64) -> Result<(), SelectError> {
    if beta.is_finite() && beta >= 0.0 {
        Ok(())
    } else {
        Err(SelectError::Beta(beta))
    }
}

/// Whether `sorted ∪ {j}` fits: exactly [`fits`]`(`[`total_cost`]`(..))`,
/// the costs summed in increasing index order, without allocating. `sorted`
/// must be in increasing order.
fn fits_with(candidates: &[Candidate<'_>], sorted: &[usize], j: usize, budget: f64) -> bool {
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
fn insert_sorted(sorted: &mut Vec<usize>, j: usize) {
    let at = sorted.partition_point(|&i| i < j);
    sorted.insert(at, j);
}

/// Slack, in nats, within which a rounded value is not trusted to differ:
/// the best singleton must beat the greedy set by more than it (Algorithm 1,
/// line 13).
fn value_slack(b: &[f64]) -> f64 {
    1e-10 * (1.0 + entropy(b))
}

/// The slack that inflates the lazy greedy's stale bounds: at least
/// [`value_slack`], since `H(b) ≤ ln |S|`, without computing `H(b)` (or a
/// logarithm). Any
/// slack above the rounding error keeps the pick greedy's; a larger one can
/// only cost re-evaluations.
fn stale_slack(b: &[f64]) -> f64 {
    // ln |S| ≤ ln 2 × (bits of |S|): no logarithm per selection.
    let bits = usize::BITS - b.len().max(1).leading_zeros();
    1e-10 * (2.0 + f64::from(bits) * std::f64::consts::LN_2)
}

/// The end of Algorithm 1 (lines 12 and 13): `{j_1*}`, the best affordable
/// singleton, if it beats `ι̃` by more than [`value_slack`]; `ι̃` otherwise.
/// `H(b)` (for the slack) is computed only if the singleton is better at all.
fn best_of(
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

/// Reusable buffers for [`greedy_select`] and [`lazy_greedy_select`]: a
/// caller that selects every step can keep one `Selector` and allocate
/// (almost) nothing per selection. The results are those of the free
/// functions, bit for bit.
#[derive(Clone, Debug)]
pub struct Selector {
    joint: JointReadings,
    scratch: Scratch,
    /// `c_j^β`.
    scale: Vec<f64>,
    /// Whether every `c_j^β` is 1.
    unit_scale: bool,
    /// The cheapest and the dearest cost.
    cost_range: (f64, f64),
    /// Candidates still in play.
    remaining: Vec<usize>,
    /// The chosen set in increasing order (for [`fits_with`]).
    sorted: Vec<usize>,
    /// `(j, f({j}))` of the first round (Algorithm 1, line 12).
    singles: Vec<(usize, f64)>,
    /// Greedy, per candidate: `H(ω^j | s)`, NaN until known.
    noise: Vec<f64>,
    /// Lazy: candidate -> group.
    group_of: Vec<usize>,
    /// Lazy: group -> its lowest candidate.
    reps: Vec<usize>,
    /// Lazy, more than 32 candidates: `(fingerprint, candidate)`, sorted.
    order: Vec<(u64, usize)>,
    /// Lazy: per group, what is known of it.
    groups: Vec<GroupState>,
    /// Lazy: the score of each remaining candidate, in `remaining` order.
    scores: Vec<f64>,
    /// Lazy: the candidates affordable on their own (Algorithm 1, line 12).
    affordable: Vec<usize>,
    /// Lazy: atom masses for the bounds.
    masses: Vec<f64>,
    /// Batched evaluations: the noises and values.
    batch_noise: Vec<f64>,
    batch_value: Vec<f64>,
    /// The keys (candidates for greedy, groups for lazy) of the evaluations
    /// whose terms `scratch` holds, in batch order: a pick among them joins
    /// `A` from those terms instead of being evaluated again.
    held: Vec<usize>,
    /// `|S|` (at least 1).
    n_states: usize,
    /// `Π_{j ∈ A} |classes(j)|` of the chosen set (saturating): with
    /// `n_states`, what a candidate's joint table would need (the cap,
    /// [`limits::MAX_JOINT_ENTRIES`]).
    classes: usize,
    /// The most classes of any candidate.
    max_classes: usize,
}

impl Default for Selector {
    fn default() -> Self {
        Selector::new()
    }
}

impl Selector {
    /// Empty buffers.
    pub fn new() -> Self {
        Selector {
            joint: JointReadings::new(&[]),
            scratch: Scratch::default(),
            scale: Vec::new(),
            unit_scale: false,
            cost_range: (0.0, 0.0),
            remaining: Vec::new(),
            sorted: Vec::new(),
            singles: Vec::new(),
            noise: Vec::new(),
            group_of: Vec::new(),
            reps: Vec::new(),
            order: Vec::new(),
            groups: Vec::new(),
            scores: Vec::new(),
            affordable: Vec::new(),
            masses: Vec::new(),
            batch_noise: Vec::new(),
            batch_value: Vec::new(),
            held: Vec::new(),
            n_states: 1,
            classes: 1,
            max_classes: 0,
        }
    }

    /// Clears the buffers shared by both greedy variants for a new selection.
    fn start(&mut self, b: &[f64], b_mass: f64, candidates: &[Candidate<'_>], beta: f64) {
        self.scale.clear();
        // `c^β`, with exact shortcuts for `β = 1` and `β = 0` (where `pow`
        // returns `c` and `1` exactly), the branch outside the loop (inside
        // it, `powf` may be evaluated speculatively for every candidate).
        if beta == 1.0 {
            self.scale.extend(candidates.iter().map(|c| c.cost));
        } else if beta == 0.0 {
            self.scale.resize(candidates.len(), 1.0);
        } else {
            self.scale
                .extend(candidates.iter().map(|c| c.cost.powf(beta)));
        }
        self.cost_range = candidates.iter().fold((f64::INFINITY, 0.0), |(lo, hi), c| {
            (lo.min(c.cost), hi.max(c.cost))
        });
        // `x / 1.0 == x` exactly: unit scales need no division.
        self.unit_scale = self.scale.iter().all(|&c| c == 1.0);
        self.remaining.clear();
        self.remaining.extend(0..candidates.len());
        self.sorted.clear();
        self.singles.clear();
        self.held.clear();
        self.n_states = b.len().max(1);
        self.classes = 1;
        self.max_classes = candidates
            .iter()
            .map(|c| c.source.n_classes())
            .max()
            .unwrap_or(0);
        self.joint.reset_with_mass(b, b_mass);
    }

    /// Keeps the remaining candidates `j` whose joint table with the chosen
    /// set `A` stays within the cap: `|S| × Π_{i ∈ A} |classes(i)| ×
    /// |classes(j)| ≤ limits::MAX_JOINT_ENTRIES`. Below the cap it removes
    /// nothing (one comparison); past it the set stops growing.
    fn retain_within_cap(&mut self, candidates: &[Candidate<'_>]) {
        let room = limits::MAX_JOINT_ENTRIES / self.n_states / self.classes.max(1);
        if self.max_classes <= room {
            return;
        }
        self.remaining
            .retain(|&j| candidates[j].source.n_classes() <= room);
    }

    /// `j` joins the chosen set: its classes count towards the cap.
    fn count_classes(&mut self, candidates: &[Candidate<'_>], j: usize) {
        self.classes = self
            .classes
            .saturating_mul(candidates[j].source.n_classes().max(1));
    }

    /// `x / c_j^β` (exactly `x` when every scale is 1).
    #[inline]
    fn ratio(&self, x: f64, j: usize) -> f64 {
        if self.unit_scale {
            x
        } else {
            x / self.scale[j]
        }
    }

    /// Keeps the remaining candidates `j` for which `sorted ∪ {j}` fits.
    fn retain_fitting(&mut self, candidates: &[Candidate<'_>], budget: f64) {
        // Shortcuts where rounding cannot decide: every `sorted ∪ {j}` summed
        // in any order is within a relative `(|sorted| + 1) ε` of
        // `spent + c_j`, so if even the dearest fits by four times that margin,
        // all fit; if even the cheapest misses by as much, none does.
        let spent: f64 = self.sorted.iter().map(|&i| candidates[i].cost).sum();
        let margin = 4.0 * (self.sorted.len() + 2) as f64 * f64::EPSILON;
        // (`fits` compares with the same rounded `budget + tolerance`.)
        if (spent + self.cost_range.1) * (1.0 + margin) <= budget + BUDGET_TOLERANCE {
            return;
        }
        if (spent + self.cost_range.0) * (1.0 - margin)
            > (budget + BUDGET_TOLERANCE) * (1.0 + margin)
        {
            self.remaining.clear();
            return;
        }
        if self.sorted.is_empty() {
            // `0 + c_j = c_j`: each candidate on its own.
            self.remaining.retain(|&j| fits(candidates[j].cost, budget));
            return;
        }
        let mut kept = 0;
        for r in 0..self.remaining.len() {
            let j = self.remaining[r];
            if fits_with(candidates, &self.sorted, j, budget) {
                self.remaining[kept] = j;
                kept += 1;
            }
        }
        self.remaining.truncate(kept);
    }

    /// `A ← A ∪ {src}` (Algorithm 1, line 7) for the previous pick, of key
    /// `key` (see `held`), value `value` and noise term `noise`: from the
    /// terms of its evaluation if `scratch` still holds them (bit for bit
    /// what evaluating it again gives), else by evaluating it.
    fn push_pick(&mut self, src: &Source, key: usize, value: f64, noise: f64) {
        match self.held.iter().position(|&k| k == key) {
            Some(i) if !noise.is_nan() => {
                let probs = self.scratch.candidate_probs(i);
                self.joint.push_evaluated(src, value, noise, probs);
            }
            _ => self.joint.push_known(src, value),
        }
    }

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
        self.start(b, b_mass, candidates, beta);
        self.noise.clear();
        self.noise.resize(candidates.len(), f64::NAN);
        let mut chosen: Vec<usize> = Vec::new();
        let mut value = 0.0;
        let mut evaluations = 0;
        loop {
            self.retain_fitting(candidates, budget);
            self.retain_within_cap(candidates);
            if self.remaining.is_empty() {
                break;
            }
            // The previous round's pick joins A only now that someone may
            // follow (Algorithm 1, line 7).
            if let Some(&last) = chosen.last()
                && self.joint.len() < chosen.len()
            {
                self.push_pick(candidates[last].source, last, value, self.noise[last]);
            }
            // Line 5: the best ratio over the remaining feasible candidates.
            // Every remaining candidate, in batches of at most
            // `MAX_JOINT_ENTRIES / |S|` terms (one batch below that: bit for
            // bit one evaluation each, whatever the batches).
            self.batch_noise.clear();
            self.batch_noise
                .extend(self.remaining.iter().map(|&j| self.noise[j]));
            self.batch_value.clear();
            self.batch_value.resize(self.remaining.len(), 0.0);
            let limit = (limits::MAX_JOINT_ENTRIES / self.n_states).max(1);
            let na = self.joint.n_classes();
            let (mut start, mut last) = (0, 0);
            while start < self.remaining.len() {
                let (mut end, mut terms) = (start, 0usize);
                while end < self.remaining.len() {
                    let t = na.saturating_mul(candidates[self.remaining[end]].source.n_classes());
                    if end > start && terms.saturating_add(t) > limit {
                        break;
                    }
                    terms = terms.saturating_add(t);
                    end += 1;
                }
                let remaining = &self.remaining[start..end];
                self.joint.values_with_batch_by(
                    |r| candidates[remaining[r]].source,
                    &mut self.batch_noise[start..end],
                    &mut self.batch_value[start..end],
                    &mut self.scratch,
                );
                (last, start) = (start, end);
            }
            let mut best: Option<(usize, f64, f64)> = None;
            for (r, &j) in self.remaining.iter().enumerate() {
                self.noise[j] = self.batch_noise[r];
                let v = self.batch_value[r];
                evaluations += 1;
                if chosen.is_empty() {
                    self.singles.push((j, v));
                }
                let ratio = self.ratio(v - value, j);
                if best.is_none_or(|(_, best_ratio, _)| ratio > best_ratio) {
                    best = Some((r, ratio, v));
                }
            }
            let Some((r, _, v)) = best else { break };
            // `scratch` holds the terms of the last batch.
            self.held.clear();
            self.held.extend_from_slice(&self.remaining[last..]);
            let j = self.remaining.remove(r);
            chosen.push(j);
            insert_sorted(&mut self.sorted, j);
            self.count_classes(candidates, j);
            value = v;
        }
        Ok(best_of(chosen, value, &self.singles, b, evaluations))
    }

    /// Groups candidates with equal sources into `group_of` and `reps` (one
    /// representative per group, its lowest index): by fingerprint, confirmed
    /// by equality.
    fn group(&mut self, candidates: &[Candidate<'_>]) {
        if candidates.len() <= 32 {
            // Few candidates: compare with every earlier group directly (the
            // same groups and representatives as sorting; only the group
            // numbers differ, and nothing depends on them). The fingerprints
            // of the groups so far are tested all at once, without a branch
            // (sources are mostly distinct); equality only on a match.
            self.group_of.clear();
            self.reps.clear();
            let mut fingerprints = [0u64; 32];
            for (j, c) in candidates.iter().enumerate() {
                let (src, fp) = (c.source, c.source.fingerprint());
                let known = &fingerprints[..self.reps.len()];
                let seen = known.iter().fold(false, |seen, &f| seen | (f == fp));
                let found = if seen {
                    (0..known.len()).find(|&g| {
                        let other = candidates[self.reps[g]].source;
                        known[g] == fp && (std::ptr::eq(other, src) || other == src)
                    })
                } else {
                    None
                };
                let g = found.unwrap_or_else(|| {
                    fingerprints[self.reps.len()] = fp;
                    self.reps.push(j);
                    self.reps.len() - 1
                });
                self.group_of.push(g);
            }
            return;
        }
        self.order.clear();
        self.order.extend(
            candidates
                .iter()
                .enumerate()
                .map(|(j, c)| (c.source.fingerprint(), j)),
        );
        self.order.sort_unstable();
        self.group_of.clear();
        self.group_of.resize(candidates.len(), 0);
        self.reps.clear();
        // Groups of the current run of equal fingerprints start here.
        let mut run_groups = 0;
        for i in 0..self.order.len() {
            let (fp, j) = self.order[i];
            if i == 0 || self.order[i - 1].0 != fp {
                run_groups = self.reps.len();
            }
            let src = candidates[j].source;
            let found = (run_groups..self.reps.len()).find(|&g| {
                let other = candidates[self.reps[g]].source;
                std::ptr::eq(other, src) || other == src
            });
            self.group_of[j] = found.unwrap_or_else(|| {
                self.reps.push(j);
                self.reps.len() - 1
            });
        }
    }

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
        self.start(b, b_mass, candidates, beta);
        let slack = stale_slack(b);
        self.group(candidates);
        self.groups.clear();
        self.groups
            .extend(self.reps.iter().map(|&rep| GroupState::new(rep)));
        self.affordable.clear();
        let mut chosen: Vec<usize> = Vec::new();
        let mut value = 0.0;
        let mut evaluations = 0;
        let mut round = 0;
        loop {
            self.retain_fitting(candidates, budget);
            self.retain_within_cap(candidates);
            if self.remaining.is_empty() {
                break;
            }
            if let Some(&last) = chosen.last()
                && self.joint.len() < chosen.len()
            {
                let g = self.group_of[last];
                self.push_pick(candidates[last].source, g, value, self.groups[g].noise);
            }
            if round == 0 {
                // Every group starts from an upper bound on f({j}) (no
                // logarithm, `mutual_information_bound`), stale: the pick
                // loop evaluates only groups whose bound can win.
                self.affordable.clone_from(&self.remaining);
                for &j in &self.remaining {
                    let state = &mut self.groups[self.group_of[j]];
                    if state.bound == f64::INFINITY {
                        state.bound = quick_bound(b, candidates[state.rep].source);
                        state.gain = state.bound;
                    }
                }
            }
            // Every score is stale at the start of a round: inflated.
            self.scores.clear();
            for &j in &self.remaining {
                let gain = self.groups[self.group_of[j]].gain;
                self.scores.push(self.ratio(gain + slack, j));
            }
            let pick = loop {
                // The best score (the first on ties: the lowest index).
                let Some(mut r) = (!self.scores.is_empty()).then_some(0) else {
                    break None;
                };
                for (i, &score) in self.scores.iter().enumerate().skip(1) {
                    if score > self.scores[r] {
                        r = i;
                    }
                }
                let g = self.group_of[self.remaining[r]];
                let state = self.groups[g];
                if state.round == round {
                    break Some(r);
                }
                let src = candidates[state.rep].source;
                let state = &mut self.groups[g];
                if round == 0 && !state.refined {
                    // A tighter bound first (the reference atom of the most
                    // mass), still without a logarithm.
                    state.refined = true;
                    let refined = single_bound(b, b_mass, src, &mut self.masses);
                    if refined < state.bound {
                        state.bound = refined;
                        state.gain = refined;
                        self.rescore(g, slack, false);
                        continue;
                    }
                }
                let (mut noise, mut v) = ([state.noise], [0.0]);
                self.joint
                    .values_with_batch_by(|_| src, &mut noise, &mut v, &mut self.scratch);
                let state = &mut self.groups[g];
                state.noise = noise[0];
                state.value = v[0];
                if round == 0 {
                    state.single = v[0];
                }
                state.gain = v[0] - value;
                state.round = round;
                self.rescore(g, slack, true);
                self.held.clear();
                self.held.push(g);
                evaluations += 1;
            };
            let Some(r) = pick else { break };
            let j = self.remaining.remove(r);
            value = self.groups[self.group_of[j]].value;
            chosen.push(j);
            insert_sorted(&mut self.sorted, j);
            self.count_classes(candidates, j);
            round += 1;
        }
        // Line 12 needs f({j}) exactly only where it could beat ι̃: a group
        // never evaluated alone whose bound is at most f(ι̃) cannot.
        for &j in &self.affordable {
            let g = self.group_of[j];
            let state = self.groups[g];
            if state.single.is_nan() && state.bound > value {
                let src = candidates[state.rep].source;
                let (mut noise, mut v) = ([state.noise], [0.0]);
                self.joint
                    .values_alone_batch_by(|_| src, &mut noise, &mut v, &mut self.scratch);
                self.groups[g].noise = noise[0];
                self.groups[g].single = v[0];
                self.held.clear();
                evaluations += 1;
            }
            let single = self.groups[g].single;
            if !single.is_nan() {
                self.singles.push((j, single));
            }
        }
        Ok(best_of(chosen, value, &self.singles, b, evaluations))
    }

    /// The scores of the remaining members of group `g` after its gain
    /// changed: exact if `fresh`, inflated by `slack` if not.
    fn rescore(&mut self, g: usize, slack: f64, fresh: bool) {
        let gain = self.groups[g].gain;
        let gain = if fresh { gain } else { gain + slack };
        for r in 0..self.remaining.len() {
            let j = self.remaining[r];
            if self.group_of[j] == g {
                self.scores[r] = self.ratio(gain, j);
            }
        }
    }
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

thread_local! {
    /// The buffers of [`greedy_select`] and [`lazy_greedy_select`], kept per
    /// thread so that a selection every step allocates nothing once they
    /// have grown (a [`Selector`]'s results do not depend on its history).
    static SELECTOR: std::cell::RefCell<Selector> = std::cell::RefCell::new(Selector::new());
}

/// Runs `f` with this thread's [`Selector`] (a fresh one if it is in use).
fn with_selector<T>(f: impl FnOnce(&mut Selector) -> T) -> T {
    let mut f = Some(f);
    let reused = SELECTOR.try_with(|cell| {
        cell.try_borrow_mut()
            .ok()
            .map(|mut selector| (f.take().expect("not yet called"))(&mut selector))
    });
    match (reused, f) {
        (Ok(Some(out)), _) => out,
        (_, Some(f)) => f(&mut Selector::new()),
        (_, None) => unreachable!("f ran but returned nothing"),
    }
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

/// How many uniform draws random-k tries before its exact fallback.
const RANDOM_TRIES: usize = 64;

/// Work cap (search nodes) of random-k's exact fallback.
const RANDOM_NODE_CAP: u64 = 1 << 26;

/// A uniformly random subset of size `k` among those that fit, independent of
/// the belief; if no subset of size `k` fits, of size `k − 1`, and so on (the
/// empty set if nothing fits). `k` larger than the number of candidates means
/// all of them.
///
/// Exactly uniform: up to 64 uniform `k`-subsets (Floyd's algorithm) are
/// drawn and the first that fits is taken; if none does, the feasible
/// subsets are counted by a depth-first search in index order (pruned by the
/// cheapest remaining cost) and one is drawn by rank. A rejection step that
/// succeeds is uniform over the feasible subsets, and so is the fallback, so
/// the mixture is too. The chosen indices are increasing; `evaluations` is 1
/// (the reported `f(ι)`), 0 for the empty set. Fails with
/// [`SelectError::RandomTooHard`] if the count needs more than 2^26 search
/// nodes (a tight budget among very many subsets).
pub fn random_select(
    b: &[f64],
    candidates: &[Candidate<'_>],
    budget: f64,
    k: usize,
    rng: &mut impl rand::Rng,
) -> Result<Selection, SelectError> {
    validate(b, candidates, budget)?;
    let n = candidates.len();
    let costs: Vec<f64> = candidates.iter().map(|c| c.cost).collect();
    // suffix_min[i] = min_{j ≥ i} c_j.
    let mut suffix_min = vec![f64::INFINITY; n + 1];
    for i in (0..n).rev() {
        suffix_min[i] = suffix_min[i + 1].min(costs[i]);
    }
    let mut by_cost: Vec<usize> = (0..n).collect();
    by_cost.sort_by(|&x, &y| costs[x].total_cmp(&costs[y]).then(x.cmp(&y)));
    let mut taken = vec![false; n];
    for size in (1..=k.min(n)).rev() {
        if fits(total_cost(candidates, &by_cost[..size]), budget) {
            for _ in 0..RANDOM_TRIES {
                let set = floyd_sample(n, size, rng, &mut taken);
                if fits(total_cost(candidates, &set), budget) {
                    return Ok(report(b, candidates, set));
                }
            }
        }
        let mut nodes = 0;
        let count = count_feasible(&costs, &suffix_min, budget, 0, size, 0.0, &mut nodes)
            .ok_or(SelectError::RandomTooHard { k })?;
        if count > 0 {
            let rank = rng.random_range(0..count);
            let mut set = Vec::with_capacity(size);
            nth_feasible(&costs, &suffix_min, budget, 0, size, 0.0, rank, &mut set);
            return Ok(report(b, candidates, set));
        }
    }
    Ok(Selection::empty())
}

/// A uniform `size`-subset of `0..n`, sorted (Floyd's algorithm). `taken` is
/// scratch of length `n`, all false on entry and on return.
fn floyd_sample(n: usize, size: usize, rng: &mut impl rand::Rng, taken: &mut [bool]) -> Vec<usize> {
    let mut set = Vec::with_capacity(size);
    for j in n - size..n {
        let t = rng.random_range(0..=j);
        let x = if taken[t] { j } else { t };
        taken[x] = true;
        set.push(x);
    }
    for &x in &set {
        taken[x] = false;
    }
    set.sort_unstable();
    set
}

/// Whether some extension of a partial set (total `partial`, `r` more picks
/// from indices `≥ i`) can still fit: each pick costs at least
/// `suffix_min[i]`, and floating-point addition is monotone.
fn can_fit(suffix_min: &[f64], budget: f64, i: usize, r: usize, partial: f64) -> bool {
    let mut lower = partial;
    for _ in 0..r {
        lower += suffix_min[i];
    }
    fits(lower, budget)
}

/// The number of feasible sets that extend a partial set (sum `partial` of
/// costs, `r` more picks from indices `≥ i`, summed in index order); `None`
/// past the node cap.
fn count_feasible(
    costs: &[f64],
    suffix_min: &[f64],
    budget: f64,
    i: usize,
    r: usize,
    partial: f64,
    nodes: &mut u64,
) -> Option<u64> {
    *nodes += 1;
    if *nodes > RANDOM_NODE_CAP {
        return None;
    }
    if r == 0 {
        return Some(u64::from(fits(partial, budget)));
    }
    let mut count = 0;
    for j in i..=costs.len() - r {
        if !can_fit(suffix_min, budget, j, r, partial) {
            break;
        }
        count += count_feasible(
            costs,
            suffix_min,
            budget,
            j + 1,
            r - 1,
            partial + costs[j],
            nodes,
        )?;
    }
    Some(count)
}

/// Appends to `set` the feasible extension of rank `rank` in index order
/// (the order [`count_feasible`] counts in).
#[allow(clippy::too_many_arguments)]
fn nth_feasible(
    costs: &[f64],
    suffix_min: &[f64],
    budget: f64,
    i: usize,
    r: usize,
    partial: f64,
    mut rank: u64,
    set: &mut Vec<usize>,
) {
    if r == 0 {
        return;
    }
    for j in i..=costs.len() - r {
        let mut nodes = 0;
        let below = count_feasible(
            costs,
            suffix_min,
            budget,
            j + 1,
            r - 1,
            partial + costs[j],
            &mut nodes,
        )
        .unwrap_or(0);
        if rank < below {
            set.push(j);
            nth_feasible(
                costs,
                suffix_min,
                budget,
                j + 1,
                r - 1,
                partial + costs[j],
                rank,
                set,
            );
            return;
        }
        rank -= below;
    }
}

/// A selection with its reported `f(ι)`.
fn report(b: &[f64], candidates: &[Candidate<'_>], chosen: Vec<usize>) -> Selection {
    let sources: Vec<&Source> = chosen.iter().map(|&i| candidates[i].source).collect();
    Selection {
        mutual_information: mutual_information(b, &sources),
        evaluations: 1,
        chosen,
    }
}

/// The optimum of equation (8) by brute force: every feasible subset is
/// evaluated (incrementally, along a depth-first search in lexicographic
/// order). Ties on the computed value go to the smallest set, then to the
/// lexicographically smallest index list; the chosen indices are
/// increasing. A reference for small instances: refuses more than
/// [`MAX_OPTIMAL_CANDIDATES`] candidates, and
/// ([`SelectError::TooManyReadings`]) a search that would extend a set whose
/// joint table, `|S| × Π |classes|`, would pass
/// [`limits::MAX_JOINT_ENTRIES`].
pub fn optimal_select(
    b: &[f64],
    candidates: &[Candidate<'_>],
    budget: f64,
) -> Result<Selection, SelectError> {
    validate_optimal(b, candidates, budget)?;
    let mut best = Selection::empty();
    let mut evaluations = 0;
    let mut set = Vec::new();
    optimal_dfs(
        candidates,
        budget,
        &JointReadings::new(b),
        &mut set,
        &mut best,
        &mut evaluations,
    )?;
    best.evaluations = evaluations;
    Ok(best)
}

/// [`validate`], and the size cap of the exact searches.
fn validate_optimal(
    b: &[f64],
    candidates: &[Candidate<'_>],
    budget: f64,
) -> Result<(), SelectError> {
    validate(b, candidates, budget)?;
    if candidates.len() > MAX_OPTIMAL_CANDIDATES {
        return Err(SelectError::TooManyForOptimal {
            n: candidates.len(),
            max: MAX_OPTIMAL_CANDIDATES,
        });
    }
    Ok(())
}

/// Whether the joint table of `f_a`'s set with `src`, `|S| × classes(A) ×
/// |classes(src)|`, is within [`limits::MAX_JOINT_ENTRIES`].
fn within_cap(f_a: &JointReadings, src: &Source) -> bool {
    f_a.n_states()
        .max(1)
        .saturating_mul(f_a.n_classes())
        .saturating_mul(src.n_classes())
        <= limits::MAX_JOINT_ENTRIES
}

fn optimal_dfs(
    candidates: &[Candidate<'_>],
    budget: f64,
    f_a: &JointReadings,
    set: &mut Vec<usize>,
    best: &mut Selection,
    evaluations: &mut usize,
) -> Result<(), SelectError> {
    let start = set.last().map_or(0, |&i| i + 1);
    for j in start..candidates.len() {
        if !fits_with(candidates, set, j, budget) {
            continue;
        }
        let v = f_a.value_with(candidates[j].source);
        *evaluations += 1;
        set.push(j);
        // Pre-order visits sets in lexicographic order: replace only on a
        // strictly better value, or an equal value with fewer elements.
        if v > best.mutual_information
            || (v == best.mutual_information && set.len() < best.chosen.len())
        {
            best.chosen.clone_from(set);
            best.mutual_information = v;
        }
        if (j + 1..candidates.len()).any(|i| fits_with(candidates, set, i, budget)) {
            let src = candidates[j].source;
            if !within_cap(f_a, src) {
                return Err(SelectError::TooManyReadings {
                    sources: set.len(),
                    max: limits::MAX_JOINT_ENTRIES,
                });
            }
            let mut child = f_a.clone();
            child.push_known(src, v);
            optimal_dfs(candidates, budget, &child, set, best, evaluations)?;
        }
        set.pop();
    }
    Ok(())
}

/// The optimum's value of equation (8), `max f(A)` over the feasible sets,
/// by branch and bound: the same value as [`optimal_select`] (up to the
/// rounding of the order in which a set's sources are folded in) with far
/// fewer evaluations, for auditing a policy against the optimum at runtime.
///
/// Candidates are searched in decreasing singleton value. A branch that adds
/// sources `R` to a set `S` is cut when `f(S) + max Σ_{j ∈ R} Δ_j(S)` (the
/// fractional knapsack of the gains over the remaining budget) is no more
/// than the best value found: by submodularity (the Lemma) `f(S ∪ R) ≤ f(S) +
/// Σ_{j ∈ R} Δ_j(S)`, so no set in it is better. Same limits and errors as
/// [`optimal_select`].
pub fn optimal_value(
    b: &[f64],
    candidates: &[Candidate<'_>],
    budget: f64,
) -> Result<f64, SelectError> {
    validate_optimal(b, candidates, budget)?;
    let root = JointReadings::new(b);
    let mut values = vec![f64::NEG_INFINITY; candidates.len()];
    for (j, c) in candidates.iter().enumerate() {
        if fits(c.cost, budget) {
            values[j] = root.value_with(c.source);
        }
    }
    let mut order: Vec<usize> = (0..candidates.len())
        .filter(|&j| values[j] > f64::NEG_INFINITY)
        .collect();
    order.sort_by(|&x, &y| values[y].total_cmp(&values[x]).then(x.cmp(&y)));
    let gains: Vec<f64> = order.iter().map(|&j| values[j]).collect();
    let mut best = 0.0;
    let mut search = Bound {
        candidates,
        budget,
        order: &order,
        best: &mut best,
    };
    search.branch(&root, 0.0, 0.0, 0, &gains, 0)?;
    Ok(best)
}

/// The state of [`optimal_value`]'s search.
struct Bound<'a, 'c> {
    candidates: &'a [Candidate<'c>],
    budget: f64,
    /// Candidate indices in decreasing singleton value.
    order: &'a [usize],
    best: &'a mut f64,
}

impl Bound<'_, '_> {
    /// Explores the sets `S ∪ {order[p]} ∪ ...` for `p ≥ start`, where `S`
    /// (`f_s`, value `v_s`, cost `spent`, `depth` sources) has gains
    /// `gains[p - start] = Δ_{order[p]}(S)` (−∞ where it does not fit).
    fn branch(
        &mut self,
        f_s: &JointReadings,
        v_s: f64,
        spent: f64,
        start: usize,
        gains: &[f64],
        depth: usize,
    ) -> Result<(), SelectError> {
        for p in start..self.order.len() {
            let gain = gains[p - start];
            if gain == f64::NEG_INFINITY {
                continue;
            }
            // Every set left at this level holds order[p..] only.
            if v_s + self.knapsack(&gains[p - start..], p, spent) <= *self.best {
                return Ok(());
            }
            let j = self.order[p];
            let v_j = v_s + gain;
            if v_j > *self.best {
                *self.best = v_j;
            }
            let spent_j = spent + self.candidates[j].cost;
            let rest = p + 1;
            let child_fits: Vec<bool> = (rest..self.order.len())
                .map(|q| fits(spent_j + self.candidates[self.order[q]].cost, self.budget))
                .collect();
            if !child_fits.iter().any(|&f| f) {
                continue;
            }
            // The children's gains are at most the parent's (submodularity):
            // bound with those before evaluating any.
            let inherited: Vec<f64> = (rest..self.order.len())
                .zip(&child_fits)
                .map(|(q, &f)| {
                    if f {
                        gains[q - start]
                    } else {
                        f64::NEG_INFINITY
                    }
                })
                .collect();
            if v_j + self.knapsack(&inherited, rest, spent_j) <= *self.best {
                continue;
            }
            let src = self.candidates[j].source;
            if !within_cap(f_s, src) {
                return Err(SelectError::TooManyReadings {
                    sources: depth + 1,
                    max: limits::MAX_JOINT_ENTRIES,
                });
            }
            let mut child = f_s.clone();
            child.push_known(src, v_j);
            let child_gains: Vec<f64> = (rest..self.order.len())
                .zip(&child_fits)
                .map(|(q, &f)| {
                    if f {
                        child.value_with(self.candidates[self.order[q]].source) - v_j
                    } else {
                        f64::NEG_INFINITY
                    }
                })
                .collect();
            self.branch(&child, v_j, spent_j, rest, &child_gains, depth + 1)?;
        }
        Ok(())
    }

    /// The fractional knapsack of `gains` (those of `order[first..]`, −∞ for
    /// the ones that do not fit alone) within the budget left after
    /// `spent`: an upper bound on what any feasible subset of them adds.
    fn knapsack(&self, gains: &[f64], first: usize, spent: f64) -> f64 {
        let mut items: Vec<(f64, f64)> = gains
            .iter()
            .enumerate()
            .filter(|&(_, &g)| g > 0.0)
            .map(|(i, &g)| (g, self.candidates[self.order[first + i]].cost))
            .collect();
        items.sort_by(|x, y| (y.0 / y.1).total_cmp(&(x.0 / x.1)));
        let mut room = self.budget + BUDGET_TOLERANCE - spent;
        let mut total = 0.0;
        for (g, c) in items {
            if room <= 0.0 {
                break;
            }
            if c <= room {
                total += g;
                room -= c;
            } else {
                total += g * room / c;
                room = 0.0;
            }
        }
        total
    }
}

/// A perception policy `μ_t` (Problem 1), as named on the command line.
///
/// Syntax ([`FromStr`] and [`Display`](fmt::Display) agree):
///
/// | string | policy |
/// | --- | --- |
/// | `none` | [`SelectionPolicy::None`] |
/// | `random-K` (`K ≥ 1`) | [`SelectionPolicy::Random`] with `k = K` |
/// | `greedy`, `greedy-beta=B` | [`SelectionPolicy::Greedy`], `β = 1` or `B` |
/// | `lazy`, `lazy-beta=B` | [`SelectionPolicy::LazyGreedy`], `β = 1` or `B` |
/// | `optimal` | [`SelectionPolicy::Optimal`] |
///
/// `β = 1` is Theorem 1's; with equal costs `β` does not matter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SelectionPolicy {
    /// No auxiliary information: the empty set.
    None,
    /// [`random_select`]: a uniform feasible subset of size `k`.
    Random {
        /// The subset size.
        k: usize,
    },
    /// [`greedy_select`]: Algorithm 1.
    Greedy {
        /// The cost exponent `β ≥ 0`.
        beta: f64,
    },
    /// [`lazy_greedy_select`]: Algorithm 1 with lazy evaluations (same
    /// result).
    LazyGreedy {
        /// The cost exponent `β ≥ 0`.
        beta: f64,
    },
    /// [`optimal_select`]: brute force.
    Optimal,
}

impl SelectionPolicy {
    /// Chooses the sources to ask for belief `b` among `candidates` within
    /// `budget`. Only [`SelectionPolicy::Random`] draws from `rng`.
    pub fn select(
        &self,
        b: &[f64],
        candidates: &[Candidate<'_>],
        budget: f64,
        rng: &mut impl rand::Rng,
    ) -> Result<Selection, SelectError> {
        match *self {
            SelectionPolicy::None => {
                validate(b, candidates, budget)?;
                Ok(Selection::empty())
            }
            SelectionPolicy::Random { k } => random_select(b, candidates, budget, k, rng),
            SelectionPolicy::Greedy { beta } => greedy_select(b, candidates, budget, beta),
            SelectionPolicy::LazyGreedy { beta } => lazy_greedy_select(b, candidates, budget, beta),
            SelectionPolicy::Optimal => optimal_select(b, candidates, budget),
        }
    }
}

/// A policy string that [`SelectionPolicy::from_str`] does not accept.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error(
    "unknown selection policy '{}'; expected one of: none, random-K (K >= 1), greedy, greedy-beta=B, lazy, lazy-beta=B, optimal (B in [0, 10])",
    crate::limits::echo(.0)
)]
pub struct ParsePolicyError(pub String);

impl FromStr for SelectionPolicy {
    type Err = ParsePolicyError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let err = || ParsePolicyError(s.to_string());
        let beta = |rest: &str| -> Result<f64, ParsePolicyError> {
            match rest {
                "" => Ok(1.0),
                _ => {
                    let b: f64 = rest
                        .strip_prefix("-beta=")
                        .ok_or_else(err)?
                        .parse()
                        .map_err(|_| err())?;
                    if (0.0..=crate::limits::MAX_BETA).contains(&b) {
                        Ok(b)
                    } else {
                        Err(err())
                    }
                }
            }
        };
        match s {
            "none" => Ok(SelectionPolicy::None),
            "optimal" => Ok(SelectionPolicy::Optimal),
            _ => {
                if let Some(digits) = s.strip_prefix("random-") {
                    match digits.parse::<usize>() {
                        // Canonical digits only: no sign, no leading zeros.
                        Ok(k) if k >= 1 && k.to_string() == digits => {
                            Ok(SelectionPolicy::Random { k })
                        }
                        _ => Err(err()),
                    }
                } else if let Some(rest) = s.strip_prefix("greedy") {
                    Ok(SelectionPolicy::Greedy { beta: beta(rest)? })
                } else if let Some(rest) = s.strip_prefix("lazy") {
                    Ok(SelectionPolicy::LazyGreedy { beta: beta(rest)? })
                } else {
                    Err(err())
                }
            }
        }
    }
}

impl fmt::Display for SelectionPolicy {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let with_beta = |f: &mut fmt::Formatter<'_>, name: &str, beta: f64| {
            if beta == 1.0 {
                write!(f, "{name}")
            } else {
                write!(f, "{name}-beta={beta}")
            }
        };
        match *self {
            SelectionPolicy::None => write!(f, "none"),
            SelectionPolicy::Random { k } => write!(f, "random-{k}"),
            SelectionPolicy::Greedy { beta } => with_beta(f, "greedy", beta),
            SelectionPolicy::LazyGreedy { beta } => with_beta(f, "lazy", beta),
            SelectionPolicy::Optimal => write!(f, "optimal"),
        }
    }
}

#[cfg(test)]
mod tests {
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
}
