//! What several subcommands share on their command lines: the experiment's
//! flags ([`ExperimentArgs`], flattened into `run` and `simulate`) and the
//! value parsers of durations, drain modes, wait modes, policies and
//! budgets. A leaf: it knows no subcommand.

use std::path::PathBuf;

use clap::Args;
use shared::select::SelectionPolicy;

/// What `run` and `simulate` share: the experiment and its output.
#[derive(Clone, Debug, Args)]
pub struct ExperimentArgs {
    /// Scenario file (TOML); default: the paper's experiment.
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<PathBuf>,
    /// The robot's perception policy: none, random-K, greedy, greedy-beta=B,
    /// lazy, lazy-beta=B, optimal.
    #[arg(long, default_value = "greedy")]
    pub policy: SelectionPolicy,
    /// Per-step budget; default: the scenario's.
    #[arg(long, value_parser = parse_budget, allow_negative_numbers = true)]
    pub budget: Option<f64>,
    /// Run seed: the same seed gives the same trace, in one process or many.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Write every step (true cell, action, readings, reward, belief entropy;
    /// for `run` also the budget ledger) to FILE as JSON lines.
    #[arg(long, value_name = "FILE")]
    pub trace: Option<PathBuf>,
}

impl Default for ExperimentArgs {
    fn default() -> Self {
        ExperimentArgs {
            scenario: None,
            policy: SelectionPolicy::Greedy { beta: 1.0 },
            budget: None,
            seed: 1,
            trace: None,
        }
    }
}

impl ExperimentArgs {
    /// The scenario (`--scenario` or the paper's), checked with the policy
    /// and the budget (`--budget` or the scenario's) against the selection
    /// cap, before any process starts.
    pub fn checked_scenario(&self) -> anyhow::Result<shared::scenario::Scenario> {
        use shared::scenario::Scenario;
        let scenario = match &self.scenario {
            Some(path) => Scenario::load(path)?,
            None => Scenario::paper(),
        };
        let budget = self.budget.unwrap_or(scenario.budget);
        scenario
            .check_selection(&self.policy, budget)
            .map_err(|e| match self.budget {
                Some(_) => anyhow::anyhow!("--budget {e}"),
                None => anyhow::anyhow!("--policy {}: {e}", self.policy),
            })?;
        Ok(scenario)
    }
}

/// Every duration flag's parser: the one grammar of
/// [`shared::ipc::wait::parse_duration`].
pub use shared::ipc::wait::parse_duration;

fn parse_budget(s: &str) -> Result<f64, String> {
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
