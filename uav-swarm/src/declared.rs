//! A model file's declared source as a UAV (`uav-swarm --pomdp F --sources
//! S --source NAME`): its plan from the sources file (the file's id and
//! cost, the model's and the sources' fingerprint for the orchestrator's
//! check) and its readings, drawn from its table at the step.

use anyhow::Context;
use ipc::{AnnounceReply, ObserveRequest, PatrolWire};
use shared::scenario::UavSensor;
use shared::task::{FileTask, Task};

use crate::cli::UavArgs;
use crate::uav::{Plan, Readings};

/// A model file's declared source's readings: its table at each step
/// ([`shared::sources_file::SourceSpec::at`]), drawn from the run seed's stream
/// for this UAV, episode and step, as any UAV's.
pub struct DeclaredSource {
    task: FileTask,
    k: usize,
    seed: u64,
}

impl Readings for DeclaredSource {
    fn joined(&mut self, _plan: &Plan, reply: &AnnounceReply) -> anyhow::Result<()> {
        self.seed = reply.seed;
        Ok(())
    }

    fn reading(&mut self, request: &ObserveRequest) -> Result<u32, String> {
        let n = self.task.pomdp().n_states();
        let state = request.true_cell as usize;
        if state >= n {
            return Err(format!(
                "true state {state} is not the model's (states 0..{n})"
            ));
        }
        let t = usize::try_from(request.step).map_err(|_| "no step".to_string())?;
        if !(0.0..1.0).contains(&request.draw) {
            return Err(format!("draw {} is not in [0, 1)", request.draw));
        }
        let spec = &self.task.sources().sources[self.k];
        let reading = spec.at(t).reading_for_uniform(state, request.draw);
        u32::try_from(reading).map_err(|_| format!("reading {reading} does not fit the wire"))
    }
}

impl Plan {
    /// The plan of a declared source's command line (`--source NAME` with
    /// `--pomdp` and `--sources`) and its readings.
    pub fn declared(args: &UavArgs) -> anyhow::Result<(Plan, DeclaredSource)> {
        let (Some(name), Some(pomdp), Some(sources)) = (&args.source, &args.pomdp, &args.sources)
        else {
            anyhow::bail!("--source needs --pomdp and --sources");
        };
        let task = FileTask::load(pomdp, sources)?;
        let k = task.source_named(name)?;
        let spec = &task.sources().sources[k];
        if let Some(id) = args.id
            && id != spec.id
        {
            anyhow::bail!(
                "--id {id}: source {name:?} is id {} in {} (leave --id out, or give that one)",
                spec.id,
                sources.display()
            );
        }
        let plan = Plan {
            namespace: args.namespace.clone(),
            id: spec.id,
            cost: spec.cost,
            sensor: UavSensor::default(),
            patrol: PatrolWire::fixed(0).context("a placeholder patrol")?,
            die_on_request: args.die_on_request,
            garbage_on_request: args.garbage_on_request,
            drop_wakeups: args.drop_wakeups,
            standard_inbox: args.standard_inbox,
            source: u32::try_from(k + 1).context("too many sources")?,
            fingerprint: task.fingerprint(),
        };
        Ok((plan, DeclaredSource { task, k, seed: 0 }))
    }
}
