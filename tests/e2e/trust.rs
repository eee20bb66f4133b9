//! The orchestrator is the only authority of its run: bad perception
//! requests are refused with their reason, and only the run's own processes
//! act in it (a second robot, forged announcements and foreign clients are
//! refused and counted).

use crate::util::{Cmd, namespace, read_trace, shm_files, stats_when, temp_path, uav_pid};

// The orchestrator is the only budget authority: over-budget, duplicate,
// unknown-id, wrong-step and too-many requests are refused with their reason;
// a refused request costs nothing; the ledger never exceeds the budget.
#[test]
fn the_orchestrator_refuses_bad_perception_requests_with_their_reason() {
    use crate::util::fake_robot::FakeRobot;
    use ipc::{Refusal, ReplyKind, RequestKind};

    let ns = namespace();
    let trace = temp_path("refusals.jsonl");
    let mut run = Cmd::run(&ns)
        .arg("--no-robot")
        .flag("--max-requests-per-step", 6)
        .trace(trace.display())
        .start();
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
    let refusal = |r: &ipc::OrchestratorReply| Refusal::from_code(r.refusal).unwrap();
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
    ipc::remove_run_leftovers(&ipc::Namespace::new(&ns).unwrap());
    assert!(shm_files(&ns).is_empty(), "{:?}", shm_files(&ns));
    let _ = std::fs::remove_file(trace);
}

/// Sends one announcement on run `ns`'s roster from this test process (a
/// process that is no UAV of the run) and returns the orchestrator's status.
fn forged_announcement(ns: &str, announce: ipc::Announce) -> ipc::AnnounceStatus {
    use ipc::{self, Capacity, Open, Wake};
    let node = crate::util::peer_node(ns, "forger");
    let client = ipc::roster_service(&node, Capacity::new(1).unwrap(), Open::Existing)
        .unwrap()
        .client_builder()
        .create()
        .unwrap();
    let wakes = crate::util::peer_wakes(ns, "forger");
    let notifier = crate::util::orchestrator_notifier(&node, &wakes);
    let pending = client
        .loan_uninit()
        .unwrap()
        .write_payload(announce)
        .send()
        .unwrap();
    notifier.ring(Wake::Announce).unwrap();
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(10);
    loop {
        if let Some(reply) = pending.receive().unwrap() {
            return ipc::AnnounceStatus::from_code(reply.status).unwrap();
        }
        assert!(std::time::Instant::now() < deadline, "no answer");
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
}

// Only the run's own processes act in it (issue 10, section 2): a second
// robot, requests from another client of the control channel, a forged
// leave and a ghost announcement with someone else's pid are all refused
// and counted, and the run goes on untouched.
#[test]
fn only_the_runs_own_processes_act_in_it() {
    use crate::util::fake_robot::FakeRobot;
    use ipc::{Announce, AnnounceKind, AnnounceStatus, PatrolWire, Refusal, ReplyKind};
    use ipc::{RequestKind, SensorWire};

    let ns = namespace();
    let stats = temp_path("rogue-stats.json");
    let mut run = Cmd::run(&ns)
        .arg("--no-robot")
        .flag("--stats", stats.display())
        .start();
    run.wait_for_line("waiting for a robot");
    let robot = FakeRobot::connect(&ns);
    let grid = shared::grid::GridWorld::new(&shared::scenario::Scenario::paper()).unwrap();
    let mut hello = FakeRobot::request(RequestKind::Hello, 0, 0);
    hello.fingerprint = grid.pomdp().fingerprint();
    assert_eq!(robot.exchange(hello).kind, ReplyKind::Welcome.code());
    run.wait_for_line("all scenario UAVs joined");
    assert_eq!(
        robot
            .exchange(FakeRobot::request(RequestKind::Act, 0, 0))
            .kind,
        ReplyKind::Moved.code()
    );
    // A second robot: its Hello and 50 perception requests are refused.
    let intruder = FakeRobot::connect(&ns);
    let refusal = |r: &ipc::OrchestratorReply| Refusal::from_code(r.refusal).unwrap();
    assert_eq!(refusal(&intruder.exchange(hello)), Refusal::NotTheRobot);
    for _ in 0..50 {
        let r = intruder.exchange(FakeRobot::perceive(0, 0, &[0, 1]));
        assert_eq!(refusal(&r), Refusal::NotTheRobot);
    }
    // The robot's own request is neither refused nor charged for them.
    let granted = robot.exchange(FakeRobot::perceive(0, 0, &[0, 1]));
    assert_eq!(refusal(&granted), Refusal::None);
    assert_eq!(granted.spent, 2.0);
    // A forged leave of UAV 3 and a ghost with pid 1 and a perfect sensor.
    let patrol = PatrolWire::fixed(0).unwrap();
    let sensor = SensorWire {
        fov: 3,
        reserved: 0,
        hit: 1.0,
        in_view_other: 0.0,
    };
    let leave = Announce {
        kind: AnnounceKind::Leave.code(),
        uav_id: 3,
        pid: uav_pid(&run, 3),
        source: ipc::GRID_SENSOR,
        fingerprint: 0,
        cost: 1.0,
        sensor,
        patrol,
        inbox: ipc::InboxKind::RunPath.code(),
        reserved: 0,
    };
    assert_eq!(forged_announcement(&ns, leave), AnnounceStatus::NotYours);
    let ghost = Announce {
        kind: AnnounceKind::Join.code(),
        uav_id: 77,
        pid: 1,
        cost: 1e-6,
        ..leave
    };
    assert_eq!(forged_announcement(&ns, ghost), AnnounceStatus::NotYours);
    // UAV 3 is still attached, the ghost never was.
    assert_eq!(
        robot
            .exchange(FakeRobot::request(RequestKind::Act, 0, 1))
            .kind,
        ReplyKind::Moved.code()
    );
    assert_eq!(
        refusal(&robot.exchange(FakeRobot::perceive(0, 1, &[3]))),
        Refusal::None
    );
    assert_eq!(
        refusal(&robot.exchange(FakeRobot::perceive(0, 1, &[77]))),
        Refusal::UnknownUav
    );
    robot.exchange_bye();
    let (status, _) = run.wait();
    assert_eq!(status.code(), Some(1), "{}", run.stderr.join("\n"));
    let stats: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    assert_eq!(stats["rogue_requests"], 53, "{stats}");
    assert_eq!(stats["refusals"]["too_many_requests"], 0);
    assert_eq!(stats["leaves"], 0);
    drop(robot);
    drop(intruder);
    ipc::remove_run_leftovers(&ipc::Namespace::new(&ns).unwrap());
    assert!(shm_files(&ns).is_empty(), "{:?}", shm_files(&ns));
}

// A second `robot` process started in a running namespace is refused and
// exits; the live run goes on.
#[test]
fn a_second_robot_cannot_end_a_live_run() {
    let ns = namespace();
    let stats = temp_path("second-robot-stats.json");
    let mut run = Cmd::run(&ns)
        .episodes(0)
        .step_interval("5ms")
        .flag("--stats", stats.display())
        .start();
    run.wait_for_line("episode 0 starts");
    let mut second = Cmd::robot(&ns).guard(&ns).start();
    let (status, _) = second.wait();
    assert!(!status.success(), "the second robot was accepted");
    assert!(
        second.stderr.iter().any(|l| l.contains("refused")),
        "{}",
        second.stderr.join("\n")
    );
    let before = stats_when(&stats, |s| s["rogue_requests"].as_u64() >= Some(1));
    // Its Hello was refused, and counted by reason.
    assert_eq!(
        before["refusals"]["not_the_robot"], before["rogue_requests"],
        "{before}"
    );
    let steps = before["steps"].as_u64().unwrap();
    stats_when(&stats, |s| s["steps"].as_u64() > Some(steps + 20));
    run.signal(libc::SIGINT);
    let (status, _) = run.wait();
    assert_eq!(status.code(), Some(130), "{}", run.stderr.join("\n"));
}
