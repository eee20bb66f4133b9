//! [`Selector`]: the reusable buffers of the two greedy variants, one state
//! per algorithm ([`GreedyState`](super::greedy), [`LazyState`](super::lazy))
//! beside the state of a round that both keep (`RoundState`: the chosen set
//! `ι̃` and its joint readings, the remaining candidates `\tilde{I}`, the
//! costs `c_j^β`), and the per-thread `Selector` of the free functions.
//! Algorithm 1, lines 3 to 10 (the loop's bookkeeping: lines 6 and 9).

use super::common::fits_with;
use super::greedy::GreedyState;
use super::lazy::LazyState;
use super::{BUDGET_TOLERANCE, Candidate, fits};
use crate::limits;
use crate::mi::{JointReadings, Scratch};
use crate::source::Source;

/// Reusable buffers for [`greedy_select`](super::greedy_select) and
/// [`lazy_greedy_select`](super::lazy_greedy_select): a caller that selects
/// every step can keep one `Selector` and allocate (almost) nothing per
/// selection. The results are those of the free functions, bit for bit.
#[derive(Clone, Debug, Default)]
pub struct Selector {
    pub(super) round: RoundState,
    pub(super) greedy: GreedyState,
    pub(super) lazy: LazyState,
}

impl Selector {
    /// Empty buffers.
    pub fn new() -> Self {
        Selector::default()
    }
}

/// What both greedy variants keep of a selection: Algorithm 1's `ι̃` (as
/// its joint readings) and `\tilde{I}`, the costs, and the cap's count.
#[derive(Clone, Debug)]
pub(super) struct RoundState {
    pub(super) joint: JointReadings,
    pub(super) scratch: Scratch,
    /// `c_j^β`.
    pub(super) scale: Vec<f64>,
    /// Whether every `c_j^β` is 1.
    pub(super) unit_scale: bool,
    /// The cheapest and the dearest cost.
    pub(super) cost_range: (f64, f64),
    /// Candidates still in play.
    pub(super) remaining: Vec<usize>,
    /// The chosen set in increasing order (for [`fits_with`]).
    pub(super) sorted: Vec<usize>,
    /// `(j, f({j}))` of the first round (Algorithm 1, line 12).
    pub(super) singles: Vec<(usize, f64)>,
    /// The keys (candidates for greedy, groups for lazy) of the evaluations
    /// whose terms `scratch` holds, in batch order: a pick among them joins
    /// `A` from those terms instead of being evaluated again.
    pub(super) held: Vec<usize>,
    /// `|S|` (at least 1).
    pub(super) n_states: usize,
    /// `Π_{j ∈ A} |classes(j)|` of the chosen set (saturating): with
    /// `n_states`, what a candidate's joint table would need (the cap,
    /// [`limits::MAX_JOINT_ENTRIES`]).
    pub(super) classes: usize,
    /// The most classes of any candidate.
    pub(super) max_classes: usize,
}

impl Default for RoundState {
    fn default() -> Self {
        RoundState {
            joint: JointReadings::new(&[]),
            scratch: Scratch::default(),
            scale: Vec::new(),
            unit_scale: false,
            cost_range: (0.0, 0.0),
            remaining: Vec::new(),
            sorted: Vec::new(),
            singles: Vec::new(),
            held: Vec::new(),
            n_states: 1,
            classes: 1,
            max_classes: 0,
        }
    }
}

impl RoundState {
    /// Clears the buffers shared by both greedy variants for a new selection.
    pub(super) fn start(
        &mut self,
        b: &[f64],
        b_mass: f64,
        candidates: &[Candidate<'_>],
        beta: f64,
    ) {
        self.scale.clear();
        // `c^β`, with exact shortcuts for `β = 1` and `β = 0` (where `pow`
        // returns `c` and `1` exactly), the branch outside the loop (inside
        // it, `powf` may be evaluated speculatively for every candidate).
        if beta == 1.0 {
            self.scale.extend(candidates.iter().map(|c| c.cost));
        } else if beta == 0.0 {
            self.scale.resize(candidates.len(), 1.0);
        } else {
            self.scale
                .extend(candidates.iter().map(|c| c.cost.powf(beta)));
        }
        self.cost_range = candidates.iter().fold((f64::INFINITY, 0.0), |(lo, hi), c| {
            (lo.min(c.cost), hi.max(c.cost))
        });
        // `x / 1.0 == x` exactly: unit scales need no division.
        self.unit_scale = self.scale.iter().all(|&c| c == 1.0);
        self.remaining.clear();
        self.remaining.extend(0..candidates.len());
        self.sorted.clear();
        self.singles.clear();
        self.held.clear();
        self.n_states = b.len().max(1);
        self.classes = 1;
        self.max_classes = candidates
            .iter()
            .map(|c| c.source.n_classes())
            .max()
            .unwrap_or(0);
        self.joint.reset_with_mass(b, b_mass);
    }

    /// Keeps the remaining candidates `j` whose joint table with the chosen
    /// set `A` stays within the cap: `|S| × Π_{i ∈ A} |classes(i)| ×
    /// |classes(j)| ≤ limits::MAX_JOINT_ENTRIES`. Below the cap it removes
    /// nothing (one comparison); past it the set stops growing.
    pub(super) fn retain_within_cap(&mut self, candidates: &[Candidate<'_>]) {
        let room = limits::MAX_JOINT_ENTRIES / self.n_states / self.classes.max(1);
        if self.max_classes <= room {
            return;
        }
        self.remaining
            .retain(|&j| candidates[j].source.n_classes() <= room);
    }

    /// `j` joins the chosen set: its classes count towards the cap.
    pub(super) fn count_classes(&mut self, candidates: &[Candidate<'_>], j: usize) {
        self.classes = self
            .classes
            .saturating_mul(candidates[j].source.n_classes().max(1));
    }

    /// `x / c_j^β` (exactly `x` when every scale is 1).
    #[inline]
    pub(super) fn ratio(&self, x: f64, j: usize) -> f64 {
        if self.unit_scale {
            x
        } else {
            x / self.scale[j]
        }
    }

    /// Keeps the remaining candidates `j` for which `sorted ∪ {j}` fits.
    pub(super) fn retain_fitting(&mut self, candidates: &[Candidate<'_>], budget: f64) {
        // Shortcuts where rounding cannot decide: every `sorted ∪ {j}` summed
        // in any order is within a relative `(|sorted| + 1) ε` of
        // `spent + c_j`, so if even the dearest fits by four times that margin,
        // all fit; if even the cheapest misses by as much, none does.
        let spent: f64 = self.sorted.iter().map(|&i| candidates[i].cost).sum();
        let margin = 4.0 * (self.sorted.len() + 2) as f64 * f64::EPSILON;
        // (`fits` compares with the same rounded `budget + tolerance`.)
        if (spent + self.cost_range.1) * (1.0 + margin) <= budget + BUDGET_TOLERANCE {
            return;
        }
        if (spent + self.cost_range.0) * (1.0 - margin)
            > (budget + BUDGET_TOLERANCE) * (1.0 + margin)
        {
            self.remaining.clear();
            return;
        }
        if self.sorted.is_empty() {
            // `0 + c_j = c_j`: each candidate on its own.
            self.remaining.retain(|&j| fits(candidates[j].cost, budget));
            return;
        }
        let mut kept = 0;
        for r in 0..self.remaining.len() {
            let j = self.remaining[r];
            if fits_with(candidates, &self.sorted, j, budget) {
                self.remaining[kept] = j;
                kept += 1;
            }
        }
        self.remaining.truncate(kept);
    }

    /// `A ← A ∪ {src}` (Algorithm 1, line 7) for the previous pick, of key
    /// `key` (see `held`), value `value` and noise term `noise`: from the
    /// terms of its evaluation if `scratch` still holds them (bit for bit
    /// what evaluating it again gives), else by evaluating it.
    pub(super) fn push_pick(&mut self, src: &Source, key: usize, value: f64, noise: f64) {
        match self.held.iter().position(|&k| k == key) {
            Some(i) if !noise.is_nan() => {
                let probs = self.scratch.candidate_probs(i);
                self.joint.push_evaluated(src, value, noise, probs);
            }
            _ => self.joint.push_known(src, value),
        }
    }
}

thread_local! {
    /// The buffers of [`greedy_select`](super::greedy_select) and
    /// [`lazy_greedy_select`](super::lazy_greedy_select), kept per thread so
    /// that a selection every step allocates nothing once they have grown (a
    /// [`Selector`]'s results do not depend on its history).
    static SELECTOR: std::cell::RefCell<Selector> = std::cell::RefCell::new(Selector::new());
}

/// Runs `f` with this thread's [`Selector`] (a fresh one if it is in use).
pub(super) fn with_selector<T>(f: impl FnOnce(&mut Selector) -> T) -> T {
    let mut f = Some(f);
    let reused = SELECTOR.try_with(|cell| {
        cell.try_borrow_mut()
            .ok()
            .map(|mut selector| (f.take().expect("not yet called"))(&mut selector))
    });
    match (reused, f) {
        (Ok(Some(out)), _) => out,
        (_, Some(f)) => f(&mut Selector::new()),
        (_, None) => unreachable!("f ran but returned nothing"),
    }
}
