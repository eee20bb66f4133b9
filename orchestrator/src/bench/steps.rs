//! Steps through the real processes: `orchestrator run` (this binary) as a
//! child, with the robot recording every step's phases
//! (`--robot-phase-times`), and the run's log read line by line to time the
//! swarm's attach and one extra UAV's. A run may have its scenario's UAVs
//! remote: started as `uav-swarm --connect` processes of a `uav-swarm
//! gateway` on loopback TCP (both found next to this executable, as the
//! local UAVs are; this binary knows nothing of the network), or started by
//! the bench on the standard event (`uav-swarm --standard-inbox`, the
//! Python UAV) to compare a UAV of another language's bindings.

use ipc::os::DyingWithParent;
use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{Receiver, RecvTimeoutError, channel};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use hdrhistogram::Histogram;
use ipc::os::ShutdownSignal;
use ipc::wake::mode::WaitMode;
use ipc::{self, Namespace};
use shared::scenario::{Patrol, Scenario, Uav};

use super::pingpong::{histogram, record};

/// Steps per episode assumed when choosing the number of episodes (the
/// paper's episodes take about 20 steps).
const STEPS_PER_EPISODE: u64 = 20;

/// How long a run may stay silent on stderr and still be alive.
const QUIET_LIMIT: Duration = Duration::from_secs(600);

/// The id of the extra UAV attached to a running swarm.
const EXTRA_UAV: u32 = 100_000;

pub use shared::phases::StepPhases;

/// Parses the robot's phase file.
pub fn parse_phases(text: &str) -> anyhow::Result<Vec<StepPhases>> {
    Ok(shared::phases::parse(text)?)
}

/// Histograms of the recorded steps.
pub struct StepStats {
    /// Steps recorded.
    pub steps: usize,
    /// Action round trip.
    pub act: Histogram<u64>,
    /// Selection compute.
    pub select: Histogram<u64>,
    /// Perception round trip (steps that asked somebody).
    pub perceive: Histogram<u64>,
    /// Belief updates.
    pub update: Histogram<u64>,
    /// The step.
    pub step: Histogram<u64>,
    /// The step minus selection and updates.
    pub ipc: Histogram<u64>,
    /// Steps per second (steps over the sum of the periods).
    pub steps_per_s: f64,
    /// Mean UAVs asked per step.
    pub mean_asked: f64,
}

impl StepStats {
    /// The statistics of `phases`.
    pub fn of(phases: &[StepPhases]) -> anyhow::Result<StepStats> {
        let mut s = StepStats {
            steps: phases.len(),
            act: histogram()?,
            select: histogram()?,
            perceive: histogram()?,
            update: histogram()?,
            step: histogram()?,
            ipc: histogram()?,
            steps_per_s: 0.0,
            mean_asked: 0.0,
        };
        let ns = Duration::from_nanos;
        let (mut periods, mut timed, mut asked) = (0u64, 0u64, 0u64);
        for p in phases {
            record(&mut s.act, ns(p.act));
            record(&mut s.select, ns(p.select));
            if p.asked > 0 {
                record(&mut s.perceive, ns(p.perceive));
            }
            record(&mut s.update, ns(p.update));
            record(&mut s.step, ns(p.step));
            record(&mut s.ipc, ns(p.ipc()));
            if p.period > 0 {
                periods += p.period;
                timed += 1;
            }
            asked += u64::from(p.asked);
        }
        if periods > 0 {
            s.steps_per_s = timed as f64 / (periods as f64 * 1e-9);
        }
        if !phases.is_empty() {
            s.mean_asked = asked as f64 / phases.len() as f64;
        }
        Ok(s)
    }
}

/// The swarm scenario of the scaling runs: the paper's map, rings, sensors
/// and costs, with `n` UAVs, `n / 3` per ring (the remainder on the outer
/// rings first), evenly phased on their ring. `n = 12` is the paper's
/// scenario exactly.
pub fn swarm_scenario(n: usize, budget: f64) -> Scenario {
    let mut scenario = Scenario::paper();
    let rings: Vec<(String, usize)> = scenario
        .rings
        .iter()
        .map(|r| (r.name.clone(), r.cells.len()))
        .collect();
    let k = rings.len().max(1);
    let mut uavs = Vec::with_capacity(n);
    let mut id = 0u32;
    for (i, (name, len)) in rings.iter().enumerate() {
        let count = n / k + usize::from(i < n % k);
        for j in 0..count {
            uavs.push(Uav {
                id,
                cost: 1.0,
                patrol: Patrol::Ring {
                    ring: name.clone(),
                    phase: j * len / count,
                },
                sensor: None,
            });
            id += 1;
        }
    }
    scenario.uavs = uavs;
    scenario.budget = budget;
    scenario
}

/// A run to measure.
pub struct RunSpec {
    /// Its namespace.
    pub namespace: String,
    /// Its scenario file (`None`: the paper's).
    pub scenario: Option<PathBuf>,
    /// Its budget (`None`: the scenario's).
    pub budget: Option<f64>,
    /// The robot's selection policy (`None`: the run's default, greedy).
    pub policy: Option<shared::select::SelectionPolicy>,
    /// Steps wanted (rounded up to whole episodes).
    pub steps: u64,
    /// Every process's waiting discipline.
    pub wait: WaitMode,
    /// The run's wake-up path.
    pub wake: ipc::WakePath,
    /// The robot's PBVI policy, computed once and shared by every run (the
    /// scenarios differ only in their UAVs).
    pub policy_file: PathBuf,
    /// Where the robot writes its phases.
    pub phase_file: PathBuf,
    /// Attach one UAV to the running swarm and time it.
    pub extra_uav: bool,
    /// Largest swarm.
    pub max_uavs: usize,
    /// Who starts the scenario's UAVs.
    pub uavs: UavStart,
}

/// Who starts the scenario's UAVs of a measured run, and how they talk.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum UavStart {
    /// The orchestrator, as its children (`uav-swarm` on the run's path).
    Orchestrator,
    /// The bench: `uav-swarm --connect` processes of a gateway on loopback
    /// TCP.
    Remote,
    /// The bench: `uav-swarm --standard-inbox` processes (iceoryx2's
    /// standard event for the wake-ups, as a UAV of other bindings).
    StandardInbox,
    /// The bench: the Python UAV (`PYTHON -m ap_uav`, python/).
    Python(PathBuf),
}

impl UavStart {
    /// Whether the run waits for UAVs the bench starts (`--no-uavs`).
    fn by_bench(&self) -> bool {
        *self != UavStart::Orchestrator
    }
}

impl RunSpec {
    /// Its scenario, read again (the paper's if it has no file).
    fn scenario_file(&self) -> anyhow::Result<Scenario> {
        Ok(match &self.scenario {
            Some(path) => Scenario::load_named(path)?,
            None => Scenario::paper(),
        })
    }
}

/// What a run measured.
pub struct RunResult {
    /// Every step's phases.
    pub phases: Vec<StepPhases>,
    /// `orchestrator run` started to the last scenario UAV joined.
    pub swarm_attach: Option<Duration>,
    /// The extra UAV's process started to its join served.
    pub extra_attach: Option<Duration>,
}

/// A child process killed (by its pid) and reaped on drop.
struct Guard(Child);

impl Drop for Guard {
    fn drop(&mut self) {
        if matches!(self.0.try_wait(), Ok(None)) {
            let _ = self.0.kill();
        }
        let _ = self.0.wait();
    }
}

fn spawn(mut cmd: Command) -> anyhow::Result<Guard> {
    cmd.dying_with_parent().stdin(Stdio::null());
    Ok(Guard(cmd.spawn().context("starting a benchmark process")?))
}

/// Lines of `from`, each with the instant it was read, on a channel.
fn lines_of(from: impl Read + Send + 'static) -> Receiver<(Instant, String)> {
    let (tx, rx) = channel();
    std::thread::spawn(move || {
        for line in BufReader::new(from).lines() {
            let Ok(line) = line else { break };
            if tx.send((Instant::now(), line)).is_err() {
                break;
            }
        }
    });
    rx
}

/// The id in "orchestrator: UAV <id> joined ...".
fn joined_id(line: &str) -> Option<u32> {
    line.strip_prefix("orchestrator: UAV ")?
        .split_once(" joined")?
        .0
        .parse()
        .ok()
}

/// Removes the resources of the dead processes of `namespace` and, if no
/// process of it is alive, its last file.
fn remove_dead(namespace: &str) -> anyhow::Result<()> {
    let namespace = Namespace::new(namespace)?;
    let config = ipc::config(&namespace, ipc::Role::Orchestrator)?;
    let census = ipc::sweep_dead_nodes(&config, ipc::Wakes::detect(&config)?)?;
    if census.alive == 0 {
        ipc::remove_run_leftovers(&namespace);
    }
    Ok(())
}

/// `orchestrator run` for `spec`, the robot writing its phase times.
fn run_command(exe: &Path, spec: &RunSpec) -> Command {
    let episodes = spec.steps.div_ceil(STEPS_PER_EPISODE).max(1);
    let mut cmd = Command::new(exe);
    cmd.arg("run")
        .arg("--namespace")
        .arg(&spec.namespace)
        .arg("--episodes")
        .arg(episodes.to_string())
        .arg("--wait")
        .arg(spec.wait.to_string())
        .arg("--wake")
        .arg(spec.wake.to_string())
        .arg("--policy-file")
        .arg(&spec.policy_file)
        .arg("--robot-phase-times")
        .arg(&spec.phase_file)
        .arg("--max-uavs")
        .arg(spec.max_uavs.to_string());
    if let Some(path) = &spec.scenario {
        cmd.arg("--scenario").arg(path);
    }
    if let Some(b) = spec.budget {
        cmd.arg("--budget").arg(b.to_string());
    }
    if spec.uavs.by_bench() {
        cmd.arg("--no-uavs");
    }
    if let Some(policy) = &spec.policy {
        cmd.arg("--policy").arg(policy.to_string());
    }
    // The bench reads the run's progress lines (`orchestrator: all scenario
    // UAVs joined`, `orchestrator: UAV N joined ...`, logged by
    // `orchestrator::run`): the user's log filter, already checked by this
    // process, must not hide them.
    let filter = std::env::var(cmdline::logging::VARIABLE).unwrap_or_default();
    cmd.env(
        cmdline::logging::VARIABLE,
        format!("{filter},orchestrator::run=info"),
    );
    cmd
}

/// The UAV attached by hand once the swarm is in (its attach is timed).
fn extra_uav_command(uav_exe: &Path, spec: &RunSpec) -> Command {
    let mut cmd = Command::new(uav_exe);
    cmd.arg("--namespace")
        .arg(&spec.namespace)
        .arg("--wait")
        .arg(spec.wait.to_string())
        .arg("--id")
        .arg(EXTRA_UAV.to_string())
        .arg("--ring")
        .arg("outer")
        .arg("--phase")
        .arg("3")
        .stdout(Stdio::null())
        .stderr(Stdio::null());
    cmd
}

/// Woken with the run's shutdown (or still trying to join a run that
/// ended first): ask the extra UAV to leave, then kill it (its guard).
fn stop_extra_uav(mut uav: Guard) {
    if matches!(uav.0.try_wait(), Ok(None)) {
        let _ = ipc::os::send_signal(uav.0.id(), libc::SIGTERM);
    }
    let until = Instant::now() + Duration::from_secs(3);
    while matches!(uav.0.try_wait(), Ok(None)) && Instant::now() < until {
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// What `uav-swarm --version` says when the binary has remote UAVs (its
/// `remote` feature).
const REMOTE_BUILT: &str = "(remote UAVs: built in)";

/// Whether the `uav-swarm` beside this binary was built with remote UAVs:
/// `None` if it was, else why not (to be said instead of the remote rows).
pub fn remote_uavs_missing() -> anyhow::Result<Option<String>> {
    let exe = std::env::current_exe().context("locating the orchestrator binary")?;
    let uav_exe = exe.with_file_name("uav-swarm");
    let out = Command::new(&uav_exe)
        .arg("--version")
        .stdin(Stdio::null())
        .stderr(Stdio::null())
        .output()
        .with_context(|| format!("running {} --version", uav_exe.display()))?;
    let said = String::from_utf8_lossy(&out.stdout);
    Ok((!said.contains(REMOTE_BUILT)).then(|| {
        format!(
            "remote rows not measured: {} was built without remote UAVs (`cargo build --release -p uav-swarm --features remote` builds them in)",
            uav_exe.display()
        )
    }))
}

/// How long the gateway may take to print its endpoint.
const GATEWAY_START: Duration = Duration::from_secs(60);

/// The processes of a run's remote UAVs: the gateway and one `uav-swarm
/// --connect` per scenario UAV, killed (by pid) on drop.
struct RemoteSwarm {
    _gateway: Guard,
    _uavs: Vec<Guard>,
}

/// Starts the gateway of `spec`'s run on a free loopback port and the
/// scenario's UAVs as remote UAVs connected to it.
fn start_remote_swarm(uav_exe: &Path, spec: &RunSpec) -> anyhow::Result<RemoteSwarm> {
    let scenario = spec.scenario_file()?;
    let mut cmd = Command::new(uav_exe);
    cmd.args(["gateway", "--namespace", &spec.namespace])
        .args(["--listen", "tcp/127.0.0.1:0", "--wait"])
        .arg(spec.wait.to_string())
        .env(cmdline::logging::VARIABLE, "info")
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    let mut gateway = spawn(cmd)?;
    let lines = gateway
        .0
        .stderr
        .take()
        .map(lines_of)
        .context("the gateway has no stderr pipe")?;
    let until = Instant::now() + GATEWAY_START;
    let endpoint = loop {
        let left = until.saturating_duration_since(Instant::now());
        let (_, line) = lines
            .recv_timeout(left)
            .context("the gateway did not say where it listens")?;
        if let Some(rest) = line.split("listening on ").nth(1) {
            break rest.split_whitespace().next().unwrap_or("").to_string();
        }
    };
    // The rest of its log is not needed; the pipe must not fill.
    std::thread::spawn(move || while lines.recv().is_ok() {});
    let mut uavs = Vec::new();
    for uav in &scenario.uavs {
        let mut cmd = Command::new(uav_exe);
        cmd.args(["--connect", &endpoint])
            .args(uav.command_line(&scenario)?)
            .stdout(Stdio::null())
            .stderr(Stdio::null());
        uavs.push(spawn(cmd)?);
    }
    Ok(RemoteSwarm {
        _gateway: gateway,
        _uavs: uavs,
    })
}

/// The UAVs of `spec`'s scenario, started by the bench as local processes
/// of `start` ([`UavStart::StandardInbox`] or [`UavStart::Python`]).
fn start_local_swarm(uav_exe: &Path, spec: &RunSpec) -> anyhow::Result<Vec<Guard>> {
    let scenario = spec.scenario_file()?;
    let mut uavs = Vec::new();
    for uav in &scenario.uavs {
        let mut cmd = match &spec.uavs {
            UavStart::Python(python) => {
                let mut cmd = Command::new(python);
                cmd.args(["-m", "ap_uav"]);
                cmd
            }
            _ => {
                let mut cmd = Command::new(uav_exe);
                cmd.args(["--standard-inbox", "--wait"])
                    .arg(spec.wait.to_string());
                cmd
            }
        };
        cmd.args(["--namespace", &spec.namespace])
            .args(uav.command_line(&scenario)?)
            .stdout(Stdio::null())
            .stderr(Stdio::null());
        uavs.push(spawn(cmd)?);
    }
    Ok(uavs)
}

/// Runs `spec` through the processes and collects the robot's phases.
// Long: one run's child processes (the run, the swarm's extra UAV, the remote
// UAVs) watched in one loop over its log lines until its end, then its phases
// read.
pub fn measure_run(spec: &RunSpec, shutdown: &ShutdownSignal) -> anyhow::Result<RunResult> {
    let exe = std::env::current_exe().context("locating the orchestrator executable")?;
    let uav_exe = exe.with_file_name("uav-swarm");
    let mut cmd = run_command(&exe, spec);
    cmd.stdout(Stdio::piped()).stderr(Stdio::piped());
    let _ = std::fs::remove_file(&spec.phase_file);
    let started = Instant::now();
    let mut run = spawn(cmd)?;
    let out = run.0.stdout.take().map(lines_of);
    let err = run
        .0
        .stderr
        .take()
        .map(lines_of)
        .context("the run has no stderr pipe")?;
    let mut log: Vec<String> = Vec::new();
    let mut swarm_attach = None;
    let mut extra: Option<(Instant, Guard)> = None;
    let mut extra_attach = None;
    let mut remote: Option<RemoteSwarm> = None;
    let mut local: Option<Vec<Guard>> = None;
    loop {
        if shutdown.requested() {
            bail!("interrupted");
        }
        let (at, line) = match err.recv_timeout(Duration::from_millis(200)) {
            Ok(got) => got,
            Err(RecvTimeoutError::Timeout) => {
                if started.elapsed() > QUIET_LIMIT && log.is_empty() {
                    bail!("the run said nothing for {} s", QUIET_LIMIT.as_secs());
                }
                continue;
            }
            Err(RecvTimeoutError::Disconnected) => break,
        };
        if line == "orchestrator: all scenario UAVs joined" {
            swarm_attach = Some(at - started);
        }
        if line.starts_with("orchestrator: waiting for the scenario's") {
            match &spec.uavs {
                UavStart::Remote if remote.is_none() => {
                    remote = Some(start_remote_swarm(&uav_exe, spec)?);
                }
                UavStart::StandardInbox | UavStart::Python(_) if local.is_none() => {
                    local = Some(start_local_swarm(&uav_exe, spec)?);
                }
                _ => {}
            }
        }
        // As soon as the swarm is in (the robot is still loading its policy),
        // so that even a short run is still going when the UAV joins.
        if line == "orchestrator: all scenario UAVs joined" && spec.extra_uav && extra.is_none() {
            let cmd = extra_uav_command(&uav_exe, spec);
            let at = Instant::now();
            extra = Some((at, spawn(cmd)?));
        }
        if joined_id(&line) == Some(EXTRA_UAV)
            && let Some((spawned, _)) = &extra
        {
            extra_attach = Some(at - *spawned);
        }
        log.push(line);
        if log.len() > 400 {
            log.drain(..200);
        }
    }
    let status = run.0.wait().context("waiting for the run")?;
    // The gateway and the UAVs end with the run; whatever is left is killed.
    drop(remote);
    drop(local);
    if let Some((_, uav)) = extra.take() {
        stop_extra_uav(uav);
    }
    drop(out);
    // Whatever a killed process left in the run's namespace goes too.
    remove_dead(&spec.namespace)?;
    if !status.success() {
        let tail = log[log.len().saturating_sub(15)..].join("\n");
        bail!("the benchmark run failed ({status}); its last messages:\n{tail}");
    }
    let text = std::fs::read_to_string(&spec.phase_file).with_context(|| {
        format!(
            "reading the robot's phase times {}",
            spec.phase_file.display()
        )
    })?;
    let _ = std::fs::remove_file(&spec.phase_file);
    Ok(RunResult {
        phases: parse_phases(&text)?,
        swarm_attach,
        extra_attach,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_swarm_scenario_of_12_is_the_papers() {
        assert_eq!(swarm_scenario(12, 2.0), Scenario::paper());
        for n in [64, 128, 256] {
            let s = swarm_scenario(n, 4.0);
            assert_eq!(s.uavs.len(), n);
            assert_eq!(s.budget, 4.0);
            s.validate().unwrap();
        }
    }

    #[test]
    fn phase_files_parse_and_summarise() {
        let text = "# act_ns select_ns perceive_ns update_ns step_ns period_ns asked\n\
                    1000 2000 3000 4000 11000 20000 2\n\
                    1000 2000 0 4000 8000 0 0\n";
        let phases = parse_phases(text).unwrap();
        assert_eq!(phases.len(), 2);
        assert_eq!(phases[0].ipc(), 5000);
        let stats = StepStats::of(&phases).unwrap();
        assert_eq!(stats.perceive.len(), 1);
        assert!((stats.steps_per_s - 50_000.0).abs() < 1e-6);
        assert!((stats.mean_asked - 1.0).abs() < 1e-12);
        assert!(parse_phases("1 2 3").is_err());
        assert!(parse_phases("a b c d e f g").is_err());
    }

    #[test]
    fn join_lines_name_their_uav() {
        assert_eq!(
            joined_id("orchestrator: UAV 13 joined (pid 5, cost 1, 28 patrol cell(s))"),
            Some(13)
        );
        assert_eq!(joined_id("orchestrator: UAV 13 left"), None);
    }
}
