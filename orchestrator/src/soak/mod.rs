//! `orchestrator soak`: a chaos soak that measures how reliable a run is.
//!
//! It starts `orchestrator run --episodes 0` (this executable, endless and
//! unpaced, with a short `--uav-deadline` and `--stats FILE`) as a child, in
//! a namespace of its own, and while the run steps it attaches extra UAVs,
//! SIGKILLs UAVs (its own and the run's), starts killed ids again and
//! SIGSTOPs / SIGCONTs UAVs, at moments drawn from `--seed` alone
//! ([`schedule`]), optionally beside `--hogs` busy threads. About once a
//! second it samples the orchestrator's and the robot's memory and
//! descriptors and the run's files ([`sampler`]). After the warm-up (the
//! first tenth of the soak) and at the end it settles the swarm back to the
//! scenario's UAVs (nothing stopped, no extra) and takes the baseline and
//! the final sample: the same processes then hold the same resources, so
//! any growth between the two is a leak. At the end it sends SIGINT to the
//! run, ends every process it started and reports ([`report`]).
//!
//! Exit codes: 0 every check holds, 1 a check failed, 2 bad input, 130
//! Ctrl-C (everything it started is ended and the run's files removed).

use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitCode, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use ipc::os::ShutdownSignal;
use ipc::{self, Namespace};

mod args;
mod hogs;
pub mod procs;
pub mod report;
pub mod sampler;
pub mod schedule;
pub mod swarm;

use crate::run::RunStats;
pub use args::Args;
use args::Config;
use hogs::Hogs;
use report::Report;
use sampler::{Phase, Resources, Sample};
use schedule::{Event, Schedule};
use swarm::Swarm;

/// Steps of a soak given neither `--steps` nor `--duration`.
pub const DEFAULT_STEPS: u64 = 1_000_000;

/// How long the run may take to make its first step (planning included).
const START_LIMIT: Duration = Duration::from_secs(180);

/// How long a settled swarm must run before its sample is taken.
const SETTLE_TIME: Duration = Duration::from_secs(2);

/// The longest the soak waits for the swarm to settle.
const SETTLE_LIMIT: Duration = Duration::from_secs(20);

/// How long the run has to exit after SIGINT, and the soak's UAVs after the
/// run.
const EXIT_LIMIT: Duration = Duration::from_secs(30);
const UAV_EXIT_LIMIT: Duration = Duration::from_secs(5);

/// The longest sleep of the soak's loop (it reads the stats file and the
/// processes' states each time).
const TICK: Duration = Duration::from_millis(100);

/// How often the soak samples the resources.
const SAMPLE_EVERY: Duration = Duration::from_secs(1);

/// Bytes of the run's log shown when it fails.
const LOG_TAIL: u64 = 8 * 1024;

/// Runs the soak.
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let config = Config::check(args)?;
    std::fs::create_dir_all(&config.out)
        .with_context(|| format!("creating the output folder {}", config.out.display()))?;
    let shutdown = ShutdownSignal::install().context("installing the signal handler")?;
    let mut soak = Soak::start(&config)?;
    log::info!(
        "orchestrator: soak: started the run (pid {}) in namespace {}; its log: {}",
        soak.run_pid,
        config.namespace,
        soak.log_path.display()
    );
    let driven = soak.drive(&shutdown);
    let report = soak.finish();
    driven?;
    report
        .write(&config.out, &soak.samples)
        .context("writing the report")?;
    print!("{}", report.table());
    if !report.run_ended_cleanly || report.stats.steps == 0 {
        log::warn!(
            "orchestrator: soak: the end of the run's log ({}):\n{}",
            soak.log_path.display(),
            log_tail(&soak.log_path)
        );
    }
    log::info!(
        "orchestrator: soak: wrote {} and {}",
        config.out.join("soak.json").display(),
        config.out.join("samples.csv").display()
    );
    Ok(if report.interrupted {
        ExitCode::from(130)
    } else if report.ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

/// The last few kB of the run's log.
fn log_tail(path: &Path) -> String {
    let Ok(mut file) = File::open(path) else {
        return String::new();
    };
    let len = file.metadata().map(|m| m.len()).unwrap_or(0);
    let _ = file.seek(SeekFrom::Start(len.saturating_sub(LOG_TAIL)));
    let mut bytes = Vec::new();
    let _ = file.read_to_end(&mut bytes);
    String::from_utf8_lossy(&bytes).trim_end().to_string()
}

/// A soak under way.
struct Soak<'a> {
    cfg: &'a Config,
    started: Instant,
    run: Child,
    run_pid: u32,
    run_status: Option<ExitStatus>,
    /// The run exited before the soak asked it to.
    run_ended_early: bool,
    sigint_sent: bool,
    log_path: PathBuf,
    stats_path: PathBuf,
    swarm: Swarm,
    schedule: Schedule,
    next_event: Event,
    /// Chaos time before the current chaos stretch, and its start.
    chaos_before: Duration,
    chaos_since: Option<Instant>,
    stats: RunStats,
    stats_value: serde_json::Value,
    stats_reads: u64,
    first_step_at: Option<Instant>,
    last_progress: Option<Instant>,
    in_stall: bool,
    observed_stalls: u64,
    longest_gap: Duration,
    stopped_at: Option<Instant>,
    samples: Vec<Sample>,
    next_sample: Instant,
    phase: Phase,
    baseline_steps: Option<u64>,
    final_steps: Option<u64>,
    interrupted: bool,
    hogs: Hogs,
    finished: bool,
}

impl<'a> Soak<'a> {
    // Long: the soak's set-up in order (executables, run, baseline, swarm); each step depends on the last.
    fn start(cfg: &'a Config) -> anyhow::Result<Soak<'a>> {
        let exe = std::env::current_exe().context("locating the orchestrator executable")?;
        let uav_exe = exe.with_file_name("uav-swarm");
        if !uav_exe.is_file() {
            bail!(
                "cannot find the uav-swarm executable at {}: build all binaries with `cargo build --release --workspace`",
                uav_exe.display()
            );
        }
        let stats_path = cfg.out.join("stats.json");
        let _ = std::fs::remove_file(&stats_path);
        let log_path = cfg.out.join("run.log");
        File::create(&log_path).with_context(|| format!("creating {}", log_path.display()))?;
        // Appended to by the run, its children, the soak's UAVs and the soak.
        let log = std::fs::OpenOptions::new()
            .append(true)
            .open(&log_path)
            .with_context(|| format!("opening {}", log_path.display()))?;
        let mut cmd = Command::new(&exe);
        cmd.arg("run")
            .arg("--namespace")
            .arg(cfg.namespace.as_str())
            .arg("--episodes")
            .arg("0")
            .arg("--seed")
            .arg(cfg.seed.to_string())
            .arg("--policy")
            .arg(cfg.policy.to_string())
            .arg("--uav-deadline")
            .arg(format!("{}ms", cfg.uav_deadline.as_secs_f64() * 1e3))
            .arg("--batch")
            .arg(cfg.batch.to_string())
            .arg("--stats")
            .arg(&stats_path);
        if let Some(path) = &cfg.scenario_path {
            cmd.arg("--scenario").arg(path);
        }
        if let Some(path) = &cfg.policy_file {
            cmd.arg("--policy-file").arg(path);
        }
        // The episode lines are many and say nothing the stats do not.
        cmd.stdout(Stdio::null());
        let run = swarm::spawn(cmd, &log)?;
        let run_pid = run.id();
        let now = Instant::now();
        let swarm = Swarm::new(
            uav_exe,
            cfg.namespace.as_str(),
            &cfg.scenario,
            (cfg.max_extra, cfg.extra_cost),
            log,
            now,
        );
        let mut schedule = Schedule::new(cfg.seed, cfg.interval);
        let next_event = schedule.next().context("the schedule is endless")?;
        Ok(Soak {
            cfg,
            started: now,
            run,
            run_pid,
            run_status: None,
            run_ended_early: false,
            sigint_sent: false,
            log_path,
            stats_path,
            swarm,
            schedule,
            next_event,
            chaos_before: Duration::ZERO,
            chaos_since: None,
            stats: RunStats::default(),
            stats_value: serde_json::Value::Null,
            stats_reads: 0,
            first_step_at: None,
            last_progress: None,
            in_stall: false,
            observed_stalls: 0,
            longest_gap: Duration::ZERO,
            stopped_at: None,
            samples: Vec::new(),
            next_sample: now,
            phase: Phase::StartUp,
            baseline_steps: None,
            final_steps: None,
            interrupted: false,
            hogs: Hogs::start(cfg.hogs),
            finished: false,
        })
    }

    /// Whether the soak must stop now (Ctrl-C, or the run is gone).
    fn must_stop(&mut self, shutdown: &ShutdownSignal) -> bool {
        if shutdown.requested() {
            self.interrupted = true;
        }
        self.interrupted || self.run_status.is_some()
    }

    /// The run has stepped long enough, or far enough.
    fn done(&self, fraction: f64) -> bool {
        let by_steps = self
            .cfg
            .steps
            .is_some_and(|n| self.stats.steps as f64 >= n as f64 * fraction);
        let by_time = self
            .cfg
            .duration
            .zip(self.first_step_at)
            .is_some_and(|(d, at)| at.elapsed() >= d.mul_f64(fraction));
        by_steps || by_time
    }

    fn drive(&mut self, shutdown: &ShutdownSignal) -> anyhow::Result<()> {
        // Start-up: until the run's first step.
        let start_limit = Instant::now() + START_LIMIT;
        while self.first_step_at.is_none() {
            self.tick();
            if self.must_stop(shutdown) {
                return Ok(());
            }
            if Instant::now() > start_limit {
                log::warn!(
                    "orchestrator: soak: the run took no step within {} s",
                    START_LIMIT.as_secs()
                );
                return Ok(());
            }
            self.sleep();
        }
        log::info!(
            "orchestrator: soak: the run is stepping; chaos begins (seed {})",
            self.cfg.seed
        );
        // A sample at the start of every phase.
        self.phase = Phase::WarmUp;
        self.next_sample = Instant::now();
        self.chaos_loop(shutdown, 0.1)?;
        if self.must_stop(shutdown) {
            return Ok(());
        }
        self.settle(shutdown, Phase::Baseline)?;
        self.phase = Phase::Chaos;
        self.next_sample = Instant::now();
        self.chaos_loop(shutdown, 1.0)?;
        self.stopped_at = Some(Instant::now());
        if self.must_stop(shutdown) {
            return Ok(());
        }
        self.settle(shutdown, Phase::Final)?;
        Ok(())
    }

    /// Chaos until the run has done `fraction` of the soak.
    fn chaos_loop(&mut self, shutdown: &ShutdownSignal, fraction: f64) -> anyhow::Result<()> {
        self.chaos_since = Some(Instant::now());
        loop {
            self.tick();
            if self.must_stop(shutdown) || self.done(fraction) {
                break;
            }
            while self.next_event.at <= self.chaos_now() {
                let event = self.next_event;
                self.next_event = self.schedule.next().context("the schedule is endless")?;
                self.swarm.fire(event.action)?;
            }
            self.sleep();
        }
        if let Some(since) = self.chaos_since.take() {
            self.chaos_before += since.elapsed();
        }
        Ok(())
    }

    fn chaos_now(&self) -> Duration {
        self.chaos_before + self.chaos_since.map_or(Duration::ZERO, |s| s.elapsed())
    }

    /// Sleeps until the next thing due, at most [`TICK`].
    fn sleep(&self) {
        let now = Instant::now();
        let mut until = (now + TICK).min(self.next_sample);
        if let Some(at) = self.swarm.next_continue() {
            until = until.min(at);
        }
        if let Some(since) = self.chaos_since {
            let due = self.next_event.at.saturating_sub(self.chaos_before);
            until = until.min(since + due);
        }
        std::thread::sleep(
            until
                .saturating_duration_since(now)
                .max(Duration::from_millis(5)),
        );
    }

    /// Brings the swarm back to the scenario's UAVs, lets the run step with
    /// it for [`SETTLE_TIME`] and takes the `phase` sample.
    fn settle(&mut self, shutdown: &ShutdownSignal, phase: Phase) -> anyhow::Result<()> {
        self.phase = Phase::Settle;
        self.next_sample = Instant::now();
        let limit = Instant::now() + SETTLE_LIMIT;
        loop {
            self.swarm.restore()?;
            let steps = self.stats.steps;
            let since = Instant::now();
            while since.elapsed() < SETTLE_TIME || self.stats.steps == steps {
                self.tick();
                if self.must_stop(shutdown) || Instant::now() > limit {
                    break;
                }
                self.sleep();
            }
            if self.must_stop(shutdown) {
                return Ok(());
            }
            // A UAV started again may have been refused (its id not yet
            // free): try again.
            let (alive, all) = self.swarm.scenario_counts();
            if alive == all {
                break;
            }
            if Instant::now() > limit {
                log::warn!(
                    "orchestrator: soak: the swarm did not settle within {} s: the {} sample has {alive} of {all} scenario UAVs",
                    SETTLE_LIMIT.as_secs(),
                    phase.name(),
                );
                break;
            }
        }
        let sample = self.sample(phase);
        match phase {
            Phase::Baseline => self.baseline_steps = Some(sample.steps),
            Phase::Final => self.final_steps = Some(sample.steps),
            _ => {}
        }
        self.samples.push(sample);
        Ok(())
    }

    /// Notices the run's end, updates the swarm, reads the stats, watches
    /// the progress and takes the sample due.
    fn tick(&mut self) {
        let now = Instant::now();
        if self.run_status.is_none()
            && let Ok(Some(status)) = self.run.try_wait()
        {
            self.run_status = Some(status);
            if !self.sigint_sent {
                self.run_ended_early = true;
                log::warn!("orchestrator: soak: the run ended by itself ({status})");
            }
        }
        let run_pid = self.run_status.is_none().then_some(self.run_pid);
        self.swarm.update(run_pid, now);
        self.read_stats(now);
        if let Some(at) = self.last_progress
            && self.stopped_at.is_none()
            && self.run_status.is_none()
        {
            let gap = now - at;
            self.longest_gap = self.longest_gap.max(gap);
            if gap > self.cfg.stall_limit && !self.in_stall {
                self.in_stall = true;
                self.observed_stalls += 1;
                log::warn!(
                    "orchestrator: soak: no progress for {:.1} s at step {}",
                    gap.as_secs_f64(),
                    self.stats.steps
                );
            }
        }
        if now >= self.next_sample {
            let sample = self.sample(self.phase);
            self.samples.push(sample);
            self.next_sample = now + SAMPLE_EVERY;
        }
    }

    /// Reads the stats file if the run has written it again.
    fn read_stats(&mut self, now: Instant) {
        let Some((stats, value)) = sampler::read_stats(&self.stats_path) else {
            return;
        };
        if value == self.stats_value {
            return;
        }
        self.stats_reads += 1;
        let progressed = stats.steps > self.stats.steps;
        self.stats = stats;
        self.stats_value = value;
        if progressed {
            self.first_step_at.get_or_insert(now);
            self.last_progress = Some(now);
            self.in_stall = false;
        }
    }

    fn sample(&self, phase: Phase) -> Sample {
        let r = Resources::measure(
            self.run_pid,
            self.swarm.robot_pid(),
            &self.cfg.namespace.prefix(),
        );
        let (uavs, stopped) = self.swarm.counts();
        Sample {
            t_s: self.started.elapsed().as_secs_f64(),
            phase,
            steps: self.stats.steps,
            episodes: self.stats.episodes,
            orchestrator_rss_kb: r.orchestrator_rss_kb,
            orchestrator_fds: r.orchestrator_fds,
            robot_rss_kb: r.robot_rss_kb,
            robot_fds: r.robot_fds,
            shm_files: r.shm_files,
            iceoryx2_files: r.iceoryx2_files,
            uavs,
            stopped,
        }
    }

    /// Ends every process of the soak and the run, removes what they left
    /// and builds the report.
    // Long: the soak's tear-down in order (signals, waits, sweeps, the final sample), as the report needs it.
    fn finish(&mut self) -> Report {
        self.finished = true;
        self.stopped_at.get_or_insert_with(Instant::now);
        self.hogs.end();
        self.swarm.continue_all();
        let mut run_killed = false;
        if self.run_status.is_none() {
            self.sigint_sent = true;
            let _ = ipc::os::send_signal(self.run_pid, libc::SIGINT);
            match swarm::wait_for(&mut self.run, EXIT_LIMIT) {
                Some(status) => self.run_status = Some(status),
                None => {
                    log::warn!(
                        "orchestrator: soak: the run did not exit within {} s of SIGINT: killing it",
                        EXIT_LIMIT.as_secs()
                    );
                    let _ = self.run.kill();
                    self.run_status = self.run.wait().ok();
                    run_killed = true;
                }
            }
        }
        // The run told every UAV to shut down; those still there are ended.
        let lingering = self.swarm.end(UAV_EXIT_LIMIT);
        if !lingering.is_empty() {
            log::warn!("orchestrator: soak: UAV(s) {lingering:?} did not exit with the run: ended");
        }
        // The last stats write.
        self.read_stats(Instant::now());
        let leftovers = remove_leftovers(&self.cfg.namespace);
        let run_exit = match self.run_status {
            Some(s) => match (s.code(), std::os::unix::process::ExitStatusExt::signal(&s)) {
                (Some(code), _) => format!("exit code {code}"),
                (None, Some(sig)) => format!("killed by signal {sig}"),
                _ => s.to_string(),
            },
            None => "unknown".to_string(),
        };
        let clean_code = self
            .run_status
            .and_then(|s| s.code())
            .is_some_and(|c| c == 0 || c == 130);
        let millis = |d: Duration| u64::try_from(d.as_millis()).unwrap_or(u64::MAX);
        let mut report = Report {
            namespace: self.cfg.namespace.to_string(),
            seed: self.cfg.seed,
            interrupted: self.interrupted,
            elapsed_s: self.started.elapsed().as_secs_f64(),
            stepping_s: match (self.first_step_at, self.stopped_at) {
                (Some(a), Some(b)) => b.saturating_duration_since(a).as_secs_f64(),
                _ => 0.0,
            },
            steps_limit: self.cfg.steps,
            duration_limit_s: self.cfg.duration.map(|d| d.as_secs_f64()),
            uav_deadline_ms: millis(self.cfg.uav_deadline),
            interval_ms: millis(self.cfg.interval),
            hogs: self.cfg.hogs as usize,
            run_exit,
            run_ended_cleanly: clean_code
                && !run_killed
                && (!self.run_ended_early || self.interrupted),
            stats: self.stats,
            missing_stats_fields: if self.stats_value.is_null() {
                vec!["the whole stats file".to_string()]
            } else {
                sampler::missing_fields(&self.stats_value)
            },
            stats_reads: self.stats_reads,
            chaos: self.swarm.chaos.clone(),
            observed_stalls: self.observed_stalls,
            stall_limit_s: self.cfg.stall_limit.as_secs_f64(),
            longest_gap_s: self.longest_gap.as_secs_f64(),
            resources: report::metrics(&self.samples),
            fd_slack: self.cfg.fd_slack,
            leftover_files: leftovers,
            ..Report::default()
        };
        report.evaluate(self.baseline_steps, self.final_steps);
        report
    }
}

impl Drop for Soak<'_> {
    /// On an error half-way: end everything anyway.
    fn drop(&mut self) {
        if !self.finished {
            let _ = self.finish();
        }
    }
}

/// The run's files still in /dev/shm (and iceoryx2's root there) once every process
/// has ended; removes them (the dead nodes' resources through iceoryx2, then
/// whatever remains: the namespace is the soak's alone).
fn remove_leftovers(namespace: &Namespace) -> Vec<String> {
    let prefix = namespace.prefix();
    let (shm, iox) = procs::run_files(&prefix);
    let left: Vec<String> = shm
        .iter()
        .chain(&iox)
        .map(|p| p.display().to_string())
        .collect();
    if left.is_empty() {
        return left;
    }
    if let Ok(config) = ipc::config(namespace, ipc::Role::Orchestrator) {
        for path in ipc::WakePath::ALL {
            let _ = ipc::sweep_dead_nodes(&config, path);
        }
    }
    ipc::remove_run_leftovers(namespace);
    let (shm, iox) = procs::run_files(&prefix);
    for path in shm.iter().chain(&iox) {
        let _ = std::fs::remove_file(path);
    }
    left
}
