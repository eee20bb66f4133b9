//! What the benches that print their own ratios share: the median of a few
//! timed calls, beside criterion's figures.

use std::time::{Duration, Instant};

/// Median wall time of `runs` calls of `f`.
pub fn median_of(runs: usize, mut f: impl FnMut()) -> Duration {
    let mut times: Vec<Duration> = (0..runs)
        .map(|_| {
            let start = Instant::now();
            f();
            start.elapsed()
        })
        .collect();
    times.sort();
    times[runs / 2]
}
