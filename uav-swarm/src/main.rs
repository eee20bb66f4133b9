//! The uav-swarm process: one UAV of a run (`uav-swarm --id N PATROL ...`),
//! or `uav-swarm launch`, which starts one such process per UAV of a
//! scenario.

use std::process::ExitCode;

use clap::Parser;

mod cli;
mod launch;
mod uav;
mod waiting;

use cli::{Cli, Command};

fn main() -> ExitCode {
    let cli = match parse_cli() {
        Ok(cli) => cli,
        Err(code) => return code,
    };
    let tag = match (&cli.command, cli.uav.id) {
        (None, Some(id)) => format!("uav-swarm[{id}]"),
        _ => "uav-swarm".to_string(),
    };
    match run(&cli) {
        Ok(code) => code,
        Err(err) => {
            shared::log_line!("{tag}: error: {err:#}");
            shared::exit::code(&err)
        }
    }
}

/// The command line; bad flags print `uav-swarm: error: ...` (clap's message,
/// with a long value cut) and exit with code 2 (see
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
        shared::limits::bad_command_line("uav-swarm", &err.render().to_string(), value)
    })
}

fn run(cli: &Cli) -> anyhow::Result<ExitCode> {
    match &cli.command {
        Some(Command::Launch(args)) => launch::run(args),
        None => uav::run(&cli.uav),
    }
}
