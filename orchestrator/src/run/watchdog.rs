//! The run's watchdog: how long a step has gone without progress, when
//! that counts as a stall, and when to say what the run is waiting for.
//! Pure: the caller passes the clock, and the robot's CPU time when the
//! step waits for the robot.
//!
//! A step that waits for the robot's next request while the robot computes
//! (a heavy model's batched step can take seconds) is slow, not stalled: a
//! stall is a peer that does not run (a lost wake-up, a stopped process).
//! The two are told apart by the robot's CPU time over windows of the gap
//! ([`WINDOW`]): a window in which it used at least [`COMPUTING`] of a core
//! is computing, one in which it did not, or whose CPU time cannot be read,
//! counts the gap as a stall.

use std::time::{Duration, Instant};

/// A gap without progress longer than this, while a step is under way, is a
/// stall (counted in the run's stats).
pub const STALL: Duration = Duration::from_secs(1);

/// After this long without progress the orchestrator logs what it waits
/// for, and again every `REPORT_EVERY` while the stall lasts.
pub const REPORT_AFTER: Duration = Duration::from_secs(3);

/// See [`REPORT_AFTER`].
pub const REPORT_EVERY: Duration = Duration::from_secs(10);

/// The first window of a gap spent waiting for the robot opens this long
/// into the gap (shorter gaps read no CPU time: most steps are far
/// shorter), and each window is at least [`WINDOW`] long.
pub const WINDOW_OPENS: Duration = Duration::from_millis(250);

/// See [`WINDOW_OPENS`]. With clock ticks of 10 ms, [`COMPUTING`] of it is
/// several ticks.
pub const WINDOW: Duration = Duration::from_millis(500);

/// The share of one core a robot uses in a window to count as computing
/// (a robot that waits in a bounded wait uses well under 1%; one that
/// computes beside two busy loops on two cores, about 60%).
pub const COMPUTING: f64 = 0.1;

/// Progress tracking for one run.
#[derive(Clone, Debug)]
pub struct Watchdog {
    last_progress: Instant,
    /// This gap was counted as a stall already.
    counted: bool,
    /// When this gap was last reported.
    reported: Option<Instant>,
    /// The robot's CPU time when the current window opened.
    window: Option<(Instant, Duration)>,
    /// The last window closed found the robot computing.
    computing: bool,
    /// This gap was counted as a slow step already.
    counted_slow: bool,
    stalls: u64,
    slow_steps: u64,
}

/// What the run waits for, as [`Watchdog::check`] sees it.
pub enum Wait<'a> {
    /// Nothing a peer is to blame for: no step under way, a paced reply's
    /// release, a robot that is still planning. The clock restarts.
    Nothing,
    /// A peer's message (the UAVs' readings).
    Peer,
    /// The robot's next request; reads the robot's CPU time so far (`None`
    /// where it cannot be read: the gap is then judged as [`Wait::Peer`]).
    Robot(&'a mut dyn FnMut() -> Option<Duration>),
}

/// What [`Watchdog::check`] asks the caller to do.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// Nothing to say.
    Quiet,
    /// Log what the run waits for: it has made no progress for this long.
    Report(Duration),
    /// Say that the run waits for a robot that computes, this long so far
    /// (no stall).
    Computing(Duration),
}

impl Watchdog {
    /// A watchdog whose last progress was `now`.
    pub fn new(now: Instant) -> Watchdog {
        Watchdog {
            last_progress: now,
            counted: false,
            reported: None,
            window: None,
            computing: false,
            counted_slow: false,
            stalls: 0,
            slow_steps: 0,
        }
    }

    /// Something moved on (a request served, a reading in, a roster change).
    pub fn progress(&mut self, now: Instant) {
        self.last_progress = now;
        self.counted = false;
        self.reported = None;
        self.window = None;
        self.computing = false;
        self.counted_slow = false;
    }

    /// Looks at the gap so far, given what the run waits for.
    pub fn check(&mut self, now: Instant, wait: Wait<'_>) -> Verdict {
        let gap = now.saturating_duration_since(self.last_progress);
        let computing = match wait {
            Wait::Nothing => {
                self.progress(now);
                return Verdict::Quiet;
            }
            Wait::Peer => false,
            Wait::Robot(cpu) => self.robot_computing(now, gap, cpu),
        };
        if gap > STALL {
            if computing {
                if !self.counted_slow {
                    self.counted_slow = true;
                    self.slow_steps += 1;
                }
            } else if !self.counted {
                self.counted = true;
                self.stalls += 1;
            }
        }
        let due = match self.reported {
            None => gap >= REPORT_AFTER,
            Some(at) => now.saturating_duration_since(at) >= REPORT_EVERY,
        };
        if !due {
            return Verdict::Quiet;
        }
        self.reported = Some(now);
        if computing {
            Verdict::Computing(gap)
        } else {
            Verdict::Report(gap)
        }
    }

    /// Whether the robot computes, as the last window closed says: opens a
    /// window [`WINDOW_OPENS`] into the gap, closes it (and opens the next)
    /// once it is [`WINDOW`] long.
    fn robot_computing(
        &mut self,
        now: Instant,
        gap: Duration,
        cpu: &mut dyn FnMut() -> Option<Duration>,
    ) -> bool {
        match self.window {
            None if gap >= WINDOW_OPENS => {
                self.window = cpu().map(|used| (now, used));
                self.computing = false;
            }
            Some((opened, used_then)) if now.saturating_duration_since(opened) >= WINDOW => {
                let used_now = cpu();
                self.computing = used_now.is_some_and(|used| {
                    let share = used.saturating_sub(used_then).as_secs_f64()
                        / now.saturating_duration_since(opened).as_secs_f64();
                    share >= COMPUTING
                });
                self.window = used_now.map(|used| (now, used));
            }
            _ => {}
        }
        self.computing
    }

    /// Counts a stall seen elsewhere (a pass of the loop that itself took
    /// longer than [`STALL`]); the gap it belongs to is not counted again.
    pub fn count_stall(&mut self) {
        if !self.counted {
            self.stalls += 1;
        }
        self.counted = true;
    }

    /// Stalls so far.
    pub fn stalls(&self) -> u64 {
        self.stalls
    }

    /// Steps so far that waited over [`STALL`] for a robot that computed
    /// (no stalls).
    pub fn slow_steps(&self) -> u64 {
        self.slow_steps
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_long_gap_is_one_stall_reported_then_repeated() {
        let t0 = Instant::now();
        let mut w = Watchdog::new(t0);
        assert_eq!(
            w.check(t0 + Duration::from_millis(900), Wait::Peer),
            Verdict::Quiet
        );
        assert_eq!(w.stalls(), 0);
        assert_eq!(
            w.check(t0 + Duration::from_millis(1100), Wait::Peer),
            Verdict::Quiet
        );
        assert_eq!(w.stalls(), 1);
        assert_eq!(
            w.check(t0 + Duration::from_secs(3), Wait::Peer),
            Verdict::Report(Duration::from_secs(3))
        );
        assert_eq!(
            w.check(t0 + Duration::from_secs(4), Wait::Peer),
            Verdict::Quiet
        );
        assert_eq!(
            w.check(t0 + Duration::from_secs(13), Wait::Peer),
            Verdict::Report(Duration::from_secs(13))
        );
        // Still one stall: one gap.
        assert_eq!(w.stalls(), 1);
        w.progress(t0 + Duration::from_secs(14));
        w.check(t0 + Duration::from_secs(16), Wait::Peer);
        assert_eq!(w.stalls(), 2);
    }

    #[test]
    fn a_slow_pass_is_a_stall_counted_once_per_gap() {
        let t0 = Instant::now();
        let mut w = Watchdog::new(t0);
        w.count_stall();
        // The same gap grows past STALL: still one stall.
        w.check(t0 + Duration::from_millis(1500), Wait::Peer);
        assert_eq!(w.stalls(), 1);
        w.progress(t0 + Duration::from_secs(2));
        w.count_stall();
        assert_eq!(w.stalls(), 2);
    }

    #[test]
    fn inactive_waits_are_no_stalls() {
        let t0 = Instant::now();
        let mut w = Watchdog::new(t0);
        assert_eq!(
            w.check(t0 + Duration::from_secs(30), Wait::Nothing),
            Verdict::Quiet
        );
        assert_eq!(
            w.check(t0 + Duration::from_millis(30_500), Wait::Peer),
            Verdict::Quiet
        );
        assert_eq!(w.stalls(), 0);
    }

    /// A robot whose CPU time is `per_second` of each second since `t0`,
    /// as [`Wait::Robot`] reads it.
    fn robot_at(t0: Instant, now: Instant, per_second: f64) -> Duration {
        Duration::from_secs_f64(now.duration_since(t0).as_secs_f64() * per_second)
    }

    /// Checks every 100 ms from `from` to `to` (ms since `t0`), the robot
    /// using `share` of a core; the last verdict.
    fn wait_for_robot(w: &mut Watchdog, t0: Instant, from: u64, to: u64, share: f64) -> Verdict {
        let mut last = Verdict::Quiet;
        for ms in (from..=to).step_by(100) {
            let now = t0 + Duration::from_millis(ms);
            last = w.check(now, Wait::Robot(&mut || Some(robot_at(t0, now, share))));
        }
        last
    }

    #[test]
    fn a_robot_that_computes_is_a_slow_step_and_one_that_does_not_a_stall() {
        let t0 = Instant::now();
        // Computing at 60% of a core (beside two busy loops): no stall,
        // one slow step however long, said as computing.
        let mut w = Watchdog::new(t0);
        assert_eq!(
            wait_for_robot(&mut w, t0, 100, 3000, 0.6),
            Verdict::Computing(Duration::from_secs(3))
        );
        assert_eq!((w.stalls(), w.slow_steps()), (0, 1));
        // Idle (a lost wake-up, a stopped robot): a stall, as for a peer.
        let mut w = Watchdog::new(t0);
        assert_eq!(
            wait_for_robot(&mut w, t0, 100, 3000, 0.001),
            Verdict::Report(Duration::from_secs(3))
        );
        assert_eq!((w.stalls(), w.slow_steps()), (1, 0));
        // CPU time that cannot be read: judged as a peer.
        let mut w = Watchdog::new(t0);
        for ms in (100..=1200).step_by(100) {
            w.check(t0 + Duration::from_millis(ms), Wait::Robot(&mut || None));
        }
        assert_eq!((w.stalls(), w.slow_steps()), (1, 0));
    }

    #[test]
    fn a_robot_that_stops_computing_stalls_within_a_window() {
        let t0 = Instant::now();
        let mut w = Watchdog::new(t0);
        // Computes for 1.5 s, then uses no CPU: the CPU time stays put.
        let hung = |now: Instant| robot_at(t0, now.min(t0 + Duration::from_millis(1500)), 1.0);
        for ms in (100..=1500).step_by(100) {
            let now = t0 + Duration::from_millis(ms);
            w.check(now, Wait::Robot(&mut || Some(hung(now))));
        }
        assert_eq!((w.stalls(), w.slow_steps()), (0, 1));
        for ms in (1600..=2600).step_by(100) {
            let now = t0 + Duration::from_millis(ms);
            w.check(now, Wait::Robot(&mut || Some(hung(now))));
        }
        assert_eq!((w.stalls(), w.slow_steps()), (1, 1));
        // Progress: a new gap, and a short one reads no CPU time at all.
        w.progress(t0 + Duration::from_secs(3));
        let mut reads = 0;
        for ms in [3100, 3200] {
            w.check(
                t0 + Duration::from_millis(ms),
                Wait::Robot(&mut || {
                    reads += 1;
                    None
                }),
            );
        }
        assert_eq!(reads, 0);
    }
}
