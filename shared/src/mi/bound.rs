//! Upper bounds on `f({j}) = I(s; ω^j)` without a logarithm, from the
//! divergences a [`Source`] precomputes between its atoms: the lazy greedy's
//! first scores (Algorithm 1, line 5, with Minoux's stale bounds; the
//! "golden formula" `Σ_s b(s) D(P(· | s) ‖ r) ≥ I(s; ω)`).

use super::belief_mass;
use crate::source::Source;

/// An upper bound on `f({src}) = I(s; ω)`, without a logarithm: never below
/// what [`mutual_information`]`(b, &[src])` returns (a margin of `1e-12`
/// absolute and relative covers the rounding of both), `+∞` if `src` keeps no
/// divergence table (`Source::divergence_to`) or its size differs from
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
/// are 0), one dot product with `Source::small_divergence_to_big`. Tight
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
