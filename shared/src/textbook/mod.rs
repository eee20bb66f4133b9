//! Plain textbook implementations, kept as independent references.
//!
//! They follow the paper's formulas literally, with no lumping, sparsity or
//! caching, and are slow on purpose. The tests check the optimised code
//! against them, and the benchmarks report the optimised code's speed as a
//! ratio to them, measured in the same run.

pub mod mi;
pub mod pbvi;
