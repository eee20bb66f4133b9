//! What an episode needs to know of a problem, whatever produced it: the
//! boundary between a model (the grid of the paper, a `.pomdp` file) and
//! the code that runs episodes ([`crate::episode`], the processes).
//!
//! A [`Task`] is a POMDP, how an episode starts and ends, what a step earns,
//! and the information sources a run starts with (Assumption 1: each a
//! likelihood `P(ω | s)` with a cost, possibly changing with the step, as a
//! patrolling UAV's does). Two producers implement it:
//!
//! - [`crate::grid::GridWorld`], the paper's navigation problem: a fixed
//!   start cell, the goal ends an episode and its reward is counted once more
//!   at the end, the scenario's UAVs on their patrols;
//! - [`FileTask`], a `.pomdp` model with a sources
//!   file ([`crate::sources_file`]): the start state drawn from the model's start
//!   distribution, episodes of a fixed horizon, `R(s, a)` per step.
//!
//! The sources here are the run's *declared* ones. A grid run also admits
//! UAVs that attach while it runs, described by their sensor and patrol on
//! the map; those are the grid's own business (`shared::grid`), not a task's.

mod file;

pub use file::FileTask;

use crate::pomdp::Pomdp;
use crate::rng::{Stream, stream_rng, uniform01};
use crate::source::Source;

/// A problem as the episode code sees it. States, actions and observations
/// are the POMDP's indices.
pub trait Task: std::fmt::Debug + Send + Sync {
    /// The robot's model (its initial belief is `b_0`).
    fn pomdp(&self) -> &Pomdp;

    /// The most steps of an episode.
    fn horizon(&self) -> usize;

    /// The true state `s_0` of episode `episode` of the run with `seed`.
    fn start_state(&self, seed: u64, episode: u64) -> usize;

    /// `R(s, a)`, earned by the step that takes `a` in `s`.
    fn reward(&self, s: usize, a: usize) -> f64;

    /// Whether arriving in `s` ends the episode (after completing the step).
    fn is_terminal(&self, s: usize) -> bool;

    /// Whether the task has a goal, a state that ends an episode (the grid's
    /// goal cell, a model file's `E:` states): the outputs say "goal" only
    /// then.
    fn has_goal(&self) -> bool;

    /// What the state an episode ends in adds, discounted by `γ^{t_end}`
    /// (the grid: `R(s)` once more; a file model: 0).
    fn final_reward(&self, s: usize) -> f64;

    /// The name of action `a` (for traces and logs).
    fn action_name(&self, a: usize) -> String;

    /// The number of declared sources. The `source_*` accessors take an
    /// index in `0..source_count()` and panic on any other, like slice
    /// indexing.
    fn source_count(&self) -> usize;

    /// The id of source `k` (a UAV's id).
    fn source_id(&self, k: usize) -> u32;

    /// The cost of one reading of source `k`.
    fn source_cost(&self, k: usize) -> f64;

    /// The likelihood of source `k` at step `t`.
    fn source_at(&self, k: usize, t: usize) -> &Source;
}

/// Draws an index by inverse CDF on a uniform `u ∈ [0, 1)` over `(cols,
/// probs)` in order; `None` on an empty row. The last entry takes what
/// rounding leaves above the sum (rows hold only their nonzero entries).
pub fn inverse_cdf(cols: &[u32], probs: &[f64], u: f64) -> Option<usize> {
    let mut acc = 0.0;
    for (&c, &p) in cols.iter().zip(probs) {
        acc += p;
        if u < acc {
            return Some(c as usize);
        }
    }
    cols.last().map(|&c| c as usize)
}

/// `s' ~ T(s, a, ·)` by inverse CDF on `u` (`s` itself on an empty row).
pub fn sample_transition(pomdp: &Pomdp, s: usize, a: usize, u: f64) -> usize {
    let (cols, probs) = pomdp.transition_row(s, a);
    inverse_cdf(cols, probs, u).unwrap_or(s)
}

/// The robot's own reading `o ~ O(s', a, ·)` by inverse CDF on `u`.
pub fn sample_observation(pomdp: &Pomdp, s_next: usize, a: usize, u: f64) -> usize {
    let (cols, probs) = pomdp.observation_row(s_next, a);
    inverse_cdf(cols, probs, u).unwrap_or(0)
}

/// `s_0 ~ b_0` (the model's start distribution), drawn from the stream of
/// `(seed, episode)`.
pub fn sample_start(pomdp: &Pomdp, seed: u64, episode: u64) -> usize {
    let u = uniform01(&mut stream_rng(seed, Stream::StartState, 0, episode, 0));
    let b0 = pomdp.initial_belief();
    crate::rng::inverse_cdf_by(b0.len(), u, |s| b0[s])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverse_cdf_follows_the_cumulative_sums() {
        let cols = [2, 5, 7];
        let probs = [0.25, 0.5, 0.25];
        assert_eq!(inverse_cdf(&cols, &probs, 0.0), Some(2));
        assert_eq!(inverse_cdf(&cols, &probs, 0.2499), Some(2));
        assert_eq!(inverse_cdf(&cols, &probs, 0.25), Some(5));
        assert_eq!(inverse_cdf(&cols, &probs, 0.7499), Some(5));
        assert_eq!(inverse_cdf(&cols, &probs, 0.75), Some(7));
        // Rounding below 1: the last nonzero entry.
        assert_eq!(inverse_cdf(&[1, 3], &[0.5, 0.499_999], 0.9999999), Some(3));
        assert_eq!(inverse_cdf(&[], &[], 0.5), None);
    }

    #[test]
    fn start_states_follow_the_start_distribution() {
        // Tiger's uniform start: about half of many episodes start left,
        // and one (seed, episode) always gives the same state.
        let tiger = crate::models::tiger();
        let n = 4000;
        let left = (0..n).filter(|&e| sample_start(&tiger, 1, e) == 0).count();
        let share = left as f64 / n as f64;
        assert!((share - 0.5).abs() < 0.03, "{share}");
        assert_eq!(sample_start(&tiger, 9, 3), sample_start(&tiger, 9, 3));
    }
}
