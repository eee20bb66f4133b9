//! Sparse beliefs and what every backup asks of them: the reward `R(b, a)`
//! and the successors `τ(b, a, o)` with their probabilities `P(o | b, a)`
//! (equation 1, one observation at a time).
//!
//! A belief is a list of `(state, probability)` pairs in increasing state
//! order, without zeros: the beliefs the solver visits are mostly sparse
//! (RockSample's rover position, Tag's robot position are known).

use crate::pomdp::Pomdp;

/// `(s, b(s))` for the states with `b(s) > 0`, in increasing `s`.
pub type SparseBelief = Vec<(u32, f64)>;

/// One successor of a belief under an action: observation `o`, its
/// probability `P(o | b, a)` and the normalised belief `τ(b, a, o)`.
#[derive(Clone, Debug, PartialEq)]
pub struct Successor {
    /// `o`.
    pub observation: usize,
    /// `P(o | b, a)`.
    pub probability: f64,
    /// `τ(b, a, o)`.
    pub belief: SparseBelief,
}

/// Reusable work space: a dense array over the states, kept zero between
/// calls.
pub struct Scratch {
    dense: Vec<f64>,
    touched: Vec<u32>,
    triples: Vec<(u32, u32, f64)>,
}

impl Scratch {
    /// Work space for a model of `n_states` states.
    pub fn new(n_states: usize) -> Scratch {
        Scratch {
            dense: vec![0.0; n_states],
            touched: Vec::new(),
            triples: Vec::new(),
        }
    }

    /// `b` spread into the dense array, for look-ups by state; the closure
    /// sees it, then it is zero again.
    pub fn with_dense<T>(&mut self, b: &[(u32, f64)], f: impl FnOnce(&[f64]) -> T) -> T {
        for &(s, p) in b {
            self.dense[s as usize] = p;
        }
        let out = f(&self.dense);
        for &(s, _) in b {
            self.dense[s as usize] = 0.0;
        }
        out
    }
}

/// `b` as a sparse belief (entries of 0 dropped).
pub fn from_dense(b: &[f64]) -> SparseBelief {
    b.iter()
        .enumerate()
        .filter(|(_, p)| **p > 0.0)
        .map(|(s, &p)| (s as u32, p))
        .collect()
}

/// `R(b, a) = Σ_s b(s) R(s, a)`.
pub fn reward(model: &Pomdp, b: &[(u32, f64)], a: usize) -> f64 {
    b.iter()
        .map(|&(s, p)| p * model.reward(s as usize, a))
        .sum()
}

/// `v · b` for a dense `v`.
pub fn dot(v: &[f64], b: &[(u32, f64)]) -> f64 {
    b.iter().map(|&(s, p)| p * v[s as usize]).sum()
}

/// `b^a(s') = Σ_s T(s, a, s') b(s)`, accumulated in `scratch`'s dense
/// array, the states it reaches in `scratch.touched`, sorted.
fn predict(model: &Pomdp, b: &[(u32, f64)], a: usize, scratch: &mut Scratch) {
    for &(s, p) in b {
        let (cols, probs) = model.transition_row(s as usize, a);
        for (&s2, &t) in cols.iter().zip(probs) {
            let slot = &mut scratch.dense[s2 as usize];
            if *slot == 0.0 {
                scratch.touched.push(s2);
            }
            *slot += t * p;
        }
    }
    scratch.touched.sort_unstable();
}

/// The successors of `b` under `a` with `P(o | b, a) > 0`, in increasing
/// `o`: `τ(b, a, o)(s') ∝ O(s', a, o) Σ_s T(s, a, s') b(s)` (equation 1).
pub fn successors(
    model: &Pomdp,
    b: &[(u32, f64)],
    a: usize,
    scratch: &mut Scratch,
) -> Vec<Successor> {
    predict(model, b, a, scratch);
    scratch.triples.clear();
    for &s2 in &scratch.touched {
        let predicted = std::mem::take(&mut scratch.dense[s2 as usize]);
        if predicted <= 0.0 {
            continue;
        }
        let (obs, probs) = model.observation_row(s2 as usize, a);
        for (&o, &q) in obs.iter().zip(probs) {
            if q > 0.0 {
                scratch.triples.push((o, s2, predicted * q));
            }
        }
    }
    scratch.touched.clear();
    // By observation, then state: each successor's entries in state order.
    scratch.triples.sort_unstable_by_key(|&(o, s2, _)| (o, s2));
    let mut out: Vec<Successor> = Vec::new();
    for &(o, s2, w) in &scratch.triples {
        match out.last_mut() {
            Some(last) if last.observation == o as usize => {
                last.probability += w;
                last.belief.push((s2, w));
            }
            _ => out.push(Successor {
                observation: o as usize,
                probability: w,
                belief: vec![(s2, w)],
            }),
        }
    }
    for succ in &mut out {
        let total = succ.probability;
        for entry in &mut succ.belief {
            entry.1 /= total;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::belief::Belief;
    use crate::models::{LISTEN, OPEN_LEFT, tiger};

    // The successors agree with Belief::update (equation 1) and their
    // probabilities with P(o | b, a) computed from the definitions.
    #[test]
    fn successors_are_equation_1() {
        let m = tiger();
        let mut scratch = Scratch::new(2);
        for b in [vec![0.5, 0.5], vec![0.9, 0.1], vec![1.0, 0.0]] {
            let sparse = from_dense(&b);
            for a in [LISTEN, OPEN_LEFT] {
                let succ = successors(&m, &sparse, a, &mut scratch);
                for o in 0..2 {
                    let p: f64 = (0..2)
                        .map(|s2| {
                            m.observation(s2, a, o)
                                * (0..2).map(|s| m.transition(s, a, s2) * b[s]).sum::<f64>()
                        })
                        .sum();
                    let got = succ.iter().find(|x| x.observation == o);
                    if p == 0.0 {
                        assert!(got.is_none());
                        continue;
                    }
                    let got = got.expect("a successor for every possible observation");
                    assert!((got.probability - p).abs() < 1e-15);
                    let mut want = Belief::from_probabilities(b.clone()).unwrap();
                    want.update(&m, a, o).unwrap();
                    let dense: Vec<f64> = scratch.with_dense(&got.belief, |d| d.to_vec());
                    for (got, want) in dense.iter().zip(want.as_slice()) {
                        assert!((got - want).abs() < 1e-15);
                    }
                }
            }
        }
        assert!(scratch.dense.iter().all(|&x| x == 0.0));
    }
}
