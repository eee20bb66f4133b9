//! A `.pomdp` model with a sources file as a [`Task`]: the producer of tasks
//! that are not the grid, and [`Problem`], the run's problem whichever
//! produced it (what the processes load from their command line).

use std::path::{Path, PathBuf};

use crate::grid::GridWorld;
use crate::pbvi::Policy;
use crate::pomdp::Pomdp;
use crate::pomdp_file::{self, ModelFile};
use crate::scenario::Scenario;
use crate::solver::{self, SolverConfig, Stop};
use crate::source::Source;
use crate::sources::{self, SourcesFile};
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
        let sources = sources::load_named(sources, &model)?;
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

    fn is_terminal(&self, _s: usize) -> bool {
        false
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

/// Where a process's problem comes from: `--scenario FILE` (or the embedded
/// paper's), or `--pomdp FILE --sources FILE`.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct ProblemSpec {
    /// `--scenario`.
    pub scenario: Option<PathBuf>,
    /// `--pomdp`.
    pub pomdp: Option<PathBuf>,
    /// `--sources`.
    pub sources: Option<PathBuf>,
}

impl ProblemSpec {
    /// Whether the problem is a model file's.
    pub fn is_file(&self) -> bool {
        self.pomdp.is_some()
    }

    /// The command-line flags that give this problem to another process.
    pub fn flags(&self) -> Vec<std::ffi::OsString> {
        let mut out = Vec::new();
        for (flag, path) in [
            ("--scenario", &self.scenario),
            ("--pomdp", &self.pomdp),
            ("--sources", &self.sources),
        ] {
            if let Some(path) = path {
                out.push(flag.into());
                out.push(path.clone().into_os_string());
            }
        }
        out
    }

    /// Loads the problem: the two files, the scenario, or the paper's.
    pub fn load(&self) -> anyhow::Result<Problem> {
        match (&self.scenario, &self.pomdp, &self.sources) {
            (Some(_), Some(_), _) | (Some(_), _, Some(_)) => anyhow::bail!(
                "--scenario (a grid) and --pomdp/--sources (a model file) cannot be used together: give one or the other"
            ),
            (None, Some(pomdp), Some(sources)) => {
                Ok(Problem::File(Box::new(FileTask::load(pomdp, sources)?)))
            }
            (None, Some(_), None) => anyhow::bail!(
                "--pomdp needs --sources: the information sources of the model (docs/sources.md; e.g. models/tiger-posts.toml for models/tiger.pomdp)"
            ),
            (None, None, Some(_)) => {
                anyhow::bail!("--sources needs --pomdp: the model the sources observe")
            }
            (scenario, None, None) => {
                let scenario = match scenario {
                    Some(path) => Scenario::load_named(path)?,
                    None => Scenario::paper(),
                };
                Ok(Problem::Grid(Box::new(GridWorld::new(&scenario)?)))
            }
        }
    }
}

/// A run's problem: the grid of a scenario, or a model file's task.
#[derive(Clone, Debug)]
pub enum Problem {
    /// A scenario's grid (the embedded default: the paper's).
    Grid(Box<GridWorld>),
    /// A `.pomdp` model with a sources file.
    File(Box<FileTask>),
}

impl Problem {
    /// The problem as a task.
    pub fn task(&self) -> &dyn Task {
        match self {
            Problem::Grid(grid) => grid.as_ref(),
            Problem::File(file) => file.as_ref(),
        }
    }

    /// The grid, if the problem is one.
    pub fn grid(&self) -> Option<&GridWorld> {
        match self {
            Problem::Grid(grid) => Some(grid),
            Problem::File(_) => None,
        }
    }

    /// The model file's task, if the problem is one.
    pub fn file(&self) -> Option<&FileTask> {
        match self {
            Problem::Grid(_) => None,
            Problem::File(file) => Some(file),
        }
    }

    /// What a robot's `Hello` must match: the grid's POMDP, or the model
    /// and its sources together.
    pub fn fingerprint(&self) -> u64 {
        match self {
            Problem::Grid(grid) => grid.pomdp().fingerprint(),
            Problem::File(file) => file.fingerprint(),
        }
    }

    /// The scenario's warnings (a model file has none: its readers refuse
    /// rather than warn).
    pub fn warnings(&self) -> Vec<String> {
        self.grid()
            .map_or_else(Vec::new, |grid| grid.scenario().warnings())
    }

    /// The run's default budget and `β` (the scenario's or the sources
    /// file's).
    pub fn budget_and_beta(&self) -> (f64, f64) {
        match self {
            Problem::Grid(grid) => (grid.scenario().budget, grid.scenario().beta),
            Problem::File(file) => (file.sources.run.budget, file.sources.run.beta),
        }
    }
}

impl Problem {
    /// The most reading classes of one UAV's readings, as the selection
    /// caps count them: a grid UAV's with a view of side `fov`
    /// ([`crate::scenario::class_bound`]), or `source`'s, a declared
    /// source's index + 1 on a model file (its largest table of the cycle).
    /// `None`: the problem has no such source.
    pub fn reading_classes(&self, source: u32, fov: usize) -> Option<usize> {
        match self {
            Problem::Grid(grid) => Some(crate::scenario::class_bound(fov, grid.n_cells())),
            Problem::File(file) => {
                let spec = file
                    .sources
                    .sources
                    .get((source as usize).checked_sub(1)?)?;
                Some(spec.cycle.iter().map(Source::n_classes).max().unwrap_or(1))
            }
        }
    }

    /// Checks that `policy` with `budget` stays within the selection cap on
    /// the problem's declared sources (see
    /// [`Scenario::check_selection`]).
    pub fn check_selection(
        &self,
        policy: &crate::select::SelectionPolicy,
        budget: f64,
    ) -> Result<(), String> {
        match self {
            Problem::Grid(grid) => grid.scenario().check_selection(policy, budget),
            Problem::File(file) => {
                let sources: Vec<(f64, usize)> = (1..)
                    .zip(&file.sources.sources)
                    .map(|(k, s)| (s.cost, self.reading_classes(k, 0).unwrap_or(1)))
                    .collect();
                crate::scenario::check_selection_on(
                    &sources,
                    file.model.pomdp.n_states(),
                    policy,
                    budget,
                )
            }
        }
    }
}
