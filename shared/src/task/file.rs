//! A `.pomdp` model with a sources file as a [`Task`]: the producer of tasks
//! that are not the grid.

use std::path::Path;

use crate::pbvi::Policy;
use crate::pomdp::Pomdp;
use crate::pomdp_file::{self, ModelFile};
use crate::solver::{self, SolverConfig, Stop};
use crate::source::Source;
use crate::sources_file::{self, SourcesFile};
use crate::task::{Task, sample_start};

/// A model file and its sources: episodes of the sources file's horizon,
/// `s_0` drawn from the model's start distribution, `R(s, a)` per step, no
/// terminal state, no final reward.
#[derive(Clone, Debug)]
pub struct FileTask {
    model: ModelFile,
    sources: SourcesFile,
    fingerprint: u64,
}

impl FileTask {
    /// The task of `model` with `sources` (already checked against it).
    pub fn new(model: ModelFile, sources: SourcesFile) -> FileTask {
        let fingerprint = combine(model.pomdp.fingerprint(), sources.fingerprint());
        FileTask {
            model,
            sources,
            fingerprint,
        }
    }

    /// Reads `pomdp` and `sources` (the sources checked against the model).
    pub fn load(pomdp: &Path, sources: &Path) -> anyhow::Result<FileTask> {
        let model = pomdp_file::load(pomdp)?;
        let sources = sources_file::load_named(sources, &model)?;
        Ok(FileTask::new(model, sources))
    }

    /// The model file as read.
    pub fn model(&self) -> &ModelFile {
        &self.model
    }

    /// The sources file as read.
    pub fn sources(&self) -> &SourcesFile {
        &self.sources
    }

    /// Identifies the model and the sources together (what a robot and a
    /// UAV must share with the orchestrator).
    pub fn fingerprint(&self) -> u64 {
        self.fingerprint
    }

    /// The index of the source named `name`, or an error listing them.
    pub fn source_named(&self, name: &str) -> anyhow::Result<usize> {
        self.sources
            .sources
            .iter()
            .position(|s| s.name == name)
            .ok_or_else(|| {
                let names: Vec<&str> = self
                    .sources
                    .sources
                    .iter()
                    .map(|s| s.name.as_str())
                    .collect();
                anyhow::anyhow!(
                    "the sources file has no source named {:?} (it has: {})",
                    crate::limits::echo(name),
                    names.join(", ")
                )
            })
    }

    /// The plan of the sources file's `[planning]`: the anytime solver
    /// ([`crate::solver`]) stopped by its precision or its trial cap, never
    /// by the clock, so every process and machine computes the same policy.
    /// `halt` may end it early (Ctrl-C: `None`).
    pub fn plan(&self, halt: &dyn Fn() -> bool) -> anyhow::Result<Option<(Policy, String)>> {
        let planning = &self.sources.run.planning;
        let config = SolverConfig {
            precision: planning.precision,
            max_depth: planning.max_depth,
            ..SolverConfig::default()
        };
        let trials = std::cell::Cell::new(0usize);
        let max_trials = planning.max_trials;
        let solved = solver::solve(
            &self.model.pomdp,
            &config,
            &mut |p| trials.set(p.trial),
            &|| {
                if halt() {
                    Some(Stop::Interrupted)
                } else if trials.get() >= max_trials {
                    Some(Stop::Trials)
                } else {
                    None
                }
            },
        )?;
        if solved.stop == Stop::Interrupted {
            return Ok(None);
        }
        let p = solved.progress;
        let what = format!(
            "{} trial(s), lower {:.4}, upper {:.4}, gap {:.4}, {} alpha vectors; stopped: {}",
            p.trial,
            p.lower,
            p.upper,
            p.upper - p.lower,
            p.alpha_vectors,
            solved.stop.describe()
        );
        Ok(Some((solved.policy, what)))
    }
}

/// Two fingerprints as one (SplitMix64's finaliser on their mix).
fn combine(a: u64, b: u64) -> u64 {
    let mut z = a ^ b.rotate_left(29) ^ 0x9e37_79b9_7f4a_7c15;
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

impl Task for FileTask {
    fn pomdp(&self) -> &Pomdp {
        &self.model.pomdp
    }

    fn horizon(&self) -> usize {
        self.sources.run.horizon
    }

    fn start_state(&self, seed: u64, episode: u64) -> usize {
        sample_start(&self.model.pomdp, seed, episode)
    }

    fn reward(&self, s: usize, a: usize) -> f64 {
        self.model.pomdp.reward(s, a)
    }

    fn is_terminal(&self, s: usize) -> bool {
        self.model.terminal.get(s).copied().unwrap_or(false)
    }

    fn has_goal(&self) -> bool {
        self.model.terminal.contains(&true)
    }

    fn final_reward(&self, _s: usize) -> f64 {
        0.0
    }

    fn action_name(&self, a: usize) -> String {
        self.model
            .actions
            .get(a)
            .cloned()
            .unwrap_or_else(|| format!("action {a}"))
    }

    fn source_count(&self) -> usize {
        self.sources.sources.len()
    }

    fn source_id(&self, k: usize) -> u32 {
        self.sources.sources[k].id
    }

    fn source_cost(&self, k: usize) -> f64 {
        self.sources.sources[k].cost
    }

    fn source_at(&self, k: usize, t: usize) -> &Source {
        self.sources.sources[k].at(t)
    }
}
