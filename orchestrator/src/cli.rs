//! The command line: one subcommand per [`Command`] variant.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};
use shared::select::SelectionPolicy;

/// Runs and checks experiments of budget-constrained online active
/// perception.
#[derive(Debug, Parser)]
#[command(name = "orchestrator", version, about)]
pub struct Cli {
    /// What to do (default: `simulate` one episode of the paper's scenario).
    #[command(subcommand)]
    pub command: Option<Command>,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Print the default scenario, or check a scenario file.
    Scenario(ScenarioArgs),
    /// Run episodes in this one process (the reference the multi-process run
    /// reproduces) and print a summary.
    Simulate(SimulateArgs),
}

/// `orchestrator simulate`.
#[derive(Debug, Args)]
pub struct SimulateArgs {
    /// Scenario file (TOML); default: the paper's experiment.
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<PathBuf>,
    /// Perception policy: none, random-K, greedy, greedy-beta=B, lazy,
    /// lazy-beta=B, optimal.
    #[arg(long, default_value = "greedy", value_parser = parse_policy)]
    pub policy: SelectionPolicy,
    /// Per-step budget; default: the scenario's.
    #[arg(long, value_parser = parse_budget, allow_negative_numbers = true)]
    pub budget: Option<f64>,
    /// Run seed: the same seed gives the same episodes.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Number of episodes.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..))]
    pub episodes: u64,
    /// Write every step of every episode to FILE as JSON lines.
    #[arg(long, value_name = "FILE")]
    pub trace: Option<PathBuf>,
}

impl Default for SimulateArgs {
    fn default() -> Self {
        SimulateArgs {
            scenario: None,
            policy: SelectionPolicy::Greedy { beta: 1.0 },
            budget: None,
            seed: 1,
            episodes: 1,
            trace: None,
        }
    }
}

fn parse_policy(s: &str) -> Result<SelectionPolicy, String> {
    s.parse()
        .map_err(|e: shared::select::ParsePolicyError| e.to_string())
}

fn parse_budget(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(b) if b.is_finite() && b >= 0.0 => Ok(b),
        Ok(b) => Err(format!(
            "{b} is not a budget: it must be a finite number >= 0"
        )),
        Err(_) => Err(format!("'{s}' is not a number")),
    }
}

/// `orchestrator scenario`: exactly one of `--print-default` or `--check`.
#[derive(Debug, Args)]
#[group(required = true, multiple = false)]
pub struct ScenarioArgs {
    /// Print the paper's scenario as TOML (a starting point for your own).
    #[arg(long)]
    pub print_default: bool,
    /// Load and validate a scenario file; print a summary and any warnings.
    #[arg(long, value_name = "FILE")]
    pub check: Option<PathBuf>,
}
