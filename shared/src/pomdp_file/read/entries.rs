//! The `T:`, `O:` and `R:` entries of a `.pomdp` file: each checked against
//! the preamble (its names, its numbers' count, the caps) and stored in the
//! sparse tables.

use super::*;

impl<'a> Reader<'a> {
    // Long: an entry's checks in the order the reader meets them (the preamble
    // given, the caps, the elements, the numbers' count), each refusal with its
    // own message; the next candidate for a split.
    pub(super) fn entry(
        &mut self,
        table: Table,
        at: usize,
        elements: &[Word<'a>],
        data: &[Word<'a>],
        next: usize,
    ) -> Result<(), Located> {
        let letter = table.letter();
        for (set, keyword) in [
            (Set::States, "states:"),
            (Set::Actions, "actions:"),
            (Set::Observations, "observations:"),
        ] {
            if self.set(set).is_none() {
                return Err(Located::new(
                    at,
                    format!(
                        "a {letter}: entry before {keyword} (the preamble, with states:, actions: and observations:, comes before the first T/O/R entry)"
                    ),
                ));
            }
        }
        let (n_s, n_a, n_o) = (
            self.size(Set::States),
            self.size(Set::Actions),
            self.size(Set::Observations),
        );
        if self.tables.is_none() {
            if n_s.saturating_mul(n_a) > MAX_POMDP_STATE_ACTIONS {
                return Err(Located::new(
                    at,
                    format!(
                        "{n_s} states x {n_a} actions is over the cap of {MAX_POMDP_STATE_ACTIONS} state-action pairs (limits::MAX_POMDP_STATE_ACTIONS)"
                    ),
                ));
            }
            self.first_entry = Some(at);
            self.tables = Some(Tables {
                t: Layered::new(n_a, n_s, n_s),
                o: Layered::new(n_a, n_s, n_o),
                r: Rewards::default(),
            });
        }
        let (sets, shape): (&[Set], &str) = match table {
            Table::T => (
                &[Set::Actions, Set::States, Set::States],
                "T: action : start-state : end-state",
            ),
            Table::O => (
                &[Set::Actions, Set::States, Set::Observations],
                "O: action : end-state : observation",
            ),
            Table::R => (
                &[Set::Actions, Set::States, Set::States, Set::Observations],
                "R: action : start-state : end-state : observation",
            ),
        };
        if elements.len() > sets.len() {
            return Err(Located::new(
                elements[sets.len()].at,
                format!(
                    "{letter}: takes at most {} elements ({shape}), found another: '{}'",
                    sets.len(),
                    echo(elements[sets.len()].text)
                ),
            ));
        }
        if table == Table::R && elements.len() < 2 {
            return Err(Located::new(
                next,
                format!(
                    "expected ':' and a start state after R: {} (R: action : start-state, then a matrix; or more elements), found {}",
                    echo(elements[0].text),
                    found_at(self.text, next)
                ),
            ));
        }
        let mut sel = Vec::with_capacity(elements.len());
        for (w, &set) in elements.iter().zip(sets) {
            sel.push(self.element(set, w, true)?);
        }
        let head: String = elements
            .iter()
            .map(|w| w.text)
            .collect::<Vec<_>>()
            .join(" : ");
        let head = format!("{letter}: {}", echo(&head));
        // The form: single entry, row or matrix, and how many numbers each takes.
        let depth = sets.len() - elements.len(); // 0 single, 1 row, 2 matrix
        let (rows, cols) = match table {
            Table::T => (n_s, n_s),
            Table::O | Table::R => (n_s, n_o),
        };
        let probabilities = table != Table::R;
        let (count, what, keywords): (usize, String, &[&str]) = match depth {
            0 => (
                1,
                if probabilities {
                    "probability".into()
                } else {
                    "reward".into()
                },
                &[],
            ),
            1 => (
                cols,
                format!(
                    "numbers for the row {head} (one per {})",
                    if table == Table::T {
                        "end state"
                    } else {
                        "observation"
                    }
                ),
                if probabilities { &["uniform"] } else { &[] },
            ),
            _ => (
                rows.saturating_mul(cols),
                format!("numbers for the matrix {head} ({rows} x {cols})"),
                match table {
                    Table::T => &["uniform", "identity"],
                    Table::O if n_s == n_o => &["uniform", "identity"],
                    Table::O => &["uniform"],
                    Table::R => &[],
                },
            ),
        };
        let value = match data.first() {
            Some(w) if keywords.contains(&w.text) => {
                if let Some(extra) = data.get(1) {
                    return Err(Located::new(
                        extra.at,
                        format!(
                            "expected nothing more after '{}', found '{}'",
                            w.text,
                            echo(extra.text)
                        ),
                    ));
                }
                if w.text == "uniform" {
                    Data::Uniform
                } else {
                    Data::Identity
                }
            }
            Some(w) if syntax::number(w.text).is_none() && count > 1 => {
                let alternatives: String = keywords.iter().map(|k| format!(" or '{k}'")).collect();
                return Err(Located::new(
                    w.at,
                    format!(
                        "expected {count} {what}{alternatives}, found '{}'",
                        echo(w.text)
                    ),
                ));
            }
            None => {
                let alternatives: String = keywords.iter().map(|k| format!(" or '{k}'")).collect();
                let what = if count == 1 {
                    if probabilities {
                        "a probability (a number in [0, 1])".to_owned()
                    } else {
                        "a reward (a number)".to_owned()
                    }
                } else {
                    format!("{count} {what}")
                };
                return Err(Located::new(
                    next,
                    format!(
                        "expected {what}{alternatives} after {head}, found {}",
                        found_at(self.text, next)
                    ),
                ));
            }
            Some(_) if count > MAX_POMDP_ENTRY_NUMBERS => {
                return Err(Located::new(
                    at,
                    format!(
                        "{head} would take {rows} x {cols} = {count} numbers, over the cap of {MAX_POMDP_ENTRY_NUMBERS} in one statement (limits::MAX_POMDP_ENTRY_NUMBERS): give it row by row or by single entries"
                    ),
                ));
            }
            Some(_) => Data::Numbers(self.numbers(data, next, count, &what, probabilities)?),
        };
        self.store(table, at, &sel, depth, value)
    }

    // Long: one match over the tables' entry shapes (a number, a row, a
    // matrix), each writing its cells with its own count against the cap.
    fn store(
        &mut self,
        table: Table,
        at: usize,
        sel: &[Sel],
        depth: usize,
        data: Data,
    ) -> Result<(), Located> {
        let (n_s, n_a, n_o) = (
            self.size(Set::States),
            self.size(Set::Actions),
            self.size(Set::Observations),
        );
        let negate = matches!(self.values, Some((Values::Cost, _)));
        let tables = self
            .tables
            .as_mut()
            .unwrap_or_else(|| unreachable!("created by entry"));
        let stored = tables.t.stored + tables.o.stored + tables.r.len();
        // What this entry adds: a column over every row costs a cell per row.
        let actions = if sel[0] == Sel::All { n_a } else { 1 };
        let adds = match (table, depth) {
            (Table::R, 0) => 1,
            (Table::R, 1) => n_o,
            (Table::R, _) => n_s * n_o,
            (_, 0) if sel[1] == Sel::All && sel[2] != Sel::All => actions * n_s,
            (_, 0) => actions,
            (Table::T, 1) => n_s,
            (_, 1) => n_o,
            _ => 0,
        };
        if stored.saturating_add(adds) > MAX_POMDP_ENTRIES {
            return Err(Located::new(
                at,
                format!(
                    "the entries stored reach {}, over the cap of {MAX_POMDP_ENTRIES} (limits::MAX_POMDP_ENTRIES)",
                    stored.saturating_add(adds)
                ),
            ));
        }
        let one = |x: &[f64]| x[0];
        match table {
            Table::T | Table::O => {
                let layered = if table == Table::T {
                    &mut tables.t
                } else {
                    &mut tables.o
                };
                match (depth, data) {
                    (0, Data::Numbers(v)) => layered.set_cell(sel[0], sel[1], sel[2], one(&v), at),
                    (1, Data::Numbers(v)) => layered.set_row(sel[0], sel[1], Some(Rc::from(v)), at),
                    (1, _) => layered.set_row(sel[0], sel[1], None, at),
                    (_, data) => {
                        let cols = if table == Table::T { n_s } else { n_o };
                        let fill = match data {
                            Data::Numbers(v) => Fill::Matrix(Rc::from(v)),
                            Data::Uniform => Fill::Const(1.0 / cols as f64),
                            Data::Identity => Fill::Identity,
                        };
                        for a in sel[0].indices(n_a) {
                            layered.set_fill(a as usize, fill.clone(), at);
                        }
                    }
                }
            }
            Table::R => {
                let Data::Numbers(v) = data else {
                    unreachable!("R takes numbers only")
                };
                let key = |s: &Sel| match s {
                    Sel::All => ANY,
                    Sel::One(i) => *i,
                };
                let sign = if negate { -1.0 } else { 1.0 };
                let (a, s) = (key(&sel[0]), key(&sel[1]));
                match depth {
                    0 => tables
                        .r
                        .set([a, s, key(&sel[2]), key(&sel[3])], sign * v[0], at),
                    1 => {
                        for (o, x) in v.iter().enumerate() {
                            tables.r.set([a, s, key(&sel[2]), o as u32], sign * x, at);
                        }
                    }
                    _ => {
                        for (i, x) in v.iter().enumerate() {
                            let (s_next, o) = (i / n_o, i % n_o);
                            tables.r.set([a, s, s_next as u32, o as u32], sign * x, at);
                        }
                    }
                }
            }
        }
        Ok(())
    }
}
