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
//! - [`DyingWithParent`]: a [`Command`](std::process::Command) whose child
//!   ([`die_with_parent_if_asked`]) gets `PR_SET_PDEATHSIG` and keeps none
//!   of the parent's descriptors.
//! - [`init_logging`]: the process's logger behind the [`log`] facade
//!   (`log::info!` and the like), filtered by `ACTIVE_PERCEPTION_LOG`
//!   ([`cmdline::logging`]); each record is one line to stderr in one `write`
//!   ([`stderr_line`]), so that the processes of a run sharing a terminal or
//!   pipe never interleave within a line.
//! - [`ProcStat`], [`cpu_time`]: what `/proc/PID/stat` says of a process
//!   (its state, start time and CPU time, which tells a peer that computes
//!   from one that hangs).

use std::cell::RefCell;
use std::collections::HashMap;
use std::io;
use std::mem::MaybeUninit;
use std::os::fd::{BorrowedFd, IntoRawFd, OwnedFd};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use iceoryx2::prelude::{FileDescriptor, FileDescriptorBased, SynchronousMultiplexing};
use rustix::event::{PollFd, PollFlags, Timespec, epoll};
use rustix::process::{Pid, Signal};

/// A zero timeout: poll, do not wait.
const NOW: Timespec = Timespec {
    tv_sec: 0,
    tv_nsec: 0,
};

/// Writes `message` and a newline to stderr in one `write_all` of one
/// buffer. `eprintln!` may issue several `write`s per line (stderr is
/// unbuffered), and the orchestrator, the robot and the UAVs share one
/// stderr: their pieces interleaved mid-line. A single `write` of at most
/// `PIPE_BUF` (4096) bytes to a pipe is atomic. Errors are ignored, as
/// `eprintln!` would panic on them instead. The logger of
/// [`init_logging`] prints every record with it.
pub fn stderr_line(message: std::fmt::Arguments<'_>) {
    let _ = write_line(&mut io::stderr().lock(), message);
}

/// `message` and a newline, formatted into one buffer first and handed to
/// `out` in one `write_all` (one `write` to a pipe or terminal).
fn write_line(out: &mut impl io::Write, message: std::fmt::Arguments<'_>) -> io::Result<()> {
    let mut line = message.to_string();
    line.push('\n');
    out.write_all(line.as_bytes())
}

/// The logger of every binary: the records that `filter` lets through, each
/// as its message alone (no prefix: the message says who speaks, as in
/// `orchestrator: UAV 3 left`) in one [`stderr_line`].
struct StderrLogger {
    filter: cmdline::logging::Filter,
}

impl log::Log for StderrLogger {
    fn enabled(&self, metadata: &log::Metadata<'_>) -> bool {
        self.filter.enabled(metadata.target(), metadata.level())
    }

    fn log(&self, record: &log::Record<'_>) {
        if self.enabled(record.metadata()) {
            stderr_line(*record.args());
        }
    }

    fn flush(&self) {}
}

/// Installs a logger of `filter` (each record one [`stderr_line`]) as the
/// process's logger (a second call keeps the first logger).
pub fn install_logger(filter: cmdline::logging::Filter) {
    let max = filter.max_level();
    if log::set_boxed_logger(Box::new(StderrLogger { filter })).is_ok() {
        log::set_max_level(max);
    }
}

/// What a binary does first: reads `ACTIVE_PERCEPTION_LOG`
/// ([`cmdline::logging::VARIABLE`]) and installs the logger it asks for. A bad
/// value prints `<binary>: error: ACTIVE_PERCEPTION_LOG: ...` (the part at
/// fault and what is allowed) and gives exit code 2
/// ([`cmdline::exit::BAD_INPUT`]) before the binary has done anything.
pub fn init_logging(binary: &str) -> Result<(), std::process::ExitCode> {
    use cmdline::logging::{Filter, FilterError, VARIABLE};
    let filter = match std::env::var(VARIABLE) {
        Ok(spec) => Filter::parse(&spec),
        Err(std::env::VarError::NotPresent) => Ok(Filter::default()),
        Err(std::env::VarError::NotUnicode(_)) => Err(FilterError::not_unicode()),
    };
    match filter {
        Ok(filter) => {
            super::iox_log::install(binary, &filter);
            install_logger(filter);
            Ok(())
        }
        Err(e) => {
            stderr_line(format_args!("{binary}: error: {e}"));
            Err(std::process::ExitCode::from(cmdline::exit::BAD_INPUT))
        }
    }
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
    /// Takes ownership of `fd` (closed on drop, by iceoryx2's descriptor).
    fn own(fd: OwnedFd, what: &str) -> io::Result<Attachment> {
        let raw = fd.into_raw_fd();
        FileDescriptor::new(raw)
            .map(|fd| Attachment { fd })
            .ok_or_else(|| io::Error::other(format!("{what}: invalid file descriptor {raw}")))
    }

    /// A duplicate of the descriptor of `listener`, a standard-event inbox
    /// (a Unix datagram socket): readable while a wake-up is pending, so
    /// that the semaphore path's watcher thread can watch it
    /// ([`crate::wake::watcher`]).
    pub fn of_listener(listener: &crate::Listener) -> io::Result<Attachment> {
        // SAFETY: the listener owns the descriptor and outlives this call;
        // the duplicate is ours.
        let fd = unsafe { BorrowedFd::borrow_raw(listener.file_descriptor().native_handle()) }
            .try_clone_to_owned()?;
        Attachment::own(fd, "a standard inbox")
    }

    /// The descriptor, borrowed for as long as `self` lives.
    pub(crate) fn fd(&self) -> BorrowedFd<'_> {
        // SAFETY: `self.fd` owns the descriptor and closes it only when
        // dropped, which the borrow's lifetime rules out.
        unsafe { BorrowedFd::borrow_raw(self.fd.native_handle()) }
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
        use rustix::event::EventfdFlags;
        let eventfd = rustix::event::eventfd(0, EventfdFlags::CLOEXEC | EventfdFlags::NONBLOCK)?;
        // The handler owns a duplicate of the eventfd, so it can never write
        // to a closed (or reused) descriptor.
        let writer = rustix::io::fcntl_dupfd_cloexec(&eventfd, 0)?;
        let attachment = Attachment::own(eventfd, "eventfd")?;
        let requested = Arc::new(AtomicBool::new(false));
        let flag = requested.clone();
        ctrlc::set_handler(move || {
            flag.store(true, Ordering::SeqCst);
            let _ = rustix::io::write(&writer, &1u64.to_ne_bytes());
        })
        .map_err(|e| io::Error::other(format!("installing the Ctrl-C handler: {e}")))?;
        Ok(ShutdownSignal {
            attachment,
            requested,
        })
    }

    /// A shutdown signal that no OS signal sets, only its
    /// [`ShutdownTrigger`] (which another thread may hold): how one of
    /// several UAVs served in one process (the gateway of remote UAVs) is
    /// told to leave.
    pub fn manual() -> io::Result<(ShutdownSignal, ShutdownTrigger)> {
        use rustix::event::EventfdFlags;
        let eventfd = rustix::event::eventfd(0, EventfdFlags::CLOEXEC | EventfdFlags::NONBLOCK)?;
        let writer = rustix::io::fcntl_dupfd_cloexec(&eventfd, 0)?;
        let requested = Arc::new(AtomicBool::new(false));
        let trigger = ShutdownTrigger {
            writer: Arc::new(writer),
            requested: requested.clone(),
        };
        let signal = ShutdownSignal {
            attachment: Attachment::own(eventfd, "eventfd")?,
            requested,
        };
        Ok((signal, trigger))
    }

    /// Whether a shutdown was requested.
    pub fn requested(&self) -> bool {
        self.requested.load(Ordering::SeqCst)
    }

    /// Resets the eventfd (the request itself stays set), so that a WaitSet
    /// that goes on waiting after a shutdown request (to let children exit,
    /// say) is not woken again and again by it.
    pub fn acknowledge(&self) {
        let mut counter = [0u8; 8];
        // Non-blocking: nothing to read is not an error worth reporting.
        let _ = rustix::io::read(self.attachment.fd(), &mut counter);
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

/// Sets a [`ShutdownSignal::manual`] and wakes whoever waits on it; may be
/// cloned and sent to other threads.
#[derive(Clone, Debug)]
pub struct ShutdownTrigger {
    writer: Arc<OwnedFd>,
    requested: Arc<AtomicBool>,
}

impl ShutdownTrigger {
    /// Requests the shutdown and writes the eventfd.
    pub fn trigger(&self) {
        self.requested.store(true, Ordering::SeqCst);
        let _ = rustix::io::write(&*self.writer, &1u64.to_ne_bytes());
    }
}

/// `pid` as the kernel's process id (never 0, which `kill` would read as
/// "my process group").
fn checked_pid(pid: u32) -> io::Result<Pid> {
    i32::try_from(pid)
        .ok()
        .and_then(Pid::from_raw)
        .ok_or_else(|| io::Error::other(format!("process id {pid} is out of range")))
}

/// Opens a pidfd of `pid`.
fn pidfd_open(pid: u32) -> io::Result<OwnedFd> {
    let pid = checked_pid(pid)?;
    Ok(rustix::process::pidfd_open(
        pid,
        rustix::process::PidfdFlags::empty(),
    )?)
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
        Ok(PidWatch {
            attachment: Attachment::own(pidfd_open(pid)?, "pidfd")?,
            pid,
        })
    }

    /// The watched process.
    pub fn pid(&self) -> u32 {
        self.pid
    }

    /// Whether the process has exited (does not block).
    pub fn has_exited(&self) -> bool {
        poll_readable(self.attachment.fd())
    }

    /// What to attach to the WaitSet.
    pub fn attachment(&self) -> &Attachment {
        &self.attachment
    }
}

fn poll_readable(fd: BorrowedFd<'_>) -> bool {
    let mut fds = [PollFd::new(&fd, PollFlags::IN)];
    matches!(rustix::event::poll(&mut fds, Some(&NOW)), Ok(n) if n > 0)
        && fds[0].revents().contains(PollFlags::IN)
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
        let epoll = epoll::create(epoll::CreateFlags::CLOEXEC)?;
        Ok(DeathWatch {
            epoll: Attachment::own(epoll, "epoll")?,
            watched: RefCell::new(HashMap::new()),
        })
    }

    /// Watches process `pid` under `key` (e.g. a UAV id). Fails if the
    /// process is already gone.
    pub fn watch(&self, key: u64, pid: u32) -> io::Result<()> {
        self.forget(key);
        let w = PidWatch::new(pid)?;
        epoll::add(
            self.epoll.fd(),
            w.attachment.fd(),
            epoll::EventData::new_u64(key),
            epoll::EventFlags::IN,
        )?;
        self.watched.borrow_mut().insert(key, w);
        Ok(())
    }

    /// Stops watching `key`.
    pub fn forget(&self, key: u64) {
        let removed = self.watched.borrow_mut().remove(&key);
        if let Some(w) = removed {
            // Removing a registered descriptor; an error is harmless (closing
            // the pidfd removes it too).
            let _ = epoll::delete(self.epoll.fd(), w.attachment.fd());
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
        const BATCH: usize = 64;
        let mut events = [MaybeUninit::<epoll::Event>::uninit(); BATCH];
        let mut keys = Vec::new();
        while let Ok((ready, _)) = epoll::wait(self.epoll.fd(), &mut events, Some(&NOW)) {
            keys.extend(ready.iter().map(|e| e.data.u64()));
            if ready.len() < BATCH {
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

/// The variable through which a parent started with [`DyingWithParent`]
/// tells its child its process id.
pub const PARENT_PID_VARIABLE: &str = "AP_PARENT_PID";

/// A child that dies with its parent: every process of a run starts its
/// children through this, so none outlives the process that started it.
pub trait DyingWithParent {
    /// Marks the child started by this command as one that must not
    /// outlive this process: it is told this process's id
    /// ([`PARENT_PID_VARIABLE`]) and, first thing in its `main`
    /// ([`die_with_parent_if_asked`]), asks for SIGTERM when the spawning
    /// thread dies, exits if this process is already gone, and closes the
    /// descriptors it inherited above stderr (iceoryx2 opens some without
    /// close-on-exec, so every robot and UAV used to hold the
    /// orchestrator's inbox socket). The child is one of this project's
    /// binaries. Spawn from a thread that lives as long as the child should.
    ///
    /// No `pre_exec` hook: with one, the standard library forks, which
    /// copies the page tables of the whole parent (an experiment holds every
    /// block's shared memory) for each of a block's 14 children; without,
    /// it uses `posix_spawn`, which shares the address space until the exec.
    fn dying_with_parent(&mut self) -> &mut Self;
}

impl DyingWithParent for std::process::Command {
    fn dying_with_parent(&mut self) -> &mut Self {
        self.env(PARENT_PID_VARIABLE, std::process::id().to_string())
    }
}

/// The child's half of [`DyingWithParent`]: call it first in `main`,
/// before any thread starts or any descriptor is opened. Without
/// [`PARENT_PID_VARIABLE`] (a process started by hand) it does nothing.
/// With it: removes the variable (so that the grandchildren this process
/// starts another way do not inherit a parent that is not theirs), closes
/// every descriptor above stderr, asks for SIGTERM when the parent thread
/// dies (`PR_SET_PDEATHSIG`), and exits at once (status 1) if the parent is
/// already gone, when the kernel would not send it.
pub fn die_with_parent_if_asked() {
    let Some(value) = std::env::var_os(PARENT_PID_VARIABLE) else {
        return;
    };
    // SAFETY: called first in `main`, while this process has one thread:
    // nothing reads the environment at the same time.
    unsafe { std::env::remove_var(PARENT_PID_VARIABLE) };
    // SAFETY: close_range takes two descriptor numbers and flags; nothing in
    // this process holds a descriptor above stderr yet. A kernel without it
    // (before 5.11) leaves the inherited descriptors open.
    unsafe { libc::syscall(libc::SYS_close_range, 3u32, u32::MAX, 0u32) };
    let Some(parent) = value.to_str().and_then(|v| v.parse::<i32>().ok()) else {
        stderr_line(format_args!(
            "error: {PARENT_PID_VARIABLE}={} is not a process id: it is set by the process that starts this one; unset it to run by hand",
            shared::limits::echo(&value.to_string_lossy())
        ));
        std::process::exit(i32::from(cmdline::exit::BAD_INPUT));
    };
    if rustix::process::set_parent_process_death_signal(Some(Signal::TERM)).is_err() {
        return;
    }
    let parent_now = rustix::process::getppid().map(|p| p.as_raw_nonzero().get());
    if parent_now != Some(parent) {
        std::process::exit(1);
    }
}

/// Whether process `pid` exists (a signal-0 probe).
pub fn process_exists(pid: u32) -> bool {
    checked_pid(pid).is_ok_and(|pid| rustix::process::test_kill_process(pid).is_ok())
}

/// Sends `signal` to process `pid` (by its own id).
pub fn send_signal(pid: u32, signal: i32) -> io::Result<()> {
    let pid = checked_pid(pid)?;
    let signal = Signal::from_named_raw(signal)
        .ok_or_else(|| io::Error::other(format!("{signal} is not a signal")))?;
    Ok(rustix::process::kill_process(pid, signal)?)
}

/// The fields of `/proc/PID/stat` this project reads (the soak, the run's
/// watchdog).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ProcStat {
    /// The command name (at most 15 bytes).
    pub comm: String,
    /// The state letter (`R`, `S`, `T`, `Z`, ...).
    pub state: char,
    /// User plus system CPU time, all threads, in clock ticks (fields 14
    /// and 15).
    pub cpu_ticks: u64,
    /// The start time, clock ticks since boot (field 22): with the pid, it
    /// names a process for good.
    pub start: u64,
}

impl ProcStat {
    /// Parses a `/proc/PID/stat` line (the name may hold spaces and
    /// parentheses: it ends at the last `)`).
    pub fn parse(text: &str) -> Option<ProcStat> {
        let open = text.find('(')?;
        let close = text.rfind(')')?;
        let comm = text.get(open + 1..close)?.to_string();
        let mut rest = text.get(close + 1..)?.split_whitespace();
        let state = rest.next()?.chars().next()?;
        // Fields 4 to 13 come between the state (3) and utime (14).
        let user: u64 = rest.nth(10)?.parse().ok()?;
        let system: u64 = rest.next()?.parse().ok()?;
        // Fields 16 to 21 come between stime (15) and the start time (22).
        let start = rest.nth(6)?.parse().ok()?;
        Some(ProcStat {
            comm,
            state,
            cpu_ticks: user.checked_add(system)?,
            start,
        })
    }

    /// The stat of process `pid`, if it exists.
    pub fn of(pid: u32) -> Option<ProcStat> {
        ProcStat::parse(&std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?)
    }
}

/// The CPU time process `pid` has used so far, all its threads, user and
/// system ([`ProcStat::cpu_ticks`]); `None` once it is gone or where that
/// cannot be read.
pub fn cpu_time(pid: u32) -> Option<Duration> {
    let ticks = ProcStat::of(pid)?.cpu_ticks;
    let per = rustix::param::clock_ticks_per_second().max(1);
    Some(
        Duration::from_secs(ticks / per)
            + Duration::from_nanos((ticks % per) * 1_000_000_000 / per),
    )
}

/// The CPUs the calling process may run on (its affinity mask).
pub fn allowed_cpus() -> io::Result<Vec<usize>> {
    let set = rustix::thread::sched_getaffinity(None)?;
    Ok((0..rustix::thread::CpuSet::MAX_CPU)
        .filter(|&cpu| set.is_set(cpu))
        .collect())
}

/// Restricts the calling thread (the whole process while it has one
/// thread, and the children it starts afterwards) to `cpus`.
pub fn pin_to(cpus: &[usize]) -> io::Result<()> {
    let mut set = rustix::thread::CpuSet::new();
    for &cpu in cpus {
        if cpu >= rustix::thread::CpuSet::MAX_CPU {
            return Err(io::Error::other(format!("CPU {cpu} is out of range")));
        }
        set.set(cpu);
    }
    Ok(rustix::thread::sched_setaffinity(None, &set)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stat_lines_parse_after_the_name_and_cpu_time_grows() {
        // A name with spaces and parentheses; utime 250, stime 50 ticks,
        // start 123.
        let line =
            "4242 (a (b) c) S 1 4242 4242 0 -1 4194560 100 0 0 0 250 50 0 0 20 0 3 0 123 0 0";
        let s = ProcStat::parse(line).unwrap();
        assert_eq!((s.comm.as_str(), s.state), ("a (b) c", 'S'));
        assert_eq!((s.cpu_ticks, s.start), (300, 123));
        assert_eq!(ProcStat::parse("4242 (cut) S 1 2"), None);
        // This process's own: it grows while it computes.
        let me = std::process::id();
        let before = cpu_time(me).unwrap();
        let until = std::time::Instant::now() + Duration::from_millis(200);
        let mut x = 0u64;
        while std::time::Instant::now() < until {
            x = std::hint::black_box(x.wrapping_add(1));
        }
        assert!(cpu_time(me).unwrap() > before);
        assert_eq!(cpu_time(u32::MAX), None);
    }

    #[test]
    fn a_thread_pinned_to_one_cpu_may_run_on_it_alone() {
        // On a thread of its own: the affinity is the calling thread's.
        std::thread::spawn(|| {
            let all = allowed_cpus().unwrap();
            assert!(!all.is_empty());
            let last = *all.last().unwrap();
            pin_to(&[last]).unwrap();
            assert_eq!(allowed_cpus().unwrap(), [last]);
            pin_to(&all).unwrap();
            assert_eq!(allowed_cpus().unwrap(), all);
            assert!(pin_to(&[usize::MAX]).is_err());
        })
        .join()
        .unwrap();
    }
    use std::process::Command;

    /// Set in the children of the interleaving test.
    const LOG_CHILD: &str = "SHARED_LOG_LINE_CHILD";

    /// Through the facade and the binaries' logger; the debug lines are
    /// filtered out.
    fn log_line_child_lines(id: &str) {
        install_logger(cmdline::logging::Filter::default());
        let pad = "x".repeat(300);
        for i in 0..2000 {
            log::info!("child {id}: line {i} {pad} end");
            log::debug!("child {id}: a debug line");
        }
    }

    /// Counts the `write` calls it gets.
    #[derive(Default)]
    struct CountingWriter {
        writes: usize,
        bytes: Vec<u8>,
    }

    impl io::Write for CountingWriter {
        fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
            self.writes += 1;
            self.bytes.extend_from_slice(buf);
            Ok(buf.len())
        }

        fn flush(&mut self) -> io::Result<()> {
            Ok(())
        }
    }

    #[test]
    fn a_line_is_its_message_and_a_newline_in_one_write() {
        let mut out = CountingWriter::default();
        let (id, pad) = (3, "y".repeat(1000));
        write_line(&mut out, format_args!("orchestrator: UAV {id} left {pad}")).unwrap();
        assert_eq!(out.writes, 1);
        assert_eq!(
            out.bytes,
            format!("orchestrator: UAV 3 left {pad}\n").into_bytes()
        );
    }

    // Four processes logging long, formatted lines to one pipe at once: every
    // line arrives whole (what `eprintln!`'s several writes per line broke
    // in the end-to-end tests).
    #[test]
    fn log_lines_of_processes_sharing_a_pipe_never_interleave() {
        if let Ok(id) = std::env::var(LOG_CHILD) {
            log_line_child_lines(&id);
            return;
        }
        let exe = std::env::current_exe().unwrap();
        let name = "os::tests::log_lines_of_processes_sharing_a_pipe_never_interleave";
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
