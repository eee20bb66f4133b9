//! The command line: one subcommand per [`Command`] variant, each with its
//! flags in its own module (`run::RunArgs`, `experiment::Args`, ...); what
//! several share is in [`crate::flags`].

use clap::{Parser, Subcommand};

use crate::cleanup::CleanupArgs;
use crate::model::ModelArgs;
use crate::run::RunArgs;
use crate::scenario::ScenarioArgs;
use crate::simulate::SimulateArgs;
use crate::solve::SolveArgs;
use crate::{bench, experiment, soak};

/// Runs and checks experiments of budget-constrained online active
/// perception.
#[derive(Debug, Parser)]
#[command(name = "orchestrator", version, about)]
pub struct Cli {
    /// What to do (default: `run` one episode of the paper's scenario
    /// through the processes).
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
    Experiment(experiment::Args),
    /// Print a model file in Cassandra's .pomdp format: Tiger, or a
    /// generated RockSample(n, k), Tag or maze.
    Model(ModelArgs),
    /// Solve a .pomdp model with the anytime point-based solver: bounds on
    /// the optimal value, a policy file, and a check by simulation.
    Solve(SolveArgs),
    /// Remove what crashed processes of a run left in shared memory.
    Cleanup(CleanupArgs),
    /// Latency benchmarks, with iceoryx2 and Unix-socket baselines measured
    /// in the same run.
    Bench(bench::BenchArgs),
    /// The other end of a benchmark ping-pong (started by `bench`).
    #[command(hide = true)]
    BenchPeer(bench::PeerArgs),
    /// A chaos soak: an endless run while UAVs are attached, SIGKILLed and
    /// SIGSTOPped at seeded random moments; reports the run's reliability
    /// counters and its resources over time.
    Soak(soak::Args),
}
