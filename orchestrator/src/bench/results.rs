//! The benchmark's results: percentiles of each measurement, printed as a
//! table and written as CSV and JSON.

use std::io::Write;
use std::path::Path;

use anyhow::Context;
use hdrhistogram::Histogram;
use serde::Serialize;

/// The machine a benchmark ran on.
#[derive(Clone, Debug, Serialize)]
pub struct Machine {
    /// CPUs this process may use.
    pub cpus: usize,
    /// The CPU model (`/proc/cpuinfo`).
    pub cpu_model: String,
    /// The kernel release.
    pub kernel: String,
}

impl Machine {
    /// This machine.
    pub fn here() -> Machine {
        let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
        let cpu_model = std::fs::read_to_string("/proc/cpuinfo")
            .ok()
            .and_then(|info| {
                info.lines()
                    .find(|l| l.starts_with("model name"))
                    .and_then(|l| l.split_once(':'))
                    .map(|(_, v)| v.trim().to_string())
            })
            .unwrap_or_else(|| "unknown".to_string());
        let kernel = std::fs::read_to_string("/proc/sys/kernel/osrelease")
            .map(|s| s.trim().to_string())
            .unwrap_or_else(|_| "unknown".to_string());
        Machine {
            cpus,
            cpu_model,
            kernel,
        }
    }
}

/// One measurement's distribution, in microseconds.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Row {
    /// What was measured (a short key, e.g. `iceoryx2-semaphore-rtt`).
    pub name: String,
    /// A sentence for the table.
    pub what: String,
    /// Samples.
    pub count: u64,
    /// Median.
    pub p50_us: f64,
    /// 90th percentile.
    pub p90_us: f64,
    /// 99th percentile.
    pub p99_us: f64,
    /// 99.9th percentile.
    pub p999_us: f64,
    /// Largest sample.
    pub max_us: f64,
    /// Mean.
    pub mean_us: f64,
}

impl Row {
    /// The percentiles of `hist` (nanoseconds).
    pub fn from_histogram(name: &str, what: &str, hist: &Histogram<u64>) -> Row {
        let us = |ns: u64| ns as f64 / 1e3;
        let empty = hist.is_empty();
        let q = |q: f64| {
            if empty {
                0.0
            } else {
                us(hist.value_at_quantile(q))
            }
        };
        Row {
            name: name.to_string(),
            what: what.to_string(),
            count: hist.len(),
            p50_us: q(0.5),
            p90_us: q(0.9),
            p99_us: q(0.99),
            p999_us: q(0.999),
            max_us: if empty { 0.0 } else { us(hist.max()) },
            mean_us: if empty { 0.0 } else { hist.mean() / 1e3 },
        }
    }
}

/// A ratio of two medians (e.g. the step's IPC to three raw round trips).
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Ratio {
    /// A short key.
    pub name: String,
    /// A sentence for the table.
    pub what: String,
    /// The ratio.
    pub value: f64,
    /// The target it is compared with, if any (the ratio must be at most
    /// this).
    pub target: Option<f64>,
}

/// A hand-off floor: a ping-pong's one-way wake-up (half its median round
/// trip) times the sequential hand-offs of a step's shape.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Floor {
    /// A short key (e.g. `handoff-floor-relay-socket`).
    pub name: String,
    /// A sentence for the table.
    pub what: String,
    /// The ping-pong's median round trip (us).
    pub round_trip_p50_us: f64,
    /// Half of it (us).
    pub one_way_us: f64,
    /// The step's sequential hand-offs.
    pub handoffs: u32,
    /// The floor (us).
    pub value_us: f64,
}

/// One scaling run: a swarm size, a budget and a selection policy.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct ScaleRow {
    /// A short key (e.g. `scale-n256-b4-lazy`), the prefix of its rows'.
    pub name: String,
    /// UAV processes.
    pub uavs: usize,
    /// The budget.
    pub budget: f64,
    /// The robot's selection policy (`greedy`, `lazy`).
    pub policy: String,
    /// Steps recorded.
    pub steps: usize,
    /// Mean UAVs asked per step.
    pub mean_asked: f64,
    /// The whole step.
    pub step: Row,
    /// The step minus the robot's computation.
    pub ipc: Row,
    /// The robot's selection.
    pub select: Row,
    /// Median step IPC (us).
    pub ipc_p50_us: f64,
    /// Steps per second.
    pub steps_per_s: f64,
    /// `orchestrator run` started to the last scenario UAV joined (s).
    pub swarm_attach_s: Option<f64>,
    /// One more UAV's process started to its join served (ms).
    pub extra_attach_ms: Option<f64>,
}

impl ScaleRow {
    /// The row of a scaling run with `policy`.
    pub fn of(
        (uavs, budget): (usize, f64),
        policy: &shared::select::SelectionPolicy,
        stats: &super::steps::StepStats,
        run: &super::steps::RunResult,
    ) -> ScaleRow {
        let name = format!("scale-n{uavs}-b{budget}-{policy}");
        let key = |what: &str| format!("{name}-{what}");
        let label = |what: &str| format!("{uavs} UAVs, budget {budget}, {policy}: {what}");
        let ipc = Row::from_histogram(&key("ipc"), &label("step IPC"), &stats.ipc);
        ScaleRow {
            uavs,
            budget,
            policy: policy.to_string(),
            steps: stats.steps,
            mean_asked: stats.mean_asked,
            step: Row::from_histogram(&key("step"), &label("whole step"), &stats.step),
            ipc_p50_us: ipc.p50_us,
            ipc,
            select: Row::from_histogram(&key("select"), &label("selection"), &stats.select),
            steps_per_s: stats.steps_per_s,
            swarm_attach_s: run.swarm_attach.map(|d| d.as_secs_f64()),
            extra_attach_ms: run.extra_attach.map(|d| d.as_secs_f64() * 1e3),
            name,
        }
    }

    fn rows(&self) -> [&Row; 3] {
        [&self.step, &self.ipc, &self.select]
    }
}

/// Everything a benchmark run measured.
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    /// The machine.
    pub machine: Machine,
    /// The waiting discipline of every receive path.
    pub wait: String,
    /// The wake-up paths compared, the one under test first.
    pub wakes: Vec<String>,
    /// The CPU placement of the processes.
    pub placement: String,
    /// Round trips per baseline (after the warm-up).
    pub round_trips: u64,
    /// Warm-up round trips (not recorded).
    pub warmup: u64,
    /// Bytes of a request / a reply.
    pub request_bytes: usize,
    /// Bytes of a reply.
    pub reply_bytes: usize,
    /// Steps the socket twin timed in each shape (0: no twin), after
    /// `twin_warmup` untimed ones.
    pub twin_steps: u64,
    /// The twin's warm-up steps.
    pub twin_warmup: u64,
    /// The distributions.
    pub rows: Vec<Row>,
    /// The hand-off floors of the step's shapes.
    pub floors: Vec<Floor>,
    /// Ratios of medians, and the swarm's attach time.
    pub ratios: Vec<Ratio>,
    /// The scaling runs.
    pub scaling: Vec<ScaleRow>,
    /// Anything the reader needs to know (a missed target, a skipped part).
    pub notes: Vec<String>,
}

/// One line of `bench.csv`: a [`Row`]'s percentiles (three decimals, as
/// `{:.3}` writes them) and the run's waiting discipline and placement. The
/// header is the field names.
#[derive(Serialize)]
struct CsvRow<'a> {
    name: &'a str,
    count: u64,
    #[serde(serialize_with = "fixed3")]
    p50_us: f64,
    #[serde(serialize_with = "fixed3")]
    p90_us: f64,
    #[serde(serialize_with = "fixed3")]
    p99_us: f64,
    #[serde(serialize_with = "fixed3")]
    p999_us: f64,
    #[serde(serialize_with = "fixed3")]
    max_us: f64,
    #[serde(serialize_with = "fixed3")]
    mean_us: f64,
    wait: &'a str,
    placement: &'a str,
}

/// `v` with three decimals.
fn fixed3<S: serde::Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
    s.collect_str(&format_args!("{v:.3}"))
}

impl Report {
    /// The table printed on stdout.
    // Long: one table, section by section in print order; splitting it would scatter its layout.
    pub fn table(&self) -> String {
        let mut s = String::new();
        let m = &self.machine;
        s.push_str(&format!(
            "orchestrator bench: {}, {} CPU(s), Linux {}\n",
            m.cpu_model, m.cpus, m.kernel
        ));
        s.push_str(&format!(
            "placement {}, wait {}, wake {} (the first under test); baselines: {} round trips after {} warm-up; request {} B, reply {} B\n",
            self.placement,
            self.wait,
            self.wakes.join(","),
            self.round_trips,
            self.warmup,
            self.request_bytes,
            self.reply_bytes
        ));
        if self.twin_steps > 0 {
            s.push_str(&format!(
                "socket twin: robot, orchestrator and {} UAV processes over blocking Unix stream sockets, {} steps after {} warm-up per shape\n",
                super::handoffs::STEP_UAVS,
                self.twin_steps,
                self.twin_warmup
            ));
        }
        let width = self
            .rows
            .iter()
            .chain(self.scaling.iter().flat_map(ScaleRow::rows))
            .map(|r| r.what.len())
            .chain(self.ratios.iter().map(|r| r.what.len()))
            .chain(self.floors.iter().map(|r| r.what.len()))
            .max()
            .unwrap_or(0)
            .max(11);
        s.push_str(&format!(
            "{:<width$} {:>8} {:>10} {:>10} {:>10} {:>10} {:>10}\n",
            "latency (us)", "count", "p50", "p90", "p99", "p99.9", "max"
        ));
        for r in self
            .rows
            .iter()
            .chain(self.scaling.iter().flat_map(ScaleRow::rows))
        {
            s.push_str(&format!(
                "{:<width$} {:>8} {:>10.2} {:>10.2} {:>10.2} {:>10.2} {:>10.2}\n",
                r.what, r.count, r.p50_us, r.p90_us, r.p99_us, r.p999_us, r.max_us
            ));
        }
        if !self.scaling.is_empty() {
            s.push_str(&format!(
                "{:>6} {:>6} {:>7} {:>6} {:>6} {:>12} {:>12} {:>12} {:>10} {:>12} {:>12}\n",
                "UAVs",
                "budget",
                "policy",
                "steps",
                "asked",
                "step p50 us",
                "IPC p50 us",
                "select p50",
                "steps/s",
                "attach all s",
                "attach 1 ms"
            ));
            let opt = |x: Option<f64>, digits: usize| {
                x.map_or("-".to_string(), |v| format!("{v:.digits$}"))
            };
            for r in &self.scaling {
                s.push_str(&format!(
                    "{:>6} {:>6} {:>7} {:>6} {:>6.2} {:>12.1} {:>12.1} {:>12.1} {:>10.0} {:>12} {:>12}\n",
                    r.uavs,
                    r.budget,
                    r.policy,
                    r.steps,
                    r.mean_asked,
                    r.step.p50_us,
                    r.ipc_p50_us,
                    r.select.p50_us,
                    r.steps_per_s,
                    opt(r.swarm_attach_s, 2),
                    opt(r.extra_attach_ms, 1)
                ));
            }
        }
        if !self.floors.is_empty() {
            s.push_str(&format!(
                "{:<width$} {:>8} {:>10} {:>10} {:>10}\n",
                "hand-off floor (us)", "handoffs", "RTT p50", "one-way", "floor"
            ));
            for f in &self.floors {
                s.push_str(&format!(
                    "{:<width$} {:>8} {:>10.2} {:>10.2} {:>10.2}\n",
                    f.what, f.handoffs, f.round_trip_p50_us, f.one_way_us, f.value_us
                ));
            }
        }
        if !self.ratios.is_empty() {
            s.push_str(&format!("{:<width$} {:>8}\n", "ratio of medians", "value"));
            for r in &self.ratios {
                let verdict = match r.target {
                    Some(t) if r.value <= t => format!("  (target <= {t}: met)"),
                    Some(t) => format!("  (target <= {t}: MISSED)"),
                    None => String::new(),
                };
                s.push_str(&format!("{:<width$} {:>8.2}{verdict}\n", r.what, r.value));
            }
        }
        for note in &self.notes {
            s.push_str(&format!("note: {note}\n"));
        }
        s
    }

    /// The rows as CSV, one line per [`Row`] (the scaling runs' too), the
    /// header first.
    pub fn csv(&self) -> anyhow::Result<String> {
        let mut w = csv::Writer::from_writer(Vec::new());
        for r in self
            .rows
            .iter()
            .chain(self.scaling.iter().flat_map(ScaleRow::rows))
        {
            w.serialize(CsvRow {
                name: &r.name,
                count: r.count,
                p50_us: r.p50_us,
                p90_us: r.p90_us,
                p99_us: r.p99_us,
                p999_us: r.p999_us,
                max_us: r.max_us,
                mean_us: r.mean_us,
                wait: &self.wait,
                placement: &self.placement,
            })?;
        }
        Ok(String::from_utf8(w.into_inner()?)?)
    }

    /// Writes `bench.csv` and `bench.json` into `dir` (created if needed).
    pub fn write_files(&self, dir: &Path) -> anyhow::Result<()> {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("creating the output folder {}", dir.display()))?;
        let csv = dir.join("bench.csv");
        std::fs::write(&csv, self.csv()?).with_context(|| format!("writing {}", csv.display()))?;
        let json = dir.join("bench.json");
        let mut file =
            std::fs::File::create(&json).with_context(|| format!("writing {}", json.display()))?;
        serde_json::to_writer_pretty(&mut file, self)
            .with_context(|| format!("writing {}", json.display()))?;
        writeln!(file).with_context(|| format!("writing {}", json.display()))?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn report() -> Report {
        let mut h = Histogram::<u64>::new_with_bounds(1, 1_000_000_000, 3).unwrap();
        for ns in 1..=1000u64 {
            h.record(ns * 1000).unwrap();
        }
        Report {
            machine: Machine::here(),
            wait: "blocking".into(),
            wakes: vec!["semaphore".into(), "socket-event".into()],
            placement: "unpinned".into(),
            round_trips: 1000,
            warmup: 100,
            request_bytes: 1,
            reply_bytes: 2,
            twin_steps: 0,
            twin_warmup: 0,
            rows: vec![Row::from_histogram("x-rtt", "x round trip", &h)],
            ratios: vec![Ratio {
                name: "r".into(),
                what: "a ratio".into(),
                value: 2.0,
                target: Some(1.5),
            }],
            floors: vec![Floor {
                name: "handoff-floor-relay-x".into(),
                what: "a floor".into(),
                round_trip_p50_us: 20.0,
                one_way_us: 10.0,
                handoffs: 6,
                value_us: 60.0,
            }],
            scaling: Vec::new(),
            notes: vec!["a note".into()],
        }
    }

    #[test]
    fn percentiles_in_microseconds() {
        let r = &report().rows[0];
        assert_eq!(r.count, 1000);
        assert!((r.p50_us - 500.0).abs() < 1.0, "{}", r.p50_us);
        assert!((r.max_us - 1000.0).abs() < 1.0, "{}", r.max_us);
        assert!(r.p50_us <= r.p90_us && r.p90_us <= r.p99_us && r.p99_us <= r.p999_us);
    }

    #[test]
    fn table_csv_and_json_are_well_formed() {
        let report = report();
        let table = report.table();
        assert!(table.contains("x round trip"));
        assert!(table.contains("MISSED"));
        let csv = report.csv().unwrap();
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(
            lines[0],
            "name,count,p50_us,p90_us,p99_us,p999_us,max_us,mean_us,wait,placement"
        );
        assert_eq!(lines.len(), 2);
        assert_eq!(lines[1].split(',').count(), lines[0].split(',').count());
        assert!(lines[1].starts_with("x-rtt,1000,"), "{}", lines[1]);
        let p50 = lines[1].split(',').nth(2).unwrap();
        assert_eq!(p50, format!("{:.3}", report.rows[0].p50_us));
        assert!(lines[1].ends_with(",blocking,unpinned"), "{}", lines[1]);
        let dir = std::env::temp_dir().join(format!("ap-bench-report-{}", std::process::id()));
        report.write_files(&dir).unwrap();
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("bench.json")).unwrap())
                .unwrap();
        assert_eq!(json["rows"][0]["name"], "x-rtt");
        assert_eq!(json["floors"][0]["name"], "handoff-floor-relay-x");
        assert_eq!(json["floors"][0]["value_us"], 60.0);
        assert!(table.contains("a floor"), "{table}");
        assert_eq!(std::fs::read_to_string(dir.join("bench.csv")).unwrap(), csv);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
