//! `orchestrator cleanup`: removes what crashed processes of a run left in
//! shared memory and in iceoryx2's service directory.
//!
//! First the dead nodes' resources, through iceoryx2 (its own cleanup of a
//! dead node). Then, if no node of the run is alive and no process holds any
//! of the run's files (open, mapped or bound as a socket), every file left
//! with the run's prefix (`iox2_ap-<namespace>_`, [`Namespace::prefix`]) in
//! `/dev/shm` and under iceoryx2's roots (`ipc::ROOT_DIR`, and `/tmp/iceoryx2`
//! of earlier builds): among them the files of processes
//! killed while they were creating their node (a `node_monitor*` without node
//! details, or a `service_tag` whose node never finished), which iceoryx2
//! reports as neither alive nor dead and cannot remove. It prints every file
//! it removed.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use clap::Args;
use iceoryx2::prelude::{CallbackProgression, Node, NodeState};
use ipc::{self, Namespace};

/// `orchestrator cleanup`.
#[derive(Clone, Debug, Args)]
pub struct CleanupArgs {
    /// The run whose leftovers to remove.
    #[arg(long, default_value = ipc::DEFAULT_NAMESPACE)]
    pub namespace: String,
}

/// iceoryx2's service directory of our runs (`ipc::ROOT_DIR`), its default
/// one (runs of earlier builds kept their files there) and the shared
/// memory folder.
const ROOTS: [&str; 3] = [ipc::ROOT_DIR, "/tmp/iceoryx2", "/dev/shm"];

/// Removes the resources of the dead processes of a run; leaves a live run
/// alone.
pub fn run(args: &CleanupArgs) -> anyhow::Result<ExitCode> {
    let namespace = Namespace::new(&args.namespace)?;
    let config = ipc::config(&namespace, ipc::Role::Orchestrator)?;
    // Incomplete nodes (killed while creating theirs, or not ours to read) go
    // below with the rest of the run's files if nothing holds them.
    let census = ipc::sweep_dead_nodes(&config, ipc::Wakes::detect(&config)?).context("cleanup")?;
    let (alive, removed) = (census.alive, census.removed);
    let unclear = census.failed + census.unclear;
    println!(
        "run {namespace}: removed the resources of {removed} dead process(es); {alive} live process(es) left alone"
    );
    if alive > 0 {
        if unclear > 0 {
            println!(
                "run {namespace}: {unclear} incomplete node(s) left alone while the run is alive; run cleanup again once it has ended"
            );
        }
        return Ok(ExitCode::SUCCESS);
    }
    let prefix = namespace.prefix();
    let files = run_files(&prefix);
    let holders = holders(&prefix);
    if !holders.is_empty() {
        println!(
            "run {namespace}: {} file(s) left alone: held by live process(es) {}",
            files.len(),
            holders
                .iter()
                .map(u32::to_string)
                .collect::<Vec<_>>()
                .join(", ")
        );
        return Ok(ExitCode::SUCCESS);
    }
    let failed = remove_files(&files, |line| println!("{line}"));
    println!(
        "run {namespace}: removed {} leftover file(s){}",
        files.len() - failed,
        if failed > 0 {
            format!("; {failed} could not be removed")
        } else {
            String::new()
        }
    );
    Ok(if failed > 0 {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    })
}

/// Removes `files` and then the node folders that this emptied (only
/// those: another run's node may have just created its folder); `say` gets
/// a line per file. Returns how many could not be removed.
fn remove_files(files: &[PathBuf], mut say: impl FnMut(String)) -> usize {
    let mut failed = 0usize;
    for path in files {
        match std::fs::remove_file(path) {
            Ok(()) => say(format!("removed {}", path.display())),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => {
                failed += 1;
                say(format!("could not remove {}: {e}", path.display()));
            }
        }
    }
    let nodes: Vec<PathBuf> = ROOTS[..2]
        .iter()
        .map(|r| Path::new(r).join("nodes"))
        .collect();
    let emptied: BTreeSet<&Path> = files
        .iter()
        .filter_map(|f| f.parent())
        .filter(|dir| dir.parent().is_some_and(|p| nodes.iter().any(|n| n == p)))
        .collect();
    for dir in emptied {
        if std::fs::read_dir(dir).is_ok_and(|mut d| d.next().is_none()) {
            let _ = std::fs::remove_dir(dir);
        }
    }
    failed
}

/// The end of a run, once every process of it is gone: if iceoryx2 lists no
/// live node of the run, every file left with its prefix goes (those of
/// processes killed while they created a node or a service, which
/// iceoryx2's dead-node cleanup cannot attribute). Returns the files
/// removed.
pub fn sweep_after_run(namespace: &Namespace) -> usize {
    let Ok(config) = ipc::config(namespace, ipc::Role::Orchestrator) else {
        return 0;
    };
    let mut alive = 0usize;
    let listed = Node::<ipc::Transport>::list(&config, |state| {
        if matches!(state, NodeState::Alive(_)) {
            alive += 1;
        }
        CallbackProgression::Continue
    });
    if listed.is_err() || alive > 0 {
        return 0;
    }
    // The node counter goes last, with `ipc::remove_run_leftovers`.
    let files: Vec<PathBuf> = run_files(&namespace.prefix())
        .into_iter()
        .filter(|f| !f.to_string_lossy().ends_with("global_mgmt"))
        .collect();
    let failed = remove_files(&files, |_| {});
    files.len() - failed
}

/// Every file whose name starts with `prefix` in `/dev/shm` and anywhere
/// under iceoryx2's service directories (not following symbolic links),
/// sorted.
fn run_files(prefix: &str) -> Vec<PathBuf> {
    let mut found = BTreeSet::new();
    let mut dirs: Vec<PathBuf> = ROOTS.iter().map(PathBuf::from).collect();
    while let Some(dir) = dirs.pop() {
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for entry in entries.flatten() {
            let Ok(kind) = entry.file_type() else {
                continue;
            };
            if kind.is_dir() {
                // /dev/shm itself holds no folders of ours but the root.
                if dir != Path::new("/dev/shm") {
                    dirs.push(entry.path());
                }
            } else if entry.file_name().to_string_lossy().starts_with(prefix) {
                found.insert(entry.path());
            }
        }
    }
    found.into_iter().collect()
}

/// The processes that hold a file of the run: open (`/proc/<pid>/fd`),
/// mapped (`/proc/<pid>/maps`) or bound as a Unix socket (`/proc/net/unix`).
/// Processes whose `/proc` entries cannot be read are not seen (another
/// user's: their files are not ours to remove either).
fn holders(prefix: &str) -> BTreeSet<u32> {
    let is_ours = |path: &str| {
        Path::new(path)
            .file_name()
            .is_some_and(|name| name.to_string_lossy().starts_with(prefix))
            && ROOTS.iter().any(|root| path.starts_with(root))
    };
    // Socket inodes bound to a path of the run.
    let sockets: BTreeSet<String> = std::fs::read_to_string("/proc/net/unix")
        .unwrap_or_default()
        .lines()
        .skip(1)
        .filter_map(|line| {
            let fields: Vec<&str> = line.split_whitespace().collect();
            match fields.as_slice() {
                [.., inode, path] if is_ours(path) => Some(format!("socket:[{inode}]")),
                _ => None,
            }
        })
        .collect();
    let me = std::process::id();
    let mut out = BTreeSet::new();
    let Ok(procs) = std::fs::read_dir("/proc") else {
        return out;
    };
    for entry in procs.flatten() {
        let Some(pid) = entry
            .file_name()
            .to_str()
            .and_then(|s| s.parse::<u32>().ok())
        else {
            continue;
        };
        if pid == me {
            continue;
        }
        let held_open = std::fs::read_dir(entry.path().join("fd")).is_ok_and(|fds| {
            fds.flatten().any(|fd| {
                std::fs::read_link(fd.path()).is_ok_and(|target| {
                    let target = target.to_string_lossy();
                    is_ours(&target) || sockets.contains(target.as_ref())
                })
            })
        });
        let mapped = || {
            std::fs::read_to_string(entry.path().join("maps")).is_ok_and(|maps| {
                maps.lines()
                    .filter_map(|line| line.split_whitespace().nth(5))
                    .any(is_ours)
            })
        };
        if held_open || mapped() {
            out.insert(pid);
        }
    }
    out
}
