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

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::fs;
use std::io::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use clap::Args as ClapArgs;
use indicatif::{ProgressBar, ProgressStyle};
use shared::belief::Belief;
use shared::grid::GridWorld;
use shared::ipc::os::ShutdownSignal;
use shared::scenario::{Patrol, Scenario};
use shared::select::SelectionPolicy;

use crate::run::{self, CollectedEpisode};

pub(crate) mod arms;
mod csv_out;
pub(crate) mod jobs;
mod plots;
mod summary;

use arms::{Arm, PAPER_ARMS};
use summary::{ArmSummary, ENTROPY_STEPS, Paired, RunRow};

/// `orchestrator experiment`.
#[derive(Clone, Debug, ClapArgs)]
pub struct Args {
    /// Scenario file (TOML); default: the paper's experiment.
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<PathBuf>,
    /// Runs (episodes) per arm; the paper used 50.
    #[arg(long, default_value_t = 1000, value_parser = clap::value_parser!(u64).range(1..))]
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
    /// (created if missing).
    #[arg(long, default_value = "results")]
    pub out: PathBuf,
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
    pub inbox_drain: shared::ipc::inbox::DrainMode,
    /// Runs at most N blocks of episodes side by side, each with its own
    /// processes (1 to 64; default: the number of CPUs this process may
    /// use). The results are the same for every N.
    #[arg(long, value_name = "N", value_parser = jobs::parse_jobs)]
    pub jobs: Option<usize>,
    /// Runs per block (default: from --jobs, a whole arm with one job).
    #[arg(long, hide = true, value_name = "RUNS", value_parser = clap::value_parser!(u64).range(1..))]
    pub block_runs: Option<u64>,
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

/// Runs the study and writes its files.
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let started = Instant::now();
    let scenario = match &args.scenario {
        Some(path) => Scenario::load(path)?,
        None => Scenario::paper(),
    };
    for warning in scenario.warnings() {
        log::warn!("orchestrator: warning: {warning}");
    }
    let grid = GridWorld::new(&scenario)?;
    let arms = arms_of(args, &scenario)?;
    let jobs = args.jobs.unwrap_or_else(jobs::default_jobs);
    let block_runs = args
        .block_runs
        .unwrap_or_else(|| jobs::block_runs(arms.len(), args.runs, jobs));
    let blocks = jobs::partition(arms.len(), args.runs, block_runs);
    let prefix = namespace_prefix(args, &blocks)?;
    let (logs, policy_file) = prepare_out(args)?;
    let bar = progress_bar(args, arms.len() as u64 * args.runs)?;
    if !args.quiet {
        log::info!(
            "experiment: {} arm(s) x {} run(s), seed {}, scenario {}, through the processes in {} block(s) on {jobs} job(s) (logs in {})",
            arms.len(),
            args.runs,
            args.seed,
            args.scenario
                .as_ref()
                .map_or("the paper's (embedded)".to_string(), |p| p
                    .display()
                    .to_string()),
            blocks.len(),
            logs.display()
        );
    }
    let shutdown = ShutdownSignal::install().context("installing the signal handler")?;
    let study = jobs::Study {
        args,
        arms: &arms,
        prefix,
        policy_file: &policy_file,
        logs: &logs,
        bar: &bar,
        shutdown: &shutdown,
        blocks_per_arm: blocks_per_arm(&blocks, arms.len()),
    };
    let Some(results) = run_arms(&study, &blocks, jobs, &grid)? else {
        return Ok(ExitCode::from(130));
    };
    bar.finish_and_clear();
    let wall = started.elapsed();

    let paired = comparisons(&results);
    let checks = checks(&results);
    let timing = Timing {
        wall,
        jobs,
        blocks: blocks.len(),
    };
    let table = render_table(&results, &paired, &checks, args, &timing);
    if !args.quiet {
        print!("{table}");
    }
    write_files(args, &scenario, &results, &paired, &checks, &table, &timing)?;
    if !args.no_figures {
        draw_figures(args, &grid, &scenario, &results)?;
    }
    if !args.quiet {
        log::info!(
            "experiment: done in {:.1} s; results in {}",
            wall.as_secs_f64(),
            args.out.display()
        );
    }
    if checks.iter().any(|c| !c.passed) {
        log::error!("experiment: some checks failed (see the table)");
        return Ok(ExitCode::from(1));
    }
    Ok(ExitCode::SUCCESS)
}

/// The arms to run (`--arms`, then `--beta-sweep`'s new ones), each checked
/// against the selection cap before any process starts.
fn arms_of(args: &Args, scenario: &Scenario) -> anyhow::Result<Vec<Arm>> {
    let default_budget = match args.budget {
        Some(b) if (0.0..=shared::limits::MAX_BUDGET).contains(&b) => b,
        Some(b) => bail!(
            "--budget {}: a budget is a number in [0, {}] (limits::MAX_BUDGET)",
            shared::limits::echo_number(b),
            shared::limits::MAX_BUDGET
        ),
        None => scenario.budget,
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
    for arm in &arms {
        scenario
            .check_selection(&arm.policy, arm.budget)
            .map_err(|e| anyhow::anyhow!("arm '{}': budget {e}", arm.label))?;
    }
    Ok(arms)
}

/// The output and log folders, created; the policy file's path, an old
/// policy removed (the first robot plans and saves, so that planning is
/// part of this study).
fn prepare_out(args: &Args) -> anyhow::Result<(PathBuf, PathBuf)> {
    fs::create_dir_all(&args.out)
        .with_context(|| format!("creating the output folder {}", args.out.display()))?;
    let logs = args.out.join("logs");
    fs::create_dir_all(&logs)
        .with_context(|| format!("creating the log folder {}", logs.display()))?;
    let policy_file = args.out.join("policy.postcard");
    if policy_file.exists() {
        fs::remove_file(&policy_file)
            .with_context(|| format!("removing the old policy {}", policy_file.display()))?;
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
fn namespace_prefix(args: &Args, blocks: &[jobs::Block]) -> anyhow::Result<String> {
    let prefix = args
        .namespace
        .clone()
        .unwrap_or_else(|| format!("exp{}", std::process::id()));
    let longest = blocks
        .iter()
        .map(|b| format!("{prefix}-{}-{}", b.arm, b.index))
        .max_by_key(String::len)
        .unwrap_or_else(|| prefix.clone());
    shared::ipc::Namespace::new(&longest).with_context(|| {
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
    grid: &GridWorld,
) -> anyhow::Result<Option<Vec<ArmResult>>> {
    let Some(done) = study.run_blocks(blocks, jobs)? else {
        return Ok(None);
    };
    // H(b_0): the robot's initial belief is the model's.
    let initial_entropy = Belief::initial(grid.pomdp()).entropy();
    let mut results = Vec::with_capacity(study.arms.len());
    for (i, arm) in study.arms.iter().enumerate() {
        let mut episodes = Vec::with_capacity(study.args.runs as usize);
        let mut busy = Duration::ZERO;
        let mut counters = run::RunStats::default();
        for (_, block) in blocks.iter().zip(&done).filter(|(b, _)| b.arm == i) {
            episodes.extend(block.episodes.iter().cloned());
            busy += block.busy;
            counters.episodes += block.stats.episodes;
            counters.steps += block.stats.steps;
            counters.stalls += block.stats.stalls;
            counters.steps_over_budget += block.stats.steps_over_budget;
            counters.lost_wakeups_recovered += block.stats.lost_wakeups_recovered;
        }
        let summary = summary::summarise(
            &arm.label,
            &arm.policy.to_string(),
            arm.budget,
            &episodes,
            grid.n_cells(),
            &grid.scenario().map.obstacles,
            initial_entropy,
        );
        results.push(ArmResult {
            arm: arm.clone(),
            episodes,
            summary,
            busy,
            run: counters,
        });
    }
    Ok(Some(results))
}

/// Fig. 2, Fig. 3 and the entropy figure, in the output folder.
fn draw_figures(
    args: &Args,
    grid: &GridWorld,
    scenario: &Scenario,
    results: &[ArmResult],
) -> anyhow::Result<()> {
    let map = map_figure(grid, scenario);
    let policies: Vec<plots::PolicyFigure> = results
        .iter()
        .map(|r| plots::PolicyFigure {
            name: r.arm.label.clone(),
            visits: r.summary.visits.clone(),
            mean_return: r.summary.mean_return,
            se_return: r.summary.se_return,
            entropy: r.summary.entropy_curve.clone(),
        })
        .collect();
    let figures = plots::Figures {
        caption: format!(
            "{}, seed {}, {} runs per arm, through the processes",
            args.scenario
                .as_ref()
                .map_or("the paper's scenario".to_string(), |p| p
                    .display()
                    .to_string()),
            args.seed,
            args.runs
        ),
        map: &map,
        policies: &policies,
    };
    let written = plots::write_all(&figures, &args.out)?;
    if !args.quiet {
        log::info!("experiment: wrote {} figure file(s)", written.len());
    }
    Ok(())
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

/// The paired comparisons the issue asks for, where both arms ran: greedy-2
/// vs none, greedy-2 vs random-2, greedy-1 vs random-1; and, for a beta
/// sweep, each beta against plain greedy (beta = 0) and against the random
/// arms at the same budget.
fn comparisons(results: &[ArmResult]) -> Vec<Paired> {
    let by_label: BTreeMap<&str, &ArmResult> =
        results.iter().map(|r| (r.arm.label.as_str(), r)).collect();
    let mut pairs: Vec<(&str, &str)> = vec![
        ("greedy-2", "none"),
        ("greedy-2", "random-2"),
        ("greedy-1", "random-1"),
        ("greedy-1", "none"),
        ("greedy-1", "random-2"),
        ("random-2", "none"),
        ("greedy-2", "greedy-1"),
    ];
    let sweep: Vec<&ArmResult> = results
        .iter()
        .filter(|r| r.arm.label.starts_with("greedy-beta="))
        .collect();
    let plain = sweep
        .iter()
        .find(|r| r.arm.policy == SelectionPolicy::Greedy { beta: 0.0 });
    for r in &sweep {
        if let Some(p) = plain
            && p.arm.label != r.arm.label
        {
            pairs.push((r.arm.label.as_str(), p.arm.label.as_str()));
        }
        for other in results {
            if matches!(
                other.arm.policy,
                SelectionPolicy::Random { .. } | SelectionPolicy::None
            ) && (other.arm.budget == r.arm.budget || other.arm.policy == SelectionPolicy::None)
            {
                pairs.push((r.arm.label.as_str(), other.arm.label.as_str()));
            }
        }
    }
    let mut out: Vec<Paired> = Vec::new();
    for (a, b) in pairs {
        if out.iter().any(|p| p.a == a && p.b == b) {
            continue;
        }
        if let (Some(ra), Some(rb)) = (by_label.get(a), by_label.get(b))
            && let Some(p) = summary::paired((a, &ra.episodes), (b, &rb.episodes))
        {
            out.push(p);
        }
    }
    out
}

/// A check the study makes on itself.
#[derive(Clone, Debug, serde::Serialize)]
struct Check {
    what: String,
    passed: bool,
}

/// Built-in policies are never refused, miss no reading and never exceed
/// their budget; lazy greedy reproduces greedy exactly; no policy beats the
/// optimum's mutual information; greedy stays above Theorem 1's
/// 1 - 1/sqrt(e).
fn checks(results: &[ArmResult]) -> Vec<Check> {
    let mut out = Vec::new();
    for r in results {
        let s = &r.summary;
        out.push(Check {
            what: format!(
                "{}: no refusals, no missing readings, at most {} spent per step (spent at most {})",
                s.arm, s.budget, s.max_spent
            ),
            passed: s.refusals == 0
                && shared::select::fits(s.max_spent, s.budget)
                && s.missing == 0,
        });
        // Lost wake-ups are measured, not hidden: each cost one bounded
        // re-check (shared::ipc::inbox::RECHECK); a stall would be a step
        // without progress for over a second.
        out.push(Check {
            what: format!(
                "{}: no stalled step and no step over budget in the processes (stalls {}, steps over budget {}; lost wake-ups recovered {}, each after a {} ms re-check)",
                s.arm,
                r.run.stalls,
                r.run.steps_over_budget,
                r.run.lost_wakeups_recovered,
                shared::ipc::inbox::RECHECK.as_millis()
            ),
            passed: r.run.stalls == 0 && r.run.steps_over_budget == 0,
        });
        if let SelectionPolicy::Random { k } = r.arm.policy {
            out.push(Check {
                what: format!(
                    "{}: at most {k} UAV(s) per step (asked at most {})",
                    s.arm, s.max_uavs
                ),
                passed: s.max_uavs <= k,
            });
        }
        if let Some(min) = s.mi_ratio_min {
            out.push(Check {
                what: format!(
                    "{}: mutual information never above the optimum's (max ratio within 1e-9)",
                    s.arm
                ),
                passed: r.episodes.iter().flat_map(|e| &e.steps).all(|st| {
                    st.optimal_mutual_information
                        .is_none_or(|opt| st.record.mutual_information <= opt + 1e-9)
                }),
            });
            if matches!(r.arm.policy, SelectionPolicy::Greedy { beta } | SelectionPolicy::LazyGreedy { beta } if beta == 1.0)
            {
                out.push(Check {
                    what: format!(
                        "{}: greedy / optimal >= 1 - 1/sqrt(e) = 0.393 at every step (min {min:.3})",
                        s.arm
                    ),
                    passed: min >= 1.0 - (-0.5f64).exp() - 1e-12,
                });
            }
        }
    }
    for lazy in results {
        if let SelectionPolicy::LazyGreedy { beta } = lazy.arm.policy
            && let Some(greedy) = results.iter().find(|g| {
                g.arm.policy == SelectionPolicy::Greedy { beta } && g.arm.budget == lazy.arm.budget
            })
        {
            out.push(Check {
                what: format!(
                    "{} reproduces {} exactly (same UAVs, readings, paths and returns)",
                    lazy.arm.label, greedy.arm.label
                ),
                passed: summary::identical(&lazy.episodes, &greedy.episodes),
            });
        }
    }
    out
}

/// How the study ran: its wall time, jobs and blocks (the table's last line
/// and results.json; the only outputs that depend on `--jobs`).
struct Timing {
    wall: Duration,
    jobs: usize,
    blocks: usize,
}

/// A number for the table (`-` when absent).
fn opt(v: Option<f64>, decimals: usize) -> String {
    v.map_or("-".to_string(), |x| format!("{x:.decimals$}"))
}

/// The terminal table (also saved as `table.txt`).
// Long: the study's table and checks, section by section in print order (its bytes are the committed table.txt).
fn render_table(
    results: &[ArmResult],
    paired: &[Paired],
    checks: &[Check],
    args: &Args,
    timing: &Timing,
) -> String {
    let mut t = String::new();
    let _ = writeln!(
        t,
        "\nDiscounted return over {} run(s) per arm, seed {} (mean ± standard error). H(t): mean belief entropy in nats after all of the t-th step's updates, over the runs still going (H(0) = {:.3}).\n",
        args.runs,
        args.seed,
        results
            .first()
            .and_then(|r| r.summary.entropy_curve.first())
            .copied()
            .unwrap_or(f64::NAN)
    );
    let header = [
        "arm",
        "return",
        "±SE",
        "SD",
        "goal%",
        "steps",
        "obst%",
        "H(t=1)",
        "H(t=5)",
        "H(t=10)",
        "H(t=20)",
        "UAVs/step",
        "spent/step",
        "refusals",
        "MI/opt min",
        "MI/opt mean",
    ];
    let mut rows: Vec<Vec<String>> = vec![header.iter().map(|h| (*h).to_string()).collect()];
    for r in results {
        let s = &r.summary;
        let mut row = vec![
            s.arm.clone(),
            format!("{:.3}", s.mean_return),
            format!("{:.3}", s.se_return),
            format!("{:.3}", s.sd_return),
            format!("{:.1}", 100.0 * s.goal_rate),
            format!("{:.2}", s.mean_steps),
            format!("{:.2}", 100.0 * s.obstacle_share),
        ];
        row.extend(s.entropy_at.iter().map(|h| opt(*h, 3)));
        row.extend([
            format!("{:.3}", s.uavs_per_step),
            format!("{:.3}", s.spent_per_step),
            s.refusals.to_string(),
            opt(s.mi_ratio_min, 3),
            opt(s.mi_ratio_mean, 3),
        ]);
        rows.push(row);
    }
    let widths: Vec<usize> = (0..header.len())
        .map(|c| rows.iter().map(|r| r[c].chars().count()).max().unwrap_or(0))
        .collect();
    for row in &rows {
        let cells: Vec<String> = row
            .iter()
            .enumerate()
            .map(|(c, v)| {
                if c == 0 {
                    format!("{v:<w$}", w = widths[c])
                } else {
                    format!("{v:>w$}", w = widths[c])
                }
            })
            .collect();
        let _ = writeln!(t, "{}", cells.join("  ").trim_end());
    }
    if !paired.is_empty() {
        let _ = writeln!(
            t,
            "\nPaired differences of the mean return (same seeds per run):\n"
        );
        for p in paired {
            let _ = writeln!(
                t,
                "  {:<24} - {:<24} {:+.3} ± {:.3}  ({:+.1} SE)",
                p.a, p.b, p.mean_difference, p.se, p.z
            );
        }
    }
    let _ = writeln!(t, "\nChecks:\n");
    for c in checks {
        let _ = writeln!(
            t,
            "  [{}] {}",
            if c.passed { "ok" } else { "FAILED" },
            c.what
        );
    }
    let _ = writeln!(
        t,
        "\nWall time {:.1} s for {} arm(s) x {} run(s) in {} block(s) on {} job(s), PBVI and process start-up included (per arm, its blocks' summed time, overlapping other arms' with more than one job: {}).",
        timing.wall.as_secs_f64(),
        results.len(),
        args.runs,
        timing.blocks,
        timing.jobs,
        results
            .iter()
            .map(|r| format!("{} {:.1} s", r.arm.label, r.busy.as_secs_f64()))
            .collect::<Vec<_>>()
            .join(", ")
    );
    t
}

fn write_files(
    args: &Args,
    scenario: &Scenario,
    results: &[ArmResult],
    paired: &[Paired],
    checks: &[Check],
    table: &str,
    timing: &Timing,
) -> anyhow::Result<()> {
    let rows: Vec<RunRow> = results
        .iter()
        .flat_map(|r| summary::run_rows(&r.arm.label, &r.episodes))
        .collect();
    let json = serde_json::json!({
        "seed": args.seed,
        "runs_per_arm": args.runs,
        "scenario": args.scenario.as_ref().map(|p| p.display().to_string()),
        "scenario_summary": scenario.summary(),
        "wall_seconds": timing.wall.as_secs_f64(),
        "jobs": timing.jobs,
        "blocks": timing.blocks,
        "entropy_steps": ENTROPY_STEPS,
        "summary": results.iter().map(|r| &r.summary).collect::<Vec<_>>(),
        "paired": paired,
        "checks": checks,
        "runs": rows,
    });
    let write = |name: &str, text: &str| -> anyhow::Result<()> {
        let path = args.out.join(name);
        let mut f =
            fs::File::create(&path).with_context(|| format!("creating {}", path.display()))?;
        f.write_all(text.as_bytes())
            .with_context(|| format!("writing {}", path.display()))
    };
    write("results.csv", &csv_out::summary_csv(results)?)?;
    write("runs.csv", &csv_out::runs_csv(&rows)?)?;
    write(
        "results.json",
        &serde_json::to_string_pretty(&json).context("encoding results.json")?,
    )?;
    write("table.txt", table)?;
    Ok(())
}

/// Fig. 2's map from the scenario.
fn map_figure(grid: &GridWorld, scenario: &Scenario) -> plots::MapFigure {
    let mut rings = Vec::new();
    let mut ring_uavs = Vec::new();
    for ring in &scenario.rings {
        rings.push(ring.cells.clone());
        ring_uavs.push(
            scenario
                .uavs
                .iter()
                .filter(|u| matches!(&u.patrol, Patrol::Ring { ring: r, .. } if *r == ring.name))
                .map(|u| u.id)
                .collect(),
        );
    }
    plots::MapFigure {
        width: grid.width(),
        height: grid.height(),
        obstacles: scenario.map.obstacles.clone(),
        goal: grid.goal(),
        start: grid.start(),
        rings,
        ring_uavs,
    }
}
