//! The command line: one subcommand per [`Command`] variant.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

/// Runs and checks experiments of budget-constrained online active
/// perception.
#[derive(Debug, Parser)]
#[command(name = "orchestrator", version, about)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Print the default scenario, or check a scenario file.
    Scenario(ScenarioArgs),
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
