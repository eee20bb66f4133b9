//! Mutual information by the book: every joint raw reading, every state,
//! equation (7) term by term, from likelihood matrices written cell by cell.
//!
//! Nothing here reads [`crate::source::Source`]: a [`Likelihood`] is the dense
//! matrix `P(ω | s)` of the model's definition (for a UAV,
//! [`Likelihood::uav`] writes it from the scenario's sensor and patrol rules
//! in `scenario.md`, "UAVs"). No reading classes, no state atoms, no pruning:
//! the cost is `Π_i |Ω_i| × |S| × k`. [`crate::mi`] must agree with it to
//! rounding.

use crate::scenario::{Patrol, Scenario, UavSensor};

/// A dense likelihood `P(ω | s)`: `rows[ω][s]`, one row per raw reading (no
/// lumping of equal rows or columns).
#[derive(Clone, Debug, PartialEq)]
pub struct Likelihood {
    rows: Vec<Vec<f64>>,
    n_states: usize,
}

impl Likelihood {
    /// `P(ω | s) = p(ω, s)` for `ω < n_readings`, `s < n_states`, taken as
    /// given (the caller's definition; nothing is checked or normalised).
    pub fn from_fn(n_readings: usize, n_states: usize, p: impl Fn(usize, usize) -> f64) -> Self {
        let rows = (0..n_readings)
            .map(|o| (0..n_states).map(|s| p(o, s)).collect())
            .collect();
        Likelihood { rows, n_states }
    }

    /// The likelihood of a UAV with `sensor` whose view is centred on
    /// `center`, on a `width × height` map, from the definition
    /// (`scenario.md`, "UAVs"; [`UavSensor`]):
    ///
    /// - the view is the `fov × fov` block of rows and columns centred on the
    ///   UAV, shifted inward at the border so that it lies on the grid
    ///   (clipped to the map if the map is smaller);
    /// - robot in the view `V`: `hit` on the true cell, `in_view_other`
    ///   split equally over the other `|V| - 1` cells of `V`, and the rest,
    ///   `1 - hit - in_view_other`, split equally over the `n - |V|` cells
    ///   outside it (a share with nowhere to go stays on the true cell);
    /// - robot outside the view: `1 / n` on every cell.
    pub fn uav(width: usize, height: usize, sensor: &UavSensor, center: usize) -> Self {
        let n = width * height;
        let (row, col) = (center / width, center % width);
        // First row (column) of the block: centred, then moved inward.
        let first = |x: usize, side: usize| {
            let fov = sensor.fov.min(side);
            let lowest = x.saturating_sub(sensor.fov / 2);
            lowest.min(side - fov)
        };
        let (r0, c0) = (first(row, height), first(col, width));
        let (r1, c1) = ((r0 + sensor.fov).min(height), (c0 + sensor.fov).min(width));
        let in_view = |cell: usize| {
            let (r, c) = (cell / width, cell % width);
            (r0..r1).contains(&r) && (c0..c1).contains(&c)
        };
        let view_size = (r1 - r0) * (c1 - c0);
        let rest = 1.0 - sensor.hit - sensor.in_view_other;
        Likelihood::from_fn(n, n, |reading, state| {
            if !in_view(state) {
                return 1.0 / n as f64;
            }
            if reading == state {
                let mut p = sensor.hit;
                if view_size == 1 {
                    p += sensor.in_view_other;
                }
                if view_size == n {
                    p += rest.max(0.0);
                }
                p
            } else if in_view(reading) {
                sensor.in_view_other / (view_size - 1) as f64
            } else {
                rest.max(0.0) / (n - view_size) as f64
            }
        })
    }

    /// The likelihood of UAV `k` of `scenario` at step `t`: its sensor (its
    /// own, or the scenario's), at its patrol cell `ring[(t + phase) % len]`
    /// (or its fixed cell).
    pub fn scenario_uav(scenario: &Scenario, k: usize, t: usize) -> Self {
        let uav = &scenario.uavs[k];
        let center = match &uav.patrol {
            Patrol::Fixed { cell } => *cell,
            Patrol::Ring { ring, phase } => {
                let cells = &scenario
                    .rings
                    .iter()
                    .find(|r| &r.name == ring)
                    .unwrap_or_else(|| panic!("UAV {k} patrols an unknown ring '{ring}'"))
                    .cells;
                cells[(t + phase) % cells.len()]
            }
        };
        let sensor = uav.sensor.as_ref().unwrap_or(&scenario.uav_sensor);
        Likelihood::uav(scenario.map.width, scenario.map.height, sensor, center)
    }

    /// `|Ω|`.
    pub fn n_readings(&self) -> usize {
        self.rows.len()
    }

    /// `|S|`.
    pub fn n_states(&self) -> usize {
        self.n_states
    }

    /// `P(ω | s)`.
    pub fn p(&self, o: usize, s: usize) -> f64 {
        self.rows[o][s]
    }

    /// The row `P(ω | ·)`: the factor of equation (4) for reading `ω`.
    pub fn row(&self, o: usize) -> &[f64] {
        &self.rows[o]
    }
}

/// `H(s | ω^ι)` by equation (7), literally:
///
/// ```text
/// −Σ_{ω^{i_1}} … Σ_{ω^{i_k}} Σ_s b(s) Π_j O_j(s, ω^{i_j})
///     ln( b(s) Π_j O_j(s, ω^{i_j}) / Σ_{s'} b(s') Π_j O_j(s', ω^{i_j}) )
/// ```
///
/// with `0 ln 0 = 0`. Every likelihood must have `b.len()` states.
pub fn conditional_entropy(b: &[f64], sources: &[&Likelihood]) -> f64 {
    let k = sources.len();
    let mut reading = vec![0usize; k];
    let mut joint = vec![0.0; b.len()];
    // −Σ x ln(x / evidence) over up to millions of terms: summed with
    // Neumaier's compensation, so that the reference's own rounding stays
    // near 1e-15 instead of growing with the number of joint readings.
    let (mut h, mut carry) = (0.0f64, 0.0f64);
    loop {
        for (s, x) in joint.iter_mut().enumerate() {
            *x = b[s];
            for (src, &o) in sources.iter().zip(&reading) {
                *x *= src.p(o, s);
            }
        }
        let evidence: f64 = joint.iter().sum();
        for &x in &joint {
            if x > 0.0 {
                let term = -(x * (x / evidence).ln());
                let sum = h + term;
                carry += if h.abs() >= term.abs() {
                    (h - sum) + term
                } else {
                    (term - sum) + h
                };
                h = sum;
            }
        }
        // Next joint reading (odometer over Ω^{i_1} × … × Ω^{i_k}).
        let mut i = 0;
        loop {
            if i == k {
                return h + carry;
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

/// `H(b) = −Σ_s b(s) ln b(s)`, with `0 ln 0 = 0`.
pub fn entropy(b: &[f64]) -> f64 {
    -b.iter()
        .filter(|&&x| x > 0.0)
        .map(|&x| x * x.ln())
        .sum::<f64>()
}

/// `I(s; ω^ι) = H(b) − H(s | ω^ι)` (equations 5 and 6), with `H(b)` summed
/// directly.
pub fn mutual_information(b: &[f64], sources: &[&Likelihood]) -> f64 {
    entropy(b) - conditional_entropy(b, sources)
}

/// Ratios within `GREEDY_TIE · max(1, |max|)` of the best count as tied in
/// [`greedy_select`] (the lowest index wins). This reference is accurate to
/// about `1e-12` nats, so closer values are not told apart: the rule is
/// "lowest index among the maximisers", with "maximiser" read up to this
/// reference's own rounding.
pub const GREEDY_TIE: f64 = 1e-10;

/// The budget's slack: a set fits if its cost is at most `budget + 1e-9`.
pub const BUDGET_SLACK: f64 = 1e-9;

/// Algorithm 1, line 13, read with rounding in mind: the best singleton
/// replaces the greedy set only if it is better by more than
/// `SINGLETON_SLACK · (1 + H(b))` nats.
pub const SINGLETON_SLACK: f64 = 1e-10;

/// One step of Algorithm 1 (line 5): for every candidate `j ∉ chosen` such
/// that `chosen ∪ {j}` fits the budget, `(j, (f(chosen ∪ {j}) − f(chosen)) /
/// c_j^β, f(chosen ∪ {j}))`, in increasing `j`.
pub fn greedy_ratios(
    b: &[f64],
    sources: &[&Likelihood],
    costs: &[f64],
    budget: f64,
    beta: f64,
    chosen: &[usize],
) -> Vec<(usize, f64, f64)> {
    let f = |set: &[usize]| {
        let set: Vec<&Likelihood> = set.iter().map(|&i| sources[i]).collect();
        mutual_information(b, &set)
    };
    let f_chosen = f(chosen);
    let spent: f64 = chosen.iter().map(|&i| costs[i]).sum();
    (0..sources.len())
        .filter(|j| !chosen.contains(j))
        .filter(|&j| spent + costs[j] <= budget + BUDGET_SLACK)
        .map(|j| {
            let mut with = chosen.to_vec();
            with.push(j);
            let value = f(&with);
            (j, (value - f_chosen) / costs[j].powf(beta), value)
        })
        .collect()
}

/// The lowest index whose ratio is within [`GREEDY_TIE`] of the best one, and
/// its value (`None` when there is no candidate).
pub fn best_ratio(ratios: &[(usize, f64, f64)]) -> Option<(usize, f64)> {
    let max = ratios
        .iter()
        .map(|&(_, r, _)| r)
        .fold(f64::NEG_INFINITY, f64::max);
    let threshold = max - GREEDY_TIE * max.abs().max(1.0);
    ratios
        .iter()
        .find(|&&(_, r, _)| r >= threshold)
        .map(|&(j, _, v)| (j, v))
}

/// Algorithm 1 with the textbook objective: the generalized greedy subset
/// (candidate indices in the order picked), then the best affordable
/// singleton if it beats that set by more than [`SINGLETON_SLACK`]. Ties to
/// the lowest index ([`GREEDY_TIE`]). The project's policy is
/// [`crate::select::SelectionPolicy::Greedy`].
pub fn greedy_select(
    b: &[f64],
    sources: &[&Likelihood],
    costs: &[f64],
    budget: f64,
    beta: f64,
) -> Vec<usize> {
    let mut chosen: Vec<usize> = Vec::new();
    let mut f_chosen = 0.0;
    // Elements that do not fit now never fit later (line 6 would only
    // discard them), so each round considers only those that fit.
    while let Some((j, value)) =
        best_ratio(&greedy_ratios(b, sources, costs, budget, beta, &chosen))
    {
        chosen.push(j);
        f_chosen = value;
    }
    // Line 13's singletons: with β = 0 the ratio of {j} is f({j}) itself.
    let best_single = best_ratio(&greedy_ratios(b, sources, costs, budget, 0.0, &[]));
    match best_single {
        Some((j, v)) if v > f_chosen + SINGLETON_SLACK * (1.0 + entropy(b)) => vec![j],
        _ => chosen,
    }
}
