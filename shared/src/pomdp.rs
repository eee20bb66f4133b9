//! Finite POMDPs `(S, A, T, Ω, O, R, γ)` (paper, Section II-A), stored sparsely.
//!
//! A [`Pomdp`] is built with a [`PomdpBuilder`] from `(row, column, probability)`
//! triplets and validated once, on [`PomdpBuilder::build`]: every row of `T` and
//! `O` sums to 1 within [`ROW_SUM_TOLERANCE`], every probability lies in
//! `[0, 1]`, every index is in range and `γ ∈ [0, 1)`. A bad model is a
//! [`ModelError`] naming the offending `(s, a)` row; construction never panics.

use std::fmt;

/// How far a row of `T` or `O` may sum from 1 and still be accepted.
pub const ROW_SUM_TOLERANCE: f64 = 1e-9;

/// A row-compressed sparse matrix of probabilities (CSR).
///
/// Rows are distributions (of `s'` given `(s, a)`, or of `o` given `(s', a)`);
/// only non-zero entries are stored, in increasing column order.
#[derive(Clone, Debug, PartialEq)]
pub struct SparseMatrix {
    n_cols: usize,
    offsets: Vec<u32>,
    cols: Vec<u32>,
    values: Vec<f64>,
}

impl SparseMatrix {
    /// Builds the matrix from per-row `(column, value)` lists. Duplicate
    /// columns in a row are summed; zeros are dropped.
    fn from_rows(n_cols: usize, rows: Vec<Vec<(u32, f64)>>) -> Self {
        let mut offsets = Vec::with_capacity(rows.len() + 1);
        let mut cols = Vec::new();
        let mut values = Vec::new();
        offsets.push(0);
        for mut row in rows {
            row.sort_by_key(|&(c, _)| c);
            let mut i = 0;
            while i < row.len() {
                let c = row[i].0;
                let mut v = 0.0;
                while i < row.len() && row[i].0 == c {
                    v += row[i].1;
                    i += 1;
                }
                if v != 0.0 {
                    cols.push(c);
                    values.push(v);
                }
            }
            offsets.push(cols.len() as u32);
        }
        SparseMatrix {
            n_cols,
            offsets,
            cols,
            values,
        }
    }

    /// Number of rows.
    pub fn n_rows(&self) -> usize {
        self.offsets.len() - 1
    }

    /// Number of columns.
    pub fn n_cols(&self) -> usize {
        self.n_cols
    }

    /// The non-zero entries of row `r`: parallel slices of columns and values.
    #[inline]
    pub fn row(&self, r: usize) -> (&[u32], &[f64]) {
        let (lo, hi) = (self.offsets[r] as usize, self.offsets[r + 1] as usize);
        (&self.cols[lo..hi], &self.values[lo..hi])
    }

    /// Entry `(r, c)` (0 when not stored).
    pub fn get(&self, r: usize, c: usize) -> f64 {
        let (cols, values) = self.row(r);
        match cols.binary_search(&(c as u32)) {
            Ok(i) => values[i],
            Err(_) => 0.0,
        }
    }

    /// Row `r` as a dense vector.
    pub fn dense_row(&self, r: usize) -> Vec<f64> {
        let mut out = vec![0.0; self.n_cols];
        let (cols, values) = self.row(r);
        for (&c, &v) in cols.iter().zip(values) {
            out[c as usize] = v;
        }
        out
    }

    /// Number of stored (non-zero) entries.
    pub fn nnz(&self) -> usize {
        self.values.len()
    }

    /// The bytes its arrays hold (offsets, columns, values; capacity, not
    /// just length).
    pub fn memory_bytes(&self) -> usize {
        std::mem::size_of::<Self>()
            + self.offsets.capacity() * std::mem::size_of::<u32>()
            + self.cols.capacity() * std::mem::size_of::<u32>()
            + self.values.capacity() * std::mem::size_of::<f64>()
    }

    fn hash_into(&self, h: &mut Fnv) {
        h.write_u64(self.n_cols as u64);
        for &o in &self.offsets {
            h.write_u64(u64::from(o));
        }
        for &c in &self.cols {
            h.write_u64(u64::from(c));
        }
        for &v in &self.values {
            h.write_u64(v.to_bits());
        }
    }
}

/// Which table of the model an error is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Table {
    /// The transition function `T(s, a, s')`.
    Transition,
    /// The observation function `O(s', a, o)`.
    Observation,
}

impl fmt::Display for Table {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Table::Transition => f.write_str("transition T(s, a, s')"),
            Table::Observation => f.write_str("observation O(s', a, o)"),
        }
    }
}

/// Why a model was rejected. Every variant names what is wrong and where.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ModelError {
    /// The model has no states, actions or observations.
    #[error(
        "the model needs at least one state, one action and one observation (got {states} states, {actions} actions, {observations} observations)"
    )]
    Empty {
        /// |S|
        states: usize,
        /// |A|
        actions: usize,
        /// |Ω|
        observations: usize,
    },
    /// An index is outside its set.
    #[error("{what} index {index} is out of range (there are {len})")]
    IndexOutOfRange {
        /// "state", "action" or "observation".
        what: &'static str,
        /// The bad index.
        index: usize,
        /// The size of the set.
        len: usize,
    },
    /// A probability is not in `[0, 1]` (or is not a number).
    #[error(
        "{table} has probability {value} at state {state}, action {action}, column {column}: probabilities must lie in [0, 1]"
    )]
    Probability {
        /// The table.
        table: Table,
        /// `s` for `T`, `s'` for `O`.
        state: usize,
        /// The action.
        action: usize,
        /// `s'` for `T`, `o` for `O`.
        column: usize,
        /// The bad value.
        value: f64,
    },
    /// A row does not sum to 1.
    #[error(
        "{table} row of state {state}, action {action} sums to {sum}, not 1 (tolerance {ROW_SUM_TOLERANCE:e})"
    )]
    RowSum {
        /// The table.
        table: Table,
        /// `s` for `T`, `s'` for `O`.
        state: usize,
        /// The action.
        action: usize,
        /// The row's sum.
        sum: f64,
    },
    /// A reward is infinite or not a number.
    #[error("reward R(s = {state}, a = {action}) = {value} is not a finite number")]
    Reward {
        /// The state.
        state: usize,
        /// The action.
        action: usize,
        /// The bad value.
        value: f64,
    },
    /// `γ` outside `[0, 1)`.
    #[error("discount gamma = {0} must lie in [0, 1)")]
    Gamma(f64),
    /// The initial belief is not a distribution over `S`.
    #[error("initial belief: {0}")]
    InitialBelief(String),
}

/// A validated finite POMDP.
///
/// `T` is stored per action as an `|S| × |S|` sparse matrix (row `s`, column
/// `s'`); `O` per action as an `|S| × |Ω|` sparse matrix (row `s'`, column
/// `o`), shared by all actions when the sensor does not depend on the action.
/// `R(s, a)` is dense.
#[derive(Clone, Debug, PartialEq)]
pub struct Pomdp {
    n_states: usize,
    n_actions: usize,
    n_observations: usize,
    transition: Vec<SparseMatrix>,
    observation: Vec<SparseMatrix>,
    reward: Vec<f64>,
    gamma: f64,
    initial_belief: Vec<f64>,
    fingerprint: u64,
}

impl Pomdp {
    /// |S|.
    pub fn n_states(&self) -> usize {
        self.n_states
    }

    /// |A|.
    pub fn n_actions(&self) -> usize {
        self.n_actions
    }

    /// |Ω|.
    pub fn n_observations(&self) -> usize {
        self.n_observations
    }

    /// The discount factor `γ`.
    pub fn gamma(&self) -> f64 {
        self.gamma
    }

    /// The initial belief `b_0`.
    pub fn initial_belief(&self) -> &[f64] {
        &self.initial_belief
    }

    /// `T(s, a, ·)` as sparse `(s', probability)` slices.
    #[inline]
    pub fn transition_row(&self, s: usize, a: usize) -> (&[u32], &[f64]) {
        self.transition[a].row(s)
    }

    /// `T(s, a, s')`.
    pub fn transition(&self, s: usize, a: usize, s_next: usize) -> f64 {
        self.transition[a].get(s, s_next)
    }

    /// The whole transition matrix of action `a` (rows `s`, columns `s'`).
    pub fn transition_matrix(&self, a: usize) -> &SparseMatrix {
        &self.transition[a]
    }

    /// `O(s', a, ·)` as sparse `(o, probability)` slices.
    #[inline]
    pub fn observation_row(&self, s_next: usize, a: usize) -> (&[u32], &[f64]) {
        self.observation_matrix(a).row(s_next)
    }

    /// `O(s', a, o)`.
    pub fn observation(&self, s_next: usize, a: usize, o: usize) -> f64 {
        self.observation_matrix(a).get(s_next, o)
    }

    /// The observation matrix of action `a` (rows `s'`, columns `o`).
    pub fn observation_matrix(&self, a: usize) -> &SparseMatrix {
        if self.observation.len() == 1 {
            &self.observation[0]
        } else {
            &self.observation[a]
        }
    }

    /// Whether `O` is the same for every action.
    pub fn observation_is_action_independent(&self) -> bool {
        self.observation.len() == 1
    }

    /// `R(s, a)`.
    #[inline]
    pub fn reward(&self, s: usize, a: usize) -> f64 {
        self.reward[s * self.n_actions + a]
    }

    /// `min_{s,a} R(s, a)`.
    pub fn min_reward(&self) -> f64 {
        self.reward.iter().copied().fold(f64::INFINITY, f64::min)
    }

    /// `max_{s,a} R(s, a)`.
    pub fn max_reward(&self) -> f64 {
        self.reward
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max)
    }

    /// A 64-bit digest of the whole model (sizes, `T`, `O`, `R`, `γ`, `b_0`),
    /// stable across platforms and runs. A saved policy records the
    /// fingerprint of the model it was computed for.
    pub fn fingerprint(&self) -> u64 {
        self.fingerprint
    }

    /// Non-zero entries of `T`, over every action.
    pub fn transition_nnz(&self) -> usize {
        self.transition.iter().map(SparseMatrix::nnz).sum()
    }

    /// Non-zero entries of `O` as stored (once when it is the same for
    /// every action).
    pub fn observation_nnz(&self) -> usize {
        self.observation.iter().map(SparseMatrix::nnz).sum()
    }

    /// An estimate of the model's memory, in bytes: its sparse `T` and `O`,
    /// the dense `R` and `b_0`.
    pub fn memory_bytes(&self) -> usize {
        std::mem::size_of::<Self>()
            + self
                .transition
                .iter()
                .chain(&self.observation)
                .map(SparseMatrix::memory_bytes)
                .sum::<usize>()
            + (self.reward.capacity() + self.initial_belief.capacity()) * std::mem::size_of::<f64>()
    }

    fn compute_fingerprint(&self) -> u64 {
        let mut h = Fnv::new();
        h.write_u64(self.n_states as u64);
        h.write_u64(self.n_actions as u64);
        h.write_u64(self.n_observations as u64);
        for m in self.transition.iter().chain(&self.observation) {
            m.hash_into(&mut h);
        }
        for &r in &self.reward {
            h.write_u64(r.to_bits());
        }
        h.write_u64(self.gamma.to_bits());
        for &p in &self.initial_belief {
            h.write_u64(p.to_bits());
        }
        h.finish()
    }
}

/// Per-action, per-row `(column, probability)` triplets, before compression.
type RowsPerAction = Vec<Vec<Vec<(u32, f64)>>>;

/// Collects the entries of a [`Pomdp`] and validates them in [`build`](Self::build).
///
/// Entries given twice are summed; entries never given are 0.
#[derive(Clone, Debug)]
pub struct PomdpBuilder {
    n_states: usize,
    n_actions: usize,
    n_observations: usize,
    transition: RowsPerAction,
    observation: Option<RowsPerAction>,
    observation_shared: Vec<Vec<(u32, f64)>>,
    reward: Vec<f64>,
    gamma: f64,
    initial_belief: Option<Vec<f64>>,
    error: Option<ModelError>,
}

impl PomdpBuilder {
    /// A model with `n_states` states, `n_actions` actions and
    /// `n_observations` observations; all of `T`, `O`, `R` zero, `γ = 0.95`,
    /// uniform initial belief.
    pub fn new(n_states: usize, n_actions: usize, n_observations: usize) -> Self {
        PomdpBuilder {
            n_states,
            n_actions,
            n_observations,
            transition: vec![vec![Vec::new(); n_states]; n_actions],
            observation: None,
            observation_shared: vec![Vec::new(); n_states],
            reward: vec![0.0; n_states * n_actions],
            gamma: 0.95,
            initial_belief: None,
            error: None,
        }
    }

    fn check(&mut self, what: &'static str, index: usize, len: usize) -> bool {
        if index >= len {
            self.error
                .get_or_insert(ModelError::IndexOutOfRange { what, index, len });
            false
        } else {
            true
        }
    }

    /// Adds `p` to `T(s, a, s')`.
    pub fn transition(&mut self, s: usize, a: usize, s_next: usize, p: f64) -> &mut Self {
        if self.check("state", s, self.n_states)
            && self.check("action", a, self.n_actions)
            && self.check("state", s_next, self.n_states)
        {
            self.transition[a][s].push((s_next as u32, p));
        }
        self
    }

    /// Adds `p` to `O(s', a, o)` for one action. Once used, every action's
    /// observation rows must be given.
    pub fn observation(&mut self, s_next: usize, a: usize, o: usize, p: f64) -> &mut Self {
        if self.check("state", s_next, self.n_states)
            && self.check("action", a, self.n_actions)
            && self.check("observation", o, self.n_observations)
        {
            let per_action = self
                .observation
                .get_or_insert_with(|| vec![vec![Vec::new(); self.n_states]; self.n_actions]);
            per_action[a][s_next].push((o as u32, p));
        }
        self
    }

    /// Adds `p` to `O(s', a, o)` for every action `a` (a sensor that does not
    /// depend on the action; stored once).
    pub fn observation_all_actions(&mut self, s_next: usize, o: usize, p: f64) -> &mut Self {
        if self.check("state", s_next, self.n_states)
            && self.check("observation", o, self.n_observations)
        {
            if let Some(per_action) = &mut self.observation {
                for rows in per_action {
                    rows[s_next].push((o as u32, p));
                }
            } else {
                self.observation_shared[s_next].push((o as u32, p));
            }
        }
        self
    }

    /// Sets `R(s, a)`.
    pub fn reward(&mut self, s: usize, a: usize, r: f64) -> &mut Self {
        if self.check("state", s, self.n_states) && self.check("action", a, self.n_actions) {
            self.reward[s * self.n_actions + a] = r;
        }
        self
    }

    /// Sets the discount factor `γ`.
    pub fn gamma(&mut self, gamma: f64) -> &mut Self {
        self.gamma = gamma;
        self
    }

    /// Sets the initial belief `b_0` (default: uniform).
    pub fn initial_belief(&mut self, b0: Vec<f64>) -> &mut Self {
        self.initial_belief = Some(b0);
        self
    }

    /// Validates the entries and builds the model.
    // Long: the model's validation in one pass (sizes, γ, the rows of T and O,
    // R, b_0), each refusal with its own `ModelError`.
    pub fn build(&self) -> Result<Pomdp, ModelError> {
        if let Some(e) = &self.error {
            return Err(e.clone());
        }
        let (n_s, n_a, n_o) = (self.n_states, self.n_actions, self.n_observations);
        if n_s == 0 || n_a == 0 || n_o == 0 {
            return Err(ModelError::Empty {
                states: n_s,
                actions: n_a,
                observations: n_o,
            });
        }
        if !(0.0..1.0).contains(&self.gamma) {
            return Err(ModelError::Gamma(self.gamma));
        }
        let transition: Vec<SparseMatrix> = self
            .transition
            .iter()
            .map(|rows| SparseMatrix::from_rows(n_s, rows.clone()))
            .collect();
        let observation: Vec<SparseMatrix> = match &self.observation {
            Some(per_action) => {
                // Rows given for all actions before the first per-action entry
                // still count.
                per_action
                    .iter()
                    .map(|rows| {
                        let merged = rows
                            .iter()
                            .zip(&self.observation_shared)
                            .map(|(r, shared)| r.iter().chain(shared).copied().collect())
                            .collect();
                        SparseMatrix::from_rows(n_o, merged)
                    })
                    .collect()
            }
            None => vec![SparseMatrix::from_rows(
                n_o,
                self.observation_shared.clone(),
            )],
        };
        for (a, m) in transition.iter().enumerate() {
            validate_rows(m, Table::Transition, a)?;
        }
        for (a, m) in observation.iter().enumerate() {
            validate_rows(m, Table::Observation, a)?;
        }
        for s in 0..n_s {
            for a in 0..n_a {
                let value = self.reward[s * n_a + a];
                if !value.is_finite() {
                    return Err(ModelError::Reward {
                        state: s,
                        action: a,
                        value,
                    });
                }
            }
        }
        let initial_belief = match &self.initial_belief {
            Some(b0) => {
                crate::distribution::validate_distribution(b0, n_s)
                    .map_err(ModelError::InitialBelief)?;
                b0.clone()
            }
            None => vec![1.0 / n_s as f64; n_s],
        };
        let mut model = Pomdp {
            n_states: n_s,
            n_actions: n_a,
            n_observations: n_o,
            transition,
            observation,
            reward: self.reward.clone(),
            gamma: self.gamma,
            initial_belief,
            fingerprint: 0,
        };
        model.fingerprint = model.compute_fingerprint();
        Ok(model)
    }
}

fn validate_rows(m: &SparseMatrix, table: Table, action: usize) -> Result<(), ModelError> {
    for r in 0..m.n_rows() {
        let (cols, values) = m.row(r);
        let mut sum = 0.0;
        for (&c, &value) in cols.iter().zip(values) {
            if !(0.0..=1.0).contains(&value) {
                return Err(ModelError::Probability {
                    table,
                    state: r,
                    action,
                    column: c as usize,
                    value,
                });
            }
            sum += value;
        }
        if (sum - 1.0).abs() > ROW_SUM_TOLERANCE {
            return Err(ModelError::RowSum {
                table,
                state: r,
                action,
                sum,
            });
        }
    }
    Ok(())
}

/// 64-bit FNV-1a: a tiny, portable, deterministic digest (not for security).
pub(crate) struct Fnv(u64);

impl Fnv {
    pub(crate) fn new() -> Self {
        Fnv(0xcbf2_9ce4_8422_2325)
    }

    pub(crate) fn write_u64(&mut self, x: u64) {
        for byte in x.to_le_bytes() {
            self.0 ^= u64::from(byte);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }

    /// `bytes`, after their length (so that concatenations differ).
    pub(crate) fn write_bytes(&mut self, bytes: &[u8]) {
        self.write_u64(bytes.len() as u64);
        for &byte in bytes {
            self.0 ^= u64::from(byte);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }

    pub(crate) fn finish(&self) -> u64 {
        self.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn two_state() -> PomdpBuilder {
        let mut b = PomdpBuilder::new(2, 1, 2);
        b.transition(0, 0, 1, 1.0)
            .transition(1, 0, 0, 0.5)
            .transition(1, 0, 1, 0.5)
            .observation_all_actions(0, 0, 0.9)
            .observation_all_actions(0, 1, 0.1)
            .observation_all_actions(1, 1, 1.0)
            .reward(0, 0, -1.0);
        b
    }

    #[test]
    fn builds_a_valid_model() {
        let m = two_state().build().unwrap();
        assert_eq!(m.transition(1, 0, 0), 0.5);
        assert_eq!(m.observation(0, 0, 1), 0.1);
        assert_eq!(m.transition_row(0, 0), (&[1u32][..], &[1.0][..]));
        assert_eq!(m.initial_belief(), &[0.5, 0.5]);
        assert!(m.observation_is_action_independent());
        assert_eq!(m.min_reward(), -1.0);
    }

    #[test]
    fn a_row_that_does_not_sum_to_one_names_its_row() {
        let mut b = two_state();
        b.transition(1, 0, 0, 0.25);
        let err = b.build().unwrap_err();
        assert_eq!(
            err.to_string(),
            "transition T(s, a, s') row of state 1, action 0 sums to 1.25, not 1 (tolerance 1e-9)"
        );
    }

    #[test]
    fn a_negative_probability_is_rejected() {
        let mut b = PomdpBuilder::new(1, 1, 1);
        b.transition(0, 0, 0, 1.5)
            .transition(0, 0, 0, -0.5)
            .observation(0, 0, 0, 1.0);
        // Duplicates are summed first, so this is a valid row.
        assert!(b.build().is_ok());
        let mut b = PomdpBuilder::new(2, 1, 1);
        b.transition(0, 0, 0, 1.5)
            .transition(0, 0, 1, -0.5)
            .transition(1, 0, 1, 1.0)
            .observation(0, 0, 0, 1.0)
            .observation(1, 0, 0, 1.0);
        let err = b.build().unwrap_err();
        assert!(matches!(
            err,
            ModelError::Probability {
                table: Table::Transition,
                state: 0,
                action: 0,
                column: 0,
                ..
            }
        ));
    }

    #[test]
    fn out_of_range_indices_and_bad_gamma_are_errors() {
        let mut b = two_state();
        b.transition(0, 3, 0, 1.0);
        assert_eq!(
            b.build().unwrap_err().to_string(),
            "action index 3 is out of range (there are 1)"
        );
        let mut b = two_state();
        b.gamma(1.0);
        assert_eq!(b.build().unwrap_err(), ModelError::Gamma(1.0));
        let mut b = two_state();
        b.reward(0, 0, f64::NAN);
        assert!(matches!(
            b.build(),
            Err(ModelError::Reward { state: 0, .. })
        ));
        let mut b = two_state();
        b.initial_belief(vec![0.7, 0.7]);
        assert!(matches!(b.build(), Err(ModelError::InitialBelief(_))));
        assert!(matches!(
            PomdpBuilder::new(0, 1, 1).build(),
            Err(ModelError::Empty { .. })
        ));
    }

    #[test]
    fn observation_rows_are_checked_per_action() {
        let mut b = two_state();
        b.observation(1, 0, 0, 0.5);
        let err = b.build().unwrap_err();
        assert!(matches!(
            err,
            ModelError::RowSum {
                table: Table::Observation,
                state: 1,
                action: 0,
                ..
            }
        ));
    }

    #[test]
    fn fingerprint_changes_with_the_model() {
        let a = two_state().build().unwrap();
        let mut b = two_state();
        b.reward(1, 0, 0.5);
        let b = b.build().unwrap();
        assert_ne!(a.fingerprint(), b.fingerprint());
        assert_eq!(a.fingerprint(), two_state().build().unwrap().fingerprint());
    }
}
