//! The uav-swarm process: one UAV of a run (`uav-swarm --id N PATROL ...`;
//! with `--connect ENDPOINT`, from another host), `uav-swarm launch`, which
//! starts one such process per UAV of a scenario, or `uav-swarm gateway`,
//! which presents a run's remote UAVs to it as local ones. The last two
//! need Zenoh, built only with the `remote` feature
//! (`cargo build --release -p uav-swarm --features remote`); without it they
//! are refused with exit code 2 and that command.

use std::process::ExitCode;

mod cli;
mod declared;
mod endpoint;
mod launch;
#[cfg(feature = "remote")]
mod remote;
mod sensor;
mod uav;

use cli::{Cli, Command};

fn main() -> ExitCode {
    ipc::os::die_with_parent_if_asked();
    if let Err(code) = ipc::os::init_logging("uav-swarm") {
        return code;
    }
    let cli = match cmdline::exit::parse_command_line::<Cli>("uav-swarm") {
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
            cmdline::exit::code(&err)
        }
    }
}

#[cfg(feature = "remote")]
fn run(cli: &Cli) -> anyhow::Result<ExitCode> {
    match &cli.command {
        Some(Command::Launch(args)) => launch::run(args),
        Some(Command::Gateway(args)) => remote::gateway::run(args),
        None if cli.uav.connect.is_some() => remote::uav::run(&cli.uav),
        None => uav::run(&cli.uav),
    }
}

#[cfg(not(feature = "remote"))]
fn run(cli: &Cli) -> anyhow::Result<ExitCode> {
    match &cli.command {
        Some(Command::Launch(args)) => launch::run(args),
        Some(Command::Gateway(_)) => Err(without_remote("gateway")),
        None if cli.uav.connect.is_some() => Err(without_remote("--connect")),
        None => uav::run(&cli.uav),
    }
}

/// The refusal of a remote UAV's flag by a build without Zenoh (exit code
/// 2: the user's build, not the run, is what is missing). Compiled in every
/// build, so that the tests (built with remote UAVs) check its words.
#[cfg_attr(feature = "remote", allow(dead_code))]
fn without_remote(what: &str) -> anyhow::Error {
    anyhow::anyhow!(
        "{what}: this uav-swarm was built without remote UAVs (Zenoh); build the one that has them with `cargo build --release -p uav-swarm --features remote` (target/release/uav-swarm; docs/remote.md)"
    )
}

#[cfg(test)]
mod tests {
    #[test]
    fn a_build_without_remote_uavs_names_the_one_that_has_them() {
        let err = super::without_remote("--connect");
        assert_eq!(cmdline::exit::code_number(&err), cmdline::exit::BAD_INPUT);
        let said = err.to_string();
        assert!(said.starts_with("--connect: "), "{said}");
        assert!(
            said.contains("cargo build --release -p uav-swarm --features remote"),
            "{said}"
        );
        assert!(
            super::cli::VERSION.contains("remote UAVs: ")
                && super::cli::VERSION.contains(env!("CARGO_PKG_VERSION")),
            "{}",
            super::cli::VERSION
        );
    }
}
