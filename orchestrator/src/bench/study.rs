//! The study through the processes against the same episodes in one
//! process: `orchestrator experiment` (the paper's five arms, as its
//! defaults run them) with `--jobs 1` and with its default jobs, and
//! `orchestrator simulate` of every arm's episodes, each a child process of
//! this binary timed by the wall clock from its start to its exit.

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use shared::ipc::os::{DyingWithParent, ShutdownSignal};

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
    let mut simulate = Duration::ZERO;
    for arm in &arms {
        log::info!("orchestrator bench: simulate {runs} episodes of {arm} in one process",);
        let mut cmd = Command::new(&exe);
        cmd.args(["simulate", "--policy"])
            .arg(arm.policy.to_string())
            .arg("--budget")
            .arg(arm.budget.to_string())
            .arg("--episodes")
            .arg(runs.to_string());
        simulate += timed(cmd, shutdown).with_context(|| format!("simulate of {arm}"))?;
    }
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
        let _ = shared::ipc::os::send_signal(self.0.id(), libc::SIGTERM);
        let until = Instant::now() + Duration::from_secs(10);
        while matches!(self.0.try_wait(), Ok(None)) && Instant::now() < until {
            std::thread::sleep(Duration::from_millis(10));
        }
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}
