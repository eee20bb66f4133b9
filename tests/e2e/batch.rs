//! End-to-end tests of batched episodes (`--batch K`): every entry of a
//! batch is checked, charged and refused on its own; a UAV's fault makes its
//! entries of one exchange missing and the rest is served (a hung swarm with
//! episodes in flight: `faults.rs`, beside its one-episode twin); the results do
//! not depend on K (grid and model file, K = 1, 3, 64 and more than a
//! block's runs).

use crate::util::fake_robot::FakeRobot;
use crate::util::{
    Cmd, StudyNamespaces, comparable, namespace, read_trace, shm_files, study_files, temp_path,
    uav_pid,
};
use ipc::{OrchestratorReply, Refusal, ReplyKind, RequestKind, RobotRequest};

fn refusal(r: &OrchestratorReply) -> Refusal {
    Refusal::from_code(r.refusal).unwrap()
}

/// An entry of `kind` for slot `slot`, episode `episode`, step `step`.
fn entry(kind: RequestKind, slot: u32, episode: u64, step: u64) -> RobotRequest {
    let mut r = FakeRobot::request(kind, episode, step);
    r.slot = slot;
    r
}

/// A `Perceive` entry of `slot` asking `uavs`.
fn ask(slot: u32, episode: u64, step: u64, uavs: &[u32]) -> RobotRequest {
    let mut r = FakeRobot::perceive(episode, step, uavs);
    r.slot = slot;
    r
}

// Three episodes in flight, driven by hand: each entry is checked against
// its own slot's step and budget (one over budget, one with a UAV named
// twice, one granted, in one batch), a slot out of range or named twice is
// refused by name, a UAV asked by several entries answers them all in one
// request, and a UAV that died makes only its own readings missing.
#[test]
fn every_entry_of_a_batch_is_checked_and_charged_on_its_own() {
    let ns = namespace();
    let mut run = Cmd::run(&ns).arg("--no-robot").episodes(0).batch(3).start();
    run.wait_for_line("waiting for a robot");
    let robot = FakeRobot::connect(&ns);
    let grid = shared::grid::GridWorld::new(&shared::scenario::Scenario::paper()).unwrap();
    let mut hello = FakeRobot::request(RequestKind::Hello, 0, 0);
    hello.fingerprint = grid.pomdp().fingerprint();
    let welcome = robot.exchange(hello);
    assert_eq!(welcome.kind, ReplyKind::Welcome.code());
    assert_eq!(welcome.batch, 3);
    run.wait_for_line("all scenario UAVs joined");
    // A slot past the batch, and a slot named twice, are refused; the rest
    // of the batch moves.
    let replies = robot.exchange_batch(&[
        entry(RequestKind::Act, 0, 0, 0),
        entry(RequestKind::Act, 7, 1, 0),
        entry(RequestKind::Act, 0, 1, 0),
    ]);
    assert_eq!(replies.len(), 3);
    assert_eq!(replies[0].kind, ReplyKind::Moved.code());
    assert_eq!(refusal(&replies[1]), Refusal::BadSlot);
    assert_eq!(refusal(&replies[2]), Refusal::BadSlot);
    // Slots 1 and 2 start episodes 1 and 2 (the run's next ones, in slot
    // order); slot 0 is at step 1 of episode 0.
    let replies = robot.exchange_batch(&[
        entry(RequestKind::Act, 0, 0, 1),
        entry(RequestKind::Act, 1, 1, 0),
        entry(RequestKind::Act, 2, 2, 0),
    ]);
    for (r, episode) in replies.iter().zip([0, 1, 2]) {
        assert_eq!(r.kind, ReplyKind::Moved.code(), "{r:?}");
        assert_eq!(r.episode, episode);
    }
    assert_eq!(
        replies.iter().map(|r| r.slot).collect::<Vec<_>>(),
        [0, 1, 2]
    );
    // One batch: granted, over budget, duplicate; a wrong step in a fourth.
    let replies = robot.exchange_batch(&[
        ask(0, 0, 1, &[0, 1]),
        ask(1, 1, 0, &[0, 1, 2]),
        ask(2, 2, 0, &[3, 3]),
    ]);
    assert_eq!(replies[0].kind, ReplyKind::Readings.code());
    assert_eq!(replies[0].spent, 2.0);
    assert_eq!(replies[0].missing[..2], [0, 0]);
    assert_eq!(refusal(&replies[1]), Refusal::OverBudget);
    assert_eq!(replies[1].spent, 0.0, "a refused entry costs nothing");
    assert_eq!(refusal(&replies[2]), Refusal::DuplicateUav);
    // Slot 0's budget is spent; slot 1's is whole. UAV 6 is asked by both
    // slots 1 and 2 (one request, two entries), and UAV 4 dies first.
    // SAFETY: kill by the pid of a UAV this test's run started.
    unsafe { libc::kill(uav_pid(&run, 4) as i32, libc::SIGKILL) };
    run.wait_for_line("UAV 4 (pid");
    let replies = robot.exchange_batch(&[
        ask(0, 0, 1, &[2]),
        ask(1, 1, 0, &[6, 4]),
        ask(2, 2, 0, &[6]),
        ask(2, 2, 5, &[7]),
    ]);
    assert_eq!(refusal(&replies[0]), Refusal::OverBudget);
    assert_eq!(
        replies[1].kind,
        ReplyKind::Readings.code(),
        "{:?}",
        replies[1]
    );
    assert_eq!(replies[1].uav_ids[..2], [6, 4]);
    assert_eq!(
        replies[1].missing[..2],
        [0, 1],
        "UAV 4 missing, UAV 6 answered"
    );
    assert_eq!(replies[1].spent, 2.0, "charged as chosen");
    assert_eq!(
        replies[2].kind,
        ReplyKind::Readings.code(),
        "{:?}",
        replies[2]
    );
    assert_eq!(replies[2].missing[0], 0, "UAV 6 answered both entries");
    assert_eq!(refusal(&replies[3]), Refusal::BadSlot, "slot 2 named twice");
    robot.exchange_bye();
    let (status, _) = run.wait();
    assert_eq!(status.code(), Some(1), "{}", run.stderr.join("\n"));
    drop(robot);
    ipc::remove_run_leftovers(&ipc::Namespace::new(&ns).unwrap());
    assert!(shm_files(&ns).is_empty(), "{:?}", shm_files(&ns));
}

/// The paper's scenario with its first UAV only, written to a file.
fn scenario_with_one_uav() -> crate::util::TempPath {
    let mut scenario = shared::scenario::Scenario::paper();
    scenario.uavs.truncate(1);
    let path = temp_path(&format!("one-uav-{}.toml", namespace()));
    std::fs::write(&path, scenario.to_toml()).unwrap();
    path
}

// The run's only UAV dies without replying on its third request, with four
// episodes in flight: its readings of that one exchange are missing (at
// most one per episode in flight), it is dropped from the roster, and every
// episode is played to its end.
#[test]
fn a_uav_that_dies_mid_batch_is_missing_once_and_the_run_goes_on() {
    let ns = namespace();
    let scenario = scenario_with_one_uav();
    let trace = temp_path("die-batch.jsonl");
    let mut run = Cmd::run(&ns)
        .scenario(scenario.display())
        .arg("--no-uavs")
        .episodes(8)
        .batch(4)
        .trace(trace.display())
        .start();
    run.wait_for_line("to join");
    let mut uav = Cmd::uav(&ns)
        .id(0)
        .flag("--cell", 27)
        .flag("--die-on-request", 3)
        .start();
    let (status, _) = uav.wait();
    assert_eq!(status.code(), None, "killed by a signal");
    let (status, stdout) = run.wait();
    let log = run.stderr.join("\n");
    assert!(status.success(), "{stdout}\n{log}");
    assert!(log.contains("died; it is dropped from the roster"), "{log}");
    let lines = read_trace(&trace);
    let missing = lines
        .iter()
        .filter(|l| {
            l["ledger"]["missing"]
                .as_array()
                .is_some_and(|m| !m.is_empty())
        })
        .count();
    assert!((1..=4).contains(&missing), "{missing} missing readings");
    assert!(
        stdout.contains(&format!("missing readings {missing}")),
        "{stdout}"
    );
    let episodes: std::collections::BTreeSet<u64> = lines
        .iter()
        .map(|l| l["episode"].as_u64().unwrap())
        .collect();
    assert_eq!(episodes.len(), 8, "every episode played");
    assert!(shm_files(&ns).is_empty(), "{:?}", shm_files(&ns));
}

/// `orchestrator experiment` with `args` into `out`, which must succeed and
/// leave nothing behind.
fn study(args: &[&str], out: &std::path::Path) {
    let ns = namespace();
    let _cleanup = StudyNamespaces(ns.clone());
    let _ = std::fs::remove_dir_all(out);
    let mut exp = Cmd::experiment()
        .namespace(&ns)
        .arg("--quiet")
        .extend(args)
        .out(out.display())
        .start();
    let (status, _) = exp.wait();
    assert!(status.success(), "{args:?}: {}", exp.stderr.join("\n"));
    assert!(study_files(&ns).is_empty(), "{:?}", study_files(&ns));
}

/// The files of a study folder that must not depend on how it ran (the
/// table and results.json without their measured times).
fn outputs(out: &std::path::Path) -> Vec<(String, Vec<u8>)> {
    let mut files = Vec::new();
    for entry in std::fs::read_dir(out).unwrap().flatten() {
        let name = entry.file_name().to_string_lossy().to_string();
        let bytes = std::fs::read(entry.path()).unwrap_or_default();
        let bytes = match name.as_str() {
            "table.txt" => comparable(&String::from_utf8(bytes).unwrap()).into_bytes(),
            "results.json" => {
                let mut v: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
                for key in ["wall_seconds", "jobs", "blocks", "lost_wakeups_recovered"] {
                    v.as_object_mut().unwrap().remove(key);
                }
                comparable(&serde_json::to_string_pretty(&v).unwrap()).into_bytes()
            }
            _ if entry.path().is_dir() => continue,
            _ => bytes,
        };
        files.push((name, bytes));
    }
    files.sort();
    files
}

/// Where two outputs first differ: the line and both versions of it.
fn first_difference(got: &[u8], want: &[u8]) -> String {
    let (got, want) = (String::from_utf8_lossy(got), String::from_utf8_lossy(want));
    let mut lines = got.lines().zip(want.lines()).enumerate();
    match lines.find(|(_, (a, b))| a != b) {
        Some((i, (a, b))) => format!("line {}: {a:?} against {b:?}", i + 1),
        None => format!(
            "the end: {} lines against {}",
            got.lines().count(),
            want.lines().count()
        ),
    }
}

/// The study of `args` at every batch size of `batches`: the same files,
/// byte for byte (figures and policy included).
fn same_for_every_batch(name: &str, args: &[&str], batches: &[&str]) {
    let root = temp_path(name);
    let mut first: Option<Vec<(String, Vec<u8>)>> = None;
    for batch in batches {
        let out = root.join(format!("batch-{batch}"));
        study(&[args, &["--batch", batch]].concat(), &out);
        let files = outputs(&out);
        match &first {
            None => {
                assert!(files.iter().any(|(n, _)| n == "runs.csv"), "{files:?}");
                first = Some(files);
            }
            Some(want) => {
                let names =
                    |f: &[(String, Vec<u8>)]| f.iter().map(|(n, _)| n.clone()).collect::<Vec<_>>();
                assert_eq!(names(&files), names(want), "--batch {batch}");
                for ((n, got), (_, want)) in files.iter().zip(want) {
                    assert!(
                        got == want,
                        "--batch {batch}: {n} differs, first at {}",
                        first_difference(got, want)
                    );
                }
            }
        }
    }
}

// The paper's study at K = 1, 3, 64 (more than a block's 12 runs) on one
// job and K = 3 on two: the same runs.csv, results.csv, table, results.json,
// figures and policy.
#[test]
fn a_grid_study_gives_the_same_files_for_any_batch() {
    let args = [
        "--runs",
        "12",
        "--seed",
        "5",
        "--arms",
        "none,random-2,greedy-2",
        "--jobs",
        "1",
    ];
    same_for_every_batch("batch-grid", &args, &["1", "3", "64"]);
}

// Tiger with its listening posts (a model file): K = 1, 5 and 64.
#[test]
fn a_model_files_study_gives_the_same_files_for_any_batch() {
    let model = |name: &str| format!("{}/models/{name}", env!("CARGO_MANIFEST_DIR"));
    let (pomdp, sources) = (model("tiger.pomdp"), model("tiger-posts.toml"));
    let args = [
        "--pomdp",
        &pomdp,
        "--sources",
        &sources,
        "--arms",
        "none,random-1,greedy-1",
        "--runs",
        "9",
        "--seed",
        "3",
    ];
    same_for_every_batch("batch-tiger", &args, &["1", "5", "64"]);
}

// A traced run holds later episodes' lines until every earlier one has
// ended: with the longest horizon, a batch of 256 would hold millions of
// lines, so the run says so and keeps the batch within its cap; the trace
// is still the in-process run's.
#[test]
fn a_traced_run_keeps_its_held_back_lines_bounded() {
    let ns = namespace();
    let mut scenario = shared::scenario::Scenario::paper();
    scenario.horizon = shared::limits::MAX_HORIZON;
    let path = temp_path(&format!("long-horizon-{ns}.toml"));
    std::fs::write(&path, scenario.to_toml()).unwrap();
    let (run_trace, sim_trace) = (temp_path("lh-run.jsonl"), temp_path("lh-sim.jsonl"));
    let common = ["--scenario", path.to_str().unwrap(), "--seed", "4"];
    let mut run = Cmd::run(&ns)
        .episodes(3)
        .batch(256)
        .extend(common)
        .trace(run_trace.display())
        .start();
    let (status, _) = run.wait();
    let log = run.stderr.join("\n");
    assert!(status.success(), "{log}");
    assert!(log.contains("running 2 episode(s) at once"), "{log}");
    let mut sim = Cmd::simulate()
        .episodes(3)
        .extend(common)
        .trace(sim_trace.display())
        .start();
    let (status, _) = sim.wait();
    assert!(status.success(), "{}", sim.stderr.join("\n"));
    let steps = |p: &std::path::Path| {
        read_trace(p)
            .iter()
            .map(|l| serde_json::json!([l["episode"], l["step"]]))
            .collect::<Vec<_>>()
    };
    let got = steps(&run_trace);
    assert!(!got.is_empty());
    assert_eq!(got, steps(&sim_trace));
    assert!(shm_files(&ns).is_empty(), "{:?}", shm_files(&ns));
}
