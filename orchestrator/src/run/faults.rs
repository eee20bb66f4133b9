//! The roster's faults: UAVs that departed after the robot's choice, UAVs
//! suspended after a missed deadline and resumed when they answer.

use std::time::Instant;

use ipc::{ObservePending, RosterChange};

use super::Run;

impl Run<'_, '_> {
    /// An attached UAV's cost (a suspended one is not in the roster).
    pub(super) fn cost_of(&self, id: u32) -> Option<f64> {
        self.uavs.get(&id).filter(|u| !u.suspended).map(|u| u.cost)
    }

    /// The cost of a UAV the robot may name at slot `slot`'s step:
    /// attached, or in the roster it was given and departed since.
    pub(super) fn cost_this_step(&self, slot: usize, id: u32) -> Option<f64> {
        self.cost_of(id).or_else(|| {
            self.slots
                .get(slot)
                .and_then(|s| s.step.as_ref())
                .and_then(|s| s.departed.iter().find(|&&(d, _)| d == id))
                .map(|&(_, cost)| cost)
        })
    }

    /// A UAV leaves the roster (death, leave, suspension): a request of this
    /// step that names it is still served for the others.
    pub(super) fn depart(&mut self, id: u32, cost: f64, was_suspended: bool) {
        self.suspended.remove(&id);
        if was_suspended {
            return;
        }
        for step in self.slots.iter_mut().filter_map(|s| s.step.as_mut()) {
            step.departed.push((id, cost));
        }
    }

    /// A UAV missed its deadline: out of the roster until it answers (the
    /// robot sees it like a leave from the next step), so a hung UAV costs
    /// one deadline, not one per step. The other UAVs of its process (a
    /// gateway's remote UAVs share its pid) go with it: a stopped gateway
    /// costs one deadline, not one per UAV behind it; they are back when it
    /// answers ([`Run::resume_answered`]).
    pub(super) fn suspend(&mut self, id: u32, late: Option<ObservePending>) -> anyhow::Result<()> {
        let Some(pid) = self.suspend_one(id, late) else {
            return Ok(());
        };
        log::warn!(
            "orchestrator: UAV {id} (pid {pid}) missed its deadline; suspended from the roster until it answers"
        );
        self.publish_roster(RosterChange::Suspended, id, 0.0, None)?;
        let siblings: Vec<u32> = self
            .uavs
            .iter()
            .filter(|(_, u)| u.pid == pid && !u.suspended)
            .map(|(&sibling, _)| sibling)
            .collect();
        if !siblings.is_empty() {
            log::warn!(
                "orchestrator: {} more UAV(s) of process {pid} suspended with it: {siblings:?}",
                siblings.len()
            );
        }
        for sibling in siblings {
            self.suspend_one(sibling, None);
            self.publish_roster(RosterChange::Suspended, sibling, 0.0, None)?;
        }
        Ok(())
    }

    /// Marks `id` suspended (its late request, if it missed one); its pid,
    /// or `None` if it is not attached or already suspended.
    fn suspend_one(&mut self, id: u32, late: Option<ObservePending>) -> Option<u32> {
        let uav = self.uavs.get_mut(&id).filter(|u| !u.suspended)?;
        uav.suspended = true;
        uav.late = late;
        let (cost, pid) = (uav.cost, uav.pid);
        self.depart(id, cost, false);
        self.suspended.insert(id);
        self.health.stats.suspensions += 1;
        Some(pid)
    }

    /// The suspended UAVs of process `pid` that missed no request of their
    /// own (suspended with a sibling): back in the roster, as their process
    /// answers again or the sibling leaves.
    pub(super) fn resume_siblings(&mut self, pid: u32) -> anyhow::Result<()> {
        let siblings: Vec<u32> = self
            .suspended
            .iter()
            .copied()
            .filter(|id| {
                self.uavs
                    .get(id)
                    .is_some_and(|u| u.pid == pid && u.late.is_none())
            })
            .collect();
        for id in siblings {
            self.resume(id)?;
        }
        Ok(())
    }

    /// Suspended UAVs whose late reply came are back in the roster.
    pub(super) fn resume_answered(&mut self) -> anyhow::Result<()> {
        if self.suspended.is_empty() {
            return Ok(());
        }
        let answered: Vec<u32> = self
            .suspended
            .iter()
            .copied()
            .filter(|id| {
                self.uavs.get(id).is_some_and(|u| {
                    u.late
                        .as_ref()
                        .is_some_and(|p| matches!(p.receive(), Ok(Some(_))))
                })
            })
            .collect();
        for id in answered {
            let pid = self.uavs.get(&id).map(|u| u.pid);
            self.resume(id)?;
            if let Some(pid) = pid {
                self.resume_siblings(pid)?;
            }
        }
        Ok(())
    }

    /// Suspended UAV `id` is back in the roster from the next step.
    fn resume(&mut self, id: u32) -> anyhow::Result<()> {
        self.suspended.remove(&id);
        let Some(uav) = self.uavs.get_mut(&id) else {
            return Ok(());
        };
        uav.suspended = false;
        uav.late = None;
        uav.last_reply = Some(Instant::now());
        let details = (uav.source, uav.sensor, uav.patrol);
        let cost = uav.cost;
        self.health.stats.resumptions += 1;
        self.health.progressed = true;
        self.say(format_args!(
            "orchestrator: UAV {id} answered again; back in the roster from the next step"
        ));
        self.publish_roster(RosterChange::Resumed, id, cost, Some(details))
    }
}
