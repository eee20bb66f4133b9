//! An anytime point-based solver with honest bounds, for any finite POMDP.
//!
//! [`solve`] keeps a lower bound `V_L` (alpha vectors, [`lower`]) and an
//! upper bound `V_U` (fast informed bound and sawtooth points, [`upper`])
//! on the optimal value `V*`, and narrows them at the beliefs that matter
//! for the start belief `b_0`, chosen as HSVI does (Smith and Simmons,
//! "Heuristic search value iteration for POMDPs", UAI 2004; "Point-based
//! POMDP algorithms: improved analysis and implementation", UAI 2005):
//!
//! 1. A *trial* walks down from `b_0`: at belief `b`, depth `t`, it stops
//!    when `V_U(b) - V_L(b) <= ε γ^{-t}` or at [`SolverConfig::max_depth`],
//!    where ε is half the current gap at `b_0` but at least the precision
//!    (SARSOP's adaptive target: early trials stay shallow; HSVI uses the
//!    precision throughout); otherwise it takes the action best for
//!    the upper bound, `argmax_a Q_U(b, a)`, and the observation with the
//!    largest weighted excess gap,
//!    `argmax_o P(o | b, a) (V_U(τ) - V_L(τ) - ε γ^{-(t+1)})`.
//! 2. On the way back up, every belief of the walk gets a point-based backup
//!    of both bounds (PBVI's backup for `V_L`, kept unless a vector of `Γ`
//!    dominates it pointwise, and removing those it dominates; a Bellman
//!    backup for `V_U`).
//!
//! Both bounds are valid after every trial, so the solver can stop at any
//! time ([`Stop`]): the gap `V_U(b_0) - V_L(b_0)` it reports is a proven
//! bound on how far the policy's value guarantee is from the optimum. The
//! policy is greedy in the alpha vectors; it earns at least `V_L(b_0)` in
//! expectation ([`simulate`] checks that by sampling).
//!
//! Everything is deterministic: the same model and settings give the same
//! trials, vectors and points (a timeout only decides how many). The
//! solver reads no clock: the caller's `halt` says when time is up.

use crate::pbvi::{AlphaVector, Policy, PolicyError, policy_from_alpha_vectors};
use crate::pomdp::Pomdp;

pub mod lower;
pub mod simulate;
pub mod sparse;
pub mod upper;

use lower::LowerBound;
use sparse::{Scratch, SparseBelief, Successor, from_dense, successors};
use upper::UpperBound;

/// The solver's settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolverConfig {
    /// Stop when `V_U(b_0) - V_L(b_0) <= precision` (> 0).
    pub precision: f64,
    /// The deepest a trial walks (the discount makes deeper beliefs matter
    /// less than `γ^depth`).
    pub max_depth: usize,
    /// Sweeps of the initial bounds (blind policies, fast informed bound).
    pub init_sweeps: usize,
    /// The most floats (8 bytes each) the two bounds may hold; the solver
    /// stops when the next trial could exceed it.
    pub max_floats: usize,
}

impl Default for SolverConfig {
    /// Precision 1e-3 (SARSOP's default target gap), depth 200,
    /// 10 000 initial sweeps (each stopping at a change below 1e-9), 2^27
    /// floats (1 GiB).
    fn default() -> Self {
        SolverConfig {
            precision: 1e-3,
            max_depth: 200,
            init_sweeps: 10_000,
            max_floats: 1 << 27,
        }
    }
}

/// Why the solver stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stop {
    /// The gap at `b_0` reached the precision.
    Precision,
    /// The timeout passed (the caller's clock).
    Timeout,
    /// The caller asked (Ctrl-C).
    Interrupted,
    /// The bounds reached `max_floats`.
    Memory,
    /// A trial changed neither bound: more trials would not either (the
    /// remaining gap lies beyond `max_depth`).
    Stalled,
    /// The caller's cap on trials (a stop that does not depend on the
    /// clock, for plans that must be the same on every machine).
    Trials,
}

impl Stop {
    /// In words, for the progress line.
    pub fn describe(self) -> &'static str {
        match self {
            Stop::Precision => "the gap reached the precision",
            Stop::Timeout => "the timeout passed",
            Stop::Interrupted => "interrupted",
            Stop::Memory => "the bounds reached their memory cap",
            Stop::Stalled => {
                "trials stopped improving the bounds (the gap lies deeper than --max-depth)"
            }
            Stop::Trials => "the trial cap was reached",
        }
    }
}

/// The state of the solve after a trial.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Progress {
    /// Trials so far (0: the initial bounds).
    pub trial: usize,
    /// `V_L(b_0)`.
    pub lower: f64,
    /// `V_U(b_0)`.
    pub upper: f64,
    /// `|Γ|`.
    pub alpha_vectors: usize,
    /// Sawtooth points of the upper bound.
    pub beliefs: usize,
}

impl Progress {
    /// `V_U(b_0) - V_L(b_0)`.
    pub fn gap(&self) -> f64 {
        self.upper - self.lower
    }
}

/// What [`solve`] found.
#[derive(Clone, Debug)]
pub struct Solved {
    /// The greedy policy of the alpha vectors.
    pub policy: Policy,
    /// The last progress (bounds, counts, time).
    pub progress: Progress,
    /// Why it stopped.
    pub stop: Stop,
}

/// Why a solve was refused.
#[derive(Debug, thiserror::Error)]
pub enum SolverError {
    /// The precision is not a number > 0.
    #[error("--precision {0}: give a number > 0")]
    Precision(f64),
    /// The alpha vectors did not make a policy of the model (a bug).
    #[error("the policy does not fit the model: {0}")]
    Policy(#[from] PolicyError),
}

/// Runs trials from `model`'s initial belief until a [`Stop`]. `observe`
/// sees the initial bounds and every trial's result. `halt` is the caller's
/// clock and Ctrl-C (the maths reads neither): asked between the initial
/// sweeps, at every step of a trial and after each trial, it ends the solve
/// when it returns a reason ([`Stop::Timeout`] or [`Stop::Interrupted`]).
pub fn solve(
    model: &Pomdp,
    config: &SolverConfig,
    observe: &mut dyn FnMut(&Progress),
    halt: &dyn Fn() -> Option<Stop>,
) -> Result<Solved, SolverError> {
    if !(config.precision.is_finite() && config.precision > 0.0) {
        return Err(SolverError::Precision(config.precision));
    }
    let past = || halt().is_some();
    let mut init_stop = past;
    let lower = LowerBound::blind(model, config.init_sweeps, 1e-9, &mut init_stop);
    let upper = UpperBound::fib(model, config.init_sweeps, 1e-9, &mut init_stop);
    let mut search = Search {
        model,
        config,
        lower,
        upper,
        scratch: Scratch::new(model.n_states()),
        b0: from_dense(model.initial_belief()),
    };
    let mut trial = 0;
    let mut progress = search.progress(trial);
    observe(&progress);
    let stop = loop {
        if let Some(reason) = halt() {
            break reason;
        }
        if progress.gap() <= config.precision {
            break Stop::Precision;
        }
        if search.floats() + search.trial_floats() > config.max_floats {
            break Stop::Memory;
        }
        trial += 1;
        let improved = search.trial(&past);
        progress = search.progress(trial);
        observe(&progress);
        // A trial cut short by `halt` may change nothing: not a stall.
        if let Some(reason) = halt() {
            break reason;
        }
        if !improved {
            break Stop::Stalled;
        }
    };
    let policy = policy_from_alpha_vectors(model, search.lower.alphas)?;
    Ok(Solved {
        policy,
        progress,
        stop,
    })
}

/// The bounds and what a trial needs.
struct Search<'a> {
    model: &'a Pomdp,
    config: &'a SolverConfig,
    lower: LowerBound,
    upper: UpperBound,
    scratch: Scratch,
    b0: SparseBelief,
}

impl Search<'_> {
    fn progress(&mut self, trial: usize) -> Progress {
        Progress {
            trial,
            lower: self.lower.value(&self.b0),
            upper: self.upper.value(&self.b0, &mut self.scratch),
            alpha_vectors: self.lower.alphas.len(),
            beliefs: self.upper.len(),
        }
    }

    /// Floats held by both bounds.
    fn floats(&self) -> usize {
        self.lower.alphas.len() * self.model.n_states() + self.upper.floats()
    }

    /// The most floats one trial can add: a vector and a point per depth.
    fn trial_floats(&self) -> usize {
        self.config.max_depth * 3 * self.model.n_states()
    }

    /// `b`'s successors under every action.
    fn all_successors(&mut self, b: &[(u32, f64)]) -> Vec<Vec<Successor>> {
        (0..self.model.n_actions())
            .map(|a| successors(self.model, b, a, &mut self.scratch))
            .collect()
    }

    /// `V_U(b) - V_L(b)`.
    fn gap(&mut self, b: &[(u32, f64)]) -> f64 {
        self.upper.value(b, &mut self.scratch) - self.lower.value(b)
    }

    /// One trial (the module's steps 1 and 2), its walk cut short once
    /// `past()`; whether a bound changed.
    fn trial(&mut self, past: &dyn Fn() -> bool) -> bool {
        let gamma = self.model.gamma();
        let mut path: Vec<SparseBelief> = Vec::new();
        let mut b = self.b0.clone();
        // SARSOP's adaptive target: half of the current gap at b_0 (but
        // never below the precision), so that early trials stay shallow.
        let mut width = f64::max(self.config.precision, 0.5 * self.gap(&self.b0.clone()));
        while path.len() < self.config.max_depth && self.gap(&b) > width {
            let succ = self.all_successors(&b);
            let q = self
                .upper
                .q_values(self.model, &b, &succ, &mut self.scratch);
            let a = crate::pbvi::argmax(&q);
            width /= gamma;
            let mut next: Option<(f64, SparseBelief)> = None;
            for x in &succ[a] {
                let excess = x.probability * (self.gap(&x.belief) - width);
                if next.as_ref().is_none_or(|(e, _)| excess > *e) {
                    next = Some((excess, x.belief.clone()));
                }
            }
            path.push(std::mem::take(&mut b));
            match next {
                Some((_, belief)) => b = belief,
                None => break,
            }
            if past() {
                break;
            }
        }
        let mut improved = false;
        for b in path.iter().rev() {
            improved |= self.update(b);
        }
        improved
    }

    /// Both backups at `b`; whether either bound rose or fell there.
    fn update(&mut self, b: &[(u32, f64)]) -> bool {
        let succ = self.all_successors(b);
        let alpha: AlphaVector = self.lower.backup(self.model, b, &succ);
        let before = self.lower.value(b);
        let mut improved = false;
        if sparse::dot(&alpha.values, b) > before + 1e-12 * before.abs().max(1.0) {
            improved |= self.lower.add(alpha);
        }
        let q = self.upper.q_values(self.model, b, &succ, &mut self.scratch);
        let v = q.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        improved |= self.upper.add(b, v, &mut self.scratch);
        improved
    }
}

#[cfg(test)]
mod tests;
