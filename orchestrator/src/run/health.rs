//! What the run says about itself: the re-check after a timed-out wait, the
//! lost wake-ups, the `--stats` file, the watchdog's report, stdout lines
//! and rogue requests; and [`Health`], its counters.

use std::io::Write;
use std::time::{Duration, Instant};

use ipc::wake::inbox::{self, WakeStats};

use super::stats::ReportedTotals;
use super::watchdog::{Verdict, Wait, Watchdog};
use super::{Health, Run, RunStats};

impl Health {
    /// Nothing counted yet; the clock starts at `now`.
    pub(super) fn new(now: Instant) -> Health {
        Health {
            started: now,
            stats: RunStats::default(),
            wakes: WakeStats::default(),
            robot_lost: ReportedTotals::default(),
            uav_lost: ReportedTotals::default(),
            watchdog: Watchdog::new(now),
            progressed: false,
            stats_written: None,
        }
    }

    /// The reliability counters now.
    pub(super) fn stats_now(&self, running: bool) -> RunStats {
        RunStats {
            running,
            elapsed_s: self.started.elapsed().as_secs_f64(),
            lost_wakeups_recovered: self.lost_wakeups(),
            stalls: self.watchdog.stalls(),
            slow_robot_steps: self.watchdog.slow_steps(),
            ..self.stats
        }
    }

    /// Lost wake-ups recovered by every process of the run so far.
    pub(super) fn lost_wakeups(&self) -> u64 {
        self.wakes.lost_wakeups_recovered + self.robot_lost.total() + self.uav_lost.total()
    }
}

impl Run<'_, '_> {
    /// Whether a source holds work the loop would serve now (the re-check
    /// after a wait that timed out).
    pub(super) fn work_ready(&self) -> bool {
        let ports = self.ports;
        let outstanding = self.outstanding.as_ref();
        let robot_servable = !self.pacing.is_holding() && outstanding.is_none();
        ports.roster.has_requests().unwrap_or(false)
            || (robot_servable && ports.control.has_requests().unwrap_or(false))
            || outstanding.is_some_and(|o| o.asked.iter().any(|a| a.has_response()))
    }

    /// Counts (and logs, the first ten) a request from a process that is not
    /// who it claims to be: refused, never charged, the run goes on.
    pub(super) fn rogue(&mut self, what: std::fmt::Arguments<'_>) {
        self.health.stats.rogue_requests += 1;
        if self.health.stats.rogue_requests <= 10 {
            log::warn!("orchestrator: refused {what}");
        }
    }

    /// Says that a lost wake-up was recovered: the first, then every tenfold.
    pub(super) fn note_lost_wakeup(&self) {
        let n = self.health.wakes.lost_wakeups_recovered;
        // 1, 10, 100, ...
        if 10u64.pow(n.checked_ilog10().unwrap_or(0)) == n {
            log::warn!(
                "orchestrator: recovered a lost wake-up ({n} so far): work was waiting after a {} ms wait with no wake-up",
                inbox::RECHECK.as_millis()
            );
        }
    }

    /// Writes `--stats` if a second has passed since the last write.
    pub(super) fn write_stats_if_due(&mut self) -> anyhow::Result<()> {
        let Some(path) = &self.args.stats else {
            return Ok(());
        };
        let now = Instant::now();
        if self
            .health
            .stats_written
            .is_some_and(|at| now.duration_since(at) < Duration::from_secs(1))
        {
            return Ok(());
        }
        // A failed write (a full disk, say) is said once; the run goes on.
        let first = self.health.stats_written.is_none();
        self.health.stats_written = Some(now);
        if let Err(e) = self.health.stats_now(true).write_atomic(path)
            && first
        {
            log::warn!("orchestrator: warning: {e:#}");
        }
        Ok(())
    }

    /// Feeds the watchdog: a step under way that makes no progress is a
    /// stall unless it waits for a robot that computes (the watchdog's
    /// module doc), and after a few seconds the log says what it waits for.
    pub(super) fn check_progress(&mut self) {
        let now = Instant::now();
        if std::mem::take(&mut self.health.progressed) {
            self.health.watchdog.progress(now);
            return;
        }
        let robot_pid = self.robot.pid;
        let mut robot_cpu = || robot_pid.and_then(ipc::os::cpu_time);
        let wait = if !self.robot.ready || self.pacing.is_holding() {
            Wait::Nothing
        } else if self.outstanding.is_some() {
            Wait::Peer
        } else {
            Wait::Robot(&mut robot_cpu)
        };
        match self.health.watchdog.check(now, wait) {
            Verdict::Quiet => {}
            Verdict::Report(gap) => log::warn!(
                "orchestrator: watchdog: no progress for {:.1} s: {}",
                gap.as_secs_f64(),
                self.describe_wait(now)
            ),
            Verdict::Computing(gap) => log::info!(
                "orchestrator: watchdog: the robot has computed its next request for {:.1} s (it uses the CPU: a slow step, not a stall): {}",
                gap.as_secs_f64(),
                self.describe_wait(now)
            ),
        }
    }

    /// What the run is waiting for, for the watchdog's report: the step,
    /// the peer, the outstanding UAVs and when each was last heard from.
    pub(super) fn describe_wait(&self, now: Instant) -> String {
        let ago = |at: Option<Instant>| {
            at.map_or("never".to_string(), |at| {
                format!("{:.1} s ago", now.duration_since(at).as_secs_f64())
            })
        };
        let robot = match self.robot.last_request {
            Some((at, kind, e, t)) => format!(
                "the robot's last request: {kind} for episode {e} step {t}, {}",
                ago(Some(at))
            ),
            None => "no request from the robot yet".to_string(),
        };
        let in_flight: Vec<String> = self
            .slots
            .iter()
            .filter(|s| s.world.is_some())
            .filter_map(|s| {
                s.step
                    .as_ref()
                    .map(|st| format!("episode {} step {}", s.episode, st.t))
            })
            .collect();
        let position = match in_flight.len() {
            0 => format!("episode {} before its first step", self.next_episode),
            1..=4 => in_flight.join(", "),
            n => format!(
                "{}, ... ({n} episodes in flight)",
                in_flight[..4].join(", ")
            ),
        };
        let waiting = match self.outstanding.as_ref() {
            Some(o) => {
                let uavs: Vec<String> = o
                    .asked
                    .iter()
                    .filter(|a| a.waiting())
                    .map(|a| {
                        let heard = self.uavs.get(&a.uav_id).and_then(|u| u.last_reply);
                        let pid = self.uavs.get(&a.uav_id).map_or(0, |u| u.pid);
                        format!("UAV {} (pid {pid}, last reading {})", a.uav_id, ago(heard))
                    })
                    .collect();
                format!(
                    "waiting for the readings of {} (deadline in {:.1} s)",
                    uavs.join(", "),
                    o.deadline.saturating_duration_since(now).as_secs_f64()
                )
            }
            None => "waiting for the robot's next request".to_string(),
        };
        format!(
            "{position}, {waiting}; {robot}; requests pending on the control channel: {}; lost wake-ups recovered so far: {}",
            self.ports.control.has_requests().unwrap_or(false),
            self.health.lost_wakeups()
        )
    }

    /// Prints a line on standard output; once its reader is gone, the run
    /// ends cleanly instead (no panic, nothing left behind).
    pub(super) fn out_line(&mut self, line: std::fmt::Arguments<'_>) {
        if self.stdout_closed {
            return;
        }
        let mut out = std::io::stdout().lock();
        if writeln!(out, "{line}").and_then(|()| out.flush()).is_err() {
            self.stdout_closed = true;
        }
    }
}
