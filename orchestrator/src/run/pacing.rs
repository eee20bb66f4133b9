//! Pacing (`--step-interval`, `--watch`): the robot's `Moved` reply is held
//! back until one interval after the previous release, so that a person can
//! follow the run. Pure: it holds the reply and the clock readings it is
//! given, never reads the clock itself.

use std::time::{Duration, Instant};

/// A held reply (`T`) and its release time; unpaced runs hold nothing.
pub(super) struct Pacing<T> {
    interval: Option<Duration>,
    held: Option<(T, Instant)>,
    last_release: Option<Instant>,
}

impl<T> Pacing<T> {
    /// Paced at `interval` (`None`: every reply goes at once).
    pub(super) fn new(interval: Option<Duration>) -> Pacing<T> {
        Pacing {
            interval,
            held: None,
            last_release: None,
        }
    }

    /// Whether a reply is held back.
    pub(super) fn is_holding(&self) -> bool {
        self.held.is_some()
    }

    /// When the held reply is due.
    pub(super) fn release_at(&self) -> Option<Instant> {
        self.held.as_ref().map(|(_, at)| *at)
    }

    /// Holds `item` until one interval after the last release (at once,
    /// `now`, for the first); unpaced, gives it back to be sent now.
    pub(super) fn hold(&mut self, item: T, now: impl FnOnce() -> Instant) -> Option<T> {
        match self.interval {
            Some(interval) => {
                let at = self.last_release.map_or_else(now, |l| l + interval);
                self.held = Some((item, at));
                None
            }
            None => Some(item),
        }
    }

    /// Whether the held reply is due at `now`.
    pub(super) fn due(&self, now: Instant) -> bool {
        self.held.as_ref().is_some_and(|(_, at)| now >= *at)
    }

    /// Takes the held reply out, released at `now` (the next one is due an
    /// interval later).
    pub(super) fn release(&mut self, now: Instant) -> Option<T> {
        let (item, _) = self.held.take()?;
        self.last_release = Some(now);
        Some(item)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: Duration = Duration::from_millis(1);

    #[test]
    fn unpaced_replies_go_at_once() {
        let mut p = Pacing::new(None);
        assert_eq!(p.hold(7, Instant::now), Some(7));
        assert!(!p.is_holding());
        assert_eq!(p.release_at(), None);
    }

    #[test]
    fn the_first_reply_goes_at_once_and_the_next_one_interval_after_it() {
        let t0 = Instant::now();
        let mut p = Pacing::new(Some(500 * MS));
        assert_eq!(p.hold(1, || t0), None);
        assert_eq!(p.release_at(), Some(t0));
        assert!(p.due(t0));
        let released = t0 + 3 * MS;
        assert_eq!(p.release(released), Some(1));
        assert!(!p.is_holding());
        // The clock is not read for a later reply: it is due an interval
        // after the last release.
        assert_eq!(p.hold(2, || panic!("not read")), None);
        assert_eq!(p.release_at(), Some(released + 500 * MS));
        assert!(!p.due(released + 499 * MS));
        assert!(p.due(released + 500 * MS));
        assert_eq!(p.release(released + 600 * MS), Some(2));
        assert_eq!(p.release(released + 700 * MS), None);
    }
}
