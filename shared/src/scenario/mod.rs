//! The description of a robotic navigation experiment (paper, Section V): the
//! map, rewards, motion and sensor noise, the UAVs and their patrol rings, the
//! per-step budget and the planning settings.
//!
//! A [`Scenario`] is plain data. It comes from [`Scenario::paper`] (the
//! experiment of the paper, exactly) or from a TOML file
//! ([`Scenario::from_toml_str`], [`Scenario::load`]), and goes back to TOML
//! with [`Scenario::to_toml`]. Every way in runs [`Scenario::validate`], whose
//! errors name the offending field and say what is allowed. The schema is
//! documented in `docs/scenario.md`.
//!
//! **Cells** are numbered `cell = width * row + col`, row 0 at the bottom,
//! column 0 on the left; "up" is `+width`, "right" is `+1`.

//!
//! The files: `parse` (TOML in and out, the file's size cap), `validate`
//! (every field against the schema and the caps of [`crate::limits`], the
//! selection cap of a budget), `warnings` (legal but useless settings) and
//! `defaults` (the paper's values: [`Scenario::paper`] and the defaults of
//! omitted keys).

use std::collections::HashMap;

use serde::{Deserialize, Serialize};

use crate::limits::{self, echo, echo_number};
use crate::select::{self, SelectionPolicy};

/// Most belief points that [`PlanningBeliefs::Uniform`] may ask PBVI for.
pub const MAX_PLANNING_BELIEFS: usize = 100_000;

/// How far the parts of a sensor may sum above 1 and still be accepted.
const SUM_TOLERANCE: f64 = 1e-12;

/// Why a scenario could not be loaded or is not valid.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("cannot read scenario file {path}")]
    Io {
        /// The file.
        path: String,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The text is not valid TOML, or does not fit the schema (unknown key,
    /// wrong type, missing key). The message carries toml's line and column.
    #[error("{0}")]
    Parse(String),
    /// The file (or text) is larger than [`limits::MAX_SCENARIO_BYTES`].
    #[error(
        "{what} has {size} bytes, more than the limit of {} bytes (limits::MAX_SCENARIO_BYTES)",
        limits::MAX_SCENARIO_BYTES
    )]
    TooLarge {
        /// What was too large.
        what: String,
        /// Its size in bytes (at least).
        size: u64,
    },
    /// A value is outside what the schema allows.
    #[error("{field}: {message}")]
    Invalid {
        /// The field, as a path into the file, e.g. `uavs[3].cost`.
        field: String,
        /// What is wrong and what is allowed.
        message: String,
    },
    /// The model built from a valid scenario was rejected: a bug, please
    /// report it with the scenario.
    #[error("internal error building the model from a valid scenario (please report): {0}")]
    Model(String),
}

impl ScenarioError {
    pub(crate) fn invalid(field: impl Into<String>, message: impl Into<String>) -> Self {
        ScenarioError::Invalid {
            field: field.into(),
            message: message.into(),
        }
    }
}

/// The whole experiment. See the module docs and `docs/scenario.md`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Per-step budget `c̄_t` for asking UAVs (the sum of the chosen UAVs'
    /// costs may not exceed it); `>= 0`.
    pub budget: f64,
    /// Cost scaling exponent `β` of the generalized greedy (Algorithm 1);
    /// `>= 0`. Default 1.
    #[serde(default = "defaults::default_beta")]
    pub beta: f64,
    /// Episode horizon in steps; `1..=limits::MAX_HORIZON`. Default 40.
    #[serde(default = "defaults::default_horizon")]
    pub horizon: usize,
    /// Discount factor `γ ∈ [0, 1)`. Default 0.95.
    #[serde(default = "defaults::default_gamma")]
    pub gamma: f64,
    /// The robot's initial belief `b_0`. Default uniform.
    #[serde(default)]
    pub initial_belief: InitialBelief,
    /// The grid, its obstacles, goal and start.
    pub map: Map,
    /// State rewards `R(s)`.
    #[serde(default)]
    pub rewards: Rewards,
    /// Motion noise.
    #[serde(default)]
    pub motion: Motion,
    /// The robot's own sensor.
    #[serde(default)]
    pub robot_sensor: RobotSensor,
    /// The sensor of every UAV without its own `sensor`.
    #[serde(default)]
    pub uav_sensor: UavSensor,
    /// PBVI settings.
    #[serde(default)]
    pub planning: Planning,
    /// Named patrol rings. Default none.
    #[serde(default)]
    pub rings: Vec<Ring>,
    /// The UAVs (information sources). Default none.
    #[serde(default)]
    pub uavs: Vec<Uav>,
}

/// The grid world's layout. Cells are `width * row + col`, row 0 at the bottom.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Map {
    /// Number of columns; `1..=limits::MAX_MAP_SIDE`.
    pub width: usize,
    /// Number of rows; `1..=limits::MAX_MAP_SIDE`, and `width * height <=
    /// limits::MAX_CELLS`.
    pub height: usize,
    /// Obstacle cells (reward [`Rewards::obstacle`]; they do not block motion).
    /// Default none; no duplicates.
    #[serde(default)]
    pub obstacles: Vec<usize>,
    /// The goal cell (reward [`Rewards::goal`]); must not be an obstacle.
    pub goal: usize,
    /// The robot's true start cell (may be an obstacle).
    pub start: usize,
}

impl Map {
    /// `width * height`.
    pub fn n_cells(&self) -> usize {
        self.width.saturating_mul(self.height)
    }
}

/// State rewards: `R(s, a) = R(s)` for every action.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rewards {
    /// Reward of the goal cell. Default +10.
    pub goal: f64,
    /// Reward of an obstacle cell. Default -5.
    pub obstacle: f64,
    /// Reward of every other cell. Default -1.
    pub other: f64,
}

/// Motion noise: a move reaches the intended neighbour with probability
/// `success`; the rest is split equally over the other in-grid 4-neighbours.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Motion {
    /// Probability of reaching the intended neighbour; in `[0, 1]`. Default 0.7.
    pub success: f64,
}

/// The robot's own sensor: a reported cell, given the cell `s'` after the move.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSensor {
    /// Probability of reporting `s'` itself. Default 0.5.
    pub hit: f64,
    /// Total probability of reporting one of the 8-neighbours of `s'`
    /// (clipped to the grid), split equally. Default 0.4. The remaining
    /// `1 - hit - neighbourhood` is split equally over all other cells.
    pub neighbourhood: f64,
}

/// A UAV's sensor: a reported cell of the robot.
///
/// With the robot in the UAV's `fov × fov` view: `hit` on the true cell,
/// `in_view_other` split equally over the other in-view cells, and the rest
/// split equally over the out-of-view cells. With the robot out of view: a
/// uniformly random cell.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UavSensor {
    /// Side of the square field of view, in cells; odd, `1..=limits::MAX_FOV`
    /// and at most the map's width and height. Default 3.
    pub fov: usize,
    /// Probability of reporting the true cell when it is in view. Default 0.75.
    pub hit: f64,
    /// Total probability of reporting another in-view cell when the robot is
    /// in view. Default 0.2.
    pub in_view_other: f64,
}

/// The robot's initial belief `b_0`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InitialBelief {
    /// Uniform over all cells (the paper).
    #[default]
    Uniform,
    /// Certain of the true start cell.
    Start,
}

/// Point-based value iteration settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Planning {
    /// The belief points. Default [`PlanningBeliefs::OneHot`].
    #[serde(default)]
    pub beliefs: PlanningBeliefs,
    /// Stop when the L1 change of the belief-point values, relative to their
    /// L1 norm, is below `epsilon`; `>= 0`. Default 1e-3.
    #[serde(default = "defaults::default_epsilon")]
    pub epsilon: f64,
    /// Most backup iterations; `>= 1`. Default 100 (the authors' run).
    #[serde(default = "defaults::default_max_iterations")]
    pub max_iterations: usize,
}

/// Which belief points PBVI backs up.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum PlanningBeliefs {
    /// The one-hot belief of every cell (the authors' code).
    #[default]
    OneHot,
    /// `count` beliefs drawn uniformly from the simplex (the paper's text).
    Uniform {
        /// Number of points; `1..=MAX_PLANNING_BELIEFS`.
        count: usize,
        /// Seed of the [`crate::rng::Stream::BeliefSampling`] stream.
        seed: u64,
    },
}

/// A named closed patrol loop: a UAV on it moves one cell per step, from each
/// cell to the next and from the last back to the first.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Ring {
    /// Unique, non-empty name, used by [`Patrol::Ring`].
    pub name: String,
    /// The cells, in patrol order; `1..=limits::MAX_RING_LEN` of them, each
    /// 4-adjacent to the next and the last to the first (unless there is only
    /// one).
    pub cells: Vec<usize>,
}

/// Where a UAV is at each step.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Patrol {
    /// On ring `ring` at cell `ring[(t + phase) % len]` at step `t`.
    Ring {
        /// The ring's name.
        ring: String,
        /// Offset into the ring at step 0.
        phase: usize,
    },
    /// Hovering over `cell` at every step.
    Fixed {
        /// The cell.
        cell: usize,
    },
}

/// One UAV: an information source the robot can ask, at a cost.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "UavToml", into = "UavToml")]
pub struct Uav {
    /// Unique id.
    pub id: u32,
    /// Cost of asking it for one reading; `> 0`.
    pub cost: f64,
    /// Its trajectory.
    pub patrol: Patrol,
    /// Its own sensor, replacing [`Scenario::uav_sensor`].
    pub sensor: Option<UavSensor>,
}

impl Uav {
    /// The sensor of this UAV in `scenario`: its own, or the shared one.
    pub fn sensor<'a>(&'a self, scenario: &'a Scenario) -> &'a UavSensor {
        self.sensor.as_ref().unwrap_or(&scenario.uav_sensor)
    }
}

/// The TOML form of a [`Uav`]: the patrol is flattened into `ring` + `phase`
/// or `cell`.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct UavToml {
    id: u32,
    cost: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    ring: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    phase: Option<usize>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    cell: Option<usize>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    sensor: Option<UavSensor>,
}

impl TryFrom<UavToml> for Uav {
    type Error = String;

    fn try_from(u: UavToml) -> Result<Uav, String> {
        let patrol = match (u.ring, u.phase, u.cell) {
            (Some(ring), phase, None) => Patrol::Ring {
                ring,
                phase: phase.unwrap_or(0),
            },
            (None, None, Some(cell)) => Patrol::Fixed { cell },
            (None, Some(_), Some(_)) => {
                return Err(format!(
                    "UAV id {}: `phase` needs a `ring`; a UAV with a fixed `cell` has no phase",
                    u.id
                ));
            }
            (Some(_), _, Some(_)) => {
                return Err(format!(
                    "UAV id {}: give either `ring` (with `phase`) or `cell`, not both",
                    u.id
                ));
            }
            (None, _, None) => {
                return Err(format!(
                    "UAV id {}: missing its patrol: give `ring` (with `phase`) or a fixed `cell`",
                    u.id
                ));
            }
        };
        Ok(Uav {
            id: u.id,
            cost: u.cost,
            patrol,
            sensor: u.sensor,
        })
    }
}

impl From<Uav> for UavToml {
    fn from(u: Uav) -> UavToml {
        let (ring, phase, cell) = match u.patrol {
            Patrol::Ring { ring, phase } => (Some(ring), Some(phase), None),
            Patrol::Fixed { cell } => (None, None, Some(cell)),
        };
        UavToml {
            id: u.id,
            cost: u.cost,
            ring,
            phase,
            cell,
            sensor: u.sensor,
        }
    }
}

mod command_line;
mod defaults;
mod parse;
pub(crate) use parse::short_lines;
mod validate;
mod warnings;

pub(crate) use validate::{GridShape, validate_uav_sensor};
pub use validate::{check_budget, check_cost, check_join_on, check_selection_on, class_bound};

#[cfg(test)]
mod tests;
