//! End-to-end tests: they start the real `orchestrator`, `robot` and
//! `uav-swarm` processes (built from the current source first), each run in
//! a namespace of its own, and clean up after themselves even when an
//! assertion fails.

// Test code: a failed unwrap is a failed test.
#![allow(clippy::unwrap_used)]

mod util;

use util::{Proc, namespace, read_trace, shm_files, temp_path};

/// The `step` objects of a trace, in order.
fn steps(trace: &[serde_json::Value]) -> Vec<serde_json::Value> {
    trace
        .iter()
        .map(|l| serde_json::json!({"episode": l["episode"], "step": l["step"]}))
        .collect()
}

// The default episode through the processes equals the in-process run of the
// same `shared` logic with the same seed, step for step.
#[test]
fn a_run_through_the_processes_matches_the_in_process_run() {
    let ns = namespace();
    let (process_trace, simulated_trace) = (temp_path("run.jsonl"), temp_path("sim.jsonl"));
    let mut run = Proc::start(
        "orchestrator",
        &[
            "run",
            "--namespace",
            &ns,
            "--seed",
            "7",
            "--episodes",
            "3",
            "--trace",
            process_trace.to_str().unwrap(),
        ],
        Some(&ns),
    );
    let (status, stdout) = run.wait();
    assert!(
        status.success(),
        "orchestrator failed: {status}\n{stdout}\n{}",
        run.stderr.join("\n")
    );
    assert!(stdout.contains("summary: run"), "{stdout}");
    assert!(stdout.contains("refusals 0"), "{stdout}");
    let mut sim = Proc::start(
        "orchestrator",
        &[
            "simulate",
            "--seed",
            "7",
            "--episodes",
            "3",
            "--trace",
            simulated_trace.to_str().unwrap(),
        ],
        None,
    );
    let (status, _) = sim.wait();
    assert!(status.success());
    let a = steps(&read_trace(&process_trace));
    let b = steps(&read_trace(&simulated_trace));
    assert!(!a.is_empty());
    assert_eq!(a.len(), b.len(), "different numbers of steps");
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(x, y, "the process run and the in-process run differ");
    }
    assert!(
        shm_files(&ns).is_empty(),
        "left in /dev/shm: {:?}",
        shm_files(&ns)
    );
    let _ = std::fs::remove_file(process_trace);
    let _ = std::fs::remove_file(simulated_trace);
}

// Bad command-line input: a clear message and exit code 2, never a panic.
#[test]
fn bad_command_line_input_exits_with_code_2() {
    for (args, needle) in [
        (vec!["run", "--policy", "bogus"], "unknown selection policy"),
        (
            vec!["run", "--scenario", "/nonexistent/s.toml"],
            "cannot read scenario file",
        ),
        (vec!["run", "--budget", "-1"], "not a budget"),
        (vec!["run", "--namespace", "no/slash"], "namespace"),
        (vec!["simulate", "--budget", "-1"], "not a budget"),
    ] {
        let mut p = Proc::start("orchestrator", &args, None);
        let (status, _) = p.wait();
        assert_eq!(status.code(), Some(2), "{args:?}: {}", p.stderr.join("\n"));
        let text = p.stderr.join("\n");
        assert!(text.contains(needle), "{args:?}: {text}");
        assert!(!text.contains("panicked"), "{args:?}: {text}");
    }
    for (bin, args) in [
        ("robot", vec!["--policy", "bogus"]),
        ("uav-swarm", vec!["--id", "x", "--cell", "3"]),
    ] {
        let mut p = Proc::start(bin, &args, None);
        let (status, _) = p.wait();
        assert_eq!(status.code(), Some(2), "{bin} {args:?}");
    }
}

// The orchestrator is the only budget authority: over-budget, duplicate,
// unknown-id, wrong-step and too-many requests are refused with their reason;
// a refused request costs nothing; the ledger never exceeds the budget.
#[test]
fn the_orchestrator_refuses_bad_perception_requests_with_their_reason() {
    use shared::ipc::{Refusal, ReplyKind, RequestKind};
    use util::fake_robot::FakeRobot;

    let ns = namespace();
    let trace = temp_path("refusals.jsonl");
    let mut run = Proc::start(
        "orchestrator",
        &[
            "run",
            "--namespace",
            &ns,
            "--no-robot",
            "--max-requests-per-step",
            "6",
            "--trace",
            trace.to_str().unwrap(),
        ],
        Some(&ns),
    );
    run.wait_for_line("waiting for a robot");
    let robot = FakeRobot::connect(&ns);
    let grid = shared::grid::GridWorld::new(&shared::scenario::Scenario::paper()).unwrap();
    let mut hello = FakeRobot::request(RequestKind::Hello, 0, 0);
    hello.fingerprint = grid.pomdp().fingerprint();
    let welcome = robot.exchange(hello);
    assert_eq!(welcome.kind, ReplyKind::Welcome.code());
    assert_eq!(welcome.budget, 2.0);
    let moved = robot.exchange(FakeRobot::request(RequestKind::Act, 0, 0));
    assert_eq!(moved.kind, ReplyKind::Moved.code());
    let refusal = |r: &shared::ipc::OrchestratorReply| Refusal::from_code(r.refusal).unwrap();
    for (uavs, step, expect) in [
        (vec![0, 1, 2], 0, Refusal::OverBudget),
        (vec![3, 3], 0, Refusal::DuplicateUav),
        (vec![99], 0, Refusal::UnknownUav),
        (vec![0], 5, Refusal::WrongStep),
    ] {
        let reply = robot.exchange(FakeRobot::perceive(0, step, &uavs));
        assert_eq!(reply.kind, ReplyKind::Refused.code(), "{uavs:?}");
        assert_eq!(refusal(&reply), expect, "{uavs:?}");
        assert_eq!(reply.spent, 0.0, "a refused request costs nothing");
    }
    let granted = robot.exchange(FakeRobot::perceive(0, 0, &[0, 1]));
    assert_eq!(granted.kind, ReplyKind::Readings.code());
    assert_eq!(refusal(&granted), Refusal::None);
    assert_eq!(granted.spent, 2.0);
    assert_eq!(granted.missing[..2], [0, 0]);
    // The budget is spent: one more UAV does not fit.
    let over = robot.exchange(FakeRobot::perceive(0, 0, &[2]));
    assert_eq!(refusal(&over), Refusal::OverBudget);
    // Six requests are allowed this step; this is the seventh.
    let too_many = robot.exchange(FakeRobot::perceive(0, 0, &[4]));
    assert_eq!(refusal(&too_many), Refusal::TooManyRequests);
    robot.exchange_bye();
    let (status, _) = run.wait();
    assert_eq!(status.code(), Some(1), "{}", run.stderr.join("\n"));
    assert!(
        run.stderr
            .iter()
            .any(|l| l.contains("the robot left the run"))
    );
    let lines = read_trace(&trace);
    assert_eq!(lines.len(), 1);
    let ledger = &lines[0]["ledger"]["requests"];
    let spent: f64 = ledger
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["cost"].as_f64().unwrap())
        .sum();
    assert_eq!(spent, 2.0);
    assert_eq!(ledger.as_array().unwrap().len(), 7);
    // The fake robot is this test's own node: drop it (and the node counter
    // file every node of a namespace shares) before looking.
    drop(robot);
    shared::ipc::remove_run_leftovers(&shared::ipc::Namespace::new(&ns).unwrap());
    assert!(shm_files(&ns).is_empty(), "{:?}", shm_files(&ns));
    let _ = std::fs::remove_file(trace);
}

// Ctrl-C or SIGTERM of the orchestrator stops every process of the run and
// leaves nothing in /dev/shm.
#[test]
fn sigterm_stops_the_whole_run_and_leaves_nothing_behind() {
    let ns = namespace();
    let mut run = Proc::start(
        "orchestrator",
        &[
            "run",
            "--namespace",
            &ns,
            "--episodes",
            "0",
            "--step-interval",
            "20ms",
        ],
        Some(&ns),
    );
    run.wait_for_line("episode 0 starts");
    let pids: Vec<u32> = run
        .stderr
        .iter()
        .filter_map(|l| l.split("(pid ").nth(1))
        .filter_map(|rest| rest.split(|c: char| !c.is_ascii_digit()).next())
        .filter_map(|digits| digits.parse().ok())
        .collect();
    assert_eq!(pids.len(), 13, "robot and 12 UAVs: {:?}", run.stderr);
    assert!(pids.iter().all(|&p| util::alive(p)));
    run.signal(libc::SIGTERM);
    let (status, _) = run.wait();
    assert_eq!(status.code(), Some(130), "{}", run.stderr.join("\n"));
    assert!(
        pids.iter().all(|&p| !util::alive(p)),
        "children still alive: {:?}",
        pids.iter().filter(|&&p| util::alive(p)).collect::<Vec<_>>()
    );
    assert!(shm_files(&ns).is_empty(), "{:?}", shm_files(&ns));
}
