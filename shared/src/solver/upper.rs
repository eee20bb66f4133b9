//! The upper bound `V_U >= V*`: the smaller of the fast informed bound and
//! a sawtooth interpolation over belief points (Hauskrecht 2000; Smith and
//! Simmons 2005).
//!
//! - **Fast informed bound** (FIB): one vector per action,
//!   `α_a(s) = R(s, a) + γ Σ_o max_{a'} Σ_{s'} T(s, a, s') O(s', a, o) α_{a'}(s')`,
//!   iterated down from `max R / (1 - γ)`. The operator is monotone and every
//!   iterate stays above `V*`, so stopping early is safe.
//!   `V_FIB(b) = max_a α_a · b`.
//! - **Sawtooth**: corner values `c(s) = max_a α_a(s)` and points
//!   `(b_i, v_i)` with `v_i >= V*(b_i)`;
//!   `V_ST(b) = c · b + min_i φ_i(b) (v_i - c · b_i)`, where
//!   `φ_i(b) = min_{s: b_i(s) > 0} b(s) / b_i(s)` (the largest weight of
//!   `b_i` in `b`; the rest of `b` is bounded by the corners). `V*` is convex,
//!   so this stays above it.
//!
//! A point is added by a Bellman backup of `V_U` itself, which is again
//! above `V*`.

use super::sparse::{Scratch, Successor, dot, reward};
use crate::pomdp::Pomdp;

/// One sawtooth point.
struct Point {
    belief: Vec<(u32, f64)>,
    /// `v_i`.
    value: f64,
    /// `v_i - c · b_i` for the current corners (recomputed when a corner
    /// drops; a point at or above the corners is never the minimum).
    below_corners: f64,
}

/// The fast informed bound and the sawtooth points.
pub struct UpperBound {
    fib: Vec<Vec<f64>>,
    corners: Vec<f64>,
    points: Vec<Point>,
}

impl UpperBound {
    /// The fast informed bound after at most `sweeps` sweeps (or until one
    /// changes no entry by more than `tolerance`), no points. `stop` is
    /// asked after each sweep.
    pub fn fib(
        model: &Pomdp,
        sweeps: usize,
        tolerance: f64,
        stop: &mut dyn FnMut() -> bool,
    ) -> UpperBound {
        let (n_s, n_a, n_o, gamma) = (
            model.n_states(),
            model.n_actions(),
            model.n_observations(),
            model.gamma(),
        );
        let v0 = model.max_reward() / (1.0 - gamma);
        let mut alpha = vec![vec![v0; n_s]; n_a];
        // acc[o * n_a + a'] = Σ_{s'} T(s, a, s') O(s', a, o) α_{a'}(s').
        let mut acc = vec![0.0; n_o * n_a];
        let mut touched: Vec<usize> = Vec::new();
        for _ in 0..sweeps {
            let mut change: f64 = 0.0;
            let mut next = vec![vec![0.0; n_s]; n_a];
            for a in 0..n_a {
                for s in 0..n_s {
                    let (cols, probs) = model.transition_row(s, a);
                    for (&s2, &t) in cols.iter().zip(probs) {
                        let (obs, qs) = model.observation_row(s2 as usize, a);
                        for (&o, &q) in obs.iter().zip(qs) {
                            let row = &mut acc[o as usize * n_a..(o as usize + 1) * n_a];
                            if row.iter().all(|&x| x == 0.0) {
                                touched.push(o as usize);
                            }
                            for (a2, slot) in row.iter_mut().enumerate() {
                                *slot += t * q * alpha[a2][s2 as usize];
                            }
                        }
                    }
                    touched.sort_unstable();
                    touched.dedup();
                    let mut future = 0.0;
                    for &o in &touched {
                        let row = &mut acc[o * n_a..(o + 1) * n_a];
                        future += row.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                        row.fill(0.0);
                    }
                    touched.clear();
                    let x = model.reward(s, a) + gamma * future;
                    change = change.max((x - alpha[a][s]).abs());
                    next[a][s] = x;
                }
            }
            alpha = next;
            if change <= tolerance || stop() {
                break;
            }
        }
        let corners = (0..n_s)
            .map(|s| alpha.iter().map(|v| v[s]).fold(f64::NEG_INFINITY, f64::max))
            .collect();
        UpperBound {
            fib: alpha,
            corners,
            points: Vec::new(),
        }
    }

    /// The sawtooth points added so far.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether no point was added.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The floats the bound holds (its memory, in 8-byte units).
    pub fn floats(&self) -> usize {
        self.fib.len() * self.corners.len()
            + self.corners.len()
            + self
                .points
                .iter()
                .map(|p| 2 * p.belief.len() + 2)
                .sum::<usize>()
    }

    /// `V_U(b) = min(V_FIB(b), V_ST(b))`.
    pub fn value(&self, b: &[(u32, f64)], scratch: &mut Scratch) -> f64 {
        let fib = self
            .fib
            .iter()
            .map(|v| dot(v, b))
            .fold(f64::NEG_INFINITY, f64::max);
        let corner = dot(&self.corners, b);
        let sawtooth = scratch.with_dense(b, |dense| {
            let mut lowest = 0.0;
            for p in &self.points {
                let mut phi = f64::INFINITY;
                for &(s, q) in &p.belief {
                    phi = phi.min(dense[s as usize] / q);
                    if phi == 0.0 {
                        break;
                    }
                }
                lowest = f64::min(lowest, phi * p.below_corners);
            }
            corner + lowest
        });
        fib.min(sawtooth)
    }

    /// `Q_U(b, a) = R(b, a) + γ Σ_o P(o | b, a) V_U(τ(b, a, o))` for every
    /// action (`successors[a]` are `b`'s under `a`).
    pub fn q_values(
        &self,
        model: &Pomdp,
        b: &[(u32, f64)],
        successors: &[Vec<Successor>],
        scratch: &mut Scratch,
    ) -> Vec<f64> {
        successors
            .iter()
            .enumerate()
            .map(|(a, succ)| {
                let future: f64 = succ
                    .iter()
                    .map(|x| x.probability * self.value(&x.belief, scratch))
                    .sum();
                reward(model, b, a) + model.gamma() * future
            })
            .collect()
    }

    /// Adds the point `(b, v)` if `v` is below `V_U(b)`: the Bellman backup
    /// `v = max_a Q_U(b, a)` is. Whether it was added.
    pub fn add(&mut self, b: &[(u32, f64)], v: f64, scratch: &mut Scratch) -> bool {
        let current = self.value(b, scratch);
        let below = v - dot(&self.corners, b);
        let lowers = v < current - 1e-12 * current.abs().max(1.0);
        if !lowers || below >= 0.0 {
            return false;
        }
        if b.len() == 1 {
            // A corner: tighten it, and every point's distance to the
            // corners with it.
            let s = b[0].0 as usize;
            self.corners[s] = v;
            for p in &mut self.points {
                p.below_corners = p.value - dot(&self.corners, &p.belief);
            }
            return true;
        }
        self.points.push(Point {
            belief: b.to_vec(),
            value: v,
            below_corners: below,
        });
        true
    }
}
