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
//! [`mutual_information_bound`] bounds `f({j})` from above without a
//! logarithm, so that the lazy greedy evaluates only the candidates that can
//! win.
//!
//! All entropies are in nats. [`crate::textbook::mi`] is the literal
//! enumeration of equation (7) that the tests compare against.

use std::collections::HashMap;

pub use crate::belief::entropy;
use crate::fastmath;
use crate::source::Source;

/// A class count: a compile-time constant ([`Fixed`], for the common sizes
/// of a UAV's view: 10 classes for a full 3 × 3 view, 7 and 5 for views
/// clipped by an edge or a corner) or a run-time one ([`Dyn`]). The kernels
/// are generic over it so that their inner loops over classes unroll.
trait Width: Copy {
    fn get(self) -> usize;
}

#[derive(Clone, Copy)]
struct Fixed<const N: usize>;

#[derive(Clone, Copy)]
struct Dyn(usize);

impl<const N: usize> Width for Fixed<N> {
    #[inline(always)]
    fn get(self) -> usize {
        N
    }
}

impl Width for Dyn {
    #[inline(always)]
    fn get(self) -> usize {
        self.0
    }
}

/// Runs `$body` with `$w` the [`Width`] for `$n`.
macro_rules! with_width {
    ($n:expr, |$w:ident| $body:expr) => {
        match $n {
            10 => {
                let $w = Fixed::<10>;
                $body
            }
            7 => {
                let $w = Fixed::<7>;
                $body
            }
            5 => {
                let $w = Fixed::<5>;
                $body
            }
            n => {
                let $w = Dyn(n);
                $body
            }
        }
    };
}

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

/// `Σ_s b(s)`, in four interleaved partial sums (by `s mod 4`, merged
/// pairwise): a fixed order, so the same bits everywhere, and no chain of
/// `|S|` dependent additions. [`JointReadings`] uses it for the mass of the
/// empty set's one class, the selection policies to check the belief.
pub fn belief_mass(b: &[f64]) -> f64 {
    let mut acc = [0.0; 4];
    let chunks = b.chunks_exact(4);
    let rest = chunks.remainder();
    for x in chunks {
        for k in 0..4 {
            acc[k] += x[k];
        }
    }
    for (k, &x) in rest.iter().enumerate() {
        acc[k] += x;
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3])
}

/// An upper bound on `f({src}) = I(s; ω)`, without a logarithm: never below
/// what [`mutual_information`]`(b, &[src])` returns (a margin of `1e-12`
/// absolute and relative covers the rounding of both), `+∞` if `src` keeps no
/// divergence table ([`Source::divergence_to`]) or its size differs from
/// `b`'s.
///
/// For any reading distribution `r`, `Σ_s b(s) D(P(· | s) ‖ r) = I(s; ω) +
/// D(P(ω) ‖ r) ≥ I(s; ω)` (the mixture `P(ω)` is the distribution nearest
/// to all the `P(· | s)` on average). With `r = P(· | a*)`, the reading
/// distribution of the atom `a*` with the most belief mass `M(a)`:
///
/// ```text
/// f({src}) ≤ Σ_a M(a) D(P(· | a) ‖ P(· | a*)),
/// ```
///
/// a dot product with a precomputed column. It is tight when the belief is
/// concentrated on one atom (what the lazy greedy meets mid-episode: most
/// UAVs see only cells of small belief), and `0` when all of it is on one
/// atom. [`crate::select::lazy_greedy_select`] evaluates a candidate only if
/// its bound can beat the best value found.
pub fn mutual_information_bound(b: &[f64], src: &Source) -> f64 {
    single_bound(b, belief_mass(b), src, &mut Vec::new())
}

/// The first, cheapest bound of the lazy greedy: [`mutual_information_bound`]
/// with the big atom as the reference, whatever the masses, `Σ_s b(s) D(P(·
/// | s) ‖ P(· | big))` over the states outside the big atom (its own terms
/// are 0), one dot product with [`Source::small_divergence_to_big`]. Tight
/// when most of the belief lies where the source sees nothing particular (a
/// UAV whose view holds little belief). Same margin; `+∞` without a table.
pub(crate) fn quick_bound(b: &[f64], src: &Source) -> f64 {
    let d = src.small_divergence_to_big();
    let small = src.small_states();
    if d.len() != small.len() || src.n_states() != b.len() {
        return f64::INFINITY;
    }
    // Four accumulators (the order of a bound's terms does not matter).
    let mut acc = [0.0; 4];
    let (s4, d4) = (small.chunks_exact(4), d.chunks_exact(4));
    let (sr, dr) = (s4.remainder(), d4.remainder());
    let term = |(s, _): (u32, u32), d: f64| {
        let v = b[s as usize];
        // `0 · ∞` must not turn an impossible state into NaN.
        if v > 0.0 { v * d } else { 0.0 }
    };
    for (s, d) in s4.zip(d4) {
        for k in 0..4 {
            acc[k] += term(s[k], d[k]);
        }
    }
    for (k, (&s, &d)) in sr.iter().zip(dr).enumerate() {
        acc[k] += term(s, d);
    }
    let sum = (acc[0] + acc[1]) + (acc[2] + acc[3]);
    if sum <= f64::MAX {
        sum + 1e-12 * (1.0 + sum)
    } else {
        f64::INFINITY
    }
}

/// [`mutual_information_bound`] given `b_mass = Σ_s b(s)`, with a buffer for
/// the atom masses (used only if `src`'s small atoms are not singletons).
pub(crate) fn single_bound(b: &[f64], b_mass: f64, src: &Source, masses: &mut Vec<f64>) -> f64 {
    let big = src.big_atom();
    if src.n_states() != b.len() {
        return f64::INFINITY;
    }
    let (mut small, mut top, mut top_atom) = (0.0, -1.0, big);
    let sum = if src.small_atoms_are_singletons() {
        for &(s, a) in src.small_states() {
            let v = b[s as usize];
            small += v;
            if v > top {
                (top, top_atom) = (v, a as usize);
            }
        }
        let m_big = (b_mass - small).max(0.0);
        let r = if m_big >= top { big } else { top_atom };
        let Some(d) = src.divergence_to(r) else {
            return f64::INFINITY;
        };
        // `0 · ∞` must not turn an impossible atom into NaN.
        let mut sum = if m_big > 0.0 { m_big * d[big] } else { 0.0 };
        for &(s, a) in src.small_states() {
            let v = b[s as usize];
            sum += if v > 0.0 { v * d[a as usize] } else { 0.0 };
        }
        sum
    } else {
        masses.clear();
        masses.resize(src.n_atoms(), 0.0);
        for &(s, a) in src.small_states() {
            masses[a as usize] += b[s as usize];
            small += b[s as usize];
        }
        masses[big] = (b_mass - small).max(0.0);
        for (a, &m) in masses.iter().enumerate() {
            if m > top {
                (top, top_atom) = (m, a);
            }
        }
        let Some(d) = src.divergence_to(top_atom) else {
            return f64::INFINITY;
        };
        masses
            .iter()
            .zip(d)
            .map(|(&m, &d)| if m > 0.0 { m * d } else { 0.0 })
            .sum()
    };
    // NaN (a NaN belief) or ∞ (an impossible reading): no bound.
    if sum <= f64::MAX {
        sum + 1e-12 * (1.0 + sum)
    } else {
        f64::INFINITY
    }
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

/// The joint reading classes that an evaluation runs against: those of the
/// chosen set, or of the empty set.
struct Classes<'a> {
    /// State-major `q_{o_A}(s)`.
    q: Rows<'a>,
    /// `m_{o_A}`.
    mult: &'a [f64],
    /// `P(o_A)`.
    mass: &'a [f64],
    /// `H(ω^A | s)`.
    noise: f64,
    /// Whether `A = ∅`.
    empty: bool,
}

/// The rows `q_{o_A}(s)` (one lane per joint class `o_A`) of the state-major
/// table that an evaluation reads for the states it needs.
#[derive(Clone, Copy)]
enum Rows<'a> {
    /// Stored: row `s` is `q[s * na..(s + 1) * na]`.
    Dense(&'a [f64]),
    /// After the first push, not stored: row `s` is `b(s) P(· | atom(s))`,
    /// `b(s) × table[atom[s] * na..][..na]` (the very products that storing
    /// it would compute, so the same bits).
    Scaled {
        b: &'a [f64],
        table: &'a [f64],
        atom: &'a [u32],
    },
}

impl Rows<'_> {
    /// Row `s` into `out` (`na = out.len()` lanes).
    #[inline(always)]
    fn row_into(self, s: usize, out: &mut [f64]) {
        let na = out.len();
        match self {
            Rows::Dense(q) => out.copy_from_slice(&q[s * na..(s + 1) * na]),
            Rows::Scaled { b, table, atom } => {
                let (x, a) = (b[s], atom[s] as usize);
                for (y, &l) in out.iter_mut().zip(&table[a * na..(a + 1) * na]) {
                    *y = x * l;
                }
            }
        }
    }
}

/// The joint reading classes of a chosen set `A`, for evaluating
/// `f(A ∪ {j})` for many candidates `j` (the inner step of Algorithm 1,
/// line 5).
///
/// For every joint reading class `o_A` of `A` with nonzero probability it
/// keeps the unnormalised posterior `q_{o_A}(s) = b(s) Π_{i∈A} P(o_i | s)`
/// over all states, its multiplicity `m_{o_A}` (the product of the classes'
/// multiplicities) and its mass `P(o_A)`. Then
///
/// ```text
/// f(A ∪ {j}) = −Σ_{o_A} Σ_{c ∈ classes(j)} m_{o_A} m_c p ln p − Σ_s b(s) (h_A(s) + h_j(s)),
/// p = Σ_a P(c | a) M(a),     M(a) = Σ_{s ∈ a} q_{o_A}(s),
/// ```
///
/// over `j`'s state atoms `a`; the biggest atom ([`Source::big_atom`]) gets
/// its mass by subtraction from `P(o_A)`, so only the few states outside it
/// are read. Sums whose order a symmetry could permute are compensated (the
/// big atom's `Σ M`, `p` where its exceptions have no canonical order, and
/// the outer sum, four-way), so that the value does not depend on the order
/// of states, atoms or classes: candidates that are equal up to a symmetry
/// of the belief (mirror-image UAV views under a symmetric belief) tie
/// exactly. Every `p` of an evaluation is collected first and their
/// logarithms taken in one SSE2 pass by [`crate::fastmath::ln_in_place`]
/// (within 1 ulp of `f64::ln`; not an approximation beyond libm's, see
/// there). One evaluation costs about
/// `|classes(A)| × (|small states(j)| + |atoms(j)| × |classes(j)| + |classes(j)| ln)`
/// and allocates nothing (buffers live in a [`Scratch`]).
///
/// The result depends only on `b`, the sources pushed so far (in order) and
/// the likelihood of `j`, so two policies that push the same sources get
/// bit-identical values; candidates with equal [`Source`]s get equal values.
#[derive(Clone, Debug)]
pub struct JointReadings {
    n_states: usize,
    /// The belief.
    b: Vec<f64>,
    /// `Σ_s b(s)`.
    b_mass: f64,
    /// State-major `q_{o_A}(s)`: entry `s * n_classes() + o_A`, so that
    /// an evaluation reads every joint class of a state together and
    /// vectorises across them.
    q: Vec<f64>,
    /// `m_{o_A}`.
    mult: Vec<f64>,
    /// `P(o_A)`.
    mass: Vec<f64>,
    /// `H(ω^A | s)`.
    noise: f64,
    /// `f(A)`.
    value: f64,
    /// `|A|`.
    len: usize,
    /// Buffers for [`push_known`](Self::push_known).
    next_q: Vec<f64>,
    next_mult: Vec<f64>,
    next_mass: Vec<f64>,
    /// After a first push whose classes all have nonzero probability, `q`
    /// is not stored: its rows are `b(s) P(· | s)` from a copy of the
    /// source's atom-major table and state atoms ([`Rows::Scaled`]), until
    /// a second push needs all of them.
    deferred: bool,
    first_table: Vec<f64>,
    first_atom: Vec<u32>,
    scratch: Scratch,
}

/// A compensated sum (Knuth's two-sum): about twice the working precision,
/// so that the same terms summed in another order round to the same value
/// (in all but astronomically rare cases). This is what makes mathematically
/// tied candidates, such as UAVs with mirror-image views under a uniform
/// belief, tie exactly, so that the lowest index wins.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Sum {
    pub(crate) hi: f64,
    pub(crate) lo: f64,
}

/// `max(x, 0)` with `0` for a NaN, in the form of SSE2's `maxpd(x, 0)` (so
/// that a loop of them vectorises; `f64::max` must return a non-NaN operand).
#[inline(always)]
fn clamp0(x: f64) -> f64 {
    if x > 0.0 { x } else { 0.0 }
}

/// `(hi, lo) += x`, compensated (Knuth's two-sum).
#[inline(always)]
fn two_sum(hi: &mut f64, lo: &mut f64, x: f64) {
    let s = *hi + x;
    let bp = s - *hi;
    *lo += (*hi - (s - bp)) + (x - bp);
    *hi = s;
}

impl Sum {
    #[inline(always)]
    pub(crate) fn add(&mut self, x: f64) {
        two_sum(&mut self.hi, &mut self.lo, x);
    }

    #[inline(always)]
    pub(crate) fn value(self) -> f64 {
        self.hi + self.lo
    }
}

/// `−Σ_k w_k p_k l_k`, compensated: four independent two-sum accumulators
/// (by `k mod 4`, so that the additions overlap), merged by two-sums. About
/// twice the working precision, like [`Sum`], so the same terms in another
/// order give the same bits (mirror-image candidates tie). Zero terms leave
/// it unchanged.
#[inline]
fn sum_of_terms(w: &[f64], p: &[f64], l: &[f64]) -> f64 {
    merge_partials(term_partials(w, p, l))
}

/// The four accumulators of [`sum_of_terms`], `(hi, lo)`, before merging.
#[inline(always)]
fn term_partials(w: &[f64], p: &[f64], l: &[f64]) -> [f64; 8] {
    let mut hi = [0.0; 4];
    let mut lo = [0.0; 4];
    let (w4, p4, l4) = (w.chunks_exact(4), p.chunks_exact(4), l.chunks_exact(4));
    let (wr, pr, lr) = (w4.remainder(), p4.remainder(), l4.remainder());
    #[cfg(target_arch = "x86_64")]
    sse2::terms_by_four(w4, p4, l4, &mut hi, &mut lo);
    #[cfg(not(target_arch = "x86_64"))]
    for ((w, p), l) in w4.zip(p4).zip(l4) {
        for k in 0..4 {
            two_sum(&mut hi[k], &mut lo[k], -(w[k] * p[k] * l[k]));
        }
    }
    for (k, ((&w, &p), &l)) in wr.iter().zip(pr).zip(lr).enumerate() {
        two_sum(&mut hi[k], &mut lo[k], -(w * p * l));
    }
    [hi[0], hi[1], hi[2], hi[3], lo[0], lo[1], lo[2], lo[3]]
}

/// The end of [`sum_of_terms`]: the accumulators merged by two-sums, `hi`
/// first.
#[inline(always)]
fn merge_partials(x: [f64; 8]) -> f64 {
    let mut total = Sum::default();
    x.iter().for_each(|&x| total.add(x));
    total.value()
}

/// [`sum_of_terms`] of two candidates, their serial merges interleaved
/// (the same operations for each, so the same bits).
#[inline]
fn sum_of_terms_pair(a: [&[f64]; 3], b: [&[f64]; 3]) -> [f64; 2] {
    let (x, y) = (
        term_partials(a[0], a[1], a[2]),
        term_partials(b[0], b[1], b[2]),
    );
    let (mut s, mut t) = (Sum::default(), Sum::default());
    for (&x, &y) in x.iter().zip(&y) {
        s.add(x);
        t.add(y);
    }
    [s.value(), t.value()]
}

/// The four accumulators of [`sum_of_terms`] as two SSE2 vectors: lane by
/// lane the same operations as the scalar loop, so the same bits.
#[cfg(target_arch = "x86_64")]
mod sse2 {
    use std::arch::x86_64::*;
    use std::slice::ChunksExact;

    /// [`super::Scratch::joint_terms_dense`] for an even number of lanes
    /// `na = w.get() ≤ 16`, two lanes per SSE2 vector: lane by lane the
    /// same operations in the same order (`maxpd(x, 0)` is `clamp0`), so
    /// the same bits. `mx` holds `n_atoms × na` entries; `probs` and
    /// `weights` exactly `n_classes × na`, class-major, every one of them
    /// written.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub(super) fn dense_terms<W: super::Width>(
        src: &crate::source::Source,
        qt: super::Rows<'_>,
        mult: &[f64],
        mass: &[f64],
        dense: &[crate::source::DenseClass],
        mx: &mut [f64],
        probs: &mut [std::mem::MaybeUninit<f64>],
        weights: &mut [std::mem::MaybeUninit<f64>],
        w: W,
    ) {
        let na = w.get();
        let nv = na / 2;
        assert!(na.is_multiple_of(2) && nv <= 8 && mult.len() >= na && mass.len() >= na);
        assert!(probs.len() == src.n_classes() * na && weights.len() == probs.len());
        assert!(mx.len() >= src.n_atoms() * na && dense.len() >= src.n_classes());
        let n = src.n_states();
        // SAFETY: SSE2 is part of the x86_64 baseline; every pointer below
        // stays within the slices whose lengths were asserted above (`a` is an
        // atom below `n_atoms`, `s` a state below `n`, every class row of
        // `probs`/`weights` and atom row of `mx` holds `na = 2 nv` lanes, a
        // stored `q` row `na` entries and a deferred table row `na`: the
        // source's and the first push's shapes, checked by the callers' size
        // tests); loadu/storeu have no alignment requirement.
        unsafe {
            let zero = _mm_setzero_pd();
            let mut hi = [zero; 8];
            let mut lo = [zero; 8];
            for &(s, a) in src.small_states() {
                let (s, a) = (s as usize, a as usize);
                assert!(s < n && a < src.n_atoms());
                let out = mx.as_mut_ptr().add(a * na);
                // The stored row, or the deferred one's table row and scale.
                let (row, scale) = match qt {
                    super::Rows::Dense(q) => (&q[s * na..(s + 1) * na], None),
                    super::Rows::Scaled { b, table, atom } => {
                        let t = atom[s] as usize;
                        (&table[t * na..(t + 1) * na], Some(_mm_set1_pd(b[s])))
                    }
                };
                for k in 0..nv {
                    let l = _mm_loadu_pd(row.as_ptr().add(2 * k));
                    let x = match scale {
                        Some(x) => _mm_mul_pd(x, l),
                        None => l,
                    };
                    _mm_storeu_pd(out.add(2 * k), x);
                    // (hi, lo) += x (Knuth's two-sum), as `two_sum`.
                    let sum = _mm_add_pd(hi[k], x);
                    let bp = _mm_sub_pd(sum, hi[k]);
                    let err = _mm_add_pd(_mm_sub_pd(hi[k], _mm_sub_pd(sum, bp)), _mm_sub_pd(x, bp));
                    lo[k] = _mm_add_pd(lo[k], err);
                    hi[k] = sum;
                }
            }
            let big = src.big_atom();
            let out = mx.as_mut_ptr().add(big * na);
            for k in 0..nv {
                let m = _mm_loadu_pd(mass.as_ptr().add(2 * k));
                let x = _mm_sub_pd(_mm_sub_pd(m, hi[k]), lo[k]);
                _mm_storeu_pd(out.add(2 * k), _mm_max_pd(x, zero));
            }
            let cm = src.class_multiplicities();
            for (c, &(background, [(a0, d0), (a1, d1)])) in
                dense[..src.n_classes()].iter().enumerate()
            {
                let (a0, a1) = (a0 as usize, a1 as usize);
                assert!(a0 < src.n_atoms() && a1 < src.n_atoms());
                let (m0, m1) = (mx.as_ptr().add(a0 * na), mx.as_ptr().add(a1 * na));
                let (bg, d0, d1) = (_mm_set1_pd(background), _mm_set1_pd(d0), _mm_set1_pd(d1));
                let m_c = _mm_set1_pd(cm[c]);
                let (p, wt) = (
                    probs.as_mut_ptr().add(c * na).cast::<f64>(),
                    weights.as_mut_ptr().add(c * na).cast::<f64>(),
                );
                for k in 0..nv {
                    let m = _mm_loadu_pd(mass.as_ptr().add(2 * k));
                    let x0 = _mm_loadu_pd(m0.add(2 * k));
                    let x1 = _mm_loadu_pd(m1.add(2 * k));
                    let sum = _mm_add_pd(
                        _mm_add_pd(_mm_mul_pd(bg, m), _mm_mul_pd(d0, x0)),
                        _mm_mul_pd(d1, x1),
                    );
                    _mm_storeu_pd(p.add(2 * k), _mm_max_pd(sum, zero));
                    let m_o = _mm_loadu_pd(mult.as_ptr().add(2 * k));
                    _mm_storeu_pd(wt.add(2 * k), _mm_mul_pd(m_o, m_c));
                }
            }
        }
    }

    #[inline(always)]
    pub(super) fn terms_by_four(
        w4: ChunksExact<'_, f64>,
        p4: ChunksExact<'_, f64>,
        l4: ChunksExact<'_, f64>,
        hi: &mut [f64; 4],
        lo: &mut [f64; 4],
    ) {
        // SAFETY: SSE2 is part of the x86_64 baseline; every chunk holds four
        // f64s and loadu/storeu have no alignment requirement.
        unsafe {
            let sign = _mm_set1_pd(-0.0);
            let mut h = [_mm_loadu_pd(hi.as_ptr()), _mm_loadu_pd(hi.as_ptr().add(2))];
            let mut e = [_mm_loadu_pd(lo.as_ptr()), _mm_loadu_pd(lo.as_ptr().add(2))];
            for ((w, p), l) in w4.zip(p4).zip(l4) {
                for k in 0..2 {
                    let wk = _mm_loadu_pd(w.as_ptr().add(2 * k));
                    let pk = _mm_loadu_pd(p.as_ptr().add(2 * k));
                    let lk = _mm_loadu_pd(l.as_ptr().add(2 * k));
                    // −(w p l), then (hi, lo) += it (Knuth's two-sum).
                    let x = _mm_xor_pd(_mm_mul_pd(_mm_mul_pd(wk, pk), lk), sign);
                    let s = _mm_add_pd(h[k], x);
                    let bp = _mm_sub_pd(s, h[k]);
                    let err = _mm_add_pd(_mm_sub_pd(h[k], _mm_sub_pd(s, bp)), _mm_sub_pd(x, bp));
                    e[k] = _mm_add_pd(e[k], err);
                    h[k] = s;
                }
            }
            _mm_storeu_pd(hi.as_mut_ptr(), h[0]);
            _mm_storeu_pd(hi.as_mut_ptr().add(2), h[1]);
            _mm_storeu_pd(lo.as_mut_ptr(), e[0]);
            _mm_storeu_pd(lo.as_mut_ptr().add(2), e[1]);
        }
    }
}

/// Reusable buffers for [`JointReadings`] evaluations, so that evaluating a
/// candidate (Algorithm 1, line 5) allocates nothing once they have grown.
#[derive(Clone, Debug, Default)]
pub struct Scratch {
    m_hi: Vec<f64>,
    m_lo: Vec<f64>,
    /// `M(a)`.
    mx: Vec<f64>,
    /// `p_c`.
    p: Vec<f64>,
    /// Every `p` of one evaluation (zeros replaced by 1), then their logs.
    logs: Vec<f64>,
    /// The weights `m_{o_A} m_c` of `logs`.
    weights: Vec<f64>,
    /// The probabilities `p` of `logs`.
    probs: Vec<f64>,
    /// Batched evaluations: where each candidate's terms end.
    ends: Vec<usize>,
    /// Per joint class: the compensated sum of the small atoms' masses.
    s_hi: Vec<f64>,
    s_lo: Vec<f64>,
    /// Per new joint class: the OR of its `q`'s bits (nonzero iff alive).
    alive: Vec<u64>,
    /// The live new joint classes `(o, c)`, in order.
    keep: Vec<(u32, u32)>,
    /// Per atom and joint class: the largest `q` (for liveness).
    qmax: Vec<f64>,
    /// One row of `q` (deferred rows, [`Rows::Scaled`]).
    row: Vec<f64>,
}

impl Scratch {
    /// The class probabilities `p` (class-major, unclamped zeros kept) of
    /// candidate `i` of the last [`JointReadings::values_with_batch`] call
    /// with these buffers (or of the last single evaluation, `i = 0`).
    pub(crate) fn candidate_probs(&self, i: usize) -> &[f64] {
        let start = if i == 0 { 0 } else { self.ends[i - 1] };
        &self.probs[start..self.ends[i]]
    }

    /// Buffers sized for `src`.
    fn prepare(&mut self, src: &Source) {
        let (na, nc) = (src.n_atoms(), src.n_classes());
        for v in [&mut self.m_hi, &mut self.m_lo, &mut self.mx] {
            v.resize(na, 0.0);
        }
        self.p.resize(nc, 0.0);
    }

    /// `M(a) = Σ_{s∈a} q(s)` for every atom of `src` into `mx`, the biggest
    /// atom's as `mass − Σ_{other atoms}`. Zero terms are skipped (adding 0
    /// leaves a compensated sum unchanged). Needs [`prepare`](Self::prepare).
    #[inline]
    fn atom_masses(&mut self, src: &Source, q: &[f64], mass: f64) {
        let na = src.n_atoms();
        let mut small = Sum::default();
        if src.small_atoms_are_singletons() {
            // One state per atom: M(a) = q(s), no per-atom sum.
            // (Adding a zero, or a product with one, leaves these sums
            // of nonnegative terms unchanged bit for bit: no zero test.)
            for &(s, a) in src.small_states() {
                let v = q[s as usize];
                self.mx[a as usize] = v;
                small.add(v);
            }
        } else {
            let (m_hi, m_lo) = (&mut self.m_hi[..na], &mut self.m_lo[..na]);
            m_hi.fill(0.0);
            m_lo.fill(0.0);
            for &(s, a) in src.small_states() {
                let v = q[s as usize];
                if v != 0.0 {
                    let a = a as usize;
                    two_sum(&mut m_hi[a], &mut m_lo[a], v);
                    small.add(v);
                }
            }
            for ((x, &hi), &lo) in self.mx[..na].iter_mut().zip(&*m_hi).zip(&*m_lo) {
                *x = hi + lo;
            }
        }
        self.mx[src.big_atom()] = ((mass - small.hi) - small.lo).max(0.0);
    }

    /// `p_c = Σ_a P(c | a) M(a) = λ_c P(o_A) + Σ_{a off λ_c} (P(c | a) − λ_c) M(a)`
    /// for every class of `src` into `out` from the atom masses `mx` of one
    /// joint class (only the few atoms off each class's background are
    /// read; [`Source::class_background`]). A plain sum in the canonical
    /// exception order where that order is unambiguous, compensated
    /// otherwise (either way mirror-image sources tie); clamped at 0.
    #[inline]
    fn class_probabilities_into(mx: &[f64], src: &Source, mass: f64, out: &mut [f64]) {
        if let Some(dense) = src.dense_classes() {
            // Every class canonical: the same plain sums, padded with
            // `+ 0 · M(a)` (which leaves a sum `≥ 0` unchanged bit for bit).
            for (p, &(background, [(a0, d0), (a1, d1)])) in out.iter_mut().zip(dense) {
                let sum = background * mass + d0 * mx[a0 as usize] + d1 * mx[a1 as usize];
                *p = sum.max(0.0);
            }
            return;
        }
        let all = src.exceptions();
        for (p, class) in out.iter_mut().zip(src.class_sums()) {
            let exceptions = &all[class.start as usize..class.end as usize];
            let sum = if class.canonical {
                // A canonical order: a plain sum is order-independent.
                let mut sum = class.background * mass;
                for &(a, delta) in exceptions {
                    sum += delta * mx[a as usize];
                }
                sum
            } else {
                let mut sum = Sum {
                    hi: class.background * mass,
                    lo: 0.0,
                };
                for &(a, delta) in exceptions {
                    let x = mx[a as usize];
                    if x != 0.0 {
                        sum.add(delta * x);
                    }
                }
                sum.value()
            };
            *p = sum.max(0.0);
        }
    }

    /// `Σ_a h(a) M(a)` from the atom masses of the belief, compensated.
    #[inline]
    fn noise_from_masses(&self, src: &Source) -> f64 {
        let mut noise = Sum::default();
        for (&x, &h) in self.mx.iter().zip(src.atom_entropy()) {
            noise.add(x * h);
        }
        noise.value()
    }
}

/// Whether `a` and `b` are both in the fixed-width form (singleton small
/// atoms, [`Source::dense_classes`]) with the same numbers of states, small
/// states, atoms and classes, so that [`Scratch::first_terms_pair`] can
/// evaluate them side by side.
#[inline]
fn same_dense_shape(a: &Source, b: &Source) -> bool {
    a.n_states() == b.n_states()
        && a.small_atoms_are_singletons()
        && b.small_atoms_are_singletons()
        && a.dense_classes().is_some()
        && b.dense_classes().is_some()
        && a.small_states().len() == b.small_states().len()
        && a.n_atoms() == b.n_atoms()
        && a.n_classes() == b.n_classes()
}

impl Scratch {
    /// [`joint_terms`](Self::joint_terms) with one joint class (`q` one value
    /// per state, of multiplicity `mult` and mass `mass`) for two candidates
    /// of the same dense shape ([`same_dense_shape`]) at once, appending
    /// their `p` and weights (first `srcs[0]`'s, then `srcs[1]`'s) and their
    /// ends; with `want_noise[l]` also `noise[l] = Σ_a h(a) M(a)` (the noise
    /// term when `q = b`). Lane by lane exactly the operations of
    /// [`atom_masses`](Self::atom_masses), [`class_probabilities_into`](Self::class_probabilities_into)
    /// and [`noise_from_masses`](Self::noise_from_masses), in the same order:
    /// the same bits. Interleaving two candidates overlaps their dependency
    /// chains (the compensated sums are serial).
    #[allow(clippy::too_many_arguments)]
    #[inline(never)]
    fn first_terms_pair(
        &mut self,
        srcs: [&Source; 2],
        q: &[f64],
        mult: f64,
        mass: f64,
        want_noise: [bool; 2],
        noise: [&mut f64; 2],
        probs: &mut Vec<f64>,
        weights: &mut Vec<f64>,
        ends: &mut Vec<usize>,
    ) {
        with_width!(srcs[0].n_classes(), |w| self.first_terms_pair_w(
            srcs, q, mult, mass, want_noise, noise, probs, weights, ends, w
        ));
    }

    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn first_terms_pair_w<W: Width>(
        &mut self,
        srcs: [&Source; 2],
        q: &[f64],
        mult: f64,
        mass: f64,
        want_noise: [bool; 2],
        noise: [&mut f64; 2],
        probs: &mut Vec<f64>,
        weights: &mut Vec<f64>,
        ends: &mut Vec<usize>,
        w: W,
    ) {
        let nc = w.get();
        let n_atoms = srcs[0].n_atoms();
        self.mx.resize(2 * n_atoms, 0.0);
        let (mx0, mx1) = self.mx.split_at_mut(n_atoms);
        let mx1 = &mut mx1[..n_atoms];
        let mut small = [Sum::default(); 2];
        for (&(s0, a0), &(s1, a1)) in srcs[0].small_states().iter().zip(srcs[1].small_states()) {
            let (v0, v1) = (q[s0 as usize], q[s1 as usize]);
            mx0[a0 as usize] = v0;
            mx1[a1 as usize] = v1;
            small[0].add(v0);
            small[1].add(v1);
        }
        mx0[srcs[0].big_atom()] = ((mass - small[0].hi) - small[0].lo).max(0.0);
        mx1[srcs[1].big_atom()] = ((mass - small[1].hi) - small[1].lo).max(0.0);
        let (Some(d0), Some(d1)) = (srcs[0].dense_classes(), srcs[1].dense_classes()) else {
            unreachable!("same_dense_shape checked the dense form");
        };
        let (d0, d1) = (&d0[..nc], &d1[..nc]);
        let start = probs.len();
        probs.resize(start + 2 * nc, 0.0);
        let (p0, p1) = probs[start..].split_at_mut(nc);
        for ((p0, p1), (&(bg0, [(x0, e0), (y0, f0)]), &(bg1, [(x1, e1), (y1, f1)]))) in
            p0.iter_mut().zip(p1.iter_mut()).zip(d0.iter().zip(d1))
        {
            let sum0 = bg0 * mass + e0 * mx0[x0 as usize] + f0 * mx0[y0 as usize];
            let sum1 = bg1 * mass + e1 * mx1[x1 as usize] + f1 * mx1[y1 as usize];
            *p0 = sum0.max(0.0);
            *p1 = sum1.max(0.0);
        }
        if want_noise[0] || want_noise[1] {
            let mut sums = [Sum::default(); 2];
            let (h0, h1) = (srcs[0].atom_entropy(), srcs[1].atom_entropy());
            for (((&x0, &h0), &x1), &h1) in mx0.iter().zip(h0).zip(&*mx1).zip(h1) {
                sums[0].add(x0 * h0);
                sums[1].add(x1 * h1);
            }
            let [n0, n1] = noise;
            if want_noise[0] {
                *n0 = sums[0].value();
            }
            if want_noise[1] {
                *n1 = sums[1].value();
            }
        }
        for src in srcs {
            weights.extend(
                src.class_multiplicities()[..nc]
                    .iter()
                    .map(|&m_c| mult * m_c),
            );
        }
        ends.push(start + nc);
        ends.push(start + 2 * nc);
    }

    /// The terms of `f(A ∪ {src})` for every joint class `o` of `A` at once,
    /// from the state-major `qt[s * na + o]` (`na` classes of masses `mass`
    /// and multiplicities `mult`): `M(a)` for every atom into `mx[a * na + o]`
    /// (as [`atom_masses`](Self::atom_masses), lane by lane), then `p` and the
    /// weights `m_{o_A} m_c` appended class-major (`c * na + o`) to `probs`
    /// and `weights` (as `p_c = λ_c P(o_A) + Σ_{a off λ_c} (P(c | a) − λ_c) M(a)`, a plain
    /// sum in the canonical exception order where that order is unambiguous,
    /// compensated otherwise, clamped at 0). Every loop over `o` is independent across lanes, so it
    /// vectorises; each lane performs the operations of one scalar
    /// evaluation in the same order, and adding a zero to a compensated sum
    /// leaves it unchanged, so no zero test is needed.
    fn joint_terms(
        &mut self,
        src: &Source,
        qt: Rows<'_>,
        mult: &[f64],
        mass: &[f64],
        probs: &mut Vec<f64>,
        weights: &mut Vec<f64>,
    ) {
        let na = mult.len();
        if na == 1 {
            // One joint class (A = ∅ among others): the same operations,
            // without the per-lane loops. (Rows are deferred only after a
            // first push with several classes.)
            let Rows::Dense(qt) = qt else {
                unreachable!("deferred rows have several joint classes")
            };
            self.prepare(src);
            self.atom_masses(src, qt, mass[0]);
            let start = probs.len();
            probs.resize(start + src.n_classes(), 0.0);
            Self::class_probabilities_into(&self.mx, src, mass[0], &mut probs[start..]);
            weights.extend(src.class_multiplicities().iter().map(|&m_c| mult[0] * m_c));
            return;
        }
        with_width!(na, |w| self
            .joint_terms_many(src, qt, mult, mass, probs, weights, w));
    }

    /// [`joint_terms_many`](Self::joint_terms_many) for at most 16 lanes and a
    /// source in the fixed-width form (singleton small atoms, dense classes:
    /// a UAV), the same operations in the same order, with the compensated
    /// sums of the small atoms in local arrays (registers, not memory) and
    /// the clamps in a form that vectorises (explicit SSE2 for an even lane
    /// count, writing every entry of `probs` and `weights` exactly once).
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn joint_terms_dense<W: Width>(
        &mut self,
        src: &Source,
        qt: Rows<'_>,
        mult: &[f64],
        mass: &[f64],
        dense: &[crate::source::DenseClass],
        probs: &mut Vec<f64>,
        weights: &mut Vec<f64>,
        w: W,
    ) {
        let na = w.get();
        let n_atoms = src.n_atoms();
        self.mx.resize(n_atoms * na, 0.0);
        #[cfg(target_arch = "x86_64")]
        if na.is_multiple_of(2) {
            let len = src.n_classes() * na;
            let (p0, w0) = (probs.len(), weights.len());
            probs.reserve(len);
            weights.reserve(len);
            sse2::dense_terms(
                src,
                qt,
                mult,
                mass,
                dense,
                &mut self.mx,
                &mut probs.spare_capacity_mut()[..len],
                &mut weights.spare_capacity_mut()[..len],
                w,
            );
            // SAFETY: `dense_terms` wrote all `len` entries of both (every
            // class row of `na` lanes), within the reserved capacity.
            unsafe {
                probs.set_len(p0 + len);
                weights.set_len(w0 + len);
            }
            return;
        }
        let (mut hi, mut lo) = ([0.0f64; 16], [0.0f64; 16]);
        let (hi, lo) = (&mut hi[..na], &mut lo[..na]);
        for &(s, a) in src.small_states() {
            let (s, a) = (s as usize, a as usize);
            let row = &mut self.mx[a * na..(a + 1) * na];
            qt.row_into(s, row);
            for ((hi, lo), &v) in hi.iter_mut().zip(lo.iter_mut()).zip(&*row) {
                two_sum(hi, lo, v);
            }
        }
        let big = src.big_atom();
        for (((x, &m), &hi), &lo) in self.mx[big * na..(big + 1) * na]
            .iter_mut()
            .zip(mass)
            .zip(&*hi)
            .zip(&*lo)
        {
            *x = clamp0((m - hi) - lo);
        }
        let start = probs.len();
        probs.resize(start + src.n_classes() * na, 0.0);
        for (out, &(background, [(a0, d0), (a1, d1)])) in
            probs[start..].chunks_exact_mut(na).zip(dense)
        {
            let (a0, a1) = (a0 as usize, a1 as usize);
            let m0 = &self.mx[a0 * na..(a0 + 1) * na];
            let m1 = &self.mx[a1 * na..(a1 + 1) * na];
            for (((p, &m), &x0), &x1) in out.iter_mut().zip(mass).zip(m0).zip(m1) {
                *p = clamp0(background * m + d0 * x0 + d1 * x1);
            }
        }
        for &m_c in src.class_multiplicities() {
            weights.extend(mult.iter().map(|&m_o| m_o * m_c));
        }
    }

    /// [`joint_terms`](Self::joint_terms) for `na = w.get() > 1` joint
    /// classes (the lanes), a compile-time constant for the common counts.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn joint_terms_many<W: Width>(
        &mut self,
        src: &Source,
        qt: Rows<'_>,
        mult: &[f64],
        mass: &[f64],
        probs: &mut Vec<f64>,
        weights: &mut Vec<f64>,
        w: W,
    ) {
        let na = w.get();
        let (mult, mass) = (&mult[..na], &mass[..na]);
        if na <= 16
            && src.small_atoms_are_singletons()
            && let Some(dense) = src.dense_classes()
        {
            self.joint_terms_dense(src, qt, mult, mass, dense, probs, weights, w);
            return;
        }
        let n_atoms = src.n_atoms();
        self.mx.resize(n_atoms * na, 0.0);
        self.s_hi.clear();
        self.s_hi.resize(na, 0.0);
        self.s_lo.clear();
        self.s_lo.resize(na, 0.0);
        if src.small_atoms_are_singletons() {
            for &(s, a) in src.small_states() {
                let (s, a) = (s as usize, a as usize);
                let row = &mut self.mx[a * na..(a + 1) * na];
                qt.row_into(s, row);
                for ((hi, lo), &v) in self.s_hi.iter_mut().zip(self.s_lo.iter_mut()).zip(&*row) {
                    two_sum(hi, lo, v);
                }
            }
        } else {
            self.m_hi.clear();
            self.m_hi.resize(n_atoms * na, 0.0);
            self.m_lo.clear();
            self.m_lo.resize(n_atoms * na, 0.0);
            self.row.resize(na, 0.0);
            for &(s, a) in src.small_states() {
                let (s, a) = (s as usize, a as usize);
                let row = &mut self.row[..na];
                qt.row_into(s, row);
                let row = &*row;
                let (m_hi, m_lo) = (
                    &mut self.m_hi[a * na..(a + 1) * na],
                    &mut self.m_lo[a * na..(a + 1) * na],
                );
                for ((hi, lo), &v) in m_hi.iter_mut().zip(m_lo.iter_mut()).zip(row) {
                    two_sum(hi, lo, v);
                }
                for ((hi, lo), &v) in self.s_hi.iter_mut().zip(self.s_lo.iter_mut()).zip(row) {
                    two_sum(hi, lo, v);
                }
            }
            for ((x, &hi), &lo) in self.mx.iter_mut().zip(&self.m_hi).zip(&self.m_lo) {
                *x = hi + lo;
            }
        }
        let big = src.big_atom();
        for (((x, &m), &hi), &lo) in self.mx[big * na..(big + 1) * na]
            .iter_mut()
            .zip(mass)
            .zip(&self.s_hi)
            .zip(&self.s_lo)
        {
            *x = ((m - hi) - lo).max(0.0);
        }
        let all = src.exceptions();
        let start = probs.len();
        let nc = src.n_classes();
        probs.resize(start + nc * na, 0.0);
        if let Some(dense) = src.dense_classes() {
            // Every class canonical with at most two exceptions: the same
            // plain sums in one pass, padded with `+ 0 · M(big)` (which
            // leaves a sum `≥ 0` unchanged bit for bit; a negative one is
            // clamped to zero either way).
            for (out, &(background, [(a0, d0), (a1, d1)])) in
                probs[start..].chunks_exact_mut(na).zip(dense)
            {
                let (a0, a1) = (a0 as usize, a1 as usize);
                let m0 = &self.mx[a0 * na..(a0 + 1) * na];
                let m1 = &self.mx[a1 * na..(a1 + 1) * na];
                for (((p, &m), &x0), &x1) in out.iter_mut().zip(mass).zip(m0).zip(m1) {
                    *p = (background * m + d0 * x0 + d1 * x1).max(0.0);
                }
            }
            for &m_c in src.class_multiplicities() {
                weights.extend(mult.iter().map(|&m_o| m_o * m_c));
            }
            return;
        }
        for (out, class) in probs[start..].chunks_exact_mut(na).zip(src.class_sums()) {
            let exceptions = &all[class.start as usize..class.end as usize];
            if class.canonical {
                for (p, &m) in out.iter_mut().zip(mass) {
                    *p = class.background * m;
                }
                for &(a, delta) in exceptions {
                    let a = a as usize;
                    for (p, &x) in out.iter_mut().zip(&self.mx[a * na..(a + 1) * na]) {
                        *p += delta * x;
                    }
                }
                for p in out.iter_mut() {
                    *p = p.max(0.0);
                }
            } else {
                self.s_lo.clear();
                self.s_lo.resize(na, 0.0);
                for (p, &m) in out.iter_mut().zip(mass) {
                    *p = class.background * m;
                }
                for &(a, delta) in exceptions {
                    let a = a as usize;
                    for ((hi, lo), &x) in out
                        .iter_mut()
                        .zip(self.s_lo.iter_mut())
                        .zip(&self.mx[a * na..(a + 1) * na])
                    {
                        two_sum(hi, lo, delta * x);
                    }
                }
                for (p, &lo) in out.iter_mut().zip(&self.s_lo) {
                    *p = (*p + lo).max(0.0);
                }
            }
        }
        for &m_c in src.class_multiplicities() {
            weights.extend(mult.iter().map(|&m_o| m_o * m_c));
        }
    }
}

impl JointReadings {
    /// The empty set `A = ∅` for belief `b`: one class, `q = b`, `f(∅) = 0`.
    pub fn new(b: &[f64]) -> Self {
        let mut joint = JointReadings {
            n_states: 0,
            b: Vec::new(),
            b_mass: 0.0,
            q: Vec::new(),
            mult: Vec::new(),
            mass: Vec::new(),
            noise: 0.0,
            value: 0.0,
            len: 0,
            next_q: Vec::new(),
            next_mult: Vec::new(),
            next_mass: Vec::new(),
            deferred: false,
            first_table: Vec::new(),
            first_atom: Vec::new(),
            scratch: Scratch::default(),
        };
        joint.reset(b);
        joint
    }

    /// Back to `A = ∅` for belief `b`, reusing the buffers (the same state
    /// as [`new`](Self::new)).
    pub fn reset(&mut self, b: &[f64]) {
        self.reset_with_mass(b, belief_mass(b));
    }

    /// [`reset`](Self::reset) given `b_mass = belief_mass(b)` (already
    /// computed by the caller's validation).
    pub(crate) fn reset_with_mass(&mut self, b: &[f64], b_mass: f64) {
        self.n_states = b.len();
        self.b.clear();
        self.b.extend_from_slice(b);
        self.b_mass = b_mass;
        // With A = ∅, `q` is `b` itself (see `rows`): not copied.
        self.q.clear();
        self.deferred = false;
        self.mult.clear();
        self.mult.push(1.0);
        self.mass.clear();
        self.mass.push(self.b_mass);
        self.noise = 0.0;
        self.value = 0.0;
        self.len = 0;
    }

    /// The rows of `q`: `b` itself for `A = ∅`, deferred or stored after.
    #[inline]
    fn rows(&self) -> Rows<'_> {
        if self.len == 0 {
            Rows::Dense(&self.b)
        } else if self.deferred {
            Rows::Scaled {
                b: &self.b,
                table: &self.first_table,
                atom: &self.first_atom,
            }
        } else {
            Rows::Dense(&self.q)
        }
    }

    /// The first push (`A = ∅`, one class) without storing `q`, if every new
    /// class is alive: if the products `b(s*) P(c | s*)` at the state `s*`
    /// of the most belief are all nonzero, the liveness test of the stored
    /// push keeps every class, in order, so the state is the same. Returns
    /// whether it deferred.
    fn defer_first(&mut self, src: &Source, probs: &[f64]) -> bool {
        let (table, nc) = (src.atom_likelihood(), src.n_classes());
        let mut top = 0;
        for (s, &x) in self.b.iter().enumerate() {
            if x > self.b[top] {
                top = s;
            }
        }
        let Some(&a) = src.state_atom().get(top) else {
            return false;
        };
        let (x, a) = (self.b[top], a as usize);
        if !table[a * nc..(a + 1) * nc].iter().all(|&l| x * l != 0.0) {
            return false;
        }
        self.first_table.clear();
        self.first_table.extend_from_slice(table);
        self.first_atom.clear();
        self.first_atom.extend_from_slice(src.state_atom());
        let m0 = self.mult[0];
        self.mult.clear();
        self.mult
            .extend(src.class_multiplicities().iter().map(|&m_c| m0 * m_c));
        self.mass.clear();
        self.mass.extend_from_slice(&probs[..nc]);
        self.deferred = true;
        true
    }

    /// Stores deferred rows (bit for bit the products of a stored push).
    fn materialize(&mut self) {
        if !self.deferred {
            return;
        }
        let na = self.mult.len();
        let rows = Rows::Scaled {
            b: &self.b,
            table: &self.first_table,
            atom: &self.first_atom,
        };
        self.next_q.clear();
        self.next_q.resize(self.n_states * na, 0.0);
        for (s, out) in self.next_q.chunks_exact_mut(na).enumerate() {
            rows.row_into(s, out);
        }
        std::mem::swap(&mut self.q, &mut self.next_q);
        self.deferred = false;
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

    /// `|S|`, the number of states of the belief.
    pub(crate) fn n_states(&self) -> usize {
        self.n_states
    }

    /// The number of joint reading classes of `A` with nonzero probability.
    pub fn n_classes(&self) -> usize {
        self.mult.len()
    }

    /// `H(ω^j | s) = Σ_s b(s) h_j(s) = Σ_a h_j(a) B(a)` over `src`'s atoms:
    /// the noise term of `src` under the belief, independent of `A`, so a
    /// selection computes it once per candidate. NaN on a size mismatch.
    pub fn source_noise(&self, src: &Source, scratch: &mut Scratch) -> f64 {
        if src.n_states() != self.n_states {
            return f64::NAN;
        }
        scratch.prepare(src);
        scratch.atom_masses(src, &self.b, self.b_mass);
        scratch.noise_from_masses(src)
    }

    /// `f(A ∪ {src})`, never negative. NaN if `src` has a different number of
    /// states than the belief. Allocates its buffers; the selection policies
    /// use [`value_with_scratch`](Self::value_with_scratch).
    pub fn value_with(&self, src: &Source) -> f64 {
        let mut scratch = Scratch::default();
        let noise = self.source_noise(src, &mut scratch);
        self.value_with_scratch(src, noise, &mut scratch)
    }

    /// [`value_with`](Self::value_with) given `noise = self.source_noise(src)`
    /// and reusable buffers (bit-identical result, no allocation once the
    /// buffers have grown).
    pub fn value_with_scratch(&self, src: &Source, noise: f64, scratch: &mut Scratch) -> f64 {
        let mut value = [0.0];
        self.values_with_batch(&[src], &mut [noise], &mut value, scratch);
        value[0]
    }

    /// [`value_with_scratch`](Self::value_with_scratch) for many candidates
    /// at once, bit for bit: `values[i] = f(A ∪ {srcs[i]})`. A NaN
    /// `noises[i]` is replaced by `self.source_noise(srcs[i])` first (for
    /// `A = ∅` from the atom masses the evaluation computes anyway). Every
    /// candidate's terms are summed on their own, in the same order as one
    /// evaluation; only the logarithms of all candidates are taken in one
    /// batched pass (elementwise, so the bits do not depend on the batch).
    pub fn values_with_batch(
        &self,
        srcs: &[&Source],
        noises: &mut [f64],
        values: &mut [f64],
        scratch: &mut Scratch,
    ) {
        let m = srcs.len().min(noises.len()).min(values.len());
        self.values_with_batch_by(|i| srcs[i], &mut noises[..m], &mut values[..m], scratch);
    }

    /// [`values_with_batch`](Self::values_with_batch) with candidate `i`
    /// given by `src(i)` for `i < values.len()` (no slice to collect).
    pub(crate) fn values_with_batch_by<'s>(
        &self,
        src_of: impl Fn(usize) -> &'s Source,
        noises: &mut [f64],
        values: &mut [f64],
        scratch: &mut Scratch,
    ) {
        let classes = Classes {
            q: self.rows(),
            mult: &self.mult,
            mass: &self.mass,
            noise: self.noise,
            empty: self.len == 0,
        };
        self.values_against(&classes, src_of, noises, values, scratch);
    }

    /// [`values_with_batch_by`](Self::values_with_batch_by) against the empty
    /// set whatever has been pushed: `values[i] = f({src(i)})`, bit for bit
    /// what the evaluation before the first push gives (the lazy greedy's
    /// exact singletons after its bounds, Algorithm 1, line 12).
    pub(crate) fn values_alone_batch_by<'s>(
        &self,
        src_of: impl Fn(usize) -> &'s Source,
        noises: &mut [f64],
        values: &mut [f64],
        scratch: &mut Scratch,
    ) {
        // A = ∅: one class, q = b, multiplicity 1, mass Σ b (what `reset`
        // sets up).
        let classes = Classes {
            q: Rows::Dense(&self.b),
            mult: &[1.0],
            mass: std::slice::from_ref(&self.b_mass),
            noise: 0.0,
            empty: true,
        };
        self.values_against(&classes, src_of, noises, values, scratch);
    }

    /// The evaluations of [`values_with_batch_by`](Self::values_with_batch_by)
    /// against the joint classes `cl`.
    fn values_against<'s>(
        &self,
        cl: &Classes<'_>,
        src_of: impl Fn(usize) -> &'s Source,
        noises: &mut [f64],
        values: &mut [f64],
        scratch: &mut Scratch,
    ) {
        debug_assert!(noises.len() == values.len());
        let count = values.len();
        let n = self.n_states;
        let mut probs = std::mem::take(&mut scratch.probs);
        let mut weights = std::mem::take(&mut scratch.weights);
        let mut ends = std::mem::take(&mut scratch.ends);
        probs.clear();
        weights.clear();
        ends.clear();
        let mut i = 0;
        while i < count {
            let (src, noise) = (src_of(i), &mut noises[i]);
            i += 1;
            if src.n_states() != n {
                ends.push(probs.len());
                continue;
            }
            if cl.mult.len() == 1
                && i < count
                && let Rows::Dense(q) = cl.q
                && let other = src_of(i)
                && same_dense_shape(src, other)
            {
                // Two candidates against one joint class, interleaved (bit
                // for bit two single evaluations).
                let first = cl.empty;
                let (a, b) = noises.split_at_mut(i);
                let pair = [&mut a[i - 1], &mut b[0]];
                scratch.first_terms_pair(
                    [src, other],
                    q,
                    cl.mult[0],
                    cl.mass[0],
                    [first && pair[0].is_nan(), first && pair[1].is_nan()],
                    pair,
                    &mut probs,
                    &mut weights,
                    &mut ends,
                );
                for k in [i - 1, i] {
                    if noises[k].is_nan() {
                        noises[k] = self.source_noise(src_of(k), scratch);
                    }
                }
                i += 1;
                continue;
            }
            scratch.joint_terms(src, cl.q, cl.mult, cl.mass, &mut probs, &mut weights);
            // With A = ∅ the one class is q = b with mass Σ b: the atom
            // masses of the evaluation are those of the noise term.
            if cl.empty && cl.mult.len() == 1 && noise.is_nan() {
                *noise = scratch.noise_from_masses(src);
            }
            if noise.is_nan() {
                *noise = self.source_noise(src, scratch);
            }
            ends.push(probs.len());
        }
        // ln p, and 0 where p = 0: a zero term `−w · (±0) · 0` leaves the
        // compensated sums unchanged bit for bit, whatever its weight.
        scratch.logs.resize(probs.len(), 0.0);
        fastmath::ln_of_positive_into(&probs, &mut scratch.logs);
        let mut start = 0;
        let mut i = 0;
        // Two valid candidates at a time, their sums interleaved.
        while i + 1 < count {
            let (a, b) = (src_of(i), src_of(i + 1));
            if a.n_states() != n || b.n_states() != n {
                break;
            }
            let (mid, end) = (ends[i], ends[i + 1]);
            let logs = &scratch.logs;
            let [h0, h1] = sum_of_terms_pair(
                [&weights[start..mid], &probs[start..mid], &logs[start..mid]],
                [&weights[mid..end], &probs[mid..end], &logs[mid..end]],
            );
            values[i] = (h0 - (cl.noise + noises[i])).max(0.0);
            values[i + 1] = (h1 - (cl.noise + noises[i + 1])).max(0.0);
            start = end;
            i += 2;
        }
        for (i, ((&noise, value), &end)) in noises
            .iter()
            .zip(values.iter_mut())
            .zip(&ends)
            .enumerate()
            .skip(i)
        {
            let src = src_of(i);
            *value = if src.n_states() != n {
                f64::NAN
            } else {
                let h = sum_of_terms(
                    &weights[start..end],
                    &probs[start..end],
                    &scratch.logs[start..end],
                );
                (h - (cl.noise + noise)).max(0.0)
            };
            start = end;
        }
        scratch.probs = probs;
        scratch.weights = weights;
        scratch.ends = ends;
    }

    /// `A ← A ∪ {src}` (Algorithm 1, line 7). Does nothing if `src` has a
    /// different number of states than the belief.
    pub fn push(&mut self, src: &Source) {
        let value = self.value_with(src);
        self.push_known(src, value);
    }

    /// [`push`](Self::push) when `f(A ∪ {src})` is already known (it must be
    /// `self.value_with(src)`). The new classes' masses are the `p` of the
    /// evaluation; classes whose `q` is identically zero are dropped.
    pub(crate) fn push_known(&mut self, src: &Source, value: f64) {
        if src.n_states() != self.n_states {
            return;
        }
        let mut scratch = std::mem::take(&mut self.scratch);
        let noise = self.source_noise(src, &mut scratch);
        // The evaluation's p, class-major (c * na + o), and the weights.
        let mut probs = std::mem::take(&mut scratch.probs);
        let mut weights = std::mem::take(&mut scratch.weights);
        probs.clear();
        weights.clear();
        scratch.joint_terms(
            src,
            self.rows(),
            &self.mult,
            &self.mass,
            &mut probs,
            &mut weights,
        );
        scratch.probs = probs;
        scratch.weights = weights;
        self.scratch = scratch;
        let probs = std::mem::take(&mut self.scratch.probs);
        self.push_evaluated(src, value, noise, &probs);
        self.scratch.probs = probs;
    }

    /// [`push_known`](Self::push_known) given also the evaluation's noise
    /// term (`self.source_noise(src)`) and class probabilities `probs`
    /// (class-major `c * n_classes() + o`, as the evaluation of `src`
    /// against this `A` left them in a [`Scratch`]; see
    /// [`Scratch::candidate_probs`]): no recomputation, bit-identical state.
    pub(crate) fn push_evaluated(&mut self, src: &Source, value: f64, noise: f64, probs: &[f64]) {
        if src.n_states() != self.n_states {
            return;
        }
        self.materialize();
        let n = self.n_states;
        let na = self.mult.len();
        let nc = src.n_classes();
        let width = na * nc;
        debug_assert_eq!(probs.len(), width);
        let table = src.atom_likelihood();
        if self.len == 0 && na == 1 && nc > 1 && self.defer_first(src, probs) {
            self.noise += noise;
            self.value = value;
            self.len += 1;
            return;
        }
        let mut scratch = std::mem::take(&mut self.scratch);
        // New class o * nc + c: q(s) = q_o(s) P(c | s), state-major. P(· | s)
        // is contiguous in the atom-major table (the states of an atom have
        // bit-identical columns). A class is alive iff some product is
        // nonzero: iff the OR of their bits without the sign (±0 have none)
        // is. First the liveness (a zero q_o(s) gives only ±0 products), then
        // the products of the live classes only, so that dead ones are never
        // written (every entry of `next_q` is written: no clearing).
        assert!((self.len == 0 || self.q.len() == n * na) && src.state_atom().len() == n);
        scratch.alive.clear();
        scratch.alive.resize(width, 0);
        if na == 1 {
            // A = ∅ (one class): every product at once, the liveness from
            // the products themselves, then the dead classes squeezed out.
            self.next_q.clear();
            self.next_q.reserve(n * nc);
            let out = &mut self.next_q.spare_capacity_mut()[..n * nc];
            // (`q` is `b` itself while `A = ∅`.)
            let q = if self.len == 0 { &self.b } else { &self.q };
            first_products(q, src.state_atom(), table, out, &mut scratch.alive);
            // SAFETY: `first_products` wrote all `n * nc` entries (`n` rows
            // of `nc`), within the reserved capacity.
            unsafe { self.next_q.set_len(n * nc) };
            self.next_mult.clear();
            self.next_mass.clear();
            scratch.keep.clear();
            let cm = src.class_multiplicities();
            for (c, &alive) in scratch.alive.iter().enumerate() {
                if alive != 0 {
                    self.next_mult.push(self.mult[0] * cm[c]);
                    self.next_mass.push(probs[c]);
                    scratch.keep.push((0, c as u32));
                }
            }
            let kept = self.next_mult.len();
            if kept < nc {
                // Forward, in place: entry `s * kept + i` comes from
                // `s * nc + c_i` with `c_i ≥ i`, never from before it.
                for s in 0..n {
                    for (i, &(_, c)) in scratch.keep.iter().enumerate() {
                        self.next_q[s * kept + i] = self.next_q[s * nc + c as usize];
                    }
                }
                self.next_q.truncate(n * kept);
            }
            std::mem::swap(&mut self.q, &mut self.next_q);
            std::mem::swap(&mut self.mult, &mut self.next_mult);
            std::mem::swap(&mut self.mass, &mut self.next_mass);
            self.scratch = scratch;
            self.noise += noise;
            self.value = value;
            self.len += 1;
            return;
        }
        scratch.qmax.clear();
        scratch.qmax.resize(src.n_atoms() * na, 0.0);
        liveness(
            &self.q,
            src.state_atom(),
            table,
            nc,
            &mut scratch.qmax,
            &mut scratch.alive,
        );
        self.next_mult.clear();
        self.next_mass.clear();
        scratch.keep.clear();
        let cm = src.class_multiplicities();
        for (k, &alive) in scratch.alive.iter().enumerate() {
            if alive != 0 {
                let (o, c) = (k / nc, k % nc);
                self.next_mult.push(self.mult[o] * cm[c]);
                self.next_mass.push(probs[c * na + o]);
                scratch.keep.push((o as u32, c as u32));
            }
        }
        let kept = self.next_mult.len();
        // Written in place of the old contents or in spare capacity: every
        // one of the `n * kept` entries is written before the length covers it.
        self.next_q.clear();
        self.next_q.reserve(n * kept);
        let out = &mut self.next_q.spare_capacity_mut()[..n * kept];
        if kept == width {
            products(&self.q, src.state_atom(), table, nc, out);
        } else if kept > 0 {
            // Zero-probability joint readings: their branches are pruned.
            live_products(&self.q, src.state_atom(), table, nc, &scratch.keep, out);
        }
        // SAFETY: `products` and `live_products` wrote all `n * kept` entries
        // (`n` rows of `kept`), within the reserved capacity.
        unsafe { self.next_q.set_len(n * kept) };
        std::mem::swap(&mut self.q, &mut self.next_q);
        std::mem::swap(&mut self.mult, &mut self.next_mult);
        std::mem::swap(&mut self.mass, &mut self.next_mass);
        self.scratch = scratch;
        self.noise += noise;
        self.value = value;
        self.len += 1;
    }
}

/// `alive[o * nc + c]` nonzero iff some state's product `q_o(s) P(c | s)` is
/// nonzero, from the state-major `q` (`na = alive.len() / nc` classes per
/// state) and the atom-major `table`. Every `q ≥ 0` and `P(c | s)` is the
/// same on an atom, and rounding is monotone, so some product on atom `a` is
/// nonzero iff `max_{s∈a} q_o(s) · P(c | a)` is: the maxima per atom
/// (`qmax[a * na + o]`, zeros on entry) are taken first, then one product
/// per atom and class. (Free function: the slices cannot alias, so the
/// loops vectorise without run-time checks.)
#[inline(never)]
fn liveness(
    q: &[f64],
    state_atom: &[u32],
    table: &[f64],
    nc: usize,
    qmax: &mut [f64],
    alive: &mut [u64],
) {
    with_width!(nc, |w| liveness_w(q, state_atom, table, w, qmax, alive));
}

/// [`liveness`] for a class count known at compile time where `W` says so.
#[inline(always)]
fn liveness_w<W: Width>(
    q: &[f64],
    state_atom: &[u32],
    table: &[f64],
    w: W,
    qmax: &mut [f64],
    alive: &mut [u64],
) {
    let nc = w.get();
    let na = alive.len() / nc;
    for (row, &a) in q.chunks_exact(na).zip(state_atom) {
        let a = a as usize;
        for (m, &x) in qmax[a * na..(a + 1) * na].iter_mut().zip(row) {
            *m = if x > *m { x } else { *m };
        }
    }
    for (row, column) in qmax.chunks_exact(na).zip(table.chunks_exact(nc)) {
        for (&x, alive) in row.iter().zip(alive.chunks_exact_mut(nc)) {
            if x != 0.0 {
                for (alive, &l) in alive.iter_mut().zip(column) {
                    *alive |= (x * l).to_bits() << 1;
                }
            }
        }
    }
}

/// `out[s * na * nc + o * nc + c] = q_o(s) P(c | s)` for every state (see
/// [`liveness`]).
#[inline(never)]
fn products(
    q: &[f64],
    state_atom: &[u32],
    table: &[f64],
    nc: usize,
    out: &mut [std::mem::MaybeUninit<f64>],
) {
    with_width!(nc, |w| products_w(q, state_atom, table, w, out));
}

/// [`products`] for a class count known at compile time where `W` says so.
#[inline(always)]
fn products_w<W: Width>(
    q: &[f64],
    state_atom: &[u32],
    table: &[f64],
    w: W,
    out: &mut [std::mem::MaybeUninit<f64>],
) {
    let nc = w.get();
    let na = q.len() / state_atom.len().max(1);
    if na == 1 {
        for ((&x, out), &a) in q.iter().zip(out.chunks_exact_mut(nc)).zip(state_atom) {
            let a = a as usize;
            for (y, &l) in out.iter_mut().zip(&table[a * nc..(a + 1) * nc]) {
                y.write(x * l);
            }
        }
        return;
    }
    for ((row, out), &a) in q
        .chunks_exact(na)
        .zip(out.chunks_exact_mut(na * nc))
        .zip(state_atom)
    {
        let a = a as usize;
        let column = &table[a * nc..(a + 1) * nc];
        for (&x, out) in row.iter().zip(out.chunks_exact_mut(nc)) {
            for (y, &l) in out.iter_mut().zip(column) {
                y.write(x * l);
            }
        }
    }
}

/// [`products`] for `A = ∅` (`q` one value per state), and `alive[c]`
/// nonzero iff some product of class `c` is (the OR of their bits without
/// the sign, as in [`liveness`]; `alive` zeroed on entry).
#[inline(never)]
fn first_products(
    q: &[f64],
    state_atom: &[u32],
    table: &[f64],
    out: &mut [std::mem::MaybeUninit<f64>],
    alive: &mut [u64],
) {
    with_width!(alive.len(), |w| first_products_w(
        q, state_atom, table, w, out, alive
    ));
}

#[inline(always)]
fn first_products_w<W: Width>(
    q: &[f64],
    state_atom: &[u32],
    table: &[f64],
    w: W,
    out: &mut [std::mem::MaybeUninit<f64>],
    alive: &mut [u64],
) {
    let nc = w.get();
    // The ORs in a local array (registers for a fixed width), not through
    // memory from one state to the next.
    let mut local = [0u64; 16];
    let acc = if nc <= local.len() {
        &mut local[..nc]
    } else {
        &mut alive[..nc]
    };
    for ((&x, out), &a) in q.iter().zip(out.chunks_exact_mut(nc)).zip(state_atom) {
        let a = a as usize;
        for ((y, &l), acc) in out
            .iter_mut()
            .zip(&table[a * nc..(a + 1) * nc])
            .zip(acc.iter_mut())
        {
            let v = x * l;
            y.write(v);
            *acc |= v.to_bits() << 1;
        }
    }
    if nc <= local.len() {
        alive[..nc].copy_from_slice(&local[..nc]);
    }
}

/// [`products`] of the live classes `keep` only, in their order.
#[inline(never)]
fn live_products(
    q: &[f64],
    state_atom: &[u32],
    table: &[f64],
    nc: usize,
    keep: &[(u32, u32)],
    out: &mut [std::mem::MaybeUninit<f64>],
) {
    let na = q.len() / state_atom.len().max(1);
    for ((row, out), &a) in q
        .chunks_exact(na)
        .zip(out.chunks_exact_mut(keep.len()))
        .zip(state_atom)
    {
        let column = &table[a as usize * nc..(a as usize + 1) * nc];
        for (y, &(o, c)) in out.iter_mut().zip(keep) {
            y.write(row[o as usize] * column[c as usize]);
        }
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
    fn both_bounds_of_the_lazy_greedy_hold() {
        // Random sources (some zero likelihoods: infinite divergences) and
        // beliefs (some zero entries), the quick and the refined bound.
        use rand::{RngExt, SeedableRng};
        let mut r = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        for trial in 0..3000 {
            let (n, m) = (r.random_range(1..8usize), r.random_range(1..5usize));
            let cols: Vec<Vec<f64>> = (0..n)
                .map(|_| {
                    let mut c: Vec<f64> = (0..m)
                        .map(|_| r.random_range(0..4) as f64 * r.random_range(0.0..1.0))
                        .collect();
                    if c.iter().all(|&x| x == 0.0) {
                        c[0] = 1.0;
                    }
                    let t: f64 = c.iter().sum();
                    c.iter().map(|x| x / t).collect()
                })
                .collect();
            let src = Source::from_fn(m, n, |o, s| cols[s][o]).unwrap();
            let mut b: Vec<f64> = (0..n)
                .map(|_| r.random_range(0..3) as f64 * r.random_range(0.0..1.0))
                .collect();
            if b.iter().all(|&x| x == 0.0) {
                b[0] = 1.0;
            }
            let t: f64 = b.iter().sum();
            b.iter_mut().for_each(|x| *x /= t);
            let f = mutual_information(&b, &[&src]);
            let quick = quick_bound(&b, &src);
            let refined = single_bound(&b, belief_mass(&b), &src, &mut Vec::new());
            assert!(quick >= f && refined >= f, "{trial}: {quick} {refined} {f}");
        }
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
