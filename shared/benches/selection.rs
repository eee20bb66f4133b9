//! Selection benchmarks: the paper's 12 UAVs (greedy 2 and its lazy twin,
//! against the textbook greedy) and scaling to 100 and 1000 candidate
//! sources.
//!
//! The belief is a mid-episode one: two steps of the paper's scenario from
//! the uniform belief (fixed seed, alternating up/right, equation 1 for the
//! robot's own reading, equation 4 for two greedy UAV readings), so it is
//! concentrated but keeps full support. Objective-call counts are printed
//! once per case on stderr.
#![allow(clippy::unwrap_used)]

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use rand::RngExt;
use shared::belief::Belief;
use shared::grid::{Action, GridWorld};
use shared::rng::{Stream, stream_rng, uniform01};
use shared::scenario::Scenario;
use shared::select::{Candidate, Selector, greedy_select, lazy_greedy_select};
use shared::source::Source;
use shared::textbook;

fn mid_episode_belief(world: &GridWorld) -> Vec<f64> {
    let mut b = Belief::initial(world.pomdp());
    let mut cell = world.start();
    let mut r = stream_rng(2019, Stream::Test, 4242, 0, 0);
    for t in 0..2 {
        let action = [Action::Up, Action::Right][t % 2];
        cell = world.sample_motion(cell, action, uniform01(&mut r));
        let o = world.sample_robot_reading(cell, uniform01(&mut r));
        b.update(world.pomdp(), action.index(), o).unwrap();
        let sources = world.uav_sources_at(t);
        let cands: Vec<Candidate> = sources
            .iter()
            .map(|source| Candidate { source, cost: 1.0 })
            .collect();
        let s = greedy_select(b.as_slice(), &cands, 2.0, 1.0).unwrap();
        for &i in &s.chosen {
            let reading = sources[i].reading_for_uniform(cell, uniform01(&mut r));
            b.fold_likelihood(sources[i].likelihood(reading)).unwrap();
        }
    }
    b.as_slice().to_vec()
}

fn paper_uavs(c: &mut Criterion) {
    let world = GridWorld::new(&Scenario::paper()).unwrap();
    let b = mid_episode_belief(&world);
    let sources = world.uav_sources_at(4);
    let cands: Vec<Candidate> = sources
        .iter()
        .map(|source| Candidate { source, cost: 1.0 })
        .collect();
    let g = greedy_select(&b, &cands, 2.0, 1.0).unwrap();
    let l = lazy_greedy_select(&b, &cands, 2.0, 1.0).unwrap();
    assert_eq!(g.chosen, l.chosen);
    // The textbook's likelihoods, written from the scenario's definitions.
    let scenario = Scenario::paper();
    let raw: Vec<textbook::mi::Likelihood> = (0..12)
        .map(|k| textbook::mi::Likelihood::scenario_uav(&scenario, k, 4))
        .collect();
    let all: Vec<&textbook::mi::Likelihood> = raw.iter().collect();
    let tb = textbook::mi::greedy_select(&b, &all, &[1.0; 12], 2.0, 1.0);
    eprintln!(
        "12 UAVs, budget 2, H(b) = {:.3}: greedy {:?} ({} evaluations), lazy {} evaluations, textbook {:?} (23 evaluations)",
        shared::mi::entropy(&b),
        g.chosen,
        g.evaluations,
        l.evaluations,
        tb
    );
    let mut group = c.benchmark_group("paper_12_uavs_budget_2");
    group
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_secs(2));
    group.bench_function("greedy", |bench| {
        bench.iter(|| greedy_select(black_box(&b), &cands, 2.0, 1.0).unwrap())
    });
    group.bench_function("lazy", |bench| {
        bench.iter(|| lazy_greedy_select(black_box(&b), &cands, 2.0, 1.0).unwrap())
    });
    // The same with reusable buffers (what a caller selecting every step can do).
    let mut selector = Selector::new();
    assert_eq!(selector.lazy(&b, &cands, 2.0, 1.0).unwrap(), l);
    group.bench_function("lazy_selector", |bench| {
        bench.iter(|| selector.lazy(black_box(&b), &cands, 2.0, 1.0).unwrap())
    });
    // The experiment's audit of every greedy step (the exact optimum's value).
    group.bench_function("optimal_value", |bench| {
        bench.iter(|| shared::select::optimal_value(black_box(&b), &cands, 2.0).unwrap())
    });
    group.sample_size(10);
    group.bench_function("textbook_greedy", |bench| {
        bench.iter(|| textbook::mi::greedy_select(black_box(&b), &all, &[1.0; 12], 2.0, 1.0))
    });
    group.finish();
}

/// Every selection of 20 episodes of the paper's greedy-2 policy (the
/// beliefs after the robot's own reading, the UAVs at that step): what a
/// selection costs on average along real episodes, early ones (diffuse
/// beliefs) included. Criterion's figure is for all of them; the
/// per-selection mean is that divided by the count printed.
fn paper_episodes(c: &mut Criterion) {
    use shared::episode::{Robot, plan, run_episode};
    use shared::select::SelectionPolicy;
    let world = GridWorld::new(&Scenario::paper()).unwrap();
    let solution = plan(&world).unwrap();
    let greedy = SelectionPolicy::Greedy { beta: 1.0 };
    // The episodes as `run_episode` plays them, their beliefs replayed from
    // the traces (the same updates, in the same order).
    let mut steps: Vec<(Vec<f64>, usize)> = Vec::new();
    for episode in 0..20 {
        let trace = run_episode(&world, &solution.policy, greedy, 2.0, 7, episode).unwrap();
        let mut robot = Robot::new(&world, &solution.policy, greedy, 7, episode);
        for step in &trace.steps {
            let action = shared::grid::Action::ALL
                .iter()
                .position(|a| a.name() == step.action)
                .unwrap();
            robot.observe_own(action, step.own_reading).unwrap();
            steps.push((robot.belief().as_slice().to_vec(), step.t));
            let readings = step.asked.iter().zip(&step.readings).map(|(&id, &o)| {
                let k = (0..world.uav_count())
                    .find(|&k| world.uav_id(k) == id)
                    .unwrap();
                (world.uav_source_at(k, step.t), o.unwrap())
            });
            robot.fold_readings(readings).unwrap();
        }
    }
    let sources: Vec<Vec<Source>> = (0..world.scenario().horizon)
        .map(|t| world.uav_sources_at(t))
        .collect();
    let cands: Vec<Vec<Candidate>> = sources
        .iter()
        .map(|s| {
            s.iter()
                .map(|source| Candidate { source, cost: 1.0 })
                .collect()
        })
        .collect();
    let (mut lazy_evals, mut greedy_evals) = (0, 0);
    for (b, t) in &steps {
        let g = greedy_select(b, &cands[*t], 2.0, 1.0).unwrap();
        let l = lazy_greedy_select(b, &cands[*t], 2.0, 1.0).unwrap();
        assert_eq!(g.chosen, l.chosen);
        (greedy_evals, lazy_evals) = (greedy_evals + g.evaluations, lazy_evals + l.evaluations);
    }
    let n = steps.len();
    eprintln!(
        "{n} selections of 20 greedy-2 episodes: {:.2} evaluations per selection for lazy, {:.2} for greedy",
        lazy_evals as f64 / n as f64,
        greedy_evals as f64 / n as f64
    );
    let mut group = c.benchmark_group("paper_12_uavs_budget_2_episodes");
    group
        .sample_size(20)
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_secs(2))
        .throughput(criterion::Throughput::Elements(n as u64));
    let mut selector = Selector::new();
    group.bench_function("lazy", |bench| {
        bench.iter(|| {
            for (b, t) in &steps {
                black_box(selector.lazy(black_box(b), &cands[*t], 2.0, 1.0).unwrap());
            }
        })
    });
    group.bench_function("greedy", |bench| {
        bench.iter(|| {
            for (b, t) in &steps {
                black_box(selector.greedy(black_box(b), &cands[*t], 2.0, 1.0).unwrap());
            }
        })
    });
    group.finish();
}

fn scaling(c: &mut Criterion) {
    let world = GridWorld::new(&Scenario::paper()).unwrap();
    let b = mid_episode_belief(&world);
    let sensor = world.uav_sensor(0).clone();
    let mut r = stream_rng(2019, Stream::Test, 1000, 0, 0);
    let pool: Vec<Source> = (0..1000)
        .map(|_| world.uav_source(&sensor, r.random_range(0..64)).unwrap())
        .collect();
    let mut group = c.benchmark_group("scaling");
    group
        .sample_size(10)
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_secs(2));
    for n in [100, 1000] {
        let cands: Vec<Candidate> = pool[..n]
            .iter()
            .map(|source| Candidate { source, cost: 1.0 })
            .collect();
        for budget in [2.0, 4.0] {
            let g = greedy_select(&b, &cands, budget, 1.0).unwrap();
            let l = lazy_greedy_select(&b, &cands, budget, 1.0).unwrap();
            assert_eq!(g.chosen, l.chosen);
            eprintln!(
                "n = {n}, budget {budget}: {:?}, f = {:.4}; greedy {} evaluations, lazy {}",
                g.chosen, g.mutual_information, g.evaluations, l.evaluations
            );
            group.bench_function(format!("greedy/n={n}/k={budget}"), |bench| {
                bench.iter(|| greedy_select(black_box(&b), &cands, budget, 1.0).unwrap())
            });
            group.bench_function(format!("lazy/n={n}/k={budget}"), |bench| {
                bench.iter(|| lazy_greedy_select(black_box(&b), &cands, budget, 1.0).unwrap())
            });
        }
    }
    group.finish();
}

/// The logarithms of one paper selection's worth of probabilities (~220):
/// libm one by one against [`shared::fastmath::ln_in_place`].
fn logarithms(c: &mut Criterion) {
    let mut r = stream_rng(2019, Stream::Test, 77, 0, 0);
    let xs: Vec<f64> = (0..220).map(|_| 1.0 - uniform01(&mut r)).collect();
    let mut buf = xs.clone();
    let mut group = c.benchmark_group("ln_220");
    group
        .warm_up_time(Duration::from_millis(200))
        .measurement_time(Duration::from_secs(1));
    group.bench_function("libm", |bench| {
        bench.iter(|| {
            for (y, x) in buf.iter_mut().zip(black_box(&xs)) {
                *y = x.ln();
            }
            black_box(&buf);
        })
    });
    group.bench_function("fastmath", |bench| {
        bench.iter(|| {
            buf.copy_from_slice(black_box(&xs));
            shared::fastmath::ln_in_place(&mut buf);
            black_box(&buf);
        })
    });
    group.finish();
}

criterion_group!(benches, paper_uavs, paper_episodes, scaling, logarithms);
criterion_main!(benches);
