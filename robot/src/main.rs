//! The robot process: it plans with PBVI, then, step by step, acts on its
//! belief, folds in its own reading (equation 1), chooses which UAVs to ask
//! with its perception policy and folds in their readings (equation 4).
//!
//! It knows the UAVs only from what they announce at runtime (the roster the
//! orchestrator publishes), and it talks only to the orchestrator, over
//! iceoryx2 (see `shared::ipc`).

use std::collections::{BTreeMap, HashMap};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use shared::episode::{self, Robot};
use shared::exit;
use shared::grid::{self, GridWorld};
use shared::ipc::inbox::{self, WakeStats};
use shared::ipc::os::{PidWatch, ShutdownSignal};
use shared::ipc::wait::{Spinner, WaitMode};
use shared::ipc::{
    self, BeliefSnapshot, Capacity, IpcErrorKind, Namespace, Open, OrchestratorReply, ReplyKind,
    RequestKind, RobotRequest, RosterChange, RosterEntry, Wake,
};
use shared::limits::MAX_UAVS_PER_REQUEST;
use shared::pbvi::Policy;
use shared::scenario::{Scenario, UavSensor};
use shared::select::{Candidate, SelectionPolicy};
use shared::source::Source;

/// The robot of a run: plans, then follows the orchestrator's steps.
#[derive(Debug, clap::Parser)]
#[command(name = "robot", version, about)]
struct Cli {
    /// The run to join (its iceoryx2 namespace).
    #[arg(long, default_value = ipc::DEFAULT_NAMESPACE)]
    namespace: String,
    /// Scenario file (TOML); default: the paper's experiment. Must be the
    /// orchestrator's.
    #[arg(long, value_name = "FILE")]
    scenario: Option<PathBuf>,
    /// Perception policy: none, random-K, greedy, greedy-beta=B, lazy,
    /// lazy-beta=B, optimal.
    #[arg(long, default_value = "greedy")]
    policy: SelectionPolicy,
    /// Load the PBVI policy from FILE if it exists (and was computed for this
    /// scenario), else compute it and save it there.
    #[arg(long, value_name = "FILE")]
    policy_file: Option<PathBuf>,
    /// Also compute the optimal subset's mutual information at every step
    /// (exact, by branch and bound) and report it with each perception request, so that a
    /// run measures the greedy / optimal ratio. Costs time; for experiments.
    #[arg(long)]
    audit_optimal: bool,
    /// Seconds to wait for the orchestrator's replies before giving up.
    #[arg(long, default_value_t = 60.0)]
    reply_timeout: f64,
    /// How to wait for a reply: blocking (the WaitSet), busy-poll or
    /// spin-then-block[=DURATION].
    #[arg(long, default_value = "blocking")]
    wait: WaitMode,
    /// Record every step's phases (action round trip, selection, perception
    /// round trip, belief updates) and write them to FILE when the run ends
    /// (for `orchestrator bench`).
    #[arg(long, value_name = "FILE", hide = true)]
    phase_times: Option<PathBuf>,
    /// Fault injection: send every Nth request without its wake-up event (a
    /// lost wake-up), to show that the run recovers and counts it.
    #[arg(long, value_name = "N", hide = true, value_parser = clap::value_parser!(u64).range(1..))]
    drop_wakeups: Option<u64>,
}

fn main() -> ExitCode {
    let cli = match shared::exit::parse_command_line::<Cli>("robot") {
        Ok(cli) => cli,
        Err(code) => return code,
    };
    match run(cli) {
        Ok(code) => code,
        Err(err) => {
            shared::log_line!("robot: error: {err:#}");
            exit::code(&err)
        }
    }
}

fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    let shutdown = ShutdownSignal::install().context("installing the signal handler")?;
    let namespace = Namespace::new(&cli.namespace)?;
    if !(cli.reply_timeout.is_finite() && cli.reply_timeout > 0.0) {
        bail!("--reply-timeout must be a positive number of seconds");
    }
    let scenario = match &cli.scenario {
        Some(path) => Scenario::load(path)?,
        None => Scenario::paper(),
    };
    let grid = GridWorld::new(&scenario)?;
    let Some(policy) = plan(&grid, cli.policy_file.as_deref(), &shutdown)? else {
        shared::log_line!("robot: interrupted while planning");
        return Ok(ExitCode::from(exit::INTERRUPTED));
    };
    let ports = Ports::open(&namespace)?;
    let waitset = ipc::waitset()?;
    let _inbox_guard = waitset
        .attach_notification(&ports.listener)
        .map_err(|e| ipc::IpcError::from_iox("attaching the inbox", e))?;
    let _shutdown_guard = waitset
        .attach_notification(shutdown.attachment())
        .map_err(|e| ipc::IpcError::from_iox("attaching the shutdown signal", e))?;
    let mut link = Link {
        ports: &ports,
        waitset: &waitset,
        shutdown: &shutdown,
        timeout: Duration::from_secs_f64(cli.reply_timeout),
        roster_epoch: 0,
        uavs: BTreeMap::new(),
        sources: HashMap::new(),
        last_entropy: f64::NAN,
        audit_optimal: cli.audit_optimal,
        audit_failed: false,
        spinner: std::cell::Cell::new(Spinner::new(cli.wait)),
        wakes: std::cell::Cell::new(WakeStats::default()),
        drop_wakeups: cli.drop_wakeups,
        sent: std::cell::Cell::new(0),
        phases: cli.phase_times.as_ref().map(|_| Vec::new()),
        current: StepPhases::default(),
    };
    let outcome = link.follow(&grid, &policy, cli.policy);
    if let (Some(path), Some(phases)) = (&cli.phase_times, &link.phases) {
        write_phases(path, phases)?;
    }
    match outcome {
        Ok(End::Shutdown) => Ok(ExitCode::SUCCESS),
        Ok(End::Interrupted) => {
            link.bye();
            shared::log_line!("robot: interrupted");
            Ok(ExitCode::from(exit::INTERRUPTED))
        }
        Ok(End::OrchestratorGone) => {
            shared::log_line!("robot: the orchestrator exited; leaving");
            Ok(ExitCode::from(exit::FAILED))
        }
        Err(e) => {
            link.bye();
            Err(e)
        }
    }
}

/// Computes (or loads) the PBVI policy in a worker thread, so that Ctrl-C is
/// honoured within a few milliseconds even while planning. `None` if
/// interrupted.
fn plan(
    grid: &GridWorld,
    policy_file: Option<&std::path::Path>,
    shutdown: &ShutdownSignal,
) -> anyhow::Result<Option<Policy>> {
    if let Some(path) = policy_file
        && path.exists()
    {
        let policy = Policy::load_from_path(path, grid.pomdp())?;
        shared::log_line!("robot: loaded the policy from {}", path.display());
        return Ok(Some(policy));
    }
    let started = Instant::now();
    let worker_grid = grid.clone();
    let worker = std::thread::spawn(move || episode::plan(&worker_grid));
    while !worker.is_finished() {
        if shutdown.requested() {
            // The worker holds no IPC resources; the process exits now.
            return Ok(None);
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let solution = worker
        .join()
        .map_err(|_| anyhow::anyhow!("the planner thread panicked"))?
        .context("planning with PBVI")?;
    shared::log_line!(
        "robot: planned in {:.1} ms ({} iterations, {} alpha vectors)",
        started.elapsed().as_secs_f64() * 1e3,
        solution.iterations,
        solution.policy.alpha_vectors().len()
    );
    if let Some(path) = policy_file {
        solution.policy.save_to_path(path)?;
        shared::log_line!("robot: saved the policy to {}", path.display());
    }
    Ok(Some(solution.policy))
}

/// Why the robot stopped following the run.
enum End {
    /// The orchestrator ended the run.
    Shutdown,
    /// Ctrl-C / SIGTERM.
    Interrupted,
    /// The orchestrator's process is gone.
    OrchestratorGone,
}

/// A UAV as announced.
struct KnownUav {
    cost: f64,
    sensor: UavSensor,
    patrol: ipc::PatrolWire,
}

/// The robot's iceoryx2 ports.
struct Ports {
    _node: ipc::RunNode,
    client: ipc::Client<RobotRequest, OrchestratorReply>,
    listener: ipc::Listener,
    notifier: ipc::Notifier,
    roster: ipc::Subscriber<RosterEntry>,
    /// The live view's belief stream, if the orchestrator watches.
    belief: Option<ipc::Publisher<BeliefSnapshot>>,
}

impl Ports {
    fn open(namespace: &Namespace) -> anyhow::Result<Ports> {
        let config = ipc::config(namespace, ipc::Role::Peer)?;
        // Look before creating a node: a node leaves the namespace's node
        // counter file in /dev/shm, which a robot without a run must not.
        let control_name = ipc::service_name(ipc::CONTROL)?;
        let exists = <ipc::Transport as iceoryx2::prelude::Service>::does_exist(
            &control_name,
            &config,
            iceoryx2::prelude::MessagingPattern::RequestResponse,
        )
        .map_err(|e| ipc::IpcError::from_iox("looking for the control service", e))?;
        if !exists {
            bail!(
                "no orchestrator is running in namespace {namespace}: start one with `orchestrator run --namespace {namespace}`"
            );
        }
        let node = ipc::node(&config, "robot")?;
        let capacity = Capacity::new(1)?;
        let control = ipc::control_service(&node, capacity, Open::Existing).map_err(|e| {
            if e.kind == IpcErrorKind::NotFound {
                anyhow::anyhow!(
                    "no orchestrator is running in namespace {namespace}: start one with `orchestrator run --namespace {namespace}`"
                )
            } else {
                e.into()
            }
        })?;
        let client = control
            .client_builder()
            .create()
            .map_err(|e| ipc::IpcError::from_iox("creating the control client", e))?;
        let inbox = ipc::robot_inbox_service(&node, capacity, Open::Existing)?;
        let listener = inbox
            .listener_builder()
            .create()
            .map_err(|e| ipc::IpcError::from_iox("creating the robot's listener", e))?;
        let orchestrator_inbox = ipc::orchestrator_inbox_service(&node, capacity, Open::Existing)?;
        let notifier = orchestrator_inbox
            .notifier_builder()
            .create()
            .map_err(|e| ipc::IpcError::from_iox("creating the orchestrator notifier", e))?;
        let roster = ipc::roster_updates_service(&node, capacity, Open::Existing)?
            .subscriber_builder()
            .create()
            .map_err(|e| ipc::IpcError::from_iox("subscribing to the roster", e))?;
        // The orchestrator creates the belief stream only when it watches.
        let belief = match ipc::robot_belief_service(&node, capacity, Open::Existing) {
            Ok(service) => Some(
                service
                    .publisher_builder()
                    .create()
                    .map_err(|e| ipc::IpcError::from_iox("creating the belief publisher", e))?,
            ),
            Err(e) if e.kind == IpcErrorKind::NotFound => None,
            Err(e) => return Err(e.into()),
        };
        Ok(Ports {
            _node: node,
            client,
            listener,
            notifier,
            roster,
            belief,
        })
    }
}

/// The robot's side of the run: its ports and what it knows.
struct Link<'a> {
    ports: &'a Ports,
    waitset: &'a ipc::RunWaitSet,
    shutdown: &'a ShutdownSignal,
    timeout: Duration,
    roster_epoch: u64,
    uavs: BTreeMap<u32, KnownUav>,
    sources: HashMap<SourceKey, Source>,
    last_entropy: f64,
    audit_optimal: bool,
    /// Set once the audit could not run (said once, then skipped).
    audit_failed: bool,
    /// How to wait for replies (`--wait`), and the replies found by spinning
    /// since the inbox was last drained.
    spinner: std::cell::Cell<Spinner>,
    /// What the robot's waits saw (its lost wake-ups go to the orchestrator
    /// with every request).
    wakes: std::cell::Cell<WakeStats>,
    /// `--drop-wakeups`: every Nth request goes without its wake-up.
    drop_wakeups: Option<u64>,
    /// Requests sent so far.
    sent: std::cell::Cell<u64>,
    /// Every step's phases, if recorded (`--phase-times`).
    phases: Option<Vec<StepPhases>>,
    /// The current step's phases.
    current: StepPhases,
}

/// After this long without a reply the robot logs what it waits for.
const WATCHDOG: Duration = Duration::from_secs(3);

/// One step's phases, in nanoseconds (`--phase-times`).
#[derive(Clone, Copy, Debug, Default)]
struct StepPhases {
    /// `Act` sent to `Moved` received.
    act: u64,
    /// Choosing the UAVs (candidates, the policy, the request).
    select: u64,
    /// `Perceive` sent to `Readings` received (0 if nobody was asked).
    perceive: u64,
    /// Equation (1), the roster, equation (4) and the entropy.
    update: u64,
    /// `Act` sent to the end of the step's updates.
    step: u64,
    /// From this step's `Act` to the next one's (0 for the last step).
    period: u64,
    /// UAVs asked.
    asked: u32,
}

fn nanos(d: Duration) -> u64 {
    u64::try_from(d.as_nanos()).unwrap_or(u64::MAX)
}

/// Writes the recorded phases, one step a line.
fn write_phases(path: &std::path::Path, phases: &[StepPhases]) -> anyhow::Result<()> {
    use std::io::Write;
    let file = std::fs::File::create(path)
        .with_context(|| format!("creating the phase-times file {}", path.display()))?;
    let mut out = std::io::BufWriter::new(file);
    let mut write = || -> std::io::Result<()> {
        writeln!(
            out,
            "# act_ns select_ns perceive_ns update_ns step_ns period_ns asked"
        )?;
        for p in phases {
            writeln!(
                out,
                "{} {} {} {} {} {} {}",
                p.act, p.select, p.perceive, p.update, p.step, p.period, p.asked
            )?;
        }
        out.flush()
    };
    write().with_context(|| format!("writing the phase-times file {}", path.display()))
}

impl Link<'_> {
    /// Sends `request` and blocks until its reply, Ctrl-C, the orchestrator's
    /// death or the timeout.
    fn exchange(
        &self,
        mut request: RobotRequest,
        orchestrator: Option<&PidWatch>,
    ) -> anyhow::Result<Result<OrchestratorReply, End>> {
        request.lost_wakeups = self.wakes.get().lost_wakeups_recovered;
        request.pid = std::process::id();
        let pending = self
            .ports
            .client
            .loan_uninit()
            .map_err(|e| ipc::IpcError::from_iox("loaning a request", e))?
            .write_payload(request)
            .send()
            .map_err(|e| ipc::IpcError::from_iox("sending a request", e))?;
        self.sent.set(self.sent.get() + 1);
        let dropped = self
            .drop_wakeups
            .is_some_and(|n| self.sent.get().is_multiple_of(n));
        if !dropped {
            ipc::wake(&self.ports.notifier, Wake::RobotRequest)?;
        }
        let receive = || {
            pending
                .receive()
                .map(|reply| reply.map(|r| *r))
                .map_err(|e| ipc::IpcError::from_iox("receiving a reply", e))
        };
        let mut spinner = self.spinner.get();
        if let Some(reply) = spinner.spin(None, receive)? {
            // A spinning receiver leaves the wake-up pending (which spares
            // the orchestrator the syscall); drained every DRAIN_EVERY.
            let drain_due = spinner.drain_due();
            self.spinner.set(spinner);
            if drain_due {
                inbox::drain(&self.ports.listener, |_| {})?;
            }
            return Ok(Ok(reply));
        }
        let sent = Instant::now();
        let deadline = sent + self.timeout;
        // The orchestrator's pidfd is checked only after a wait without a
        // reply (its death wakes the WaitSet): one syscall fewer a request.
        let mut woken = false;
        let mut reported = false;
        loop {
            if let Some(reply) = receive()? {
                return Ok(Ok(reply));
            }
            if self.shutdown.requested() {
                return Ok(Err(End::Interrupted));
            }
            if woken && orchestrator.is_some_and(PidWatch::has_exited) {
                return Ok(Err(End::OrchestratorGone));
            }
            let now = Instant::now();
            if now >= deadline {
                bail!(
                    "no reply from the orchestrator within {:.0} s: {}",
                    self.timeout.as_secs_f64(),
                    self.describe_wait(&request, sent, orchestrator)
                );
            }
            if !reported && now.duration_since(sent) >= WATCHDOG {
                reported = true;
                shared::log_line!(
                    "robot: watchdog: no reply for {:.1} s: {}",
                    now.duration_since(sent).as_secs_f64(),
                    self.describe_wait(&request, sent, orchestrator)
                );
            }
            // Bounded (RECHECK): a lost wake-up costs one re-check.
            let waited = inbox::wait_bounded(self.waitset, Some(deadline - now), |_| {})?;
            let events = inbox::drain(&self.ports.listener, |_| {})?;
            if !waited.woken() {
                let mut wakes = self.wakes.get();
                if wakes.record(waited, events, pending.has_response()) {
                    shared::log_line!(
                        "robot: recovered a lost wake-up ({} so far)",
                        wakes.lost_wakeups_recovered
                    );
                }
                self.wakes.set(wakes);
            }
            woken = true;
        }
    }

    /// What an unanswered request waits for (the watchdog's and the
    /// timeout's message).
    fn describe_wait(
        &self,
        request: &RobotRequest,
        sent: Instant,
        orchestrator: Option<&PidWatch>,
    ) -> String {
        let kind = match RequestKind::from_code(request.kind) {
            Ok(RequestKind::Hello) => "Hello",
            Ok(RequestKind::Act) => "Act",
            Ok(RequestKind::Perceive) => "Perceive",
            Ok(RequestKind::Bye) => "Bye",
            Err(_) => "an unknown request",
        };
        let orchestrator = match orchestrator {
            Some(w) if w.has_exited() => format!("the orchestrator (pid {}) has exited", w.pid()),
            Some(w) => format!("the orchestrator (pid {}) is alive", w.pid()),
            None => "the orchestrator is not known yet".to_string(),
        };
        format!(
            "waiting for the reply to {kind} for episode {} step {} (sent {:.1} s ago); {orchestrator}; lost wake-ups recovered by the robot: {}",
            request.episode,
            request.step,
            sent.elapsed().as_secs_f64(),
            self.wakes.get().lost_wakeups_recovered
        )
    }

    /// Best-effort goodbye (Ctrl-C, errors): the orchestrator ends the run.
    fn bye(&self) {
        let mut request = RobotRequest::new(RequestKind::Bye);
        request.entropy = self.last_entropy;
        request.lost_wakeups = self.wakes.get().lost_wakeups_recovered;
        if let Ok(sample) = self.ports.client.loan_uninit()
            && sample.write_payload(request).send().is_ok()
        {
            let _ = ipc::wake(&self.ports.notifier, Wake::RobotRequest);
        }
    }

    /// Reads roster entries up to `epoch` (the robot's view of the swarm at
    /// this step).
    fn sync_roster(&mut self, epoch: u64, grid: &GridWorld) -> anyhow::Result<()> {
        let started = Instant::now();
        while self.roster_epoch < epoch {
            let Some(sample) = self
                .ports
                .roster
                .receive()
                .map_err(|e| ipc::IpcError::from_iox("reading the roster", e))?
            else {
                // Published before the reply, so it is there; allow a moment
                // for visibility, then fail loudly rather than guess.
                if started.elapsed() > Duration::from_secs(5) {
                    bail!(
                        "roster entries {}..={epoch} did not arrive",
                        self.roster_epoch + 1
                    );
                }
                std::thread::sleep(Duration::from_micros(50));
                continue;
            };
            let entry = *sample;
            if entry.epoch != self.roster_epoch + 1 {
                bail!(
                    "roster entry {} arrived, expected {}: entries were lost",
                    entry.epoch,
                    self.roster_epoch + 1
                );
            }
            self.roster_epoch = entry.epoch;
            match RosterChange::from_code(entry.change)? {
                RosterChange::Joined | RosterChange::Resumed => {
                    let sensor = entry.sensor.to_sensor();
                    if let Some(&cell) = entry.patrol.cells().first()
                        && let Err(e) =
                            grid::uav_source_on(grid.width(), grid.height(), &sensor, cell.into())
                    {
                        shared::log_line!("robot: ignoring UAV {}: {e}", entry.uav_id);
                        continue;
                    }
                    self.uavs.insert(
                        entry.uav_id,
                        KnownUav {
                            cost: entry.cost,
                            sensor,
                            patrol: entry.patrol,
                        },
                    );
                }
                RosterChange::Left | RosterChange::Died | RosterChange::Suspended => {
                    self.uavs.remove(&entry.uav_id);
                }
            }
        }
        Ok(())
    }

    /// The announced UAVs at step `t`, in increasing id: ids and sources.
    fn candidates_at(
        &mut self,
        t: u64,
        grid: &GridWorld,
    ) -> anyhow::Result<Vec<(u32, f64, SourceKey)>> {
        let mut out = Vec::with_capacity(self.uavs.len());
        for (&id, uav) in &self.uavs {
            let Some(cell) = uav.patrol.position(t) else {
                continue;
            };
            let key = (
                uav.sensor.hit.to_bits(),
                uav.sensor.in_view_other.to_bits(),
                uav.sensor.fov,
                cell,
            );
            if let std::collections::hash_map::Entry::Vacant(slot) = self.sources.entry(key) {
                slot.insert(grid::uav_source_on(
                    grid.width(),
                    grid.height(),
                    &uav.sensor,
                    cell,
                )?);
            }
            out.push((id, uav.cost, key));
        }
        Ok(out)
    }

    /// Follows the run: joins it, then plays episodes until the orchestrator
    /// says it is over. Errors before the join are the user's (exit code 2);
    /// after it, the run's (exit code 1, [`shared::exit::failed`]).
    fn follow(
        &mut self,
        grid: &GridWorld,
        policy: &Policy,
        selection: SelectionPolicy,
    ) -> anyhow::Result<End> {
        let welcome = match self.join(grid, selection)? {
            Ok(welcome) => welcome,
            Err(end) => return Ok(end),
        };
        let orchestrator = PidWatch::new(welcome.pid).context("watching the orchestrator")?;
        let _orchestrator_guard = self
            .waitset
            .attach_notification(orchestrator.attachment())
            .map_err(|e| ipc::IpcError::from_iox("attaching the orchestrator watch", e))?;
        shared::log_line!(
            "robot: joined (seed {}, budget {}, policy {selection})",
            welcome.seed,
            welcome.budget
        );
        self.steps(grid, policy, selection, &welcome, &orchestrator)
            .map_err(exit::failed)
    }

    /// Says Hello and checks the Welcome: the orchestrator accepts this
    /// robot, and its budget fits the selection cap with `selection`.
    fn join(
        &mut self,
        grid: &GridWorld,
        selection: SelectionPolicy,
    ) -> anyhow::Result<Result<OrchestratorReply, End>> {
        let mut hello = RobotRequest::new(RequestKind::Hello);
        hello.pid = std::process::id();
        hello.fingerprint = grid.pomdp().fingerprint();
        let welcome = match self.exchange(hello, None)? {
            Ok(reply) => reply,
            Err(end) => return Ok(Err(end)),
        };
        match ReplyKind::from_code(welcome.kind)? {
            ReplyKind::Welcome => {}
            ReplyKind::Shutdown => return Ok(Err(End::Shutdown)),
            _ => bail!(
                "the orchestrator refused the robot: {}",
                ipc::Refusal::from_code(welcome.refusal)?.describe()
            ),
        }
        // The orchestrator's budget with this policy must stay within the
        // selection cap (checked before the first step, never mid-run).
        if let Err(why) = grid.scenario().check_selection(&selection, welcome.budget) {
            bail!("the run's budget cannot be used with policy {selection}: {why}");
        }
        Ok(Ok(welcome))
    }

    /// The run's steps, from the Welcome's episode until the orchestrator
    /// says the run is over.
    fn steps(
        &mut self,
        grid: &GridWorld,
        policy: &Policy,
        selection: SelectionPolicy,
        welcome: &OrchestratorReply,
        orchestrator: &PidWatch,
    ) -> anyhow::Result<End> {
        let watch = Some(orchestrator);
        let seed = welcome.seed;
        let budget = welcome.budget;
        let mut episode = welcome.episode;
        let mut last_act: Option<Instant> = None;
        loop {
            let mut robot = Robot::new(grid, policy, selection, seed, episode);
            let mut t: u64 = 0;
            loop {
                let action = robot.act();
                let mut act = RobotRequest::new(RequestKind::Act);
                act.episode = episode;
                act.step = t;
                act.action = action.index() as u32;
                act.entropy = self.last_entropy;
                let act_sent = Instant::now();
                if let (Some(phases), Some(last)) = (self.phases.as_mut(), last_act)
                    && let Some(previous) = phases.last_mut()
                {
                    previous.period = nanos(act_sent - last);
                }
                last_act = Some(act_sent);
                self.current = StepPhases::default();
                let moved = match self.exchange(act, watch)? {
                    Ok(reply) => reply,
                    Err(end) => return Ok(end),
                };
                let moved_at = Instant::now();
                self.current.act = nanos(moved_at - act_sent);
                match ReplyKind::from_code(moved.kind)? {
                    ReplyKind::Moved => {}
                    ReplyKind::Shutdown => return Ok(End::Shutdown),
                    other => bail!(
                        "unexpected reply {other:?} to an action: {}",
                        ipc::Refusal::from_code(moved.refusal)?.describe()
                    ),
                }
                robot.observe_own(action, moved.own_reading as usize)?;
                self.sync_roster(moved.roster_epoch, grid)?;
                self.current.update = nanos(moved_at.elapsed());
                if let Some(end) = self.perceive(&mut robot, grid, episode, t, budget, watch)? {
                    return Ok(end);
                }
                let entropy_from = Instant::now();
                self.last_entropy = robot.belief().entropy();
                let done = Instant::now();
                self.current.update += nanos(done - entropy_from);
                self.current.step = nanos(done - act_sent);
                if let Some(phases) = self.phases.as_mut() {
                    phases.push(self.current);
                }
                self.publish_belief(&robot, episode, t + 1);
                if moved.last_step != 0 {
                    break;
                }
                t += 1;
            }
            episode += 1;
        }
    }

    /// Publishes `b_t` (the belief after all of step `t - 1`'s updates) for
    /// the live view, if the orchestrator watches (best effort: a display
    /// must never stop the run).
    fn publish_belief(&self, robot: &Robot<'_>, episode: u64, t: u64) {
        if let Some(publisher) = &self.ports.belief
            && let Ok(sample) = publisher.loan_uninit()
        {
            let belief = robot.belief();
            let snapshot = BeliefSnapshot::of(episode, t, belief.as_slice(), self.last_entropy);
            let _ = sample.write_payload(snapshot).send();
        }
    }

    /// Steps 4 and 5: choose, ask, fold in.
    fn perceive(
        &mut self,
        robot: &mut Robot<'_>,
        grid: &GridWorld,
        episode: u64,
        t: u64,
        budget: f64,
        orchestrator: Option<&PidWatch>,
    ) -> anyhow::Result<Option<End>> {
        let select_from = Instant::now();
        let listed = self.candidates_at(t, grid)?;
        let candidates: Vec<Candidate<'_>> = listed
            .iter()
            .filter_map(|(_, cost, key)| {
                self.sources.get(key).map(|source| Candidate {
                    source,
                    cost: *cost,
                })
            })
            .collect();
        let selection = robot.choose(t as usize, &candidates, budget)?;
        if selection.chosen.is_empty() {
            self.current.select = nanos(select_from.elapsed());
            return Ok(None);
        }
        let mut request = RobotRequest::new(RequestKind::Perceive);
        request.episode = episode;
        request.step = t;
        request.mutual_information = selection.mutual_information;
        if self.audit_optimal && !self.audit_failed {
            match robot.optimal_mutual_information(&candidates, budget) {
                Ok(v) => request.optimal_mutual_information = v,
                Err(e) => {
                    shared::log_line!(
                        "robot: --audit-optimal skipped from episode {episode} step {t}: {e}"
                    );
                    self.audit_failed = true;
                }
            }
        }
        if selection.chosen.len() > MAX_UAVS_PER_REQUEST {
            shared::log_line!(
                "robot: episode {episode} step {t}: the policy chose {} UAVs; a request carries at most {MAX_UAVS_PER_REQUEST}: asking the first {MAX_UAVS_PER_REQUEST}",
                selection.chosen.len()
            );
        }
        let chosen = &selection.chosen[..selection.chosen.len().min(MAX_UAVS_PER_REQUEST)];
        for (slot, &k) in request.uav_ids.iter_mut().zip(chosen) {
            *slot = listed[k].0;
        }
        request.n_uavs = chosen.len() as u32;
        let perceive_sent = Instant::now();
        self.current.select = nanos(perceive_sent - select_from);
        self.current.asked = request.n_uavs;
        let reply = match self.exchange(request, orchestrator)? {
            Ok(reply) => reply,
            Err(end) => return Ok(Some(end)),
        };
        let readings_at = Instant::now();
        self.current.perceive = nanos(readings_at - perceive_sent);
        let refusal = ipc::Refusal::from_code(reply.refusal)?;
        if refusal != ipc::Refusal::None {
            shared::log_line!(
                "robot: episode {episode} step {t}: perception request refused: {}",
                refusal.describe()
            );
            return Ok(None);
        }
        let mut readings = Vec::new();
        for (i, &k) in chosen.iter().enumerate() {
            if reply.missing[i] != 0 {
                shared::log_line!(
                    "robot: episode {episode} step {t}: UAV {} sent no reading",
                    listed[k].0
                );
                continue;
            }
            let reading = reply.readings[i] as usize;
            if reading >= grid.n_cells() {
                shared::log_line!("robot: ignoring reading {reading} off the map");
                continue;
            }
            readings.push((candidates[k].source, reading));
        }
        if let Err(e) = robot.fold_readings(readings) {
            shared::log_line!("robot: episode {episode} step {t}: readings ignored: {e}");
        }
        self.current.update += nanos(readings_at.elapsed());
        Ok(None)
    }
}

/// A UAV source's cache key: sensor bits and cell.
type SourceKey = (u64, u64, usize, usize);
