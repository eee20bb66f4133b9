//! A run through the processes: it equals the in-process run step for step,
//! one seed gives one trace, UAVs attached by hand join and are asked, joins
//! that would pass the selection caps are refused, a robot whose policy
//! cannot choose goes on, the live view draws every step, a closed standard
//! output ends the run.

use crate::util::{
    Cmd, Proc, asked_steps, namespace, paced_run_without_uavs, paced_run_without_uavs_with,
    read_trace, scenario_without_uavs, shm_files, stats_when, steps, temp_path,
};

// The default episode through the processes equals the in-process run of the
// same `shared` logic with the same seed, step for step.
#[test]
fn a_run_through_the_processes_matches_the_in_process_run() {
    let ns = namespace();
    let (process_trace, simulated_trace) = (temp_path("run.jsonl"), temp_path("sim.jsonl"));
    let mut run = Cmd::run(&ns)
        .seed(7)
        .episodes(3)
        .trace(process_trace.display())
        .start();
    let (status, stdout) = run.wait();
    assert!(
        status.success(),
        "orchestrator failed: {status}\n{stdout}\n{}",
        run.stderr.join("\n")
    );
    assert!(stdout.contains("summary: run"), "{stdout}");
    assert!(stdout.contains("refusals 0"), "{stdout}");
    let mut sim = Cmd::simulate()
        .seed(7)
        .episodes(3)
        .trace(simulated_trace.display())
        .start();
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

// A UAV attached by hand while the orchestrator runs joins from the next
// step, and is asked when it is the best (here the only) choice; a UAV that
// leaves with Ctrl-C leaves cleanly.
#[test]
fn a_uav_attached_mid_run_is_asked_from_the_next_step() {
    let ns = namespace();
    let (mut run, scenario, trace) = paced_run_without_uavs(&ns, "4", "25ms");
    let mut uav = Cmd::uav(&ns)
        .id(13)
        .flag("--ring", "outer")
        .flag("--phase", 3)
        .start();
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
    let mut run = Cmd::run(&ns)
        .scenario(scenario.display())
        .arg("--no-robot")
        .episodes(0)
        .step_interval("5ms")
        .flag("--stats", stats.display())
        .start();
    run.wait_for_line("waiting for a robot");
    let mut robot = Cmd::robot(&ns)
        .scenario(scenario.display())
        .policy("optimal")
        .guard(&ns)
        .start();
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

// The live view: one frame per step, in plain text when the output is not a
// terminal, showing the robot's belief (it reaches the orchestrator over the
// belief service); the run ends cleanly.
#[test]
fn the_live_view_draws_every_step() {
    let ns = namespace();
    let mut run = Cmd::run(&ns)
        .arg("--watch")
        .step_interval("1ms")
        .seed(4)
        .start();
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

// `orchestrator run | head -1`: the reader goes away after one line; the run
// ends cleanly (exit 0, no panic), every process stops and nothing is left.
#[test]
fn a_closed_stdout_ends_the_run_cleanly() {
    use std::io::BufRead;
    use std::os::unix::process::CommandExt;
    let ns = namespace();
    let mut child = std::process::Command::new(crate::util::bin_dir().join("orchestrator"))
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
