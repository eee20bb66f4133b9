//! Mutual information by the book: every joint raw reading, every state,
//! equation (7) term by term.
//!
//! No reading classes, no state atoms, no pruning: the cost is
//! `Π_i |Ω_i| × |S| × k`. [`crate::mi`] must agree with it to rounding.

use crate::source::Source;

/// `H(s | ω^ι)` by equation (7), literally:
///
/// ```text
/// −Σ_{ω^{i_1}} … Σ_{ω^{i_k}} Σ_s b(s) Π_j O_j(s, ω^{i_j})
///     ln( b(s) Π_j O_j(s, ω^{i_j}) / Σ_{s'} b(s') Π_j O_j(s', ω^{i_j}) )
/// ```
///
/// with `0 ln 0 = 0`. Every source must have `b.len()` states.
pub fn conditional_entropy(b: &[f64], sources: &[&Source]) -> f64 {
    let k = sources.len();
    let mut reading = vec![0usize; k];
    let mut joint = vec![0.0; b.len()];
    let mut h = 0.0;
    loop {
        for (s, x) in joint.iter_mut().enumerate() {
            *x = b[s];
            for (src, &o) in sources.iter().zip(&reading) {
                *x *= src.likelihood(o)[s];
            }
        }
        let evidence: f64 = joint.iter().sum();
        for &x in &joint {
            if x > 0.0 {
                h -= x * (x / evidence).ln();
            }
        }
        // Next joint reading (odometer over Ω^{i_1} × … × Ω^{i_k}).
        let mut i = 0;
        loop {
            if i == k {
                return h;
            }
            reading[i] += 1;
            if reading[i] < sources[i].n_readings() {
                break;
            }
            reading[i] = 0;
            i += 1;
        }
    }
}

/// `I(s; ω^ι) = H(b) − H(s | ω^ι)` (equations 5 and 6), with `H(b)` summed
/// directly.
pub fn mutual_information(b: &[f64], sources: &[&Source]) -> f64 {
    let h_b: f64 = -b
        .iter()
        .filter(|&&x| x > 0.0)
        .map(|&x| x * x.ln())
        .sum::<f64>();
    h_b - conditional_entropy(b, sources)
}

/// Algorithm 1 with the textbook objective and unit-free costs: the
/// generalized greedy subset (candidate indices in the order picked), ties to
/// the lowest index. A plain reference for the benchmarks; the project's
/// policy is [`crate::select::SelectionPolicy::Greedy`].
pub fn greedy_select(
    b: &[f64],
    sources: &[&Source],
    costs: &[f64],
    budget: f64,
    beta: f64,
) -> Vec<usize> {
    let f = |set: &[usize]| {
        let chosen: Vec<&Source> = set.iter().map(|&i| sources[i]).collect();
        mutual_information(b, &chosen)
    };
    let n = sources.len();
    let mut remaining: Vec<usize> = (0..n).collect();
    let mut chosen: Vec<usize> = Vec::new();
    let mut spent = 0.0;
    let mut f_chosen = 0.0;
    while !remaining.is_empty() {
        // Elements that do not fit now never fit later (line 6 would only
        // discard them): skip them rather than evaluate bigger sets.
        remaining.retain(|&j| spent + costs[j] <= budget + 1e-9);
        let mut best: Option<(usize, f64, f64)> = None;
        for (r, &j) in remaining.iter().enumerate() {
            let mut with = chosen.clone();
            with.push(j);
            let value = f(&with);
            let ratio = (value - f_chosen) / costs[j].powf(beta);
            if best.is_none_or(|(_, best_ratio, _)| ratio > best_ratio) {
                best = Some((r, ratio, value));
            }
        }
        let Some((r, _, value)) = best else { break };
        let j = remaining.remove(r);
        if spent + costs[j] <= budget + 1e-9 {
            chosen.push(j);
            spent += costs[j];
            f_chosen = value;
        }
    }
    let mut best_single: Option<(usize, f64)> = None;
    for (j, &cost) in costs.iter().enumerate().take(n) {
        if cost <= budget + 1e-9 {
            let value = f(&[j]);
            if best_single.is_none_or(|(_, v)| value > v) {
                best_single = Some((j, value));
            }
        }
    }
    match best_single {
        Some((j, value)) if value > f_chosen => vec![j],
        _ => chosen,
    }
}
