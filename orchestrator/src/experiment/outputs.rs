//! The study's outputs from its arms' results: the terminal table (also
//! `table.txt`), `results.csv`, `runs.csv`, `results.json` and the figures.
//! The same for a study run here and for one merged from shards
//! (`experiment merge`): only the timing line and keys differ.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::Context;
use shared::grid::GridWorld;
use shared::problem::Problem;
use shared::scenario::Patrol;

use super::checks::{self, Check};
use super::summary::{self, ENTROPY_STEPS, Paired, RunRow};
use super::{ArmResult, csv_out, plots};

/// What the outputs say about the study besides its results.
pub(super) struct Report {
    /// The run seed.
    pub seed: u64,
    /// Runs per arm.
    pub runs: u64,
    /// The scenario file as the user named it (`None`: the embedded one).
    pub scenario_file: Option<String>,
    /// The output folder.
    pub out: PathBuf,
    /// No table on the terminal and no info lines.
    pub quiet: bool,
    /// No figures.
    pub no_figures: bool,
}

impl Report {
    /// The scenario as the captions and the log name it.
    fn scenario_name(&self) -> String {
        self.scenario_file
            .clone()
            .unwrap_or_else(|| "the paper's scenario".to_string())
    }
}

/// How the study ran: its wall time, jobs, blocks and shards (the table's
/// last line and results.json; the only outputs that depend on `--jobs` or
/// `--shard`).
pub(super) struct Timing {
    /// The study's wall time; summed over the shards of a merged study.
    pub wall: Duration,
    /// Its jobs; the most any shard had for a merged study.
    pub jobs: usize,
    /// Its blocks of episodes, over every shard.
    pub blocks: usize,
    /// 1, or the number of shards merged.
    pub shards: usize,
}

/// Computes the comparisons and checks, prints the table (unless quiet),
/// writes the files and the figures: the exit code is 1 if a check failed.
pub(super) fn finish(
    report: &Report,
    problem: &Problem,
    results: &[ArmResult],
    timing: &Timing,
) -> anyhow::Result<ExitCode> {
    let paired = checks::comparisons(results);
    let checks = checks::checks(results);
    let has_goal = problem.task().has_goal();
    let table = render_table(results, &paired, &checks, report, timing, has_goal);
    if !report.quiet {
        print!("{table}");
    }
    write_files(report, problem, results, &paired, &checks, &table, timing)?;
    if !report.no_figures {
        draw_figures(report, problem.grid(), results)?;
    }
    if !report.quiet {
        log::info!(
            "experiment: done in {:.1} s; results in {}",
            timing.wall.as_secs_f64(),
            report.out.display()
        );
    }
    if checks.iter().any(|c| !c.passed) {
        log::error!("experiment: some checks failed (see the table)");
        return Ok(ExitCode::from(1));
    }
    Ok(ExitCode::SUCCESS)
}

/// Fig. 2 (a grid's only), Fig. 3 and the entropy figure, in the output
/// folder.
fn draw_figures(
    report: &Report,
    grid: Option<&GridWorld>,
    results: &[ArmResult],
) -> anyhow::Result<()> {
    let map = grid.map(map_figure);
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
            report.scenario_name(),
            report.seed,
            report.runs
        ),
        map: map.as_ref(),
        policies: &policies,
    };
    let written = plots::write_all(&figures, &report.out)?;
    if !report.quiet {
        log::info!("experiment: wrote {} figure file(s)", written.len());
    }
    Ok(())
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
    report: &Report,
    timing: &Timing,
    has_goal: bool,
) -> String {
    let mut t = String::new();
    let _ = writeln!(
        t,
        "\nDiscounted return over {} run(s) per arm, seed {} (mean ± standard error). H(t): mean belief entropy in nats after all of the t-th step's updates, over the runs still going (H(0) = {:.3}).\n",
        report.runs,
        report.seed,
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
    // A task without a goal has no goal column (Tiger).
    let shown = |c: &usize| has_goal || *c != 4;
    let header: Vec<&str> = header
        .iter()
        .enumerate()
        .filter(|(c, _)| shown(c))
        .map(|(_, h)| *h)
        .collect();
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
        let row = row
            .into_iter()
            .enumerate()
            .filter(|(c, _)| shown(c))
            .map(|(_, v)| v)
            .collect();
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
            let z = match p.z {
                Some(z) => format!("{z:+.1} SE"),
                None => "the same in every run".to_owned(),
            };
            let _ = writeln!(
                t,
                "  {:<24} - {:<24} {:+.3} ± {:.3}  ({z})",
                p.a, p.b, p.mean_difference, p.se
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
    let per_arm = results
        .iter()
        .map(|r| format!("{} {:.1} s", r.arm.label, r.busy.as_secs_f64()))
        .collect::<Vec<_>>()
        .join(", ");
    let (arms, runs, blocks, jobs) = (results.len(), report.runs, timing.blocks, timing.jobs);
    let lost = lost_wakeups(results);
    let recheck = ipc::wake::inbox::RECHECK.as_millis();
    let slow = match slow_robot_steps(results) {
        0 => String::new(),
        n => format!("; {n} step(s) waited over a second for the robot's computation"),
    };
    let wall = timing.wall.as_secs_f64();
    let _ = if timing.shards > 1 {
        writeln!(
            t,
            "\nWall time {wall:.1} s summed over {} shards for {arms} arm(s) x {runs} run(s) in {blocks} block(s) on up to {jobs} job(s) per shard, each shard's PBVI and process start-up included (per arm, its blocks' summed time: {per_arm}); lost wake-ups recovered {lost}, each after a {recheck} ms re-check{slow}.",
            timing.shards
        )
    } else {
        writeln!(
            t,
            "\nWall time {wall:.1} s for {arms} arm(s) x {runs} run(s) in {blocks} block(s) on {jobs} job(s), PBVI and process start-up included (per arm, its blocks' summed time, overlapping other arms' with more than one job: {per_arm}); lost wake-ups recovered {lost}, each after a {recheck} ms re-check{slow}."
        )
    };
    t
}

/// The steps of the study's runs that waited over a second for a robot
/// that computed (measured, like the lost wake-ups).
fn slow_robot_steps(results: &[ArmResult]) -> u64 {
    results.iter().map(|r| r.run.slow_robot_steps).sum()
}

/// The lost wake-ups the study's runs recovered (measured, like the wall
/// time: they depend on the machine's timing, not on the seed).
fn lost_wakeups(results: &[ArmResult]) -> u64 {
    results.iter().map(|r| r.run.lost_wakeups_recovered).sum()
}

fn write_files(
    report: &Report,
    problem: &Problem,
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
        "seed": report.seed,
        "runs_per_arm": report.runs,
        "scenario": report.scenario_file,
        "scenario_summary": problem_summary(problem),
        "wall_seconds": timing.wall.as_secs_f64(),
        "jobs": timing.jobs,
        "blocks": timing.blocks,
        "lost_wakeups_recovered": lost_wakeups(results),
        "slow_robot_steps": slow_robot_steps(results),
        "shards": timing.shards,
        "entropy_steps": ENTROPY_STEPS,
        "summary": results.iter().map(|r| &r.summary).collect::<Vec<_>>(),
        "paired": paired,
        "checks": checks,
        "runs": rows,
    });
    // Whole or not at all: a full disk leaves no empty or half file.
    let write = |name: &str, text: &str| -> anyhow::Result<()> {
        Ok(shared::files::write_replacing(
            &report.out.join(name),
            text.as_bytes(),
        )?)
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

/// What `results.json` says of the problem: the scenario's summary, or the
/// model's and its sources'.
fn problem_summary(problem: &Problem) -> String {
    match problem {
        Problem::Grid(grid) => grid.scenario().summary(),
        Problem::File(file) => format!(
            "{}; {} declared source(s), horizon {}, budget {}",
            file.model().summary(),
            file.sources().sources.len(),
            file.sources().run.horizon,
            file.sources().run.budget
        ),
    }
}

/// Fig. 2's map from the grid's scenario.
fn map_figure(grid: &GridWorld) -> plots::MapFigure {
    let scenario = grid.scenario();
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
