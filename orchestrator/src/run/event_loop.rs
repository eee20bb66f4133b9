//! The event loop that ties the run's parts together: one wait (spinning
//! first with `--wait` other than blocking, then blocked in the WaitSet,
//! never longer than `RECHECK` or the next timer), then one pass over every
//! source in a fixed order: deaths, the roster, the UAVs' readings, the
//! robot, the paced reply; each pass timed for the watchdog.
//!
//! The roster is served only when it may have work: a wake-up named it
//! ([`Wake::Announce`]), a wait ended without naming anything (a timeout, a
//! signal, a spin), the last pass left a backlog, or [`ROSTER_SWEEP`] passed
//! since it was last served. Its receive scans every UAV's connection, so
//! serving it on every pass made each hand-off of a step cost more the
//! larger the swarm; the sweep bounds what a lost or eaten wake-up costs a
//! join or a leave.

use std::cell::Cell;
use std::time::{Duration, Instant};

use iceoryx2::prelude::EventId;
use ipc::Wake;
use ipc::wake::inbox;
use ipc::wake::mode::Spinner;

use super::{Run, watchdog};

/// The longest the roster goes unserved while passes run (a UAV's join or
/// leave whose wake-up was lost waits at most this, or [`inbox::RECHECK`]
/// when nothing else wakes the loop).
pub(super) const ROSTER_SWEEP: Duration = Duration::from_millis(10);

/// How the event loop ended.
pub(super) enum Ended {
    /// All episodes done.
    Done,
    /// Ctrl-C / SIGTERM.
    Interrupted,
    /// The reader of standard output went away (`run | head -1`).
    OutputClosed,
}

/// How long each part of one pass of the event loop took (the watchdog's
/// view of time spent inside the orchestrator rather than waiting).
struct PassTimes {
    started: Instant,
    last: Instant,
    parts: [Duration; 4],
}

impl PassTimes {
    fn start() -> PassTimes {
        let now = Instant::now();
        PassTimes {
            started: now,
            last: now,
            parts: [Duration::ZERO; 4],
        }
    }

    /// Part `i` ended now.
    fn mark(&mut self, i: usize) {
        let now = Instant::now();
        self.parts[i] = now.duration_since(self.last);
        self.last = now;
    }

    /// The pass's time so far, if over `limit`.
    fn longer_than(&self, limit: Duration) -> Option<Duration> {
        Some(self.started.elapsed()).filter(|&t| t > limit)
    }
}

impl Run<'_, '_> {
    /// The event loop.
    pub(super) fn serve(&mut self) -> anyhow::Result<Ended> {
        // Wake-ups found by spinning since the inbox was last drained (they
        // stay pending meanwhile, which spares their senders the syscall;
        // every DRAIN_EVERY, the spinner does not spin and the blocking path
        // drains them).
        let mut spinner = Spinner::new(self.args.wait);
        let mut roster_served = Instant::now();
        loop {
            let timeout = self
                .next_timer()
                .map(|t| t.saturating_duration_since(Instant::now()));
            // Whether this pass serves the roster (the module docs).
            let mut roster_due = true;
            if self.roster_backlog {
                // Announcements left by the last pass: no wait (their
                // wake-ups may have been drained already).
            } else if self.spin_for_work(&mut spinner, timeout)? {
                // Found by spinning: no wait, no drain.
            } else {
                spinner.drained();
                // Bounded (RECHECK): a lost wake-up costs one re-check.
                let wait_started = Instant::now();
                let (named, watched) = (Cell::new(false), Cell::new(false));
                let note = |id: EventId| {
                    named.set(named.get() || id == Wake::Announce.id());
                    watched.set(watched.get() || id == Wake::Watched.id());
                };
                let woke = self.waiter.wait_with(timeout, note)?;
                self.note_frozen(wait_started.elapsed());
                let events = inbox::drain_with(&self.ports.inbox, self.args.inbox_drain, note)?;
                let watched = watched.get() || woke.watched;
                // The standard inbox rings the own one only through the
                // watcher (`Watched`, whether the wait or the drain took
                // it); a timeout drains it too, in case that was lost. Left
                // undrained, it would stay "notified" and its notifiers
                // would send nothing more (iceoryx2-cal's `event::common`:
                // a notifier skips its send while the state is notified).
                // Its events are not the wait's: work found after a timeout
                // with only those is a lost wake-up.
                if let Some(standard) = &self.ports.standard
                    && (watched || !woke.waited.woken())
                {
                    inbox::drain_with(&standard.listener, self.args.inbox_drain, note)?;
                }
                roster_due = named.get()
                    || !woke.waited.woken()
                    || watched
                    || roster_served.elapsed() >= ROSTER_SWEEP;
                if !woke.waited.woken() && self.health.wakes.record(woke, events, self.work_ready())
                {
                    self.note_lost_wakeup();
                }
            }
            if self.shutdown.requested() {
                self.shutdown.acknowledge();
                return Ok(Ended::Interrupted);
            }
            if roster_due {
                roster_served = Instant::now();
            }
            if let Some(ended) = self.pass(roster_due)? {
                return Ok(ended);
            }
            self.check_progress();
            self.write_stats_if_due()?;
        }
    }

    /// One pass over every source (the roster only if `roster_due`). Each
    /// part of a pass is timed: a pass that blocks (a slow iceoryx2 call, a
    /// starved process) stalls the run as surely as a peer that does not
    /// answer, and must show in the counts.
    fn pass(&mut self, roster_due: bool) -> anyhow::Result<Option<Ended>> {
        let mut pass = PassTimes::start();
        self.handle_deaths()?;
        pass.mark(0);
        if roster_due {
            self.roster_backlog = self.serve_roster()?;
        }
        pass.mark(1);
        self.collect_readings()?;
        pass.mark(2);
        let served = self.serve_robot()?;
        pass.mark(3);
        if let Some(ended) = served {
            return Ok(Some(ended));
        }
        self.release_paced_reply()?;
        if self.stdout_closed {
            return Ok(Some(Ended::OutputClosed));
        }
        if let Some(total) = pass.longer_than(watchdog::STALL) {
            self.health.watchdog.count_stall();
            log::warn!(
                "orchestrator: watchdog: one pass of the event loop took {:.2} s (deaths {:.2} s, roster {:.2} s, readings {:.2} s, robot {:.2} s)",
                total.as_secs_f64(),
                pass.parts[0].as_secs_f64(),
                pass.parts[1].as_secs_f64(),
                pass.parts[2].as_secs_f64(),
                pass.parts[3].as_secs_f64()
            );
        }
        Ok(None)
    }

    /// A wait returns within [`inbox::RECHECK`]: one that took longer by
    /// more than [`watchdog::STALL`] means this process did not run
    /// meanwhile (SIGSTOP, a starved CPU), which holds up the whole run
    /// while no peer is late. Counted as a stall and said as the
    /// orchestrator's own; the peers' clock restarts, so that the watchdog
    /// does not blame them for it.
    fn note_frozen(&mut self, waited: Duration) {
        let frozen = waited.saturating_sub(inbox::RECHECK);
        if frozen <= watchdog::STALL {
            return;
        }
        self.health.watchdog.count_stall();
        self.health.watchdog.progress(Instant::now());
        log::warn!(
            "orchestrator: watchdog: the orchestrator itself did not run for {:.2} s (stopped, or starved of CPU); the run waited for it, not for a peer",
            frozen.as_secs_f64()
        );
    }

    /// `--wait` other than blocking: looks for a robot request, an
    /// announcement or an outstanding UAV reading without syscalls, for the
    /// mode's spin (at most until `timeout`; not at all when `spinner` says
    /// the inbox is due a drain). Whether something came.
    fn spin_for_work(
        &self,
        spinner: &mut Spinner,
        timeout: Option<Duration>,
    ) -> anyhow::Result<bool> {
        let ports = self.ports;
        let outstanding = self.outstanding.as_ref();
        let found = spinner.spin(timeout, || -> anyhow::Result<Option<()>> {
            let ready = ports.control.has_requests().unwrap_or(true)
                || ports.roster.has_requests().unwrap_or(true)
                || outstanding.is_some_and(|o| o.asked.iter().any(|a| a.has_response()));
            Ok(ready.then_some(()))
        })?;
        Ok(found.is_some())
    }

    /// The earliest of: the paced reply's release, the readings' deadline.
    fn next_timer(&self) -> Option<Instant> {
        let paced = self.pacing.release_at();
        let deadline = self.outstanding.as_ref().map(|o| o.deadline);
        match (paced, deadline) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        }
    }
}
