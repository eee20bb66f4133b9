//! The chaos schedule of a soak: what to do to the swarm, and when. Pure:
//! the events come from the soak's `--seed` alone (one ChaCha8 stream of
//! `shared::rng`), never from the clock, so one seed gives one schedule.
//!
//! An event names a kind of fault and carries raw random numbers (`pick`s);
//! which UAV it hits is resolved when it fires, among the UAVs alive then
//! (sorted by id), so the schedule itself needs no knowledge of the run.

use std::time::Duration;

use rand::Rng;
use shared::rng::{ChaCha8Rng, Stream, stream_rng, uniform01};

/// The `id` of the soak's stream among `Stream::Test` streams (the soak is
/// not the run: no draw of a run comes from it).
const SOAK_STREAM_ID: u64 = 0x50a4;

/// Shortest and longest SIGSTOP, before the SIGCONT.
pub const MIN_HOLD: Duration = Duration::from_millis(100);
/// See [`MIN_HOLD`].
pub const MAX_HOLD: Duration = Duration::from_secs(2);

/// What an event does.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Action {
    /// Start an extra UAV (a fresh id) on ring `ring % rings`, at phase
    /// `phase % ring length`.
    Attach { ring: u64, phase: u64 },
    /// SIGKILL UAV number `pick % alive` (scenario or extra).
    Kill { pick: u64 },
    /// Start again the killed id number `pick % killed` (a fresh roster
    /// entry with the same id, patrol and sensor).
    Reattach { pick: u64 },
    /// SIGSTOP UAV number `pick % running`, SIGCONT it `hold` later.
    Stop { pick: u64, hold: Duration },
}

impl Action {
    /// The kind's name (the report's keys).
    pub fn kind(&self) -> &'static str {
        match self {
            Action::Attach { .. } => "attach",
            Action::Kill { .. } => "kill",
            Action::Reattach { .. } => "reattach",
            Action::Stop { .. } => "stop",
        }
    }
}

/// One event: `action` at `at` of chaos time (time since the chaos started,
/// not counting the pauses in which the soak settles the swarm).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Event {
    /// When.
    pub at: Duration,
    /// What.
    pub action: Action,
}

/// The endless schedule of a seed: events `interval / 2` to `3 * interval
/// / 2` apart (uniformly). The first four are one of each kind in a seeded
/// order, so that even a short soak exercises every fault; after them the
/// kinds are drawn with weights attach 2, kill 3, reattach 2.5, stop 2.5.
#[derive(Clone, Debug)]
pub struct Schedule {
    rng: ChaCha8Rng,
    interval: Duration,
    at: Duration,
    first: Vec<usize>,
}

/// The kinds' weights, in the order attach, kill, reattach, stop.
const WEIGHTS: [f64; 4] = [2.0, 3.0, 2.5, 2.5];

impl Schedule {
    /// The schedule of `seed`, with events `interval` apart on average
    /// (`interval > 0`).
    pub fn new(seed: u64, interval: Duration) -> Schedule {
        let mut rng = stream_rng(seed, Stream::Test, SOAK_STREAM_ID, 0, 0);
        // A seeded permutation of the four kinds (Fisher-Yates), popped from
        // the back.
        let mut first = vec![0, 1, 2, 3];
        for i in (1..first.len()).rev() {
            let j = below(&mut rng, i as u64 + 1) as usize;
            first.swap(i, j);
        }
        Schedule {
            rng,
            interval,
            at: Duration::ZERO,
            first,
        }
    }

    fn kind(&mut self) -> usize {
        if let Some(kind) = self.first.pop() {
            return kind;
        }
        let total: f64 = WEIGHTS.iter().sum();
        let mut x = uniform01(&mut self.rng) * total;
        for (kind, w) in WEIGHTS.iter().enumerate() {
            if x < *w {
                return kind;
            }
            x -= w;
        }
        WEIGHTS.len() - 1
    }
}

/// A uniform integer in `0..n` (`n > 0`), from 53 random bits (the bias is
/// below 2^-40 for the small `n` used here).
fn below(rng: &mut ChaCha8Rng, n: u64) -> u64 {
    ((uniform01(rng) * n as f64) as u64).min(n.saturating_sub(1))
}

impl Iterator for Schedule {
    type Item = Event;

    fn next(&mut self) -> Option<Event> {
        let gap = self.interval.mul_f64(0.5 + uniform01(&mut self.rng));
        self.at += gap;
        let action = match self.kind() {
            0 => Action::Attach {
                ring: self.rng.next_u64(),
                phase: self.rng.next_u64(),
            },
            1 => Action::Kill {
                pick: self.rng.next_u64(),
            },
            2 => Action::Reattach {
                pick: self.rng.next_u64(),
            },
            _ => Action::Stop {
                pick: self.rng.next_u64(),
                hold: MIN_HOLD + (MAX_HOLD - MIN_HOLD).mul_f64(uniform01(&mut self.rng)),
            },
        };
        Some(Event {
            at: self.at,
            action,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_same_seed_gives_the_same_schedule_and_another_seed_another() {
        let ms = Duration::from_millis(500);
        let a: Vec<Event> = Schedule::new(7, ms).take(200).collect();
        let b: Vec<Event> = Schedule::new(7, ms).take(200).collect();
        let c: Vec<Event> = Schedule::new(8, ms).take(200).collect();
        assert_eq!(a, b);
        assert_ne!(a, c);
    }

    #[test]
    fn events_are_spaced_as_documented_and_every_kind_comes_first() {
        let interval = Duration::from_millis(400);
        for seed in 0..50 {
            let events: Vec<Event> = Schedule::new(seed, interval).take(500).collect();
            let mut kinds: Vec<&str> = events[..4].iter().map(|e| e.action.kind()).collect();
            kinds.sort_unstable();
            assert_eq!(kinds, ["attach", "kill", "reattach", "stop"], "seed {seed}");
            let mut last = Duration::ZERO;
            for e in &events {
                let gap = e.at - last;
                assert!(gap >= interval / 2 && gap <= interval * 3 / 2, "{gap:?}");
                last = e.at;
                if let Action::Stop { hold, .. } = e.action {
                    assert!((MIN_HOLD..=MAX_HOLD).contains(&hold), "{hold:?}");
                }
            }
        }
    }

    #[test]
    fn the_kinds_follow_their_weights() {
        let mut counts = [0usize; 4];
        let n = 20_000;
        for e in Schedule::new(3, Duration::from_millis(10)).skip(4).take(n) {
            let i = ["attach", "kill", "reattach", "stop"]
                .iter()
                .position(|k| *k == e.action.kind())
                .unwrap();
            counts[i] += 1;
        }
        let total: f64 = WEIGHTS.iter().sum();
        for (count, w) in counts.iter().zip(WEIGHTS) {
            let expected = n as f64 * w / total;
            assert!(
                (*count as f64 - expected).abs() < 0.05 * expected,
                "{counts:?}"
            );
        }
    }
}
