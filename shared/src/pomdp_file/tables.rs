//! The tables of a `.pomdp` file while it is read, kept sparse, with the
//! format's rule that a later entry overrides what earlier ones set.
//!
//! [`Layered`] holds `T` (rows `s`, columns `s'`) or `O` (rows `s'`,
//! columns `o`) per action as a fill (a constant, the identity, a matrix or
//! one row repeated) under rows that entries touched (a row's own base and
//! its single-cell overrides, in file order). A wildcard never expands into
//! a dense array: `T: a : * : * 0` is one fill, `T: a : s : * 0` one row
//! base; only `T: a : * : s' p` (a column) touches every row. [`Rewards`]
//! keeps each `R` entry under its key `(a, s, s', o)` with `*` left as a
//! wildcard; a look-up takes the latest entry that covers the cell.

use std::collections::HashMap;
use std::rc::Rc;

/// A selected element: `*` or one index.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Sel {
    All,
    One(u32),
}

impl Sel {
    /// The indices in `0..n` it selects.
    pub(super) fn indices(self, n: usize) -> std::ops::Range<u32> {
        match self {
            Sel::All => 0..n as u32,
            Sel::One(i) => i..i + 1,
        }
    }
}

/// What a whole action's table is, under the rows entries touched.
#[derive(Clone, Debug)]
pub(super) enum Fill {
    Const(f64),
    Identity,
    Matrix(Rc<[f64]>),
    RepeatRow(Rc<[f64]>),
}

/// What a touched row is before its single-cell overrides.
#[derive(Clone, Debug)]
enum RowBase {
    /// The action's fill, as it is.
    Fill,
    Const(f64),
    Dense(Rc<[f64]>),
}

#[derive(Clone, Debug)]
struct Row {
    base: RowBase,
    /// `(column, value)` in file order; a later one wins.
    overrides: Vec<(u32, f64)>,
    /// The last entry that set the row (byte offset).
    at: usize,
}

#[derive(Clone, Debug)]
struct ActionTable {
    fill: Fill,
    /// Where the fill was set (None: never, the default 0).
    fill_at: Option<usize>,
    /// Touched rows (empty until the first row is touched).
    rows: Vec<Option<Row>>,
}

/// `T` or `O` of every action, sparse, with override semantics.
#[derive(Clone, Debug)]
pub(super) struct Layered {
    n_rows: usize,
    n_cols: usize,
    actions: Vec<ActionTable>,
    /// Cells stored so far (overrides and dense rows), for the entries cap.
    pub(super) stored: usize,
}

/// One materialised row: sorted columns with their non-zero values, and
/// where it was last set.
pub(super) struct RowOut {
    pub entries: Vec<(u32, f64)>,
    pub at: Option<usize>,
}

impl Layered {
    pub(super) fn new(n_actions: usize, n_rows: usize, n_cols: usize) -> Self {
        Layered {
            n_rows,
            n_cols,
            actions: vec![
                ActionTable {
                    fill: Fill::Const(0.0),
                    fill_at: None,
                    rows: Vec::new(),
                };
                n_actions
            ],
            stored: 0,
        }
    }

    fn row_mut(&mut self, a: usize, r: usize, at: usize) -> &mut Row {
        let n_rows = self.n_rows;
        let table = &mut self.actions[a];
        if table.rows.is_empty() {
            table.rows = vec![None; n_rows];
        }
        let row = table.rows[r].get_or_insert(Row {
            base: RowBase::Fill,
            overrides: Vec::new(),
            at,
        });
        row.at = at;
        row
    }

    /// A single-entry form: `X: a : r : c value`, any of them `*`.
    pub(super) fn set_cell(&mut self, a: Sel, r: Sel, c: Sel, value: f64, at: usize) {
        let (n_actions, n_rows) = (self.actions.len(), self.n_rows);
        for a in a.indices(n_actions) {
            let a = a as usize;
            match (r, c) {
                (Sel::All, Sel::All) => self.set_fill(a, Fill::Const(value), at),
                (Sel::One(r), Sel::All) => {
                    let row = self.row_mut(a, r as usize, at);
                    row.base = RowBase::Const(value);
                    row.overrides.clear();
                }
                (r, Sel::One(c)) => {
                    for r in r.indices(n_rows) {
                        self.row_mut(a, r as usize, at).overrides.push((c, value));
                    }
                    self.stored += r.indices(n_rows).len();
                }
            }
        }
    }

    /// A row form: `X: a : r` then one value per column (`None`: `uniform`).
    pub(super) fn set_row(&mut self, a: Sel, r: Sel, values: Option<Rc<[f64]>>, at: usize) {
        let uniform = 1.0 / self.n_cols as f64;
        for a in a.indices(self.actions.len()) {
            let a = a as usize;
            match r {
                Sel::All => {
                    let fill = match &values {
                        Some(v) => Fill::RepeatRow(v.clone()),
                        None => Fill::Const(uniform),
                    };
                    self.set_fill(a, fill, at);
                }
                Sel::One(r) => {
                    let row = self.row_mut(a, r as usize, at);
                    row.base = match &values {
                        Some(v) => RowBase::Dense(v.clone()),
                        None => RowBase::Const(uniform),
                    };
                    row.overrides.clear();
                }
            }
        }
        if values.is_some() {
            self.stored += self.n_cols;
        }
    }

    /// A matrix form: `X: a` then a matrix, `uniform` or `identity`.
    pub(super) fn set_fill(&mut self, a: usize, fill: Fill, at: usize) {
        let table = &mut self.actions[a];
        table.fill = fill;
        table.fill_at = Some(at);
        table.rows = Vec::new();
    }

    /// An upper bound on the non-zero entries the table will have, without
    /// building it.
    pub(super) fn nnz_bound(&self) -> u128 {
        let (n_rows, n_cols) = (self.n_rows as u128, self.n_cols as u128);
        let mut total = 0u128;
        for table in &self.actions {
            let fill_row_nnz = |r: usize| -> u128 {
                match &table.fill {
                    Fill::Const(v) => {
                        if *v == 0.0 {
                            0
                        } else {
                            n_cols
                        }
                    }
                    Fill::Identity => 1,
                    Fill::Matrix(m) => {
                        let lo = r * self.n_cols;
                        m[lo..lo + self.n_cols]
                            .iter()
                            .filter(|x| **x != 0.0)
                            .count() as u128
                    }
                    Fill::RepeatRow(v) => v.iter().filter(|x| **x != 0.0).count() as u128,
                }
            };
            if table.rows.is_empty() {
                total += match &table.fill {
                    Fill::Matrix(_) => (0..self.n_rows).map(fill_row_nnz).sum(),
                    _ => n_rows * fill_row_nnz(0),
                };
                continue;
            }
            for (r, row) in table.rows.iter().enumerate() {
                total += match row {
                    None => fill_row_nnz(r),
                    Some(row) => {
                        let base = match &row.base {
                            RowBase::Fill => fill_row_nnz(r),
                            RowBase::Const(v) => {
                                if *v == 0.0 {
                                    0
                                } else {
                                    n_cols
                                }
                            }
                            RowBase::Dense(_) => n_cols,
                        };
                        base + row.overrides.len() as u128
                    }
                };
            }
        }
        total
    }

    /// Row `r` of action `a`: its non-zero entries in column order.
    pub(super) fn row(&self, a: usize, r: usize) -> RowOut {
        let table = &self.actions[a];
        let touched = table.rows.get(r).and_then(Option::as_ref);
        let n_cols = self.n_cols;
        let dense = |values: &[f64]| -> Vec<(u32, f64)> {
            values
                .iter()
                .enumerate()
                .filter(|(_, v)| **v != 0.0)
                .map(|(c, v)| (c as u32, *v))
                .collect()
        };
        let constant = |v: f64| -> Vec<(u32, f64)> {
            if v == 0.0 {
                Vec::new()
            } else {
                (0..n_cols as u32).map(|c| (c, v)).collect()
            }
        };
        let from_fill = || match &table.fill {
            Fill::Const(v) => constant(*v),
            Fill::Identity => {
                if r < n_cols {
                    vec![(r as u32, 1.0)]
                } else {
                    Vec::new()
                }
            }
            Fill::Matrix(m) => dense(&m[r * n_cols..(r + 1) * n_cols]),
            Fill::RepeatRow(v) => dense(v),
        };
        let Some(row) = touched else {
            return RowOut {
                entries: from_fill(),
                at: table.fill_at,
            };
        };
        let base = match &row.base {
            RowBase::Fill => from_fill(),
            RowBase::Const(v) => constant(*v),
            RowBase::Dense(v) => dense(v),
        };
        if row.overrides.is_empty() {
            return RowOut {
                entries: base,
                at: Some(row.at),
            };
        }
        // The latest override of each column: a stable sort keeps file
        // order among equal columns, and the last of each run wins.
        let mut overrides = row.overrides.clone();
        overrides.sort_by_key(|&(c, _)| c);
        let mut latest: Vec<(u32, f64)> = Vec::with_capacity(overrides.len());
        for (c, v) in overrides {
            match latest.last_mut() {
                Some(last) if last.0 == c => last.1 = v,
                _ => latest.push((c, v)),
            }
        }
        let mut merged = Vec::with_capacity(base.len() + latest.len());
        let (mut i, mut j) = (0, 0);
        while i < base.len() || j < latest.len() {
            if j == latest.len() || (i < base.len() && base[i].0 < latest[j].0) {
                merged.push(base[i]);
                i += 1;
            } else {
                if i < base.len() && base[i].0 == latest[j].0 {
                    i += 1;
                }
                merged.push(latest[j]);
                j += 1;
            }
        }
        merged.retain(|&(_, v)| v != 0.0);
        RowOut {
            entries: merged,
            at: Some(row.at),
        }
    }
}

/// The wildcard in a reward key.
pub(super) const ANY: u32 = u32::MAX;

/// The `R` entries: the latest value under each key `[a, s, s', o]` (with
/// [`ANY`] for `*`), and which wildcard patterns occur.
#[derive(Clone, Debug, Default)]
pub(super) struct Rewards {
    entries: HashMap<[u32; 4], (u64, f64)>,
    /// Bit `p` set: some key has exactly the specific positions of `p`
    /// (bit 0 `a`, 1 `s`, 2 `s'`, 3 `o`).
    patterns: u16,
    sequence: u64,
    /// Where the first entry that depends on `s'` or `o` is.
    pub(super) first_dependent_at: Option<usize>,
}

impl Rewards {
    pub(super) fn len(&self) -> usize {
        self.entries.len()
    }

    /// Sets `R(a, s, s', o) = value` (wildcards as [`ANY`]).
    pub(super) fn set(&mut self, key: [u32; 4], value: f64, at: usize) {
        let pattern = key
            .iter()
            .enumerate()
            .filter(|(_, k)| **k != ANY)
            .fold(0u16, |p, (i, _)| p | (1 << i));
        self.patterns |= 1 << pattern;
        if pattern & 0b1100 != 0 && self.first_dependent_at.is_none() {
            self.first_dependent_at = Some(at);
        }
        self.sequence += 1;
        self.entries.insert(key, (self.sequence, value));
    }

    /// Whether some entry names `s'` (bit 2) or `o` (bit 3) explicitly.
    pub(super) fn depends_on(&self, position_bit: u16) -> bool {
        (0..16u16).any(|p| self.patterns & (1 << p) != 0 && p & position_bit != 0)
    }

    /// `R(a, s, s', o)`: the latest entry covering the cell, 0 if none.
    pub(super) fn get(&self, cell: [u32; 4]) -> f64 {
        let mut best: Option<(u64, f64)> = None;
        for p in 0..16u16 {
            if self.patterns & (1 << p) == 0 {
                continue;
            }
            let mut key = [ANY; 4];
            for (i, k) in key.iter_mut().enumerate() {
                if p & (1 << i) != 0 {
                    *k = cell[i];
                }
            }
            if let Some(&(seq, v)) = self.entries.get(&key)
                && best.is_none_or(|(b, _)| seq > b)
            {
                best = Some((seq, v));
            }
        }
        best.map_or(0.0, |(_, v)| v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn later_entries_override_earlier_ones() {
        let mut t = Layered::new(2, 3, 3);
        t.set_fill(0, Fill::Identity, 0);
        t.set_cell(Sel::One(0), Sel::One(1), Sel::One(1), 0.0, 1);
        t.set_cell(Sel::One(0), Sel::One(1), Sel::One(2), 0.5, 2);
        t.set_cell(Sel::One(0), Sel::One(1), Sel::One(0), 0.5, 3);
        t.set_cell(Sel::One(0), Sel::One(1), Sel::One(2), 0.25, 4);
        assert_eq!(t.row(0, 1).entries, vec![(0, 0.5), (2, 0.25)]);
        assert_eq!(t.row(0, 1).at, Some(4));
        assert_eq!(t.row(0, 2).entries, vec![(2, 1.0)]);
        // A column over every row, then a row reset.
        t.set_cell(Sel::All, Sel::All, Sel::One(2), 0.5, 5);
        t.set_cell(Sel::One(1), Sel::One(0), Sel::All, 0.0, 6);
        assert_eq!(t.row(0, 0).entries, vec![(0, 1.0), (2, 0.5)]);
        assert_eq!(t.row(1, 0).entries, vec![]);
        assert_eq!(t.row(1, 2).entries, vec![(2, 0.5)]);
        // A matrix form clears what was set on the action.
        t.set_fill(0, Fill::Const(0.0), 7);
        assert_eq!(t.row(0, 1).entries, vec![]);
        assert!(t.nnz_bound() >= 2);
    }

    #[test]
    fn reward_look_ups_take_the_latest_covering_entry() {
        let mut r = Rewards::default();
        r.set([ANY; 4], -1.0, 0);
        r.set([0, ANY, 2, ANY], 5.0, 1);
        r.set([ANY, 1, ANY, ANY], 7.0, 2);
        assert_eq!(r.get([0, 0, 2, 0]), 5.0);
        assert_eq!(r.get([0, 1, 2, 0]), 7.0);
        assert_eq!(r.get([1, 0, 0, 0]), -1.0);
        assert!(r.depends_on(0b100) && !r.depends_on(0b1000));
        assert_eq!(r.first_dependent_at, Some(1));
    }
}
