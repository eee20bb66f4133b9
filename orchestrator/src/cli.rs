//! The command line: one subcommand per [`Command`] variant.

use std::path::PathBuf;
use std::time::Duration;

use clap::{Args, Parser, Subcommand};
use shared::select::SelectionPolicy;

/// Runs and checks experiments of budget-constrained online active
/// perception.
#[derive(Debug, Parser)]
#[command(name = "orchestrator", version, about)]
pub struct Cli {
    /// What to do (default: `simulate` one episode of the paper's scenario).
    #[command(subcommand)]
    pub command: Option<Command>,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Print the default scenario, or check a scenario file.
    Scenario(ScenarioArgs),
    /// Run episodes in this one process (the reference the multi-process run
    /// reproduces) and print a summary.
    Simulate(SimulateArgs),
    /// Run episodes through the real processes: this orchestrator, a robot
    /// process and one process per UAV, over iceoryx2 shared memory.
    Run(RunArgs),
    /// Reproduce the paper's Monte Carlo study (Fig. 2, Fig. 3) through the
    /// real processes: a table, CSV/JSON files and figures.
    Experiment(crate::experiment::Args),
    /// Remove what crashed processes of a run left in shared memory.
    Cleanup(CleanupArgs),
    /// Latency benchmarks, with iceoryx2 and Unix-socket baselines measured
    /// in the same run.
    Bench(crate::bench::BenchArgs),
    /// The other end of a benchmark ping-pong (started by `bench`).
    #[command(hide = true)]
    BenchPeer(crate::bench::PeerArgs),
    /// A chaos soak: an endless run while UAVs are attached, SIGKILLed and
    /// SIGSTOPped at seeded random moments; reports the run's reliability
    /// counters and its resources over time.
    Soak(crate::soak::Args),
}

/// What `run` and `simulate` share: the experiment and its output.
#[derive(Clone, Debug, Args)]
pub struct ExperimentArgs {
    /// Scenario file (TOML); default: the paper's experiment.
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<PathBuf>,
    /// The robot's perception policy: none, random-K, greedy, greedy-beta=B,
    /// lazy, lazy-beta=B, optimal.
    #[arg(long, default_value = "greedy", value_parser = parse_policy)]
    pub policy: SelectionPolicy,
    /// Per-step budget; default: the scenario's.
    #[arg(long, value_parser = parse_budget, allow_negative_numbers = true)]
    pub budget: Option<f64>,
    /// Run seed: the same seed gives the same trace, in one process or many.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Write every step (true cell, action, readings, reward, belief entropy;
    /// for `run` also the budget ledger) to FILE as JSON lines.
    #[arg(long, value_name = "FILE")]
    pub trace: Option<PathBuf>,
}

impl Default for ExperimentArgs {
    fn default() -> Self {
        ExperimentArgs {
            scenario: None,
            policy: SelectionPolicy::Greedy { beta: 1.0 },
            budget: None,
            seed: 1,
            trace: None,
        }
    }
}

/// `orchestrator run`.
#[derive(Clone, Debug, Args)]
pub struct RunArgs {
    /// The run's name (its iceoryx2 namespace); other processes join with
    /// the same `--namespace`.
    #[arg(long, default_value = shared::ipc::DEFAULT_NAMESPACE)]
    pub namespace: String,
    /// The experiment.
    #[command(flatten)]
    pub experiment: ExperimentArgs,
    /// Number of episodes; 0 runs until Ctrl-C.
    #[arg(long, default_value_t = 1)]
    pub episodes: u64,
    /// Wait this long between steps (e.g. 200ms, 1s), so that a person can
    /// watch and attach UAVs.
    #[arg(long, value_parser = parse_duration)]
    pub step_interval: Option<Duration>,
    /// Draw the live view after every step: the grid, the robot's true cell,
    /// its belief, the UAVs, the ones asked and the budget spent. Paces the
    /// run at 500ms per step unless `--step-interval` says otherwise.
    #[arg(long)]
    pub watch: bool,
    /// Largest swarm the run accepts (scenario UAVs plus attached ones).
    #[arg(long, default_value_t = 256)]
    pub max_uavs: usize,
    /// Perception requests the robot may send per step (the ones past it are
    /// refused); at least 1.
    #[arg(long, default_value_t = 2, value_parser = parse_max_requests)]
    pub max_requests_per_step: u32,
    /// How long a UAV may take to answer before its reading counts as
    /// missing (bounds a hung UAV; a dead one is noticed at once).
    #[arg(long, default_value = "10s", value_parser = parse_deadline)]
    pub uav_deadline: Duration,
    /// The robot's policy file (loaded if present, else computed and saved).
    #[arg(long, value_name = "FILE")]
    pub policy_file: Option<PathBuf>,
    /// Do not start the robot: wait for one started by hand (`robot
    /// --namespace ...`).
    #[arg(long)]
    pub no_robot: bool,
    /// Do not start the scenario's UAVs: wait until they have joined (e.g.
    /// from `uav-swarm launch --namespace ...`).
    #[arg(long)]
    pub no_uavs: bool,
    /// How every process of the run waits for its messages: blocking (a
    /// WaitSet), busy-poll (check in a loop; block after 1 s without data)
    /// or spin-then-block[=DURATION] (check for DURATION, default 100us, then
    /// block).
    #[arg(long, default_value = "blocking", value_parser = parse_wait)]
    pub wait: shared::ipc::wait::WaitMode,
    /// Have the robot write every step's phase durations to FILE at the end
    /// (for `orchestrator bench`).
    #[arg(long, value_name = "FILE", hide = true)]
    pub robot_phase_times: Option<PathBuf>,
    /// Write the run's reliability counters (steps, joins, deaths,
    /// suspensions, lost wake-ups recovered, stalls, refusals by reason,
    /// steps over budget, missing readings) to FILE as JSON, about once a
    /// second and at the end (replaced whole each time).
    #[arg(long, value_name = "FILE")]
    pub stats: Option<PathBuf>,
    /// How the orchestrator drains its inbox after a wake-up: until-empty
    /// (the default) or once (iceoryx2's examples; loses wake-ups, which the
    /// bounded waits then recover and count: for measuring).
    #[arg(long, hide = true, default_value = "until-empty", value_parser = parse_drain)]
    pub inbox_drain: shared::ipc::inbox::DrainMode,
}

/// Parses `--inbox-drain` / `bench --drain`: once or until-empty.
pub(crate) fn parse_drain(s: &str) -> Result<shared::ipc::inbox::DrainMode, String> {
    match s {
        "once" => Ok(shared::ipc::inbox::DrainMode::Once),
        "until-empty" => Ok(shared::ipc::inbox::DrainMode::UntilEmpty),
        _ => Err(format!("unknown drain '{s}': use once or until-empty")),
    }
}

fn parse_wait(s: &str) -> Result<shared::ipc::wait::WaitMode, String> {
    s.parse()
}

impl RunArgs {
    /// The wait between steps: `--step-interval`, or 500ms when watching.
    pub fn pacing(&self) -> Option<Duration> {
        self.step_interval
            .or(self.watch.then(|| Duration::from_millis(500)))
    }
}

impl Default for RunArgs {
    fn default() -> Self {
        RunArgs {
            namespace: shared::ipc::DEFAULT_NAMESPACE.to_string(),
            experiment: ExperimentArgs::default(),
            episodes: 1,
            step_interval: None,
            watch: false,
            max_uavs: 256,
            max_requests_per_step: 2,
            uav_deadline: Duration::from_secs(10),
            policy_file: None,
            no_robot: false,
            no_uavs: false,
            wait: shared::ipc::wait::WaitMode::Blocking,
            robot_phase_times: None,
            stats: None,
            inbox_drain: shared::ipc::inbox::DrainMode::UntilEmpty,
        }
    }
}

/// `orchestrator cleanup`.
#[derive(Clone, Debug, Args)]
pub struct CleanupArgs {
    /// The run whose leftovers to remove.
    #[arg(long, default_value = shared::ipc::DEFAULT_NAMESPACE)]
    pub namespace: String,
}

/// Parses `200ms`, `1.5s`, `2m`.
pub(crate) fn parse_duration(s: &str) -> Result<Duration, String> {
    let (number, scale) = if let Some(n) = s.strip_suffix("ms") {
        (n, 1e-3)
    } else if let Some(n) = s.strip_suffix('s') {
        (n, 1.0)
    } else if let Some(n) = s.strip_suffix('m') {
        (n, 60.0)
    } else {
        return Err(format!(
            "'{}' is not a duration: write e.g. 200ms, 1.5s or 2m",
            shared::limits::echo(s)
        ));
    };
    match number.parse::<f64>() {
        Ok(x) if x.is_finite() && x >= 0.0 && x * scale < 1e9 => {
            Ok(Duration::from_secs_f64(x * scale))
        }
        _ => Err(format!(
            "'{}' is not a duration: write e.g. 200ms, 1.5s or 2m",
            shared::limits::echo(s)
        )),
    }
}

/// `orchestrator simulate`.
#[derive(Debug, Args)]
pub struct SimulateArgs {
    /// The experiment.
    #[command(flatten)]
    pub experiment: ExperimentArgs,
    /// Number of episodes.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..))]
    pub episodes: u64,
}

impl Default for SimulateArgs {
    fn default() -> Self {
        SimulateArgs {
            experiment: ExperimentArgs::default(),
            episodes: 1,
        }
    }
}

fn parse_policy(s: &str) -> Result<SelectionPolicy, String> {
    s.parse()
        .map_err(|e: shared::select::ParsePolicyError| e.to_string())
}

fn parse_budget(s: &str) -> Result<f64, String> {
    use shared::limits::{MAX_BUDGET, echo, echo_number};
    match s.parse::<f64>() {
        Ok(b) if (0.0..=MAX_BUDGET).contains(&b) => Ok(b),
        Ok(b) => Err(format!(
            "{} is not a budget: it must be in [0, {MAX_BUDGET}] (limits::MAX_BUDGET)",
            echo_number(b)
        )),
        Err(_) => Err(format!("'{}' is not a number", echo(s))),
    }
}

/// `--uav-deadline`: a duration above zero (a zero deadline would count
/// every reading missing).
fn parse_deadline(s: &str) -> Result<Duration, String> {
    match parse_duration(s)? {
        d if d.is_zero() => Err(
            "a UAV deadline of 0 would count every reading missing: give a positive duration, e.g. 10s"
                .to_owned(),
        ),
        d => Ok(d),
    }
}

/// `--max-requests-per-step`: at least 1 (with 0 every request is refused).
fn parse_max_requests(s: &str) -> Result<u32, String> {
    match s.parse::<u32>() {
        Ok(0) => Err(
            "0 would refuse every perception request: give at least 1 (the default is 2)"
                .to_owned(),
        ),
        Ok(n) => Ok(n),
        Err(_) => Err(format!(
            "'{}' is not a whole number in 1..={}",
            shared::limits::echo(s),
            u32::MAX
        )),
    }
}

impl ExperimentArgs {
    /// The scenario (`--scenario` or the paper's), checked with the policy
    /// and the budget (`--budget` or the scenario's) against the selection
    /// cap, before any process starts.
    pub fn checked_scenario(&self) -> anyhow::Result<shared::scenario::Scenario> {
        use shared::scenario::Scenario;
        let scenario = match &self.scenario {
            Some(path) => Scenario::load(path)?,
            None => Scenario::paper(),
        };
        let budget = self.budget.unwrap_or(scenario.budget);
        scenario
            .check_selection(&self.policy, budget)
            .map_err(|e| match self.budget {
                Some(_) => anyhow::anyhow!("--budget {e}"),
                None => anyhow::anyhow!("--policy {}: {e}", self.policy),
            })?;
        Ok(scenario)
    }
}

/// `orchestrator scenario`: exactly one of `--print-default` or `--check`.
#[derive(Debug, Args)]
#[group(required = true, multiple = false)]
pub struct ScenarioArgs {
    /// Print the paper's scenario as TOML (a starting point for your own).
    #[arg(long)]
    pub print_default: bool,
    /// Load and validate a scenario file; print a summary and any warnings.
    #[arg(long, value_name = "FILE")]
    pub check: Option<PathBuf>,
}
