//! The uav-swarm process: one UAV of a run (`uav-swarm --id N PATROL ...`),
//! or `uav-swarm launch`, which starts one such process per UAV of a
//! scenario.

use std::process::ExitCode;

mod cli;
mod launch;
mod uav;

use cli::{Cli, Command};

fn main() -> ExitCode {
    if let Err(code) = shared::ipc::os::init_logging("uav-swarm") {
        return code;
    }
    let cli = match shared::exit::parse_command_line::<Cli>("uav-swarm") {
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
            log::error!("{tag}: error: {err:#}");
            shared::exit::code(&err)
        }
    }
}

fn run(cli: &Cli) -> anyhow::Result<ExitCode> {
    match &cli.command {
        Some(Command::Launch(args)) => launch::run(args),
        None => uav::run(&cli.uav),
    }
}
