//! One UAV process: join an orchestrator's run, answer its observe requests
//! with seeded readings from the UAV's own source, leave on Ctrl-C or when
//! the run ends.
//!
//! The joining and serving ([`attend`]) take where the readings come from as
//! a [`Readings`]: the UAV's own [`Sensor`] here, a remote UAV in the gateway
//! (`crate::remote::gateway`), which presents each remote UAV to the run
//! exactly as this process presents a local one.
//!
//! The process blocks in one `Waiter` (`ipc::wake::inbox`) on its inbox
//! (wake-up events from the orchestrator), the shutdown eventfd (SIGINT,
//! SIGTERM) and, once joined, a pidfd of the orchestrator; on the run's
//! wake-up path (`--wake` of the orchestrator, found out here). It never
//! polls.

use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use cmdline::exit;
use iceoryx2::service::messaging_pattern::MessagingPattern;
use ipc::os::{PidWatch, ShutdownSignal};
use ipc::wake::inbox::Waiter;
use ipc::wake::mode::{Spinner, WaitMode};
use ipc::{
    self, Announce, AnnounceKind, AnnounceReply, AnnounceStatus, Capacity, InboxKind, IpcErrorKind,
    Namespace, ObserveReply, ObserveRequest, Open, PatrolWire, Role, SensorWire, Wake,
};
use shared::scenario::UavSensor;

use crate::cli::{PatrolArg, UavArgs};
use crate::sensor::{Sensor, describe_patrol};

/// How long the orchestrator has to answer a join.
const JOIN_TIMEOUT: Duration = Duration::from_secs(10);
/// How long a leaving UAV waits for the orchestrator's acknowledgement.
const LEAVE_TIMEOUT: Duration = Duration::from_secs(1);
/// Pause between attempts while the announcement reaches no server or the
/// wake-up no listener (both are lost, not queued, before a connection).
const RETRY_INTERVAL: Duration = Duration::from_millis(100);

type Server = ipc::ObserveServer;
type Client = iceoryx2::port::client::Client<ipc::Transport, Announce, (), AnnounceReply, ()>;
type Pending =
    iceoryx2::pending_response::PendingResponse<ipc::Transport, Announce, (), AnnounceReply, ()>;
type Notifier = ipc::Bell;
type Listener = ipc::Inbox;

/// What the user asked for, checked, before any IPC.
pub struct Plan {
    /// The run.
    pub namespace: Namespace,
    /// The UAV's id.
    pub id: u32,
    /// The cost of one reading.
    pub cost: f64,
    /// The sensor.
    pub sensor: UavSensor,
    /// The patrol, as asked for (a named ring is resolved by the
    /// orchestrator).
    pub patrol: PatrolWire,
    /// `--die-on-request` (local UAVs only).
    pub die_on_request: Option<u64>,
    /// `--garbage-on-request` (local UAVs only).
    pub garbage_on_request: Option<u64>,
    /// `--drop-wakeups` (local UAVs only).
    pub drop_wakeups: Option<u64>,
    /// `--standard-inbox` (local UAVs only): iceoryx2's standard event for
    /// the wake-ups, as a UAV of another language's bindings.
    pub standard_inbox: bool,
    /// [`ipc::GRID_SENSOR`], or a model file's declared source's index + 1
    /// (`--source`).
    pub source: u32,
    /// With a declared source: the fingerprint of the model and sources
    /// files as read here.
    pub fingerprint: u64,
}

/// Where a joined UAV's readings come from.
pub trait Readings {
    /// The orchestrator accepted the join: the run's seed, map and the
    /// UAV's resolved patrol are in `reply`.
    fn joined(&mut self, plan: &Plan, reply: &AnnounceReply) -> anyhow::Result<()>;
    /// The reading for `request`, or why there is none (the request is then
    /// dropped and the orchestrator counts the reading missing).
    fn reading(&mut self, request: &ObserveRequest) -> Result<u32, String>;
}

/// A local UAV's readings: its own [`Sensor`].
#[derive(Default)]
pub struct OwnSensor(Option<Sensor>);

impl Readings for OwnSensor {
    fn joined(&mut self, plan: &Plan, reply: &AnnounceReply) -> anyhow::Result<()> {
        let map = (reply.width as usize, reply.height as usize);
        self.0 = Some(Sensor::new(plan.id, map, &plan.sensor, reply.patrol)?);
        Ok(())
    }

    fn reading(&mut self, request: &ObserveRequest) -> Result<u32, String> {
        match &self.0 {
            Some(sensor) => sensor.reading(request.step, request.true_cell, request.draw),
            None => Err("not joined".to_string()),
        }
    }
}

/// The patrol a UAV's command line asks for, on the wire.
pub fn patrol_wire(patrol: PatrolArg) -> anyhow::Result<PatrolWire> {
    match patrol {
        PatrolArg::Named { ring, phase } => PatrolWire::named(&ring, phase),
        PatrolArg::Cells { cells, phase } => PatrolWire::ring(&cells, phase),
        PatrolArg::Fixed { cell } => PatrolWire::fixed(cell),
    }
    .context("bad patrol")
}

impl Plan {
    /// The plan of a local UAV's command line.
    pub fn from_args(args: &UavArgs) -> anyhow::Result<Plan> {
        let id = args.id.context("--id is required")?;
        args.check_sensor()?;
        let patrol = patrol_wire(args.patrol()?)?;
        Ok(Plan {
            namespace: args.namespace.clone(),
            id,
            cost: args.cost,
            sensor: args.sensor(),
            patrol,
            die_on_request: args.die_on_request,
            garbage_on_request: args.garbage_on_request,
            drop_wakeups: args.drop_wakeups,
            standard_inbox: args.standard_inbox,
            source: ipc::GRID_SENSOR,
            fingerprint: 0,
        })
    }

    fn announce(&self, kind: AnnounceKind) -> Announce {
        Announce {
            kind: kind.code(),
            uav_id: self.id,
            pid: std::process::id(),
            source: self.source,
            fingerprint: self.fingerprint,
            cost: self.cost,
            sensor: SensorWire::from_sensor(&self.sensor),
            patrol: self.patrol,
            inbox: self.inbox().code(),
            reserved: 0,
        }
    }

    /// The inbox this UAV listens on.
    fn inbox(&self) -> InboxKind {
        if self.standard_inbox {
            InboxKind::Standard
        } else {
            InboxKind::RunPath
        }
    }

    fn no_orchestrator(&self) -> anyhow::Error {
        no_orchestrator(&self.namespace)
    }
}

/// The error of a UAV (or gateway) of a namespace without a run.
pub fn no_orchestrator(ns: &Namespace) -> anyhow::Error {
    anyhow::anyhow!(
        "no orchestrator is running in namespace {ns}: start one with `orchestrator run --namespace {ns}`"
    )
}

/// Whether run `namespace` has an orchestrator's roster service. Looks
/// before creating a node: a node leaves a small shared-memory file per
/// namespace behind, which a UAV of a namespace without a run should not do.
pub fn run_exists(namespace: &Namespace) -> anyhow::Result<bool> {
    let config = ipc::config(namespace, Role::Peer)?;
    let roster_name = ipc::service_name(ipc::ROSTER)?;
    Ok(ipc::service_exists::<ipc::Transport>(
        &config,
        &roster_name,
        MessagingPattern::RequestResponse,
    ))
}

/// Runs one UAV. Exit codes: 0 after a clean leave or the end of the run, 1
/// if the orchestrator died, errors (bad input, no orchestrator, rejected
/// join) are returned and exit 2.
pub fn run(args: &UavArgs) -> anyhow::Result<ExitCode> {
    let mut own = OwnSensor::default();
    let mut declared;
    let (plan, readings): (Plan, &mut dyn Readings) = if args.source.is_some() {
        let (plan, source) = Plan::declared(args)?;
        declared = source;
        (plan, &mut declared)
    } else {
        (Plan::from_args(args)?, &mut own)
    };
    let shutdown = ShutdownSignal::install().context("installing the Ctrl-C handler")?;
    let code = match attend(&plan, &shutdown, readings, args.wait)? {
        Outcome::Interrupted => exit::INTERRUPTED,
        Outcome::RunOver => 0,
        Outcome::OrchestratorDied => exit::FAILED,
        Outcome::Left => exit::INTERRUPTED,
    };
    Ok(ExitCode::from(code))
}

/// How a UAV's time in a run ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Outcome {
    /// Shut down before it had joined.
    Interrupted,
    /// The run ended (before or after the join).
    RunOver,
    /// The orchestrator's process is gone.
    OrchestratorDied,
    /// Shut down after the join: it left the roster.
    Left,
}

/// Joins run `plan.namespace` as UAV `plan.id` (its own observe service and
/// inbox, the announcement, the orchestrator's verdict), then answers its
/// requests with `readings` until `shutdown` (then it leaves), the end of
/// the run or the orchestrator's death. Errors before the join are the
/// user's (exit code 2), after it the run's (exit code 1).
// Long: the node, services and ports in one scope, created in order and dropped in reverse after the serve loop that borrows them, then the end's report.
pub fn attend(
    plan: &Plan,
    shutdown: &ShutdownSignal,
    readings: &mut dyn Readings,
    wait: WaitMode,
) -> anyhow::Result<Outcome> {
    let config = ipc::config(&plan.namespace, Role::Peer)?;
    if !run_exists(&plan.namespace)? {
        return Err(plan.no_orchestrator());
    }

    let node = ipc::node(&config, &format!("uav-{}", plan.id))?;
    // A standard inbox is the socket path's, wherever the run's is.
    let path = match plan.inbox() {
        InboxKind::Standard => ipc::WakePath::SocketEvent,
        InboxKind::RunPath => ipc::Wakes::detect(&config)?,
    };
    let wakes = ipc::Wakes::new(path, &config, &format!("uav-{}", plan.id))?;
    let capacity = Capacity::new(1)?;
    let not_found = |e: ipc::IpcError| {
        if e.kind == IpcErrorKind::NotFound {
            plan.no_orchestrator()
        } else {
            e.into()
        }
    };
    let roster = ipc::roster_service(&node, capacity, Open::Existing).map_err(not_found)?;
    let orchestrator_inbox = wakes
        .orchestrator_inbox(&node, capacity, Open::Existing)
        .map_err(not_found)?;
    let client = roster
        .client_builder()
        .create()
        .map_err(|e| ipc::IpcError::from_iox("creating the roster client", e))?;
    let notifier = orchestrator_inbox.bell()?;

    let taken = |e: ipc::IpcError| {
        if e.kind == IpcErrorKind::AlreadyExists {
            anyhow::anyhow!(
                "UAV id {} is already attached to run {} (pick another --id)",
                plan.id,
                plan.namespace
            )
        } else {
            e.into()
        }
    };
    let observe = ipc::uav_observe_service(&node, plan.id, Open::Create).map_err(taken)?;
    let inbox = wakes
        .uav_inbox(&node, plan.id, plan.inbox(), Open::Create)
        .map_err(taken)?;
    let server = ipc::batch::observe_server(&observe)?;
    let listener = inbox.listener()?;
    let waitset = ipc::waitset()?;
    let waiter = Waiter::new(&waitset, &listener, &inbox)?;

    let reply = match join(plan, &waiter, &listener, shutdown, &client, &notifier)? {
        Joined::Accepted(reply) => *reply,
        Joined::Interrupted => {
            log::info!("uav-swarm[{}]: interrupted before joining", plan.id);
            return Ok(Outcome::Interrupted);
        }
        Joined::RunOver => {
            log::info!("uav-swarm[{}]: the run ended before joining", plan.id);
            return Ok(Outcome::RunOver);
        }
    };
    let orchestrator_pid = reply.orchestrator_pid;
    log::info!(
        "uav-swarm[{}]: joined run {} (orchestrator pid {orchestrator_pid}), {}",
        plan.id,
        plan.namespace,
        match plan.source {
            ipc::GRID_SENSOR => format!("patrol {}", describe_patrol(&reply.patrol)),
            k => format!("declared source {k} of the run's sources file"),
        }
    );

    if let Err(err) = readings.joined(plan, &reply) {
        // Joined but unable to serve: tell the orchestrator first.
        leave(plan, &waiter, &listener, None, &client, &notifier, None);
        return Err(err);
    }
    let mut observer = Observer::new(plan, &server, &notifier, readings);
    let Ok(watch) = PidWatch::new(orchestrator_pid) else {
        log::error!("uav-swarm[{}]: orchestrator exited; leaving", plan.id);
        return Ok(Outcome::OrchestratorDied);
    };

    // From here on an error is the run's, not the user's (exit code 1).
    let end =
        serve(&waiter, &listener, shutdown, &watch, &mut observer, wait).map_err(exit::failed)?;
    match end {
        End::OrchestratorDied => {
            log::error!("uav-swarm[{}]: orchestrator exited; leaving", plan.id);
            Ok(Outcome::OrchestratorDied)
        }
        End::RunOver => {
            log::info!(
                "uav-swarm[{}]: run {} is over; leaving after {} readings",
                plan.id,
                plan.namespace,
                observer.answered
            );
            Ok(Outcome::RunOver)
        }
        End::Signal => {
            leave(
                plan,
                &waiter,
                &listener,
                Some(&watch),
                &client,
                &notifier,
                Some(&mut observer),
            );
            log::info!(
                "uav-swarm[{}]: left run {} after {} readings",
                plan.id,
                plan.namespace,
                observer.answered
            );
            Ok(Outcome::Left)
        }
    }
}

/// The wake-up ids drained from the inbox.
#[derive(Default)]
struct Wakes {
    shutdown: bool,
    /// Activations drained.
    events: u64,
}

/// Drains the inbox until it is empty (`ipc::wake::inbox::drain`): after
/// every wait, woken or not, so that a stuck wake-up state is reset.
fn drain(listener: &Listener) -> anyhow::Result<Wakes> {
    let mut wakes = Wakes::default();
    wakes.events = ipc::wake::inbox::drain(listener, |id| {
        // `Wake::Reply` needs no action: the reply is read from the
        // pending response after every wake-up.
        if id == Wake::Shutdown.id() {
            wakes.shutdown = true;
        }
    })?;
    Ok(wakes)
}

/// Sends one announcement.
fn send_announce(client: &Client, announce: Announce) -> anyhow::Result<Pending> {
    let request = client
        .loan_uninit()
        .map_err(|e| ipc::IpcError::from_iox("loaning an announcement", e))?;
    request
        .write_payload(announce)
        .send()
        .map_err(|e| ipc::IpcError::from_iox("sending an announcement", e).into())
}

enum Joined {
    Accepted(Box<AnnounceReply>),
    Interrupted,
    RunOver,
}

/// Announces the UAV and waits for the orchestrator's verdict.
///
/// An announcement that reached no server is lost, so it is sent again; one
/// that reached the server is never sent twice (that would be a duplicate
/// join), only its wake-up is repeated until a listener got it.
fn join(
    plan: &Plan,
    waiter: &Waiter<'_>,
    listener: &Listener,
    shutdown: &ShutdownSignal,
    client: &Client,
    notifier: &Notifier,
) -> anyhow::Result<Joined> {
    let _stop_guard = waiter.watch(shutdown.attachment())?;
    let deadline = Instant::now() + JOIN_TIMEOUT;
    let mut pending: Option<Pending> = None;
    let mut woken = false;
    loop {
        if pending.is_none() {
            let sent = send_announce(client, plan.announce(AnnounceKind::Join))?;
            if sent.number_of_server_connections() > 0 {
                pending = Some(sent);
            }
        }
        if pending.is_some() && !woken {
            woken = notifier.ring(Wake::Announce)? > 0;
        }
        let now = Instant::now();
        if now >= deadline {
            if pending.is_none() {
                bail!(
                    "run {} has a roster service but no orchestrator serves it (is the orchestrator still starting, or did it die?)",
                    plan.namespace
                );
            }
            bail!(
                "the orchestrator of run {} did not answer the join within {} s",
                plan.namespace,
                JOIN_TIMEOUT.as_secs()
            );
        }
        let left = deadline - now;
        let timeout = if pending.is_some() && woken {
            left
        } else {
            left.min(RETRY_INTERVAL)
        };
        waiter.wait(Some(timeout))?;
        if shutdown.requested() {
            return Ok(Joined::Interrupted);
        }
        let wakes = drain(listener)?;
        if let Some(p) = &pending {
            let response = p
                .receive()
                .map_err(|e| ipc::IpcError::from_iox("receiving the join reply", e))?;
            if let Some(response) = response {
                let reply = *response.payload();
                return check_join_reply(plan, reply).map(|r| Joined::Accepted(Box::new(r)));
            }
        }
        if wakes.shutdown {
            return Ok(Joined::RunOver);
        }
    }
}

fn check_join_reply(plan: &Plan, reply: AnnounceReply) -> anyhow::Result<AnnounceReply> {
    let (id, ns) = (plan.id, &plan.namespace);
    let status = AnnounceStatus::from_code(reply.status)?;
    match status {
        AnnounceStatus::Accepted => Ok(reply),
        AnnounceStatus::DuplicateId => {
            bail!("UAV id {id} is already attached to run {ns} (pick another --id)")
        }
        AnnounceStatus::SwarmFull => bail!("the swarm of run {ns} is full: UAV {id} was refused"),
        AnnounceStatus::BadPatrol => bail!(
            "run {ns} refused UAV {id}'s patrol {}: it does not fit the map or names an unknown ring (see the orchestrator's log)",
            describe_patrol(&plan.patrol)
        ),
        AnnounceStatus::BadSensor => bail!(
            "run {ns} refused UAV {id}'s sensor or cost (fov {}, hit {}, in-view-other {}, cost {}; see the orchestrator's log)",
            plan.sensor.fov,
            plan.sensor.hit,
            plan.sensor.in_view_other,
            plan.cost
        ),
        AnnounceStatus::WrongSource => bail!(
            "run {ns} refused UAV {id}: {} (see the orchestrator's log for why)",
            if plan.source == ipc::GRID_SENSOR {
                "the run is a model file's: serve one of its declared sources with --pomdp, --sources and --source NAME"
            } else {
                "the run is a grid scenario's, or its --pomdp and --sources are not the files this UAV read"
            }
        ),
        AnnounceStatus::SelectionCap => bail!(
            "run {ns} refused UAV {id} (cost {}, fov {}): the run's policy takes or searches sets whole, and with this UAV the sets its budget affords would pass the selection caps (see the orchestrator's log); a costlier UAV or a smaller view fits, or a greedy policy",
            plan.cost,
            plan.sensor.fov
        ),
        // Statuses added to the wire later (e.g. the orchestrator could not
        // reach the UAV's services).
        #[allow(unreachable_patterns)]
        other => bail!("run {ns} refused UAV {id}: {other:?} (see the orchestrator's log)"),
    }
}

/// Answers observe requests.
struct Observer<'a> {
    id: u32,
    server: &'a Server,
    notifier: &'a Notifier,
    readings: &'a mut dyn Readings,
    answered: u64,
    received: u64,
    die_on_request: Option<u64>,
    /// `--garbage-on-request`: the N-th request's replies carry garbage.
    garbage_on_request: Option<u64>,
    /// `--drop-wakeups`: every Nth reply goes without its wake-up.
    drop_wakeups: Option<u64>,
    /// What this process's waits saw (its lost wake-ups go to the
    /// orchestrator with every reading).
    wakes: ipc::wake::inbox::WakeStats,
}

impl<'a> Observer<'a> {
    fn new(
        plan: &Plan,
        server: &'a Server,
        notifier: &'a Notifier,
        readings: &'a mut dyn Readings,
    ) -> Observer<'a> {
        Observer {
            id: plan.id,
            server,
            notifier,
            readings,
            answered: 0,
            received: 0,
            die_on_request: plan.die_on_request,
            garbage_on_request: plan.garbage_on_request,
            drop_wakeups: plan.drop_wakeups,
            wakes: ipc::wake::inbox::WakeStats::default(),
        }
    }

    /// Answers every request that has arrived, then wakes the orchestrator
    /// once if anything was sent. A request carries one entry per episode
    /// that asks this UAV; the reply carries one reading per entry
    /// answered. An entry that cannot be answered is logged and left out
    /// (the orchestrator counts its reading missing); a request none of
    /// whose entries can be answered gets no reply.
    fn answer_pending(&mut self) -> anyhow::Result<()> {
        let mut sent = 0u64;
        let mut replies = Vec::new();
        while let Some(active) = self
            .server
            .receive()
            .map_err(|e| ipc::IpcError::from_iox("receiving an observe request", e))?
        {
            self.received += 1;
            if self.die_on_request == Some(self.received) {
                // Fault injection (`--die-on-request`): a UAV lost mid-step.
                let _ = ipc::os::send_signal(std::process::id(), libc::SIGKILL);
            }
            replies.clear();
            // Fault injection (`--garbage-on-request`): a reading no
            // source has.
            let garbage = self.garbage_on_request == Some(self.received);
            for request in active.payload() {
                if let Some(reading) = self.reading(request) {
                    let reading = if garbage { u32::MAX } else { reading };
                    replies.push(ObserveReply {
                        episode: request.episode,
                        step: request.step,
                        uav_id: self.id,
                        reading,
                        lost_wakeups: self.wakes.lost_wakeups_recovered,
                    });
                }
            }
            if replies.is_empty() {
                // Nothing to say: no reply, as for a lost UAV (the
                // orchestrator's deadline decides).
                continue;
            }
            match ipc::batch::respond(&active, &replies) {
                Ok(()) => sent += 1,
                Err(e) => log::warn!(
                    "uav-swarm[{}]: could not reply to {} request(s): {e}",
                    self.id,
                    active.payload().len()
                ),
            }
        }
        if sent > 0 {
            self.answered += sent;
            let dropped = self
                .drop_wakeups
                .is_some_and(|n| self.answered.is_multiple_of(n));
            if !dropped {
                self.notifier.ring(Wake::Reading)?;
            }
        }
        Ok(())
    }

    /// The reading for one request, or `None` (logged) if there is none.
    fn reading(&mut self, request: &ObserveRequest) -> Option<u32> {
        match self.readings.reading(request) {
            Ok(reading) => Some(reading),
            Err(why) => {
                log::warn!(
                    "uav-swarm[{}]: ignoring the request of episode {} step {}: {why}",
                    self.id,
                    request.episode,
                    request.step
                );
                None
            }
        }
    }
}

enum End {
    /// SIGINT or SIGTERM: leave.
    Signal,
    /// The orchestrator sent `Wake::Shutdown`.
    RunOver,
    /// The orchestrator's process is gone.
    OrchestratorDied,
}

/// The main loop: block, drain, answer.
fn serve(
    waiter: &Waiter<'_>,
    listener: &Listener,
    shutdown: &ShutdownSignal,
    watch: &PidWatch,
    observer: &mut Observer<'_>,
    wait: WaitMode,
) -> anyhow::Result<End> {
    let _stop_guard = waiter.watch(shutdown.attachment())?;
    let _watch_guard = waiter.watch(watch.attachment())?;
    // Requests may have arrived while the join reply was awaited (and their
    // wake-ups drained with it).
    observer.answer_pending()?;
    // Requests found by spinning since the inbox was last drained: the
    // wake-ups stay pending meanwhile (and spare the orchestrator their
    // syscalls); every DRAIN_EVERY, the spinner does not spin and the
    // blocking path below drains them and sees a shutdown.
    let mut spinner = Spinner::new(wait);
    loop {
        let server = observer.server;
        let found = spinner.spin(None, || {
            server
                .has_requests()
                .map(|ready| ready.then_some(()))
                .map_err(|e| ipc::IpcError::from_iox("looking for observe requests", e))
        })?;
        if found.is_some() {
            observer.answer_pending()?;
            if shutdown.requested() {
                return Ok(End::Signal);
            }
            continue;
        }
        spinner.drained();
        let mut told_to_stop = false;
        let woke = waiter.wait_with(None, |id| told_to_stop |= id == Wake::Shutdown.id())?;
        let waited = woke.waited;
        let mut wakes = drain(listener)?;
        wakes.shutdown |= told_to_stop;
        if !waited.woken() {
            let ready = observer.server.has_requests().unwrap_or(false);
            if observer.wakes.record(woke, wakes.events, ready) {
                log::warn!(
                    "uav-swarm[{}]: recovered a lost wake-up ({} so far)",
                    observer.id,
                    observer.wakes.lost_wakeups_recovered
                );
            }
        }
        if wakes.shutdown {
            observer.answer_pending()?;
            return Ok(End::RunOver);
        }
        // A watched descriptor, or a re-check: the pidfd is looked at then
        // (one syscall, not one per request).
        if (woke.watched || !waited.woken()) && watch.has_exited() {
            return Ok(End::OrchestratorDied);
        }
        observer.answer_pending()?;
        if shutdown.requested() {
            return Ok(End::Signal);
        }
    }
}

/// Announces the leave and waits at most [`LEAVE_TIMEOUT`] for the
/// acknowledgement, answering requests meanwhile. Best effort: problems are
/// logged, not returned.
fn leave(
    plan: &Plan,
    waiter: &Waiter<'_>,
    listener: &Listener,
    watch: Option<&PidWatch>,
    client: &Client,
    notifier: &Notifier,
    mut observer: Option<&mut Observer<'_>>,
) {
    if let Err(err) = try_leave(
        plan,
        waiter,
        listener,
        watch,
        client,
        notifier,
        &mut observer,
    ) {
        log::warn!("uav-swarm[{}]: leaving: {err:#}", plan.id);
    }
}

fn try_leave(
    plan: &Plan,
    waiter: &Waiter<'_>,
    listener: &Listener,
    watch: Option<&PidWatch>,
    client: &Client,
    notifier: &Notifier,
    observer: &mut Option<&mut Observer<'_>>,
) -> anyhow::Result<()> {
    if let Some(observer) = observer.as_deref_mut() {
        observer.answer_pending()?;
    }
    let pending = send_announce(client, plan.announce(AnnounceKind::Leave))?;
    if pending.number_of_server_connections() == 0 {
        bail!("no orchestrator received the leave");
    }
    let mut woken = notifier.ring(Wake::Announce)? > 0;
    // The shutdown eventfd stays readable: only the inbox and the
    // orchestrator's pidfd are watched now.
    let _watch_guard = match watch {
        Some(w) => Some(waiter.watch(w.attachment())?),
        None => None,
    };
    let deadline = Instant::now() + LEAVE_TIMEOUT;
    loop {
        if let Some(response) = pending
            .receive()
            .map_err(|e| ipc::IpcError::from_iox("receiving the leave reply", e))?
        {
            let status = AnnounceStatus::from_code(response.payload().status)?;
            if status != AnnounceStatus::Accepted {
                bail!("the orchestrator answered the leave with {status:?}");
            }
            return Ok(());
        }
        let now = Instant::now();
        if now >= deadline {
            bail!(
                "no acknowledgement within {} s; leaving anyway",
                LEAVE_TIMEOUT.as_secs()
            );
        }
        let timeout = if woken {
            deadline - now
        } else {
            (deadline - now).min(RETRY_INTERVAL)
        };
        let woke = waiter.wait(Some(timeout))?;
        drain(listener)?;
        if woke.watched && watch.is_some_and(PidWatch::has_exited) {
            bail!("the orchestrator exited before acknowledging");
        }
        if let Some(observer) = observer.as_deref_mut() {
            observer.answer_pending()?;
        }
        if !woken {
            woken = notifier.ring(Wake::Announce)? > 0;
        }
    }
}
