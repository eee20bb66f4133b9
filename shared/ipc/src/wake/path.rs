//! The wake-up path of a run ([`WakePath`], `--wake`): how a process that
//! sent a message wakes the one that must read it.
//!
//! - [`WakePath::SocketEvent`]: iceoryx2's own IPC event. Every notification
//!   is a Unix datagram, and a process waits in a WaitSet (epoll) on its
//!   inbox's socket beside its other descriptors (Ctrl-C, pidfds).
//! - [`WakePath::Semaphore`] (the default): iceoryx2-cal's futex-backed
//!   `SemaphoreShmCountingBitSet`, a process-shared semaphore in the inbox's
//!   shared memory, through a service type of our own ([`SemService`]: the
//!   IPC service with only its event concept changed). No socket, no epoll:
//!   a notification is one `sem_post` (one futex wake), a wait one
//!   `sem_wait`. It cannot join a WaitSet, so a process blocks on its one
//!   inbox, and a watcher thread ([`super::watcher`]) turns everything else
//!   (Ctrl-C, deaths, timers) into notifications of that same inbox.
//!
//! Every service of a run is of [`SemService`] (`ipc::Transport`), so that on
//! the default path a process has one node; on the socket path its inboxes
//! are of iceoryx2's `ipc::Service`, opened through a second node. The
//! inboxes of the two paths carry different names ([`inbox_name`]), so a run
//! is of one path or the other: the orchestrator chooses, the robot and the
//! UAVs find out ([`Wakes::detect`]).

use std::fmt;
use std::str::FromStr;

use iceoryx2::prelude::*;

use crate::error::service_error;
use crate::{Capacity, InboxKind, IpcError, Open, Wake};

/// How the processes of a run wake each other (`--wake`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum WakePath {
    /// iceoryx2's IPC event: a Unix datagram per notification, a WaitSet.
    SocketEvent,
    /// A futex-backed semaphore in shared memory; one blocking listener and
    /// a watcher thread.
    #[default]
    Semaphore,
}

impl WakePath {
    /// Both paths, in the order the bench measures them.
    pub const ALL: [WakePath; 2] = [WakePath::SocketEvent, WakePath::Semaphore];
}

impl fmt::Display for WakePath {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            WakePath::SocketEvent => "socket-event",
            WakePath::Semaphore => "semaphore",
        })
    }
}

impl FromStr for WakePath {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "socket-event" => Ok(WakePath::SocketEvent),
            "semaphore" => Ok(WakePath::Semaphore),
            _ => Err(format!(
                "unknown wake-up path '{}': use semaphore (a futex in shared memory, the default) or socket-event (iceoryx2's Unix-datagram event and a WaitSet)",
                shared::limits::echo(s)
            )),
        }
    }
}

/// The IPC service of iceoryx2 0.10 (`ipc_threadsafe::Service`: its ports
/// may move to the watcher thread) with the semaphore event instead of the
/// Unix-datagram one. Every other concept is the same type, so the files of
/// its nodes and services are laid out as the IPC service's, under the
/// run's prefix.
#[derive(Debug, Clone)]
pub struct SemService {}

mod sem_service {
    use core::fmt::Debug;

    use iceoryx2_bb_elementary_traits::testing::abandonable::Abandonable;
    use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
    use iceoryx2_cal::shm_allocator::bump_allocator::BumpAllocator;
    use iceoryx2_cal::shm_allocator::pool_allocator::PoolAllocator;
    use iceoryx2_cal::*;

    use super::SemService;

    impl iceoryx2::service::Service for SemService {
        type StaticStorage = static_storage::recommended::Ipc;
        type ConfigSerializer = serialize::recommended::Recommended;
        type PersistentDynamicStorage<T: Debug + Send + Sync + ZeroCopySend + 'static> =
            dynamic_storage::recommended::PersistentIpc<T>;
        type Bag = bag::recommended::Recommended;
        type DynamicStorage<T: Debug + Send + Sync + ZeroCopySend + 'static> =
            dynamic_storage::recommended::Ipc<T>;
        type ServiceNameHasher = hash::recommended::Recommended;
        type SharedMemory = shared_memory::recommended::Ipc<PoolAllocator>;
        type ResizableSharedMemory = resizable_shared_memory::recommended::Ipc<PoolAllocator>;
        type Connection = zero_copy_connection::recommended::Ipc;
        // The one difference from `ipc_threadsafe::Service`.
        type Event = event::SemaphoreShmCountingBitSet;
        type Monitoring = monitoring::recommended::Ipc;
        type Reactor = reactor::recommended::Ipc;
        type ArcThreadSafetyPolicy<T: Send + Debug + Abandonable> =
            arc_sync_policy::mutex_protected::MutexProtected<T>;
        type BlackboardMgmt<KeyType: Send + Sync + Debug + ZeroCopySend + 'static> =
            dynamic_storage::recommended::Ipc<KeyType>;
        type BlackboardPayload = shared_memory::recommended::Ipc<BumpAllocator>;
        type UniqueId = iceoryx2::unique_id_generator::unique_system_id::UniqueSystemId;
    }

    impl iceoryx2::service::internal::ServiceInternal<SemService> for SemService {}
}

/// The name of an inbox service on `path`: the semaphore inboxes live
/// beside the socket ones under names of their own, so that neither path
/// opens the other's.
pub fn inbox_name(path: WakePath, socket_name: &str) -> String {
    match path {
        WakePath::SocketEvent => socket_name.to_string(),
        WakePath::Semaphore => socket_name.replacen("ap/inbox/", "ap/inbox-sem/", 1),
    }
}

/// One process's handle on the run's wake-up path: the path, and the node
/// its standard-event inboxes are opened through: the socket path's inboxes,
/// and on the semaphore path the orchestrator's inboxes for processes that
/// have only iceoryx2's standard service types ([`Wakes::serving_standard`]).
/// On the semaphore path the process's own node opens the semaphore inboxes:
/// the run's services are all of [`SemService`].
pub struct Wakes {
    path: WakePath,
    socket_node: Option<crate::SocketNode>,
}

impl Wakes {
    /// The wake-up path `path` for a process with `config`; the socket path
    /// creates a second node (`name`-wake) beside the process's own.
    pub fn new(path: WakePath, config: &Config, name: &str) -> Result<Wakes, IpcError> {
        match path {
            WakePath::SocketEvent => Wakes::serving_standard(path, config, name),
            WakePath::Semaphore => Ok(Wakes {
                path,
                socket_node: None,
            }),
        }
    }

    /// [`Wakes::new`] for the orchestrator: on either path it also has the
    /// node (`name`-wake) of the standard-event inboxes, so that a UAV of
    /// iceoryx2's standard types ([`InboxKind::Standard`]) can ring it
    /// ([`Wakes::standard_orchestrator_inbox`]) and be rung.
    pub fn serving_standard(
        path: WakePath,
        config: &Config,
        name: &str,
    ) -> Result<Wakes, IpcError> {
        let socket_node = Some(crate::socket_node(config, &format!("{name}-wake"))?);
        Ok(Wakes { path, socket_node })
    }

    /// The path of the run whose services `config` names: the path whose
    /// orchestrator inbox exists (the socket path if neither does; opening
    /// then fails with the run's usual "no orchestrator" error).
    pub fn detect(config: &Config) -> Result<WakePath, IpcError> {
        let name =
            crate::service_name(&inbox_name(WakePath::Semaphore, crate::ORCHESTRATOR_INBOX))?;
        let semaphore = crate::service_exists::<SemService>(config, &name, MessagingPattern::Event);
        Ok(if semaphore {
            WakePath::Semaphore
        } else {
            WakePath::SocketEvent
        })
    }

    /// The path.
    pub fn path(&self) -> WakePath {
        self.path
    }

    /// The orchestrator's inbox ([`crate::ORCHESTRATOR_INBOX`]).
    pub fn orchestrator_inbox(
        &self,
        node: &crate::RunNode,
        capacity: Capacity,
        open: Open,
    ) -> Result<InboxService, IpcError> {
        let n = capacity.nodes();
        self.inbox(
            node,
            crate::ORCHESTRATOR_INBOX,
            n,
            n,
            open,
            InboxKind::RunPath,
        )
    }

    /// On the semaphore path, the orchestrator's second inbox, of iceoryx2's
    /// standard event ([`crate::ORCHESTRATOR_INBOX`], the socket path's
    /// name): the one a UAV of [`InboxKind::Standard`] rings. `None` on the
    /// socket path, whose inbox is that one already, and for a process
    /// without the standard node ([`Wakes::serving_standard`]).
    pub fn standard_orchestrator_inbox(
        &self,
        capacity: Capacity,
        open: Open,
    ) -> Result<Option<crate::EventService>, IpcError> {
        match (self.path, &self.socket_node) {
            (WakePath::Semaphore, Some(socket)) => {
                let n = capacity.nodes();
                event_service(socket, crate::ORCHESTRATOR_INBOX, n, n, open).map(Some)
            }
            _ => Ok(None),
        }
    }

    /// The robot's inbox ([`crate::ROBOT_INBOX`]).
    pub fn robot_inbox(
        &self,
        node: &crate::RunNode,
        capacity: Capacity,
        open: Open,
    ) -> Result<InboxService, IpcError> {
        self.inbox(
            node,
            crate::ROBOT_INBOX,
            4,
            capacity.nodes(),
            open,
            InboxKind::RunPath,
        )
    }

    /// UAV `id`'s inbox ([`crate::uav_inbox`]) of `kind`; the UAV creates
    /// it.
    pub fn uav_inbox(
        &self,
        node: &crate::RunNode,
        id: u32,
        kind: InboxKind,
        open: Open,
    ) -> Result<InboxService, IpcError> {
        self.inbox(node, &crate::uav_inbox(id), 4, 4, open, kind)
    }

    fn inbox(
        &self,
        node: &crate::RunNode,
        socket_name: &str,
        notifiers: usize,
        nodes: usize,
        open: Open,
        kind: InboxKind,
    ) -> Result<InboxService, IpcError> {
        let standard = self.path == WakePath::SocketEvent || kind == InboxKind::Standard;
        match (&self.socket_node, standard) {
            (Some(socket), true) => {
                event_service(socket, socket_name, notifiers, nodes, open).map(InboxService::Socket)
            }
            (None, true) => Err(IpcError::new(format!(
                "{socket_name}: a standard-event inbox needs the standard node (a bug)"
            ))),
            (_, false) => {
                let name = inbox_name(WakePath::Semaphore, socket_name);
                // One more notifier: the process's own watcher thread.
                event_service(node, &name, notifiers + 1, nodes, open).map(InboxService::Semaphore)
            }
        }
    }
}

/// What a pass over a run's nodes found ([`sweep_dead_nodes`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct NodeCensus {
    /// Live nodes.
    pub alive: usize,
    /// Dead nodes whose resources were removed.
    pub removed: usize,
    /// Dead nodes whose resources could not all be removed.
    pub failed: usize,
    /// Nodes iceoryx2 reports as neither alive nor dead (killed while being
    /// created, or not ours to read).
    pub unclear: usize,
}

/// Lists the nodes of the run of `config` and removes the resources of the
/// dead ones, through the service type of `path`'s inboxes: every other
/// service is laid out alike in both types (they differ in the event only),
/// so the inboxes' type cleans every node of such a run, where the other
/// would look for a socket that is not there, or a semaphore.
pub fn sweep_dead_nodes(config: &Config, path: WakePath) -> Result<NodeCensus, IpcError> {
    match path {
        WakePath::SocketEvent => census::<iceoryx2::service::ipc::Service>(config),
        WakePath::Semaphore => census::<SemService>(config),
    }
}

fn census<S: iceoryx2::service::Service>(config: &Config) -> Result<NodeCensus, IpcError> {
    let mut found = NodeCensus::default();
    Node::<S>::list(config, |state| {
        match state {
            NodeState::Alive(_) => found.alive += 1,
            NodeState::Dead(view) => match view.try_remove_stale_resources() {
                Ok(()) => found.removed += 1,
                Err(_) => found.failed += 1,
            },
            NodeState::Inaccessible(_) | NodeState::Undefined(_) => found.unclear += 1,
        }
        CallbackProgression::Continue
    })
    .map_err(|e| IpcError::from_iox("listing the run's processes", e))?;
    Ok(found)
}

/// An inbox on `node` (either service type), for at most two listeners,
/// `notifiers` notifiers and `nodes` nodes.
pub(crate) fn event_service<S: iceoryx2::service::Service>(
    node: &Node<S>,
    name: &str,
    notifiers: usize,
    nodes: usize,
    open: Open,
) -> Result<iceoryx2::service::port_factory::event::PortFactory<S>, IpcError> {
    let builder = node.service_builder(&crate::service_name(name)?).event();
    match open {
        Open::Create => builder
            .max_listeners(2)
            .max_notifiers(notifiers)
            .max_nodes(nodes)
            .event_id_max_value(Wake::MAX_ID)
            .create()
            .map_err(|e| service_error(name, e)),
        Open::Existing => builder.open().map_err(|e| service_error(name, e)),
    }
}

/// An inbox service of either path.
pub enum InboxService {
    /// iceoryx2's IPC event.
    Socket(crate::EventService),
    /// The semaphore event.
    Semaphore(iceoryx2::service::port_factory::event::PortFactory<SemService>),
}

impl InboxService {
    /// The inbox's listener (its owner's).
    pub fn listener(&self) -> Result<Inbox, IpcError> {
        let err = |e| IpcError::from_iox("creating an inbox listener", e);
        Ok(match self {
            InboxService::Socket(s) => Inbox::Socket(s.listener_builder().create().map_err(err)?),
            InboxService::Semaphore(s) => {
                Inbox::Semaphore(s.listener_builder().create().map_err(err)?)
            }
        })
    }

    /// A notifier of the inbox (a sender's).
    pub fn bell(&self) -> Result<Bell, IpcError> {
        let err = |e| IpcError::from_iox("creating an inbox notifier", e);
        Ok(match self {
            InboxService::Socket(s) => Bell::Socket(s.notifier_builder().create().map_err(err)?),
            InboxService::Semaphore(s) => {
                Bell::Semaphore(s.notifier_builder().create().map_err(err)?)
            }
        })
    }
}

/// An inbox's listener, of either path.
pub enum Inbox {
    /// iceoryx2's IPC event (waited on in a WaitSet).
    Socket(crate::Listener),
    /// The semaphore event (waited on by itself).
    Semaphore(iceoryx2::port::listener::Listener<SemService>),
}

impl Inbox {
    /// One non-blocking pass: calls `on_event` for every event id pending,
    /// returns how many.
    pub fn try_wait(&self, mut on_event: impl FnMut(EventId)) -> Result<u64, IpcError> {
        let found = match self {
            Inbox::Socket(l) => l.try_wait(|a| on_event(a.id)),
            Inbox::Semaphore(l) => l.try_wait(|a| on_event(a.id)),
        };
        found.map_err(|e| IpcError::from_iox("draining the inbox", e))
    }
}

/// A notifier of an inbox, of either path: what a sender rings.
pub enum Bell {
    /// iceoryx2's IPC event.
    Socket(crate::Notifier),
    /// The semaphore event.
    Semaphore(iceoryx2::port::notifier::Notifier<SemService>),
}

impl Bell {
    /// Sends `event` to every listener of the inbox; returns how many it
    /// reached.
    pub fn ring(&self, event: Wake) -> Result<usize, IpcError> {
        let sent = match self {
            Bell::Socket(n) => n.notify_with_custom_event_id(event.id()),
            Bell::Semaphore(n) => n.notify_with_custom_event_id(event.id()),
        };
        sent.map_err(|e| IpcError::from_iox("sending a wake-up event", e))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wake_paths_parse_and_print() {
        for path in WakePath::ALL {
            assert_eq!(path.to_string().parse(), Ok(path));
        }
        assert_eq!(WakePath::default(), WakePath::Semaphore);
        let e = "futex".parse::<WakePath>().unwrap_err();
        assert!(e.contains("semaphore") && e.contains("socket-event"), "{e}");
    }

    #[test]
    fn each_path_has_its_own_inbox_names() {
        use crate::{ORCHESTRATOR_INBOX, ROBOT_INBOX, uav_inbox};
        for name in [
            ORCHESTRATOR_INBOX.to_string(),
            ROBOT_INBOX.to_string(),
            uav_inbox(7),
        ] {
            let sem = inbox_name(WakePath::Semaphore, &name);
            assert_eq!(inbox_name(WakePath::SocketEvent, &name), name);
            assert_ne!(sem, name);
            assert!(crate::service_name(&sem).is_ok(), "{sem}");
        }
    }
}
