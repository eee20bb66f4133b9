//! [`Source::from_fn`]: a likelihood `P(ω | s)` lumped into reading classes
//! and state atoms (exactly, by equality of `f64`s), with everything an
//! evaluation of `f` needs that does not depend on the belief (Assumption 1:
//! one source's likelihood, whatever the others'). Each step is a function.

use rustc_hash::FxHashMap;

use super::divergence::atom_divergences;
use super::key::{canonical_key, fingerprint};
use super::sums::ClassSums;
use super::{DIVERGENCE_MAX_ATOMS, Source, SourceError};
use crate::fastmath::Sum;

/// Readings with identical rows `P(ω | ·)`, lumped.
struct ReadingClasses {
    /// Reading -> class.
    class_of_reading: Vec<u32>,
    /// Class -> its readings, in increasing order.
    readings_of_class: Vec<Vec<u32>>,
    /// Class-major rows: `rows[c * n_states + s] = P(ω | s)`.
    rows: Vec<f64>,
}

/// States with identical columns `P(· | s)`, lumped.
struct StateAtoms {
    /// State -> atom.
    state_atom: Vec<u32>,
    /// Atom -> its lowest state.
    atom_rep: Vec<u32>,
    /// Atom -> its number of states.
    atom_size: Vec<usize>,
    /// The atom with the most states (lowest index on ties).
    big: usize,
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
        let classes = lump_readings(n_readings, n_states, likelihood)?;
        let n_classes = classes.readings_of_class.len();
        let entropy_given_state = entropy_given_state(&classes, n_states);
        let atoms = lump_states(&classes.rows, n_classes, n_states);
        let big = atoms.big;
        let n_atoms = atoms.atom_rep.len();
        let tables = AtomTables::new(&classes, &atoms, &entropy_given_state, n_states);
        let class_mult: Vec<f64> = classes
            .readings_of_class
            .iter()
            .map(|r| r.len() as f64)
            .collect();
        let sums = ClassSums::new(&tables.atom_likelihood, &atoms.atom_size, n_classes, big);
        let (divergence, small_divergence) = divergence_tables(
            &tables.atom_likelihood,
            &class_mult,
            n_atoms,
            &tables.small,
            big,
        );
        let fingerprint = fingerprint(
            n_states,
            n_readings,
            &classes.class_of_reading,
            &classes.rows,
        );
        let key = canonical_key(
            n_states,
            &classes.class_of_reading,
            n_classes,
            &atoms.state_atom,
            n_atoms,
            &tables.atom_likelihood,
        );
        Ok(Source {
            key,
            n_states,
            n_readings,
            class_of_reading: classes.class_of_reading,
            readings_of_class: classes.readings_of_class,
            likelihood: classes.rows,
            entropy_given_state,
            state_atom: atoms.state_atom,
            n_atoms,
            class_mult,
            big_atom: big as u32,
            small: tables.small,
            atom_likelihood: tables.atom_likelihood,
            atom_entropy: tables.atom_entropy,
            small_singletons: tables.small_singletons,
            exceptions: sums.exceptions,
            class_sums: sums.class_sums,
            dense_classes: sums.dense_classes,
            divergence,
            small_divergence,
            fingerprint,
        })
    }
}

/// The atom-major tables of a lumped source (see the fields of [`Source`]).
struct AtomTables {
    small: Vec<(u32, u32)>,
    atom_likelihood: Vec<f64>,
    atom_entropy: Vec<f64>,
    small_singletons: bool,
}

impl AtomTables {
    fn new(
        classes: &ReadingClasses,
        atoms: &StateAtoms,
        entropy_given_state: &[f64],
        n_states: usize,
    ) -> AtomTables {
        let (big, n_classes) = (atoms.big, classes.readings_of_class.len());
        let small: Vec<(u32, u32)> = atoms
            .state_atom
            .iter()
            .enumerate()
            .filter(|&(_, &a)| a as usize != big)
            .map(|(s, &a)| (s as u32, a))
            .collect();
        let mut atom_likelihood = Vec::with_capacity(atoms.atom_rep.len() * n_classes);
        for &s in &atoms.atom_rep {
            atom_likelihood.extend((0..n_classes).map(|c| classes.rows[c * n_states + s as usize]));
        }
        let atom_entropy = atoms
            .atom_rep
            .iter()
            .map(|&s| entropy_given_state[s as usize])
            .collect();
        let small_singletons = atoms
            .atom_size
            .iter()
            .enumerate()
            .all(|(a, &n)| a == big || n == 1);
        AtomTables {
            small,
            atom_likelihood,
            atom_entropy,
            small_singletons,
        }
    }
}

/// The divergences between atoms (empty above [`DIVERGENCE_MAX_ATOMS`]
/// atoms) and, per small state, its atom's divergence to the big atom.
fn divergence_tables(
    atom_likelihood: &[f64],
    class_mult: &[f64],
    n_atoms: usize,
    small: &[(u32, u32)],
    big: usize,
) -> (Vec<f64>, Vec<f64>) {
    let divergence = if n_atoms <= DIVERGENCE_MAX_ATOMS {
        atom_divergences(atom_likelihood, class_mult, n_atoms)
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
    (divergence, small_divergence)
}

/// Reads every entry of the likelihood once, checks it is a probability and
/// that every column sums to 1, and lumps readings with identical rows into
/// classes (numbered in order of first appearance).
fn lump_readings(
    n_readings: usize,
    n_states: usize,
    likelihood: impl Fn(usize, usize) -> f64,
) -> Result<ReadingClasses, SourceError> {
    let mut column_sum = vec![0.0; n_states];
    let mut classes: FxHashMap<Vec<u64>, u32> = FxHashMap::default();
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
    Ok(ReadingClasses {
        class_of_reading,
        readings_of_class,
        rows,
    })
}

/// `h(s) = -Σ_c m_c l ln l` for every state, summed compensated over the
/// terms sorted by value: the same multiset of terms gives the same bits
/// whatever the class order, so mirror-image sources get permuted, equal
/// entropies.
fn entropy_given_state(classes: &ReadingClasses, n_states: usize) -> Vec<f64> {
    let mut terms: Vec<f64> = Vec::with_capacity(classes.readings_of_class.len());
    (0..n_states)
        .map(|s| {
            terms.clear();
            for (c, members) in classes.readings_of_class.iter().enumerate() {
                let l = classes.rows[c * n_states + s];
                if l > 0.0 {
                    terms.push(-(members.len() as f64 * l * l.ln()));
                }
            }
            terms.sort_unstable_by(f64::total_cmp);
            let mut h = Sum::default();
            terms.iter().for_each(|&t| h.add(t));
            h.value()
        })
        .collect()
}

/// Lumps states with identical columns of the class-major `rows` into atoms
/// (numbered in order of first appearance) and finds the biggest.
fn lump_states(rows: &[f64], n_classes: usize, n_states: usize) -> StateAtoms {
    let mut atoms: FxHashMap<Vec<u64>, u32> = FxHashMap::default();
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
    StateAtoms {
        state_atom,
        atom_rep,
        atom_size,
        big,
    }
}
