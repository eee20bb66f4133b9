//! What the benchmark makes of its measurements: the rows of the paper run
//! and of the socket twin, the hand-off floors, and every ratio (the step's
//! IPC against three round trips, the twin of its shape and the hand-off
//! floors; the twin against its own floor; the swarm's scaling; lazy
//! against plain greedy).

use hdrhistogram::Histogram;
use ipc::WakePath;

use super::handoffs::{self, REAL_STEP, Shape};
use super::results::{Floor, Ratio, Row, ScaleRow};
use super::steps::StepStats;

/// Three round trips: the old floor of a step (the action, and the two
/// hops of a perception request).
const FLOOR_ROUND_TRIPS: f64 = 3.0;

/// What the benchmark found so far: the table's rows, floors, ratios,
/// scaling rows and notes.
#[derive(Default)]
pub struct Findings {
    pub rows: Vec<Row>,
    pub floors: Vec<Floor>,
    pub ratios: Vec<Ratio>,
    pub scaling: Vec<ScaleRow>,
    pub notes: Vec<String>,
}

/// The ping-pongs' median round trips (us): iceoryx2 on each wake-up path
/// measured (the path under test first), and the Unix socket.
#[derive(Clone, Debug)]
pub struct Baselines {
    pub iceoryx2_rtt: Vec<(WakePath, f64)>,
    pub socket_rtt: f64,
}

impl Baselines {
    /// Each ping-pong's key, label and median round trip.
    fn each(&self) -> Vec<(String, String, f64)> {
        let mut each: Vec<_> = self
            .iceoryx2_rtt
            .iter()
            .map(|&(path, rtt)| (iceoryx2_key(path), format!("iceoryx2 {path}"), rtt))
            .collect();
        each.push(("socket".into(), "Unix socket".into(), self.socket_rtt));
        each
    }
}

/// The key of the iceoryx2 ping-pong on `path` in names.
pub fn iceoryx2_key(path: WakePath) -> String {
    format!("iceoryx2-{path}")
}

/// The socket twin's median steps (us), by shape.
#[derive(Clone, Copy, Debug)]
pub struct Twins {
    pub relay: f64,
    pub direct: f64,
}

impl Twins {
    fn of(self, shape: Shape) -> f64 {
        match shape {
            Shape::Relay => self.relay,
            Shape::Direct => self.direct,
        }
    }
}

fn floor_name(shape: Shape, pingpong: &str) -> String {
    format!("handoff-floor-{shape}-{pingpong}")
}

/// The hand-off floor of each shape with each ping-pong's one-way wake-up.
pub fn floors(base: &Baselines, found: &mut Findings) {
    for shape in Shape::ALL {
        for (key, label, rtt) in base.each() {
            let handoffs = shape.handoffs();
            found.floors.push(Floor {
                name: floor_name(shape, &key),
                what: format!("{shape} step: {handoffs} x {label} one-way wake-up"),
                round_trip_p50_us: rtt,
                one_way_us: handoffs::one_way_us(rtt),
                handoffs,
                value_us: handoffs::handoff_floor_us(rtt, handoffs),
            });
        }
    }
}

/// The floor of `shape` with the ping-pong `key`, if it was computed.
fn floor_of(found: &Findings, shape: Shape, key: &str) -> Option<f64> {
    let name = floor_name(shape, key);
    found
        .floors
        .iter()
        .find(|f| f.name == name)
        .map(|f| f.value_us)
}

/// The twin's rows (`twin-step-relay`, `twin-step-direct`) and ratios: each
/// shape against its socket floor, direct against relay.
pub fn twin_rows(relay: &Histogram<u64>, direct: &Histogram<u64>, found: &mut Findings) -> Twins {
    let mut p50 = Twins {
        relay: 0.0,
        direct: 0.0,
    };
    for (shape, hist, how) in [
        (Shape::Relay, relay, "the orchestrator relays the readings"),
        (Shape::Direct, direct, "the UAVs reply to the robot too"),
    ] {
        let row = Row::from_histogram(
            &format!("twin-step-{shape}"),
            &format!("socket twin step, {shape} ({how})"),
            hist,
        );
        match shape {
            Shape::Relay => p50.relay = row.p50_us,
            Shape::Direct => p50.direct = row.p50_us,
        }
        found.rows.push(row);
    }
    for shape in Shape::ALL {
        if let Some(floor) = floor_of(found, shape, "socket") {
            found.ratios.push(Ratio {
                name: format!("twin-{shape}-vs-handoff-floor-{shape}-socket"),
                what: format!(
                    "socket twin ({shape}) p50 / its floor ({} x socket one-way)",
                    shape.handoffs()
                ),
                value: p50.of(shape) / floor,
                target: None,
            });
        }
    }
    found.ratios.push(Ratio {
        name: "twin-direct-vs-twin-relay".into(),
        what: "socket twin p50, direct / relay".into(),
        value: p50.direct / p50.relay,
        target: None,
    });
    p50
}

/// The paper run's rows on wake-up path `path` (each phase of a step,
/// named `step-PHASE-PATH`) and its note; the step IPC's median (us).
pub fn paper_rows(stats: &StepStats, path: WakePath, found: &mut Findings) -> f64 {
    let what = |phase: &str| format!("paper step, {path}: {phase}");
    for (name, phase, histogram) in [
        ("step-act", "action round trip", &stats.act),
        ("step-select", "selection (robot)", &stats.select),
        ("step-perceive", "perception round trip", &stats.perceive),
        ("step-update", "belief updates (robot)", &stats.update),
        ("step-whole", "whole step", &stats.step),
    ] {
        found.rows.push(Row::from_histogram(
            &format!("{name}-{path}"),
            &what(phase),
            histogram,
        ));
    }
    let ipc_row = Row::from_histogram(
        &format!("step-ipc-{path}"),
        &what("step IPC (step - robot compute)"),
        &stats.ipc,
    );
    let p50 = ipc_row.p50_us;
    found.rows.push(ipc_row);
    found.notes.push(format!(
        "paper run, {path}: {} steps, {:.2} UAVs asked per step, {:.0} steps/s",
        stats.steps, stats.mean_asked, stats.steps_per_s
    ));
    if (stats.mean_asked - handoffs::STEP_UAVS as f64).abs() > 0.25 {
        found.notes.push(format!(
            "the socket twin asks {} UAVs per step, the paper run {:.2} on average",
            handoffs::STEP_UAVS,
            stats.mean_asked
        ));
    }
    p50
}

/// The remote rows: the perception round trip and the whole step with `n`
/// UAVs local (`remote-step-perceive-local`, `remote-step-whole-local`) and
/// the same UAVs remote over loopback TCP (`...-remote`), and a note with
/// the medians' ratio.
pub fn remote_rows(local: &StepStats, remote: &StepStats, n: usize, found: &mut Findings) {
    let mut p50 = Vec::new();
    for (side, stats) in [("local", local), ("remote", remote)] {
        let what = |phase: &str| format!("{n} {side} UAVs: {phase}");
        let perceive = Row::from_histogram(
            &format!("remote-step-perceive-{side}"),
            &what("perception round trip"),
            &stats.perceive,
        );
        p50.push(perceive.p50_us);
        found.rows.push(perceive);
        found.rows.push(Row::from_histogram(
            &format!("remote-step-whole-{side}"),
            &what("whole step"),
            &stats.step,
        ));
    }
    if let [local, remote] = p50[..]
        && local > 0.0
    {
        found.notes.push(format!(
            "{n} remote UAVs (gateway, loopback TCP): perception round trip p50 {remote:.0} us, {:.1}x the local UAVs' {local:.0} us",
            remote / local
        ));
    }
}

/// The language rows: the perception round trip and the whole step with
/// `n` UAVs of each kind (`uav-perceive-<kind>`, `uav-step-<kind>`: rust,
/// rust-standard, python), and a note with the medians' ratios to the Rust
/// UAVs'.
pub fn language_rows(arms: &[(&str, StepStats)], n: usize, found: &mut Findings) {
    let what = |side: &str| match side {
        "rust" => format!("{n} Rust UAVs"),
        "rust-standard" => format!("{n} Rust UAVs on the standard event"),
        "python" => format!("{n} Python UAVs"),
        other => format!("{n} {other} UAVs"),
    };
    let mut p50 = Vec::new();
    for (side, stats) in arms {
        let perceive = Row::from_histogram(
            &format!("uav-perceive-{side}"),
            &format!("{}: perception round trip", what(side)),
            &stats.perceive,
        );
        p50.push((*side, perceive.p50_us));
        found.rows.push(perceive);
        found.rows.push(Row::from_histogram(
            &format!("uav-step-{side}"),
            &format!("{}: whole step", what(side)),
            &stats.step,
        ));
    }
    if let Some(&(_, base)) = p50.first()
        && base > 0.0
    {
        let others: Vec<String> = p50[1..]
            .iter()
            .map(|(side, p)| format!("{} {p:.0} us ({:.1}x)", what(side), p / base))
            .collect();
        found.notes.push(format!(
            "perception round trip p50, against {} {base:.0} us: {}",
            what("rust"),
            others.join(", ")
        ));
    }
}

/// The real step's IPC medians, by wake-up path (`ipc_p50`, the path under
/// test first), against each other, the socket twin of the step's shape
/// and the hand-off floors; the path under test also against three round
/// trips of its own ping-pong and of the socket's. Targets (issue 11): the
/// path under test at most the twin (stretch 0.8x), half of the socket
/// event path, 1.5x its own hand-off floor.
pub fn step_ratios(
    ipc_p50: &[(WakePath, f64)],
    base: &Baselines,
    twins: Option<Twins>,
    found: &mut Findings,
) {
    let Some(&(tested, tested_p50)) = ipc_p50.first() else {
        return;
    };
    let shape = REAL_STEP;
    for &(path, p50) in ipc_p50 {
        let primary = path == tested;
        if let Some(twins) = twins {
            found.ratios.push(Ratio {
                name: format!("step-ipc-{path}-vs-twin-{shape}"),
                what: format!("step IPC p50 ({path}) / socket twin ({shape}) p50"),
                value: p50 / twins.of(shape),
                target: primary.then_some(1.0),
            });
        }
        if let Some(floor) = floor_of(found, shape, &iceoryx2_key(path)) {
            found.ratios.push(Ratio {
                name: format!(
                    "step-ipc-{path}-vs-{}",
                    floor_name(shape, &iceoryx2_key(path))
                ),
                what: format!(
                    "step IPC p50 ({path}) / hand-off floor ({shape}: {} x iceoryx2 {path} one-way)",
                    shape.handoffs()
                ),
                value: p50 / floor,
                target: primary.then_some(1.5),
            });
        }
        if !primary {
            found.ratios.push(Ratio {
                name: format!("step-ipc-{tested}-vs-step-ipc-{path}"),
                what: format!("step IPC p50, {tested} / {path}"),
                value: tested_p50 / p50,
                target: (path == WakePath::SocketEvent).then_some(0.5),
            });
        }
    }
    for (key, label, rtt) in base.each() {
        if key == "socket" || key == iceoryx2_key(tested) {
            found.ratios.push(Ratio {
                name: format!("step-ipc-{tested}-vs-3-{key}-rtt"),
                what: format!("step IPC p50 ({tested}) / 3 {label} round trips p50"),
                value: tested_p50 / (FLOOR_ROUND_TRIPS * rtt),
                target: None,
            });
        }
    }
}

/// How the step and the attach scale with the swarm: the largest swarm
/// against 12 UAVs (budget 2, greedy), its attach time; lazy greedy's
/// selection against greedy's at the largest swarm, and a note if their
/// runs differ (the same subsets make the same run).
pub fn scaling_ratios(sizes: &[usize], found: &mut Findings) {
    let scaling = &found.scaling;
    let at = |n: usize, budget: f64, policy: &str| {
        scaling
            .iter()
            .find(|r: &&ScaleRow| r.uavs == n && r.budget == budget && r.policy == policy)
    };
    let largest = sizes.iter().copied().max();
    let mut ratios = Vec::new();
    let mut notes = Vec::new();
    if let (Some(small), Some(large)) = (
        at(12, 2.0, "greedy"),
        largest.and_then(|n| at(n, 2.0, "greedy")),
    ) && large.uavs > small.uavs
    {
        ratios.push(Ratio {
            name: format!("step-ipc-{}-vs-12-uavs", large.uavs),
            what: format!(
                "step IPC p50, {} UAVs / 12 UAVs (budget 2, greedy)",
                large.uavs
            ),
            value: large.ipc_p50_us / small.ipc_p50_us,
            target: Some(2.0),
        });
    }
    if let Some(row) = largest.and_then(|n| scaling.iter().find(|r| r.uavs == n))
        && let Some(secs) = row.swarm_attach_s
    {
        ratios.push(Ratio {
            name: format!("swarm-attach-{}-s", row.uavs),
            what: format!("attach of {} UAV processes (s)", row.uavs),
            value: secs,
            target: (row.uavs >= 256).then_some(5.0),
        });
    }
    for lazy in scaling.iter().filter(|r| r.policy == "lazy") {
        let Some(greedy) = at(lazy.uavs, lazy.budget, "greedy") else {
            continue;
        };
        if Some(lazy.uavs) == largest {
            ratios.push(Ratio {
                name: format!("select-lazy-vs-greedy-n{}-b{}", lazy.uavs, lazy.budget),
                what: format!(
                    "selection p50, lazy / greedy ({} UAVs, budget {})",
                    lazy.uavs, lazy.budget
                ),
                value: lazy.select.p50_us / greedy.select.p50_us,
                target: None,
            });
        }
        if lazy.steps != greedy.steps || lazy.mean_asked != greedy.mean_asked {
            notes.push(format!(
                "{} UAVs, budget {}: lazy ran {} steps asking {:.3} UAVs per step, greedy {} asking {:.3} (the same subsets should give the same run)",
                lazy.uavs, lazy.budget, lazy.steps, lazy.mean_asked, greedy.steps, greedy.mean_asked
            ));
        }
    }
    found.ratios.extend(ratios);
    found.notes.extend(notes);
}

/// The study's wall times (as values, seconds) and each through the
/// processes against the same episodes in one process (target: at most
/// 1.5x, issue 23).
pub fn study_ratios(times: &super::study::StudyTimes, found: &mut Findings) {
    let simulate = times.simulate.as_secs_f64();
    let (arms, runs) = (times.arms, times.runs);
    found.ratios.push(Ratio {
        name: "study-simulate-s".into(),
        what: format!("simulate, {arms} arms x {runs} episodes in one process (s)"),
        value: simulate,
        target: None,
    });
    for &(jobs, took) in &times.experiment {
        let took = took.as_secs_f64();
        found.ratios.push(Ratio {
            name: format!("study-jobs-{jobs}-s"),
            what: format!("experiment --jobs {jobs}, {arms} arms x {runs} runs (s)"),
            value: took,
            target: None,
        });
        found.ratios.push(Ratio {
            name: format!("study-jobs-{jobs}-vs-simulate"),
            what: format!("experiment --jobs {jobs} / simulate, wall time"),
            value: took / simulate,
            target: Some(1.5),
        });
    }
}

/// The batch sweep's figures: per K, episode-steps per second, CPU and
/// wall time per episode-step (µs), each against `simulate`'s in the same
/// run (targets at the default K: wall at most 1.5x, CPU at most 2x,
/// issue 23).
pub fn batch_ratios(sweep: &super::study::BatchSweep, found: &mut Findings) {
    let steps = sweep.steps.max(1) as f64;
    let per_step = |d: std::time::Duration| d.as_secs_f64() * 1e6 / steps;
    let sim_wall = per_step(sweep.simulate.wall);
    let sim_cpu = per_step(sweep.simulate.cpu);
    found.ratios.push(Ratio {
        name: "batch-simulate-wall-us-per-step".into(),
        what: format!(
            "simulate: wall time per episode-step ({} steps, us)",
            sweep.steps
        ),
        value: sim_wall,
        target: None,
    });
    found.ratios.push(Ratio {
        name: "batch-simulate-cpu-us-per-step".into(),
        what: "simulate: CPU (user + sys) per episode-step (us)".into(),
        value: sim_cpu,
        target: None,
    });
    let default = crate::experiment::DEFAULT_BATCH;
    for &(k, cost) in &sweep.by_batch {
        let (wall, cpu) = (per_step(cost.wall), per_step(cost.cpu));
        found.ratios.push(Ratio {
            name: format!("batch-{k}-steps-per-s"),
            what: format!("--batch {k}: episode-steps per second through the processes"),
            value: 1e6 / wall,
            target: None,
        });
        found.ratios.push(Ratio {
            name: format!("batch-{k}-wall-us-per-step"),
            what: format!("--batch {k}: wall time per episode-step (us)"),
            value: wall,
            target: None,
        });
        found.ratios.push(Ratio {
            name: format!("batch-{k}-cpu-us-per-step"),
            what: format!("--batch {k}: CPU of every process per episode-step (us)"),
            value: cpu,
            target: None,
        });
        found.ratios.push(Ratio {
            name: format!("batch-{k}-wall-vs-simulate"),
            what: format!("--batch {k} / simulate, wall time per episode-step"),
            value: wall / sim_wall,
            target: (k == default).then_some(1.5),
        });
        found.ratios.push(Ratio {
            name: format!("batch-{k}-cpu-vs-simulate"),
            what: format!("--batch {k} / simulate, CPU per episode-step"),
            value: cpu / sim_cpu,
            target: (k == default).then_some(2.0),
        });
    }
}
