//! Checking a policy by sampling: seeded episodes from the model's initial
//! belief, the policy acting on the belief it tracks (equation 1), the
//! mean discounted return with its standard error.
//!
//! An episode is cut at the horizon `H` where the discounted tail can no
//! longer matter: `γ^H max|R| / (1 - γ) <= TAIL` ([`horizon`]). Every draw
//! comes from `stream_rng(seed, Stream::PolicySimulation, 0, episode,
//! step)`: the same seed gives the same returns.
//!
//! [`returns_reference`] is the simulation as first written, the oracle
//! of the tests and the benchmark (`benches/simulate.rs`); [`returns`]
//! gives its returns bit for bit with less work, in parts: [`best`] (the
//! best alpha vector at a belief, from cheaper sums that rule vectors
//! out), [`columns`] (the policy's values by state in single precision,
//! for those sums), [`tree`] (the beliefs and actions the episodes share)
//! and [`update`] (the belief for the observation that came).

use std::ops::Range;

mod best;
mod columns;
#[cfg(test)]
mod tests;
mod tree;
mod update;

use best::BestVector;
use tree::BeliefTree;
use update::Update;

use super::sparse::{Scratch, from_dense, successors};
use crate::pbvi::Policy;
use crate::pomdp::Pomdp;
use crate::rng::{Stream, stream_rng, uniform01};
use crate::stats::Summary;

/// The most the discounted rewards after the horizon can add up to.
pub const TAIL: f64 = 1e-4;

/// The most steps an episode runs, whatever the discount.
pub const MAX_HORIZON: usize = 100_000;

/// Steps per episode: the first `H` with `γ^H max|R| / (1 - γ) <= TAIL`,
/// at most [`MAX_HORIZON`].
pub fn horizon(model: &Pomdp) -> usize {
    let gamma = model.gamma();
    let scale = model.max_reward().abs().max(model.min_reward().abs()) / (1.0 - gamma);
    if scale <= TAIL || gamma == 0.0 {
        return 1;
    }
    let h = ((TAIL / scale).ln() / gamma.ln()).ceil();
    if h.is_finite() {
        (h as usize).clamp(1, MAX_HORIZON)
    } else {
        MAX_HORIZON
    }
}

/// An index drawn from `(index, probability)` pairs that sum to about 1 (the
/// last one takes any rounding remainder).
fn draw(entries: impl Iterator<Item = (usize, f64)>, u: f64) -> usize {
    let mut acc = 0.0;
    let mut last = 0;
    for (i, p) in entries {
        acc += p;
        last = i;
        if u < acc {
            return i;
        }
    }
    last
}

/// The states where nothing more can happen: every action stays, with
/// reward 0 (a goal or exit made absorbing, an `E:` state). An episode that
/// arrives in one has earned its whole return.
pub fn absorbing(model: &Pomdp) -> Vec<bool> {
    (0..model.n_states())
        .map(|s| {
            (0..model.n_actions()).all(|a| {
                let (cols, probs) = model.transition_row(s, a);
                cols == [s as u32] && probs == [1.0] && model.reward(s, a) == 0.0
            })
        })
        .collect()
}

/// The discounted returns of episodes `episodes` of `policy` on `model`
/// (each episode's draws depend on its number only, so episodes can be run
/// in chunks): those of [`returns_reference`], bit for bit, with less work.
///
/// - An episode stops early in an [`absorbing`] state (the rest of it adds
///   0).
/// - Each step updates the belief for the observation that came only
///   ([`update`]).
/// - The beliefs reached and their actions are kept in a tree from the
///   start belief ([`tree`]): an episode that takes a path already taken
///   reads them off it.
/// - The best alpha vector at a belief is computed in full only among the
///   vectors that single-precision estimates or bounds, widened by their
///   proven error, cannot rule out ([`best`]).
pub fn returns(model: &Pomdp, policy: &Policy, episodes: Range<u64>, seed: u64) -> Vec<f64> {
    returns_with(model, policy, episodes, seed, tree::MAX_ENTRIES)
}

/// [`returns`] with a tree of at most `max_entries` belief entries.
fn returns_with(
    model: &Pomdp,
    policy: &Policy,
    episodes: Range<u64>,
    seed: u64,
    max_entries: usize,
) -> Vec<f64> {
    let b0 = from_dense(model.initial_belief());
    let mut run = Run {
        model,
        seed,
        h: horizon(model),
        absorbing: absorbing(model),
        update: Update::new(model.n_states()),
        best: BestVector::new(policy.alpha_vectors(), model.n_states()),
        tree: BeliefTree::new(&b0, max_entries),
        b: Vec::new(),
        next_b: Vec::new(),
    };
    episodes
        .map(|e| run.episode(start_state(&b0, seed, e), e))
        .collect()
}

/// What the episodes of one [`returns`] call share.
struct Run<'m, 'p> {
    model: &'m Pomdp,
    seed: u64,
    /// The [`horizon`].
    h: usize,
    /// [`absorbing`].
    absorbing: Vec<bool>,
    update: Update,
    best: BestVector<'p>,
    tree: BeliefTree,
    /// The belief once the episode has left the tree, and the next one.
    b: Vec<(u32, f64)>,
    next_b: Vec<(u32, f64)>,
}

impl Run<'_, '_> {
    /// Episode `e`'s discounted return from state `s` and the start belief.
    fn episode(&mut self, mut s: usize, e: u64) -> f64 {
        let model = self.model;
        // The belief's node while the episode is on the tree, else `self.b`.
        let mut at = Some(tree::ROOT);
        let (mut total, mut discount) = (0.0, 1.0);
        if self.absorbing[s] {
            return total;
        }
        for t in 0..self.h {
            let best = &mut self.best;
            let a = match at {
                Some(n) => self.tree.action(n, |b| best.action(b)),
                None => best.action(&self.b),
            };
            let (next, o) = step(model, a, s, self.seed, e, t);
            total += discount * model.reward(s, a);
            discount *= model.gamma();
            s = next;
            if t + 1 == self.h || self.absorbing[s] {
                // No more steps, or none that adds anything: the belief
                // after this one is not needed.
                break;
            }
            if let Some(child) = at.and_then(|n| self.tree.child(n, o)) {
                at = Some(child);
                continue;
            }
            let b = at.map_or(self.b.as_slice(), |n| self.tree.belief(n));
            if self.update.successor(model, b, a, o, &mut self.next_b) <= 0.0 {
                // Unreachable for a model whose O is consistent with the
                // true state; keep the prediction's support.
                break;
            }
            at = at.and_then(|n| self.tree.insert(n, o, &self.next_b));
            if at.is_none() {
                std::mem::swap(&mut self.b, &mut self.next_b);
            }
        }
        total
    }
}

/// Episode `e`'s start state, drawn from `b0` (`stream_rng(seed,
/// PolicySimulation, 0, e, 0)`).
fn start_state(b0: &[(u32, f64)], seed: u64, e: u64) -> usize {
    let mut rng = stream_rng(seed, Stream::PolicySimulation, 0, e, 0);
    draw(
        b0.iter().map(|&(s, p)| (s as usize, p)),
        uniform01(&mut rng),
    )
}

/// Step `t`'s draws after the policy chose `a` in `s`: the next state and
/// the observation there (`stream_rng(seed, PolicySimulation, 0, e, t +
/// 1)`).
fn step(model: &Pomdp, a: usize, s: usize, seed: u64, e: u64, t: usize) -> (usize, usize) {
    let mut rng = stream_rng(seed, Stream::PolicySimulation, 0, e, t as u64 + 1);
    let (cols, probs) = model.transition_row(s, a);
    let next = draw(
        cols.iter().zip(probs).map(|(&c, &p)| (c as usize, p)),
        uniform01(&mut rng),
    );
    let (obs, qs) = model.observation_row(next, a);
    let o = draw(
        obs.iter().zip(qs).map(|(&o, &q)| (o as usize, q)),
        uniform01(&mut rng),
    );
    (next, o)
}

/// [`returns`] as it was first written, the reference it is checked and
/// benchmarked against: every episode to the horizon, every successor of
/// the belief computed at each step and the one observed kept.
pub fn returns_reference(
    model: &Pomdp,
    policy: &Policy,
    episodes: Range<u64>,
    seed: u64,
) -> Vec<f64> {
    let h = horizon(model);
    let mut scratch = Scratch::new(model.n_states());
    let b0 = from_dense(model.initial_belief());
    episodes
        .map(|e| {
            let mut s = start_state(&b0, seed, e);
            let mut b = b0.clone();
            let (mut total, mut discount) = (0.0, 1.0);
            for t in 0..h {
                let a = best_action_reference(policy, &b);
                let (next, o) = step(model, a, s, seed, e, t);
                total += discount * model.reward(s, a);
                discount *= model.gamma();
                s = next;
                match successors(model, &b, a, &mut scratch)
                    .into_iter()
                    .find(|x| x.observation == o)
                {
                    Some(x) => b = x.belief,
                    None => break,
                }
            }
            total
        })
        .collect()
}

/// The mean discounted return of `episodes` seeded episodes.
pub fn evaluate(model: &Pomdp, policy: &Policy, episodes: u64, seed: u64) -> Summary {
    Summary::of(&returns(model, policy, 0..episodes, seed))
}

/// The policy's action at a sparse belief (the best vector; lowest index on
/// ties, as `Policy::action`).
fn best_action_reference(policy: &Policy, b: &[(u32, f64)]) -> usize {
    let mut best = (0, f64::NEG_INFINITY);
    for alpha in policy.alpha_vectors() {
        let v = super::sparse::dot(&alpha.values, b);
        if v > best.1 {
            best = (alpha.action, v);
        }
    }
    best.0
}
