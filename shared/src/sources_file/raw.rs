//! A sources file as serde reads it from TOML, before it is checked against
//! a model: the settings with their defaults, and per `[[source]]` the
//! readings (a count or names) and the likelihood tables (rows in state
//! order, or rows keyed by state name).

use std::fmt;

use serde::Deserialize;
use serde::de::{self, Deserializer, MapAccess, SeqAccess, Visitor};

use super::{FilePlanning, RunSettings};

/// The whole file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawFile {
    #[serde(default = "default_horizon")]
    pub horizon: usize,
    #[serde(default = "default_budget")]
    pub budget: f64,
    #[serde(default = "default_beta")]
    pub beta: f64,
    #[serde(default)]
    pub planning: RawPlanning,
    #[serde(default)]
    pub source: Vec<RawSource>,
}

fn default_horizon() -> usize {
    RunSettings::default().horizon
}

fn default_budget() -> f64 {
    RunSettings::default().budget
}

fn default_beta() -> f64 {
    RunSettings::default().beta
}

/// `[planning]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub(super) struct RawPlanning {
    pub precision: f64,
    pub max_trials: usize,
    pub max_depth: usize,
}

impl Default for RawPlanning {
    fn default() -> Self {
        let FilePlanning {
            precision,
            max_trials,
            max_depth,
        } = FilePlanning::default();
        RawPlanning {
            precision,
            max_trials,
            max_depth,
        }
    }
}

/// One `[[source]]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawSource {
    pub name: String,
    pub id: u32,
    pub cost: f64,
    pub readings: Readings,
    #[serde(default)]
    pub phase: usize,
    pub likelihood: Option<Table>,
    pub patrol: Option<Vec<PatrolTable>>,
}

/// One table of a patrol.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct PatrolTable {
    pub likelihood: Table,
}

/// `readings = 2` or `readings = ["a", "b"]`.
#[derive(Debug)]
pub(super) enum Readings {
    /// A count (any integer: the range is checked later, with the source
    /// named).
    Count(i64),
    /// Names.
    Names(Vec<String>),
}

impl<'de> Deserialize<'de> for Readings {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Readings;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a number of readings (readings = 2) or a list of names (readings = [\"good\", \"bad\"])")
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<Readings, E> {
                Ok(Readings::Count(v))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<Readings, E> {
                Ok(Readings::Count(i64::try_from(v).unwrap_or(i64::MAX)))
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Readings, A::Error> {
                let mut names = Vec::new();
                while let Some(name) = seq.next_element::<String>()? {
                    names.push(name);
                }
                Ok(Readings::Names(names))
            }
        }
        d.deserialize_any(V)
    }
}

/// A likelihood table `P(reading | state)`.
#[derive(Debug)]
pub(super) enum Table {
    /// One row per state, in the model's order.
    Rows(Vec<Vec<f64>>),
    /// Rows keyed by state name (or `"*"`), in the order toml gives them.
    ByState(Vec<(String, Vec<f64>)>),
}

impl<'de> Deserialize<'de> for Table {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Table;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a likelihood (an array of one row per state, or a table of rows keyed by state name)")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Table, A::Error> {
                let mut rows = Vec::new();
                while let Some(row) = seq.next_element::<Vec<f64>>()? {
                    rows.push(row);
                }
                Ok(Table::Rows(rows))
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Table, A::Error> {
                let mut rows = Vec::new();
                while let Some(entry) = map.next_entry::<String, Vec<f64>>()? {
                    rows.push(entry);
                }
                Ok(Table::ByState(rows))
            }
        }
        d.deserialize_any(V)
    }
}
