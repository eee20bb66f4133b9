//! The trace's line (`--trace FILE`): one JSON object per step, the same
//! schema whether `orchestrator run` (through the processes, with the
//! step's budget ledger) or `orchestrator simulate` (in one process, without
//! it) writes it. Plain data: the writing is the binaries'.

use serde::Serialize;

use crate::episode::StepRecord;

/// One line of a trace: the step `step` of episode `episode` of the run with
/// `seed`, and what only a run through the processes knows.
///
/// The fields are declared in alphabetical order, the order of the keys in
/// the file: written through a `serde_json::Value`, whose maps keep their
/// keys sorted, every nested object's keys (the step's, the ledger's) are
/// sorted too.
#[derive(Clone, Debug, Serialize)]
pub struct TraceLine<'a> {
    /// The episode number.
    pub episode: u64,
    /// What the orchestrator adds (none in `simulate`: the keys are absent).
    #[serde(flatten)]
    pub run: Option<RunFields<'a>>,
    /// The run's seed.
    pub seed: u64,
    /// The step.
    pub step: &'a StepRecord,
}

/// The keys of a run's trace line that an in-process run has not.
#[derive(Clone, Debug, Serialize)]
pub struct RunFields<'a> {
    /// The step's budget ledger.
    pub ledger: TraceLedger<'a>,
    /// The orchestrator's lost wake-ups recovered so far in the run (timing
    /// dependent: two runs of one seed may differ here and nowhere else).
    pub lost_wakeups_recovered: u64,
    /// The optimum's mutual information, if the robot audited it (`null`:
    /// not audited).
    pub optimal_mutual_information: Option<f64>,
}

/// A step's budget ledger in the trace.
#[derive(Clone, Debug, Serialize)]
pub struct TraceLedger<'a> {
    /// The step's budget.
    pub budget: f64,
    /// The UAVs asked whose readings never came.
    pub missing: &'a [u32],
    /// Every perception request of the step, in order.
    pub requests: &'a [LedgerRequest],
}

/// One perception request in the ledger, granted or refused.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LedgerRequest {
    /// What it cost: the UAVs' costs if granted, 0 if refused.
    pub cost: f64,
    /// Whether the orchestrator granted it.
    pub granted: bool,
    /// Why it was refused (the refusal's description; granted: its "none").
    pub refusal: &'static str,
    /// The UAVs asked for, in the robot's order.
    pub uavs: Vec<u32>,
}
