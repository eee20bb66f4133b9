//! A `Perceive` served: the budget check (the orchestrator is the only
//! authority, [`StepLedger::check`]), the chosen UAVs asked (and no other),
//! their readings gathered until each answered, died or missed the
//! deadline, and the `Readings` reply.
//!
//! [`StepLedger::check`]: super::ledger::StepLedger::check

use std::time::Instant;

use shared::ipc::{
    self, Active, ObserveReply, ObserveRequest, OrchestratorReply, Pending, Refusal, ReplyKind,
    RobotRequest, Wake,
};

use super::Run;

/// One UAV asked in the outstanding perception request.
pub(super) struct Asked {
    pub(super) uav_id: u32,
    pub(super) pending: Option<Pending<ObserveRequest, ObserveReply>>,
    pub(super) reading: Option<u32>,
    pub(super) missing: bool,
}

impl Asked {
    /// Whether its reply is there to be read.
    pub(super) fn has_response(&self) -> bool {
        self.pending.as_ref().is_some_and(|p| p.has_response())
    }

    /// Still waited for: no reading, not given up.
    pub(super) fn waiting(&self) -> bool {
        self.reading.is_none() && !self.missing
    }
}

/// A granted perception request waiting for its readings.
pub(super) struct Outstanding {
    pub(super) active: Active<RobotRequest, OrchestratorReply>,
    pub(super) asked: Vec<Asked>,
    pub(super) deadline: Instant,
}

impl Run<'_, '_> {
    pub(super) fn perceive(
        &mut self,
        active: Active<RobotRequest, OrchestratorReply>,
        request: &RobotRequest,
    ) -> anyhow::Result<()> {
        let refusal = self.check_perception(request);
        let ids: Vec<u32> = request.uavs().to_vec();
        let cost = ipc::request_cost(&ids, |id| self.cost_this_step(id));
        let Some(step) = self.step.as_mut() else {
            return self.refuse_robot(active, request, Refusal::OutOfOrder);
        };
        step.ledger.record(ids.clone(), refusal, cost);
        if let Some(open) = self.record.as_mut() {
            open.ledger = step.ledger.requests.clone();
        }
        if refusal != Refusal::None {
            return self.refuse_robot(active, request, refusal);
        }
        let asked = self.ask(&ids);
        if let Some(open) = self.record.as_mut() {
            open.record.mutual_information = request.mutual_information;
            open.optimal_mutual_information = request.optimal_mutual_information;
        }
        let deadline = Instant::now() + self.args.uav_deadline;
        if let Some(step) = self.step.as_mut() {
            step.outstanding = Some(Outstanding {
                active,
                asked,
                deadline,
            });
        }
        self.collect_readings()
    }

    /// The orchestrator's budget check: the only authority.
    fn check_perception(&self, request: &RobotRequest) -> Refusal {
        let Some(step) = &self.step else {
            return Refusal::OutOfOrder;
        };
        if request.episode != self.episode || request.step != step.t {
            return Refusal::WrongStep;
        }
        step.ledger.check(
            request,
            self.args.max_requests_per_step,
            self.budget,
            |id| self.cost_this_step(id),
        )
    }

    /// Sends an `ObserveRequest` of this step's true cell to each of `ids`
    /// (and wakes it); a UAV gone or suspended is missing at once.
    fn ask(&self, ids: &[u32]) -> Vec<Asked> {
        let Some(step) = self.step.as_ref() else {
            return Vec::new();
        };
        let true_cell = step.transition.next_cell as u32;
        let (episode, t) = (self.episode, step.t);
        let mut asked = Vec::with_capacity(ids.len());
        for &id in ids {
            let mut entry = Asked {
                uav_id: id,
                pending: None,
                reading: None,
                missing: false,
            };
            if let Some(uav) = self.uavs.get(&id).filter(|u| !u.suspended) {
                let sent = uav
                    .client
                    .loan_uninit()
                    .map_err(|e| format!("{e:?}"))
                    .and_then(|r| {
                        r.write_payload(ObserveRequest {
                            episode,
                            step: t,
                            true_cell,
                            reserved: 0,
                        })
                        .send()
                        .map_err(|e| format!("{e:?}"))
                    });
                match sent {
                    Ok(pending) => {
                        let _ = uav.notifier.ring(Wake::Observe);
                        entry.pending = Some(pending);
                    }
                    Err(e) => {
                        log::warn!("orchestrator: could not ask UAV {id}: {e}");
                        entry.missing = true;
                    }
                }
            } else {
                entry.missing = true;
            }
            asked.push(entry);
        }
        asked
    }

    /// Gathers the readings of the outstanding request; replies once every
    /// UAV answered, died or missed the deadline.
    pub(super) fn collect_readings(&mut self) -> anyhow::Result<()> {
        self.resume_answered()?;
        let late = self.gather_readings();
        for (id, pending) in late {
            self.suspend(id, pending)?;
        }
        self.reply_readings_if_complete()
    }

    /// A UAV that will not answer: its reading in the outstanding request is
    /// missing.
    pub(super) fn mark_missing(&mut self, id: u32) {
        if let Some(o) = self.step.as_mut().and_then(|s| s.outstanding.as_mut()) {
            for a in o
                .asked
                .iter_mut()
                .filter(|a| a.uav_id == id && a.reading.is_none())
            {
                a.missing = true;
                a.pending = None;
            }
        }
    }

    /// Reads the UAVs' replies; returns the UAVs that missed the deadline
    /// (with their pending request, whose reply would end a suspension).
    fn gather_readings(&mut self) -> Vec<(u32, Option<Pending<ObserveRequest, ObserveReply>>)> {
        let now = Instant::now();
        let mut late = Vec::new();
        let Some(outstanding) = self.step.as_mut().and_then(|s| s.outstanding.as_mut()) else {
            return late;
        };
        for asked in &mut outstanding.asked {
            if asked.reading.is_some() || asked.missing {
                continue;
            }
            if let Some(pending) = &asked.pending {
                match pending.receive() {
                    Ok(Some(reply)) => {
                        asked.reading = Some(reply.reading);
                        asked.pending = None;
                        self.health
                            .uav_lost
                            .update(u64::from(asked.uav_id), reply.lost_wakeups);
                        if let Some(uav) = self.uavs.get_mut(&asked.uav_id) {
                            uav.last_reply = Some(now);
                        }
                        self.health.progressed = true;
                    }
                    Ok(None) => {}
                    Err(e) => {
                        log::warn!("orchestrator: UAV {}: {e:?}", asked.uav_id);
                        asked.missing = true;
                        asked.pending = None;
                    }
                }
            }
            if asked.reading.is_none() && !asked.missing && now >= outstanding.deadline {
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

    /// Replies `Readings` once every UAV asked answered, died or missed the
    /// deadline.
    fn reply_readings_if_complete(&mut self) -> anyhow::Result<()> {
        let Some(step) = self.step.as_mut() else {
            return Ok(());
        };
        let Some(outstanding) = step.outstanding.as_mut() else {
            return Ok(());
        };
        if outstanding.asked.iter().any(Asked::waiting) {
            return Ok(());
        }
        let Some(outstanding) = step.outstanding.take() else {
            return Ok(());
        };
        step.ledger.missing += outstanding
            .asked
            .iter()
            .filter(|a| a.reading.is_none())
            .count() as u64;
        let mut reply = OrchestratorReply::new(ReplyKind::Readings);
        reply.episode = self.episode;
        reply.step = step.t;
        reply.spent = step.ledger.spent;
        reply.budget = self.budget;
        reply.n_uavs = outstanding.asked.len() as u32;
        for (i, a) in outstanding.asked.iter().enumerate() {
            reply.uav_ids[i] = a.uav_id;
            reply.readings[i] = a.reading.unwrap_or(0);
            reply.missing[i] = u8::from(a.reading.is_none());
        }
        if let Some(open) = self.record.as_mut() {
            open.set_readings(
                outstanding.asked.iter().map(|a| (a.uav_id, a.reading)),
                step.ledger.spent,
            );
        }
        self.reply_robot(outstanding.active, reply)
    }
}
