//! The soak's report: what the run counted, what the soak did to it, the
//! resources over time and their growth after the warm-up, the checks; as a
//! table (stdout), `soak.json` and `samples.csv`.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::Context;
use serde::Serialize;

use super::sampler::{Phase, Sample, samples_csv};
use crate::run::RunStats;

/// One resource over the soak.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Metric {
    /// Its name (a samples.csv column).
    pub name: &'static str,
    /// At the first sample of a stepping run.
    pub first: Option<u64>,
    /// At the baseline (the swarm settled after the warm-up).
    pub baseline: Option<u64>,
    /// At the end (the swarm settled the same way).
    #[serde(rename = "final")]
    pub last: Option<u64>,
    /// Smallest and largest value after the warm-up.
    pub min: Option<u64>,
    /// See `min`.
    pub max: Option<u64>,
    /// `final - baseline`.
    pub growth: Option<i64>,
}

/// The resources [`metrics`] summarises, with their getters.
type Getter = fn(&Sample) -> Option<u64>;
const METRICS: [(&str, Getter); 6] = [
    ("orchestrator_rss_kb", |s| s.orchestrator_rss_kb),
    ("orchestrator_fds", |s| s.orchestrator_fds),
    ("robot_rss_kb", |s| s.robot_rss_kb),
    ("robot_fds", |s| s.robot_fds),
    ("shm_files", |s| Some(s.shm_files)),
    ("iceoryx2_files", |s| Some(s.iceoryx2_files)),
];

/// Every resource of `samples`: the growth is measured between the
/// `Baseline` and the `Final` sample, both taken with the swarm settled to
/// the scenario's UAVs (none stopped, no extra), so that the same processes
/// hold the same resources unless something leaks.
pub fn metrics(samples: &[Sample]) -> Vec<Metric> {
    METRICS
        .iter()
        .map(|(name, get)| {
            let at = |phase: Phase| samples.iter().find(|s| s.phase == phase).and_then(get);
            let first = samples
                .iter()
                .find(|s| s.phase != Phase::StartUp)
                .and_then(get);
            let after: Vec<u64> = samples
                .iter()
                .skip_while(|s| s.phase != Phase::Baseline)
                .filter_map(get)
                .collect();
            let (baseline, last) = (at(Phase::Baseline), at(Phase::Final));
            Metric {
                name,
                first,
                baseline,
                last,
                min: after.iter().copied().min(),
                max: after.iter().copied().max(),
                growth: baseline.zip(last).map(|(b, l)| {
                    i64::try_from(l).unwrap_or(i64::MAX) - i64::try_from(b).unwrap_or(i64::MAX)
                }),
            }
        })
        .collect()
}

/// What the soak did to the swarm.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Chaos {
    /// Events of the schedule that fired.
    pub events: u64,
    /// Extra UAVs started.
    pub attaches: u64,
    /// Killed ids started again.
    pub reattaches: u64,
    /// UAVs started by the soak that exited on their own (refused, say);
    /// their exit codes in `attach_failure_codes`.
    pub attach_failures: u64,
    /// See `attach_failures`.
    pub attach_failure_codes: Vec<i32>,
    /// SIGKILLs, of the run's own UAVs and of the soak's.
    pub kills: u64,
    /// Of which the run's own (scenario) UAV processes.
    pub kills_of_run_children: u64,
    /// SIGSTOPs.
    pub stops: u64,
    /// SIGCONTs.
    pub continues: u64,
    /// Events with nobody to act on (no UAV alive, nothing killed, the
    /// extras at their cap).
    pub skipped: u64,
    /// Extra UAVs killed to settle the swarm (not counted in `kills`).
    pub settle_kills: u64,
    /// Killed scenario UAVs started again to settle the swarm (not counted
    /// in `reattaches`).
    pub settle_restarts: u64,
    /// The run's UAVs that exited without being killed.
    pub unexpected_exits: u64,
}

/// One check.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Check {
    /// What is checked.
    pub name: &'static str,
    /// Whether it holds.
    pub ok: bool,
    /// The numbers behind it.
    pub detail: String,
}

/// The whole report (soak.json).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Report {
    /// The run's namespace.
    pub namespace: String,
    /// The schedule's seed (also the run's).
    pub seed: u64,
    /// Ended by Ctrl-C.
    pub interrupted: bool,
    /// The soak's wall time.
    pub elapsed_s: f64,
    /// From the run's first step to the stop condition.
    pub stepping_s: f64,
    /// `--steps`.
    pub steps_limit: Option<u64>,
    /// `--duration`.
    pub duration_limit_s: Option<f64>,
    /// `--uav-deadline`.
    pub uav_deadline_ms: u64,
    /// `--interval`: the mean time between events.
    pub interval_ms: u64,
    /// `--hogs`.
    pub hogs: usize,
    /// How the run ended ("exit code 130", "killed by signal 9").
    pub run_exit: String,
    /// Whether the run ended only when asked (SIGINT at the end), with 0 or
    /// 130.
    pub run_ended_cleanly: bool,
    /// The run's last stats.
    pub stats: RunStats,
    /// Fields of the stats contract the run's file lacked (read as 0).
    pub missing_stats_fields: Vec<String>,
    /// Stats writes seen.
    pub stats_reads: u64,
    /// What the soak did.
    pub chaos: Chaos,
    /// Gaps in the run's progress longer than `stall_limit_s`, as the soak
    /// saw them in the stats file.
    pub observed_stalls: u64,
    /// See `observed_stalls`.
    pub stall_limit_s: f64,
    /// The longest time between two increases of the step count (after the
    /// first step).
    pub longest_gap_s: f64,
    /// Resources over the soak.
    pub resources: Vec<Metric>,
    /// Orchestrator RSS growth (baseline to final) per million steps taken
    /// in between, in kB.
    pub orchestrator_rss_growth_kb_per_million_steps: Option<f64>,
    /// The same for the robot.
    pub robot_rss_growth_kb_per_million_steps: Option<f64>,
    /// Descriptors the fd counts may grow by between baseline and final.
    pub fd_slack: u64,
    /// The run's files left in /dev/shm and iceoryx2's root once every
    /// process had ended (the soak then removed them).
    pub leftover_files: Vec<String>,
    /// The checks.
    pub checks: Vec<Check>,
    /// Every check holds.
    pub ok: bool,
}

impl Report {
    /// The metric `name`.
    pub fn metric(&self, name: &str) -> Option<&Metric> {
        self.resources.iter().find(|m| m.name == name)
    }

    /// Computes the derived figures and the checks from the rest.
    pub fn evaluate(&mut self, baseline_steps: Option<u64>, final_steps: Option<u64>) {
        let steps = baseline_steps
            .zip(final_steps)
            .map(|(b, f)| f.saturating_sub(b))
            .filter(|s| *s > 0);
        let per_million = |name: &str| {
            let growth = self.metric(name)?.growth?;
            Some(growth as f64 * 1e6 / steps? as f64)
        };
        let (orchestrator, robot) = (
            per_million("orchestrator_rss_kb"),
            per_million("robot_rss_kb"),
        );
        self.orchestrator_rss_growth_kb_per_million_steps = orchestrator;
        self.robot_rss_growth_kb_per_million_steps = robot;
        let mut checks = Vec::new();
        let s = &self.stats;
        checks.push(Check {
            name: "the run stepped",
            ok: s.steps > 0,
            detail: format!(
                "{} steps, {} episodes in {} stats writes",
                s.steps, s.episodes, self.stats_reads
            ),
        });
        checks.push(Check {
            name: "no stalls",
            ok: s.stalls == 0 && self.observed_stalls == 0,
            detail: format!(
                "run: {}, seen by the soak (> {:.1} s): {}, longest gap {:.2} s",
                s.stalls, self.stall_limit_s, self.observed_stalls, self.longest_gap_s
            ),
        });
        checks.push(Check {
            name: "no step over budget",
            ok: s.steps_over_budget == 0,
            detail: format!("{}", s.steps_over_budget),
        });
        for (name, metric, slack) in [
            ("orchestrator fds flat", "orchestrator_fds", self.fd_slack),
            ("robot fds flat", "robot_fds", self.fd_slack),
            ("/dev/shm files flat", "shm_files", 0),
            ("iceoryx2 service files flat", "iceoryx2_files", 0),
        ] {
            let m = self.metric(metric);
            let growth = m.and_then(|m| m.growth);
            checks.push(Check {
                name,
                ok: growth.is_some_and(|g| g <= slack as i64),
                detail: match (m, growth) {
                    (Some(m), Some(g)) => format!(
                        "{} -> {} ({g:+}, allowed +{slack}; {}..{} after warm-up)",
                        m.baseline.unwrap_or(0),
                        m.last.unwrap_or(0),
                        m.min.unwrap_or(0),
                        m.max.unwrap_or(0)
                    ),
                    _ => "not measured (no baseline or no final sample)".to_string(),
                },
            });
        }
        checks.push(Check {
            name: "the run ended on SIGINT",
            ok: self.run_ended_cleanly,
            detail: self.run_exit.clone(),
        });
        checks.push(Check {
            name: "nothing left behind",
            ok: self.leftover_files.is_empty(),
            detail: format!(
                "{} file(s) in /dev/shm and {}",
                self.leftover_files.len(),
                ipc::ROOT_DIR
            ),
        });
        self.ok = checks.iter().all(|c| c.ok);
        self.checks = checks;
    }

    /// The table printed on stdout.
    // Long: one table, section by section in print order; splitting it would scatter its layout.
    pub fn table(&self) -> String {
        let s = &self.stats;
        let mut t = String::new();
        let _ = writeln!(t, "soak of run {} (seed {})", self.namespace, self.seed);
        let mut row = |k: &str, v: String| {
            let _ = writeln!(t, "  {k:<34} {v}");
        };
        row(
            "time",
            format!(
                "{:.1} s in all, {:.1} s stepping{}",
                self.elapsed_s,
                self.stepping_s,
                if self.interrupted {
                    " (interrupted)"
                } else {
                    ""
                }
            ),
        );
        row("steps / episodes", format!("{} / {}", s.steps, s.episodes));
        row(
            "steps per second",
            if self.stepping_s > 0.0 {
                format!("{:.0}", s.steps as f64 / self.stepping_s)
            } else {
                "-".to_string()
            },
        );
        let c = &self.chaos;
        row(
            "soak: attached / re-attached",
            format!(
                "{} / {} ({} exited on their own)",
                c.attaches, c.reattaches, c.attach_failures
            ),
        );
        row(
            "soak: SIGKILLs (run's own)",
            format!("{} ({})", c.kills, c.kills_of_run_children),
        );
        row(
            "soak: SIGSTOPs / SIGCONTs",
            format!("{} / {}", c.stops, c.continues),
        );
        row(
            "soak: events (skipped)",
            format!("{} ({})", c.events, c.skipped),
        );
        row(
            "soak: settling: kills / restarts",
            format!("{} / {}", c.settle_kills, c.settle_restarts),
        );
        row(
            "run: joins / leaves / deaths",
            format!("{} / {} / {}", s.joins, s.leaves, s.deaths),
        );
        row(
            "run: suspensions / resumptions",
            format!("{} / {}", s.suspensions, s.resumptions),
        );
        row(
            "run: lost wake-ups recovered",
            s.lost_wakeups_recovered.to_string(),
        );
        row(
            "run: stalls (soak saw)",
            format!(
                "{} ({}; longest gap {:.2} s)",
                s.stalls, self.observed_stalls, self.longest_gap_s
            ),
        );
        row(
            "run: slow robot steps (no stalls)",
            s.slow_robot_steps.to_string(),
        );
        row("run: steps over budget", s.steps_over_budget.to_string());
        row("run: missing readings", s.missing_readings.to_string());
        row(
            "run: readings refused as garbage",
            s.bad_readings.to_string(),
        );
        row("run: rogue requests", s.rogue_requests.to_string());
        // By name, as the stats file's keys sort.
        let mut by_reason = s.refusals.by_reason();
        by_reason.sort_unstable();
        let refusals: Vec<String> = by_reason
            .iter()
            .filter(|(_, n)| *n > 0)
            .map(|(reason, n)| format!("{reason} {n}"))
            .collect();
        row(
            "run: refusals",
            if refusals.is_empty() {
                "none".to_string()
            } else {
                refusals.join(", ")
            },
        );
        if !self.missing_stats_fields.is_empty() {
            row(
                "stats fields missing (read as 0)",
                self.missing_stats_fields.join(", "),
            );
        }
        let _ = writeln!(
            t,
            "  {:<22} {:>9} {:>9} {:>9} {:>9} {:>9}",
            "resource", "first", "baseline", "final", "max", "growth"
        );
        let opt = |v: Option<u64>| v.map_or("-".to_string(), |v| v.to_string());
        for m in &self.resources {
            let _ = writeln!(
                t,
                "  {:<22} {:>9} {:>9} {:>9} {:>9} {:>9}",
                m.name,
                opt(m.first),
                opt(m.baseline),
                opt(m.last),
                opt(m.max),
                m.growth.map_or("-".to_string(), |g| format!("{g:+}"))
            );
        }
        for (who, rate) in [
            (
                "orchestrator",
                self.orchestrator_rss_growth_kb_per_million_steps,
            ),
            ("robot", self.robot_rss_growth_kb_per_million_steps),
        ] {
            if let Some(rate) = rate {
                let _ = writeln!(t, "  {who} RSS growth: {rate:+.0} kB per 10^6 steps");
            }
        }
        for c in &self.checks {
            let _ = writeln!(
                t,
                "  [{}] {}: {}",
                if c.ok { "ok" } else { "FAIL" },
                c.name,
                c.detail
            );
        }
        let _ = writeln!(
            t,
            "soak: {}",
            if self.ok {
                "every check holds"
            } else {
                "a check FAILED"
            }
        );
        t
    }

    /// Writes `soak.json` and `samples.csv` into `dir`.
    pub fn write(&self, dir: &Path, samples: &[Sample]) -> anyhow::Result<()> {
        let json = serde_json::to_string_pretty(self).context("encoding the report")?;
        let path = dir.join("soak.json");
        std::fs::write(&path, json + "\n")
            .with_context(|| format!("writing {}", path.display()))?;
        let csv = samples_csv(samples).context("encoding samples.csv")?;
        let path = dir.join("samples.csv");
        std::fs::write(&path, csv).with_context(|| format!("writing {}", path.display()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(phase: Phase, fds: u64, shm: u64) -> Sample {
        Sample {
            t_s: 0.0,
            phase,
            steps: 0,
            episodes: 0,
            orchestrator_rss_kb: Some(1000 + fds),
            orchestrator_fds: Some(fds),
            robot_rss_kb: None,
            robot_fds: Some(20),
            shm_files: shm,
            iceoryx2_files: 2 * shm,
            uavs: 12,
            stopped: 0,
        }
    }

    #[test]
    fn growth_is_final_minus_baseline_and_extremes_come_after_the_warm_up() {
        let samples = [
            sample(Phase::StartUp, 5, 1),
            sample(Phase::WarmUp, 90, 130),
            sample(Phase::Baseline, 60, 100),
            sample(Phase::Chaos, 80, 120),
            sample(Phase::Final, 61, 100),
        ];
        let m = metrics(&samples);
        let fds = m.iter().find(|m| m.name == "orchestrator_fds").unwrap();
        assert_eq!(fds.first, Some(90));
        assert_eq!(
            (fds.baseline, fds.last, fds.growth),
            (Some(60), Some(61), Some(1))
        );
        assert_eq!((fds.min, fds.max), (Some(60), Some(80)));
        let rss = m.iter().find(|m| m.name == "robot_rss_kb").unwrap();
        assert_eq!(rss.growth, None, "never measured");
    }

    fn report(samples: &[Sample]) -> Report {
        let mut r = Report {
            stats: RunStats {
                steps: 1000,
                episodes: 50,
                ..RunStats::default()
            },
            run_ended_cleanly: true,
            resources: metrics(samples),
            fd_slack: 2,
            ..Report::default()
        };
        r.evaluate(Some(100), Some(900));
        r
    }

    #[test]
    fn the_table_names_the_refusals_that_happened_by_name() {
        let good = [
            sample(Phase::Baseline, 60, 100),
            sample(Phase::Final, 60, 100),
        ];
        let mut r = report(&good);
        r.stats.refusals.over_budget = 2;
        r.stats.refusals.bad_action = 1;
        let table = r.table();
        assert!(table.contains("bad_action 1, over_budget 2"), "{table}");
        assert!(!table.contains("unknown_uav"), "{table}");
    }

    #[test]
    fn a_clean_soak_passes_and_each_fault_fails_its_check() {
        let good = [
            sample(Phase::Baseline, 60, 100),
            sample(Phase::Final, 62, 100),
        ];
        let r = report(&good);
        assert!(r.ok, "{:#?}", r.checks);
        assert_eq!(r.orchestrator_rss_growth_kb_per_million_steps, Some(2500.0));
        assert!(r.table().contains("every check holds"));

        let fd_leak = [
            sample(Phase::Baseline, 60, 100),
            sample(Phase::Final, 63, 100),
        ];
        let r = report(&fd_leak);
        assert!(!r.ok);
        assert!(
            !r.checks
                .iter()
                .find(|c| c.name == "orchestrator fds flat")
                .unwrap()
                .ok
        );

        let shm_leak = [
            sample(Phase::Baseline, 60, 100),
            sample(Phase::Final, 60, 101),
        ];
        let r = report(&shm_leak);
        assert!(
            !r.checks
                .iter()
                .find(|c| c.name == "/dev/shm files flat")
                .unwrap()
                .ok
        );
        assert!(r.table().contains("[FAIL] /dev/shm files flat"));

        let unmeasured = [sample(Phase::Baseline, 60, 100)];
        assert!(!report(&unmeasured).ok, "no final sample is no evidence");

        let mut r = report(&good);
        r.stats.steps_over_budget = 1;
        r.evaluate(None, None);
        assert!(!r.ok);
        let mut r = report(&good);
        r.observed_stalls = 1;
        r.evaluate(None, None);
        assert!(!r.ok);
        let mut r = report(&good);
        r.stats.steps = 0;
        r.evaluate(None, None);
        assert!(!r.ok);
        let mut r = report(&good);
        r.leftover_files = vec!["/dev/shm/x".into()];
        r.evaluate(None, None);
        assert!(!r.ok);
    }
}
