//! The grid world of the paper's robotic navigation problem (Section V),
//! built from a [`Scenario`]: the POMDP of the robot and the UAVs'
//! information sources.
//!
//! - **States** are the cells (`cell = width * row + col`, row 0 at the
//!   bottom); **actions** are [`Action`]; **observations** are the cell the
//!   robot's own sensor reports.
//! - **Motion** `T(s, a, ·)`: `stop` stays; a move whose intended cell is off
//!   the grid stays with probability 1; otherwise `motion.success` to the
//!   intended neighbour and the rest split equally over the *other* in-grid
//!   4-neighbours, the one behind included. The robot never stays by
//!   slipping; when the intended cell is its only in-grid neighbour (a map one
//!   cell wide), the move succeeds with probability 1. The goal is an
//!   ordinary, non-absorbing state.
//! - **Robot sensor** `O(s', ·)`, for every action: `hit` on `s'`,
//!   `neighbourhood` split over the 8-neighbours of `s'` clipped to the grid,
//!   the rest split over all remaining cells.
//! - **UAV sensor**: see [`GridWorld::uav_source`].
//!
//! When a part of a sensor has no cells to go to (a 1 × 1 map, a view as
//! large as the map), its probability is added to the true cell, so every
//! distribution sums to 1.

use std::collections::HashMap;
use std::fmt;

use glam::IVec2;

use crate::pomdp::{Pomdp, PomdpBuilder};
use crate::scenario::{
    GridShape, InitialBelief, Patrol, RobotSensor, Scenario, ScenarioError, UavSensor,
    validate_uav_sensor,
};
use crate::source::Source;
use crate::task::Task;

/// The robot's actions. "up" is `+width` (row + 1), "right" is `+1`.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
#[repr(u8)]
pub enum Action {
    /// Row + 1.
    Up = 0,
    /// Column + 1.
    Right = 1,
    /// Row - 1.
    Down = 2,
    /// Column - 1.
    Left = 3,
    /// Stay.
    Stop = 4,
}

impl Action {
    /// Every action, in index order.
    pub const ALL: [Action; 5] = [
        Action::Up,
        Action::Right,
        Action::Down,
        Action::Left,
        Action::Stop,
    ];

    /// The four moves, in index order.
    pub const MOVES: [Action; 4] = [Action::Up, Action::Right, Action::Down, Action::Left];

    /// The action's index in the POMDP.
    pub fn index(self) -> usize {
        self as usize
    }

    /// The action of a POMDP index, if there is one.
    pub fn from_index(index: usize) -> Option<Action> {
        Action::ALL.get(index).copied()
    }

    /// The displacement `(dx, dy) = (dcol, drow)`.
    pub fn delta(self) -> IVec2 {
        match self {
            Action::Up => IVec2::Y,
            Action::Right => IVec2::X,
            Action::Down => IVec2::NEG_Y,
            Action::Left => IVec2::NEG_X,
            Action::Stop => IVec2::ZERO,
        }
    }

    /// The lowercase name: "up", "right", "down", "left" or "stop".
    pub fn name(self) -> &'static str {
        match self {
            Action::Up => "up",
            Action::Right => "right",
            Action::Down => "down",
            Action::Left => "left",
            Action::Stop => "stop",
        }
    }
}

impl fmt::Display for Action {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A UAV of the scenario, resolved: its ring's cells (one cell when fixed)
/// and, for each, the index of its source in [`GridWorld::sources`].
#[derive(Clone, Debug)]
struct UavTrack {
    cells: Vec<usize>,
    source_of_cell: Vec<usize>,
    phase: usize,
    sensor: UavSensor,
    cost: f64,
    id: u32,
}

impl UavTrack {
    /// `(t + phase) % len`, without overflow.
    fn ring_index(&self, t: usize) -> usize {
        let len = self.cells.len();
        (t % len + self.phase % len) % len
    }
}

/// Cache key of a UAV source: the sensor's exact bits and the view.
type SourceKey = (usize, u64, u64, Vec<usize>);

fn source_key(sensor: &UavSensor, view: Vec<usize>) -> SourceKey {
    (
        sensor.fov,
        sensor.hit.to_bits(),
        sensor.in_view_other.to_bits(),
        view,
    )
}

/// The grid world of a [`Scenario`]: its POMDP, geometry and UAV sources.
#[derive(Clone, Debug)]
pub struct GridWorld {
    scenario: Scenario,
    pomdp: Pomdp,
    obstacle: Vec<bool>,
    uavs: Vec<UavTrack>,
    /// One source per distinct (sensor, view) that a scenario UAV ever has.
    sources: Vec<Source>,
}

impl GridWorld {
    /// Validates `scenario` and builds its grid world.
    pub fn new(scenario: &Scenario) -> Result<GridWorld, ScenarioError> {
        scenario.validate()?;
        let n = scenario.map.n_cells();
        let mut obstacle = vec![false; n];
        for &c in &scenario.map.obstacles {
            obstacle[c] = true;
        }
        let shape = Shape {
            width: scenario.map.width,
            height: scenario.map.height,
        };
        let pomdp = build_pomdp(scenario, &shape, &obstacle)?;
        let mut world = GridWorld {
            scenario: scenario.clone(),
            pomdp,
            obstacle,
            uavs: Vec::new(),
            sources: Vec::new(),
        };
        world.build_uavs()?;
        Ok(world)
    }

    /// Resolves the scenario's UAVs and builds one source per distinct
    /// (sensor, view) they ever have.
    fn build_uavs(&mut self) -> Result<(), ScenarioError> {
        let scenario = &self.scenario;
        let mut index: HashMap<SourceKey, usize> = HashMap::new();
        let mut sources = Vec::new();
        let mut uavs = Vec::with_capacity(scenario.uavs.len());
        for (i, uav) in scenario.uavs.iter().enumerate() {
            let (cells, phase) = match &uav.patrol {
                Patrol::Ring { ring, phase } => {
                    let ring =
                        scenario
                            .rings
                            .iter()
                            .find(|r| &r.name == ring)
                            .ok_or_else(|| {
                                ScenarioError::Model(format!("uavs[{i}]: no ring {ring:?}"))
                            })?;
                    (ring.cells.clone(), *phase)
                }
                Patrol::Fixed { cell } => (vec![*cell], 0),
            };
            let sensor = uav.sensor(scenario).clone();
            let mut source_of_cell = Vec::with_capacity(cells.len());
            for &center in &cells {
                let key = source_key(&sensor, self.uav_view(center, sensor.fov));
                let k = match index.get(&key) {
                    Some(&k) => k,
                    None => {
                        sources.push(self.uav_source(&sensor, center)?);
                        index.insert(key, sources.len() - 1);
                        sources.len() - 1
                    }
                };
                source_of_cell.push(k);
            }
            uavs.push(UavTrack {
                cells,
                source_of_cell,
                phase,
                sensor,
                cost: uav.cost,
                id: uav.id,
            });
        }
        self.uavs = uavs;
        self.sources = sources;
        Ok(())
    }
    /// The cell at grid position `p` (x = col, y = row), if it is on the grid.
    pub fn cell_at(&self, p: IVec2) -> Option<usize> {
        self.shape().cell_at(p)
    }

    fn shape(&self) -> Shape {
        Shape {
            width: self.width(),
            height: self.height(),
        }
    }

    /// The POMDP of the robot.
    pub fn pomdp(&self) -> &Pomdp {
        &self.pomdp
    }

    /// The scenario this world was built from.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// Number of columns.
    pub fn width(&self) -> usize {
        self.scenario.map.width
    }

    /// Number of rows.
    pub fn height(&self) -> usize {
        self.scenario.map.height
    }

    /// Number of cells (= states = observations).
    pub fn n_cells(&self) -> usize {
        self.scenario.map.n_cells()
    }

    /// The cell at `(row, col)`: `width * row + col`.
    pub fn cell(&self, row: usize, col: usize) -> usize {
        self.width() * row + col
    }

    /// The position of `cell`: `x` = column, `y` = row.
    pub fn position(&self, cell: usize) -> IVec2 {
        self.shape().position(cell)
    }

    /// Whether `cell` is an obstacle.
    pub fn is_obstacle(&self, cell: usize) -> bool {
        self.obstacle.get(cell).copied().unwrap_or(false)
    }

    /// The goal cell.
    pub fn goal(&self) -> usize {
        self.scenario.map.goal
    }

    /// The robot's true start cell.
    pub fn start(&self) -> usize {
        self.scenario.map.start
    }

    /// `R(s)`: the goal's, an obstacle's or the other cells' reward.
    pub fn reward(&self, cell: usize) -> f64 {
        let r = &self.scenario.rewards;
        if cell == self.goal() {
            r.goal
        } else if self.is_obstacle(cell) {
            r.obstacle
        } else {
            r.other
        }
    }

    /// Draws `s' ~ T(cell, action, ·)` by inverse CDF on a uniform `u ∈ [0,
    /// 1)`, over the cells in increasing order.
    pub fn sample_motion(&self, cell: usize, action: Action, u: f64) -> usize {
        let (cols, probs) = self.pomdp.transition_row(cell, action.index());
        crate::task::inverse_cdf(cols, probs, u).unwrap_or(cell)
    }

    /// Draws the robot's own reading of `cell` (= `s'`) by inverse CDF on a
    /// uniform `u ∈ [0, 1)`, over the cells in increasing order.
    pub fn sample_robot_reading(&self, cell: usize, u: f64) -> usize {
        let (cols, probs) = self.pomdp.observation_row(cell, Action::Stop.index());
        crate::task::inverse_cdf(cols, probs, u).unwrap_or(cell)
    }

    /// Number of scenario UAVs. The `uav_*` accessors below take a UAV's
    /// index in `scenario.uavs` (`0..uav_count()`) and panic on any other,
    /// like slice indexing.
    pub fn uav_count(&self) -> usize {
        self.uavs.len()
    }

    /// The id of UAV `uav_index`.
    pub fn uav_id(&self, uav_index: usize) -> u32 {
        self.uavs[uav_index].id
    }

    /// The cost of UAV `uav_index`.
    pub fn uav_cost(&self, uav_index: usize) -> f64 {
        self.uavs[uav_index].cost
    }

    /// The sensor of UAV `uav_index`.
    pub fn uav_sensor(&self, uav_index: usize) -> &UavSensor {
        &self.uavs[uav_index].sensor
    }

    /// The cell of UAV `uav_index` at step `t`: `ring[(t + phase) % len]`.
    pub fn uav_position(&self, uav_index: usize, t: usize) -> usize {
        let track = &self.uavs[uav_index];
        track.cells[track.ring_index(t)]
    }

    /// The cells a UAV at `center` sees: [`uav_view_on`] on this map.
    pub fn uav_view(&self, center: usize, fov: usize) -> Vec<usize> {
        uav_view_on(self.width(), self.height(), center, fov)
    }

    /// The information source of a UAV with `sensor` at `center`:
    /// [`uav_source_on`] on this map.
    pub fn uav_source(&self, sensor: &UavSensor, center: usize) -> Result<Source, ScenarioError> {
        uav_source_on(self.width(), self.height(), sensor, center)
    }

    /// The source of UAV `uav_index` at step `t` (built once, at
    /// construction).
    pub fn uav_source_at(&self, uav_index: usize, t: usize) -> &Source {
        let track = &self.uavs[uav_index];
        &self.sources[track.source_of_cell[track.ring_index(t)]]
    }

    /// The sources of every scenario UAV at step `t`, in UAV order.
    pub fn uav_sources_at(&self, t: usize) -> Vec<Source> {
        (0..self.uav_count())
            .map(|k| self.uav_source_at(k, t).clone())
            .collect()
    }
}

/// The grid as a [`Task`]: a fixed start cell, the goal ends an episode and
/// its reward is counted once more at the end, `R(s)` whatever the action;
/// the declared sources are the scenario's UAVs.
impl Task for GridWorld {
    fn pomdp(&self) -> &Pomdp {
        &self.pomdp
    }

    fn horizon(&self) -> usize {
        self.scenario.horizon
    }

    fn start_state(&self, _seed: u64, _episode: u64) -> usize {
        self.start()
    }

    fn reward(&self, s: usize, _a: usize) -> f64 {
        GridWorld::reward(self, s)
    }

    fn is_terminal(&self, s: usize) -> bool {
        s == self.goal()
    }

    fn has_goal(&self) -> bool {
        true
    }

    fn final_reward(&self, s: usize) -> f64 {
        GridWorld::reward(self, s)
    }

    fn action_name(&self, a: usize) -> String {
        Action::from_index(a).map_or_else(|| format!("action {a}"), |a| a.name().to_string())
    }

    fn source_count(&self) -> usize {
        self.uav_count()
    }

    fn source_id(&self, k: usize) -> u32 {
        self.uav_id(k)
    }

    fn source_cost(&self, k: usize) -> f64 {
        self.uav_cost(k)
    }

    fn source_at(&self, k: usize, t: usize) -> &Source {
        self.uav_source_at(k, t)
    }
}

/// The cells a UAV at `center` sees on a `width × height` map, sorted: the
/// `fov × fov` block centred on it, shifted inward at the border so that every
/// cell is on the grid (a UAV at cell 0 of the 8 × 8 map sees 0, 1, 2, 8, 9,
/// 10, 16, 17, 18). A block larger than the map is clipped to it.
pub fn uav_view_on(width: usize, height: usize, center: usize, fov: usize) -> Vec<usize> {
    let half = fov / 2;
    let shape = Shape { width, height };
    let p = shape.position(center);
    let corner = |v: usize, side: usize| v.saturating_sub(half).min(side.saturating_sub(fov));
    let col0 = corner(p.x as usize, width);
    let row0 = corner(p.y as usize, height);
    let cols = col0..(col0 + fov).min(width);
    (row0..(row0 + fov).min(height))
        .flat_map(|row| cols.clone().map(move |col| (row, col)))
        .map(|(row, col)| row * width + col)
        .collect()
}

/// The information source of a UAV with `sensor` at `center` on a `width ×
/// height` map: a reading is a reported cell, with `P(reading | state)`
///
/// - robot in view `V`: `hit` on the true cell, `in_view_other / (|V| - 1)`
///   on each other in-view cell, `(1 - hit - in_view_other) / (n - |V|)` on
///   each out-of-view cell;
/// - robot out of view: `1 / n` on every cell.
///
/// The paper's UAV has 10 reading classes (9 in view, 1 out of view). The
/// sensor is validated against the map first. A UAV process builds its
/// likelihood with this function from what it knows (map size, its sensor,
/// its position), and so does the robot from the UAV's announcement.
pub fn uav_source_on(
    width: usize,
    height: usize,
    sensor: &UavSensor,
    center: usize,
) -> Result<Source, ScenarioError> {
    let n = width * height;
    if center >= n {
        return Err(ScenarioError::invalid(
            "center",
            format!(
                "cell {center} is off the {width} x {height} grid (cells 0..={})",
                n.saturating_sub(1)
            ),
        ));
    }
    let shape = GridShape { width, height };
    validate_uav_sensor("sensor", sensor, &shape)?;
    let view = uav_view_on(width, height, center, sensor.fov);
    let mut in_view = vec![false; n];
    for &c in &view {
        in_view[c] = true;
    }
    let k = view.len();
    let rest = (1.0 - sensor.hit - sensor.in_view_other).max(0.0);
    let mut hit = sensor.hit;
    let per_other = if k > 1 {
        sensor.in_view_other / (k - 1) as f64
    } else {
        hit += sensor.in_view_other;
        0.0
    };
    let per_outside = if n > k {
        rest / (n - k) as f64
    } else {
        hit += rest;
        0.0
    };
    let uniform = 1.0 / n as f64;
    Source::from_fn(n, n, |reading, state| {
        if !in_view[state] {
            uniform
        } else if reading == state {
            hit
        } else if in_view[reading] {
            per_other
        } else {
            per_outside
        }
    })
    .map_err(|e| ScenarioError::Model(e.to_string()))
}

/// The grid's geometry: positions are `(x, y) = (col, row)`.
struct Shape {
    width: usize,
    height: usize,
}

impl Shape {
    fn position(&self, cell: usize) -> IVec2 {
        IVec2::new((cell % self.width) as i32, (cell / self.width) as i32)
    }

    fn cell_at(&self, p: IVec2) -> Option<usize> {
        let (x, y) = (usize::try_from(p.x).ok()?, usize::try_from(p.y).ok()?);
        (x < self.width && y < self.height).then_some(self.width * y + x)
    }

    fn neighbour(&self, cell: usize, delta: IVec2) -> Option<usize> {
        self.cell_at(self.position(cell) + delta)
    }
}

/// `T`, `O`, `R`, `γ` and `b_0` of the scenario, by the rules of the module
/// docs.
fn build_pomdp(
    scenario: &Scenario,
    shape: &Shape,
    obstacle: &[bool],
) -> Result<Pomdp, ScenarioError> {
    let n = scenario.map.n_cells();
    let rewards = &scenario.rewards;
    let mut b = PomdpBuilder::new(n, Action::ALL.len(), n);
    for (s, &is_obstacle) in obstacle.iter().enumerate() {
        let r = if s == scenario.map.goal {
            rewards.goal
        } else if is_obstacle {
            rewards.obstacle
        } else {
            rewards.other
        };
        for a in Action::ALL {
            for (s_next, p) in motion_row(shape, scenario.motion.success, s, a) {
                b.transition(s, a.index(), s_next, p);
            }
            b.reward(s, a.index(), r);
        }
        for (o, p) in robot_sensor_row(shape, &scenario.robot_sensor, s) {
            b.observation_all_actions(s, o, p);
        }
    }
    b.gamma(scenario.gamma);
    if scenario.initial_belief == InitialBelief::Start {
        let mut b0 = vec![0.0; n];
        b0[scenario.map.start] = 1.0;
        b.initial_belief(b0);
    }
    b.build().map_err(|e| ScenarioError::Model(e.to_string()))
}

/// `T(s, a, ·)` as `(s', p)` pairs.
fn motion_row(shape: &Shape, success: f64, s: usize, a: Action) -> Vec<(usize, f64)> {
    let intended = match a {
        Action::Stop => None,
        _ => shape.neighbour(s, a.delta()),
    };
    let Some(intended) = intended else {
        return vec![(s, 1.0)];
    };
    let others: Vec<usize> = Action::MOVES
        .iter()
        .filter(|&&m| m != a)
        .filter_map(|m| shape.neighbour(s, m.delta()))
        .collect();
    if others.is_empty() {
        return vec![(intended, 1.0)];
    }
    let slip = (1.0 - success) / others.len() as f64;
    let mut row = vec![(intended, success)];
    row.extend(others.into_iter().map(|c| (c, slip)));
    row
}

/// `O(s', ·)` as `(o, p)` pairs.
fn robot_sensor_row(shape: &Shape, sensor: &RobotSensor, s_next: usize) -> Vec<(usize, f64)> {
    let n = shape.width * shape.height;
    let near: Vec<usize> = (-1..=1)
        .flat_map(|dy| (-1..=1).map(move |dx| IVec2::new(dx, dy)))
        .filter(|&d| d != IVec2::ZERO)
        .filter_map(|d| shape.neighbour(s_next, d))
        .collect();
    let far = n - 1 - near.len();
    let rest = (1.0 - sensor.hit - sensor.neighbourhood).max(0.0);
    let mut hit = sensor.hit;
    let per_near = if near.is_empty() {
        hit += sensor.neighbourhood;
        0.0
    } else {
        sensor.neighbourhood / near.len() as f64
    };
    let per_far = if far == 0 {
        hit += rest;
        0.0
    } else {
        rest / far as f64
    };
    (0..n)
        .map(|o| {
            let p = if o == s_next {
                hit
            } else if near.contains(&o) {
                per_near
            } else {
                per_far
            };
            (o, p)
        })
        .collect()
}

#[cfg(test)]
mod tests;
