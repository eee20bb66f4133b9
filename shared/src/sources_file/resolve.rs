//! A [`RawFile`] checked against a model and built: the settings' ranges,
//! every source's name, id, cost, readings and phase, the caps (counted
//! before any table is built), then every table's rows resolved to the
//! model's states, checked and lumped into a [`Source`].

use std::collections::HashMap;

use super::pattern::{self, Pattern};
use super::raw::{RawFile, RawSource, Readings, Table};
use super::{
    FilePlanning, MAX_DEPTH, MAX_NAME, MAX_TRIALS, ROW_TOLERANCE, RunSettings, SourceSpec,
    SourcesError, SourcesFile,
};
use crate::limits::{self, echo, echo_number};
use crate::pomdp_file::ModelFile;
use crate::source::Source;

/// Most names a message lists (of the model's states, a source's readings).
const LIST_NAMES: usize = 6;

// Long: the file's checks in its own order (settings, the sources' count, each
// source against the model), each refusal naming its field.
pub(super) fn resolve(raw: RawFile, model: &ModelFile) -> Result<SourcesFile, SourcesError> {
    let run = settings(&raw)?;
    let count = raw.source.len();
    if count == 0 || count > limits::MAX_UAVS {
        return Err(SourcesError::Invalid {
            field: "source".to_owned(),
            message: format!(
                "the file has {count} [[source]] tables; 1..={} are allowed (limits::MAX_UAVS)",
                limits::MAX_UAVS
            ),
        });
    }
    let n_states = model.states.len();
    // Every check that needs no table first, and the numbers counted.
    let mut names: HashMap<&str, usize> = HashMap::new();
    let mut ids: HashMap<u32, usize> = HashMap::new();
    let mut readings = Vec::with_capacity(count);
    let mut numbers = 0usize;
    for (index, source) in raw.source.iter().enumerate() {
        let fail = |message: String| SourcesError::Source {
            index,
            name: echo(&source.name),
            message,
        };
        let names_of = header(source).map_err(fail)?;
        if let Some(first) = names.insert(&source.name, index) {
            return Err(fail(format!(
                "name \"{}\" is also the name of source[{first}]; names must be unique",
                echo(&source.name)
            )));
        }
        if let Some(first) = ids.insert(source.id, index) {
            return Err(fail(format!(
                "id {} is also the id of source[{first}]; ids must be unique",
                source.id
            )));
        }
        let tables = source.patrol.as_ref().map_or(1, Vec::len);
        numbers = numbers.saturating_add(
            tables
                .saturating_mul(n_states)
                .saturating_mul(names_of.len()),
        );
        if numbers > limits::MAX_SOURCES_NUMBERS {
            return Err(fail(format!(
                "the tables up to this source stand for {numbers} probabilities (tables x {n_states} states x readings), more than the limit of {} (limits::MAX_SOURCES_NUMBERS)",
                limits::MAX_SOURCES_NUMBERS
            )));
        }
        readings.push(names_of);
    }
    let states = StateNames::new(model);
    // Pattern matches so far (limits::MAX_PATTERN_MATCHES).
    let mut matches = 0usize;
    let mut sources = Vec::with_capacity(count);
    for ((index, source), readings) in raw.source.into_iter().enumerate().zip(readings) {
        let fail = |message: String| SourcesError::Source {
            index,
            name: echo(&source.name),
            message,
        };
        let tables: Vec<(String, &Table)> = match (&source.likelihood, &source.patrol) {
            (Some(table), _) => vec![("likelihood".to_owned(), table)],
            (None, Some(patrol)) => patrol
                .iter()
                .enumerate()
                .map(|(j, t)| (format!("patrol[{j}].likelihood"), &t.likelihood))
                .collect(),
            (None, None) => Vec::new(),
        };
        let mut cycle = Vec::with_capacity(tables.len());
        for (field, table) in tables {
            let rows = rows(table, &field, &states, &readings, &mut matches).map_err(fail)?;
            let built = Source::from_fn(readings.len(), n_states, |o, s| rows[s][o])
                .map_err(|e| SourcesError::Internal(format!("source[{index}] {field}: {e}")))?;
            cycle.push(built);
        }
        sources.push(SourceSpec {
            name: source.name,
            id: source.id,
            cost: source.cost,
            readings,
            phase: source.phase,
            cycle,
        });
    }
    Ok(SourcesFile { run, sources })
}

fn invalid(field: &str, message: String) -> SourcesError {
    SourcesError::Invalid {
        field: field.to_owned(),
        message,
    }
}

/// The settings, each in its range.
fn settings(raw: &RawFile) -> Result<RunSettings, SourcesError> {
    if raw.horizon == 0 || raw.horizon > limits::MAX_HORIZON {
        return Err(invalid(
            "horizon",
            format!(
                "{} must be in 1..={} steps (limits::MAX_HORIZON)",
                raw.horizon,
                limits::MAX_HORIZON
            ),
        ));
    }
    for (field, value, hi, cap) in [
        (
            "budget",
            raw.budget,
            limits::MAX_BUDGET,
            "limits::MAX_BUDGET",
        ),
        ("beta", raw.beta, limits::MAX_BETA, "limits::MAX_BETA"),
    ] {
        if !(0.0..=hi).contains(&value) {
            return Err(invalid(
                field,
                format!("{} must be in [0, {hi}] ({cap})", echo_number(value)),
            ));
        }
    }
    let p = &raw.planning;
    if !(p.precision.is_finite() && p.precision > 0.0) {
        return Err(invalid(
            "planning.precision",
            format!("{} must be a finite number > 0", echo_number(p.precision)),
        ));
    }
    for (field, value, hi) in [
        ("planning.max_trials", p.max_trials, MAX_TRIALS),
        ("planning.max_depth", p.max_depth, MAX_DEPTH),
    ] {
        if value == 0 || value > hi {
            return Err(invalid(field, format!("{value} must be in 1..={hi}")));
        }
    }
    Ok(RunSettings {
        horizon: raw.horizon,
        budget: raw.budget,
        beta: raw.beta,
        planning: FilePlanning {
            precision: p.precision,
            max_trials: p.max_trials,
            max_depth: p.max_depth,
        },
    })
}

/// Why `name` is not a valid source or reading name, if it is not.
fn bad_name(name: &str) -> Option<String> {
    if name.is_empty() || name.len() > MAX_NAME {
        return Some(format!(
            "\"{}\" has {} bytes; a name has 1..={MAX_NAME}",
            echo(name),
            name.len()
        ));
    }
    name.chars()
        .find(|c| !(c.is_ascii_alphanumeric() || matches!(c, '_' | '.' | '-')))
        .map(|c| {
            format!(
                "\"{}\" has the character {c:?}; a name has only letters, digits, '_', '.' and '-'",
                echo(name)
            )
        })
}

/// Every check of a source but its tables; its readings' names.
// Long: every check of one source's fields in the file's order, each refusal
// naming its field.
fn header(source: &RawSource) -> Result<Vec<String>, String> {
    if let Some(why) = bad_name(&source.name) {
        return Err(format!("name {why}"));
    }
    if source.id > limits::MAX_UAV_ID {
        return Err(format!(
            "id {} is reserved; ids are in 0..={} (limits::MAX_UAV_ID)",
            source.id,
            limits::MAX_UAV_ID
        ));
    }
    if !(limits::MIN_COST..=limits::MAX_COST).contains(&source.cost) {
        return Err(format!(
            "cost {} must be in [{:e}, {:e}] (limits::MIN_COST, limits::MAX_COST)",
            echo_number(source.cost),
            limits::MIN_COST,
            limits::MAX_COST
        ));
    }
    let cap = limits::MAX_SOURCE_READINGS;
    let readings = match &source.readings {
        Readings::Count(n) => match usize::try_from(*n) {
            Ok(n) if (1..=cap).contains(&n) => (0..n).map(|o| o.to_string()).collect(),
            _ => {
                return Err(format!(
                    "readings = {n}: a source has 1..={cap} readings (limits::MAX_SOURCE_READINGS)"
                ));
            }
        },
        Readings::Names(names) => {
            if names.is_empty() || names.len() > cap {
                return Err(format!(
                    "readings lists {} names: a source has 1..={cap} readings (limits::MAX_SOURCE_READINGS)",
                    names.len()
                ));
            }
            let mut seen = HashMap::new();
            for (o, name) in names.iter().enumerate() {
                if let Some(why) = bad_name(name) {
                    return Err(format!("readings[{o}]: reading name {why}"));
                }
                if let Some(first) = seen.insert(name.as_str(), o) {
                    return Err(format!(
                        "readings[{o}]: \"{}\" is also readings[{first}]; reading names must be unique",
                        echo(name)
                    ));
                }
            }
            names.clone()
        }
    };
    let tables = match (&source.likelihood, &source.patrol) {
        (Some(_), None) => 1,
        (None, Some(patrol)) => {
            if patrol.is_empty() || patrol.len() > limits::MAX_RING_LEN {
                return Err(format!(
                    "patrol has {} tables: a patrol has 1..={} (limits::MAX_RING_LEN)",
                    patrol.len(),
                    limits::MAX_RING_LEN
                ));
            }
            patrol.len()
        }
        (Some(_), Some(_)) => {
            return Err(
                "has both likelihood and patrol: give exactly one (a fixed table, or a patrol's cycle of tables)".to_owned(),
            );
        }
        (None, None) => {
            return Err(
                "has neither likelihood nor patrol: give exactly one (a fixed table, or a patrol's cycle of tables)".to_owned(),
            );
        }
    };
    if source.phase >= tables {
        return Err(format!(
            "phase {} must be below the {tables} table(s) of its cycle (0..={})",
            source.phase,
            tables - 1
        ));
    }
    Ok(readings)
}

/// The model's state names, and the index of each.
struct StateNames<'a> {
    names: &'a [String],
    index: HashMap<&'a str, usize>,
}

impl<'a> StateNames<'a> {
    fn new(model: &'a ModelFile) -> Self {
        let names = &model.states[..];
        let index = names
            .iter()
            .enumerate()
            .map(|(s, n)| (n.as_str(), s))
            .collect();
        StateNames { names, index }
    }
}

/// `names` for a message: the first few, then how many more.
fn some_names(names: &[String]) -> String {
    let mut shown: Vec<String> = names.iter().take(LIST_NAMES).map(|n| echo(n)).collect();
    if names.len() > LIST_NAMES {
        shown.push(format!("... ({} in all)", names.len()));
    }
    shown.join(", ")
}

/// The table's row for every state, checked.
fn rows<'t>(
    table: &'t Table,
    field: &str,
    states: &StateNames<'_>,
    readings: &[String],
    matches: &mut usize,
) -> Result<Vec<&'t [f64]>, String> {
    let n_states = states.names.len();
    match table {
        Table::Rows(rows) => {
            if rows.len() != n_states {
                return Err(format!(
                    "{field} has {} rows, but the model has {n_states} states (one row per state, in the model's order: {})",
                    rows.len(),
                    some_names(states.names)
                ));
            }
            for (s, row) in rows.iter().enumerate() {
                let what = format!("{field} row {s} (state \"{}\")", echo(&states.names[s]));
                check_row(&what, row, readings)?;
            }
            Ok(rows.iter().map(Vec::as_slice).collect())
        }
        Table::ByState(entries) => by_state(entries, field, states, readings, matches),
    }
}

/// [`rows`] of a table keyed by state name: a state's own row, else the
/// row of the one pattern that matches it, else the `"*"` row.
// Long: the keys sorted into the three kinds, then each state's row, each
// refusal naming the key or the state.
fn by_state<'t>(
    entries: &'t [(String, Vec<f64>)],
    field: &str,
    states: &StateNames<'_>,
    readings: &[String],
    matches: &mut usize,
) -> Result<Vec<&'t [f64]>, String> {
    let n_states = states.names.len();
    let mut default = None;
    let mut given: Vec<Option<&[f64]>> = vec![None; n_states];
    let mut patterns: Vec<(&str, Pattern, &[f64])> = Vec::new();
    for (key, row) in entries {
        if key == "*" {
            check_row(&format!("{field} row \"*\""), row, readings)?;
            default = Some(row.as_slice());
            continue;
        }
        if pattern::is_pattern(key) {
            let compiled = Pattern::new(key)
                .map_err(|e| format!("{field} has the pattern \"{}\", which {e}", echo(key)))?;
            check_row(
                &format!("{field} row for the pattern \"{}\"", echo(key)),
                row,
                readings,
            )?;
            patterns.push((key, compiled, row));
            continue;
        }
        let Some(&s) = states.index.get(key.as_str()) else {
            return Err(format!(
                "{field} has a row for state \"{}\", which the model does not have (its {n_states} states: {}; \"*\" is the row of every state not named, and a key with '?' or '*' a pattern)",
                echo(key),
                some_names(states.names)
            ));
        };
        check_row(
            &format!("{field} row for state \"{}\"", echo(key)),
            row,
            readings,
        )?;
        given[s] = Some(row.as_slice());
    }
    if !patterns.is_empty() {
        let unnamed = given.iter().filter(|r| r.is_none()).count();
        *matches = matches.saturating_add(patterns.len().saturating_mul(unnamed));
        if *matches > limits::MAX_PATTERN_MATCHES {
            return Err(format!(
                "{field}: the patterns up to this table stand for {matches} matches of a state name (patterns x states not named, summed over the tables), more than the limit of {} (limits::MAX_PATTERN_MATCHES); use fewer patterns, or give the rows by state",
                limits::MAX_PATTERN_MATCHES
            ));
        }
        let mut used = vec![false; patterns.len()];
        for (s, row) in given.iter_mut().enumerate().filter(|(_, r)| r.is_none()) {
            let name = &states.names[s];
            let mut hits = patterns
                .iter()
                .enumerate()
                .filter(|(_, p)| p.1.matches(name));
            if let Some((j, first)) = hits.next() {
                if let Some((_, second)) = hits.next() {
                    return Err(format!(
                        "{field}: state \"{}\" matches both the pattern \"{}\" and the pattern \"{}\"; at most one pattern may match a state (name the state to give it a row of its own)",
                        echo(name),
                        echo(first.0),
                        echo(second.0)
                    ));
                }
                *row = Some(first.2);
                used[j] = true;
            }
        }
        if let Some(j) = used.iter().position(|&u| !u) {
            return Err(format!(
                "{field} has the pattern \"{}\", which matches no state the table does not name (its {n_states} states: {}; '?' is any one character, '*' any run of them)",
                echo(patterns[j].0),
                some_names(states.names)
            ));
        }
    }
    let missing = given.iter().filter(|r| r.is_none()).count();
    given
        .into_iter()
        .enumerate()
        .map(|(s, row)| {
            row.or(default).ok_or_else(|| {
                format!(
                    "{field} has no row for state \"{}\" and no \"*\" row ({missing} of the {n_states} states have none; give each state a row, or a \"*\" row for the states not named)",
                    echo(&states.names[s])
                )
            })
        })
        .collect()
}

/// One row `P(· | s)`: one probability per reading, summing to 1.
fn check_row(what: &str, row: &[f64], readings: &[String]) -> Result<(), String> {
    let n = readings.len();
    if row.len() != n {
        return Err(format!(
            "{what} has {} numbers, but the source has {n} readings (one P(reading | state) per reading: {})",
            row.len(),
            some_names(readings)
        ));
    }
    for (o, &p) in row.iter().enumerate() {
        if !(0.0..=1.0).contains(&p) {
            return Err(format!(
                "{what}: P(reading \"{}\" | state) = {} is not a probability (each must be in [0, 1])",
                echo(&readings[o]),
                echo_number(p)
            ));
        }
    }
    // Summed in reading order, as `Source::from_fn` sums a column.
    let sum: f64 = row.iter().fold(0.0, |acc, &p| acc + p);
    if (sum - 1.0).abs() > ROW_TOLERANCE {
        return Err(format!(
            "{what} sums to {} (each row is P(reading | state) over the {n} readings and must sum to 1 within {ROW_TOLERANCE:e})",
            echo_number(sum)
        ));
    }
    Ok(())
}
