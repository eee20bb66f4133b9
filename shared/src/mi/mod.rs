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

pub use crate::belief::entropy;
use crate::source::Source;
use walk::{expected_noise, joint_reading_entropy};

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
                let $w = $crate::mi::Fixed::<10>;
                $body
            }
            7 => {
                let $w = $crate::mi::Fixed::<7>;
                $body
            }
            5 => {
                let $w = $crate::mi::Fixed::<5>;
                $body
            }
            n => {
                let $w = $crate::mi::Dyn(n);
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

mod bound;
mod joint;
mod joint_terms;
mod kernels;
mod push;
mod scratch;
mod walk;

pub use bound::mutual_information_bound;
pub(crate) use bound::{quick_bound, single_bound};
pub use joint::JointReadings;
pub use scratch::Scratch;

#[cfg(test)]
mod tests;
