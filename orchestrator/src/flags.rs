//! What several subcommands share on their command lines: the experiment's
//! flags ([`ExperimentArgs`], flattened into `run` and `simulate`) and the
//! value parsers of durations, drain modes, wait modes, policies and
//! budgets. A leaf: it knows no subcommand.

use std::path::PathBuf;
use std::time::Duration;

use clap::Args;
use shared::select::SelectionPolicy;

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

/// Parses `--inbox-drain` / `bench --drain`: once or until-empty.
pub fn parse_drain(s: &str) -> Result<shared::ipc::inbox::DrainMode, String> {
    match s {
        "once" => Ok(shared::ipc::inbox::DrainMode::Once),
        "until-empty" => Ok(shared::ipc::inbox::DrainMode::UntilEmpty),
        _ => Err(format!("unknown drain '{s}': use once or until-empty")),
    }
}

/// Parses `--wait`: blocking, busy-poll, spin-then-block[=DURATION].
pub fn parse_wait(s: &str) -> Result<shared::ipc::wait::WaitMode, String> {
    s.parse()
}

/// Parses `200ms`, `1.5s`, `2m`.
pub fn parse_duration(s: &str) -> Result<Duration, String> {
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
