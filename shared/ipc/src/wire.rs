//! The payloads of a run (fixed-layout `#[repr(C)]` structs, written in
//! place in shared memory), the codes of their enums, and the orchestrator's
//! checks of a perception request against the budget.
//!
//! **Batches.** The control channel and every UAV's observe service carry
//! slices of these entries (iceoryx2 dynamic slice payloads, loaned at the
//! batch's length and written in place, at most
//! [`MAX_BATCH`](shared::limits::MAX_BATCH) entries; `ipc::batch`):
//!
//! | service | request | reply |
//! | --- | --- | --- |
//! | control, `Hello` / `Bye` | `[RobotRequest; 1]` | `[OrchestratorReply; 1]` |
//! | control, `Act` | one [`RobotRequest`] per episode slot in flight | one `Moved` (or `Shutdown`, `Refused`) per entry, in order |
//! | control, `Perceive` | one per slot that asks UAVs | one `Readings` (or `Refused`) per entry, in order |
//! | `uav/<id>/observe` | one [`ObserveRequest`] per entry that asks this UAV | one [`ObserveReply`] per entry answered |
//!
//! Each entry is the single-episode layout it always was: a batch of one
//! is the unbatched protocol. Every entry names its `(episode, step)` (and
//! on the control channel its `slot`) and is checked, charged or refused on
//! its own.

use iceoryx2::prelude::*;

use shared::limits::{MAX_CELLS, MAX_RING_LEN, MAX_RING_NAME, MAX_UAVS_PER_REQUEST};
use shared::scenario::UavSensor;

use super::IpcError;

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
            /// Every variant, in the order of their codes.
            pub const ALL: &'static [$name] = &[$($name::$variant),+];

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
        /// An `Act` or `Perceive` entry whose slot is outside the run's
        /// batch, or a slot named twice in one batch.
        BadSlot = 11,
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
            Refusal::BadSlot => {
                "the episode slot is not one of the run's batch, or is named twice in one batch"
            }
        }
    }
}

/// The orchestrator's checks of the UAVs of a perception request, with
/// `spent` of `budget` already spent this step: the selection's rule
/// ([`shared::select::check_request`], at most [`MAX_UAVS_PER_REQUEST`]),
/// its fault as the wire's refusal.
pub fn check_uavs(
    request: &RobotRequest,
    cost_of: impl Fn(u32) -> Option<f64>,
    spent: f64,
    budget: f64,
) -> Refusal {
    use shared::select::RequestFault;
    if request.n_uavs as usize > MAX_UAVS_PER_REQUEST {
        return Refusal::TooManyUavs;
    }
    let checked =
        shared::select::check_request(request.uavs(), MAX_UAVS_PER_REQUEST, cost_of, spent, budget);
    match checked {
        Ok(()) => Refusal::None,
        Err(RequestFault::TooMany) => Refusal::TooManyUavs,
        Err(RequestFault::Duplicate) => Refusal::DuplicateUav,
        Err(RequestFault::Unknown) => Refusal::UnknownUav,
        Err(RequestFault::OverBudget) => Refusal::OverBudget,
    }
}

/// The robot's request on [`CONTROL`](super::CONTROL).
#[derive(Clone, Copy, Debug, ZeroCopySend)]
#[repr(C)]
#[type_name("ap.RobotRequest.v4")]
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
    /// The episode slot (`Act`, `Perceive`): `0..batch` of the `Welcome`.
    /// A slot plays one episode at a time; its next `Act` after an
    /// episode's last step starts the run's next episode.
    pub slot: u32,
    /// Reserved (zero).
    pub reserved: u32,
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
    /// request; see [`inbox`](super::wake::inbox)).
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
            slot: 0,
            reserved: 0,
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

/// The orchestrator's reply on [`CONTROL`](super::CONTROL).
#[derive(Clone, Copy, Debug, ZeroCopySend)]
#[repr(C)]
#[type_name("ap.OrchestratorReply.v2")]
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
    /// robot reads [`ROSTER_UPDATES`](super::ROSTER_UPDATES) up to here before it selects.
    pub roster_epoch: u64,
    /// How many entries of `uav_ids` / `readings` / `missing` are used
    /// (`Readings`).
    pub n_uavs: u32,
    /// The episode slot the entry answers (the request entry's).
    pub slot: u32,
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
    /// Episodes the robot may keep in flight, one per slot (`Welcome`):
    /// the run's `--batch`.
    pub batch: u32,
    /// Reserved (zero).
    pub reserved: u32,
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
            slot: 0,
            uav_ids: [0; MAX_UAVS_PER_REQUEST],
            readings: [0; MAX_UAVS_PER_REQUEST],
            missing: [0; MAX_UAVS_PER_REQUEST],
            spent: 0.0,
            budget: 0.0,
            seed: 0,
            pid: 0,
            max_requests_per_step: 0,
            batch: 0,
            reserved: 0,
            fingerprint: 0,
        }
    }
}

/// A UAV sensor on the wire (see [`shared::scenario::UavSensor`]).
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
                shared::limits::echo(name)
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

/// A UAV's announcement on [`ROSTER`](super::ROSTER).
#[derive(Clone, Copy, Debug, ZeroCopySend)]
#[repr(C)]
#[type_name("ap.Announce.v3")]
pub struct Announce {
    /// [`AnnounceKind`] code.
    pub kind: u32,
    /// The UAV's id.
    pub uav_id: u32,
    /// The UAV's process id.
    pub pid: u32,
    /// Which source it serves: [`GRID_SENSOR`] (a grid UAV, described by
    /// `sensor` and `patrol`), or `k + 1` for the run's declared source `k`
    /// (a model file's sources file; `sensor` and `patrol` unused).
    pub source: u32,
    /// With a declared source: the fingerprint of the run's model and
    /// sources as the UAV read them (the orchestrator refuses another).
    pub fingerprint: u64,
    /// Cost of one reading.
    pub cost: f64,
    /// Its sensor.
    pub sensor: SensorWire,
    /// Its patrol.
    pub patrol: PatrolWire,
    /// [`InboxKind`] code: how the orchestrator wakes this UAV.
    pub inbox: u32,
    /// Zero.
    pub reserved: u32,
}

wire_enum! {
    /// Which inbox a UAV listens on ([`Announce::inbox`]): the orchestrator
    /// rings it there.
    InboxKind, "inbox kind" {
        /// The inbox of the run's wake-up path (`ap/inbox-sem/uav/<id>` on
        /// the semaphore path, `ap/inbox/uav/<id>` on the socket path): this
        /// project's processes.
        RunPath = 1,
        /// `ap/inbox/uav/<id>`, of iceoryx2's standard IPC event service,
        /// whatever the run's path: a process that has only iceoryx2's
        /// standard service types (its C, C++ or Python bindings).
        Standard = 2,
    }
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
        /// A declared source that the run has not, or read from another
        /// model or sources file than the run's.
        WrongSource = 8,
        /// The run's policy takes or searches sets whole (`optimal`,
        /// `random-K`), and with this UAV the sets it may pick would pass
        /// the selection caps (see the orchestrator's log).
        SelectionCap = 9,
    }
}

/// [`Announce::source`] of a grid UAV: its sensor and patrol describe it.
pub const GRID_SENSOR: u32 = 0;

/// The orchestrator's reply on [`ROSTER`](super::ROSTER).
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

/// One change of the roster, published on [`ROSTER_UPDATES`](super::ROSTER_UPDATES).
#[derive(Clone, Copy, Debug, ZeroCopySend)]
#[repr(C)]
#[type_name("ap.RosterEntry.v2")]
pub struct RosterEntry {
    /// 1, 2, 3, ...: the robot checks that none is missing.
    pub epoch: u64,
    /// [`RosterChange`] code.
    pub change: u32,
    /// The UAV.
    pub uav_id: u32,
    /// The source it serves, as in [`Announce::source`].
    pub source: u32,
    /// Reserved (zero).
    pub reserved: u32,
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
/// on [`ROBOT_BELIEF`](super::ROBOT_BELIEF) as soon as step `t - 1` is
/// complete (so before the next `Act`, also when step `t - 1` ended the
/// episode).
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
#[type_name("ap.ObserveRequest.v2")]
pub struct ObserveRequest {
    /// The episode.
    pub episode: u64,
    /// The step `t` (the UAV is at its step-`t` position).
    pub step: u64,
    /// `s_{t+1}`, the robot's true cell after the move.
    pub true_cell: u32,
    /// Reserved (zero).
    pub reserved: u32,
    /// The uniform draw in `[0, 1)` of this reading
    /// (`shared::episode::uav_draw`): the UAV reports the reading its
    /// likelihood gives this draw by inverse CDF, so that any UAV's reading
    /// is reproducible.
    pub draw: f64,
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
    /// [`inbox`](super::wake::inbox)).
    pub lost_wakeups: u64,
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
}
