//! `orchestrator scenario`: prints the paper's scenario as TOML, or loads
//! and validates a scenario file and prints its summary and warnings.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::Args;
use shared::scenario::Scenario;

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

/// `orchestrator scenario`.
pub fn run(args: &ScenarioArgs) -> anyhow::Result<ExitCode> {
    if args.print_default {
        let mut stdout = std::io::stdout().lock();
        stdout
            .write_all(Scenario::paper().to_toml().as_bytes())
            .context("writing the default scenario to stdout")?;
    }
    if let Some(path) = &args.check {
        let scenario = Scenario::load_named(path)?;
        println!("ok: {}", scenario.summary());
        for warning in scenario.warnings() {
            log::warn!("orchestrator: warning: {warning}");
        }
    }
    Ok(ExitCode::SUCCESS)
}
