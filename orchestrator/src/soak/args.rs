//! `orchestrator soak`'s flags ([`Args`]) and their checked form
//! ([`Config`]): bad input named before anything starts.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, bail};
use clap::Args as ClapArgs;
use ipc::Namespace;
use shared::scenario::Scenario;
use shared::select::SelectionPolicy;

use super::{DEFAULT_STEPS, procs};

/// `orchestrator soak`.
#[derive(Clone, Debug, ClapArgs)]
pub struct Args {
    /// The run's namespace (it must be unused); default: soak<process id>.
    #[arg(long)]
    pub namespace: Option<String>,
    /// Seed of the chaos schedule (and of the run).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Stop once the run has taken this many steps (with `--duration`:
    /// whichever comes first); default 1000000 without `--duration`.
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    pub steps: Option<u64>,
    /// Stop once the run has stepped this long (e.g. 90s, 10m), start-up
    /// not counted.
    #[arg(long, value_parser = crate::flags::parse_duration)]
    pub duration: Option<Duration>,
    /// The run's `--uav-deadline`: how long a UAV may take to answer.
    #[arg(long, default_value = "300ms", value_parser = crate::flags::parse_duration)]
    pub uav_deadline: Duration,
    /// Mean time between two chaos events (attach, kill, re-attach, stop);
    /// events come 0.5 to 1.5 times this apart.
    #[arg(long, default_value = "500ms", value_parser = crate::flags::parse_duration)]
    pub interval: Duration,
    /// Most extra UAVs (ids from 100 up) alive at once.
    #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u32).range(0..=64))]
    pub max_extra: u32,
    /// Cost of a reading of each extra UAV. A tiny one (down to 1e-6) lets
    /// the budget afford every extra UAV at once: the joins the selection
    /// caps refuse under `optimal` and `random-K`.
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub extra_cost: f64,
    /// The run's `--batch`: episodes in flight (1 to 256), so that the
    /// chaos meets batched exchanges.
    #[arg(long, default_value_t = 1, value_parser = crate::run::parse_batch)]
    pub batch: usize,
    /// Busy-loop threads beside the run (CPU load), until the soak ends.
    #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(u32).range(0..=64))]
    pub hogs: u32,
    /// Scenario file (TOML); default: the paper's experiment.
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<PathBuf>,
    /// The robot's perception policy (the run's `--policy`).
    #[arg(long, default_value = "greedy")]
    pub policy: SelectionPolicy,
    /// The robot's policy file (loaded if present, else computed and saved).
    #[arg(long, value_name = "FILE")]
    pub policy_file: Option<PathBuf>,
    /// Output folder for soak.json, samples.csv, the run's stats.json and
    /// run.log (created if missing).
    #[arg(long, default_value = "soak", value_name = "DIR")]
    pub out: PathBuf,
    /// A gap this long in the run's progress counts as a stall the soak saw
    /// (the run's stats file is written about once a second).
    #[arg(long, default_value = "3s", value_parser = crate::flags::parse_duration)]
    pub stall_limit: Duration,
    /// Descriptors the orchestrator's and the robot's fd counts may grow by
    /// between the baseline and the end.
    #[arg(long, default_value_t = 0)]
    pub fd_slack: u64,
}

/// The checked arguments.
pub(super) struct Config {
    pub(super) namespace: Namespace,
    pub(super) seed: u64,
    pub(super) steps: Option<u64>,
    pub(super) duration: Option<Duration>,
    pub(super) uav_deadline: Duration,
    pub(super) interval: Duration,
    pub(super) max_extra: u32,
    pub(super) extra_cost: f64,
    pub(super) batch: usize,
    pub(super) hogs: u32,
    pub(super) scenario: Scenario,
    pub(super) scenario_path: Option<PathBuf>,
    pub(super) policy: SelectionPolicy,
    pub(super) policy_file: Option<PathBuf>,
    pub(super) out: PathBuf,
    pub(super) stall_limit: Duration,
    pub(super) fd_slack: u64,
}

impl Config {
    pub(super) fn check(args: &Args) -> anyhow::Result<Config> {
        let namespace = match &args.namespace {
            Some(ns) => Namespace::new(ns).context("--namespace")?,
            None => Namespace::new(&format!("soak{}", std::process::id()))?,
        };
        let (shm, iox) = procs::run_files(&namespace.prefix());
        if !shm.is_empty() || !iox.is_empty() {
            bail!(
                "--namespace {namespace} is in use ({} file(s) in /dev/shm and /dev/shm/ap-iceoryx2): give an unused one, or remove a dead run's files with `orchestrator cleanup --namespace {namespace}`",
                shm.len() + iox.len()
            );
        }
        if args.duration.is_some_and(|d| d.is_zero()) {
            bail!("--duration must be more than 0 (e.g. 90s)");
        }
        if args.uav_deadline.is_zero() {
            bail!("--uav-deadline must be more than 0 (e.g. 300ms)");
        }
        if args.interval < Duration::from_millis(10) {
            bail!("--interval must be at least 10ms (e.g. 500ms)");
        }
        if args.stall_limit < Duration::from_secs(1) {
            bail!(
                "--stall-limit must be at least 1s (the run's stats file is written about once a second)"
            );
        }
        shared::scenario::check_cost("--extra-cost", args.extra_cost)?;
        let scenario = match &args.scenario {
            Some(path) => Scenario::load_named(path)?,
            None => Scenario::paper(),
        };
        let steps = match (args.steps, args.duration) {
            (None, None) => Some(DEFAULT_STEPS),
            (steps, _) => steps,
        };
        Ok(Config {
            namespace,
            seed: args.seed,
            steps,
            duration: args.duration,
            uav_deadline: args.uav_deadline,
            interval: args.interval,
            max_extra: args.max_extra,
            extra_cost: args.extra_cost,
            batch: args.batch,
            hogs: args.hogs,
            scenario,
            scenario_path: args.scenario.clone(),
            policy: args.policy,
            policy_file: args.policy_file.clone(),
            out: args.out.clone(),
            stall_limit: args.stall_limit,
            fd_slack: args.fd_slack,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_arguments_are_named() {
        use clap::Parser;
        #[derive(Parser)]
        struct Cli {
            #[command(flatten)]
            args: Args,
        }
        let parse = |extra: &[&str]| {
            let mut argv = vec!["soak", "--namespace", "soak-unit-test"];
            argv.extend_from_slice(extra);
            Cli::try_parse_from(argv).map(|c| Config::check(&c.args).map(|_| ()))
        };
        assert!(parse(&[]).unwrap().is_ok());
        assert!(parse(&["--steps", "0"]).is_err());
        assert!(parse(&["--extra-cost", "0.000001"]).unwrap().is_ok());
        for cost in ["0", "-1", "1e7", "NaN"] {
            let err = parse(&["--extra-cost", cost]).unwrap().unwrap_err();
            assert!(err.to_string().contains("--extra-cost"), "{err}");
        }
        assert!(parse(&["--duration", "10"]).is_err());
        assert!(parse(&["--hogs", "65"]).is_err());
        assert!(parse(&["--policy", "bogus"]).is_err());
        for (flag, value, needle) in [
            ("--duration", "0s", "--duration"),
            ("--uav-deadline", "0ms", "--uav-deadline"),
            ("--interval", "1ms", "--interval"),
            ("--stall-limit", "500ms", "--stall-limit"),
        ] {
            let err = parse(&[flag, value]).unwrap().unwrap_err().to_string();
            assert!(err.contains(needle), "{err}");
        }
        let err = Cli::try_parse_from(["soak", "--namespace", "no/slash"])
            .map(|c| Config::check(&c.args).map(|_| ()))
            .unwrap()
            .unwrap_err();
        assert!(format!("{err:#}").contains("namespace"), "{err:#}");
    }
}
