//! The trace (`--trace FILE`): one JSON line per step, written when the
//! robot's next request brings the belief entropy that completes the step's
//! record, with the step's budget ledger. Pure formatting, plus the buffered
//! file it goes to.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

use anyhow::Context;
use shared::episode::{StepRecord, Transition};
use shared::trace::{LedgerRequest, RunFields, TraceLedger, TraceLine};

use super::CollectedStep;

/// A step record waiting for the robot's entropy (sent with its next
/// request).
pub(super) struct OpenRecord {
    pub(super) episode: u64,
    pub(super) record: StepRecord,
    /// From the robot's audit (NaN: none).
    pub(super) optimal_mutual_information: f64,
    pub(super) ledger: Vec<LedgerRequest>,
    pub(super) missing: Vec<u32>,
}

impl OpenRecord {
    /// Step `t` of `episode`, just moved: no readings, nothing spent, the
    /// entropy still to come.
    pub(super) fn new(episode: u64, t: u64, action: String, transition: &Transition) -> Self {
        OpenRecord {
            episode,
            record: StepRecord {
                t: t as usize,
                cell: transition.cell,
                action,
                next_cell: transition.next_cell,
                reward: transition.reward,
                own_reading: transition.own_reading,
                asked: Vec::new(),
                readings: Vec::new(),
                spent: 0.0,
                mutual_information: 0.0,
                entropy: f64::NAN,
            },
            optimal_mutual_information: f64::NAN,
            ledger: Vec::new(),
            missing: Vec::new(),
        }
    }

    /// The UAVs asked, in order, with their readings (`None`: missing), and
    /// what the step spent.
    pub(super) fn set_readings(
        &mut self,
        readings: impl Iterator<Item = (u32, Option<u32>)>,
        spent: f64,
    ) {
        for (uav_id, reading) in readings {
            self.record.asked.push(uav_id);
            self.record.readings.push(reading.map(|r| r as usize));
            if reading.is_none() {
                self.missing.push(uav_id);
            }
        }
        self.record.spent = spent;
    }

    /// The optimum's mutual information, if the robot audited it.
    fn optimal(&self) -> Option<f64> {
        Some(self.optimal_mutual_information).filter(|v| !v.is_nan())
    }

    /// The step as the experiment collects it.
    pub(super) fn collected(&self) -> CollectedStep {
        let refusals = self.ledger.iter().filter(|r| !r.granted).count() as u32;
        CollectedStep {
            record: self.record.clone(),
            optimal_mutual_information: self.optimal(),
            requests: self.ledger.len() as u32,
            refusals,
        }
    }

    /// The step's trace line.
    pub(super) fn trace_line(&self, seed: u64, budget: f64, lost_wakeups: u64) -> TraceLine<'_> {
        TraceLine {
            episode: self.episode,
            run: Some(RunFields {
                ledger: TraceLedger {
                    budget,
                    missing: &self.missing,
                    requests: &self.ledger,
                },
                lost_wakeups_recovered: lost_wakeups,
                optimal_mutual_information: self.optimal(),
            }),
            seed,
            step: &self.record,
        }
    }
}

/// The trace file, buffered: `orchestrator run`'s and `simulate`'s.
pub struct TraceFile(BufWriter<File>);

impl TraceFile {
    /// Creates (or truncates) the file at `path`.
    pub fn create(path: &Path) -> anyhow::Result<TraceFile> {
        Ok(TraceFile(BufWriter::new(File::create(path).with_context(
            || format!("creating trace file {}", path.display()),
        )?)))
    }

    /// Writes `line` as one line of JSON, every object's keys in
    /// alphabetical order (see [`TraceLine`]).
    pub fn write(&mut self, line: &TraceLine<'_>) -> anyhow::Result<()> {
        let json = serde_json::to_value(line).context("writing the trace")?;
        writeln!(self.0, "{json}").context("writing the trace")
    }

    /// Writes out what is buffered.
    pub fn flush(&mut self) -> std::io::Result<()> {
        self.0.flush()
    }

    /// Writes one line already in JSON.
    fn write_json(&mut self, json: &str) -> anyhow::Result<()> {
        writeln!(self.0, "{json}").context("writing the trace")
    }
}

/// The run's trace in episode order, whatever order the episodes in flight
/// end in: the lowest episode not yet ended is written as it goes, later
/// ones wait in memory until every earlier one has ended (at most the
/// batch's episodes, each at most a horizon of lines). With one episode in
/// flight nothing waits.
pub(super) struct OrderedTrace {
    file: TraceFile,
    /// The lowest episode not yet ended: its lines go straight to the file.
    next: u64,
    /// Later episodes' lines, and whether each has ended.
    waiting: std::collections::BTreeMap<u64, (Vec<String>, bool)>,
}

impl OrderedTrace {
    /// The trace of a run whose first episode is `first`.
    pub(super) fn new(file: TraceFile, first: u64) -> OrderedTrace {
        OrderedTrace {
            file,
            next: first,
            waiting: Default::default(),
        }
    }

    /// Adds a line of `episode`.
    pub(super) fn write(&mut self, episode: u64, line: &TraceLine<'_>) -> anyhow::Result<()> {
        let json = serde_json::to_value(line)
            .context("writing the trace")?
            .to_string();
        if episode == self.next {
            self.file.write_json(&json)
        } else {
            self.waiting.entry(episode).or_default().0.push(json);
            Ok(())
        }
    }

    /// `episode` has ended: the episodes after it that waited for it go
    /// out, up to the next one still under way.
    pub(super) fn ended(&mut self, episode: u64) -> anyhow::Result<()> {
        if episode != self.next {
            self.waiting.entry(episode).or_default().1 = true;
            return Ok(());
        }
        self.next += 1;
        while let Some((lines, ended)) = self.waiting.remove(&self.next) {
            for line in &lines {
                self.file.write_json(line)?;
            }
            if !ended {
                break;
            }
            self.next += 1;
        }
        Ok(())
    }

    /// Everything still waiting (the run was cut short), in episode order,
    /// then the file's buffer.
    pub(super) fn flush(&mut self) -> anyhow::Result<()> {
        for (_, (lines, _)) in std::mem::take(&mut self.waiting) {
            for line in &lines {
                self.file.write_json(line)?;
            }
        }
        self.file.flush().context("writing the trace")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ipc::Refusal;

    use crate::run::ledger::StepLedger;

    fn moved() -> OpenRecord {
        let transition = Transition {
            cell: 9,
            next_cell: 10,
            reward: -1.0,
            own_reading: 10,
            reached_goal: false,
        };
        OpenRecord::new(2, 5, "up".to_string(), &transition)
    }

    #[test]
    fn a_trace_line_holds_the_step_its_ledger_and_the_missing_readings() {
        let mut open = moved();
        let mut ledger = StepLedger::default();
        ledger.record(vec![3, 4], Refusal::None, 2.0);
        ledger.record(vec![5], Refusal::OverBudget, 1.0);
        open.ledger = ledger.requests.clone();
        open.set_readings([(3, Some(12)), (4, None)].into_iter(), ledger.spent);
        open.record.entropy = 0.5;
        let line = serde_json::to_value(open.trace_line(7, 2.0, 3)).expect("JSON");
        assert_eq!(line["seed"], 7);
        assert_eq!(line["episode"], 2);
        assert_eq!(line["step"]["t"], 5);
        assert_eq!(line["step"]["asked"], serde_json::json!([3, 4]));
        assert_eq!(line["step"]["readings"], serde_json::json!([12, null]));
        assert_eq!(line["step"]["spent"], 2.0);
        assert_eq!(line["optimal_mutual_information"], serde_json::Value::Null);
        assert_eq!(line["ledger"]["missing"], serde_json::json!([4]));
        assert_eq!(line["ledger"]["budget"], 2.0);
        assert_eq!(line["ledger"]["requests"][1]["granted"], false);
        assert_eq!(line["ledger"]["requests"][1]["cost"], 0.0);
        assert_eq!(line["lost_wakeups_recovered"], 3);
        let collected = open.collected();
        assert_eq!((collected.requests, collected.refusals), (2, 1));
        assert_eq!(collected.optimal_mutual_information, None);
    }

    #[test]
    fn a_trace_line_is_one_json_object_with_its_keys_in_alphabetical_order() {
        let mut open = moved();
        open.set_readings([(3, Some(12))].into_iter(), 1.0);
        open.record.entropy = 0.5;
        let step = r#""step":{"action":"up","asked":[3],"cell":9,"entropy":0.5,"mutual_information":0.0,"next_cell":10,"own_reading":10,"readings":[12],"reward":-1.0,"spent":1.0,"t":5}"#;
        let line = serde_json::to_value(open.trace_line(7, 2.0, 3)).expect("JSON");
        assert_eq!(
            line.to_string(),
            format!(
                r#"{{"episode":2,"ledger":{{"budget":2.0,"missing":[],"requests":[]}},"lost_wakeups_recovered":3,"optimal_mutual_information":null,"seed":7,{step}}}"#
            )
        );
        // `simulate`'s line: the same, without the run's keys.
        let line = TraceLine {
            episode: 2,
            run: None,
            seed: 7,
            step: &open.record,
        };
        assert_eq!(
            serde_json::to_value(line).expect("JSON").to_string(),
            format!(r#"{{"episode":2,"seed":7,{step}}}"#)
        );
    }

    #[test]
    fn the_trace_is_in_episode_order_whatever_order_episodes_end_in() {
        let path = std::env::temp_dir().join(format!("ordered-trace-{}.jsonl", std::process::id()));
        let open = moved();
        let line = |episode: u64| {
            let mut l = open.trace_line(1, 1.0, 0);
            l.episode = episode;
            l
        };
        let mut trace = OrderedTrace::new(TraceFile::create(&path).expect("file"), 10);
        // Episodes 10, 11, 12 in flight; 12 ends first, then 10, then 11.
        for e in [12, 11, 10, 12] {
            trace.write(e, &line(e)).expect("write");
        }
        trace.ended(12).expect("ended");
        trace.write(10, &line(10)).expect("write");
        trace.ended(10).expect("ended");
        trace.write(11, &line(11)).expect("write");
        trace.write(13, &line(13)).expect("write");
        trace.ended(11).expect("ended");
        trace.write(13, &line(13)).expect("write");
        trace.flush().expect("flush");
        let text = std::fs::read_to_string(&path).expect("read");
        let _ = std::fs::remove_file(&path);
        let episodes: Vec<u64> = text
            .lines()
            .map(|l| {
                serde_json::from_str::<serde_json::Value>(l).expect("JSON")["episode"]
                    .as_u64()
                    .expect("episode")
            })
            .collect();
        assert_eq!(episodes, [10, 10, 11, 11, 12, 12, 13, 13]);
    }

    #[test]
    fn an_audited_optimum_is_kept() {
        let mut open = moved();
        open.optimal_mutual_information = 0.25;
        assert_eq!(
            serde_json::to_value(open.trace_line(1, 1.0, 0)).expect("JSON")["optimal_mutual_information"],
            0.25
        );
        assert_eq!(open.collected().optimal_mutual_information, Some(0.25));
    }
}
