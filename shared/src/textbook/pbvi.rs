//! Point-based value iteration, Steps 1 to 5 of Section II-A taken literally.
//!
//! Every iteration builds `Γ^{a,*}`, the full sets `Γ^{a,ω}` for every alpha
//! vector of the previous iteration, then `Γ^{b,a}` and `α^b` for every belief
//! point: no lumping, no caching across iterations, no pruning. The only
//! liberty taken is to skip the zero entries of `T(s, a, ·)` and of `b` in
//! the sums, which adds exact zeros and so changes no bit of the result.
//!
//! Its initialisation, stopping rule, tie rule and evaluation are its own,
//! written from the definitions below (nothing of [`crate::pbvi`] but its
//! data types is used); [`crate::pbvi::solve`] is documented to follow the
//! same definitions, and the tests check it against this.
//!
//! - `Γ_0 = { (R_min / (1 − γ)) 1 }`, `R_min = min_{s,a} R(s, a)`: a lower
//!   bound on every value (Pineau et al. 2003, Section 3; `scenario.md`,
//!   "PBVI as the authors ran it").
//! - Stop after the first backup whose values `V_t(b) = α^b · b` at the
//!   points change by `‖V_t − V_{t−1}‖₁ / ‖V_{t−1}‖₁ < ε` (the plain L1 change
//!   when `‖V_{t−1}‖₁ = 0`), or after `max_iterations` backups.
//! - Ties: scores within [`TIE`]` · max(1, |max|)` of the maximum are
//!   maximisers, and the lowest index among them wins (numpy's `argmax`, made
//!   robust to rounding: the paper's problem has many ties that are exact in
//!   real arithmetic but not in floating point).
//!
//! ## Reference
//!
//! J. Pineau, G. Gordon, S. Thrun, "Point-based value iteration: an anytime
//! algorithm for POMDPs", *IJCAI* 2003, 1025–1032.

use crate::pbvi::{AlphaVector, BeliefSet, PbviConfig, PbviError};
use crate::pomdp::Pomdp;

/// Relative tolerance of the tie rule (see the module documentation).
pub const TIE: f64 = 1e-10;

/// What [`solve`] computed.
#[derive(Clone, Debug, PartialEq)]
pub struct TextbookSolution {
    /// `Γ`: one alpha vector per belief point, in the set's order.
    pub alpha_vectors: Vec<AlphaVector>,
    /// Number of backups performed.
    pub iterations: usize,
    /// Whether the stopping rule fired.
    pub converged: bool,
    /// The last relative L1 change of the points' values.
    pub relative_change: f64,
    /// `V(b) = α^b · b` at each belief point.
    pub values: Vec<f64>,
}

impl TextbookSolution {
    /// `V(b) = max_{α ∈ Γ} α · b` (equation 3), summed over every state.
    pub fn value(&self, b: &[f64]) -> f64 {
        self.alpha_vectors
            .iter()
            .map(|alpha| dot_dense(&alpha.values, b))
            .fold(f64::NEG_INFINITY, f64::max)
    }

    /// The action of the maximising alpha vector (lowest index on ties).
    pub fn action(&self, b: &[f64]) -> usize {
        let k = argmax(
            self.alpha_vectors
                .iter()
                .map(|alpha| dot_dense(&alpha.values, b)),
        );
        self.alpha_vectors.get(k).map_or(0, |alpha| alpha.action)
    }
}

fn dot_dense(alpha: &[f64], b: &[f64]) -> f64 {
    alpha.iter().zip(b).map(|(x, p)| x * p).sum()
}

/// Lowest index among the maximisers, scores within [`TIE`] of the maximum
/// counting as maximisers.
fn argmax(xs: impl IntoIterator<Item = f64>) -> usize {
    let xs: Vec<f64> = xs.into_iter().collect();
    let max = xs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let threshold = max - TIE * max.abs().max(1.0);
    xs.iter().position(|&x| x >= threshold).unwrap_or(0)
}

/// `R_min / (1 − γ)`, with `R_min` the least reward over every `(s, a)`.
fn initial_value(model: &Pomdp) -> f64 {
    let mut r_min = f64::INFINITY;
    for s in 0..model.n_states() {
        for a in 0..model.n_actions() {
            r_min = r_min.min(model.reward(s, a));
        }
    }
    r_min / (1.0 - model.gamma())
}

/// `‖new − old‖₁ / ‖old‖₁`, or `‖new − old‖₁` when `‖old‖₁ = 0`.
fn relative_change_l1(old: &[f64], new: &[f64]) -> f64 {
    let mut change = 0.0;
    let mut norm = 0.0;
    for (o, n) in old.iter().zip(new) {
        change += (n - o).abs();
        norm += o.abs();
    }
    if norm == 0.0 { change } else { change / norm }
}

/// `α · b` over the non-zero entries of `b`, given as `(s, b(s))` in state
/// order (the zero terms would add exact zeros).
fn dot(alpha: &[f64], b: &[(usize, f64)]) -> f64 {
    b.iter().map(|&(s, p)| alpha[s] * p).sum()
}

fn support(b: &[f64]) -> Vec<(usize, f64)> {
    b.iter()
        .enumerate()
        .filter(|&(_, &p)| p != 0.0)
        .map(|(s, &p)| (s, p))
        .collect()
}

/// Runs textbook PBVI (see the module documentation).
pub fn solve(
    model: &Pomdp,
    beliefs: &BeliefSet,
    config: &PbviConfig,
) -> Result<TextbookSolution, PbviError> {
    config.validate()?;
    beliefs.validate_for(model)?;
    let (n_s, n_a) = (model.n_states(), model.n_actions());
    // O(s', a, ω) as dense tables, indexed [a][s'][ω].
    let observation: Vec<Vec<Vec<f64>>> = (0..n_a)
        .map(|a| {
            (0..n_s)
                .map(|s_next| model.observation_matrix(a).dense_row(s_next))
                .collect()
        })
        .collect();
    let v0 = initial_value(model);
    let mut gamma_prev: Vec<Vec<f64>> = vec![vec![v0; n_s]];
    let mut alpha_vectors = Vec::new();
    let supports: Vec<Vec<(usize, f64)>> = beliefs.points().iter().map(|b| support(b)).collect();
    let mut values_old: Vec<f64> = supports.iter().map(|b| dot(&gamma_prev[0], b)).collect();
    let mut values = values_old.clone();
    let (mut iterations, mut converged, mut relative_change) = (0, false, f64::INFINITY);
    while iterations < config.max_iterations {
        iterations += 1;
        // Step 1: α^{a,*}(s) = R(s, a).
        let alpha_star: Vec<Vec<f64>> = (0..n_a)
            .map(|a| (0..n_s).map(|s| model.reward(s, a)).collect())
            .collect();
        let gamma_ao = projections(model, &observation, &gamma_prev);
        alpha_vectors.clear();
        for (i, b) in supports.iter().enumerate() {
            let alpha = backup_at(b, &alpha_star, &gamma_ao);
            values[i] = dot(&alpha.values, b);
            alpha_vectors.push(alpha);
        }
        // Step 5: Γ_t = ∪_b α^b.
        gamma_prev = alpha_vectors
            .iter()
            .map(|alpha| alpha.values.clone())
            .collect();
        relative_change = relative_change_l1(&values_old, &values);
        values_old.clone_from(&values);
        if relative_change < config.epsilon {
            converged = true;
            break;
        }
    }
    Ok(TextbookSolution {
        alpha_vectors,
        iterations,
        converged,
        relative_change,
        values,
    })
}

/// Step 2: `α^{a,ω}(s) = γ Σ_{s'} O(s', a, ω) T(s, a, s') α(s')` for every
/// `α ∈ Γ_{t-1}`; indexed `[a][ω][k][s]`.
fn projections(
    model: &Pomdp,
    observation: &[Vec<Vec<f64>>],
    gamma_prev: &[Vec<f64>],
) -> Vec<Vec<Vec<Vec<f64>>>> {
    let (n_s, n_a, n_o) = (model.n_states(), model.n_actions(), model.n_observations());
    let gamma = model.gamma();
    (0..n_a)
        .map(|a| {
            (0..n_o)
                .map(|o| {
                    gamma_prev
                        .iter()
                        .map(|alpha| {
                            (0..n_s)
                                .map(|s| {
                                    let (cols, probs) = model.transition_row(s, a);
                                    let sum: f64 = cols
                                        .iter()
                                        .zip(probs)
                                        .map(|(&s_next, &t)| {
                                            let s_next = s_next as usize;
                                            observation[a][s_next][o] * t * alpha[s_next]
                                        })
                                        .sum();
                                    gamma * sum
                                })
                                .collect()
                        })
                        .collect()
                })
                .collect()
        })
        .collect()
}

/// Steps 3 and 4 at belief `b`: `α^{b,a} = α^{a,*} + Σ_ω argmax_{α ∈
/// Γ^{a,ω}} α · b`, then `α^b = argmax_a α^{b,a} · b`.
fn backup_at(
    b: &[(usize, f64)],
    alpha_star: &[Vec<f64>],
    gamma_ao: &[Vec<Vec<Vec<f64>>>],
) -> AlphaVector {
    let alpha_ba: Vec<Vec<f64>> = alpha_star
        .iter()
        .zip(gamma_ao)
        .map(|(star, sets)| {
            let mut v = star.clone();
            for set in sets {
                let k = argmax(set.iter().map(|alpha| dot(alpha, b)));
                for (x, y) in v.iter_mut().zip(&set[k]) {
                    *x += y;
                }
            }
            v
        })
        .collect();
    let a = argmax(alpha_ba.iter().map(|alpha| dot(alpha, b)));
    AlphaVector {
        action: a,
        values: alpha_ba[a].clone(),
    }
}
