//! The socket twin of the whole step: the step's four processes (a robot,
//! an orchestrator, [`STEP_UAVS`] UAVs; each `bench-peer --transport twin
//! --role R`), their roles, payload sizes (`size_of` of the wire types of
//! [`ipc`]) and sequential hand-offs, over blocking Unix stream
//! sockets: the floor a step of the same [`Shape`] could reach if every
//! hand-off were a socket message.
//!
//! A step, timed by the robot from `Act` sent to its readings received:
//! robot → orchestrator `Act`, orchestrator → robot `Moved`, robot →
//! orchestrator `Perceive`, orchestrator → each UAV `ObserveRequest`, each
//! UAV → orchestrator its reply and then, in [`Shape::Relay`], orchestrator
//! → robot `Readings`; in [`Shape::Direct`] each UAV writes its reply to the
//! robot and then to the orchestrator, the robot waits for every UAV's
//! reply, the orchestrator reads its copies before the next `Act`.
//!
//! Sockets, one listener each, in the twin's folder: the orchestrator
//! listens for the robot and each UAV, the robot (direct) for each UAV. The
//! bench starts the orchestrator, then the robot, then the UAVs, each bound
//! before it says it is ready; the robot prints its step times (ns, one a
//! line) once it is done, and the bench reads them from its stdout.

use std::io::{BufWriter, Write};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use hdrhistogram::Histogram;
use ipc::wake::mode::WaitMode;
use ipc::{ObserveReply, ObserveRequest, ReplyKind, RequestKind};

use super::handoffs::{STEP_UAVS, Shape};
use super::pingpong::{PATIENCE, Peer, REPLY_BYTES, REQUEST_BYTES, histogram, record, say_ready};
use super::socket::{SocketFile, SocketRx, header, put_header, send_all};

/// An `ObserveRequest` on the wire.
const OBSERVE_BYTES: usize = std::mem::size_of::<ObserveRequest>();
/// An `ObserveReply` on the wire.
const READING_BYTES: usize = std::mem::size_of::<ObserveReply>();

// Every message carries the 16-byte header of `socket::put_header`.
const _: () = assert!(OBSERVE_BYTES >= 16 && READING_BYTES >= 16);
const _: () = assert!(REQUEST_BYTES >= 16 && REPLY_BYTES >= 16);

/// The kind codes of the UAV messages (the robot's and the orchestrator's
/// are [`RequestKind`] and [`ReplyKind`] codes).
const OBSERVE: u32 = 1;
const READING: u32 = 2;
const UAV_BYE: u32 = 3;

/// One process of the twin.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Role {
    /// Acts, perceives, times every step.
    Robot,
    /// Answers the robot, asks the UAVs (and relays their readings).
    Orchestrator,
    /// Answers the orchestrator's requests (`--uav` says which UAV).
    Uav,
}

impl Role {
    fn name(self) -> &'static str {
        match self {
            Role::Robot => "robot",
            Role::Orchestrator => "orchestrator",
            Role::Uav => "uav",
        }
    }
}

/// A twin process's orders (from `bench-peer`'s flags).
pub struct Orders<'a> {
    /// Its role.
    pub role: Role,
    /// The step's shape.
    pub shape: Shape,
    /// The folder of the twin's sockets.
    pub dir: &'a Path,
    /// Which UAV (a UAV).
    pub uav: usize,
    /// Steps timed after the warm-up (the robot).
    pub steps: u64,
    /// Steps before them, not timed (the robot).
    pub warmup: u64,
}

/// The orchestrator's socket for the robot.
fn orchestrator_robot(dir: &Path) -> PathBuf {
    dir.join("orchestrator-robot.sock")
}

/// The orchestrator's socket for UAV `i`.
fn orchestrator_uav(dir: &Path, i: usize) -> PathBuf {
    dir.join(format!("orchestrator-uav{i}.sock"))
}

/// The robot's socket for UAV `i` (direct).
fn robot_uav(dir: &Path, i: usize) -> PathBuf {
    dir.join(format!("robot-uav{i}.sock"))
}

/// A listening socket at `path`, removed on drop.
struct Listening {
    listener: UnixListener,
    _file: SocketFile,
}

fn listen(path: PathBuf) -> anyhow::Result<Listening> {
    let _ = std::fs::remove_file(&path);
    let listener = UnixListener::bind(&path)
        .with_context(|| format!("creating the socket {}", path.display()))?;
    listener
        .set_nonblocking(true)
        .context("setting the listening socket non-blocking")?;
    Ok(Listening {
        listener,
        _file: SocketFile(path),
    })
}

impl Listening {
    /// The one connection this socket waits for (at most [`PATIENCE`]).
    fn accept(&self, rx: &SocketRx) -> anyhow::Result<UnixStream> {
        let deadline = Instant::now() + PATIENCE;
        loop {
            match self.listener.accept() {
                Ok((stream, _)) => {
                    rx.prepare(&stream)?;
                    return Ok(stream);
                }
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                    if Instant::now() >= deadline {
                        bail!("no twin process connected within {} s", PATIENCE.as_secs());
                    }
                    std::thread::sleep(Duration::from_millis(1));
                }
                Err(e) => return Err(anyhow::Error::new(e).context("accepting a twin process")),
            }
        }
    }
}

fn connect(path: &Path, rx: &SocketRx) -> anyhow::Result<UnixStream> {
    let stream = UnixStream::connect(path)
        .with_context(|| format!("connecting to the socket {}", path.display()))?;
    rx.prepare(&stream)?;
    Ok(stream)
}

/// Reads one whole message from `stream` into `buf` and checks its kind
/// and step (an error if the other side closed the socket first).
fn expect(
    rx: &SocketRx,
    stream: &mut UnixStream,
    buf: &mut [u8],
    kind: u32,
    step: u64,
) -> anyhow::Result<()> {
    if !rx.recv_exact(stream, buf)? {
        bail!("the other twin process closed its socket in the middle of the step");
    }
    let (got, at) = header(buf);
    if got != kind || at != step {
        bail!("expected kind {kind} of step {step}, got kind {got} of step {at}");
    }
    Ok(())
}

/// Runs one twin process (`bench-peer --transport twin`).
pub fn run_role(orders: &Orders<'_>) -> anyhow::Result<()> {
    // Blocking sockets whatever the bench's --wait: the floor is the
    // blocking one.
    let rx = SocketRx {
        mode: WaitMode::Blocking,
    };
    match orders.role {
        Role::Orchestrator => orchestrator(orders, &rx),
        Role::Robot => robot(orders, &rx),
        Role::Uav => uav(orders, &rx),
    }
}

fn orchestrator(orders: &Orders<'_>, rx: &SocketRx) -> anyhow::Result<()> {
    let dir = orders.dir;
    let robot_socket = listen(orchestrator_robot(dir))?;
    let uav_sockets = (0..STEP_UAVS)
        .map(|i| listen(orchestrator_uav(dir, i)))
        .collect::<anyhow::Result<Vec<_>>>()?;
    say_ready()?;
    let mut robot = robot_socket.accept(rx)?;
    let mut uavs = uav_sockets
        .iter()
        .map(|l| l.accept(rx))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let mut request = [0u8; REQUEST_BYTES];
    let mut reply = [0u8; REPLY_BYTES];
    let mut observe = [0u8; OBSERVE_BYTES];
    let mut reading = [0u8; READING_BYTES];
    loop {
        if !rx.recv_exact(&mut robot, &mut request)? {
            bail!("the twin robot closed its socket");
        }
        let (kind, step) = header(&request);
        if kind == RequestKind::Bye.code() {
            put_header(&mut observe, UAV_BYE, step);
            for uav in &mut uavs {
                send_all(uav, &observe)?;
            }
            return Ok(());
        }
        if kind != RequestKind::Act.code() {
            bail!("expected an Act, got kind {kind} of step {step}");
        }
        put_header(&mut reply, ReplyKind::Moved.code(), step);
        send_all(&mut robot, &reply)?;
        expect(
            rx,
            &mut robot,
            &mut request,
            RequestKind::Perceive.code(),
            step,
        )?;
        put_header(&mut observe, OBSERVE, step);
        for uav in &mut uavs {
            send_all(uav, &observe)?;
        }
        for uav in &mut uavs {
            expect(rx, uav, &mut reading, READING, step)?;
        }
        if orders.shape == Shape::Relay {
            put_header(&mut reply, ReplyKind::Readings.code(), step);
            send_all(&mut robot, &reply)?;
        }
    }
}

fn robot(orders: &Orders<'_>, rx: &SocketRx) -> anyhow::Result<()> {
    let dir = orders.dir;
    let direct = orders.shape == Shape::Direct;
    let uav_sockets = if direct {
        (0..STEP_UAVS)
            .map(|i| listen(robot_uav(dir, i)))
            .collect::<anyhow::Result<Vec<_>>>()?
    } else {
        Vec::new()
    };
    let mut orchestrator = connect(&orchestrator_robot(dir), rx)?;
    say_ready()?;
    let mut uavs = uav_sockets
        .iter()
        .map(|l| l.accept(rx))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let mut request = [0u8; REQUEST_BYTES];
    let mut reply = [0u8; REPLY_BYTES];
    let mut reading = [0u8; READING_BYTES];
    let total = orders.warmup.saturating_add(orders.steps);
    // Reserved up front (no allocation while timing), within reason.
    let reserve = usize::try_from(orders.steps).map_or(1 << 20, |n| n.min(1 << 20));
    let mut samples = Vec::with_capacity(reserve);
    for step in 0..total {
        let started = Instant::now();
        put_header(&mut request, RequestKind::Act.code(), step);
        send_all(&mut orchestrator, &request)?;
        expect(
            rx,
            &mut orchestrator,
            &mut reply,
            ReplyKind::Moved.code(),
            step,
        )?;
        put_header(&mut request, RequestKind::Perceive.code(), step);
        send_all(&mut orchestrator, &request)?;
        if direct {
            for uav in &mut uavs {
                expect(rx, uav, &mut reading, READING, step)?;
            }
        } else {
            expect(
                rx,
                &mut orchestrator,
                &mut reply,
                ReplyKind::Readings.code(),
                step,
            )?;
        }
        let elapsed = started.elapsed();
        if step >= orders.warmup {
            samples.push(u64::try_from(elapsed.as_nanos()).unwrap_or(u64::MAX));
        }
    }
    put_header(&mut request, RequestKind::Bye.code(), total);
    send_all(&mut orchestrator, &request)?;
    let mut out = BufWriter::new(std::io::stdout().lock());
    for ns in samples {
        writeln!(out, "{ns}").context("writing the twin's step times")?;
    }
    out.flush().context("writing the twin's step times")
}

fn uav(orders: &Orders<'_>, rx: &SocketRx) -> anyhow::Result<()> {
    let (dir, i) = (orders.dir, orders.uav);
    let mut orchestrator = connect(&orchestrator_uav(dir, i), rx)?;
    let mut robot = match orders.shape {
        Shape::Direct => Some(connect(&robot_uav(dir, i), rx)?),
        Shape::Relay => None,
    };
    say_ready()?;
    let mut observe = [0u8; OBSERVE_BYTES];
    let mut reading = [0u8; READING_BYTES];
    loop {
        if !rx.recv_exact(&mut orchestrator, &mut observe)? {
            bail!("the twin orchestrator closed its socket");
        }
        let (kind, step) = header(&observe);
        if kind == UAV_BYE {
            return Ok(());
        }
        if kind != OBSERVE {
            bail!("expected an ObserveRequest, got kind {kind} of step {step}");
        }
        put_header(&mut reading, READING, step);
        if let Some(robot) = &mut robot {
            send_all(robot, &reading)?;
        }
        send_all(&mut orchestrator, &reading)?;
    }
}

/// The command line of one twin process.
fn peer_args(role: Role, shape: Shape, dir: &Path) -> Vec<String> {
    [
        "--transport",
        "twin",
        "--role",
        role.name(),
        "--shape",
        shape.name(),
        "--socket",
    ]
    .iter()
    .map(|s| s.to_string())
    .chain([dir.display().to_string()])
    .chain(["--wait".to_string(), WaitMode::Blocking.to_string()])
    .collect()
}

/// Removes the twin's socket folder on drop.
struct Folder(PathBuf);

impl Drop for Folder {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Runs the twin of `shape` for `warmup` and then `steps` steps, its
/// sockets in a folder of `scratch`, every process pinned to `cpu` if
/// given; the robot's step times (ns).
pub fn measure(
    scratch: &Path,
    shape: Shape,
    warmup: u64,
    steps: u64,
    cpu: Option<usize>,
) -> anyhow::Result<Histogram<u64>> {
    let dir = Folder(scratch.join(format!("twin-{shape}")));
    std::fs::create_dir_all(&dir.0)
        .with_context(|| format!("creating the twin's folder {}", dir.0.display()))?;
    let orchestrator = Peer::start(&peer_args(Role::Orchestrator, shape, &dir.0), cpu)
        .context("starting the twin orchestrator")?;
    let mut robot_args = peer_args(Role::Robot, shape, &dir.0);
    robot_args.extend([
        "--steps".to_string(),
        steps.to_string(),
        "--warmup".to_string(),
        warmup.to_string(),
    ]);
    let mut robot = Peer::start(&robot_args, cpu).context("starting the twin robot")?;
    let uavs = (0..STEP_UAVS)
        .map(|i| {
            let mut args = peer_args(Role::Uav, shape, &dir.0);
            args.extend(["--uav".to_string(), i.to_string()]);
            Peer::start(&args, cpu).with_context(|| format!("starting twin UAV {i}"))
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    let text = robot.read_rest()?;
    robot.finish().context("the twin robot")?;
    orchestrator.finish().context("the twin orchestrator")?;
    for (i, uav) in uavs.into_iter().enumerate() {
        uav.finish().with_context(|| format!("twin UAV {i}"))?;
    }
    let mut hist = histogram()?;
    for line in text.lines() {
        let ns: u64 = line
            .trim()
            .parse()
            .with_context(|| format!("the twin robot wrote {line:?}, not a step time"))?;
        record(&mut hist, Duration::from_nanos(ns));
    }
    if hist.len() != steps {
        bail!("the twin robot timed {} steps, not {steps}", hist.len());
    }
    Ok(hist)
}
