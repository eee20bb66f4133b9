//! The tables of Steps 3 and 4 that do not change across iterations (Section
//! II-A): per belief point `b` and action `a`, the predicted belief
//! `b^a(s') = Σ_s T(s, a, s') b(s)` (equation 1's numerator before the
//! observation), its support, the observations lumped into classes that
//! score every alpha vector alike, their weights `b^a(s') O(s', a, ω)` and
//! `W_c(s') = Σ_{ω ∈ c} O(s', a, ω)`.

use std::collections::HashMap;

use super::BeliefSet;
use crate::pomdp::Pomdp;

/// Observations of one `(b, a)` that score every alpha vector identically.
pub(super) struct ObservationClass {
    /// Number of observations in the class.
    pub(super) multiplicity: f64,
    /// `b^a(s') O(s', a, ω)` on the support of `b^a` (any member `ω`).
    pub(super) weights: std::ops::Range<usize>,
    /// `W(s') = Σ_{ω ∈ class} O(s', a, ω)`, non-zeros over all `s'`.
    pub(super) lumped: std::ops::Range<usize>,
    /// All weights are 0 (observations impossible under `b^a`): every alpha
    /// vector scores 0 and the argmax is vector 0.
    pub(super) impossible: bool,
}

/// Everything about one `(b, a)` that does not change across iterations.
pub(super) struct PointAction {
    /// `Σ_s b(s) R(s, a)`.
    pub(super) reward: f64,
    /// Support of `b^a`, into [`Precomputed::support`].
    pub(super) support: std::ops::Range<usize>,
    /// The observation classes, into [`Precomputed::classes`].
    pub(super) classes: std::ops::Range<usize>,
}

/// An observation matrix by columns: `(s', O(s', a, ω))` for each `ω`.
struct Columns {
    offsets: Vec<usize>,
    rows: Vec<usize>,
    values: Vec<f64>,
}

impl Columns {
    fn new(matrix: &crate::pomdp::SparseMatrix, n_o: usize) -> Self {
        let mut counts = vec![0usize; n_o + 1];
        for r in 0..matrix.n_rows() {
            for &o in matrix.row(r).0 {
                counts[o as usize + 1] += 1;
            }
        }
        for o in 0..n_o {
            counts[o + 1] += counts[o];
        }
        let offsets = counts.clone();
        let mut next = counts;
        let mut rows = vec![0; matrix.nnz()];
        let mut values = vec![0.0; matrix.nnz()];
        for r in 0..matrix.n_rows() {
            let (cols, probs) = matrix.row(r);
            for (&o, &p) in cols.iter().zip(probs) {
                let at = &mut next[o as usize];
                rows[*at] = r;
                values[*at] = p;
                *at += 1;
            }
        }
        Columns {
            offsets,
            rows,
            values,
        }
    }
}

/// The per-`(b, a)` tables of one solve, in flat arenas.
pub(super) struct Precomputed {
    n_actions: usize,
    point_actions: Vec<PointAction>,
    pub(super) support: Vec<usize>,
    pub(super) classes: Vec<ObservationClass>,
    pub(super) weights: Vec<f64>,
    pub(super) lumped_states: Vec<usize>,
    pub(super) lumped_values: Vec<f64>,
    /// Support of each belief point: `(s, b(s))`.
    pub(super) belief_support: Vec<Vec<(usize, f64)>>,
}

/// The buffers of [`Precomputed::new`], reused for every `(b, a)`.
struct Workspace {
    /// Classes already built, by `(observation matrix, support)`: their
    /// first index in [`Precomputed::classes`].
    partitions: HashMap<(usize, Vec<usize>), usize>,
    /// `b^a`.
    predicted: Vec<f64>,
    /// O(s', a, ω) on the support, observation-major: row ω has |supp|
    /// entries.
    restricted: Vec<f64>,
    /// The observations sorted by their restricted rows.
    order: Vec<usize>,
    /// Observation -> class.
    class_of: Vec<usize>,
    /// `W_c(s')`, dense per class.
    lumped: Vec<f64>,
    /// `|supp b^a|`: the width of a row of `restricted`.
    width: usize,
}

impl Precomputed {
    fn empty(n_actions: usize, n_points: usize) -> Self {
        Precomputed {
            n_actions,
            point_actions: Vec::with_capacity(n_points * n_actions),
            support: Vec::new(),
            classes: Vec::new(),
            weights: Vec::new(),
            lumped_states: Vec::new(),
            lumped_values: Vec::new(),
            belief_support: Vec::with_capacity(n_points),
        }
    }

    pub(super) fn new(model: &Pomdp, beliefs: &BeliefSet) -> Self {
        let (n_s, n_a, n_o) = (model.n_states(), model.n_actions(), model.n_observations());
        let mut pre = Precomputed::empty(n_a, beliefs.len());
        let n_matrices = if model.observation_is_action_independent() {
            1
        } else {
            n_a
        };
        let columns: Vec<Columns> = (0..n_matrices)
            .map(|a| Columns::new(model.observation_matrix(a), n_o))
            .collect();
        let mut work = Workspace {
            partitions: HashMap::new(),
            predicted: vec![0.0; n_s],
            restricted: Vec::new(),
            order: (0..n_o).collect(),
            class_of: vec![usize::MAX; n_o],
            lumped: Vec::new(),
            width: 0,
        };
        for b in beliefs.points() {
            let b_support: Vec<(usize, f64)> = b
                .iter()
                .enumerate()
                .filter(|&(_, &p)| p != 0.0)
                .map(|(s, &p)| (s, p))
                .collect();
            for a in 0..n_a {
                pre.add_point_action(model, &columns, &mut work, &b_support, a);
            }
            pre.belief_support.push(b_support);
        }
        pre
    }

    /// The tables of one `(b, a)`.
    fn add_point_action(
        &mut self,
        model: &Pomdp,
        columns: &[Columns],
        work: &mut Workspace,
        b_support: &[(usize, f64)],
        a: usize,
    ) {
        let (n_s, n_o) = (model.n_states(), model.n_observations());
        work.predict(model, b_support, a);
        let support_start = self.support.len();
        self.support
            .extend((0..n_s).filter(|&s_next| work.predicted[s_next] != 0.0));
        let supp = &self.support[support_start..];
        work.restrict(model, a, supp, n_o);
        let firsts = work.classify();
        // The classes and their W_c depend only on (O, supp b^a):
        // reuse them when an earlier (b, a) had the same support.
        let matrix_id = if model.observation_is_action_independent() {
            0
        } else {
            a
        };
        let key = (matrix_id, supp.to_vec());
        let cached = work.partitions.get(&key).copied();
        work.lump(&columns[matrix_id], firsts.len(), n_s, cached.is_some());
        let classes_start = self.classes.len();
        if cached.is_none() {
            work.partitions.insert(key, classes_start);
        }
        self.push_classes(work, &firsts, cached, support_start, n_s);
        let reward = b_support.iter().map(|&(s, p)| p * model.reward(s, a)).sum();
        self.point_actions.push(PointAction {
            reward,
            support: support_start..self.support.len(),
            classes: classes_start..self.classes.len(),
        });
    }

    /// The observation classes of one `(b, a)` (their first members in
    /// `firsts`), with their weights and their `W_c` (built in `work`, or
    /// those of the classes from `cached` on).
    fn push_classes(
        &mut self,
        work: &Workspace,
        firsts: &[(usize, usize)],
        cached: Option<usize>,
        support_start: usize,
        n_s: usize,
    ) {
        let mut multiplicity = vec![0usize; firsts.len()];
        for &c in &work.class_of {
            multiplicity[c] += 1;
        }
        let supp = &self.support[support_start..];
        for (c, &(first, _)) in firsts.iter().enumerate() {
            let lumped_range = if let Some(start) = cached {
                self.classes[start + c].lumped.clone()
            } else {
                let lumped_start = self.lumped_states.len();
                for s_next in 0..n_s {
                    let w = work.lumped[c * n_s + s_next];
                    if w != 0.0 {
                        self.lumped_states.push(s_next);
                        self.lumped_values.push(w);
                    }
                }
                lumped_start..self.lumped_states.len()
            };
            let weights_start = self.weights.len();
            self.weights.extend(
                work.row(first)
                    .iter()
                    .zip(supp)
                    .map(|(o, &s_next)| work.predicted[s_next] * o),
            );
            let impossible = self.weights[weights_start..].iter().all(|&w| w == 0.0);
            self.classes.push(ObservationClass {
                multiplicity: multiplicity[c] as f64,
                weights: weights_start..self.weights.len(),
                lumped: lumped_range,
                impossible,
            });
        }
    }

    pub(super) fn point_action(&self, point: usize, a: usize) -> &PointAction {
        &self.point_actions[point * self.n_actions + a]
    }
}

impl Workspace {
    /// `b^a(s') = Σ_s T(s, a, s') b(s)` into `predicted`.
    fn predict(&mut self, model: &Pomdp, b_support: &[(usize, f64)], a: usize) {
        self.predicted.fill(0.0);
        for &(s, p) in b_support {
            let (cols, probs) = model.transition_row(s, a);
            for (&s_next, &t) in cols.iter().zip(probs) {
                self.predicted[s_next as usize] += t * p;
            }
        }
    }

    /// `O(s', a, ω)` on the support `supp` into `restricted`.
    fn restrict(&mut self, model: &Pomdp, a: usize, supp: &[usize], n_o: usize) {
        let j = supp.len();
        self.width = j;
        self.restricted.clear();
        self.restricted.resize(n_o * j, 0.0);
        let o_matrix = model.observation_matrix(a);
        for (i, &s_next) in supp.iter().enumerate() {
            let (cols, probs) = o_matrix.row(s_next);
            for (&o, &p) in cols.iter().zip(probs) {
                self.restricted[o as usize * j + i] = p;
            }
        }
    }

    /// Row `o` of `restricted`.
    fn row(&self, o: usize) -> &[f64] {
        let j = self.width;
        &self.restricted[o * j..(o + 1) * j]
    }

    /// Groups the observations with bitwise-identical restricted rows into
    /// `class_of`; classes are numbered by their first member. Returns
    /// `(first ω, group)` per class, in class order.
    fn classify(&mut self) -> Vec<(usize, usize)> {
        let mut order = std::mem::take(&mut self.order);
        order.sort_by(|&x, &y| {
            self.row(x)
                .iter()
                .zip(self.row(y))
                .map(|(p, q)| p.total_cmp(q))
                .find(|c| c.is_ne())
                .unwrap_or(x.cmp(&y))
        });
        let mut n_classes = 0;
        let mut firsts: Vec<(usize, usize)> = Vec::new(); // (first ω, group)
        for (pos, &o) in order.iter().enumerate() {
            if pos == 0 || self.row(order[pos - 1]) != self.row(o) {
                firsts.push((o, n_classes));
                n_classes += 1;
            }
            self.class_of[o] = n_classes - 1;
        }
        self.order = order;
        firsts.sort_unstable();
        let mut renumber = vec![0; n_classes];
        for (new, &(_, group)) in firsts.iter().enumerate() {
            renumber[group] = new;
        }
        for c in self.class_of.iter_mut() {
            *c = renumber[*c];
        }
        firsts
    }

    /// `W_c(s') = Σ_{ω ∈ c} O(s', a, ω)`, dense per class, into `lumped`
    /// (left zero when the classes are `cached`).
    fn lump(&mut self, columns: &Columns, n_classes: usize, n_s: usize, cached: bool) {
        self.lumped.clear();
        self.lumped.resize(n_classes * n_s, 0.0);
        // Column by column (ascending ω, as a row-wise sum would), so
        // that consecutive additions hit different entries.
        for (o, &c) in self.class_of.iter().enumerate() {
            if cached {
                break;
            }
            let target = &mut self.lumped[c * n_s..(c + 1) * n_s];
            let range = columns.offsets[o]..columns.offsets[o + 1];
            for (&s_next, &p) in columns.rows[range.clone()]
                .iter()
                .zip(&columns.values[range])
            {
                target[s_next] += p;
            }
        }
    }
}
