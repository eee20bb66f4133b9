//! The UAVs of a soaked run, as the soak sees and hits them: the run's own
//! (its children, found in `/proc`) and the soak's (its children). A fired
//! [`Action`] is resolved here among the UAVs alive at that moment, in id
//! order; every signal goes to one process by its own pid, checked against
//! its start time.

use ipc::os::DyingWithParent;
use std::collections::{BTreeMap, BTreeSet};
use std::fs::File;
use std::path::PathBuf;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use anyhow::Context;
use shared::scenario::{Patrol, Scenario, UavSensor};

use super::procs::{self, ProcId};
use super::report::Chaos;
use super::schedule::Action;

/// How to start a UAV.
#[derive(Clone, Debug)]
struct UavSpec {
    cost: f64,
    patrol: Patrol,
    sensor: UavSensor,
}

/// A UAV process alive in the run.
struct Uav {
    proc: ProcId,
    /// Started by the soak (else by the run).
    child: Option<Child>,
    stopped: bool,
}

/// The swarm.
pub struct Swarm {
    uav_exe: PathBuf,
    namespace: String,
    log: File,
    started: Instant,
    max_extra: usize,
    extra_cost: f64,
    extra_sensor: UavSensor,
    specs: BTreeMap<u32, UavSpec>,
    scenario_ids: BTreeSet<u32>,
    rings: Vec<(String, usize)>,
    live: BTreeMap<u32, Uav>,
    /// The run's children already looked at (never adopted again).
    seen_run_children: BTreeSet<u32>,
    killed: BTreeSet<u32>,
    next_extra: u32,
    /// SIGCONTs due: when, which id, which process.
    continues: Vec<(Instant, u32, ProcId)>,
    robot: Option<ProcId>,
    /// What the soak did.
    pub chaos: Chaos,
}

impl Swarm {
    /// The swarm of `scenario` in run `namespace`; extra UAVs get ids from
    /// 100 (or past the scenario's) up, at most `max_extra` alive at once,
    /// each at `extra_cost` a reading. `log` receives a line per action
    /// and the stderr of the soak's UAVs.
    pub fn new(
        uav_exe: PathBuf,
        namespace: &str,
        scenario: &Scenario,
        (max_extra, extra_cost): (u32, f64),
        log: File,
        started: Instant,
    ) -> Swarm {
        let specs: BTreeMap<u32, UavSpec> = scenario
            .uavs
            .iter()
            .map(|uav| {
                let spec = UavSpec {
                    cost: uav.cost,
                    patrol: uav.patrol.clone(),
                    sensor: uav.sensor(scenario).clone(),
                };
                (uav.id, spec)
            })
            .collect();
        let scenario_ids: BTreeSet<u32> = specs.keys().copied().collect();
        let next_extra = scenario_ids
            .last()
            .map_or(100, |max| max.saturating_add(1).max(100));
        Swarm {
            uav_exe,
            namespace: namespace.to_string(),
            log,
            started,
            max_extra: max_extra as usize,
            extra_cost,
            extra_sensor: scenario.uav_sensor.clone(),
            specs,
            scenario_ids,
            rings: scenario
                .rings
                .iter()
                .map(|r| (r.name.clone(), r.cells.len()))
                .collect(),
            live: BTreeMap::new(),
            seen_run_children: BTreeSet::new(),
            killed: BTreeSet::new(),
            next_extra,
            continues: Vec::new(),
            robot: None,
            chaos: Chaos::default(),
        }
    }

    /// The robot, while it runs.
    pub fn robot_pid(&self) -> Option<u32> {
        self.robot.filter(ProcId::alive).map(|p| p.pid)
    }

    /// UAV processes alive (stopped ones included), and stopped.
    pub fn counts(&self) -> (u64, u64) {
        let stopped = self.live.values().filter(|u| u.stopped).count();
        (self.live.len() as u64, stopped as u64)
    }

    /// Scenario UAVs alive, and all of them.
    pub fn scenario_counts(&self) -> (usize, usize) {
        let alive = self
            .scenario_ids
            .iter()
            .filter(|id| self.live.contains_key(id))
            .count();
        (alive, self.scenario_ids.len())
    }

    /// When the next SIGCONT is due.
    pub fn next_continue(&self) -> Option<Instant> {
        self.continues.iter().map(|c| c.0).min()
    }

    /// Forgets the UAVs that ended on their own, adopts the run's new
    /// children (the robot and its UAVs), sends the SIGCONTs due by `now`.
    pub fn update(&mut self, run_pid: Option<u32>, now: Instant) {
        let mut gone = Vec::new();
        for (id, uav) in &mut self.live {
            match &mut uav.child {
                Some(child) => {
                    if let Ok(Some(status)) = child.try_wait() {
                        gone.push(*id);
                        self.chaos.attach_failures += 1;
                        self.chaos
                            .attach_failure_codes
                            .push(status.code().unwrap_or(-1));
                    }
                }
                None => {
                    if !uav.proc.alive() {
                        gone.push(*id);
                        self.chaos.unexpected_exits += 1;
                    }
                }
            }
        }
        for id in gone {
            self.live.remove(&id);
            self.continues.retain(|c| c.1 != id);
        }
        if let Some(run_pid) = run_pid {
            self.adopt(run_pid);
        }
        let due: Vec<(Instant, u32, ProcId)> = self
            .continues
            .iter()
            .copied()
            .filter(|c| c.0 <= now)
            .collect();
        self.continues.retain(|c| c.0 > now);
        for (_, id, proc) in due {
            self.resume(id, proc);
        }
    }

    /// The run's children: its robot and its UAVs (by `--id`).
    fn adopt(&mut self, run_pid: u32) {
        for pid in procs::children(run_pid) {
            if self.seen_run_children.contains(&pid) {
                continue;
            }
            let Some(stat) = procs::stat(pid) else {
                continue;
            };
            if matches!(stat.state, 'Z' | 'X') {
                continue;
            }
            let proc = ProcId {
                pid,
                start: stat.start,
            };
            match stat.comm.as_str() {
                "robot" => {
                    self.seen_run_children.insert(pid);
                    self.robot = Some(proc);
                }
                "uav-swarm" => {
                    // Its command line may still be the orchestrator's for a
                    // moment after the fork: look again later.
                    let Some(id) = procs::id_arg(pid) else {
                        continue;
                    };
                    self.seen_run_children.insert(pid);
                    self.live.entry(id).or_insert(Uav {
                        proc,
                        child: None,
                        stopped: false,
                    });
                }
                _ => {}
            }
        }
    }

    fn resume(&mut self, id: u32, proc: ProcId) {
        if let Some(uav) = self.live.get_mut(&id)
            && uav.proc == proc
            && uav.stopped
        {
            uav.stopped = false;
            if proc.signal(libc::SIGCONT) {
                self.chaos.continues += 1;
            }
        }
    }

    /// SIGCONT to every stopped UAV.
    pub fn continue_all(&mut self) {
        self.continues.clear();
        for uav in self.live.values_mut() {
            if uav.stopped && uav.proc.signal(libc::SIGCONT) {
                self.chaos.continues += 1;
            }
            uav.stopped = false;
        }
    }

    /// Writes one line of what the soak does to the run's log.
    pub fn note(&self, what: std::fmt::Arguments<'_>) {
        use std::io::Write as _;
        let line = format!(
            "soak: {:.3} s: {what}\n",
            self.started.elapsed().as_secs_f64()
        );
        let _ = (&self.log).write_all(line.as_bytes());
    }

    /// Does `action` to the UAVs alive now.
    // Long: one match over the chaos actions, each arm a few lines of the same bookkeeping.
    pub fn fire(&mut self, action: Action) -> anyhow::Result<()> {
        self.chaos.events += 1;
        let (live, killed) = (self.live.len(), self.killed.len());
        self.note(format_args!(
            "{} ({live} UAV(s) alive, {killed} killed)",
            action.kind()
        ));
        let extras = self
            .live
            .keys()
            .filter(|id| !self.scenario_ids.contains(id))
            .count();
        let room = extras < self.max_extra;
        match action {
            Action::Attach { ring, phase } => {
                if !room || self.rings.is_empty() {
                    self.chaos.skipped += 1;
                    return Ok(());
                }
                let (name, len) = self.rings[(ring % self.rings.len() as u64) as usize].clone();
                let id = self.next_extra;
                self.next_extra = self.next_extra.saturating_add(1);
                self.specs.insert(
                    id,
                    UavSpec {
                        cost: self.extra_cost,
                        patrol: Patrol::Ring {
                            ring: name,
                            phase: (phase % len.max(1) as u64) as usize,
                        },
                        sensor: self.extra_sensor.clone(),
                    },
                );
                self.start(id)?;
                self.chaos.attaches += 1;
            }
            Action::Kill { pick } => {
                let Some(id) = nth(self.live.keys().copied(), pick) else {
                    self.chaos.skipped += 1;
                    return Ok(());
                };
                if self.live.get(&id).is_some_and(|u| u.child.is_none()) {
                    self.chaos.kills_of_run_children += 1;
                }
                self.kill(id);
                self.chaos.kills += 1;
            }
            Action::Reattach { pick } => {
                let candidates = self.killed.iter().copied().filter(|id| {
                    !self.live.contains_key(id) && (room || self.scenario_ids.contains(id))
                });
                let Some(id) = nth(candidates, pick) else {
                    self.chaos.skipped += 1;
                    return Ok(());
                };
                self.killed.remove(&id);
                self.start(id)?;
                self.chaos.reattaches += 1;
            }
            Action::Stop { pick, hold } => {
                let running = self
                    .live
                    .iter()
                    .filter(|(_, u)| !u.stopped)
                    .map(|(id, _)| *id);
                let Some(id) = nth(running, pick) else {
                    self.chaos.skipped += 1;
                    return Ok(());
                };
                let Some(uav) = self.live.get_mut(&id) else {
                    return Ok(());
                };
                if !uav.proc.signal(libc::SIGSTOP) {
                    return Ok(());
                }
                uav.stopped = true;
                let proc = uav.proc;
                self.chaos.stops += 1;
                self.continues.push((Instant::now() + hold, id, proc));
                self.note(format_args!(
                    "SIGSTOP UAV {id} (pid {}) for {} ms",
                    proc.pid,
                    hold.as_millis()
                ));
            }
        }
        Ok(())
    }

    /// Back to the scenario's UAVs: SIGCONT to every stopped one, the extras
    /// killed, every missing scenario id started again.
    pub fn restore(&mut self) -> anyhow::Result<()> {
        self.continue_all();
        let extras: Vec<u32> = self
            .live
            .keys()
            .copied()
            .filter(|id| !self.scenario_ids.contains(id))
            .collect();
        for id in extras {
            self.kill(id);
            self.chaos.settle_kills += 1;
        }
        let missing: Vec<u32> = self
            .scenario_ids
            .iter()
            .copied()
            .filter(|id| !self.live.contains_key(id))
            .collect();
        for id in missing {
            self.start(id)?;
            self.killed.remove(&id);
            self.chaos.settle_restarts += 1;
        }
        Ok(())
    }

    /// SIGKILLs UAV `id` (by its own pid) and forgets it.
    fn kill(&mut self, id: u32) {
        let Some(mut uav) = self.live.remove(&id) else {
            return;
        };
        self.continues.retain(|c| c.1 != id);
        let whose = if uav.child.is_some() {
            "the soak's"
        } else {
            "the run's"
        };
        self.note(format_args!(
            "SIGKILL UAV {id} (pid {}, {whose})",
            uav.proc.pid
        ));
        match &mut uav.child {
            Some(child) => {
                if matches!(child.try_wait(), Ok(None)) {
                    let _ = child.kill();
                }
                let _ = child.wait();
            }
            None => {
                uav.proc.signal(libc::SIGKILL);
            }
        }
        self.killed.insert(id);
    }

    /// Starts UAV `id` (its spec) as the soak's own process.
    fn start(&mut self, id: u32) -> anyhow::Result<()> {
        let spec = self
            .specs
            .get(&id)
            .with_context(|| format!("UAV {id} has no spec"))?;
        let mut cmd = Command::new(&self.uav_exe);
        cmd.arg("--namespace")
            .arg(&self.namespace)
            .arg("--id")
            .arg(id.to_string())
            .arg("--cost")
            .arg(spec.cost.to_string())
            .arg("--fov")
            .arg(spec.sensor.fov.to_string())
            .arg("--hit")
            .arg(spec.sensor.hit.to_string())
            .arg("--in-view-other")
            .arg(spec.sensor.in_view_other.to_string());
        match &spec.patrol {
            Patrol::Ring { ring, phase } => {
                cmd.arg("--ring")
                    .arg(ring)
                    .arg("--phase")
                    .arg(phase.to_string());
            }
            Patrol::Fixed { cell } => {
                cmd.arg("--cell").arg(cell.to_string());
            }
        }
        cmd.stdout(Stdio::null());
        let child = spawn(cmd, &self.log)?;
        let proc = ProcId::of(child.id()).unwrap_or(ProcId {
            pid: child.id(),
            start: 0,
        });
        self.note(format_args!("started UAV {id} (pid {})", proc.pid));
        self.live.insert(
            id,
            Uav {
                proc,
                child: Some(child),
                stopped: false,
            },
        );
        Ok(())
    }

    /// Once the run has ended: waits until `limit` for every UAV and the
    /// robot to exit (the run told them to), then ends the rest (the soak's
    /// by SIGTERM, then SIGKILL; the run's by SIGKILL). The ids it had to
    /// end.
    pub fn end(&mut self, limit: Duration) -> Vec<u32> {
        self.continue_all();
        let until = Instant::now() + limit;
        let mut lingering = Vec::new();
        for (id, uav) in std::mem::take(&mut self.live) {
            match uav.child {
                Some(mut child) => {
                    let left = until.saturating_duration_since(Instant::now());
                    if wait_for(&mut child, left).is_none() {
                        let _ = ipc::os::send_signal(child.id(), libc::SIGTERM);
                        if wait_for(&mut child, Duration::from_secs(2)).is_none() {
                            let _ = child.kill();
                            let _ = child.wait();
                        }
                        lingering.push(id);
                    }
                }
                None => {
                    while uav.proc.alive() && Instant::now() < until {
                        std::thread::sleep(Duration::from_millis(20));
                    }
                    if uav.proc.signal(libc::SIGKILL) {
                        lingering.push(id);
                    }
                }
            }
        }
        if let Some(robot) = self.robot {
            while robot.alive() && Instant::now() < until {
                std::thread::sleep(Duration::from_millis(20));
            }
            robot.signal(libc::SIGKILL);
        }
        lingering
    }
}

/// The `pick`-th item (modulo their number), if any.
fn nth(items: impl Iterator<Item = u32>, pick: u64) -> Option<u32> {
    let items: Vec<u32> = items.collect();
    if items.is_empty() {
        return None;
    }
    Some(items[(pick % items.len() as u64) as usize])
}

/// Starts `cmd` with stdin closed and stderr to `log`; it gets SIGTERM if
/// the soak dies.
pub fn spawn(mut cmd: Command, log: &File) -> anyhow::Result<Child> {
    cmd.dying_with_parent()
        .stdin(Stdio::null())
        .stderr(log.try_clone().context("sharing the log file")?);
    cmd.spawn().context("starting a process of the soak")
}

/// Waits at most `limit` for `child` to exit.
pub fn wait_for(child: &mut Child, limit: Duration) -> Option<ExitStatus> {
    let until = Instant::now() + limit;
    loop {
        match child.try_wait() {
            Ok(Some(status)) => return Some(status),
            Ok(None) if Instant::now() < until => std::thread::sleep(Duration::from_millis(20)),
            _ => return None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn picks_wrap_around_the_candidates() {
        assert_eq!(nth([3, 5, 9].into_iter(), 4), Some(5));
        assert_eq!(nth(std::iter::empty(), 4), None);
    }
}
