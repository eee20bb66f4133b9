//! Plain textbook implementations, kept as independent references.
//!
//! They follow the paper's formulas literally, with no lumping, sparsity or
//! caching, and are slow on purpose. They compute from the model's
//! definitions, never through the code they check: [`mi`] from dense
//! likelihood matrices `P(ω | s)` (a UAV's written cell by cell from the
//! scenario's sensor and patrol rules, not from [`crate::source::Source`]),
//! [`pbvi`] from the `Pomdp`'s tables with its own backup, initialisation,
//! stopping rule, tie rule and evaluation (only the data types of
//! [`crate::pbvi`] are shared). The tests check the optimised code against
//! them, and the benchmarks report the optimised code's speed as a ratio to
//! them, measured in the same run.

pub mod mi;
pub mod pbvi;
