//! [`JointReadings`]: the joint reading classes of a chosen set `A` and the
//! evaluation of `f(A ∪ {j})` for candidates `j` (Algorithm 1, line 5;
//! equations 5 to 7 restricted to one more source).

use super::Scratch;
use super::belief_mass;
use super::joint_terms::same_dense_shape;
use super::kernels::{sum_of_terms, sum_of_terms_pair};
use crate::fastmath;
use crate::source::Source;

/// The terms of a batch of evaluations: every candidate's `p`, their
/// weights, and where each candidate's end.
pub(super) struct Terms {
    pub(super) probs: Vec<f64>,
    pub(super) weights: Vec<f64>,
    pub(super) ends: Vec<usize>,
}

/// The joint reading classes that an evaluation runs against: those of the
/// chosen set, or of the empty set.
pub(super) struct Classes<'a> {
    /// State-major `q_{o_A}(s)`.
    pub(super) q: Rows<'a>,
    /// `m_{o_A}`.
    pub(super) mult: &'a [f64],
    /// `P(o_A)`.
    pub(super) mass: &'a [f64],
    /// `H(ω^A | s)`.
    pub(super) noise: f64,
    /// Whether `A = ∅`.
    pub(super) empty: bool,
}

/// The rows `q_{o_A}(s)` (one lane per joint class `o_A`) of the state-major
/// table that an evaluation reads for the states it needs.
#[derive(Clone, Copy)]
pub(super) enum Rows<'a> {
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
    pub(super) fn row_into(self, s: usize, out: &mut [f64]) {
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
/// over `j`'s state atoms `a`; the biggest atom (the source's `big_atom`) gets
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
    pub(super) n_states: usize,
    /// The belief.
    pub(super) b: Vec<f64>,
    /// `Σ_s b(s)`.
    pub(super) b_mass: f64,
    /// State-major `q_{o_A}(s)`: entry `s * n_classes() + o_A`, so that
    /// an evaluation reads every joint class of a state together and
    /// vectorises across them.
    pub(super) q: Vec<f64>,
    /// `m_{o_A}`.
    pub(super) mult: Vec<f64>,
    /// `P(o_A)`.
    pub(super) mass: Vec<f64>,
    /// `H(ω^A | s)`.
    pub(super) noise: f64,
    /// `f(A)`.
    pub(super) value: f64,
    /// `|A|`.
    pub(super) len: usize,
    /// Buffers for [`push_known`](Self::push_known).
    pub(super) next_q: Vec<f64>,
    pub(super) next_mult: Vec<f64>,
    pub(super) next_mass: Vec<f64>,
    /// After a first push whose classes all have nonzero probability, `q`
    /// is not stored: its rows are `b(s) P(· | s)` from a copy of the
    /// source's atom-major table and state atoms ([`Rows::Scaled`]), until
    /// a second push needs all of them.
    pub(super) deferred: bool,
    pub(super) first_table: Vec<f64>,
    pub(super) first_atom: Vec<u32>,
    pub(super) scratch: Scratch,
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
    pub(super) fn rows(&self) -> Rows<'_> {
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
    /// against the joint classes `cl`: every candidate's terms first, then
    /// their logarithms in one pass and the sums.
    pub(super) fn values_against<'s>(
        &self,
        cl: &Classes<'_>,
        src_of: impl Fn(usize) -> &'s Source,
        noises: &mut [f64],
        values: &mut [f64],
        scratch: &mut Scratch,
    ) {
        debug_assert!(noises.len() == values.len());
        let mut terms = Terms {
            probs: std::mem::take(&mut scratch.probs),
            weights: std::mem::take(&mut scratch.weights),
            ends: std::mem::take(&mut scratch.ends),
        };
        terms.probs.clear();
        terms.weights.clear();
        terms.ends.clear();
        self.collect_terms(cl, &src_of, noises, scratch, &mut terms);
        self.sum_terms(cl, &src_of, noises, values, scratch, &terms);
        scratch.probs = terms.probs;
        scratch.weights = terms.weights;
        scratch.ends = terms.ends;
    }

    /// The terms `p` and weights `m_{o_A} m_c` of every candidate, appended
    /// to `terms` (candidate `i`'s end at `terms.ends[i]`), and the noise
    /// terms still NaN in `noises`. Two candidates of the same dense shape
    /// against one joint class are interleaved (bit for bit two single
    /// evaluations).
    pub(super) fn collect_terms<'s>(
        &self,
        cl: &Classes<'_>,
        src_of: &impl Fn(usize) -> &'s Source,
        noises: &mut [f64],
        scratch: &mut Scratch,
        terms: &mut Terms,
    ) {
        let count = noises.len();
        let n = self.n_states;
        let Terms {
            probs,
            weights,
            ends,
        } = terms;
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
                    probs,
                    weights,
                    ends,
                );
                for k in [i - 1, i] {
                    if noises[k].is_nan() {
                        noises[k] = self.source_noise(src_of(k), scratch);
                    }
                }
                i += 1;
                continue;
            }
            scratch.joint_terms(src, cl.q, cl.mult, cl.mass, probs, weights);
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
    }

    /// `values[i] = f(A ∪ {src(i)})` from the collected terms: their
    /// logarithms in one batched pass, then each candidate's sum on its own
    /// (two at a time, interleaved), minus the noise terms.
    pub(super) fn sum_terms<'s>(
        &self,
        cl: &Classes<'_>,
        src_of: &impl Fn(usize) -> &'s Source,
        noises: &[f64],
        values: &mut [f64],
        scratch: &mut Scratch,
        terms: &Terms,
    ) {
        let count = values.len();
        let n = self.n_states;
        let Terms {
            probs,
            weights,
            ends,
        } = terms;
        // ln p, and 0 where p = 0: a zero term `−w · (±0) · 0` leaves the
        // compensated sums unchanged bit for bit, whatever its weight.
        scratch.logs.resize(probs.len(), 0.0);
        fastmath::ln_of_positive_into(probs, &mut scratch.logs);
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
            .zip(ends.iter())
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
    }
}
