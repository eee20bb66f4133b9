//! The wire between the processes: every iceoryx2 service name, payload type
//! and event id of a run, and the one way to build a run's iceoryx2 config.
//!
//! Nothing else in the workspace names a service or defines a message.
//! Payloads are fixed-layout `#[repr(C)]` structs of integers, floats and
//! arrays, loaned from shared memory and written in place (no serialisation
//! on the hot path); their capacities are the caps of [`shared::limits`].
//!
//! Services of a run (all under the run's iceoryx2 prefix, see [`Namespace`]):
//!
//! | service | pattern | from → to | payloads |
//! | --- | --- | --- | --- |
//! | [`CONTROL`] | request-response | robot → orchestrator | `[`[`RobotRequest`]`]` / `[`[`OrchestratorReply`]`]` (batches, [`batch`]) |
//! | [`ROSTER`] | request-response | UAV → orchestrator | [`Announce`] / [`AnnounceReply`] |
//! | [`ROSTER_UPDATES`] | publish-subscribe | orchestrator → robot | [`RosterEntry`] |
//! | [`uav_observe`]`(id)` | request-response | orchestrator → one UAV | `[`[`ObserveRequest`]`]` / `[`[`ObserveReply`]`]` (batches) |
//! | [`ORCHESTRATOR_INBOX`] | event | robot, UAVs → orchestrator | [`Wake`] ids |
//! | [`ROBOT_INBOX`] | event | orchestrator → robot | [`Wake`] ids |
//! | [`uav_inbox`]`(id)` | event | orchestrator → one UAV | [`Wake`] ids |
//!
//! The orchestrator creates every shared service; each UAV creates its own
//! two services (its observe service and its inbox) before it announces
//! itself, so that per-step work grows with the UAVs asked, not with the UAVs
//! attached.
//!
//! Here: the names, a run's [`Namespace`] and iceoryx2 config, the [`Wake`]
//! ids and service sizes. The payloads and their codes are in `wire`, the
//! service builders and port types in `services` (both re-exported here);
//! [`inbox`] drains and bounds waits, [`wait`] spins or blocks, [`os`] holds
//! the OS handles (pidfds, signals, child processes).

pub mod abi;
pub mod batch;
mod error;
mod iox_log;
pub mod os;
mod services;
pub mod wake;
mod wire;

pub use error::{IpcError, IpcErrorKind};
pub use services::*;
pub use wake::path::{Bell, Inbox, InboxService, NodeCensus, WakePath, Wakes, sweep_dead_nodes};
pub use wire::*;

use iceoryx2::prelude::*;

use shared::limits::MAX_UAVS;

/// Where iceoryx2 keeps a run's service, node and event-socket files (its
/// `root_path`): on the shared-memory tmpfs, beside its shared memory.
/// iceoryx2's default, `/tmp/iceoryx2`, is on the root file system, where
/// creating files in folders of many recently deleted ones costs each UAV
/// process a third of its start-up in ext4's inode allocation (measured:
/// `recently_deleted`, `find_get_block_common`), plus a dozen `fsync`s.
pub const ROOT_DIR: &str = "/dev/shm/ap-iceoryx2";

/// The robot's requests to the orchestrator.
pub const CONTROL: &str = "ap/control";
/// UAV announcements (join and leave).
pub const ROSTER: &str = "ap/roster";
/// The roster as the robot sees it: one [`RosterEntry`] per join or leave.
pub const ROSTER_UPDATES: &str = "ap/roster-updates";
/// The orchestrator's wake-up events.
pub const ORCHESTRATOR_INBOX: &str = "ap/inbox/orchestrator";
/// The robot's wake-up events.
pub const ROBOT_INBOX: &str = "ap/inbox/robot";
/// The robot's belief after each step, for the live view (`run --watch`);
/// the orchestrator creates it only when watching.
pub const ROBOT_BELIEF: &str = "ap/robot-belief";

/// The observe service of UAV `id`.
pub fn uav_observe(id: u32) -> String {
    format!("ap/uav/{id}/observe")
}

/// The inbox (wake-up events) of UAV `id`.
pub fn uav_inbox(id: u32) -> String {
    format!("ap/inbox/uav/{id}")
}

/// Builds an iceoryx2 service name; the names above are always valid.
pub fn service_name(name: &str) -> Result<ServiceName, IpcError> {
    ServiceName::new(name).map_err(|e| IpcError::new(format!("service name {name:?}: {e:?}")))
}

/// A run's name: its iceoryx2 namespace. Processes with the same namespace
/// talk to each other; processes of different namespaces never see each
/// other.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct Namespace(String);

/// The namespace a binary uses when none is given.
pub const DEFAULT_NAMESPACE: &str = "default";

/// Longest namespace, in characters (iceoryx2 puts the prefix into Unix
/// socket paths, which are short).
pub const MAX_NAMESPACE_LEN: usize = 24;

impl Namespace {
    /// Checks a namespace: 1 to [`MAX_NAMESPACE_LEN`] ASCII letters, digits or
    /// `-`.
    pub fn new(name: &str) -> Result<Namespace, IpcError> {
        let ok = !name.is_empty()
            && name.len() <= MAX_NAMESPACE_LEN
            && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '-');
        if ok {
            Ok(Namespace(name.to_string()))
        } else {
            Err(IpcError::new(format!(
                "namespace {:?} is not valid: use 1 to {MAX_NAMESPACE_LEN} ASCII letters, digits or '-'",
                shared::limits::echo(name)
            )))
        }
    }

    /// The name.
    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// The iceoryx2 file prefix of the run: every shared-memory file and
    /// service file of the run starts with it.
    pub fn prefix(&self) -> String {
        format!("iox2_ap-{}_", self.0)
    }
}

impl std::fmt::Display for Namespace {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

/// Who is building a config: only the orchestrator scans for and removes the
/// resources of dead processes (the default scans in every process make a
/// swarm's start-up quadratic).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    /// Creates the shared services and cleans up after dead nodes.
    Orchestrator,
    /// The robot or a UAV: never scans.
    Peer,
}

/// The iceoryx2 config of a run: the default config (never the user's config
/// files, so every process agrees) with the run's prefix, and dead-node scans
/// only in the orchestrator.
pub fn config(namespace: &Namespace, role: Role) -> Result<Config, IpcError> {
    let mut config = Config::default();
    let root = Path::new(format!("{ROOT_DIR}/").as_bytes())
        .map_err(|e| IpcError::from_iox("building the iceoryx2 root path", e))?;
    config.global.set_root_path(&root);
    config.global.prefix = FileName::new(namespace.prefix().as_bytes())
        .map_err(|e| IpcError::from_iox("building the iceoryx2 prefix", e))?;
    let scans = role == Role::Orchestrator;
    config.global.node.cleanup_dead_nodes_on_creation = scans;
    config.global.node.cleanup_dead_nodes_on_destruction = scans;
    config.global.service.cleanup_dead_nodes_on_open = scans;
    Ok(config)
}

/// A node of the run, with iceoryx2's own signal handling disabled (the
/// binaries handle SIGINT and SIGTERM themselves, with `ctrlc`).
pub fn node(config: &Config, name: &str) -> Result<RunNode, IpcError> {
    node_of(config, name)
}

/// A node for the socket path's inboxes (`name`), as [`node`].
pub fn socket_node(config: &Config, name: &str) -> Result<SocketNode, IpcError> {
    node_of(config, name)
}

fn node_of<S: iceoryx2::service::Service>(
    config: &Config,
    name: &str,
) -> Result<Node<S>, IpcError> {
    let node_name =
        NodeName::new(name).map_err(|e| IpcError::from_iox("building the node name", e))?;
    NodeBuilder::new()
        .name(&node_name)
        .config(config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<S>()
        .map_err(|e| IpcError::from_iox("creating the iceoryx2 node", e))
}

/// A WaitSet with iceoryx2's signal handling disabled.
pub fn waitset() -> Result<RunWaitSet, IpcError> {
    WaitSetBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Transport>()
        .map_err(|e| IpcError::from_iox("creating the WaitSet", e))
}

/// Wake-up event ids.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(usize)]
pub enum Wake {
    /// The robot sent a request on [`CONTROL`].
    RobotRequest = 1,
    /// A UAV sent a request on [`ROSTER`].
    Announce = 2,
    /// A UAV replied on its observe service.
    Reading = 3,
    /// The orchestrator replied to the robot, or published roster entries.
    Reply = 4,
    /// The orchestrator sent a UAV an observe request.
    Observe = 5,
    /// The run is over: leave.
    Shutdown = 6,
    /// The semaphore path's watcher thread saw a descriptor fire (Ctrl-C, a
    /// death): look at them.
    Watched = 7,
    /// The semaphore path's watcher thread: a [`wake::inbox::RECHECK`] passed, or
    /// the deadline the waiting thread asked for.
    Tick = 8,
}

impl Wake {
    /// The iceoryx2 event id.
    pub fn id(self) -> EventId {
        EventId::new(self as usize)
    }

    /// The largest event id in use.
    pub const MAX_ID: usize = 8;
}

/// Whether to create a service (the orchestrator, a UAV for its own) or open
/// it (everyone else).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Open {
    /// Create it, sized for the swarm; fails if it exists.
    Create,
    /// Open an existing one; fails if it does not exist.
    Existing,
}

/// Removes the run's last file in `/dev/shm` that iceoryx2 keeps on purpose
/// (its per-prefix node counter). Call only when no process of the run is
/// alive.
pub fn remove_run_leftovers(namespace: &Namespace) {
    let prefix = namespace.prefix();
    if let Ok(dir) = std::fs::read_dir("/dev/shm") {
        for entry in dir.flatten() {
            let name = entry.file_name();
            let name = name.to_string_lossy();
            if name.starts_with(&prefix) && name.ends_with("global_mgmt") {
                let _ = std::fs::remove_file(entry.path());
            }
        }
    }
}

/// Service sizes for a swarm of at most `max_uavs` UAVs (the orchestrator
/// creates the services with them; peers open without asking for more).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Capacity {
    /// Largest swarm.
    pub max_uavs: usize,
}

impl Capacity {
    /// Room for `max_uavs` UAVs (at most [`MAX_UAVS`]).
    pub fn new(max_uavs: usize) -> Result<Capacity, IpcError> {
        if (1..=MAX_UAVS).contains(&max_uavs) {
            Ok(Capacity { max_uavs })
        } else {
            Err(IpcError::new(format!(
                "max UAVs {max_uavs} is out of range 1..={MAX_UAVS}"
            )))
        }
    }

    /// Nodes that may open a shared service: every UAV, the robot, the
    /// orchestrator, and slack for tools and tests.
    pub fn nodes(self) -> usize {
        self.max_uavs + 8
    }

    /// Roster entries the robot may have to buffer between two steps: every
    /// UAV joining and leaving.
    pub fn roster_buffer(self) -> usize {
        2 * self.max_uavs + 8
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn namespaces_are_checked() {
        assert!(Namespace::new("run-42").is_ok());
        for bad in ["", "a b", "ä", "x/y", "0123456789012345678901234"] {
            assert!(Namespace::new(bad).is_err(), "{bad:?}");
        }
        assert_eq!(
            Namespace::new("t1").map(|n| n.prefix()),
            Ok("iox2_ap-t1_".to_string())
        );
    }

    #[test]
    fn service_names_are_valid() {
        for name in [
            CONTROL.to_string(),
            ROSTER.to_string(),
            ROSTER_UPDATES.to_string(),
            ORCHESTRATOR_INBOX.to_string(),
            ROBOT_INBOX.to_string(),
            uav_observe(1023),
            uav_inbox(7),
        ] {
            assert!(service_name(&name).is_ok(), "{name}");
        }
    }
}
