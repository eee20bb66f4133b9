//! A run's problem, whichever model produced it: the paper's grid, a
//! scenario file's, or a `.pomdp` model with a sources file. [`ProblemSpec`]
//! says where it comes from, [`Problem`] is what every process loads. The
//! command-line flags that give a spec (`--scenario`, `--pomdp`,
//! `--sources`) are the binaries' (`cmdline::problem`): nothing here names one.

use std::path::PathBuf;

use crate::grid::GridWorld;
use crate::scenario::Scenario;
use crate::source::Source;
use crate::task::{FileTask, Task};

/// Where a run's problem comes from.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub enum ProblemSpec {
    /// The embedded paper's scenario.
    #[default]
    Paper,
    /// A scenario file (TOML).
    Scenario(PathBuf),
    /// A model in Cassandra's `.pomdp` format with its sources file (TOML).
    File {
        /// The model.
        pomdp: PathBuf,
        /// Its information sources.
        sources: PathBuf,
    },
}

impl ProblemSpec {
    /// Whether the problem is a model file's.
    pub fn is_file(&self) -> bool {
        matches!(self, ProblemSpec::File { .. })
    }

    /// Loads the problem: the two files, the scenario, or the paper's. The
    /// errors name the file and what is wrong in it, never a flag (the
    /// binaries' command lines say which flag gave the file).
    pub fn load(&self) -> Result<Problem, ProblemError> {
        let grid = |scenario: &Scenario| GridWorld::new(scenario).map_err(ProblemError::Grid);
        Ok(match self {
            ProblemSpec::Paper => Problem::Grid(Box::new(grid(&Scenario::paper())?)),
            ProblemSpec::Scenario(path) => {
                let scenario = Scenario::load_named(path).map_err(ProblemError::Scenario)?;
                Problem::Grid(Box::new(grid(&scenario)?))
            }
            ProblemSpec::File { pomdp, sources } => Problem::File(Box::new(
                FileTask::load(pomdp, sources).map_err(ProblemError::Model)?,
            )),
        })
    }
}

/// Why a problem could not be loaded (the message is the reader's: the
/// file, the place, what is wrong).
#[derive(Debug, thiserror::Error)]
pub enum ProblemError {
    /// The scenario file cannot be read, or is not a scenario.
    #[error(transparent)]
    Scenario(anyhow::Error),
    /// The scenario's grid cannot be built.
    #[error(transparent)]
    Grid(crate::scenario::ScenarioError),
    /// The model file or its sources file cannot be read, or they do not
    /// agree.
    #[error(transparent)]
    Model(anyhow::Error),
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
            Problem::File(file) => (file.sources().run.budget, file.sources().run.beta),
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
                    .sources()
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
                    .zip(&file.sources().sources)
                    .map(|(k, s)| (s.cost, self.reading_classes(k, 0).unwrap_or(1)))
                    .collect();
                crate::scenario::check_selection_on(
                    &sources,
                    file.model().pomdp.n_states(),
                    policy,
                    budget,
                )
            }
        }
    }
}
