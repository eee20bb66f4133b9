//! Random-k: a uniformly random feasible subset of size `k` (the paper's
//! "random selection" baseline), exactly uniform, by rejection and an exact
//! fallback.

use rand::RngExt;

use super::{Candidate, SelectError, Selection, fits, total_cost, validate};
use crate::mi::mutual_information;
use crate::source::Source;

/// How many uniform draws random-k tries before its exact fallback.
const RANDOM_TRIES: usize = 64;

/// Work cap (search nodes) of random-k's exact fallback.
const RANDOM_NODE_CAP: u64 = 1 << 26;

/// A uniformly random subset of size `k` among those that fit, independent of
/// the belief; if no subset of size `k` fits, of size `k − 1`, and so on (the
/// empty set if nothing fits). `k` larger than the number of candidates means
/// all of them.
///
/// Exactly uniform: up to 64 uniform `k`-subsets (Floyd's algorithm) are
/// drawn and the first that fits is taken; if none does, the feasible
/// subsets are counted by a depth-first search in index order (pruned by the
/// cheapest remaining cost) and one is drawn by rank. A rejection step that
/// succeeds is uniform over the feasible subsets, and so is the fallback, so
/// the mixture is too. The chosen indices are increasing; `evaluations` is 1
/// (the reported `f(ι)`), 0 for the empty set. Fails with
/// [`SelectError::RandomTooHard`] if the count needs more than 2^26 search
/// nodes (a tight budget among very many subsets).
pub fn random_select(
    b: &[f64],
    candidates: &[Candidate<'_>],
    budget: f64,
    k: usize,
    rng: &mut impl rand::Rng,
) -> Result<Selection, SelectError> {
    validate(b, candidates, budget)?;
    let n = candidates.len();
    let costs: Vec<f64> = candidates.iter().map(|c| c.cost).collect();
    // suffix_min[i] = min_{j ≥ i} c_j.
    let mut suffix_min = vec![f64::INFINITY; n + 1];
    for i in (0..n).rev() {
        suffix_min[i] = suffix_min[i + 1].min(costs[i]);
    }
    let mut by_cost: Vec<usize> = (0..n).collect();
    by_cost.sort_by(|&x, &y| costs[x].total_cmp(&costs[y]).then(x.cmp(&y)));
    let mut taken = vec![false; n];
    for size in (1..=k.min(n)).rev() {
        if fits(total_cost(candidates, &by_cost[..size]), budget) {
            for _ in 0..RANDOM_TRIES {
                let set = floyd_sample(n, size, rng, &mut taken);
                if fits(total_cost(candidates, &set), budget) {
                    return Ok(report(b, candidates, set));
                }
            }
        }
        let mut nodes = 0;
        let count = count_feasible(&costs, &suffix_min, budget, 0, size, 0.0, &mut nodes)
            .ok_or(SelectError::RandomTooHard { k })?;
        if count > 0 {
            let rank = rng.random_range(0..count);
            let mut set = Vec::with_capacity(size);
            nth_feasible(&costs, &suffix_min, budget, 0, size, 0.0, rank, &mut set);
            return Ok(report(b, candidates, set));
        }
    }
    Ok(Selection::empty())
}

/// A uniform `size`-subset of `0..n`, sorted (Floyd's algorithm). `taken` is
/// scratch of length `n`, all false on entry and on return.
fn floyd_sample(n: usize, size: usize, rng: &mut impl rand::Rng, taken: &mut [bool]) -> Vec<usize> {
    let mut set = Vec::with_capacity(size);
    for j in n - size..n {
        let t = rng.random_range(0..=j);
        let x = if taken[t] { j } else { t };
        taken[x] = true;
        set.push(x);
    }
    for &x in &set {
        taken[x] = false;
    }
    set.sort_unstable();
    set
}

/// Whether some extension of a partial set (total `partial`, `r` more picks
/// from indices `≥ i`) can still fit: each pick costs at least
/// `suffix_min[i]`, and floating-point addition is monotone.
fn can_fit(suffix_min: &[f64], budget: f64, i: usize, r: usize, partial: f64) -> bool {
    let mut lower = partial;
    for _ in 0..r {
        lower += suffix_min[i];
    }
    fits(lower, budget)
}

/// The number of feasible sets that extend a partial set (sum `partial` of
/// costs, `r` more picks from indices `≥ i`, summed in index order); `None`
/// past the node cap.
fn count_feasible(
    costs: &[f64],
    suffix_min: &[f64],
    budget: f64,
    i: usize,
    r: usize,
    partial: f64,
    nodes: &mut u64,
) -> Option<u64> {
    *nodes += 1;
    if *nodes > RANDOM_NODE_CAP {
        return None;
    }
    if r == 0 {
        return Some(u64::from(fits(partial, budget)));
    }
    let mut count = 0;
    for j in i..=costs.len() - r {
        if !can_fit(suffix_min, budget, j, r, partial) {
            break;
        }
        count += count_feasible(
            costs,
            suffix_min,
            budget,
            j + 1,
            r - 1,
            partial + costs[j],
            nodes,
        )?;
    }
    Some(count)
}

/// Appends to `set` the feasible extension of rank `rank` in index order
/// (the order [`count_feasible`] counts in).
#[allow(clippy::too_many_arguments)]
fn nth_feasible(
    costs: &[f64],
    suffix_min: &[f64],
    budget: f64,
    i: usize,
    r: usize,
    partial: f64,
    mut rank: u64,
    set: &mut Vec<usize>,
) {
    if r == 0 {
        return;
    }
    for j in i..=costs.len() - r {
        let mut nodes = 0;
        let below = count_feasible(
            costs,
            suffix_min,
            budget,
            j + 1,
            r - 1,
            partial + costs[j],
            &mut nodes,
        )
        .unwrap_or(0);
        if rank < below {
            set.push(j);
            nth_feasible(
                costs,
                suffix_min,
                budget,
                j + 1,
                r - 1,
                partial + costs[j],
                rank,
                set,
            );
            return;
        }
        rank -= below;
    }
}

/// A selection with its reported `f(ι)`.
fn report(b: &[f64], candidates: &[Candidate<'_>], chosen: Vec<usize>) -> Selection {
    let sources: Vec<&Source> = chosen.iter().map(|&i| candidates[i].source).collect();
    Selection {
        mutual_information: mutual_information(b, &sources),
        evaluations: 1,
        chosen,
    }
}
