//! The exact `H(ω^ι)` of a set (equations 5 to 7) by a depth-first walk
//! over its joint reading classes and joint atoms: what
//! [`super::mutual_information`] computes for a whole set at once.

use std::collections::HashMap;

use crate::source::Source;

/// `Σ_s b(s) h_i(s) = H(ω^i | s)` for one source (`b.len() == n_states`).
pub(super) fn expected_noise(b: &[f64], src: &Source) -> f64 {
    b.iter()
        .zip(src.entropy_given_state())
        .filter(|&(&bs, _)| bs > 0.0)
        .map(|(&bs, &h)| bs * h)
        .sum()
}

/// Maps pairs `(coarse id, atom)` to dense new ids, in order of first
/// appearance: the refinement of one partition of the states by another.
pub(super) struct Refiner {
    pub(super) dense: Vec<u32>,
    pub(super) sparse: HashMap<(u32, u32), u32>,
    pub(super) width: usize,
    pub(super) use_dense: bool,
    pub(super) next: u32,
}

impl Refiner {
    /// Dense table up to this many cells, a hash map beyond.
    const DENSE_LIMIT: usize = 1 << 16;

    pub(super) fn new(n_coarse: usize, n_atoms: usize) -> Self {
        let cells = n_coarse.saturating_mul(n_atoms);
        let use_dense = cells <= Self::DENSE_LIMIT;
        Refiner {
            dense: if use_dense {
                vec![u32::MAX; cells]
            } else {
                Vec::new()
            },
            sparse: HashMap::new(),
            width: n_atoms,
            use_dense,
            next: 0,
        }
    }

    pub(super) fn id(&mut self, coarse: u32, atom: u32) -> u32 {
        let next = self.next;
        let id = if self.use_dense {
            let cell = &mut self.dense[coarse as usize * self.width + atom as usize];
            if *cell == u32::MAX {
                *cell = next;
            }
            *cell
        } else {
            *self.sparse.entry((coarse, atom)).or_insert(next)
        };
        if id == next {
            self.next += 1;
        }
        id
    }
}

/// The joint atoms of sources `d..k` at each depth `d` of the walk.
pub(super) struct Level {
    /// A representative state of each atom (for likelihood look-ups).
    pub(super) rep: Vec<u32>,
    /// The atom of depth `d + 1` that each atom of depth `d` lies in (empty at
    /// the last depth).
    pub(super) parent: Vec<u32>,
}

/// `H(ω^ι) = −Σ_o P(o) ln P(o)` over the joint reading classes.
pub(super) fn joint_reading_entropy(b: &[f64], sources: &[&Source]) -> f64 {
    let support: Vec<usize> = (0..b.len()).filter(|&s| b[s] > 0.0).collect();
    let k = sources.len();
    // Suffix partitions, from the last source back: `ids[s]` is the atom of
    // state `support[s]` with respect to sources `d..k`.
    let mut levels: Vec<Level> = Vec::with_capacity(k);
    let mut ids: Vec<u32> = vec![0; support.len()];
    let mut n_ids = 1usize;
    for d in (0..k).rev() {
        let atoms = sources[d].state_atom();
        let mut refiner = Refiner::new(n_ids, sources[d].n_atoms());
        let mut rep = Vec::new();
        let mut parent = Vec::new();
        for (x, &s) in ids.iter_mut().zip(&support) {
            let id = refiner.id(*x, atoms[s]);
            if id as usize == rep.len() {
                rep.push(s as u32);
                parent.push(*x);
            }
            *x = id;
        }
        if d == k - 1 {
            parent.clear();
        }
        n_ids = rep.len();
        levels.push(Level { rep, parent });
    }
    levels.reverse();
    let mut q0 = vec![0.0; n_ids];
    for (&id, &s) in ids.iter().zip(&support) {
        q0[id as usize] += b[s];
    }
    let mut scratch: Vec<Vec<f64>> = levels[1..].iter().map(|l| vec![0.0; l.rep.len()]).collect();
    let mut h = 0.0;
    walk(sources, &levels, &mut scratch, 0, &q0, 1.0, &mut h);
    h
}

/// Depth `d` of the walk: `q` is `b(s) Π_{i<d} P(o_i | s)` summed over the
/// atoms of depth `d`, `mult` the product of the chosen classes'
/// multiplicities; `scratch[0]` is the buffer for depth `d + 1`, the rest for
/// deeper ones.
pub(super) fn walk(
    sources: &[&Source],
    levels: &[Level],
    scratch: &mut [Vec<f64>],
    d: usize,
    q: &[f64],
    mult: f64,
    h: &mut f64,
) {
    let src = sources[d];
    let level = &levels[d];
    let Some((q_next, deeper)) = scratch.split_first_mut().filter(|_| d + 1 < sources.len()) else {
        // Last source: the leaves are the joint reading classes.
        for c in 0..src.n_classes() {
            let l = src.class_likelihood(c);
            let p: f64 = q
                .iter()
                .zip(&level.rep)
                .map(|(&x, &s)| x * l[s as usize])
                .sum();
            if p > 0.0 {
                *h -= mult * src.multiplicity(c) as f64 * p * p.ln();
            }
        }
        return;
    };
    for c in 0..src.n_classes() {
        let l = src.class_likelihood(c);
        q_next.fill(0.0);
        let mut any = false;
        for ((&x, &s), &parent) in q.iter().zip(&level.rep).zip(&level.parent) {
            let v = x * l[s as usize];
            if v > 0.0 {
                q_next[parent as usize] += v;
                any = true;
            }
        }
        if any {
            let m = mult * src.multiplicity(c) as f64;
            walk(sources, levels, deeper, d + 1, q_next, m, h);
        }
    }
}
