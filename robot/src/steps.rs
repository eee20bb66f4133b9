//! The robot's steps: up to `batch` episodes in flight (the `Welcome`'s),
//! one per slot, each step one batched exchange per phase.
//!
//! A round is: one `Act` entry per live slot (its `a_t = π(b_t)`), one
//! reply with each slot's own reading (equation 1), the roster read up to
//! the reply's epoch, each slot's selection on its own belief and UAVs at
//! its own step (Algorithm 1), one `Perceive` entry per slot that asks
//! someone, one reply with each slot's readings (equation 4). A slot whose
//! episode ended takes the run's next episode at its next `Act` (the
//! orchestrator numbers them the same way: in slot order within a round);
//! a slot answered `Shutdown` is done. Every draw is keyed by (seed,
//! episode, step), so what a slot computes does not depend on the batch.

use std::time::Instant;

use anyhow::bail;
use ipc::{self, BeliefSnapshot, OrchestratorReply, ReplyKind, RequestKind, RobotRequest};
use shared::episode::Robot;
use shared::limits::MAX_UAVS_PER_REQUEST;
use shared::pbvi::Policy;
use shared::problem::Problem;
use shared::select::{Candidate, Selection, SelectionPolicy};
use shared::source::Source;

use crate::End;
use crate::link::Link;
use crate::phases::{StepPhases, nanos};
use crate::roster::{self, Listed};

/// One episode slot.
struct Slot<'p> {
    /// The episode under way (`None`: the slot takes the next one at its
    /// next `Act`).
    playing: Option<Playing<'p>>,
    /// `H(b)` after the slot's last completed step (NaN before its first):
    /// sent with its next `Act`, it completes that step's trace record.
    last_entropy: f64,
    /// Answered `Shutdown`: no more episodes for this slot.
    done: bool,
}

/// A slot's episode.
struct Playing<'p> {
    robot: Robot<'p>,
    episode: u64,
    t: u64,
    /// The action of this round's `Act`.
    action: usize,
    /// The step just moved was the episode's last.
    last_step: bool,
}

/// A slot's choice in a round, waiting for its readings.
struct Asking<'s> {
    slot: usize,
    listed: Vec<Listed>,
    candidates: Vec<Candidate<'s>>,
    chosen: Vec<usize>,
}

impl Link<'_, '_> {
    /// The run's steps, from the Welcome's episode until the orchestrator
    /// says the run is over (every slot answered `Shutdown`).
    pub(crate) fn steps(
        &mut self,
        problem: &Problem,
        policy: &Policy,
        selection: SelectionPolicy,
        welcome: &OrchestratorReply,
        orchestrator: &ipc::os::PidWatch,
    ) -> anyhow::Result<End> {
        let watch = Some(orchestrator);
        let batch = (welcome.batch as usize).clamp(1, shared::limits::MAX_BATCH);
        let mut slots: Vec<Slot<'_>> = (0..batch)
            .map(|_| Slot {
                playing: None,
                last_entropy: f64::NAN,
                done: false,
            })
            .collect();
        let mut next_episode = welcome.episode;
        let mut last_act: Option<Instant> = None;
        let start = |episode| Robot::new(problem.task(), policy, selection, welcome.seed, episode);
        loop {
            let acts = acts(&mut slots, &mut next_episode, &start);
            if acts.is_empty() {
                return Ok(End::Shutdown);
            }
            self.last_entropy = acts[0].entropy;
            let act_sent = Instant::now();
            if let (Some(phases), Some(last)) = (self.phases.as_mut(), last_act)
                && let Some(previous) = phases.last_mut()
            {
                previous.period = nanos(act_sent - last);
            }
            last_act = Some(act_sent);
            let mut current = StepPhases::default();
            let moved = match self.exchange_batch(&acts, watch)? {
                Ok(replies) => replies,
                Err(end) => return Ok(end),
            };
            let moved_at = Instant::now();
            current.act = nanos(moved_at - act_sent);
            let (moving, epoch) = own_readings(&mut slots, &acts, &moved)?;
            if moving.is_empty() {
                continue;
            }
            self.sync_roster(epoch, problem)?;
            current.update = nanos(moved_at.elapsed());
            // Steps 4 to 6: selection, one Perceive batch, equation (4).
            if let Some(end) = self.perceive(
                &mut slots,
                &moving,
                problem,
                welcome.budget,
                watch,
                &mut current,
            )? {
                return Ok(end);
            }
            let entropy_from = Instant::now();
            self.close_round(&mut slots, &moving);
            let done = Instant::now();
            current.update += nanos(done - entropy_from);
            current.step = nanos(done - act_sent);
            if let Some(phases) = self.phases.as_mut() {
                phases.push(current);
            }
        }
    }

    /// The end of a round for the slots in `moving`: each slot's entropy
    /// (sent with its next `Act`), its belief to the live view, its next
    /// step, or its slot freed after the episode's last step.
    fn close_round(&mut self, slots: &mut [Slot<'_>], moving: &[usize]) {
        for &i in moving {
            let slot = &mut slots[i];
            let Some(playing) = slot.playing.as_mut() else {
                continue;
            };
            slot.last_entropy = playing.robot.belief().entropy();
            self.publish_belief(
                &playing.robot,
                playing.episode,
                playing.t + 1,
                slot.last_entropy,
            );
            if playing.last_step {
                slot.playing = None;
            } else {
                playing.t += 1;
            }
        }
        if let Some(&first) = moving.first() {
            self.last_entropy = slots[first].last_entropy;
        }
    }

    /// Publishes `b_t` (the belief after all of step `t - 1`'s updates) for
    /// the live view, if the orchestrator watches (best effort: a display
    /// must never stop the run).
    fn publish_belief(&self, robot: &Robot<'_>, episode: u64, t: u64, entropy: f64) {
        if let Some(publisher) = &self.ports.belief
            && let Ok(sample) = publisher.loan_uninit()
        {
            let belief = robot.belief();
            let snapshot = BeliefSnapshot::of(episode, t, belief.as_slice(), entropy);
            let _ = sample.write_payload(snapshot).send();
        }
    }

    /// Steps 4 and 5 of every slot in `moving`: each chooses on its belief,
    /// one `Perceive` batch asks for all of them, each folds in its
    /// readings.
    fn perceive(
        &mut self,
        slots: &mut [Slot<'_>],
        moving: &[usize],
        problem: &Problem,
        budget: f64,
        orchestrator: Option<&ipc::os::PidWatch>,
        current: &mut StepPhases,
    ) -> anyhow::Result<Option<End>> {
        let select_from = Instant::now();
        // The roster at each slot's step (the source cache grows here).
        let mut listed_of = Vec::with_capacity(moving.len());
        for &i in moving {
            let t = slots[i].playing.as_ref().map_or(0, |p| p.t);
            listed_of.push(self.candidates_at(t, problem)?);
        }
        let this = &*self;
        let mut asking = Vec::new();
        let mut requests = Vec::new();
        let mut selection_failures = 0;
        for (&i, listed) in moving.iter().zip(listed_of) {
            let Some(playing) = slots[i].playing.as_ref() else {
                continue;
            };
            let Some((request, ask)) = this.choose_for(
                i,
                playing,
                listed,
                (problem, budget),
                &mut selection_failures,
            ) else {
                continue;
            };
            current.asked += request.n_uavs;
            requests.push(request);
            asking.push(ask);
        }
        let perceive_sent = Instant::now();
        current.select = nanos(perceive_sent - select_from);
        if requests.is_empty() {
            self.selection_failures += selection_failures;
            return Ok(None);
        }
        let replies = match this.exchange_batch(&requests, orchestrator)? {
            Ok(replies) => replies,
            Err(end) => return Ok(Some(end)),
        };
        let readings_at = Instant::now();
        current.perceive = nanos(readings_at - perceive_sent);
        fold_replies(slots, &asking, &requests, &replies)?;
        current.update += nanos(readings_at.elapsed());
        drop(asking);
        self.selection_failures += selection_failures;
        Ok(None)
    }

    /// Step 4 of one slot: its selection (Algorithm 1) among the UAVs
    /// `listed` at its step, on its belief; the `Perceive` entry and what
    /// folding its readings needs, or `None` if it asks nobody. A policy
    /// that cannot choose at a step (the orchestrator admits no join that
    /// would take `optimal` or `random-K` past the selection caps, but a
    /// robot started by hand may run another policy than the
    /// orchestrator's) asks nothing there: said the first time, counted in
    /// `failures`.
    fn choose_for<'s>(
        &'s self,
        slot: usize,
        playing: &Playing<'_>,
        listed: Vec<Listed>,
        (problem, budget): (&'s Problem, f64),
        failures: &mut u64,
    ) -> Option<(RobotRequest, Asking<'s>)> {
        let (episode, t) = (playing.episode, playing.t);
        // Only the UAVs whose source is known at `t`: `chosen` indexes both
        // vectors alike.
        let (listed, candidates): (Vec<Listed>, Vec<Candidate<'s>>) = listed
            .into_iter()
            .filter_map(|listed| {
                let source = roster::source_of(&self.sources, &listed, problem, t)?;
                let cost = listed.cost;
                Some((listed, Candidate { source, cost }))
            })
            .unzip();
        let selection = match playing.robot.choose(t as usize, &candidates, budget) {
            Ok(selection) => selection,
            Err(e) => {
                *failures += 1;
                if self.selection_failures + *failures == 1 {
                    log::warn!(
                        "robot: episode {episode} step {t}: the policy cannot choose among {} UAV(s): {e}; it asks no UAV at such steps, and the run goes on",
                        candidates.len()
                    );
                }
                Selection::empty()
            }
        };
        if selection.chosen.is_empty() {
            return None;
        }
        let mut request = RobotRequest::new(RequestKind::Perceive);
        request.slot = slot as u32;
        request.episode = episode;
        request.step = t;
        request.mutual_information = selection.mutual_information;
        if self.audit_optimal && !self.audit_failed.get() {
            match playing
                .robot
                .optimal_mutual_information(&candidates, budget)
            {
                Ok(v) => request.optimal_mutual_information = v,
                Err(e) => {
                    log::warn!(
                        "robot: --audit-optimal skipped from episode {episode} step {t}: {e}"
                    );
                    self.audit_failed.set(true);
                }
            }
        }
        if selection.chosen.len() > MAX_UAVS_PER_REQUEST {
            log::warn!(
                "robot: episode {episode} step {t}: the policy chose {} UAVs; a request carries at most {MAX_UAVS_PER_REQUEST}: asking the first {MAX_UAVS_PER_REQUEST}",
                selection.chosen.len()
            );
        }
        let chosen = selection.chosen[..selection.chosen.len().min(MAX_UAVS_PER_REQUEST)].to_vec();
        for (id, &k) in request.uav_ids.iter_mut().zip(&chosen) {
            *id = listed[k].id;
        }
        request.n_uavs = chosen.len() as u32;
        Some((
            request,
            Asking {
                slot,
                listed,
                candidates,
                chosen,
            },
        ))
    }
}

/// Step 1 of every live slot: one `Act` entry each, `a_t = π(b_t)`; a slot
/// without an episode starts the run's next one (`start`), numbered in slot
/// order as the orchestrator numbers them.
fn acts<'p>(
    slots: &mut [Slot<'p>],
    next_episode: &mut u64,
    start: &impl Fn(u64) -> Robot<'p>,
) -> Vec<RobotRequest> {
    let mut acts = Vec::with_capacity(slots.len());
    for (i, slot) in slots.iter_mut().enumerate() {
        if slot.done {
            continue;
        }
        let playing = slot.playing.get_or_insert_with(|| {
            let episode = *next_episode;
            *next_episode += 1;
            Playing {
                robot: start(episode),
                episode,
                t: 0,
                action: 0,
                last_step: false,
            }
        });
        playing.action = playing.robot.act();
        let mut act = RobotRequest::new(RequestKind::Act);
        act.slot = i as u32;
        act.episode = playing.episode;
        act.step = playing.t;
        act.action = playing.action as u32;
        act.entropy = slot.last_entropy;
        acts.push(act);
    }
    acts
}

/// Steps 2 and 3 of every slot the `moved` replies answer: equation (1)
/// with its own reading, or the slot done on `Shutdown`. The slots that
/// moved, and the roster epoch to read up to.
fn own_readings(
    slots: &mut [Slot<'_>],
    acts: &[RobotRequest],
    moved: &[OrchestratorReply],
) -> anyhow::Result<(Vec<usize>, u64)> {
    let mut epoch = 0;
    let mut moving = Vec::with_capacity(acts.len());
    for (act, reply) in acts.iter().zip(moved) {
        let slot = &mut slots[act.slot as usize];
        match ReplyKind::from_code(reply.kind)? {
            ReplyKind::Moved => {}
            ReplyKind::Shutdown => {
                slot.done = true;
                slot.playing = None;
                continue;
            }
            other => bail!(
                "unexpected reply {other:?} to the action of episode {} step {}: {}",
                act.episode,
                act.step,
                ipc::Refusal::from_code(reply.refusal)?.describe()
            ),
        }
        let Some(playing) = slot.playing.as_mut() else {
            bail!("internal error: slot {} moved without an episode", act.slot);
        };
        playing
            .robot
            .observe_own(playing.action, reply.own_reading as usize)?;
        playing.last_step = reply.last_step != 0;
        epoch = epoch.max(reply.roster_epoch);
        moving.push(act.slot as usize);
    }
    Ok((moving, epoch))
}

/// Step 6 of every slot that asked: equation (4) with the readings its
/// entry of the reply carries (a refused entry, or readings its belief
/// cannot take, are said and left out).
fn fold_replies(
    slots: &mut [Slot<'_>],
    asking: &[Asking<'_>],
    requests: &[RobotRequest],
    replies: &[OrchestratorReply],
) -> anyhow::Result<()> {
    for ((ask, request), reply) in asking.iter().zip(requests).zip(replies) {
        let (episode, t) = (request.episode, request.step);
        let refusal = ipc::Refusal::from_code(reply.refusal)?;
        if refusal != ipc::Refusal::None {
            log::warn!(
                "robot: episode {episode} step {t}: perception request refused: {}",
                refusal.describe()
            );
            continue;
        }
        let readings = readings_of(reply, ask, (episode, t));
        let Some(playing) = slots[ask.slot].playing.as_mut() else {
            continue;
        };
        if let Err(e) = playing.robot.fold_readings(readings) {
            log::warn!("robot: episode {episode} step {t}: readings ignored: {e}");
        }
    }
    Ok(())
}

/// The readings `reply` carries for the slot's chosen candidates, each with
/// its UAV's source; a missing reading or one its source cannot give is
/// logged and left out.
fn readings_of<'s>(
    reply: &OrchestratorReply,
    ask: &Asking<'s>,
    (episode, t): (u64, u64),
) -> Vec<(&'s Source, usize)> {
    let mut readings = Vec::new();
    for (i, &k) in ask.chosen.iter().enumerate() {
        let id = ask.listed[k].id;
        if reply.missing.get(i).is_none_or(|&m| m != 0) {
            log::warn!("robot: episode {episode} step {t}: UAV {id} sent no reading");
            continue;
        }
        let reading = reply.readings[i] as usize;
        let source = ask.candidates[k].source;
        if reading >= source.n_readings() {
            log::warn!(
                "robot: ignoring reading {reading} of UAV {id}: its source has readings 0..{}",
                source.n_readings()
            );
            continue;
        }
        readings.push((source, reading));
    }
    readings
}
