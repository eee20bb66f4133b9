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
//!
//! Everything that does not depend on the belief is precomputed here, once:
//! the atom-major likelihood table, the biggest atom and the states outside
//! it (what [`crate::mi::JointReadings`] walks for every candidate of
//! Algorithm 1, line 5), per-atom entropies, the divergences between atoms
//! (for the lazy greedy's log-free bounds, [`crate::mi::mutual_information_bound`])
//! and a content fingerprint (for grouping identical sources in the lazy
//! greedy).

use std::collections::HashMap;

use crate::mi::Sum;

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
    /// Atom -> its lowest state.
    atom_rep: Vec<u32>,
    /// Atom-major likelihoods: `atom_likelihood[a * n_classes + c]`.
    atom_likelihood: Vec<f64>,
    /// `h` of each atom's states.
    atom_entropy: Vec<f64>,
    /// Whether every atom but `big_atom` holds exactly one state.
    small_singletons: bool,
    /// Per class: the most common `P(c | a)` over the atoms (the
    /// background; smallest value on ties).
    background: Vec<f64>,
    /// Per class `c`, `exceptions[exception_start[c]..exception_start[c + 1]]`
    /// lists `(a, P(c | a) − background[c])` for the atoms off the background.
    exception_start: Vec<u32>,
    exceptions: Vec<(u32, f64)>,
    /// Per class: whether its exceptions have distinct `(δ, atom size)` keys
    /// (then their canonical order makes a plain sum order-independent).
    canonical: Vec<bool>,
    /// The same per class, together (what an evaluation reads per class).
    class_sums: Vec<ClassSum>,
    /// If every class is canonical with at most 2 exceptions: per class,
    /// `(λ_c, [(a, δ); 2])`, the exceptions in order, padded with `δ = 0`
    /// on the big atom (adding `0 · M ≥ 0` leaves a sum `≥ 0` unchanged).
    dense_classes: Option<Vec<DenseClass>>,
    /// Reference-major `D(P(· | a) ‖ P(· | r))` at `r * n_atoms + a`, empty
    /// above [`DIVERGENCE_MAX_ATOMS`] atoms (see [`Source::divergence_to`]).
    divergence: Vec<f64>,
    /// The lumped form, encoded injectively and compactly (equality).
    key: Vec<u8>,
}

/// The most atoms for which a [`Source`] keeps its table of divergences
/// between atoms (`n_atoms²` entries): a UAV has 10 atoms, a 5 × 5 view 26.
pub const DIVERGENCE_MAX_ATOMS: usize = 32;

/// `D(P(· | a) ‖ P(· | r))` for every pair of atoms, reference-major (entry
/// `r * n_atoms + a`), from the atom-major likelihood table: `Σ_c m_c l_a
/// (ln l_a − ln l_r)` over the classes with `l_a = P(c | a) > 0`, `+∞` where
/// `P(c | r) = 0 < P(c | a)`, exactly `0` on the diagonal, never negative.
fn atom_divergences(atom_likelihood: &[f64], class_mult: &[f64], n_atoms: usize) -> Vec<f64> {
    let nc = class_mult.len();
    let logs: Vec<f64> = atom_likelihood.iter().map(|&l| l.ln()).collect();
    let mut table = vec![0.0; n_atoms * n_atoms];
    for r in 0..n_atoms {
        for a in 0..n_atoms {
            if a == r {
                continue;
            }
            let mut d = 0.0;
            for c in 0..nc {
                let l = atom_likelihood[a * nc + c];
                if l > 0.0 {
                    d += class_mult[c] * l * (logs[a * nc + c] - logs[r * nc + c]);
                }
            }
            table[r * n_atoms + a] = d.max(0.0);
        }
    }
    table
}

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

/// Appends `xs` to `out` in the narrowest of 1, 2 or 4 bytes per entry that
/// holds every value below `count` (the width is a function of `count`,
/// which the key records first, so the encoding is decodable).
fn push_narrow(out: &mut Vec<u8>, xs: impl Iterator<Item = u32>, count: usize) {
    if count <= 1 << 8 {
        out.extend(xs.map(|x| x as u8));
    } else if count <= 1 << 16 {
        xs.for_each(|x| out.extend_from_slice(&(x as u16).to_le_bytes()));
    } else {
        xs.for_each(|x| out.extend_from_slice(&x.to_le_bytes()));
    }
}

/// The canonical key of a lumped form: `n_states`, `n_readings`, the number
/// of classes, atoms and distinct likelihood values, the distinct values'
/// bits in increasing order, then `class_of_reading`, `state_atom` and the
/// atom-major table as indices into those values, each in the narrowest
/// width for its count. Every part can be read back, so two keys are equal
/// iff the lumped forms are, iff the likelihoods are.
fn canonical_key(
    n_states: usize,
    class_of_reading: &[u32],
    n_classes: usize,
    state_atom: &[u32],
    n_atoms: usize,
    atom_likelihood: &[f64],
) -> Vec<u8> {
    let mut values: Vec<u64> = atom_likelihood.iter().map(|x| x.to_bits()).collect();
    values.sort_unstable();
    values.dedup();
    let mut key = Vec::new();
    for x in [
        n_states,
        class_of_reading.len(),
        n_classes,
        n_atoms,
        values.len(),
    ] {
        key.extend_from_slice(&(x as u64).to_le_bytes());
    }
    for v in &values {
        key.extend_from_slice(&v.to_le_bytes());
    }
    push_narrow(&mut key, class_of_reading.iter().copied(), n_classes);
    push_narrow(&mut key, state_atom.iter().copied(), n_atoms);
    push_narrow(
        &mut key,
        atom_likelihood.iter().map(|x| {
            values
                .binary_search(&x.to_bits())
                .expect("a value of the table") as u32
        }),
        values.len(),
    );
    key
}

/// How to sum `p_c = λ_c P(o_A) + Σ δ_a M(a)` for one class `c`
/// ([`Source::class_sums`]): the background, the class's range of
/// [`Source::exceptions`] and whether their order is canonical.
#[derive(Clone, Copy, Debug)]
pub struct ClassSum {
    /// `λ_c` ([`Source::class_background`]).
    pub background: f64,
    /// `class_exceptions(c)` is `exceptions()[start..end]`.
    pub start: u32,
    /// See `start`.
    pub end: u32,
    /// [`Source::class_exceptions_canonical`].
    pub canonical: bool,
}

/// One class in fixed-width form ([`Source::dense_classes`]): `λ_c` and its
/// (at most 2) exceptions `(a, δ)` in canonical order, padded with
/// `(big atom, 0.0)`.
pub type DenseClass = (f64, [(u32, f64); 2]);

/// A 64-bit mixing step (splitmix64's finaliser over an xor-rotate state).
#[inline]
fn mix(h: u64, x: u64) -> u64 {
    let mut z = (h.rotate_left(23) ^ x).wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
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
        // h(s) = -Σ_c m_c l ln l, summed compensated over the terms sorted by
        // value: the same multiset of terms gives the same bits whatever the
        // class order, so mirror-image sources get permuted, equal entropies.
        let mut terms: Vec<f64> = Vec::with_capacity(n_classes);
        let entropy_given_state: Vec<f64> = (0..n_states)
            .map(|s| {
                terms.clear();
                for (c, members) in readings_of_class.iter().enumerate() {
                    let l = rows[c * n_states + s];
                    if l > 0.0 {
                        terms.push(-(members.len() as f64 * l * l.ln()));
                    }
                }
                terms.sort_unstable_by(f64::total_cmp);
                let mut h = Sum::default();
                terms.iter().for_each(|&t| h.add(t));
                h.value()
            })
            .collect();
        let mut atoms: HashMap<Vec<u64>, u32> = HashMap::new();
        let mut atom_rep: Vec<u32> = Vec::new();
        let mut atom_size: Vec<usize> = Vec::new();
        let state_atom: Vec<u32> = (0..n_states)
            .map(|s| {
                let key: Vec<u64> = (0..n_classes)
                    .map(|c| rows[c * n_states + s].to_bits())
                    .collect();
                let next = atoms.len() as u32;
                let a = *atoms.entry(key).or_insert(next);
                if a == next {
                    atom_rep.push(s as u32);
                    atom_size.push(0);
                }
                atom_size[a as usize] += 1;
                a
            })
            .collect();
        let mut big = 0;
        for (a, &n) in atom_size.iter().enumerate() {
            if n > atom_size[big] {
                big = a;
            }
        }
        let small: Vec<(u32, u32)> = state_atom
            .iter()
            .enumerate()
            .filter(|&(_, &a)| a as usize != big)
            .map(|(s, &a)| (s as u32, a))
            .collect();
        let mut atom_likelihood = Vec::with_capacity(atom_rep.len() * n_classes);
        for &s in &atom_rep {
            atom_likelihood.extend((0..n_classes).map(|c| rows[c * n_states + s as usize]));
        }
        let atom_entropy = atom_rep
            .iter()
            .map(|&s| entropy_given_state[s as usize])
            .collect();
        let class_mult: Vec<f64> = readings_of_class.iter().map(|r| r.len() as f64).collect();
        let small_singletons = atom_size
            .iter()
            .enumerate()
            .all(|(a, &n)| a == big || n == 1);
        let n_atoms = atom_rep.len();
        let mut background = Vec::with_capacity(n_classes);
        let mut exception_start = Vec::with_capacity(n_classes + 1);
        let mut exceptions = Vec::new();
        let mut canonical = Vec::with_capacity(n_classes);
        let mut column: Vec<f64> = Vec::with_capacity(n_atoms);
        for c in 0..n_classes {
            let l = |a: usize| atom_likelihood[a * n_classes + c];
            column.clear();
            column.extend((0..n_atoms).map(l));
            column.sort_unstable_by(f64::total_cmp);
            // The longest run of equal values, the first (smallest) on ties:
            // a choice that does not depend on the order of the atoms.
            let (mut mode, mut best, mut run) = (column[0], 0, 0);
            for (i, &x) in column.iter().enumerate() {
                run = if i > 0 && x == column[i - 1] {
                    run + 1
                } else {
                    1
                };
                if run > best {
                    best = run;
                    mode = x;
                }
            }
            background.push(mode);
            let start = exceptions.len();
            exception_start.push(start as u32);
            exceptions.extend(
                (0..n_atoms)
                    .filter(|&a| l(a) != mode)
                    .map(|a| (a as u32, l(a) - mode)),
            );
            // A canonical order, by (δ, atom size): if no two exceptions share
            // a key, a mirror-image source lists its exceptions in the same
            // order, and a plain sum in that order gives the same bits.
            let key = |&(a, d): &(u32, f64)| (d, atom_size[a as usize]);
            let list = &mut exceptions[start..];
            list.sort_by(|x, y| {
                let (kx, ky) = (key(x), key(y));
                kx.0.total_cmp(&ky.0).then(kx.1.cmp(&ky.1))
            });
            canonical.push(list.windows(2).all(|w| {
                let (kx, ky) = (key(&w[0]), key(&w[1]));
                kx.0 != ky.0 || kx.1 != ky.1
            }));
        }
        exception_start.push(exceptions.len() as u32);
        let class_sums = (0..n_classes)
            .map(|c| ClassSum {
                background: background[c],
                start: exception_start[c],
                end: exception_start[c + 1],
                canonical: canonical[c],
            })
            .collect();
        let dense_classes = (canonical.iter().all(|&c| c)
            && (0..n_classes).all(|c| exception_start[c + 1] - exception_start[c] <= 2))
        .then(|| {
            (0..n_classes)
                .map(|c| {
                    let mut row = [(big as u32, 0.0); 2];
                    let list =
                        &exceptions[exception_start[c] as usize..exception_start[c + 1] as usize];
                    row[..list.len()].copy_from_slice(list);
                    (background[c], row)
                })
                .collect()
        });
        let divergence = if n_atoms <= DIVERGENCE_MAX_ATOMS {
            atom_divergences(&atom_likelihood, &class_mult, n_atoms)
        } else {
            Vec::new()
        };
        let small_divergence = if divergence.is_empty() {
            Vec::new()
        } else {
            small
                .iter()
                .map(|&(_, a)| divergence[big * n_atoms + a as usize])
                .collect()
        };
        let mut fingerprint = mix(n_states as u64, n_readings as u64);
        for &c in &class_of_reading {
            fingerprint = mix(fingerprint, u64::from(c));
        }
        for &x in &rows {
            fingerprint = mix(fingerprint, x.to_bits());
        }
        let key = canonical_key(
            n_states,
            &class_of_reading,
            n_classes,
            &state_atom,
            atom_rep.len(),
            &atom_likelihood,
        );
        Ok(Source {
            key,
            n_states,
            n_readings,
            class_of_reading,
            readings_of_class,
            likelihood: rows,
            entropy_given_state,
            state_atom,
            n_atoms: atoms.len(),
            class_mult,
            atom_rep,
            big_atom: big as u32,
            small,
            atom_likelihood,
            atom_entropy,
            small_singletons,
            background,
            exception_start,
            exceptions,
            canonical,
            class_sums,
            dense_classes,
            divergence,
            small_divergence,
            fingerprint,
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

    /// Class multiplicities as floats (`multiplicity(c) as f64`).
    #[inline]
    pub fn class_multiplicities(&self) -> &[f64] {
        &self.class_mult
    }

    /// The lowest state of each atom.
    #[inline]
    pub fn atom_representatives(&self) -> &[u32] {
        &self.atom_rep
    }

    /// The atom with the most states (lowest index on ties): its belief mass
    /// is obtained by subtraction in [`crate::mi::JointReadings`].
    #[inline]
    pub fn big_atom(&self) -> usize {
        self.big_atom as usize
    }

    /// `(state, atom)` for every state outside [`big_atom`](Self::big_atom),
    /// in increasing state order.
    #[inline]
    pub fn small_states(&self) -> &[(u32, u32)] {
        &self.small
    }

    /// Atom-major likelihoods: entry `a * n_classes() + c` is `P(c | s)` for
    /// the states `s` of atom `a`.
    #[inline]
    pub fn atom_likelihood(&self) -> &[f64] {
        &self.atom_likelihood
    }

    /// `h(s)` for the states of each atom.
    #[inline]
    pub fn atom_entropy(&self) -> &[f64] {
        &self.atom_entropy
    }

    /// Whether every atom but [`big_atom`](Self::big_atom) holds exactly one
    /// state (true of a UAV: its in-view cells).
    #[inline]
    pub fn small_atoms_are_singletons(&self) -> bool {
        self.small_singletons
    }

    /// Per class `c`: the background `λ_c`, the most common value of
    /// `P(c | a)` over the atoms (smallest on ties), so that
    /// `Σ_a P(c | a) M(a) = λ_c Σ_a M(a) + Σ_{exceptions} δ_a M(a)`.
    #[inline]
    pub fn class_background(&self) -> &[f64] {
        &self.background
    }

    /// The atoms of class `c` off its background, as
    /// `(a, P(c | a) − λ_c)`, sorted by `(P(c | a) − λ_c, |a|)`.
    #[inline]
    pub fn class_exceptions(&self, c: usize) -> &[(u32, f64)] {
        let (start, end) = (self.exception_start[c], self.exception_start[c + 1]);
        &self.exceptions[start as usize..end as usize]
    }

    /// Every class's background, exception range and canonical flag, in
    /// class order.
    #[inline]
    pub fn class_sums(&self) -> &[ClassSum] {
        &self.class_sums
    }

    /// If every class's exceptions are canonical and at most 2: per class,
    /// `(λ_c, [(a, δ); 2])`, its exceptions in order padded with `(big
    /// atom, 0.0)` (a fixed-width form of [`class_sums`](Self::class_sums)).
    #[inline]
    pub fn dense_classes(&self) -> Option<&[DenseClass]> {
        self.dense_classes.as_deref()
    }

    /// `D(P(· | a) ‖ P(· | r))` in nats for every atom `a` (indexed by atom):
    /// the Kullback-Leibler divergence of atom `a`'s reading distribution from
    /// that of the reference atom `r`, `+∞` where `a` can give a reading that
    /// `r` cannot, `0` for `a = r`. Precomputed for sources with at most
    /// [`DIVERGENCE_MAX_ATOMS`] atoms (`None` beyond, or if `r` is out of
    /// range). [`crate::mi::mutual_information_bound`] uses it.
    #[inline]
    pub fn divergence_to(&self, r: usize) -> Option<&[f64]> {
        let n = self.n_atoms;
        self.divergence.get(r * n..(r + 1) * n)
    }

    /// [`divergence_to`](Self::divergence_to) the big atom, per entry of
    /// [`small_states`](Self::small_states) (the big atom's own entry is 0);
    /// empty if there is no table.
    #[inline]
    pub fn small_divergence_to_big(&self) -> &[f64] {
        &self.small_divergence
    }

    /// The exceptions of all classes, concatenated (see
    /// [`class_sums`](Self::class_sums)).
    #[inline]
    pub fn exceptions(&self) -> &[(u32, f64)] {
        &self.exceptions
    }

    /// Whether the exceptions of class `c` have pairwise distinct
    /// `(P(c | a) − λ_c, |a|)`: then summing them in their (canonical) order
    /// gives the same bits for a mirror-image source, with no compensation.
    #[inline]
    pub fn class_exceptions_canonical(&self, c: usize) -> bool {
        self.canonical[c]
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
    fn equality_is_equality_of_the_likelihood() {
        let rows = vec![vec![0.5, 0.1, 0.1], vec![0.5, 0.9, 0.9]];
        let a = Source::from_rows(&rows).unwrap();
        let b = Source::from_rows(&rows).unwrap();
        assert_eq!(a, b);
        // One entry off by an ulp; the readings swapped; the states permuted.
        let ulp = |x: f64| f64::from_bits(x.to_bits() + 1);
        let nudged = vec![vec![0.5, ulp(0.1), 0.1], vec![0.5, 0.9, 0.9]];
        let swapped = vec![rows[1].clone(), rows[0].clone()];
        let permuted = vec![vec![0.1, 0.5, 0.1], vec![0.9, 0.5, 0.9]];
        for other in [nudged, swapped, permuted] {
            // (The nudged column sums to 1 within the 1e-9 tolerance.)
            let c = Source::from_fn(2, 3, |o, s| other[o][s]).unwrap();
            assert_ne!(a, c);
        }
        // Many atoms and classes (two-byte indices) still compare exactly.
        let n = 300;
        let big = |shift: usize| {
            Source::from_fn(n, n, |o, s| if (s + shift) % n == o { 1.0 } else { 0.0 }).unwrap()
        };
        assert_eq!(big(0), big(0));
        assert_ne!(big(0), big(1));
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
