//! What several subcommands share on their command lines: the experiment's
//! flags ([`ExperimentArgs`], flattened into `run` and `simulate`) and the
//! value parsers of durations, drain modes, wait modes, policies and
//! budgets. A leaf: it knows no subcommand.

use std::path::PathBuf;

use clap::Args;
use cmdline::problem::ProblemArgs;
use shared::problem::Problem;
use shared::select::SelectionPolicy;

/// What `run` and `simulate` share: the experiment and its output.
#[derive(Clone, Debug, Args)]
pub struct ExperimentArgs {
    #[command(flatten)]
    pub problem: ProblemArgs,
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
            problem: ProblemArgs::default(),
            policy: SelectionPolicy::Greedy { beta: 1.0 },
            budget: None,
            seed: 1,
            trace: None,
        }
    }
}

impl ExperimentArgs {
    /// The problem, checked with the policy and the budget (`--budget` or
    /// the problem's) against the selection cap, before any process starts;
    /// and the budget.
    pub fn checked_problem(&self) -> anyhow::Result<(Problem, f64)> {
        let problem = self.problem.load()?;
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
/// [`ipc::wake::mode::parse_duration`].
pub use ipc::wake::mode::parse_duration;

/// Every budget flag's parser.
pub use cmdline::parse_budget;
