//! `experiment --jobs N`: the study's runs side by side.
//!
//! The study is cut into blocks ([`partition`]): episodes `[a, b)` of one
//! arm, each a multi-process run of its own (its own orchestrator run, robot
//! and UAV processes, iceoryx2 namespace `PREFIX-ARM-BLOCK` and log file),
//! started with its real episode numbers (`RunArgs::first_episode`), so
//! episode `e` of every arm draws from the same streams whatever the blocks:
//! the results do not depend on `--jobs`. Blocks are taken in study order
//! (arm by arm, then by episode) by `N` worker threads of this process, each
//! calling [`run::execute`] for one block at a time; the blocks' episodes are
//! put back together in that order.
//!
//! Why threads and not child `orchestrator run` processes: `run::execute` is
//! the run's library entry point and hands back every collected step, which
//! a child process would have to serialise; and it is safe to call from
//! several threads at once. Each call builds its own iceoryx2 node, ports and
//! WaitSet in its own namespace on its own thread (iceoryx2's ports are not
//! `Send`, and none crosses a thread); its per-run state, its janitor thread,
//! its dead-node scans and its leftover sweep are per run and per namespace;
//! with the experiment's hooks it writes nothing to standard output. The one
//! process-wide piece, the Ctrl-C handler ([`ShutdownSignal`]), is installed
//! once by the experiment and shared: every run's WaitSet watches the same
//! eventfd, and a run that acknowledges it (reads it) first leaves the
//! others to notice the request flag within their bounded wait
//! (`ipc::inbox::RECHECK`). A child's `PR_SET_PDEATHSIG` follows the thread
//! that started it, and a worker outlives its run's children (`execute`
//! reaps them before it returns).
//!
//! Planning: the first block's robot plans with PBVI and saves the policy;
//! every other robot loads it. So the first block runs alone until its first
//! run has ended (the progress bar counts it): the robot saves the policy
//! before it says `Hello`, and no episode starts before the `Welcome`, so by
//! then the file is whole (a mere "the file exists" could catch it half
//! written). Then the other workers start.
//!
//! A failing block stops the others as Ctrl-C would (through the shared
//! signal's flag, [`ShutdownSignal::request`], which every run looks at after
//! each bounded wait), and the study fails with the first failure in study
//! order (exit code 1). Ctrl-C reaches every run through the shared signal;
//! the study writes nothing (exit code 130).

use std::fs;
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use anyhow::Context;
use indicatif::ProgressBar;
use shared::ipc::os::ShutdownSignal;

use super::arms::Arm;
use super::{Args, file_safe};
use crate::flags::ExperimentArgs;
use crate::run::{self, CollectedEpisode, Hooks, RunArgs};

/// The most jobs `--jobs` accepts: every job is a run of `2 + UAVs`
/// processes.
pub const MAX_JOBS: usize = 64;

/// Blocks per job over the whole study: enough for the jobs to stay busy
/// while arms of different costs end at different times.
const BLOCKS_PER_JOB: u64 = 4;

/// The fewest runs in a block cut from an arm: a block's processes take
/// 0.1 to 0.3 s to start, a run about 3 ms.
const MIN_BLOCK_RUNS: u64 = 100;

/// `--jobs`: a whole number in `1..=MAX_JOBS`.
pub fn parse_jobs(s: &str) -> Result<usize, String> {
    match s.trim().parse::<usize>() {
        Ok(0) => Err(
            "0 jobs would run nothing: give at least 1 (the default is the number of CPUs this process may use)"
                .to_owned(),
        ),
        Ok(n) if n <= MAX_JOBS => Ok(n),
        _ => Err(format!(
            "'{}' is not a number of jobs: give a whole number in 1..={MAX_JOBS}",
            shared::limits::echo(s)
        )),
    }
}

/// The default `--jobs`: the CPUs this process may run on (its affinity
/// mask), at most [`MAX_JOBS`].
pub fn default_jobs() -> usize {
    let cpus = match shared::ipc::os::allowed_cpus() {
        Ok(cpus) => cpus.len(),
        Err(_) => std::thread::available_parallelism().map_or(1, usize::from),
    };
    cpus.clamp(1, MAX_JOBS)
}

/// Episodes `[first, end)` of arm `arm`: one run of its own processes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Block {
    /// The arm's index in the study.
    pub arm: usize,
    /// The block's number within its arm (its namespace and log file).
    pub index: usize,
    /// Its first episode.
    pub first: u64,
    /// The episode after its last.
    pub end: u64,
}

impl Block {
    /// Its number of runs.
    pub fn runs(&self) -> u64 {
        self.end - self.first
    }
}

/// Runs per block for `jobs` jobs: with one job a whole arm (one run per
/// arm); else about [`BLOCKS_PER_JOB`] blocks per job over the study, none
/// cut below [`MIN_BLOCK_RUNS`] runs.
pub fn block_runs(arms: usize, runs: u64, jobs: usize) -> u64 {
    if jobs <= 1 || arms == 0 {
        return runs.max(1);
    }
    let wanted = (jobs as u64).saturating_mul(BLOCKS_PER_JOB);
    let per_arm = wanted.div_ceil(arms as u64);
    let most = (runs / MIN_BLOCK_RUNS).max(1);
    runs.div_ceil(per_arm.clamp(1, most)).max(1)
}

/// The study's blocks in study order: arm by arm, each arm's `episodes`
/// (all of them, or a shard's) cut into blocks of `block_runs` (the last
/// may be shorter).
pub fn partition(arms: usize, episodes: Range<u64>, block_runs: u64) -> Vec<Block> {
    let size = block_runs.max(1);
    let mut blocks = Vec::new();
    for arm in 0..arms {
        let mut first = episodes.start;
        let mut index = 0;
        while first < episodes.end {
            let end = first.saturating_add(size).min(episodes.end);
            blocks.push(Block {
                arm,
                index,
                first,
                end,
            });
            first = end;
            index += 1;
        }
    }
    blocks
}

/// What the blocks share: the study's flags, arms, files and signal.
pub struct Study<'a> {
    pub args: &'a Args,
    pub arms: &'a [Arm],
    /// The namespaces' prefix (`--namespace`, or `exp<pid>`).
    pub prefix: String,
    pub policy_file: &'a Path,
    pub logs: &'a Path,
    pub bar: &'a ProgressBar,
    pub shutdown: &'a ShutdownSignal,
    /// Blocks per arm (a lone block keeps the arm's log name).
    pub blocks_per_arm: Vec<usize>,
}

/// One block's results.
pub struct BlockRun {
    /// Its episodes, in order.
    pub episodes: Vec<CollectedEpisode>,
    /// Its run's counters.
    pub stats: run::RunStats,
    /// How long its run took, start-up included.
    pub busy: Duration,
}

impl Study<'_> {
    /// Block `block`'s namespace: `PREFIX-ARM-BLOCK`.
    pub fn namespace(&self, block: &Block) -> String {
        format!("{}-{}-{}", self.prefix, block.arm, block.index)
    }

    /// Block `block`'s log file: `ARM.log`, or `ARM.FIRST-END.log` for an
    /// arm cut into several blocks.
    fn log_file(&self, block: &Block) -> PathBuf {
        let label = file_safe(&self.arms[block.arm].label);
        if self.blocks_per_arm.get(block.arm).copied().unwrap_or(1) > 1 {
            self.logs
                .join(format!("{label}.{}-{}.log", block.first, block.end))
        } else {
            self.logs.join(format!("{label}.log"))
        }
    }

    /// Every block through the processes on `jobs` workers: their results
    /// in study order, or `None` if interrupted (said, the bar abandoned).
    pub fn run_blocks(
        &self,
        blocks: &[Block],
        jobs: usize,
    ) -> anyhow::Result<Option<Vec<BlockRun>>> {
        type Slot = Mutex<Option<anyhow::Result<Option<BlockRun>>>>;
        let slots: Vec<Slot> = blocks.iter().map(|_| Mutex::new(None)).collect();
        let next = AtomicUsize::new(0);
        // A block failed (not interrupted): the others are stopped.
        let failed = AtomicBool::new(false);
        let work = || {
            while !self.shutdown.requested() {
                let i = next.fetch_add(1, Ordering::SeqCst);
                let Some(block) = blocks.get(i) else { break };
                let result = self.run_block(block);
                if result.is_err() && !self.shutdown.requested() {
                    failed.store(true, Ordering::SeqCst);
                    if jobs > 1 {
                        log::info!("experiment: a block failed; stopping the others");
                    }
                    self.shutdown.request();
                }
                *slots[i].lock().unwrap_or_else(|e| e.into_inner()) = Some(result);
            }
        };
        std::thread::scope(|scope| {
            let first = scope.spawn(work);
            // The first block's robot plans: the others wait for its first
            // run to end (the policy file is whole by then).
            while self.bar.position() == 0 && !first.is_finished() && !self.shutdown.requested() {
                std::thread::sleep(Duration::from_millis(5));
            }
            for _ in 1..jobs.min(blocks.len()) {
                scope.spawn(work);
            }
        });
        let mut done = Vec::with_capacity(blocks.len());
        // The arms of the blocks cut short, then of those never started.
        let (mut cut, mut unstarted) = (Vec::new(), Vec::new());
        for (block, slot) in blocks.iter().zip(slots) {
            match slot.into_inner().unwrap_or_else(|e| e.into_inner()) {
                Some(Ok(Some(run))) => done.push(run),
                Some(Err(e)) if failed.load(Ordering::SeqCst) => return Err(e),
                Some(_) => cut.push(block.arm),
                None => unstarted.push(block.arm),
            }
        }
        if done.len() < blocks.len() || self.shutdown.requested() {
            self.bar.abandon();
            cut.dedup();
            let when = match (cut.is_empty(), unstarted.first()) {
                (false, _) => format!(
                    "during arm {}",
                    cut.iter()
                        .map(|&a| self.arms[a].label.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
                (true, Some(&a)) => format!("before arm {}", self.arms[a].label),
                (true, None) => "after the last run".to_string(),
            };
            log::info!("experiment: interrupted {when}; nothing written");
            return Ok(None);
        }
        Ok(Some(done))
    }

    /// One block through the processes; `None` if interrupted.
    fn run_block(&self, block: &Block) -> anyhow::Result<Option<BlockRun>> {
        let started = Instant::now();
        let args = self.args;
        let arm = &self.arms[block.arm];
        let run_args = RunArgs {
            namespace: self.namespace(block),
            experiment: ExperimentArgs {
                scenario: args.scenario.clone(),
                pomdp: args.pomdp.clone(),
                sources: args.sources.clone(),
                policy: arm.policy,
                budget: Some(arm.budget),
                seed: args.seed,
                trace: None,
            },
            episodes: block.runs(),
            first_episode: block.first,
            policy_file: Some(self.policy_file.to_path_buf()),
            inbox_drain: args.inbox_drain,
            batch: args.batch,
            ..RunArgs::default()
        };
        let log = self.log_file(block);
        // A fresh log per study.
        fs::write(&log, "").with_context(|| format!("creating the log file {}", log.display()))?;
        self.bar.set_prefix(arm.label.clone());
        let hooks = Hooks {
            quiet: true,
            progress: Some(self.bar.clone()),
            child_log: Some(log.clone()),
            audit_optimal: arm.audited() && !args.no_audit,
            collect: true,
        };
        let what = format!(
            "arm {}, runs {}..{} (run {})",
            arm.label, block.first, block.end, run_args.namespace
        );
        let (code, outcome) =
            run::execute(&run_args, &hooks, self.shutdown).with_context(|| what.clone())?;
        if self.shutdown.requested() {
            return Ok(None);
        }
        if code != ExitCode::SUCCESS || outcome.episodes.len() as u64 != block.runs() {
            let see = match &outcome.log_failure {
                None => format!("see {} and the messages above", log.display()),
                Some(why) => format!(
                    "its log could not be written ({why}): the processes' messages are above"
                ),
            };
            let why = format!(
                "{what}: the run stopped after {} of {} run(s); {see}",
                outcome.episodes.len(),
                block.runs(),
            );
            return Err(if code == ExitCode::from(shared::exit::OUT_OF_ROOM) {
                shared::exit::out_of_room(why)
            } else {
                shared::exit::failed(anyhow::anyhow!(why))
            });
        }
        let numbered = outcome
            .episodes
            .iter()
            .zip(block.first..)
            .all(|(e, n)| e.episode == n);
        if !numbered {
            return Err(shared::exit::failed(anyhow::anyhow!(
                "internal error: {what}: the run's episodes are not numbered {}..{}",
                block.first,
                block.end
            )));
        }
        Ok(Some(BlockRun {
            episodes: outcome.episodes,
            stats: outcome.stats,
            busy: started.elapsed(),
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every episode of every arm exactly once, in study order, each block
    /// numbered within its arm.
    fn assert_covers(blocks: &[Block], arms: usize, runs: u64) {
        let got: Vec<(usize, u64)> = blocks
            .iter()
            .flat_map(|b| (b.first..b.end).map(move |e| (b.arm, e)))
            .collect();
        let want: Vec<(usize, u64)> = (0..arms)
            .flat_map(|a| (0..runs).map(move |e| (a, e)))
            .collect();
        assert_eq!(got, want);
        for pair in blocks.windows(2) {
            let (a, b) = (pair[0], pair[1]);
            if a.arm == b.arm {
                assert_eq!((b.index, b.first), (a.index + 1, a.end));
            } else {
                assert_eq!((b.arm, b.index, b.first), (a.arm + 1, 0, 0));
            }
        }
        assert!(blocks.iter().all(|b| b.runs() > 0));
    }

    #[test]
    fn blocks_cover_every_episode_once_in_order() {
        for arms in [1, 2, 5] {
            for runs in [1, 2, 7, 12, 100, 1000, 1001] {
                for size in [1, 3, 4, 12, 250, 333, 5000] {
                    assert_covers(&partition(arms, 0..runs, size), arms, runs);
                }
                for jobs in [1, 2, 3, 8, MAX_JOBS] {
                    let size = block_runs(arms, runs, jobs);
                    assert_covers(&partition(arms, 0..runs, size), arms, runs);
                }
            }
        }
        let blocks = partition(2, 0..10, 4);
        let spans: Vec<(usize, usize, u64, u64)> = blocks
            .iter()
            .map(|b| (b.arm, b.index, b.first, b.end))
            .collect();
        assert_eq!(
            spans,
            [
                (0, 0, 0, 4),
                (0, 1, 4, 8),
                (0, 2, 8, 10),
                (1, 0, 0, 4),
                (1, 1, 4, 8),
                (1, 2, 8, 10)
            ]
        );
    }

    // A shard's episodes, [4, 10): blocks of real episode numbers,
    // numbered from 0 within each arm.
    #[test]
    fn a_shards_blocks_keep_the_episodes_numbers() {
        let spans: Vec<(usize, usize, u64, u64)> = partition(2, 4..10, 4)
            .iter()
            .map(|b| (b.arm, b.index, b.first, b.end))
            .collect();
        assert_eq!(
            spans,
            [(0, 0, 4, 8), (0, 1, 8, 10), (1, 0, 4, 8), (1, 1, 8, 10)]
        );
        assert!(partition(3, 5..5, 4).is_empty());
    }

    #[test]
    fn block_sizes_keep_the_jobs_busy_without_tiny_blocks() {
        // One job: one run per arm, as before --jobs.
        assert_eq!(block_runs(5, 1000, 1), 1000);
        // The default study on 2 CPUs: 8 blocks wanted, 2 per arm.
        assert_eq!(block_runs(5, 1000, 2), 500);
        assert_eq!(block_runs(5, 1000, 4), 250);
        // Never below MIN_BLOCK_RUNS once cut.
        assert_eq!(block_runs(5, 1000, MAX_JOBS), 100);
        assert_eq!(block_runs(2, 150, 8), 150);
        assert_eq!(block_runs(1, 12, 3), 12);
    }

    #[test]
    fn jobs_are_checked() {
        assert_eq!(parse_jobs("3"), Ok(3));
        assert!(
            parse_jobs("0")
                .expect_err("rejected")
                .contains("at least 1")
        );
        assert!(parse_jobs("65").expect_err("rejected").contains("1..=64"));
        assert!(parse_jobs("x").expect_err("rejected").contains("'x'"));
        assert!((1..=MAX_JOBS).contains(&default_jobs()));
    }
}
