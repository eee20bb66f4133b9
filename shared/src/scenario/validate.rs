//! Every field of a [`Scenario`] against the schema (`docs/scenario.md`) and
//! the caps of [`crate::limits`]: the error names the first bad field and
//! says what is allowed. Also the selection cap of a budget (the joint
//! readings table of Algorithm 1's largest affordable set).

use super::*;

impl Scenario {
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
        let n = self.map.n_cells().max(1);
        let sources: Vec<(f64, usize)> = self
            .uavs
            .iter()
            .map(|u| (u.cost, class_bound(u.sensor(self).fov, n)))
            .collect();
        check_selection_on(&sources, n, policy, budget)
    }
}

/// [`Scenario::check_selection`] on any sources: `(cost, reading classes)`
/// of each, over `n` states; the words say "UAVs" and "cells" as a grid's.
pub fn check_selection_on(
    sources: &[(f64, usize)],
    n: usize,
    policy: &SelectionPolicy,
    budget: f64,
) -> Result<(), String> {
    match selection_excess(sources, n, policy, budget)? {
        None => Ok(()),
        Some(Excess::Count(count)) => Err(format!(
            "policy optimal enumerates every subset of the UAVs: {count} UAVs, at most {} allowed (select::MAX_OPTIMAL_CANDIDATES)",
            select::MAX_OPTIMAL_CANDIDATES
        )),
        Some(Excess::Table(t)) => Err(format!(
            "{} is too large for the selection cap: {} up to {} UAVs at once, whose joint readings need a table of up to {} entries ({} cells x {} reading classes), more than the cap of {} (limits::MAX_JOINT_ENTRIES); at most {} UAVs fit the cap, so the budget must be below {} (what the {} cheapest UAVs cost)",
            echo_number(budget),
            t.who,
            t.most,
            short_number(t.entries),
            n.max(1),
            short_number(t.entries / n.max(1) as f64),
            limits::MAX_JOINT_ENTRIES,
            t.fit,
            echo_number(t.budget_below),
            t.fit + 1,
        )),
    }
}

/// Whether a run's roster after a join, `sources` as for
/// [`check_selection_on`], keeps `policy` with `budget` within the selection
/// caps; the error says why in a join's words (the budget is the run's, so
/// no budget is advised).
pub fn check_join_on(
    sources: &[(f64, usize)],
    n: usize,
    policy: &SelectionPolicy,
    budget: f64,
) -> Result<(), String> {
    match selection_excess(sources, n, policy, budget)? {
        None => Ok(()),
        Some(Excess::Count(count)) => Err(format!(
            "policy optimal enumerates every subset of the UAVs, and with it the run would have {count} UAVs, more than {} (select::MAX_OPTIMAL_CANDIDATES)",
            select::MAX_OPTIMAL_CANDIDATES
        )),
        Some(Excess::Table(t)) => Err(format!(
            "with it, {} up to {} UAVs at once under policy {policy}, whose joint readings need a table of up to {} entries, more than the cap of {} (limits::MAX_JOINT_ENTRIES)",
            t.who,
            t.most,
            short_number(t.entries),
            limits::MAX_JOINT_ENTRIES,
        )),
    }
}

/// How a policy's sets pass the selection caps.
enum Excess {
    /// `optimal` with more than [`select::MAX_OPTIMAL_CANDIDATES`] UAVs.
    Count(usize),
    /// A set's joint table over [`limits::MAX_JOINT_ENTRIES`].
    Table(TableExcess),
}

struct TableExcess {
    /// "budget B affords" or "random-K asks".
    who: String,
    /// The largest set the policy may pick.
    most: usize,
    /// Its table's entries, at most.
    entries: f64,
    /// The most UAVs whose table fits.
    fit: usize,
    /// What the `fit + 1` cheapest UAVs cost.
    budget_below: f64,
}

/// The worst case of `policy` with `budget` on `sources`: the largest set
/// the budget affords (the cheapest UAVs first; at most `k` for random-k,
/// none for `none`) with the UAVs of the most reading classes. `Err`: the
/// budget itself is out of range.
fn selection_excess(
    sources: &[(f64, usize)],
    n: usize,
    policy: &SelectionPolicy,
    budget: f64,
) -> Result<Option<Excess>, String> {
    check_budget("budget", budget).map_err(|e| match e {
        ScenarioError::Invalid { message, .. } => message,
        other => other.to_string(),
    })?;
    if matches!(policy, SelectionPolicy::Optimal) && sources.len() > select::MAX_OPTIMAL_CANDIDATES
    {
        return Ok(Some(Excess::Count(sources.len())));
    }
    let mut costs: Vec<f64> = sources.iter().map(|u| u.0).collect();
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
    let n = n.max(1);
    let mut classes: Vec<usize> = sources.iter().map(|u| u.1).collect();
    classes.sort_unstable_by(|a, b| b.cmp(a));
    // The largest table of `k` UAVs, `|S| × Π classes`.
    let table = |k: usize| {
        classes[..k]
            .iter()
            .fold(n as f64, |product, &c| product * c as f64)
    };
    let cap = limits::MAX_JOINT_ENTRIES as f64;
    if table(most) <= cap {
        return Ok(None);
    }
    let fit = (0..most).take_while(|&k| table(k + 1) <= cap).count();
    let who = match *policy {
        SelectionPolicy::Random { k } if k < affordable => format!("{policy} asks"),
        _ => format!("budget {} affords", echo_number(budget)),
    };
    Ok(Some(Excess::Table(TableExcess {
        who,
        most,
        entries: table(most),
        fit,
        budget_below: cumulative[fit + 1],
    })))
}

impl Scenario {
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
            if uav.id > limits::MAX_UAV_ID {
                return Err(ScenarioError::invalid(
                    format!("uavs[{i}].id"),
                    format!(
                        "id {} is reserved; ids are in 0..={} (limits::MAX_UAV_ID)",
                        uav.id,
                        limits::MAX_UAV_ID
                    ),
                ));
            }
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

/// The most reading classes a grid UAV with a view of side `fov` gives:
/// `fov² + 1` (one per in-view cell, one for all the cells out of view), and
/// at most one per cell.
pub fn class_bound(fov: usize, n_cells: usize) -> usize {
    fov.saturating_mul(fov)
        .saturating_add(1)
        .min(n_cells)
        .max(1)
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

/// `x` as an integer below 1e9, else in scientific notation (`6.4e8`).
fn short_number(x: f64) -> String {
    if x < 1e9 {
        format!("{x:.0}")
    } else {
        format!("{x:.3e}")
    }
}
