//! `orchestrator run`: the multi-process run. The orchestrator owns the
//! ground truth (true cell, step counter, rewards), the roster of attached
//! UAVs and the budget ledger; the robot and every UAV are separate
//! processes that talk to it over iceoryx2 (`shared::ipc`).
//!
//! One event loop, blocked in a WaitSet on three things: the inbox (every
//! request of the robot and the UAVs is followed by a wake-up event), the
//! Ctrl-C eventfd and an epoll set of the pidfds of the robot and every UAV.
//! Each wake-up drains the inbox and serves whatever is ready. No wait
//! trusts a single wake-up to arrive: each is bounded by
//! `shared::ipc::inbox::RECHECK`, after which the loop looks at every source
//! itself and counts work found then as a lost wake-up recovered
//! ([`stats`]); the [`watchdog`] says what a step waits for when it makes no
//! progress.

mod faults;
mod janitor;
mod report;
mod stats;
mod watchdog;

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitCode, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use iceoryx2::prelude::CallbackProgression;
use shared::episode::{StepRecord, Transition, World};
use shared::grid::{self, Action, GridWorld};
use shared::ipc::inbox::{self, WakeStats};
use shared::ipc::os::{DeathWatch, ShutdownSignal, send_signal};
use shared::ipc::wait::spin_until;
use shared::ipc::{
    self, Active, Announce, AnnounceKind, AnnounceReply, AnnounceStatus, BeliefSnapshot, Capacity,
    IpcErrorKind, Namespace, ObserveReply, ObserveRequest, Open, OrchestratorReply, PatrolKind,
    PatrolWire, Pending, Refusal, ReplyKind, RequestKind, RobotRequest, RosterChange, RosterEntry,
    SensorWire, Wake,
};
use shared::scenario::{Patrol, Scenario};
use std::io::IsTerminal;

use crate::watch;

use crate::cli::RunArgs;

use stats::ReportedTotals;
pub use stats::RunStats;
use watchdog::Watchdog;

/// The death-watch key of the robot (UAV keys are their ids).
const ROBOT_KEY: u64 = u64::MAX;

/// Wake-ups found by spinning before the inbox is drained (`--wait`).
const DRAIN_EVERY: u32 = 64;

/// How long children get to exit on their own at the end of a run.
const EXIT_GRACE: Duration = Duration::from_secs(2);

/// Runs the experiment through the processes and prints its summary.
pub fn run(args: &RunArgs) -> anyhow::Result<ExitCode> {
    let shutdown = ShutdownSignal::install().context("installing the signal handler")?;
    execute(args, &Hooks::default(), &shutdown).map(|(code, _)| code)
}

/// How a caller inside this binary (the experiment, the benchmarks) drives a
/// run; `orchestrator run` uses the defaults.
#[derive(Debug, Default)]
pub struct Hooks {
    /// No banner and no per-episode lines (the summary line stays).
    pub quiet: bool,
    /// Advanced by one at the end of every episode.
    pub progress: Option<indicatif::ProgressBar>,
    /// Append the children's stdout and stderr to this file instead of the
    /// terminal.
    pub child_log: Option<PathBuf>,
    /// Start the robot with `--audit-optimal`.
    pub audit_optimal: bool,
    /// Keep every step of every episode ([`Outcome::episodes`]).
    pub collect: bool,
}

/// One step as the orchestrator saw it.
#[derive(Clone, Debug)]
pub struct CollectedStep {
    /// The trace record (true cells, action, readings, spent, MI, entropy).
    pub record: StepRecord,
    /// The optimal subset's mutual information, if the robot audited it.
    pub optimal_mutual_information: Option<f64>,
    /// Perception requests the robot sent this step.
    pub requests: u32,
    /// How many of them were refused.
    pub refusals: u32,
}

/// One finished episode.
#[derive(Clone, Debug)]
pub struct CollectedEpisode {
    /// The episode number (its seed streams).
    pub episode: u64,
    /// Its steps, in order.
    pub steps: Vec<CollectedStep>,
    /// The discounted return.
    pub discounted_return: f64,
    /// Whether the goal was reached.
    pub reached_goal: bool,
    /// UAV readings that never came (dead or late UAVs).
    pub missing: u64,
}

/// What [`execute`] collected.
#[derive(Debug, Default)]
pub struct Outcome {
    /// Every finished episode, if [`Hooks::collect`].
    pub episodes: Vec<CollectedEpisode>,
    /// The run's reliability counters at its end.
    pub stats: RunStats,
}

/// Runs `args` through the processes: the exit code `orchestrator run`
/// would return, and what `hooks` asked to collect.
/// `shutdown` is the process's Ctrl-C signal (installed once per process).
pub fn execute(
    args: &RunArgs,
    hooks: &Hooks,
    shutdown: &ShutdownSignal,
) -> anyhow::Result<(ExitCode, Outcome)> {
    let namespace = Namespace::new(&args.namespace)?;
    let code = serve_run(args, hooks, shutdown, &namespace);
    // Every process of the run is gone and every port dropped by now: what
    // processes killed mid-creation left goes too (iceoryx2 cannot tell
    // whose it is), then iceoryx2's node counter.
    let swept = crate::cleanup::sweep_after_run(&namespace);
    if swept > 0 && !hooks.quiet {
        shared::log_line!(
            "orchestrator: removed {swept} file(s) that killed processes of run {namespace} left"
        );
    }
    ipc::remove_run_leftovers(&namespace);
    code
}

fn serve_run(
    args: &RunArgs,
    hooks: &Hooks,
    shutdown: &ShutdownSignal,
    namespace: &Namespace,
) -> anyhow::Result<(ExitCode, Outcome)> {
    let scenario = match &args.experiment.scenario {
        Some(path) => Scenario::load(path)?,
        None => Scenario::paper(),
    };
    for warning in scenario.warnings() {
        shared::log_line!("orchestrator: warning: {warning}");
    }
    let grid = GridWorld::new(&scenario)?;
    let capacity = Capacity::new(args.max_uavs)?;
    if capacity.max_uavs < grid.uav_count() {
        bail!(
            "--max-uavs {} is smaller than the scenario's {} UAVs",
            capacity.max_uavs,
            grid.uav_count()
        );
    }
    let budget = args.experiment.budget.unwrap_or(scenario.budget);
    let config = ipc::config(namespace, ipc::Role::Orchestrator)?;
    let node = ipc::node(&config, "orchestrator")?;
    // Resources left by crashed processes of this namespace go first.
    let stale = node.try_cleanup_dead_nodes();
    if stale.cleanups > 0 {
        shared::log_line!(
            "orchestrator: removed the resources of {} dead process(es) of run {namespace}",
            stale.cleanups
        );
    }
    let ports = Ports::create(&node, capacity).map_err(|e| {
        if e.kind == IpcErrorKind::AlreadyExists {
            anyhow::anyhow!(
                "namespace {namespace} is in use by another orchestrator: choose another with --namespace, or, if that run crashed, remove its leftovers with `orchestrator cleanup --namespace {namespace}`"
            )
        } else {
            e.into()
        }
    })?;
    if !hooks.quiet {
        // A closed stdout is noticed at the first episode line (`out_line`).
        let _ = writeln!(
            std::io::stdout(),
            "run {namespace}: seed {}, policy {}, budget {budget}, {} UAV(s) in the scenario, {}",
            args.experiment.seed,
            args.experiment.policy,
            grid.uav_count(),
            match args.episodes {
                0 => "episodes until Ctrl-C".to_string(),
                n => format!("{n} episode(s)"),
            }
        );
    }
    let waitset = ipc::waitset()?;
    let deaths = DeathWatch::new().context("creating the death watch")?;
    let _inbox_guard = waitset
        .attach_notification(&ports.inbox)
        .map_err(|e| ipc::IpcError::from_iox("attaching the inbox", e))?;
    let _shutdown_guard = waitset
        .attach_notification(shutdown.attachment())
        .map_err(|e| ipc::IpcError::from_iox("attaching the shutdown signal", e))?;
    let _deaths_guard = waitset
        .attach_notification(deaths.attachment())
        .map_err(|e| ipc::IpcError::from_iox("attaching the death watch", e))?;
    let trace = match &args.experiment.trace {
        Some(path) => {
            Some(BufWriter::new(File::create(path).with_context(|| {
                format!("creating trace file {}", path.display())
            })?))
        }
        None => None,
    };
    // The live view: the robot publishes its belief only if this exists.
    let watch = if args.watch {
        let service = ipc::robot_belief_service(&node, capacity, Open::Create)?;
        let subscriber = service
            .subscriber_builder()
            .create()
            .map_err(|e| ipc::IpcError::from_iox("subscribing to the robot's belief", e))?;
        Some((subscriber, service))
    } else {
        None
    };
    let child_output = match &hooks.child_log {
        Some(path) => Some(
            std::fs::OpenOptions::new()
                .create(true)
                .append(true)
                .open(path)
                .with_context(|| format!("opening the log file {}", path.display()))?,
        ),
        None => None,
    };
    let janitor = janitor::Janitor::start(config.clone()).context("starting the janitor thread")?;
    let now = Instant::now();
    let mut run = Run {
        janitor,
        args,
        hooks,
        watch: watch.as_ref().map(|(subscriber, _)| subscriber),
        child_output,
        collected: Vec::new(),
        current_steps: Vec::new(),
        grid: &grid,
        budget,
        node: &node,
        ports: &ports,
        waitset: &waitset,
        deaths: &deaths,
        shutdown,
        children: Vec::new(),
        uavs: BTreeMap::new(),
        expected_uavs: grid.uav_count(),
        roster_epoch: 0,
        roster_log: Vec::new(),
        robot_subscribed: false,
        welcome: None,
        robot_ready: false,
        episode: 0,
        world: None,
        step: None,
        paced_reply: None,
        last_release: None,
        record: None,
        trace,
        totals: Totals::default(),
        current: EpisodeSummary::new(0),
        started: now,
        stats: RunStats::default(),
        wakes: WakeStats::default(),
        robot_lost: ReportedTotals::default(),
        uav_lost: ReportedTotals::default(),
        watchdog: Watchdog::new(now),
        progressed: false,
        stats_written: None,
        last_robot: None,
        stdout_closed: false,
        suspended: std::collections::BTreeSet::new(),
        robot_pid: None,
        robot_client: None,
    };
    let result = run.start_processes().and_then(|()| run.serve());
    let code = run.finish(result)?;
    Ok((
        code,
        Outcome {
            episodes: std::mem::take(&mut run.collected),
            stats: run.stats_now(false),
        },
    ))
}

/// The orchestrator's ports: it creates every shared service.
struct Ports {
    control: ipc::Server<RobotRequest, OrchestratorReply>,
    roster: ipc::Server<Announce, AnnounceReply>,
    roster_updates: ipc::Publisher<RosterEntry>,
    inbox: ipc::Listener,
    robot_inbox: ipc::Notifier,
    _services: SharedServices,
}

/// The shared services, open as long as the run.
struct SharedServices {
    _control: ipc::RrService<RobotRequest, OrchestratorReply>,
    _roster: ipc::RrService<Announce, AnnounceReply>,
    _roster_updates: ipc::PubSubService<RosterEntry>,
    _inbox: ipc::EventService,
    _robot_inbox: ipc::EventService,
}

impl Ports {
    fn create(node: &ipc::RunNode, capacity: Capacity) -> Result<Ports, ipc::IpcError> {
        let control_service = ipc::control_service(node, capacity, Open::Create)?;
        let roster_service = ipc::roster_service(node, capacity, Open::Create)?;
        let updates_service = ipc::roster_updates_service(node, capacity, Open::Create)?;
        let inbox_service = ipc::orchestrator_inbox_service(node, capacity, Open::Create)?;
        let robot_inbox_service = ipc::robot_inbox_service(node, capacity, Open::Create)?;
        let err = |what: &str| {
            let what = what.to_string();
            move |e: &dyn std::fmt::Debug| ipc::IpcError::new(format!("creating {what}: {e:?}"))
        };
        Ok(Ports {
            control: control_service
                .server_builder()
                .create()
                .map_err(|e| err("the control server")(&e))?,
            roster: roster_service
                .server_builder()
                .create()
                .map_err(|e| err("the roster server")(&e))?,
            roster_updates: updates_service
                .publisher_builder()
                .max_loaned_samples(4)
                .create()
                .map_err(|e| err("the roster publisher")(&e))?,
            inbox: inbox_service
                .listener_builder()
                .create()
                .map_err(|e| err("the inbox listener")(&e))?,
            robot_inbox: robot_inbox_service
                .notifier_builder()
                .create()
                .map_err(|e| err("the robot notifier")(&e))?,
            _services: SharedServices {
                _control: control_service,
                _roster: roster_service,
                _roster_updates: updates_service,
                _inbox: inbox_service,
                _robot_inbox: robot_inbox_service,
            },
        })
    }
}

/// An attached UAV, as announced.
struct Attached {
    pid: u32,
    cost: f64,
    /// Where it is at each step, and its view's side (for the live view).
    patrol: PatrolWire,
    fov: usize,
    /// When its last reading came (the watchdog's report).
    last_reply: Option<Instant>,
    /// As announced (for a resumed roster entry).
    sensor: SensorWire,
    /// Out of the roster after a missed deadline, until it answers.
    suspended: bool,
    /// The request whose deadline it missed: its reply ends the suspension.
    late: Option<Pending<ObserveRequest, ObserveReply>>,
    client: ipc::Client<ObserveRequest, ObserveReply>,
    notifier: ipc::Notifier,
    _services: (
        ipc::RrService<ObserveRequest, ObserveReply>,
        ipc::EventService,
    ),
}

/// One UAV asked in the outstanding perception request.
struct Asked {
    uav_id: u32,
    pending: Option<Pending<ObserveRequest, ObserveReply>>,
    reading: Option<u32>,
    missing: bool,
}

/// A granted perception request waiting for its readings.
struct Outstanding {
    active: Active<RobotRequest, OrchestratorReply>,
    asked: Vec<Asked>,
    deadline: Instant,
}

/// One perception request in the ledger.
#[derive(Clone, Debug, serde::Serialize)]
struct LedgerRequest {
    uavs: Vec<u32>,
    granted: bool,
    refusal: &'static str,
    cost: f64,
}

/// The current step.
struct Step {
    t: u64,
    transition: Transition,
    last: bool,
    requests: Vec<LedgerRequest>,
    spent: f64,
    missing: u64,
    outstanding: Option<Outstanding>,
    /// UAVs that left the roster since this step's `Moved` (died, left,
    /// suspended), with their cost: the robot chose on the roster it was
    /// given, so a request naming them is served for the others and they
    /// count as missing (charged: a granted request costs what was chosen).
    departed: Vec<(u32, f64)>,
}

/// An episode's totals.
struct EpisodeSummary {
    episode: u64,
    discounted_return: f64,
    steps: u64,
    reached_goal: bool,
    asked: u64,
    spent: f64,
    refusals: u64,
    missing: u64,
}

impl EpisodeSummary {
    fn new(episode: u64) -> Self {
        EpisodeSummary {
            episode,
            discounted_return: 0.0,
            steps: 0,
            reached_goal: false,
            asked: 0,
            spent: 0.0,
            refusals: 0,
            missing: 0,
        }
    }
}

/// The finished episodes' totals for the summary line (endless runs keep no
/// per-episode list).
#[derive(Default)]
struct Totals {
    episodes: u64,
    sum_return: f64,
    goals: u64,
    refusals: u64,
    missing: u64,
}

/// A step record waiting for the robot's entropy (sent with its next
/// request).
struct OpenRecord {
    episode: u64,
    record: StepRecord,
    /// From the robot's audit (NaN: none).
    optimal_mutual_information: f64,
    ledger: Vec<LedgerRequest>,
    missing: Vec<u32>,
}

struct Run<'a> {
    /// Removes dead processes' resources off the event loop.
    janitor: janitor::Janitor,
    args: &'a RunArgs,
    hooks: &'a Hooks,
    /// The robot's belief stream, when watching (`--watch`).
    watch: Option<&'a ipc::Subscriber<BeliefSnapshot>>,
    /// Where the children write, if not to the terminal.
    child_output: Option<File>,
    /// Finished episodes ([`Hooks::collect`]).
    collected: Vec<CollectedEpisode>,
    /// The current episode's closed steps ([`Hooks::collect`]).
    current_steps: Vec<CollectedStep>,
    grid: &'a GridWorld,
    budget: f64,
    node: &'a ipc::RunNode,
    ports: &'a Ports,
    waitset: &'a ipc::RunWaitSet,
    deaths: &'a DeathWatch,
    shutdown: &'a ShutdownSignal,
    children: Vec<Child>,
    uavs: BTreeMap<u32, Attached>,
    /// Scenario UAVs still to join before the first episode.
    expected_uavs: usize,
    roster_epoch: u64,
    /// Every roster entry of the run, in order.
    roster_log: Vec<RosterEntry>,
    robot_subscribed: bool,
    /// The robot's `Hello`, answered once the swarm is up.
    welcome: Option<Active<RobotRequest, OrchestratorReply>>,
    robot_ready: bool,
    episode: u64,
    world: Option<World<'a>>,
    step: Option<Step>,
    /// A `Moved` reply held back by `--step-interval`.
    paced_reply: Option<(
        Active<RobotRequest, OrchestratorReply>,
        OrchestratorReply,
        Instant,
    )>,
    last_release: Option<Instant>,
    record: Option<OpenRecord>,
    trace: Option<BufWriter<File>>,
    totals: Totals,
    current: EpisodeSummary,
    /// When the run started serving (the stats' clock).
    started: Instant,
    /// The reliability counters kept here (lost wake-ups and stalls are
    /// added when read: [`Run::stats_now`]).
    stats: RunStats,
    /// The orchestrator's own waits.
    wakes: WakeStats,
    /// Lost wake-ups the robot process(es) reported recovering.
    robot_lost: ReportedTotals,
    /// Lost wake-ups the UAV processes reported recovering (by id).
    uav_lost: ReportedTotals,
    watchdog: Watchdog,
    /// Something moved on since the loop last looked (the watchdog's
    /// progress).
    progressed: bool,
    /// When the stats file was last written.
    stats_written: Option<Instant>,
    /// The robot's last request: when, what, episode and step.
    last_robot: Option<(Instant, &'static str, u64, u64)>,
    /// Standard output was closed by its reader (`run | head`): the run ends.
    stdout_closed: bool,
    /// The suspended UAVs (their late replies are looked for each loop).
    suspended: std::collections::BTreeSet<u32>,
    /// The robot process this orchestrator started (its `Hello` must come
    /// from that process).
    robot_pid: Option<u32>,
    /// The control-channel client of the run's robot, fixed by its accepted
    /// `Hello`: requests from any other client are refused and counted.
    robot_client: Option<iceoryx2::identifiers::UniqueClientId>,
}

/// How long each part of one pass of the event loop took (the watchdog's
/// view of time spent inside the orchestrator rather than waiting).
struct PassTimes {
    started: Instant,
    last: Instant,
    parts: [Duration; 4],
}

impl PassTimes {
    fn start() -> PassTimes {
        let now = Instant::now();
        PassTimes {
            started: now,
            last: now,
            parts: [Duration::ZERO; 4],
        }
    }

    /// Part `i` ended now.
    fn mark(&mut self, i: usize) {
        let now = Instant::now();
        self.parts[i] = now.duration_since(self.last);
        self.last = now;
    }

    /// The pass's time so far, if over `limit`.
    fn longer_than(&self, limit: Duration) -> Option<Duration> {
        Some(self.started.elapsed()).filter(|&t| t > limit)
    }
}

/// How the event loop ended.
enum Ended {
    /// All episodes done.
    Done,
    /// Ctrl-C / SIGTERM.
    Interrupted,
    /// The reader of standard output went away (`run | head -1`).
    OutputClosed,
}

impl<'a> Run<'a> {
    /// A progress message on stderr, unless quiet (warnings and errors are
    /// always printed).
    fn say(&self, message: std::fmt::Arguments<'_>) {
        if !self.hooks.quiet {
            shared::log_line!("{message}");
        }
    }

    fn exe(name: &str) -> anyhow::Result<PathBuf> {
        let me = std::env::current_exe().context("locating the orchestrator executable")?;
        let dir = me.parent().unwrap_or(Path::new("."));
        let path = dir.join(name);
        if !path.is_file() {
            bail!(
                "cannot find the {name} executable at {}: build all binaries with `cargo build --release --workspace` (the orchestrator starts {name} from its own folder)",
                path.display()
            );
        }
        Ok(path)
    }

    fn spawn(&mut self, mut cmd: Command, key: u64) -> anyhow::Result<u32> {
        let parent = std::process::id();
        // SAFETY: `die_with_parent` only calls async-signal-safe functions.
        unsafe {
            cmd.pre_exec(move || ipc::os::die_with_parent(parent));
        }
        cmd.stdin(Stdio::null());
        if let Some(log) = &self.child_output {
            let out = log.try_clone().context("sharing the log file")?;
            cmd.stdout(out);
            cmd.stderr(log.try_clone().context("sharing the log file")?);
        }
        let child = cmd.spawn().context("starting a child process")?;
        let pid = child.id();
        self.children.push(child);
        self.deaths
            .watch(key, pid)
            .with_context(|| format!("watching child process {pid}"))?;
        Ok(pid)
    }

    /// Starts the robot and the scenario's UAVs, each as its own process.
    fn start_processes(&mut self) -> anyhow::Result<()> {
        let uav = Self::exe("uav-swarm")?;
        if self.args.no_robot {
            shared::log_line!(
                "orchestrator: waiting for a robot: start one with `robot --namespace {}`",
                self.args.namespace
            );
        } else {
            self.start_robot()?;
        }
        let scenario = self.grid.scenario();
        if self.args.no_uavs {
            shared::log_line!(
                "orchestrator: waiting for the scenario's {} UAV(s) to join: start them with `uav-swarm launch --namespace {}`",
                scenario.uavs.len(),
                self.args.namespace
            );
            return Ok(());
        }
        for spec in &scenario.uavs {
            let sensor = spec.sensor(scenario);
            let mut cmd = Command::new(&uav);
            cmd.arg("--namespace")
                .arg(&self.args.namespace)
                .arg("--wait")
                .arg(self.args.wait.to_string())
                .arg("--id")
                .arg(spec.id.to_string())
                .arg("--cost")
                .arg(spec.cost.to_string())
                .arg("--fov")
                .arg(sensor.fov.to_string())
                .arg("--hit")
                .arg(sensor.hit.to_string())
                .arg("--in-view-other")
                .arg(sensor.in_view_other.to_string());
            match &spec.patrol {
                Patrol::Ring { ring, phase } => {
                    let cells = scenario
                        .rings
                        .iter()
                        .find(|r| &r.name == ring)
                        .map(|r| {
                            r.cells
                                .iter()
                                .map(usize::to_string)
                                .collect::<Vec<_>>()
                                .join(",")
                        })
                        .with_context(|| format!("UAV {}: unknown ring {ring}", spec.id))?;
                    cmd.arg("--ring-cells")
                        .arg(cells)
                        .arg("--phase")
                        .arg(phase.to_string());
                }
                Patrol::Fixed { cell } => {
                    cmd.arg("--cell").arg(cell.to_string());
                }
            }
            self.spawn(cmd, u64::from(spec.id))?;
        }
        if !self.hooks.quiet {
            shared::log_line!(
                "orchestrator: started {} UAV process(es)",
                scenario.uavs.len()
            );
        }
        Ok(())
    }

    fn start_robot(&mut self) -> anyhow::Result<()> {
        let robot = Self::exe("robot")?;
        let mut cmd = Command::new(&robot);
        cmd.arg("--namespace")
            .arg(&self.args.namespace)
            .arg("--policy")
            .arg(self.args.experiment.policy.to_string());
        if let Some(path) = &self.args.experiment.scenario {
            cmd.arg("--scenario").arg(path);
        }
        if let Some(path) = &self.args.policy_file {
            cmd.arg("--policy-file").arg(path);
        }
        if self.hooks.audit_optimal {
            cmd.arg("--audit-optimal");
        }
        cmd.arg("--wait").arg(self.args.wait.to_string());
        if let Some(path) = &self.args.robot_phase_times {
            cmd.arg("--phase-times").arg(path);
        }
        let pid = self.spawn(cmd, ROBOT_KEY)?;
        self.robot_pid = Some(pid);
        if !self.hooks.quiet {
            shared::log_line!("orchestrator: started the robot (pid {pid})");
        }
        Ok(())
    }

    /// The event loop.
    fn serve(&mut self) -> anyhow::Result<Ended> {
        // Wake-ups found by spinning since the inbox was last drained (they
        // stay pending meanwhile, which spares their senders the syscall;
        // every DRAIN_EVERY, the blocking path drains them).
        let mut spun = 0u32;
        loop {
            let timeout = self
                .next_timer()
                .map(|t| t.saturating_duration_since(Instant::now()));
            if spun < DRAIN_EVERY && self.spin_for_work(timeout)? {
                spun += 1;
            } else {
                spun = 0;
                // Bounded (RECHECK): a lost wake-up costs one re-check.
                let waited = inbox::wait_bounded(self.waitset, timeout, |_| {})?;
                let events = inbox::drain_with(&self.ports.inbox, self.args.inbox_drain, |_| {})?;
                if !waited.woken() && self.wakes.record(waited, events, self.work_ready()) {
                    self.note_lost_wakeup();
                }
            }
            if self.shutdown.requested() {
                self.shutdown.acknowledge();
                return Ok(Ended::Interrupted);
            }
            // Each part of a pass is timed: a pass that blocks (a slow
            // iceoryx2 call, a starved process) stalls the run as surely as
            // a peer that does not answer, and must show in the counts.
            let mut pass = PassTimes::start();
            self.handle_deaths()?;
            pass.mark(0);
            self.serve_roster()?;
            pass.mark(1);
            self.collect_readings()?;
            pass.mark(2);
            let served = self.serve_robot()?;
            pass.mark(3);
            if let Some(ended) = served {
                return Ok(ended);
            }
            self.release_paced_reply()?;
            if self.stdout_closed {
                return Ok(Ended::OutputClosed);
            }
            if let Some(total) = pass.longer_than(watchdog::STALL) {
                self.watchdog.count_stall();
                shared::log_line!(
                    "orchestrator: watchdog: one pass of the event loop took {:.2} s (deaths {:.2} s, roster {:.2} s, readings {:.2} s, robot {:.2} s)",
                    total.as_secs_f64(),
                    pass.parts[0].as_secs_f64(),
                    pass.parts[1].as_secs_f64(),
                    pass.parts[2].as_secs_f64(),
                    pass.parts[3].as_secs_f64()
                );
            }
            self.check_progress();
            self.write_stats_if_due()?;
        }
    }

    /// `--wait` other than blocking: looks for a robot request, an
    /// announcement or an outstanding UAV reading without syscalls, for the
    /// mode's spin (at most until `timeout`). Whether something came.
    fn spin_for_work(&self, timeout: Option<Duration>) -> anyhow::Result<bool> {
        let mut spin = self.args.wait.spin();
        if let Some(t) = timeout {
            spin = spin.min(t);
        }
        let ports = self.ports;
        let outstanding = self.step.as_ref().and_then(|s| s.outstanding.as_ref());
        let found = spin_until(spin, || -> anyhow::Result<Option<()>> {
            let ready = ports.control.has_requests().unwrap_or(true)
                || ports.roster.has_requests().unwrap_or(true)
                || outstanding.is_some_and(|o| {
                    o.asked
                        .iter()
                        .any(|a| a.pending.as_ref().is_some_and(|p| p.has_response()))
                });
            Ok(ready.then_some(()))
        })?;
        Ok(found.is_some())
    }

    /// The earliest of: the paced reply's release, the readings' deadline.
    fn next_timer(&self) -> Option<Instant> {
        let paced = self.paced_reply.as_ref().map(|(_, _, at)| *at);
        let deadline = self
            .step
            .as_ref()
            .and_then(|s| s.outstanding.as_ref())
            .map(|o| o.deadline);
        match (paced, deadline) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        }
    }

    fn handle_deaths(&mut self) -> anyhow::Result<()> {
        let mut dead = self.deaths.drain();
        // The epoll set is level-triggered: a dead process stays reported
        // until forgotten. Polling every pidfd (`exited`, one syscall per
        // process) only after a report keeps a wake-up's cost independent
        // of the swarm's size.
        if dead.is_empty() {
            return Ok(());
        }
        dead.extend(self.deaths.exited());
        dead.sort_unstable();
        dead.dedup();
        for key in dead {
            if !self.deaths.is_watched(key) {
                continue;
            }
            self.deaths.forget(key);
            if key == ROBOT_KEY {
                bail!("the robot process exited unexpectedly (see its messages above)");
            }
            let id = key as u32;
            if let Some(uav) = self.uavs.remove(&id) {
                shared::log_line!(
                    "orchestrator: UAV {id} (pid {}) died; it is dropped from the roster",
                    uav.pid
                );
                self.depart(id, uav.cost, uav.suspended);
                drop(uav);
                self.stats.deaths += 1;
                self.progressed = true;
                self.mark_missing(id);
                // Off the event loop: iceoryx2's cleanup can take seconds.
                self.janitor.sweep();
                self.publish_roster(RosterChange::Died, id, 0.0, None)?;
            } else if self.expected_uavs > 0 && key <= u64::from(u32::MAX) {
                bail!("UAV process {id} exited before it joined (see its messages above)");
            }
        }
        Ok(())
    }

    /// A UAV that will not answer: its reading in the outstanding request is
    /// missing.
    fn mark_missing(&mut self, id: u32) {
        if let Some(o) = self.step.as_mut().and_then(|s| s.outstanding.as_mut()) {
            for a in o
                .asked
                .iter_mut()
                .filter(|a| a.uav_id == id && a.reading.is_none())
            {
                a.missing = true;
                a.pending = None;
            }
        }
    }

    fn publish_roster(
        &mut self,
        change: RosterChange,
        uav_id: u32,
        cost: f64,
        details: Option<(SensorWire, PatrolWire)>,
    ) -> anyhow::Result<()> {
        let (sensor, patrol) = details.unwrap_or((
            SensorWire {
                fov: 0,
                reserved: 0,
                hit: 0.0,
                in_view_other: 0.0,
            },
            PatrolWire::fixed(0)?,
        ));
        let next_step = self.step.as_ref().map_or(0, |s| s.t + 1);
        let entry = RosterEntry {
            epoch: self.roster_epoch + 1,
            change: change.code(),
            uav_id,
            episode: self.episode,
            step: next_step,
            cost,
            sensor,
            patrol,
        };
        self.roster_epoch += 1;
        self.roster_log.push(entry);
        if self.robot_subscribed {
            self.send_roster_entry(entry)?;
        }
        Ok(())
    }

    fn send_roster_entry(&self, entry: RosterEntry) -> anyhow::Result<()> {
        self.ports
            .roster_updates
            .loan_uninit()
            .map_err(|e| ipc::IpcError::from_iox("loaning a roster entry", e))?
            .write_payload(entry)
            .send()
            .map_err(|e| ipc::IpcError::from_iox("publishing a roster entry", e))?;
        Ok(())
    }

    /// The robot subscribed before its `Hello`: connect it and send it the
    /// whole roster so far (entries published before a subscriber connects
    /// would be lost).
    fn connect_robot_to_roster(&mut self) -> anyhow::Result<()> {
        use iceoryx2::port::update_connections::UpdateConnections;
        self.ports
            .roster_updates
            .update_connections()
            .map_err(|e| ipc::IpcError::from_iox("connecting the robot to the roster", e))?;
        for &entry in &self.roster_log {
            self.send_roster_entry(entry)?;
        }
        self.robot_subscribed = true;
        Ok(())
    }

    fn serve_roster(&mut self) -> anyhow::Result<()> {
        while let Some(active) = self
            .ports
            .roster
            .receive()
            .map_err(|e| ipc::IpcError::from_iox("receiving an announcement", e))?
        {
            let announce = *active;
            let from = ipc::sender_pid(&active);
            let (reply, departed) = match AnnounceKind::from_code(announce.kind) {
                Ok(AnnounceKind::Join) if from != Some(announce.pid) => {
                    self.rogue(format_args!(
                        "a join of UAV {} claiming pid {} from process {from:?}",
                        announce.uav_id, announce.pid
                    ));
                    let patrol = PatrolWire::fixed(0)?;
                    (self.announce_reply(AnnounceStatus::NotYours, patrol), None)
                }
                Ok(AnnounceKind::Join) => (self.join(&announce)?, None),
                Ok(AnnounceKind::Leave)
                    if self
                        .uavs
                        .get(&announce.uav_id)
                        .is_some_and(|u| Some(u.pid) != from) =>
                {
                    self.rogue(format_args!(
                        "a leave of UAV {} from process {from:?}, which does not own it",
                        announce.uav_id
                    ));
                    let patrol = PatrolWire::fixed(0)?;
                    (self.announce_reply(AnnounceStatus::NotYours, patrol), None)
                }
                Ok(AnnounceKind::Leave) => self.leave(announce.uav_id)?,
                Err(e) => {
                    shared::log_line!("orchestrator: ignoring an announcement: {e}");
                    continue;
                }
            };
            let sent = active
                .loan_uninit()
                .map_err(|e| ipc::IpcError::from_iox("loaning an announce reply", e))?
                .write_payload(reply)
                .send();
            if let Err(e) = sent {
                shared::log_line!(
                    "orchestrator: could not answer UAV {}: {e:?}",
                    announce.uav_id
                );
            }
            // Wake the UAV through its own inbox: the notifier we hold, or, for
            // a UAV refused before it was attached, a passing one.
            match departed
                .as_ref()
                .or_else(|| self.uavs.get(&announce.uav_id))
            {
                Some(uav) => {
                    let _ = ipc::wake(&uav.notifier, Wake::Reply);
                }
                None => {
                    let passing =
                        ipc::uav_inbox_service(self.node, announce.uav_id, Open::Existing)
                            .ok()
                            .and_then(|s| s.notifier_builder().create().ok());
                    if let Some(n) = passing {
                        let _ = ipc::wake(&n, Wake::Reply);
                    }
                }
            }
            drop(departed);
        }
        Ok(())
    }

    fn announce_reply(&self, status: AnnounceStatus, patrol: PatrolWire) -> AnnounceReply {
        AnnounceReply {
            status: status.code(),
            orchestrator_pid: std::process::id(),
            seed: self.args.experiment.seed,
            width: self.grid.width() as u32,
            height: self.grid.height() as u32,
            patrol,
        }
    }

    fn join(&mut self, a: &Announce) -> anyhow::Result<AnnounceReply> {
        let id = a.uav_id;
        let refuse = |run: &Self, status: AnnounceStatus, why: String| {
            shared::log_line!("orchestrator: UAV {id} refused: {why}");
            Ok(run.announce_reply(status, a.patrol))
        };
        if self.uavs.contains_key(&id) {
            return refuse(
                self,
                AnnounceStatus::DuplicateId,
                format!("id {id} is attached already"),
            );
        }
        if self.uavs.len() >= self.args.max_uavs {
            return refuse(
                self,
                AnnounceStatus::SwarmFull,
                format!("the swarm is full ({} UAVs)", self.args.max_uavs),
            );
        }
        if let Err(e) = shared::scenario::check_cost("cost", a.cost) {
            return refuse(self, AnnounceStatus::BadSensor, e.to_string());
        }
        let patrol = match self.resolve_patrol(&a.patrol) {
            Ok(p) => p,
            Err(why) => return refuse(self, AnnounceStatus::BadPatrol, why),
        };
        let sensor = a.sensor.to_sensor();
        let first = patrol.position(0).unwrap_or(0);
        if let Err(e) = grid::uav_source_on(self.grid.width(), self.grid.height(), &sensor, first) {
            return refuse(self, AnnounceStatus::BadSensor, e.to_string());
        }
        let observe = ipc::uav_observe_service(self.node, id, Open::Existing);
        let inbox = ipc::uav_inbox_service(self.node, id, Open::Existing);
        let (Ok(observe), Ok(inbox)) = (observe, inbox) else {
            return refuse(
                self,
                AnnounceStatus::Unreachable,
                "its services cannot be opened".into(),
            );
        };
        let client = observe.client_builder().create();
        let notifier = inbox.notifier_builder().create();
        let (Ok(client), Ok(notifier)) = (client, notifier) else {
            return refuse(
                self,
                AnnounceStatus::Unreachable,
                "its ports cannot be created".into(),
            );
        };
        if let Err(e) = self.deaths.watch(u64::from(id), a.pid) {
            return refuse(
                self,
                AnnounceStatus::Unreachable,
                format!("process {}: {e}", a.pid),
            );
        }
        self.uavs.insert(
            id,
            Attached {
                pid: a.pid,
                cost: a.cost,
                patrol,
                fov: a.sensor.fov as usize,
                last_reply: None,
                sensor: a.sensor,
                suspended: false,
                late: None,
                client,
                notifier,
                _services: (observe, inbox),
            },
        );
        self.publish_roster(RosterChange::Joined, id, a.cost, Some((a.sensor, patrol)))?;
        self.stats.joins += 1;
        self.progressed = true;
        let from = self.step.as_ref().map_or(0, |s| s.t + 1);
        self.say(format_args!(
            "orchestrator: UAV {id} joined (pid {}, cost {}, {} patrol cell(s)); the robot sees it from episode {} step {from}",
            a.pid,
            a.cost,
            patrol.cells().len(),
            self.episode
        ));
        if self.expected_uavs > 0 {
            self.expected_uavs -= 1;
            if self.expected_uavs == 0 {
                self.say(format_args!("orchestrator: all scenario UAVs joined"));
            }
        }
        self.send_welcome_if_ready()?;
        Ok(self.announce_reply(AnnounceStatus::Accepted, patrol))
    }

    fn resolve_patrol(&self, p: &PatrolWire) -> Result<PatrolWire, String> {
        let n = self.grid.n_cells();
        let resolved = match p.kind().map_err(|e| e.to_string())? {
            PatrolKind::NamedRing => {
                let name = p.ring_name();
                let ring = self
                    .grid
                    .scenario()
                    .rings
                    .iter()
                    .find(|r| r.name == name)
                    .ok_or_else(|| format!("the scenario has no ring named {name:?}"))?;
                PatrolWire::ring(&ring.cells, p.phase as usize).map_err(|e| e.to_string())?
            }
            PatrolKind::Ring | PatrolKind::Fixed => *p,
        };
        if resolved.cells().is_empty() {
            return Err("the patrol has no cells".into());
        }
        if let Some(c) = resolved.cells().iter().find(|&&c| usize::from(c) >= n) {
            return Err(format!("cell {c} is off the map (cells 0..={})", n - 1));
        }
        Ok(resolved)
    }

    /// A UAV leaves cleanly; returns its ports, to wake it once more.
    fn leave(&mut self, id: u32) -> anyhow::Result<(AnnounceReply, Option<Attached>)> {
        let patrol = PatrolWire::fixed(0)?;
        match self.uavs.remove(&id) {
            Some(uav) => {
                self.deaths.forget(u64::from(id));
                self.depart(id, uav.cost, uav.suspended);
                self.mark_missing(id);
                self.publish_roster(RosterChange::Left, id, 0.0, None)?;
                self.stats.leaves += 1;
                self.progressed = true;
                self.say(format_args!("orchestrator: UAV {id} left"));
                Ok((
                    self.announce_reply(AnnounceStatus::Accepted, patrol),
                    Some(uav),
                ))
            }
            None => Ok((self.announce_reply(AnnounceStatus::BadPatrol, patrol), None)),
        }
    }

    fn reply_robot(
        &self,
        active: Active<RobotRequest, OrchestratorReply>,
        reply: OrchestratorReply,
    ) -> anyhow::Result<()> {
        active
            .loan_uninit()
            .map_err(|e| ipc::IpcError::from_iox("loaning a reply", e))?
            .write_payload(reply)
            .send()
            .map_err(|e| ipc::IpcError::from_iox("replying to the robot", e))?;
        ipc::wake(&self.ports.robot_inbox, Wake::Reply)?;
        Ok(())
    }

    fn refuse_robot(
        &mut self,
        active: Active<RobotRequest, OrchestratorReply>,
        request: &RobotRequest,
        refusal: Refusal,
    ) -> anyhow::Result<()> {
        shared::log_line!(
            "orchestrator: refused the robot's request (episode {} step {}): {}",
            request.episode,
            request.step,
            refusal.describe()
        );
        let mut reply = OrchestratorReply::new(ReplyKind::Refused);
        reply.refusal = refusal.code();
        reply.episode = request.episode;
        reply.step = request.step;
        reply.budget = self.budget;
        reply.spent = self.step.as_ref().map_or(0.0, |s| s.spent);
        self.stats.refusals.count(refusal);
        self.reply_robot(active, reply)
    }

    fn send_welcome_if_ready(&mut self) -> anyhow::Result<()> {
        if self.expected_uavs > 0 {
            return Ok(());
        }
        if let Some(active) = self.welcome.take() {
            let mut reply = OrchestratorReply::new(ReplyKind::Welcome);
            reply.seed = self.args.experiment.seed;
            reply.budget = self.budget;
            reply.pid = std::process::id();
            reply.max_requests_per_step = self.args.max_requests_per_step;
            reply.fingerprint = self.grid.pomdp().fingerprint();
            reply.roster_epoch = self.roster_epoch;
            self.reply_robot(active, reply)?;
            self.robot_ready = true;
            self.say(format_args!(
                "orchestrator: the robot is ready; episode 0 starts"
            ));
        }
        Ok(())
    }

    /// Serves the robot's requests. `Some` once the run is over.
    fn serve_robot(&mut self) -> anyhow::Result<Option<Ended>> {
        // One request at a time: the robot waits for each reply.
        if self.paced_reply.is_some() || self.step.as_ref().is_some_and(|s| s.outstanding.is_some())
        {
            return Ok(None);
        }
        while let Some(active) = self
            .ports
            .control
            .receive()
            .map_err(|e| ipc::IpcError::from_iox("receiving a robot request", e))?
        {
            let request = *active;
            let kind = RequestKind::from_code(request.kind);
            // Only the run's robot acts in it: the client of the accepted
            // Hello; before it, a Hello from the robot process we started
            // (any process's first Hello with --no-robot).
            let from = ipc::sender_pid(&active);
            let genuine = match self.robot_client {
                Some(client) => active.origin() == client,
                None => {
                    matches!(kind, Ok(RequestKind::Hello))
                        && self.robot_pid.is_none_or(|pid| from == Some(pid))
                }
            };
            if !genuine {
                self.rogue(format_args!(
                    "a control request (kind {}) from process {from:?}, which is not the run's robot",
                    request.kind
                ));
                let mut reply = OrchestratorReply::new(ReplyKind::Refused);
                reply.refusal = Refusal::NotTheRobot.code();
                reply.episode = request.episode;
                reply.step = request.step;
                let _ = active.loan_uninit().map(|r| r.write_payload(reply).send());
                continue;
            }
            self.robot_lost
                .update(u64::from(request.pid), request.lost_wakeups);
            self.progressed = true;
            self.last_robot = Some((
                Instant::now(),
                match kind {
                    Ok(RequestKind::Hello) => "Hello",
                    Ok(RequestKind::Act) => "Act",
                    Ok(RequestKind::Perceive) => "Perceive",
                    Ok(RequestKind::Bye) => "Bye",
                    Err(_) => "an unknown request",
                },
                request.episode,
                request.step,
            ));
            match kind {
                Ok(RequestKind::Hello) => {
                    if request.fingerprint != self.grid.pomdp().fingerprint() {
                        self.refuse_robot(active, &request, Refusal::ModelMismatch)?;
                        bail!(
                            "the robot's model differs from the orchestrator's: start both with the same --scenario"
                        );
                    }
                    if self.welcome.is_some() || self.robot_ready {
                        self.refuse_robot(active, &request, Refusal::OutOfOrder)?;
                        continue;
                    }
                    if !self.deaths.is_watched(ROBOT_KEY)
                        && let Some(pid) = from
                    {
                        // A robot started by hand (`--no-robot`): its own
                        // process, as iceoryx2 knows it, not a claimed pid.
                        self.deaths
                            .watch(ROBOT_KEY, pid)
                            .context("watching the robot process")?;
                    }
                    self.robot_client = Some(active.origin());
                    self.connect_robot_to_roster()?;
                    self.welcome = Some(active);
                    self.send_welcome_if_ready()?;
                }
                Ok(RequestKind::Act) => {
                    if let Some(ended) = self.act(active, &request)? {
                        return Ok(Some(ended));
                    }
                }
                Ok(RequestKind::Perceive) => self.perceive(active, &request)?,
                Ok(RequestKind::Bye) => {
                    self.close_record(request.entropy)?;
                    bail!("the robot left the run");
                }
                Err(e) => {
                    shared::log_line!("orchestrator: {e}");
                    self.refuse_robot(active, &request, Refusal::OutOfOrder)?;
                }
            }
            if self.paced_reply.is_some()
                || self.step.as_ref().is_some_and(|s| s.outstanding.is_some())
            {
                break;
            }
        }
        Ok(None)
    }

    /// Writes the previous step's record, now that its entropy is known.
    fn close_record(&mut self, entropy: f64) -> anyhow::Result<()> {
        if let Some(mut open) = self.record.take() {
            open.record.entropy = entropy;
            // A record closed without the robot (the run was cut short) has
            // no belief to show.
            if self.watch.is_some() && !entropy.is_nan() {
                self.show(&open);
            }
            if self.hooks.collect {
                let refusals = open.ledger.iter().filter(|r| !r.granted).count() as u32;
                self.current_steps.push(CollectedStep {
                    record: open.record.clone(),
                    optimal_mutual_information: Some(open.optimal_mutual_information)
                        .filter(|v| !v.is_nan()),
                    requests: open.ledger.len() as u32,
                    refusals,
                });
            }
            let lost_wakeups = self.lost_wakeups();
            if let Some(out) = self.trace.as_mut() {
                let line = serde_json::json!({
                    "seed": self.args.experiment.seed,
                    "episode": open.episode,
                    "step": open.record,
                    "optimal_mutual_information": Some(open.optimal_mutual_information).filter(|v| !v.is_nan()),
                    "ledger": {
                        "requests": open.ledger,
                        "missing": open.missing,
                        "budget": self.budget,
                    },
                    "lost_wakeups_recovered": lost_wakeups,
                });
                writeln!(out, "{line}").context("writing the trace")?;
            }
        }
        Ok(())
    }

    /// Draws the live view of a finished step: the robot's true cell after
    /// the move, its belief after all of the step's updates, the UAVs at
    /// their step-`t` positions and the ones asked.
    fn show(&self, open: &OpenRecord) {
        let Some(subscriber) = self.watch else {
            return;
        };
        // Only the newest snapshot counts (the buffer holds one).
        let mut belief = None;
        while let Ok(Some(sample)) = subscriber.receive() {
            belief = Some(*sample);
        }
        let r = &open.record;
        let belief: Vec<f64> = match belief {
            Some(b) if b.episode == open.episode && b.step == r.t as u64 + 1 => {
                b.cells().iter().map(|&p| f64::from(p)).collect()
            }
            // The robot's snapshot of this step is not there (the step ended
            // the episode): show none rather than a stale one.
            _ => vec![0.0; self.grid.n_cells()],
        };
        let uavs = self
            .uavs
            .iter()
            .filter_map(|(&id, uav)| {
                let center = uav.patrol.position(r.t as u64)?;
                let asked = r.asked.iter().position(|&a| a == id);
                Some(watch::UavFrame {
                    id,
                    center,
                    view: grid::uav_view_on(self.grid.width(), self.grid.height(), center, uav.fov),
                    asked: asked.is_some(),
                    reading: asked.and_then(|k| r.readings.get(k).copied().flatten()),
                })
            })
            .collect();
        let frame = watch::Frame {
            episode: open.episode,
            t: r.t as u64,
            horizon: self.grid.scenario().horizon as u64,
            action: Some(r.action),
            true_cell: r.next_cell,
            width: self.grid.width(),
            height: self.grid.height(),
            obstacles: self.grid.scenario().map.obstacles.clone(),
            goal: self.grid.goal(),
            belief,
            uavs,
            budget: self.budget,
            spent: r.spent,
            return_so_far: self.world.as_ref().map_or(0.0, World::discounted_reward),
            entropy: r.entropy,
        };
        // A terminal gets colour and a redrawn screen; a pipe gets plain
        // frames one after the other.
        let terminal = std::io::stdout().is_terminal();
        let mut out = std::io::stdout().lock();
        let _ = write!(
            out,
            "{}{}",
            if terminal {
                watch::clear_and_home()
            } else {
                "\n"
            },
            watch::render(&frame, terminal)
        );
        let _ = out.flush();
    }

    fn act(
        &mut self,
        active: Active<RobotRequest, OrchestratorReply>,
        request: &RobotRequest,
    ) -> anyhow::Result<Option<Ended>> {
        if !self.robot_ready {
            self.refuse_robot(active, request, Refusal::OutOfOrder)?;
            return Ok(None);
        }
        // The expected (episode, step): the next step of this episode, or
        // step 0 of the next one after the last step.
        let (expect_episode, expect_t) = match &self.step {
            Some(s) if s.last => (self.episode + 1, 0),
            Some(s) => (self.episode, s.t + 1),
            None => (self.episode, 0),
        };
        if request.episode != expect_episode || request.step != expect_t {
            self.refuse_robot(active, request, Refusal::WrongStep)?;
            return Ok(None);
        }
        let Some(action) = Action::from_index(request.action as usize) else {
            self.refuse_robot(active, request, Refusal::BadAction)?;
            return Ok(None);
        };
        self.close_record(request.entropy)?;
        if let Some(s) = self.step.take() {
            self.record_step_summary(&s);
            if s.last {
                self.end_episode();
                self.episode += 1;
            }
        }
        if self.args.episodes != 0 && self.episode >= self.args.episodes {
            let mut reply = OrchestratorReply::new(ReplyKind::Shutdown);
            reply.episode = request.episode;
            reply.step = request.step;
            self.reply_robot(active, reply)?;
            return Ok(Some(Ended::Done));
        }
        if request.step == 0 {
            self.world = Some(World::new(
                self.grid,
                self.args.experiment.seed,
                self.episode,
            ));
        }
        let Some(world) = self.world.as_mut() else {
            bail!("internal error: no world for episode {}", self.episode);
        };
        let t = request.step;
        let transition = world.step(action);
        let last = transition.reached_goal || world.t() >= self.grid.scenario().horizon;
        let mut reply = OrchestratorReply::new(ReplyKind::Moved);
        reply.episode = self.episode;
        reply.step = t;
        reply.own_reading = transition.own_reading as u32;
        reply.last_step = u32::from(last);
        reply.roster_epoch = self.roster_epoch;
        reply.budget = self.budget;
        self.step = Some(Step {
            t,
            transition,
            last,
            requests: Vec::new(),
            spent: 0.0,
            missing: 0,
            outstanding: None,
            departed: Vec::new(),
        });
        self.record = Some(OpenRecord {
            episode: self.episode,
            record: StepRecord {
                t: t as usize,
                cell: transition.cell,
                action,
                next_cell: transition.next_cell,
                reward: transition.reward,
                own_reading: transition.own_reading,
                asked: Vec::new(),
                readings: Vec::new(),
                spent: 0.0,
                mutual_information: 0.0,
                entropy: f64::NAN,
            },
            optimal_mutual_information: f64::NAN,
            ledger: Vec::new(),
            missing: Vec::new(),
        });
        match self.args.pacing() {
            Some(interval) => {
                let at = self
                    .last_release
                    .map_or_else(Instant::now, |l| l + interval);
                self.paced_reply = Some((active, reply, at));
            }
            None => self.reply_robot(active, reply)?,
        }
        Ok(None)
    }

    fn release_paced_reply(&mut self) -> anyhow::Result<()> {
        if let Some((_, _, at)) = &self.paced_reply
            && Instant::now() >= *at
            && let Some((active, reply, _)) = self.paced_reply.take()
        {
            self.last_release = Some(Instant::now());
            self.reply_robot(active, reply)?;
        }
        Ok(())
    }

    fn perceive(
        &mut self,
        active: Active<RobotRequest, OrchestratorReply>,
        request: &RobotRequest,
    ) -> anyhow::Result<()> {
        let refusal = self.check_perception(request);
        let ids: Vec<u32> = request.uavs().to_vec();
        let cost = ipc::request_cost(&ids, |id| self.cost_this_step(id));
        let Some(step) = self.step.as_mut() else {
            return self.refuse_robot(active, request, Refusal::OutOfOrder);
        };
        step.requests.push(LedgerRequest {
            uavs: ids.clone(),
            granted: refusal == Refusal::None,
            refusal: refusal.describe(),
            cost: if refusal == Refusal::None { cost } else { 0.0 },
        });
        if let Some(open) = self.record.as_mut() {
            open.ledger = step.requests.clone();
        }
        if refusal != Refusal::None {
            return self.refuse_robot(active, request, refusal);
        }
        step.spent += cost;
        let true_cell = step.transition.next_cell as u32;
        let (episode, t) = (self.episode, step.t);
        let mut asked = Vec::with_capacity(ids.len());
        for &id in &ids {
            let mut entry = Asked {
                uav_id: id,
                pending: None,
                reading: None,
                missing: false,
            };
            if let Some(uav) = self.uavs.get(&id).filter(|u| !u.suspended) {
                let sent = uav
                    .client
                    .loan_uninit()
                    .map_err(|e| format!("{e:?}"))
                    .and_then(|r| {
                        r.write_payload(ObserveRequest {
                            episode,
                            step: t,
                            true_cell,
                            reserved: 0,
                        })
                        .send()
                        .map_err(|e| format!("{e:?}"))
                    });
                match sent {
                    Ok(pending) => {
                        let _ = ipc::wake(&uav.notifier, Wake::Observe);
                        entry.pending = Some(pending);
                    }
                    Err(e) => {
                        shared::log_line!("orchestrator: could not ask UAV {id}: {e}");
                        entry.missing = true;
                    }
                }
            } else {
                entry.missing = true;
            }
            asked.push(entry);
        }
        if let Some(open) = self.record.as_mut() {
            open.record.mutual_information = request.mutual_information;
            open.optimal_mutual_information = request.optimal_mutual_information;
        }
        let deadline = Instant::now() + self.args.uav_deadline;
        if let Some(step) = self.step.as_mut() {
            step.outstanding = Some(Outstanding {
                active,
                asked,
                deadline,
            });
        }
        self.collect_readings()
    }

    /// The orchestrator's budget check: the only authority.
    fn check_perception(&self, request: &RobotRequest) -> Refusal {
        let Some(step) = &self.step else {
            return Refusal::OutOfOrder;
        };
        if request.episode != self.episode || request.step != step.t {
            return Refusal::WrongStep;
        }
        if step.requests.len() >= self.args.max_requests_per_step as usize {
            return Refusal::TooManyRequests;
        }
        ipc::check_uavs(
            request,
            |id| self.cost_this_step(id),
            step.spent,
            self.budget,
        )
    }

    /// Gathers the readings of the outstanding request; replies once every
    /// UAV answered, died or missed the deadline.
    fn collect_readings(&mut self) -> anyhow::Result<()> {
        self.resume_answered()?;
        let late = self.gather_readings();
        for (id, pending) in late {
            self.suspend(id, pending)?;
        }
        self.reply_readings_if_complete()
    }

    /// Reads the UAVs' replies; returns the UAVs that missed the deadline
    /// (with their pending request, whose reply would end a suspension).
    fn gather_readings(&mut self) -> Vec<(u32, Option<Pending<ObserveRequest, ObserveReply>>)> {
        let now = Instant::now();
        let mut late = Vec::new();
        let Some(outstanding) = self.step.as_mut().and_then(|s| s.outstanding.as_mut()) else {
            return late;
        };
        for asked in &mut outstanding.asked {
            if asked.reading.is_some() || asked.missing {
                continue;
            }
            if let Some(pending) = &asked.pending {
                match pending.receive() {
                    Ok(Some(reply)) => {
                        asked.reading = Some(reply.reading);
                        asked.pending = None;
                        self.uav_lost
                            .update(u64::from(asked.uav_id), reply.lost_wakeups);
                        if let Some(uav) = self.uavs.get_mut(&asked.uav_id) {
                            uav.last_reply = Some(now);
                        }
                        self.progressed = true;
                    }
                    Ok(None) => {}
                    Err(e) => {
                        shared::log_line!("orchestrator: UAV {}: {e:?}", asked.uav_id);
                        asked.missing = true;
                        asked.pending = None;
                    }
                }
            }
            if asked.reading.is_none() && !asked.missing && now >= outstanding.deadline {
                shared::log_line!(
                    "orchestrator: UAV {} did not answer within {:.1} s; its reading is missing",
                    asked.uav_id,
                    self.args.uav_deadline.as_secs_f64()
                );
                asked.missing = true;
                late.push((asked.uav_id, asked.pending.take()));
            }
        }
        late
    }

    /// Replies `Readings` once every UAV asked answered, died or missed the
    /// deadline.
    fn reply_readings_if_complete(&mut self) -> anyhow::Result<()> {
        let Some(step) = self.step.as_mut() else {
            return Ok(());
        };
        let Some(outstanding) = step.outstanding.as_mut() else {
            return Ok(());
        };
        if outstanding
            .asked
            .iter()
            .any(|a| a.reading.is_none() && !a.missing)
        {
            return Ok(());
        }
        let Some(outstanding) = step.outstanding.take() else {
            return Ok(());
        };
        step.missing += outstanding
            .asked
            .iter()
            .filter(|a| a.reading.is_none())
            .count() as u64;
        let mut reply = OrchestratorReply::new(ReplyKind::Readings);
        reply.episode = self.episode;
        reply.step = step.t;
        reply.spent = step.spent;
        reply.budget = self.budget;
        reply.n_uavs = outstanding.asked.len() as u32;
        for (i, a) in outstanding.asked.iter().enumerate() {
            reply.uav_ids[i] = a.uav_id;
            reply.readings[i] = a.reading.unwrap_or(0);
            reply.missing[i] = u8::from(a.reading.is_none());
        }
        if let Some(open) = self.record.as_mut() {
            for a in &outstanding.asked {
                open.record.asked.push(a.uav_id);
                open.record.readings.push(a.reading.map(|r| r as usize));
                if a.reading.is_none() {
                    open.missing.push(a.uav_id);
                }
            }
            open.record.spent = step.spent;
        }
        self.reply_robot(outstanding.active, reply)
    }

    fn record_step_summary(&mut self, step: &Step) {
        let c = &mut self.current;
        c.steps += 1;
        c.spent += step.spent;
        for r in &step.requests {
            if r.granted {
                c.asked += r.uavs.len() as u64;
            } else {
                c.refusals += 1;
            }
        }
        c.reached_goal = step.transition.reached_goal;
        c.missing += step.missing;
        self.stats.steps += 1;
        self.stats.missing_readings += step.missing;
        // The ledger checked again, independently of the grant path.
        if !shared::select::fits(step.spent, self.budget) {
            self.stats.steps_over_budget += 1;
            shared::log_line!(
                "orchestrator: error: episode {} step {} spent {} of a budget of {}",
                self.episode,
                step.t,
                step.spent,
                self.budget
            );
        }
    }

    fn end_episode(&mut self) {
        let mut done = std::mem::replace(&mut self.current, EpisodeSummary::new(self.episode + 1));
        done.discounted_return = self.world.as_ref().map_or(0.0, World::episode_return);
        if self.hooks.collect {
            self.collected.push(CollectedEpisode {
                episode: done.episode,
                steps: std::mem::take(&mut self.current_steps),
                discounted_return: done.discounted_return,
                reached_goal: done.reached_goal,
                missing: done.missing,
            });
        }
        if let Some(bar) = &self.hooks.progress {
            bar.inc(1);
        }
        if !self.hooks.quiet {
            self.out_line(format_args!(
                "episode {}: return {:.3}, {} steps, goal {}, UAVs asked per step {:.2}, budget spent {} ({:.2} per step), refusals {}, missing readings {}",
                done.episode,
                done.discounted_return,
                done.steps,
                if done.reached_goal {
                    "reached"
                } else {
                    "not reached"
                },
                done.asked as f64 / done.steps.max(1) as f64,
                done.spent,
                done.spent / done.steps.max(1) as f64,
                done.refusals,
                done.missing,
            ));
        }
        self.stats.episodes += 1;
        let t = &mut self.totals;
        t.episodes += 1;
        t.sum_return += done.discounted_return;
        t.goals += u64::from(done.reached_goal);
        t.refusals += done.refusals;
        t.missing += done.missing;
    }

    /// Ends the run whatever happened: the UAVs are told to leave, every
    /// child exits (or is killed after a grace period) and is reaped, dead
    /// nodes' resources are removed, and the summary is printed.
    fn finish(&mut self, result: anyhow::Result<Ended>) -> anyhow::Result<ExitCode> {
        // A step cut short still counts in the summary.
        let _ = self.close_record(f64::NAN);
        if let Some(step) = self.step.take() {
            self.record_step_summary(&step);
            if step.last {
                self.end_episode();
            }
        }
        if let Some(out) = self.trace.as_mut() {
            let _ = out.flush();
        }
        for uav in self.uavs.values() {
            let _ = ipc::wake(&uav.notifier, Wake::Shutdown);
        }
        if !matches!(result, Ok(Ended::Done)) {
            // The robot may be blocked in a request: tell it to stop.
            for child in &self.children {
                let _ = send_signal(child.id(), libc::SIGTERM);
            }
        }
        // Nobody reads the roster any more.
        self.robot_subscribed = false;
        self.shutdown.acknowledge();
        let started = Instant::now();
        loop {
            let mut running = false;
            for child in &mut self.children {
                running |= matches!(child.try_wait(), Ok(None));
            }
            // Hand-attached UAVs are not our children: their pidfds tell.
            for key in self.deaths.exited() {
                self.deaths.forget(key);
            }
            running |= self
                .uavs
                .keys()
                .any(|&id| self.deaths.is_watched(u64::from(id)));
            if !running {
                break;
            }
            let left = EXIT_GRACE.saturating_sub(started.elapsed());
            if left.is_zero() {
                break;
            }
            let _ = self.waitset.wait_and_process_once_with_timeout(
                |_| CallbackProgression::Continue,
                left.min(Duration::from_millis(50)),
            );
            let _ = inbox::drain(&self.ports.inbox, |_| {});
            // UAVs stopped by the same Ctrl-C say goodbye: answer at once.
            let _ = self.serve_roster();
        }
        for child in &mut self.children {
            if matches!(child.try_wait(), Ok(None)) {
                shared::log_line!(
                    "orchestrator: process {} did not exit; killing it",
                    child.id()
                );
                let _ = child.kill();
            }
            let _ = child.wait();
        }
        self.uavs.clear();
        if self.janitor.failures() > 0 {
            shared::log_line!(
                "orchestrator: warning: {} dead node(s) could not be cleaned up during the run",
                self.janitor.failures()
            );
        }
        let cleaned = self.node.try_cleanup_dead_nodes();
        if cleaned.cleanups > 0 {
            shared::log_line!(
                "orchestrator: removed the resources of {} dead process(es)",
                cleaned.cleanups
            );
        }
        let t = &self.totals;
        let n = t.episodes;
        if n > 0 && !self.hooks.quiet {
            let mean = t.sum_return / n as f64;
            let (goals, refusals, missing) = (t.goals, t.refusals, t.missing);
            let lost = self.lost_wakeups();
            let stalls = self.watchdog.stalls();
            self.out_line(format_args!(
                "summary: run {} seed {}: {n} episode(s), mean return {mean:.3}, goal reached {goals}/{n}, refusals {refusals}, missing readings {missing}, lost wake-ups recovered {lost}, stalls {stalls}",
                self.args.namespace, self.args.experiment.seed
            ));
        }
        if let Some(path) = &self.args.stats
            && let Err(e) = self.stats_now(false).write_atomic(path)
        {
            shared::log_line!("orchestrator: warning: {e:#}");
        }
        // A terminal's Ctrl-C reaches every process of the group at once: the
        // robot's goodbye may have been seen before our own signal.
        let result = match result {
            Err(_) if self.shutdown.requested() => Ok(Ended::Interrupted),
            other => other,
        };
        match result {
            Ok(Ended::Done) => Ok(ExitCode::SUCCESS),
            Ok(Ended::OutputClosed) => {
                shared::log_line!(
                    "orchestrator: standard output was closed; all processes of the run stopped"
                );
                Ok(ExitCode::SUCCESS)
            }
            Ok(Ended::Interrupted) => {
                shared::log_line!("orchestrator: interrupted; all processes of the run stopped");
                Ok(ExitCode::from(130))
            }
            Err(e) => {
                shared::log_line!("orchestrator: error: {e:#}");
                Ok(ExitCode::from(1))
            }
        }
    }
}
