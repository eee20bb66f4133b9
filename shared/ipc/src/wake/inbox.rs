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

use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;

use super::path::{Inbox, InboxService};
use super::watcher::{Watched, Watcher};
use crate::os::Attachment;
use crate::{IpcError, Listener, RunWaitSet, Transport, Wake};

pub use super::RECHECK;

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
                shared::limits::echo(s)
            )),
        }
    }
}

/// What can be drained: an iceoryx2 listener of the socket path, or an
/// [`Inbox`] of either path.
pub trait Drain {
    /// One non-blocking pass over the pending event ids; how many.
    fn try_wait_ids(&self, on_event: &mut dyn FnMut(EventId)) -> Result<u64, IpcError>;
}

impl Drain for Listener {
    fn try_wait_ids(&self, on_event: &mut dyn FnMut(EventId)) -> Result<u64, IpcError> {
        self.try_wait(|activation| on_event(activation.id))
            .map_err(|e| IpcError::from_iox("draining the inbox", e))
    }
}

impl Drain for Inbox {
    fn try_wait_ids(&self, on_event: &mut dyn FnMut(EventId)) -> Result<u64, IpcError> {
        self.try_wait(on_event)
    }
}

/// Drains `listener` ([`DrainMode::UntilEmpty`]), calling `on_event` for
/// every event id. Returns the activations found.
pub fn drain(listener: &impl Drain, on_event: impl FnMut(EventId)) -> Result<u64, IpcError> {
    drain_with(listener, DrainMode::UntilEmpty, on_event)
}

/// Drains `listener` as `mode` says.
pub fn drain_with(
    listener: &impl Drain,
    mode: DrainMode,
    mut on_event: impl FnMut(EventId),
) -> Result<u64, IpcError> {
    let mut total = 0;
    for _ in 0..MAX_DRAIN_PASSES {
        let found = listener.try_wait_ids(&mut on_event)?;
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
    /// SIGCONT), or a semaphore wait returned with nothing (a stale
    /// "notified" state, reset by that return): no wake-up was due, none was
    /// lost.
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
    mut on_fired: impl FnMut(WaitSetAttachmentId<crate::Transport>),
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

/// How one wait of a [`Waiter`] ended, and whether a watched descriptor
/// (Ctrl-C, a pidfd) may have fired: the caller then looks at them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Woke {
    /// How the wait ended.
    pub waited: Waited,
    /// A watched descriptor fired (the caller checks which).
    pub watched: bool,
    /// The wait drained the inbox as it woke (the semaphore path): events
    /// the caller's drain finds afterwards came after the wait ended.
    pub drained: bool,
}

/// A process's one place to block: its inbox and the descriptors it
/// watches, on the run's wake-up path ([`crate::WakePath`]). On the socket
/// path a WaitSet holds them all; on the semaphore path the thread blocks on
/// the inbox itself and a [`Watcher`] thread rings it for the descriptors
/// and the timers. Either way no wait lasts longer than [`RECHECK`].
pub struct Waiter<'w> {
    kind: WaiterKind<'w>,
}

enum WaiterKind<'w> {
    Socket {
        waitset: &'w RunWaitSet,
        inbox: iceoryx2::waitset::WaitSetGuard<'w, 'w, Transport>,
    },
    Semaphore {
        listener: &'w iceoryx2::port::listener::Listener<super::path::SemService>,
        watcher: Watcher,
    },
}

/// A descriptor watched by a [`Waiter`]; unwatched on drop.
pub enum Watching<'w, 'a> {
    /// Attached to the WaitSet.
    Socket(iceoryx2::waitset::WaitSetGuard<'w, 'a, Transport>),
    /// Watched by the watcher thread.
    Semaphore(Watched),
}

impl<'w> Waiter<'w> {
    /// Blocks on `inbox` (a listener of `service`); `waitset` is used on the
    /// socket path only.
    pub fn new(
        waitset: &'w RunWaitSet,
        inbox: &'w Inbox,
        service: &InboxService,
    ) -> Result<Waiter<'w>, IpcError> {
        let kind = match (inbox, service) {
            (Inbox::Socket(listener), _) => WaiterKind::Socket {
                waitset,
                inbox: waitset
                    .attach_notification(listener)
                    .map_err(|e| IpcError::from_iox("attaching the inbox", e))?,
            },
            (Inbox::Semaphore(listener), InboxService::Semaphore(s)) => {
                let bell = s
                    .notifier_builder()
                    .create()
                    .map_err(|e| IpcError::from_iox("creating the watcher's notifier", e))?;
                let watcher = Watcher::spawn(bell)
                    .map_err(|e| IpcError::new(format!("starting the wake-up watcher: {e}")))?;
                WaiterKind::Semaphore { listener, watcher }
            }
            (Inbox::Semaphore(_), InboxService::Socket(_)) => {
                return Err(IpcError::new(
                    "a semaphore inbox with a socket service (a bug)".to_string(),
                ));
            }
        };
        Ok(Waiter { kind })
    }

    /// Watches `attachment` as long as the returned guard lives.
    pub fn watch<'a>(&self, attachment: &'a Attachment) -> Result<Watching<'w, 'a>, IpcError> {
        match &self.kind {
            WaiterKind::Socket { waitset, .. } => waitset
                .attach_notification(attachment)
                .map(Watching::Socket)
                .map_err(|e| IpcError::from_iox("attaching a descriptor to the WaitSet", e)),
            WaiterKind::Semaphore { watcher, .. } => watcher
                .watch(attachment.fd())
                .map(Watching::Semaphore)
                .map_err(|e| IpcError::new(format!("watching a descriptor: {e}"))),
        }
    }

    /// Blocks until the inbox is rung, a watched descriptor fires,
    /// `timeout` passes or [`RECHECK`] passes, whichever is first. Whatever
    /// it returns, the caller drains and re-checks its sources.
    pub fn wait(&self, timeout: Option<Duration>) -> Result<Woke, IpcError> {
        self.wait_with(timeout, |_| {})
    }

    /// [`Waiter::wait`], calling `on_event` for every peer's event id the
    /// wait itself consumed (the semaphore path drains as it wakes; the
    /// socket path leaves them all to the caller's drain).
    pub fn wait_with(
        &self,
        timeout: Option<Duration>,
        mut on_event: impl FnMut(EventId),
    ) -> Result<Woke, IpcError> {
        match &self.kind {
            WaiterKind::Socket { waitset, inbox } => {
                let mut watched = false;
                let waited = wait_bounded(waitset, timeout, |id| {
                    if !id.has_event_from(inbox) {
                        watched = true;
                    }
                })?;
                Ok(Woke {
                    waited,
                    watched,
                    drained: false,
                })
            }
            WaiterKind::Semaphore { listener, watcher } => {
                let timeout = timeout.map_or(RECHECK, |t| t.min(RECHECK));
                let end = Instant::now() + timeout;
                let mut asked = timeout < RECHECK;
                if asked {
                    watcher.wake_at(end);
                }
                let (mut rung, mut watched) = (false, false);
                watcher.begin_wait();
                // The watcher ticks on its own clock, not this wait's, and a
                // tick rung while this thread was busy is still pending when
                // it comes to wait: a tick before `end` is no timeout (work
                // found then would be counted as a lost wake-up when its
                // sender was merely between its send and its ring). Wait on
                // until `end`, which the watcher is asked to ring.
                let result = loop {
                    let mut tick = false;
                    let result = listener.blocking_wait(|activation| {
                        if activation.id == Wake::Tick.id() {
                            tick = true;
                        } else if activation.id == Wake::Watched.id() {
                            watched = true;
                        } else {
                            rung = true;
                            on_event(activation.id);
                        }
                    });
                    match result {
                        Ok(_) if rung || watched => break Ok(Waited::Woken),
                        Ok(_) if tick && Instant::now() < end => {
                            watcher.wake_at(end);
                            asked = true;
                        }
                        Ok(_) if tick => break Ok(Waited::TimedOut),
                        Ok(_) => break Ok(Waited::Interrupted),
                        Err(iceoryx2::port::listener::ListenerWaitError::InterruptSignal) => {
                            break Ok(Waited::Interrupted);
                        }
                        Err(e) => break Err(IpcError::from_iox("waiting on the inbox", e)),
                    }
                };
                watcher.end_wait();
                if asked {
                    watcher.cancel_wake();
                }
                Ok(Woke {
                    waited: result?,
                    watched,
                    drained: true,
                })
            }
        }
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
    /// with events pending or work ready lost its wake-up; but where the
    /// wait drained the inbox as it woke ([`Woke::drained`]), events found
    /// afterwards came after it (with their work): only work ready without
    /// any event shows a lost one. Returns whether this one was lost.
    pub fn record(&mut self, woke: Woke, events: u64, ready: bool) -> bool {
        if woke.waited != Waited::TimedOut {
            return false;
        }
        self.timeouts += 1;
        let lost = if woke.drained {
            ready && events == 0
        } else {
            events > 0 || ready
        };
        if lost {
            self.lost_wakeups_recovered += 1;
        }
        lost
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wake::watcher::Watcher;
    use crate::{Capacity, Inbox, InboxService, Namespace, Open, Role, WakePath, Wakes};

    /// Removes a test namespace's last file, also when the test panics
    /// (bound first, dropped after the nodes).
    struct Leftovers(Namespace);

    impl Drop for Leftovers {
        fn drop(&mut self) {
            crate::remove_run_leftovers(&self.0);
        }
    }

    /// A namespace of its own for test `tag`, on the semaphore path: its
    /// guard, a node and its wake-ups.
    fn semaphore_run(tag: &str) -> (Leftovers, crate::RunNode, Wakes) {
        let namespace = Namespace::new(&format!("t-{tag}-{}", std::process::id())).unwrap();
        let leftovers = Leftovers(namespace.clone());
        let config = crate::config(&namespace, Role::Orchestrator).unwrap();
        let node = crate::node(&config, "test").unwrap();
        let wakes = Wakes::new(WakePath::Semaphore, &config, "test").unwrap();
        (leftovers, node, wakes)
    }

    /// The semaphore path's waiter on a robot inbox of a namespace of its
    /// own; `body` gets the waiter and a bell of the inbox.
    fn with_semaphore_waiter(tag: &str, body: impl FnOnce(&Waiter<'_>, &crate::Bell)) {
        let (_leftovers, node, wakes) = semaphore_run(tag);
        let capacity = Capacity::new(1).unwrap();
        let service = wakes.robot_inbox(&node, capacity, Open::Create).unwrap();
        let inbox = service.listener().unwrap();
        let bell = service.bell().unwrap();
        let waitset = crate::waitset().unwrap();
        let waiter = Waiter::new(&waitset, &inbox, &service).unwrap();
        body(&waiter, &bell);
    }

    #[test]
    fn a_tick_rung_while_busy_does_not_end_the_next_wait_early() {
        with_semaphore_waiter("tick", |waiter, _| {
            // Busy for more than a tick: the watcher's tick is pending when
            // the wait begins (it used to end the wait at once, as a
            // timeout: a lost wake-up counted whenever work was there).
            for timeout in [Some(RECHECK / 2), None] {
                std::thread::sleep(RECHECK + RECHECK / 2);
                let started = Instant::now();
                let woke = waiter.wait(timeout).unwrap();
                let waited = started.elapsed();
                assert_eq!(woke.waited, Waited::TimedOut, "{timeout:?}");
                assert!(!woke.watched);
                let asked = timeout.unwrap_or(RECHECK);
                assert!(waited >= asked, "{timeout:?}: {waited:?}");
                assert!(waited < asked + RECHECK, "{timeout:?}: {waited:?}");
            }
        });
    }

    // Every ring lost, as when iceoryx2's notification state is stuck
    // "notified" (the watcher's module doc): here the watcher rings another
    // inbox, so no ring reaches this one. The wait still ends: the watcher
    // interrupts it. (Without the interruption it blocks for ever: the test
    // then rings the inbox itself after 5 s, to fail rather than hang.)
    #[test]
    fn a_wait_whose_wake_ups_are_all_lost_is_interrupted() {
        let (_leftovers, node, wakes) = semaphore_run("lost");
        let capacity = Capacity::new(1).unwrap();
        let service = wakes.robot_inbox(&node, capacity, Open::Create).unwrap();
        let elsewhere = wakes
            .orchestrator_inbox(&node, capacity, Open::Create)
            .unwrap();
        let inbox = service.listener().unwrap();
        let rescue = service.bell().unwrap();
        let (Inbox::Semaphore(listener), InboxService::Semaphore(other)) = (&inbox, &elsewhere)
        else {
            panic!("not the semaphore path");
        };
        let bell = other.notifier_builder().create().unwrap();
        let (done, ended) = std::sync::mpsc::channel();
        std::thread::scope(|scope| {
            scope.spawn(move || {
                let waiter = Waiter {
                    kind: WaiterKind::Semaphore {
                        listener,
                        watcher: Watcher::spawn(bell).unwrap(),
                    },
                };
                let started = Instant::now();
                let woke = waiter.wait(None);
                let _ = done.send((woke, started.elapsed()));
            });
            let result = ended.recv_timeout(Duration::from_secs(5));
            if result.is_err() {
                rescue.ring(Wake::Reply).unwrap();
            }
            let (woke, took) = result.expect("the wait never ended");
            assert_eq!(woke.unwrap().waited, Waited::Interrupted);
            // A tick lost at RECHECK, the check after STUCK_AFTER more.
            assert!(took < Duration::from_secs(2), "{took:?}");
        });
    }

    #[test]
    fn a_ring_ends_a_semaphore_wait() {
        with_semaphore_waiter("ring", |waiter, bell| {
            std::thread::sleep(RECHECK + RECHECK / 2);
            bell.ring(Wake::Reply).unwrap();
            let mut ids = Vec::new();
            let woke = waiter.wait_with(None, |id| ids.push(id)).unwrap();
            assert_eq!(woke.waited, Waited::Woken);
            assert_eq!(ids, [Wake::Reply.id()]);
        });
    }

    #[test]
    fn a_timed_out_wait_with_work_is_a_lost_wake_up() {
        let socket = |waited| Woke {
            waited,
            watched: false,
            drained: false,
        };
        let mut stats = WakeStats::default();
        assert!(
            !stats.record(socket(Waited::Woken), 3, true),
            "a wake-up that came"
        );
        assert!(
            !stats.record(socket(Waited::Interrupted), 1, true),
            "a signal (SIGSTOP/SIGCONT)"
        );
        assert!(
            !stats.record(socket(Waited::TimedOut), 0, false),
            "an idle timeout"
        );
        assert!(
            stats.record(socket(Waited::TimedOut), 1, false),
            "events pending"
        );
        assert!(
            stats.record(socket(Waited::TimedOut), 0, true),
            "a request waiting"
        );
        assert_eq!(
            stats,
            WakeStats {
                timeouts: 3,
                lost_wakeups_recovered: 2
            }
        );
    }

    // The semaphore path drains as it wakes: a tick that ends the wait just
    // before a request and its wake-up arrive is no lost wake-up; a request
    // waiting without any wake-up is.
    #[test]
    fn after_a_draining_wait_only_work_without_its_wake_up_is_lost() {
        let tick = Woke {
            waited: Waited::TimedOut,
            watched: false,
            drained: true,
        };
        let mut stats = WakeStats::default();
        assert!(
            !stats.record(tick, 1, true),
            "the request came after the tick"
        );
        assert!(
            !stats.record(tick, 2, false),
            "wake-ups came after the tick"
        );
        assert!(!stats.record(tick, 0, false), "an idle tick");
        assert!(stats.record(tick, 0, true), "a request without its wake-up");
        assert_eq!(
            stats,
            WakeStats {
                timeouts: 4,
                lost_wakeups_recovered: 1
            }
        );
    }
}
