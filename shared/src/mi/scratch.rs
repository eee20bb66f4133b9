//! [`Scratch`]: the reusable buffers of an evaluation, and the steps of an
//! evaluation against one joint class (the atom masses `M(a)`, the class
//! probabilities `p_c`, the noise term `H(ω^j | s)` of equation 7).

use super::kernels::{Sum, two_sum};
use crate::source::Source;

/// Reusable buffers for [`JointReadings`] evaluations, so that evaluating a
/// candidate (Algorithm 1, line 5) allocates nothing once they have grown.
#[derive(Clone, Debug, Default)]
pub struct Scratch {
    pub(super) m_hi: Vec<f64>,
    pub(super) m_lo: Vec<f64>,
    /// `M(a)`.
    pub(super) mx: Vec<f64>,
    /// `p_c`.
    pub(super) p: Vec<f64>,
    /// Every `p` of one evaluation (zeros replaced by 1), then their logs.
    pub(super) logs: Vec<f64>,
    /// The weights `m_{o_A} m_c` of `logs`.
    pub(super) weights: Vec<f64>,
    /// The probabilities `p` of `logs`.
    pub(super) probs: Vec<f64>,
    /// Batched evaluations: where each candidate's terms end.
    pub(super) ends: Vec<usize>,
    /// Per joint class: the compensated sum of the small atoms' masses.
    pub(super) s_hi: Vec<f64>,
    pub(super) s_lo: Vec<f64>,
    /// Per new joint class: the OR of its `q`'s bits (nonzero iff alive).
    pub(super) alive: Vec<u64>,
    /// The live new joint classes `(o, c)`, in order.
    pub(super) keep: Vec<(u32, u32)>,
    /// Per atom and joint class: the largest `q` (for liveness).
    pub(super) qmax: Vec<f64>,
    /// One row of `q` (deferred rows, [`Rows::Scaled`]).
    pub(super) row: Vec<f64>,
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
    pub(super) fn prepare(&mut self, src: &Source) {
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
    pub(super) fn atom_masses(&mut self, src: &Source, q: &[f64], mass: f64) {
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
    /// read; see `ClassSum`). A plain sum in the canonical
    /// exception order where that order is unambiguous, compensated
    /// otherwise (either way mirror-image sources tie); clamped at 0.
    #[inline]
    pub(super) fn class_probabilities_into(mx: &[f64], src: &Source, mass: f64, out: &mut [f64]) {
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
    pub(super) fn noise_from_masses(&self, src: &Source) -> f64 {
        let mut noise = Sum::default();
        for (&x, &h) in self.mx.iter().zip(src.atom_entropy()) {
            noise.add(x * h);
        }
        noise.value()
    }
}
