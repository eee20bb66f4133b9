//! `orchestrator bench --wakeups DURATION`: the lost wake-up of iceoryx2
//! 0.10's IPC event, reproduced (see `ipc::wake::inbox`).
//!
//! One listener (this process) blocks in a WaitSet on the orchestrator's
//! inbox with a 50 ms timeout and drains after every wake; four notifier
//! processes (`bench-peer --transport notifier`) notify it every 1-40 µs. A
//! wait that times out while notifications were pending is a lost wake-up:
//! the listener slept although events kept coming. `--drain once` is the
//! drain of iceoryx2's examples (one `try_wait`), `until-empty` the one every
//! process of a run uses.

use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use ipc::os::ShutdownSignal;
use ipc::wake::inbox::{self, DrainMode};
use ipc::{self, Capacity, Namespace, Open, Wake};

use super::pingpong::Peer;

/// The listener's timeout: far above the notifiers' period, so a timeout
/// with events pending means the wake-up was lost.
const TIMEOUT: Duration = Duration::from_millis(50);

/// Notifier processes (the race needs two or more).
pub const NOTIFIERS: usize = 4;

/// What the stress test saw.
#[derive(Clone, Copy, Debug, Default)]
pub struct Counts {
    /// Waits that ended with a wake-up.
    pub wakeups: u64,
    /// Waits that timed out with notifications pending.
    pub lost: u64,
    /// Waits that timed out with nothing pending.
    pub idle_timeouts: u64,
    /// Notifications drained.
    pub events: u64,
}

/// Runs the stress test for `duration` with `NOTIFIERS` notifier processes.
pub fn stress(
    namespace: &Namespace,
    duration: Duration,
    mode: DrainMode,
    shutdown: &ShutdownSignal,
) -> anyhow::Result<Counts> {
    let counts = {
        let config = ipc::config(namespace, ipc::Role::Orchestrator)?;
        let node = ipc::socket_node(&config, "bench-wakeups")?;
        node.try_cleanup_dead_nodes();
        let service = ipc::orchestrator_inbox_service(&node, Capacity::new(4)?, Open::Create)?;
        let listener = service
            .listener_builder()
            .create()
            .map_err(|e| ipc::IpcError::from_iox("creating the listener", e))?;
        let waitset = ipc::waitset()?;
        let _inbox = waitset
            .attach_notification(&listener)
            .map_err(|e| ipc::IpcError::from_iox("attaching the inbox", e))?;
        let run_for = format!("{}ms", duration.as_millis());
        let peers = (0..NOTIFIERS)
            .map(|i| {
                Peer::start(
                    &[
                        "--transport".into(),
                        "notifier".into(),
                        "--namespace".into(),
                        namespace.to_string(),
                        "--wait".into(),
                        "blocking".into(),
                        "--seed".into(),
                        i.to_string(),
                        "--duration".into(),
                        run_for.clone(),
                    ],
                    None,
                )
            })
            .collect::<anyhow::Result<Vec<_>>>()?;
        let mut counts = Counts::default();
        let started = Instant::now();
        while started.elapsed() < duration {
            if shutdown.requested() {
                bail!("interrupted");
            }
            let fired = inbox::wait_bounded(&waitset, Some(TIMEOUT), |_| {})?.woken();
            let events = inbox::drain_with(&listener, mode, |_| {})?;
            counts.events += events;
            match (fired, events > 0) {
                (true, _) => counts.wakeups += 1,
                (false, true) => counts.lost += 1,
                (false, false) => counts.idle_timeouts += 1,
            }
        }
        for peer in peers {
            peer.finish()?;
        }
        node.try_cleanup_dead_nodes();
        counts
    };
    ipc::remove_run_leftovers(namespace);
    Ok(counts)
}

/// The notifier peer: notifies the inbox of `namespace` every 1-40 µs for
/// `duration` (or until its parent is gone).
pub fn notifier(
    namespace: &Namespace,
    seed: u64,
    duration: Duration,
    parent: u32,
) -> anyhow::Result<()> {
    let config = ipc::config(namespace, ipc::Role::Peer)?;
    let node = ipc::socket_node(&config, &format!("bench-notifier-{seed}"))?;
    let service = ipc::orchestrator_inbox_service(&node, Capacity::new(4)?, Open::Existing)?;
    let notifier = service
        .notifier_builder()
        .create()
        .map_err(|e| ipc::IpcError::from_iox("creating the notifier", e))?;
    println!("ready");
    let parent = ipc::os::PidWatch::new(parent).context("watching the benchmark process")?;
    // A xorshift of the seed: the pauses need no reproducibility.
    let mut x = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let started = Instant::now();
    let mut sent = 0u64;
    while started.elapsed() < duration {
        ipc::wake(&notifier, Wake::Reading)?;
        sent += 1;
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        std::thread::sleep(Duration::from_micros(1 + x % 40));
        if sent.is_multiple_of(1024) && parent.has_exited() {
            break;
        }
    }
    Ok(())
}
