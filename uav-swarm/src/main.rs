//! The uav-swarm process: one UAV of a run (`uav-swarm --id N PATROL ...`;
//! with `--connect ENDPOINT`, from another host), `uav-swarm launch`, which
//! starts one such process per UAV of a scenario, or `uav-swarm gateway`,
//! which presents a run's remote UAVs to it as local ones.

use std::process::ExitCode;

mod cli;
mod declared;
mod launch;
mod remote;
mod sensor;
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
        (Some(Command::Gateway(_)), _) => "uav-swarm gateway".to_string(),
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
        Some(Command::Gateway(args)) => remote::gateway::run(args),
        None if cli.uav.connect.is_some() => remote::uav::run(&cli.uav),
        None => uav::run(&cli.uav),
    }
}
