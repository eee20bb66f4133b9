//! `solve --simulate`'s episodes (`shared::solver::simulate::returns`)
//! against the reference they are checked against (`returns_reference`:
//! every step to the horizon, every successor of the belief computed), in
//! the same run: on a maze of 92 states and on Tag (870 states), with the
//! policies of the anytime solver after a fixed number of trials.
#![allow(clippy::unwrap_used)]

use std::cell::Cell;
use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use shared::models::definition::build;
use shared::models::maze::Maze;
use shared::models::tag::Tag;
use shared::pomdp::Pomdp;
use shared::solver::{self, SolverConfig, Stop, simulate};

/// A maze of 92 free cells (north up, `G` the goal).
const MAZE_92: [&str; 10] = [
    "..#..#..#..#...",
    "......#........",
    ".####.#.######.",
    ".#....#......#.",
    ".#.####.####.#.",
    ".#......#....#.",
    ".######.#.####.",
    "...#....#......",
    ".#.#.####.####.",
    ".#...#.......#G",
];

/// The solver's policy after `trials` trials or 20 s, whichever is first.
fn policy(m: &Pomdp, trials: usize) -> shared::pbvi::Policy {
    let done = Cell::new(0);
    let until = std::time::Instant::now() + Duration::from_secs(20);
    let solved = solver::solve(
        m,
        &SolverConfig::default(),
        &mut |p| done.set(p.trial),
        &|| {
            (done.get() >= trials || std::time::Instant::now() >= until)
                .then_some(Stop::Interrupted)
        },
    )
    .unwrap();
    eprintln!(
        "policy: {} trial(s), {} alpha vectors, lower {:.4} upper {:.4}",
        solved.progress.trial,
        solved.policy.alpha_vectors().len(),
        solved.progress.lower,
        solved.progress.upper
    );
    solved.policy
}

fn episodes(c: &mut Criterion) {
    let maze = build(&Maze::with_map(&MAZE_92).unwrap());
    assert_eq!(maze.n_states(), 92);
    for (name, m, trials) in [("maze-92", maze, 40), ("tag", build(&Tag), 60)] {
        let policy = policy(&m, trials);
        let n = policy.alpha_vectors().len();
        let mut group = c.benchmark_group(format!("simulate/{name} ({n} alpha vectors)"));
        group
            .sample_size(10)
            .warm_up_time(Duration::from_secs(1))
            .measurement_time(Duration::from_secs(5));
        group.bench_function("reference, 20 episodes", |bench| {
            bench.iter(|| simulate::returns_reference(black_box(&m), &policy, 0..20, 1));
        });
        group.bench_function("returns, 20 episodes", |bench| {
            bench.iter(|| simulate::returns(black_box(&m), &policy, 0..20, 1));
        });
        group.finish();
    }
}

criterion_group!(benches, episodes);
criterion_main!(benches);
