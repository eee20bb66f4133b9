//! What the command lines of the `robot`, `uav-swarm` and `orchestrator`
//! binaries share, declared once:
//!
//! - [`problem::ProblemArgs`]: `--scenario`, `--pomdp` and `--sources`, the
//!   one declaration every binary flattens into its own flags;
//! - [`exit`]: the exit codes of every binary, and the command-line entry
//!   that gives bad flags exit code 2;
//! - [`logging`]: the log filter (`ACTIVE_PERCEPTION_LOG`), parsed and
//!   matched here, installed by `ipc::os`.
//!
//! No OS, no IPC: it sits between the mathematics (`shared`) and the wire
//! (`ipc`).
#![deny(missing_docs)]

pub mod exit;
pub mod logging;
pub mod problem;

/// A per-step budget (`--budget`): a number in `[0, MAX_BUDGET]`.
pub fn parse_budget(s: &str) -> Result<f64, String> {
    use shared::limits::{MAX_BUDGET, echo, echo_number};
    match s.parse::<f64>() {
        Ok(b) if (0.0..=MAX_BUDGET).contains(&b) => Ok(b),
        Ok(b) => Err(format!(
            "{} is not a budget: it must be in [0, {MAX_BUDGET}] (limits::MAX_BUDGET)",
            echo_number(b)
        )),
        Err(_) => Err(format!("'{}' is not a number", echo(s))),
    }
}
