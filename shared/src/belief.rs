//! Beliefs: probability distributions over the states, and their updates.
//!
//! - [`Belief::update`] is equation (1): after action `a` and the robot's own
//!   reading `ω`, `b'(s') ∝ O(s', a, ω) Σ_s T(s, a, s') b(s)`.
//! - [`Belief::fold_likelihood`] is equation (4), one factor at a time: after the
//!   chosen sources' readings, `b''(s'') ∝ Π_i O_i(s'', a, ω^i) b'(s'')`.
//!
//! **Impossible readings.** A reading whose probability under the current
//! belief is exactly zero has no posterior. The update then returns
//! [`BeliefError::ImpossibleReading`] and leaves the belief **unchanged** (the
//! reading is ignored); it never produces NaN. Each factor of equation (4) is
//! normalised as it is folded in, so a long product cannot underflow.

use crate::distribution::validate_distribution;
use crate::pomdp::Pomdp;

/// Why a belief update or construction failed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum BeliefError {
    /// The reading has probability zero under the belief: the belief is left
    /// as it was.
    #[error(
        "the reading has probability 0 under the current belief; the belief was left unchanged"
    )]
    ImpossibleReading,
    /// A likelihood vector of the wrong length, or with a negative or
    /// non-finite entry.
    #[error("bad likelihood vector: {0}")]
    BadLikelihood(String),
    /// A vector that is not a distribution over the states.
    #[error("not a belief: {0}")]
    NotADistribution(String),
}

/// A belief `b`: a probability distribution over the states `S`.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Belief {
    p: Vec<f64>,
}

impl Belief {
    /// The uniform belief over `n` states.
    pub fn uniform(n: usize) -> Self {
        Belief {
            p: vec![1.0 / n as f64; n],
        }
    }

    /// The belief certain of state `s` (of `n`).
    pub fn one_hot(n: usize, s: usize) -> Self {
        let mut p = vec![0.0; n];
        p[s] = 1.0;
        Belief { p }
    }

    /// A belief from explicit probabilities, checked to be a distribution.
    pub fn from_probabilities(p: Vec<f64>) -> Result<Self, BeliefError> {
        validate_distribution(&p, p.len()).map_err(BeliefError::NotADistribution)?;
        Ok(Belief { p })
    }

    /// The model's initial belief `b_0`.
    pub fn initial(model: &Pomdp) -> Self {
        Belief {
            p: model.initial_belief().to_vec(),
        }
    }

    /// `b(s)` for every state.
    #[inline]
    pub fn as_slice(&self) -> &[f64] {
        &self.p
    }

    /// Number of states.
    pub fn len(&self) -> usize {
        self.p.len()
    }

    /// Whether the belief has no states (never true for a valid belief).
    pub fn is_empty(&self) -> bool {
        self.p.is_empty()
    }

    /// Shannon entropy `H(b) = -Σ b(s) ln b(s)`, in nats.
    pub fn entropy(&self) -> f64 {
        entropy(&self.p)
    }

    /// The most likely state (lowest index on ties).
    pub fn argmax(&self) -> usize {
        let mut best = 0;
        for (s, &x) in self.p.iter().enumerate() {
            if x > self.p[best] {
                best = s;
            }
        }
        best
    }

    /// The predicted distribution after action `a`: `Σ_s T(s, a, s') b(s)`.
    pub fn predict(&self, model: &Pomdp, a: usize) -> Vec<f64> {
        let mut out = vec![0.0; model.n_states()];
        for (s, &bs) in self.p.iter().enumerate() {
            if bs == 0.0 {
                continue;
            }
            let (cols, probs) = model.transition_row(s, a);
            for (&s2, &t) in cols.iter().zip(probs) {
                out[s2 as usize] += t * bs;
            }
        }
        out
    }

    /// Equation (1): the belief after action `a` and observation `o`.
    ///
    /// On [`BeliefError::ImpossibleReading`] the belief is unchanged.
    pub fn update(&mut self, model: &Pomdp, a: usize, o: usize) -> Result<(), BeliefError> {
        let mut next = self.predict(model, a);
        let obs = model.observation_matrix(a);
        for (s2, x) in next.iter_mut().enumerate() {
            if *x != 0.0 {
                *x *= obs.get(s2, o);
            }
        }
        normalise(&mut next)?;
        self.p = next;
        Ok(())
    }

    /// One factor of equation (4): multiply in a reading's likelihood
    /// `P(ω | s)` (one entry per state) and normalise.
    ///
    /// On error the belief is unchanged.
    pub fn fold_likelihood(&mut self, likelihood: &[f64]) -> Result<(), BeliefError> {
        if likelihood.len() != self.p.len() {
            return Err(BeliefError::BadLikelihood(format!(
                "it has {} entries, the belief has {}",
                likelihood.len(),
                self.p.len()
            )));
        }
        if let Some(x) = likelihood.iter().find(|x| !(x.is_finite() && **x >= 0.0)) {
            return Err(BeliefError::BadLikelihood(format!(
                "entry {x} is not a finite non-negative number"
            )));
        }
        let mut next: Vec<f64> = self.p.iter().zip(likelihood).map(|(b, l)| b * l).collect();
        normalise(&mut next)?;
        self.p = next;
        Ok(())
    }

    /// Equation (4) for several readings at once. The readings are folded in
    /// order; if one of them is impossible, none is applied and the belief is
    /// unchanged.
    pub fn fold_likelihoods<'a>(
        &mut self,
        likelihoods: impl IntoIterator<Item = &'a [f64]>,
    ) -> Result<(), BeliefError> {
        let mut next = self.clone();
        for l in likelihoods {
            next.fold_likelihood(l)?;
        }
        *self = next;
        Ok(())
    }
}

/// Scales `v` to sum to 1; an all-zero vector is an impossible reading.
fn normalise(v: &mut [f64]) -> Result<(), BeliefError> {
    let sum: f64 = v.iter().sum();
    if !(sum > 0.0 && sum.is_finite()) {
        return Err(BeliefError::ImpossibleReading);
    }
    let inv = 1.0 / sum;
    if inv.is_finite() {
        for x in v.iter_mut() {
            *x *= inv;
        }
    } else {
        // A subnormal evidence (below about 5.6e-309): its reciprocal
        // overflows, so divide instead (the same result wherever the
        // multiplication is defined).
        for x in v.iter_mut() {
            *x /= sum;
        }
    }
    Ok(())
}

/// Shannon entropy of a distribution, in nats (`0 ln 0 = 0`).
pub fn entropy(p: &[f64]) -> f64 {
    -p.iter()
        .filter(|&&x| x > 0.0)
        .map(|&x| x * x.ln())
        .sum::<f64>()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pomdp::PomdpBuilder;

    /// Two states; action 0 keeps the state with 0.8 and flips it with 0.2; a
    /// sensor that reports the true state with 0.9.
    fn flip_model() -> Pomdp {
        let mut b = PomdpBuilder::new(2, 1, 2);
        b.transition(0, 0, 0, 0.8)
            .transition(0, 0, 1, 0.2)
            .transition(1, 0, 1, 0.8)
            .transition(1, 0, 0, 0.2)
            .observation_all_actions(0, 0, 0.9)
            .observation_all_actions(0, 1, 0.1)
            .observation_all_actions(1, 1, 0.9)
            .observation_all_actions(1, 0, 0.1);
        b.build().unwrap()
    }

    #[test]
    fn equation_1_by_hand() {
        let m = flip_model();
        let mut b = Belief::from_probabilities(vec![0.75, 0.25]).unwrap();
        // predicted: s'=0: 0.75*0.8 + 0.25*0.2 = 0.65; s'=1: 0.35.
        let predicted = b.predict(&m, 0);
        assert!((predicted[0] - 0.65).abs() < 1e-15 && (predicted[1] - 0.35).abs() < 1e-15);
        b.update(&m, 0, 1).unwrap();
        // times O(., 1) = (0.1, 0.9): 0.065, 0.315; sum 0.38.
        let expect = [0.065 / 0.38, 0.315 / 0.38];
        for (x, e) in b.as_slice().iter().zip(expect) {
            assert!((x - e).abs() < 1e-15, "{x} vs {e}");
        }
    }

    #[test]
    fn equation_4_by_hand() {
        let mut b = Belief::from_probabilities(vec![0.5, 0.3, 0.2]).unwrap();
        b.fold_likelihoods([&[0.5, 0.25, 0.25][..], &[0.1, 0.1, 0.8][..]])
            .unwrap();
        // unnormalised: 0.025, 0.0075, 0.04; sum 0.0725.
        let expect = [0.025 / 0.0725, 0.0075 / 0.0725, 0.04 / 0.0725];
        for (x, e) in b.as_slice().iter().zip(expect) {
            assert!((x - e).abs() < 1e-15, "{x} vs {e}");
        }
    }

    #[test]
    fn an_impossible_reading_leaves_the_belief_unchanged() {
        let mut b = Belief::one_hot(3, 0);
        let before = b.clone();
        assert_eq!(
            b.fold_likelihood(&[0.0, 0.5, 0.5]),
            Err(BeliefError::ImpossibleReading)
        );
        assert_eq!(b, before);
        // A failing factor in a batch applies none of the batch.
        let mut b = Belief::uniform(3);
        assert!(
            b.fold_likelihoods([&[1.0, 0.0, 0.0][..], &[0.0, 1.0, 0.0][..]])
                .is_err()
        );
        assert_eq!(b, Belief::uniform(3));
        assert!(b.fold_likelihood(&[f64::NAN, 0.0, 0.0]).is_err());
        assert!(b.fold_likelihood(&[1.0, 0.0]).is_err());
    }

    #[test]
    fn tiny_likelihoods_do_not_underflow() {
        let mut b = Belief::uniform(2);
        for _ in 0..400 {
            b.fold_likelihood(&[1e-300, 2e-300]).unwrap();
        }
        assert!(b.as_slice().iter().all(|x| x.is_finite()));
        assert!(b.as_slice()[1] > 0.999_999);
    }

    #[test]
    fn entropy_of_uniform_is_ln_n() {
        assert!((Belief::uniform(64).entropy() - 64f64.ln()).abs() < 1e-12);
        assert_eq!(Belief::one_hot(5, 2).entropy(), 0.0);
    }

    #[test]
    fn from_probabilities_rejects_non_distributions() {
        assert!(Belief::from_probabilities(vec![0.5, 0.6]).is_err());
        assert!(Belief::from_probabilities(vec![1.5, -0.5]).is_err());
    }
}
