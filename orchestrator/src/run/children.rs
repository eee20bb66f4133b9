//! The run's child processes: the robot and the scenario's UAVs, found next
//! to the orchestrator's own executable, started so that they die with it,
//! watched through their pidfds ([`DeathWatch`]), and at the end stopped and
//! reaped.

use ipc::os::DyingWithParent;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

use anyhow::{Context, bail};
use ipc::os::{DeathWatch, send_signal};
use ipc::wake::mode::WaitMode;
use shared::problem::Problem;
use shared::scenario::{Scenario, Uav};

use super::child_log::ChildLog;
use super::{Hooks, RunArgs};

/// The death-watch key of the robot (UAV keys are their ids).
pub(super) const ROBOT_KEY: u64 = u64::MAX;

/// The processes this orchestrator started.
pub(super) struct Children {
    procs: Vec<Child>,
    /// Where the children write, if not to the terminal.
    output: Option<ChildLog>,
    /// The robot process (its `Hello` must come from that process).
    robot_pid: Option<u32>,
}

impl Children {
    /// No children yet; they will write to `output` (or the terminal).
    pub(super) fn new(output: Option<ChildLog>) -> Children {
        Children {
            procs: Vec::new(),
            output,
            robot_pid: None,
        }
    }

    /// The robot process this orchestrator started, if it did.
    pub(super) fn robot_pid(&self) -> Option<u32> {
        self.robot_pid
    }

    /// Starts the robot, unless the run waits for one, and says what the run
    /// waits for; whether the scenario's UAVs are to be started
    /// ([`Children::start_uav`], one by one).
    pub(super) fn start(
        &mut self,
        args: &RunArgs,
        hooks: &Hooks,
        uavs: usize,
        deaths: &DeathWatch,
    ) -> anyhow::Result<bool> {
        if args.no_robot {
            log::info!(
                "orchestrator: waiting for a robot: start one with `robot --namespace {}`",
                args.namespace
            );
        } else {
            self.start_robot(args, hooks, deaths)?;
        }
        if args.no_uavs {
            let spec = &args.experiment.problem;
            match (&spec.pomdp, &spec.sources) {
                (Some(pomdp), Some(sources)) => log::info!(
                    "orchestrator: waiting for the model file's {uavs} declared source(s) to join: start them with `uav-swarm launch --namespace {} --pomdp {} --sources {}`",
                    args.namespace,
                    pomdp.display(),
                    sources.display()
                ),
                _ => log::info!(
                    "orchestrator: waiting for the scenario's {uavs} UAV(s) to join: start them with `uav-swarm launch --namespace {}`",
                    args.namespace
                ),
            }
            return Ok(false);
        }
        Ok(true)
    }

    /// Starts the process of the problem's UAV `k` (a scenario's UAV, or a
    /// model file's declared source) from the `uav-swarm` executable `uav`
    /// ([`uav_exe`]).
    pub(super) fn start_uav(
        &mut self,
        uav: &Path,
        args: &RunArgs,
        problem: &Problem,
        k: usize,
        deaths: &DeathWatch,
    ) -> anyhow::Result<()> {
        let (cmd, id) = match problem {
            Problem::Grid(grid) => {
                let scenario = grid.scenario();
                let spec = &scenario.uavs[k];
                let cmd = uav_command(uav, spec, scenario, &args.namespace, args.wait)?;
                (cmd, spec.id)
            }
            Problem::File(file) => {
                let spec = &file.sources().sources[k];
                let mut cmd = Command::new(uav);
                cmd.arg("--namespace")
                    .arg(&args.namespace)
                    .arg("--wait")
                    .arg(args.wait.to_string())
                    .args(args.experiment.problem.flags())
                    .arg("--source")
                    .arg(&spec.name);
                (cmd, spec.id)
            }
        };
        self.spawn(cmd, u64::from(id), deaths)?;
        Ok(())
    }

    fn start_robot(
        &mut self,
        args: &RunArgs,
        hooks: &Hooks,
        deaths: &DeathWatch,
    ) -> anyhow::Result<()> {
        let robot = exe("robot")?;
        let cmd = robot_command(&robot, args, hooks);
        let pid = self.spawn(cmd, ROBOT_KEY, deaths)?;
        self.robot_pid = Some(pid);
        if !hooks.quiet {
            log::info!("orchestrator: started the robot (pid {pid})");
        }
        Ok(())
    }

    fn spawn(&mut self, mut cmd: Command, key: u64, deaths: &DeathWatch) -> anyhow::Result<u32> {
        cmd.dying_with_parent().stdin(Stdio::null());
        if let Some(log) = &self.output {
            cmd.stdout(log.writer()?);
            cmd.stderr(log.writer()?);
        }
        let child = cmd.spawn().context("starting a child process")?;
        let pid = child.id();
        self.procs.push(child);
        deaths
            .watch(key, pid)
            .with_context(|| format!("watching child process {pid}"))?;
        Ok(pid)
    }

    /// Tells the robot to stop (SIGTERM): it may be blocked in a request.
    /// The UAVs are told through their inboxes ([`Wake::Shutdown`]): a
    /// signal too would race that wake-up and make some say a goodbye
    /// (counted as a leave) after the run is over; one that does not exit
    /// is killed by [`Children::reap`].
    ///
    /// [`Wake::Shutdown`]: ipc::Wake::Shutdown
    pub(super) fn terminate_robot(&self) {
        let Some(robot) = self.robot_pid else { return };
        if let Some(child) = self.procs.iter().find(|c| c.id() == robot) {
            let _ = send_signal(child.id(), libc::SIGTERM);
        }
    }

    /// Whether a child has not exited yet.
    pub(super) fn any_running(&mut self) -> bool {
        let mut running = false;
        for child in &mut self.procs {
            running |= matches!(child.try_wait(), Ok(None));
        }
        running
    }

    /// Kills the children still running and reaps every child.
    /// How the robot this orchestrator started exited, once it has (`None`:
    /// not started here, or still running).
    pub(super) fn robot_exit(&mut self) -> Option<std::process::ExitStatus> {
        let pid = self.robot_pid?;
        let child = self.procs.iter_mut().find(|c| c.id() == pid)?;
        child.try_wait().ok().flatten()
    }

    /// Once every child is reaped: ends the copy into the log file, and
    /// says why the file could not be written, if it could not.
    pub(super) fn close_log(&mut self) -> Option<String> {
        self.output.as_mut().and_then(ChildLog::close)
    }

    pub(super) fn reap(&mut self) {
        for child in &mut self.procs {
            if matches!(child.try_wait(), Ok(None)) {
                log::warn!(
                    "orchestrator: process {} did not exit; killing it",
                    child.id()
                );
                let _ = child.kill();
            }
            let _ = child.wait();
        }
    }
}

/// The path of the binary `name` next to this executable.
/// The `uav-swarm` executable next to this one.
pub(super) fn uav_exe() -> anyhow::Result<PathBuf> {
    exe("uav-swarm")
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

/// The robot's command line for this run.
fn robot_command(robot: &Path, args: &RunArgs, hooks: &Hooks) -> Command {
    let mut cmd = Command::new(robot);
    cmd.arg("--namespace")
        .arg(&args.namespace)
        .arg("--policy")
        .arg(args.experiment.policy.to_string());
    cmd.args(args.experiment.problem.flags());
    if let Some(path) = &args.policy_file {
        cmd.arg("--policy-file").arg(path);
    }
    if hooks.audit_optimal {
        cmd.arg("--audit-optimal");
    }
    cmd.arg("--wait").arg(args.wait.to_string());
    if let Some(path) = &args.robot_phase_times {
        cmd.arg("--phase-times").arg(path);
    }
    cmd
}

/// The command line of the scenario's UAV `spec`: the run's flags, then
/// the UAV's own ([`Uav::command_line`]).
fn uav_command(
    uav: &Path,
    spec: &Uav,
    scenario: &Scenario,
    namespace: &str,
    wait: WaitMode,
) -> anyhow::Result<Command> {
    let mut cmd = Command::new(uav);
    cmd.arg("--namespace")
        .arg(namespace)
        .arg("--wait")
        .arg(wait.to_string())
        .args(spec.command_line(scenario)?);
    Ok(cmd)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args_of(cmd: &Command) -> Vec<String> {
        cmd.get_args()
            .map(|a| a.to_string_lossy().into_owned())
            .collect()
    }

    #[test]
    fn a_uav_is_started_with_the_runs_flags_then_its_own() {
        let scenario = Scenario::paper();
        let spec = &scenario.uavs[0];
        let cmd = uav_command(
            Path::new("uav-swarm"),
            spec,
            &scenario,
            "ns",
            WaitMode::Blocking,
        )
        .expect("a command");
        let mut expected = vec![
            "--namespace".to_owned(),
            "ns".to_owned(),
            "--wait".to_owned(),
            WaitMode::Blocking.to_string(),
        ];
        expected.extend(spec.command_line(&scenario).expect("its ring"));
        assert_eq!(args_of(&cmd), expected);
    }

    #[test]
    fn an_unknown_ring_is_an_error_naming_the_uav() {
        let mut scenario = Scenario::paper();
        let spec = scenario.uavs[0].clone();
        scenario.rings.clear();
        let err = uav_command(
            Path::new("uav-swarm"),
            &spec,
            &scenario,
            "ns",
            WaitMode::Blocking,
        )
        .expect_err("an unknown ring");
        assert!(
            err.to_string().starts_with(&format!("UAV {}: ", spec.id)),
            "{err}"
        );
    }

    #[test]
    fn the_robot_is_started_with_the_runs_flags() {
        let args = RunArgs {
            policy_file: Some("p.bin".into()),
            ..RunArgs::default()
        };
        let hooks = Hooks {
            audit_optimal: true,
            ..Hooks::default()
        };
        let cmd = robot_command(Path::new("robot"), &args, &hooks);
        assert_eq!(
            args_of(&cmd),
            [
                "--namespace",
                &args.namespace,
                "--policy",
                &args.experiment.policy.to_string(),
                "--policy-file",
                "p.bin",
                "--audit-optimal",
                "--wait",
                &args.wait.to_string(),
            ]
        );
    }
}
