//! Reading Cassandra's `.pomdp` format (the format of pomdp-solve, SARSOP,
//! POMDPs.jl's POMDPFiles and AI-Toolbox) into a [`Pomdp`].
//!
//! [`parse`] reads a file's text, [`load`] a file; both give a
//! [`ModelFile`]: the model, the names of its states, actions and
//! observations, and the rows that were renormalised. The grammar is
//! written with winnow (`syntax.rs`); what each statement means is checked
//! against the preamble (`read.rs`); the tables stay sparse while they are
//! read (`tables.rs`). `docs/pomdp-format.md` describes the format as read
//! here, with examples.
//!
//! # Supported
//!
//! - The preamble, in any order, before the first `T`/`O`/`R` entry:
//!   `discount: γ` (required, `0 <= γ < 1`), `values: reward | cost` (cost
//!   negates every `R`; default reward), `states:` / `actions:` /
//!   `observations:` as a count (`states: 4`; the names are then `0`..`3`)
//!   or a list of names (a letter, then letters, digits, `_`, `-`; no
//!   duplicates), all three required.
//! - `start:` (after `states:`, before the entries; default uniform): `|S|`
//!   probabilities, `uniform`, one state (a name, or a number when `|S| >
//!   1`), `start include: s...` (uniform over the listed states) or `start
//!   exclude: s...` (uniform over the others).
//! - `T: a : s : s' p`, `T: a : s` then `|S|` probabilities or `uniform`,
//!   `T: a` then `|S| × |S|` probabilities, `uniform` or `identity`.
//! - `O: a : s' : o p`, `O: a : s'` then `|Ω|` probabilities or `uniform`,
//!   `O: a` then `|S| × |Ω|` probabilities, `uniform` (or `identity` when
//!   `|Ω| = |S|`).
//! - `R: a : s : s' : o r`, `R: a : s : s'` then `|Ω|` numbers, `R: a : s`
//!   then `|S| × |Ω|` numbers.
//! - `E: s...` (ZMDP's terminal states; any number of lines, anywhere after
//!   `states:`): each listed state is made absorbing with reward 0 under
//!   every action (its rows in the file are ignored), and an episode ends
//!   on arriving in one ([`ModelFile::terminal`]).
//! - `*` for any element of any entry; every element by name or by number;
//!   a later entry overrides what earlier ones set, cell by cell (the
//!   format's rule); `#` comments to the end of the line; numbers with a
//!   sign, a fraction and an exponent (`-1`, `.5`, `2.5e-3`).
//!
//! # Not supported
//!
//! - Undiscounted models (`discount: 1`): [`Pomdp`] needs `γ < 1`.
//! - Any keyword but the above and `E:`; `reset` rows; `inf`/`nan`.
//! - Rewards that depend on `s'` or `o` are kept only through their
//!   expectation (below), so a policy's value is exact but a simulated
//!   episode's per-step reward is the expected one.
//!
//! # Rewards
//!
//! [`Pomdp`] has `R(s, a)`. A file's `R(a, s, s', o)` becomes the expected
//! immediate reward
//!
//! `R(s, a) = Σ_{s'} T(s, a, s') Σ_o O(s', a, o) R(a, s, s', o)`,
//!
//! which gives every policy the same value (the value is an expectation
//! over the same trajectories). When every term of the sum has the same
//! `R`, that value is taken as it is (no rounding from the sum).
//!
//! # Rounded rows
//!
//! Rows of `T` and `O` (and the start distribution) that sum to 1 within
//! [`crate::pomdp::ROW_SUM_TOLERANCE`] are kept as written. A row within
//! [`RENORMALISE_TOLERANCE`] (1e-5) of 1 is divided by its sum and listed in
//! [`ModelFile::renormalised`]; beyond, the file is refused naming the row
//! by its names and the line of the entry that last set it.
//!
//! # Bounds
//!
//! Every size is capped (`crate::limits::MAX_POMDP_*`: file bytes, states,
//! actions, observations, state-action pairs, numbers in one statement,
//! entries stored and non-zeros, terms of the expected rewards); an input
//! over a cap is an error naming the cap. Every error has a line and a
//! column and says what was expected and what was found.

mod error;
mod read;
mod syntax;
mod tables;
#[cfg(test)]
mod tests;

use std::fmt;
use std::path::Path;

pub use error::PomdpFileError;

use crate::limits::MAX_POMDP_FILE_BYTES;
use crate::pomdp::{Pomdp, Table};

/// How far a row of `T` or `O` (or the start distribution) may sum from 1
/// and still be accepted, renormalised.
///
/// Files written by other tools round probabilities, six decimals being
/// common: each entry is then off by at most 5e-7, so a row of up to 20
/// non-zero entries is off by at most 1e-5 (rounding errors of independent
/// entries mostly cancel: a row of 100 entries is typically off by about
/// 3e-6). A row off by more is a mistake in the model (a dropped entry, a
/// typo), not rounding, and is refused.
pub const RENORMALISE_TOLERANCE: f64 = 1e-5;

/// Whether the file's `R` are rewards or costs (`values:`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Values {
    /// `values: reward` (the default).
    Reward,
    /// `values: cost`: every `R` of the file was negated.
    Cost,
}

/// A row that summed to 1 within [`RENORMALISE_TOLERANCE`] but not within
/// [`crate::pomdp::ROW_SUM_TOLERANCE`], and was divided by its sum.
#[derive(Clone, Debug, PartialEq)]
pub struct Renormalised {
    /// `T` or `O`; `None` for the start distribution.
    pub table: Option<Table>,
    /// `s` for `T`, `s'` for `O`.
    pub state: usize,
    /// The action; `None` when `O` is the same for every action (or for
    /// the start distribution).
    pub action: Option<usize>,
    /// Its sum as written.
    pub sum: f64,
    /// The row in the file's names, e.g. `T(s' | s = 'left', a = 'listen')`.
    pub row: String,
    /// Where it was last set, `line L, column C`.
    pub at: String,
}

impl fmt::Display for Renormalised {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}: {} summed to {} and was renormalised",
            self.at, self.row, self.sum
        )
    }
}

/// A model read from a `.pomdp` file.
#[derive(Clone, Debug)]
pub struct ModelFile {
    /// The model (its [`Pomdp::fingerprint`] identifies it).
    pub pomdp: Pomdp,
    /// The states' names (`"0"`, `"1"`, ... when given by count).
    pub states: Vec<String>,
    /// The actions' names.
    pub actions: Vec<String>,
    /// The observations' names.
    pub observations: Vec<String>,
    /// Whether the file gave rewards or costs.
    pub values: Values,
    /// The rows renormalised (see [`RENORMALISE_TOLERANCE`]).
    pub renormalised: Vec<Renormalised>,
    /// The terminal states of the file's `E:` lines (ZMDP's extension):
    /// absorbing with reward 0 in [`ModelFile::pomdp`], and an episode ends
    /// on arriving in one.
    pub terminal: Vec<bool>,
}

impl ModelFile {
    /// One line: the sizes, non-zeros, memory, renormalised rows and
    /// fingerprint.
    pub fn summary(&self) -> String {
        let m = &self.pomdp;
        format!(
            "{} states, {} actions, {} observations, discount {}; T {} and O {} non-zero entries; {} bytes in memory; {} rows renormalised; fingerprint {:016x}",
            m.n_states(),
            m.n_actions(),
            m.n_observations(),
            m.gamma(),
            m.transition_nnz(),
            m.observation_nnz(),
            m.memory_bytes(),
            self.renormalised.len(),
            m.fingerprint()
        )
    }
}

/// Reads a `.pomdp` model from its text.
///
/// # Errors
///
/// [`PomdpFileError::At`] with the line, the column and what was expected;
/// [`PomdpFileError::TooLarge`] for a text over
/// [`MAX_POMDP_FILE_BYTES`].
pub fn parse(text: &str) -> Result<ModelFile, PomdpFileError> {
    if text.len() as u64 > MAX_POMDP_FILE_BYTES {
        return Err(PomdpFileError::TooLarge {
            path: None,
            bytes: text.len() as u64,
            cap: MAX_POMDP_FILE_BYTES,
        });
    }
    read_all(text).map_err(|e| e.resolve(text))
}

fn read_all(text: &str) -> Result<ModelFile, error::Located> {
    use winnow::Parser;
    use winnow::error::ErrMode;
    use winnow::stream::Location;

    let mut input = syntax::Input::new(text);
    let mut reader = read::Reader::new(text);
    loop {
        // White space never fails.
        let _ = syntax::ws.parse_next(&mut input);
        if input.is_empty() {
            break;
        }
        let stmt = syntax::statement(&mut input).map_err(|e| {
            let at = input.current_token_start();
            let expected = match e {
                ErrMode::Backtrack(e) | ErrMode::Cut(e) => syntax::expected_text(&e),
                ErrMode::Incomplete(_) => syntax::KEYWORDS.to_owned(),
            };
            error::Located::new(
                at,
                format!("expected {expected}, found {}", error::found_at(text, at)),
            )
        })?;
        reader.apply(stmt)?;
    }
    reader.finish()
}

/// Reads a `.pomdp` model from a file (at most [`MAX_POMDP_FILE_BYTES`]).
///
/// # Errors
///
/// As [`parse`], naming the file; [`PomdpFileError::Io`] if it cannot be
/// read (or is not UTF-8).
pub fn load(path: impl AsRef<Path>) -> Result<ModelFile, PomdpFileError> {
    let path = path.as_ref();
    let text =
        crate::limits::read_text_capped(path, MAX_POMDP_FILE_BYTES).map_err(|e| match e {
            crate::limits::CappedRead::Io(source) => PomdpFileError::Io {
                path: path.to_owned(),
                source,
            },
            crate::limits::CappedRead::TooLarge(bytes) => PomdpFileError::TooLarge {
                path: Some(path.to_owned()),
                bytes,
                cap: MAX_POMDP_FILE_BYTES,
            },
        })?;
    parse(&text).map_err(|e| e.in_file(path.to_owned()))
}
