//! A policy the size of RockSample(7,8)'s after a minute of `solve` (12545
//! states, 1000 alpha vectors): reading it from `orchestrator solve`'s JSON
//! against the robot's own format (`solve --out FILE.postcard`), and the
//! robot's best-vector scan at a belief of 256 states (RockSample(7,8)'s
//! rover knows its cell: 2^8 rock states) against the same scan over the
//! dense belief, measured in the same run. The ratios are printed on
//! stderr.
#![allow(clippy::unwrap_used)]

mod common;

use std::hint::black_box;
use std::time::Duration;

use common::median_of;
use criterion::{Criterion, criterion_group, criterion_main};
use shared::pbvi::{AlphaVector, Policy, policy_from_alpha_vectors};
use shared::policy_file::{self, SolveJson, SolveVector};
use shared::pomdp::{Pomdp, PomdpBuilder};

const STATES: usize = 12545;
const VECTORS: usize = 1000;

/// A model of `STATES` states (its tables do not matter here).
fn model() -> Pomdp {
    let mut b = PomdpBuilder::new(STATES, 2, 1);
    for s in 0..STATES {
        for a in 0..2 {
            b.transition(s, a, s, 1.0);
        }
        b.observation_all_actions(s, 0, 1.0);
    }
    b.build().unwrap()
}

/// `VECTORS` vectors of values as a solve's look (17 significant digits).
fn policy(model: &Pomdp) -> Policy {
    let mut x = 0x9e37_79b9_7f4a_7c15u64;
    let vectors = (0..VECTORS)
        .map(|k| AlphaVector {
            action: k % 2,
            values: (0..STATES)
                .map(|_| {
                    x ^= x << 13;
                    x ^= x >> 7;
                    x ^= x << 17;
                    (x >> 11) as f64 / (1u64 << 53) as f64 * 40.0 - 10.0
                })
                .collect(),
        })
        .collect();
    policy_from_alpha_vectors(model, vectors).unwrap()
}

fn json_of(model: &Pomdp, policy: &Policy) -> Vec<u8> {
    let actions = vec!["a0".to_string(), "a1".to_string()];
    SolveJson {
        model: "bench.pomdp".into(),
        model_fingerprint: format!("{:016x}", model.fingerprint()),
        states: STATES,
        actions: &actions,
        discount: model.gamma(),
        lower_bound: 0.0,
        upper_bound: 1.0,
        gap: 1.0,
        stopped: "timeout",
        trials: 1,
        seconds: 1.0,
        alpha_vectors: SolveVector::all(policy.alpha_vectors(), &actions),
    }
    .encode()
    .unwrap()
}

fn reading(c: &mut Criterion) {
    let model = model();
    let policy = policy(&model);
    let json = json_of(&model, &policy);
    let postcard = policy.save();
    let mut group = c.benchmark_group("policy_file/read (12545 states x 1000 vectors)");
    group
        .sample_size(10)
        .measurement_time(Duration::from_secs(8));
    group.bench_function("solve's JSON", |bench| {
        bench.iter(|| policy_file::load(black_box(&json), &model).unwrap());
    });
    group.bench_function("robot's postcard", |bench| {
        bench.iter(|| policy_file::load(black_box(&postcard), &model).unwrap());
    });
    group.finish();
    let json_time = median_of(3, || {
        black_box(policy_file::load(&json, &model).unwrap());
    });
    let postcard_time = median_of(3, || {
        black_box(policy_file::load(&postcard, &model).unwrap());
    });
    eprintln!(
        "policy_file/read: JSON {} MB in {:.0} ms, postcard {} MB in {:.0} ms, ratio {:.1}x",
        json.len() / 1_000_000,
        json_time.as_secs_f64() * 1e3,
        postcard.len() / 1_000_000,
        postcard_time.as_secs_f64() * 1e3,
        json_time.as_secs_f64() / postcard_time.as_secs_f64()
    );
}

fn scanning(c: &mut Criterion) {
    let model = model();
    let policy = policy(&model);
    // 256 states of mass, spread as RockSample's rock states are (the
    // rover's cell times 2^8 rock states: one state in 49).
    let mut b = vec![0.0; STATES];
    for k in 0..256 {
        b[k * 49] = 1.0 / 256.0;
    }
    let dense = |b: &[f64]| {
        policy
            .alpha_vectors()
            .iter()
            .map(|alpha| alpha.dot(b))
            .fold(f64::NEG_INFINITY, f64::max)
    };
    // The by-state layout is made on the first sparse belief.
    black_box(policy.best_alpha(&b));
    let mut group = c.benchmark_group("policy/best vector at 256 of 12545 states");
    group
        .sample_size(20)
        .measurement_time(Duration::from_secs(4));
    group.bench_function("by state over the support", |bench| {
        bench.iter(|| policy.best_alpha(black_box(&b)));
    });
    group.bench_function("dense, vector by vector", |bench| {
        bench.iter(|| dense(black_box(&b)));
    });
    group.finish();
    let sparse_time = median_of(21, || {
        black_box(policy.best_alpha(&b));
    });
    let dense_time = median_of(5, || {
        black_box(dense(&b));
    });
    eprintln!(
        "policy/best vector: by state {:.3} ms, dense {:.1} ms, ratio {:.0}x",
        sparse_time.as_secs_f64() * 1e3,
        dense_time.as_secs_f64() * 1e3,
        dense_time.as_secs_f64() / sparse_time.as_secs_f64()
    );
}

criterion_group!(benches, reading, scanning);
criterion_main!(benches);
