//! The run's reliability counters (`orchestrator run --stats FILE`, the
//! summary line, the soak): what happened to the run, not to the robot's
//! episodes. [`RunStats`] is the stats file's contract: the run writes it,
//! the soak reads it back.

use std::path::Path;

use anyhow::Context;
use ipc::Refusal;
use serde::{Deserialize, Serialize};

/// Refused perception and control requests of the robot, by reason. On
/// reading, a missing reason reads as 0.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default)]
pub struct Refusals {
    pub over_budget: u64,
    pub unknown_uav: u64,
    pub duplicate_uav: u64,
    pub wrong_step: u64,
    pub too_many_requests: u64,
    pub too_many_uavs: u64,
    pub out_of_order: u64,
    pub model_mismatch: u64,
    pub bad_action: u64,
    pub not_the_robot: u64,
    pub bad_slot: u64,
}

impl Refusals {
    /// Counts one refusal.
    pub fn count(&mut self, refusal: Refusal) {
        let slot = match refusal {
            Refusal::None => return,
            Refusal::OverBudget => &mut self.over_budget,
            Refusal::UnknownUav => &mut self.unknown_uav,
            Refusal::DuplicateUav => &mut self.duplicate_uav,
            Refusal::WrongStep => &mut self.wrong_step,
            Refusal::TooManyRequests => &mut self.too_many_requests,
            Refusal::TooManyUavs => &mut self.too_many_uavs,
            Refusal::OutOfOrder => &mut self.out_of_order,
            Refusal::ModelMismatch => &mut self.model_mismatch,
            Refusal::BadAction => &mut self.bad_action,
            Refusal::NotTheRobot => &mut self.not_the_robot,
            Refusal::BadSlot => &mut self.bad_slot,
        };
        *slot += 1;
    }

    /// Every reason with its count, in the order of the stats file.
    pub fn by_reason(&self) -> [(&'static str, u64); 11] {
        [
            ("over_budget", self.over_budget),
            ("unknown_uav", self.unknown_uav),
            ("duplicate_uav", self.duplicate_uav),
            ("wrong_step", self.wrong_step),
            ("too_many_requests", self.too_many_requests),
            ("too_many_uavs", self.too_many_uavs),
            ("out_of_order", self.out_of_order),
            ("model_mismatch", self.model_mismatch),
            ("bad_action", self.bad_action),
            ("not_the_robot", self.not_the_robot),
            ("bad_slot", self.bad_slot),
        ]
    }
}

/// The counters, as written to the stats file (atomically, about once a
/// second and once at the end). Every field is optional on reading: a
/// missing one reads as 0 (the soak names them, see
/// `soak::sampler::missing_fields`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct RunStats {
    /// Whether the run is still going (false in the last write).
    pub running: bool,
    /// Seconds since the orchestrator started serving.
    pub elapsed_s: f64,
    /// Finished episodes.
    pub episodes: u64,
    /// Finished steps.
    pub steps: u64,
    /// UAVs that joined the roster.
    pub joins: u64,
    /// UAVs that left cleanly.
    pub leaves: u64,
    /// UAV processes that died while attached.
    pub deaths: u64,
    /// UAVs suspended from the roster after a missed deadline.
    pub suspensions: u64,
    /// Suspended UAVs that answered again and rejoined the roster.
    pub resumptions: u64,
    /// Lost wake-ups found by a bounded wait's re-check, in every process of
    /// the run (orchestrator, robot, UAVs).
    pub lost_wakeups_recovered: u64,
    /// Gaps of more than [`super::watchdog::STALL`] without progress while
    /// a step was under way.
    pub stalls: u64,
    /// Steps that waited over [`super::watchdog::STALL`] for a robot that
    /// computed meanwhile (a heavy model's step): slow, not stalled.
    pub slow_robot_steps: u64,
    /// Requests from processes that are not the run's robot or the UAV they
    /// name (refused, never charged).
    pub rogue_requests: u64,
    /// Steps whose spending exceeded the budget (must stay 0).
    pub steps_over_budget: u64,
    /// UAV readings that never came.
    pub missing_readings: u64,
    /// UAV replies refused as garbage (a reading outside the UAV's source,
    /// an entry for another UAV): their readings count as missing.
    pub bad_readings: u64,
    /// The robot's refused requests, by reason.
    pub refusals: Refusals,
}

impl RunStats {
    /// Writes the counters to `path` atomically (a temporary file beside it,
    /// then a rename), so a reader never sees half a file.
    /// A FIFO, a device or a directory at `path` is refused, never
    /// replaced; not synced: it is rewritten every second from the event
    /// loop (`shared::files`).
    pub fn write_atomic(&self, path: &Path) -> anyhow::Result<()> {
        let json = serde_json::to_string(self).context("encoding the run's stats")?;
        shared::files::write_replacing_unsynced(path, format!("{json}\n").as_bytes())
            .context("writing the run's stats (--stats)")
    }
}

/// The sum of counters that other processes report cumulatively (each robot
/// or UAV process counts from 0; a restarted one starts again).
#[derive(Clone, Debug, Default)]
pub struct ReportedTotals {
    last: std::collections::BTreeMap<u64, u64>,
    total: u64,
}

impl ReportedTotals {
    /// Takes the cumulative `value` that reporter `key` sent; a value below
    /// the last one is a new process under the same key.
    pub fn update(&mut self, key: u64, value: u64) {
        let last = self.last.entry(key).or_insert(0);
        self.total += if value >= *last { value - *last } else { value };
        *last = value;
    }

    /// The sum over every reporter so far.
    pub fn total(&self) -> u64 {
        self.total
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refusals_are_counted_by_reason() {
        let mut r = Refusals::default();
        r.count(Refusal::OverBudget);
        r.count(Refusal::OverBudget);
        r.count(Refusal::None);
        r.count(Refusal::BadAction);
        assert_eq!(r.over_budget, 2);
        assert_eq!(r.bad_action, 1);
        assert_eq!(r.over_budget + r.bad_action + r.unknown_uav, 3);
    }

    #[test]
    fn the_reasons_are_the_fields_of_the_stats_file() {
        // A different count per reason, so a name paired with another
        // field's count shows.
        let mut r = Refusals::default();
        for (n, refusal) in [
            Refusal::OverBudget,
            Refusal::UnknownUav,
            Refusal::DuplicateUav,
            Refusal::WrongStep,
            Refusal::TooManyRequests,
            Refusal::TooManyUavs,
            Refusal::OutOfOrder,
            Refusal::ModelMismatch,
            Refusal::BadAction,
            Refusal::NotTheRobot,
        ]
        .into_iter()
        .enumerate()
        {
            for _ in 0..=n {
                r.count(refusal);
            }
        }
        let written = serde_json::to_value(r).unwrap();
        let listed: serde_json::Map<String, serde_json::Value> = r
            .by_reason()
            .into_iter()
            .map(|(reason, n)| (reason.to_string(), n.into()))
            .collect();
        assert_eq!(written, serde_json::Value::Object(listed));
    }

    #[test]
    fn the_stats_file_reads_back_and_a_partial_one_reads_as_zero() {
        let mut stats = RunStats {
            running: true,
            elapsed_s: 2.5,
            steps: 9,
            deaths: 1,
            ..RunStats::default()
        };
        stats.refusals.count(Refusal::WrongStep);
        let text = serde_json::to_string(&stats).unwrap();
        assert_eq!(serde_json::from_str::<RunStats>(&text).unwrap(), stats);
        let partial: RunStats =
            serde_json::from_str(r#"{"steps": 4, "refusals": {"bad_action": 1}}"#).unwrap();
        assert_eq!(partial.steps, 4);
        assert_eq!(partial.refusals.bad_action, 1);
        assert_eq!(
            RunStats {
                steps: 0,
                refusals: Refusals::default(),
                ..partial
            },
            RunStats::default()
        );
    }

    #[test]
    fn cumulative_reports_add_up_across_restarts() {
        let mut t = ReportedTotals::default();
        t.update(1, 2);
        t.update(1, 5);
        t.update(2, 1);
        // Process 1 restarted: counts from 0 again.
        t.update(1, 1);
        assert_eq!(t.total(), 5 + 1 + 1);
    }

    #[test]
    fn the_stats_file_is_replaced_whole() {
        let dir = std::env::temp_dir().join(format!("ap-stats-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("stats.json");
        let stats = RunStats {
            steps: 7,
            ..RunStats::default()
        };
        stats.write_atomic(&path).unwrap();
        let read: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        assert_eq!(read["steps"], 7);
        assert_eq!(read["refusals"]["over_budget"], 0);
        assert!(!dir.join("stats.json.tmp").exists());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
