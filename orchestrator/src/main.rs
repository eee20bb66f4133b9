//! The orchestrator: it owns the experiment (scenario, true robot state,
//! episodes, the budget ledger). `run` (the default) runs episodes through
//! the real robot and UAV processes; `simulate` runs the same logic in one
//! process; `experiment` runs the paper's study; `scenario` prints and
//! checks scenario files; `model` prints `.pomdp` model files; `solve`
//! solves one with bounds; `cleanup`
//! removes what a crashed run left; `bench` measures latencies; `soak`
//! measures a run's reliability under chaos.
//!
//! This file only parses the command line and dispatches: each subcommand
//! is its own module, with its flags ([`cli`] lists them).

use std::process::ExitCode;

mod cli;
mod flags;

mod bench;
mod cleanup;
mod experiment;
mod model;
mod run;
mod scenario;
mod simulate;
mod soak;
mod solve;

use cli::{Cli, Command};

fn main() -> ExitCode {
    ipc::os::die_with_parent_if_asked();
    if let Err(code) = ipc::os::init_logging("orchestrator") {
        return code;
    }
    let cli = match cmdline::exit::parse_command_line::<Cli>("orchestrator") {
        Ok(cli) => cli,
        Err(code) => return code,
    };
    match dispatch(cli) {
        Ok(code) => code,
        // A closed pipe (`orchestrator | head`) is the reader's choice, not
        // an error.
        Err(err) if is_broken_pipe(&err) => ExitCode::SUCCESS,
        Err(err) => {
            log::error!("orchestrator: error: {err:#}");
            cmdline::exit::code(&err)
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

/// Each subcommand to its module; none given is `run` with its defaults.
fn dispatch(cli: Cli) -> anyhow::Result<ExitCode> {
    match cli.command {
        Some(Command::Scenario(args)) => scenario::run(&args),
        Some(Command::Simulate(args)) => simulate::run(&args),
        Some(Command::Run(args)) => run::run_checked(&args),
        Some(Command::Experiment(args)) => experiment::run(&args),
        Some(Command::Model(args)) => model::run(&args),
        Some(Command::Solve(args)) => solve::run(&args),
        Some(Command::Cleanup(args)) => cleanup::run(&args),
        Some(Command::Bench(args)) => bench::run(&args),
        Some(Command::BenchPeer(args)) => bench::run_peer(&args),
        Some(Command::Soak(args)) => soak::run(&args),
        None => run::run(&run::RunArgs::default()),
    }
}
