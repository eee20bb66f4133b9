//! The identity of a [`Source`]: a 64-bit fingerprint of its likelihood (for
//! grouping identical sources in the lazy greedy, Algorithm 1 with one
//! evaluation per group) and the canonical key of its lumped form, compared
//! for equality.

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
pub(super) fn canonical_key(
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

/// A 64-bit mixing step (splitmix64's finaliser over an xor-rotate state).
#[inline]
fn mix(h: u64, x: u64) -> u64 {
    let mut z = (h.rotate_left(23) ^ x).wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// A hash of `(n_states, n_readings, class_of_reading, rows)`: equal
/// likelihoods, equal fingerprints.
pub(super) fn fingerprint(
    n_states: usize,
    n_readings: usize,
    class_of_reading: &[u32],
    rows: &[f64],
) -> u64 {
    let mut fingerprint = mix(n_states as u64, n_readings as u64);
    for &c in class_of_reading {
        fingerprint = mix(fingerprint, u64::from(c));
    }
    for &x in rows {
        fingerprint = mix(fingerprint, x.to_bits());
    }
    fingerprint
}
