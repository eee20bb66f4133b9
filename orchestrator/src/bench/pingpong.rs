//! The baselines' peer process (this binary, `bench-peer`) and the
//! iceoryx2 baseline: a request-response ping-pong between this process and
//! the peer with the step's payload sizes and a chosen waiting discipline
//! (the socket one is in [`super::socket`]).
//!
//! iceoryx2: the services and ports of a run's control channel (the
//! [`ipc::control_service`] with [`RobotRequest`] / [`OrchestratorReply`],
//! the robot's and the orchestrator's inboxes on a chosen [`WakePath`]), in
//! a namespace of their own: this process plays the robot (it sends `Act`,
//! rings the orchestrator's inbox, waits on its own as a run's process
//! does, [`Waiter`]), the peer the orchestrator.

use ipc::os::DyingWithParent;
use std::io::{BufRead, BufReader, Write};
use std::process::{Child, ChildStdout, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use hdrhistogram::Histogram;
use ipc::os::{PidWatch, ShutdownSignal};
use ipc::wake::inbox::{self, Waiter};
use ipc::{
    self, Capacity, Inbox, Namespace, Open, OrchestratorReply, ReplyKind, RequestKind,
    RobotRequest, Wake, WakePath, Wakes,
};

use ipc::wake::mode::{Spinner, WaitMode};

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
    /// One process of the step's socket twin (`--role`).
    Twin,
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

    /// Everything the peer writes on its stdout after its ready line, up to
    /// its end (the peer exits or closes it).
    pub fn read_rest(&mut self) -> anyhow::Result<String> {
        use std::io::Read;
        let mut text = String::new();
        self.stdout
            .read_to_string(&mut text)
            .context("reading the benchmark peer's output")?;
        Ok(text)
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
/// then block in `waiter` until `check` succeeds. `inbox` is the listener
/// the waiter blocks on; it is drained after every wake-up, and after every
/// [`DRAIN_EVERY`](ipc::wake::mode::DRAIN_EVERY) receives found by
/// spinning.
struct Receiver<'a, 'w> {
    spinner: Spinner,
    waiter: &'a Waiter<'w>,
    inbox: &'a Inbox,
    peer: &'a PidWatch,
}

impl Receiver<'_, '_> {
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
            self.waiter.wait(Some(deadline - now))?;
            self.drain()?;
            woken = true;
        }
    }

    fn drain(&self) -> anyhow::Result<()> {
        inbox::drain(self.inbox, |_| {})?;
        Ok(())
    }
}

/// The measuring side of the iceoryx2 ping-pong (the robot's role) on wake
/// path `path`, in namespace `namespace`, which it creates and removes.
// Long: the services, ports, peer and the measured loop in one scope, set up explicitly in order (the ports must outlive the loop).
pub fn iceoryx2_client(
    namespace: &Namespace,
    path: WakePath,
    mode: WaitMode,
    warmup: u64,
    count: u64,
    peer_cpu: Option<usize>,
    shutdown: &ShutdownSignal,
) -> anyhow::Result<Measured> {
    let measured = {
        let config = ipc::config(namespace, ipc::Role::Orchestrator)?;
        let _ = ipc::sweep_dead_nodes(&config, path);
        let node = ipc::node(&config, "bench")?;
        let wakes = Wakes::new(path, &config, "bench")?;
        let capacity = Capacity::new(1)?;
        let control = ipc::control_service(&node, capacity, Open::Create)?;
        let orchestrator_inbox = wakes.orchestrator_inbox(&node, capacity, Open::Create)?;
        let robot_inbox = wakes.robot_inbox(&node, capacity, Open::Create)?;
        let client = ipc::batch::control_client(&control)?;
        let listener = robot_inbox.listener()?;
        let notifier = orchestrator_inbox.bell()?;
        let peer = Peer::start(
            &[
                "--transport".into(),
                "iceoryx2".into(),
                "--namespace".into(),
                namespace.to_string(),
                "--wake".into(),
                path.to_string(),
                "--wait".into(),
                mode.to_string(),
            ],
            peer_cpu,
        )?;
        let watch = PidWatch::new(peer.pid()).context("watching the benchmark peer")?;
        let waitset = ipc::waitset()?;
        let waiter = Waiter::new(&waitset, &listener, &robot_inbox)?;
        let _peer = waiter.watch(watch.attachment())?;
        let mut rx = Receiver {
            spinner: Spinner::new(mode),
            waiter: &waiter,
            inbox: &listener,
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
            let pending = ipc::batch::send(&client, &[request])?;
            notifier.ring(Wake::RobotRequest)?;
            let reply =
                rx.receive(|| Ok(ipc::batch::receive(&pending)?.and_then(|r| r.first().copied())))?;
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
        drop(ipc::batch::send(&client, &[bye])?);
        notifier.ring(Wake::RobotRequest)?;
        peer.finish()?;
        let _ = ipc::sweep_dead_nodes(&config, path);
        Measured { round_trips: hist }
    };
    // Every port and service of the namespace is gone by now.
    ipc::remove_run_leftovers(namespace);
    Ok(measured)
}

/// The answering side of the iceoryx2 ping-pong (the orchestrator's role).
pub fn iceoryx2_server(
    namespace: &Namespace,
    path: WakePath,
    mode: WaitMode,
    parent: u32,
) -> anyhow::Result<()> {
    let config = ipc::config(namespace, ipc::Role::Peer)?;
    let node = ipc::node(&config, "bench-peer")?;
    let wakes = Wakes::new(path, &config, "bench-peer")?;
    let capacity = Capacity::new(1)?;
    let control = ipc::control_service(&node, capacity, Open::Existing)?;
    let server = ipc::batch::control_server(&control)?;
    let inbox = wakes.orchestrator_inbox(&node, capacity, Open::Existing)?;
    let listener = inbox.listener()?;
    let robot_inbox = wakes.robot_inbox(&node, capacity, Open::Existing)?;
    let notifier = robot_inbox.bell()?;
    let watch = PidWatch::new(parent).context("watching the benchmark process")?;
    let waitset = ipc::waitset()?;
    let waiter = Waiter::new(&waitset, &listener, &inbox)?;
    let _parent = waiter.watch(watch.attachment())?;
    say_ready()?;
    let mut rx = Receiver {
        spinner: Spinner::new(mode),
        waiter: &waiter,
        inbox: &listener,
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
        let Some(&request) = active.payload().first() else {
            bail!("the benchmark process sent an empty request");
        };
        if request.kind == RequestKind::Bye.code() {
            return Ok(());
        }
        let mut reply = OrchestratorReply::new(ReplyKind::Moved);
        reply.episode = request.episode;
        reply.step = request.step;
        reply.own_reading = request.action;
        reply.roster_epoch = 12;
        ipc::batch::respond(&active, &[reply])?;
        drop(active);
        notifier.ring(Wake::Reply)?;
    }
}

pub fn say_ready() -> anyhow::Result<()> {
    let mut out = std::io::stdout().lock();
    writeln!(out, "ready").context("telling the benchmark process the peer is ready")?;
    out.flush()
        .context("telling the benchmark process the peer is ready")
}
