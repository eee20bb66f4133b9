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

use std::collections::HashMap;
use std::fmt;
use std::path::Path;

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
    #[serde(default = "default_beta")]
    pub beta: f64,
    /// Episode horizon in steps; `1..=limits::MAX_HORIZON`. Default 40.
    #[serde(default = "default_horizon")]
    pub horizon: usize,
    /// Discount factor `γ ∈ [0, 1)`. Default 0.95.
    #[serde(default = "default_gamma")]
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

fn default_beta() -> f64 {
    1.0
}

fn default_horizon() -> usize {
    40
}

fn default_gamma() -> f64 {
    0.95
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

impl Default for Rewards {
    fn default() -> Self {
        Rewards {
            goal: 10.0,
            obstacle: -5.0,
            other: -1.0,
        }
    }
}

/// Motion noise: a move reaches the intended neighbour with probability
/// `success`; the rest is split equally over the other in-grid 4-neighbours.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Motion {
    /// Probability of reaching the intended neighbour; in `[0, 1]`. Default 0.7.
    pub success: f64,
}

impl Default for Motion {
    fn default() -> Self {
        Motion { success: 0.7 }
    }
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

impl Default for RobotSensor {
    fn default() -> Self {
        RobotSensor {
            hit: 0.5,
            neighbourhood: 0.4,
        }
    }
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

impl Default for UavSensor {
    fn default() -> Self {
        UavSensor {
            fov: 3,
            hit: 0.75,
            in_view_other: 0.2,
        }
    }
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
    #[serde(default = "default_epsilon")]
    pub epsilon: f64,
    /// Most backup iterations; `>= 1`. Default 100 (the authors' run).
    #[serde(default = "default_max_iterations")]
    pub max_iterations: usize,
}

fn default_epsilon() -> f64 {
    1e-3
}

fn default_max_iterations() -> usize {
    100
}

impl Default for Planning {
    fn default() -> Self {
        Planning {
            beliefs: PlanningBeliefs::default(),
            epsilon: default_epsilon(),
            max_iterations: default_max_iterations(),
        }
    }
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

impl Scenario {
    /// The paper's experiment, exactly as `scenario.md` describes it: the
    /// 8 × 8 map, 12 UAVs with unit costs on 3 rings, budget 2, `β = 1`.
    pub fn paper() -> Scenario {
        let ring = |name: &str, cells: &[usize]| Ring {
            name: name.to_owned(),
            cells: cells.to_vec(),
        };
        let rings = vec![
            ring(
                "outer",
                &[
                    0, 1, 2, 3, 4, 5, 6, 7, 15, 23, 31, 39, 47, 55, 63, 62, 61, 60, 59, 58, 57, 56,
                    48, 40, 32, 24, 16, 8,
                ],
            ),
            ring(
                "middle",
                &[
                    9, 10, 11, 12, 13, 14, 22, 30, 38, 46, 54, 53, 52, 51, 50, 49, 41, 33, 25, 17,
                ],
            ),
            ring("inner", &[18, 19, 20, 21, 29, 37, 45, 44, 43, 42, 34, 26]),
        ];
        let placement: [(&str, [usize; 4]); 3] = [
            ("outer", [0, 7, 14, 21]),
            ("middle", [0, 5, 10, 15]),
            ("inner", [0, 3, 6, 9]),
        ];
        let uavs = placement
            .iter()
            .flat_map(|&(ring, phases)| phases.map(|phase| (ring, phase)))
            .zip(0u32..)
            .map(|((ring, phase), id)| Uav {
                id,
                cost: 1.0,
                patrol: Patrol::Ring {
                    ring: ring.to_owned(),
                    phase,
                },
                sensor: None,
            })
            .collect();
        Scenario {
            budget: 2.0,
            beta: 1.0,
            horizon: 40,
            gamma: 0.95,
            initial_belief: InitialBelief::Uniform,
            map: Map {
                width: 8,
                height: 8,
                obstacles: vec![4, 10, 14, 21, 25, 35, 39, 52, 57, 62],
                goal: 63,
                start: 0,
            },
            rewards: Rewards::default(),
            motion: Motion::default(),
            robot_sensor: RobotSensor::default(),
            uav_sensor: UavSensor::default(),
            planning: Planning::default(),
            rings,
            uavs,
        }
    }

    /// Parses and validates a scenario from TOML text of at most
    /// [`limits::MAX_SCENARIO_BYTES`].
    pub fn from_toml_str(text: &str) -> Result<Scenario, ScenarioError> {
        if text.len() as u64 > limits::MAX_SCENARIO_BYTES {
            return Err(ScenarioError::TooLarge {
                what: "the scenario text".to_owned(),
                size: text.len() as u64,
            });
        }
        let scenario: Scenario =
            toml::from_str(text).map_err(|e| ScenarioError::Parse(short_lines(&e.to_string())))?;
        scenario.validate()?;
        Ok(scenario)
    }

    /// Reads, parses and validates a scenario file of at most
    /// [`limits::MAX_SCENARIO_BYTES`] (checked before it is read in full).
    pub fn load(path: impl AsRef<Path>) -> Result<Scenario, ScenarioError> {
        use std::io::Read;
        let path = path.as_ref();
        let io = |source| ScenarioError::Io {
            path: path.display().to_string(),
            source,
        };
        let file = std::fs::File::open(path).map_err(io)?;
        let too_large = |size| ScenarioError::TooLarge {
            what: format!("scenario file {}", path.display()),
            size,
        };
        if let Ok(meta) = file.metadata()
            && meta.len() > limits::MAX_SCENARIO_BYTES
        {
            return Err(too_large(meta.len()));
        }
        // Also bounded for files whose size the metadata does not tell
        // (pipes, /proc).
        let mut bytes = Vec::new();
        file.take(limits::MAX_SCENARIO_BYTES + 1)
            .read_to_end(&mut bytes)
            .map_err(io)?;
        if bytes.len() as u64 > limits::MAX_SCENARIO_BYTES {
            return Err(too_large(bytes.len() as u64));
        }
        let text = String::from_utf8(bytes).map_err(|e| {
            io(std::io::Error::new(
                std::io::ErrorKind::InvalidData,
                e.utf8_error(),
            ))
        })?;
        Scenario::from_toml_str(&text)
    }

    /// The scenario as TOML text; [`Scenario::from_toml_str`] reads it back
    /// to an equal scenario.
    pub fn to_toml(&self) -> String {
        // Every field is a number, string, bool, table or array of them, so
        // serialization cannot fail; fall back to an explanatory comment all
        // the same rather than panic.
        toml::to_string(self).unwrap_or_else(|e| format!("# cannot serialize the scenario: {e}\n"))
    }

    /// A one-line summary, e.g. `8 x 8 map, 10 obstacles, 12 UAVs on 3 rings,
    /// budget 2, horizon 40`.
    pub fn summary(&self) -> String {
        format!(
            "{} x {} map, {} obstacles, {} UAVs on {} rings, budget {}, horizon {}",
            self.map.width,
            self.map.height,
            self.map.obstacles.len(),
            self.uavs.len(),
            self.rings.len(),
            self.budget,
            self.horizon
        )
    }

    /// Checks every value against the schema. The error names the first bad
    /// field (as a path into the file) and says what is allowed.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        check_budget("budget", self.budget)?;
        check_range("beta", self.beta, 0.0, limits::MAX_BETA)?;
        if self.horizon == 0 || self.horizon > limits::MAX_HORIZON {
            return Err(ScenarioError::invalid(
                "horizon",
                format!(
                    "{} must be in 1..={} steps",
                    self.horizon,
                    limits::MAX_HORIZON
                ),
            ));
        }
        if !(0.0..1.0).contains(&self.gamma) {
            return Err(ScenarioError::invalid(
                "gamma",
                format!("{} must be in [0, 1)", self.gamma),
            ));
        }
        let grid = self.validate_map()?;
        for (field, value) in [
            ("rewards.goal", self.rewards.goal),
            ("rewards.obstacle", self.rewards.obstacle),
            ("rewards.other", self.rewards.other),
        ] {
            if !value.is_finite() {
                return Err(ScenarioError::invalid(
                    field,
                    format!("{value} must be a finite number"),
                ));
            }
        }
        check_probability("motion.success", self.motion.success)?;
        check_probability("robot_sensor.hit", self.robot_sensor.hit)?;
        check_probability(
            "robot_sensor.neighbourhood",
            self.robot_sensor.neighbourhood,
        )?;
        check_parts(
            "robot_sensor",
            "hit + neighbourhood",
            self.robot_sensor.hit + self.robot_sensor.neighbourhood,
        )?;
        validate_uav_sensor("uav_sensor", &self.uav_sensor, &grid)?;
        self.validate_planning()?;
        self.validate_rings(&grid)?;
        self.validate_uavs(&grid)?;
        // The worst case of every policy that grows its set with the budget.
        self.check_selection(&SelectionPolicy::Greedy { beta: self.beta }, self.budget)
            .map_err(|message| ScenarioError::invalid("budget", message))
    }

    /// Checks that `policy` with `budget` (the scenario's, or one given on a
    /// command line) stays within the selection cap
    /// [`limits::MAX_JOINT_ENTRIES`] on this scenario's UAVs: the largest set
    /// the budget affords (the cheapest UAVs first; at most `k` for
    /// random-k, none for `none`), with the UAVs of the most reading classes
    /// (at most `fov² + 1`), must need a joint table of at most the cap.
    /// `optimal` also needs at most
    /// [`crate::select::MAX_OPTIMAL_CANDIDATES`] UAVs. The error says why,
    /// with the budget, the cap and the largest budget that fits; `budget`
    /// itself must be in `0..=limits::MAX_BUDGET`.
    pub fn check_selection(&self, policy: &SelectionPolicy, budget: f64) -> Result<(), String> {
        check_budget("budget", budget).map_err(|e| match e {
            ScenarioError::Invalid { message, .. } => message,
            other => other.to_string(),
        })?;
        if matches!(policy, SelectionPolicy::Optimal)
            && self.uavs.len() > select::MAX_OPTIMAL_CANDIDATES
        {
            return Err(format!(
                "policy optimal enumerates every subset of the UAVs: the scenario has {} UAVs, at most {} allowed (select::MAX_OPTIMAL_CANDIDATES)",
                self.uavs.len(),
                select::MAX_OPTIMAL_CANDIDATES
            ));
        }
        let mut costs: Vec<f64> = self.uavs.iter().map(|u| u.cost).collect();
        costs.sort_by(f64::total_cmp);
        // `cumulative[k]`: the cost of the `k` cheapest UAVs.
        let mut cumulative = vec![0.0];
        for &c in &costs {
            cumulative.push(cumulative[cumulative.len() - 1] + c);
        }
        let affordable = cumulative[1..]
            .iter()
            .take_while(|&&total| select::fits(total, budget))
            .count();
        let most = match *policy {
            SelectionPolicy::None => 0,
            SelectionPolicy::Random { k } => k.min(affordable),
            _ => affordable,
        };
        let n = self.map.n_cells().max(1);
        let mut classes: Vec<usize> = self
            .uavs
            .iter()
            .map(|u| class_bound(u.sensor(self).fov, n))
            .collect();
        classes.sort_unstable_by(|a, b| b.cmp(a));
        // `entries[k]`: the largest table of `k` UAVs, `|S| × Π classes`.
        let table = |k: usize| {
            classes[..k]
                .iter()
                .fold(n as f64, |product, &c| product * c as f64)
        };
        let cap = limits::MAX_JOINT_ENTRIES as f64;
        if table(most) <= cap {
            return Ok(());
        }
        let fit = (0..most).take_while(|&k| table(k + 1) <= cap).count();
        let who = match *policy {
            SelectionPolicy::Random { k } if k < affordable => format!("{policy} asks"),
            _ => format!("budget {} affords", echo_number(budget)),
        };
        Err(format!(
            "{} is too large for the selection cap: {who} up to {most} UAVs at once, whose joint readings need a table of up to {} entries ({n} cells x {} reading classes), more than the cap of {} (limits::MAX_JOINT_ENTRIES); at most {fit} UAVs fit the cap, so the budget must be below {} (what the {} cheapest UAVs cost)",
            echo_number(budget),
            short_number(table(most)),
            short_number(table(most) / n as f64),
            limits::MAX_JOINT_ENTRIES,
            echo_number(cumulative[fit + 1]),
            fit + 1,
        ))
    }

    fn validate_map(&self) -> Result<GridShape, ScenarioError> {
        let map = &self.map;
        for (field, side) in [("map.width", map.width), ("map.height", map.height)] {
            if side == 0 || side > limits::MAX_MAP_SIDE {
                return Err(ScenarioError::invalid(
                    field,
                    format!("{side} must be in 1..={} cells", limits::MAX_MAP_SIDE),
                ));
            }
        }
        if map.n_cells() > limits::MAX_CELLS {
            return Err(ScenarioError::invalid(
                "map",
                format!(
                    "{} x {} = {} cells is more than the limit of {} cells",
                    map.width,
                    map.height,
                    map.n_cells(),
                    limits::MAX_CELLS
                ),
            ));
        }
        let grid = GridShape {
            width: map.width,
            height: map.height,
        };
        let mut seen = HashMap::new();
        for (i, &cell) in map.obstacles.iter().enumerate() {
            let field = format!("map.obstacles[{i}]");
            grid.check_cell(&field, cell)?;
            if let Some(first) = seen.insert(cell, i) {
                return Err(ScenarioError::invalid(
                    field,
                    format!("cell {cell} is listed twice (also map.obstacles[{first}])"),
                ));
            }
        }
        grid.check_cell("map.goal", map.goal)?;
        if seen.contains_key(&map.goal) {
            return Err(ScenarioError::invalid(
                "map.goal",
                format!(
                    "cell {} is also an obstacle; the goal must be a free cell (a cell has one reward)",
                    map.goal
                ),
            ));
        }
        grid.check_cell("map.start", map.start)?;
        Ok(grid)
    }

    fn validate_planning(&self) -> Result<(), ScenarioError> {
        let planning = &self.planning;
        // PBVI needs `ε > 0` (it compares a relative change with it); below
        // about 1e-15 the change is rounding noise and never reached.
        if !(planning.epsilon.is_finite() && planning.epsilon >= limits::MIN_PBVI_EPSILON) {
            return Err(ScenarioError::invalid(
                "planning.epsilon",
                format!(
                    "{} must be >= {:e} (and finite)",
                    echo_number(planning.epsilon),
                    limits::MIN_PBVI_EPSILON
                ),
            ));
        }
        if planning.max_iterations == 0 || planning.max_iterations > limits::MAX_PBVI_ITERATIONS {
            return Err(ScenarioError::invalid(
                "planning.max_iterations",
                format!(
                    "{} must be in 1..={}",
                    planning.max_iterations,
                    limits::MAX_PBVI_ITERATIONS
                ),
            ));
        }
        let points = match planning.beliefs {
            PlanningBeliefs::OneHot => self.map.n_cells(),
            PlanningBeliefs::Uniform { count, .. } => {
                if count == 0 || count > MAX_PLANNING_BELIEFS {
                    return Err(ScenarioError::invalid(
                        "planning.beliefs.uniform.count",
                        format!("{count} must be in 1..={MAX_PLANNING_BELIEFS}"),
                    ));
                }
                count
            }
        };
        let work = planning.max_iterations as f64
            * points as f64
            * points as f64
            * self.map.n_cells() as f64;
        if work > limits::MAX_PLANNING_WORK {
            return Err(ScenarioError::invalid(
                "planning",
                format!(
                    "max_iterations {} x {points} belief points^2 x {} cells = {} is more planning work than the cap of {} (limits::MAX_PLANNING_WORK): use fewer iterations or belief points",
                    planning.max_iterations,
                    self.map.n_cells(),
                    short_number(work),
                    short_number(limits::MAX_PLANNING_WORK)
                ),
            ));
        }
        Ok(())
    }

    fn validate_rings(&self, grid: &GridShape) -> Result<(), ScenarioError> {
        if self.rings.len() > limits::MAX_RINGS {
            return Err(ScenarioError::invalid(
                "rings",
                format!(
                    "{} rings is more than the limit of {}",
                    self.rings.len(),
                    limits::MAX_RINGS
                ),
            ));
        }
        let mut names = HashMap::new();
        for (i, ring) in self.rings.iter().enumerate() {
            if ring.name.is_empty() {
                return Err(ScenarioError::invalid(
                    format!("rings[{i}].name"),
                    "a ring needs a non-empty name",
                ));
            }
            if ring.name.len() > limits::MAX_RING_NAME {
                return Err(ScenarioError::invalid(
                    format!("rings[{i}].name"),
                    format!(
                        "a ring name has at most {} bytes (limits::MAX_RING_NAME), {:?} has {}",
                        limits::MAX_RING_NAME,
                        echo(&ring.name),
                        ring.name.len()
                    ),
                ));
            }
            let field = format!("rings[{i}] ({:?})", ring.name);
            if let Some(first) = names.insert(ring.name.as_str(), i) {
                return Err(ScenarioError::invalid(
                    format!("rings[{i}].name"),
                    format!("name {:?} is used twice (also rings[{first}])", ring.name),
                ));
            }
            if ring.cells.is_empty() {
                return Err(ScenarioError::invalid(
                    field,
                    "a ring needs at least one cell",
                ));
            }
            if ring.cells.len() > limits::MAX_RING_LEN {
                return Err(ScenarioError::invalid(
                    field,
                    format!(
                        "{} cells is more than the limit of {} per ring",
                        ring.cells.len(),
                        limits::MAX_RING_LEN
                    ),
                ));
            }
            for (j, &cell) in ring.cells.iter().enumerate() {
                grid.check_cell(&format!("rings[{i}].cells[{j}]"), cell)?;
            }
            let len = ring.cells.len();
            if len > 1 {
                for j in 0..len {
                    let (a, b) = (ring.cells[j], ring.cells[(j + 1) % len]);
                    if !grid.four_adjacent(a, b) {
                        let next = (j + 1) % len;
                        let what = if next == 0 {
                            "the last cell must be a 4-neighbour of the first (a ring is a closed loop)"
                        } else {
                            "consecutive cells must be 4-neighbours (a UAV moves one cell per step)"
                        };
                        return Err(ScenarioError::invalid(
                            format!("rings[{i}].cells[{j}]"),
                            format!("cell {a} is not a 4-neighbour of cells[{next}] = {b}: {what}"),
                        ));
                    }
                }
            }
        }
        Ok(())
    }

    fn validate_uavs(&self, grid: &GridShape) -> Result<(), ScenarioError> {
        if self.uavs.len() > limits::MAX_UAVS {
            return Err(ScenarioError::invalid(
                "uavs",
                format!(
                    "{} UAVs is more than the limit of {}",
                    self.uavs.len(),
                    limits::MAX_UAVS
                ),
            ));
        }
        let mut ids = HashMap::new();
        for (i, uav) in self.uavs.iter().enumerate() {
            if let Some(first) = ids.insert(uav.id, i) {
                return Err(ScenarioError::invalid(
                    format!("uavs[{i}].id"),
                    format!("id {} is used twice (also uavs[{first}])", uav.id),
                ));
            }
            check_cost(&format!("uavs[{i}].cost"), uav.cost)?;
            match &uav.patrol {
                Patrol::Ring { ring, .. } => {
                    if !self.rings.iter().any(|r| &r.name == ring) {
                        // (Valid rings have short names.)
                        let known: Vec<String> =
                            self.rings.iter().map(|r| format!("{:?}", r.name)).collect();
                        let known = if known.is_empty() {
                            "the scenario defines no rings".to_owned()
                        } else {
                            format!("the rings are {}", known.join(", "))
                        };
                        return Err(ScenarioError::invalid(
                            format!("uavs[{i}].ring"),
                            format!("no ring is named {:?}; {known}", echo(ring)),
                        ));
                    }
                }
                Patrol::Fixed { cell } => grid.check_cell(&format!("uavs[{i}].cell"), *cell)?,
            }
            if let Some(sensor) = &uav.sensor {
                validate_uav_sensor(&format!("uavs[{i}].sensor"), sensor, grid)?;
            }
        }
        Ok(())
    }

    /// Legal but suspicious settings, one sentence each: no UAVs, a budget
    /// below every UAV's cost (no UAV can ever be asked), UAVs that cost more
    /// than the budget, unused rings, a start on the goal.
    pub fn warnings(&self) -> Vec<String> {
        let mut out = Vec::new();
        if self.uavs.is_empty() {
            out.push(
                "the scenario has no UAVs: the robot relies on its own sensor only".to_owned(),
            );
        } else {
            let cheapest = self
                .uavs
                .iter()
                .map(|u| u.cost)
                .fold(f64::INFINITY, f64::min);
            if self.budget < cheapest {
                out.push(format!(
                    "budget {} is below every UAV's cost (the cheapest costs {cheapest}): no UAV can ever be asked",
                    self.budget
                ));
            } else {
                // The cheapest UAVs first: how many could one step afford?
                let mut costs: Vec<f64> = self.uavs.iter().map(|u| u.cost).collect();
                costs.sort_by(f64::total_cmp);
                let mut total = 0.0;
                let affordable = costs
                    .iter()
                    .take_while(|&&c| {
                        total += c;
                        total <= self.budget
                    })
                    .count();
                if affordable > limits::MAX_UAVS_PER_REQUEST {
                    out.push(format!(
                        "budget {} affords up to {affordable} UAVs in one step, but a request carries at most {} (limits::MAX_UAVS_PER_REQUEST): the robot asks the first {} its policy picks",
                        self.budget,
                        limits::MAX_UAVS_PER_REQUEST,
                        limits::MAX_UAVS_PER_REQUEST
                    ));
                }
                for (i, uav) in self.uavs.iter().enumerate() {
                    if uav.cost > self.budget {
                        out.push(format!(
                            "uavs[{i}] (id {}) costs {}, more than the budget {}: it can never be asked",
                            uav.id, uav.cost, self.budget
                        ));
                    }
                }
            }
        }
        for (i, ring) in self.rings.iter().enumerate() {
            let used = self
                .uavs
                .iter()
                .any(|u| matches!(&u.patrol, Patrol::Ring { ring: r, .. } if r == &ring.name));
            if !used {
                out.push(format!(
                    "rings[{i}] ({:?}) is not patrolled by any UAV",
                    ring.name
                ));
            }
        }
        if self.map.start == self.map.goal {
            out.push(format!(
                "map.start is the goal (cell {}): every episode ends after one step",
                self.map.goal
            ));
        }
        out
    }
}

impl fmt::Display for Scenario {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.summary())
    }
}

/// The grid's dimensions, for validation.
pub(crate) struct GridShape {
    pub(crate) width: usize,
    pub(crate) height: usize,
}

impl GridShape {
    fn check_cell(&self, field: &str, cell: usize) -> Result<(), ScenarioError> {
        let n = self.width * self.height;
        if cell >= n {
            return Err(ScenarioError::invalid(
                field,
                format!(
                    "cell {cell} is off the {} x {} grid (cells 0..={})",
                    self.width,
                    self.height,
                    n - 1
                ),
            ));
        }
        Ok(())
    }

    fn four_adjacent(&self, a: usize, b: usize) -> bool {
        let (ra, ca) = (a / self.width, a % self.width);
        let (rb, cb) = (b / self.width, b % self.width);
        ra.abs_diff(rb) + ca.abs_diff(cb) == 1
    }
}

/// `value` in `[lo, hi]` (so not NaN).
fn check_range(field: &str, value: f64, lo: f64, hi: f64) -> Result<(), ScenarioError> {
    if (lo..=hi).contains(&value) {
        Ok(())
    } else {
        Err(ScenarioError::invalid(
            field,
            format!("{} must be in [{lo}, {hi}]", echo_number(value)),
        ))
    }
}

/// A budget: in `[0, limits::MAX_BUDGET]`.
pub fn check_budget(field: &str, budget: f64) -> Result<(), ScenarioError> {
    check_range(field, budget, 0.0, limits::MAX_BUDGET)
}

/// A UAV's cost: in `[limits::MIN_COST, limits::MAX_COST]`.
pub fn check_cost(field: &str, cost: f64) -> Result<(), ScenarioError> {
    if (limits::MIN_COST..=limits::MAX_COST).contains(&cost) {
        Ok(())
    } else {
        Err(ScenarioError::invalid(
            field,
            format!(
                "{} must be in [{:e}, {:e}]",
                echo_number(cost),
                limits::MIN_COST,
                limits::MAX_COST
            ),
        ))
    }
}

/// At most `fov² + 1` reading classes (one per in-view cell, one for all the
/// cells out of view), and at most one per cell.
fn class_bound(fov: usize, n_cells: usize) -> usize {
    fov.saturating_mul(fov)
        .saturating_add(1)
        .min(n_cells)
        .max(1)
}

/// `message` with every line cut to at most 160 characters (toml's errors
/// quote the offending line, which may be megabytes long).
fn short_lines(message: &str) -> String {
    let lines: Vec<String> = message
        .lines()
        .map(|line| match line.char_indices().nth(160) {
            None => line.to_owned(),
            Some((end, _)) => format!("{}... ({} bytes)", &line[..end], line.len()),
        })
        .collect();
    lines.join("\n")
}

/// `x` as an integer below 1e9, else in scientific notation (`6.4e8`).
fn short_number(x: f64) -> String {
    if x < 1e9 {
        format!("{x:.0}")
    } else {
        format!("{x:.3e}")
    }
}

fn check_probability(field: &str, value: f64) -> Result<(), ScenarioError> {
    if (0.0..=1.0).contains(&value) {
        Ok(())
    } else {
        Err(ScenarioError::invalid(
            field,
            format!("{value} is not a probability: it must be in [0, 1]"),
        ))
    }
}

fn check_parts(field: &str, what: &str, sum: f64) -> Result<(), ScenarioError> {
    if sum <= 1.0 + SUM_TOLERANCE {
        Ok(())
    } else {
        Err(ScenarioError::invalid(
            field,
            format!("{what} = {sum} must be <= 1 (the rest goes to the remaining cells)"),
        ))
    }
}

/// Checks a UAV sensor against the grid; `field` prefixes the error's field.
pub(crate) fn validate_uav_sensor(
    field: &str,
    sensor: &UavSensor,
    grid: &GridShape,
) -> Result<(), ScenarioError> {
    let fov = sensor.fov;
    if fov.is_multiple_of(2) || fov > limits::MAX_FOV {
        return Err(ScenarioError::invalid(
            format!("{field}.fov"),
            format!(
                "{fov} must be odd and in 1..={} (the UAV sits at the centre of its view)",
                limits::MAX_FOV
            ),
        ));
    }
    if fov > grid.width || fov > grid.height {
        return Err(ScenarioError::invalid(
            format!("{field}.fov"),
            format!(
                "{fov} is larger than the {} x {} map: a view must fit on the grid",
                grid.width, grid.height
            ),
        ));
    }
    check_probability(&format!("{field}.hit"), sensor.hit)?;
    check_probability(&format!("{field}.in_view_other"), sensor.in_view_other)?;
    check_parts(
        field,
        "hit + in_view_other",
        sensor.hit + sensor.in_view_other,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_paper_scenario_round_trips_through_toml() {
        let paper = Scenario::paper();
        paper.validate().unwrap();
        let text = paper.to_toml();
        assert_eq!(Scenario::from_toml_str(&text).unwrap(), paper, "{text}");
    }

    /// The validation error of the paper scenario after `edit`.
    fn invalid(edit: impl FnOnce(&mut Scenario)) -> String {
        let mut s = Scenario::paper();
        edit(&mut s);
        s.validate().unwrap_err().to_string()
    }

    /// The error of the paper scenario's TOML after replacing `from` by `to`.
    fn toml_error(from: &str, to: &str) -> String {
        let text = Scenario::paper().to_toml();
        assert!(text.contains(from), "{from:?} is not in the default TOML");
        Scenario::from_toml_str(&text.replacen(from, to, 1))
            .unwrap_err()
            .to_string()
    }

    /// A scenario on a `width x height` map with no obstacles, rings or UAVs.
    fn bare(width: usize, height: usize) -> Scenario {
        let mut s = Scenario::paper();
        s.map = Map {
            width,
            height,
            obstacles: vec![],
            goal: width * height - 1,
            start: 0,
        };
        s.rings.clear();
        s.uavs.clear();
        s.uav_sensor.fov = 1;
        s
    }

    fn fixed_uav(id: u32, cell: usize) -> Uav {
        Uav {
            id,
            cost: 1.0,
            patrol: Patrol::Fixed { cell },
            sensor: None,
        }
    }

    #[test]
    fn the_paper_scenario_is_scenario_md() {
        let s = Scenario::paper();
        assert_eq!(
            (s.map.width, s.map.height, s.map.goal, s.map.start),
            (8, 8, 63, 0)
        );
        assert_eq!(s.map.obstacles, [4, 10, 14, 21, 25, 35, 39, 52, 57, 62]);
        assert_eq!((s.horizon, s.gamma, s.budget, s.beta), (40, 0.95, 2.0, 1.0));
        let lens: Vec<usize> = s.rings.iter().map(|r| r.cells.len()).collect();
        assert_eq!(lens, [28, 20, 12]);
        assert_eq!(s.uavs.len(), 12);
        let phases: Vec<(u32, &str, usize)> = s
            .uavs
            .iter()
            .map(|u| match &u.patrol {
                Patrol::Ring { ring, phase } => (u.id, ring.as_str(), *phase),
                Patrol::Fixed { .. } => panic!("the paper's UAVs patrol rings"),
            })
            .collect();
        assert_eq!(phases[1], (1, "outer", 7));
        assert_eq!(phases[7], (7, "middle", 15));
        assert_eq!(phases[11], (11, "inner", 9));
        assert!(s.uavs.iter().all(|u| u.cost == 1.0 && u.sensor.is_none()));
        assert_eq!(s.planning, Planning::default());
        assert_eq!(s.planning.beliefs, PlanningBeliefs::OneHot);
        assert!(s.warnings().is_empty(), "{:?}", s.warnings());
    }

    #[test]
    fn omitted_keys_take_the_paper_defaults() {
        let text = "budget = 2\n[map]\nwidth = 4\nheight = 3\ngoal = 11\nstart = 0\n";
        let s = Scenario::from_toml_str(text).unwrap();
        assert_eq!(s.gamma, 0.95);
        assert_eq!(s.horizon, 40);
        assert_eq!(s.rewards, Rewards::default());
        assert_eq!(s.uav_sensor, UavSensor::default());
        assert!(s.uavs.is_empty() && s.map.obstacles.is_empty());
    }

    #[test]
    fn other_variants_round_trip() {
        let mut s = Scenario::paper();
        s.planning.beliefs = PlanningBeliefs::Uniform { count: 7, seed: 9 };
        s.initial_belief = InitialBelief::Start;
        s.uavs.push(Uav {
            sensor: Some(UavSensor {
                fov: 5,
                hit: 0.6,
                in_view_other: 0.3,
            }),
            ..fixed_uav(40, 27)
        });
        let text = s.to_toml();
        assert_eq!(Scenario::from_toml_str(&text).unwrap(), s, "{text}");
    }

    #[test]
    fn cells_off_the_grid_are_named() {
        assert_eq!(
            invalid(|s| s.map.goal = 70),
            "map.goal: cell 70 is off the 8 x 8 grid (cells 0..=63)"
        );
        assert_eq!(
            invalid(|s| s.map.start = 64),
            "map.start: cell 64 is off the 8 x 8 grid (cells 0..=63)"
        );
        assert!(
            invalid(|s| s.map.obstacles[2] = 99).starts_with("map.obstacles[2]: cell 99 is off")
        );
        assert!(
            invalid(|s| s.rings[0].cells[3] = 99).starts_with("rings[0].cells[3]: cell 99 is off")
        );
        assert!(
            invalid(|s| s.uavs.push(fixed_uav(12, 64)))
                .starts_with("uavs[12].cell: cell 64 is off")
        );
    }

    #[test]
    fn map_layout_errors() {
        assert_eq!(
            invalid(|s| s.map.width = 0),
            "map.width: 0 must be in 1..=64 cells"
        );
        assert_eq!(
            invalid(|s| s.map.height = 65),
            "map.height: 65 must be in 1..=64 cells"
        );
        assert_eq!(
            invalid(|s| (s.map.width, s.map.height) = (40, 40)),
            "map: 40 x 40 = 1600 cells is more than the limit of 1024 cells"
        );
        assert_eq!(
            invalid(|s| s.map.obstacles.push(10)),
            "map.obstacles[10]: cell 10 is listed twice (also map.obstacles[1])"
        );
        // A goal on an obstacle would need two rewards: rejected.
        assert!(
            invalid(|s| s.map.goal = 62)
                .starts_with("map.goal: cell 62 is also an obstacle; the goal must be a free cell")
        );
        // A start on an obstacle is legal: obstacles do not block motion.
        let mut s = Scenario::paper();
        s.map.start = 4;
        s.validate().unwrap();
    }

    #[test]
    fn scalar_ranges() {
        assert_eq!(
            invalid(|s| s.budget = -1.0),
            "budget: -1 must be in [0, 1000000]"
        );
        assert_eq!(invalid(|s| s.beta = -0.5), "beta: -0.5 must be in [0, 10]");
        assert_eq!(invalid(|s| s.gamma = 1.0), "gamma: 1 must be in [0, 1)");
        assert_eq!(invalid(|s| s.gamma = -0.1), "gamma: -0.1 must be in [0, 1)");
        assert_eq!(
            invalid(|s| s.gamma = f64::NAN),
            "gamma: NaN must be in [0, 1)"
        );
        assert_eq!(
            invalid(|s| s.horizon = 0),
            "horizon: 0 must be in 1..=100000 steps"
        );
        assert_eq!(
            invalid(|s| s.horizon = limits::MAX_HORIZON + 1),
            "horizon: 100001 must be in 1..=100000 steps"
        );
        assert_eq!(
            invalid(|s| s.rewards.obstacle = f64::NEG_INFINITY),
            "rewards.obstacle: -inf must be a finite number"
        );
        assert_eq!(
            invalid(|s| s.planning.max_iterations = 0),
            "planning.max_iterations: 0 must be in 1..=10000"
        );
        assert_eq!(
            invalid(|s| s.planning.epsilon = -1e-3),
            "planning.epsilon: -0.001 must be >= 1e-12 (and finite)"
        );
        assert_eq!(
            invalid(|s| s.planning.beliefs = PlanningBeliefs::Uniform { count: 0, seed: 1 }),
            "planning.beliefs.uniform.count: 0 must be in 1..=100000"
        );
    }

    #[test]
    fn absurd_numbers_are_rejected_with_the_allowed_range() {
        for (cost, shown) in [
            (1e-300, "1e-300"),
            (1e308, "1e308"),
            (f64::INFINITY, "inf"),
            (f64::NAN, "NaN"),
        ] {
            let e = invalid(|s| s.uavs[3].cost = cost);
            assert!(
                e.starts_with(&format!("uavs[3].cost: {shown}"))
                    && e.ends_with("must be in [1e-6, 1e6]"),
                "{e}"
            );
        }
        for budget in [1e308, f64::INFINITY, f64::NAN] {
            let e = invalid(|s| s.budget = budget);
            assert!(
                e.starts_with("budget: ") && e.ends_with("must be in [0, 1000000]"),
                "{e}"
            );
        }
        assert_eq!(
            invalid(|s| s.beta = 1e308),
            "beta: 1e308 must be in [0, 10]"
        );
        assert!(invalid(|s| s.beta = 11.0).ends_with("11 must be in [0, 10]"));
        // ε = 0 never stops PBVI early and PBVI itself refuses it: rejected
        // here too, as `run` would.
        assert_eq!(
            invalid(|s| s.planning.epsilon = 0.0),
            "planning.epsilon: 0 must be >= 1e-12 (and finite)"
        );
        assert_eq!(
            invalid(|s| s.planning.epsilon = 1e-300),
            "planning.epsilon: 1e-300 must be >= 1e-12 (and finite)"
        );
        assert_eq!(
            invalid(|s| s.planning.max_iterations = 4_000_000_000),
            "planning.max_iterations: 4000000000 must be in 1..=10000"
        );
        // Within every range, but too much work together.
        let e = invalid(|s| {
            s.planning.beliefs = PlanningBeliefs::Uniform {
                count: 100_000,
                seed: 1,
            }
        });
        assert!(
            e.starts_with("planning: max_iterations 100 x 100000 belief points^2 x 64 cells = 6.400e13 is more planning work than the cap of 1.000e10"),
            "{e}"
        );
        // The paper's planning and its text's 500 points are well within.
        let mut s = Scenario::paper();
        s.planning.beliefs = PlanningBeliefs::Uniform {
            count: 500,
            seed: 7,
        };
        s.validate().unwrap();
    }

    #[test]
    fn long_inputs_are_not_echoed_in_full() {
        let long = "r".repeat(5 << 20);
        let e = invalid(|s| s.rings[0].name = long.clone());
        assert!(e.len() < 300, "{} bytes", e.len());
        assert!(
            e.starts_with(
                "rings[0].name: a ring name has at most 32 bytes (limits::MAX_RING_NAME)"
            ) && e.ends_with(&format!("... ({} bytes)\" has {}", long.len(), long.len())),
            "{e}"
        );
        let e = invalid(|s| {
            s.uavs[3].patrol = Patrol::Ring {
                ring: long.clone(),
                phase: 0,
            }
        });
        assert!(e.len() < 300, "{} bytes", e.len());
        assert!(
            e.starts_with("uavs[3].ring: no ring is named \"rrrr"),
            "{e}"
        );
        // A syntax error quotes its line: cut.
        let text = format!("budget = 2 {}", "x".repeat(100_000));
        let e = Scenario::from_toml_str(&text).unwrap_err().to_string();
        assert!(e.len() < 1000 && e.contains("... (100015 bytes)"), "{e}");
    }

    #[test]
    fn a_scenario_file_is_read_only_up_to_its_cap() {
        let dir = std::env::temp_dir();
        let path = dir.join(format!("scenario-cap-{}.toml", std::process::id()));
        // A list of 30 MB (valid TOML, and 2 GB once parsed): refused before
        // it is read.
        let mut text = Scenario::paper().to_toml();
        text.push_str(&format!("\n# {}\n", "0, ".repeat(10 << 20)));
        std::fs::write(&path, &text).unwrap();
        let e = Scenario::load(&path).unwrap_err();
        let _ = std::fs::remove_file(&path);
        assert!(matches!(e, ScenarioError::TooLarge { size, .. } if size == text.len() as u64));
        assert!(
            e.to_string().ends_with(&format!(
                "has {} bytes, more than the limit of 1048576 bytes (limits::MAX_SCENARIO_BYTES)",
                text.len()
            )),
            "{e}"
        );
        let e = Scenario::from_toml_str(&text).unwrap_err();
        assert!(matches!(e, ScenarioError::TooLarge { .. }), "{e}");
        // The largest scenario the other caps allow fits easily.
        let mut s = Scenario::paper();
        s.uavs = (0..limits::MAX_UAVS as u32)
            .map(|id| Uav {
                sensor: Some(UavSensor::default()),
                ..fixed_uav(id, 63)
            })
            .collect();
        s.budget = 0.5;
        assert!((s.to_toml().len() as u64) < limits::MAX_SCENARIO_BYTES / 4);
    }

    #[test]
    fn a_budget_that_passes_the_selection_cap_is_rejected() {
        // The paper's UAVs have 10 reading classes on 64 cells: 6 of them
        // need 64 x 10^6 = 6.4e7 entries (within 2^26), 7 need 6.4e8.
        let mut s = Scenario::paper();
        s.budget = 6.0;
        s.validate().unwrap();
        let e = invalid(|s| s.budget = 7.0);
        assert_eq!(
            e,
            "budget: 7 is too large for the selection cap: budget 7 affords up to 7 UAVs at once, \
             whose joint readings need a table of up to 640000000 entries (64 cells x 10000000 reading classes), \
             more than the cap of 67108864 (limits::MAX_JOINT_ENTRIES); at most 6 UAVs fit the cap, \
             so the budget must be below 7 (what the 7 cheapest UAVs cost)"
        );
        for budget in [100.0, 1e6] {
            assert!(invalid(|s| s.budget = budget).contains("affords up to 12 UAVs"));
        }
        // A tiny cost is a huge set too.
        let e = invalid(|s| s.uavs.iter_mut().for_each(|u| u.cost = 1e-6));
        assert!(
            e.starts_with("budget: 2 is too large for the selection cap"),
            "{e}"
        );
        // The policy and a budget given on a command line.
        let s = Scenario::paper();
        assert!(s.check_selection(&SelectionPolicy::None, 100.0).is_ok());
        assert!(
            s.check_selection(&SelectionPolicy::Random { k: 6 }, 100.0)
                .is_ok()
        );
        let e = s
            .check_selection(&SelectionPolicy::Random { k: 7 }, 100.0)
            .unwrap_err();
        assert!(e.contains("random-7 asks up to 7 UAVs"), "{e}");
        let e = s
            .check_selection(&SelectionPolicy::LazyGreedy { beta: 1.0 }, 7.0)
            .unwrap_err();
        assert!(e.starts_with("7 is too large for the selection cap"), "{e}");
        assert_eq!(
            s.check_selection(&SelectionPolicy::Optimal, 1e7)
                .unwrap_err(),
            "1e7 must be in [0, 1000000]".replace("1e7", "10000000")
        );
    }

    #[test]
    fn probabilities_and_sensor_parts() {
        assert_eq!(
            invalid(|s| s.motion.success = 1.5),
            "motion.success: 1.5 is not a probability: it must be in [0, 1]"
        );
        assert_eq!(
            invalid(|s| s.robot_sensor.hit = f64::NAN),
            "robot_sensor.hit: NaN is not a probability: it must be in [0, 1]"
        );
        assert_eq!(
            invalid(|s| s.robot_sensor.hit = 0.75),
            "robot_sensor: hit + neighbourhood = 1.15 must be <= 1 (the rest goes to the remaining cells)"
        );
        assert_eq!(
            invalid(|s| s.uav_sensor.in_view_other = -0.2),
            "uav_sensor.in_view_other: -0.2 is not a probability: it must be in [0, 1]"
        );
        assert_eq!(
            invalid(|s| s.uav_sensor.hit = 0.875),
            "uav_sensor: hit + in_view_other = 1.075 must be <= 1 (the rest goes to the remaining cells)"
        );
        // Parts summing to exactly 1 are fine.
        let mut s = Scenario::paper();
        s.uav_sensor.hit = 0.8;
        s.validate().unwrap();
    }

    #[test]
    fn field_of_view_errors() {
        assert_eq!(
            invalid(|s| s.uav_sensor.fov = 4),
            "uav_sensor.fov: 4 must be odd and in 1..=15 (the UAV sits at the centre of its view)"
        );
        assert!(invalid(|s| s.uav_sensor.fov = 0).starts_with("uav_sensor.fov: 0 must be odd"));
        assert!(
            invalid(|s| s.uav_sensor.fov = 17)
                .starts_with("uav_sensor.fov: 17 must be odd and in 1..=15")
        );
        assert_eq!(
            invalid(|s| s.uav_sensor.fov = 9),
            "uav_sensor.fov: 9 is larger than the 8 x 8 map: a view must fit on the grid"
        );
        let mut s = bare(8, 2);
        s.uav_sensor.fov = 3;
        assert_eq!(
            s.validate().unwrap_err().to_string(),
            "uav_sensor.fov: 3 is larger than the 8 x 2 map: a view must fit on the grid"
        );
        assert_eq!(
            invalid(|s| {
                s.uavs[2].sensor = Some(UavSensor {
                    fov: 3,
                    hit: 1.25,
                    in_view_other: 0.0,
                })
            }),
            "uavs[2].sensor.hit: 1.25 is not a probability: it must be in [0, 1]"
        );
    }

    #[test]
    fn ring_errors() {
        assert_eq!(
            invalid(|s| s.rings[1].cells.clear()),
            "rings[1] (\"middle\"): a ring needs at least one cell"
        );
        assert_eq!(
            invalid(|s| s.rings[2].name = "outer".into()),
            "rings[2].name: name \"outer\" is used twice (also rings[0])"
        );
        assert_eq!(
            invalid(|s| s.rings[0].name.clear()),
            "rings[0].name: a ring needs a non-empty name"
        );
        assert_eq!(
            invalid(|s| s.rings[2].cells[1] = 27),
            "rings[2].cells[0]: cell 18 is not a 4-neighbour of cells[1] = 27: \
             consecutive cells must be 4-neighbours (a UAV moves one cell per step)"
        );
        // 7 and 8 differ by one but sit at opposite ends of two rows.
        assert!(
            invalid(|s| s.rings[0].cells = vec![6, 7, 8])
                .starts_with("rings[0].cells[1]: cell 7 is not a 4-neighbour of cells[2] = 8")
        );
        assert_eq!(
            invalid(|s| s.rings[0].cells = vec![0, 1, 2]),
            "rings[0].cells[2]: cell 2 is not a 4-neighbour of cells[0] = 0: \
             the last cell must be a 4-neighbour of the first (a ring is a closed loop)"
        );
        assert_eq!(
            invalid(|s| s.rings[0].cells = [0, 1].repeat(129)),
            "rings[0] (\"outer\"): 258 cells is more than the limit of 256 per ring"
        );
        assert_eq!(
            invalid(|s| {
                s.rings = (0..65)
                    .map(|i| Ring {
                        name: format!("r{i}"),
                        cells: vec![0],
                    })
                    .collect()
            }),
            "rings: 65 rings is more than the limit of 64"
        );
        // One-cell and two-cell rings are legal.
        let mut s = Scenario::paper();
        s.rings[0].cells = vec![5];
        s.rings[1].cells = vec![5, 13];
        s.validate().unwrap();
    }

    #[test]
    fn uav_errors() {
        assert_eq!(
            invalid(|s| s.uavs[3].cost = -1.0),
            "uavs[3].cost: -1 must be in [1e-6, 1e6]"
        );
        assert_eq!(
            invalid(|s| s.uavs[3].cost = 0.0),
            "uavs[3].cost: 0 must be in [1e-6, 1e6]"
        );
        assert_eq!(
            invalid(|s| s.uavs[5].id = 4),
            "uavs[5].id: id 4 is used twice (also uavs[4])"
        );
        assert_eq!(
            invalid(|s| {
                s.uavs[3].patrol = Patrol::Ring {
                    ring: "outr".into(),
                    phase: 0,
                }
            }),
            "uavs[3].ring: no ring is named \"outr\"; the rings are \"outer\", \"middle\", \"inner\""
        );
        assert_eq!(
            invalid(|s| s.rings.clear()),
            "uavs[0].ring: no ring is named \"outer\"; the scenario defines no rings"
        );
        assert_eq!(
            invalid(|s| s.uavs = (0..1025).map(|i| fixed_uav(i, 0)).collect()),
            "uavs: 1025 UAVs is more than the limit of 1024"
        );
    }

    #[test]
    fn toml_errors_name_the_key_and_the_place() {
        let e = toml_error("gamma = 0.95", "gamma = 0.95\ncolour = 3");
        assert!(e.contains("line 5, column 1"), "{e}");
        assert!(
            e.contains("unknown field `colour`, expected one of `budget`, `beta`"),
            "{e}"
        );
        let e = toml_error("success = 0.7", "sucess = 0.7");
        assert!(
            e.contains("unknown field `sucess`, expected `success`"),
            "{e}"
        );
        let e = toml_error("goal = 63", "goal = 63 x");
        assert!(
            e.starts_with("TOML parse error at line 11, column 8"),
            "{e}"
        );
        let e = toml_error("budget = 2.0\n", "");
        assert!(e.contains("missing field `budget`"), "{e}");
        let e = toml_error("width = 8", "width = -8");
        assert!(
            e.contains("invalid value: integer `-8`, expected usize"),
            "{e}"
        );
        let e = toml_error("beliefs = \"one_hot\"", "beliefs = \"random\"");
        assert!(
            e.contains("unknown variant `random`, expected `one_hot` or `uniform`"),
            "{e}"
        );
        let e = toml_error(
            "beliefs = \"one_hot\"",
            "beliefs = { uniform = { count = 5 } }",
        );
        assert!(e.contains("missing field `seed`"), "{e}");
        let e = toml_error("[rewards]\ngoal = 10.0", "[rewards]\ngoal = inf");
        assert_eq!(e, "rewards.goal: inf must be a finite number");
        let e = toml_error("budget = 2.0", "budget = -1");
        assert_eq!(e, "budget: -1 must be in [0, 1000000]");
    }

    #[test]
    fn a_uav_patrols_a_ring_or_hovers_over_a_cell() {
        let both = "ring = \"outer\"\nphase = 7";
        let e = toml_error(both, "ring = \"outer\"\nphase = 7\ncell = 3");
        assert!(
            e.contains("UAV id 1: give either `ring` (with `phase`) or `cell`, not both"),
            "{e}"
        );
        let e = toml_error(both, "");
        assert!(e.contains("UAV id 1: missing its patrol"), "{e}");
        let e = toml_error(both, "phase = 7\ncell = 3");
        assert!(e.contains("UAV id 1: `phase` needs a `ring`"), "{e}");
        let e = toml_error(both, "cell = 3\nspeed = 2");
        assert!(e.contains("unknown field `speed`"), "{e}");
        // A missing phase is 0.
        let s = Scenario::from_toml_str(&Scenario::paper().to_toml().replacen(
            both,
            "ring = \"outer\"",
            1,
        ))
        .unwrap();
        assert_eq!(
            s.uavs[1].patrol,
            Patrol::Ring {
                ring: "outer".into(),
                phase: 0
            }
        );
    }

    #[test]
    fn no_input_panics() {
        let text = Scenario::paper().to_toml();
        for (end, _) in text.char_indices() {
            let _ = Scenario::from_toml_str(&text[..end]);
        }
        for garbage in [
            "",
            "=",
            "[[[",
            "budget = \"two\"",
            "map = 3",
            "\u{0}",
            "uavs = [1, 2]",
        ] {
            assert!(Scenario::from_toml_str(garbage).is_err());
        }
    }

    #[test]
    fn loading_a_missing_file_names_it() {
        let e = Scenario::load("/nonexistent/scenario.toml").unwrap_err();
        assert_eq!(
            e.to_string(),
            "cannot read scenario file /nonexistent/scenario.toml"
        );
        assert!(std::error::Error::source(&e).is_some());
    }

    #[test]
    fn the_schema_document_shows_the_default() {
        let doc = include_str!("../../docs/scenario.md");
        let example = format!("```toml\n{}```", Scenario::paper().to_toml());
        assert!(
            doc.contains(&example),
            "docs/scenario.md: update the example to `orchestrator scenario --print-default`"
        );
    }

    #[test]
    fn warnings_for_legal_but_useless_settings() {
        let mut s = Scenario::paper();
        s.budget = 0.0;
        assert_eq!(
            s.warnings(),
            ["budget 0 is below every UAV's cost (the cheapest costs 1): no UAV can ever be asked"]
        );
        s.budget = 2.0;
        s.uavs[0].cost = 3.0;
        assert_eq!(
            s.warnings(),
            ["uavs[0] (id 0) costs 3, more than the budget 2: it can never be asked"]
        );
        let mut s = Scenario::paper();
        s.budget = 12.0;
        assert!(s.warnings().is_empty(), "12 UAVs fit one request");
        let mut extra = s.uavs.clone();
        for (k, uav) in extra.iter_mut().enumerate() {
            uav.id = 100 + k as u32;
        }
        s.uavs.extend(extra);
        s.budget = 20.0;
        assert_eq!(
            s.warnings(),
            [
                "budget 20 affords up to 20 UAVs in one step, but a request carries at most 16 (limits::MAX_UAVS_PER_REQUEST): the robot asks the first 16 its policy picks"
            ]
        );
        let mut s = bare(4, 4);
        s.map.start = s.map.goal;
        s.rings.push(Ring {
            name: "lonely".into(),
            cells: vec![0],
        });
        s.validate().unwrap();
        assert_eq!(
            s.warnings(),
            [
                "the scenario has no UAVs: the robot relies on its own sensor only",
                "rings[0] (\"lonely\") is not patrolled by any UAV",
                "map.start is the goal (cell 15): every episode ends after one step",
            ]
        );
    }
}
