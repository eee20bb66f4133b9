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

/// The places of the bench these runs need.
pub(super) struct Bench<'a, F: Fn(&str, &str, PathBuf) -> steps::RunSpec> {
    /// A run of the scenario file (its name, namespace suffix, file).
    pub(super) spec: F,
    pub(super) tested: WakePath,
    pub(super) scratch: &'a Scratch,
    pub(super) run_cpu: Option<usize>,
    pub(super) shutdown: &'a ShutdownSignal,
}

/// The remote rows (the paper's first [`REMOTE_UAVS`] UAVs local, then
/// remote: a gateway and `uav-swarm --connect` processes on loopback TCP)
/// and the language rows (the same UAVs as Rust children on the run's path,
/// as Rust UAVs on iceoryx2's standard event, `--standard-inbox`, and as
/// Python UAVs, python/ over iceoryx2's Python bindings); each set skipped,
/// with a note, when its UAVs are not there.
pub(super) fn measure<F: Fn(&str, &str, PathBuf) -> steps::RunSpec>(
    bench: &Bench<'_, F>,
    python: Option<&Path>,
    found: &mut Findings,
) -> anyhow::Result<()> {
    match steps::remote_uavs_missing()? {
        Some(why) => skip(found, why),
        None => {
            let arms = vec![
                ("local", steps::UavStart::Orchestrator),
                ("remote", steps::UavStart::Remote),
            ];
            let stats = measure_arms(bench, "r", arms)?;
            findings::remote_rows(&stats[0].1, &stats[1].1, REMOTE_UAVS, found);
        }
    }
    match python_uav(python)? {
        Err(why) => skip(found, why),
        Ok(python) => {
            let arms = vec![
                ("rust", steps::UavStart::Orchestrator),
                ("rust-standard", steps::UavStart::StandardInbox),
                ("python", steps::UavStart::Python(python)),
            ];
            let stats = measure_arms(bench, "l", arms)?;
            findings::language_rows(&stats, REMOTE_UAVS, found);
        }
    }
    Ok(())
}

/// Rows not measured: why, in the log and the bench's notes.
fn skip(found: &mut Findings, why: String) {
    log::warn!("orchestrator bench: {why}");
    found.notes.push(why);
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

/// The paper's step with its first [`REMOTE_UAVS`] UAVs started as each of
/// `arms` says, one run after the other (namespaces `<prefix>0`, ...): each
/// arm's name and statistics.
fn measure_arms<F: Fn(&str, &str, PathBuf) -> steps::RunSpec>(
    bench: &Bench<'_, F>,
    prefix: &str,
    arms: Vec<(&'static str, steps::UavStart)>,
) -> anyhow::Result<Vec<(&'static str, StepStats)>> {
    let Bench {
        spec,
        tested,
        scratch,
        run_cpu,
        shutdown,
    } = bench;
    let file = scratch.0.join(format!("first-{REMOTE_UAVS}-uavs.toml"));
    let mut scenario = shared::scenario::Scenario::paper();
    scenario.uavs.truncate(REMOTE_UAVS);
    std::fs::write(&file, scenario.to_toml())
        .with_context(|| format!("writing {}", file.display()))?;
    let mut stats = Vec::new();
    for (i, (side, start)) in arms.into_iter().enumerate() {
        if shutdown.requested() {
            bail!("interrupted");
        }
        log::info!(
            "orchestrator bench: the paper's step with {REMOTE_UAVS} {side} UAVs ({tested})"
        );
        let mut run = spec(
            &format!("uavs-{side}"),
            &format!("{prefix}{i}"),
            file.clone(),
        );
        run.extra_uav = false;
        run.uavs = start;
        let result = {
            let _pinned = PinGuard::pin(*run_cpu)?;
            steps::measure_run(&run, shutdown)
                .with_context(|| format!("the run with {REMOTE_UAVS} {side} UAVs"))?
        };
        stats.push((side, StepStats::of(&result.phases)?));
    }
    Ok(stats)
}
