//! How a process waits for a message: block at once in its WaitSet (the
//! default), poll in a loop, or poll for a bounded time and then block.
//!
//! A receiver that finds its data by polling leaves the wake-up event
//! pending in its inbox; iceoryx2 then skips the syscall of the sender's
//! next wake-up (the listener is still marked notified), so a spinning pair
//! exchanges messages without syscalls. Drain the inbox before blocking.

use std::fmt;
use std::str::FromStr;
use std::time::{Duration, Instant};

/// How long a busy-polling receiver spins without seeing data before it
/// falls back to blocking: a dead or stalled peer never leaves a process
/// spinning for ever.
pub const BUSY_POLL_LIMIT: Duration = Duration::from_secs(1);

/// The default spin of `spin-then-block`.
pub const DEFAULT_SPIN: Duration = Duration::from_micros(100);

/// Longest spin `spin-then-block=DURATION` accepts.
pub const MAX_SPIN: Duration = Duration::from_secs(1);

/// How a receiver waits for data.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WaitMode {
    /// Block at once (a WaitSet, a blocking read): no CPU while waiting.
    Blocking,
    /// Check for data in a loop; after [`BUSY_POLL_LIMIT`] without data,
    /// block.
    BusyPoll,
    /// Check for data in a loop for at most this long, then block.
    SpinThenBlock(Duration),
}

impl WaitMode {
    /// How long to spin before blocking (zero: block at once).
    pub fn spin(self) -> Duration {
        match self {
            WaitMode::Blocking => Duration::ZERO,
            WaitMode::BusyPoll => BUSY_POLL_LIMIT,
            WaitMode::SpinThenBlock(d) => d,
        }
    }
}

impl fmt::Display for WaitMode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            WaitMode::Blocking => f.write_str("blocking"),
            WaitMode::BusyPoll => f.write_str("busy-poll"),
            WaitMode::SpinThenBlock(d) => write!(f, "spin-then-block={}us", d.as_micros()),
        }
    }
}

impl FromStr for WaitMode {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "blocking" => Ok(WaitMode::Blocking),
            "busy-poll" => Ok(WaitMode::BusyPoll),
            "spin-then-block" => Ok(WaitMode::SpinThenBlock(DEFAULT_SPIN)),
            _ => match s.strip_prefix("spin-then-block=") {
                Some(d) => {
                    let d = parse_duration(d)?;
                    if d.is_zero() || d > MAX_SPIN {
                        Err(format!(
                            "the spin of spin-then-block must be more than 0 and at most {} ms, got {s}",
                            MAX_SPIN.as_millis()
                        ))
                    } else {
                        Ok(WaitMode::SpinThenBlock(d))
                    }
                }
                None => Err(format!(
                    "unknown waiting discipline '{s}': use blocking, busy-poll or spin-then-block[=DURATION] (e.g. spin-then-block=50us)"
                )),
            },
        }
    }
}

/// The longest duration any flag accepts (about 31 years).
pub const MAX_DURATION: Duration = Duration::from_secs(1_000_000_000);

/// The one grammar of every duration on every command line: a number
/// (decimals allowed) and a unit, `ns`, `us`, `ms`, `s`, `m` or `h`: `50us`,
/// `200ms`, `1.5s`, `2m`; zero included, at most [`MAX_DURATION`]. Callers
/// add their own bounds.
pub fn parse_duration(s: &str) -> Result<Duration, String> {
    let units = [
        ("ns", 1e-9),
        ("us", 1e-6),
        ("ms", 1e-3),
        ("s", 1.0),
        ("m", 60.0),
        ("h", 3600.0),
    ];
    let bad = || {
        format!(
            "'{}' is not a duration: write a number and a unit (ns, us, ms, s, m, h), e.g. 50us, 200ms, 1.5s or 2m",
            shared::limits::echo(s)
        )
    };
    let (number, scale) = units
        .iter()
        .find_map(|&(unit, scale)| s.strip_suffix(unit).map(|n| (n, scale)))
        .ok_or_else(bad)?;
    match number.parse::<f64>() {
        Ok(x) if x.is_finite() && x >= 0.0 && x * scale <= MAX_DURATION.as_secs_f64() => {
            Ok(Duration::from_secs_f64(x * scale))
        }
        _ => Err(bad()),
    }
}

/// Calls `check` in a loop, without sleeping, until it returns something or
/// `spin` has passed (then `None`). `check` must not block.
pub fn spin_until<T, E>(
    spin: Duration,
    mut check: impl FnMut() -> Result<Option<T>, E>,
) -> Result<Option<T>, E> {
    if spin.is_zero() {
        return Ok(None);
    }
    let started = Instant::now();
    let mut tries: u32 = 0;
    loop {
        if let Some(found) = check()? {
            return Ok(Some(found));
        }
        tries = tries.wrapping_add(1);
        // Reading the clock costs about as much as a check: look every 16.
        if tries.is_multiple_of(16) && started.elapsed() >= spin {
            return Ok(None);
        }
        std::hint::spin_loop();
    }
}

/// Receptions found by spinning before the inbox must be drained: the
/// wake-up events of spun receptions stay pending in the inbox (which spares
/// their senders the syscall), and are drained at least this often so that
/// its socket cannot fill.
pub const DRAIN_EVERY: u32 = 64;

/// The `--wait` policy of one receiver, without the receiving: spin (no
/// syscalls) for the mode's spin, and count the receptions found so; every
/// [`DRAIN_EVERY`] of them the inbox is drained. Two shapes use it:
///
/// - a receiver that waits once per reception (the robot, the bench's
///   ping-pong) asks [`Spinner::drain_due`] after each spun reception and
///   drains at once when told;
/// - a serving loop (the orchestrator, a UAV) calls [`Spinner::spin`] before
///   each wait: once [`DRAIN_EVERY`] receptions are undrained it does not
///   spin, the loop blocks and drains as after any wait, and says so with
///   [`Spinner::drained`].
#[derive(Clone, Copy, Debug)]
pub struct Spinner {
    spin: Duration,
    spun: u32,
}

impl Spinner {
    /// A spinner for `mode` (for [`WaitMode::Blocking`] it never spins).
    pub fn new(mode: WaitMode) -> Spinner {
        Spinner {
            spin: mode.spin(),
            spun: 0,
        }
    }

    /// Spins on `check` ([`spin_until`]) for the mode's spin, at most
    /// `limit`; `None` at once if the mode does not spin or [`DRAIN_EVERY`]
    /// spun receptions are undrained. A reception found is counted.
    pub fn spin<T, E>(
        &mut self,
        limit: Option<Duration>,
        check: impl FnMut() -> Result<Option<T>, E>,
    ) -> Result<Option<T>, E> {
        if self.spun >= DRAIN_EVERY {
            return Ok(None);
        }
        let spin = limit.map_or(self.spin, |l| self.spin.min(l));
        let found = spin_until(spin, check)?;
        if found.is_some() {
            self.spun += 1;
        }
        Ok(found)
    }

    /// After a reception found by spinning: whether the inbox is due a drain
    /// now (every [`DRAIN_EVERY`]th time; the count restarts).
    pub fn drain_due(&mut self) -> bool {
        let due = self.spun >= DRAIN_EVERY;
        if due {
            self.spun = 0;
        }
        due
    }

    /// The caller is about to block and drain: the count restarts.
    pub fn drained(&mut self) {
        self.spun = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Counts calls of a check that finds data every time.
    fn always(calls: &mut u32) -> impl FnMut() -> Result<Option<()>, ()> + '_ {
        || {
            *calls += 1;
            Ok(Some(()))
        }
    }

    #[test]
    fn a_receiver_drains_every_drain_every_spun_receptions() {
        let mut spinner = Spinner::new(WaitMode::SpinThenBlock(Duration::from_secs(5)));
        let mut calls = 0;
        let mut drains = Vec::new();
        for i in 1..=3 * DRAIN_EVERY {
            assert_eq!(spinner.spin(None, always(&mut calls)), Ok(Some(())));
            if spinner.drain_due() {
                drains.push(i);
            }
        }
        assert_eq!(calls, 3 * DRAIN_EVERY, "it spun every time");
        assert_eq!(drains, [DRAIN_EVERY, 2 * DRAIN_EVERY, 3 * DRAIN_EVERY]);
    }

    #[test]
    fn a_serving_loop_blocks_after_drain_every_spun_receptions() {
        let mut spinner = Spinner::new(WaitMode::BusyPoll);
        let mut calls = 0;
        let mut blocked = Vec::new();
        for i in 1..=2 * (DRAIN_EVERY + 1) {
            if spinner.spin(None, always(&mut calls)) != Ok(Some(())) {
                spinner.drained();
                blocked.push(i);
            }
        }
        assert_eq!(blocked, [DRAIN_EVERY + 1, 2 * (DRAIN_EVERY + 1)]);
        assert_eq!(calls, 2 * DRAIN_EVERY, "no spin before blocking");
    }

    #[test]
    fn a_spinner_counts_only_what_it_found() {
        let mut calls = 0;
        let mut blocking = Spinner::new(WaitMode::Blocking);
        assert_eq!(blocking.spin(None, always(&mut calls)), Ok(None));
        let mut limited = Spinner::new(WaitMode::BusyPoll);
        assert_eq!(
            limited.spin(Some(Duration::ZERO), always(&mut calls)),
            Ok(None)
        );
        assert_eq!(calls, 0, "a zero spin does not look");
        let mut spinner = Spinner::new(WaitMode::SpinThenBlock(Duration::from_micros(10)));
        for _ in 0..2 * DRAIN_EVERY {
            assert_eq!(spinner.spin(None, || Ok::<Option<()>, ()>(None)), Ok(None));
            assert_eq!(spinner.spin(None, || Err::<Option<()>, _>(7)), Err(7));
        }
        assert!(!spinner.drain_due(), "nothing found, nothing to drain");
    }

    #[test]
    fn wait_modes_parse_and_print() {
        assert_eq!("blocking".parse(), Ok(WaitMode::Blocking));
        assert_eq!("busy-poll".parse(), Ok(WaitMode::BusyPoll));
        assert_eq!(
            "spin-then-block".parse(),
            Ok(WaitMode::SpinThenBlock(DEFAULT_SPIN))
        );
        let m: WaitMode = "spin-then-block=50us".parse().unwrap();
        assert_eq!(m, WaitMode::SpinThenBlock(Duration::from_micros(50)));
        assert_eq!(m.to_string(), "spin-then-block=50us");
        assert_eq!(m.to_string().parse(), Ok(m));
        for bad in [
            "spin",
            "spin-then-block=",
            "spin-then-block=0us",
            "spin-then-block=5",
            "spin-then-block=2s",
            "spin-then-block=-1us",
        ] {
            assert!(bad.parse::<WaitMode>().is_err(), "{bad}");
        }
        assert_eq!(WaitMode::Blocking.spin(), Duration::ZERO);
    }

    #[test]
    fn spinning_stops_at_data_or_after_its_time() {
        let mut n = 0;
        let found = spin_until(Duration::from_secs(5), || {
            n += 1;
            Ok::<_, ()>((n == 3).then_some(n))
        })
        .unwrap();
        assert_eq!(found, Some(3));
        let none: Option<()> = spin_until(Duration::from_micros(10), || Ok::<_, ()>(None)).unwrap();
        assert_eq!(none, None);
        let zero: Option<u8> = spin_until(Duration::ZERO, || Ok::<_, ()>(Some(1))).unwrap();
        assert_eq!(zero, None);
    }
}
