//! The orchestrator: it owns the experiment (scenario, true robot state,
//! episodes, the budget ledger). `run` (the default) runs episodes through
//! the real robot and UAV processes; `simulate` runs the same logic in one
//! process; `scenario` prints and checks scenario files; `cleanup` removes
//! what a crashed run left; `soak` measures a run's reliability under chaos.

use std::io::Write;
use std::process::ExitCode;

use anyhow::Context;
use clap::Parser;
use shared::scenario::{Scenario, ScenarioError};

mod cli;

mod bench;
mod cleanup;
mod experiment;
mod run;
mod simulate;
mod soak;
mod watch;

use cli::{Cli, Command, ScenarioArgs};

fn main() -> ExitCode {
    let cli = match parse_cli() {
        Ok(cli) => cli,
        Err(code) => return code,
    };
    match run(cli) {
        Ok(code) => code,
        // A closed pipe (`orchestrator | head`) is the reader's choice, not
        // an error.
        Err(err) if is_broken_pipe(&err) => ExitCode::SUCCESS,
        Err(err) => {
            shared::log_line!("orchestrator: error: {err:#}");
            ExitCode::from(2)
        }
    }
}

fn is_broken_pipe(err: &anyhow::Error) -> bool {
    err.chain().any(|cause| {
        cause
            .downcast_ref::<std::io::Error>()
            .is_some_and(|e| e.kind() == std::io::ErrorKind::BrokenPipe)
    })
}

/// The command line; bad flags print `orchestrator: error: ...` (clap's
/// message, with a long value cut) and exit with code 2 (see
/// [`shared::limits::bad_command_line`]), `--help` and `--version` print and
/// exit with 0.
fn parse_cli() -> Result<Cli, ExitCode> {
    use clap::error::{ContextKind, ContextValue};
    Cli::try_parse().map_err(|err| {
        if !err.use_stderr() {
            let _ = err.print();
            return ExitCode::SUCCESS;
        }
        let value = match err.get(ContextKind::InvalidValue) {
            Some(ContextValue::String(value)) => Some(value.as_str()),
            _ => None,
        };
        shared::limits::bad_command_line("orchestrator", &err.render().to_string(), value)
    })
}

fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    match cli.command {
        Some(Command::Scenario(args)) => scenario(&args),
        Some(Command::Simulate(args)) => simulate::run(&args),
        Some(Command::Run(args)) => {
            // The selection cap with `--policy` and `--budget`, before any
            // process starts.
            args.experiment.checked_scenario()?;
            run::run(&args)
        }
        Some(Command::Experiment(args)) => experiment::run(&args),
        Some(Command::Cleanup(args)) => cleanup::run(&args),
        Some(Command::Bench(args)) => bench::run(&args),
        Some(Command::BenchPeer(args)) => bench::run_peer(&args),
        Some(Command::Soak(args)) => soak::run(&args),
        None => run::run(&cli::RunArgs::default()),
    }
}

/// `orchestrator scenario`.
fn scenario(args: &ScenarioArgs) -> anyhow::Result<ExitCode> {
    if args.print_default {
        let mut stdout = std::io::stdout().lock();
        stdout
            .write_all(Scenario::paper().to_toml().as_bytes())
            .context("writing the default scenario to stdout")?;
    }
    if let Some(path) = &args.check {
        let scenario = match Scenario::load(path) {
            Ok(scenario) => scenario,
            // The error already names the file.
            Err(err @ ScenarioError::Io { .. }) => return Err(err.into()),
            Err(err) => {
                return Err(anyhow::Error::new(err)
                    .context(format!("{} is not a valid scenario", path.display())));
            }
        };
        println!("ok: {}", scenario.summary());
        for warning in scenario.warnings() {
            shared::log_line!("orchestrator: warning: {warning}");
        }
    }
    Ok(ExitCode::SUCCESS)
}
