//! The run's watchdog: how long a step has gone without progress, when
//! that counts as a stall, and when to say what the run is waiting for.
//! Pure: the caller passes the clock.

use std::time::{Duration, Instant};

/// A gap without progress longer than this, while a step is under way, is a
/// stall (counted in the run's stats).
pub const STALL: Duration = Duration::from_secs(1);

/// After this long without progress the orchestrator logs what it waits
/// for, and again every `REPORT_EVERY` while the stall lasts.
pub const REPORT_AFTER: Duration = Duration::from_secs(3);

/// See [`REPORT_AFTER`].
pub const REPORT_EVERY: Duration = Duration::from_secs(10);

/// Progress tracking for one run.
#[derive(Clone, Debug)]
pub struct Watchdog {
    last_progress: Instant,
    /// This gap was counted as a stall already.
    counted: bool,
    /// When this gap was last reported.
    reported: Option<Instant>,
    stalls: u64,
}

/// What [`Watchdog::check`] asks the caller to do.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// Nothing to say.
    Quiet,
    /// Log what the run waits for: it has made no progress for this long.
    Report(Duration),
}

impl Watchdog {
    /// A watchdog whose last progress was `now`.
    pub fn new(now: Instant) -> Watchdog {
        Watchdog {
            last_progress: now,
            counted: false,
            reported: None,
            stalls: 0,
        }
    }

    /// Something moved on (a request served, a reading in, a roster change).
    pub fn progress(&mut self, now: Instant) {
        self.last_progress = now;
        self.counted = false;
        self.reported = None;
    }

    /// Looks at the gap so far. `active`: a step is under way and the run is
    /// waiting for a peer (not for a paced reply's release, not for a robot
    /// that is still planning); an inactive wait restarts the clock.
    pub fn check(&mut self, now: Instant, active: bool) -> Verdict {
        if !active {
            self.progress(now);
            return Verdict::Quiet;
        }
        let gap = now.saturating_duration_since(self.last_progress);
        if gap > STALL && !self.counted {
            self.counted = true;
            self.stalls += 1;
        }
        let due = match self.reported {
            None => gap >= REPORT_AFTER,
            Some(at) => now.saturating_duration_since(at) >= REPORT_EVERY,
        };
        if due {
            self.reported = Some(now);
            Verdict::Report(gap)
        } else {
            Verdict::Quiet
        }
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
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_long_gap_is_one_stall_reported_then_repeated() {
        let t0 = Instant::now();
        let mut w = Watchdog::new(t0);
        assert_eq!(
            w.check(t0 + Duration::from_millis(900), true),
            Verdict::Quiet
        );
        assert_eq!(w.stalls(), 0);
        assert_eq!(
            w.check(t0 + Duration::from_millis(1100), true),
            Verdict::Quiet
        );
        assert_eq!(w.stalls(), 1);
        assert_eq!(
            w.check(t0 + Duration::from_secs(3), true),
            Verdict::Report(Duration::from_secs(3))
        );
        assert_eq!(w.check(t0 + Duration::from_secs(4), true), Verdict::Quiet);
        assert_eq!(
            w.check(t0 + Duration::from_secs(13), true),
            Verdict::Report(Duration::from_secs(13))
        );
        // Still one stall: one gap.
        assert_eq!(w.stalls(), 1);
        w.progress(t0 + Duration::from_secs(14));
        w.check(t0 + Duration::from_secs(16), true);
        assert_eq!(w.stalls(), 2);
    }

    #[test]
    fn a_slow_pass_is_a_stall_counted_once_per_gap() {
        let t0 = Instant::now();
        let mut w = Watchdog::new(t0);
        w.count_stall();
        // The same gap grows past STALL: still one stall.
        w.check(t0 + Duration::from_millis(1500), true);
        assert_eq!(w.stalls(), 1);
        w.progress(t0 + Duration::from_secs(2));
        w.count_stall();
        assert_eq!(w.stalls(), 2);
    }

    #[test]
    fn inactive_waits_are_no_stalls() {
        let t0 = Instant::now();
        let mut w = Watchdog::new(t0);
        assert_eq!(w.check(t0 + Duration::from_secs(30), false), Verdict::Quiet);
        assert_eq!(
            w.check(t0 + Duration::from_millis(30_500), true),
            Verdict::Quiet
        );
        assert_eq!(w.stalls(), 0);
    }
}
