//! `orchestrator bench`: latency benchmarks with baselines measured in the
//! same run, on the same machine, with the same payload sizes, waiting
//! discipline and CPU placement.
//!
//! Baselines: a request-response ping-pong with a peer process (this
//! binary, started as the hidden `bench-peer` subcommand) over raw iceoryx2
//! (the run's control channel and inboxes, in a namespace of its own) and
//! over a Unix domain socket ([`pingpong`], [`socket`]); the socket twin
//! of the whole step, four processes of this binary over blocking Unix
//! sockets in the relay and the direct shape ([`twin`]); the hand-off
//! floors, one-way wake-ups times the step's sequential hand-offs
//! ([`handoffs`]). Then the runs through the real processes ([`steps`]): the
//! paper's scenario, the same step with remote UAVs and with UAVs of other
//! bindings ([`uav_kinds`]), and the swarm scaling with plain and lazy greedy. What
//! is compared with what: [`findings`]; the table and files: [`results`].

mod findings;
mod handoffs;
mod pingpong;
mod placement;
mod results;
mod socket;
mod steps;
mod study;
mod twin;
mod uav_kinds;
mod wakeups;

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, bail};
use clap::Args;
use ipc::os::ShutdownSignal;
use ipc::{Namespace, WakePath};

use findings::{Baselines, Findings, Twins};
use handoffs::Shape;
use ipc::wake::mode::WaitMode;
use pingpong::{REPLY_BYTES, REQUEST_BYTES, Transport};
use placement::{PinGuard, Placement};
use results::{Machine, Report, Row, ScaleRow};
use shared::select::SelectionPolicy;
use steps::StepStats;

/// `orchestrator bench`.
#[derive(Clone, Debug, Args)]
pub struct BenchArgs {
    /// Round trips of each baseline ping-pong (after a warm-up of a tenth as
    /// many, at least 10).
    #[arg(long, default_value_t = 20_000, value_parser = clap::value_parser!(u64).range(1..=100_000_000))]
    pub round_trips: u64,
    /// Steps of each run through the processes (whole episodes of about 20
    /// steps) and of the step's socket twin in each shape; 0 skips both
    /// (ping-pongs only).
    #[arg(long, default_value_t = 1000)]
    pub steps: u64,
    /// Runs per arm of the timed study (`orchestrator experiment` with
    /// `--jobs 1` and its default jobs, against `orchestrator simulate` of
    /// the same episodes); 0 skips it.
    #[arg(long, default_value_t = 1000, value_parser = clap::value_parser!(u64).range(0..=1_000_000))]
    pub study_runs: u64,
    /// Swarm sizes of the scaling runs (comma-separated), or `none`.
    #[arg(long, default_value = "12,64,128,256", value_parser = parse_sizes)]
    pub uavs: Sizes,
    /// Budgets of the scaling runs (comma-separated).
    #[arg(long, default_value = "2,4", value_parser = parse_bench_budget, value_delimiter = ',', num_args = 1, action = clap::ArgAction::Set)]
    pub budgets: Vec<f64>,
    /// How every receive path waits: blocking (a WaitSet, a blocking read),
    /// busy-poll (check in a loop; block after 1 s without data) or
    /// spin-then-block[=DURATION] (check in a loop for DURATION, default
    /// 100us, then block).
    #[arg(long, default_value = "blocking")]
    pub wait: WaitMode,
    /// The wake-up paths to compare (comma-separated): each gets an iceoryx2
    /// ping-pong and a run of the paper's scenario; the first is the path
    /// under test (the targets, the scaling runs, the study).
    #[arg(long, default_value = "semaphore,socket-event", value_parser = parse_wake, value_delimiter = ',', num_args = 1, action = clap::ArgAction::Set)]
    pub wake: Vec<WakePath>,
    /// Pin the processes: same-core (all on one CPU) or cross-core (the two
    /// ends of a ping-pong on two CPUs; the runs stay unpinned). Default:
    /// unpinned.
    #[arg(long)]
    pub pin: Option<Placement>,
    /// The Python with the Python UAV (python/) installed, for the rows of
    /// Python UAVs; default: `target/py-venv/bin/python` beside this build,
    /// if it is there (else those rows are skipped, and the bench says so).
    #[arg(long, value_name = "PYTHON")]
    pub python: Option<PathBuf>,
    /// Write bench.csv and bench.json into DIR.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// A smoke run: 200 round trips, 40 steps, scaling at 12 UAVs and
    /// budget 2 only, a study of 4 runs per arm.
    #[arg(long)]
    pub quick: bool,
    /// Run only the lost-wake-up stress test for this long (e.g. 20s): a
    /// listener in a WaitSet and four notifier processes; prints how many
    /// waits timed out with notifications pending.
    #[arg(long, value_name = "DURATION", value_parser = parse_stress_duration)]
    pub wakeups: Option<std::time::Duration>,
    /// How the stress test drains its inbox: once (one try_wait, as
    /// iceoryx2's examples do) or until-empty (what every process of a run
    /// does).
    #[arg(long, default_value = "until-empty")]
    pub drain: ipc::wake::inbox::DrainMode,
}

fn parse_stress_duration(s: &str) -> Result<std::time::Duration, String> {
    let d = ipc::wake::mode::parse_duration(s)?;
    if d < std::time::Duration::from_millis(100) || d > std::time::Duration::from_secs(3600) {
        return Err(format!("the stress test runs from 100ms to 3600s, got {s}"));
    }
    Ok(d)
}

/// Swarm sizes (`--uavs`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Sizes(pub Vec<usize>);

fn parse_sizes(s: &str) -> Result<Sizes, String> {
    if s == "none" {
        return Ok(Sizes(Vec::new()));
    }
    s.split(',')
        .map(|x| match x.trim().parse::<usize>() {
            Ok(n) if (1..=shared::limits::MAX_UAVS - 8).contains(&n) => Ok(n),
            _ => Err(format!(
                "'{x}' is not a swarm size: use 1 to {} UAVs, e.g. 12,64,128,256 (or none)",
                shared::limits::MAX_UAVS - 8
            )),
        })
        .collect::<Result<_, _>>()
        .map(Sizes)
}

/// One path of `--wake`.
fn parse_wake(x: &str) -> Result<WakePath, String> {
    x.trim().parse()
}

/// One budget of `--budgets` (clap splits the list at the commas; one
/// occurrence of the flag, as with a single value).
fn parse_bench_budget(x: &str) -> Result<f64, String> {
    match x.trim().parse::<f64>() {
        Ok(b) if b.is_finite() && b >= 0.0 => Ok(b),
        _ => Err(format!("'{x}' is not a budget: use numbers >= 0, e.g. 2,4")),
    }
}

/// `orchestrator bench-peer` (hidden): the other end of a baseline
/// ping-pong, started by `orchestrator bench`.
#[derive(Clone, Debug, Args)]
pub struct PeerArgs {
    /// The mechanism.
    #[arg(long, value_enum)]
    pub transport: Transport,
    /// The iceoryx2 namespace (iceoryx2).
    #[arg(long)]
    pub namespace: Option<String>,
    /// The socket file (socket), or the folder of the twin's sockets
    /// (twin).
    #[arg(long)]
    pub socket: Option<PathBuf>,
    /// The waiting discipline.
    #[arg(long)]
    pub wait: WaitMode,
    /// The wake-up path (iceoryx2).
    #[arg(long, default_value_t)]
    pub wake: WakePath,
    /// Pin this process to this CPU.
    #[arg(long)]
    pub cpu: Option<usize>,
    /// The benchmark process (the peer leaves when it is gone).
    #[arg(long)]
    pub parent: u32,
    /// The notifier's seed (notifier).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// How long the notifier runs (notifier).
    #[arg(long, value_parser = parse_stress_duration)]
    pub duration: Option<std::time::Duration>,
    /// The process's role in the step's socket twin (twin).
    #[arg(long, value_enum)]
    pub role: Option<twin::Role>,
    /// The step's shape (twin).
    #[arg(long, value_enum)]
    pub shape: Option<handoffs::Shape>,
    /// Which UAV this process is (twin, `--role uav`).
    #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(u16).range(0..handoffs::STEP_UAVS as i64))]
    pub uav: u16,
    /// Steps the twin robot times (twin).
    #[arg(long, default_value_t = 0)]
    pub steps: u64,
    /// Steps the twin robot runs first, untimed (twin).
    #[arg(long, default_value_t = 0)]
    pub warmup: u64,
}

/// Removes the benchmark's scratch folder (policy, scenarios, phase files)
/// on drop.
struct Scratch(PathBuf);

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// What one `orchestrator bench` measures, from its flags (`--quick` cuts
/// every count).
struct Plan {
    /// Round trips of each baseline, and the warm-up before them.
    count: u64,
    warmup: u64,
    /// Steps of each run through the processes (0: none).
    steps: u64,
    /// Runs per arm of the timed study (0: none).
    study_runs: u64,
    sizes: Vec<usize>,
    budgets: Vec<f64>,
    /// The wake-up paths, the one under test first, none twice.
    wakes: Vec<WakePath>,
    placement: Placement,
    own_cpu: Option<usize>,
    peer_cpu: Option<usize>,
}

/// The warm-up before `count` measured round trips or twin steps: a tenth
/// as many, at least 10.
fn warmup_of(count: u64) -> u64 {
    (count / 10).max(10)
}

impl Plan {
    /// The socket twin's untimed steps before its `steps`.
    fn step_warmup(&self) -> u64 {
        warmup_of(self.steps)
    }

    fn of(args: &BenchArgs) -> anyhow::Result<Plan> {
        let count = if args.quick { 200 } else { args.round_trips };
        let steps = if args.quick {
            args.steps.min(40)
        } else {
            args.steps
        };
        let (sizes, budgets) = if args.quick {
            (
                args.uavs.0.iter().copied().take(1).collect(),
                args.budgets.iter().copied().take(1).collect(),
            )
        } else {
            (args.uavs.0.clone(), args.budgets.clone())
        };
        let placement = args.pin.unwrap_or_default();
        let (own_cpu, peer_cpu) = placement.cpus()?;
        let mut wakes = Vec::new();
        for &path in &args.wake {
            if wakes.contains(&path) {
                bail!(
                    "--wake names {path} twice: give each path once, e.g. semaphore,socket-event"
                );
            }
            wakes.push(path);
        }
        let study_runs = if args.quick {
            args.study_runs.min(4)
        } else {
            args.study_runs
        };
        Ok(Plan {
            count,
            warmup: warmup_of(count),
            steps,
            study_runs,
            sizes,
            budgets,
            wakes,
            placement,
            own_cpu,
            peer_cpu,
        })
    }
}

/// Runs the benchmarks and prints the table.
pub fn run(args: &BenchArgs) -> anyhow::Result<ExitCode> {
    let shutdown = ShutdownSignal::install().context("installing the signal handler")?;
    if let Some(duration) = args.wakeups {
        return wakeup_stress(duration, args.drain, &shutdown);
    }
    let plan = Plan::of(args)?;
    let pid = std::process::id();
    let scratch = Scratch(std::env::temp_dir().join(format!("ap-bench-{pid}")));
    std::fs::create_dir_all(&scratch.0)
        .with_context(|| format!("creating the scratch folder {}", scratch.0.display()))?;
    let namespace = Namespace::new(&format!("bench-{pid}"))?;
    let mut found = Findings::default();
    let base = baselines(args, &plan, &namespace, &scratch, &shutdown, &mut found)?;
    findings::floors(&base, &mut found);
    if plan.steps > 0 {
        let twins = twins(&plan, &scratch, &shutdown, &mut found)?;
        let ipc_p50 = runs(args, &plan, &scratch, &shutdown, &mut found)?;
        findings::step_ratios(&ipc_p50, &base, Some(twins), &mut found);
    }
    findings::scaling_ratios(&plan.sizes, &mut found);
    if plan.study_runs > 0 {
        let jobs = crate::experiment::jobs::default_jobs();
        let mut each = vec![1];
        if jobs > 1 {
            each.push(jobs);
        }
        let _pinned = PinGuard::pin(tree_cpu(&plan))?;
        let times = study::measure(
            &scratch.0,
            &format!("bench-{pid}-j"),
            plan.study_runs,
            &each,
            &shutdown,
        )
        .context("the timed study")?;
        findings::study_ratios(&times, &mut found);
        let batches: &[usize] = if args.quick {
            &[1, crate::experiment::DEFAULT_BATCH]
        } else {
            &[1, 2, 4, 8, 16, 32, 64, 128, 256]
        };
        let sweep = study::sweep_batches(
            &scratch.0,
            &format!("bench-{pid}-k"),
            plan.study_runs,
            batches,
            &shutdown,
        )
        .context("the batch sweep")?;
        findings::batch_ratios(&sweep, &mut found);
    }
    let report = Report {
        machine: Machine::here(),
        wait: args.wait.to_string(),
        wakes: plan.wakes.iter().map(ToString::to_string).collect(),
        placement: plan.placement.to_string(),
        round_trips: plan.count,
        warmup: plan.warmup,
        request_bytes: REQUEST_BYTES,
        reply_bytes: REPLY_BYTES,
        twin_steps: plan.steps,
        twin_warmup: plan.step_warmup(),
        rows: found.rows,
        floors: found.floors,
        ratios: found.ratios,
        scaling: found.scaling,
        notes: found.notes,
    };
    print!("{}", report.table());
    if let Some(dir) = &args.out {
        report.write_files(dir)?;
        log::info!(
            "orchestrator bench: wrote {} and {}",
            dir.join("bench.csv").display(),
            dir.join("bench.json").display()
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// The baselines, pinned as `--pin` says: the iceoryx2 and Unix socket
/// ping-pongs' rows; their p50s, the floors a step is compared with.
fn baselines(
    args: &BenchArgs,
    plan: &Plan,
    namespace: &Namespace,
    scratch: &Scratch,
    shutdown: &ShutdownSignal,
    found: &mut Findings,
) -> anyhow::Result<Baselines> {
    let (count, warmup, placement) = (plan.count, plan.warmup, plan.placement);
    let _pinned = PinGuard::pin(plan.own_cpu)?;
    let mut iceoryx2_rtt = Vec::new();
    for &path in &plan.wakes {
        log::info!(
            "orchestrator bench: iceoryx2 ping-pong ({path}), {count} round trips ({}, {placement})",
            args.wait
        );
        let iox = pingpong::iceoryx2_client(
            namespace,
            path,
            args.wait,
            warmup,
            count,
            plan.peer_cpu,
            shutdown,
        )
        .with_context(|| format!("the iceoryx2 ping-pong ({path})"))?;
        let row = Row::from_histogram(
            &format!("{}-rtt", findings::iceoryx2_key(path)),
            &format!("iceoryx2 request-response round trip, {path}"),
            &iox.round_trips,
        );
        iceoryx2_rtt.push((path, row.p50_us));
        found.rows.push(row);
    }
    log::info!(
        "orchestrator bench: Unix socket ping-pong, {count} round trips ({}, {placement})",
        args.wait
    );
    let uds = socket::socket_client(
        &scratch.0,
        args.wait,
        warmup,
        count,
        plan.peer_cpu,
        shutdown,
    )
    .context("the Unix socket ping-pong")?;
    let uds = Row::from_histogram("socket-rtt", "Unix socket round trip", &uds.round_trips);
    let p50s = Baselines {
        iceoryx2_rtt,
        socket_rtt: uds.p50_us,
    };
    found.rows.push(uds);
    Ok(p50s)
}

/// The CPU of the process trees (the runs, the twin): same-core pins the
/// whole tree, which inherits the CPU; cross-core has no meaning for a tree
/// of many processes: they stay unpinned.
fn tree_cpu(plan: &Plan) -> Option<usize> {
    if plan.placement == Placement::SameCore {
        plan.own_cpu
    } else {
        None
    }
}

/// The socket twin of the step, in each shape, for as many steps as the
/// runs (after a warm-up like the ping-pongs'): its rows and medians.
fn twins(
    plan: &Plan,
    scratch: &Scratch,
    shutdown: &ShutdownSignal,
    found: &mut Findings,
) -> anyhow::Result<Twins> {
    let (steps, warmup) = (plan.steps, plan.step_warmup());
    let mut measured = Vec::new();
    for shape in Shape::ALL {
        if shutdown.requested() {
            bail!("interrupted");
        }
        log::info!(
            "orchestrator bench: socket twin of the step ({shape}), {steps} steps, {} processes, blocking",
            handoffs::STEP_UAVS + 2
        );
        let hist = twin::measure(&scratch.0, shape, warmup, steps, tree_cpu(plan))
            .with_context(|| format!("the socket twin of the step ({shape})"))?;
        measured.push(hist);
    }
    if shutdown.requested() {
        bail!("interrupted");
    }
    let [relay, direct] = measured.as_slice() else {
        bail!("the socket twin measured {} shapes, not 2", measured.len());
    };
    Ok(findings::twin_rows(relay, direct, found))
}

/// The selection policies of every scaling run: plain greedy, then lazy
/// greedy (the same subsets, fewer evaluations).
const SCALING_POLICIES: [SelectionPolicy; 2] = [
    SelectionPolicy::Greedy { beta: 1.0 },
    SelectionPolicy::LazyGreedy { beta: 1.0 },
];

/// The runs through the processes: the paper's scenario on every wake-up
/// path (its step's phases; returns each path's step IPC median, us), then
/// every swarm size and budget with plain and lazy greedy on the path under
/// test.
// Long: every run through the processes in the order of the log (the paper's
// step on each path, then each size, budget and policy), numbered as they go.
fn runs(
    args: &BenchArgs,
    plan: &Plan,
    scratch: &Scratch,
    shutdown: &ShutdownSignal,
    found: &mut Findings,
) -> anyhow::Result<Vec<(WakePath, f64)>> {
    let tested = plan.wakes.first().copied().unwrap_or_default();
    let (pid, steps) = (std::process::id(), plan.steps);
    let policy_file = scratch.0.join("policy.bin");
    let run_cpu = tree_cpu(plan);
    if plan.placement == Placement::CrossCore {
        found.notes.push(
            "--pin cross-core pins the baselines only; the socket twin and the runs through the processes are unpinned"
                .to_string(),
        );
    }
    // Namespaces: at most 24 letters, digits or '-': the scaling runs are
    // numbered (`bench-PID-s0`, `-s1`, ... in the order of the log), their
    // files named by size, budget and policy.
    let spec = |name: &str, namespace: &str, wake, scenario: Option<PathBuf>, budget, policy| {
        steps::RunSpec {
            namespace: format!("bench-{pid}-{namespace}"),
            extra_uav: scenario.is_some(),
            scenario,
            budget,
            policy,
            steps,
            wait: args.wait,
            wake,
            policy_file: policy_file.clone(),
            phase_file: scratch.0.join(format!("phases-{name}.txt")),
            max_uavs: plan.sizes.iter().copied().max().unwrap_or(12).max(12) + 1,
            uavs: steps::UavStart::Orchestrator,
        }
    };
    let mut ipc_p50 = Vec::new();
    for (i, &path) in plan.wakes.iter().enumerate() {
        if shutdown.requested() {
            bail!("interrupted");
        }
        log::info!(
            "orchestrator bench: {steps} steps of the paper's scenario through the processes ({}, {path})",
            args.wait
        );
        let paper = {
            let _pinned = PinGuard::pin(run_cpu)?;
            let (name, namespace) = (format!("paper-{path}"), format!("p{i}"));
            steps::measure_run(&spec(&name, &namespace, path, None, None, None), shutdown)
                .with_context(|| format!("the run of the paper's scenario ({path})"))?
        };
        ipc_p50.push((
            path,
            findings::paper_rows(&StepStats::of(&paper.phases)?, path, found),
        ));
    }
    let bench = uav_kinds::Bench {
        spec: |name: &str, namespace: &str, file| {
            spec(name, namespace, tested, Some(file), None, None)
        },
        tested,
        scratch,
        run_cpu,
        shutdown,
    };
    uav_kinds::measure(&bench, args.python.as_deref(), found)?;
    let mut ordinal = 0usize;
    for &n in &plan.sizes {
        for &budget in &plan.budgets {
            let file = scratch.0.join(format!("swarm-n{n}-b{budget}.toml"));
            std::fs::write(&file, steps::swarm_scenario(n, budget).to_toml())
                .with_context(|| format!("writing {}", file.display()))?;
            for policy in SCALING_POLICIES {
                if shutdown.requested() {
                    bail!("interrupted");
                }
                let name = format!("n{n}-b{budget}-{policy}");
                let namespace = format!("s{ordinal}");
                ordinal += 1;
                log::info!(
                    "orchestrator bench: {steps} steps with {n} UAV processes, budget {budget}, {policy} ({}, {tested}, namespace bench-{pid}-{namespace})",
                    args.wait
                );
                let result = {
                    let _pinned = PinGuard::pin(run_cpu)?;
                    let spec = spec(
                        &name,
                        &namespace,
                        tested,
                        Some(file.clone()),
                        Some(budget),
                        Some(policy),
                    );
                    steps::measure_run(&spec, shutdown).with_context(|| {
                        format!("the run with {n} UAVs, budget {budget} and {policy}")
                    })?
                };
                let stats = StepStats::of(&result.phases)?;
                found
                    .scaling
                    .push(ScaleRow::of((n, budget), &policy, &stats, &result));
            }
        }
    }
    Ok(ipc_p50)
}

/// `orchestrator bench --wakeups`: prints the stress test's counts.
fn wakeup_stress(
    duration: std::time::Duration,
    drain: ipc::wake::inbox::DrainMode,
    shutdown: &ShutdownSignal,
) -> anyhow::Result<ExitCode> {
    let namespace = Namespace::new(&format!("wake-{}", std::process::id()))?;
    log::info!(
        "orchestrator bench: lost wake-ups: one listener in a WaitSet (50 ms timeout), {} notifier processes every 1-40 us, {:.1} s, drain {drain:?}",
        wakeups::NOTIFIERS,
        duration.as_secs_f64()
    );
    let counts = wakeups::stress(&namespace, duration, drain, shutdown)?;
    println!(
        "wake-ups {}, notifications drained {}, timeouts with notifications pending (lost wake-ups) {}, idle timeouts {}",
        counts.wakeups, counts.events, counts.lost, counts.idle_timeouts
    );
    Ok(ExitCode::SUCCESS)
}

/// The peer of a baseline ping-pong.
pub fn run_peer(args: &PeerArgs) -> anyhow::Result<ExitCode> {
    if let Some(cpu) = args.cpu {
        placement::pin_to(&[cpu]).with_context(|| format!("pinning the peer to CPU {cpu}"))?;
    }
    match args.transport {
        Transport::Iceoryx2 => {
            let name = args
                .namespace
                .as_deref()
                .context("bench-peer --transport iceoryx2 needs --namespace")?;
            pingpong::iceoryx2_server(&Namespace::new(name)?, args.wake, args.wait, args.parent)?;
        }
        Transport::Socket => {
            let path = args
                .socket
                .as_deref()
                .context("bench-peer --transport socket needs --socket")?;
            socket::socket_server(path, args.wait)?;
        }
        Transport::Notifier => {
            let name = args
                .namespace
                .as_deref()
                .context("bench-peer --transport notifier needs --namespace")?;
            let duration = args
                .duration
                .context("bench-peer --transport notifier needs --duration")?;
            wakeups::notifier(&Namespace::new(name)?, args.seed, duration, args.parent)?;
        }
        Transport::Twin => {
            let dir = args
                .socket
                .as_deref()
                .context("bench-peer --transport twin needs --socket (a folder)")?;
            twin::run_role(&twin::Orders {
                role: args
                    .role
                    .context("bench-peer --transport twin needs --role")?,
                shape: args
                    .shape
                    .context("bench-peer --transport twin needs --shape")?,
                dir,
                uav: usize::from(args.uav),
                steps: args.steps,
                warmup: args.warmup,
            })?;
        }
    }
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Debug, Parser)]
    struct Cli {
        #[command(flatten)]
        bench: BenchArgs,
    }

    fn parse(args: &[&str]) -> Result<BenchArgs, String> {
        Cli::try_parse_from(std::iter::once("bench").chain(args.iter().copied()))
            .map(|cli| cli.bench)
            .map_err(|e| e.render().to_string())
    }

    #[test]
    fn budgets_are_one_comma_separated_flag() {
        assert_eq!(parse(&[]).unwrap().budgets, [2.0, 4.0]);
        assert_eq!(parse(&["--budgets", "1, 3.5"]).unwrap().budgets, [1.0, 3.5]);
        let e = parse(&["--budgets", "1,x"]).unwrap_err();
        assert!(e.contains("'x' for '--budgets"), "{e}");
        assert!(e.contains("'x' is not a budget"), "{e}");
        for bad in [
            &["--budgets", ""][..],
            &["--budgets", "1,,2"],
            &["--budgets", "1,"],
        ] {
            let e = parse(bad).unwrap_err();
            assert!(e.contains("'' is not a budget"), "{bad:?}: {e}");
        }
        let e = parse(&["--budgets", "1", "--budgets", "2"]).unwrap_err();
        assert!(e.contains("cannot be used multiple times"), "{e}");
        assert!(parse(&["--budgets=-1"]).is_err());
    }
}
