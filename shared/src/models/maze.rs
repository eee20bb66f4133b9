//! A small Hallway-like maze of our own: its definition, its `.pomdp` text
//! ([`Maze::to_pomdp_text`]) and the same model built directly.

use std::fmt::Write as _;

use super::definition::{Definition, merge, preamble};

/// The map, north row first: `.` free, `#` wall, `G` the goal.
pub const MAP: [&str; 5] = [
    "....#....",
    ".##.#.##.",
    ".#.....#.",
    ".#.##.#..",
    "...#...#G",
];

/// Action "move north".
pub const NORTH: usize = 0;
/// Action "move east".
pub const EAST: usize = 1;
/// Action "move south".
pub const SOUTH: usize = 2;
/// Action "move west".
pub const WEST: usize = 3;

/// Probability that a move goes where it was meant to (each perpendicular
/// direction takes half of the rest).
pub const MOVE_SUCCESS: f64 = 0.8;
/// Probability of each sideways slip (`(1 - MOVE_SUCCESS) / 2`, written as
/// a literal so that the file shows 0.1).
pub const SLIP: f64 = 0.1;
/// Probability that each wall sensor reads its side correctly.
pub const SENSOR_ACCURACY: f64 = 0.9;

/// # Maze
///
/// A robot in the free cells of [`MAP`] (a few dozen states) must reach the
/// goal `G`. It does not know where it starts (uniform over the free cells
/// other than the goal).
///
/// - Actions `north`, `east`, `south`, `west`: the move goes as meant with
///   probability [`MOVE_SUCCESS`] and to either perpendicular side with
///   half the rest each; a move into a wall or the border stays.
/// - Observations: four noisy wall sensors (north, east, south, west),
///   each right with probability [`SENSOR_ACCURACY`] independently: 16
///   readings `w<NESW bits>`, e.g. `w1010` (walls north and south); and
///   `goal`, seen surely in the goal.
/// - Reward +1 on entering the goal, 0 otherwise; the goal is absorbing
///   (reward 0 there).
/// - `γ = 0.95`.
///
/// **Protocol.** The classic Hallway files reset the goal to the start
/// distribution, so their infinite-horizon value (about 1.0) is not the
/// published ~0.51, which is an episodic evaluation (an episode ends at the
/// goal). This maze makes the goal absorbing instead: its value at `b_0` is
/// the episodic one (the expected discounted reward of reaching the goal
/// once), and no reset is hidden in the model.
#[derive(Clone, Debug, PartialEq)]
pub struct Maze {
    /// The map, north row first (as [`MAP`]).
    map: Vec<String>,
    cells: Vec<(usize, usize)>,
}

impl Default for Maze {
    fn default() -> Self {
        Maze::new()
    }
}

impl Maze {
    /// The maze of [`MAP`].
    pub fn new() -> Self {
        Maze::with_map(&MAP).unwrap_or_else(|e| unreachable!("MAP is a maze: {e}"))
    }

    /// The maze of `map` (rows of equal length, north first, of `.`, `#`
    /// and one `G`), e.g. a larger one for a benchmark.
    ///
    /// # Errors
    ///
    /// Rows of unequal length, another character, not exactly one goal.
    pub fn with_map(map: &[&str]) -> Result<Self, String> {
        let width = map.first().map_or(0, |r| r.len());
        if width == 0 || map.iter().any(|r| r.len() != width) {
            return Err("a maze's rows must be non-empty and of one length".into());
        }
        if let Some(c) = map
            .iter()
            .flat_map(|r| r.chars())
            .find(|c| !".#G".contains(*c))
        {
            return Err(format!("a maze is made of '.', '#' and 'G', not {c:?}"));
        }
        let goals = map
            .iter()
            .flat_map(|r| r.chars())
            .filter(|&c| c == 'G')
            .count();
        if goals != 1 {
            return Err(format!("a maze has one goal 'G', not {goals}"));
        }
        let mut cells = Vec::new();
        for (row, line) in map.iter().enumerate() {
            for (x, c) in line.chars().enumerate() {
                if c != '#' {
                    cells.push((x, map.len() - 1 - row));
                }
            }
        }
        Ok(Maze {
            map: map.iter().map(|r| (*r).to_owned()).collect(),
            cells,
        })
    }

    /// Whether `(x, y)` is a free cell.
    fn free(&self, x: i64, y: i64) -> bool {
        let (w, h) = (self.map[0].len() as i64, self.map.len() as i64);
        (0..w).contains(&x)
            && (0..h).contains(&y)
            && self.map[(h - 1 - y) as usize].as_bytes()[x as usize] != b'#'
    }

    fn index(&self, x: i64, y: i64) -> Option<usize> {
        self.cells
            .iter()
            .position(|&(cx, cy)| cx as i64 == x && cy as i64 == y)
    }

    /// The goal state.
    pub fn goal(&self) -> usize {
        let h = self.map.len();
        let mut goal = 0;
        for (s, &(x, y)) in self.cells.iter().enumerate() {
            if self.map[h - 1 - y].as_bytes()[x] == b'G' {
                goal = s;
            }
        }
        goal
    }

    /// Where a move in direction `d` from state `s` ends (`s` if blocked).
    fn step(&self, s: usize, d: usize) -> usize {
        let (x, y) = (self.cells[s].0 as i64, self.cells[s].1 as i64);
        let (dx, dy) = [(0, 1), (1, 0), (0, -1), (-1, 0)][d];
        if self.free(x + dx, y + dy) {
            self.index(x + dx, y + dy).unwrap_or(s)
        } else {
            s
        }
    }

    /// The walls around state `s`: bit 3 north, 2 east, 1 south, 0 west.
    fn walls(&self, s: usize) -> usize {
        let (x, y) = (self.cells[s].0 as i64, self.cells[s].1 as i64);
        [(0, 1), (1, 0), (0, -1), (-1, 0)]
            .iter()
            .enumerate()
            .filter(|(_, (dx, dy))| !self.free(x + dx, y + dy))
            .fold(0, |bits, (i, _)| bits | (8 >> i))
    }

    /// The model's `.pomdp` text: `T` by rows, `O` as one matrix for every
    /// action, `R` on arriving in the goal.
    pub fn to_pomdp_text(&self) -> String {
        let states = self.states();
        let actions = self.actions();
        let n = states.len();
        let goal = self.goal();
        let map: String = self.map.iter().map(|l| format!("  {l}\n")).collect();
        let mut out = preamble(
            self,
            &format!(
                "A small Hallway-like maze, generated by shared::models::maze (orchestrator\n\
                 model maze). Map (north up, G the goal):\n\n{map}\n\
                 Moves succeed with {MOVE_SUCCESS}, else slip sideways; four wall sensors, each\n\
                 right with {SENSOR_ACCURACY}. +1 on entering the goal, which is absorbing\n\
                 (episodic protocol: no reset to the start)."
            ),
        );
        let _ = writeln!(out, "start exclude: {}\n", states[goal]);
        for (a, action) in actions.iter().enumerate() {
            for (s, name) in states.iter().enumerate() {
                let mut row = vec![0.0; n];
                for (s_next, p) in self.transition(s, a) {
                    row[s_next] = p;
                }
                let numbers: Vec<String> = row.iter().map(|p| p.to_string()).collect();
                let _ = writeln!(out, "T: {action} : {name}\n{}", numbers.join(" "));
            }
        }
        out.push_str("\n# O, rows s', columns w0000 .. w1111, goal.\nO: *\n");
        for s_next in 0..n {
            let mut row = vec![0.0; self.observations().len()];
            for (o, p) in self.observation(s_next, 0) {
                row[o] = p;
            }
            let numbers: Vec<String> = row.iter().map(|p| p.to_string()).collect();
            out.push_str(&numbers.join(" "));
            out.push('\n');
        }
        let _ = writeln!(
            out,
            "\nR: * : * : {g} : * 1\nR: * : {g} : * : * 0",
            g = states[goal]
        );
        out
    }
}

impl Definition for Maze {
    fn states(&self) -> Vec<String> {
        let goal = self.goal();
        self.cells
            .iter()
            .enumerate()
            .map(|(s, (x, y))| {
                if s == goal {
                    "goal".to_owned()
                } else {
                    format!("x{x}y{y}")
                }
            })
            .collect()
    }

    fn actions(&self) -> Vec<String> {
        ["north", "east", "south", "west"]
            .iter()
            .map(|s| (*s).to_owned())
            .collect()
    }

    fn observations(&self) -> Vec<String> {
        let mut names: Vec<String> = (0..16).map(|w| format!("w{w:04b}")).collect();
        names.push("goal".to_owned());
        names
    }

    fn transition(&self, s: usize, a: usize) -> Vec<(usize, f64)> {
        if s == self.goal() {
            return vec![(s, 1.0)];
        }
        let slip = SLIP;
        merge(vec![
            (self.step(s, a), MOVE_SUCCESS),
            (self.step(s, (a + 1) % 4), slip),
            (self.step(s, (a + 3) % 4), slip),
        ])
    }

    fn observation(&self, s_next: usize, _a: usize) -> Vec<(usize, f64)> {
        if s_next == self.goal() {
            return vec![(16, 1.0)];
        }
        let walls = self.walls(s_next);
        let mut row = Vec::with_capacity(16);
        for reading in 0..16usize {
            let wrong = (reading ^ walls).count_ones() as i32;
            let p = SENSOR_ACCURACY.powi(4 - wrong) * (1.0 - SENSOR_ACCURACY).powi(wrong);
            row.push((reading, p));
        }
        merge(row)
    }

    fn reward(&self, s: usize, a: usize) -> f64 {
        let goal = self.goal();
        if s == goal {
            return 0.0;
        }
        // Σ_{s'} T(s, a, s') R(s, a, s'), in the order a reader sums it.
        self.transition(s, a)
            .iter()
            .map(|&(s_next, p)| if s_next == goal { p } else { 0.0 })
            .fold(0.0, |sum, x| sum + x)
    }

    fn gamma(&self) -> f64 {
        0.95
    }

    fn initial_belief(&self) -> Vec<f64> {
        let n = self.cells.len();
        let goal = self.goal();
        (0..n)
            .map(|s| if s == goal { 0.0 } else { 1.0 / (n - 1) as f64 })
            .collect()
    }

    fn observation_is_action_independent(&self) -> bool {
        true
    }
}
