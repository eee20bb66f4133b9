//! The robot's control channel: who the run's robot is (the client of the
//! accepted `Hello`), its requests served one at a time (`Hello`, `Act`,
//! `Perceive`, `Bye`), the `Welcome` once the swarm is up, and `Act`: the
//! world's step, the trace record opened, the `Moved` reply (held back when
//! paced).

use std::time::Instant;

use anyhow::{Context, bail};
use iceoryx2::identifiers::UniqueClientId;
use shared::episode::World;
use shared::ipc::{
    self, Active, OrchestratorReply, Refusal, ReplyKind, RequestKind, RobotRequest, Wake,
};

use super::children::ROBOT_KEY;
use super::event_loop::Ended;
use super::ledger::StepLedger;
use super::trace::OpenRecord;
use super::{Run, Step};

/// The run's robot, as the control channel knows it.
#[derive(Default)]
pub(super) struct RobotLink {
    /// Its control-channel client, fixed by its accepted `Hello`: requests
    /// from any other client are refused and counted.
    client: Option<UniqueClientId>,
    /// Its `Hello`, answered once the swarm is up.
    welcome: Option<Active<RobotRequest, OrchestratorReply>>,
    /// Welcomed: its `Act`s are served.
    pub(super) ready: bool,
    /// Its last request: when, what, episode and step (the watchdog's
    /// report).
    pub(super) last_request: Option<(Instant, &'static str, u64, u64)>,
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
        self.pacing.is_holding() || self.step.as_ref().is_some_and(|s| s.outstanding.is_some())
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
            let request = *active;
            let kind = RequestKind::from_code(request.kind);
            if !self.genuine(&active, &request, &kind) {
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
                    if let Some(ended) = self.act(active, &request)? {
                        return Ok(Some(ended));
                    }
                }
                Ok(RequestKind::Perceive) => self.perceive(active, &request)?,
                Ok(RequestKind::Bye) => {
                    self.close_record(request.entropy)?;
                    bail!("the robot left the run");
                }
                Err(e) => {
                    log::warn!("orchestrator: {e}");
                    self.refuse_robot(active, &request, Refusal::OutOfOrder)?;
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
        active: &Active<RobotRequest, OrchestratorReply>,
        request: &RobotRequest,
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
                request.kind
            ));
            self.health.stats.refusals.count(Refusal::NotTheRobot);
            let mut reply = OrchestratorReply::new(ReplyKind::Refused);
            reply.refusal = Refusal::NotTheRobot.code();
            reply.episode = request.episode;
            reply.step = request.step;
            let _ = active.loan_uninit().map(|r| r.write_payload(reply).send());
        }
        genuine
    }

    /// The robot's `Hello`: its model must be ours; it is connected to the
    /// roster and welcomed once the swarm is up.
    fn hello(
        &mut self,
        active: Active<RobotRequest, OrchestratorReply>,
        request: &RobotRequest,
    ) -> anyhow::Result<()> {
        if request.fingerprint != self.fingerprint {
            self.refuse_robot(active, request, Refusal::ModelMismatch)?;
            bail!(
                "the robot's model differs from the orchestrator's: start both with the same --scenario (or --pomdp and --sources)"
            );
        }
        if self.robot.welcome.is_some() || self.robot.ready {
            return self.refuse_robot(active, request, Refusal::OutOfOrder);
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
        self.connect_robot_to_roster()?;
        self.robot.welcome = Some(active);
        self.send_welcome_if_ready()
    }

    pub(super) fn reply_robot(
        &self,
        active: Active<RobotRequest, OrchestratorReply>,
        reply: OrchestratorReply,
    ) -> anyhow::Result<()> {
        active
            .loan_uninit()
            .map_err(|e| ipc::IpcError::from_iox("loaning a reply", e))?
            .write_payload(reply)
            .send()
            .map_err(|e| ipc::IpcError::from_iox("replying to the robot", e))?;
        self.ports.robot_inbox.ring(Wake::Reply)?;
        Ok(())
    }

    pub(super) fn refuse_robot(
        &mut self,
        active: Active<RobotRequest, OrchestratorReply>,
        request: &RobotRequest,
        refusal: Refusal,
    ) -> anyhow::Result<()> {
        log::warn!(
            "orchestrator: refused the robot's request (episode {} step {}): {}",
            request.episode,
            request.step,
            refusal.describe()
        );
        let mut reply = OrchestratorReply::new(ReplyKind::Refused);
        reply.refusal = refusal.code();
        reply.episode = request.episode;
        reply.step = request.step;
        reply.budget = self.budget;
        reply.spent = self.step.as_ref().map_or(0.0, |s| s.ledger.spent);
        self.health.stats.refusals.count(refusal);
        self.reply_robot(active, reply)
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
            reply.fingerprint = self.fingerprint;
            reply.roster_epoch = self.roster.epoch();
            // The robot numbers its episodes from this one.
            reply.episode = self.episode;
            self.reply_robot(active, reply)?;
            self.robot.ready = true;
            self.say(format_args!(
                "orchestrator: the robot is ready; episode {} starts",
                self.episode
            ));
        }
        Ok(())
    }

    /// The robot's `Act`: closes the previous step (and episode), then, if
    /// the run goes on, moves the world and replies `Moved`.
    fn act(
        &mut self,
        active: Active<RobotRequest, OrchestratorReply>,
        request: &RobotRequest,
    ) -> anyhow::Result<Option<Ended>> {
        if !self.robot.ready {
            self.refuse_robot(active, request, Refusal::OutOfOrder)?;
            return Ok(None);
        }
        // The expected (episode, step): the next step of this episode, or
        // step 0 of the next one after the last step.
        let (expect_episode, expect_t) = match &self.step {
            Some(s) if s.last => (self.episode + 1, 0),
            Some(s) => (self.episode, s.t + 1),
            None => (self.episode, 0),
        };
        if request.episode != expect_episode || request.step != expect_t {
            self.refuse_robot(active, request, Refusal::WrongStep)?;
            return Ok(None);
        }
        let action = request.action as usize;
        if action >= self.task.pomdp().n_actions() {
            self.refuse_robot(active, request, Refusal::BadAction)?;
            return Ok(None);
        }
        self.close_record(request.entropy)?;
        if let Some(s) = self.step.take() {
            self.record_step_summary(&s);
            if s.last {
                self.end_episode();
                self.episode += 1;
            }
        }
        if self
            .args
            .end_episode()
            .is_some_and(|end| self.episode >= end)
        {
            let mut reply = OrchestratorReply::new(ReplyKind::Shutdown);
            reply.episode = request.episode;
            reply.step = request.step;
            self.reply_robot(active, reply)?;
            return Ok(Some(Ended::Done));
        }
        let reply = self.move_world(request.step, action)?;
        if let Some((active, reply)) = self.pacing.hold((active, reply), Instant::now) {
            self.reply_robot(active, reply)?;
        }
        Ok(None)
    }

    /// Step `t` of the current episode (a new world at step 0): the world
    /// moves, the step and its record open; the `Moved` reply.
    fn move_world(&mut self, t: u64, action: usize) -> anyhow::Result<OrchestratorReply> {
        if t == 0 {
            self.world = Some(World::new(
                self.task,
                self.args.experiment.seed,
                self.episode,
            ));
        }
        let Some(world) = self.world.as_mut() else {
            bail!("internal error: no world for episode {}", self.episode);
        };
        let transition = world.step(action);
        let last = transition.reached_goal || world.t() >= self.task.horizon();
        let mut reply = OrchestratorReply::new(ReplyKind::Moved);
        reply.episode = self.episode;
        reply.step = t;
        reply.own_reading = transition.own_reading as u32;
        reply.last_step = u32::from(last);
        reply.roster_epoch = self.roster.epoch();
        reply.budget = self.budget;
        self.step = Some(Step {
            t,
            transition,
            last,
            ledger: StepLedger::default(),
            outstanding: None,
            departed: Vec::new(),
        });
        let name = self.task.action_name(action);
        self.record = Some(OpenRecord::new(self.episode, t, name, &transition));
        Ok(reply)
    }

    /// Sends the held `Moved` reply once it is due.
    pub(super) fn release_paced_reply(&mut self) -> anyhow::Result<()> {
        if self.pacing.due(Instant::now())
            && let Some((active, reply)) = self.pacing.release(Instant::now())
        {
            self.reply_robot(active, reply)?;
        }
        Ok(())
    }
}
