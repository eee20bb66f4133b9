//! RockSample(n, k) (Smith and Simmons 2004) under two sets of rules:
//!
//! - [`Rules::Standard`] ([`RockSample::standard`]): Smith and Simmons'
//!   instances as ZMDP's generators define them (`gen_RockSample_4_4`,
//!   `_5_5`, `_5_7`, `_7_8`, `_10_10` in `src/pomdpModels/` of
//!   github.com/trey0/zmdp): the published sizes only ([`PUBLISHED`]), their
//!   rock cells and start cells, their numbering of states, actions and
//!   observations, and their rules ([`standard`]). These are the models the
//!   published values (HSVI, HSVI2, SARSOP) are for.
//! - [`Rules::Own`] ([`RockSample::own`]): this project's earlier variant,
//!   any size, other rules ([`own`]); its values are not comparable with
//!   the literature.
//!
//! Both write their `.pomdp` text (`to_pomdp_text`) and are a
//! [`Definition`], so the same model is also built directly.

use super::definition::Definition;

pub mod own;
pub mod standard;
#[cfg(test)]
mod tests;

/// Most rocks (the states double with each).
pub const MAX_ROCKS: usize = 16;
/// Largest side of the grid.
pub const MAX_SIDE: usize = 32;

/// The sizes `(n, k)` of Smith and Simmons' instances that ZMDP generates
/// (HSVI, UAI 2004: (4,4), (5,5), (5,7), (7,8); SARSOP, RSS 2008, adds
/// (10,10)).
pub const PUBLISHED: [(usize, usize); 5] = [(4, 4), (5, 5), (5, 7), (7, 8), (10, 10)];

/// Which rules a [`RockSample`] follows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Rules {
    /// Smith and Simmons' (ZMDP's generators), see [`standard`].
    Standard,
    /// This project's own variant, see [`own`].
    Own,
}

/// How a check's efficiency `η` falls with the distance `d` to the rock; a
/// check is right with probability `(1 + η) / 2`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SensorLaw {
    /// `η = e^(-d)` (ZMDP's `gen_RockSample_4_4`: `exp(-$d)`).
    Exp,
    /// `η = 2^(-d / d0)`, `d0` the half-efficiency distance (ZMDP's other
    /// generators: `exp(-$d*log(2)/$SENSOR_HALF_EFF_DISTANCE)`).
    HalfEfficiency(f64),
}

impl SensorLaw {
    /// `η` at distance `d`, computed as ZMDP's generators compute it
    /// (`exp(-$d)`, `exp(-$d*log(2)/$SENSOR_HALF_EFF_DISTANCE)`).
    pub fn efficiency(self, d: f64) -> f64 {
        match self {
            SensorLaw::Exp => (-d).exp(),
            SensorLaw::HalfEfficiency(d0) => (-d * std::f64::consts::LN_2 / d0).exp(),
        }
    }
}

impl std::fmt::Display for SensorLaw {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SensorLaw::Exp => write!(f, "exp(-d)"),
            SensorLaw::HalfEfficiency(d0) => write!(f, "2^(-d / {d0})"),
        }
    }
}

/// # RockSample(n, k)
///
/// A rover on an `n × n` grid (cells `(x, y)`, `x` growing east, `y`
/// north) knows the cells of `k` rocks but not which are good. A state is
/// the rover's cell and one good/bad bit per rock, plus a terminal state
/// `exit`: `n² · 2^k + 1` states (RockSample(7,8): 12545). Moving east off
/// the grid exits with +10; sampling a rock earns +10 if it is good, -10 if
/// bad, and leaves it bad; `check i` reports on rock `i` with a noise that
/// grows with the distance ([`SensorLaw`]); `γ = 0.95`; `b_0` is the rover
/// at its start cell, each rock good with probability 1/2 independently.
/// What the rules leave open (moves into the border, sampling where there
/// is no rock, the observations) is [`Rules`]' choice: see [`standard`]
/// and [`own`].
///
/// ## Reference
///
/// T. Smith, R. Simmons, "Heuristic search value iteration for POMDPs",
/// *UAI* 2004; the instances as ZMDP's generators (github.com/trey0/zmdp,
/// `src/pomdpModels/gen_RockSample_*`) write them.
#[derive(Clone, Debug, PartialEq)]
pub struct RockSample {
    /// The side of the grid.
    pub n: usize,
    /// The rocks' cells `(x, y)`, rock 1 first.
    pub rocks: Vec<(usize, usize)>,
    /// The rover's start cell.
    pub start: (usize, usize),
    /// The checks' efficiency law.
    pub law: SensorLaw,
    /// The rules.
    pub rules: Rules,
}

impl RockSample {
    /// Smith and Simmons' RockSample(n, k), as ZMDP's generator
    /// `gen_RockSample_<n>_<k>` defines it:
    ///
    /// | (n, k) | start | rocks 1..k | `η` |
    /// | --- | --- | --- | --- |
    /// | (4, 4) | (0, 2) | (3,1) (2,1) (1,3) (1,0) | `e^(-d)` |
    /// | (5, 5) | (0, 2) | (2,4) (0,4) (3,3) (2,2) (4,1) | `2^(-d/4)` |
    /// | (5, 7) | (0, 2) | (1,0) (2,1) (1,2) (2,2) (4,2) (0,3) (3,4) | `2^(-d/20)` |
    /// | (7, 8) | (0, 3) | (2,0) (0,1) (3,1) (6,3) (2,4) (3,4) (5,5) (1,6) | `2^(-d/20)` |
    /// | (10, 10) | (0, 5) | (0,3) (0,7) (1,8) (3,3) (3,8) (4,3) (5,8) (6,1) (9,3) (9,9) | `2^(-d/20)` |
    ///
    /// # Errors
    ///
    /// Any other size: the error names the published ones ([`PUBLISHED`]).
    pub fn standard(n: usize, k: usize) -> Result<Self, String> {
        let (start, rocks, law): (_, &[(usize, usize)], _) = match (n, k) {
            (4, 4) => ((0, 2), &[(3, 1), (2, 1), (1, 3), (1, 0)], SensorLaw::Exp),
            (5, 5) => (
                (0, 2),
                &[(2, 4), (0, 4), (3, 3), (2, 2), (4, 1)],
                SensorLaw::HalfEfficiency(4.0),
            ),
            (5, 7) => (
                (0, 2),
                &[(1, 0), (2, 1), (1, 2), (2, 2), (4, 2), (0, 3), (3, 4)],
                SensorLaw::HalfEfficiency(20.0),
            ),
            (7, 8) => (
                (0, 3),
                &[
                    (2, 0),
                    (0, 1),
                    (3, 1),
                    (6, 3),
                    (2, 4),
                    (3, 4),
                    (5, 5),
                    (1, 6),
                ],
                SensorLaw::HalfEfficiency(20.0),
            ),
            (10, 10) => (
                (0, 5),
                &[
                    (0, 3),
                    (0, 7),
                    (1, 8),
                    (3, 3),
                    (3, 8),
                    (4, 3),
                    (5, 8),
                    (6, 1),
                    (9, 3),
                    (9, 9),
                ],
                SensorLaw::HalfEfficiency(20.0),
            ),
            _ => {
                let sizes: Vec<String> = PUBLISHED
                    .iter()
                    .map(|(n, k)| format!("({n},{k})"))
                    .collect();
                return Err(format!(
                    "RockSample({n},{k}) is not one of Smith and Simmons' instances: they are {}",
                    sizes.join(", ")
                ));
            }
        };
        Ok(RockSample {
            n,
            rocks: rocks.to_vec(),
            start,
            law,
            rules: Rules::Standard,
        })
    }

    /// This project's own RockSample(n, k), any size ([`own`]'s rules,
    /// `η = 2^(-d / 20)`): for (4, 4) the rocks at (3,1), (2,1), (1,3),
    /// (1,0) and the rover at (0,2); for (7, 8) the rocks at (2,0), (0,1),
    /// (3,1), (6,3), (2,4), (3,4), (5,5), (1,6) and the rover at (0,3) (the
    /// standard instances' cells); otherwise the rover at `(0, n / 2)` and
    /// the rocks on the first `k` cells of a fixed walk over the grid (cell
    /// `i · 7 + 3` modulo `n²`, skipping the start and cells taken).
    ///
    /// # Errors
    ///
    /// `n` outside `1..=MAX_SIDE`, `k` over [`MAX_ROCKS`] or over the cells
    /// other than the start.
    pub fn own(n: usize, k: usize) -> Result<Self, String> {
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
            (4, 4) | (7, 8) => {
                let standard = Self::standard(n, k)?;
                (standard.rocks, standard.start)
            }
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
            law: SensorLaw::HalfEfficiency(20.0),
            rules: Rules::Own,
        })
    }

    /// The number of rocks.
    pub fn k(&self) -> usize {
        self.rocks.len()
    }

    /// The state of the rover at `(x, y)` with rocks `good` (bit `i` set:
    /// rock `i + 1` is good), in the rules' numbering: [`standard`] counts
    /// `x`, then `y`, then the rocks with rock 1 the most significant bit
    /// (ZMDP's); [`own`] counts `x` fastest and gives rock `i + 1` bit `i`.
    pub fn state(&self, x: usize, y: usize, good: usize) -> usize {
        let k = self.k();
        match self.rules {
            Rules::Standard => ((x * self.n + y) << k) | reverse_bits(good, k),
            Rules::Own => ((y * self.n + x) << k) | good,
        }
    }

    /// The terminal state (the last one under both rules).
    pub fn exit(&self) -> usize {
        (self.n * self.n) << self.k()
    }

    /// `(x, y, good)` of a state other than [`RockSample::exit`] (`good` as
    /// in [`RockSample::state`]).
    pub fn decode(&self, s: usize) -> (usize, usize, usize) {
        let k = self.k();
        let (cell, bits) = (s >> k, s & ((1 << k) - 1));
        match self.rules {
            Rules::Standard => (cell / self.n, cell % self.n, reverse_bits(bits, k)),
            Rules::Own => (cell % self.n, cell / self.n, bits),
        }
    }

    /// Whether rock `i` (from 0) is good in state `s` (false in `exit`).
    pub fn rock_is_good(&self, s: usize, i: usize) -> bool {
        s != self.exit() && self.decode(s).2 & (1 << i) != 0
    }

    /// The rock at `(x, y)`, if any.
    pub fn rock_at(&self, x: usize, y: usize) -> Option<usize> {
        self.rocks.iter().position(|&r| r == (x, y))
    }

    /// The efficiency `η` of checking rock `i` from `(x, y)` (the
    /// model's [`SensorLaw`] at the Euclidean distance).
    pub fn efficiency(&self, x: usize, y: usize, i: usize) -> f64 {
        let (rx, ry) = self.rocks[i];
        let d = ((x as f64 - rx as f64).powi(2) + (y as f64 - ry as f64).powi(2)).sqrt();
        match (self.rules, self.law) {
            // The own variant has always computed 2^(-d / d0) this way; the
            // same law to an ulp, kept so that its text stays as it was.
            (Rules::Own, SensorLaw::HalfEfficiency(d0)) => (-d / d0).exp2(),
            _ => self.law.efficiency(d),
        }
    }

    /// The probability that `check i` from `(x, y)` reports the truth,
    /// `(1 + η) / 2`.
    pub fn accuracy(&self, x: usize, y: usize, i: usize) -> f64 {
        0.5 * (1.0 + self.efficiency(x, y, i))
    }

    /// The model's `.pomdp` text (deterministic).
    pub fn to_pomdp_text(&self) -> String {
        match self.rules {
            Rules::Standard => standard::text(self),
            Rules::Own => own::text(self),
        }
    }
}

/// The rocks for a file's header: "rock 1 at (x, y), rock 2 at ...".
fn rock_list(rs: &RockSample) -> String {
    let rocks: Vec<String> = rs
        .rocks
        .iter()
        .enumerate()
        .map(|(i, (x, y))| format!("rock {} at ({x}, {y})", i + 1))
        .collect();
    rocks.join(", ")
}

/// A `.pomdp` text's transitions of `moves`: a `T:` line for every state
/// and successor of `transition(s, a)` (one single entry each).
fn write_transitions(
    out: &mut String,
    states: &[String],
    actions: &[String],
    moves: &[usize],
    transition: impl Fn(usize, usize) -> Vec<(usize, f64)>,
) {
    use std::fmt::Write as _;
    for &a in moves {
        for (s, name) in states.iter().enumerate() {
            for (s_next, p) in transition(s, a) {
                let _ = writeln!(out, "T: {} : {name} : {} {p}", actions[a], states[s_next]);
            }
        }
    }
}

/// A `.pomdp` text's rewards: an `R:` line for every state and action of
/// non-zero `reward(s, a)`, after a comment line.
fn write_rewards(
    out: &mut String,
    states: &[String],
    actions: &[String],
    reward: impl Fn(usize, usize) -> f64,
) {
    use std::fmt::Write as _;
    out.push_str("\n# Rewards (0 where not given).\n");
    for (s, name) in states.iter().enumerate() {
        for (a, action) in actions.iter().enumerate() {
            let r = reward(s, a);
            if r != 0.0 {
                let _ = writeln!(out, "R: {action} : {name} : * : * {r}");
            }
        }
    }
}

/// The `k` low bits of `bits` in reverse order (bit `i` to bit `k - 1 - i`).
fn reverse_bits(bits: usize, k: usize) -> usize {
    (0..k)
        .filter(|i| bits & (1 << i) != 0)
        .fold(0, |r, i| r | (1 << (k - 1 - i)))
}

impl Definition for RockSample {
    fn states(&self) -> Vec<String> {
        let mut names = Vec::with_capacity(self.exit() + 1);
        for s in 0..self.exit() {
            let (x, y, good) = self.decode(s);
            let rocks: String = (0..self.k())
                .map(|i| if good & (1 << i) != 0 { 'g' } else { 'b' })
                .collect();
            names.push(format!("x{x}y{y}-{rocks}"));
        }
        names.push("exit".to_owned());
        names
    }

    fn actions(&self) -> Vec<String> {
        let checks = (1..=self.k()).map(|i| format!("check{i}"));
        let names: Vec<String> = match self.rules {
            Rules::Standard => ["north", "east", "south", "west"]
                .iter()
                .map(|s| (*s).to_owned())
                .chain(checks)
                .chain(["sample".to_owned()])
                .collect(),
            Rules::Own => ["north", "south", "east", "west", "sample"]
                .iter()
                .map(|s| (*s).to_owned())
                .chain(checks)
                .collect(),
        };
        names
    }

    fn observations(&self) -> Vec<String> {
        match self.rules {
            Rules::Standard => vec!["good".into(), "bad".into()],
            Rules::Own => vec!["none".into(), "good".into(), "bad".into()],
        }
    }

    fn transition(&self, s: usize, a: usize) -> Vec<(usize, f64)> {
        match self.rules {
            Rules::Standard => standard::transition(self, s, a),
            Rules::Own => own::transition(self, s, a),
        }
    }

    fn observation(&self, s_next: usize, a: usize) -> Vec<(usize, f64)> {
        match self.rules {
            Rules::Standard => standard::observation(self, s_next, a),
            Rules::Own => own::observation(self, s_next, a),
        }
    }

    fn reward(&self, s: usize, a: usize) -> f64 {
        match self.rules {
            Rules::Standard => standard::reward(self, s, a),
            Rules::Own => own::reward(self, s, a),
        }
    }

    fn gamma(&self) -> f64 {
        0.95
    }

    fn initial_belief(&self) -> Vec<f64> {
        let mut b0 = vec![0.0; self.exit() + 1];
        let configurations = 1usize << self.k();
        for good in 0..configurations {
            b0[self.state(self.start.0, self.start.1, good)] = 1.0 / configurations as f64;
        }
        b0
    }

    fn observation_is_action_independent(&self) -> bool {
        self.k() == 0
    }

    fn terminal_states(&self) -> Vec<usize> {
        match self.rules {
            Rules::Standard => vec![self.exit()],
            Rules::Own => Vec::new(),
        }
    }
}
