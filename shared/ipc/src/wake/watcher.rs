//! The watcher thread of the semaphore path ([`super::path`]): a process
//! that blocks on its one semaphore inbox still has to notice Ctrl-C, the
//! death of a process it watches, and its own timers. The watcher blocks in
//! an epoll set of duplicates of those descriptors (edge-triggered: each
//! readiness rings once) and rings the process's own inbox: [`Wake::Watched`]
//! when a descriptor fired, [`Wake::Tick`] every [`RECHECK`] and at the
//! deadline the waiting thread asked for ([`Watcher::wake_at`]). The waiting
//! thread then looks at its sources itself, as after any wake-up.
//!
//! So no wait of the process lasts longer than [`RECHECK`], as on the
//! socket path, and the hot path (a peer's notification) stays one futex
//! wake.
//!
//! Those rings go through iceoryx2's notification state, which a race can
//! leave "notified" while the listener sleeps on an empty semaphore
//! (iceoryx2-cal 0.10 `event/common.rs`: a notifier preempted between its
//! `sem_post` and its pending-to-notified exchange while the listener drains
//! and goes back to sleep); every later notifier then skips its post, the
//! watcher's included, and the wait would never end. So the watcher also
//! checks that a wait ends after a tick: one still going [`STUCK_AFTER`]
//! after a tick rung during it is interrupted with a signal ([`KICK`], a
//! no-op handler without `SA_RESTART`: `sem_wait` fails with `EINTR`), and
//! the waiting thread's next drain, which takes iceoryx2's "notified" fast
//! path, resets the state.

use std::io;
use std::mem::MaybeUninit;
use std::os::fd::{AsFd, BorrowedFd, OwnedFd};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use rustix::event::epoll;

use super::RECHECK;
use super::path::SemService;
use crate::Wake;

/// The semaphore notifier the watcher rings (its ports may move threads).
type SemNotifier = iceoryx2::port::notifier::Notifier<SemService>;

/// The epoll key of the watcher's own control eventfd.
const CONTROL: u64 = u64::MAX;

/// How long a wait may go on after a tick rung during it before it counts
/// as stuck (a wait lasts at most [`RECHECK`]; the rest is room for a
/// loaded machine's scheduling).
pub const STUCK_AFTER: Duration = Duration::from_millis(150);

/// The signal that interrupts a stuck wait: its default action is to ignore
/// it, so a stray one elsewhere does no harm.
const KICK: i32 = libc::SIGURG;

/// When the watcher sleeps until, and what the waiting thread asked for.
#[derive(Debug)]
struct Timers {
    /// The waiting thread's deadline, if it has one shorter than a tick.
    wake_at: Option<Instant>,
    /// The end of the watcher's current `epoll_wait`.
    sleeping_until: Instant,
    /// The thread waiting on the inbox now, if one is.
    waiting: Option<rustix::thread::Pid>,
    /// Counts the waits ([`Watcher::begin_wait`]).
    wait: u64,
    /// The first tick rung during wait `.0`, at `.1`.
    ticked: Option<(u64, Instant)>,
}

#[derive(Debug)]
struct Shared {
    epoll: OwnedFd,
    control: OwnedFd,
    stop: AtomicBool,
    timers: Mutex<Timers>,
}

impl Shared {
    /// Interrupts the watcher's `epoll_wait`.
    fn poke(&self) {
        let _ = rustix::io::write(&self.control, &1u64.to_ne_bytes());
    }

    fn timers(&self) -> std::sync::MutexGuard<'_, Timers> {
        // A panic while holding the lock leaves plain data: go on with it.
        self.timers.lock().unwrap_or_else(|p| p.into_inner())
    }
}

/// The watcher thread; stopped and joined on drop.
#[derive(Debug)]
pub struct Watcher {
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
}

impl Watcher {
    /// Starts the watcher; it rings `bell` (a notifier of the process's own
    /// inbox).
    pub fn spawn(bell: SemNotifier) -> io::Result<Watcher> {
        use rustix::event::EventfdFlags;
        let epoll = epoll::create(epoll::CreateFlags::CLOEXEC)?;
        let control = rustix::event::eventfd(0, EventfdFlags::CLOEXEC | EventfdFlags::NONBLOCK)?;
        epoll::add(
            &epoll,
            &control,
            epoll::EventData::new_u64(CONTROL),
            epoll::EventFlags::IN,
        )?;
        let shared = Arc::new(Shared {
            epoll,
            control,
            stop: AtomicBool::new(false),
            timers: Mutex::new(Timers {
                wake_at: None,
                sleeping_until: Instant::now(),
                waiting: None,
                wait: 0,
                ticked: None,
            }),
        });
        install_kick_handler()?;
        let inner = shared.clone();
        let thread = std::thread::Builder::new()
            .name("wake-watcher".into())
            .spawn(move || watch_loop(&inner, &bell))?;
        Ok(Watcher {
            shared,
            thread: Some(thread),
        })
    }

    /// Watches `fd` (a duplicate of it, removed when the returned guard
    /// drops): its next readiness rings [`Wake::Watched`].
    pub fn watch(&self, fd: BorrowedFd<'_>) -> io::Result<Watched> {
        let own = rustix::io::fcntl_dupfd_cloexec(fd, 0)?;
        epoll::add(
            &self.shared.epoll,
            &own,
            epoll::EventData::new_u64(0),
            epoll::EventFlags::IN | epoll::EventFlags::ET,
        )?;
        Ok(Watched {
            fd: own,
            shared: self.shared.clone(),
        })
    }

    /// Rings [`Wake::Tick`] at `at` (if that is before the next tick);
    /// replaces an earlier request.
    pub fn wake_at(&self, at: Instant) {
        let mut timers = self.shared.timers();
        timers.wake_at = Some(at);
        if at < timers.sleeping_until {
            drop(timers);
            self.shared.poke();
        }
    }

    /// Cancels the [`Watcher::wake_at`] request (the wait ended earlier).
    pub fn cancel_wake(&self) {
        self.shared.timers().wake_at = None;
    }

    /// The calling thread starts a wait on the inbox (watched for ending
    /// after a tick).
    pub fn begin_wait(&self) {
        let mut timers = self.shared.timers();
        timers.waiting = Some(rustix::thread::gettid());
        timers.wait = timers.wait.wrapping_add(1);
    }

    /// The wait of [`Watcher::begin_wait`] ended.
    pub fn end_wait(&self) {
        self.shared.timers().waiting = None;
    }
}

/// The no-op handler of [`KICK`]: its only effect is that the interrupted
/// `sem_wait` returns `EINTR`.
extern "C" fn on_kick(_: libc::c_int) {}

/// Installs [`on_kick`] for [`KICK`], once per process, without
/// `SA_RESTART` (`sem_wait` is never restarted anyway, signal(7)).
fn install_kick_handler() -> io::Result<()> {
    static INSTALLED: std::sync::OnceLock<i32> = std::sync::OnceLock::new();
    let result = *INSTALLED.get_or_init(|| {
        // SAFETY: a zeroed sigaction is a valid "no flags, empty mask"
        // value; the handler is an `extern "C"` function that does nothing
        // (async-signal-safe); sigaction is given valid pointers.
        unsafe {
            let mut action: libc::sigaction = std::mem::zeroed();
            action.sa_sigaction = on_kick as extern "C" fn(libc::c_int) as libc::sighandler_t;
            libc::sigemptyset(&mut action.sa_mask);
            libc::sigaction(KICK, &action, std::ptr::null_mut())
        }
    });
    if result == 0 {
        Ok(())
    } else {
        Err(io::Error::other(
            "installing the wake-up watcher's signal handler failed",
        ))
    }
}

/// Interrupts the wait of thread `tid` of this process with [`KICK`].
fn kick(tid: rustix::thread::Pid) {
    // SAFETY: tgkill takes two ids and a signal number; at worst the thread
    // has ended and the call fails.
    unsafe {
        libc::syscall(
            libc::SYS_tgkill,
            libc::getpid(),
            tid.as_raw_nonzero().get(),
            KICK,
        )
    };
}

impl Drop for Watcher {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::SeqCst);
        self.shared.poke();
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

/// A descriptor the watcher watches; unwatched on drop.
#[derive(Debug)]
pub struct Watched {
    fd: OwnedFd,
    shared: Arc<Shared>,
}

impl Drop for Watched {
    fn drop(&mut self) {
        // Closing the duplicate removes it too; the delete makes it prompt.
        let _ = epoll::delete(&self.shared.epoll, self.fd.as_fd());
    }
}

/// The watcher's loop: sleep in epoll until a descriptor, the next tick or
/// the requested deadline; ring accordingly.
fn watch_loop(shared: &Shared, bell: &SemNotifier) {
    let mut next_tick = Instant::now() + RECHECK;
    let mut events = [MaybeUninit::<epoll::Event>::uninit(); 16];
    let mut warned = false;
    let mut ring = |wake: Wake| {
        if let Err(e) = bell.notify_with_custom_event_id(wake.id())
            && !warned
        {
            warned = true;
            log::warn!("wake-up watcher: cannot ring the inbox: {e:?}");
        }
    };
    while !shared.stop.load(Ordering::SeqCst) {
        let until = {
            let mut timers = shared.timers();
            let until = timers.wake_at.map_or(next_tick, |w| w.min(next_tick));
            timers.sleeping_until = until;
            until
        };
        let timeout = timespec(until.saturating_duration_since(Instant::now()));
        let mut watched = false;
        match epoll::wait(&shared.epoll, &mut events, Some(&timeout)) {
            Ok((ready, _)) => {
                for event in ready.iter() {
                    if event.data.u64() == CONTROL {
                        let mut counter = [0u8; 8];
                        let _ = rustix::io::read(&shared.control, &mut counter);
                    } else {
                        watched = true;
                    }
                }
            }
            Err(rustix::io::Errno::INTR) => {}
            Err(e) => {
                log::error!("wake-up watcher: epoll_wait failed ({e}); ticking only");
                std::thread::sleep(RECHECK);
                watched = true;
            }
        }
        if shared.stop.load(Ordering::SeqCst) {
            return;
        }
        if watched {
            ring(Wake::Watched);
        }
        let now = Instant::now();
        let mut tick = false;
        if now >= next_tick {
            tick = true;
            next_tick = now + RECHECK;
        }
        {
            let mut timers = shared.timers();
            if timers.wake_at.is_some_and(|w| now >= w) {
                timers.wake_at = None;
                tick = true;
            }
        }
        if tick {
            ring(Wake::Tick);
        }
        check_stuck(shared, now, tick);
    }
}

/// Records the first tick rung during the current wait, and interrupts a
/// wait still going [`STUCK_AFTER`] after it (its wake-ups are being
/// skipped: the module's doc).
fn check_stuck(shared: &Shared, now: Instant, ticked: bool) {
    let mut timers = shared.timers();
    let Some(tid) = timers.waiting else {
        timers.ticked = None;
        return;
    };
    let wait = timers.wait;
    match timers.ticked {
        Some((w, at)) if w == wait => {
            if now.saturating_duration_since(at) >= STUCK_AFTER {
                timers.ticked = None;
                drop(timers);
                log::debug!(
                    "wake-up watcher: a wait went on {:.0} ms after a tick; interrupting it",
                    now.saturating_duration_since(at).as_secs_f64() * 1e3
                );
                kick(tid);
            }
        }
        _ if ticked => timers.ticked = Some((wait, now)),
        _ => timers.ticked = None,
    }
}

fn timespec(d: Duration) -> rustix::event::Timespec {
    rustix::event::Timespec {
        tv_sec: i64::try_from(d.as_secs()).unwrap_or(i64::MAX),
        tv_nsec: i64::from(d.subsec_nanos()),
    }
}
