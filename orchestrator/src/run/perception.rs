//! A `Perceive` batch served: per entry (one per episode slot that asks)
//! the budget check (the orchestrator is the only authority,
//! [`StepLedger::check`]), then the chosen UAVs asked (and no other): one
//! `ObserveRequest` batch per UAV carrying every granted entry that names
//! it; their readings gathered until each UAV answered, died or missed the
//! deadline; one `Readings` reply with an entry per request entry.
//!
//! [`StepLedger::check`]: super::ledger::StepLedger::check

use std::collections::BTreeMap;
use std::time::Instant;

use ipc::{
    self, ControlRequest, ObservePending, ObserveRequest, OrchestratorReply, Refusal, ReplyKind,
    RobotRequest, Wake,
};
use shared::problem::Problem;

use super::Run;
use super::swarm::Attached;

/// One UAV asked in the outstanding batch: one request for all the entries
/// that name it.
pub(super) struct Asked {
    pub(super) uav_id: u32,
    pub(super) pending: Option<ObservePending>,
    /// The entries that name it: (entry index, position in its UAV list).
    pub(super) wanted: Vec<(usize, usize)>,
    /// It answered (whatever entries its reply held).
    pub(super) answered: bool,
    /// It died, missed the deadline or could not be asked.
    pub(super) missing: bool,
}

impl Asked {
    /// Whether its reply is there to be read.
    pub(super) fn has_response(&self) -> bool {
        self.pending.as_ref().is_some_and(|p| p.has_response())
    }

    /// Still waited for: no reply, not given up.
    pub(super) fn waiting(&self) -> bool {
        !self.answered && !self.missing
    }
}

/// One entry of the outstanding batch.
pub(super) struct Entry {
    pub(super) request: RobotRequest,
    /// `None` if granted.
    pub(super) refusal: Option<Refusal>,
    /// The readings of its UAVs, in its order (`None`: missing so far).
    pub(super) readings: Vec<Option<u32>>,
}

/// A perception batch waiting for its readings.
pub(super) struct Outstanding {
    pub(super) active: ControlRequest,
    pub(super) entries: Vec<Entry>,
    pub(super) asked: Vec<Asked>,
    pub(super) deadline: Instant,
}

impl Run<'_, '_> {
    /// A `Perceive` batch: every entry checked and charged (or refused) on
    /// its own, then the UAVs of the granted ones asked.
    pub(super) fn perceive(
        &mut self,
        active: ControlRequest,
        requests: &[RobotRequest],
    ) -> anyhow::Result<()> {
        let mut named = vec![false; self.slots.len()];
        let mut entries = Vec::with_capacity(requests.len());
        for request in requests {
            let refusal = self.charge(request, &mut named);
            if refusal != Refusal::None {
                // Said and counted as any refusal; answered with the batch.
                let _ = self.refusal_entry(request, refusal);
            }
            entries.push(Entry {
                request: *request,
                refusal: (refusal != Refusal::None).then_some(refusal),
                readings: vec![None; request.uavs().len()],
            });
        }
        let asked = self.ask(&entries);
        self.outstanding = Some(Outstanding {
            active,
            entries,
            asked,
            deadline: Instant::now() + self.args.uav_deadline,
        });
        self.collect_readings()
    }

    /// The budget check of one entry and its ledger line: the refusal, or
    /// `Refusal::None` with the entry's UAVs charged.
    fn charge(&mut self, request: &RobotRequest, named: &mut [bool]) -> Refusal {
        let slot = request.slot as usize;
        if named.get(slot).is_none_or(|&n| n) {
            return Refusal::BadSlot;
        }
        named[slot] = true;
        let refusal = self.check_perception(slot, request);
        let ids: Vec<u32> = request.uavs().to_vec();
        let cost = shared::select::request_cost(&ids, |id| self.cost_this_step(slot, id));
        let s = &mut self.slots[slot];
        let Some(step) = s.step.as_mut() else {
            return Refusal::OutOfOrder;
        };
        step.ledger.record(ids, refusal, cost);
        if let Some(open) = s.record.as_mut() {
            open.ledger = step.ledger.requests.clone();
            if refusal == Refusal::None {
                open.record.mutual_information = request.mutual_information;
                open.optimal_mutual_information = request.optimal_mutual_information;
            }
        }
        refusal
    }

    /// The orchestrator's budget check: the only authority.
    fn check_perception(&self, slot: usize, request: &RobotRequest) -> Refusal {
        let s = &self.slots[slot];
        let Some(step) = &s.step else {
            return Refusal::OutOfOrder;
        };
        if s.world.is_none() || request.episode != s.episode || request.step != step.t {
            return Refusal::WrongStep;
        }
        step.ledger.check(
            request,
            self.args.max_requests_per_step,
            self.budget,
            |id| self.cost_this_step(slot, id),
        )
    }

    /// Sends each UAV named by a granted entry one `ObserveRequest` batch
    /// (an entry per episode that names it: its step and true cell) and
    /// wakes it; a UAV gone or suspended is missing at once.
    fn ask(&self, entries: &[Entry]) -> Vec<Asked> {
        let mut by_uav: BTreeMap<u32, Vec<(usize, usize)>> = BTreeMap::new();
        for (i, entry) in entries.iter().enumerate() {
            if entry.refusal.is_none() {
                for (k, &id) in entry.request.uavs().iter().enumerate() {
                    by_uav.entry(id).or_default().push((i, k));
                }
            }
        }
        let mut asked = Vec::with_capacity(by_uav.len());
        for (id, wanted) in by_uav {
            let mut uav = Asked {
                uav_id: id,
                pending: None,
                wanted,
                answered: false,
                missing: false,
            };
            match self.uavs.get(&id).filter(|u| !u.suspended) {
                Some(attached) => {
                    let batch: Vec<ObserveRequest> = uav
                        .wanted
                        .iter()
                        .map(|&(i, _)| self.observe_request(&entries[i].request, id))
                        .collect();
                    match ipc::batch::send(&attached.client, &batch) {
                        Ok(pending) => {
                            let _ = attached.notifier.ring(Wake::Observe);
                            uav.pending = Some(pending);
                        }
                        Err(e) => {
                            log::warn!("orchestrator: could not ask UAV {id}: {e}");
                            uav.missing = true;
                        }
                    }
                }
                None => uav.missing = true,
            }
            asked.push(uav);
        }
        asked
    }

    /// The `ObserveRequest` of a granted entry to UAV `uav_id`: its slot's
    /// step, true cell `s_{t+1}` and the reading's draw.
    fn observe_request(&self, request: &RobotRequest, uav_id: u32) -> ObserveRequest {
        let true_cell = self.slots[request.slot as usize]
            .step
            .as_ref()
            .map_or(0, |s| s.transition.next_cell as u32);
        ObserveRequest {
            episode: request.episode,
            step: request.step,
            true_cell,
            reserved: 0,
            draw: shared::episode::uav_draw(
                self.args.experiment.seed,
                uav_id,
                request.episode,
                request.step,
            ),
        }
    }

    /// Gathers the readings of the outstanding batch; replies once every
    /// UAV answered, died or missed the deadline.
    pub(super) fn collect_readings(&mut self) -> anyhow::Result<()> {
        self.resume_answered()?;
        let late = self.gather_readings();
        for (id, pending) in late {
            self.suspend(id, pending)?;
        }
        self.reply_readings_if_complete()
    }

    /// A UAV that will not answer: its readings in the outstanding batch
    /// are missing.
    pub(super) fn mark_missing(&mut self, id: u32) {
        if let Some(o) = self.outstanding.as_mut() {
            for a in o.asked.iter_mut().filter(|a| a.uav_id == id && !a.answered) {
                a.missing = true;
                a.pending = None;
            }
        }
    }

    /// Reads the UAVs' replies; returns the UAVs that missed the deadline
    /// (with their pending request, whose reply would end a suspension).
    fn gather_readings(&mut self) -> Vec<(u32, Option<ObservePending>)> {
        let now = Instant::now();
        let mut late = Vec::new();
        let Some(outstanding) = self.outstanding.as_mut() else {
            return late;
        };
        for asked in &mut outstanding.asked {
            if !asked.waiting() {
                continue;
            }
            if let Some(pending) = &asked.pending {
                match ipc::batch::receive(pending) {
                    Ok(Some(replies)) => {
                        asked.answered = true;
                        asked.pending = None;
                        let uav = self.uavs.get(&asked.uav_id);
                        for reply in &replies {
                            self.health
                                .uav_lost
                                .update(u64::from(asked.uav_id), reply.lost_wakeups);
                        }
                        let bound = |step| uav.and_then(|u| reading_bound(self.problem, u, step));
                        let bad = &mut self.health.stats.bad_readings;
                        fold_replies(&replies, asked, &mut outstanding.entries, bound, bad);
                        if let Some(uav) = self.uavs.get_mut(&asked.uav_id) {
                            uav.last_reply = Some(now);
                        }
                        self.health.progressed = true;
                    }
                    Ok(None) => {}
                    Err(e) => {
                        log::warn!("orchestrator: UAV {}: {e}", asked.uav_id);
                        asked.missing = true;
                        asked.pending = None;
                    }
                }
            }
            if asked.waiting() && now >= outstanding.deadline {
                log::warn!(
                    "orchestrator: UAV {} did not answer within {:.1} s; its reading is missing",
                    asked.uav_id,
                    self.args.uav_deadline.as_secs_f64()
                );
                asked.missing = true;
                late.push((asked.uav_id, asked.pending.take()));
            }
        }
        late
    }

    /// Replies once every UAV asked answered, died or missed the deadline:
    /// one entry per request entry (`Readings`, or `Refused` with its
    /// reason), each slot's record and ledger completed.
    fn reply_readings_if_complete(&mut self) -> anyhow::Result<()> {
        if self
            .outstanding
            .as_ref()
            .is_none_or(|o| o.asked.iter().any(Asked::waiting))
        {
            return Ok(());
        }
        let Some(outstanding) = self.outstanding.take() else {
            return Ok(());
        };
        let mut replies = Vec::with_capacity(outstanding.entries.len());
        for entry in &outstanding.entries {
            let request = &entry.request;
            let slot = request.slot as usize;
            let spent = self
                .slots
                .get(slot)
                .and_then(|s| s.step.as_ref())
                .map_or(0.0, |s| s.ledger.spent);
            if let Some(refusal) = entry.refusal {
                let mut reply = super::control::refused(request, refusal);
                reply.spent = spent;
                reply.budget = self.budget;
                replies.push(reply);
                continue;
            }
            let mut reply = OrchestratorReply::new(ReplyKind::Readings);
            reply.episode = request.episode;
            reply.step = request.step;
            reply.slot = request.slot;
            reply.spent = spent;
            reply.budget = self.budget;
            let ids = request.uavs();
            reply.n_uavs = ids.len() as u32;
            for (i, (&id, reading)) in ids.iter().zip(&entry.readings).enumerate() {
                reply.uav_ids[i] = id;
                reply.readings[i] = reading.unwrap_or(0);
                reply.missing[i] = u8::from(reading.is_none());
            }
            let s = &mut self.slots[slot];
            if let Some(step) = s.step.as_mut() {
                step.ledger.missing += entry.readings.iter().filter(|r| r.is_none()).count() as u64;
                if let Some(open) = s.record.as_mut() {
                    open.set_readings(
                        ids.iter().copied().zip(entry.readings.iter().copied()),
                        spent,
                    );
                }
            }
            replies.push(reply);
        }
        self.reply_robot(outstanding.active, &replies)
    }
}

/// Folds one UAV's reply batch into the outstanding `entries`: an entry
/// lands in the slot of the exchange it names. Garbage, a reading outside
/// the UAV's source (`bound` at the entry's step), an entry for another UAV
/// or for an exchange not asked of it, is refused and counted in `bad`
/// (logged, the first ten): its slot stays missing, never folded.
fn fold_replies(
    replies: &[ipc::ObserveReply],
    asked: &Asked,
    entries: &mut [Entry],
    bound: impl Fn(u64) -> Option<usize>,
    bad: &mut u64,
) {
    let mut refuse = |why: std::fmt::Arguments<'_>| {
        *bad += 1;
        if *bad <= 10 {
            log::warn!(
                "orchestrator: refused a reply of UAV {}: {why}",
                asked.uav_id
            );
        }
    };
    for reply in replies {
        let n = bound(reply.step);
        if n.is_none_or(|n| (reply.reading as usize) >= n) || reply.uav_id != asked.uav_id {
            refuse(format_args!(
                "episode {} step {}: reading {} of UAV {}, readings 0..{}",
                reply.episode,
                reply.step,
                reply.reading,
                reply.uav_id,
                n.unwrap_or(0)
            ));
            continue;
        }
        let mut matched = false;
        for &(i, k) in &asked.wanted {
            let r = &entries[i].request;
            if (r.episode, r.step) == (reply.episode, reply.step) {
                entries[i].readings[k] = Some(reply.reading);
                matched = true;
            }
        }
        if !matched {
            refuse(format_args!(
                "episode {} step {} was not asked of it",
                reply.episode, reply.step
            ));
        }
    }
}

/// How many readings UAV `uav`'s source has at `step`: the grid's cells for
/// a grid UAV (it reports a cell), a declared source's readings at that
/// step on a model file. `None`: the UAV serves no source the problem has.
fn reading_bound(problem: &Problem, uav: &Attached, step: u64) -> Option<usize> {
    match problem {
        Problem::Grid(grid) => Some(grid.n_cells()),
        Problem::File(_) => {
            let task = problem.task();
            let k = (uav.source as usize).checked_sub(1)?;
            let t = usize::try_from(step).ok()?;
            (k < task.source_count()).then(|| task.source_at(k, t).n_readings())
        }
    }
}
