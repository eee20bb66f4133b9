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
        inverse_cdf(cols, probs, u).unwrap_or(cell)
    }

    /// Draws the robot's own reading of `cell` (= `s'`) by inverse CDF on a
    /// uniform `u ∈ [0, 1)`, over the cells in increasing order.
    pub fn sample_robot_reading(&self, cell: usize, u: f64) -> usize {
        let (cols, probs) = self.pomdp.observation_row(cell, Action::Stop.index());
        inverse_cdf(cols, probs, u).unwrap_or(cell)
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

/// The first entry whose cumulative probability exceeds `u`; the last
/// positive entry when rounding leaves `u` above the total.
fn inverse_cdf(cols: &[u32], probs: &[f64], u: f64) -> Option<usize> {
    let mut acc = 0.0;
    for (&c, &p) in cols.iter().zip(probs) {
        acc += p;
        if u < acc {
            return Some(c as usize);
        }
    }
    cols.last().map(|&c| c as usize)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::{Map, Uav};

    const OBSTACLES: [usize; 10] = [4, 10, 14, 21, 25, 35, 39, 52, 57, 62];

    fn paper() -> GridWorld {
        GridWorld::new(&Scenario::paper()).unwrap()
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-12
    }

    /// (row, col) of a cell of the 8 x 8 map, recomputed here.
    fn rc(cell: usize) -> (i32, i32) {
        ((cell / 8) as i32, (cell % 8) as i32)
    }

    fn on_grid(r: i32, c: i32) -> Option<usize> {
        ((0..8).contains(&r) && (0..8).contains(&c)).then(|| (8 * r + c) as usize)
    }

    #[test]
    fn actions() {
        assert_eq!(Action::ALL.map(|a| a.index()), [0, 1, 2, 3, 4]);
        assert_eq!(
            Action::ALL.map(|a| a.to_string()),
            ["up", "right", "down", "left", "stop"]
        );
        for a in Action::ALL {
            assert_eq!(Action::from_index(a.index()), Some(a));
        }
        assert_eq!(Action::from_index(5), None);
    }

    #[test]
    fn the_paper_world_builds() {
        let w = paper();
        let m = w.pomdp();
        assert_eq!(
            (m.n_states(), m.n_actions(), m.n_observations()),
            (64, 5, 64)
        );
        assert!(m.observation_is_action_independent());
        assert_eq!(m.gamma(), 0.95);
        assert!(m.initial_belief().iter().all(|&p| p == 1.0 / 64.0));
        assert_eq!((w.width(), w.height(), w.n_cells()), (8, 8, 64));
        assert_eq!((w.goal(), w.start(), w.uav_count()), (63, 0, 12));
        assert_eq!(w.cell(2, 3), 19);
        assert_eq!(w.position(19), IVec2::new(3, 2));
        assert_eq!(w.cell_at(IVec2::new(3, 2)), Some(19));
        assert_eq!(w.cell_at(IVec2::new(8, 0)), None);
        assert_eq!(w.cell_at(IVec2::new(0, -1)), None);
    }

    #[test]
    fn every_motion_row_follows_the_rule() {
        let w = paper();
        let m = w.pomdp();
        let deltas = [(1, 0), (0, 1), (-1, 0), (0, -1)]; // (drow, dcol): up, right, down, left
        for s in 0..64 {
            let (r, c) = rc(s);
            let inside = (1..7).contains(&r) && (1..7).contains(&c);
            let corner = (r == 0 || r == 7) && (c == 0 || c == 7);
            let slip = if inside {
                0.1
            } else if corner {
                0.3
            } else {
                0.15
            };
            for a in Action::ALL {
                let mut expected = vec![0.0; 64];
                let intended = deltas
                    .get(a.index())
                    .and_then(|&(dr, dc)| on_grid(r + dr, c + dc));
                match intended {
                    None => expected[s] = 1.0,
                    Some(target) => {
                        expected[target] = 0.7;
                        for (k, &(dr, dc)) in deltas.iter().enumerate() {
                            if let Some(other) = on_grid(r + dr, c + dc).filter(|_| k != a.index())
                            {
                                expected[other] = slip;
                            }
                        }
                    }
                }
                let row = m.transition_matrix(a.index()).dense_row(s);
                for (s_next, (&got, &want)) in row.iter().zip(&expected).enumerate() {
                    assert!(
                        close(got, want),
                        "T({s}, {a}, {s_next}) = {got}, want {want}"
                    );
                }
            }
        }
        // Spot checks: "up" is +8, "right" is +1; the corner's slip goes behind.
        assert_eq!(m.transition(0, Action::Up.index(), 8), 0.7);
        assert_eq!(m.transition(0, Action::Right.index(), 1), 0.7);
        assert!(close(m.transition(0, Action::Up.index(), 1), 0.3));
        assert!(close(m.transition(27, Action::Up.index(), 19), 0.1));
        assert_eq!(m.transition(0, Action::Down.index(), 0), 1.0);
        assert_eq!(m.transition(63, Action::Stop.index(), 63), 1.0);
        // The goal is not absorbing.
        assert_eq!(m.transition(63, Action::Left.index(), 62), 0.7);
    }

    #[test]
    fn every_robot_sensor_row_follows_the_rule() {
        let w = paper();
        let m = w.pomdp();
        for s_next in 0..64 {
            let (r, c) = rc(s_next);
            let near: Vec<usize> = (-1..=1)
                .flat_map(|dr| (-1..=1).map(move |dc| (dr, dc)))
                .filter(|&d| d != (0, 0))
                .filter_map(|(dr, dc)| on_grid(r + dr, c + dc))
                .collect();
            for a in Action::ALL {
                for o in 0..64 {
                    let want = if o == s_next {
                        0.5
                    } else if near.contains(&o) {
                        0.4 / near.len() as f64
                    } else {
                        0.1 / (63 - near.len()) as f64
                    };
                    let got = m.observation(s_next, a.index(), o);
                    assert!(
                        close(got, want),
                        "O({s_next}, {a}, {o}) = {got}, want {want}"
                    );
                }
            }
        }
        assert!(close(m.observation(0, 0, 9), 0.4 / 3.0));
        assert!(close(m.observation(0, 0, 63), 0.1 / 60.0));
        assert!(close(m.observation(27, 0, 63), 0.1 / 55.0));
    }

    #[test]
    fn rewards_depend_on_the_cell_only() {
        let w = paper();
        for s in 0..64 {
            let want = if s == 63 {
                10.0
            } else if OBSTACLES.contains(&s) {
                -5.0
            } else {
                -1.0
            };
            assert_eq!(w.reward(s), want, "cell {s}");
            assert_eq!(w.is_obstacle(s), OBSTACLES.contains(&s));
            for a in Action::ALL {
                assert_eq!(w.pomdp().reward(s, a.index()), want);
            }
        }
    }

    #[test]
    fn uav_views_shift_inward_at_the_border() {
        let w = paper();
        let cases: [(usize, [usize; 9]); 7] = [
            (0, [0, 1, 2, 8, 9, 10, 16, 17, 18]),
            (7, [5, 6, 7, 13, 14, 15, 21, 22, 23]),
            (63, [45, 46, 47, 53, 54, 55, 61, 62, 63]),
            (56, [40, 41, 42, 48, 49, 50, 56, 57, 58]),
            (3, [2, 3, 4, 10, 11, 12, 18, 19, 20]),
            (31, [21, 22, 23, 29, 30, 31, 37, 38, 39]),
            (27, [18, 19, 20, 26, 27, 28, 34, 35, 36]),
        ];
        for (center, want) in cases {
            assert_eq!(w.uav_view(center, 3), want, "view of cell {center}");
        }
        for center in 0..64 {
            let view = w.uav_view(center, 3);
            assert_eq!(view.len(), 9);
            assert!(view.contains(&center) && view.iter().all(|&c| c < 64));
        }
        assert_eq!(w.uav_view(12, 1), [12]);
        assert_eq!(w.uav_view(0, 5).len(), 25);
    }

    #[test]
    fn uav_positions_follow_the_rings() {
        let w = paper();
        let at_0: Vec<usize> = (0..12).map(|k| w.uav_position(k, 0)).collect();
        assert_eq!(at_0, [0, 7, 63, 56, 9, 14, 54, 49, 18, 21, 45, 42]);
        // UAVs 0 and 4 share the bottom-left view at t = 0.
        assert_eq!(w.uav_view(at_0[0], 3), w.uav_view(at_0[4], 3));
        assert!(w.uav_source_at(0, 0).same_likelihood(w.uav_source_at(4, 0)));
        assert_eq!(w.uav_position(0, 1), 1);
        assert_eq!(w.uav_position(0, 28), 0);
        assert_eq!(w.uav_position(3, 7), 0);
        assert_eq!(w.uav_position(11, 3), 18);
        assert_eq!(
            w.uav_position(5, usize::MAX),
            w.uav_position(5, usize::MAX % 20)
        );
        assert_eq!(
            (w.uav_id(7), w.uav_cost(7), w.uav_sensor(7).fov),
            (7, 1.0, 3)
        );
    }

    #[test]
    fn uav_sources_are_distributions_with_ten_classes() {
        let w = paper();
        for t in 0..28 {
            let sources = w.uav_sources_at(t);
            assert_eq!(sources.len(), 12);
            for (k, src) in sources.iter().enumerate() {
                assert_eq!((src.n_readings(), src.n_states()), (64, 64));
                assert_eq!(src.n_classes(), 10, "UAV {k} at t = {t}");
                assert_eq!(src.n_atoms(), 10, "UAV {k} at t = {t}");
                for s in 0..64 {
                    let sum: f64 = (0..src.n_classes())
                        .map(|c| src.multiplicity(c) as f64 * src.class_likelihood(c)[s])
                        .sum();
                    assert!(
                        (sum - 1.0).abs() < 1e-12,
                        "UAV {k}, t = {t}, state {s}: {sum}"
                    );
                }
            }
        }
    }

    #[test]
    fn the_uav_sensor_rule() {
        let w = paper();
        let src = w.uav_source(&UavSensor::default(), 0).unwrap();
        let view = [0, 1, 2, 8, 9, 10, 16, 17, 18];
        for state in 0..64 {
            for reading in 0..64 {
                let want = if !view.contains(&state) {
                    1.0 / 64.0
                } else if reading == state {
                    0.75
                } else if view.contains(&reading) {
                    0.025
                } else {
                    0.05 / 55.0
                };
                let got = src.likelihood(reading)[state];
                assert!(
                    close(got, want),
                    "P({reading} | {state}) = {got}, want {want}"
                );
            }
        }
        let bad = UavSensor {
            fov: 4,
            ..UavSensor::default()
        };
        assert!(
            w.uav_source(&bad, 0)
                .unwrap_err()
                .to_string()
                .starts_with("sensor.fov: 4 must be odd")
        );
        assert!(
            w.uav_source(&UavSensor::default(), 64)
                .unwrap_err()
                .to_string()
                .starts_with("center: cell 64 is off")
        );
    }

    #[test]
    fn sampling_by_inverse_cdf() {
        let w = paper();
        // From cell 0, "up": 0.3 to cell 1, then 0.7 to cell 8.
        assert_eq!(w.sample_motion(0, Action::Up, 0.0), 1);
        assert_eq!(w.sample_motion(0, Action::Up, 0.299), 1);
        assert_eq!(w.sample_motion(0, Action::Up, 0.301), 8);
        assert_eq!(w.sample_motion(0, Action::Up, 0.999_999), 8);
        assert_eq!(w.sample_motion(0, Action::Stop, 0.5), 0);
        assert_eq!(w.sample_robot_reading(0, 0.0), 0);
        assert_eq!(w.sample_robot_reading(0, 0.499), 0);
        assert_eq!(w.sample_robot_reading(0, 0.501), 1);
        // Over an even grid of u the frequencies are the probabilities.
        let n = 60_000;
        let mut motion = vec![0usize; 64];
        let mut reading = vec![0usize; 64];
        for i in 0..n {
            let u = (i as f64 + 0.5) / n as f64;
            motion[w.sample_motion(27, Action::Right, u)] += 1;
            reading[w.sample_robot_reading(27, u)] += 1;
        }
        for c in 0..64 {
            let (pm, po) = (
                w.pomdp().transition(27, 1, c),
                w.pomdp().observation(27, 0, c),
            );
            assert!(
                (motion[c] as f64 / n as f64 - pm).abs() <= 1.0 / n as f64,
                "motion to {c}"
            );
            assert!(
                (reading[c] as f64 / n as f64 - po).abs() <= 1.0 / n as f64,
                "reading {c}"
            );
        }
    }

    fn tiny(width: usize, height: usize, fov: usize) -> Scenario {
        let mut s = Scenario::paper();
        s.map = Map {
            width,
            height,
            obstacles: vec![],
            goal: width * height - 1,
            start: 0,
        };
        s.rings.clear();
        s.uav_sensor.fov = fov;
        s.uavs = vec![Uav {
            id: 0,
            cost: 1.0,
            patrol: Patrol::Fixed { cell: 0 },
            sensor: None,
        }];
        s
    }

    #[test]
    fn degenerate_maps_still_give_distributions() {
        // 1 x 1: nowhere to go, nothing else to report.
        let w = GridWorld::new(&tiny(1, 1, 1)).unwrap();
        for a in Action::ALL {
            assert_eq!(w.pomdp().transition(0, a.index(), 0), 1.0);
        }
        assert_eq!(w.pomdp().observation(0, 0, 0), 1.0);
        assert_eq!(w.uav_source_at(0, 0).likelihood(0), [1.0]);
        // A corridor one cell wide: the only other neighbour is behind.
        let w = GridWorld::new(&tiny(1, 4, 1)).unwrap();
        assert_eq!(w.pomdp().transition(0, Action::Up.index(), 1), 1.0);
        assert!(close(w.pomdp().transition(1, Action::Up.index(), 0), 0.3));
        assert_eq!(w.pomdp().transition(1, Action::Left.index(), 1), 1.0);
        // A view covering the whole 3 x 3 map.
        let w = GridWorld::new(&tiny(3, 3, 3)).unwrap();
        let src = w.uav_source_at(0, 0);
        assert!(close(src.likelihood(4)[4], 0.8));
        assert!(close(src.likelihood(0)[4], 0.025));
    }

    #[test]
    fn a_uav_with_its_own_sensor() {
        let mut s = Scenario::paper();
        s.uavs[0].sensor = Some(UavSensor {
            fov: 5,
            hit: 0.5,
            in_view_other: 0.48,
        });
        let w = GridWorld::new(&s).unwrap();
        let src = w.uav_source_at(0, 0);
        assert_eq!(src.n_classes(), 26);
        assert!(close(src.likelihood(0)[0], 0.5));
        assert!(close(src.likelihood(1)[0], 0.02));
        assert!(close(src.likelihood(63)[0], 0.02 / 39.0));
        assert_eq!(w.uav_source_at(1, 0).n_classes(), 10);
    }

    #[test]
    fn an_invalid_scenario_is_refused() {
        let mut s = Scenario::paper();
        s.map.goal = 70;
        let e = GridWorld::new(&s).unwrap_err().to_string();
        assert_eq!(e, "map.goal: cell 70 is off the 8 x 8 grid (cells 0..=63)");
    }
}
