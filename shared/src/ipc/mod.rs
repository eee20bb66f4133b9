//! The wire between the processes: every iceoryx2 service name, payload type
//! and event id of a run, and the one way to build a run's iceoryx2 config.
//!
//! Nothing else in the workspace names a service or defines a message.
//! Payloads are fixed-layout `#[repr(C)]` structs of integers, floats and
//! arrays, loaned from shared memory and written in place (no serialisation
//! on the hot path); their capacities are the caps of [`crate::limits`].
//!
//! Services of a run (all under the run's iceoryx2 prefix, see [`Namespace`]):
//!
//! | service | pattern | from → to | payloads |
//! | --- | --- | --- | --- |
//! | [`CONTROL`] | request-response | robot → orchestrator | [`RobotRequest`] / [`OrchestratorReply`] |
//! | [`ROSTER`] | request-response | UAV → orchestrator | [`Announce`] / [`AnnounceReply`] |
//! | [`ROSTER_UPDATES`] | publish-subscribe | orchestrator → robot | [`RosterEntry`] |
//! | [`uav_observe`]`(id)` | request-response | orchestrator → one UAV | [`ObserveRequest`] / [`ObserveReply`] |
//! | [`ORCHESTRATOR_INBOX`] | event | robot, UAVs → orchestrator | [`Wake`] ids |
//! | [`ROBOT_INBOX`] | event | orchestrator → robot | [`Wake`] ids |
//! | [`uav_inbox`]`(id)` | event | orchestrator → one UAV | [`Wake`] ids |
//!
//! The orchestrator creates every shared service; each UAV creates its own
//! two services (its observe service and its inbox) before it announces
//! itself, so that per-step work grows with the UAVs asked, not with the UAVs
//! attached.

pub mod inbox;
pub mod os;
pub mod wait;

use iceoryx2::prelude::*;

use crate::limits::{MAX_CELLS, MAX_RING_LEN, MAX_RING_NAME, MAX_UAVS, MAX_UAVS_PER_REQUEST};
use crate::scenario::UavSensor;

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

/// An IPC failure, with what was being done.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{message}")]
pub struct IpcError {
    /// What went wrong.
    pub message: String,
    /// What kind of failure.
    pub kind: IpcErrorKind,
}

/// The failures a caller acts on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum IpcErrorKind {
    /// A service to open does not exist (no run of that namespace, or not
    /// yet set up).
    NotFound,
    /// A service to create exists already (the namespace or UAV id is in
    /// use).
    AlreadyExists,
    /// Anything else.
    Other,
}

impl IpcError {
    /// An error with this message.
    pub fn new(message: impl Into<String>) -> Self {
        IpcError {
            message: message.into(),
            kind: IpcErrorKind::Other,
        }
    }

    /// Wraps an iceoryx2 error (they print best with `{:?}`) with context.
    pub fn from_iox(context: &str, err: impl core::fmt::Debug) -> Self {
        IpcError::new(format!("{context}: {err:?}"))
    }

    fn with_kind(mut self, kind: IpcErrorKind) -> Self {
        self.kind = kind;
        self
    }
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
                crate::limits::echo(name)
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
pub fn node(config: &Config, name: &str) -> Result<Node<ipc::Service>, IpcError> {
    let node_name =
        NodeName::new(name).map_err(|e| IpcError::from_iox("building the node name", e))?;
    NodeBuilder::new()
        .name(&node_name)
        .config(config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(|e| IpcError::from_iox("creating the iceoryx2 node", e))
}

/// A WaitSet with iceoryx2's signal handling disabled.
pub fn waitset() -> Result<WaitSet<ipc::Service>, IpcError> {
    WaitSetBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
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
}

impl Wake {
    /// The iceoryx2 event id.
    pub fn id(self) -> EventId {
        EventId::new(self as usize)
    }

    /// The largest event id in use.
    pub const MAX_ID: usize = 6;
}

/// A wire enum that arrived with a value this build does not know.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error("unknown {what} code {code} on the wire")]
pub struct UnknownCode {
    /// Which enum.
    pub what: &'static str,
    /// The value.
    pub code: u32,
}

macro_rules! wire_enum {
    ($(#[$meta:meta])* $name:ident, $what:literal { $($(#[$vmeta:meta])* $variant:ident = $code:literal,)+ }) => {
        $(#[$meta])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
        #[repr(u32)]
        pub enum $name {
            $($(#[$vmeta])* $variant = $code,)+
        }

        impl $name {
            /// The value sent on the wire.
            pub fn code(self) -> u32 {
                self as u32
            }

            /// The variant of a wire value.
            pub fn from_code(code: u32) -> Result<Self, UnknownCode> {
                match code {
                    $($code => Ok($name::$variant),)+
                    _ => Err(UnknownCode { what: $what, code }),
                }
            }
        }
    };
}

wire_enum! {
    /// What a [`RobotRequest`] asks for.
    RequestKind, "robot request kind" {
        /// First contact after planning: carries the model fingerprint.
        Hello = 1,
        /// Act: `action` for step `step` of episode `episode`.
        Act = 2,
        /// Ask the UAVs `uav_ids[..n_uavs]` for readings of this step.
        Perceive = 3,
        /// The robot leaves (Ctrl-C, error).
        Bye = 4,
    }
}

wire_enum! {
    /// What an [`OrchestratorReply`] says.
    ReplyKind, "reply kind" {
        /// Welcome after `Hello`: run parameters.
        Welcome = 1,
        /// The outcome of an `Act`.
        Moved = 2,
        /// The outcome of a `Perceive` (granted, or refused with a reason).
        Readings = 3,
        /// The request was refused before anything happened (see `refusal`).
        Refused = 4,
        /// The run is over: the robot exits.
        Shutdown = 5,
    }
}

wire_enum! {
    /// Why the orchestrator refused a request. A refused perception request
    /// costs nothing and forwards nothing.
    Refusal, "refusal reason" {
        /// Not refused.
        None = 0,
        /// The chosen UAVs' total cost exceeds what is left of the step's
        /// budget.
        OverBudget = 1,
        /// A UAV id that is not attached (never was, or left or died).
        UnknownUav = 2,
        /// The same UAV named twice.
        DuplicateUav = 3,
        /// The request's episode or step is not the current one.
        WrongStep = 4,
        /// More perception requests this step than allowed.
        TooManyRequests = 5,
        /// More UAVs in one request than the wire carries.
        TooManyUavs = 6,
        /// A request kind the orchestrator does not expect now (e.g. `Act`
        /// twice, `Perceive` before `Act`).
        OutOfOrder = 7,
        /// The robot's model differs from the orchestrator's.
        ModelMismatch = 8,
        /// An action index outside the model.
        BadAction = 9,
        /// The request did not come from the run's robot (another client of
        /// the control channel, or a second robot): refused, never charged.
        NotTheRobot = 10,
    }
}

impl Refusal {
    /// A sentence for logs.
    pub fn describe(self) -> &'static str {
        match self {
            Refusal::None => "granted",
            Refusal::OverBudget => "the chosen UAVs cost more than the budget left this step",
            Refusal::UnknownUav => "a UAV id is not attached",
            Refusal::DuplicateUav => "a UAV is named twice",
            Refusal::WrongStep => "the request is for another episode or step",
            Refusal::TooManyRequests => "too many perception requests this step",
            Refusal::TooManyUavs => "too many UAVs in one request",
            Refusal::OutOfOrder => "request out of order",
            Refusal::ModelMismatch => "the robot's model differs from the orchestrator's",
            Refusal::BadAction => "the action is not one of the model's",
            Refusal::NotTheRobot => "the request did not come from the run's robot",
        }
    }
}

/// The process id of the node that sent a request (iceoryx2 node ids carry
/// their creator's pid): what the orchestrator checks a claimed identity
/// against. `None` if iceoryx2 cannot tell.
pub fn sender_pid<Req: core::fmt::Debug + ZeroCopySend, Resp: core::fmt::Debug + ZeroCopySend>(
    active: &Active<Req, Resp>,
) -> Option<u32> {
    use iceoryx2::service::header::payload_header::PayloadHeader;
    let pid = active.header().node_id().pid::<Transport>().ok()?;
    u32::try_from(pid.value()).ok()
}

/// The cost of asking `ids`, summed in increasing UAV id (the one order of
/// the budget rule); `cost_of` gives an attached UAV's cost (`None`: not
/// attached, which costs infinitely much).
pub fn request_cost(ids: &[u32], cost_of: impl Fn(u32) -> Option<f64>) -> f64 {
    let mut sorted = ids.to_vec();
    sorted.sort_unstable();
    sorted
        .iter()
        .map(|&id| cost_of(id).unwrap_or(f64::INFINITY))
        .sum()
}

/// The orchestrator's checks of the UAVs of a perception request, with
/// `spent` of `budget` already spent this step: at most
/// [`MAX_UAVS_PER_REQUEST`], none twice, all attached (`cost_of`), within
/// the budget ([`crate::select::fits`]).
pub fn check_uavs(
    request: &RobotRequest,
    cost_of: impl Fn(u32) -> Option<f64>,
    spent: f64,
    budget: f64,
) -> Refusal {
    if request.n_uavs as usize > MAX_UAVS_PER_REQUEST {
        return Refusal::TooManyUavs;
    }
    let ids = request.uavs();
    for (i, id) in ids.iter().enumerate() {
        if ids[..i].contains(id) {
            return Refusal::DuplicateUav;
        }
    }
    if ids.iter().any(|&id| cost_of(id).is_none()) {
        return Refusal::UnknownUav;
    }
    if !crate::select::fits(spent + request_cost(ids, cost_of), budget) {
        return Refusal::OverBudget;
    }
    Refusal::None
}

/// The robot's request on [`CONTROL`].
#[derive(Clone, Copy, Debug, ZeroCopySend)]
#[repr(C)]
#[type_name("ap.RobotRequest.v3")]
pub struct RobotRequest {
    /// [`RequestKind`] code.
    pub kind: u32,
    /// The robot's process id (`Hello`).
    pub pid: u32,
    /// The episode the request is for.
    pub episode: u64,
    /// The step `t` the request is for.
    pub step: u64,
    /// The action index (`Act`).
    pub action: u32,
    /// How many entries of `uav_ids` are used (`Perceive`).
    pub n_uavs: u32,
    /// The UAVs to ask (`Perceive`), in the order the policy picked them.
    pub uav_ids: [u32; MAX_UAVS_PER_REQUEST],
    /// The robot's model fingerprint (`Hello`).
    pub fingerprint: u64,
    /// `I(s; ω^ι)` of the chosen set under the belief it was chosen on
    /// (`Perceive`; for the trace).
    pub mutual_information: f64,
    /// The optimum of equation (8) on the same belief and candidates, by
    /// brute force (`Perceive` of a robot run with `--audit-optimal`; NaN
    /// otherwise): the experiment's measured greedy / optimal ratio.
    pub optimal_mutual_information: f64,
    /// `H(b)` of the belief after all of the previous step's updates (`Act`
    /// and `Bye`; NaN before the first step of the run). It completes the
    /// previous step's trace record.
    pub entropy: f64,
    /// Lost wake-ups the robot has recovered so far in this run (every
    /// request; see [`inbox`]).
    pub lost_wakeups: u64,
}

impl RobotRequest {
    /// A request of `kind` with every other field zero.
    pub fn new(kind: RequestKind) -> Self {
        RobotRequest {
            kind: kind.code(),
            pid: 0,
            episode: 0,
            step: 0,
            action: 0,
            n_uavs: 0,
            uav_ids: [0; MAX_UAVS_PER_REQUEST],
            fingerprint: 0,
            mutual_information: 0.0,
            optimal_mutual_information: f64::NAN,
            entropy: f64::NAN,
            lost_wakeups: 0,
        }
    }

    /// The UAV ids in use (clamped to the array).
    pub fn uavs(&self) -> &[u32] {
        &self.uav_ids[..(self.n_uavs as usize).min(MAX_UAVS_PER_REQUEST)]
    }
}

/// The orchestrator's reply on [`CONTROL`].
#[derive(Clone, Copy, Debug, ZeroCopySend)]
#[repr(C)]
#[type_name("ap.OrchestratorReply.v1")]
pub struct OrchestratorReply {
    /// [`ReplyKind`] code.
    pub kind: u32,
    /// [`Refusal`] code (0: granted).
    pub refusal: u32,
    /// The episode the reply is about.
    pub episode: u64,
    /// The step the reply is about.
    pub step: u64,
    /// The robot's own reading of `s_{t+1}` (`Moved`).
    pub own_reading: u32,
    /// 1 if this step is the episode's last (`Moved`): the goal was reached
    /// or the horizon is up. The robot completes the step, then the next
    /// episode starts.
    pub last_step: u32,
    /// How many roster entries the orchestrator has published so far; the
    /// robot reads [`ROSTER_UPDATES`] up to here before it selects.
    pub roster_epoch: u64,
    /// How many entries of `uav_ids` / `readings` / `missing` are used
    /// (`Readings`).
    pub n_uavs: u32,
    /// Reserved (zero).
    pub reserved: u32,
    /// The UAVs asked, in the request's order.
    pub uav_ids: [u32; MAX_UAVS_PER_REQUEST],
    /// Their readings (a reported cell); meaningless where `missing` is 1.
    pub readings: [u32; MAX_UAVS_PER_REQUEST],
    /// 1 where the UAV died or timed out before replying.
    pub missing: [u8; MAX_UAVS_PER_REQUEST],
    /// Budget spent this step after this request.
    pub spent: f64,
    /// The step's budget.
    pub budget: f64,
    /// The run seed (`Welcome`).
    pub seed: u64,
    /// The orchestrator's process id (`Welcome`).
    pub pid: u32,
    /// Perception requests allowed per step (`Welcome`).
    pub max_requests_per_step: u32,
    /// The orchestrator's model fingerprint (`Welcome`).
    pub fingerprint: u64,
}

impl OrchestratorReply {
    /// A reply of `kind` with every other field zero.
    pub fn new(kind: ReplyKind) -> Self {
        OrchestratorReply {
            kind: kind.code(),
            refusal: 0,
            episode: 0,
            step: 0,
            own_reading: 0,
            last_step: 0,
            roster_epoch: 0,
            n_uavs: 0,
            reserved: 0,
            uav_ids: [0; MAX_UAVS_PER_REQUEST],
            readings: [0; MAX_UAVS_PER_REQUEST],
            missing: [0; MAX_UAVS_PER_REQUEST],
            spent: 0.0,
            budget: 0.0,
            seed: 0,
            pid: 0,
            max_requests_per_step: 0,
            fingerprint: 0,
        }
    }
}

/// A UAV sensor on the wire (see [`crate::scenario::UavSensor`]).
#[derive(Clone, Copy, Debug, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("ap.SensorWire.v1")]
pub struct SensorWire {
    /// Field of view side.
    pub fov: u32,
    /// Reserved (zero).
    pub reserved: u32,
    /// Probability of reporting the true cell when it is in view.
    pub hit: f64,
    /// Probability, in total, of reporting another in-view cell.
    pub in_view_other: f64,
}

wire_enum! {
    /// How a UAV moves.
    PatrolKind, "patrol kind" {
        /// Around `cells[..n_cells]`, at `cells[(t + phase) % n]` at step `t`.
        Ring = 1,
        /// Over `cells[0]` at every step.
        Fixed = 2,
        /// On the scenario's ring named `ring_name` (resolved by the
        /// orchestrator; announcements only).
        NamedRing = 3,
    }
}

/// A patrol on the wire.
#[derive(Clone, Copy, Debug, ZeroCopySend)]
#[repr(C)]
#[type_name("ap.PatrolWire.v1")]
pub struct PatrolWire {
    /// [`PatrolKind`] code.
    pub kind: u32,
    /// How many entries of `cells` are used.
    pub n_cells: u32,
    /// Offset into the ring at step 0.
    pub phase: u32,
    /// Length of `ring_name` in bytes.
    pub ring_name_len: u32,
    /// The scenario ring's name (UTF-8), for [`PatrolKind::NamedRing`].
    pub ring_name: [u8; MAX_RING_NAME],
    /// The cells.
    pub cells: [u16; MAX_RING_LEN],
}

impl SensorWire {
    /// The wire form of a scenario sensor.
    pub fn from_sensor(sensor: &UavSensor) -> SensorWire {
        SensorWire {
            fov: u32::try_from(sensor.fov).unwrap_or(u32::MAX),
            reserved: 0,
            hit: sensor.hit,
            in_view_other: sensor.in_view_other,
        }
    }

    /// The scenario sensor (validate it against the map before use).
    pub fn to_sensor(&self) -> UavSensor {
        UavSensor {
            fov: self.fov as usize,
            hit: self.hit,
            in_view_other: self.in_view_other,
        }
    }
}

impl PatrolWire {
    fn empty(kind: PatrolKind, phase: usize) -> PatrolWire {
        PatrolWire {
            kind: kind.code(),
            n_cells: 0,
            phase: u32::try_from(phase).unwrap_or(u32::MAX),
            ring_name_len: 0,
            ring_name: [0; MAX_RING_NAME],
            cells: [0; MAX_RING_LEN],
        }
    }

    /// Around `cells`, at `cells[(t + phase) % len]` at step `t`.
    pub fn ring(cells: &[usize], phase: usize) -> Result<PatrolWire, IpcError> {
        if cells.is_empty() || cells.len() > MAX_RING_LEN {
            return Err(IpcError::new(format!(
                "a ring needs 1 to {MAX_RING_LEN} cells, got {}",
                cells.len()
            )));
        }
        let mut w = PatrolWire::empty(PatrolKind::Ring, phase);
        for (slot, &c) in w.cells.iter_mut().zip(cells) {
            *slot = u16::try_from(c)
                .map_err(|_| IpcError::new(format!("cell {c} does not fit the wire")))?;
        }
        w.n_cells = cells.len() as u32;
        Ok(w)
    }

    /// Over `cell` at every step.
    pub fn fixed(cell: usize) -> Result<PatrolWire, IpcError> {
        let mut w = PatrolWire::ring(&[cell], 0)?;
        w.kind = PatrolKind::Fixed.code();
        Ok(w)
    }

    /// On the scenario's ring `name`, resolved by the orchestrator.
    pub fn named(name: &str, phase: usize) -> Result<PatrolWire, IpcError> {
        let bytes = name.as_bytes();
        if bytes.is_empty() || bytes.len() > MAX_RING_NAME {
            return Err(IpcError::new(format!(
                "ring name {:?} must have 1 to {MAX_RING_NAME} bytes",
                crate::limits::echo(name)
            )));
        }
        let mut w = PatrolWire::empty(PatrolKind::NamedRing, phase);
        w.ring_name[..bytes.len()].copy_from_slice(bytes);
        w.ring_name_len = bytes.len() as u32;
        Ok(w)
    }

    /// The patrol's kind.
    pub fn kind(&self) -> Result<PatrolKind, UnknownCode> {
        PatrolKind::from_code(self.kind)
    }

    /// The ring name of a [`PatrolKind::NamedRing`] patrol (empty if not
    /// UTF-8).
    pub fn ring_name(&self) -> &str {
        let len = (self.ring_name_len as usize).min(32);
        std::str::from_utf8(&self.ring_name[..len]).unwrap_or("")
    }

    /// The cells in use.
    pub fn cells(&self) -> &[u16] {
        &self.cells[..(self.n_cells as usize).min(MAX_RING_LEN)]
    }

    /// The cell at step `t`: `cells[(t + phase) % len]`; `None` for a named
    /// ring not yet resolved.
    pub fn position(&self, t: u64) -> Option<usize> {
        let cells = self.cells();
        if cells.is_empty() {
            return None;
        }
        let len = cells.len() as u64;
        let i = (t % len + u64::from(self.phase) % len) % len;
        Some(usize::from(cells[i as usize]))
    }
}

wire_enum! {
    /// What an [`Announce`] says.
    AnnounceKind, "announce kind" {
        /// Join the run.
        Join = 1,
        /// Leave the run (clean exit).
        Leave = 2,
    }
}

/// A UAV's announcement on [`ROSTER`].
#[derive(Clone, Copy, Debug, ZeroCopySend)]
#[repr(C)]
#[type_name("ap.Announce.v1")]
pub struct Announce {
    /// [`AnnounceKind`] code.
    pub kind: u32,
    /// The UAV's id.
    pub uav_id: u32,
    /// The UAV's process id.
    pub pid: u32,
    /// Reserved (zero).
    pub reserved: u32,
    /// Cost of one reading.
    pub cost: f64,
    /// Its sensor.
    pub sensor: SensorWire,
    /// Its patrol.
    pub patrol: PatrolWire,
}

wire_enum! {
    /// The orchestrator's answer to an announcement.
    AnnounceStatus, "announce status" {
        /// Joined (or left).
        Accepted = 1,
        /// Another attached UAV has this id.
        DuplicateId = 2,
        /// The swarm is full.
        SwarmFull = 3,
        /// The patrol or sensor does not fit the map (see the orchestrator's
        /// log), or names an unknown ring.
        BadPatrol = 4,
        /// Bad sensor or cost.
        BadSensor = 5,
        /// The orchestrator could not open the UAV's services.
        Unreachable = 6,
        /// The announcement did not come from the process it names (a join
        /// whose `pid` is not the sender's, a leave for a UAV another
        /// process owns).
        NotYours = 7,
    }
}

/// The orchestrator's reply on [`ROSTER`].
#[derive(Clone, Copy, Debug, ZeroCopySend)]
#[repr(C)]
#[type_name("ap.AnnounceReply.v1")]
pub struct AnnounceReply {
    /// [`AnnounceStatus`] code.
    pub status: u32,
    /// The orchestrator's process id (the UAV watches it).
    pub orchestrator_pid: u32,
    /// The run seed.
    pub seed: u64,
    /// Map width.
    pub width: u32,
    /// Map height.
    pub height: u32,
    /// The resolved patrol (a named ring becomes its cells).
    pub patrol: PatrolWire,
}

wire_enum! {
    /// What a [`RosterEntry`] records.
    RosterChange, "roster change" {
        /// A UAV joined.
        Joined = 1,
        /// A UAV left cleanly.
        Left = 2,
        /// A UAV died (its process is gone).
        Died = 3,
        /// A UAV missed its deadline: it is out of the roster until it
        /// answers again (the entry has no sensor).
        Suspended = 4,
        /// A suspended UAV answered: back in the roster (the entry carries
        /// its cost, sensor and patrol, as for a join).
        Resumed = 5,
    }
}

/// One change of the roster, published on [`ROSTER_UPDATES`].
#[derive(Clone, Copy, Debug, ZeroCopySend)]
#[repr(C)]
#[type_name("ap.RosterEntry.v1")]
pub struct RosterEntry {
    /// 1, 2, 3, ...: the robot checks that none is missing.
    pub epoch: u64,
    /// [`RosterChange`] code.
    pub change: u32,
    /// The UAV.
    pub uav_id: u32,
    /// The episode from which the change applies.
    pub episode: u64,
    /// The step (of that episode) from which the change applies.
    pub step: u64,
    /// Cost of one reading.
    pub cost: f64,
    /// Its sensor.
    pub sensor: SensorWire,
    /// Its resolved patrol.
    pub patrol: PatrolWire,
}

/// The robot's belief `b_t` (after all of step `t - 1`'s updates), published
/// on [`ROBOT_BELIEF`] as soon as step `t - 1` is complete (so before the
/// next `Act`, also when step `t - 1` ended the episode).
#[derive(Clone, Copy, Debug, ZeroCopySend)]
#[repr(C)]
#[type_name("ap.BeliefSnapshot.v1")]
pub struct BeliefSnapshot {
    /// The episode.
    pub episode: u64,
    /// The step `t` of the belief `b_t`.
    pub step: u64,
    /// How many entries of `belief` are used (the grid's cells).
    pub n_cells: u32,
    /// Reserved (zero).
    pub reserved: u32,
    /// `H(b_t)`, nats.
    pub entropy: f64,
    /// `b_t(s)` (single precision: it is for display).
    pub belief: [f32; MAX_CELLS],
}

impl BeliefSnapshot {
    /// The snapshot of `belief` (extra cells past [`MAX_CELLS`] are dropped).
    pub fn of(episode: u64, step: u64, belief: &[f64], entropy: f64) -> Self {
        let mut out = BeliefSnapshot {
            episode,
            step,
            n_cells: belief.len().min(MAX_CELLS) as u32,
            reserved: 0,
            entropy,
            belief: [0.0; MAX_CELLS],
        };
        for (slot, &p) in out.belief.iter_mut().zip(belief) {
            *slot = p as f32;
        }
        out
    }

    /// The cells in use.
    pub fn cells(&self) -> &[f32] {
        &self.belief[..(self.n_cells as usize).min(MAX_CELLS)]
    }
}

/// The orchestrator's request to one UAV: report on the true cell.
#[derive(Clone, Copy, Debug, ZeroCopySend)]
#[repr(C)]
#[type_name("ap.ObserveRequest.v1")]
pub struct ObserveRequest {
    /// The episode.
    pub episode: u64,
    /// The step `t` (the UAV is at its step-`t` position).
    pub step: u64,
    /// `s_{t+1}`, the robot's true cell after the move.
    pub true_cell: u32,
    /// Reserved (zero).
    pub reserved: u32,
}

/// A UAV's reading.
#[derive(Clone, Copy, Debug, ZeroCopySend)]
#[repr(C)]
#[type_name("ap.ObserveReply.v2")]
pub struct ObserveReply {
    /// The episode.
    pub episode: u64,
    /// The step.
    pub step: u64,
    /// The UAV.
    pub uav_id: u32,
    /// The reported cell.
    pub reading: u32,
    /// Lost wake-ups this UAV process has recovered so far (see
    /// [`inbox`]).
    pub lost_wakeups: u64,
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

/// The iceoryx2 service flavour of every port: inter-process, shared
/// memory.
pub type Transport = ipc::Service;
/// A client port.
pub type Client<Req, Resp> = iceoryx2::port::client::Client<Transport, Req, (), Resp, ()>;
/// A server port.
pub type Server<Req, Resp> = iceoryx2::port::server::Server<Transport, Req, (), Resp, ()>;
/// A pending response (the client's side of one request).
pub type Pending<Req, Resp> =
    iceoryx2::pending_response::PendingResponse<Transport, Req, (), Resp, ()>;
/// An active request (the server's side of one request).
pub type Active<Req, Resp> = iceoryx2::active_request::ActiveRequest<Transport, Req, (), Resp, ()>;
/// A listener port.
pub type Listener = iceoryx2::port::listener::Listener<Transport>;
/// A notifier port.
pub type Notifier = iceoryx2::port::notifier::Notifier<Transport>;
/// A publisher port.
pub type Publisher<T> = iceoryx2::port::publisher::Publisher<Transport, T, ()>;
/// A subscriber port.
pub type Subscriber<T> = iceoryx2::port::subscriber::Subscriber<Transport, T, ()>;
/// A node of the run.
pub type RunNode = Node<Transport>;
/// A WaitSet of the run.
pub type RunWaitSet = WaitSet<Transport>;

/// A request-response service of the run.
pub type RrService<Req, Resp> =
    iceoryx2::service::port_factory::request_response::PortFactory<ipc::Service, Req, (), Resp, ()>;
/// An event service of the run.
pub type EventService = iceoryx2::service::port_factory::event::PortFactory<ipc::Service>;
/// A publish-subscribe service of the run.
pub type PubSubService<T> =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, ()>;

use iceoryx2::service::builder::event::{EventCreateError, EventOpenError};
use iceoryx2::service::builder::publish_subscribe::{
    PublishSubscribeCreateError, PublishSubscribeOpenError,
};
use iceoryx2::service::builder::request_response::{
    RequestResponseCreateError, RequestResponseOpenError,
};

fn rr_create_error(name: &str, e: RequestResponseCreateError) -> IpcError {
    let kind = if matches!(e, RequestResponseCreateError::AlreadyExists) {
        IpcErrorKind::AlreadyExists
    } else {
        IpcErrorKind::Other
    };
    IpcError::from_iox(&format!("creating service {name}"), e).with_kind(kind)
}

fn rr_open_error(name: &str, e: RequestResponseOpenError) -> IpcError {
    let kind = if matches!(e, RequestResponseOpenError::DoesNotExist) {
        IpcErrorKind::NotFound
    } else {
        IpcErrorKind::Other
    };
    IpcError::from_iox(&format!("opening service {name}"), e).with_kind(kind)
}

fn pubsub_create_error(name: &str, e: PublishSubscribeCreateError) -> IpcError {
    let kind = if matches!(e, PublishSubscribeCreateError::AlreadyExists) {
        IpcErrorKind::AlreadyExists
    } else {
        IpcErrorKind::Other
    };
    IpcError::from_iox(&format!("creating service {name}"), e).with_kind(kind)
}

fn pubsub_open_error(name: &str, e: PublishSubscribeOpenError) -> IpcError {
    let kind = if matches!(e, PublishSubscribeOpenError::DoesNotExist) {
        IpcErrorKind::NotFound
    } else {
        IpcErrorKind::Other
    };
    IpcError::from_iox(&format!("opening service {name}"), e).with_kind(kind)
}

fn event_create_error(name: &str, e: EventCreateError) -> IpcError {
    let kind = if matches!(e, EventCreateError::AlreadyExists) {
        IpcErrorKind::AlreadyExists
    } else {
        IpcErrorKind::Other
    };
    IpcError::from_iox(&format!("creating service {name}"), e).with_kind(kind)
}

fn event_open_error(name: &str, e: EventOpenError) -> IpcError {
    let kind = if matches!(e, EventOpenError::DoesNotExist) {
        IpcErrorKind::NotFound
    } else {
        IpcErrorKind::Other
    };
    IpcError::from_iox(&format!("opening service {name}"), e).with_kind(kind)
}

/// The robot's control channel ([`CONTROL`]).
pub fn control_service(
    node: &Node<ipc::Service>,
    capacity: Capacity,
    open: Open,
) -> Result<RrService<RobotRequest, OrchestratorReply>, IpcError> {
    let builder = node
        .service_builder(&service_name(CONTROL)?)
        .request_response::<RobotRequest, OrchestratorReply>();
    match open {
        Open::Create => builder
            .max_servers(1)
            .max_clients(2)
            .max_nodes(capacity.nodes())
            .max_active_requests_per_client(2)
            .create()
            .map_err(|e| rr_create_error(CONTROL, e)),
        Open::Existing => builder.open().map_err(|e| rr_open_error(CONTROL, e)),
    }
}

/// The announcement channel ([`ROSTER`]).
pub fn roster_service(
    node: &Node<ipc::Service>,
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
            .map_err(|e| rr_create_error(ROSTER, e)),
        Open::Existing => builder.open().map_err(|e| rr_open_error(ROSTER, e)),
    }
}

/// The roster stream to the robot ([`ROSTER_UPDATES`]).
pub fn roster_updates_service(
    node: &Node<ipc::Service>,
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
            .map_err(|e| pubsub_create_error(ROSTER_UPDATES, e)),
        Open::Existing => builder
            .open()
            .map_err(|e| pubsub_open_error(ROSTER_UPDATES, e)),
    }
}

/// The belief stream for the live view ([`ROBOT_BELIEF`]): only the latest
/// snapshot matters, so the buffer is one sample that overflows safely.
pub fn robot_belief_service(
    node: &Node<ipc::Service>,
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
            .map_err(|e| pubsub_create_error(ROBOT_BELIEF, e)),
        Open::Existing => builder
            .open()
            .map_err(|e| pubsub_open_error(ROBOT_BELIEF, e)),
    }
}

/// An inbox (wake-up event service) shared by many notifiers.
fn inbox_service(
    node: &Node<ipc::Service>,
    name: &str,
    notifiers: usize,
    nodes: usize,
    open: Open,
) -> Result<EventService, IpcError> {
    let builder = node.service_builder(&service_name(name)?).event();
    match open {
        Open::Create => builder
            .max_listeners(2)
            .max_notifiers(notifiers)
            .max_nodes(nodes)
            .event_id_max_value(Wake::MAX_ID)
            .create()
            .map_err(|e| event_create_error(name, e)),
        Open::Existing => builder.open().map_err(|e| event_open_error(name, e)),
    }
}

/// The orchestrator's inbox ([`ORCHESTRATOR_INBOX`]): every process of the
/// run notifies it.
pub fn orchestrator_inbox_service(
    node: &Node<ipc::Service>,
    capacity: Capacity,
    open: Open,
) -> Result<EventService, IpcError> {
    inbox_service(
        node,
        ORCHESTRATOR_INBOX,
        capacity.nodes(),
        capacity.nodes(),
        open,
    )
}

/// The robot's inbox ([`ROBOT_INBOX`]).
pub fn robot_inbox_service(
    node: &Node<ipc::Service>,
    capacity: Capacity,
    open: Open,
) -> Result<EventService, IpcError> {
    inbox_service(node, ROBOT_INBOX, 4, capacity.nodes(), open)
}

/// UAV `id`'s observe service ([`uav_observe`]); the UAV creates it.
pub fn uav_observe_service(
    node: &Node<ipc::Service>,
    id: u32,
    open: Open,
) -> Result<RrService<ObserveRequest, ObserveReply>, IpcError> {
    let name = uav_observe(id);
    let builder = node
        .service_builder(&service_name(&name)?)
        .request_response::<ObserveRequest, ObserveReply>();
    match open {
        Open::Create => builder
            .max_servers(1)
            .max_clients(2)
            .max_nodes(4)
            .max_active_requests_per_client(2)
            .create()
            .map_err(|e| rr_create_error(&name, e)),
        Open::Existing => builder.open().map_err(|e| rr_open_error(&name, e)),
    }
}

/// UAV `id`'s inbox ([`uav_inbox`]); the UAV creates it.
pub fn uav_inbox_service(
    node: &Node<ipc::Service>,
    id: u32,
    open: Open,
) -> Result<EventService, IpcError> {
    inbox_service(node, &uav_inbox(id), 4, 4, open)
}

/// Sends `event` to every listener of `notifier`'s service; returns how many
/// it reached.
pub fn wake(notifier: &Notifier, event: Wake) -> Result<usize, IpcError> {
    notifier
        .notify_with_custom_event_id(event.id())
        .map_err(|e| IpcError::from_iox("sending a wake-up event", e))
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
    fn the_ledger_check_names_what_is_wrong() {
        let cost_of = |id: u32| [1.0, 2.0, 0.5].get(id as usize).copied();
        let ask = |ids: &[u32]| {
            let mut r = RobotRequest::new(RequestKind::Perceive);
            r.uav_ids[..ids.len()].copy_from_slice(ids);
            r.n_uavs = ids.len() as u32;
            r
        };
        assert_eq!(check_uavs(&ask(&[0, 2]), cost_of, 0.0, 1.5), Refusal::None);
        assert_eq!(
            check_uavs(&ask(&[0, 2]), cost_of, 0.5, 1.5),
            Refusal::OverBudget
        );
        assert_eq!(
            check_uavs(&ask(&[2, 2]), cost_of, 0.0, 9.0),
            Refusal::DuplicateUav
        );
        assert_eq!(
            check_uavs(&ask(&[7]), cost_of, 0.0, 9.0),
            Refusal::UnknownUav
        );
        let mut too_many = ask(&[0]);
        too_many.n_uavs = MAX_UAVS_PER_REQUEST as u32 + 1;
        assert_eq!(
            check_uavs(&too_many, cost_of, 0.0, 9.0),
            Refusal::TooManyUavs
        );
        assert_eq!(request_cost(&[2, 0], cost_of), 1.5);
        assert_eq!(request_cost(&[7], cost_of), f64::INFINITY);
    }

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
    fn wire_codes_round_trip_and_unknown_codes_are_errors() {
        for r in [Refusal::None, Refusal::OverBudget, Refusal::BadAction] {
            assert_eq!(Refusal::from_code(r.code()), Ok(r));
        }
        assert_eq!(
            Refusal::from_code(99),
            Err(UnknownCode {
                what: "refusal reason",
                code: 99
            })
        );
    }

    #[test]
    fn patrols_follow_the_ring() {
        let w = PatrolWire::ring(&[5, 6, 7], 1).unwrap();
        assert_eq!(w.position(0), Some(6));
        assert_eq!(w.position(2), Some(5));
        assert_eq!(PatrolWire::fixed(9).unwrap().position(100), Some(9));
        let named = PatrolWire::named("outer", 3).unwrap();
        assert_eq!(named.ring_name(), "outer");
        assert_eq!(named.position(0), None);
        assert!(PatrolWire::ring(&[], 0).is_err());
        assert!(PatrolWire::ring(&[70_000], 0).is_err());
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
