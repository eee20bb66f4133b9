//! Information sources in lumped form: the likelihood `P(ω | s)` of one
//! auxiliary observation (a UAV's reading) given the state.
//!
//! A source with `|Ω_i|` readings over `|S|` states is a `|Ω_i| × |S|`
//! likelihood matrix. Two kinds of redundancy make it much smaller:
//!
//! - **Reading classes.** Readings whose likelihood rows `P(ω | ·)` are
//!   identical are interchangeable for every quantity the paper computes
//!   (beliefs, entropies, mutual information): they are stored once with a
//!   multiplicity. A 3 × 3 UAV on the 8 × 8 map has 10 classes: its 9 in-view
//!   cells and one class for the 55 out-of-view cells.
//! - **State atoms.** States whose likelihood columns `P(· | s)` are identical
//!   are indistinguishable to this source; [`Source::state_atom`] names the
//!   atom of each state (a UAV has 10 atoms: its 9 in-view cells and
//!   "elsewhere").
//!
//! Lumping is exact: equal rows and columns are detected by exact equality of
//! `f64`s, so nothing is approximated.

use std::collections::HashMap;

/// Why a likelihood matrix is not a valid source.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SourceError {
    /// No states or no readings.
    #[error("a source needs at least one state and one reading (got {states} states, {readings} readings)")]
    Empty {
        /// |S|
        states: usize,
        /// |Ω_i|
        readings: usize,
    },
    /// An entry that is not a probability.
    #[error("P(reading {reading} | state {state}) = {value} is not in [0, 1]")]
    Probability {
        /// The reading.
        reading: usize,
        /// The state.
        state: usize,
        /// The bad value.
        value: f64,
    },
    /// A column `P(· | s)` that does not sum to 1.
    #[error("the readings' probabilities given state {state} sum to {sum}, not 1")]
    ColumnSum {
        /// The state.
        state: usize,
        /// The sum.
        sum: f64,
    },
}

/// One information source `ω^i`, in lumped form (see the module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct Source {
    n_states: usize,
    n_readings: usize,
    /// Reading -> class.
    class_of_reading: Vec<u32>,
    /// Class -> its readings, in increasing order.
    readings_of_class: Vec<Vec<u32>>,
    /// Class-major likelihoods: `likelihood[c * n_states + s] = P(ω | s)` for
    /// any one reading `ω` of class `c`.
    likelihood: Vec<f64>,
    /// `h(s) = -Σ_ω P(ω | s) ln P(ω | s)`: the entropy of the reading given
    /// the state.
    entropy_given_state: Vec<f64>,
    /// State -> atom (states with identical likelihood columns share one).
    state_atom: Vec<u32>,
    n_atoms: usize,
}

impl Source {
    /// Builds a source from its likelihood `P(reading | state)`, given as a
    /// function, and lumps it. Every column `P(· | s)` must sum to 1 (within
    /// 1e-9).
    pub fn from_fn(
        n_readings: usize,
        n_states: usize,
        likelihood: impl Fn(usize, usize) -> f64,
    ) -> Result<Source, SourceError> {
        if n_states == 0 || n_readings == 0 {
            return Err(SourceError::Empty {
                states: n_states,
                readings: n_readings,
            });
        }
        let mut column_sum = vec![0.0; n_states];
        let mut classes: HashMap<Vec<u64>, u32> = HashMap::new();
        let mut class_of_reading = Vec::with_capacity(n_readings);
        let mut readings_of_class: Vec<Vec<u32>> = Vec::new();
        let mut rows: Vec<f64> = Vec::new();
        let mut row = vec![0.0; n_states];
        for o in 0..n_readings {
            for (s, x) in row.iter_mut().enumerate() {
                let value = likelihood(o, s);
                if !(0.0..=1.0).contains(&value) {
                    return Err(SourceError::Probability {
                        reading: o,
                        state: s,
                        value,
                    });
                }
                // -0.0 and 0.0 must lump together.
                *x = value + 0.0;
                column_sum[s] += value;
            }
            let key: Vec<u64> = row.iter().map(|x| x.to_bits()).collect();
            let next = readings_of_class.len() as u32;
            let c = *classes.entry(key).or_insert(next);
            if c == next {
                readings_of_class.push(Vec::new());
                rows.extend_from_slice(&row);
            }
            readings_of_class[c as usize].push(o as u32);
            class_of_reading.push(c);
        }
        if let Some((state, &sum)) = column_sum
            .iter()
            .enumerate()
            .find(|&(_, &sum)| (sum - 1.0).abs() > 1e-9)
        {
            return Err(SourceError::ColumnSum { state, sum });
        }
        let n_classes = readings_of_class.len();
        let mut entropy_given_state = vec![0.0; n_states];
        for (s, h) in entropy_given_state.iter_mut().enumerate() {
            for (c, members) in readings_of_class.iter().enumerate() {
                let l = rows[c * n_states + s];
                if l > 0.0 {
                    *h -= members.len() as f64 * l * l.ln();
                }
            }
        }
        let mut atoms: HashMap<Vec<u64>, u32> = HashMap::new();
        let state_atom = (0..n_states)
            .map(|s| {
                let key: Vec<u64> = (0..n_classes)
                    .map(|c| rows[c * n_states + s].to_bits())
                    .collect();
                let next = atoms.len() as u32;
                *atoms.entry(key).or_insert(next)
            })
            .collect();
        Ok(Source {
            n_states,
            n_readings,
            class_of_reading,
            readings_of_class,
            likelihood: rows,
            entropy_given_state,
            state_atom,
            n_atoms: atoms.len(),
        })
    }

    /// Builds a source from a dense likelihood matrix, `rows[ω][s] = P(ω | s)`.
    pub fn from_rows(rows: &[Vec<f64>]) -> Result<Source, SourceError> {
        let n_states = rows.first().map_or(0, Vec::len);
        if let Some((o, _)) = rows.iter().enumerate().find(|(_, r)| r.len() != n_states) {
            return Err(SourceError::Probability {
                reading: o,
                state: n_states,
                value: f64::NAN,
            });
        }
        Source::from_fn(rows.len(), n_states, |o, s| rows[o][s])
    }

    /// |S|.
    #[inline]
    pub fn n_states(&self) -> usize {
        self.n_states
    }

    /// |Ω_i|: the number of distinct readings.
    pub fn n_readings(&self) -> usize {
        self.n_readings
    }

    /// Number of reading classes.
    #[inline]
    pub fn n_classes(&self) -> usize {
        self.readings_of_class.len()
    }

    /// How many readings class `c` stands for.
    #[inline]
    pub fn multiplicity(&self, c: usize) -> usize {
        self.readings_of_class[c].len()
    }

    /// The readings of class `c`, in increasing order.
    pub fn readings_of_class(&self, c: usize) -> &[u32] {
        &self.readings_of_class[c]
    }

    /// The class of reading `o`.
    #[inline]
    pub fn class_of(&self, o: usize) -> usize {
        self.class_of_reading[o] as usize
    }

    /// `P(ω | s)` for every state, for any one reading `ω` of class `c`.
    #[inline]
    pub fn class_likelihood(&self, c: usize) -> &[f64] {
        &self.likelihood[c * self.n_states..(c + 1) * self.n_states]
    }

    /// `P(o | s)` for every state: the factor of equation (4) for reading `o`.
    pub fn likelihood(&self, o: usize) -> &[f64] {
        self.class_likelihood(self.class_of(o))
    }

    /// `h(s) = H(ω | s = s)` for every state, in nats.
    #[inline]
    pub fn entropy_given_state(&self) -> &[f64] {
        &self.entropy_given_state
    }

    /// The atom of each state: states with the same atom have identical
    /// likelihood columns `P(· | s)`.
    #[inline]
    pub fn state_atom(&self) -> &[u32] {
        &self.state_atom
    }

    /// Number of state atoms.
    pub fn n_atoms(&self) -> usize {
        self.n_atoms
    }

    /// Whether two sources have exactly the same likelihood (they may still be
    /// different UAVs with different costs).
    pub fn same_likelihood(&self, other: &Source) -> bool {
        self == other
    }

    /// Draws a reading given the true state `s`, from `P(· | s)`.
    ///
    /// One uniform draw in `[0, 1)` picks the reading by inverse CDF over the
    /// readings in increasing order, so the result depends only on `u`.
    pub fn reading_for_uniform(&self, s: usize, u: f64) -> usize {
        let mut acc = 0.0;
        let mut last = 0;
        for o in 0..self.n_readings {
            let p = self.likelihood[self.class_of(o) * self.n_states + s];
            if p > 0.0 {
                acc += p;
                last = o;
                if u < acc {
                    return o;
                }
            }
        }
        last
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lumps_identical_rows_and_columns() {
        // 3 states, 4 readings; readings 2 and 3 identical; states 1 and 2
        // identical columns.
        let rows = vec![
            vec![0.5, 0.1, 0.1],
            vec![0.1, 0.5, 0.5],
            vec![0.2, 0.2, 0.2],
            vec![0.2, 0.2, 0.2],
        ];
        let src = Source::from_rows(&rows).unwrap();
        assert_eq!(src.n_classes(), 3);
        assert_eq!(src.multiplicity(2), 2);
        assert_eq!(src.readings_of_class(2), &[2, 3]);
        assert_eq!(src.likelihood(3), &[0.2, 0.2, 0.2]);
        assert_eq!(src.n_atoms(), 2);
        assert_eq!(src.state_atom(), &[0, 1, 1]);
        let h0 = -(0.5f64 * 0.5f64.ln() + 0.1 * 0.1f64.ln() + 2.0 * 0.2 * 0.2f64.ln());
        assert!((src.entropy_given_state()[0] - h0).abs() < 1e-15);
    }

    #[test]
    fn rejects_bad_likelihoods() {
        assert_eq!(
            Source::from_rows(&[vec![0.5, 1.0], vec![0.4, 0.0]])
                .unwrap_err()
                .to_string(),
            "the readings' probabilities given state 0 sum to 0.9, not 1"
        );
        assert!(matches!(
            Source::from_rows(&[vec![1.5], vec![-0.5]]),
            Err(SourceError::Probability { .. })
        ));
        assert!(matches!(
            Source::from_rows(&[]),
            Err(SourceError::Empty { .. })
        ));
    }

    #[test]
    fn sampling_follows_the_cdf() {
        let src = Source::from_rows(&[vec![0.25, 0.0], vec![0.0, 1.0], vec![0.75, 0.0]]).unwrap();
        assert_eq!(src.reading_for_uniform(0, 0.0), 0);
        assert_eq!(src.reading_for_uniform(0, 0.2499), 0);
        assert_eq!(src.reading_for_uniform(0, 0.25), 2);
        assert_eq!(src.reading_for_uniform(0, 0.999_999_9), 2);
        assert_eq!(src.reading_for_uniform(1, 0.3), 1);
    }
}
