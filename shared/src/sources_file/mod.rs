//! The information sources file: a TOML file naming the sources a robot
//! may buy readings from while it runs any `.pomdp` model
//! ([`crate::pomdp_file`]), with their costs and likelihoods, and the run's
//! settings (horizon, budget, `β`, planning). `docs/sources.md` is the
//! schema, with examples; `models/tiger-posts.toml` and
//! `models/rocksample-4-4-sensors.toml` are two.
//!
//! [`parse`] reads a file's text against the model it is for, [`load`] a
//! file; both give a [`SourcesFile`]: the settings and one [`SourceSpec`]
//! per `[[source]]`, each a fixed likelihood table or a patrol (a cycle of
//! tables, [`SourceSpec::at`]), built into [`Source`]s.
//!
//! A table gives `P(reading | state)` one row per state: either an array of
//! rows in the model's state order, or a table keyed by state name with an
//! optional `"*"` row for the states not named, where a key with `?` or `*`
//! is a pattern giving its row to every state it matches (`pattern`). Each
//! row is a distribution over the source's readings (it sums to 1 within
//! [`ROW_TOLERANCE`]; it is never renormalised).
//!
//! Every count is capped (`crate::limits`: [`limits::MAX_SOURCES_FILE_BYTES`],
//! [`limits::MAX_UAVS`] sources, [`limits::MAX_RING_LEN`] tables a patrol,
//! [`limits::MAX_SOURCE_READINGS`] readings, [`limits::MAX_SOURCES_NUMBERS`]
//! probabilities in all, checked before a table is built). Every error names
//! the source (index and name), the field, the state or row, the value (cut
//! with [`limits::echo`]) and what is allowed; TOML syntax and schema errors
//! keep toml's line and column.
//!
//! The files: `raw` is the file as serde reads it, `resolve` checks it
//! against the model and builds the tables, `pattern` matches state names
//! against a pattern key.

mod pattern;
mod raw;
mod resolve;
#[cfg(test)]
mod tests;

use std::path::Path;

use crate::limits::{self, MAX_SOURCES_FILE_BYTES};
use crate::pomdp::Fnv;
use crate::pomdp_file::ModelFile;
use crate::scenario::short_lines;
use crate::source::Source;

/// How far a row `P(· | s)` may sum from 1 (the same tolerance as
/// [`Source::from_fn`]'s).
pub const ROW_TOLERANCE: f64 = 1e-9;
/// Longest source or reading name, in bytes.
pub const MAX_NAME: usize = 32;

/// A sources file resolved against a model.
#[derive(Clone, Debug, PartialEq)]
pub struct SourcesFile {
    /// The run's settings (defaults where the file gives none).
    pub run: RunSettings,
    /// The sources, in file order; names and ids unique.
    pub sources: Vec<SourceSpec>,
}

/// The run's settings of a sources file.
#[derive(Clone, Debug, PartialEq)]
pub struct RunSettings {
    /// Steps per episode; default 40, `1..=limits::MAX_HORIZON`.
    pub horizon: usize,
    /// Per-step budget for readings; default 2.0, `0..=limits::MAX_BUDGET`.
    pub budget: f64,
    /// Cost exponent `β` of the generalized greedy; default 1.0,
    /// `0..=limits::MAX_BETA`.
    pub beta: f64,
    /// The planner's settings.
    pub planning: FilePlanning,
}

/// The planner's settings of a sources file (`[planning]`).
#[derive(Clone, Debug, PartialEq)]
pub struct FilePlanning {
    /// Target precision of the value; default 0.01, `> 0` and finite.
    pub precision: f64,
    /// The solver's trial cap (a deterministic stop); default 2000,
    /// `1..=1_000_000`.
    pub max_trials: usize,
    /// Deepest trial; default 200, `1..=10_000`.
    pub max_depth: usize,
}

impl Default for RunSettings {
    fn default() -> Self {
        RunSettings {
            horizon: 40,
            budget: 2.0,
            beta: 1.0,
            planning: FilePlanning::default(),
        }
    }
}

impl Default for FilePlanning {
    fn default() -> Self {
        FilePlanning {
            precision: 0.01,
            max_trials: 2000,
            max_depth: 200,
        }
    }
}

/// Most trials of [`FilePlanning::max_trials`].
pub const MAX_TRIALS: usize = 1_000_000;
/// Deepest trial of [`FilePlanning::max_depth`].
pub const MAX_DEPTH: usize = 10_000;

/// One information source of a sources file.
#[derive(Clone, Debug, PartialEq)]
pub struct SourceSpec {
    /// Non-empty, `[A-Za-z0-9_.-]`, at most [`MAX_NAME`] bytes; unique.
    pub name: String,
    /// Unique, below `u32::MAX`.
    pub id: u32,
    /// In `limits::MIN_COST..=limits::MAX_COST`.
    pub cost: f64,
    /// The readings' names (`"0"`, `"1"`, ... when given by count).
    pub readings: Vec<String>,
    /// The patrol's phase: below `cycle.len()` (0 for a fixed source).
    pub phase: usize,
    /// One table (a fixed source) or a patrol's cycle (never empty): at
    /// step `t` the table is `cycle[(t + phase) % cycle.len()]`.
    pub cycle: Vec<Source>,
}

impl SourceSpec {
    /// The source's table at step `t`: `cycle[(t + phase) % len]`, computed
    /// without overflow for every `t`.
    pub fn at(&self, t: usize) -> &Source {
        let len = self.cycle.len();
        &self.cycle[(t % len + self.phase % len) % len]
    }

    /// Whether the source patrols (has more than one table).
    pub fn is_patrol(&self) -> bool {
        self.cycle.len() > 1
    }
}

impl SourcesFile {
    /// A deterministic 64-bit digest (FNV-1a) of the resolved content: the
    /// settings, and every source's name, id, cost bits, phase, readings and
    /// each table's [`Source::fingerprint`]. Stable across processes and
    /// runs.
    pub fn fingerprint(&self) -> u64 {
        let mut h = Fnv::new();
        h.write_bytes(b"sources-file v1");
        let run = &self.run;
        h.write_u64(run.horizon as u64);
        h.write_u64(run.budget.to_bits());
        h.write_u64(run.beta.to_bits());
        h.write_u64(run.planning.precision.to_bits());
        h.write_u64(run.planning.max_trials as u64);
        h.write_u64(run.planning.max_depth as u64);
        h.write_u64(self.sources.len() as u64);
        for source in &self.sources {
            h.write_bytes(source.name.as_bytes());
            h.write_u64(u64::from(source.id));
            h.write_u64(source.cost.to_bits());
            h.write_u64(source.phase as u64);
            h.write_u64(source.readings.len() as u64);
            for reading in &source.readings {
                h.write_bytes(reading.as_bytes());
            }
            h.write_u64(source.cycle.len() as u64);
            for table in &source.cycle {
                h.write_u64(table.fingerprint());
            }
        }
        h.finish()
    }
}

/// Why a sources file was refused. The `Display` is the whole message.
#[derive(Debug, thiserror::Error)]
pub enum SourcesError {
    /// The file could not be read (or is not UTF-8).
    #[error("cannot read sources file {path}: {error}")]
    Io {
        /// The file.
        path: String,
        /// The underlying error.
        error: std::io::Error,
    },
    /// The file (or text) is larger than [`limits::MAX_SOURCES_FILE_BYTES`].
    #[error(
        "{what} has {size} bytes, more than the limit of {} bytes (limits::MAX_SOURCES_FILE_BYTES)",
        limits::MAX_SOURCES_FILE_BYTES
    )]
    TooLarge {
        /// What was too large.
        what: String,
        /// Its size in bytes (at least).
        size: u64,
    },
    /// Not valid TOML, or not the schema (unknown key, wrong type, missing
    /// key): toml's message, with its line and column.
    #[error("{0}")]
    Parse(String),
    /// A setting, or the list of sources as a whole, is outside what the
    /// schema allows.
    #[error("{field}: {message}")]
    Invalid {
        /// The field, e.g. `planning.max_trials`.
        field: String,
        /// What is wrong and what is allowed.
        message: String,
    },
    /// A source is outside what the schema allows.
    #[error("source[{index}] \"{name}\": {message}")]
    Source {
        /// Its index in the file, from 0.
        index: usize,
        /// Its name (cut with [`limits::echo`]).
        name: String,
        /// The field, the state or row, the value and what is allowed.
        message: String,
    },
    /// A table that passed every check was refused by [`Source::from_fn`]:
    /// a bug, please report it with the file.
    #[error("internal error building a checked table (please report): {0}")]
    Internal(String),
}

/// Reads a sources file's text (at most [`limits::MAX_SOURCES_FILE_BYTES`])
/// against `model`.
///
/// # Errors
///
/// [`SourcesError`], naming what is wrong.
pub fn parse(text: &str, model: &ModelFile) -> Result<SourcesFile, SourcesError> {
    if text.len() as u64 > MAX_SOURCES_FILE_BYTES {
        return Err(SourcesError::TooLarge {
            what: "the sources text".to_owned(),
            size: text.len() as u64,
        });
    }
    let raw: raw::RawFile =
        toml::from_str(text).map_err(|e| SourcesError::Parse(short_lines(&e.to_string())))?;
    resolve::resolve(raw, model)
}

/// [`load`] for a command line: an error that does not name the file (all
/// but [`SourcesError::Io`] and [`SourcesError::TooLarge`]) is said as
/// `PATH is not a valid sources file: ...`.
pub fn load_named(path: &Path, model: &ModelFile) -> anyhow::Result<SourcesFile> {
    load(path, model).map_err(|err| match err {
        SourcesError::Io { .. } | SourcesError::TooLarge { .. } => err.into(),
        _ => anyhow::Error::new(err)
            .context(format!("{} is not a valid sources file", path.display())),
    })
}

/// Reads a sources file (at most [`limits::MAX_SOURCES_FILE_BYTES`],
/// checked before it is read in full) against `model`.
///
/// # Errors
///
/// As [`parse`]; [`SourcesError::Io`], naming the path, if it cannot be
/// read.
pub fn load(path: &Path, model: &ModelFile) -> Result<SourcesFile, SourcesError> {
    let text =
        crate::limits::read_text_capped(path, MAX_SOURCES_FILE_BYTES).map_err(|e| match e {
            crate::limits::CappedRead::Io(error) => SourcesError::Io {
                path: path.display().to_string(),
                error,
            },
            crate::limits::CappedRead::TooLarge(size) => SourcesError::TooLarge {
                what: format!("sources file {}", path.display()),
                size,
            },
        })?;
    parse(&text, model)
}
