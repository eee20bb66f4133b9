//! `orchestrator experiment merge DIR...`: the folders of every shard of a
//! study (`experiment --shard I/N`, [`super::shard`]) into the files the
//! unsharded study writes (`outputs`): the same runs.csv row for row, the
//! same results.csv, table, results.json, paired differences, checks and
//! figures, and the shards' policy. Only the timing differs: the table's
//! last line and results.json's `wall_seconds`, `jobs`, `blocks`,
//! `lost_wakeups_recovered`, `slow_robot_steps` and
//! `shards` say how the shards ran. The logs stay in the shard folders.

use std::fs;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::Context;
use clap::Args as ClapArgs;
use shared::grid::GridWorld;
use shared::problem::Problem;
use shared::scenario::Scenario;
use shared::task::FileTask;

use super::arms::Arm;
use super::shard::{self, ShardFile};
use super::{ArmResult, add_counters, outputs};

/// `experiment merge`.
#[derive(Clone, Debug, ClapArgs)]
pub struct MergeArgs {
    /// The shard folders, every shard of the study once, in any order (e.g.
    /// results/shard-*).
    #[arg(required = true, value_name = "DIR", num_args = 1..=shard::MAX_SHARDS as usize)]
    pub shards: Vec<PathBuf>,
    /// Output folder for the merged study's files (created if missing).
    #[arg(long, default_value = "results", value_name = "DIR")]
    pub out: PathBuf,
    /// No table (the files are still written).
    #[arg(long)]
    pub quiet: bool,
    /// Do not draw the figures.
    #[arg(long)]
    pub no_figures: bool,
}

/// Reads and checks the shards, then writes the study's files; exit code
/// 1 if one of the study's checks failed.
pub fn run(args: &MergeArgs) -> anyhow::Result<ExitCode> {
    let mut read = Vec::with_capacity(args.shards.len());
    for dir in &args.shards {
        read.push((dir.clone(), ShardFile::read(dir)?));
    }
    let assembled = shard::assemble(read)?;
    let key = &assembled.key;
    let problem = problem_of(key)?;
    let (first_dir, first) = &assembled.shards[0];
    let mut results = Vec::with_capacity(key.arms.len());
    for (i, arm_key) in key.arms.iter().enumerate() {
        let policy = arm_key.policy.parse().map_err(|e| {
            anyhow::anyhow!(
                "{}: arm '{}': {e} (merge with the orchestrator that ran the shards)",
                first_dir.display(),
                arm_key.label
            )
        })?;
        let arm = Arm {
            label: arm_key.label.clone(),
            policy,
            budget: arm_key.budget,
        };
        let mut episodes = Vec::new();
        let mut busy = Duration::ZERO;
        let mut counters = crate::run::RunStats::default();
        for (_, s) in &assembled.shards {
            let part = &s.arms[i];
            episodes.extend(part.episodes.iter().cloned());
            busy += Duration::try_from_secs_f64(part.busy_seconds).unwrap_or_default();
            add_counters(&mut counters, &part.stats);
        }
        results.push(ArmResult::new(arm, episodes, busy, counters, &problem));
    }
    let parts = assembled.shards.iter().map(|(_, s)| &s.part);
    let timing = outputs::Timing {
        wall: Duration::try_from_secs_f64(parts.clone().map(|p| p.wall_seconds).sum())
            .unwrap_or_default(),
        jobs: parts.clone().map(|p| p.jobs as usize).max().unwrap_or(1),
        blocks: parts.map(|p| p.blocks as usize).sum(),
        shards: assembled.shards.len(),
    };
    fs::create_dir_all(&args.out)
        .with_context(|| format!("creating the output folder {}", args.out.display()))?;
    copy_policy(first_dir, first, &args.out)?;
    if !args.quiet {
        log::info!(
            "experiment: merged {} shards of {} arm(s) x {} run(s), seed {}",
            assembled.shards.len(),
            key.arms.len(),
            key.runs,
            key.seed
        );
    }
    let report = outputs::Report {
        seed: key.seed,
        runs: key.runs,
        scenario_file: first.part.scenario_file.clone(),
        out: args.out.clone(),
        quiet: args.quiet,
        no_figures: args.no_figures,
    };
    outputs::finish(&report, &problem, &results, &timing)
}

/// The shards' problem, rebuilt from their key: the scenario's TOML, or the
/// model's and the sources file's texts.
fn problem_of(key: &shard::StudyKey) -> anyhow::Result<Problem> {
    let again = "merge with the orchestrator that ran them";
    Ok(match &key.model {
        None => {
            let scenario = Scenario::from_toml_str(&key.scenario)
                .with_context(|| format!("the shards' scenario ({again})"))?;
            Problem::Grid(Box::new(GridWorld::new(&scenario)?))
        }
        Some(text) => {
            let model = shared::pomdp_file::parse(&text.pomdp)
                .with_context(|| format!("the shards' model ({again})"))?;
            let sources = shared::sources_file::parse(&text.sources, &model)
                .with_context(|| format!("the shards' sources file ({again})"))?;
            Problem::File(Box::new(FileTask::new(model, sources)))
        }
    })
}

/// The first shard's `policy.postcard` into `out`, if it is the policy the
/// shards planned (else a warning: the results do not need it); nothing if
/// the shards loaded a `--policy-file`, which is named instead.
fn copy_policy(
    dir: &std::path::Path,
    first: &ShardFile,
    out: &std::path::Path,
) -> anyhow::Result<()> {
    if let Some(given) = &first.part.policy_file {
        log::info!(
            "experiment: the shards' robots loaded the policy {} (digest {:016x}); not copied",
            shared::limits::echo(given),
            first.key.policy_digest
        );
        return Ok(());
    }
    let from = dir.join("policy.postcard");
    let to = out.join("policy.postcard");
    match shared::limits::read_capped(&from, shared::limits::MAX_POLICY_FILE_BYTES) {
        Ok(bytes) if shared::policy_file::digest(&bytes) == first.key.policy_digest => {
            if from.canonicalize().ok() != to.canonicalize().ok() {
                shared::files::write_replacing(&to, &bytes)?;
            }
        }
        _ => log::warn!(
            "experiment: warning: {} is missing or not the policy the shards planned; {} not written",
            from.display(),
            to.display()
        ),
    }
    Ok(())
}
