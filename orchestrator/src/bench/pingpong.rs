//! The baselines: a request-response ping-pong between this process and a
//! peer process (this binary, `bench-peer`), over iceoryx2 and over a Unix
//! domain socket, with the step's payload sizes and a chosen waiting
//! discipline.
//!
//! iceoryx2: the services and ports of a run's control channel (the
//! [`ipc::control_service`] with [`RobotRequest`] / [`OrchestratorReply`],
//! the robot's and the orchestrator's inboxes), in a namespace of their
//! own: this process plays the robot (it sends `Act`, wakes the
//! orchestrator's inbox, waits on its own inbox in a WaitSet), the peer the
//! orchestrator. Unix socket: the same byte counts, one request and one
//! reply per round trip on a stream socket.

use shared::ipc::os::DyingWithParent;
use std::io::{BufRead, BufReader, ErrorKind, Read, Write};
use std::os::fd::AsRawFd;
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdout, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use hdrhistogram::Histogram;
use iceoryx2::prelude::CallbackProgression;
use shared::ipc::os::{PidWatch, ShutdownSignal};
use shared::ipc::{
    self, Capacity, Namespace, Open, OrchestratorReply, ReplyKind, RequestKind, RobotRequest, Wake,
};

use shared::ipc::wait::{Spinner, WaitMode, spin_until};

/// How long either side waits for the other before giving up.
pub const PATIENCE: Duration = Duration::from_secs(10);

/// The request's size on the wire (as in a step).
pub const REQUEST_BYTES: usize = std::mem::size_of::<RobotRequest>();
/// The reply's size on the wire (as in a step).
pub const REPLY_BYTES: usize = std::mem::size_of::<OrchestratorReply>();

/// A histogram of nanoseconds, 1 ns to 100 s, 3 significant digits.
pub fn histogram() -> anyhow::Result<Histogram<u64>> {
    Histogram::new_with_bounds(1, 100_000_000_000, 3)
        .map_err(|e| anyhow::anyhow!("creating a histogram: {e:?}"))
}

/// Records `d` in nanoseconds (saturating at the histogram's top).
pub fn record(hist: &mut Histogram<u64>, d: Duration) {
    hist.saturating_record(u64::try_from(d.as_nanos()).unwrap_or(u64::MAX).max(1));
}

/// Which mechanism a ping-pong uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Transport {
    /// iceoryx2 request-response, with wake-up events and a WaitSet.
    Iceoryx2,
    /// A Unix domain stream socket.
    Socket,
    /// Wake-up events only, as fast as the peer can (the lost-wake-up
    /// stress test).
    Notifier,
}

/// The peer process: started from this binary, killed (by its pid) and
/// reaped on drop if it has not exited by then.
pub struct Peer {
    child: Child,
    stdout: BufReader<ChildStdout>,
}

impl Peer {
    /// Starts `bench-peer` with `args`, pinned to `cpu` if given, and waits
    /// for its "ready" line.
    pub fn start(args: &[String], cpu: Option<usize>) -> anyhow::Result<Peer> {
        let exe = std::env::current_exe().context("locating the orchestrator executable")?;
        let mut cmd = Command::new(&exe);
        cmd.arg("bench-peer").args(args);
        if let Some(cpu) = cpu {
            cmd.arg("--cpu").arg(cpu.to_string());
        }
        cmd.arg("--parent").arg(std::process::id().to_string());
        cmd.dying_with_parent()
            .stdin(Stdio::null())
            .stdout(Stdio::piped());
        let mut child = cmd
            .spawn()
            .with_context(|| format!("starting the benchmark peer {}", exe.display()))?;
        let Some(stdout) = child.stdout.take() else {
            let _ = child.kill();
            let _ = child.wait();
            bail!("the benchmark peer has no stdout pipe");
        };
        let mut peer = Peer {
            child,
            stdout: BufReader::new(stdout),
        };
        let mut line = String::new();
        let read = peer
            .stdout
            .read_line(&mut line)
            .context("reading the benchmark peer's ready line")?;
        if read == 0 || line.trim() != "ready" {
            let status = peer.child.wait().ok();
            bail!(
                "the benchmark peer did not start (it said {:?}, exit status {})",
                line.trim(),
                status.map_or("unknown".to_string(), |s| s.to_string())
            );
        }
        Ok(peer)
    }

    /// The peer's process id.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Waits (at most [`PATIENCE`]) for the peer to exit after its last
    /// message; kills it if it does not.
    pub fn finish(mut self) -> anyhow::Result<()> {
        let started = Instant::now();
        loop {
            match self.child.try_wait() {
                Ok(Some(status)) if status.success() => return Ok(()),
                Ok(Some(status)) => bail!("the benchmark peer failed ({status})"),
                Ok(None) if started.elapsed() < PATIENCE => {
                    std::thread::sleep(Duration::from_millis(2));
                }
                Ok(None) => bail!(
                    "the benchmark peer did not exit within {} s; killed it",
                    PATIENCE.as_secs()
                ),
                Err(e) => bail!("waiting for the benchmark peer: {e}"),
            }
        }
    }
}

impl Drop for Peer {
    fn drop(&mut self) {
        if matches!(self.child.try_wait(), Ok(None)) {
            let _ = self.child.kill();
        }
        let _ = self.child.wait();
    }
}

/// What a ping-pong measured: `count` round trips after `warmup`.
pub struct Measured {
    /// Round-trip times (ns).
    pub round_trips: Histogram<u64>,
}

/// Receives with `mode`: spin on `check` (no syscalls) for the mode's spin,
/// then block in `waitset` until `check` succeeds. `listener` is the inbox
/// attached to the waitset; it is drained after every wake-up, and after
/// every [`DRAIN_EVERY`](shared::ipc::wait::DRAIN_EVERY) receives found by
/// spinning.
struct Receiver<'a> {
    spinner: Spinner,
    waitset: &'a ipc::RunWaitSet,
    listener: &'a ipc::Listener,
    peer: &'a PidWatch,
}

impl Receiver<'_> {
    fn receive<T>(
        &mut self,
        mut check: impl FnMut() -> anyhow::Result<Option<T>>,
    ) -> anyhow::Result<Option<T>> {
        if let Some(found) = self.spinner.spin(None, &mut check)? {
            if self.spinner.drain_due() {
                self.drain()?;
            }
            return Ok(Some(found));
        }
        let deadline = Instant::now() + PATIENCE;
        let mut woken = false;
        loop {
            if let Some(found) = check()? {
                return Ok(Some(found));
            }
            // Only after a wake-up without data: one syscall fewer on the
            // common path.
            if woken && self.peer.has_exited() {
                return Ok(None);
            }
            let now = Instant::now();
            if now >= deadline {
                bail!(
                    "no message from the other process within {} s",
                    PATIENCE.as_secs()
                );
            }
            self.waitset
                .wait_and_process_once_with_timeout(
                    |_| CallbackProgression::Continue,
                    deadline - now,
                )
                .map_err(|e| ipc::IpcError::from_iox("waiting in the WaitSet", e))?;
            self.drain()?;
            woken = true;
        }
    }

    fn drain(&self) -> anyhow::Result<()> {
        self.listener
            .try_wait(|_| {})
            .map_err(|e| ipc::IpcError::from_iox("draining the inbox", e))?;
        Ok(())
    }
}

/// The measuring side of the iceoryx2 ping-pong (the robot's role), in
/// namespace `namespace`, which it creates and removes.
// Long: the services, ports, peer and the measured loop in one scope, set up explicitly in order (the ports must outlive the loop).
pub fn iceoryx2_client(
    namespace: &Namespace,
    mode: WaitMode,
    warmup: u64,
    count: u64,
    peer_cpu: Option<usize>,
    shutdown: &ShutdownSignal,
) -> anyhow::Result<Measured> {
    let measured = {
        let config = ipc::config(namespace, ipc::Role::Orchestrator)?;
        let node = ipc::node(&config, "bench")?;
        node.try_cleanup_dead_nodes();
        let capacity = Capacity::new(1)?;
        let control = ipc::control_service(&node, capacity, Open::Create)?;
        let orchestrator_inbox = ipc::orchestrator_inbox_service(&node, capacity, Open::Create)?;
        let robot_inbox = ipc::robot_inbox_service(&node, capacity, Open::Create)?;
        let client = control
            .client_builder()
            .create()
            .map_err(|e| ipc::IpcError::from_iox("creating the control client", e))?;
        let listener = robot_inbox
            .listener_builder()
            .create()
            .map_err(|e| ipc::IpcError::from_iox("creating the listener", e))?;
        let notifier = orchestrator_inbox
            .notifier_builder()
            .create()
            .map_err(|e| ipc::IpcError::from_iox("creating the notifier", e))?;
        let peer = Peer::start(
            &[
                "--transport".into(),
                "iceoryx2".into(),
                "--namespace".into(),
                namespace.to_string(),
                "--wait".into(),
                mode.to_string(),
            ],
            peer_cpu,
        )?;
        let watch = PidWatch::new(peer.pid()).context("watching the benchmark peer")?;
        let waitset = ipc::waitset()?;
        let _inbox = waitset
            .attach_notification(&listener)
            .map_err(|e| ipc::IpcError::from_iox("attaching the inbox", e))?;
        let _peer = waitset
            .attach_notification(watch.attachment())
            .map_err(|e| ipc::IpcError::from_iox("attaching the peer watch", e))?;
        let mut rx = Receiver {
            spinner: Spinner::new(mode),
            waitset: &waitset,
            listener: &listener,
            peer: &watch,
        };
        let mut hist = histogram()?;
        for i in 0..warmup + count {
            if shutdown.requested() {
                bail!("interrupted");
            }
            let mut request = RobotRequest::new(RequestKind::Act);
            request.step = i;
            request.action = (i % 4) as u32;
            request.entropy = 1.0;
            let started = Instant::now();
            let pending = client
                .loan_uninit()
                .map_err(|e| ipc::IpcError::from_iox("loaning a request", e))?
                .write_payload(request)
                .send()
                .map_err(|e| ipc::IpcError::from_iox("sending a request", e))?;
            ipc::wake(&notifier, Wake::RobotRequest)?;
            let reply = rx.receive(|| {
                Ok(pending
                    .receive()
                    .map_err(|e| ipc::IpcError::from_iox("receiving a reply", e))?
                    .map(|r| *r))
            })?;
            let elapsed = started.elapsed();
            let Some(reply) = reply else {
                bail!("the benchmark peer exited in the middle of the ping-pong");
            };
            if reply.step != i || reply.kind != ReplyKind::Moved.code() {
                bail!(
                    "the benchmark peer answered round trip {i} with step {} kind {}",
                    reply.step,
                    reply.kind
                );
            }
            if i >= warmup {
                record(&mut hist, elapsed);
            }
        }
        let bye = RobotRequest::new(RequestKind::Bye);
        drop(
            client
                .loan_uninit()
                .map_err(|e| ipc::IpcError::from_iox("loaning a request", e))?
                .write_payload(bye)
                .send()
                .map_err(|e| ipc::IpcError::from_iox("sending a request", e))?,
        );
        ipc::wake(&notifier, Wake::RobotRequest)?;
        peer.finish()?;
        node.try_cleanup_dead_nodes();
        Measured { round_trips: hist }
    };
    // Every port and service of the namespace is gone by now.
    ipc::remove_run_leftovers(namespace);
    Ok(measured)
}

/// The answering side of the iceoryx2 ping-pong (the orchestrator's role).
pub fn iceoryx2_server(namespace: &Namespace, mode: WaitMode, parent: u32) -> anyhow::Result<()> {
    let config = ipc::config(namespace, ipc::Role::Peer)?;
    let node = ipc::node(&config, "bench-peer")?;
    let capacity = Capacity::new(1)?;
    let control = ipc::control_service(&node, capacity, Open::Existing)?;
    let server = control
        .server_builder()
        .create()
        .map_err(|e| ipc::IpcError::from_iox("creating the control server", e))?;
    let inbox = ipc::orchestrator_inbox_service(&node, capacity, Open::Existing)?;
    let listener = inbox
        .listener_builder()
        .create()
        .map_err(|e| ipc::IpcError::from_iox("creating the listener", e))?;
    let robot_inbox = ipc::robot_inbox_service(&node, capacity, Open::Existing)?;
    let notifier = robot_inbox
        .notifier_builder()
        .create()
        .map_err(|e| ipc::IpcError::from_iox("creating the notifier", e))?;
    let watch = PidWatch::new(parent).context("watching the benchmark process")?;
    let waitset = ipc::waitset()?;
    let _inbox = waitset
        .attach_notification(&listener)
        .map_err(|e| ipc::IpcError::from_iox("attaching the inbox", e))?;
    let _parent = waitset
        .attach_notification(watch.attachment())
        .map_err(|e| ipc::IpcError::from_iox("attaching the parent watch", e))?;
    say_ready()?;
    let mut rx = Receiver {
        spinner: Spinner::new(mode),
        waitset: &waitset,
        listener: &listener,
        peer: &watch,
    };
    loop {
        let active = rx.receive(|| {
            Ok(server
                .receive()
                .map_err(|e| ipc::IpcError::from_iox("receiving a request", e))?)
        })?;
        let Some(active) = active else {
            bail!("the benchmark process exited");
        };
        let request = *active;
        if request.kind == RequestKind::Bye.code() {
            return Ok(());
        }
        let mut reply = OrchestratorReply::new(ReplyKind::Moved);
        reply.episode = request.episode;
        reply.step = request.step;
        reply.own_reading = request.action;
        reply.roster_epoch = 12;
        active
            .loan_uninit()
            .map_err(|e| ipc::IpcError::from_iox("loaning a reply", e))?
            .write_payload(reply)
            .send()
            .map_err(|e| ipc::IpcError::from_iox("sending a reply", e))?;
        drop(active);
        ipc::wake(&notifier, Wake::Reply)?;
    }
}

fn say_ready() -> anyhow::Result<()> {
    let mut out = std::io::stdout().lock();
    writeln!(out, "ready").context("telling the benchmark process the peer is ready")?;
    out.flush()
        .context("telling the benchmark process the peer is ready")
}

/// A stream socket read with a waiting discipline: blocking reads, or
/// non-blocking reads in a loop (each one a syscall: a socket has no other
/// way to look for data) for the spin, then `poll` and a read.
struct SocketRx {
    mode: WaitMode,
}

impl SocketRx {
    fn prepare(&self, stream: &UnixStream) -> anyhow::Result<()> {
        let blocking = self.mode == WaitMode::Blocking;
        stream
            .set_nonblocking(!blocking)
            .context("setting the socket's blocking mode")?;
        if blocking {
            stream
                .set_read_timeout(Some(PATIENCE))
                .context("setting the socket's read timeout")?;
        }
        Ok(())
    }

    /// Fills `buf`; `false` if the other side closed the socket before
    /// the first byte.
    fn recv_exact(&self, stream: &mut UnixStream, buf: &mut [u8]) -> anyhow::Result<bool> {
        let fd = stream.as_raw_fd();
        let mut got = 0;
        let mut try_read = |got: &mut usize| -> anyhow::Result<Option<bool>> {
            match stream.read(&mut buf[*got..]) {
                Ok(0) if *got == 0 => Ok(Some(false)),
                Ok(0) => bail!("the other process closed the socket in the middle of a message"),
                Ok(n) => {
                    *got += n;
                    Ok((*got == buf.len()).then_some(true))
                }
                Err(e)
                    if e.kind() == ErrorKind::WouldBlock || e.kind() == ErrorKind::Interrupted =>
                {
                    Ok(None)
                }
                Err(e) if e.kind() == ErrorKind::TimedOut => bail!(
                    "no message from the other process within {} s",
                    PATIENCE.as_secs()
                ),
                Err(e) => Err(anyhow::Error::new(e).context("reading from the socket")),
            }
        };
        if self.mode == WaitMode::Blocking {
            // A read timeout shows up as WouldBlock.
            let deadline = Instant::now() + PATIENCE;
            loop {
                if let Some(done) = try_read(&mut got)? {
                    return Ok(done);
                }
                if Instant::now() >= deadline {
                    bail!(
                        "no message from the other process within {} s",
                        PATIENCE.as_secs()
                    );
                }
            }
        }
        if let Some(done) = spin_until(self.mode.spin(), || try_read(&mut got))? {
            return Ok(done);
        }
        let deadline = Instant::now() + PATIENCE;
        loop {
            if let Some(done) = try_read(&mut got)? {
                return Ok(done);
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                bail!(
                    "no message from the other process within {} s",
                    PATIENCE.as_secs()
                );
            }
            poll(fd, libc::POLLIN, left);
        }
    }
}

/// Blocks until `fd` is ready for `events` or `timeout` has passed.
fn poll(fd: i32, events: libc::c_short, timeout: Duration) {
    let mut pfd = libc::pollfd {
        fd,
        events,
        revents: 0,
    };
    let ms = i32::try_from(timeout.as_millis().max(1)).unwrap_or(i32::MAX);
    // SAFETY: one valid pollfd on a descriptor the caller's stream owns.
    unsafe { libc::poll(&mut pfd, 1, ms) };
}

/// Writes all of `buf` (a non-blocking socket may take it in parts).
fn send_all(stream: &mut UnixStream, buf: &[u8]) -> anyhow::Result<()> {
    let mut sent = 0;
    let deadline = Instant::now() + PATIENCE;
    while sent < buf.len() {
        match stream.write(&buf[sent..]) {
            Ok(0) => bail!("the other process closed the socket"),
            Ok(n) => sent += n,
            Err(e) if e.kind() == ErrorKind::WouldBlock || e.kind() == ErrorKind::Interrupted => {
                let left = deadline.saturating_duration_since(Instant::now());
                if left.is_zero() {
                    bail!(
                        "the other process took nothing from the socket for {} s",
                        PATIENCE.as_secs()
                    );
                }
                poll(stream.as_raw_fd(), libc::POLLOUT, left);
            }
            Err(e) => return Err(anyhow::Error::new(e).context("writing to the socket")),
        }
    }
    Ok(())
}

/// Removes the socket file on drop.
struct SocketFile(PathBuf);

impl Drop for SocketFile {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

/// The kind code at the start of a socket request: `Act`, or `Bye` to end.
fn put_header(buf: &mut [u8], kind: RequestKind, i: u64) {
    buf[..4].copy_from_slice(&kind.code().to_le_bytes());
    buf[8..16].copy_from_slice(&i.to_le_bytes());
}

fn header(buf: &[u8]) -> (u32, u64) {
    let mut kind = [0; 4];
    kind.copy_from_slice(&buf[..4]);
    let mut i = [0; 8];
    i.copy_from_slice(&buf[8..16]);
    (u32::from_le_bytes(kind), u64::from_le_bytes(i))
}

/// The measuring side of the socket ping-pong; the socket file lives in
/// `dir` for the duration.
pub fn socket_client(
    dir: &Path,
    mode: WaitMode,
    warmup: u64,
    count: u64,
    peer_cpu: Option<usize>,
    shutdown: &ShutdownSignal,
) -> anyhow::Result<Measured> {
    let path = dir.join(format!("ap-bench-{}.sock", std::process::id()));
    let _ = std::fs::remove_file(&path);
    let listener = UnixListener::bind(&path)
        .with_context(|| format!("creating the socket {}", path.display()))?;
    let _file = SocketFile(path.clone());
    let peer = Peer::start(
        &[
            "--transport".into(),
            "socket".into(),
            "--socket".into(),
            path.display().to_string(),
            "--wait".into(),
            mode.to_string(),
        ],
        peer_cpu,
    )?;
    // The peer connected before it said it was ready.
    listener
        .set_nonblocking(true)
        .context("setting the listening socket non-blocking")?;
    let (mut stream, _) = listener
        .accept()
        .context("accepting the benchmark peer's connection")?;
    let rx = SocketRx { mode };
    rx.prepare(&stream)?;
    let mut request = [0u8; REQUEST_BYTES];
    let mut reply = [0u8; REPLY_BYTES];
    let mut hist = histogram()?;
    for i in 0..warmup + count {
        if shutdown.requested() {
            bail!("interrupted");
        }
        put_header(&mut request, RequestKind::Act, i);
        let started = Instant::now();
        send_all(&mut stream, &request)?;
        if !rx.recv_exact(&mut stream, &mut reply)? {
            bail!("the benchmark peer closed the socket in the middle of the ping-pong");
        }
        let elapsed = started.elapsed();
        let (kind, step) = header(&reply);
        if step != i || kind != ReplyKind::Moved.code() {
            bail!("the benchmark peer answered round trip {i} with step {step} kind {kind}");
        }
        if i >= warmup {
            record(&mut hist, elapsed);
        }
    }
    put_header(&mut request, RequestKind::Bye, 0);
    send_all(&mut stream, &request)?;
    peer.finish()?;
    Ok(Measured { round_trips: hist })
}

/// The answering side of the socket ping-pong.
pub fn socket_server(path: &Path, mode: WaitMode) -> anyhow::Result<()> {
    let mut stream = UnixStream::connect(path)
        .with_context(|| format!("connecting to the socket {}", path.display()))?;
    let rx = SocketRx { mode };
    rx.prepare(&stream)?;
    say_ready()?;
    let mut request = [0u8; REQUEST_BYTES];
    let mut reply = [0u8; REPLY_BYTES];
    loop {
        if !rx.recv_exact(&mut stream, &mut request)? {
            bail!("the benchmark process closed the socket");
        }
        let (kind, i) = header(&request);
        if kind == RequestKind::Bye.code() {
            return Ok(());
        }
        reply[..4].copy_from_slice(&ReplyKind::Moved.code().to_le_bytes());
        reply[8..16].copy_from_slice(&i.to_le_bytes());
        send_all(&mut stream, &reply)?;
    }
}
