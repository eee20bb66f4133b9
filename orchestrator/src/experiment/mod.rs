//! `orchestrator experiment`: the paper's Monte Carlo study (Fig. 2 and
//! Fig. 3) through the real processes.
//!
//! Each arm (a policy with a budget) is run in blocks of episodes, each a
//! multi-process run ([`crate::run::execute`]): one robot process and one
//! process per UAV, started once and kept for all of the block's runs
//! (episodes); with `--jobs 1` a block is a whole arm. Blocks run side by
//! side on `--jobs` worker threads ([`jobs`]). Every block uses the same run
//! seed and its episodes' real numbers, so episode `e` of every arm draws
//! from the same streams, the arms can be compared pairwise, and the results
//! do not depend on `--jobs`. The first block's robot computes the PBVI
//! policy and saves it in the output folder; the others load it.
//!
//! With `--shard I/N` the study runs only the I-th of N disjoint parts of
//! every arm's episodes and writes a shard folder ([`shard`]);
//! `experiment merge` ([`merge`]) turns the N folders into the files of the
//! unsharded study ([`outputs`]), with the same results.

use std::fs;
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use clap::{Args as ClapArgs, Subcommand};
use cmdline::problem::ProblemArgs;
use indicatif::{ProgressBar, ProgressStyle};
use ipc::os::ShutdownSignal;
use shared::belief::Belief;
use shared::problem::Problem;

use crate::run::{self, CollectedEpisode};

pub(crate) mod arms;
mod checks;
mod csv_out;
pub(crate) mod jobs;
mod merge;
mod outputs;
mod plots;
mod shard;
mod summary;

use arms::{Arm, PAPER_ARMS};
use shard::ShardSpec;
use summary::ArmSummary;

/// Episodes in flight per block by default (`--batch`), chosen by
/// measurement: docs/batched-episodes.md.
pub const DEFAULT_BATCH: usize = 256;

/// `orchestrator experiment`.
#[derive(Clone, Debug, ClapArgs)]
#[command(args_conflicts_with_subcommands = true)]
pub struct Args {
    /// `merge`: put the folders of a sharded study together.
    #[command(subcommand)]
    pub command: Option<Command>,
    #[command(flatten)]
    pub problem: ProblemArgs,
    /// Runs (episodes) per arm; the paper used 50 (1 to 1000000, and at
    /// most 1000000 episodes over all arms).
    #[arg(long, default_value_t = 1000, value_parser = clap::value_parser!(u64).range(1..=shared::limits::MAX_RUNS))]
    pub runs: u64,
    /// Run seed: the same seed gives the same table.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// The arms, comma-separated: none, random-K, greedy-K, lazy-K,
    /// optimal-K (K: the budget, in unit-cost UAVs), or POLICY@BUDGET (e.g.
    /// greedy-beta=0.5@3).
    #[arg(long, default_value = PAPER_ARMS)]
    pub arms: String,
    /// Also run Algorithm 1 with each of these cost exponents (e.g.
    /// 0,0.5,1,2) at the budget of `--budget` (default: the scenario's).
    #[arg(long, value_name = "BETAS")]
    pub beta_sweep: Option<String>,
    /// The budget of arms that do not fix their own; default: the
    /// scenario's.
    #[arg(long)]
    pub budget: Option<f64>,
    /// Output folder for results.csv, runs.csv, results.json and the figures
    /// (created if missing); default: results, and results/shard-I-of-N for
    /// a shard.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// No progress bar and no table (the files are still written).
    #[arg(long)]
    pub quiet: bool,
    /// Name the blocks' runs (iceoryx2 namespaces) PREFIX-ARM-BLOCK
    /// (PREFIX-0-0, PREFIX-0-1, ..., PREFIX-1-0, ...); default: exp<process
    /// id>.
    #[arg(long, value_name = "PREFIX")]
    pub namespace: Option<String>,
    /// Do not draw the figures.
    #[arg(long)]
    pub no_figures: bool,
    /// Do not measure the greedy arms' mutual information against the
    /// optimal subset's (the audit costs an exact branch-and-bound search per step).
    #[arg(long)]
    pub no_audit: bool,
    /// How the orchestrator drains its inbox after a wake-up: until-empty
    /// (the default) or once (iceoryx2's examples; for measuring how often
    /// that loses a wake-up, shown in the checks).
    #[arg(long, hide = true, default_value = "until-empty")]
    pub inbox_drain: ipc::wake::inbox::DrainMode,
    /// Runs at most N blocks of episodes side by side, each with its own
    /// processes (1 to 64; default: the number of CPUs this process may
    /// use). The results are the same for every N.
    #[arg(long, value_name = "N", value_parser = jobs::parse_jobs)]
    pub jobs: Option<usize>,
    /// Episodes in flight per block (1 to 256): each step of all of them
    /// is one message per phase between the block's processes. The results
    /// are the same for every K.
    #[arg(long, value_name = "K", default_value_t = DEFAULT_BATCH, value_parser = crate::run::parse_batch)]
    pub batch: usize,
    /// Runs per block (default: from --jobs, a whole arm with one job).
    #[arg(long, hide = true, value_name = "RUNS", value_parser = clap::value_parser!(u64).range(1..))]
    pub block_runs: Option<u64>,
    /// The fewest runs a steal leaves on either side (0: no steals).
    #[arg(long, hide = true, value_name = "RUNS", default_value_t = jobs::MIN_STOLEN_RUNS)]
    pub steal_runs: u64,
    /// The policy every block's robot loads, checked against the model
    /// before any block starts: `orchestrator solve`'s JSON (read, never
    /// written) or the robot's own file (e.g. an earlier study's
    /// policy.postcard; planned by the first block and saved there if
    /// missing). Default: planned by the first block into DIR's
    /// policy.postcard.
    #[arg(long, value_name = "FILE")]
    pub policy_file: Option<PathBuf>,
    /// Run only the I-th of N disjoint parts of every arm's episodes (I
    /// from 1 to N; the same seeds as the whole study) and write a shard
    /// folder; `experiment merge` puts the N folders together.
    #[arg(long, value_name = "I/N", value_parser = ShardSpec::parse)]
    pub shard: Option<ShardSpec>,
}

/// `experiment`'s subcommands.
#[derive(Clone, Debug, Subcommand)]
pub enum Command {
    /// Merge the folders of every shard of a study (`--shard I/N`) into the
    /// files the unsharded study writes.
    Merge(merge::MergeArgs),
}

impl Args {
    /// The problem's files as the outputs name them (`None`: the embedded
    /// scenario).
    fn problem_file(&self) -> Option<String> {
        (self.problem != ProblemArgs::default()).then(|| self.problem_name())
    }

    /// The problem as the captions and the log name it.
    fn problem_name(&self) -> String {
        match (
            &self.problem.scenario,
            &self.problem.pomdp,
            &self.problem.sources,
        ) {
            (_, Some(pomdp), Some(sources)) => {
                format!("{} with {}", pomdp.display(), sources.display())
            }
            (Some(path), _, _) => path.display().to_string(),
            _ => "the paper's scenario".to_string(),
        }
    }

    /// The output folder: `--out`, or its default.
    fn out(&self) -> PathBuf {
        match (&self.out, self.shard) {
            (Some(out), _) => out.clone(),
            (None, Some(spec)) => Path::new("results").join(spec.folder_name()),
            (None, None) => PathBuf::from("results"),
        }
    }

    /// The episodes of every arm this study runs: all of them, or its
    /// shard's.
    fn episodes(&self) -> anyhow::Result<Range<u64>> {
        match self.shard {
            None => Ok(0..self.runs),
            Some(spec) if spec.count > self.runs => bail!(
                "--shard {spec}: {} shards of {} run(s) per arm would leave some empty; give at most {} shards, or more --runs",
                spec.count,
                self.runs,
                self.runs
            ),
            Some(spec) => Ok(spec.episodes(self.runs)),
        }
    }
}

/// One arm's results.
struct ArmResult {
    arm: Arm,
    episodes: Vec<CollectedEpisode>,
    summary: ArmSummary,
    /// The summed time of the arm's blocks (they overlap other arms' with
    /// more than one job).
    busy: Duration,
    /// The arm's runs: stalls, lost wake-ups recovered, steps over budget
    /// (summed over its blocks).
    run: run::RunStats,
}

impl ArmResult {
    /// `arm`'s episodes, in order, summarised.
    fn new(
        arm: Arm,
        episodes: Vec<CollectedEpisode>,
        busy: Duration,
        run: run::RunStats,
        problem: &Problem,
    ) -> ArmResult {
        // H(b_0): the robot's initial belief is the model's.
        let task = problem.task();
        let initial_entropy = Belief::initial(task.pomdp()).entropy();
        let obstacles = problem
            .grid()
            .map_or(&[][..], |g| &g.scenario().map.obstacles[..]);
        let summary = summary::summarise(
            &arm.label,
            &arm.policy.to_string(),
            arm.budget,
            &episodes,
            task.pomdp().n_states(),
            obstacles,
            initial_entropy,
        );
        ArmResult {
            arm,
            episodes,
            summary,
            busy,
            run,
        }
    }
}

/// The counters a study adds up over its blocks (and a merge over its
/// shards).
fn add_counters(total: &mut run::RunStats, part: &run::RunStats) {
    total.episodes += part.episodes;
    total.steps += part.steps;
    total.stalls += part.stalls;
    total.slow_robot_steps += part.slow_robot_steps;
    total.steps_over_budget += part.steps_over_budget;
    total.lost_wakeups_recovered += part.lost_wakeups_recovered;
}

/// Runs the study (or one shard of it) and writes its files; `merge` puts
/// shards together.
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    if let Some(Command::Merge(merge_args)) = &args.command {
        return merge::run(merge_args);
    }
    let started = Instant::now();
    let problem = args.problem.load()?;
    for warning in problem.warnings() {
        log::warn!("orchestrator: warning: {warning}");
    }
    let arms = arms_of(args, &problem)?;
    let episodes = args.episodes()?;
    let jobs = args.jobs.unwrap_or_else(jobs::default_jobs);
    let span = episodes.end - episodes.start;
    let (blocks, steal_min, most_blocks) = blocks_of(args, arms.len(), &episodes);
    let prefix = namespace_prefix(args, &blocks, most_blocks)?;
    let given = given_policy(args, &problem)?;
    let out = args.out();
    let (logs, planned_file) =
        prepare_out(&out, args.shard.is_some(), args.policy_file.as_deref())?;
    let policy_file = args.policy_file.clone().unwrap_or(planned_file);
    let bar = progress_bar(args, arms.len() as u64 * span)?;
    if !args.quiet {
        log::info!(
            "experiment: {} arm(s) x {} run(s){}, seed {}, problem {}, through the processes in {} block(s) on {jobs} job(s) (logs in {})",
            arms.len(),
            args.runs,
            args.shard.map_or(String::new(), |s| format!(
                ", shard {s}: runs {}..{} of each arm",
                episodes.start, episodes.end
            )),
            args.seed,
            args.problem_name(),
            blocks.len(),
            logs.display()
        );
        say_policy(given.as_ref(), &policy_file);
    }
    let shutdown = ShutdownSignal::install().context("installing the signal handler")?;
    let study = jobs::Study {
        args,
        arms: &arms,
        prefix,
        policy_file: &policy_file,
        first_plans: given.is_none(),
        logs: &logs,
        bar: &bar,
        shutdown: &shutdown,
        blocks_per_arm: blocks_per_arm(&blocks, arms.len()),
        steal_min,
    };
    let Some((results, blocks_run)) = run_arms(&study, &blocks, jobs, &problem)? else {
        return Ok(ExitCode::from(130));
    };
    bar.finish_and_clear();
    let timing = outputs::Timing {
        wall: started.elapsed(),
        jobs,
        blocks: blocks_run,
        shards: 1,
    };
    if let Some(spec) = args.shard {
        let used = UsedPolicy {
            path: &policy_file,
            digest: given.as_ref().map(|g| g.digest),
        };
        return write_shard(args, spec, &problem, &results, &timing, &used, &out);
    }
    let report = outputs::Report {
        seed: args.seed,
        runs: args.runs,
        scenario_file: args.problem_file(),
        out,
        quiet: args.quiet,
        no_figures: args.no_figures,
    };
    outputs::finish(&report, &problem, &results, &timing)
}

/// The blocks of every arm's `episodes`, the fewest runs a steal leaves (0:
/// none) and the most blocks an arm may end with: fixed blocks with
/// `--block-runs`, else a block per arm, cut by steals.
fn blocks_of(args: &Args, arms: usize, episodes: &Range<u64>) -> (Vec<jobs::Block>, u64, u64) {
    let span = episodes.end - episodes.start;
    let (block_runs, steal_min) = match args.block_runs {
        Some(runs) => (runs, 0),
        None => (span, args.steal_runs),
    };
    let blocks = jobs::partition(arms, episodes.clone(), block_runs);
    let most_blocks = match steal_min {
        0 => 1,
        min => span / min + 1,
    };
    (blocks, steal_min, most_blocks)
}

/// Says where the blocks' policy comes from.
fn say_policy(given: Option<&shared::policy_file::Given>, policy_file: &Path) {
    match given {
        Some(given) => log::info!(
            "experiment: every block's robot loads {}; nothing is planned",
            given.describe()
        ),
        None => log::info!(
            "experiment: the first block's robot plans and saves the policy to {}; the others load it",
            policy_file.display()
        ),
    }
}

/// `--policy-file`, checked against the problem before any block starts:
/// `Some` if it exists and fits (every block loads it, none plans), `None`
/// if there is none to load (the first block plans, into it if given).
fn given_policy(
    args: &Args,
    problem: &Problem,
) -> anyhow::Result<Option<shared::policy_file::Given>> {
    let Some(path) = &args.policy_file else {
        return Ok(None);
    };
    Ok(match shared::policy_file::find(path, problem)? {
        shared::policy_file::Found::Policy(given) => Some(given),
        _ => None,
    })
}

/// A model file's study: the texts of its two files, for the shard's key
/// (read again: the merge rebuilds the problem from them).
fn model_text(args: &Args) -> anyhow::Result<Option<shard::ModelText>> {
    let (Some(pomdp), Some(sources)) = (&args.problem.pomdp, &args.problem.sources) else {
        return Ok(None);
    };
    let read = |path: &Path, cap| {
        shared::limits::read_text_capped(path, cap).map_err(|e| match e {
            shared::limits::CappedRead::Io(e) => {
                anyhow::anyhow!("reading {} again for the shard: {e}", path.display())
            }
            shared::limits::CappedRead::TooLarge(n) => {
                anyhow::anyhow!("{} grew to {n} bytes during the study", path.display())
            }
        })
    };
    Ok(Some(shard::ModelText {
        pomdp: read(pomdp, shared::limits::MAX_POMDP_FILE_BYTES)?,
        sources: read(sources, shared::limits::MAX_SOURCES_FILE_BYTES)?,
    }))
}

/// The policy a study's robots loaded: its file, and its digest if it was
/// given (read before the study; else the file is read after it).
struct UsedPolicy<'a> {
    path: &'a Path,
    digest: Option<u64>,
}

impl UsedPolicy<'_> {
    /// The policy file's digest ([`shared::policy_file::digest`]).
    fn digest(&self) -> anyhow::Result<u64> {
        if let Some(digest) = self.digest {
            return Ok(digest);
        }
        let bytes = shared::policy_file::read(self.path)?;
        Ok(shared::policy_file::digest(&bytes))
    }
}

/// A shard's folder: its runs and what identifies its study.
fn write_shard(
    args: &Args,
    spec: ShardSpec,
    problem: &Problem,
    results: &[ArmResult],
    timing: &outputs::Timing,
    policy: &UsedPolicy<'_>,
    out: &Path,
) -> anyhow::Result<ExitCode> {
    let episodes = spec.episodes(args.runs);
    let file = shard::ShardFile {
        key: shard::StudyKey {
            program: format!("orchestrator {}", env!("CARGO_PKG_VERSION")),
            scenario: problem
                .grid()
                .map_or_else(String::new, |g| g.scenario().to_toml()),
            model: model_text(args)?,
            arms: results
                .iter()
                .map(|r| shard::ArmKey {
                    label: r.arm.label.clone(),
                    policy: r.arm.policy.to_string(),
                    budget: r.arm.budget,
                })
                .collect(),
            seed: args.seed,
            runs: args.runs,
            audit: !args.no_audit,
            shards: spec.count,
            policy_digest: policy.digest()?,
        },
        part: shard::ShardPart {
            shard: spec,
            first: episodes.start,
            end: episodes.end,
            policy_file: args.policy_file.as_ref().map(|p| p.display().to_string()),
            scenario_file: args.problem_file(),
            wall_seconds: timing.wall.as_secs_f64(),
            jobs: timing.jobs as u64,
            blocks: timing.blocks as u64,
        },
        arms: results
            .iter()
            .map(|r| shard::ArmPart {
                episodes: r.episodes.clone(),
                stats: r.run,
                busy_seconds: r.busy.as_secs_f64(),
            })
            .collect(),
    };
    file.write(out)?;
    if !args.quiet {
        log::info!(
            "experiment: shard {spec} (runs {}..{} of each arm) done in {:.1} s, in {}; when all {} shards are done: orchestrator experiment merge FOLDER... (every shard's folder)",
            episodes.start,
            episodes.end,
            timing.wall.as_secs_f64(),
            out.display(),
            spec.count
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// The arms to run (`--arms`, then `--beta-sweep`'s new ones), each checked
/// against the selection cap before any process starts.
fn arms_of(args: &Args, problem: &Problem) -> anyhow::Result<Vec<Arm>> {
    let default_budget = match args.budget {
        Some(b) if (0.0..=shared::limits::MAX_BUDGET).contains(&b) => b,
        Some(b) => bail!(
            "--budget {}: a budget is a number in [0, {}] (limits::MAX_BUDGET)",
            shared::limits::echo_number(b),
            shared::limits::MAX_BUDGET
        ),
        None => problem.budget_and_beta().0,
    };
    let mut arms = Arm::parse_list(&args.arms, default_budget).map_err(anyhow::Error::msg)?;
    if let Some(text) = &args.beta_sweep {
        let betas = arms::parse_betas(text).map_err(anyhow::Error::msg)?;
        for arm in Arm::beta_sweep(&betas, default_budget) {
            if arms.iter().all(|a| a.label != arm.label) {
                arms.push(arm);
            }
        }
    }
    if arms.is_empty() {
        bail!("no arms to run: give --arms (e.g. {PAPER_ARMS})");
    }
    let episodes = (arms.len() as u64).saturating_mul(args.runs);
    if episodes > shared::limits::MAX_STUDY_EPISODES {
        bail!(
            "{} arm(s) x {} run(s) = {episodes} episodes, more than a study may have ({}, limits::MAX_STUDY_EPISODES: each episode's steps are kept until the report is written): give fewer --runs or arms",
            arms.len(),
            args.runs,
            shared::limits::MAX_STUDY_EPISODES
        );
    }
    for arm in &arms {
        problem
            .check_selection(&arm.policy, arm.budget)
            .map_err(|e| anyhow::anyhow!("arm '{}': budget {e}", arm.label))?;
    }
    Ok(arms)
}

/// The output and log folders, created; the policy file's path, an old
/// policy removed (the first robot plans and saves, so that planning is
/// part of this study) unless it is the `--policy-file` given, and for a
/// shard an old shard file.
fn prepare_out(
    out: &Path,
    shard: bool,
    given: Option<&Path>,
) -> anyhow::Result<(PathBuf, PathBuf)> {
    fs::create_dir_all(out)
        .with_context(|| format!("creating the output folder {}", out.display()))?;
    let logs = out.join("logs");
    fs::create_dir_all(&logs)
        .with_context(|| format!("creating the log folder {}", logs.display()))?;
    let policy_file = out.join("policy.postcard");
    let is_given = given.is_some_and(|given| {
        matches!((given.canonicalize(), policy_file.canonicalize()), (Ok(a), Ok(b)) if a == b)
    });
    if policy_file.exists() && !is_given {
        fs::remove_file(&policy_file)
            .with_context(|| format!("removing the old policy {}", policy_file.display()))?;
    }
    if shard {
        shard::ShardFile::remove_old(out)?;
    }
    Ok((logs, policy_file))
}

/// The progress bar over every run of every arm (hidden with `--quiet`).
fn progress_bar(args: &Args, total: u64) -> anyhow::Result<ProgressBar> {
    if args.quiet {
        return Ok(ProgressBar::hidden());
    }
    let bar = ProgressBar::new(total);
    bar.set_style(
        ProgressStyle::with_template(
            "{prefix:>24} [{bar:32}] {pos}/{len} runs, {elapsed} elapsed, ETA {eta}",
        )
        .context("the progress bar's template")?
        .progress_chars("=> "),
    );
    Ok(bar)
}

/// The namespaces' prefix (`--namespace`, or `exp<pid>`), checked with the
/// longest block suffix before any process starts.
fn namespace_prefix(
    args: &Args,
    blocks: &[jobs::Block],
    most_blocks: u64,
) -> anyhow::Result<String> {
    let prefix = args
        .namespace
        .clone()
        .unwrap_or_else(|| format!("exp{}", std::process::id()));
    // A steal numbers its block after the arm's others: at most
    // `most_blocks` per arm.
    let longest = blocks
        .iter()
        .map(|b| {
            format!(
                "{prefix}-{}-{}",
                b.arm,
                (b.index as u64).max(most_blocks - 1)
            )
        })
        .max_by_key(String::len)
        .unwrap_or_else(|| prefix.clone());
    ipc::Namespace::new(&longest).with_context(|| {
        format!(
            "--namespace {}: the blocks' runs are named PREFIX-ARM-BLOCK (the longest here {longest})",
            shared::limits::echo(&prefix)
        )
    })?;
    Ok(prefix)
}

/// How many blocks each arm has.
fn blocks_per_arm(blocks: &[jobs::Block], arms: usize) -> Vec<usize> {
    let mut count = vec![0; arms];
    for b in blocks {
        if let Some(c) = count.get_mut(b.arm) {
            *c += 1;
        }
    }
    count
}

/// Every block through the processes, put back together arm by arm and
/// summarised; `None` if interrupted (said, the bar abandoned).
fn run_arms(
    study: &jobs::Study<'_>,
    blocks: &[jobs::Block],
    jobs: usize,
    problem: &Problem,
) -> anyhow::Result<Option<(Vec<ArmResult>, usize)>> {
    let Some(done) = study.run_blocks(blocks, jobs)? else {
        return Ok(None);
    };
    let mut results = Vec::with_capacity(study.arms.len());
    for (i, arm) in study.arms.iter().enumerate() {
        let mut episodes = Vec::new();
        let mut busy = Duration::ZERO;
        let mut counters = run::RunStats::default();
        for block in done.iter().filter(|run| run.block.arm == i) {
            episodes.extend(block.episodes.iter().cloned());
            busy += block.busy;
            add_counters(&mut counters, &block.stats);
        }
        results.push(ArmResult::new(
            arm.clone(),
            episodes,
            busy,
            counters,
            problem,
        ));
    }
    Ok(Some((results, done.len())))
}

/// A label as a file name.
fn file_safe(label: &str) -> String {
    label
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '.' {
                c
            } else {
                '_'
            }
        })
        .collect()
}
