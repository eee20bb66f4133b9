//! The study through the processes against the same episodes in one
//! process: `orchestrator experiment` (the paper's five arms, as its
//! defaults run them) with `--jobs 1` and with its default jobs, and
//! `orchestrator simulate` of every arm's episodes, each a child process of
//! this binary timed by the wall clock from its start to its exit.

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use ipc::os::{DyingWithParent, ShutdownSignal};

use crate::experiment::arms::{Arm, PAPER_ARMS};

/// The paper's per-step budget: the budget of the arms that do not fix
/// their own (`none`, `random-K`), as `orchestrator experiment` runs them.
const PAPER_BUDGET: f64 = 2.0;

/// How long one timed command may take.
const LIMIT: Duration = Duration::from_secs(3600);

/// The study's wall times.
pub struct StudyTimes {
    /// Arms (the paper's).
    pub arms: usize,
    /// Runs per arm.
    pub runs: u64,
    /// `orchestrator simulate` of every arm, one after the other.
    pub simulate: Duration,
    /// `orchestrator experiment`, by `--jobs`.
    pub experiment: Vec<(usize, Duration)>,
}

/// Times the study of `runs` runs per arm with each of `jobs`, and the
/// same episodes in one process; output goes to folders under `scratch`,
/// the runs' namespaces are `PREFIX-JOBS-...`.
pub fn measure(
    scratch: &Path,
    prefix: &str,
    runs: u64,
    jobs: &[usize],
    shutdown: &ShutdownSignal,
) -> anyhow::Result<StudyTimes> {
    let exe = std::env::current_exe().context("locating the orchestrator executable")?;
    let arms = Arm::parse_list(PAPER_ARMS, PAPER_BUDGET).map_err(anyhow::Error::msg)?;
    let simulate = simulate_arms(&exe, &arms, runs, shutdown)?.wall;
    let mut experiment = Vec::new();
    for &j in jobs {
        log::info!(
            "orchestrator bench: experiment, {} arms x {runs} runs through the processes, --jobs {j}",
            arms.len()
        );
        let mut cmd = Command::new(&exe);
        cmd.args(["experiment", "--quiet", "--runs"])
            .arg(runs.to_string())
            .arg("--jobs")
            .arg(j.to_string())
            .arg("--namespace")
            .arg(format!("{prefix}-{j}"))
            .arg("--out")
            .arg(scratch.join(format!("study-jobs-{j}")));
        let took = timed(cmd, shutdown).with_context(|| format!("experiment --jobs {j}"))?;
        experiment.push((j, took));
    }
    Ok(StudyTimes {
        arms: arms.len(),
        runs,
        simulate,
        experiment,
    })
}

/// What one timed command cost: wall time, and the CPU time (user + sys)
/// of it and every process under it that was waited for.
#[derive(Clone, Copy, Debug, Default)]
pub struct Cost {
    pub wall: Duration,
    pub cpu: Duration,
}

impl std::ops::AddAssign for Cost {
    fn add_assign(&mut self, other: Cost) {
        self.wall += other.wall;
        self.cpu += other.cpu;
    }
}

/// The batch sweep: the study's episode-steps through the processes at
/// each `--batch`, and in one process.
pub struct BatchSweep {
    /// Episode-steps of the study (the same at every K: the results are).
    pub steps: u64,
    /// `orchestrator simulate` of every arm.
    pub simulate: Cost,
    /// `orchestrator experiment --jobs 1 --batch K`, by K.
    pub by_batch: Vec<(usize, Cost)>,
}

/// The arms of the sweep: greedy and random at the paper's budget (the
/// robot's selection is the same work in both processes' counts).
const SWEEP_ARMS: &str = "none,random-2,greedy-2";

/// Times the study of `runs` runs per arm ([`SWEEP_ARMS`], no audit, no
/// figures, one job) at each of `batches`, and the same episodes in one
/// process; the steps are counted from the first study's runs.csv.
pub fn sweep_batches(
    scratch: &Path,
    prefix: &str,
    runs: u64,
    batches: &[usize],
    shutdown: &ShutdownSignal,
) -> anyhow::Result<BatchSweep> {
    let exe = std::env::current_exe().context("locating the orchestrator executable")?;
    let arms = Arm::parse_list(SWEEP_ARMS, PAPER_BUDGET).map_err(anyhow::Error::msg)?;
    let simulate = simulate_arms(&exe, &arms, runs, shutdown)?;
    let mut by_batch = Vec::new();
    let mut steps = 0;
    for &k in batches {
        log::info!(
            "orchestrator bench: experiment, {} arms x {runs} runs through the processes, --jobs 1 --batch {k}",
            arms.len()
        );
        let out = scratch.join(format!("study-batch-{k}"));
        let mut cmd = Command::new(&exe);
        cmd.args([
            "experiment",
            "--quiet",
            "--no-audit",
            "--no-figures",
            "--jobs",
            "1",
        ])
        .args(["--arms", SWEEP_ARMS, "--runs"])
        .arg(runs.to_string())
        .arg("--batch")
        .arg(k.to_string())
        .arg("--namespace")
        .arg(format!("{prefix}-{k}"))
        .arg("--out")
        .arg(&out);
        let cost = costed(cmd, shutdown).with_context(|| format!("experiment --batch {k}"))?;
        if steps == 0 {
            steps = study_steps(&out.join("runs.csv"))?;
        }
        by_batch.push((k, cost));
    }
    Ok(BatchSweep {
        steps,
        simulate,
        by_batch,
    })
}

/// `orchestrator simulate` of `runs` episodes of each of `arms`, one after
/// the other: what they cost together.
fn simulate_arms(
    exe: &Path,
    arms: &[Arm],
    runs: u64,
    shutdown: &ShutdownSignal,
) -> anyhow::Result<Cost> {
    let mut total = Cost::default();
    for arm in arms {
        log::info!("orchestrator bench: simulate {runs} episodes of {arm} in one process");
        let mut cmd = Command::new(exe);
        cmd.args(["simulate", "--policy"])
            .arg(arm.policy.to_string())
            .arg("--budget")
            .arg(arm.budget.to_string())
            .arg("--episodes")
            .arg(runs.to_string());
        total += costed(cmd, shutdown).with_context(|| format!("simulate of {arm}"))?;
    }
    Ok(total)
}

/// The episode-steps of a study: the sum of runs.csv's `steps` column.
fn study_steps(path: &Path) -> anyhow::Result<u64> {
    let text = match shared::limits::read_text_capped(path, 1 << 30) {
        Ok(text) => text,
        Err(shared::limits::CappedRead::Io(e)) => bail!("reading {}: {e}", path.display()),
        Err(shared::limits::CappedRead::TooLarge(n)) => {
            bail!(
                "{} holds {n} bytes, more than a study's runs.csv",
                path.display()
            )
        }
    };
    let mut lines = text.lines();
    let header = lines.next().unwrap_or_default();
    let Some(col) = header.split(',').position(|h| h == "steps") else {
        bail!("{} has no steps column", path.display());
    };
    let mut steps = 0u64;
    for line in lines {
        // The arm's label is quoted only if it holds a comma; the paper's
        // labels hold none.
        let field = line.split(',').nth(col).unwrap_or_default();
        steps += field
            .parse::<u64>()
            .with_context(|| format!("{}: steps {field:?}", path.display()))?;
    }
    Ok(steps)
}

/// [`timed`], with the CPU time of the command and its waited-for
/// descendants (the change of this process's `RUSAGE_CHILDREN`).
fn costed(cmd: Command, shutdown: &ShutdownSignal) -> anyhow::Result<Cost> {
    let before = children_cpu();
    let wall = timed(cmd, shutdown)?;
    Ok(Cost {
        wall,
        cpu: children_cpu().saturating_sub(before),
    })
}

/// User + system time of this process's waited-for descendants so far.
fn children_cpu() -> Duration {
    // SAFETY: getrusage writes the struct it is given; zeroed is a valid
    // initial value.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: a valid pointer to a rusage struct.
    if unsafe { libc::getrusage(libc::RUSAGE_CHILDREN, &mut usage) } != 0 {
        return Duration::ZERO;
    }
    let tv = |t: libc::timeval| {
        Duration::from_secs(t.tv_sec.max(0) as u64) + Duration::from_micros(t.tv_usec.max(0) as u64)
    };
    tv(usage.ru_utime) + tv(usage.ru_stime)
}

/// Runs `cmd` to its end (stdout discarded, stderr kept for an error) and
/// returns its wall time; on Ctrl-C or after [`LIMIT`] it is told to stop
/// (SIGTERM: an experiment then stops its runs), then killed.
fn timed(mut cmd: Command, shutdown: &ShutdownSignal) -> anyhow::Result<Duration> {
    cmd.dying_with_parent()
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    let started = Instant::now();
    let mut child = Stopping(cmd.spawn().context("starting a benchmark process")?);
    let stderr = child.0.stderr.take();
    let errors = std::thread::spawn(move || {
        let mut text = String::new();
        if let Some(mut stderr) = stderr {
            let _ = std::io::Read::read_to_string(&mut stderr, &mut text);
        }
        text
    });
    loop {
        if let Some(status) = child
            .0
            .try_wait()
            .context("waiting for a benchmark process")?
        {
            let took = started.elapsed();
            let text = errors.join().unwrap_or_default();
            if !status.success() {
                bail!("it failed ({status}): {}", text.trim());
            }
            return Ok(took);
        }
        if shutdown.requested() {
            bail!("interrupted");
        }
        if started.elapsed() > LIMIT {
            bail!("it took longer than {} s", LIMIT.as_secs());
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// A child asked to stop (SIGTERM, then SIGKILL after a grace period) and
/// reaped on drop if it is still running.
struct Stopping(Child);

impl Drop for Stopping {
    fn drop(&mut self) {
        if !matches!(self.0.try_wait(), Ok(None)) {
            return;
        }
        let _ = ipc::os::send_signal(self.0.id(), libc::SIGTERM);
        let until = Instant::now() + Duration::from_secs(10);
        while matches!(self.0.try_wait(), Ok(None)) && Instant::now() < until {
            std::thread::sleep(Duration::from_millis(10));
        }
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}
