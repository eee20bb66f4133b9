//! Removing dead processes' iceoryx2 resources off the event loop.
//!
//! iceoryx2's dead-node cleanup (list every node of the run, remove the
//! stale resources of the dead ones) took 2 to 4 s per death on this
//! 2-vCPU machine under load in a soak, and the event loop stood still
//! meanwhile. The janitor thread does it instead, on request, with its own
//! copy of the run's config: the same calls another process would make, so
//! it never touches the event loop's ports.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Sender, channel};
use std::thread::JoinHandle;

use iceoryx2::prelude::Config;

/// The janitor thread, ended (and joined) on drop.
pub struct Janitor {
    requests: Option<Sender<()>>,
    thread: Option<JoinHandle<()>>,
    failed: Arc<AtomicU64>,
}

impl Janitor {
    /// Starts the thread for the run of `config`.
    pub fn start(config: Config, path: ipc::WakePath) -> std::io::Result<Janitor> {
        let (requests, wanted) = channel::<()>();
        let failed = Arc::new(AtomicU64::new(0));
        let failures = failed.clone();
        let thread = std::thread::Builder::new()
            .name("janitor".into())
            .spawn(move || {
                while wanted.recv().is_ok() {
                    // Requests made meanwhile are served by this sweep.
                    while wanted.try_recv().is_ok() {}
                    if let Ok(census) = ipc::sweep_dead_nodes(&config, path) {
                        failures.fetch_add(census.failed as u64, Ordering::Relaxed);
                    }
                }
            })?;
        Ok(Janitor {
            requests: Some(requests),
            thread: Some(thread),
            failed,
        })
    }

    /// Asks for a sweep of dead nodes (returns at once).
    pub fn sweep(&self) {
        if let Some(tx) = &self.requests {
            let _ = tx.send(());
        }
    }

    /// Dead nodes that could not be cleaned so far.
    pub fn failures(&self) -> u64 {
        self.failed.load(Ordering::Relaxed)
    }
}

impl Drop for Janitor {
    fn drop(&mut self) {
        // Closing the channel ends the thread after its current sweep.
        drop(self.requests.take());
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}
