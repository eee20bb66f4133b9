//! The step with its UAVs of other kinds than the orchestrator's own
//! children, each against the same UAVs as children, back to back: remote
//! UAVs (a gateway and `uav-swarm --connect` on loopback TCP), and UAVs of
//! iceoryx2's standard event, in Rust (`uav-swarm --standard-inbox`) and in
//! Python (python/, iceoryx2's Python bindings).

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use ipc::WakePath;
use ipc::os::ShutdownSignal;

use super::Scratch;
use super::findings::{self, Findings};
use super::placement::PinGuard;
use super::steps::{self, StepStats};

/// The UAVs of the remote rows: the paper's first two, so that greedy-2
/// asks both at (almost) every step.
const REMOTE_UAVS: usize = 2;

/// The same step with the paper's first [`REMOTE_UAVS`] UAVs local, then
/// remote (a gateway and `uav-swarm --connect` processes on loopback TCP),
/// back to back: the remote rows.
pub(super) fn remote_pair(
    spec: impl Fn(&str, &str, PathBuf) -> steps::RunSpec,
    tested: WakePath,
    scratch: &Scratch,
    run_cpu: Option<usize>,
    shutdown: &ShutdownSignal,
    found: &mut Findings,
) -> anyhow::Result<()> {
    if let Some(why) = steps::remote_uavs_missing()? {
        log::warn!("orchestrator bench: {why}");
        found.notes.push(why);
        return Ok(());
    }
    let file = scratch.0.join("remote-pair.toml");
    let mut scenario = shared::scenario::Scenario::paper();
    scenario.uavs.truncate(REMOTE_UAVS);
    std::fs::write(&file, scenario.to_toml())
        .with_context(|| format!("writing {}", file.display()))?;
    let mut stats = Vec::new();
    for (i, remote) in [false, true].into_iter().enumerate() {
        if shutdown.requested() {
            bail!("interrupted");
        }
        let side = if remote { "remote" } else { "local" };
        log::info!(
            "orchestrator bench: the paper's step with {REMOTE_UAVS} {side} UAVs ({tested})"
        );
        let mut run = spec(&format!("uavs-{side}"), &format!("r{i}"), file.clone());
        run.extra_uav = false;
        if remote {
            run.uavs = steps::UavStart::Remote;
        }
        let result = {
            let _pinned = PinGuard::pin(run_cpu)?;
            steps::measure_run(&run, shutdown)
                .with_context(|| format!("the run with {REMOTE_UAVS} {side} UAVs"))?
        };
        stats.push(StepStats::of(&result.phases)?);
    }
    findings::remote_rows(&stats[0], &stats[1], REMOTE_UAVS, found);
    Ok(())
}

/// The Python of `--python`, or the one of the tests' virtual environment
/// beside the build (`target/py-venv`, made by `.ci/run` and the tests), if
/// it has the Python UAV; else why there is none (said instead of the
/// Python rows).
fn python_uav(given: Option<&Path>) -> anyhow::Result<Result<PathBuf, String>> {
    let python = match given {
        Some(p) => p.to_path_buf(),
        None => {
            let exe = std::env::current_exe().context("locating the orchestrator binary")?;
            let found = exe
                .parent()
                .and_then(Path::parent)
                .map(|target| target.join("py-venv/bin/python"));
            match found {
                Some(p) if p.is_file() => p,
                _ => {
                    return Ok(Err(
                        "Python UAV rows not measured: give --python PYTHON, a Python with the package python/ installed (`pip install ./python`)".to_string(),
                    ));
                }
            }
        }
    };
    let has = std::process::Command::new(&python)
        .args(["-c", "import ap_uav"])
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .status();
    Ok(match has {
        Ok(status) if status.success() => Ok(python),
        _ => Err(format!(
            "Python UAV rows not measured: {} cannot import ap_uav (`{} -m pip install ./python`)",
            python.display(),
            python.display()
        )),
    })
}

/// The same step with the paper's first [`REMOTE_UAVS`] UAVs as Rust UAVs
/// on the run's path, as Rust UAVs on iceoryx2's standard event
/// (`--standard-inbox`), and as Python UAVs (python/, iceoryx2's Python
/// bindings), back to back: the language rows.
pub(super) fn language_trio(
    spec: impl Fn(&str, &str, PathBuf) -> steps::RunSpec,
    python: Option<&Path>,
    tested: WakePath,
    scratch: &Scratch,
    run_cpu: Option<usize>,
    shutdown: &ShutdownSignal,
    found: &mut Findings,
) -> anyhow::Result<()> {
    let python = match python_uav(python)? {
        Ok(p) => p,
        Err(why) => {
            log::warn!("orchestrator bench: {why}");
            found.notes.push(why);
            return Ok(());
        }
    };
    let file = scratch.0.join("language-trio.toml");
    let mut scenario = shared::scenario::Scenario::paper();
    scenario.uavs.truncate(REMOTE_UAVS);
    std::fs::write(&file, scenario.to_toml())
        .with_context(|| format!("writing {}", file.display()))?;
    let arms = [
        ("rust", steps::UavStart::Orchestrator),
        ("rust-standard", steps::UavStart::StandardInbox),
        ("python", steps::UavStart::Python(python)),
    ];
    let mut stats = Vec::new();
    for (i, (side, start)) in arms.into_iter().enumerate() {
        if shutdown.requested() {
            bail!("interrupted");
        }
        log::info!(
            "orchestrator bench: the paper's step with {REMOTE_UAVS} {side} UAVs ({tested})"
        );
        let mut run = spec(&format!("uavs-{side}"), &format!("l{i}"), file.clone());
        run.extra_uav = false;
        run.uavs = start;
        let result = {
            let _pinned = PinGuard::pin(run_cpu)?;
            steps::measure_run(&run, shutdown)
                .with_context(|| format!("the run with {REMOTE_UAVS} {side} UAVs"))?
        };
        stats.push((side, StepStats::of(&result.phases)?));
    }
    findings::language_rows(&stats, REMOTE_UAVS, found);
    Ok(())
}
