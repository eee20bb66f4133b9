//! End-to-end tests: they start the real `orchestrator`, `robot` and
//! `uav-swarm` processes (built from the current source first), each run in
//! a namespace of its own, and clean up after themselves even when an
//! assertion fails.

// Test code: a failed unwrap is a failed test.
#![allow(clippy::unwrap_used)]

mod util;

use util::{
    Proc, StudyNamespaces, comparable, namespace, read_trace, shm_files, stats_when, study_files,
    temp_path, uav_pid,
};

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
        (
            vec!["experiment", "--arms", "greedy-x"],
            "unknown arm 'greedy-x'",
        ),
        (vec!["experiment", "--arms", "none,none"], "listed twice"),
        (
            vec!["experiment", "--beta-sweep", "0,-1"],
            "not a cost exponent",
        ),
        (vec!["experiment", "--runs", "0"], "--runs"),
        (
            vec!["experiment", "--jobs", "0"],
            "0 jobs would run nothing",
        ),
        (vec!["experiment", "--jobs", "65"], "1..=64"),
        (
            vec!["experiment", "--namespace", "a-very-long-study-prefix"],
            "PREFIX-ARM-BLOCK",
        ),
    ] {
        let mut p = Proc::start("orchestrator", &args, None);
        let (status, _) = p.wait();
        assert_eq!(status.code(), Some(2), "{args:?}: {}", p.stderr.join("\n"));
        let text = p.stderr.join("\n");
        assert!(text.contains(needle), "{args:?}: {text}");
        assert!(!text.contains("panicked"), "{args:?}: {text}");
    }
    // Every binary says bad flags under its own name, a long value cut.
    let long = "x".repeat(100_000);
    for (bin, args, needle) in [
        (
            "robot",
            vec!["--policy", "bogus"],
            "unknown selection policy",
        ),
        ("robot", vec!["--bogus"], "unexpected argument '--bogus'"),
        (
            "robot",
            vec!["--policy", long.as_str()],
            "... (100000 bytes)",
        ),
        ("uav-swarm", vec!["--id", "x", "--cell", "3"], "'--id <ID>'"),
    ] {
        let mut p = Proc::start(bin, &args, None);
        let (status, _) = p.wait();
        let text = p.stderr.join("\n");
        assert_eq!(status.code(), Some(2), "{bin} {args:?}: {text}");
        assert!(text.starts_with(&format!("{bin}: error: ")), "{text}");
        assert!(text.contains(needle), "{bin} {args:?}: {text}");
        assert!(text.len() < 1000, "{} bytes of error", text.len());
    }
    // --help and --version are no errors.
    for bin in ["orchestrator", "robot", "uav-swarm"] {
        for flag in ["--help", "--version"] {
            let mut p = Proc::start(bin, &[flag], None);
            let (status, stdout) = p.wait();
            assert_eq!(status.code(), Some(0), "{bin} {flag}");
            assert!(!stdout.is_empty(), "{bin} {flag}");
        }
    }
}

// The orchestrator is the only budget authority: over-budget, duplicate,
// unknown-id, wrong-step and too-many requests are refused with their reason;
// a refused request costs nothing; the ledger never exceeds the budget.
#[test]
fn the_orchestrator_refuses_bad_perception_requests_with_their_reason() {
    use ipc::{Refusal, ReplyKind, RequestKind};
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

/// The pids the orchestrator logged for the robot and the UAVs it started.
fn child_pids(run: &Proc) -> Vec<u32> {
    run.stderr
        .iter()
        .filter(|l| l.starts_with("orchestrator:"))
        .filter_map(|l| l.split("(pid ").nth(1))
        .filter_map(|rest| rest.split(|c: char| !c.is_ascii_digit()).next())
        .filter_map(|digits| digits.parse().ok())
        .collect()
}

/// A paced run of the default scenario that goes on until stopped, once its
/// first episode has started; and the pids of the robot and the 12 UAVs.
fn endless_run(ns: &str) -> (Proc, Vec<u32>) {
    endless_run_with(ns, &[])
}

/// [`endless_run`] with more arguments.
fn endless_run_with(ns: &str, extra: &[&str]) -> (Proc, Vec<u32>) {
    let mut args = vec![
        "run",
        "--namespace",
        ns,
        "--episodes",
        "0",
        "--step-interval",
        "20ms",
    ];
    args.extend_from_slice(extra);
    let mut run = Proc::start("orchestrator", &args, Some(ns));
    run.wait_for_line("episode 0 starts");
    let pids = child_pids(&run);
    assert_eq!(pids.len(), 13, "robot and 12 UAVs: {:?}", run.stderr);
    assert!(pids.iter().all(|&p| util::alive(p)));
    (run, pids)
}

// Ctrl-C (SIGINT to the whole process group, as a terminal sends it) or
// SIGTERM of the orchestrator alone: every process of the run stops and
// nothing is left in /dev/shm.
#[test]
fn ctrl_c_or_sigterm_stops_the_whole_run_and_leaves_nothing_behind() {
    for (signal, whole_group) in [(libc::SIGTERM, false), (libc::SIGINT, true)] {
        let ns = namespace();
        let (mut run, pids) = endless_run(&ns);
        let sent = std::time::Instant::now();
        if whole_group {
            run.signal_group(signal);
        } else {
            run.signal(signal);
        }
        let (status, _) = run.wait();
        eprintln!("signal {signal}: the run ended in {:?}", sent.elapsed());
        assert_eq!(status.code(), Some(130), "{}", run.stderr.join("\n"));
        assert!(
            pids.iter().all(|&p| !util::alive(p)),
            "children still alive: {:?}",
            pids.iter().filter(|&&p| util::alive(p)).collect::<Vec<_>>()
        );
        assert!(shm_files(&ns).is_empty(), "{:?}", shm_files(&ns));
    }
}

/// The paper's scenario without its UAVs, written to a file: UAVs attached
/// by hand are then the only sources.
fn scenario_without_uavs() -> util::TempPath {
    let mut scenario = shared::scenario::Scenario::paper();
    scenario.uavs.clear();
    let path = temp_path(&format!("no-uavs-{}.toml", namespace()));
    std::fs::write(&path, scenario.to_toml()).unwrap();
    path
}

/// A paced run of the paper's scenario without UAVs, writing a trace, once
/// its first episode has started; and the scenario and trace files.
fn paced_run_without_uavs(
    ns: &str,
    episodes: &str,
    interval: &str,
) -> (Proc, util::TempPath, util::TempPath) {
    paced_run_without_uavs_with(ns, episodes, interval, &[])
}

/// [`paced_run_without_uavs`] with more arguments.
fn paced_run_without_uavs_with(
    ns: &str,
    episodes: &str,
    interval: &str,
    extra: &[&str],
) -> (Proc, util::TempPath, util::TempPath) {
    let scenario = scenario_without_uavs();
    let trace = temp_path(&format!("trace-{ns}.jsonl"));
    let mut args = vec![
        "run",
        "--namespace",
        ns,
        "--scenario",
        scenario.to_str().unwrap(),
        "--episodes",
        episodes,
        "--step-interval",
        interval,
        "--trace",
        trace.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let mut run = Proc::start("orchestrator", &args, Some(ns));
    run.wait_for_line("episode 0 starts");
    (run, scenario, trace)
}

/// The steps of a trace that asked `uav`, and those with a missing reading.
fn asked_steps(trace: &[serde_json::Value], uav: u64) -> (Vec<usize>, Vec<usize>) {
    let mut asked = Vec::new();
    let mut missing = Vec::new();
    for (i, line) in trace.iter().enumerate() {
        let step = &line["step"];
        if step["asked"]
            .as_array()
            .unwrap()
            .iter()
            .any(|v| v.as_u64() == Some(uav))
        {
            asked.push(i);
        }
        if step["readings"]
            .as_array()
            .unwrap()
            .iter()
            .any(|v| v.is_null())
        {
            missing.push(i);
        }
    }
    (asked, missing)
}

// A UAV attached by hand while the orchestrator runs joins from the next
// step, and is asked when it is the best (here the only) choice; a UAV that
// leaves with Ctrl-C leaves cleanly.
#[test]
fn a_uav_attached_mid_run_is_asked_from_the_next_step() {
    let ns = namespace();
    let (mut run, scenario, trace) = paced_run_without_uavs(&ns, "4", "25ms");
    let mut uav = Proc::start(
        "uav-swarm",
        &[
            "--namespace",
            &ns,
            "--id",
            "13",
            "--ring",
            "outer",
            "--phase",
            "3",
        ],
        None,
    );
    uav.wait_for_line("joined run");
    run.wait_for_line("UAV 13 joined");
    let (status, stdout) = run.wait();
    assert!(status.success(), "{stdout}\n{}", run.stderr.join("\n"));
    let (status, _) = uav.wait();
    assert!(status.success(), "the UAV leaves when the run ends");
    let lines = read_trace(&trace);
    let (asked, missing) = asked_steps(&lines, 13);
    assert!(!asked.is_empty(), "UAV 13 was never asked");
    let first = asked[0];
    assert!(first > 0, "the UAV joined while the run was going");
    // From its first step on, it is asked at every step: the only source.
    assert_eq!(asked, (first..lines.len()).collect::<Vec<_>>());
    assert!(missing.is_empty());
    assert!(shm_files(&ns).is_empty(), "{:?}", shm_files(&ns));
    let _ = std::fs::remove_file(trace);
    let _ = std::fs::remove_file(scenario);
}

/// Four cells of the paper's map where a view of side 7 is whole.
const WIDE_CELLS: [&str; 4] = ["27", "28", "35", "36"];

/// A UAV over `cell` with a view of side 7 (up to 50 reading classes: 64 x
/// 50^3 entries of joint table fit the cap of 2^26, 64 x 50^4 do not) and
/// the least cost there is.
fn cheap_wide_uav(ns: &str, id: &str, cell: &str) -> Proc {
    let args = [
        "--namespace",
        ns,
        "--id",
        id,
        "--cell",
        cell,
        "--fov",
        "7",
        "--cost",
        "0.000001",
    ];
    Proc::start("uav-swarm", &args, None)
}

// Cheap UAVs with wide views attached to a run whose policy searches sets
// whole: each is admitted while every set the budget affords keeps its joint
// table within the cap, and the first that would pass it is refused with
// the reason; the robot never meets a selection it cannot make, and the run
// goes on (it used to end with the robot's "joint readings ... need a table
// of more than 67108864 entries"). Under greedy, which caps its own sets,
// the same UAV joins.
#[test]
fn a_join_that_would_pass_the_selection_caps_is_refused_and_the_run_goes_on() {
    for (policy, refused) in [("optimal", true), ("random-4", true), ("greedy", false)] {
        let ns = namespace();
        let stats = temp_path(&format!("stats-{ns}.json"));
        let (mut run, scenario, trace) = paced_run_without_uavs_with(
            &ns,
            "0",
            "5ms",
            &["--policy", policy, "--stats", stats.to_str().unwrap()],
        );
        let mut uavs = Vec::new();
        for (k, cell) in WIDE_CELLS.into_iter().enumerate() {
            let id = (20 + k).to_string();
            let mut uav = cheap_wide_uav(&ns, &id, cell);
            if k < 3 || !refused {
                uav.wait_for_line("joined run");
                run.wait_for_line(&format!("UAV {id} joined"));
                uavs.push(uav);
            } else {
                let (status, _) = uav.wait();
                assert_eq!(status.code(), Some(2), "{}", uav.stderr.join("\n"));
                assert!(
                    uav.stderr
                        .iter()
                        .any(|l| l.contains("would pass the selection caps")),
                    "{}",
                    uav.stderr.join("\n")
                );
                let line = run.wait_for_line(&format!("UAV {id} refused"));
                assert!(line.contains("more than the cap of 67108864"), "{line}");
            }
        }
        // The run goes on: ten more steps with every UAV in the roster.
        let now = stats_when(&stats, |s| s["joins"].as_u64() == Some(uavs.len() as u64));
        let steps = now["steps"].as_u64().expect("steps");
        stats_when(&stats, |s| s["steps"].as_u64() >= Some(steps + 10));
        run.signal(libc::SIGINT);
        let (status, _) = run.wait();
        assert_eq!(status.code(), Some(130), "{}", run.stderr.join("\n"));
        assert!(
            !run.stderr.iter().any(|l| l.contains("cannot choose")),
            "{}",
            run.stderr.join("\n")
        );
        for mut uav in uavs {
            let (status, _) = uav.wait();
            assert!(status.success(), "{}", uav.stderr.join("\n"));
        }
        assert!(shm_files(&ns).is_empty(), "{:?}", shm_files(&ns));
        let _ = std::fs::remove_file(trace);
        let _ = std::fs::remove_file(scenario);
    }
}

// A robot started by hand with another policy than the orchestrator's: the
// orchestrator admits joins by its own (greedy) policy, so the robot's
// optimal search meets a set it cannot take. It asks nothing at such steps,
// says so once, and the run goes on.
#[test]
fn a_robot_whose_policy_cannot_choose_asks_nothing_and_the_run_goes_on() {
    let ns = namespace();
    let scenario = scenario_without_uavs();
    let stats = temp_path(&format!("stats-{ns}.json"));
    let mut run = Proc::start(
        "orchestrator",
        &[
            "run",
            "--namespace",
            &ns,
            "--scenario",
            scenario.to_str().unwrap(),
            "--no-robot",
            "--episodes",
            "0",
            "--step-interval",
            "5ms",
            "--stats",
            stats.to_str().unwrap(),
        ],
        Some(&ns),
    );
    run.wait_for_line("waiting for a robot");
    let mut robot = Proc::start(
        "robot",
        &[
            "--namespace",
            &ns,
            "--scenario",
            scenario.to_str().unwrap(),
            "--policy",
            "optimal",
        ],
        Some(&ns),
    );
    run.wait_for_line("episode 0 starts");
    // Optimal fails to extend a set of 4 (64 x 50^4 entries) when a fifth
    // candidate is there.
    let mut uavs = Vec::new();
    for (k, cell) in WIDE_CELLS.into_iter().chain(["27"]).enumerate() {
        let id = (20 + k).to_string();
        let mut uav = cheap_wide_uav(&ns, &id, cell);
        uav.wait_for_line("joined run");
        uavs.push(uav);
    }
    let line = robot.wait_for_line("cannot choose");
    assert!(line.contains("it asks no UAV at such steps"), "{line}");
    // Ten more steps (each pays the search up to the set it cannot take).
    let now = stats_when(&stats, |s| s["joins"].as_u64() == Some(5));
    let steps = now["steps"].as_u64().expect("steps");
    stats_when(&stats, |s| s["steps"].as_u64() >= Some(steps + 10));
    // A robot started by hand is stopped by hand.
    robot.signal(libc::SIGINT);
    let (status, _) = robot.wait();
    assert_eq!(status.code(), Some(130), "{}", robot.stderr.join("\n"));
    assert!(
        !robot.stderr.iter().any(|l| l.contains("error")),
        "{}",
        robot.stderr.join("\n")
    );
    // The run ends on its own SIGINT (130), or, if it saw the robot's
    // goodbye or exit first, on the robot's leaving (1, said so): the robot
    // was stopped first.
    run.signal(libc::SIGINT);
    let (status, _) = run.wait();
    let left = run
        .stderr
        .iter()
        .any(|l| l.contains("the robot left the run") || l.contains("the robot process exited"));
    assert!(
        status.code() == Some(130) || (status.code() == Some(1) && left),
        "{status:?}: {}",
        run.stderr.join("\n")
    );
    for mut uav in uavs {
        let (status, _) = uav.wait();
        assert!(status.success(), "{}", uav.stderr.join("\n"));
    }
    assert!(shm_files(&ns).is_empty(), "{:?}", shm_files(&ns));
}

// A UAV SIGKILLed while the orchestrator waits for its reading: the step
// completes with the reading marked missing, the roster drops the UAV, its
// shared memory is reclaimed, and the run goes on to its end.
#[test]
fn a_uav_killed_mid_step_is_reported_missing_and_the_run_goes_on() {
    let ns = namespace();
    let (mut run, scenario, trace) = paced_run_without_uavs(&ns, "3", "10ms");
    // Dies by SIGKILL on its 3rd request, without replying.
    let mut uav = Proc::start(
        "uav-swarm",
        &[
            "--namespace",
            &ns,
            "--id",
            "5",
            "--cell",
            "27",
            "--die-on-request",
            "3",
        ],
        None,
    );
    run.wait_for_line("died; it is dropped from the roster");
    let (status, _) = uav.wait();
    assert_eq!(status.code(), None, "killed by a signal");
    let (status, stdout) = run.wait();
    assert!(status.success(), "{stdout}\n{}", run.stderr.join("\n"));
    assert!(stdout.contains("missing readings 1"), "{stdout}");
    let lines = read_trace(&trace);
    let (asked, missing) = asked_steps(&lines, 5);
    assert_eq!(asked.len(), 3, "asked twice, then the fatal third time");
    assert_eq!(missing, vec![asked[2]]);
    assert!(shm_files(&ns).is_empty(), "{:?}", shm_files(&ns));
    let _ = std::fs::remove_file(trace);
    let _ = std::fs::remove_file(scenario);
}

// SIGKILL of the orchestrator: the robot and the UAVs notice and exit; the
// `cleanup` command removes what the dead orchestrator left; a new run in the
// same namespace starts cleanly.
#[test]
fn a_killed_orchestrator_takes_its_run_down_and_cleanup_recovers() {
    let ns = namespace();
    let (mut run, pids) = endless_run(&ns);
    run.signal(libc::SIGKILL);
    let _ = run.wait();
    let deadline = std::time::Instant::now() + util::PATIENCE;
    while pids.iter().any(|&p| util::alive(p)) {
        assert!(
            std::time::Instant::now() < deadline,
            "children outlived the orchestrator"
        );
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    assert!(
        !shm_files(&ns).is_empty(),
        "a SIGKILLed orchestrator leaves its files"
    );
    let mut cleanup = Proc::start("orchestrator", &["cleanup", "--namespace", &ns], None);
    let (status, stdout) = cleanup.wait();
    assert!(status.success(), "{stdout}");
    assert!(shm_files(&ns).is_empty(), "{:?}", shm_files(&ns));
    let mut again = Proc::start("orchestrator", &["run", "--namespace", &ns], Some(&ns));
    let (status, _) = again.wait();
    assert!(status.success(), "{}", again.stderr.join("\n"));
}

// Two runs with the same seed, at the same time, in different namespaces:
// no crosstalk, identical traces.
#[test]
fn two_runs_at_once_with_one_seed_give_one_trace() {
    let (a, b) = (namespace(), namespace());
    let (ta, tb) = (
        temp_path(&format!("{a}.jsonl")),
        temp_path(&format!("{b}.jsonl")),
    );
    let args = |ns: &str, t: &std::path::Path| {
        vec![
            "run".to_string(),
            "--namespace".into(),
            ns.into(),
            "--seed".into(),
            "11".into(),
            "--episodes".into(),
            "2".into(),
            "--trace".into(),
            t.to_str().unwrap().into(),
        ]
    };
    let (args_a, args_b) = (args(&a, &ta), args(&b, &tb));
    let mut run_a = Proc::start(
        "orchestrator",
        &args_a.iter().map(String::as_str).collect::<Vec<_>>(),
        Some(&a),
    );
    let mut run_b = Proc::start(
        "orchestrator",
        &args_b.iter().map(String::as_str).collect::<Vec<_>>(),
        Some(&b),
    );
    let (sa, _) = run_a.wait();
    let (sb, _) = run_b.wait();
    assert!(
        sa.success() && sb.success(),
        "{}\n{}",
        run_a.stderr.join("\n"),
        run_b.stderr.join("\n")
    );
    assert_eq!(steps(&read_trace(&ta)), steps(&read_trace(&tb)));
    assert!(shm_files(&a).is_empty() && shm_files(&b).is_empty());
    let _ = std::fs::remove_file(ta);
    let _ = std::fs::remove_file(tb);
}

// Ctrl-C while the robot is still planning (a long PBVI run): every process
// stops and nothing is left behind.
#[test]
fn ctrl_c_while_the_robot_plans_stops_everything() {
    let ns = namespace();
    let mut scenario = shared::scenario::Scenario::paper();
    // Minutes of planning, within the planning-work cap
    // (limits::MAX_PLANNING_WORK: 100 x 1200^2 x 64 cells = 9.2e9).
    scenario.planning.beliefs = shared::scenario::PlanningBeliefs::Uniform {
        count: 1200,
        seed: 1,
    };
    scenario.planning.epsilon = 1e-12;
    scenario.planning.max_iterations = 100;
    let path = temp_path(&format!("slow-plan-{ns}.toml"));
    std::fs::write(&path, scenario.to_toml()).unwrap();
    let mut run = Proc::start(
        "orchestrator",
        &[
            "run",
            "--namespace",
            &ns,
            "--scenario",
            path.to_str().unwrap(),
        ],
        Some(&ns),
    );
    run.wait_for_line("all scenario UAVs joined");
    assert!(
        !run.stderr.iter().any(|l| l.contains("robot: planned")),
        "planning should still be running"
    );
    let pids = child_pids(&run);
    assert_eq!(pids.len(), 13);
    let sent = std::time::Instant::now();
    run.signal_group(libc::SIGINT);
    let (status, _) = run.wait();
    eprintln!(
        "Ctrl-C during planning: the run ended in {:?}",
        sent.elapsed()
    );
    assert_eq!(status.code(), Some(130), "{}", run.stderr.join("\n"));
    assert!(pids.iter().all(|&p| !util::alive(p)));
    assert!(shm_files(&ns).is_empty(), "{:?}", shm_files(&ns));
    let _ = std::fs::remove_file(path);
}

/// The numbers of one CSV line.
fn csv_rows(text: &str) -> Vec<std::collections::BTreeMap<String, String>> {
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    lines
        .map(|l| {
            header
                .iter()
                .map(|h| h.to_string())
                .zip(l.split(',').map(str::to_string))
                .collect()
        })
        .collect()
}

// A small study through the processes: its files exist, parse and agree with
// each other and with the terminal table; the ledger shows no refusal and
// never more than k UAVs per step; lazy greedy reproduces greedy; nothing is
// left in shared memory.
#[test]
fn a_small_experiment_writes_files_that_agree() {
    let ns = namespace();
    let arms = ["none", "random-2", "greedy-1", "greedy-2", "lazy-2"];
    let _cleanup = StudyNamespaces(ns.clone());
    let out = temp_path("experiment");
    let _ = std::fs::remove_dir_all(&out);
    let mut exp = Proc::start(
        "orchestrator",
        &[
            "experiment",
            "--runs",
            "4",
            "--seed",
            "3",
            "--arms",
            &arms.join(","),
            "--namespace",
            &ns,
            "--out",
            out.to_str().unwrap(),
        ],
        None,
    );
    let (status, table) = exp.wait();
    assert!(
        status.success(),
        "experiment failed: {status}\n{table}\n{}",
        exp.stderr.join("\n")
    );
    for file in [
        "results.csv",
        "runs.csv",
        "results.json",
        "table.txt",
        "fig2_visits.png",
        "fig2_visits.svg",
        "fig3_returns.png",
        "fig3_returns.svg",
        "entropy.png",
        "entropy.svg",
    ] {
        let path = out.join(file);
        assert!(
            std::fs::metadata(&path).is_ok_and(|m| m.len() > 0),
            "{file} is missing or empty"
        );
    }
    let csv = csv_rows(&std::fs::read_to_string(out.join("results.csv")).unwrap());
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("results.json")).unwrap()).unwrap();
    let summary = json["summary"].as_array().unwrap();
    assert_eq!(csv.len(), arms.len());
    assert_eq!(summary.len(), arms.len());
    assert_eq!(
        std::fs::read_to_string(out.join("table.txt")).unwrap(),
        table
    );
    for ((arm, row), js) in arms.iter().zip(&csv).zip(summary) {
        assert_eq!(row["arm"], *arm);
        assert_eq!(js["arm"], *arm);
        for key in [
            "mean_return",
            "se_return",
            "sd_return",
            "goal_rate",
            "uavs_per_step",
        ] {
            // serde_json's default float parser may be one ulp off.
            let from_csv: f64 = row[key].parse().unwrap();
            let from_json = js[key].as_f64().unwrap();
            assert!(
                (from_csv - from_json).abs() <= 1e-14 * from_csv.abs().max(1.0),
                "{arm} {key}: {from_csv} vs {from_json}"
            );
        }
        assert_eq!(row["runs"], "4");
        // The terminal table shows the same numbers, rounded.
        let line = table
            .lines()
            .find(|l| l.split_whitespace().next() == Some(*arm))
            .unwrap_or_else(|| panic!("no table row for {arm}:\n{table}"));
        let cells: Vec<&str> = line.split_whitespace().collect();
        let mean: f64 = row["mean_return"].parse().unwrap();
        let se: f64 = row["se_return"].parse().unwrap();
        assert_eq!(cells[1], format!("{mean:.3}"), "{line}");
        assert_eq!(cells[2], format!("{se:.3}"), "{line}");
        // The ledger: no refusals, never more than k UAVs per step.
        let k = match *arm {
            "none" => 0,
            "greedy-1" => 1,
            _ => 2,
        };
        assert_eq!(js["refusals"], 0, "{arm}");
        assert_eq!(js["missing"], 0, "{arm}");
        assert!(js["max_uavs"].as_u64().unwrap() <= k, "{arm}: {js}");
        assert!(
            js["max_spent"].as_f64().unwrap() <= k as f64 + 1e-9,
            "{arm}"
        );
    }
    // Greedy is audited against the optimum; Theorem 1's bound holds.
    let greedy2 = &summary[3];
    assert!(greedy2["mi_ratio_steps"].as_u64().unwrap() > 0);
    assert!(greedy2["mi_ratio_min"].as_f64().unwrap() >= 1.0 - (-0.5f64).exp());
    assert!(greedy2["mi_ratio_mean"].as_f64().unwrap() <= 1.0 + 1e-9);
    let checks = json["checks"].as_array().unwrap();
    assert!(checks.iter().all(|c| c["passed"] == true), "{checks:?}");
    assert!(
        checks.iter().any(|c| c["what"]
            .as_str()
            .unwrap()
            .starts_with("lazy-2 reproduces greedy-2")),
        "{checks:?}"
    );
    let runs = csv_rows(&std::fs::read_to_string(out.join("runs.csv")).unwrap());
    assert_eq!(runs.len(), arms.len() * 4);
    assert!(runs.iter().all(|r| r["refusals"] == "0"));
    // Per-run returns in the CSV and the JSON are the same numbers.
    for (r, j) in runs.iter().zip(json["runs"].as_array().unwrap()) {
        let a: f64 = r["discounted_return"].parse().unwrap();
        let b = j["discounted_return"].as_f64().unwrap();
        assert!((a - b).abs() <= 1e-14 * a.abs().max(1.0), "{a} vs {b}");
    }
    let left = study_files(&ns);
    assert!(left.is_empty(), "the study left {left:?}");
    let _ = std::fs::remove_dir_all(&out);
}

// One seed, one table: the same study twice gives the same summary.
#[test]
fn an_experiment_is_reproducible() {
    let ns = namespace();
    let _cleanup = StudyNamespaces(ns.clone());
    let mut tables = Vec::new();
    for round in 0..2 {
        let out = temp_path(&format!("experiment-repro-{round}"));
        let mut exp = Proc::start(
            "orchestrator",
            &[
                "experiment",
                "--runs",
                "3",
                "--seed",
                "11",
                "--arms",
                "random-1,greedy-2",
                "--namespace",
                &ns,
                "--no-figures",
                "--quiet",
                "--out",
                out.to_str().unwrap(),
            ],
            None,
        );
        let (status, _) = exp.wait();
        assert!(status.success(), "{}", exp.stderr.join("\n"));
        let csv = std::fs::read_to_string(out.join("runs.csv")).unwrap();
        let table = std::fs::read_to_string(out.join("table.txt")).unwrap();
        tables.push((csv, comparable(&table)));
        let _ = std::fs::remove_dir_all(&out);
    }
    assert_eq!(tables[0], tables[1]);
}

// The live view: one frame per step, in plain text when the output is not a
// terminal, showing the robot's belief (it reaches the orchestrator over the
// belief service); the run ends cleanly.
#[test]
fn the_live_view_draws_every_step() {
    let ns = namespace();
    let mut run = Proc::start(
        "orchestrator",
        &[
            "run",
            "--namespace",
            &ns,
            "--watch",
            "--step-interval",
            "1ms",
            "--seed",
            "4",
        ],
        Some(&ns),
    );
    let (status, stdout) = run.wait();
    assert!(status.success(), "{}", run.stderr.join("\n"));
    assert!(!stdout.contains('\u{1b}'), "escape codes in a pipe");
    let frames: Vec<&str> = stdout
        .lines()
        .filter(|l| l.contains("belief   likeliest"))
        .collect();
    let steps: usize = stdout
        .lines()
        .find_map(|l| {
            l.strip_prefix("episode 0: return ")
                .and_then(|rest| rest.split(", ").nth(1))
                .and_then(|s| s.strip_suffix(" steps"))
                .and_then(|n| n.parse().ok())
        })
        .unwrap_or_else(|| panic!("no episode line:\n{stdout}"));
    assert_eq!(frames.len(), steps, "{stdout}");
    // The robot's belief arrived: the frames name a likeliest cell with a
    // positive probability.
    assert!(
        frames.iter().all(|f| !f.contains(" 0%, true cell")),
        "{frames:?}"
    );
    assert!(stdout.contains("spent this step"), "{stdout}");
    assert!(shm_files(&ns).is_empty());
}

// Ctrl-C during a study: the arm's processes stop, nothing is left in shared
// memory, no result files are written and the exit code says interrupted.
#[test]
fn an_interrupted_experiment_stops_cleanly() {
    let ns = namespace();
    let _cleanup = StudyNamespaces(ns.clone());
    let out = temp_path("experiment-interrupted");
    let _ = std::fs::remove_dir_all(&out);
    let mut exp = Proc::start(
        "orchestrator",
        &[
            "experiment",
            "--runs",
            "100000",
            "--namespace",
            &ns,
            "--no-figures",
            "--out",
            out.to_str().unwrap(),
        ],
        None,
    );
    exp.wait_for_line("experiment: 5 arm(s)");
    std::thread::sleep(std::time::Duration::from_millis(1500));
    exp.signal(libc::SIGINT);
    let (status, _) = exp.wait();
    assert_eq!(status.code(), Some(130), "{}", exp.stderr.join("\n"));
    assert!(
        exp.stderr
            .iter()
            .any(|l| l.contains("interrupted during arm")),
        "{}",
        exp.stderr.join("\n")
    );
    assert!(!out.join("results.csv").exists());
    let left = study_files(&ns);
    assert!(left.is_empty(), "the study left {left:?}");
    let _ = std::fs::remove_dir_all(&out);
}

// Lost wake-ups (issue 10, section 1). A robot that sends every 5th request
// without its wake-up event (`--drop-wakeups`, fault injection): the run
// still completes, each lost wake-up costs one bounded re-check, and every
// one is counted in the summary, the stats file and the trace. Before the
// bounded waits the orchestrator slept for ever on the first one.
#[test]
fn a_lost_wake_up_is_recovered_and_counted() {
    let ns = namespace();
    let (trace, stats) = (temp_path("lost.jsonl"), temp_path("lost-stats.json"));
    let mut run = Proc::start(
        "orchestrator",
        &[
            "run",
            "--namespace",
            &ns,
            "--no-robot",
            "--episodes",
            "2",
            "--seed",
            "4",
            "--trace",
            trace.to_str().unwrap(),
            "--stats",
            stats.to_str().unwrap(),
        ],
        Some(&ns),
    );
    run.wait_for_line("waiting for a robot");
    let mut robot = Proc::start(
        "robot",
        &["--namespace", &ns, "--drop-wakeups", "5"],
        Some(&ns),
    );
    let (status, stdout) = run.wait();
    assert!(status.success(), "{}", run.stderr.join("\n"));
    let (robot_status, _) = robot.wait();
    assert!(robot_status.success(), "{}", robot.stderr.join("\n"));
    // The robot's requests: Hello, an Act and its perception requests per
    // step, and the Act answered with Shutdown.
    let lines = read_trace(&trace);
    let per_step: usize = lines
        .iter()
        .map(|l| 1 + l["ledger"]["requests"].as_array().unwrap().len())
        .sum();
    let requests = 1 + per_step + 1;
    let dropped = (requests / 5) as u64;
    assert!(dropped >= 5, "only {requests} requests");
    let summary = stdout
        .lines()
        .find(|l| l.starts_with("summary:"))
        .unwrap_or_else(|| panic!("no summary in {stdout}"));
    let stats: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    // A request that arrives while the orchestrator is still busy with the
    // previous one is found without a wake-up: only the others cost a
    // re-check, and each of those is counted.
    let recovered = stats["lost_wakeups_recovered"].as_u64().unwrap();
    assert!(
        (1..=dropped).contains(&recovered),
        "{dropped} dropped, {recovered} recovered"
    );
    assert!(
        summary.contains(&format!("lost wake-ups recovered {recovered},")),
        "{summary}"
    );
    assert_eq!(stats["running"], false);
    assert_eq!(stats["steps"], lines.len());
    assert_eq!(stats["episodes"], 2);
    assert_eq!(stats["steps_over_budget"], 0);
    // The trace counts them as they come: never down, and all but those of
    // the last requests by the end.
    let counts: Vec<u64> = lines
        .iter()
        .map(|l| l["lost_wakeups_recovered"].as_u64().unwrap())
        .collect();
    assert!(counts.windows(2).all(|w| w[0] <= w[1]), "{counts:?}");
    assert!(counts[counts.len() - 1] <= recovered, "{counts:?}");
    assert!(counts[counts.len() - 1] + 2 >= recovered, "{counts:?}");
    assert!(shm_files(&ns).is_empty(), "{:?}", shm_files(&ns));
}

// The watchdog: when the UAVs asked stop answering (SIGSTOP), the
// orchestrator says after a few seconds what the step waits for (episode,
// step, the UAVs and their pids), and counts the stall.
#[test]
fn a_stalled_step_is_reported_by_the_watchdog() {
    let ns = namespace();
    let stats = temp_path("stall-stats.json");
    let mut run = Proc::start(
        "orchestrator",
        &[
            "run",
            "--namespace",
            &ns,
            "--episodes",
            "0",
            "--uav-deadline",
            "20s",
            "--stats",
            stats.to_str().unwrap(),
        ],
        Some(&ns),
    );
    run.wait_for_line("episode 0 starts");
    let uavs: Vec<u32> = child_pids(&run).into_iter().skip(1).collect();
    assert_eq!(uavs.len(), 12, "{}", run.stderr.join("\n"));
    for &pid in &uavs {
        // SAFETY: kill by the pid of a UAV this test's run started.
        unsafe { libc::kill(pid as i32, libc::SIGSTOP) };
    }
    let line = run.wait_for_line("watchdog: no progress");
    for &pid in &uavs {
        // SAFETY: as above.
        unsafe { libc::kill(pid as i32, libc::SIGCONT) };
    }
    assert!(line.contains("waiting for the readings of UAV"), "{line}");
    assert!(
        line.contains("episode 0 step") || line.contains("step"),
        "{line}"
    );
    let asked_pid = line
        .split("(pid ")
        .nth(1)
        .and_then(|r| r.split(',').next())
        .and_then(|d| d.parse::<u32>().ok())
        .unwrap_or(0);
    assert!(uavs.contains(&asked_pid), "{line}");
    // The run goes on once they answer; the stall is in the stats.
    stats_when(&stats, |s| {
        s["stalls"].as_u64().unwrap_or(0) >= 1 && s["episodes"].as_u64().unwrap_or(0) >= 1
    });
    run.signal(libc::SIGINT);
    let (status, _) = run.wait();
    assert_eq!(status.code(), Some(130), "{}", run.stderr.join("\n"));
}

// A SIGSTOPped orchestrator holds up its run while no peer is late: the
// stall is counted (it used to be none in an unpaced run: the pass after
// SIGCONT found everything ready) and said as the orchestrator's own, and
// no peer is blamed for it.
#[test]
fn a_stopped_orchestrator_is_a_stall_of_its_own() {
    let ns = namespace();
    let stats = temp_path("frozen-stats.json");
    let mut run = Proc::start(
        "orchestrator",
        &[
            "run",
            "--namespace",
            &ns,
            "--episodes",
            "0",
            "--stats",
            stats.to_str().unwrap(),
        ],
        Some(&ns),
    );
    run.wait_for_line("episode 0 starts");
    stats_when(&stats, |s| s["steps"].as_u64() > Some(10));
    run.signal(libc::SIGSTOP);
    std::thread::sleep(std::time::Duration::from_millis(2500));
    run.signal(libc::SIGCONT);
    // Stopped in its wait, or in a pass: either is timed.
    let line = run.wait_for_line("orchestrator: watchdog: ");
    let frozen: f64 = ["did not run for ", "one pass of the event loop took "]
        .iter()
        .find_map(|said| line.split(said).nth(1))
        .and_then(|r| r.split(' ').next())
        .and_then(|d| d.parse().ok())
        .unwrap_or(0.0);
    assert!((1.5..10.0).contains(&frozen), "{line}");
    let after = stats_when(&stats, |s| s["stalls"].as_u64() >= Some(1));
    let steps = after["steps"].as_u64().unwrap();
    stats_when(&stats, |s| s["steps"].as_u64() > Some(steps + 10));
    run.signal(libc::SIGINT);
    let (status, _) = run.wait();
    let text = run.stderr.join("\n");
    assert_eq!(status.code(), Some(130), "{text}");
    assert!(
        !text.contains("orchestrator: watchdog: no progress"),
        "{text}"
    );
    assert!(shm_files(&ns).is_empty(), "{:?}", shm_files(&ns));
}

/// The pids a soak's `run.log` names: the run's (from the soak's own stderr
/// line), the robot's and every UAV's that joined.
fn soak_pids(soak: &Proc, log: &std::path::Path) -> Vec<u32> {
    let text = std::fs::read_to_string(log).unwrap_or_default();
    soak.stderr
        .iter()
        .map(String::as_str)
        .chain(text.lines())
        .filter_map(|l| l.split("(pid ").nth(1))
        .filter_map(|rest| rest.split(|c: char| !c.is_ascii_digit()).next())
        .filter_map(|digits| digits.parse().ok())
        .collect()
}

// A short chaos soak: the run goes on through attaches, SIGKILLs (of the
// run's own UAVs too), re-attaches and SIGSTOPs; the report has its
// structure, every check holds (no stall, no step over budget, flat fds and
// files), the run's counters agree with what the soak did, and every process
// ends with nothing left behind.
#[test]
fn a_short_soak_survives_kills_and_stops_and_every_check_holds() {
    let ns = namespace();
    let out = temp_path("soak");
    let mut soak = Proc::start(
        "orchestrator",
        &[
            "soak",
            "--namespace",
            &ns,
            "--duration",
            "8s",
            "--seed",
            "5",
            "--interval",
            "400ms",
            "--out",
            out.to_str().unwrap(),
        ],
        Some(&ns),
    );
    let (status, stdout) = soak.wait();
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("soak.json")).expect("soak.json"))
            .unwrap();
    assert_eq!(
        status.code(),
        Some(0),
        "checks: {:#}\n{stdout}\n{}",
        report["checks"],
        soak.stderr.join("\n")
    );
    assert!(stdout.contains("every check holds"), "{stdout}");
    assert_eq!(report["ok"], true);
    assert_eq!(report["interrupted"], false);
    let checks = report["checks"].as_array().unwrap();
    assert!(checks.len() >= 8, "{checks:?}");
    assert!(checks.iter().all(|c| c["ok"] == true), "{checks:?}");
    // The run wrote the whole stats contract.
    assert_eq!(
        report["missing_stats_fields"],
        serde_json::json!([]),
        "{report:#}"
    );
    let stats = &report["stats"];
    let n = |v: &serde_json::Value| v.as_u64().unwrap();
    assert!(n(&stats["steps"]) > 0 && n(&stats["episodes"]) > 0);
    assert_eq!(n(&stats["steps_over_budget"]), 0);
    assert_eq!(n(&stats["stalls"]), 0);
    assert_eq!(stats["running"], false, "the run's last write");
    // The soak did every kind of fault, and the run saw it.
    let chaos = &report["chaos"];
    assert!(n(&chaos["kills"]) >= 1, "{chaos}");
    assert!(n(&chaos["stops"]) >= 1, "{chaos}");
    // A stopped UAV that is then killed gets no SIGCONT.
    assert!(n(&chaos["continues"]) <= n(&chaos["stops"]), "{chaos}");
    assert!(
        n(&chaos["attaches"]) + n(&chaos["reattaches"]) >= 1,
        "{chaos}"
    );
    assert!(
        n(&stats["deaths"]) >= n(&chaos["kills_of_run_children"]),
        "every SIGKILL of a joined UAV is a death: {stats} {chaos}"
    );
    assert!(
        n(&stats["joins"]) >= 12 + n(&chaos["settle_restarts"]),
        "{stats} {chaos}"
    );
    // Resources: a baseline and a final sample, and the growth between.
    let resources = report["resources"].as_array().unwrap();
    for name in [
        "orchestrator_fds",
        "robot_fds",
        "shm_files",
        "iceoryx2_files",
    ] {
        let m = resources.iter().find(|m| m["name"] == name).unwrap();
        assert!(n(&m["baseline"]) > 0, "{m}");
        // No growth. Fewer at the end is fine: a UAV killed or stopped just
        // before the baseline sample may still have held its descriptors
        // then (seen: -3).
        assert!(m["growth"].as_i64().is_some_and(|g| g <= 0), "{m}");
    }
    let csv = std::fs::read_to_string(out.join("samples.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next(),
        Some(
            "t_s,phase,steps,episodes,orchestrator_rss_kb,orchestrator_fds,robot_rss_kb,robot_fds,shm_files,iceoryx2_files,uavs,stopped"
        )
    );
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert!(rows.len() >= 8, "{csv}");
    assert!(rows.iter().all(|r| r.len() == 12), "{csv}");
    for phase in ["warm-up", "baseline", "chaos", "final"] {
        assert!(
            rows.iter().any(|r| r[1] == phase),
            "no {phase} sample: {csv}"
        );
    }
    // Everything it started has ended; nothing is left.
    let pids = soak_pids(&soak, &out.join("run.log"));
    assert!(pids.len() >= 14, "run, robot, 12 UAVs: {pids:?}");
    assert!(pids.iter().all(|&p| !util::alive(p)), "{pids:?}");
    assert!(shm_files(&ns).is_empty(), "{:?}", shm_files(&ns));
}

// Ctrl-C of the soak alone: it ends the run and every UAV, leaves nothing in
// /dev/shm or /tmp/iceoryx2, still writes its report, and exits 130.
#[test]
fn an_interrupted_soak_ends_everything_and_exits_130() {
    let ns = namespace();
    let out = temp_path("soak-int");
    let mut soak = Proc::start(
        "orchestrator",
        &[
            "soak",
            "--namespace",
            &ns,
            "--duration",
            "10m",
            "--interval",
            "200ms",
            "--hogs",
            "1",
            "--out",
            out.to_str().unwrap(),
        ],
        Some(&ns),
    );
    soak.wait_for_line("chaos begins");
    std::thread::sleep(std::time::Duration::from_millis(1500));
    soak.signal(libc::SIGINT);
    let (status, stdout) = soak.wait();
    assert_eq!(
        status.code(),
        Some(130),
        "{stdout}\n{}",
        soak.stderr.join("\n")
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("soak.json")).expect("soak.json"))
            .unwrap();
    assert_eq!(report["interrupted"], true);
    assert!(report["stats"]["steps"].as_u64().unwrap() > 0, "{report:#}");
    let pids = soak_pids(&soak, &out.join("run.log"));
    assert!(pids.len() >= 14, "run, robot, 12 UAVs: {pids:?}");
    assert!(pids.iter().all(|&p| !util::alive(p)), "{pids:?}");
    assert!(shm_files(&ns).is_empty(), "{:?}", shm_files(&ns));
}

// Bad soak input: exit 2 with a message that names the flag, before any
// process is started.
#[test]
fn a_soak_with_bad_input_exits_with_code_2() {
    for (args, needle) in [
        (vec!["soak", "--steps", "0"], "--steps"),
        (vec!["soak", "--duration", "0s"], "--duration"),
        (vec!["soak", "--duration", "5"], "not a duration"),
        (vec!["soak", "--interval", "1ms"], "--interval"),
        (vec!["soak", "--uav-deadline", "0s"], "--uav-deadline"),
        (vec!["soak", "--namespace", "no/slash"], "namespace"),
        (
            vec!["soak", "--policy", "bogus"],
            "unknown selection policy",
        ),
    ] {
        let mut p = Proc::start("orchestrator", &args, None);
        let (status, _) = p.wait();
        let text = p.stderr.join("\n");
        assert_eq!(status.code(), Some(2), "{args:?}: {text}");
        assert!(text.contains(needle), "{args:?}: {text}");
        assert!(!text.contains("panicked"), "{args:?}: {text}");
    }
}

// A hung UAV (SIGSTOP) costs one deadline, not one per step: it is
// suspended from the roster until it answers, so the run goes on at full
// speed; once it answers (SIGCONT) it is back.
#[test]
fn a_hung_uav_costs_one_deadline_then_is_suspended_until_it_answers() {
    hung_uavs_cost_one_deadline_each(1);
}

// The same with eight episodes in flight: each hung UAV's entries of that
// one exchange are missing (at most one per episode in flight).
#[test]
fn hung_uavs_with_episodes_in_flight_cost_one_deadline_each() {
    hung_uavs_cost_one_deadline_each(8);
}

/// Every UAV of an endless run with `batch` episodes in flight SIGSTOPped,
/// then SIGCONTed: each suspended after one missed deadline (its entries of
/// that exchange missing), the run going on meanwhile, each back when it
/// answers.
fn hung_uavs_cost_one_deadline_each(batch: u64) {
    let ns = namespace();
    let stats = temp_path(&format!("hung-stats-{batch}.json"));
    let batch_arg = batch.to_string();
    let mut run = Proc::start(
        "orchestrator",
        &[
            "run",
            "--namespace",
            &ns,
            "--episodes",
            "0",
            "--batch",
            &batch_arg,
            "--uav-deadline",
            "300ms",
            "--stats",
            stats.to_str().unwrap(),
        ],
        Some(&ns),
    );
    run.wait_for_line("episode 0 starts");
    let uavs: Vec<u32> = (0..12).map(|id| uav_pid(&run, id)).collect();
    for &pid in &uavs {
        // SAFETY: kill by the pid of a UAV this test's run started.
        unsafe { libc::kill(pid as i32, libc::SIGSTOP) };
    }
    let before = stats_when(&stats, |s| s["suspensions"].as_u64() >= Some(2));
    let steps = before["steps"].as_u64().unwrap();
    // At 300 ms a step, 400 more steps would take two minutes.
    let after = stats_when(&stats, |s| s["steps"].as_u64() >= Some(steps + 400));
    let suspended = after["suspensions"].as_u64().unwrap();
    assert!(
        (2..=12).contains(&suspended),
        "{suspended} suspensions: {after}"
    );
    let missing = after["missing_readings"].as_u64().unwrap();
    assert!(
        (suspended..=batch * suspended).contains(&missing),
        "one missed deadline each, one exchange's entries: {after}"
    );
    assert_eq!(after["resumptions"], 0);
    for &pid in &uavs {
        // SAFETY: as above.
        unsafe { libc::kill(pid as i32, libc::SIGCONT) };
    }
    let back = stats_when(&stats, |s| s["resumptions"] == s["suspensions"]);
    assert_eq!(back["steps_over_budget"], 0);
    run.signal(libc::SIGINT);
    let (status, _) = run.wait();
    assert_eq!(status.code(), Some(130), "{}", run.stderr.join("\n"));
    assert!(
        run.stderr
            .iter()
            .any(|l| l.contains("suspended from the roster")),
        "{}",
        run.stderr.join("\n")
    );
}

// A UAV that dies between the robot's choice and its request: the request is
// served for the live UAV and the dead one's reading is missing (charged as
// chosen), instead of the whole request being refused.
#[test]
fn a_uav_that_died_after_the_choice_is_missing_and_the_rest_is_served() {
    use ipc::{Refusal, ReplyKind, RequestKind};
    use util::fake_robot::FakeRobot;

    let ns = namespace();
    let mut run = Proc::start(
        "orchestrator",
        &["run", "--namespace", &ns, "--no-robot"],
        Some(&ns),
    );
    run.wait_for_line("waiting for a robot");
    let robot = FakeRobot::connect(&ns);
    let grid = shared::grid::GridWorld::new(&shared::scenario::Scenario::paper()).unwrap();
    let mut hello = FakeRobot::request(RequestKind::Hello, 0, 0);
    hello.fingerprint = grid.pomdp().fingerprint();
    assert_eq!(robot.exchange(hello).kind, ReplyKind::Welcome.code());
    run.wait_for_line("all scenario UAVs joined");
    let moved = robot.exchange(FakeRobot::request(RequestKind::Act, 0, 0));
    assert_eq!(moved.kind, ReplyKind::Moved.code());
    // UAV 3 dies after the robot saw the roster of this step.
    // SAFETY: kill by the pid of a UAV this test's run started.
    unsafe { libc::kill(uav_pid(&run, 3) as i32, libc::SIGKILL) };
    run.wait_for_line("UAV 3 (pid");
    let reply = robot.exchange(FakeRobot::perceive(0, 0, &[3, 5]));
    assert_eq!(
        reply.kind,
        ReplyKind::Readings.code(),
        "refused: {:?}",
        Refusal::from_code(reply.refusal)
    );
    assert_eq!(reply.uav_ids[..2], [3, 5]);
    assert_eq!(reply.missing[..2], [1, 0], "UAV 3 missing, UAV 5 answered");
    assert_eq!(reply.spent, 2.0, "charged as chosen");
    // From the next step on, UAV 3 is unknown.
    let next = robot.exchange(FakeRobot::request(RequestKind::Act, 0, 1));
    assert_eq!(next.kind, ReplyKind::Moved.code());
    let refused = robot.exchange(FakeRobot::perceive(0, 1, &[3]));
    assert_eq!(Refusal::from_code(refused.refusal), Ok(Refusal::UnknownUav));
    robot.exchange_bye();
    let (status, _) = run.wait();
    assert_eq!(status.code(), Some(1), "{}", run.stderr.join("\n"));
    drop(robot);
    ipc::remove_run_leftovers(&ipc::Namespace::new(&ns).unwrap());
    assert!(shm_files(&ns).is_empty(), "{:?}", shm_files(&ns));
}

/// Sends one announcement on run `ns`'s roster from this test process (a
/// process that is no UAV of the run) and returns the orchestrator's status.
fn forged_announcement(ns: &str, announce: ipc::Announce) -> ipc::AnnounceStatus {
    use ipc::{self, Capacity, Open, Wake};
    let node = util::peer_node(ns, "forger");
    let client = ipc::roster_service(&node, Capacity::new(1).unwrap(), Open::Existing)
        .unwrap()
        .client_builder()
        .create()
        .unwrap();
    let wakes = util::peer_wakes(ns, "forger");
    let notifier = util::orchestrator_notifier(&node, &wakes);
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
    use ipc::{Announce, AnnounceKind, AnnounceStatus, PatrolWire, Refusal, ReplyKind};
    use ipc::{RequestKind, SensorWire};
    use util::fake_robot::FakeRobot;

    let ns = namespace();
    let stats = temp_path("rogue-stats.json");
    let mut run = Proc::start(
        "orchestrator",
        &[
            "run",
            "--namespace",
            &ns,
            "--no-robot",
            "--stats",
            stats.to_str().unwrap(),
        ],
        Some(&ns),
    );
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
    let mut run = Proc::start(
        "orchestrator",
        &[
            "run",
            "--namespace",
            &ns,
            "--episodes",
            "0",
            "--step-interval",
            "5ms",
            "--stats",
            stats.to_str().unwrap(),
        ],
        Some(&ns),
    );
    run.wait_for_line("episode 0 starts");
    let mut second = Proc::start("robot", &["--namespace", &ns], Some(&ns));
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

/// What the descriptors of `pid` point at that only their owner should hold:
/// sockets (by inode) and the files of its iceoryx2 nodes (the node monitor
/// lock among them, whose holder iceoryx2 takes for alive). Pipes are left
/// out (a child's stderr is the parent's pipe by design), as are anonymous
/// inodes (epoll, eventfd), which all share one inode.
fn private_fds(pid: u32) -> std::collections::BTreeSet<String> {
    std::fs::read_dir(format!("/proc/{pid}/fd"))
        .map(|dir| {
            dir.flatten()
                .filter_map(|e| std::fs::read_link(e.path()).ok())
                .map(|l| l.to_string_lossy().into_owned())
                .filter(|l| l.starts_with("socket:") || l.contains("/nodes/"))
                .collect()
        })
        .unwrap_or_default()
}

// Children get only the descriptors they need, on either wake path: no robot
// or UAV process holds one of the orchestrator's sockets (its inbox's among
// them, on the socket path) or node files (iceoryx2 opens them without
// close-on-exec; a child holding the node's lock kept a dead orchestrator
// "alive").
#[test]
fn children_inherit_none_of_the_orchestrators_descriptors() {
    for wake in ["semaphore", "socket-event"] {
        let ns = namespace();
        let (mut run, pids) = endless_run_with(&ns, &["--wake", wake]);
        let own = private_fds(run.pid());
        assert!(
            own.iter().any(|f| f.ends_with("node_monitor_owner_lock")),
            "--wake {wake}: the orchestrator holds no node lock? {own:?}"
        );
        if wake == "socket-event" {
            assert!(
                own.iter().any(|f| f.starts_with("socket:")),
                "no socket? {own:?}"
            );
        }
        for pid in pids {
            let shared: Vec<_> = private_fds(pid).intersection(&own).cloned().collect();
            assert!(
                shared.is_empty(),
                "--wake {wake}: process {pid} inherited {shared:?}"
            );
        }
        run.signal(libc::SIGINT);
        let (status, _) = run.wait();
        assert_eq!(status.code(), Some(130), "{}", run.stderr.join("\n"));
    }
}

// A robot started where no run is says so (exit 2) and leaves nothing in
// /dev/shm (it used to leave the namespace's node counter file).
#[test]
fn a_robot_without_an_orchestrator_leaves_nothing_behind() {
    let ns = namespace();
    let mut robot = Proc::start("robot", &["--namespace", &ns], None);
    let (status, _) = robot.wait();
    assert_eq!(status.code(), Some(2), "{}", robot.stderr.join("\n"));
    assert!(
        robot
            .stderr
            .iter()
            .any(|l| l.contains("no orchestrator is running")),
        "{}",
        robot.stderr.join("\n")
    );
    let left = shm_files(&ns);
    // Whatever the outcome, leave nothing for the next test.
    ipc::remove_run_leftovers(&ipc::Namespace::new(&ns).unwrap());
    assert!(left.is_empty(), "left {left:?}");
}

// `orchestrator run | head -1`: the reader goes away after one line; the run
// ends cleanly (exit 0, no panic), every process stops and nothing is left.
#[test]
fn a_closed_stdout_ends_the_run_cleanly() {
    use std::io::BufRead;
    use std::os::unix::process::CommandExt;
    let ns = namespace();
    let mut child = std::process::Command::new(util::bin_dir().join("orchestrator"))
        .args(["run", "--namespace", &ns, "--episodes", "50"])
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .process_group(0)
        .spawn()
        .unwrap();
    // Ends the process group and cleans up if an assertion fails first.
    struct Group(u32, String);
    impl Drop for Group {
        fn drop(&mut self) {
            // SAFETY: kill of the child's own process group.
            unsafe { libc::kill(-(self.0 as i32), libc::SIGKILL) };
            ipc::remove_run_leftovers(&ipc::Namespace::new(&self.1).unwrap());
        }
    }
    let _group = Group(child.id(), ns.clone());
    let stderr = child.stderr.take().unwrap();
    let errors = std::thread::spawn(move || {
        std::io::BufReader::new(stderr)
            .lines()
            .map_while(Result::ok)
            .collect::<Vec<_>>()
    });
    let mut stdout = std::io::BufReader::new(child.stdout.take().unwrap());
    let mut first = String::new();
    stdout.read_line(&mut first).unwrap();
    assert!(first.starts_with("run "), "{first}");
    drop(stdout);
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(30);
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        assert!(std::time::Instant::now() < deadline, "the run went on");
        std::thread::sleep(std::time::Duration::from_millis(20));
    };
    let errors = errors.join().unwrap().join("\n");
    assert_eq!(status.code(), Some(0), "{errors}");
    assert!(!errors.contains("panicked"), "{errors}");
    assert!(errors.contains("standard output was closed"), "{errors}");
    assert!(shm_files(&ns).is_empty(), "{:?}", shm_files(&ns));
}

// Absurd numbers and oversized input: exit 2 with `orchestrator: error:`
// naming the value and what is allowed, before any process starts, and
// nothing left in /dev/shm or /tmp/iceoryx2.
#[test]
fn absurd_input_is_refused_before_anything_starts() {
    let ns = namespace();
    let paper = shared::scenario::Scenario::paper().to_toml();
    let write = |name: &str, text: &str| {
        let path = temp_path(&format!("{ns}-{name}.toml"));
        std::fs::write(&path, text).unwrap();
        path
    };
    let budget7 = write(
        "budget7",
        &paper.replacen("budget = 2.0", "budget = 7.0", 1),
    );
    let huge = write(
        "budget1e308",
        &paper.replacen("budget = 2.0", "budget = 1e308", 1),
    );
    let tiny = write("cost", &paper.replacen("cost = 1.0", "cost = 1e-300", 1));
    let eps0 = write(
        "eps0",
        &paper.replacen("epsilon = 0.001", "epsilon = 0.0", 1),
    );
    let forever = write(
        "forever",
        &paper
            .replacen("epsilon = 0.001", "epsilon = 1e-300", 1)
            .replacen("max_iterations = 100", "max_iterations = 4000000000", 1),
    );
    // A 30 MB list: refused by its size, before it is parsed.
    let big = write(
        "big",
        &paper.replacen(
            "obstacles = [",
            &format!("obstacles = [{}", "0, ".repeat(10 << 20)),
            1,
        ),
    );
    let reserved = write(
        "reserved-id",
        &paper.replacen("id = 0", "id = 4294967295", 1),
    );
    let p = |path: &util::TempPath| path.to_str().unwrap().to_owned();
    let cases: Vec<(Vec<String>, &str)> = vec![
        (
            vec!["run".into(), "--budget".into(), "7".into()],
            "--budget 7 is too large for the selection cap: budget 7 affords up to 7 UAVs",
        ),
        (
            vec!["simulate".into(), "--budget".into(), "100".into()],
            "more than the cap of 67108864 (limits::MAX_JOINT_ENTRIES)",
        ),
        (
            vec!["run".into(), "--budget".into(), "1e308".into()],
            "1e308 is not a budget: it must be in [0, 1000000]",
        ),
        (
            vec![
                "run".into(),
                "--policy".into(),
                "random-7".into(),
                "--budget".into(),
                "10".into(),
            ],
            "--budget 10 is too large for the selection cap: random-7 asks up to 7 UAVs",
        ),
        (
            vec!["scenario".into(), "--check".into(), p(&budget7)],
            "budget: 7 is too large for the selection cap",
        ),
        (
            vec![
                "run".into(),
                "--scenario".into(),
                p(&budget7),
                "--budget".into(),
                "2".into(),
            ],
            "budget: 7 is too large for the selection cap",
        ),
        (
            vec!["scenario".into(), "--check".into(), p(&huge)],
            "budget: 1e308 must be in [0, 1000000]",
        ),
        (
            vec!["scenario".into(), "--check".into(), p(&tiny)],
            "uavs[0].cost: 1e-300 must be in [1e-6, 1e6]",
        ),
        (
            vec!["scenario".into(), "--check".into(), p(&eps0)],
            "planning.epsilon: 0 must be >= 1e-12",
        ),
        (
            vec!["run".into(), "--scenario".into(), p(&eps0)],
            "planning.epsilon: 0 must be >= 1e-12",
        ),
        (
            vec!["scenario".into(), "--check".into(), p(&forever)],
            "planning.epsilon: 1e-300 must be >= 1e-12",
        ),
        (
            vec!["scenario".into(), "--check".into(), p(&big)],
            "more than the limit of 1048576 bytes (limits::MAX_SCENARIO_BYTES)",
        ),
        (
            vec!["run".into(), "--uav-deadline".into(), "0s".into()],
            "a UAV deadline of 0 would count every reading missing",
        ),
        (
            vec!["run".into(), "--max-requests-per-step".into(), "0".into()],
            "0 would refuse every perception request",
        ),
        (
            vec!["experiment".into(), "--beta-sweep".into(), "0,1,1.0".into()],
            "beta 1 is listed twice",
        ),
        (
            vec!["experiment".into(), "--arms".into(), "greedy-7".into()],
            "arm 'greedy-7': budget 7 is too large for the selection cap",
        ),
        (
            vec!["experiment".into(), "--runs".into(), u64::MAX.to_string()],
            "18446744073709551615 is not in 1..=1000000",
        ),
        (
            vec!["experiment".into(), "--runs".into(), "1000000".into()],
            "5 arm(s) x 1000000 run(s) = 5000000 episodes, more than a study may have (1000000, limits::MAX_STUDY_EPISODES",
        ),
        (
            vec!["scenario".into(), "--check".into(), p(&reserved)],
            "uavs[0].id: id 4294967295 is reserved; ids are in 0..=4294967294",
        ),
        (
            vec!["run".into(), "--batch".into(), "0".into()],
            "'0' is not a batch size: give a whole number of episodes in flight, 1..=256",
        ),
        (
            vec!["experiment".into(), "--batch".into(), "257".into()],
            "'257' is not a batch size",
        ),
        (
            vec![
                "run".into(),
                "--batch".into(),
                "4".into(),
                "--step-interval".into(),
                "10ms".into(),
            ],
            "--batch 4 needs an unpaced run",
        ),
    ];
    for (mut args, needle) in cases {
        if matches!(args[0].as_str(), "run" | "experiment") {
            args.extend(["--namespace".into(), ns.clone()]);
        }
        if args[0] == "experiment" {
            args.extend(["--out".into(), p(&temp_path(&format!("{ns}-out")))]);
        }
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let mut proc = Proc::start("orchestrator", &args, Some(&ns));
        let (status, _) = proc.wait();
        let text = proc.stderr.join("\n");
        assert_eq!(status.code(), Some(2), "{args:?}: {text}");
        assert!(
            text.starts_with("orchestrator: error: "),
            "{args:?}: {text}"
        );
        assert!(text.contains(needle), "{args:?}: {text}");
        assert!(text.len() < 2000, "{args:?}: {} bytes of error", text.len());
        assert!(shm_files(&ns).is_empty(), "{args:?}: {:?}", shm_files(&ns));
    }
    // A UAV with an absurd cost, and a long ring name (not echoed in full).
    let long = "r".repeat(100_000);
    for (args, needle) in [
        (
            vec!["--id", "1", "--cell", "3", "--cost", "1e-300"],
            "1e-300 is not a cost: it must be in [1e-6, 1e6]",
        ),
        (
            vec!["--id", "1", "--ring", long.as_str()],
            "... (100000 bytes)' must have 1 to 32 bytes",
        ),
        (
            vec!["--id", "4294967295", "--cell", "3"],
            "4294967295 is not in 0..=4294967294",
        ),
    ] {
        let mut proc = Proc::start("uav-swarm", &args, Some(&ns));
        let (status, _) = proc.wait();
        let text = proc.stderr.join("\n");
        assert_eq!(status.code(), Some(2), "{text}");
        assert!(text.starts_with("uav-swarm: error: "), "{text}");
        assert!(text.contains(needle), "{text}");
        assert!(text.len() < 1000, "{} bytes of error", text.len());
    }
    assert!(shm_files(&ns).is_empty(), "{:?}", shm_files(&ns));
}

// UAVs SIGKILLed while they start leave node files that iceoryx2 reports as
// neither alive nor dead (a `node_monitor*` without node details, a
// `service_tag`); `cleanup` removes everything of the dead run, says what it
// removed and exits 0.
#[test]
fn cleanup_removes_what_uavs_killed_during_start_up_left() {
    let ns = namespace();
    let mut run = Proc::start(
        "orchestrator",
        &["run", "--namespace", &ns, "--step-interval", "1s"],
        Some(&ns),
    );
    // Kill every UAV process as soon as it appears, until 1 s after the
    // first (at most 60 s).
    let started = std::time::Instant::now();
    let mut first: Option<std::time::Instant> = None;
    let mut killed = std::collections::BTreeSet::new();
    while started.elapsed() < std::time::Duration::from_secs(60)
        && first.is_none_or(|t| t.elapsed() < std::time::Duration::from_secs(1))
        && util::alive(run.pid())
    {
        let tasks = std::fs::read_dir(format!("/proc/{}/task", run.pid()));
        for task in tasks.into_iter().flatten().flatten() {
            let children =
                std::fs::read_to_string(task.path().join("children")).unwrap_or_default();
            for pid in children
                .split_whitespace()
                .filter_map(|p| p.parse::<u32>().ok())
            {
                let cmdline = std::fs::read(format!("/proc/{pid}/cmdline")).unwrap_or_default();
                if String::from_utf8_lossy(&cmdline).contains("uav-swarm") && killed.insert(pid) {
                    // SAFETY: a plain kill(2) of our run's own child.
                    unsafe { libc::kill(pid as i32, libc::SIGKILL) };
                    first.get_or_insert_with(std::time::Instant::now);
                }
            }
        }
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    assert!(!killed.is_empty(), "no UAV process was seen");
    run.signal_group(libc::SIGKILL);
    run.wait();
    // What such a kill can leave, made certain: the monitor files of a node
    // that never wrote its details, and a service tag in its folder.
    let nodes = std::path::Path::new(ipc::ROOT_DIR).join("nodes");
    let id = "123456789012345678901234567890";
    std::fs::create_dir_all(nodes.join(id)).unwrap();
    for suffix in [
        "node_monitor",
        "node_monitor_context",
        "node_monitor_owner_lock",
    ] {
        std::fs::write(nodes.join(format!("iox2_ap-{ns}_{id}.{suffix}")), b"").unwrap();
    }
    let tag = nodes
        .join(id)
        .join(format!("iox2_ap-{ns}_0123abcd.service_tag"));
    std::fs::write(&tag, b"").unwrap();
    let left = shm_files(&ns);
    assert!(left.len() >= 4, "{left:?}");
    let mut cleanup = Proc::start("orchestrator", &["cleanup", "--namespace", &ns], None);
    let (status, stdout) = cleanup.wait();
    assert_eq!(
        status.code(),
        Some(0),
        "{stdout}{}",
        cleanup.stderr.join("\n")
    );
    for path in &left {
        assert!(
            stdout.contains(&format!("removed {path}")),
            "{path}: {stdout}"
        );
    }
    assert!(shm_files(&ns).is_empty(), "{:?}", shm_files(&ns));
    assert!(!nodes.join(id).exists(), "the emptied node folder stays");
    // iceoryx2's own warnings about the dead nodes, if any, are one short
    // line each (no Debug dump of the object that spoke).
    for line in run.stderr.iter().chain(&cleanup.stderr) {
        assert!(line.len() < 1000, "{} bytes: {line}", line.len());
        if line.contains("iceoryx2 ") && !line.starts_with("orchestrator: iceoryx2 ") {
            assert!(!line.contains(" { "), "{line}");
        }
    }
}

// What a process killed while creating a service leaves (a `.service` file
// iceoryx2 cannot attribute to a dead node) is removed when the run ends:
// a soak that kills UAVs at random found one such file after 10^6 steps.
#[test]
fn a_run_removes_what_half_created_services_left_when_it_ends() {
    let ns = namespace();
    let (mut run, _) = endless_run(&ns);
    let stray = std::path::PathBuf::from(format!(
        "{}/services/iox2_ap-{ns}_0000000000000000000000000000000000000000.service",
        ipc::ROOT_DIR
    ));
    std::fs::write(&stray, b"half-created").unwrap();
    run.signal(libc::SIGINT);
    let (status, _) = run.wait();
    let left = shm_files(&ns);
    let _ = std::fs::remove_file(&stray);
    assert_eq!(status.code(), Some(130), "{}", run.stderr.join("\n"));
    assert!(left.is_empty(), "left {left:?}");
}
