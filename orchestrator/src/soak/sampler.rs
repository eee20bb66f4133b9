//! What the soak reads while the run goes on: the run's own counters (the
//! file of `orchestrator run --stats FILE`) and, about once a second, the
//! resources of the orchestrator and the robot and the run's files.

use std::path::Path;

use serde::Serialize;

use super::procs;
use crate::run::RunStats;

/// Parses a stats file's text.
pub fn parse_stats(text: &str) -> Result<(RunStats, serde_json::Value), serde_json::Error> {
    let value: serde_json::Value = serde_json::from_str(text)?;
    let stats = serde_json::from_value(value.clone())?;
    Ok((stats, value))
}

/// The contract's fields (and `refusals.REASON`s) that `value` lacks: the
/// keys [`RunStats`] writes, read from the type itself, so the list cannot
/// drift from the writer.
pub fn missing_fields(value: &serde_json::Value) -> Vec<String> {
    let mut missing = Vec::new();
    // A struct of numbers always encodes; were it not, nothing is missing.
    if let Ok(contract) = serde_json::to_value(RunStats::default()) {
        missing_keys(&contract, value, "", &mut missing);
    }
    missing
}

/// The keys of the object `contract` (and of the objects in it, as
/// `outer.inner`) that `value` lacks; below a missing object, nothing more.
fn missing_keys(
    contract: &serde_json::Value,
    value: &serde_json::Value,
    prefix: &str,
    missing: &mut Vec<String>,
) {
    let Some(fields) = contract.as_object() else {
        return;
    };
    for (field, inner) in fields {
        match value.get(field) {
            None => missing.push(format!("{prefix}{field}")),
            Some(got) => missing_keys(inner, got, &format!("{prefix}{field}."), missing),
        }
    }
}

/// Reads the stats file, if it is there and whole.
pub fn read_stats(path: &Path) -> Option<(RunStats, serde_json::Value)> {
    parse_stats(&std::fs::read_to_string(path).ok()?).ok()
}

/// Where in the soak a sample was taken.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Phase {
    /// Before the run's first step.
    StartUp,
    /// The first tenth of the soak, with chaos.
    WarmUp,
    /// The swarm brought back to the scenario's UAVs, nothing stopped.
    Settle,
    /// The sample the growth is measured from (after the warm-up's settle).
    Baseline,
    /// Chaos.
    Chaos,
    /// The sample the growth is measured to (after the last settle).
    Final,
}

impl Phase {
    /// The name in samples.csv.
    pub fn name(self) -> &'static str {
        match self {
            Phase::StartUp => "start-up",
            Phase::WarmUp => "warm-up",
            Phase::Settle => "settle",
            Phase::Baseline => "baseline",
            Phase::Chaos => "chaos",
            Phase::Final => "final",
        }
    }
}

/// One sample.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Sample {
    /// Seconds since the soak started.
    pub t_s: f64,
    /// Where in the soak.
    pub phase: Phase,
    /// The run's steps then (its last stats write).
    pub steps: u64,
    /// Its episodes.
    pub episodes: u64,
    /// The orchestrator's resident memory (kB).
    pub orchestrator_rss_kb: Option<u64>,
    /// Its open descriptors.
    pub orchestrator_fds: Option<u64>,
    /// The robot's resident memory (kB).
    pub robot_rss_kb: Option<u64>,
    /// Its open descriptors.
    pub robot_fds: Option<u64>,
    /// The run's files in /dev/shm.
    pub shm_files: u64,
    /// The run's files under iceoryx2's root (`ipc::ROOT_DIR`).
    pub iceoryx2_files: u64,
    /// UAV processes alive (stopped ones included).
    pub uavs: u64,
    /// UAV processes stopped.
    pub stopped: u64,
}

/// The resources of a run now: the orchestrator `run_pid`, the robot
/// `robot_pid` and the files with `prefix`.
pub struct Resources {
    /// See [`Sample`].
    pub orchestrator_rss_kb: Option<u64>,
    /// See [`Sample`].
    pub orchestrator_fds: Option<u64>,
    /// See [`Sample`].
    pub robot_rss_kb: Option<u64>,
    /// See [`Sample`].
    pub robot_fds: Option<u64>,
    /// See [`Sample`].
    pub shm_files: u64,
    /// See [`Sample`].
    pub iceoryx2_files: u64,
}

impl Resources {
    /// Measures them.
    pub fn measure(run_pid: u32, robot_pid: Option<u32>, prefix: &str) -> Resources {
        let (shm, iox) = procs::run_files(prefix);
        Resources {
            orchestrator_rss_kb: procs::rss_kb(run_pid),
            orchestrator_fds: procs::fd_count(run_pid),
            robot_rss_kb: robot_pid.and_then(procs::rss_kb),
            robot_fds: robot_pid.and_then(procs::fd_count),
            shm_files: shm.len() as u64,
            iceoryx2_files: iox.len() as u64,
        }
    }
}

/// One row of samples.csv: a [`Sample`] with its time to the millisecond,
/// its phase by name and an unknown value empty (written by the `csv`
/// crate, the header from the field names).
#[derive(Serialize)]
struct CsvRow {
    t_s: String,
    phase: &'static str,
    steps: u64,
    episodes: u64,
    orchestrator_rss_kb: Option<u64>,
    orchestrator_fds: Option<u64>,
    robot_rss_kb: Option<u64>,
    robot_fds: Option<u64>,
    shm_files: u64,
    iceoryx2_files: u64,
    uavs: u64,
    stopped: u64,
}

impl Sample {
    fn csv_row(&self) -> CsvRow {
        CsvRow {
            t_s: format!("{:.3}", self.t_s),
            phase: self.phase.name(),
            steps: self.steps,
            episodes: self.episodes,
            orchestrator_rss_kb: self.orchestrator_rss_kb,
            orchestrator_fds: self.orchestrator_fds,
            robot_rss_kb: self.robot_rss_kb,
            robot_fds: self.robot_fds,
            shm_files: self.shm_files,
            iceoryx2_files: self.iceoryx2_files,
            uavs: self.uavs,
            stopped: self.stopped,
        }
    }
}

/// samples.csv: the header and one line per sample.
pub fn samples_csv(samples: &[Sample]) -> anyhow::Result<Vec<u8>> {
    let mut out = csv::Writer::from_writer(Vec::new());
    for s in samples {
        out.serialize(s.csv_row())?;
    }
    if samples.is_empty() {
        out.write_record([
            "t_s",
            "phase",
            "steps",
            "episodes",
            "orchestrator_rss_kb",
            "orchestrator_fds",
            "robot_rss_kb",
            "robot_fds",
            "shm_files",
            "iceoryx2_files",
            "uavs",
            "stopped",
        ])?;
    }
    Ok(out.into_inner()?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stats_parse_with_missing_fields_and_name_them() {
        let (stats, value) =
            parse_stats(r#"{"running": true, "steps": 12, "refusals": {"over_budget": 2}}"#)
                .unwrap();
        assert!(stats.running);
        assert_eq!(stats.steps, 12);
        assert_eq!(stats.deaths, 0);
        assert_eq!(stats.refusals.over_budget, 2);
        assert_eq!(stats.refusals.unknown_uav, 0);
        let missing = missing_fields(&value);
        assert!(missing.contains(&"deaths".to_string()));
        assert!(missing.contains(&"refusals.unknown_uav".to_string()));
        assert!(!missing.contains(&"steps".to_string()));
        assert!(!missing.contains(&"refusals.over_budget".to_string()));
        assert!(
            parse_stats("{\"steps\": 1").is_err(),
            "a torn file is no file"
        );
        assert!(parse_stats(r#"{"steps": -1}"#).is_err());
    }

    #[test]
    fn a_whole_stats_file_misses_nothing() {
        // What the run writes, field for field.
        let written = serde_json::to_string(&RunStats {
            running: true,
            elapsed_s: 1.5,
            steps: 3,
            ..RunStats::default()
        })
        .unwrap();
        let (stats, value) = parse_stats(&written).unwrap();
        assert_eq!((stats.running, stats.steps), (true, 3));
        assert_eq!(missing_fields(&value), Vec::<String>::new());
    }

    #[test]
    fn the_contract_is_every_field_of_the_run_stats() {
        let missing = missing_fields(&serde_json::json!({}));
        for field in [
            "running",
            "elapsed_s",
            "episodes",
            "steps",
            "joins",
            "leaves",
            "deaths",
            "suspensions",
            "resumptions",
            "lost_wakeups_recovered",
            "stalls",
            "slow_robot_steps",
            "rogue_requests",
            "steps_over_budget",
            "missing_readings",
            "bad_readings",
            "refusals",
        ] {
            assert!(missing.contains(&field.to_string()), "{field}: {missing:?}");
        }
        assert_eq!(missing.len(), 17, "{missing:?}");
        // Without `refusals` its reasons are not listed one by one; with an
        // empty one, every reason is.
        let missing = missing_fields(&serde_json::json!({ "refusals": {} }));
        for (reason, _) in RunStats::default().refusals.by_reason() {
            assert!(missing.contains(&format!("refusals.{reason}")), "{reason}");
        }
        assert_eq!(missing.len(), 16 + 11, "{missing:?}");
    }

    #[test]
    fn csv_lines_match_the_header() {
        let s = Sample {
            t_s: 1.25,
            phase: Phase::Chaos,
            steps: 10,
            episodes: 1,
            orchestrator_rss_kb: Some(2000),
            orchestrator_fds: Some(40),
            robot_rss_kb: None,
            robot_fds: None,
            shm_files: 100,
            iceoryx2_files: 200,
            uavs: 12,
            stopped: 1,
        };
        let header = "t_s,phase,steps,episodes,orchestrator_rss_kb,orchestrator_fds,robot_rss_kb,robot_fds,shm_files,iceoryx2_files,uavs,stopped\n";
        let csv = String::from_utf8(samples_csv(&[s.clone(), s]).unwrap()).unwrap();
        let line = "1.250,chaos,10,1,2000,40,,,100,200,12,1\n";
        assert_eq!(csv, format!("{header}{line}{line}"));
        let empty = String::from_utf8(samples_csv(&[]).unwrap()).unwrap();
        assert_eq!(empty, header);
    }
}
