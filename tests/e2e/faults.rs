//! UAV and wake-up faults: a UAV killed mid-step or after the choice is
//! missing and the rest is served, a hung UAV costs one deadline, a lost
//! wake-up is recovered and counted, the watchdog reports stalls (the
//! orchestrator's own too, and a stopped robot's, which is no slow step).

use crate::util::{
    Cmd, asked_steps, child_pids, namespace, paced_run_without_uavs, read_trace, shm_files,
    stats_when, temp_path, uav_pid,
};

// A UAV that answers garbage (a reading no source has): the orchestrator
// refuses it and counts it, the entry is missing (never folded into the
// belief), the UAV stays on the roster and is asked again, the run ends
// normally.
#[test]
fn a_garbage_reading_is_refused_counted_and_missing() {
    let ns = namespace();
    let stats = temp_path("garbage-stats.json");
    let stats_flag = stats.display().to_string();
    let (mut run, scenario, trace) =
        crate::util::paced_run_without_uavs_with(&ns, "3", "10ms", &["--stats", &stats_flag]);
    // Garbage on its 2nd request.
    let mut uav = Cmd::uav(&ns)
        .id(5)
        .flag("--cell", 27)
        .flag("--garbage-on-request", 2)
        .start();
    run.wait_for_line("UAV 5 joined");
    let (status, stdout) = run.wait();
    assert!(status.success(), "{stdout}\n{}", run.stderr.join("\n"));
    assert!(
        stdout.contains("missing readings 1 (1 refused as garbage)"),
        "{stdout}"
    );
    let log = run.stderr.join("\n");
    assert!(log.contains("refused a reply of UAV 5"), "{log}");
    let stats: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    assert_eq!(stats["bad_readings"], 1, "{stats}");
    let lines = read_trace(&trace);
    let (asked, missing) = asked_steps(&lines, 5);
    assert!(asked.len() >= 3, "asked again after the garbage: {asked:?}");
    assert_eq!(missing, vec![asked[1]], "only the garbage step is missing");
    let (status, _) = uav.wait();
    assert!(status.success(), "the UAV leaves cleanly");
    // Before the guard's drop, which would clean what is left.
    assert!(shm_files(&ns).is_empty(), "{:?}", shm_files(&ns));
    let _ = std::fs::remove_file(trace);
    let _ = std::fs::remove_file(scenario);
}

// A UAV SIGKILLed while the orchestrator waits for its reading: the step
// completes with the reading marked missing, the roster drops the UAV, its
// shared memory is reclaimed, and the run goes on to its end.
#[test]
fn a_uav_killed_mid_step_is_reported_missing_and_the_run_goes_on() {
    let ns = namespace();
    let (mut run, scenario, trace) = paced_run_without_uavs(&ns, "3", "10ms");
    // Dies by SIGKILL on its 3rd request, without replying.
    let mut uav = Cmd::uav(&ns)
        .id(5)
        .flag("--cell", 27)
        .flag("--die-on-request", 3)
        .start();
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

// Lost wake-ups (issue 10, section 1). A robot that sends every 5th request
// without its wake-up event (`--drop-wakeups`, fault injection): the run
// still completes, each lost wake-up costs one bounded re-check, and every
// one is counted in the summary, the stats file and the trace. Before the
// bounded waits the orchestrator slept for ever on the first one.
#[test]
fn a_lost_wake_up_is_recovered_and_counted() {
    let ns = namespace();
    let (trace, stats) = (temp_path("lost.jsonl"), temp_path("lost-stats.json"));
    let mut run = Cmd::run(&ns)
        .arg("--no-robot")
        .episodes(2)
        .seed(4)
        .trace(trace.display())
        .flag("--stats", stats.display())
        .start();
    run.wait_for_line("waiting for a robot");
    let mut robot = Cmd::robot(&ns).flag("--drop-wakeups", 5).guard(&ns).start();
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
    // re-check, and each of those is counted. The count is the run's total
    // (the robot's and the UAVs' own included): on a loaded machine a
    // process preempted between its send and its ring for a whole re-check
    // adds one more (seen once, 24 for 23 drops, beside two release builds),
    // so the bound is the drops' count with that much room, not exactly it.
    let recovered = stats["lost_wakeups_recovered"].as_u64().unwrap();
    assert!(
        (1..=2 * dropped).contains(&recovered),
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
    let mut run = Cmd::run(&ns)
        .episodes(0)
        .flag("--uav-deadline", "20s")
        .flag("--stats", stats.display())
        .start();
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

// A SIGSTOPped robot uses no CPU: the step that waits for its next request
// is a stall, reported as such, not a slow step of a robot that computes
// (the watchdog reads the robot's CPU time to tell the two apart).
#[test]
fn a_stopped_robot_is_a_stall_not_a_slow_step() {
    let ns = namespace();
    let stats = temp_path("robot-stopped-stats.json");
    let mut run = Cmd::run(&ns)
        .episodes(0)
        .flag("--stats", stats.display())
        .start();
    run.wait_for_line("episode 0 starts");
    let robot = child_pids(&run)[0];
    // SAFETY: kill by the pid of the robot this test's run started.
    unsafe { libc::kill(robot as i32, libc::SIGSTOP) };
    let line = run.wait_for_line("watchdog: ");
    // SAFETY: as above.
    unsafe { libc::kill(robot as i32, libc::SIGCONT) };
    assert!(line.contains("no progress for"), "{line}");
    assert!(
        line.contains("waiting for the robot's next request"),
        "{line}"
    );
    let after = stats_when(&stats, |s| s["stalls"].as_u64() >= Some(1));
    let steps = after["steps"].as_u64().unwrap_or(0);
    let later = stats_when(&stats, |s| s["steps"].as_u64() > Some(steps + 10));
    assert_eq!(later["slow_robot_steps"].as_u64(), Some(0), "{later}");
    run.signal(libc::SIGINT);
    let (status, _) = run.wait();
    assert_eq!(status.code(), Some(130), "{}", run.stderr.join("\n"));
    assert!(shm_files(&ns).is_empty(), "{:?}", shm_files(&ns));
}

// A SIGSTOPped orchestrator holds up its run while no peer is late: the
// stall is counted (it used to be none in an unpaced run: the pass after
// SIGCONT found everything ready) and said as the orchestrator's own, and
// no peer is blamed for it.
#[test]
fn a_stopped_orchestrator_is_a_stall_of_its_own() {
    let ns = namespace();
    let stats = temp_path("frozen-stats.json");
    let mut run = Cmd::run(&ns)
        .episodes(0)
        .flag("--stats", stats.display())
        .start();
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
    let mut run = Cmd::run(&ns)
        .episodes(0)
        .batch(&batch_arg)
        .flag("--uav-deadline", "300ms")
        .flag("--stats", stats.display())
        .start();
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
    use crate::util::fake_robot::FakeRobot;
    use ipc::{Refusal, ReplyKind, RequestKind};

    let ns = namespace();
    let mut run = Cmd::run(&ns).arg("--no-robot").start();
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
