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
//!   are indistinguishable to this source: they form one atom (a UAV has 10
//!   atoms: its 9 in-view cells and "elsewhere").
//!
//! Lumping is exact: equal rows and columns are detected by exact equality of
//! `f64`s, so nothing is approximated.
//!
//! Everything that does not depend on the belief is precomputed here, once:
//! the atom-major likelihood table, the biggest atom and the states outside
//! it (what [`crate::mi::JointReadings`] walks for every candidate of
//! Algorithm 1, line 5), per-atom entropies, the divergences between atoms
//! (for the lazy greedy's log-free bounds, [`crate::mi::mutual_information_bound`])
//! and a content fingerprint (for grouping identical sources in the lazy
//! greedy).
//!
//! The files: `build` lumps a likelihood into a [`Source`] (the named steps
//! of [`Source::from_fn`]); `sums` writes each class's sum
//! `p_c = Σ_a P(c | a) M(a)` as a background and exceptions (what the
//! evaluations of [`crate::mi`] read); `divergence` the divergences between
//! atoms behind the log-free bounds; `key` the fingerprint and the canonical
//! key (equality). The lumped layouts are `pub(crate)`: only [`crate::mi`]
//! and [`crate::select`] read them. The public accessors are the
//! likelihood's own: readings, classes, `P(ω | s)`, `h(s)`, sampling.

mod build;
mod divergence;
mod key;
mod sums;

pub(crate) use sums::{ClassSum, DenseClass};

/// Why a likelihood matrix is not a valid source.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SourceError {
    /// No states or no readings.
    #[error(
        "a source needs at least one state and one reading (got {states} states, {readings} readings)"
    )]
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
///
/// Equality compares the likelihood (fingerprint first, then a compact
/// canonical key of the lumped form); everything else is derived from it.
///
/// `repr(C)`, aligned to a cache line, with what the lazy greedy reads of
/// every candidate (the fingerprint, the small states and their divergences
/// for its first bound) in the first line.
#[derive(Clone, Debug)]
#[repr(C, align(64))]
pub struct Source {
    /// A hash of `(n_states, n_readings, class_of_reading, likelihood)`.
    fingerprint: u64,
    n_states: usize,
    /// `(state, atom)` for every state outside `big_atom`, increasing states.
    small: Vec<(u32, u32)>,
    /// Per entry of `small`: `D(P(· | s) ‖ P(· | big atom))` (empty without
    /// a divergence table).
    small_divergence: Vec<f64>,
    /// The atom with the most states (lowest index on ties).
    big_atom: u32,
    n_atoms: usize,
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
    /// Class -> multiplicity, as a float.
    class_mult: Vec<f64>,
    /// Atom-major likelihoods: `atom_likelihood[a * n_classes + c]`.
    atom_likelihood: Vec<f64>,
    /// `h` of each atom's states.
    atom_entropy: Vec<f64>,
    /// Whether every atom but `big_atom` holds exactly one state.
    small_singletons: bool,
    /// The exceptions of all classes, concatenated: class `c`'s are
    /// `exceptions[class_sums[c].start..class_sums[c].end]`, the pairs
    /// `(a, P(c | a) − λ_c)` for the atoms off its background `λ_c`.
    exceptions: Vec<(u32, f64)>,
    /// Per class: its background `λ_c` (the most common `P(c | a)` over the
    /// atoms, smallest on ties), its range of `exceptions` and whether their
    /// order is canonical (distinct `(δ, atom size)` keys, so that a plain
    /// sum in that order is order-independent).
    class_sums: Vec<ClassSum>,
    /// If every class is canonical with at most 2 exceptions: per class,
    /// `(λ_c, [(a, δ); 2])`, the exceptions in order, padded with `δ = 0`
    /// on the big atom (adding `0 · M ≥ 0` leaves a sum `≥ 0` unchanged).
    dense_classes: Option<Vec<DenseClass>>,
    /// Reference-major `D(P(· | a) ‖ P(· | r))` at `r * n_atoms + a`, empty
    /// above [`DIVERGENCE_MAX_ATOMS`] atoms (see `Source::divergence_to`).
    divergence: Vec<f64>,
    /// The lumped form, encoded injectively and compactly (equality).
    key: Vec<u8>,
}

/// The most atoms for which a [`Source`] keeps its table of divergences
/// between atoms (`n_atoms²` entries): a UAV has 10 atoms, a 5 × 5 view 26.
pub const DIVERGENCE_MAX_ATOMS: usize = 32;

impl PartialEq for Source {
    fn eq(&self, other: &Source) -> bool {
        // The lumped form is a deterministic function of the likelihood and
        // determines it (`likelihood[c][s] = atom_likelihood[state_atom[s]][c]`),
        // so comparing it is comparing the likelihood, in a fraction of the
        // bytes. Bitwise equality of the probabilities is `==` on them: they
        // lie in [0, 1] with -0.0 stored as 0.0.
        // The canonical key encodes the lumped form injectively, in a few
        // hundred bytes (one `memcmp`).
        self.fingerprint == other.fingerprint && self.key == other.key
    }
}

impl Source {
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
    pub(crate) fn state_atom(&self) -> &[u32] {
        &self.state_atom
    }

    /// Number of state atoms.
    pub(crate) fn n_atoms(&self) -> usize {
        self.n_atoms
    }

    /// Class multiplicities as floats (`multiplicity(c) as f64`).
    #[inline]
    pub(crate) fn class_multiplicities(&self) -> &[f64] {
        &self.class_mult
    }

    /// The atom with the most states (lowest index on ties): its belief mass
    /// is obtained by subtraction in [`crate::mi::JointReadings`].
    #[inline]
    pub(crate) fn big_atom(&self) -> usize {
        self.big_atom as usize
    }

    /// `(state, atom)` for every state outside [`big_atom`](Self::big_atom),
    /// in increasing state order.
    #[inline]
    pub(crate) fn small_states(&self) -> &[(u32, u32)] {
        &self.small
    }

    /// Atom-major likelihoods: entry `a * n_classes() + c` is `P(c | s)` for
    /// the states `s` of atom `a`.
    #[inline]
    pub(crate) fn atom_likelihood(&self) -> &[f64] {
        &self.atom_likelihood
    }

    /// `h(s)` for the states of each atom.
    #[inline]
    pub(crate) fn atom_entropy(&self) -> &[f64] {
        &self.atom_entropy
    }

    /// Whether every atom but [`big_atom`](Self::big_atom) holds exactly one
    /// state (true of a UAV: its in-view cells).
    #[inline]
    pub(crate) fn small_atoms_are_singletons(&self) -> bool {
        self.small_singletons
    }

    /// Every class's background, exception range and canonical flag, in
    /// class order.
    #[inline]
    pub(crate) fn class_sums(&self) -> &[ClassSum] {
        &self.class_sums
    }

    /// If every class's exceptions are canonical and at most 2: per class,
    /// `(λ_c, [(a, δ); 2])`, its exceptions in order padded with `(big
    /// atom, 0.0)` (a fixed-width form of [`class_sums`](Self::class_sums)).
    #[inline]
    pub(crate) fn dense_classes(&self) -> Option<&[DenseClass]> {
        self.dense_classes.as_deref()
    }

    /// `D(P(· | a) ‖ P(· | r))` in nats for every atom `a` (indexed by atom):
    /// the Kullback-Leibler divergence of atom `a`'s reading distribution from
    /// that of the reference atom `r`, `+∞` where `a` can give a reading that
    /// `r` cannot, `0` for `a = r`. Precomputed for sources with at most
    /// [`DIVERGENCE_MAX_ATOMS`] atoms (`None` beyond, or if `r` is out of
    /// range). [`crate::mi::mutual_information_bound`] uses it.
    #[inline]
    pub(crate) fn divergence_to(&self, r: usize) -> Option<&[f64]> {
        let n = self.n_atoms;
        self.divergence.get(r * n..(r + 1) * n)
    }

    /// [`divergence_to`](Self::divergence_to) the big atom, per entry of
    /// [`small_states`](Self::small_states) (the big atom's own entry is 0);
    /// empty if there is no table.
    #[inline]
    pub(crate) fn small_divergence_to_big(&self) -> &[f64] {
        &self.small_divergence
    }

    /// The exceptions of all classes, concatenated (see
    /// [`class_sums`](Self::class_sums)): `(a, P(c | a) − λ_c)` for the atoms
    /// `a` off class `c`'s background, sorted by `(P(c | a) − λ_c, |a|)`.
    #[inline]
    pub(crate) fn exceptions(&self) -> &[(u32, f64)] {
        &self.exceptions
    }

    /// A 64-bit hash of the likelihood: equal sources have equal
    /// fingerprints (confirm a match with `==`).
    #[inline]
    pub fn fingerprint(&self) -> u64 {
        self.fingerprint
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
        crate::rng::inverse_cdf_by(self.n_readings, u, |o| {
            self.likelihood[self.class_of(o) * self.n_states + s]
        })
    }
}

#[cfg(test)]
mod tests;
