//! The robot's side of the run (`Link`) and its request/reply exchange with
//! the orchestrator: send, wake, wait (spinning first with `--wait`, then
//! blocked and bounded), the watchdog's and the timeout's messages, and the
//! best-effort goodbye.

use std::collections::BTreeMap;

use rustc_hash::FxHashMap;
use std::time::{Duration, Instant};

use anyhow::bail;
use ipc::os::{PidWatch, ShutdownSignal};
use ipc::wake::inbox::{self, Waiter, WakeStats};
use ipc::wake::mode::Spinner;
use ipc::{self, OrchestratorReply, RequestKind, RobotRequest, Wake};
use shared::source::Source;

use crate::End;
use crate::phases::StepPhases;
use crate::ports::Ports;
use crate::roster::{KnownUav, SourceKey};

/// The robot's side of the run: its ports and what it knows.
pub struct Link<'a, 'w> {
    pub ports: &'a Ports,
    pub waiter: &'a Waiter<'w>,
    pub shutdown: &'a ShutdownSignal,
    pub timeout: Duration,
    pub roster_epoch: u64,
    pub uavs: BTreeMap<u32, KnownUav>,
    pub sources: FxHashMap<SourceKey, Source>,
    /// `H(b)` of the first slot's last step (the goodbye carries it).
    pub last_entropy: f64,
    pub audit_optimal: bool,
    /// Set once the audit could not run (said once, then skipped).
    pub audit_failed: std::cell::Cell<bool>,
    /// Steps at which the policy could not choose (e.g. a `random-K` count
    /// over its work cap): the robot asked nothing there, said the first
    /// time and counted at the end.
    pub selection_failures: u64,
    /// How to wait for replies (`--wait`), and the replies found by spinning
    /// since the inbox was last drained.
    pub spinner: std::cell::Cell<Spinner>,
    /// What the robot's waits saw (its lost wake-ups go to the orchestrator
    /// with every request).
    pub wakes: std::cell::Cell<WakeStats>,
    /// `--drop-wakeups`: every Nth request goes without its wake-up.
    pub drop_wakeups: Option<u64>,
    /// Requests sent so far.
    pub sent: std::cell::Cell<u64>,
    /// Every step's phases, if recorded (`--phase-times`): one record per
    /// round of the batch.
    pub phases: Option<Vec<StepPhases>>,
}

/// After this long without a reply the robot logs what it waits for.
const WATCHDOG: Duration = Duration::from_secs(3);

impl Link<'_, '_> {
    /// Sends `request` alone and blocks until its reply (`Hello`).
    pub fn exchange(
        &self,
        request: RobotRequest,
        orchestrator: Option<&PidWatch>,
    ) -> anyhow::Result<Result<OrchestratorReply, End>> {
        Ok(self
            .exchange_batch(&[request], orchestrator)?
            .map(|replies| replies[0]))
    }

    /// Sends `requests` as one batch and blocks until its reply (one entry
    /// per request, in order), Ctrl-C, the orchestrator's death or the
    /// timeout.
    pub fn exchange_batch(
        &self,
        requests: &[RobotRequest],
        orchestrator: Option<&PidWatch>,
    ) -> anyhow::Result<Result<Vec<OrchestratorReply>, End>> {
        let lost_wakeups = self.wakes.get().lost_wakeups_recovered;
        let pid = std::process::id();
        let mut batch = requests.to_vec();
        for request in &mut batch {
            request.lost_wakeups = lost_wakeups;
            request.pid = pid;
        }
        let pending = ipc::batch::send(&self.ports.client, &batch)?;
        self.sent.set(self.sent.get() + 1);
        let dropped = self
            .drop_wakeups
            .is_some_and(|n| self.sent.get().is_multiple_of(n));
        if !dropped {
            self.ports.notifier.ring(Wake::RobotRequest)?;
        }
        let receive = || -> anyhow::Result<Option<Vec<OrchestratorReply>>> {
            match ipc::batch::receive(&pending)? {
                Some(replies) if replies.len() != batch.len() => bail!(
                    "the orchestrator answered a batch of {} request(s) with {} entries",
                    batch.len(),
                    replies.len()
                ),
                other => Ok(other),
            }
        };
        let mut spinner = self.spinner.get();
        if let Some(reply) = spinner.spin(None, receive)? {
            // A spinning receiver leaves the wake-up pending (which spares
            // the orchestrator the syscall); drained every DRAIN_EVERY.
            let drain_due = spinner.drain_due();
            self.spinner.set(spinner);
            if drain_due {
                inbox::drain(&self.ports.listener, |_| {})?;
            }
            return Ok(Ok(reply));
        }
        let request = &batch[0];
        let sent = Instant::now();
        let deadline = sent + self.timeout;
        // The orchestrator's pidfd is checked only after a wait without a
        // reply (its death wakes the WaitSet): one syscall fewer a request.
        let mut woken = false;
        let mut reported = false;
        loop {
            if let Some(reply) = receive()? {
                return Ok(Ok(reply));
            }
            if self.shutdown.requested() {
                return Ok(Err(End::Interrupted));
            }
            if woken && orchestrator.is_some_and(PidWatch::has_exited) {
                return Ok(Err(End::OrchestratorGone));
            }
            let now = Instant::now();
            if now >= deadline {
                bail!(
                    "no reply from the orchestrator within {:.0} s: {}",
                    self.timeout.as_secs_f64(),
                    self.describe_wait(request, batch.len(), sent, orchestrator)
                );
            }
            if !reported && now.duration_since(sent) >= WATCHDOG {
                reported = true;
                log::warn!(
                    "robot: watchdog: no reply for {:.1} s: {}",
                    now.duration_since(sent).as_secs_f64(),
                    self.describe_wait(request, batch.len(), sent, orchestrator)
                );
            }
            self.wait_once(deadline - now, || pending.has_response())?;
            woken = true;
        }
    }

    /// One wait for a reply, bounded by `timeout` and [`inbox::RECHECK`] (a
    /// lost wake-up costs one re-check), then the drain; a wait that timed
    /// out with the reply `ready` all the same is a lost wake-up, counted.
    fn wait_once(&self, timeout: Duration, ready: impl FnOnce() -> bool) -> anyhow::Result<()> {
        let woke = self.waiter.wait(Some(timeout))?;
        let events = inbox::drain(&self.ports.listener, |_| {})?;
        if !woke.waited.woken() {
            let mut wakes = self.wakes.get();
            if wakes.record(woke, events, ready()) {
                log::warn!(
                    "robot: recovered a lost wake-up ({} so far)",
                    wakes.lost_wakeups_recovered
                );
            }
            self.wakes.set(wakes);
        }
        Ok(())
    }

    /// What an unanswered request waits for (the watchdog's and the
    /// timeout's message).
    fn describe_wait(
        &self,
        request: &RobotRequest,
        entries: usize,
        sent: Instant,
        orchestrator: Option<&PidWatch>,
    ) -> String {
        let kind = match RequestKind::from_code(request.kind) {
            Ok(RequestKind::Hello) => "Hello",
            Ok(RequestKind::Act) => "Act",
            Ok(RequestKind::Perceive) => "Perceive",
            Ok(RequestKind::Bye) => "Bye",
            Err(_) => "an unknown request",
        };
        let orchestrator = match orchestrator {
            Some(w) if w.has_exited() => format!("the orchestrator (pid {}) has exited", w.pid()),
            Some(w) => format!("the orchestrator (pid {}) is alive", w.pid()),
            None => "the orchestrator is not known yet".to_string(),
        };
        let more = match entries {
            1 => String::new(),
            n => format!(" and {} more episode(s) of the batch", n - 1),
        };
        format!(
            "waiting for the reply to {kind} for episode {} step {}{more} (sent {:.1} s ago); {orchestrator}; lost wake-ups recovered by the robot: {}",
            request.episode,
            request.step,
            sent.elapsed().as_secs_f64(),
            self.wakes.get().lost_wakeups_recovered
        )
    }

    /// Best-effort goodbye (Ctrl-C, errors): the orchestrator ends the run.
    pub fn bye(&self) {
        let mut request = RobotRequest::new(RequestKind::Bye);
        request.entropy = self.last_entropy;
        request.lost_wakeups = self.wakes.get().lost_wakeups_recovered;
        if ipc::batch::send(&self.ports.client, &[request]).is_ok() {
            let _ = self.ports.notifier.ring(Wake::RobotRequest);
        }
    }
}
