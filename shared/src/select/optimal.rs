//! The optimum of equation (8) by brute force ([`optimal_select`], a
//! reference for small instances), and its value alone by branch and bound
//! over the submodular gains ([`optimal_value`], Lemma 1: the experiment's
//! audit of Theorem 1's bound).

use super::common::fits_with;
use super::{
    BUDGET_TOLERANCE, Candidate, MAX_OPTIMAL_CANDIDATES, SelectError, Selection, fits, validate,
};
use crate::limits;
use crate::mi::{JointReadings, Scratch};
use crate::source::Source;

/// The optimum of equation (8) by brute force: every feasible subset is
/// evaluated (incrementally, along a depth-first search in lexicographic
/// order). Ties on the computed value go to the smallest set, then to the
/// lexicographically smallest index list; the chosen indices are
/// increasing. A reference for small instances: refuses more than
/// [`MAX_OPTIMAL_CANDIDATES`] candidates, and
/// ([`SelectError::TooManyReadings`]) a search that would extend a set whose
/// joint table, `|S| × Π |classes|`, would pass
/// [`limits::MAX_JOINT_ENTRIES`].
pub fn optimal_select(
    b: &[f64],
    candidates: &[Candidate<'_>],
    budget: f64,
) -> Result<Selection, SelectError> {
    validate_optimal(b, candidates, budget)?;
    let mut best = Selection::empty();
    let mut evaluations = 0;
    let mut set = Vec::new();
    optimal_dfs(
        candidates,
        budget,
        &JointReadings::new(b),
        &mut set,
        &mut best,
        &mut evaluations,
    )?;
    best.evaluations = evaluations;
    Ok(best)
}

/// [`validate`], and the size cap of the exact searches.
fn validate_optimal(
    b: &[f64],
    candidates: &[Candidate<'_>],
    budget: f64,
) -> Result<(), SelectError> {
    validate(b, candidates, budget)?;
    if candidates.len() > MAX_OPTIMAL_CANDIDATES {
        return Err(SelectError::TooManyForOptimal {
            n: candidates.len(),
            max: MAX_OPTIMAL_CANDIDATES,
        });
    }
    Ok(())
}

/// Whether the joint table of `f_a`'s set with `src`, `|S| × classes(A) ×
/// |classes(src)|`, is within [`limits::MAX_JOINT_ENTRIES`].
fn within_cap(f_a: &JointReadings, src: &Source) -> bool {
    f_a.n_states()
        .max(1)
        .saturating_mul(f_a.n_classes())
        .saturating_mul(src.n_classes())
        <= limits::MAX_JOINT_ENTRIES
}

fn optimal_dfs(
    candidates: &[Candidate<'_>],
    budget: f64,
    f_a: &JointReadings,
    set: &mut Vec<usize>,
    best: &mut Selection,
    evaluations: &mut usize,
) -> Result<(), SelectError> {
    let start = set.last().map_or(0, |&i| i + 1);
    for j in start..candidates.len() {
        if !fits_with(candidates, set, j, budget) {
            continue;
        }
        let v = f_a.value_with(candidates[j].source);
        *evaluations += 1;
        set.push(j);
        // Pre-order visits sets in lexicographic order: replace only on a
        // strictly better value, or an equal value with fewer elements.
        if v > best.mutual_information
            || (v == best.mutual_information && set.len() < best.chosen.len())
        {
            best.chosen.clone_from(set);
            best.mutual_information = v;
        }
        if (j + 1..candidates.len()).any(|i| fits_with(candidates, set, i, budget)) {
            let src = candidates[j].source;
            if !within_cap(f_a, src) {
                return Err(SelectError::TooManyReadings {
                    sources: set.len(),
                    max: limits::MAX_JOINT_ENTRIES,
                });
            }
            let mut child = f_a.clone();
            child.push_known(src, v);
            optimal_dfs(candidates, budget, &child, set, best, evaluations)?;
        }
        set.pop();
    }
    Ok(())
}

/// The optimum's value of equation (8), `max f(A)` over the feasible sets,
/// by branch and bound: the same value as [`optimal_select`] (up to the
/// rounding of the order in which a set's sources are folded in) with far
/// fewer evaluations, for auditing a policy against the optimum at runtime.
///
/// Candidates are searched in decreasing singleton value. A branch that adds
/// sources `R` to a set `S` is cut when `f(S) + max Σ_{j ∈ R} Δ_j(S)` (the
/// fractional knapsack of the gains over the remaining budget) is no more
/// than the best value found: by submodularity (the Lemma) `f(S ∪ R) ≤ f(S) +
/// Σ_{j ∈ R} Δ_j(S)`, so no set in it is better. Same limits and errors as
/// [`optimal_select`].
///
/// A node's children are evaluated in one batch with reused buffers, and
/// each candidate's noise term `H(ω^j | s)` (independent of the set) is
/// computed once: bit for bit what one [`JointReadings::value_with`] per
/// set gives. Children no two of which fit together are leaves: only the
/// best matters, so they are evaluated one by one in decreasing bound until
/// none can beat the best found (the lazy greedy's rule).
pub fn optimal_value(
    b: &[f64],
    candidates: &[Candidate<'_>],
    budget: f64,
) -> Result<f64, SelectError> {
    validate_optimal(b, candidates, budget)?;
    let root = JointReadings::new(b);
    let fitting: Vec<usize> = (0..candidates.len())
        .filter(|&j| fits(candidates[j].cost, budget))
        .collect();
    let mut search = Bound {
        candidates,
        budget,
        order: Vec::new(),
        noises: vec![f64::NAN; candidates.len()],
        best: 0.0,
        scratch: Scratch::default(),
        batch_noise: Vec::new(),
        batch_value: Vec::new(),
    };
    let singles = search.values(&root, &fitting);
    let mut order: Vec<(usize, f64)> = fitting.into_iter().zip(singles).collect();
    order.sort_by(|x, y| y.1.total_cmp(&x.1).then(x.0.cmp(&y.0)));
    let gains: Vec<f64> = order.iter().map(|&(_, v)| v).collect();
    search.order = order.into_iter().map(|(j, _)| j).collect();
    search.branch(&root, 0.0, 0.0, 0, &gains, 0)?;
    Ok(search.best)
}

/// The state of [`optimal_value`]'s search.
struct Bound<'a, 'c> {
    candidates: &'a [Candidate<'c>],
    budget: f64,
    /// Candidate indices in decreasing singleton value.
    order: Vec<usize>,
    /// Per candidate: `H(ω^j | s)`, NaN until its first evaluation.
    noises: Vec<f64>,
    best: f64,
    scratch: Scratch,
    batch_noise: Vec<f64>,
    batch_value: Vec<f64>,
}

impl Bound<'_, '_> {
    /// `f(S ∪ {j})` for each `j` of `which` (`f_s`: `S`), in batches of at
    /// most `MAX_JOINT_ENTRIES / |S|` terms (as the greedy's); the noises
    /// are learnt on the way.
    fn values(&mut self, f_s: &JointReadings, which: &[usize]) -> Vec<f64> {
        let candidates = self.candidates;
        self.batch_noise.clear();
        self.batch_noise
            .extend(which.iter().map(|&j| self.noises[j]));
        self.batch_value.clear();
        self.batch_value.resize(which.len(), 0.0);
        let limit = (limits::MAX_JOINT_ENTRIES / f_s.n_states().max(1)).max(1);
        let na = f_s.n_classes();
        let mut start = 0;
        while start < which.len() {
            let (mut end, mut terms) = (start, 0usize);
            while end < which.len() {
                let t = na.saturating_mul(candidates[which[end]].source.n_classes());
                if end > start && terms.saturating_add(t) > limit {
                    break;
                }
                terms = terms.saturating_add(t);
                end += 1;
            }
            let part = &which[start..end];
            f_s.values_with_batch_by(
                |r| candidates[part[r]].source,
                &mut self.batch_noise[start..end],
                &mut self.batch_value[start..end],
                &mut self.scratch,
            );
            start = end;
        }
        for (&j, &noise) in which.iter().zip(&self.batch_noise) {
            self.noises[j] = noise;
        }
        self.batch_value.clone()
    }

    /// Explores the sets `S ∪ {order[p]} ∪ ...` for `p ≥ start`, where `S`
    /// (`f_s`, value `v_s`, cost `spent`, `depth` sources) has gains
    /// `gains[p - start] = Δ_{order[p]}(S)` (−∞ where it does not fit).
    // Long: the branch and bound's step (the children's values in one batch,
    // the bounds, the recursion) over buffers it reuses; split, each part would
    // take the same eight arguments.
    fn branch(
        &mut self,
        f_s: &JointReadings,
        v_s: f64,
        spent: f64,
        start: usize,
        gains: &[f64],
        depth: usize,
    ) -> Result<(), SelectError> {
        for p in start..self.order.len() {
            let gain = gains[p - start];
            if gain == f64::NEG_INFINITY {
                continue;
            }
            // Every set left at this level holds order[p..] only.
            if v_s + self.knapsack(&gains[p - start..], p, spent) <= self.best {
                return Ok(());
            }
            let j = self.order[p];
            let v_j = v_s + gain;
            if v_j > self.best {
                self.best = v_j;
            }
            let spent_j = spent + self.candidates[j].cost;
            let rest = p + 1;
            let child_fits: Vec<bool> = (rest..self.order.len())
                .map(|q| fits(spent_j + self.candidates[self.order[q]].cost, self.budget))
                .collect();
            if !child_fits.iter().any(|&f| f) {
                continue;
            }
            // The children's gains are at most the parent's (submodularity):
            // bound with those before evaluating any.
            let inherited: Vec<f64> = (rest..self.order.len())
                .zip(&child_fits)
                .map(|(q, &f)| {
                    if f {
                        gains[q - start]
                    } else {
                        f64::NEG_INFINITY
                    }
                })
                .collect();
            if v_j + self.knapsack(&inherited, rest, spent_j) <= self.best {
                continue;
            }
            let src = self.candidates[j].source;
            if !within_cap(f_s, src) {
                return Err(SelectError::TooManyReadings {
                    sources: depth + 1,
                    max: limits::MAX_JOINT_ENTRIES,
                });
            }
            let mut child = f_s.clone();
            child.push_known(src, v_j);
            let fitting: Vec<usize> = (rest..self.order.len())
                .zip(&child_fits)
                .filter(|&(_, &f)| f)
                .map(|(q, _)| self.order[q])
                .collect();
            if self.no_two_fit(spent_j, &fitting) {
                let leaves = (rest..self.order.len())
                    .zip(&child_fits)
                    .filter(|&(_, &f)| f)
                    .map(|(q, _)| (gains[q - start], self.order[q]))
                    .collect();
                self.best_leaf(&child, v_j, leaves);
                continue;
            }
            let mut values = self.values(&child, &fitting).into_iter();
            let child_gains: Vec<f64> = child_fits
                .iter()
                .map(|&f| match f.then(|| values.next()).flatten() {
                    Some(v) => v - v_j,
                    None => f64::NEG_INFINITY,
                })
                .collect();
            self.branch(&child, v_j, spent_j, rest, &child_gains, depth + 1)?;
        }
        Ok(())
    }

    /// Whether no two of the candidates `which` fit together after
    /// `spent`: then they are leaves of the search.
    fn no_two_fit(&self, spent: f64, which: &[usize]) -> bool {
        let (mut c1, mut c2) = (f64::INFINITY, f64::INFINITY);
        for &j in which {
            let c = self.candidates[j].cost;
            if c < c1 {
                (c1, c2) = (c, c1);
            } else if c < c2 {
                c2 = c;
            }
        }
        which.len() < 2 || !fits(spent + c1 + c2, self.budget)
    }

    /// The best of the sets `S ∪ {j}` (`f_s`: `S`, value `v_s`) for the
    /// `leaves` `(bound, j)`, lazily as the lazy greedy does: in decreasing
    /// bound (the parent's gain of `j`, which by submodularity bounds its
    /// gain here), until the bound cannot beat the best value found. Only
    /// the best leaf matters, and the first evaluations usually settle it.
    fn best_leaf(&mut self, f_s: &JointReadings, v_s: f64, mut leaves: Vec<(f64, usize)>) {
        // Stable: equal bounds keep the search's order.
        leaves.sort_by(|x, y| y.0.total_cmp(&x.0));
        for (bound, j) in leaves {
            if v_s + bound <= self.best {
                break;
            }
            let v = self.values(f_s, &[j])[0];
            // As a leaf's branch would: `f(S) + Δ_j(S)`.
            let v_j = v_s + (v - v_s);
            if v_j > self.best {
                self.best = v_j;
            }
        }
    }

    /// The fractional knapsack of `gains` (those of `order[first..]`, −∞ for
    /// the ones that do not fit alone) within the budget left after
    /// `spent`: an upper bound on what any feasible subset of them adds.
    fn knapsack(&self, gains: &[f64], first: usize, spent: f64) -> f64 {
        let mut items: Vec<(f64, f64)> = gains
            .iter()
            .enumerate()
            .filter(|&(_, &g)| g > 0.0)
            .map(|(i, &g)| (g, self.candidates[self.order[first + i]].cost))
            .collect();
        items.sort_by(|x, y| (y.0 / y.1).total_cmp(&(x.0 / x.1)));
        let mut room = self.budget + BUDGET_TOLERANCE - spent;
        let mut total = 0.0;
        for (g, c) in items {
            if room <= 0.0 {
                break;
            }
            if c <= room {
                total += g;
                room -= c;
            } else {
                total += g * room / c;
                room = 0.0;
            }
        }
        total
    }
}
