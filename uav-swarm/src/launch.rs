//! `uav-swarm launch`: one `uav-swarm` process per UAV of a scenario, each
//! with its patrol, cost and sensor spelled out on its command line. The
//! launcher waits for them, without polling, and on Ctrl-C stops them.

use std::io::Write;

use std::path::Path;
use std::process::{Child, Command, ExitCode, ExitStatus};
use std::time::{Duration, Instant};

use anyhow::Context;
use cmdline::exit;
use ipc::os::{DeathWatch, DyingWithParent, ShutdownSignal, send_signal};
use ipc::{self, Namespace};
use shared::problem::ProblemSpec;
use shared::scenario::{Patrol, Scenario, Uav};

use crate::cli::LaunchArgs;

/// How long stopped UAVs have to leave before they are killed.
const STOP_GRACE: Duration = Duration::from_secs(2);

/// Prints one line to stdout, in one write (the UAVs share the terminal); a
/// closed stdout is not the UAVs' problem.
fn say(message: std::fmt::Arguments<'_>) {
    let line = format!("uav-swarm launch: {message}\n");
    let mut out = std::io::stdout().lock();
    let _ = out.write_all(line.as_bytes()).and_then(|()| out.flush());
}

/// A UAV to start: its id, a description and its command line.
struct Spec {
    id: u32,
    describe: String,
    args: Vec<std::ffi::OsString>,
}

fn spec(
    namespace: &Namespace,
    scenario: &Scenario,
    uav: &Uav,
    wait: ipc::wake::mode::WaitMode,
) -> anyhow::Result<Spec> {
    let mut args = vec![
        "--namespace".to_string(),
        namespace.to_string(),
        "--wait".to_string(),
        wait.to_string(),
    ];
    args.extend(uav.command_line(scenario)?);
    let args = args.into_iter().map(Into::into).collect();
    let describe = match &uav.patrol {
        Patrol::Ring { ring, phase } => format!("ring {ring:?} phase {phase}"),
        Patrol::Fixed { cell } => format!("fixed over cell {cell}"),
    };
    Ok(Spec {
        id: uav.id,
        describe: format!("{describe}, cost {}", uav.cost),
        args,
    })
}

/// A started UAV process.
struct Running {
    id: u32,
    child: Child,
    /// Set once reaped.
    status: Option<ExitStatus>,
}

impl Running {
    fn pid(&self) -> u32 {
        self.child.id()
    }
}

/// The started UAVs; index `k` is the [`DeathWatch`] key.
struct Swarm {
    children: Vec<Running>,
    deaths: DeathWatch,
}

impl Swarm {
    fn alive(&self) -> usize {
        self.children.iter().filter(|c| c.status.is_none()).count()
    }

    /// Reaps every child whose pidfd says it has exited.
    fn reap_exited(&mut self) -> anyhow::Result<()> {
        for key in self.deaths.exited() {
            self.deaths.forget(key);
            let Some(running) = usize::try_from(key)
                .ok()
                .and_then(|k| self.children.get_mut(k))
            else {
                continue;
            };
            let status = running
                .child
                .wait()
                .with_context(|| format!("reaping UAV {} (pid {})", running.id, running.pid()))?;
            say(format_args!(
                "UAV {} (pid {}) exited: {status}",
                running.id,
                running.pid()
            ));
            running.status = Some(status);
        }
        Ok(())
    }

    /// Sends `signal` to every child not yet reaped, by its own pid.
    fn signal_alive(&self, signal: i32) {
        for running in self.children.iter().filter(|c| c.status.is_none()) {
            // The child may have exited since (not yet reaped): harmless.
            let _ = send_signal(running.pid(), signal);
        }
    }

    /// SIGKILLs and reaps every child not yet reaped.
    fn kill_and_reap(&mut self) -> anyhow::Result<()> {
        self.signal_alive(libc::SIGKILL);
        for (k, running) in self.children.iter_mut().enumerate() {
            if running.status.is_some() {
                continue;
            }
            self.deaths.forget(k as u64);
            let status = running
                .child
                .wait()
                .with_context(|| format!("reaping UAV {} (pid {})", running.id, running.pid()))?;
            say(format_args!(
                "UAV {} (pid {}) killed: {status}",
                running.id,
                running.pid()
            ));
            running.status = Some(status);
        }
        Ok(())
    }

    /// Every UAV exited with 0, or with 130 (interrupted) when the launcher
    /// itself was interrupted and stopped them.
    fn all_succeeded(&self, interrupted: bool) -> bool {
        let fine = |code: Option<i32>| {
            code == Some(i32::from(exit::SUCCESS))
                || (interrupted && code == Some(i32::from(exit::INTERRUPTED)))
        };
        self.children
            .iter()
            .all(|c| c.status.is_some_and(|s| fine(s.code())))
    }
}

/// One UAV per declared source of a model file's sources file.
fn declared_specs(
    args: &LaunchArgs,
    pomdp: &std::path::Path,
    sources: &std::path::Path,
) -> anyhow::Result<Vec<Spec>> {
    let task = shared::task::FileTask::load(pomdp, sources)?;
    Ok(task
        .sources()
        .sources
        .iter()
        .map(|s| Spec {
            id: s.id,
            describe: format!("declared source {:?}, cost {}", s.name, s.cost),
            args: vec![
                "--namespace".into(),
                args.namespace.to_string().into(),
                "--wait".into(),
                args.wait.to_string().into(),
                "--pomdp".into(),
                pomdp.as_os_str().to_owned(),
                "--sources".into(),
                sources.as_os_str().to_owned(),
                "--source".into(),
                s.name.clone().into(),
            ],
        })
        .collect())
}

/// Runs the launcher. Exit code 0 if every UAV exited with 0, 130 after
/// Ctrl-C if every UAV then stopped cleanly, 1 if any failed or had to be
/// killed, 2 on the launcher's own errors (see [`cmdline::exit`]).
pub fn run(args: &LaunchArgs) -> anyhow::Result<ExitCode> {
    let specs = match args.problem.spec()? {
        ProblemSpec::File { pomdp, sources } => declared_specs(args, &pomdp, &sources)?,
        grid => {
            let scenario = match grid {
                ProblemSpec::Scenario(path) => Scenario::load_named(&path)?,
                _ => Scenario::paper(),
            };
            scenario
                .uavs
                .iter()
                .map(|uav| spec(&args.namespace, &scenario, uav, args.wait))
                .collect::<anyhow::Result<Vec<Spec>>>()?
        }
    };
    if specs.is_empty() {
        say(format_args!("the scenario has no UAVs; nothing to start"));
        return Ok(ExitCode::SUCCESS);
    }
    // Without a run, every UAV would fail alike: said once, as bad input.
    if !crate::uav::run_exists(&args.namespace)? {
        return Err(crate::uav::no_orchestrator(&args.namespace));
    }
    let shutdown = ShutdownSignal::install().context("installing the Ctrl-C handler")?;
    let exe = std::env::current_exe().context("finding the uav-swarm executable")?;
    let mut swarm = Swarm {
        children: Vec::with_capacity(specs.len()),
        deaths: DeathWatch::new().context("creating the death watch")?,
    };
    let waitset = ipc::waitset()?;
    if let Err(err) = spawn_all(&mut swarm, &specs, &exe, &shutdown) {
        stop(&mut swarm, &waitset)?;
        return Err(err);
    }
    let mut interrupted = false;
    loop {
        swarm.reap_exited()?;
        if swarm.alive() == 0 {
            break;
        }
        if shutdown.requested() {
            interrupted = true;
            stop(&mut swarm, &waitset)?;
            break;
        }
        wait_for_children(&waitset, &swarm.deaths, Some(&shutdown), None)?;
    }
    Ok(ExitCode::from(match swarm.all_succeeded(interrupted) {
        false => exit::FAILED,
        true if interrupted => exit::INTERRUPTED,
        true => exit::SUCCESS,
    }))
}

/// Starts one process per spec (until Ctrl-C), each watched by the swarm's
/// [`DeathWatch`] before anything else can happen to it.
fn spawn_all(
    swarm: &mut Swarm,
    specs: &[Spec],
    exe: &Path,
    shutdown: &ShutdownSignal,
) -> anyhow::Result<()> {
    // Spawned from the main thread, which lives as long as the process: the
    // children's death signal fires when the spawning thread ends.
    for spec in specs {
        if shutdown.requested() {
            break;
        }
        let child = Command::new(exe)
            .args(&spec.args)
            .dying_with_parent()
            .spawn()
            .with_context(|| format!("starting UAV {} ({})", spec.id, exe.display()))?;
        let pid = child.id();
        let key = swarm.children.len() as u64;
        swarm.children.push(Running {
            id: spec.id,
            child,
            status: None,
        });
        // An exited but unreaped child is still a valid pidfd target.
        swarm
            .deaths
            .watch(key, pid)
            .with_context(|| format!("watching UAV {} (pid {pid})", spec.id))?;
        say(format_args!(
            "started UAV {} (pid {pid}): {}",
            spec.id, spec.describe
        ));
    }
    Ok(())
}

/// Blocks until a child exits, Ctrl-C arrives (if `shutdown` is given) or
/// `timeout` passes. The attachments live only for this wait, because
/// [`DeathWatch::watch`] and [`DeathWatch::forget`] need it unborrowed (and
/// the shutdown eventfd stays readable once set, so a stopping launcher
/// leaves it out).
fn wait_for_children(
    waitset: &ipc::RunWaitSet,
    deaths: &DeathWatch,
    shutdown: Option<&ShutdownSignal>,
    timeout: Option<Duration>,
) -> anyhow::Result<()> {
    let _death_guard = waitset
        .attach_notification(deaths.attachment())
        .map_err(|e| ipc::IpcError::from_iox("attaching the death watch", e))?;
    let stop_guard = match shutdown {
        Some(s) => Some(
            waitset
                .attach_notification(s.attachment())
                .map_err(|e| ipc::IpcError::from_iox("attaching the shutdown signal", e))?,
        ),
        None => None,
    };
    let mut stop = false;
    // Deaths are read from the pidfds afterwards, not from the callback.
    ipc::wake::inbox::wait_bounded(waitset, timeout, |id| {
        if stop_guard.as_ref().is_some_and(|g| id.has_event_from(g)) {
            stop = true;
        }
    })?;
    if let (true, Some(s)) = (stop, shutdown) {
        s.request();
    }
    Ok(())
}

/// SIGTERMs every live child, gives them [`STOP_GRACE`] to leave, then
/// SIGKILLs the rest; all are reaped.
fn stop(swarm: &mut Swarm, waitset: &ipc::RunWaitSet) -> anyhow::Result<()> {
    let alive = swarm.alive();
    if alive == 0 {
        return Ok(());
    }
    say(format_args!("stopping {alive} UAVs"));
    swarm.signal_alive(libc::SIGTERM);
    let deadline = Instant::now() + STOP_GRACE;
    loop {
        swarm.reap_exited()?;
        if swarm.alive() == 0 {
            return Ok(());
        }
        let now = Instant::now();
        if now >= deadline {
            return swarm.kill_and_reap();
        }
        wait_for_children(waitset, &swarm.deaths, None, Some(deadline - now))?;
    }
}
