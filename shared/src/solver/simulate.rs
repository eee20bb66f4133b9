//! Checking a policy by sampling: seeded episodes from the model's initial
//! belief, the policy acting on the belief it tracks (equation 1), the
//! mean discounted return with its standard error.
//!
//! An episode is cut at the horizon `H` where the discounted tail can no
//! longer matter: `γ^H max|R| / (1 - γ) <= TAIL` ([`horizon`]). Every draw
//! comes from `stream_rng(seed, Stream::PolicySimulation, 0, episode,
//! step)`: the same seed gives the same returns.

use std::ops::Range;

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

/// The discounted returns of episodes `episodes` of `policy` on `model`
/// (each episode's draws depend on its number only, so episodes can be run
/// in chunks).
pub fn returns(model: &Pomdp, policy: &Policy, episodes: Range<u64>, seed: u64) -> Vec<f64> {
    let h = horizon(model);
    let mut scratch = Scratch::new(model.n_states());
    let b0 = from_dense(model.initial_belief());
    episodes
        .map(|e| {
            let mut rng = stream_rng(seed, Stream::PolicySimulation, 0, e, 0);
            let mut s = draw(
                b0.iter().map(|&(s, p)| (s as usize, p)),
                uniform01(&mut rng),
            );
            let mut b = b0.clone();
            let (mut total, mut discount) = (0.0, 1.0);
            for t in 0..h {
                let mut rng = stream_rng(seed, Stream::PolicySimulation, 0, e, t as u64 + 1);
                let a = best_action(policy, &b);
                total += discount * model.reward(s, a);
                discount *= model.gamma();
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
                s = next;
                match successors(model, &b, a, &mut scratch)
                    .into_iter()
                    .find(|x| x.observation == o)
                {
                    Some(x) => b = x.belief,
                    // Unreachable for a model whose O is consistent with
                    // the true state; keep the prediction's support.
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
