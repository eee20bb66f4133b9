//! The socket baseline: a request-response ping-pong over a Unix domain
//! stream socket with the step's byte counts (one request and one reply per
//! round trip), and the socket primitives a socket twin of the step can
//! share: a read with a waiting discipline, a whole write, the socket file
//! removed on drop.

use std::io::{ErrorKind, Read, Write};
use std::os::fd::AsRawFd;
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use ipc::os::ShutdownSignal;
use ipc::wake::mode::{WaitMode, spin_until};
use ipc::{ReplyKind, RequestKind};

use super::pingpong::{
    Measured, PATIENCE, Peer, REPLY_BYTES, REQUEST_BYTES, histogram, record, say_ready,
};

/// A stream socket read with a waiting discipline: blocking reads, or
/// non-blocking reads in a loop (each one a syscall: a socket has no other
/// way to look for data) for the spin, then `poll` and a read.
pub struct SocketRx {
    /// How the reads wait.
    pub mode: WaitMode,
}

impl SocketRx {
    /// Sets `stream`'s blocking mode (and read timeout) for the mode.
    pub fn prepare(&self, stream: &UnixStream) -> anyhow::Result<()> {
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
    pub fn recv_exact(&self, stream: &mut UnixStream, buf: &mut [u8]) -> anyhow::Result<bool> {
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
pub fn send_all(stream: &mut UnixStream, buf: &[u8]) -> anyhow::Result<()> {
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
pub struct SocketFile(pub PathBuf);

impl Drop for SocketFile {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

/// The header of a socket message: a kind code in its first four bytes
/// (for a request `Act`, or `Bye` to end), the round trip's number in bytes
/// 8 to 16. `buf` holds at least 16 bytes.
pub fn put_header(buf: &mut [u8], kind: u32, i: u64) {
    buf[..4].copy_from_slice(&kind.to_le_bytes());
    buf[8..16].copy_from_slice(&i.to_le_bytes());
}

/// The kind code and number of [`put_header`].
pub fn header(buf: &[u8]) -> (u32, u64) {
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
        put_header(&mut request, RequestKind::Act.code(), i);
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
    put_header(&mut request, RequestKind::Bye.code(), 0);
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
        put_header(&mut reply, ReplyKind::Moved.code(), i);
        send_all(&mut stream, &reply)?;
    }
}
