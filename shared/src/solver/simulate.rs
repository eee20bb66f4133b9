//! Checking a policy by sampling: seeded episodes from the model's initial
//! belief, the policy acting on the belief it tracks (equation 1), the
//! mean discounted return with its standard error.
//!
//! An episode is cut at the horizon `H` where the discounted tail can no
//! longer matter: `γ^H max|R| / (1 - γ) <= TAIL` ([`horizon`]). Every draw
//! comes from `stream_rng(seed, Stream::PolicySimulation, 0, episode,
//! step)`: the same seed gives the same returns.

use std::ops::Range;

use super::sparse::{Scratch, from_dense, successor, successors};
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
/// in chunks). An episode stops early in an [`absorbing`] state (the rest
/// of it adds 0), and each step updates the belief for the observation
/// that came only ([`successor`]): the returns are those of
/// [`returns_reference`], bit for bit.
pub fn returns(model: &Pomdp, policy: &Policy, episodes: Range<u64>, seed: u64) -> Vec<f64> {
    let h = horizon(model);
    let absorbing = absorbing(model);
    let mut scratch = Scratch::new(model.n_states());
    let b0 = from_dense(model.initial_belief());
    let mut next_b = Vec::new();
    let columns = Columns::of(policy, model.n_states());
    let mut acc = Vec::new();
    let mut choose = |b: &[(u32, f64)]| match &columns {
        Some(c) => c.best_action(b, &mut acc),
        None => best_action(policy, b),
    };
    episodes
        .map(|e| {
            let mut s = start_state(&b0, seed, e);
            let mut b = b0.clone();
            let (mut total, mut discount) = (0.0, 1.0);
            for t in 0..h {
                if absorbing[s] {
                    break;
                }
                let a = choose(&b);
                let (next, o) = step(model, a, s, seed, e, t);
                total += discount * model.reward(s, a);
                discount *= model.gamma();
                s = next;
                if successor(model, &b, a, o, &mut scratch, &mut next_b) <= 0.0 {
                    // Unreachable for a model whose O is consistent with
                    // the true state; keep the prediction's support.
                    break;
                }
                std::mem::swap(&mut b, &mut next_b);
            }
            total
        })
        .collect()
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
                let a = best_action(policy, &b);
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

/// Most floats of [`Columns`] (128 MiB); a larger policy is scanned vector
/// by vector.
const MAX_COLUMN_FLOATS: usize = 1 << 24;

/// A policy's alpha vectors by state: `values[s * n + i]` is `α_i(s)`, so
/// that the values at a belief are one pass over its support, each state's
/// values contiguous. Each `α_i · b` is summed over the support in its
/// order, as [`super::sparse::dot`] does: the same numbers.
struct Columns {
    actions: Vec<usize>,
    values: Vec<f64>,
}

impl Columns {
    fn of(policy: &Policy, n_states: usize) -> Option<Columns> {
        let vectors = policy.alpha_vectors();
        let n = vectors.len();
        if n == 0 || n.checked_mul(n_states)? > MAX_COLUMN_FLOATS {
            return None;
        }
        let mut values = vec![0.0; n * n_states];
        for (i, alpha) in vectors.iter().enumerate() {
            for (s, &v) in alpha.values.iter().enumerate().take(n_states) {
                values[s * n + i] = v;
            }
        }
        Some(Columns {
            actions: vectors.iter().map(|a| a.action).collect(),
            values,
        })
    }

    /// The best vector's action at `b` (lowest index on ties), `acc` its
    /// work space.
    fn best_action(&self, b: &[(u32, f64)], acc: &mut Vec<f64>) -> usize {
        let n = self.actions.len();
        acc.clear();
        acc.resize(n, 0.0);
        for &(s, p) in b {
            let column = &self.values[s as usize * n..(s as usize + 1) * n];
            for (a, &v) in acc.iter_mut().zip(column) {
                *a += p * v;
            }
        }
        let mut best = (0, f64::NEG_INFINITY);
        for (i, &v) in acc.iter().enumerate() {
            if v > best.1 {
                best = (i, v);
            }
        }
        self.actions[best.0]
    }
}

/// The policy's action at a sparse belief (the best vector; lowest index on
/// ties, as `Policy::action`).
fn best_action(policy: &Policy, b: &[(u32, f64)]) -> usize {
    let mut best = (0, f64::NEG_INFINITY);
    for alpha in policy.alpha_vectors() {
        let v = super::sparse::dot(&alpha.values, b);
        if v > best.1 {
            best = (alpha.action, v);
        }
    }
    best.0
}
