//! Exact mutual information between the state and a set of sources
//! (equations 5 to 7).
//!
//! For a set `ι` of sources that are conditionally independent given the
//! state (Assumption 1),
//!
//! ```text
//! f(ι) = I(s; ω^ι) = H(ω^ι) − H(ω^ι | s),        H(s | ω^ι) = H(b) − f(ι)   (eq. 5, 6)
//! H(ω^ι | s) = Σ_s b(s) Σ_{i∈ι} h_i(s),          h_i(s) = H(ω^i | s)
//! H(ω^ι)     = −Σ_{o_1..o_k} P(o) ln P(o),       P(o) = Σ_s b(s) Π_i P(o_i | s)
//! ```
//!
//! `H(ω^ι | s)` is cheap; `H(ω^ι)` sums over every joint reading, which is
//! exponential in `k = |ι|`. It is computed exactly, with no approximation, by
//! a depth-first walk over joint reading *classes* (see [`crate::source`])
//! weighted by the product of their multiplicities, over *joint atoms*
//! (states that every remaining source sees alike are merged, their beliefs
//! summed), skipping zero-belief states and zero-probability branches.
//!
//! [`JointReadings`] is the incremental form used by the selection policies
//! ([`crate::select`]): it keeps the joint classes of a chosen set `A` so that
//! `f(A ∪ {j})` costs one pass over those classes for each candidate `j`.
//!
//! All entropies are in nats. [`crate::textbook::mi`] is the literal
//! enumeration of equation (7) that the tests compare against.

use std::collections::HashMap;

pub use crate::belief::entropy;
use crate::source::Source;

/// `f(ι) = I(s; ω^ι) = H(ω^ι) − H(ω^ι | s)` (equations 5 and 6), exact, in
/// nats, for conditionally independent sources (Assumption 1).
///
/// `b` is the belief over the states (entries ≥ 0 summing to 1). The empty
/// set gives 0. Rounding can make the difference a tiny negative number; it is
/// clamped to 0, so the result is never negative. Returns NaN if a source's
/// state count differs from `b.len()`.
pub fn mutual_information(b: &[f64], sources: &[&Source]) -> f64 {
    if sources.iter().any(|src| src.n_states() != b.len()) {
        return f64::NAN;
    }
    if sources.is_empty() {
        return 0.0;
    }
    let noise: f64 = sources.iter().map(|src| expected_noise(b, src)).sum();
    (joint_reading_entropy(b, sources) - noise).max(0.0)
}

/// `H(s | ω^ι) = H(b) − f(ι)`: the expected entropy of the belief after the
/// readings of `ι` (equation 7), never negative. NaN on a size mismatch, as
/// for [`mutual_information`].
pub fn conditional_entropy(b: &[f64], sources: &[&Source]) -> f64 {
    (entropy(b) - mutual_information(b, sources)).max(0.0)
}

/// `Σ_s b(s) h_i(s) = H(ω^i | s)` for one source (`b.len() == n_states`).
fn expected_noise(b: &[f64], src: &Source) -> f64 {
    b.iter()
        .zip(src.entropy_given_state())
        .filter(|&(&bs, _)| bs > 0.0)
        .map(|(&bs, &h)| bs * h)
        .sum()
}

/// Maps pairs `(coarse id, atom)` to dense new ids, in order of first
/// appearance: the refinement of one partition of the states by another.
struct Refiner {
    dense: Vec<u32>,
    sparse: HashMap<(u32, u32), u32>,
    width: usize,
    use_dense: bool,
    next: u32,
}

impl Refiner {
    /// Dense table up to this many cells, a hash map beyond.
    const DENSE_LIMIT: usize = 1 << 16;

    fn new(n_coarse: usize, n_atoms: usize) -> Self {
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

    fn id(&mut self, coarse: u32, atom: u32) -> u32 {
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
struct Level {
    /// A representative state of each atom (for likelihood look-ups).
    rep: Vec<u32>,
    /// The atom of depth `d + 1` that each atom of depth `d` lies in (empty at
    /// the last depth).
    parent: Vec<u32>,
}

/// `H(ω^ι) = −Σ_o P(o) ln P(o)` over the joint reading classes.
fn joint_reading_entropy(b: &[f64], sources: &[&Source]) -> f64 {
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
fn walk(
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

/// The joint reading classes of a chosen set `A`, for evaluating
/// `f(A ∪ {j})` for many candidates `j` (the inner step of Algorithm 1,
/// line 5).
///
/// For every joint reading class `o_A` of `A` with nonzero probability it
/// keeps the unnormalised posterior `q_{o_A}(s) = b(s) Π_{i∈A} P(o_i | s)`
/// over the states of nonzero belief, its multiplicity (the product of the
/// classes' multiplicities) and its mass `P(o_A)`. Then
///
/// ```text
/// f(A ∪ {j}) = −Σ_{o_A} Σ_{c ∈ classes(j)} m_{o_A} m_c p ln p − Σ_s b(s) (h_A(s) + h_j(s)),
/// p = Σ_s q_{o_A}(s) P(c | s),
/// ```
///
/// where the inner sum runs over `j`'s state atoms (the atom holding the most
/// states gets its mass by subtraction from `P(o_A)`). Sums are compensated,
/// so the value hardly depends on the order of states, atoms or classes:
/// candidates that are equal up to a symmetry of the belief get equal
/// values. One evaluation costs
/// about `|classes(A)| × (|S| + |classes(j)| × |atoms(j)|)`.
///
/// The result depends only on `b`, the sources pushed so far (in order) and
/// the likelihood of `j`, so two policies that push the same sources get
/// bit-identical values; candidates with equal [`Source`]s get equal values.
#[derive(Clone, Debug)]
pub struct JointReadings {
    n_states: usize,
    /// States with `b(s) > 0`.
    support: Vec<u32>,
    /// `b` over `support`.
    b: Vec<f64>,
    /// Class-major `q_{o_A}` over `support`.
    q: Vec<f64>,
    /// `m_{o_A}`.
    mult: Vec<f64>,
    /// `P(o_A) = Σ_s q_{o_A}(s)`.
    mass: Vec<f64>,
    /// `H(ω^A | s)`.
    noise: f64,
    /// `f(A)`.
    value: f64,
    /// `|A|`.
    len: usize,
}

/// A compensated sum (Knuth's two-sum): about twice the working precision,
/// so that the same terms summed in another order round to the same value
/// (in all but astronomically rare cases). This is what makes mathematically
/// tied candidates, such as UAVs with mirror-image views under a uniform
/// belief, tie exactly, so that the lowest index wins.
#[derive(Clone, Copy, Debug, Default)]
struct Sum {
    hi: f64,
    lo: f64,
}

impl Sum {
    #[inline]
    fn add(&mut self, x: f64) {
        let s = self.hi + x;
        let bp = s - self.hi;
        self.lo += (self.hi - (s - bp)) + (x - bp);
        self.hi = s;
    }

    #[inline]
    fn value(self) -> f64 {
        self.hi + self.lo
    }
}

/// One candidate's likelihood restricted to the support, by atom: what
/// [`JointReadings::value_with`] needs of it, built once per belief.
#[derive(Clone, Debug)]
pub struct Compact {
    /// Number of atoms present in the support.
    n_atoms: usize,
    /// The atom holding the most support states (mass by subtraction).
    big: usize,
    /// `(support position, atom)` for the states outside `big`.
    small: Vec<(u32, u32)>,
    /// Atom-major `P(c | atom)`.
    l: Vec<f64>,
    /// `Σ_s b(s) h_j(s)`.
    noise: f64,
}

impl JointReadings {
    /// The empty set `A = ∅` for belief `b`: one class, `q = b`, `f(∅) = 0`.
    pub fn new(b: &[f64]) -> Self {
        let support: Vec<u32> = (0..b.len())
            .filter(|&s| b[s] > 0.0)
            .map(|s| s as u32)
            .collect();
        let bs: Vec<f64> = support.iter().map(|&s| b[s as usize]).collect();
        let mass = bs.iter().sum();
        JointReadings {
            n_states: b.len(),
            support,
            q: bs.clone(),
            b: bs,
            mult: vec![1.0],
            mass: vec![mass],
            noise: 0.0,
            value: 0.0,
            len: 0,
        }
    }

    /// `f(A)`: the value of the sources pushed so far.
    pub fn value(&self) -> f64 {
        self.value
    }

    /// `|A|`: how many sources were pushed.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether `A` is empty.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The number of joint reading classes of `A` with nonzero probability.
    pub fn n_classes(&self) -> usize {
        self.mult.len()
    }

    /// The candidate data that [`JointReadings::value_with_compact`] uses: it
    /// depends on the belief's support and the source only, so it can be
    /// built once and reused for every set `A`.
    pub fn compact(&self, src: &Source) -> Compact {
        let atoms = src.state_atom();
        // Source atom -> local atom, in order of first appearance.
        let mut local = vec![u32::MAX; src.n_atoms()];
        let mut rep: Vec<usize> = Vec::new();
        let mut count: Vec<usize> = Vec::new();
        let mut atom_of: Vec<u32> = Vec::with_capacity(self.support.len());
        for &s in &self.support {
            let a = &mut local[atoms[s as usize] as usize];
            if *a == u32::MAX {
                *a = rep.len() as u32;
                rep.push(s as usize);
                count.push(0);
            }
            count[*a as usize] += 1;
            atom_of.push(*a);
        }
        let mut big = 0;
        for (a, &n) in count.iter().enumerate() {
            if n > count[big] {
                big = a;
            }
        }
        let small = atom_of
            .iter()
            .enumerate()
            .filter(|&(_, &a)| a as usize != big)
            .map(|(x, &a)| (x as u32, a))
            .collect();
        let n_atoms = rep.len();
        let mut l = Vec::with_capacity(src.n_classes() * n_atoms);
        for &s in &rep {
            l.extend((0..src.n_classes()).map(|c| src.class_likelihood(c)[s]));
        }
        let h = src.entropy_given_state();
        let mut noise = Sum::default();
        for (&s, &bs) in self.support.iter().zip(&self.b) {
            noise.add(bs * h[s as usize]);
        }
        let noise = noise.value();
        Compact {
            n_atoms,
            big,
            small,
            l,
            noise,
        }
    }

    /// `f(A ∪ {src})`, never negative. NaN if `src` has a different number of
    /// states than the belief.
    pub fn value_with(&self, src: &Source) -> f64 {
        if src.n_states() != self.n_states {
            return f64::NAN;
        }
        if self.support.is_empty() {
            return 0.0;
        }
        self.value_with_compact(src, &self.compact(src))
    }

    /// [`value_with`](Self::value_with) with `cj = self.compact(src)` built
    /// beforehand (bit-identical result).
    pub fn value_with_compact(&self, src: &Source, cj: &Compact) -> f64 {
        if src.n_states() != self.n_states {
            return f64::NAN;
        }
        if self.support.is_empty() {
            return 0.0;
        }
        let ns = self.support.len();
        let mut m = vec![Sum::default(); cj.n_atoms];
        let mut mx = vec![0.0; cj.n_atoms];
        let n_classes = src.n_classes();
        let mut p = vec![0.0; n_classes];
        let mut h = Sum::default();
        for (o, (&mult, &mass)) in self.mult.iter().zip(&self.mass).enumerate() {
            let q = &self.q[o * ns..(o + 1) * ns];
            m.fill(Sum::default());
            let mut small = Sum::default();
            for &(x, a) in &cj.small {
                let v = q[x as usize];
                m[a as usize].add(v);
                small.add(v);
            }
            for (x, acc) in mx.iter_mut().zip(&m) {
                *x = acc.value();
            }
            mx[cj.big] = ((mass - small.hi) - small.lo).max(0.0);
            // p_c = Σ_a P(c | a) M(a), atom-major so the inner loop runs over
            // contiguous classes.
            p.fill(0.0);
            for (col, &x) in cj.l.chunks_exact(n_classes).zip(&mx) {
                for (pc, &l) in p.iter_mut().zip(col) {
                    *pc += l * x;
                }
            }
            for (c, &pc) in p.iter().enumerate() {
                if pc > 0.0 {
                    h.add(-(mult * src.multiplicity(c) as f64 * pc * pc.ln()));
                }
            }
        }
        (h.value() - (self.noise + cj.noise)).max(0.0)
    }

    /// `A ← A ∪ {src}` (Algorithm 1, line 7). Does nothing if `src` has a
    /// different number of states than the belief.
    pub fn push(&mut self, src: &Source) {
        let value = self.value_with(src);
        self.push_known(src, value);
    }

    /// [`push`](Self::push) when `f(A ∪ {src})` is already known (it must be
    /// `self.value_with(src)`).
    pub(crate) fn push_known(&mut self, src: &Source, value: f64) {
        if src.n_states() != self.n_states {
            return;
        }
        let ns = self.support.len();
        let noise = self.compact(src).noise;
        let mut q = Vec::with_capacity(self.q.len() * src.n_classes());
        let mut mult = Vec::new();
        let mut mass = Vec::new();
        for (o, &m_o) in self.mult.iter().enumerate() {
            let q_o = &self.q[o * ns..(o + 1) * ns];
            for c in 0..src.n_classes() {
                let l = src.class_likelihood(c);
                let start = q.len();
                q.extend(
                    q_o.iter()
                        .zip(&self.support)
                        .map(|(&x, &s)| x * l[s as usize]),
                );
                let mut total = Sum::default();
                q[start..].iter().for_each(|&x| total.add(x));
                let total = total.value();
                if total > 0.0 {
                    mult.push(m_o * src.multiplicity(c) as f64);
                    mass.push(total);
                } else {
                    // A zero-probability joint reading: prune the branch.
                    q.truncate(start);
                }
            }
        }
        self.q = q;
        self.mult = mult;
        self.mass = mass;
        self.noise += noise;
        self.value = value;
        self.len += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_binary_symmetric_channel_by_hand() {
        // Uniform binary state, reading flips with 0.1: I = ln 2 − H(0.1).
        let src = Source::from_rows(&[vec![0.9, 0.1], vec![0.1, 0.9]]).unwrap();
        let h01 = -(0.1f64 * 0.1f64.ln() + 0.9 * 0.9f64.ln());
        let expect = 2f64.ln() - h01;
        let b = [0.5, 0.5];
        assert!((mutual_information(&b, &[&src]) - expect).abs() < 1e-15);
        assert!((JointReadings::new(&b).value_with(&src) - expect).abs() < 1e-15);
        assert!((conditional_entropy(&b, &[&src]) - h01).abs() < 1e-15);
        // A certain belief learns nothing; the empty set gives nothing.
        assert!(mutual_information(&[1.0, 0.0], &[&src, &src]) < 1e-15);
        assert_eq!(mutual_information(&b, &[]), 0.0);
    }

    #[test]
    fn pushing_keeps_only_possible_joint_readings() {
        // A perfect sensor: after one push, two classes remain (of 2); after
        // a second copy, still two (the mixed readings are impossible).
        let src = Source::from_rows(&[vec![1.0, 0.0], vec![0.0, 1.0]]).unwrap();
        let mut joint = JointReadings::new(&[0.5, 0.5]);
        joint.push(&src);
        joint.push(&src);
        assert_eq!(joint.n_classes(), 2);
        assert_eq!(joint.len(), 2);
        assert!((joint.value() - 2f64.ln()).abs() < 1e-15);
        let other = Source::from_rows(&[vec![1.0, 0.0, 0.5], vec![0.0, 1.0, 0.5]]).unwrap();
        assert!(joint.value_with(&other).is_nan());
    }
}
