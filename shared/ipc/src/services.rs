//! The services of a run, built in one place (names and sizes), the port
//! types they give, and the wake-up event the processes send each other.

use iceoryx2::prelude::*;

use super::error::service_error;
use super::*;

/// The iceoryx2 service flavour of every port: inter-process, shared
/// memory ([`SemService`](super::wake::path::SemService): iceoryx2's IPC service
/// with the semaphore event, so that on the default wake-up path a process
/// needs one node for its data and its inbox). Only the socket path's
/// inboxes are of `ipc::Service` ([`SocketNode`]).
pub type Transport = super::wake::path::SemService;
/// A client port.
pub type Client<Req, Resp> = iceoryx2::port::client::Client<Transport, Req, (), Resp, ()>;
/// A server port.
pub type Server<Req, Resp> = iceoryx2::port::server::Server<Transport, Req, (), Resp, ()>;
/// A pending response (the client's side of one request).
pub type Pending<Req, Resp> =
    iceoryx2::pending_response::PendingResponse<Transport, Req, (), Resp, ()>;
/// An active request (the server's side of one request).
pub type Active<Req, Resp> = iceoryx2::active_request::ActiveRequest<Transport, Req, (), Resp, ()>;
/// A listener port of the socket path's inboxes.
pub type Listener = iceoryx2::port::listener::Listener<ipc::Service>;
/// A notifier port of the socket path's inboxes.
pub type Notifier = iceoryx2::port::notifier::Notifier<ipc::Service>;
/// A publisher port.
pub type Publisher<T> = iceoryx2::port::publisher::Publisher<Transport, T, ()>;
/// A subscriber port.
pub type Subscriber<T> = iceoryx2::port::subscriber::Subscriber<Transport, T, ()>;
/// A node of the run.
pub type RunNode = Node<Transport>;
/// The node a process of a run on the socket path opens its inboxes
/// through (iceoryx2's own IPC service, whose event is a Unix datagram).
pub type SocketNode = Node<ipc::Service>;
/// A WaitSet of the run.
pub type RunWaitSet = WaitSet<Transport>;

/// A request-response service of the run.
pub type RrService<Req, Resp> =
    iceoryx2::service::port_factory::request_response::PortFactory<Transport, Req, (), Resp, ()>;
/// An inbox service of the socket path.
pub type EventService = iceoryx2::service::port_factory::event::PortFactory<ipc::Service>;
/// A publish-subscribe service of the run.
pub type PubSubService<T> =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<Transport, T, ()>;

/// The process id of the node that sent a request (iceoryx2 node ids carry
/// their creator's pid): what the orchestrator checks a claimed identity
/// against. `None` if iceoryx2 cannot tell.
pub fn sender_pid<
    Req: core::fmt::Debug + IceoryxSend + ?Sized,
    Resp: core::fmt::Debug + IceoryxSend + ?Sized,
>(
    active: &Active<Req, Resp>,
) -> Option<u32> {
    use iceoryx2::service::header::payload_header::PayloadHeader;
    let pid = active.header().node_id().pid::<Transport>().ok()?;
    u32::try_from(pid.value()).ok()
}

/// The control channel's request-response service: batches (slices) of
/// [`RobotRequest`] entries, answered by batches of [`OrchestratorReply`].
pub type ControlService = RrService<[RobotRequest], [OrchestratorReply]>;
/// The robot's port on [`CONTROL`].
pub type ControlClient = Client<[RobotRequest], [OrchestratorReply]>;
/// The orchestrator's port on [`CONTROL`].
pub type ControlServer = Server<[RobotRequest], [OrchestratorReply]>;
/// A control request as the orchestrator holds it until it replies.
pub type ControlRequest = Active<[RobotRequest], [OrchestratorReply]>;
/// A control request as the robot holds it until the reply comes.
pub type ControlPending = Pending<[RobotRequest], [OrchestratorReply]>;
/// UAV `id`'s observe service: batches of [`ObserveRequest`] entries,
/// answered by batches of [`ObserveReply`].
pub type ObserveService = RrService<[ObserveRequest], [ObserveReply]>;
/// The orchestrator's port on a UAV's observe service.
pub type ObserveClient = Client<[ObserveRequest], [ObserveReply]>;
/// A UAV's port on its observe service.
pub type ObserveServer = Server<[ObserveRequest], [ObserveReply]>;
/// An observe request as the orchestrator holds it until the reply comes.
pub type ObservePending = Pending<[ObserveRequest], [ObserveReply]>;
/// An observe request as a UAV holds it until it replies.
pub type ObserveActive = Active<[ObserveRequest], [ObserveReply]>;

/// Whether the service `name` of `pattern` exists under `config`: its
/// static config file is there (one `stat`). iceoryx2's
/// `Service::does_exist` reads the details of every node attached to the
/// service (a TOML file each) on the way: with a swarm of n UAVs attached,
/// each UAV's start-up paid n parses for the roster and n for the
/// orchestrator's inbox, and a swarm's attach grew as n² (40 ms a UAV at
/// 256 against 10 ms at 12). A service being created may already have the
/// file: the caller's open then says what is wrong.
pub fn service_exists<S: iceoryx2::service::Service>(
    config: &Config,
    name: &ServiceName,
    pattern: MessagingPattern,
) -> bool {
    let hash =
        iceoryx2::service::service_hash::ServiceHash::new::<S::ServiceNameHasher>(name, pattern);
    let text = |bytes: &[u8]| String::from_utf8_lossy(bytes).into_owned();
    let file = format!(
        "{}{}{}",
        text(config.global.prefix.as_bytes()),
        hash.as_str(),
        text(
            config
                .global
                .service
                .static_config_storage_suffix
                .as_bytes()
        )
    );
    std::path::Path::new(&text(config.global.service_dir().as_bytes()))
        .join(file)
        .is_file()
}

/// The robot's control channel ([`CONTROL`]).
pub fn control_service(
    node: &RunNode,
    capacity: Capacity,
    open: Open,
) -> Result<ControlService, IpcError> {
    let builder = node
        .service_builder(&service_name(CONTROL)?)
        .request_response::<[RobotRequest], [OrchestratorReply]>();
    match open {
        Open::Create => builder
            .max_servers(1)
            .max_clients(2)
            .max_nodes(capacity.nodes())
            .max_active_requests_per_client(2)
            .create()
            .map_err(|e| service_error(CONTROL, e)),
        Open::Existing => builder.open().map_err(|e| service_error(CONTROL, e)),
    }
}

/// The announcement channel ([`ROSTER`]).
pub fn roster_service(
    node: &RunNode,
    capacity: Capacity,
    open: Open,
) -> Result<RrService<Announce, AnnounceReply>, IpcError> {
    let builder = node
        .service_builder(&service_name(ROSTER)?)
        .request_response::<Announce, AnnounceReply>();
    match open {
        Open::Create => builder
            .max_servers(1)
            .max_clients(capacity.max_uavs + 8)
            .max_nodes(capacity.nodes())
            .max_active_requests_per_client(2)
            .create()
            .map_err(|e| service_error(ROSTER, e)),
        Open::Existing => builder.open().map_err(|e| service_error(ROSTER, e)),
    }
}

/// The roster stream to the robot ([`ROSTER_UPDATES`]).
pub fn roster_updates_service(
    node: &RunNode,
    capacity: Capacity,
    open: Open,
) -> Result<PubSubService<RosterEntry>, IpcError> {
    let builder = node
        .service_builder(&service_name(ROSTER_UPDATES)?)
        .publish_subscribe::<RosterEntry>();
    match open {
        Open::Create => builder
            .max_publishers(1)
            .max_subscribers(2)
            .max_nodes(capacity.nodes())
            .subscriber_max_buffer_size(capacity.roster_buffer())
            .history_size(0)
            .enable_safe_overflow(false)
            .create()
            .map_err(|e| service_error(ROSTER_UPDATES, e)),
        Open::Existing => builder.open().map_err(|e| service_error(ROSTER_UPDATES, e)),
    }
}

/// The belief stream for the live view ([`ROBOT_BELIEF`]): only the latest
/// snapshot matters, so the buffer is one sample that overflows safely.
pub fn robot_belief_service(
    node: &RunNode,
    capacity: Capacity,
    open: Open,
) -> Result<PubSubService<BeliefSnapshot>, IpcError> {
    let builder = node
        .service_builder(&service_name(ROBOT_BELIEF)?)
        .publish_subscribe::<BeliefSnapshot>();
    match open {
        Open::Create => builder
            .max_publishers(1)
            .max_subscribers(2)
            .max_nodes(capacity.nodes())
            .subscriber_max_buffer_size(1)
            .history_size(0)
            .enable_safe_overflow(true)
            .create()
            .map_err(|e| service_error(ROBOT_BELIEF, e)),
        Open::Existing => builder.open().map_err(|e| service_error(ROBOT_BELIEF, e)),
    }
}

/// The orchestrator's inbox ([`ORCHESTRATOR_INBOX`]) on the socket path,
/// as the lost-wake-up stress test opens it (a run's processes open their
/// inboxes through [`super::Wakes`]).
pub fn orchestrator_inbox_service(
    node: &SocketNode,
    capacity: Capacity,
    open: Open,
) -> Result<EventService, IpcError> {
    super::wake::path::event_service(
        node,
        ORCHESTRATOR_INBOX,
        capacity.nodes(),
        capacity.nodes(),
        open,
    )
}

/// UAV `id`'s observe service ([`uav_observe`]); the UAV creates it.
pub fn uav_observe_service(
    node: &RunNode,
    id: u32,
    open: Open,
) -> Result<ObserveService, IpcError> {
    let name = uav_observe(id);
    let builder = node
        .service_builder(&service_name(&name)?)
        .request_response::<[ObserveRequest], [ObserveReply]>();
    match open {
        Open::Create => builder
            .max_servers(1)
            .max_clients(2)
            .max_nodes(4)
            .max_active_requests_per_client(2)
            .create()
            .map_err(|e| service_error(&name, e)),
        Open::Existing => builder.open().map_err(|e| service_error(&name, e)),
    }
}

/// Sends `event` to every listener of `notifier`'s service; returns how many
/// it reached.
pub fn wake(notifier: &Notifier, event: Wake) -> Result<usize, IpcError> {
    notifier
        .notify_with_custom_event_id(event.id())
        .map_err(|e| IpcError::from_iox("sending a wake-up event", e))
}
