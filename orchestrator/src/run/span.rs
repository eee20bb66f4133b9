//! The episodes a run may still start, shared with the experiment's other
//! workers: a run plays `[first, end)` in order, and an idle worker may cut
//! the end to take the second half of what is left as a run of its own
//! ([`EpisodeSpan::steal`]). Episode `e` draws from the same streams in any
//! run, so where the cut falls changes no result.
//!
//! The run reports each episode it starts ([`EpisodeSpan::start`]); a cut
//! always falls after the episode the run would start next, so a run that
//! saw "episode `n` is mine" can never lose it, and one that saw "no more"
//! never gets more (the end only moves down).

use std::ops::Range;
use std::sync::Mutex;

/// The episodes `[next, end)` a run has yet to start.
#[derive(Debug)]
pub struct EpisodeSpan {
    state: Mutex<Range<u64>>,
}

impl EpisodeSpan {
    /// A run of the episodes `episodes`.
    pub fn new(episodes: Range<u64>) -> EpisodeSpan {
        EpisodeSpan {
            state: Mutex::new(episodes),
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Range<u64>> {
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The episode after the run's last, as it stands.
    pub fn end(&self) -> u64 {
        self.lock().end
    }

    /// Whether the run may start `episode` (its next one); if so it is the
    /// run's, and no cut can take it.
    pub fn start(&self, episode: u64) -> bool {
        let mut span = self.lock();
        if episode < span.end {
            span.start = episode.saturating_add(1);
            true
        } else {
            false
        }
    }

    /// Cuts the second half off what the run has yet to start, if at least
    /// `min` episodes are left for each part: the cut part, for a run of its
    /// own.
    pub fn steal(&self, min: u64) -> Option<Range<u64>> {
        let mut span = self.lock();
        let left = span.end.saturating_sub(span.start);
        if min == 0 || left < min.saturating_mul(2) {
            return None;
        }
        let cut = span.start + left.div_ceil(2);
        let stolen = cut..span.end;
        span.end = cut;
        Some(stolen)
    }

    /// What the run has yet to start.
    pub fn left(&self) -> u64 {
        let span = self.lock();
        span.end.saturating_sub(span.start)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_run_keeps_what_it_started_and_a_cut_takes_the_second_half() {
        let span = EpisodeSpan::new(10..20);
        assert!(span.start(10));
        assert!(span.start(11));
        // 8 left (12..20): the cut keeps 12..16.
        assert_eq!(span.steal(4), Some(16..20));
        assert_eq!(span.end(), 16);
        assert_eq!(span.left(), 4);
        // 4 left: too few for two parts of 4.
        assert_eq!(span.steal(4), None);
        assert_eq!(span.steal(2), Some(14..16));
        assert!(span.start(12));
        assert!(span.start(13));
        assert!(!span.start(14));
        assert_eq!(span.steal(1), None);
        assert_eq!(span.left(), 0);
    }

    #[test]
    fn an_odd_remainder_leaves_the_run_the_bigger_part() {
        let span = EpisodeSpan::new(0..7);
        assert_eq!(span.steal(1), Some(4..7));
        assert_eq!(span.end(), 4);
        assert_eq!(EpisodeSpan::new(0..7).steal(0), None);
    }

    // Two threads: the run starting episodes as fast as it can, a thief
    // cutting as often as it can. Every episode is the run's or a cut's,
    // exactly once.
    #[test]
    fn a_run_and_a_thief_never_share_an_episode() {
        for _ in 0..20 {
            let span = EpisodeSpan::new(0..100_000);
            let (mine, stolen) = std::thread::scope(|s| {
                let run = s.spawn(|| {
                    let mut mine = Vec::new();
                    let mut next = 0;
                    while span.start(next) {
                        mine.push(next);
                        next += 1;
                    }
                    mine
                });
                let thief = s.spawn(|| {
                    let mut stolen = Vec::new();
                    while let Some(part) = span.steal(10) {
                        stolen.push(part);
                    }
                    stolen
                });
                (run.join().unwrap(), thief.join().unwrap())
            });
            let mut all: Vec<u64> = mine.clone();
            for part in &stolen {
                all.extend(part.clone());
            }
            all.sort_unstable();
            assert_eq!(all, (0..100_000).collect::<Vec<_>>());
            assert!(mine.windows(2).all(|w| w[1] == w[0] + 1));
        }
    }
}
