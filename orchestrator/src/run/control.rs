//! The robot's control channel: who the run's robot is (the client of the
//! accepted `Hello`), its requests served one at a time (`Hello`, `Act`,
//! `Perceive`, `Bye`; a request is a batch of entries of one kind), the
//! `Welcome` once the swarm is up, and an `Act` batch: per entry (one per
//! episode slot) the slot's previous step closed, the world's step, the
//! trace record opened, the `Moved` entry; the reply (held back when
//! paced).

use std::time::Instant;

use anyhow::{Context, bail};
use iceoryx2::identifiers::UniqueClientId;
use ipc::{
    self, ControlRequest, OrchestratorReply, Refusal, ReplyKind, RequestKind, RobotRequest, Wake,
};
use shared::episode::World;

use super::children::ROBOT_KEY;
use super::event_loop::Ended;
use super::ledger::StepLedger;
use super::trace::OpenRecord;
use super::{Run, Slot, Step};

/// The run's robot, as the control channel knows it.
#[derive(Default)]
pub(super) struct RobotLink {
    /// Its control-channel client, fixed by its accepted `Hello`: requests
    /// from any other client are refused and counted.
    client: Option<UniqueClientId>,
    /// Its `Hello`, answered once the swarm is up.
    welcome: Option<ControlRequest>,
    /// Welcomed: its `Act`s are served.
    pub(super) ready: bool,
    /// Its last request: when, what, episode and step (the watchdog's
    /// report).
    pub(super) last_request: Option<(Instant, &'static str, u64, u64)>,
    /// Its process, as iceoryx2 knows the sender of its `Hello` (the
    /// watchdog reads its CPU time).
    pub(super) pid: Option<u32>,
}

/// A request kind's name, for the watchdog's report.
fn kind_name(kind: &Result<RequestKind, ipc::UnknownCode>) -> &'static str {
    match kind {
        Ok(RequestKind::Hello) => "Hello",
        Ok(RequestKind::Act) => "Act",
        Ok(RequestKind::Perceive) => "Perceive",
        Ok(RequestKind::Bye) => "Bye",
        Err(_) => "an unknown request",
    }
}

impl Run<'_, '_> {
    /// Whether the robot's next request waits (one request at a time: the
    /// robot waits for each reply).
    pub(super) fn robot_busy(&self) -> bool {
        self.pacing.is_holding() || self.outstanding.is_some()
    }

    /// Serves the robot's requests. `Some` once the run is over.
    pub(super) fn serve_robot(&mut self) -> anyhow::Result<Option<Ended>> {
        if self.robot_busy() {
            return Ok(None);
        }
        while let Some(active) = self
            .ports
            .control
            .receive()
            .map_err(|e| ipc::IpcError::from_iox("receiving a robot request", e))?
        {
            let entries: Vec<RobotRequest> = active.payload().to_vec();
            let Some(&request) = entries.first() else {
                // An empty batch asks nothing; it gets an empty answer.
                ipc::batch::respond(&active, &[])?;
                continue;
            };
            // A batch is of one kind; a mixed one is refused whole.
            let kind = match RequestKind::from_code(request.kind) {
                Ok(k) if entries.iter().any(|e| e.kind != request.kind) => {
                    log::warn!("orchestrator: a batch of {k:?} and other kinds");
                    Err(ipc::UnknownCode {
                        what: "request kind (a mixed batch)",
                        code: request.kind,
                    })
                }
                other => other,
            };
            if !self.genuine(&active, &entries, &kind) {
                continue;
            }
            self.health
                .robot_lost
                .update(u64::from(request.pid), request.lost_wakeups);
            self.health.progressed = true;
            self.robot.last_request = Some((
                Instant::now(),
                kind_name(&kind),
                request.episode,
                request.step,
            ));
            match kind {
                Ok(RequestKind::Hello) => self.hello(active, &request)?,
                Ok(RequestKind::Act) => {
                    if let Some(ended) = self.act(active, &entries)? {
                        return Ok(Some(ended));
                    }
                }
                Ok(RequestKind::Perceive) => self.perceive(active, &entries)?,
                Ok(RequestKind::Bye) => {
                    if self.slots.len() == 1 {
                        self.close_record(0, request.entropy)?;
                    }
                    bail!("the robot left the run");
                }
                Err(e) => {
                    log::warn!("orchestrator: {e}");
                    self.refuse_robot(active, &entries, Refusal::OutOfOrder)?;
                }
            }
            if self.robot_busy() {
                break;
            }
        }
        Ok(None)
    }

    /// Only the run's robot acts in it: the client of the accepted Hello;
    /// before it, a Hello from the robot process we started (any process's
    /// first Hello with --no-robot). Anything else is refused here.
    fn genuine(
        &mut self,
        active: &ControlRequest,
        entries: &[RobotRequest],
        kind: &Result<RequestKind, ipc::UnknownCode>,
    ) -> bool {
        let from = ipc::sender_pid(active);
        let genuine = match self.robot.client {
            Some(client) => active.origin() == client,
            None => {
                matches!(kind, Ok(RequestKind::Hello))
                    && self
                        .children
                        .robot_pid()
                        .is_none_or(|pid| from == Some(pid))
            }
        };
        if !genuine {
            self.rogue(format_args!(
                "a control request (kind {}) from process {from:?}, which is not the run's robot",
                entries[0].kind
            ));
            self.health.stats.refusals.count(Refusal::NotTheRobot);
            let replies: Vec<OrchestratorReply> = entries
                .iter()
                .map(|request| refused(request, Refusal::NotTheRobot))
                .collect();
            let _ = ipc::batch::respond(active, &replies);
        }
        genuine
    }

    /// The robot's `Hello`: its model must be ours; it is connected to the
    /// roster and welcomed once the swarm is up.
    fn hello(&mut self, active: ControlRequest, request: &RobotRequest) -> anyhow::Result<()> {
        if request.fingerprint != self.fingerprint {
            self.refuse_robot(active, &[*request], Refusal::ModelMismatch)?;
            bail!(
                "the robot's model differs from the orchestrator's: start both with the same --scenario (or --pomdp and --sources)"
            );
        }
        if self.robot.welcome.is_some() || self.robot.ready {
            return self.refuse_robot(active, &[*request], Refusal::OutOfOrder);
        }
        let from = ipc::sender_pid(&active);
        if !self.deaths.is_watched(ROBOT_KEY)
            && let Some(pid) = from
        {
            // A robot started by hand (`--no-robot`): its own
            // process, as iceoryx2 knows it, not a claimed pid.
            self.deaths
                .watch(ROBOT_KEY, pid)
                .context("watching the robot process")?;
        }
        self.robot.client = Some(active.origin());
        self.robot.pid = from;
        self.connect_robot_to_roster()?;
        self.robot.welcome = Some(active);
        self.send_welcome_if_ready()
    }

    /// Answers a control request with `replies` (one per entry) and wakes
    /// the robot.
    pub(super) fn reply_robot(
        &self,
        active: ControlRequest,
        replies: &[OrchestratorReply],
    ) -> anyhow::Result<()> {
        ipc::batch::respond(&active, replies)?;
        self.ports.robot_inbox.ring(Wake::Reply)?;
        Ok(())
    }

    /// Refuses every entry of a request with `refusal`.
    pub(super) fn refuse_robot(
        &mut self,
        active: ControlRequest,
        entries: &[RobotRequest],
        refusal: Refusal,
    ) -> anyhow::Result<()> {
        let replies: Vec<OrchestratorReply> = entries
            .iter()
            .map(|request| self.refusal_entry(request, refusal))
            .collect();
        self.reply_robot(active, &replies)
    }

    /// One refused entry: logged, counted, its reply.
    pub(super) fn refusal_entry(
        &mut self,
        request: &RobotRequest,
        refusal: Refusal,
    ) -> OrchestratorReply {
        log::warn!(
            "orchestrator: refused the robot's request (episode {} step {}): {}",
            request.episode,
            request.step,
            refusal.describe()
        );
        let mut reply = refused(request, refusal);
        reply.budget = self.budget;
        reply.spent = self
            .slots
            .get(request.slot as usize)
            .and_then(|s| s.step.as_ref())
            .map_or(0.0, |s| s.ledger.spent);
        self.health.stats.refusals.count(refusal);
        reply
    }

    pub(super) fn send_welcome_if_ready(&mut self) -> anyhow::Result<()> {
        if self.expected_uavs > 0 {
            return Ok(());
        }
        if let Some(active) = self.robot.welcome.take() {
            let mut reply = OrchestratorReply::new(ReplyKind::Welcome);
            reply.seed = self.args.experiment.seed;
            reply.budget = self.budget;
            reply.pid = std::process::id();
            reply.max_requests_per_step = self.args.max_requests_per_step;
            reply.batch = self.slots.len() as u32;
            reply.fingerprint = self.fingerprint;
            reply.roster_epoch = self.roster.epoch();
            // The robot numbers its episodes from this one.
            reply.episode = self.next_episode;
            self.reply_robot(active, &[reply])?;
            self.robot.ready = true;
            self.say(format_args!(
                "orchestrator: the robot is ready; episode {} starts",
                self.next_episode
            ));
        }
        Ok(())
    }

    /// The robot's `Act` batch: each entry closes its slot's previous step
    /// (and episode), then moves its world (the run's next episode, if the
    /// slot is free and one is left) or is answered `Shutdown`. The run is
    /// done once no episode is left and none is in flight.
    fn act(
        &mut self,
        active: ControlRequest,
        entries: &[RobotRequest],
    ) -> anyhow::Result<Option<Ended>> {
        let mut named = vec![false; self.slots.len()];
        let mut replies = Vec::with_capacity(entries.len());
        for request in entries {
            let reply = self.act_entry(request, &mut named)?;
            replies.push(reply);
        }
        if self.no_more_episodes() && self.slots.iter().all(|s| s.world.is_none()) {
            self.reply_robot(active, &replies)?;
            return Ok(Some(Ended::Done));
        }
        if let Some((active, replies)) = self.pacing.hold((active, replies), Instant::now) {
            self.reply_robot(active, &replies)?;
        }
        Ok(None)
    }

    /// One `Act` entry (`named`: the slots already named in this batch).
    fn act_entry(
        &mut self,
        request: &RobotRequest,
        named: &mut [bool],
    ) -> anyhow::Result<OrchestratorReply> {
        if !self.robot.ready {
            return Ok(self.refusal_entry(request, Refusal::OutOfOrder));
        }
        let slot = request.slot as usize;
        if named.get(slot).is_none_or(|&n| n) {
            return Ok(self.refusal_entry(request, Refusal::BadSlot));
        }
        named[slot] = true;
        if self.slots[slot].done {
            return Ok(shutdown(request));
        }
        // The expected (episode, step): the next step of the slot's
        // episode, or step 0 of the run's next one after its last step.
        let s: &Slot<'_> = &self.slots[slot];
        let starts = s.world.is_none() || s.step.as_ref().is_some_and(|st| st.last);
        let no_more = self.no_more_episodes();
        let expected = match &s.step {
            // Once no episode is left, the robot's later numbers (it counts
            // the slots answered `Shutdown` too) are all past the end.
            _ if starts => {
                request.step == 0
                    && (request.episode == self.next_episode
                        || (no_more && request.episode > self.next_episode))
            }
            Some(st) => (request.episode, request.step) == (s.episode, st.t + 1),
            None => false,
        };
        if !expected {
            return Ok(self.refusal_entry(request, Refusal::WrongStep));
        }
        let action = request.action as usize;
        if action >= self.task.pomdp().n_actions() {
            return Ok(self.refusal_entry(request, Refusal::BadAction));
        }
        self.close_record(slot, request.entropy)?;
        if let Some(st) = self.slots[slot].step.take() {
            self.record_step_summary(slot, &st);
            if st.last {
                self.end_episode(slot)?;
            }
        }
        if starts {
            if no_more || !self.claim_next_episode() {
                self.slots[slot].done = true;
                return Ok(shutdown(request));
            }
            let episode = self.next_episode;
            self.next_episode += 1;
            let s = &mut self.slots[slot];
            s.episode = episode;
            s.summary = super::EpisodeSummary::new(episode);
            s.world = Some(World::new(self.task, self.args.experiment.seed, episode));
        }
        let mut reply = self.move_world(slot, request.step, action)?;
        reply.slot = request.slot;
        Ok(reply)
    }

    /// Step `t` of slot `slot`'s episode: the world moves, the step and its
    /// record open; the `Moved` entry.
    fn move_world(
        &mut self,
        slot: usize,
        t: u64,
        action: usize,
    ) -> anyhow::Result<OrchestratorReply> {
        let epoch = self.roster.epoch();
        let s = &mut self.slots[slot];
        let Some(world) = s.world.as_mut() else {
            bail!("internal error: no world for episode {}", s.episode);
        };
        let transition = world.step(action);
        let last = transition.reached_goal || world.t() >= self.task.horizon();
        let mut reply = OrchestratorReply::new(ReplyKind::Moved);
        reply.episode = s.episode;
        reply.step = t;
        reply.own_reading = transition.own_reading as u32;
        reply.last_step = u32::from(last);
        reply.roster_epoch = epoch;
        reply.budget = self.budget;
        s.step = Some(Step {
            t,
            transition,
            last,
            ledger: StepLedger::default(),
            departed: Vec::new(),
        });
        let name = self.task.action_name(action);
        s.record = Some(OpenRecord::new(s.episode, t, name, &transition));
        Ok(reply)
    }

    /// Whether the run's episodes are all started: its end is `RunArgs`'s,
    /// or its span's as it stands (a worker may have cut it).
    fn no_more_episodes(&self) -> bool {
        let end = match &self.hooks.span {
            Some(span) => Some(span.end()),
            None => self.args.end_episode(),
        };
        end.is_some_and(|end| self.next_episode >= end)
    }

    /// Whether the run may start its next episode; with a span, that
    /// episode is then the run's and no steal can take it.
    fn claim_next_episode(&self) -> bool {
        match &self.hooks.span {
            Some(span) => span.start(self.next_episode),
            None => true,
        }
    }

    /// Sends the held `Moved` reply once it is due.
    pub(super) fn release_paced_reply(&mut self) -> anyhow::Result<()> {
        if self.pacing.due(Instant::now())
            && let Some((active, replies)) = self.pacing.release(Instant::now())
        {
            self.reply_robot(active, &replies)?;
        }
        Ok(())
    }
}

/// A `Refused` entry answering `request`.
pub(super) fn refused(request: &RobotRequest, refusal: Refusal) -> OrchestratorReply {
    let mut reply = OrchestratorReply::new(ReplyKind::Refused);
    reply.refusal = refusal.code();
    reply.episode = request.episode;
    reply.step = request.step;
    reply.slot = request.slot;
    reply
}

/// A `Shutdown` entry answering `request`: no more episodes for its slot.
fn shutdown(request: &RobotRequest) -> OrchestratorReply {
    let mut reply = OrchestratorReply::new(ReplyKind::Shutdown);
    reply.episode = request.episode;
    reply.step = request.step;
    reply.slot = request.slot;
    reply
}
