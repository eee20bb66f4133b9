//! Regression pins: values taken from this code's own output, not from an
//! independent source. They guard against unintended changes (a refactor,
//! a faster kernel) and must only change in a commit that says why.

#![allow(clippy::unwrap_used)]

use rand::RngExt;
use shared::belief::Belief;
use shared::grid::{Action, GridWorld};
use shared::rng::{ChaCha8Rng, Stream, stream_rng, uniform01};
use shared::scenario::Scenario;
use shared::select::{Candidate, Selection, greedy_select, lazy_greedy_select};
use shared::source::Source;

/// 64-bit FNV-1a over little-endian words.
struct Digest(u64);

impl Digest {
    fn new() -> Self {
        Digest(0xcbf2_9ce4_8422_2325)
    }

    fn word(&mut self, x: u64) {
        for byte in x.to_le_bytes() {
            self.0 ^= u64::from(byte);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }

    /// The chosen indices in pick order and the bits of `f`.
    fn selection(&mut self, s: &Selection) {
        self.word(s.chosen.len() as u64);
        for &j in &s.chosen {
            self.word(j as u64);
        }
        self.word(s.mutual_information.to_bits());
    }
}

fn candidates<'a>(sources: &'a [Source], costs: &[f64]) -> Vec<Candidate<'a>> {
    sources
        .iter()
        .zip(costs)
        .map(|(source, &cost)| Candidate { source, cost })
        .collect()
}

/// A random source: 1 to 5 readings over `n` states, some zero entries, some
/// repeated columns.
fn random_source(r: &mut ChaCha8Rng, n: usize) -> Source {
    let m = r.random_range(1..=5usize);
    let mut columns: Vec<Vec<f64>> = Vec::new();
    for s in 0..n {
        if s > 0 && r.random_range(0..3) == 0 {
            let copy = columns[r.random_range(0..s)].clone();
            columns.push(copy);
            continue;
        }
        let mut c: Vec<f64> = (0..m)
            .map(|_| {
                if r.random_range(0..3) == 0 {
                    0.0
                } else {
                    r.random_range(0.05..1.0)
                }
            })
            .collect();
        if c.iter().all(|&x| x == 0.0) {
            c[0] = 1.0;
        }
        let total: f64 = c.iter().sum();
        columns.push(c.iter().map(|x| x / total).collect());
    }
    Source::from_fn(m, n, |o, s| columns[s][o]).unwrap()
}

/// The digest of 4,840 greedy and lazy greedy selections from fixed seeds:
/// 12 episodes of 40 steps of the paper's scenario (random actions, the
/// robot's own reading, then budgets 1, 2, 3 with unit costs and budget 2.5
/// with costs 0.5 to 2 and `β = 0.5`; the belief folds in greedy-2's
/// readings), and 1,000 random instances (1 to 7 states, 0 to 8 sources,
/// random costs, budget and `β`).
fn selection_digest() -> (u64, usize) {
    let mut digest = Digest::new();
    let mut count = 0;
    let mut record = |digest: &mut Digest, s: &Selection| {
        digest.selection(s);
        count += 1;
    };
    let world = GridWorld::new(&Scenario::paper()).unwrap();
    let dear: Vec<f64> = (0..12).map(|k| 0.5 + 0.5 * (k % 4) as f64).collect();
    for episode in 0..12 {
        let mut r = stream_rng(2019, Stream::Test, 1, episode, 0);
        let mut b = Belief::initial(world.pomdp());
        let mut cell = world.start();
        for t in 0..40 {
            let action = Action::ALL[r.random_range(0..5)];
            cell = world.sample_motion(cell, action, uniform01(&mut r));
            let o = world.sample_robot_reading(cell, uniform01(&mut r));
            b.update(world.pomdp(), action.index(), o).unwrap();
            let sources = world.uav_sources_at(t);
            let unit = candidates(&sources, &[1.0; 12]);
            let mut fold = Vec::new();
            for budget in [1.0, 2.0, 3.0] {
                let g = greedy_select(b.as_slice(), &unit, budget, 1.0).unwrap();
                let l = lazy_greedy_select(b.as_slice(), &unit, budget, 1.0).unwrap();
                record(&mut digest, &g);
                record(&mut digest, &l);
                if budget == 2.0 {
                    fold = g.chosen;
                }
            }
            let costed = candidates(&sources, &dear);
            record(
                &mut digest,
                &greedy_select(b.as_slice(), &costed, 2.5, 0.5).unwrap(),
            );
            record(
                &mut digest,
                &lazy_greedy_select(b.as_slice(), &costed, 2.5, 0.5).unwrap(),
            );
            for &i in &fold {
                let reading = sources[i].reading_for_uniform(cell, uniform01(&mut r));
                b.fold_likelihood(sources[i].likelihood(reading)).unwrap();
            }
        }
    }
    for seed in 0..500 {
        let mut r = stream_rng(2019, Stream::Test, 2, seed, 0);
        let n_states = r.random_range(1..=7);
        let mut b: Vec<f64> = (0..n_states).map(|_| r.random_range(0.0..1.0)).collect();
        let total: f64 = b.iter().sum();
        b.iter_mut().for_each(|x| *x /= total);
        let n = (seed % 9) as usize;
        let sources: Vec<Source> = (0..n).map(|_| random_source(&mut r, n_states)).collect();
        let costs: Vec<f64> = (0..n).map(|_| r.random_range(0.2..2.0)).collect();
        let budget = r.random_range(0.0..4.0);
        let beta = [0.0, 0.5, 1.0, 2.0][r.random_range(0..4)];
        let cands = candidates(&sources, &costs);
        record(
            &mut digest,
            &greedy_select(&b, &cands, budget, beta).unwrap(),
        );
        record(
            &mut digest,
            &lazy_greedy_select(&b, &cands, budget, beta).unwrap(),
        );
    }
    (digest.0, count)
}

#[test]
fn the_selection_digest_is_unchanged() {
    // REGRESSION PIN, not an independent value: the digest of this code's
    // own selections (subsets and the bits of their mutual information) when
    // the pin was set. A change that is meant to keep every selection bit
    // for bit (a refactor, a faster kernel) must keep it; a change that
    // moves values on purpose updates it and says so in its commit.
    let (digest, count) = selection_digest();
    assert_eq!(count, 4840);
    assert_eq!(
        digest, 0x380c_1d10_7400_6c39,
        "selection digest {digest:#018x}"
    );
}
