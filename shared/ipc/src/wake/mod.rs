//! How the processes of a run wake each other, in four parts:
//!
//! - [`path`]: the wake-up path (`--wake`): the inbox services of either
//!   path ([`path::Wakes`]), an inbox's listener and its notifier
//!   ([`path::Inbox`], [`path::Bell`]), the semaphore path's service type;
//! - [`inbox`]: waiting on an inbox without trusting any single wake-up to
//!   arrive: a process's one place to block ([`inbox::Waiter`]), drains
//!   until empty, waits bounded by [`inbox::RECHECK`], lost wake-ups counted;
//! - [`mode`]: how a receive path waits (`--wait`: blocking, busy-poll or
//!   spin-then-block) and the durations of the command line;
//! - [`watcher`]: the semaphore path's watcher thread, which turns Ctrl-C,
//!   deaths and timers into rings of the process's own inbox.

use std::time::Duration;

/// The longest a process blocks before it re-checks its sources itself (a
/// lost wake-up costs at most this): the bound of every wait ([`inbox`]) and
/// the watcher's tick ([`watcher`]).
pub const RECHECK: Duration = Duration::from_millis(100);

pub mod inbox;
pub mod mode;
pub mod path;
pub mod watcher;
