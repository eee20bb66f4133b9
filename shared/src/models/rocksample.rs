//! RockSample(n, k) (Smith and Simmons 2004): its definition, its `.pomdp`
//! text ([`RockSample::to_pomdp_text`]) and the same model built directly.

use std::fmt::Write as _;

use super::definition::{Definition, merge, preamble};

/// Action "move north" (`y + 1`).
pub const NORTH: usize = 0;
/// Action "move south" (`y - 1`).
pub const SOUTH: usize = 1;
/// Action "move east" (`x + 1`; from the east column, exit).
pub const EAST: usize = 2;
/// Action "move west" (`x - 1`).
pub const WEST: usize = 3;
/// Action "sample the rock here".
pub const SAMPLE: usize = 4;
/// Action "check rock `i`" is `CHECK + i`.
pub const CHECK: usize = 5;
/// Observation "nothing" (after a move or a sample).
pub const NONE: usize = 0;
/// Observation "the checked rock looks good".
pub const GOOD: usize = 1;
/// Observation "the checked rock looks bad".
pub const BAD: usize = 2;

/// Most rocks (the states double with each).
pub const MAX_ROCKS: usize = 16;
/// Largest side of the grid.
pub const MAX_SIDE: usize = 32;

/// # RockSample(n, k)
///
/// A rover on an `n × n` grid (cells `(x, y)`, `x` growing east, `y`
/// north) knows the positions of `k` rocks but not which are good. A state
/// is the rover's cell and one good/bad bit per rock, plus a terminal state
/// `exit`: `n² · 2^k + 1` states (RockSample(7,8): 12545).
///
/// - Actions: `north`, `south`, `west` (a move into the border stays),
///   `east` (from the east column: to `exit`, reward +10), `sample` (on a
///   rock: +10 if it is good, -10 if bad, and the rock becomes bad; on no
///   rock: nothing, reward 0 — the paper leaves this case open), and
///   `check1`..`checkk`, which leave the state as it is.
/// - Observations: `none` after a move or a sample; after `check i`, `good`
///   or `bad`, correct with probability `(1 + η) / 2`, where
///   `η = 2^(-d / d0)` and `d` is the Euclidean distance from the rover to
///   rock `i` (η = 1 on the rock: always correct; η → 0 far away: a coin
///   flip). `exit` always gives `none` and is absorbing, with reward 0.
/// - `γ = 0.95`; `b_0`: the rover at its start cell, each rock good with
///   probability 1/2 independently.
///
/// `d0` (the half-efficiency distance) is 20 here. The rock positions and
/// the start cell are ours (see [`RockSample::new`]); published values are
/// only comparable for the same positions.
///
/// ## Reference
///
/// T. Smith, R. Simmons, "Heuristic search value iteration for POMDPs",
/// *UAI* 2004.
#[derive(Clone, Debug, PartialEq)]
pub struct RockSample {
    /// The side of the grid.
    pub n: usize,
    /// The rocks' cells `(x, y)`.
    pub rocks: Vec<(usize, usize)>,
    /// The rover's start cell.
    pub start: (usize, usize),
    /// The sensor's half-efficiency distance.
    pub d0: f64,
}

impl RockSample {
    /// RockSample(n, k) with our rock positions: for (4, 4) the rocks at
    /// (3,1), (2,1), (1,3), (1,0) and the rover at (0,2); for (7, 8) the
    /// rocks at (2,0), (0,1), (3,1), (6,3), (2,4), (3,4), (5,5), (1,6) and the
    /// rover at (0,3); otherwise the rover at `(0, n / 2)` and the rocks on
    /// the first `k` cells of a fixed walk over the grid (cell `i · 7 + 3`
    /// modulo `n²`, skipping the start and cells taken).
    ///
    /// # Errors
    ///
    /// `n` outside `1..=MAX_SIDE`, `k` over [`MAX_ROCKS`] or over the cells
    /// other than the start.
    pub fn new(n: usize, k: usize) -> Result<Self, String> {
        if !(1..=MAX_SIDE).contains(&n) {
            return Err(format!("the grid side n = {n} must be in 1..={MAX_SIDE}"));
        }
        if k > MAX_ROCKS || k + 1 > n * n {
            return Err(format!(
                "k = {k} rocks: at most {MAX_ROCKS}, and fewer than the {} cells",
                n * n
            ));
        }
        let (rocks, start) = match (n, k) {
            (4, 4) => (vec![(3, 1), (2, 1), (1, 3), (1, 0)], (0, 2)),
            (7, 8) => (
                vec![
                    (2, 0),
                    (0, 1),
                    (3, 1),
                    (6, 3),
                    (2, 4),
                    (3, 4),
                    (5, 5),
                    (1, 6),
                ],
                (0, 3),
            ),
            _ => {
                let start = (0, n / 2);
                let mut rocks = Vec::with_capacity(k);
                let mut i = 0;
                while rocks.len() < k {
                    let cell = (i * 7 + 3) % (n * n);
                    let xy = (cell % n, cell / n);
                    if xy != start && !rocks.contains(&xy) {
                        rocks.push(xy);
                    }
                    i += 1;
                    if i > 64 * n * n {
                        // The walk misses cells when 7 divides n²: take the rest in order.
                        for cell in 0..n * n {
                            let xy = (cell % n, cell / n);
                            if rocks.len() < k && xy != start && !rocks.contains(&xy) {
                                rocks.push(xy);
                            }
                        }
                    }
                }
                (rocks, start)
            }
        };
        Ok(RockSample {
            n,
            rocks,
            start,
            d0: 20.0,
        })
    }

    fn k(&self) -> usize {
        self.rocks.len()
    }

    /// The state of the rover at `(x, y)` with rock bits `bits` (bit `i`
    /// set: rock `i` is good).
    pub fn state(&self, x: usize, y: usize, bits: usize) -> usize {
        ((y * self.n + x) << self.k()) | bits
    }

    /// The terminal state.
    pub fn exit(&self) -> usize {
        (self.n * self.n) << self.k()
    }

    /// `(x, y, bits)` of a non-terminal state.
    fn decode(&self, s: usize) -> (usize, usize, usize) {
        let cell = s >> self.k();
        (cell % self.n, cell / self.n, s & ((1 << self.k()) - 1))
    }

    /// The probability that `check i` from `(x, y)` reports the truth.
    pub fn accuracy(&self, x: usize, y: usize, i: usize) -> f64 {
        let (rx, ry) = self.rocks[i];
        let d = ((x as f64 - rx as f64).powi(2) + (y as f64 - ry as f64).powi(2)).sqrt();
        let eta = (-d / self.d0).exp2();
        0.5 * (1.0 + eta)
    }

    /// The model's `.pomdp` text.
    pub fn to_pomdp_text(&self) -> String {
        let states = self.states();
        let actions = self.actions();
        let k = self.k();
        let rocks: Vec<String> = self
            .rocks
            .iter()
            .enumerate()
            .map(|(i, (x, y))| format!("rock {} at ({x}, {y})", i + 1))
            .collect();
        let mut out = preamble(
            self,
            &format!(
                "RockSample({n}, {k}) (Smith and Simmons, \"Heuristic search value iteration for\n\
                 POMDPs\", UAI 2004), generated by shared::models::rocksample (orchestrator\n\
                 model rocksample {n} {k}). Cells (x, y), x east, y north; {}.\n\
                 Rover starts at ({}, {}); check accuracy (1 + 2^(-d / {})) / 2.\n\
                 States x<X>y<Y>-<rocks, g good, b bad>, and exit.",
                rocks.join(", "),
                self.start.0,
                self.start.1,
                self.d0,
                n = self.n
            ),
        );
        // The rover at its start cell, every rock configuration.
        out.push_str("start include:");
        for bits in 0..1usize << k {
            out.push(' ');
            out.push_str(&states[self.state(self.start.0, self.start.1, bits)]);
        }
        out.push_str("\n\n# Moves, one single entry per state.\n");
        for a in [NORTH, SOUTH, EAST, WEST] {
            for (s, name) in states.iter().enumerate() {
                for (s_next, p) in self.transition(s, a) {
                    let _ = writeln!(out, "T: {} : {name} : {} {p}", actions[a], states[s_next]);
                }
            }
        }
        // Sampling and checking leave most states as they are: the identity,
        // then the rows of sampling on a good rock overridden.
        out.push_str("\n# Sample and checks: the identity, sampling a good rock makes it bad.\n");
        for action in &actions[SAMPLE..] {
            let _ = writeln!(out, "T: {action}\nidentity");
        }
        for (s, name) in states.iter().enumerate() {
            let row = self.transition(s, SAMPLE);
            if row != [(s, 1.0)] {
                let _ = writeln!(out, "T: sample : {name} : {name} 0");
                for (s_next, p) in row {
                    let _ = writeln!(out, "T: sample : {name} : {} {p}", states[s_next]);
                }
            }
        }
        out.push_str("\n# Observations: none, except after a check.\nO: * : * : none 1\n");
        for (a, action) in actions.iter().enumerate().skip(CHECK) {
            for (s_next, name) in states.iter().enumerate() {
                let mut row = [0.0; 3];
                for (o, p) in self.observation(s_next, a) {
                    row[o] = p;
                }
                let _ = writeln!(
                    out,
                    "O: {action} : {name}\n{} {} {}",
                    row[0], row[1], row[2]
                );
            }
        }
        out.push_str("\n# Rewards (0 where not given).\n");
        for (s, name) in states.iter().enumerate() {
            for (a, action) in actions.iter().enumerate() {
                let r = self.reward(s, a);
                if r != 0.0 {
                    let _ = writeln!(out, "R: {action} : {name} : * : * {r}");
                }
            }
        }
        out
    }
}

impl Definition for RockSample {
    fn states(&self) -> Vec<String> {
        let mut names = Vec::with_capacity(self.exit() + 1);
        for s in 0..self.exit() {
            let (x, y, bits) = self.decode(s);
            let rocks: String = (0..self.k())
                .map(|i| if bits & (1 << i) != 0 { 'g' } else { 'b' })
                .collect();
            names.push(format!("x{x}y{y}-{rocks}"));
        }
        names.push("exit".to_owned());
        names
    }

    fn actions(&self) -> Vec<String> {
        let mut names: Vec<String> = ["north", "south", "east", "west", "sample"]
            .iter()
            .map(|s| (*s).to_owned())
            .collect();
        names.extend((1..=self.k()).map(|i| format!("check{i}")));
        names
    }

    fn observations(&self) -> Vec<String> {
        vec!["none".into(), "good".into(), "bad".into()]
    }

    fn transition(&self, s: usize, a: usize) -> Vec<(usize, f64)> {
        if s == self.exit() {
            return vec![(s, 1.0)];
        }
        let (x, y, bits) = self.decode(s);
        let n = self.n;
        let next = match a {
            NORTH => self.state(x, (y + 1).min(n - 1), bits),
            SOUTH => self.state(x, y.saturating_sub(1), bits),
            EAST if x + 1 == n => self.exit(),
            EAST => self.state(x + 1, y, bits),
            WEST => self.state(x.saturating_sub(1), y, bits),
            SAMPLE => match self.rocks.iter().position(|&r| r == (x, y)) {
                Some(i) => self.state(x, y, bits & !(1 << i)),
                None => s,
            },
            _ => s,
        };
        merge(vec![(next, 1.0)])
    }

    fn observation(&self, s_next: usize, a: usize) -> Vec<(usize, f64)> {
        if a < CHECK || s_next == self.exit() {
            return vec![(NONE, 1.0)];
        }
        let i = a - CHECK;
        let (x, y, bits) = self.decode(s_next);
        let p = self.accuracy(x, y, i);
        let (truth, lie) = if bits & (1 << i) != 0 {
            (GOOD, BAD)
        } else {
            (BAD, GOOD)
        };
        merge(vec![(truth, p), (lie, 1.0 - p)])
    }

    fn reward(&self, s: usize, a: usize) -> f64 {
        if s == self.exit() {
            return 0.0;
        }
        let (x, y, bits) = self.decode(s);
        match a {
            EAST if x + 1 == self.n => 10.0,
            SAMPLE => match self.rocks.iter().position(|&r| r == (x, y)) {
                Some(i) if bits & (1 << i) != 0 => 10.0,
                Some(_) => -10.0,
                None => 0.0,
            },
            _ => 0.0,
        }
    }

    fn gamma(&self) -> f64 {
        0.95
    }

    fn initial_belief(&self) -> Vec<f64> {
        let mut b0 = vec![0.0; self.exit() + 1];
        let configurations = 1usize << self.k();
        for bits in 0..configurations {
            b0[self.state(self.start.0, self.start.1, bits)] = 1.0 / configurations as f64;
        }
        b0
    }

    fn observation_is_action_independent(&self) -> bool {
        self.k() == 0
    }
}
