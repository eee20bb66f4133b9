//! Micro-benchmarks of the message path pieces that are not processes:
//! building the step's payloads (`ipc`) and the orchestrator's
//! per-request ledger check (the budget rule `select::fits` on the request's
//! UAVs, with the checks `orchestrator run` makes before it: duplicates,
//! unknown ids, costs summed in increasing id).
#![allow(clippy::unwrap_used)]

use std::collections::BTreeMap;
use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use ipc::{
    ObserveRequest, OrchestratorReply, PatrolWire, Refusal, ReplyKind, RequestKind, RobotRequest,
    RosterChange, RosterEntry, SensorWire,
};
use shared::scenario::UavSensor;
use shared::select::fits;

// Long on purpose: one flat list of independent bench cases, one per payload.
fn payloads(c: &mut Criterion) {
    let mut g = c.benchmark_group("payload");
    g.bench_function("act request", |b| {
        b.iter(|| {
            let mut r = RobotRequest::new(RequestKind::Act);
            r.episode = black_box(3);
            r.step = black_box(17);
            r.action = black_box(1);
            r.entropy = black_box(2.5);
            black_box(r)
        })
    });
    g.bench_function("perceive request (2 UAVs)", |b| {
        b.iter(|| {
            let mut r = RobotRequest::new(RequestKind::Perceive);
            r.episode = black_box(3);
            r.step = black_box(17);
            for (slot, id) in r.uav_ids.iter_mut().zip(black_box([4u32, 9])) {
                *slot = id;
            }
            r.n_uavs = 2;
            r.mutual_information = black_box(0.7);
            black_box(r)
        })
    });
    g.bench_function("moved reply", |b| {
        b.iter(|| {
            let mut r = OrchestratorReply::new(ReplyKind::Moved);
            r.episode = black_box(3);
            r.step = black_box(17);
            r.own_reading = black_box(42);
            r.roster_epoch = black_box(12);
            black_box(r)
        })
    });
    g.bench_function("readings reply (2 UAVs)", |b| {
        b.iter(|| {
            let mut r = OrchestratorReply::new(ReplyKind::Readings);
            r.n_uavs = 2;
            r.uav_ids[..2].copy_from_slice(&black_box([4, 9]));
            r.readings[..2].copy_from_slice(&black_box([40, 41]));
            r.spent = black_box(2.0);
            r.budget = black_box(2.0);
            black_box(r)
        })
    });
    g.bench_function("observe request", |b| {
        b.iter(|| {
            black_box(ObserveRequest {
                episode: black_box(3),
                step: black_box(17),
                true_cell: black_box(42),
                reserved: 0,
                draw: black_box(0.25),
            })
        })
    });
    let sensor = UavSensor {
        fov: 3,
        hit: 0.6,
        in_view_other: 0.3,
    };
    let ring: Vec<usize> = (0..28).collect();
    g.bench_function("roster entry (28-cell ring)", |b| {
        b.iter(|| {
            black_box(RosterEntry {
                epoch: black_box(5),
                change: RosterChange::Joined.code(),
                uav_id: black_box(7),
                source: 0,
                reserved: 0,
                episode: 0,
                step: 0,
                cost: 1.0,
                sensor: SensorWire::from_sensor(&sensor),
                patrol: PatrolWire::ring(black_box(&ring), 3).unwrap(),
            })
        })
    });
    g.bench_function("decode request kind", |b| {
        b.iter(|| RequestKind::from_code(black_box(3)))
    });
    g.finish();
}

/// The orchestrator's checks of a perception request (`ipc::check_uavs`,
/// the code `orchestrator run` calls) on a roster of UAVs of cost 1.
fn ledger_check(
    request: &RobotRequest,
    uavs: &BTreeMap<u32, f64>,
    spent: f64,
    budget: f64,
) -> Refusal {
    ipc::check_uavs(request, |id| uavs.get(&id).copied(), spent, budget)
}

fn ledger(c: &mut Criterion) {
    let mut g = c.benchmark_group("ledger");
    for (roster, k, budget) in [(12u32, 2usize, 2.0), (256, 4, 4.0), (256, 4, 3.0)] {
        let uavs: BTreeMap<u32, f64> = (1..=roster).map(|id| (id, 1.0)).collect();
        let mut request = RobotRequest::new(RequestKind::Perceive);
        for (slot, id) in request
            .uav_ids
            .iter_mut()
            .zip((1..=roster).rev().step_by(3))
            .take(k)
        {
            *slot = id;
        }
        request.n_uavs = k as u32;
        let expected = if fits(k as f64, budget) {
            Refusal::None
        } else {
            Refusal::OverBudget
        };
        assert_eq!(ledger_check(&request, &uavs, 0.0, budget), expected);
        g.bench_function(
            format!("check {k} of {roster} UAVs, budget {budget}"),
            |b| {
                b.iter(|| {
                    ledger_check(
                        black_box(&request),
                        black_box(&uavs),
                        0.0,
                        black_box(budget),
                    )
                })
            },
        );
    }
    g.bench_function("fits", |b| b.iter(|| fits(black_box(2.0), black_box(2.0))));
    g.finish();
}

criterion_group!(benches, payloads, ledger);
criterion_main!(benches);
