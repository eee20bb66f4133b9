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
    // Bad flags: `uav-swarm: error: ...` (clap's message, a long value cut)
    // and code 2; `--help` and `--version` print and exit with 0.
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(err) if !err.use_stderr() => {
            let _ = err.print();
            return ExitCode::SUCCESS;
        }
        Err(err) => {
            shared::log_line!("uav-swarm: error: {}", clap_message(&err));
            return ExitCode::from(2);
        }
    };
    let tag = match (&cli.command, cli.uav.id) {
        (None, Some(id)) => format!("uav-swarm[{id}]"),
        _ => "uav-swarm".to_string(),
    };
    match run(&cli) {
        Ok(code) => code,
        Err(err) => {
            shared::log_line!("{tag}: error: {err:#}");
            ExitCode::from(2)
        }
    }
}

/// clap's message without its `error: ` and with the offending value cut to
/// [`shared::limits::echo`].
fn clap_message(err: &clap::Error) -> String {
    use clap::error::{ContextKind, ContextValue};
    let mut text = err.render().to_string();
    if let Some(ContextValue::String(value)) = err.get(ContextKind::InvalidValue)
        && value.len() > shared::limits::MAX_ECHO
    {
        text = text.replace(value.as_str(), &shared::limits::echo(value));
    }
    let text = text.trim_end();
    text.strip_prefix("error: ").unwrap_or(text).to_owned()
}

fn run(cli: &Cli) -> anyhow::Result<ExitCode> {
    match &cli.command {
        Some(Command::Launch(args)) => launch::run(args),
        None => uav::run(&cli.uav),
    }
}
