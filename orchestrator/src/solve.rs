//! `orchestrator solve MODEL.pomdp`: the anytime solver on its own
//! ([`shared::solver`]), with the habits of SARSOP's `pomdpsol`: a target
//! gap (`--precision`), a `--timeout`, Ctrl-C keeping what it has, a
//! progress line per trial (the first ten, then at most one a second, and
//! the last), the policy as JSON, and `--simulate N --seed S` to check the
//! policy's value by sampling.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::Args;
use ipc::os::ShutdownSignal;
use shared::policy_file::{SolveJson, SolveVector};
use shared::pomdp::Pomdp;
use shared::pomdp_file::{self, ModelFile};
use shared::solver::{self, Progress, SolverConfig, Stop, simulate};

use crate::flags::parse_duration;

/// `--timeout`: the duration grammar of every flag, or a bare number of
/// seconds (pomdpsol's `--timeout 60`).
fn parse_timeout(s: &str) -> Result<Duration, String> {
    let bare = !s.is_empty() && s.chars().all(|c| c.is_ascii_digit() || c == '.');
    let duration = if bare {
        parse_duration(&format!("{s}s"))
    } else {
        parse_duration(s)
    };
    duration.map_err(|e| format!("{e}; or a number of seconds, e.g. 60"))
}

/// The most `--simulate` episodes.
const MAX_SIMULATE: u64 = 10_000_000;

/// `orchestrator solve`.
#[derive(Debug, Args)]
pub struct SolveArgs {
    /// The model, in Cassandra's `.pomdp` format.
    #[arg(value_name = "MODEL.pomdp")]
    pub model: PathBuf,
    /// Stop when the upper minus the lower bound at the start belief is at
    /// most this.
    #[arg(long, default_value_t = 1e-3, value_parser = parse_precision)]
    pub precision: f64,
    /// Stop after this long: a duration (30s, 5m) or, as pomdpsol takes
    /// it, a number of seconds (60); the bounds' set-up included.
    #[arg(long, default_value = "60s", value_parser = parse_timeout)]
    pub timeout: Duration,
    /// The deepest a trial walks from the start belief (1 to 100000).
    #[arg(long, default_value_t = 200, value_parser = clap::value_parser!(u64).range(1..=100_000))]
    pub max_depth: u64,
    /// The policy file: JSON, or with a name ending in `.postcard` the
    /// robot's own format (binary, about a third of the JSON's size, read
    /// many times faster by every robot of a study); default: MODEL's name
    /// with `.policy.json`, in the current folder.
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Then run the policy for N seeded episodes and print the mean
    /// discounted return with its standard error.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..=MAX_SIMULATE))]
    pub simulate: Option<u64>,
    /// The seed of `--simulate`'s episodes.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// No progress lines.
    #[arg(long)]
    pub quiet: bool,
}

fn parse_precision(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(p) if p.is_finite() && p > 0.0 => Ok(p),
        _ => Err(format!(
            "'{}' is not a precision: give a number > 0 (the target gap between the bounds, e.g. 1e-3)",
            shared::limits::echo(s)
        )),
    }
}

/// Loads, solves, writes the policy and (with `--simulate`) checks it.
pub fn run(args: &SolveArgs) -> anyhow::Result<ExitCode> {
    let loaded = Instant::now();
    let file = pomdp_file::load(&args.model)?;
    let out = match &args.out {
        Some(out) => out.clone(),
        None => default_out(&args.model),
    };
    if !args.quiet {
        describe(&args.model, &file, loaded.elapsed());
    }
    let shutdown = ShutdownSignal::install().context("installing the signal handler")?;
    let config = SolverConfig {
        precision: args.precision,
        max_depth: args.max_depth as usize,
        ..SolverConfig::default()
    };
    let started = Instant::now();
    let deadline = started + args.timeout;
    let mut lines = ProgressLines::new(args.quiet, started);
    let solved = solver::solve(&file.pomdp, &config, &mut |p| lines.see(p), &|| {
        if shutdown.requested() {
            Some(Stop::Interrupted)
        } else if Instant::now() >= deadline {
            Some(Stop::Timeout)
        } else {
            None
        }
    })?;
    let seconds = started.elapsed().as_secs_f64();
    lines.last(&solved.progress);
    let p = solved.progress;
    write_policy(&out, &args.model, &file, &solved, seconds)?;
    log::info!(
        "solve: stopped after {seconds:.3} s, {}: lower {:.6}, upper {:.6}, gap {:.6} at the start belief; {} alpha vectors, {} beliefs; policy in {}",
        solved.stop.describe(),
        p.lower,
        p.upper,
        p.gap(),
        p.alpha_vectors,
        p.beliefs,
        out.display()
    );
    if solved.stop == Stop::Interrupted {
        return Ok(ExitCode::from(130));
    }
    if let Some(episodes) = args.simulate {
        return check_by_simulation(&file.pomdp, &solved, episodes, args.seed, &shutdown);
    }
    Ok(ExitCode::SUCCESS)
}

/// `MODEL`'s file name with `.policy.json` for its extension, here.
fn default_out(model: &Path) -> PathBuf {
    let stem = model
        .file_stem()
        .map_or("model".into(), |s| s.to_string_lossy().into_owned());
    PathBuf::from(format!("{stem}.policy.json"))
}

/// The model's sizes, sparsity, memory and rows renormalised.
fn describe(path: &Path, file: &ModelFile, took: Duration) {
    log::info!(
        "solve: {}: {}; loaded in {:.3} s",
        path.display(),
        file.summary(),
        took.as_secs_f64()
    );
    if !file.renormalised.is_empty() {
        log::info!(
            "solve: {} row(s) summed to 1 only within the tolerance and were renormalised",
            file.renormalised.len()
        );
    }
}

/// The progress lines: every trial among the first ten, then at most one a
/// second, then the last.
struct ProgressLines {
    quiet: bool,
    started: Instant,
    last_printed: Option<(usize, Instant)>,
}

impl ProgressLines {
    fn new(quiet: bool, started: Instant) -> Self {
        ProgressLines {
            quiet,
            started,
            last_printed: None,
        }
    }

    fn see(&mut self, p: &Progress) {
        let due = match self.last_printed {
            None => true,
            Some((_, at)) => p.trial <= 10 || at.elapsed() >= Duration::from_secs(1),
        };
        if due {
            self.print(p);
        }
    }

    fn last(&mut self, p: &Progress) {
        if self.last_printed.map(|(t, _)| t) != Some(p.trial) {
            self.print(p);
        }
    }

    fn print(&mut self, p: &Progress) {
        self.last_printed = Some((p.trial, Instant::now()));
        if !self.quiet {
            log::info!(
                "solve: {:>9.3} s  trial {:>6}  lower {:>12.6}  upper {:>12.6}  gap {:>10.6}  alpha vectors {:>6}  beliefs {:>7}",
                self.started.elapsed().as_secs_f64(),
                p.trial,
                p.lower,
                p.upper,
                p.gap(),
                p.alpha_vectors,
                p.beliefs
            );
        }
    }
}

/// The policy file ([`SolveJson`]): the alpha vectors with their actions,
/// the model's fingerprint, the bounds and why the solver stopped; or, for
/// a `.postcard` name, the robot's own format ([`shared::pbvi::Policy::save`]:
/// the vectors and the fingerprint).
fn write_policy(
    out: &Path,
    model: &Path,
    file: &ModelFile,
    solved: &solver::Solved,
    seconds: f64,
) -> anyhow::Result<()> {
    if out
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("postcard"))
    {
        return Ok(solved.policy.save_to_path(out)?);
    }
    let p = solved.progress;
    let policy = SolveJson {
        model: model.display().to_string(),
        model_fingerprint: format!("{:016x}", file.pomdp.fingerprint()),
        states: file.pomdp.n_states(),
        actions: &file.actions,
        discount: file.pomdp.gamma(),
        lower_bound: p.lower,
        upper_bound: p.upper,
        gap: p.gap(),
        stopped: solved.stop.describe(),
        trials: p.trial,
        seconds,
        alpha_vectors: SolveVector::all(solved.policy.alpha_vectors(), &file.actions),
    };
    let json = policy.encode().context("encoding the policy")?;
    shared::files::write_replacing(out, &json)
        .with_context(|| format!("writing the policy {}", out.display()))
}

/// `--simulate`: the policy's mean discounted return, which must be at
/// least the lower bound minus 3 standard errors (else exit code 1).
fn check_by_simulation(
    model: &Pomdp,
    solved: &solver::Solved,
    episodes: u64,
    seed: u64,
    shutdown: &ShutdownSignal,
) -> anyhow::Result<ExitCode> {
    let started = Instant::now();
    let mut returns = Vec::new();
    // In chunks, so that Ctrl-C stops it.
    for first in (0..episodes).step_by(1000) {
        if shutdown.requested() {
            return Ok(ExitCode::from(130));
        }
        let chunk = first..(first + 1000).min(episodes);
        returns.extend(simulate::returns(model, &solved.policy, chunk, seed));
    }
    let s = shared::stats::Summary::of(&returns);
    let lower = solved.progress.lower;
    let ok = s.mean >= lower - 3.0 * s.se;
    log::info!(
        "solve: simulated {episodes} episode(s) of {} steps (seed {seed}) in {:.2} s: mean discounted return {:.4} ± {:.4} (SE); lower bound {:.4}: {}",
        simulate::horizon(model),
        started.elapsed().as_secs_f64(),
        s.mean,
        s.se,
        lower,
        if ok {
            "the return is at least the lower bound minus 3 SE"
        } else {
            "FAILED: the return is below the lower bound minus 3 SE"
        }
    );
    Ok(if ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_timeout_is_a_duration_or_bare_seconds() {
        assert_eq!(parse_timeout("60"), Ok(Duration::from_secs(60)));
        assert_eq!(parse_timeout("1.5"), Ok(Duration::from_millis(1500)));
        assert_eq!(parse_timeout("300s"), Ok(Duration::from_secs(300)));
        assert_eq!(parse_timeout("5m"), Ok(Duration::from_secs(300)));
        for bad in ["", "soon", "-1", "1.2.3", "inf", "nan", "60 s"] {
            let e = parse_timeout(bad).unwrap_err();
            assert!(e.contains("number of seconds"), "{bad}: {e}");
        }
    }
}
