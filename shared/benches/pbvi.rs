//! PBVI on the paper's problem with the authors' settings (64 one-hot
//! beliefs, epsilon 1e-3, 100 backups): the optimised [`shared::pbvi::solve`]
//! against the textbook reference, measured in the same run. The ratio of
//! the medians is printed on stderr.
#![allow(clippy::unwrap_used)]

mod common;

use std::hint::black_box;
use std::time::Duration;

use common::median_of;
use criterion::{Criterion, criterion_group, criterion_main};
use shared::grid::GridWorld;
use shared::pbvi::{self, BeliefSet, PbviConfig};
use shared::scenario::Scenario;
use shared::textbook;

fn paper_pbvi(c: &mut Criterion) {
    let world = GridWorld::new(&Scenario::paper()).unwrap();
    let model = world.pomdp();
    let beliefs = BeliefSet::one_hot(model.n_states());
    let config = PbviConfig::authors();

    let mut group = c.benchmark_group("pbvi/paper (64 one-hot, 100 backups)");
    group
        .sample_size(20)
        .measurement_time(Duration::from_secs(4));
    group.bench_function("optimised", |bench| {
        bench.iter(|| pbvi::solve(black_box(model), black_box(&beliefs), &config).unwrap());
    });
    group
        .sample_size(10)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(5));
    group.bench_function("textbook", |bench| {
        bench.iter(|| {
            textbook::pbvi::solve(black_box(model), black_box(&beliefs), &config).unwrap()
        });
    });
    group.finish();

    // The ratio, from medians measured back to back here.
    let fast = median_of(15, || {
        black_box(pbvi::solve(model, &beliefs, &config).unwrap());
    });
    let slow = median_of(1, || {
        black_box(textbook::pbvi::solve(model, &beliefs, &config).unwrap());
    });
    eprintln!(
        "pbvi/paper: optimised {:.2} ms, textbook {:.1} ms, ratio {:.0}x",
        fast.as_secs_f64() * 1e3,
        slow.as_secs_f64() * 1e3,
        slow.as_secs_f64() / fast.as_secs_f64()
    );
}

criterion_group!(benches, paper_pbvi);
criterion_main!(benches);
