//! Helpers of the end-to-end tests: fresh binaries, unique namespaces, and a
//! guard that ends every process a test starts, even when an assertion
//! fails.

mod cmd;
mod python;
mod runs;
pub use cmd::Cmd;
pub use python::python;
pub use runs::*;

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, channel};
use std::sync::{Mutex, OnceLock};
use std::time::{Duration, Instant};

/// Generous limits: a loaded 2-core CI machine must not make tests flake.
pub const PATIENCE: Duration = Duration::from_secs(120);

/// The folder of the binaries, built from the current source once per test
/// run (`cargo test` alone does not build other packages' binaries), with
/// the features these tests have (`remote`, `secure`), so that their
/// dependencies are the ones `cargo test` already built.
pub fn bin_dir() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        // The workspace's bins and tests with this run's features: the same
        // feature resolution as `cargo test --workspace` (dev-dependencies
        // included), so that no dependency is built a second time with other
        // features, and the tests already built are fresh.
        let mut build = vec!["build", "--quiet", "--workspace", "--bins", "--tests"];
        match (cfg!(feature = "remote"), cfg!(feature = "secure")) {
            // All of them: the README's test command, `--all-features`.
            (true, true) => build.push("--all-features"),
            (true, false) => build.extend(["--features", "remote"]),
            _ => {}
        }
        let mut cargo = Command::new(env!("CARGO"));
        // Without what cargo sets for a test process: a build script that
        // reads one of these (ring's reads CARGO_MANIFEST_DIR) would see it
        // changed, and everything above it would be built again.
        for (key, _) in std::env::vars_os() {
            let key = key.to_string_lossy();
            if key.starts_with("CARGO_PKG_")
                || key.starts_with("CARGO_BIN_EXE_")
                || [
                    "CARGO_MANIFEST_DIR",
                    "CARGO_MANIFEST_PATH",
                    "CARGO_CRATE_NAME",
                    "CARGO_BIN_NAME",
                    "CARGO_PRIMARY_PACKAGE",
                    "CARGO_TARGET_TMPDIR",
                    "OUT_DIR",
                ]
                .contains(&key.as_ref())
            {
                cargo.env_remove(key.as_ref());
            }
        }
        let status = cargo
            .args(build)
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .status()
            .expect("running cargo build for the binaries");
        assert!(status.success(), "building the binaries failed");
        // target/<profile>/deps/<test binary> -> target/<profile>
        let exe = std::env::current_exe().expect("test executable path");
        let dir = exe
            .parent()
            .and_then(Path::parent)
            .expect("target directory")
            .to_path_buf();
        for name in ["orchestrator", "robot", "uav-swarm"] {
            assert!(dir.join(name).is_file(), "{name} was not built in {dir:?}");
        }
        dir
    })
}

/// A namespace no other test (or test run) uses.
pub fn namespace() -> String {
    static N: AtomicUsize = AtomicUsize::new(0);
    format!(
        "t{}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::SeqCst)
    )
}

/// A temporary path for this test process (a file or a folder), removed
/// when the guard is dropped, whatever the test's outcome.
pub fn temp_path(name: &str) -> TempPath {
    TempPath(std::env::temp_dir().join(format!("ap-test-{}-{name}", std::process::id())))
}

/// See [`temp_path`].
pub struct TempPath(PathBuf);

impl std::ops::Deref for TempPath {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl AsRef<Path> for TempPath {
    fn as_ref(&self) -> &Path {
        &self.0
    }
}

impl AsRef<std::ffi::OsStr> for TempPath {
    fn as_ref(&self) -> &std::ffi::OsStr {
        self.0.as_os_str()
    }
}

impl Drop for TempPath {
    fn drop(&mut self) {
        if self.0.is_dir() {
            let _ = std::fs::remove_dir_all(&self.0);
        } else {
            let _ = std::fs::remove_file(&self.0);
        }
    }
}

/// The iceoryx2 files of a namespace: in `/dev/shm` and in iceoryx2's
/// service directories (`ipc::ROOT_DIR`: services, nodes, event sockets;
/// `/tmp/iceoryx2`, iceoryx2's default, must stay empty of ours).
pub fn shm_files(namespace: &str) -> Vec<String> {
    files_starting(&format!("iox2_ap-{namespace}_"))
}

/// The iceoryx2 files of every run of a study with namespace prefix
/// `prefix` (its blocks' runs are `PREFIX-ARM-BLOCK`).
pub fn study_files(prefix: &str) -> Vec<String> {
    files_starting(&format!("iox2_ap-{prefix}-"))
}

/// Runs `orchestrator cleanup` for every run of the study with namespace
/// prefix `.0` that left files, when dropped, so a failed assertion leaves
/// nothing in shared memory.
pub struct StudyNamespaces(pub String);

impl Drop for StudyNamespaces {
    fn drop(&mut self) {
        let mut runs: Vec<String> = study_files(&self.0)
            .iter()
            .filter_map(|f| {
                let name = Path::new(f).file_name()?.to_str()?;
                let rest = name.strip_prefix("iox2_ap-")?;
                Some(rest.split('_').next()?.to_string())
            })
            .collect();
        runs.sort();
        runs.dedup();
        for ns in runs {
            let _ = Command::new(bin_dir().join("orchestrator"))
                .args(["cleanup", "--namespace", &ns])
                .output();
        }
    }
}

/// The iceoryx2 files whose names start with `prefix`.
fn files_starting(prefix: &str) -> Vec<String> {
    let mut found = Vec::new();
    let mut dirs = vec![
        PathBuf::from("/dev/shm"),
        PathBuf::from(ipc::ROOT_DIR),
        PathBuf::from("/tmp/iceoryx2"),
    ];
    while let Some(dir) = dirs.pop() {
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for entry in entries.flatten() {
            let name = entry.file_name().to_string_lossy().into_owned();
            if entry.file_type().is_ok_and(|t| t.is_dir()) && dir != Path::new("/dev/shm") {
                dirs.push(entry.path());
            } else if name.starts_with(prefix) {
                found.push(entry.path().display().to_string());
            }
        }
    }
    found
}

/// Whether process `pid` is still running (a zombie waiting to be reaped by
/// whoever adopted it has exited).
pub fn alive(pid: u32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        // The state follows the parenthesised command name.
        Ok(stat) => stat
            .rsplit(')')
            .next()
            .and_then(|rest| rest.split_whitespace().next())
            .is_some_and(|state| state != "Z" && state != "X"),
        Err(_) => false,
    }
}

/// A started process (its own process group) whose stderr lines are
/// collected; dropping it kills the whole group and removes what the run
/// left in shared memory.
pub struct Proc {
    child: Child,
    namespace: Option<String>,
    lines: Receiver<String>,
    pub stderr: Vec<String>,
    status: Option<ExitStatus>,
    stdout: Option<std::thread::JoinHandle<String>>,
}

static SPAWN: Mutex<()> = Mutex::new(());

/// The "binary" of the Python UAV: `python -m ap_uav` in the tests' virtual
/// environment ([`python`]).
pub const PYTHON_UAV: &str = "ap_uav";

impl Proc {
    /// Starts `bin` (one of the workspace binaries) with `args`, at the
    /// default log level whatever the caller's `ACTIVE_PERCEPTION_LOG` (the
    /// tests read the lines it prints).
    pub fn start(bin: &str, args: &[&str], namespace: Option<&str>) -> Proc {
        Proc::start_logging(bin, args, namespace, None)
    }

    /// [`Proc::start`] with `ACTIVE_PERCEPTION_LOG` set to `filter` (unset
    /// if `None`); the processes it starts inherit it.
    pub fn start_logging(
        bin: &str,
        args: &[&str],
        namespace: Option<&str>,
        filter: Option<&str>,
    ) -> Proc {
        let mut cmd = if bin == PYTHON_UAV {
            let mut cmd = Command::new(python());
            cmd.args(["-m", "ap_uav"]);
            cmd
        } else {
            Command::new(bin_dir().join(bin))
        };
        let _serial = SPAWN.lock().unwrap_or_else(|e| e.into_inner());
        match filter {
            Some(filter) => cmd.env(cmdline::logging::VARIABLE, filter),
            None => cmd.env_remove(cmdline::logging::VARIABLE),
        };
        cmd.args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        std::os::unix::process::CommandExt::process_group(&mut cmd, 0);
        let mut child = cmd.spawn().expect("starting a process");
        let (tx, lines) = channel();
        let stderr = child.stderr.take().expect("stderr");
        std::thread::spawn(move || {
            for line in BufReader::new(stderr).lines().map_while(Result::ok) {
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        let mut out = child.stdout.take().expect("stdout");
        let stdout = std::thread::spawn(move || {
            let mut s = String::new();
            let _ = std::io::Read::read_to_string(&mut out, &mut s);
            s
        });
        Proc {
            child,
            namespace: namespace.map(str::to_string),
            lines,
            stderr: Vec::new(),
            status: None,
            stdout: Some(stdout),
        }
    }

    /// The process id.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Reads stderr until a line contains `needle`; returns that line.
    pub fn wait_for_line(&mut self, needle: &str) -> String {
        let deadline = Instant::now() + PATIENCE;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.lines.recv_timeout(left) {
                Ok(line) => {
                    self.stderr.push(line.clone());
                    if line.contains(needle) {
                        return line;
                    }
                }
                Err(RecvTimeoutError::Timeout) => {
                    panic!(
                        "no line with {needle:?} within {PATIENCE:?}; stderr so far:\n{}",
                        self.stderr.join("\n")
                    )
                }
                Err(RecvTimeoutError::Disconnected) => {
                    panic!(
                        "the process ended before printing {needle:?}; stderr:\n{}",
                        self.stderr.join("\n")
                    )
                }
            }
        }
    }

    /// Waits for the process to exit (at most [`PATIENCE`]); returns its
    /// status and stdout.
    pub fn wait(&mut self) -> (ExitStatus, String) {
        let deadline = Instant::now() + PATIENCE;
        let status = loop {
            if let Some(status) = self.child.try_wait().expect("try_wait") {
                break status;
            }
            assert!(
                Instant::now() < deadline,
                "the process did not exit within {PATIENCE:?}"
            );
            std::thread::sleep(Duration::from_millis(20));
        };
        self.status = Some(status);
        while let Ok(line) = self.lines.recv_timeout(Duration::from_secs(5)) {
            self.stderr.push(line);
        }
        let stdout = self
            .stdout
            .take()
            .and_then(|h| h.join().ok())
            .unwrap_or_default();
        (status, stdout)
    }

    /// Sends `signal` to the whole process group, as a terminal's Ctrl-C
    /// does.
    pub fn signal_group(&self, signal: i32) {
        // SAFETY: kill of the child's own process group.
        unsafe { libc::kill(-(self.pid() as i32), signal) };
    }

    /// Sends `signal` to the process itself.
    pub fn signal(&self, signal: i32) {
        // SAFETY: kill by the child's own pid.
        unsafe { libc::kill(self.pid() as i32, signal) };
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        if self.status.is_none() {
            // SAFETY: the child leads its own process group: this ends it and
            // every process it started.
            unsafe { libc::kill(-(self.pid() as i32), libc::SIGKILL) };
            let _ = self.child.wait();
        }
        if let Some(ns) = &self.namespace
            && !shm_files(ns).is_empty()
        {
            // Whatever a killed run left: the product's own cleanup command.
            let _ = Command::new(bin_dir().join("orchestrator"))
                .args(["cleanup", "--namespace", ns])
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .status();
        }
    }
}

/// A trace without its one timing-dependent key, `lost_wakeups_recovered`
/// (how often the orchestrator's inbox found data its wake-up missed).
pub fn timeless(lines: &[serde_json::Value]) -> Vec<serde_json::Value> {
    lines
        .iter()
        .map(|line| {
            let mut line = line.clone();
            if let Some(map) = line.as_object_mut() {
                assert!(map.remove("lost_wakeups_recovered").is_some(), "{map:?}");
            }
            line
        })
        .collect()
}

/// Parses a JSON-lines trace.
pub fn read_trace(path: &Path) -> Vec<serde_json::Value> {
    let text = std::fs::read_to_string(path).expect("reading a trace");
    text.lines()
        .map(|l| serde_json::from_str(l).expect("a JSON line"))
        .collect()
}

/// A node of this test process in run `namespace`, as a peer (the role of
/// the run's robot and UAVs).
pub fn peer_node(namespace: &str, name: &str) -> ipc::RunNode {
    use ipc::{self, Namespace};
    let config = ipc::config(&Namespace::new(namespace).unwrap(), ipc::Role::Peer).unwrap();
    ipc::node(&config, name).unwrap()
}

/// This test process's handle on run `namespace`'s wake-up path (found
/// out, as the robot and the UAVs do).
pub fn peer_wakes(namespace: &str, name: &str) -> ipc::Wakes {
    use ipc::{self, Namespace};
    let config = ipc::config(&Namespace::new(namespace).unwrap(), ipc::Role::Peer).unwrap();
    ipc::Wakes::new(ipc::Wakes::detect(&config).unwrap(), &config, name).unwrap()
}

/// A notifier of the orchestrator's inbox of `node`'s run (the run must have
/// created it): how a peer wakes the orchestrator after a request.
pub fn orchestrator_notifier(node: &ipc::RunNode, wakes: &ipc::Wakes) -> ipc::Bell {
    use ipc::{Capacity, Open};
    wakes
        .orchestrator_inbox(node, Capacity::new(1).unwrap(), Open::Existing)
        .unwrap()
        .bell()
        .unwrap()
}

/// A robot played by the test itself, to send requests a real robot never
/// would.
pub mod fake_robot {
    use std::time::{Duration, Instant};

    use ipc::wake::inbox::Waiter;
    use ipc::{self, Capacity, Open, OrchestratorReply, RequestKind, RobotRequest, Wake};

    /// The fake robot's ports.
    pub struct FakeRobot {
        _node: ipc::RunNode,
        client: ipc::ControlClient,
        listener: ipc::Inbox,
        inbox: ipc::InboxService,
        notifier: ipc::Bell,
        _roster: ipc::Subscriber<ipc::RosterEntry>,
        waitset: ipc::RunWaitSet,
        _wakes: ipc::Wakes,
    }

    impl FakeRobot {
        /// Connects to run `namespace`, retrying until the orchestrator has
        /// created its services.
        pub fn connect(namespace: &str) -> FakeRobot {
            let node = super::peer_node(namespace, "fake-robot");
            let cap = Capacity::new(1).unwrap();
            let deadline = Instant::now() + super::PATIENCE;
            let control = loop {
                match ipc::control_service(&node, cap, Open::Existing) {
                    Ok(s) => break s,
                    Err(e) if Instant::now() < deadline => {
                        let _ = e;
                        std::thread::sleep(Duration::from_millis(20));
                    }
                    Err(e) => panic!("no orchestrator: {e}"),
                }
            };
            let client = ipc::batch::control_client(&control).unwrap();
            let wakes = super::peer_wakes(namespace, "fake-robot");
            let inbox = wakes.robot_inbox(&node, cap, Open::Existing).unwrap();
            let listener = inbox.listener().unwrap();
            let notifier = super::orchestrator_notifier(&node, &wakes);
            let roster = ipc::roster_updates_service(&node, cap, Open::Existing)
                .unwrap()
                .subscriber_builder()
                .create()
                .unwrap();
            FakeRobot {
                _node: node,
                client,
                listener,
                inbox,
                notifier,
                _roster: roster,
                waitset: ipc::waitset().unwrap(),
                _wakes: wakes,
            }
        }

        /// Sends a request and waits for its reply.
        pub fn exchange(&self, request: RobotRequest) -> OrchestratorReply {
            let replies = self.exchange_batch(&[request]);
            assert_eq!(replies.len(), 1, "one entry asked, {replies:?} answered");
            replies[0]
        }

        /// Sends a batch of requests and waits for its reply.
        pub fn exchange_batch(&self, requests: &[RobotRequest]) -> Vec<OrchestratorReply> {
            let pending = ipc::batch::send(&self.client, requests).unwrap();
            self.notifier.ring(Wake::RobotRequest).unwrap();
            let waiter = Waiter::new(&self.waitset, &self.listener, &self.inbox).unwrap();
            let deadline = Instant::now() + super::PATIENCE;
            loop {
                if let Some(replies) = ipc::batch::receive(&pending).unwrap() {
                    return replies;
                }
                assert!(Instant::now() < deadline, "no reply");
                waiter.wait(Some(Duration::from_millis(200))).unwrap();
                ipc::wake::inbox::drain(&self.listener, |_| {}).unwrap();
            }
        }

        /// Says goodbye (the orchestrator ends the run; no reply).
        pub fn exchange_bye(&self) {
            let r = Self::request(RequestKind::Bye, 0, 0);
            drop(ipc::batch::send(&self.client, &[r]).unwrap());
            self.notifier.ring(Wake::RobotRequest).unwrap();
        }

        /// A request of `kind` for `(episode, step)`.
        pub fn request(kind: RequestKind, episode: u64, step: u64) -> RobotRequest {
            let mut r = RobotRequest::new(kind);
            r.episode = episode;
            r.step = step;
            r.pid = std::process::id();
            r
        }

        /// A perception request for `uavs`.
        pub fn perceive(episode: u64, step: u64, uavs: &[u32]) -> RobotRequest {
            let mut r = Self::request(RequestKind::Perceive, episode, step);
            r.uav_ids[..uavs.len()].copy_from_slice(uavs);
            r.n_uavs = uavs.len() as u32;
            r
        }
    }
}

/// The pid the orchestrator logged for UAV `id` when it joined.
pub fn uav_pid(run: &Proc, id: u32) -> u32 {
    let prefix = format!("orchestrator: UAV {id} joined (pid ");
    run.stderr
        .iter()
        .find_map(|l| l.strip_prefix(&prefix))
        .and_then(|rest| rest.split(',').next())
        .and_then(|d| d.parse().ok())
        .unwrap_or_else(|| panic!("UAV {id} did not join:\n{}", run.stderr.join("\n")))
}

/// The run's `--stats` file, once `ready` says it is what the test waits
/// for (at most 20 s).
pub fn stats_when(path: &Path, ready: impl Fn(&serde_json::Value) -> bool) -> serde_json::Value {
    let deadline = Instant::now() + Duration::from_secs(20);
    loop {
        let read = std::fs::read_to_string(path)
            .ok()
            .and_then(|s| serde_json::from_str::<serde_json::Value>(&s).ok());
        if let Some(s) = &read
            && ready(s)
        {
            return s.clone();
        }
        assert!(
            Instant::now() < deadline,
            "the stats never got there: {read:?}"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// `text` without what may differ between two runs of one study: the wall
/// time line (with the lost wake-ups recovered: measured, not computed).
pub fn comparable(text: &str) -> String {
    text.lines()
        .filter(|l| !l.starts_with("Wall time "))
        .collect::<Vec<_>>()
        .join("\n")
}
