//! The definitions a PBVI run rests on, besides the backup: `Γ_0`'s value
//! (Step 1), the tie rule of every argmax (Steps 3 and 4, and equation 3's
//! `max_α`), and the stopping rule's quantity.

use super::backup::max_of;
use crate::pomdp::Pomdp;

/// Scores within `TIE_TOLERANCE · max(1, |max|)` of the maximum are tied.
///
/// Far above the rounding noise of the scores (about `1e-13` relative here)
/// and far below the differences that matter.
pub const TIE_TOLERANCE: f64 = 1e-10;

/// The lowest score that ties with `max` (see [`TIE_TOLERANCE`]).
#[inline]
pub fn tie_threshold(max: f64) -> f64 {
    max - TIE_TOLERANCE * max.abs().max(1.0)
}

/// The lowest index whose score ties with the maximum (0 when empty).
pub fn argmax(scores: &[f64]) -> usize {
    let threshold = tie_threshold(max_of(scores));
    scores.iter().position(|&x| x >= threshold).unwrap_or(0)
}

/// The stopping-rule quantity: `‖new - old‖₁ / ‖old‖₁`, or `‖new - old‖₁`
/// when `‖old‖₁ = 0`.
pub fn relative_l1_change(old: &[f64], new: &[f64]) -> f64 {
    let change: f64 = old.iter().zip(new).map(|(o, n)| (n - o).abs()).sum();
    let norm: f64 = old.iter().map(|o| o.abs()).sum();
    if norm > 0.0 { change / norm } else { change }
}

/// The initial value `min_{s,a} R(s, a) / (1 - γ)` of every state.
pub fn initial_alpha_value(model: &Pomdp) -> f64 {
    model.min_reward() / (1.0 - model.gamma())
}
