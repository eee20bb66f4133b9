//! RockSample under Smith and Simmons' rules ([`Rules::Standard`],
//! [`RockSample::standard`], `orchestrator model rocksample N K`), as
//! ZMDP's generators define them (github.com/trey0/zmdp,
//! `src/pomdpModels/gen_RockSample_<n>_<k>`, Perl, by Trey Smith):
//!
//! - States: `x` from 0, then `y`, then the rocks' bits with rock 1 the
//!   most significant (ZMDP's `s<x><y><bits>`, or `r + 2^k (y + n x)` in its
//!   numbered files), then the terminal state (ZMDP's `st`), here `exit`.
//! - Actions, in ZMDP's order: `north` (`y + 1`), `east`, `south`, `west`,
//!   `check1`..`checkk` (ZMDP's `ac0`..), `sample` (ZMDP's `as`): [`NORTH`],
//!   [`EAST`], [`SOUTH`], [`WEST`], [`CHECK`] + i, [`sample`].
//! - A move east off the grid: [`EXIT_REWARD`] and to `exit`. Any other
//!   move off the grid, and `sample` where there is no rock, are illegal:
//!   [`ILLEGAL_PENALTY`] and to `exit` (ZMDP's `$ILLEGAL_RESULT`). `sample`
//!   on a rock: [`GOOD_ROCK_REWARD`] if good, [`BAD_ROCK_PENALTY`] if bad,
//!   and the rock becomes bad. Checks leave the state as it is; every
//!   other action costs nothing.
//! - Observations `good`, `bad` (ZMDP's `ogood`, `obad`): after `check i`
//!   in a cell at distance `d` from rock `i`, `good` with probability
//!   `η · [rock i good] + (1 − η) / 2` (ZMDP's `$chance_positive`), `η` the
//!   instance's [`super::SensorLaw`]; after any other action, and in
//!   `exit`, `good` (ZMDP's `$DEFAULT_OBSERVATION`).
//! - `exit` is absorbing with reward 0 under every action. ZMDP's files
//!   carry `# E: st` as a comment, and ZMDP's reader marks every absorbing
//!   zero-reward state terminal (`CassandraModel::checkForTerminalStates`);
//!   here it is an `E: exit` line, so an episode ends there.
//! - `γ = 0.95`; `b_0` uniform over the rocks at the start cell.
//!
//! ZMDP prints probabilities with six decimals (`%f`); this text writes
//! them exactly (shortest round trip), so the two files differ by at most
//! 5e-7 an entry.

use std::fmt::Write as _;

use super::super::definition::{Definition, merge, preamble};
use super::{RockSample, Rules, rock_list, write_rewards, write_transitions};

/// Action "move north" (`y + 1`).
pub const NORTH: usize = 0;
/// Action "move east" (`x + 1`; off the grid: exit).
pub const EAST: usize = 1;
/// Action "move south" (`y - 1`).
pub const SOUTH: usize = 2;
/// Action "move west" (`x - 1`).
pub const WEST: usize = 3;
/// Action "check rock `i + 1`" is `CHECK + i`.
pub const CHECK: usize = 4;
/// Observation "the checked rock looks good" (and every other action's).
pub const GOOD: usize = 0;
/// Observation "the checked rock looks bad".
pub const BAD: usize = 1;
/// Moving east off the grid (ZMDP's `$TERMINAL_REWARD`).
pub const EXIT_REWARD: f64 = 10.0;
/// An illegal move or a sample with no rock (ZMDP's `$ILLEGAL_PENALTY`).
pub const ILLEGAL_PENALTY: f64 = -100.0;
/// Sampling a good rock (ZMDP's `$SAMPLE_GOOD_REWARD`).
pub const GOOD_ROCK_REWARD: f64 = 10.0;
/// Sampling a bad rock (ZMDP's `$SAMPLE_BAD_PENALTY`).
pub const BAD_ROCK_PENALTY: f64 = -10.0;

/// Action "sample the rock here" of a model with `k` rocks: the last one.
pub const fn sample(k: usize) -> usize {
    CHECK + k
}

/// What `a` does in `s` (not `exit`): the reward and the next state
/// (ZMDP's `move` and `sample`; checks stay, reward 0).
fn step(rs: &RockSample, s: usize, a: usize) -> (f64, usize) {
    debug_assert_eq!(rs.rules, Rules::Standard);
    let (x, y, good) = rs.decode(s);
    let n = rs.n;
    let moved = match a {
        NORTH => Some((x, y + 1)),
        EAST => Some((x + 1, y)),
        SOUTH => y.checked_sub(1).map(|y| (x, y)),
        WEST => x.checked_sub(1).map(|x| (x, y)),
        _ => None,
    };
    if a <= WEST {
        return match moved {
            Some((x, _)) if x >= n => (EXIT_REWARD, rs.exit()),
            Some((x, y)) if y < n => (0.0, rs.state(x, y, good)),
            _ => (ILLEGAL_PENALTY, rs.exit()),
        };
    }
    if a == sample(rs.k()) {
        return match rs.rock_at(x, y) {
            None => (ILLEGAL_PENALTY, rs.exit()),
            Some(i) => {
                let reward = if rs.rock_is_good(s, i) {
                    GOOD_ROCK_REWARD
                } else {
                    BAD_ROCK_PENALTY
                };
                (reward, rs.state(x, y, good & !(1 << i)))
            }
        };
    }
    (0.0, s)
}

/// `T(s, a, ·)` under these rules.
pub(super) fn transition(rs: &RockSample, s: usize, a: usize) -> Vec<(usize, f64)> {
    if s == rs.exit() {
        return vec![(s, 1.0)];
    }
    merge(vec![(step(rs, s, a).1, 1.0)])
}

/// `R(s, a)` under these rules.
pub(super) fn reward(rs: &RockSample, s: usize, a: usize) -> f64 {
    if s == rs.exit() {
        return 0.0;
    }
    step(rs, s, a).0
}

/// `O(s', a, ·)` under these rules.
pub(super) fn observation(rs: &RockSample, s_next: usize, a: usize) -> Vec<(usize, f64)> {
    if s_next == rs.exit() || !(CHECK..sample(rs.k())).contains(&a) {
        return vec![(GOOD, 1.0)];
    }
    let i = a - CHECK;
    let (x, y, _) = rs.decode(s_next);
    let eta = rs.efficiency(x, y, i);
    let good = if rs.rock_is_good(s_next, i) { 1.0 } else { 0.0 };
    let p_good = eta * good + (1.0 - eta) * 0.5;
    merge(vec![(GOOD, p_good), (BAD, 1.0 - p_good)])
}

/// The model's `.pomdp` text.
pub(super) fn text(rs: &RockSample) -> String {
    let states = rs.states();
    let actions = rs.actions();
    let k = rs.k();
    let mut out = preamble(
        rs,
        &format!(
            "RockSample({n}, {k}) of Smith and Simmons (\"Heuristic search value iteration for\n\
             POMDPs\", UAI 2004) as ZMDP's generator gen_RockSample_{n}_{k} defines it\n\
             (github.com/trey0/zmdp, src/pomdpModels), generated by\n\
             shared::models::rocksample::standard (orchestrator model rocksample {n} {k}).\n\
             Cells (x, y), x east, y north; the rover starts at ({1}, {2}).\n\
             Rocks: {0}.\n\
             check<i> reads good with probability eta [rock i good] + (1 - eta) / 2,\n\
             eta = {3}, d the distance to rock i; every other action reads good.\n\
             East off the grid: +10, to exit. Off the grid otherwise, or sample with\n\
             no rock here: -100, to exit. Sample a rock: +10 good, -10 bad; it becomes bad.\n\
             States x<X>y<Y>-<rocks 1..k, g good, b bad>, and exit (terminal); states,\n\
             actions and observations in ZMDP's order (its amn ame ams amw ac0.. as).",
            rock_list(rs),
            rs.start.0,
            rs.start.1,
            rs.law,
            n = rs.n
        ),
    );
    out.push_str("start include:");
    let mut start: Vec<usize> = (0..1usize << k)
        .map(|good| rs.state(rs.start.0, rs.start.1, good))
        .collect();
    start.sort_unstable();
    for s in start {
        out.push(' ');
        out.push_str(&states[s]);
    }
    out.push_str("\n\n# The terminal state: absorbing, reward 0.\nE: exit\n");
    out.push_str("\n# Moves and sample, one single entry per state.\n");
    write_transitions(
        &mut out,
        &states,
        &actions,
        &[NORTH, EAST, SOUTH, WEST, sample(k)],
        |s, a| transition(rs, s, a),
    );
    out.push_str("\n# Checks leave the state as it is.\n");
    for action in &actions[CHECK..sample(k)] {
        let _ = writeln!(out, "T: {action}\nidentity");
    }
    out.push_str("\n# Observations: good, except after a check.\nO: * : * : good 1\n");
    for (a, action) in actions.iter().enumerate().take(sample(k)).skip(CHECK) {
        for (s_next, name) in states.iter().enumerate().take(rs.exit()) {
            let mut row = [0.0; 2];
            for (o, p) in observation(rs, s_next, a) {
                row[o] = p;
            }
            let _ = writeln!(out, "O: {action} : {name}\n{} {}", row[GOOD], row[BAD]);
        }
    }
    write_rewards(&mut out, &states, &actions, |s, a| reward(rs, s, a));
    out
}
