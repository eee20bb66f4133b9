//! The end of reading: the [`Pomdp`] built from the tables once every
//! statement is applied (the missing preamble named, the expected rewards,
//! rows renormalised within the tolerance), and every refusal of the model's
//! validation named in the file's own names.

use super::*;

impl Reader<'_> {
    /// The model, once every statement has been applied.
    // Long: the model built in one pass over the reader's tables (T rows, O
    // rows shared or per action, the expected rewards, the start, the names),
    // each part using the locals of the parts before it; a split would pass a
    // dozen of them around.
    pub(in crate::pomdp_file) fn finish(mut self) -> Result<ModelFile, Located> {
        let end = self.text.len();
        let missing: Vec<&str> = [
            ("discount:", self.discount.is_some()),
            ("states:", self.set(Set::States).is_some()),
            ("actions:", self.set(Set::Actions).is_some()),
            ("observations:", self.set(Set::Observations).is_some()),
        ]
        .iter()
        .filter(|(_, given)| !given)
        .map(|(k, _)| *k)
        .collect();
        if !missing.is_empty() {
            return Err(Located::new(
                end,
                format!("the file ends without {}", missing.join(", ")),
            ));
        }
        let (n_s, n_a, n_o) = (
            self.size(Set::States),
            self.size(Set::Actions),
            self.size(Set::Observations),
        );
        let tables = match self.tables.take() {
            Some(t) => t,
            None => Tables {
                t: Layered::new(n_a, n_s, n_s),
                o: Layered::new(n_a, n_s, n_o),
                r: Rewards::default(),
            },
        };
        let nnz = tables.t.nnz_bound() + tables.o.nnz_bound();
        if nnz > MAX_POMDP_ENTRIES as u128 {
            return Err(Located::new(
                end,
                format!(
                    "T and O would have up to {nnz} non-zero entries, over the cap of {MAX_POMDP_ENTRIES} (limits::MAX_POMDP_ENTRIES)"
                ),
            ));
        }
        let mut renormalised = Vec::new();
        // `E:` states are absorbing with reward 0 under every action,
        // whatever the file's rows for them say.
        let terminal = self.terminal.take().unwrap_or_else(|| vec![false; n_s]);
        // T, row by row.
        let mut t_rows: Vec<Vec<Vec<(u32, f64)>>> = Vec::with_capacity(n_a);
        for a in 0..n_a {
            let mut rows = Vec::with_capacity(n_s);
            for (s, &absorbing) in terminal.iter().enumerate() {
                if absorbing {
                    rows.push(vec![(s as u32, 1.0)]);
                    continue;
                }
                let row = tables.t.row(a, s);
                rows.push(self.checked_row(
                    ModelTable::Transition,
                    s,
                    Some(a),
                    row,
                    &mut renormalised,
                )?);
            }
            t_rows.push(rows);
        }
        // O: stored once when it is the same for every action.
        let o_raw: Vec<Vec<crate::pomdp_file::tables::RowOut>> = (0..n_a)
            .map(|a| (0..n_s).map(|s| tables.o.row(a, s)).collect())
            .collect();
        let shared = o_raw.iter().skip(1).all(|rows| {
            rows.iter()
                .zip(&o_raw[0])
                .all(|(x, y)| x.entries == y.entries)
        });
        let mut o_rows: Vec<Vec<Vec<(u32, f64)>>> = Vec::new();
        for (a, rows) in o_raw.into_iter().enumerate() {
            if shared && a > 0 {
                break;
            }
            let action = if shared { None } else { Some(a) };
            let mut out = Vec::with_capacity(n_s);
            for (s, row) in rows.into_iter().enumerate() {
                out.push(self.checked_row(
                    ModelTable::Observation,
                    s,
                    action,
                    row,
                    &mut renormalised,
                )?);
            }
            o_rows.push(out);
        }
        let o_row = |s_next: usize, a: usize| -> &[(u32, f64)] {
            &o_rows[if shared { 0 } else { a }][s_next]
        };
        // R(s, a) = Σ_{s'} T(s, a, s') Σ_o O(s', a, o) R(a, s, s', o).
        let on_s_next = tables.r.depends_on(0b0100) || tables.r.depends_on(0b1000);
        let on_o = tables.r.depends_on(0b1000);
        if on_o {
            let mut terms: u128 = 0;
            for (a, rows) in t_rows.iter().enumerate() {
                for row in rows {
                    for &(s_next, _) in row {
                        terms += o_row(s_next as usize, a).len() as u128;
                    }
                }
            }
            if terms > MAX_POMDP_REWARD_TERMS as u128 {
                return Err(Located::new(
                    tables.r.first_dependent_at.unwrap_or(end),
                    format!(
                        "the expected rewards would sum {terms} terms, over the cap of {MAX_POMDP_REWARD_TERMS} (limits::MAX_POMDP_REWARD_TERMS): rewards that depend on the observation need T x O products"
                    ),
                ));
            }
        }
        let mut builder = PomdpBuilder::new(n_s, n_a, n_o);
        for (a, rows) in t_rows.iter().enumerate() {
            for (s, t_row) in rows.iter().enumerate() {
                let reward = if terminal[s] {
                    0.0
                } else if !on_s_next {
                    tables.r.get([a as u32, s as u32, ANY, ANY])
                } else {
                    let mut total = 0.0;
                    let mut same: Option<Option<f64>> = None;
                    let mut note = |v: f64| {
                        same = match same {
                            None => Some(Some(v)),
                            Some(Some(x)) if x == v => Some(Some(x)),
                            _ => Some(None),
                        };
                    };
                    for &(s_next, p) in t_row {
                        if on_o {
                            for &(o, q) in o_row(s_next as usize, a) {
                                let v = tables.r.get([a as u32, s as u32, s_next, o]);
                                note(v);
                                total += p * q * v;
                            }
                        } else {
                            let v = tables.r.get([a as u32, s as u32, s_next, ANY]);
                            note(v);
                            total += p * v;
                        }
                    }
                    // The same value everywhere: exactly it (the expectation
                    // of a constant, without its rounding).
                    match same {
                        Some(Some(v)) => v,
                        _ => total,
                    }
                };
                builder.reward(s, a, reward);
            }
        }
        for (a, rows) in t_rows.iter().enumerate() {
            for (s, row) in rows.iter().enumerate() {
                for &(s_next, p) in row {
                    builder.transition(s, a, s_next as usize, p);
                }
            }
        }
        if shared {
            for (s_next, row) in o_rows[0].iter().enumerate() {
                for &(o, p) in row {
                    builder.observation_all_actions(s_next, o as usize, p);
                }
            }
        } else {
            for (a, rows) in o_rows.iter().enumerate() {
                for (s_next, row) in rows.iter().enumerate() {
                    for &(o, p) in row {
                        builder.observation(s_next, a, o as usize, p);
                    }
                }
            }
        }
        drop(t_rows);
        drop(o_rows);
        let (gamma, _) = self.discount.unwrap_or((0.0, 0));
        builder.gamma(gamma);
        if let Some((start, at)) = self.start.take() {
            match start {
                Start::Uniform => {}
                Start::Support(marked) => {
                    let count = marked.iter().filter(|m| **m).count() as f64;
                    builder.initial_belief(
                        marked
                            .iter()
                            .map(|&m| if m { 1.0 / count } else { 0.0 })
                            .collect(),
                    );
                }
                Start::Distribution(mut b0) => {
                    let sum: f64 = b0.iter().sum();
                    if (sum - 1.0).abs() > ROW_SUM_TOLERANCE {
                        if (sum - 1.0).abs() > RENORMALISE_TOLERANCE {
                            return Err(Located::new(
                                at,
                                format!(
                                    "the start distribution sums to {}, not 1 (a sum within {RENORMALISE_TOLERANCE:e} of 1 is renormalised)",
                                    echo_number(sum)
                                ),
                            ));
                        }
                        b0.iter_mut().for_each(|p| *p /= sum);
                        renormalised.push(Renormalised {
                            table: None,
                            state: 0,
                            action: None,
                            sum,
                            row: "the start distribution".to_owned(),
                            at: self.place(at),
                        });
                    }
                    builder.initial_belief(b0);
                }
            }
        }
        let pomdp = builder
            .build()
            .map_err(|e| Located::new(end, self.describe(&e)))?;
        let take = |set: Set, sets: &mut [Option<(Names, usize)>; 3]| {
            sets[set as usize]
                .take()
                .map(|(n, _)| n.names)
                .unwrap_or_default()
        };
        let values = self.values.map_or(Values::Reward, |(v, _)| v);
        Ok(ModelFile {
            pomdp,
            states: take(Set::States, &mut self.sets),
            actions: take(Set::Actions, &mut self.sets),
            observations: take(Set::Observations, &mut self.sets),
            values,
            renormalised,
            terminal,
        })
    }

    /// The row `T(· | s, a)` or `O(· | s', a)` as its names say it.
    fn row_name(&self, table: ModelTable, state: usize, action: Option<usize>) -> String {
        let a = match action {
            Some(a) => self.name(Set::Actions, a),
            None => "* (every action)".to_owned(),
        };
        match table {
            ModelTable::Transition => {
                format!("T(s' | s = {}, a = {a})", self.name(Set::States, state))
            }
            ModelTable::Observation => {
                format!("O(o | s' = {}, a = {a})", self.name(Set::States, state))
            }
        }
    }

    /// A model error in the file's names.
    fn describe(&self, e: &ModelError) -> String {
        match e {
            ModelError::RowSum {
                table,
                state,
                action,
                sum,
            } => self.row_sum(*table, *state, Some(*action), *sum),
            other => other.to_string(),
        }
    }

    /// [`ModelError::RowSum`]'s message, in the file's names.
    fn row_sum(&self, table: ModelTable, state: usize, action: Option<usize>, sum: f64) -> String {
        format!(
            "the row {} sums to {}, not 1 (a row within {RENORMALISE_TOLERANCE:e} of 1 is renormalised; this one is not)",
            self.row_name(table, state, action),
            echo_number(sum)
        )
    }

    /// A row of `T` or `O` whose sum is 1 (within [`ROW_SUM_TOLERANCE`]),
    /// renormalised when it is within [`RENORMALISE_TOLERANCE`], refused
    /// beyond (the model's [`ModelError::RowSum`], named and located).
    fn checked_row(
        &self,
        table: ModelTable,
        state: usize,
        action: Option<usize>,
        row: crate::pomdp_file::tables::RowOut,
        renormalised: &mut Vec<Renormalised>,
    ) -> Result<Vec<(u32, f64)>, Located> {
        let mut entries = row.entries;
        let sum = entries.iter().fold(0.0, |sum, (_, p)| sum + p);
        let off = (sum - 1.0).abs();
        if off <= ROW_SUM_TOLERANCE {
            return Ok(entries);
        }
        let at = row.at.unwrap_or(self.text.len());
        if off > RENORMALISE_TOLERANCE {
            let mut message = self.row_sum(table, state, action, sum);
            if entries.is_empty() {
                message.push_str(if row.at.is_none() {
                    ": no entry sets it"
                } else {
                    ": every entry is 0"
                });
            } else if row.at.is_some() {
                message.push_str(": it was last set here");
            }
            return Err(Located::new(at, message));
        }
        entries.iter_mut().for_each(|(_, p)| *p /= sum);
        renormalised.push(Renormalised {
            table: Some(table),
            state,
            action,
            sum,
            row: self.row_name(table, state, action),
            at: self.place(at),
        });
        Ok(entries)
    }
}
