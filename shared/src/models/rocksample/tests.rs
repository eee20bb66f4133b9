//! Smith and Simmons' RockSample instances against their published
//! definition, written out here independently of the generator: the sizes
//! of the SARSOP paper's table, ZMDP's numbering of the states
//! (`r + 2^k (y + n x)`, rock 1 the most significant bit of `r`), and
//! entries of ZMDP's generated files (`gen_RockSample_<n>_<k>` of
//! github.com/trey0/zmdp, run with Perl; its six printed decimals are the
//! tolerance).

use super::standard::{BAD, CHECK, EAST, GOOD, NORTH, SOUTH, WEST, sample};
use super::*;
use crate::models::definition::build;
use crate::models::tests::text_reads_to_the_built_model;

/// ZMDP's number of the state at `(x, y)` with rock bits `r` (its
/// `state_to_string` with `$AS_NUMBERS`; rock 1 is `r`'s highest bit).
fn zmdp(n: usize, k: usize, x: usize, y: usize, r: usize) -> usize {
    r + (1 << k) * (y + n * x)
}

/// ZMDP prints `%f`: six decimals.
fn close(got: f64, want: f64) -> bool {
    (got - want).abs() <= 5e-7
}

#[test]
fn the_published_sizes_and_only_those() {
    // |S| = n² 2^k + 1, |A| = k + 5, |O| = 2: the sizes issue 26 quotes from
    // the SARSOP paper's table (Kurniawati, Hsu and Lee, RSS 2008).
    for ((n, k), sizes) in PUBLISHED.into_iter().zip([
        (257, 9, 2),
        (801, 10, 2),
        (3201, 12, 2),
        (12545, 13, 2),
        (102401, 15, 2),
    ]) {
        let rs = RockSample::standard(n, k).unwrap();
        let got = (
            rs.states().len(),
            rs.actions().len(),
            rs.observations().len(),
        );
        assert_eq!(got, sizes, "RockSample({n},{k})");
        assert_eq!(rs.terminal_states(), [sizes.0 - 1]);
    }
    let err = RockSample::standard(4, 3).unwrap_err();
    assert_eq!(
        err,
        "RockSample(4,3) is not one of Smith and Simmons' instances: they are (4,4), (5,5), (5,7), (7,8), (10,10)"
    );
    assert!(RockSample::standard(11, 11).is_err());
}

#[test]
fn rocksample_4_4_is_zmdps() {
    let rs = RockSample::standard(4, 4).unwrap();
    let file = text_reads_to_the_built_model(&rs, &rs.to_pomdp_text());
    let m = &file.pomdp;
    let at = |x, y, r| zmdp(4, 4, x, y, r);
    let exit = 256;
    assert_eq!(file.states[exit], "exit");
    // ZMDP's s021010: the rover at (0, 2), rocks 1 and 3 good.
    let s = at(0, 2, 0b1010);
    assert_eq!(file.states[s], "x0y2-gbgb");
    assert_eq!(
        file.actions,
        [
            "north", "east", "south", "west", "check1", "check2", "check3", "check4", "sample"
        ]
    );
    assert_eq!(file.observations, ["good", "bad"]);
    assert_eq!(m.gamma(), 0.95);
    for r in 0..16 {
        assert_eq!(m.initial_belief()[at(0, 2, r)], 1.0 / 16.0);
    }
    // Moves: north is y + 1; west from x = 0 is illegal: -100 and out.
    assert_eq!(m.transition(s, NORTH, at(0, 3, 0b1010)), 1.0);
    assert_eq!(m.transition(s, EAST, at(1, 2, 0b1010)), 1.0);
    assert_eq!(m.transition(s, SOUTH, at(0, 1, 0b1010)), 1.0);
    assert_eq!(
        (m.transition(s, WEST, exit), m.reward(s, WEST)),
        (1.0, -100.0)
    );
    assert_eq!(m.reward(s, NORTH), 0.0);
    let top = at(2, 3, 0b0110);
    assert_eq!(
        (m.transition(top, NORTH, exit), m.reward(top, NORTH)),
        (1.0, -100.0)
    );
    let bottom = at(1, 0, 0);
    assert_eq!(
        (m.transition(bottom, SOUTH, exit), m.reward(bottom, SOUTH)),
        (1.0, -100.0)
    );
    // East off the grid: +10 and out.
    let east = at(3, 1, 0b1000);
    assert_eq!(
        (m.transition(east, EAST, exit), m.reward(east, EAST)),
        (1.0, 10.0)
    );
    // Sample: with no rock here, -100 and out; rock 1 at (3, 1), good: +10
    // and it becomes bad; rock 4 at (1, 0), bad: -10 and nothing changes.
    let sample = sample(4);
    assert_eq!(sample, 8);
    assert_eq!(
        (m.transition(s, sample, exit), m.reward(s, sample)),
        (1.0, -100.0)
    );
    assert_eq!(m.transition(east, sample, at(3, 1, 0)), 1.0);
    assert_eq!(m.reward(east, sample), 10.0);
    assert_eq!(m.transition(bottom, sample, bottom), 1.0);
    assert_eq!(m.reward(bottom, sample), -10.0);
    // Checks stay and cost nothing.
    for i in 0..4 {
        assert_eq!(m.transition(s, CHECK + i, s), 1.0);
        assert_eq!(m.reward(s, CHECK + i), 0.0);
    }
    // ZMDP's "O: ac<i> : s021010 : ogood": e^(-d), d = √10, √5, √2, √5.
    for (i, want) in [0.521165, 0.446561, 0.621558, 0.446561]
        .into_iter()
        .enumerate()
    {
        let got = m.observation(s, CHECK + i, GOOD);
        assert!(close(got, want), "check{}: {got}", i + 1);
        assert!(close(m.observation(s, CHECK + i, BAD), 1.0 - want));
    }
    // On the rock the check is exact; after other actions, `good`.
    assert_eq!(m.observation(east, CHECK, GOOD), 1.0);
    assert_eq!(m.observation(at(3, 1, 0), CHECK, BAD), 1.0);
    for a in [NORTH, EAST, SOUTH, WEST, sample] {
        assert_eq!(m.observation(s, a, GOOD), 1.0);
    }
    // The exit: absorbing, reward 0, reads good, and terminal (E: exit).
    for a in 0..9 {
        assert_eq!(m.transition(exit, a, exit), 1.0);
        assert_eq!(m.reward(exit, a), 0.0);
        assert_eq!(m.observation(exit, a, GOOD), 1.0);
    }
    assert!(file.terminal[exit]);
    assert_eq!(file.terminal.iter().filter(|&&t| t).count(), 1);
}

#[test]
fn rocksample_5_5_is_zmdps() {
    let rs = RockSample::standard(5, 5).unwrap();
    let m = text_reads_to_the_built_model(&rs, &rs.to_pomdp_text()).pomdp;
    // ZMDP's s0210110: the rover at (0, 2), rocks 1, 3 and 4 good; checking
    // rock 4 at (2, 2) (d = 2, η = 2^(-2/4)) and rock 5 at (4, 1) (bad,
    // d = √17).
    let s = zmdp(5, 5, 0, 2, 0b10110);
    assert_eq!(rs.states()[s], "x0y2-gbggb");
    assert!(close(m.observation(s, CHECK + 3, GOOD), 0.853553));
    assert!(close(m.observation(s, CHECK + 4, GOOD), 0.255277));
    assert!(close(m.observation(s, CHECK + 4, BAD), 0.744723));
    // Sample on rock 3 at (3, 3), good: +10, and it becomes bad.
    let on = zmdp(5, 5, 3, 3, 0b00100);
    assert_eq!(m.transition(on, sample(5), zmdp(5, 5, 3, 3, 0)), 1.0);
    assert_eq!(m.reward(on, sample(5)), 10.0);
    assert_eq!(m.initial_belief()[zmdp(5, 5, 0, 2, 31)], 1.0 / 32.0);
}

#[test]
fn rocksample_7_8_and_10_10_are_zmdps() {
    // Built directly (no text; shared/tests/pomdp_file.rs reads (7,8)'s).
    let rs = RockSample::standard(7, 8).unwrap();
    let m = build(&rs);
    // ZMDP's state 848 = 80 + 256 · 3: the rover at (0, 3), rocks 2 and 4
    // good. "O: 4 : 848 : 0 0.058733" (rock 1 at (2, 0), bad, d = √13),
    // "O: 5 : 848 : 0 0.966516" (rock 2 at (0, 1), d = 2), "O: 7 : 848 :
    // 0 0.906126" (rock 4 at (6, 3), d = 6), η = 2^(-d/20).
    let s = zmdp(7, 8, 0, 3, 80);
    assert_eq!(s, 848);
    for (i, want) in [(0, 0.058733), (1, 0.966516), (3, 0.906126)] {
        let got = m.observation(s, CHECK + i, GOOD);
        assert!(close(got, want), "check{}: {got}", i + 1);
    }
    assert_eq!(m.initial_belief()[s], 1.0 / 256.0);
    assert_eq!(m.transition(zmdp(7, 8, 6, 3, 0), EAST, 12544), 1.0);

    let rs = RockSample::standard(10, 10).unwrap();
    assert_eq!(rs.start, (0, 5));
    // ZMDP's 5633 = 513 + 1024 · 5: the rover at (0, 5), rocks 1 and 10
    // good. Its rows: T: 0 : 5633 : 6657, T: 1 : 5633 : 15873, T: 2 : 5633 :
    // 4609, west and sample -100 to 102400; O: 4 : 5633 : 0 0.966516 (rock 1
    // at (0, 3), d = 2), O: 7 : 5633 : 0 0.058733 (rock 4 at (3, 3), bad,
    // d = √13), O: 13 : 5633 : 0 0.855410 (rock 10 at (9, 9), d = √97).
    let s = zmdp(10, 10, 0, 5, 513);
    assert_eq!(s, 5633);
    let row = |a| rs.transition(s, a);
    assert_eq!(row(NORTH), [(6657, 1.0)]);
    assert_eq!(row(EAST), [(15873, 1.0)]);
    assert_eq!(row(SOUTH), [(4609, 1.0)]);
    assert_eq!(row(WEST), [(102400, 1.0)]);
    assert_eq!(row(sample(10)), [(102400, 1.0)]);
    assert_eq!(
        (rs.reward(s, WEST), rs.reward(s, sample(10))),
        (-100.0, -100.0)
    );
    let good = |a: usize| rs.observation(s, a)[0];
    assert_eq!(good(CHECK).0, GOOD);
    for (a, want) in [(4, 0.966516), (7, 0.058733), (13, 0.855410)] {
        assert!(close(good(a).1, want), "action {a}: {:?}", good(a));
    }
}
