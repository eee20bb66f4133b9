//! The lower bound: a set `Γ` of alpha vectors, `V_L(b) = max_{α ∈ Γ} α · b`
//! (equation 3).
//!
//! It starts from the blind policies ("always do `a`", one vector per
//! action, their values iterated up from `min R / (1 - γ)`) and grows by one
//! point-based backup per visited belief (PBVI's Steps 3 to 5 at one point).
//! Every vector is the value of a conditional plan, so `V_L <= V*`; and each
//! is made from vectors already in `Γ`, so `V_L` is uniformly improvable
//! (`V_L <= H V_L`) and the policy greedy in `Γ` earns at least `V_L(b_0)`
//! in expectation (Smith and Simmons 2005, section 3.2).

use super::sparse::{Successor, dot};
use crate::pbvi::AlphaVector;
use crate::pomdp::Pomdp;

/// `Γ`.
pub struct LowerBound {
    /// The alpha vectors, in the order they were made.
    pub alphas: Vec<AlphaVector>,
}

impl LowerBound {
    /// The blind policies' values, each after at most `sweeps` sweeps of
    /// `α_a ← R(·, a) + γ T_a α_a` from `min R / (1 - γ)` (or until a sweep
    /// changes no entry by more than `tolerance`); every sweep is a valid
    /// lower bound, so stopping early is safe. `stop` is asked after each
    /// sweep.
    pub fn blind(
        model: &Pomdp,
        sweeps: usize,
        tolerance: f64,
        stop: &mut dyn FnMut() -> bool,
    ) -> LowerBound {
        let (n_s, gamma) = (model.n_states(), model.gamma());
        let v0 = model.min_reward() / (1.0 - gamma);
        let mut alphas = Vec::with_capacity(model.n_actions());
        for a in 0..model.n_actions() {
            let mut v = vec![v0; n_s];
            for _ in 0..sweeps {
                let next = step(model, a, &v);
                let change = next
                    .iter()
                    .zip(&v)
                    .map(|(x, y)| (x - y).abs())
                    .fold(0.0, f64::max);
                v = next;
                if change <= tolerance || stop() {
                    break;
                }
            }
            alphas.push(AlphaVector {
                action: a,
                values: v,
            });
        }
        LowerBound { alphas }
    }

    /// Adds `alpha` unless a vector of `Γ` is at least as large in every
    /// state, and removes the vectors it is at least as large as: `V_L`
    /// is that of `Γ ∪ {alpha}` exactly, with fewer vectors. Whether it was
    /// added.
    pub fn add(&mut self, alpha: AlphaVector) -> bool {
        let dominates = |x: &[f64], y: &[f64]| x.iter().zip(y).all(|(a, b)| a >= b);
        if self
            .alphas
            .iter()
            .any(|old| dominates(&old.values, &alpha.values))
        {
            return false;
        }
        self.alphas
            .retain(|old| !dominates(&alpha.values, &old.values));
        self.alphas.push(alpha);
        true
    }

    /// `V_L(b)` and the index of the vector that attains it (lowest on ties).
    pub fn best(&self, b: &[(u32, f64)]) -> (usize, f64) {
        let mut best = (0, f64::NEG_INFINITY);
        for (i, alpha) in self.alphas.iter().enumerate() {
            let v = dot(&alpha.values, b);
            if v > best.1 {
                best = (i, v);
            }
        }
        best
    }

    /// `V_L(b)`.
    pub fn value(&self, b: &[(u32, f64)]) -> f64 {
        self.best(b).1
    }

    /// The point-based backup at `b` (PBVI Steps 3 to 5): for each action,
    /// the best vector of `Γ` at each successor, then
    /// `α_a(s) = R(s, a) + γ Σ_{s'} T(s, a, s') Σ_o O(s', a, o) α_{a,o}(s')`;
    /// the `α_a` best at `b`. `successors[a]` are `b`'s under `a`.
    pub fn backup(
        &self,
        model: &Pomdp,
        b: &[(u32, f64)],
        successors: &[Vec<Successor>],
    ) -> AlphaVector {
        let (n_s, n_o) = (model.n_states(), model.n_observations());
        let fallback = self.best(b).0;
        let mut best: Option<(f64, AlphaVector)> = None;
        let mut chosen = vec![fallback; n_o];
        let mut h = vec![0.0; n_s];
        for (a, succ) in successors.iter().enumerate() {
            chosen.fill(fallback);
            for x in succ {
                chosen[x.observation] = self.best(&x.belief).0;
            }
            // h(s') = Σ_o O(s', a, o) α_{a,o}(s').
            for (s2, slot) in h.iter_mut().enumerate() {
                let (obs, probs) = model.observation_row(s2, a);
                *slot = obs
                    .iter()
                    .zip(probs)
                    .map(|(&o, &q)| q * self.alphas[chosen[o as usize]].values[s2])
                    .sum();
            }
            let values = step(model, a, &h);
            let v = dot(&values, b);
            if best.as_ref().is_none_or(|(bv, _)| v > *bv) {
                best = Some((v, AlphaVector { action: a, values }));
            }
        }
        match best {
            Some((_, alpha)) => alpha,
            None => self.alphas[fallback].clone(),
        }
    }
}

/// `R(·, a) + γ T_a v`: action `a` now, then `v` (the backup's last step).
fn step(model: &Pomdp, a: usize, v: &[f64]) -> Vec<f64> {
    (0..model.n_states())
        .map(|s| {
            let (cols, probs) = model.transition_row(s, a);
            let future: f64 = cols
                .iter()
                .zip(probs)
                .map(|(&s2, &t)| t * v[s2 as usize])
                .sum();
            model.reward(s, a) + model.gamma() * future
        })
        .collect()
}
