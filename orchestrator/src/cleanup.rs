//! `orchestrator cleanup`: removes what crashed processes of a run left in
//! shared memory and in iceoryx2's service directory.

use std::process::ExitCode;

use anyhow::Context;
use iceoryx2::prelude::{CallbackProgression, Node, NodeState};
use shared::ipc::{self, Namespace};

use crate::cli::CleanupArgs;

/// Removes the resources of the dead processes of a run; leaves a live run
/// alone.
pub fn run(args: &CleanupArgs) -> anyhow::Result<ExitCode> {
    let namespace = Namespace::new(&args.namespace)?;
    let config = ipc::config(&namespace, ipc::Role::Orchestrator)?;
    let (mut alive, mut removed, mut failed) = (0usize, 0usize, 0usize);
    Node::<ipc::Transport>::list(&config, |state| {
        match state {
            NodeState::Alive(_) => alive += 1,
            NodeState::Dead(view) => match view.try_remove_stale_resources() {
                Ok(()) => removed += 1,
                Err(_) => failed += 1,
            },
            NodeState::Inaccessible(_) | NodeState::Undefined(_) => failed += 1,
        }
        CallbackProgression::Continue
    })
    .map_err(|e| ipc::IpcError::from_iox("listing the run's processes", e))
    .context("cleanup")?;
    println!(
        "run {namespace}: removed the resources of {removed} dead process(es); {alive} live process(es) left alone{}",
        if failed > 0 {
            format!("; {failed} could not be cleaned (permissions?)")
        } else {
            String::new()
        }
    );
    if alive == 0 {
        ipc::remove_run_leftovers(&namespace);
    }
    Ok(if failed > 0 {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    })
}
