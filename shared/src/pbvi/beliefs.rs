//! The belief set `B` that PBVI backs up (Section II-A's sampling step): the
//! authors' corners of the simplex, uniform samples, or given points, fixed
//! for the whole solve (no expansion: the authors' run backs up the same
//! points every iteration).

use super::PbviError;
use crate::pomdp::Pomdp;
use crate::rng::uniform01;

/// A fixed set `B` of belief points to back up.
#[derive(Clone, Debug, PartialEq)]
pub struct BeliefSet {
    n_states: usize,
    points: Vec<Vec<f64>>,
}

impl BeliefSet {
    /// The `n_states` one-hot beliefs (the corners of the simplex), in state
    /// order: the belief set of the authors' run.
    pub fn one_hot(n_states: usize) -> Self {
        let points = (0..n_states)
            .map(|s| {
                let mut b = vec![0.0; n_states];
                b[s] = 1.0;
                b
            })
            .collect();
        BeliefSet { n_states, points }
    }

    /// `count` beliefs drawn uniformly from the simplex (normalised i.i.d.
    /// `Exp(1)` draws), as the paper proposes (Section III). Call sites pass
    /// `crate::rng::stream_rng(seed, Stream::BeliefSampling, 0, 0, 0)`.
    pub fn uniform(n_states: usize, count: usize, rng: &mut impl rand::Rng) -> Self {
        let mut points = Vec::with_capacity(count);
        if n_states > 0 {
            while points.len() < count {
                // -ln(1 - u) with u in [0, 1) is Exp(1) and finite.
                let b: Vec<f64> = (0..n_states)
                    .map(|_| -(1.0 - uniform01(rng)).ln())
                    .collect();
                let sum: f64 = b.iter().sum();
                if sum > 0.0 {
                    points.push(b.into_iter().map(|x| x / sum).collect());
                }
            }
        }
        BeliefSet { n_states, points }
    }

    /// A belief set from explicit points, each checked to be a distribution
    /// (within 1e-9) over the same number of states.
    pub fn from_points(points: Vec<Vec<f64>>) -> Result<Self, PbviError> {
        let n_states = points.first().map_or(0, Vec::len);
        if points.is_empty() {
            return Err(PbviError::EmptyBeliefSet);
        }
        for (index, b) in points.iter().enumerate() {
            crate::distribution::validate_distribution(b, n_states).map_err(|reason| {
                PbviError::BadBeliefPoint {
                    index,
                    n_states,
                    reason,
                }
            })?;
        }
        Ok(BeliefSet { n_states, points })
    }

    /// The same set with the one-hot beliefs appended (those not already in
    /// it), after the existing points.
    pub fn with_corners(mut self) -> Self {
        for corner in BeliefSet::one_hot(self.n_states).points {
            if !self.points.contains(&corner) {
                self.points.push(corner);
            }
        }
        self
    }

    /// The points, in order.
    pub fn points(&self) -> &[Vec<f64>] {
        &self.points
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether the set has no points.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// |S| of every point.
    pub fn n_states(&self) -> usize {
        self.n_states
    }

    /// Checks the set against a model: non-empty, every point a belief over
    /// its states.
    pub(crate) fn validate_for(&self, model: &Pomdp) -> Result<(), PbviError> {
        if self.points.is_empty() {
            return Err(PbviError::EmptyBeliefSet);
        }
        for (index, b) in self.points.iter().enumerate() {
            crate::distribution::validate_distribution(b, model.n_states()).map_err(|reason| {
                PbviError::BadBeliefPoint {
                    index,
                    n_states: model.n_states(),
                    reason,
                }
            })?;
        }
        Ok(())
    }
}
