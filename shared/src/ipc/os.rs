//! Linux plumbing that lets a process block in one iceoryx2 WaitSet and still
//! wake at once on Ctrl-C and on the death of another process, without
//! polling.
//!
//! - [`ShutdownSignal`]: an eventfd that a `ctrlc` handler (SIGINT, SIGTERM)
//!   writes; attached to the WaitSet, it wakes the main loop.
//! - [`PidWatch`]: a pidfd of one process; readable once it has exited.
//! - [`DeathWatch`]: an epoll set of many pidfds behind one descriptor, so a
//!   process can watch hundreds of peers with a single WaitSet attachment and
//!   add or drop peers while it waits.
//! - [`die_with_parent`]: `PR_SET_PDEATHSIG` for spawned children.
//! - [`stderr_line`] (and the [`log_line!`](crate::log_line) macro): one
//!   line to stderr in one `write`, so that the processes of a run sharing a
//!   terminal or pipe never interleave within a line.

use std::cell::RefCell;
use std::collections::HashMap;
use std::io;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use iceoryx2::prelude::{FileDescriptor, FileDescriptorBased, SynchronousMultiplexing};

/// Writes `message` and a newline to stderr in one `write_all` of one
/// buffer. `eprintln!` may issue several `write`s per line (stderr is
/// unbuffered), and the orchestrator, the robot and the UAVs share one
/// stderr: their pieces interleaved mid-line. A single `write` of at most
/// `PIPE_BUF` (4096) bytes to a pipe is atomic. Errors are ignored, as
/// `eprintln!` would panic on them instead.
pub fn stderr_line(message: std::fmt::Arguments<'_>) {
    use std::io::Write;
    let mut line = message.to_string();
    line.push('\n');
    let _ = io::stderr().lock().write_all(line.as_bytes());
}

/// `eprintln!` in one write ([`stderr_line`]): what every process of a run
/// logs with.
#[macro_export]
macro_rules! log_line {
    ($($arg:tt)*) => {
        $crate::ipc::os::stderr_line(::std::format_args!($($arg)*))
    };
}

/// An owned descriptor that a WaitSet can wait on.
#[derive(Debug)]
pub struct Attachment {
    fd: FileDescriptor,
}

impl FileDescriptorBased for Attachment {
    fn file_descriptor(&self) -> &FileDescriptor {
        &self.fd
    }
}

impl SynchronousMultiplexing for Attachment {}

impl Attachment {
    /// Takes ownership of `raw` (closed on drop).
    fn own(raw: i32, what: &str) -> io::Result<Attachment> {
        FileDescriptor::new(raw)
            .map(|fd| Attachment { fd })
            .ok_or_else(|| io::Error::other(format!("{what}: invalid file descriptor {raw}")))
    }

    fn raw(&self) -> i32 {
        // SAFETY: the descriptor stays owned by `self`; the value is only used
        // for read/epoll calls while `self` lives.
        unsafe { self.fd.native_handle() }
    }
}

/// Set when SIGINT or SIGTERM arrived; wakes a WaitSet through an eventfd.
#[derive(Debug)]
pub struct ShutdownSignal {
    attachment: Attachment,
    requested: Arc<AtomicBool>,
}

impl ShutdownSignal {
    /// Installs the process's SIGINT/SIGTERM handler (once per process).
    pub fn install() -> io::Result<ShutdownSignal> {
        // SAFETY: eventfd has no memory-safety preconditions.
        let raw = unsafe { libc::eventfd(0, libc::EFD_CLOEXEC | libc::EFD_NONBLOCK) };
        if raw < 0 {
            return Err(io::Error::last_os_error());
        }
        let attachment = Attachment::own(raw, "eventfd")?;
        let requested = Arc::new(AtomicBool::new(false));
        let flag = requested.clone();
        ctrlc::set_handler(move || {
            flag.store(true, Ordering::SeqCst);
            let one: u64 = 1;
            // SAFETY: writes 8 bytes from a live u64 to the eventfd, which
            // lives as long as the process (the handler never outlives it in
            // practice: the process exits first).
            unsafe { libc::write(raw, (&one as *const u64).cast(), 8) };
        })
        .map_err(|e| io::Error::other(format!("installing the Ctrl-C handler: {e}")))?;
        Ok(ShutdownSignal {
            attachment,
            requested,
        })
    }

    /// Whether a shutdown was requested.
    pub fn requested(&self) -> bool {
        self.requested.load(Ordering::SeqCst)
    }

    /// Resets the eventfd (the request itself stays set), so that a WaitSet
    /// that goes on waiting after a shutdown request (to let children exit,
    /// say) is not woken again and again by it.
    pub fn acknowledge(&self) {
        let mut counter: u64 = 0;
        // SAFETY: reads at most 8 bytes into a live u64 from our eventfd,
        // which is non-blocking.
        unsafe { libc::read(self.attachment.raw(), (&mut counter as *mut u64).cast(), 8) };
    }

    /// Requests a shutdown from inside the process.
    pub fn request(&self) {
        self.requested.store(true, Ordering::SeqCst);
    }

    /// What to attach to the WaitSet.
    pub fn attachment(&self) -> &Attachment {
        &self.attachment
    }
}

/// Opens a pidfd of `pid`.
fn pidfd_open(pid: u32) -> io::Result<i32> {
    let pid = libc::pid_t::try_from(pid)
        .map_err(|_| io::Error::other(format!("process id {pid} is out of range")))?;
    // SAFETY: the pidfd_open syscall takes a pid and flags and returns a new
    // descriptor or -1.
    let raw = unsafe { libc::syscall(libc::SYS_pidfd_open, pid, 0) };
    if raw < 0 {
        Err(io::Error::last_os_error())
    } else {
        i32::try_from(raw).map_err(|_| io::Error::other("pidfd out of range"))
    }
}

/// A pidfd: readable once process `pid` has exited.
#[derive(Debug)]
pub struct PidWatch {
    attachment: Attachment,
    pid: u32,
}

impl PidWatch {
    /// Watches `pid`. Fails if the process does not exist (already gone).
    pub fn new(pid: u32) -> io::Result<PidWatch> {
        let raw = pidfd_open(pid)?;
        Ok(PidWatch {
            attachment: Attachment::own(raw, "pidfd")?,
            pid,
        })
    }

    /// The watched process.
    pub fn pid(&self) -> u32 {
        self.pid
    }

    /// Whether the process has exited (does not block).
    pub fn has_exited(&self) -> bool {
        poll_readable(self.attachment.raw())
    }

    /// What to attach to the WaitSet.
    pub fn attachment(&self) -> &Attachment {
        &self.attachment
    }
}

fn poll_readable(fd: i32) -> bool {
    let mut pfd = libc::pollfd {
        fd,
        events: libc::POLLIN,
        revents: 0,
    };
    // SAFETY: one valid pollfd, timeout 0.
    let n = unsafe { libc::poll(&mut pfd, 1, 0) };
    n > 0 && (pfd.revents & libc::POLLIN) != 0
}

/// Many pidfds behind one epoll descriptor: attach [`DeathWatch::attachment`]
/// to a WaitSet once, then [`watch`](DeathWatch::watch) and
/// [`forget`](DeathWatch::forget) processes freely.
#[derive(Debug)]
pub struct DeathWatch {
    epoll: Attachment,
    watched: RefCell<HashMap<u64, PidWatch>>,
}

impl DeathWatch {
    /// An empty watch.
    pub fn new() -> io::Result<DeathWatch> {
        // SAFETY: epoll_create1 has no memory-safety preconditions.
        let raw = unsafe { libc::epoll_create1(libc::EPOLL_CLOEXEC) };
        if raw < 0 {
            return Err(io::Error::last_os_error());
        }
        Ok(DeathWatch {
            epoll: Attachment::own(raw, "epoll")?,
            watched: RefCell::new(HashMap::new()),
        })
    }

    /// Watches process `pid` under `key` (e.g. a UAV id). Fails if the
    /// process is already gone.
    pub fn watch(&self, key: u64, pid: u32) -> io::Result<()> {
        self.forget(key);
        let w = PidWatch::new(pid)?;
        let mut ev = libc::epoll_event {
            events: libc::EPOLLIN as u32,
            u64: key,
        };
        // SAFETY: both descriptors are valid; `ev` is a valid epoll_event.
        let rc = unsafe {
            libc::epoll_ctl(
                self.epoll.raw(),
                libc::EPOLL_CTL_ADD,
                w.attachment.raw(),
                &mut ev,
            )
        };
        if rc < 0 {
            return Err(io::Error::last_os_error());
        }
        self.watched.borrow_mut().insert(key, w);
        Ok(())
    }

    /// Stops watching `key`.
    pub fn forget(&self, key: u64) {
        let removed = self.watched.borrow_mut().remove(&key);
        if let Some(w) = removed {
            // SAFETY: removing a registered descriptor; errors are harmless.
            unsafe {
                libc::epoll_ctl(
                    self.epoll.raw(),
                    libc::EPOLL_CTL_DEL,
                    w.attachment.raw(),
                    std::ptr::null_mut(),
                )
            };
        }
    }

    /// Whether `key` is being watched.
    pub fn is_watched(&self, key: u64) -> bool {
        self.watched.borrow().contains_key(&key)
    }

    /// The keys whose process has exited, in increasing order (does not
    /// block; the caller forgets them once handled).
    pub fn exited(&self) -> Vec<u64> {
        let mut keys: Vec<u64> = self
            .watched
            .borrow()
            .iter()
            .filter(|(_, w)| w.has_exited())
            .map(|(&k, _)| k)
            .collect();
        keys.sort_unstable();
        keys
    }

    /// Drains the epoll readiness (call after a wake-up).
    pub fn drain(&self) -> Vec<u64> {
        let mut events = [libc::epoll_event { events: 0, u64: 0 }; 64];
        let mut keys = Vec::new();
        loop {
            // SAFETY: `events` is a valid buffer of 64 entries; timeout 0.
            let n = unsafe { libc::epoll_wait(self.epoll.raw(), events.as_mut_ptr(), 64, 0) };
            if n <= 0 {
                break;
            }
            keys.extend(events[..n as usize].iter().map(|e| e.u64));
            if (n as usize) < events.len() {
                break;
            }
        }
        keys.sort_unstable();
        keys.dedup();
        keys
    }

    /// What to attach to the WaitSet.
    pub fn attachment(&self) -> &Attachment {
        &self.epoll
    }
}

/// Makes the calling process receive SIGTERM when its parent thread dies
/// (`PR_SET_PDEATHSIG`), and exit at once if the parent is already gone;
/// and keeps the parent's descriptors out of the child: every descriptor
/// above stderr is marked close-on-exec (iceoryx2 opens some without it, so
/// every robot and UAV used to hold the orchestrator's inbox socket). Call
/// it in a child between fork and exec (`CommandExt::pre_exec`), with
/// `parent` the pid of the spawning process.
///
/// # Safety
/// Must only be called where `pre_exec` closures may run: it calls only
/// async-signal-safe functions (`prctl`, `close_range`, `getppid`, `_exit`).
pub unsafe fn die_with_parent(parent: u32) -> io::Result<()> {
    // SAFETY: prctl with PR_SET_PDEATHSIG and a signal number.
    let rc = unsafe { libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM) };
    if rc != 0 {
        return Err(io::Error::last_os_error());
    }
    // Close-on-exec rather than closed: the standard library's own pipe
    // that reports a failed exec must stay open until the exec. A kernel
    // without close_range (before 5.11) leaves the descriptors inherited.
    // SAFETY: close_range takes two descriptor numbers and flags.
    unsafe {
        libc::syscall(
            libc::SYS_close_range,
            3u32,
            u32::MAX,
            libc::CLOSE_RANGE_CLOEXEC,
        )
    };
    // SAFETY: getppid and _exit are async-signal-safe.
    if unsafe { libc::getppid() } as u32 != parent {
        unsafe { libc::_exit(1) };
    }
    Ok(())
}

/// Whether process `pid` exists (a signal-0 probe).
pub fn process_exists(pid: u32) -> bool {
    let Ok(pid) = libc::pid_t::try_from(pid) else {
        return false;
    };
    // SAFETY: kill with signal 0 only checks for existence.
    unsafe { libc::kill(pid, 0) == 0 }
}

/// Sends `signal` to process `pid` (by its own id).
pub fn send_signal(pid: u32, signal: i32) -> io::Result<()> {
    let pid = libc::pid_t::try_from(pid)
        .map_err(|_| io::Error::other(format!("process id {pid} is out of range")))?;
    // SAFETY: kill has no memory-safety preconditions.
    if unsafe { libc::kill(pid, signal) } == 0 {
        Ok(())
    } else {
        Err(io::Error::last_os_error())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::process::Command;

    /// Set in the children of the interleaving test.
    const LOG_CHILD: &str = "SHARED_LOG_LINE_CHILD";

    fn log_line_child_lines(id: &str) {
        let pad = "x".repeat(300);
        for i in 0..2000 {
            crate::log_line!("child {id}: line {i} {pad} end");
        }
    }

    // Four processes writing long, formatted lines to one pipe at once: every
    // line arrives whole (what `eprintln!`'s several writes per line broke
    // in the end-to-end tests).
    #[test]
    fn log_lines_of_processes_sharing_a_pipe_never_interleave() {
        if let Ok(id) = std::env::var(LOG_CHILD) {
            log_line_child_lines(&id);
            return;
        }
        let exe = std::env::current_exe().unwrap();
        let name = "ipc::os::tests::log_lines_of_processes_sharing_a_pipe_never_interleave";
        let (reader, writer) = io::pipe().unwrap();
        let children: Vec<_> = (0..4)
            .map(|id| {
                Command::new(&exe)
                    .args(["--exact", name, "--nocapture", "--test-threads", "1"])
                    .env(LOG_CHILD, id.to_string())
                    .stdout(std::process::Stdio::null())
                    .stderr(writer.try_clone().unwrap())
                    .spawn()
                    .unwrap()
            })
            .collect();
        drop(writer);
        let mut text = String::new();
        io::Read::read_to_string(&mut &reader, &mut text).unwrap();
        for mut child in children {
            assert!(child.wait().unwrap().success());
        }
        let pad = "x".repeat(300);
        let mut counts = [0usize; 4];
        for line in text.lines() {
            let whole = (0..4).find(|&id| {
                line.strip_prefix(&format!("child {id}: line "))
                    .and_then(|rest| rest.strip_suffix(&format!(" {pad} end")))
                    .is_some_and(|i| i.parse::<usize>().is_ok())
            });
            let id = whole.unwrap_or_else(|| panic!("an interleaved line: {line:?}"));
            counts[id] += 1;
        }
        assert_eq!(counts, [2000; 4]);
    }

    #[test]
    fn a_pid_watch_sees_a_child_exit() {
        let mut child = Command::new("true").spawn().unwrap();
        let pid = child.id();
        let watch = PidWatch::new(pid).unwrap();
        child.wait().unwrap();
        assert!(watch.has_exited());
        let deaths = DeathWatch::new().unwrap();
        let mut sleeper = Command::new("sleep").arg("30").spawn().unwrap();
        deaths.watch(7, sleeper.id()).unwrap();
        assert!(deaths.exited().is_empty());
        send_signal(sleeper.id(), libc::SIGKILL).unwrap();
        sleeper.wait().unwrap();
        assert_eq!(deaths.exited(), vec![7]);
        assert_eq!(deaths.drain(), vec![7]);
        deaths.forget(7);
        assert!(deaths.exited().is_empty());
    }
}
