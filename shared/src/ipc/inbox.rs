//! Waiting on an inbox without trusting any single wake-up to arrive.
//!
//! iceoryx2 0.10's IPC event keeps a `notification_state` (idle, pending,
//! notified) beside the listener's Unix datagram socket, and a notifier skips
//! its datagram while the state says "notified". The listener's drain first
//! swaps "notified" back to "idle" and only then empties the socket: a
//! notifier that completes a whole notification in between has its datagram
//! eaten by the drain, the state stays "notified" with an empty socket, every
//! later notification skips its syscall, and a WaitSet (epoll on the socket)
//! never wakes again (`iceoryx2-cal` 0.10.0, `src/event/common.rs`, `notify`
//! and `drain_events`; `orchestrator bench --wakeups` reproduces it). The
//! listener's own blocking wait looks at the state before it sleeps; a
//! WaitSet cannot.
//!
//! So every process of a run follows two rules here:
//! - [`drain`] repeats `try_wait` until a pass finds nothing: a notification
//!   that completes inside a pass leaves its activation for the next pass,
//!   which also resets the state, so the common race heals at once;
//! - no wait blocks longer than [`RECHECK`]: after a timeout the caller looks
//!   at its sources itself, and work found then is a lost wake-up, recovered
//!   and counted ([`WakeStats`]), never hidden. A notifier delayed between
//!   its activation and its datagram can still leave the state stuck past a
//!   drain; the bounded wait caps what that costs.

use std::time::Duration;

use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;

use super::{IpcError, Listener, RunWaitSet};

/// The longest a process blocks before it re-checks its sources itself
/// (a lost wake-up costs at most this).
pub const RECHECK: Duration = Duration::from_millis(100);

/// Most `try_wait` passes of one [`drain`]: notifiers that keep notifying
/// cannot hold a drain for ever (the caller serves, then drains again).
pub const MAX_DRAIN_PASSES: u32 = 16;

/// How an inbox is drained after a wake-up.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DrainMode {
    /// One `try_wait` (iceoryx2's own examples; loses wake-ups, see the
    /// module docs). Only for reproducing the race.
    Once,
    /// `try_wait` until a pass finds nothing (the default).
    UntilEmpty,
}

impl std::str::FromStr for DrainMode {
    type Err = String;

    /// `once` or `until-empty` (`--inbox-drain`, `bench --drain`).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "once" => Ok(DrainMode::Once),
            "until-empty" => Ok(DrainMode::UntilEmpty),
            _ => Err(format!(
                "unknown drain '{}': use once or until-empty",
                crate::limits::echo(s)
            )),
        }
    }
}

/// Drains `listener` ([`DrainMode::UntilEmpty`]), calling `on_event` for
/// every event id. Returns the activations found.
pub fn drain(listener: &Listener, on_event: impl FnMut(EventId)) -> Result<u64, IpcError> {
    drain_with(listener, DrainMode::UntilEmpty, on_event)
}

/// Drains `listener` as `mode` says.
pub fn drain_with(
    listener: &Listener,
    mode: DrainMode,
    mut on_event: impl FnMut(EventId),
) -> Result<u64, IpcError> {
    let mut total = 0;
    for _ in 0..MAX_DRAIN_PASSES {
        let found = listener
            .try_wait(|activation| on_event(activation.id))
            .map_err(|e| IpcError::from_iox("draining the inbox", e))?;
        total += found;
        if found == 0 || mode == DrainMode::Once {
            break;
        }
    }
    Ok(total)
}

/// How a bounded wait ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Waited {
    /// An attachment fired.
    Woken,
    /// The timeout (or [`RECHECK`]) passed with nothing fired.
    TimedOut,
    /// A signal interrupted the wait (EINTR; also after SIGSTOP and
    /// SIGCONT): no wake-up was due, none was lost.
    Interrupted,
}

impl Waited {
    /// Whether an attachment fired.
    pub fn woken(self) -> bool {
        self == Waited::Woken
    }
}

/// Blocks in `waitset` until an attachment fires, `timeout` passes or
/// [`RECHECK`] passes, whichever is first, calling `on_fired` for every
/// attachment that fired. Whatever it returns, the caller drains and
/// re-checks its sources.
pub fn wait_bounded(
    waitset: &RunWaitSet,
    timeout: Option<Duration>,
    mut on_fired: impl FnMut(WaitSetAttachmentId<super::Transport>),
) -> Result<Waited, IpcError> {
    let timeout = timeout.map_or(RECHECK, |t| t.min(RECHECK));
    let mut fired = false;
    let result = waitset.wait_and_process_once_with_timeout(
        |id| {
            fired = true;
            on_fired(id);
            CallbackProgression::Continue
        },
        timeout,
    );
    match result {
        _ if fired => Ok(Waited::Woken),
        Ok(WaitSetRunResult::AllEventsHandled | WaitSetRunResult::StopRequest) => {
            Ok(Waited::TimedOut)
        }
        Ok(WaitSetRunResult::Interrupt | WaitSetRunResult::TerminationRequest) => {
            Ok(Waited::Interrupted)
        }
        Err(e) => Err(IpcError::from_iox("waiting in the WaitSet", e)),
    }
}

/// What one process's waits saw.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct WakeStats {
    /// Waits that ended without a wake-up ([`RECHECK`] or a timer).
    pub timeouts: u64,
    /// Timed-out waits after which work was waiting all the same: the
    /// wake-up was lost, and recovered by the re-check.
    pub lost_wakeups_recovered: u64,
}

impl WakeStats {
    /// Records the end of one wait: how it ended, whether the drain after it
    /// found `events`, and whether work was `ready`. A wait that timed out
    /// with events pending or work ready lost its wake-up. Returns whether
    /// this one was lost.
    pub fn record(&mut self, waited: Waited, events: u64, ready: bool) -> bool {
        if waited != Waited::TimedOut {
            return false;
        }
        self.timeouts += 1;
        let lost = events > 0 || ready;
        if lost {
            self.lost_wakeups_recovered += 1;
        }
        lost
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_timed_out_wait_with_work_is_a_lost_wake_up() {
        let mut stats = WakeStats::default();
        assert!(!stats.record(Waited::Woken, 3, true), "a wake-up that came");
        assert!(
            !stats.record(Waited::Interrupted, 1, true),
            "a signal (SIGSTOP/SIGCONT)"
        );
        assert!(!stats.record(Waited::TimedOut, 0, false), "an idle timeout");
        assert!(stats.record(Waited::TimedOut, 1, false), "events pending");
        assert!(stats.record(Waited::TimedOut, 0, true), "a request waiting");
        assert_eq!(
            stats,
            WakeStats {
                timeouts: 3,
                lost_wakeups_recovered: 2
            }
        );
    }
}
