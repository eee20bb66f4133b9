//! The best alpha vector at a sparse belief, `argmax_i α_i · b` (lowest
//! index on ties): the same vector, so the same action, as the scan of
//! every vector ([`super::best_action_reference`]), found by computing in
//! full only the vectors that cheaper sums cannot rule out.
//!
//! Every dot product that is compared is the policy's values summed as
//! [`super::super::sparse::dot`] sums them (from `-0.0`, over the support
//! in its order): the same floats as the reference's. The cheaper sums are
//! in single precision, over the values stored by state
//! ([`super::columns`]), widened by a bound on their error
//! ([`BestVector::margin`]). Two of them, by the belief:
//!
//! - **Estimated** (a support of at most [`BY_STATE_SUPPORT`] states, or
//!   one whose mass is spread): every `α_i · b` in single precision, four
//!   states a pass over the columns; the candidates are the vectors whose
//!   estimate is within the margin of the dot product of the vector of the
//!   best estimate.
//! - **Bounded** (a wider support with most of its mass on a few states: a
//!   maze's belief, whose noisy sensors leave every cell a little mass):
//!   split the support into the [`HEAVY`] heaviest states `H` and the rest
//!   `L`. Then `α_i · b <= Σ_{s∈H} b(s) α_i(s) + Σ_B m_B max_{s∈B}
//!   α_i(s)`, `m_B` the mass of `L` in block `B`: a bound of a few products
//!   per vector, first for groups of vectors, then for the vectors of the
//!   groups that can win ([`BestVector::bound_candidates`]).
//!
//! Values too large for single precision, a policy too large for its
//! columns or a NaN where it matters: every vector in full, four at a time.

use crate::pbvi::AlphaVector;

use super::super::sparse::dot;
use super::columns::{BLOCK, Columns, GROUP};

/// States of the bound's exact part `H`.
pub(super) const HEAVY: usize = 8;

/// Supports up to this size are estimated, not bounded: the bound would
/// cost more (measured on Tag, whose supports are of about 25 states).
pub(super) const BY_STATE_SUPPORT: usize = 32;

/// The most mass outside `H` for the bounded scan: above it the bound
/// keeps most vectors, and the estimate is cheaper.
pub(super) const MAX_TAIL: f64 = 0.25;

/// Magnitudes of alpha values up to which single precision holds every
/// sum of the estimates and bounds with room (`f32::MAX` is about
/// `3.4e38`).
const MAX_MAGNITUDE: f64 = 1e30;

/// Supports up to which the error analysis of the single-precision sums
/// holds with room (`k 2^-24` small).
const MAX_SUPPORT: usize = 1 << 20;

/// A policy's alpha vectors arranged for finding the best at a belief, with
/// the work space of one search.
pub(super) struct BestVector<'p> {
    vectors: &'p [AlphaVector],
    columns: Columns<'p>,
    /// Per block (by number): the tail's mass in it, zero between
    /// searches.
    block_mass: Vec<f64>,
    /// `H`'s states and masses.
    heavy: Vec<(u32, f64)>,
    /// The blocks that the tail touches, and its mass in each.
    tail: Vec<(u32, f64)>,
    /// Per vector: the estimates or the bounds.
    acc: Vec<f32>,
    /// Per group: the bounds.
    group_acc: Vec<f32>,
    /// Positions in the belief, the [`HEAVY`] heaviest first.
    order: Vec<u32>,
    /// The vectors computed in full, in index order.
    candidates: Vec<u32>,
}

impl<'p> BestVector<'p> {
    /// The search over `vectors` (each of `n_states` values); no column
    /// built yet.
    pub(super) fn new(vectors: &'p [AlphaVector], n_states: usize) -> BestVector<'p> {
        BestVector {
            vectors,
            columns: Columns::new(vectors, n_states),
            block_mass: vec![0.0; n_states.div_ceil(BLOCK)],
            heavy: Vec::new(),
            tail: Vec::new(),
            acc: Vec::new(),
            group_acc: Vec::new(),
            order: Vec::new(),
            candidates: Vec::new(),
        }
    }

    /// The best vector's action at `b` (lowest index on ties); action 0 if
    /// no vector's value exceeds `-∞` (an empty policy), as the reference.
    pub(super) fn action(&mut self, b: &[(u32, f64)]) -> usize {
        let best = if self.vectors.is_empty() {
            None
        } else if (b.len() > BY_STATE_SUPPORT && self.bound_candidates(b, MAX_TAIL))
            || self.estimate_candidates(b)
        {
            self.best_candidate(b)
        } else {
            self.by_vector(b)
        };
        best.map_or(0, |i| self.vectors[i].action)
    }

    /// Every vector's dot product (the module's doc).
    fn by_vector(&mut self, b: &[(u32, f64)]) -> Option<usize> {
        self.candidates.clear();
        self.candidates.extend(0..self.vectors.len() as u32);
        self.best_candidate(b)
    }

    /// The first of [`BestVector::candidates`] with the largest
    /// `sparse::dot` (strictly above `-∞`), four vectors at a time.
    fn best_candidate(&self, b: &[(u32, f64)]) -> Option<usize> {
        let row = |i: u32| self.vectors[i as usize].values.as_slice();
        let mut best = (None, f64::NEG_INFINITY);
        let mut quads = self.candidates.chunks_exact(4);
        for q in &mut quads {
            let values = dot4([row(q[0]), row(q[1]), row(q[2]), row(q[3])], b);
            for (&i, v) in q.iter().zip(values) {
                if v > best.1 {
                    best = (Some(i as usize), v);
                }
            }
        }
        for &i in quads.remainder() {
            let v = dot(row(i), b);
            if v > best.1 {
                best = (Some(i as usize), v);
            }
        }
        best.0
    }

    /// The bound on the error of every single-precision sum at `b`, whose
    /// blocks' values are at most `big` in size: `A (Ŝ (k + 4) 2^-23 + (k +
    /// 4) 2^-148) + (k + 4) 2^-148`; `None` if the values or the support
    /// are too large for it.
    ///
    /// **Why.** Write `C_i` for the computed `sparse::dot(α_i, b)`, `E_i`
    /// for its exact value, `u = 2^-24` (single precision's unit roundoff),
    /// `A = big >= |α_i(s)|` on the support, `S = Σ_s b(s)` and `Ŝ` its
    /// computed value, `k = |b|`. A stored value is `α_i(s)` rounded to
    /// nearest, within `u |α_i(s)|` of it, and so is a mass rounded to
    /// single precision (and a stored maximum of its block's maximum).
    /// A sum of `m` products computed in any order is within `γ_m = mu /
    /// (1 - mu)` times the sum of their magnitudes of its value (Higham,
    /// *Accuracy and Stability of Numerical Algorithms*, 2nd ed., sections
    /// 3.1 and 4.2), in either precision. The estimate `V_i`, a sum of `k`
    /// products of rounded masses and values, is then within `(k + 2) u A
    /// S` of `E_i` to first order, and `C_i` within `γ_k A S <= k 2^-53 A
    /// S`; a bound of [`BestVector::bound_candidates`] sums `|H| + T <= k`
    /// products, rounded the same way, of masses that add up to `S`. The
    /// margin, `(2k + 8) u A Ŝ`, is more than twice `(k + 3) u A S` (which
    /// covers both, `k u` being at most `2^-4`), so it covers the second
    /// order terms and `S <= Ŝ (1 + γ_k)`; the `(k + 4) 2^-148 (A + 1)`
    /// covers underflow (at most `2^-149 A` for a mass rounded to zero or a
    /// subnormal, `2^-150` for a product).
    fn margin(b: &[(u32, f64)], big: f64) -> Option<f64> {
        let k = b.len();
        if big > MAX_MAGNITUDE || big.is_nan() || k > MAX_SUPPORT {
            return None;
        }
        let s_hat: f64 = b.iter().map(|&(_, p)| p).sum();
        let tiny = (k + 4) as f64 * 2f64.powi(-148);
        Some(big * (s_hat * (k + 4) as f64 * 2f64.powi(-23) + tiny) + tiny)
    }

    /// The estimated scan's [`BestVector::candidates`] at `b`: every
    /// vector's estimate `V_i`, block by block (a block built just before
    /// its states are added, while its columns are in the cache), then the
    /// vectors with `V_i >= V* - 2 margin`, `V*` the best estimate. False
    /// (and no candidates) when the columns do not fit, the margin does not
    /// apply or `V*` is not finite.
    ///
    /// **Why a vector left out cannot be the argmax.** `|V_i - C_i|` is at
    /// most the margin for every `i` ([`BestVector::margin`]); let `V* =
    /// V_j`. The argmax, the first `i` with `C_i = M` (the largest of every
    /// `C_i`), has `V_i >= M - margin >= C_j - margin >= V* - 2 margin`: it
    /// is among the candidates, which are taken in index order with a
    /// strict `>`, as the reference does.
    fn estimate_candidates(&mut self, b: &[(u32, f64)]) -> bool {
        self.candidates.clear();
        if !self.columns.fits(b) {
            return false;
        }
        let mut acc = std::mem::take(&mut self.acc);
        acc.clear();
        acc.resize(self.vectors.len(), 0.0);
        let mut rest = b;
        if Columns::blocks_of(b).all(|block| self.columns.is_built(block)) {
            let columns = &self.columns;
            add_products(&mut acc, b, |s| columns.column(s));
            rest = &[];
        }
        while let Some(&(s, _)) = rest.first() {
            let block = s / BLOCK as u32;
            let len = rest
                .iter()
                .take_while(|&&(t, _)| t / BLOCK as u32 == block)
                .count();
            let (run, after) = rest.split_at(len);
            self.columns.ensure(block);
            let columns = &self.columns;
            add_products(&mut acc, run, |s| columns.column(s));
            rest = after;
        }
        let top = f64::from(max32(&acc));
        let found = match Self::margin(b, self.columns.big(b)) {
            Some(margin) if top.is_finite() => {
                keep(
                    &mut self.candidates,
                    &acc,
                    0..acc.len(),
                    top - 2.0 * margin,
                    None,
                );
                true
            }
            _ => false,
        };
        self.acc = acc;
        found
    }

    /// `(j, C_j)` for `j` the first of the largest `acc` in `range`, if
    /// `C_j` is finite.
    fn threshold(
        &self,
        b: &[(u32, f64)],
        acc: &[f32],
        range: std::ops::Range<usize>,
    ) -> Option<(usize, f64)> {
        let j = range.start + first_max32(&acc[range]).unwrap_or(0);
        let theta = dot(&self.vectors[j].values, b);
        theta.is_finite().then_some((j, theta))
    }

    /// The bounded scan's [`BestVector::candidates`] at `b` (a support
    /// wider than [`HEAVY`]), in two levels: the bound of each group (its
    /// vectors' largest values taken as one vector's), then within the
    /// groups whose bound reaches `θ - margin` the bound of each vector;
    /// the candidates are the vectors whose bound reaches `θ - margin`, `θ`
    /// the dot product of the vector of the highest bound in the group of
    /// the highest bound. False (and no candidates) when the bound would
    /// not pay (more mass outside `H` than `max_tail`, or the tail over so
    /// many blocks that the estimate costs less), the columns do not fit,
    /// the margin does not apply or `θ` is not finite.
    ///
    /// **Why a vector left out cannot be the argmax.** Every `b(s) >= 0`
    /// and `α_i(s) <= max_{s∈B} α_i(s)`, so exactly `E_i <= Σ_{s∈H} b(s)
    /// α_i(s) + Σ_B m_B max_{s∈B} α_i(s)`; a group's values are the largest
    /// of its vectors', so its bound is at least each of theirs. The
    /// computed bound is within the margin of that sum and `C_i` of `E_i`
    /// ([`BestVector::margin`]), so `bound + margin >= C_i` for a vector
    /// and for each vector of a group. `θ` is at most the largest `M` of
    /// every `C_i`; the argmax, the first `i` with `C_i = M`, and its group
    /// have `bound + margin >= M >= θ`: it is among the candidates, taken in
    /// index order with a strict `>`, as the reference does.
    // Long: the split of the belief, the groups' bounds, then the vectors'
    // bounds in the groups that reach the threshold, in the proof's order.
    fn bound_candidates(&mut self, b: &[(u32, f64)], max_tail: f64) -> bool {
        let k = b.len();
        self.candidates.clear();
        self.split(b);
        let m_l: f64 = self.tail.iter().map(|&(_, m)| m).sum();
        if m_l > max_tail || 2 * (HEAVY + self.tail.len()) > k || !self.columns.fits(b) {
            return false;
        }
        for block in Columns::blocks_of(b) {
            self.columns.ensure(block);
        }
        self.columns.summarise(b);
        let margin = match Self::margin(b, self.columns.big(b)) {
            Some(m) => m,
            None => return false,
        };
        let mut candidates = std::mem::take(&mut self.candidates);
        let (columns, heavy, tail) = (&self.columns, &self.heavy, &self.tail);
        let mut group_acc = std::mem::take(&mut self.group_acc);
        group_acc.clear();
        group_acc.resize(columns.n_groups(), 0.0);
        bounds(
            &mut group_acc,
            heavy,
            tail,
            |s| columns.group_column(s),
            |block| columns.group_hi(block),
        );
        let n = self.vectors.len();
        let mut acc = std::mem::take(&mut self.acc);
        acc.clear();
        acc.resize(n, 0.0);
        let group = |g: usize| g * GROUP..((g + 1) * GROUP).min(n);
        let runs =
            |groups: std::ops::Range<usize>| group(groups.start).start..group(groups.end - 1).end;
        let vector_bounds = |acc: &mut [f32], range: std::ops::Range<usize>| {
            acc[range.clone()].fill(0.0);
            bounds(
                &mut acc[range.clone()],
                heavy,
                tail,
                |s| &columns.column(s)[range.clone()],
                |block| &columns.hi(block)[range.clone()],
            );
        };
        // θ from the best group's best vector.
        let top = first_max32(&group_acc).unwrap_or(0);
        vector_bounds(&mut acc, group(top));
        let theta = self.threshold(b, &acc, group(top));
        // The groups to look into, by runs of consecutive ones (one pass of
        // the bound each).
        if let Some(theta) = theta {
            let look = |g: usize| g == top || f64::from(group_acc[g]) + margin >= theta.1;
            let mut g = 0;
            while g < group_acc.len() {
                if !look(g) {
                    g += 1;
                    continue;
                }
                let end = (g..group_acc.len())
                    .find(|&h| !look(h))
                    .unwrap_or(group_acc.len());
                let range = runs(g..end);
                if range != group(top) {
                    vector_bounds(&mut acc, range.clone());
                }
                keep(
                    &mut candidates,
                    &acc,
                    range,
                    theta.1 - margin,
                    Some(theta.0),
                );
                g = end;
            }
        }
        let found = theta.is_some();
        self.candidates = candidates;
        (self.acc, self.group_acc) = (acc, group_acc);
        found
    }

    /// `H` (the [`HEAVY`] heaviest states, in any order) into
    /// [`BestVector::heavy`], the rest's blocks and masses into
    /// [`BestVector::tail`].
    fn split(&mut self, b: &[(u32, f64)]) {
        let mut order = std::mem::take(&mut self.order);
        order.clear();
        order.extend(0..b.len() as u32);
        order.select_nth_unstable_by(HEAVY - 1, |&x, &y| {
            b[y as usize].1.total_cmp(&b[x as usize].1)
        });
        let (heavy, light) = order.split_at(HEAVY);
        self.heavy.clear();
        self.heavy.extend(heavy.iter().map(|&x| b[x as usize]));
        self.tail.clear();
        for &x in light {
            let (s, p) = b[x as usize];
            let block = s / BLOCK as u32;
            if self.block_mass[block as usize] == 0.0 {
                self.tail.push((block, 0.0));
            }
            self.block_mass[block as usize] += p;
        }
        for entry in &mut self.tail {
            entry.1 = std::mem::take(&mut self.block_mass[entry.0 as usize]);
        }
        self.order = order;
    }

    /// Every way's best vector at `b`, for the tests: estimated, bounded
    /// whatever the tail's mass (with how many vectors each kept; `None`
    /// where it does not apply), and by vector.
    #[cfg(test)]
    pub(super) fn every_way(&mut self, b: &[(u32, f64)]) -> Ways {
        let estimated = self
            .estimate_candidates(b)
            .then(|| (self.best_candidate(b), self.candidates.len()));
        let bounded = (b.len() > HEAVY && self.bound_candidates(b, f64::INFINITY))
            .then(|| (self.best_candidate(b), self.candidates.len()));
        Ways {
            estimated,
            bounded,
            by_vector: self.by_vector(b),
        }
    }
}

/// Adds to `candidates`, in index order, the vectors of `range` whose
/// estimate or bound `acc[i]` reaches `low`, and `j` if given. The
/// comparison is in single precision against `low` rounded down (the one
/// rounding of `low` is far inside the margin's slack), 32 vectors a mask.
fn keep(
    candidates: &mut Vec<u32>,
    acc: &[f32],
    range: std::ops::Range<usize>,
    low: f64,
    j: Option<usize>,
) {
    let mut low32 = low as f32;
    if f64::from(low32) > low {
        low32 = low32.next_down();
    }
    let first = candidates.len();
    for (c, chunk) in acc[range.clone()].chunks(32).enumerate() {
        let mut mask = 0u32;
        for (l, &v) in chunk.iter().enumerate() {
            mask |= u32::from(v >= low32) << l;
        }
        while mask != 0 {
            candidates.push((range.start + c * 32 + mask.trailing_zeros() as usize) as u32);
            mask &= mask - 1;
        }
    }
    if let Some(j) = j {
        let kept = &candidates[first..];
        if let Err(at) = kept.binary_search(&(j as u32)) {
            candidates.insert(first + at, j as u32);
        }
    }
}

/// The largest of `values` (a NaN is never the largest), eight lanes at a
/// time.
fn max32(values: &[f32]) -> f32 {
    let max = |a: f32, b: f32| if a > b { a } else { b };
    let mut m = [f32::NEG_INFINITY; 8];
    let mut eights = values.chunks_exact(8);
    for e in &mut eights {
        for l in 0..8 {
            m[l] = max(e[l], m[l]);
        }
    }
    let rest = eights
        .remainder()
        .iter()
        .copied()
        .fold(f32::NEG_INFINITY, max);
    m.into_iter().fold(rest, max)
}

/// The first index of the largest value strictly above `-∞` (a NaN is
/// never the largest).
fn first_max32(values: &[f32]) -> Option<usize> {
    let mut best = (None, f32::NEG_INFINITY);
    for (i, &v) in values.iter().enumerate() {
        if v > best.1 {
            best = (Some(i), v);
        }
    }
    best.0
}

/// `acc[i] += Σ_{(s, p) ∈ run} p α_i(s)` in single precision, `α_i(s)` from
/// `column(s)`, four states a pass (an estimate: in any order).
fn add_products<'c>(acc: &mut [f32], run: &[(u32, f64)], column: impl Fn(u32) -> &'c [f32]) {
    let mut quads = run.chunks_exact(4);
    for q in &mut quads {
        let [c0, c1, c2, c3] = [0, 1, 2, 3].map(|x| column(q[x].0));
        let [p0, p1, p2, p3] = [0, 1, 2, 3].map(|x| q[x].1 as f32);
        for ((((a, &v0), &v1), &v2), &v3) in acc.iter_mut().zip(c0).zip(c1).zip(c2).zip(c3) {
            *a += (p0 * v0 + p1 * v1) + (p2 * v2 + p3 * v3);
        }
    }
    match *quads.remainder() {
        [(s0, p0)] => {
            let p0 = p0 as f32;
            for (a, &v0) in acc.iter_mut().zip(column(s0)) {
                *a += p0 * v0;
            }
        }
        [(s0, p0), (s1, p1)] => {
            let (p0, p1) = (p0 as f32, p1 as f32);
            for ((a, &v0), &v1) in acc.iter_mut().zip(column(s0)).zip(column(s1)) {
                *a += p0 * v0 + p1 * v1;
            }
        }
        [(s0, p0), (s1, p1), (s2, p2)] => {
            let (p0, p1, p2) = (p0 as f32, p1 as f32, p2 as f32);
            let (c0, c1, c2) = (column(s0), column(s1), column(s2));
            for (((a, &v0), &v1), &v2) in acc.iter_mut().zip(c0).zip(c1).zip(c2) {
                *a += (p0 * v0 + p1 * v1) + p2 * v2;
            }
        }
        _ => {}
    }
}

/// `out += Σ_{(s, p) ∈ heavy} p x_s + Σ_{(B, m) ∈ tail} m hi_B` in single
/// precision, with `x_s = column(s)` and `hi_B = block_hi(B)` as long as
/// `out`: `H` four states a pass, then a pass per block.
fn bounds<'c>(
    out: &mut [f32],
    heavy: &[(u32, f64)],
    tail: &[(u32, f64)],
    column: impl Fn(u32) -> &'c [f32],
    block_hi: impl Fn(u32) -> &'c [f32],
) {
    add_products(out, heavy, column);
    for &(block, m_b) in tail {
        let m_b = m_b as f32;
        for (a, &h) in out.iter_mut().zip(block_hi(block)) {
            *a += m_b * h;
        }
    }
}

/// What [`BestVector::every_way`] found.
#[cfg(test)]
#[derive(Debug)]
pub(super) struct Ways {
    /// Estimated, and how many vectors it kept.
    pub estimated: Option<(Option<usize>, usize)>,
    /// Bounded, and how many vectors the bound kept.
    pub bounded: Option<(Option<usize>, usize)>,
    /// By vector.
    pub by_vector: Option<usize>,
}

/// Four dot products `v_x · b` at once, each summed as `sparse::dot` does
/// (from `-0.0`, over `b` in order): the same four floats, with four
/// independent chains of additions in flight instead of one.
fn dot4(v: [&[f64]; 4], b: &[(u32, f64)]) -> [f64; 4] {
    let mut x = [-0.0; 4];
    for &(s, p) in b {
        let s = s as usize;
        x[0] += p * v[0][s];
        x[1] += p * v[1][s];
        x[2] += p * v[2][s];
        x[3] += p * v[3][s];
    }
    x
}
