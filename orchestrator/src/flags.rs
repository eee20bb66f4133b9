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
    #[arg(long, value_name = "FILE", conflicts_with_all = ["pomdp", "sources"])]
    pub scenario: Option<PathBuf>,
    /// A model in Cassandra's `.pomdp` format instead of a grid scenario
    /// (with `--sources`; docs/pomdp-format.md).
    #[arg(long, value_name = "FILE", requires = "sources")]
    pub pomdp: Option<PathBuf>,
    /// The information sources of `--pomdp`'s model, with the run's horizon,
    /// budget and planning (TOML; docs/sources.md).
    #[arg(long, value_name = "FILE", requires = "pomdp")]
    pub sources: Option<PathBuf>,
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
            pomdp: None,
            sources: None,
            policy: SelectionPolicy::Greedy { beta: 1.0 },
            budget: None,
            seed: 1,
            trace: None,
        }
    }
}

impl ExperimentArgs {
    /// Where the problem comes from: `--scenario`, `--pomdp` with
    /// `--sources`, or the paper's.
    pub fn problem_spec(&self) -> shared::task::ProblemSpec {
        shared::task::ProblemSpec {
            scenario: self.scenario.clone(),
            pomdp: self.pomdp.clone(),
            sources: self.sources.clone(),
        }
    }

    /// The problem, checked with the policy and the budget (`--budget` or
    /// the problem's) against the selection cap, before any process starts;
    /// and the budget.
    pub fn checked_problem(&self) -> anyhow::Result<(shared::task::Problem, f64)> {
        let problem = self.problem_spec().load()?;
        let budget = self.budget.unwrap_or(problem.budget_and_beta().0);
        problem
            .check_selection(&self.policy, budget)
            .map_err(|e| match self.budget {
                Some(_) => anyhow::anyhow!("--budget {e}"),
                None => anyhow::anyhow!("--policy {}: {e}", self.policy),
            })?;
        Ok((problem, budget))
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
