//! The exit-code table (README "Exit codes", `cmdline::exit`), end to end:
//! the same codes from every binary for the same kind of ending.

// Shared with the other end-to-end tests, which use more of it.

use crate::util::{Cmd, Proc, namespace, shm_files};

// A run with no processes of its own: a UAV launcher and a robot started by
// hand join it. Ctrl-C of the launcher: it and its UAVs say "interrupted"
// (130). The orchestrator stopped (SIGSTOP) mid-run: the robot, past its
// reply timeout, says "the run failed" (1), not "bad input" (2), and so does
// the run it left. A second robot is refused: bad input (2).
#[test]
fn every_binary_ends_with_the_tables_codes() {
    let ns = namespace();
    let mut run = Cmd::run(&ns)
        .arg("--no-uavs")
        .arg("--no-robot")
        .episodes(0)
        .step_interval("5ms")
        .start();
    run.wait_for_line("waiting for a robot");
    let mut swarm = Cmd::new("uav-swarm")
        .arg("launch")
        .namespace(&ns)
        .guard(&ns)
        .start();
    swarm.wait_for_line("joined run");
    let mut robot = Cmd::robot(&ns)
        .flag("--reply-timeout", 1)
        .guard(&ns)
        .start();
    robot.wait_for_line("robot: joined");
    let mut second = Cmd::robot(&ns).guard(&ns).start();
    let (status, _) = second.wait();
    assert_eq!(status.code(), Some(2), "{}", second.stderr.join("\n"));

    swarm.signal(libc::SIGINT);
    let (status, _) = swarm.wait();
    let text = swarm.stderr.join("\n");
    assert_eq!(status.code(), Some(130), "{text}");
    assert!(text.contains("left run"), "{text}");

    run.signal(libc::SIGSTOP);
    let (status, _) = robot.wait();
    run.signal(libc::SIGCONT);
    let text = robot.stderr.join("\n");
    assert_eq!(status.code(), Some(1), "{text}");
    assert!(
        text.contains("no reply from the orchestrator within 1 s"),
        "{text}"
    );

    // The run cannot go on without its robot: it failed (1).
    let (status, _) = run.wait();
    let text = run.stderr.join("\n");
    assert_eq!(status.code(), Some(1), "{text}");
    assert!(
        text.contains("the robot process exited unexpectedly"),
        "{text}"
    );
    assert!(shm_files(&ns).is_empty(), "{:?}", shm_files(&ns));
}

// `ACTIVE_PERCEPTION_LOG` covers the whole run: set on the orchestrator, its
// robot and UAVs inherit it. At `warn`, a healthy one-episode run prints
// none of the progress (info) lines of any process, which the same run
// prints by default; a bad value is bad input (2), named, before anything
// starts.
#[test]
fn the_log_filter_covers_every_process_of_a_run() {
    // Info lines of the orchestrator, the robot and a UAV.
    const INFO: [&str; 5] = [
        "orchestrator: started the robot",
        "orchestrator: UAV 0 joined",
        "robot: planned in",
        "robot: joined",
        "uav-swarm[0]: joined run",
    ];
    let run_with = |filter: Option<&str>| {
        let ns = namespace();
        let args = ["run", "--namespace", &ns, "--seed", "3", "--episodes", "1"];
        let mut run = Proc::start_logging("orchestrator", &args, Some(&ns), filter);
        let (status, stdout) = run.wait();
        let text = run.stderr.join("\n");
        assert!(status.success(), "{status}\n{stdout}\n{text}");
        assert!(shm_files(&ns).is_empty(), "{:?}", shm_files(&ns));
        text
    };
    let all = run_with(None);
    for line in INFO {
        assert!(all.contains(line), "no {line:?} by default:\n{all}");
    }
    let warn = run_with(Some("warn"));
    for line in INFO {
        assert!(!warn.contains(line), "{line:?} at warn:\n{warn}");
    }
    // A per-target entry lets the robot's lines through, and only them.
    let robot = run_with(Some("warn,robot=info"));
    assert!(robot.contains("robot: planned in"), "{robot}");
    assert!(
        !robot.contains("orchestrator: started the robot"),
        "{robot}"
    );
    assert!(!robot.contains("uav-swarm[0]: joined run"), "{robot}");

    for bin in ["orchestrator", "robot", "uav-swarm"] {
        let ns = namespace();
        let mut proc = Proc::start_logging(
            bin,
            &["--namespace", &ns],
            Some(&ns),
            Some("info,robot=loud"),
        );
        let (status, _) = proc.wait();
        let text = proc.stderr.join("\n");
        assert_eq!(status.code(), Some(2), "{bin}: {text}");
        assert!(
            text.starts_with(&format!(
                "{bin}: error: ACTIVE_PERCEPTION_LOG: `loud` is not a level (allowed: "
            )),
            "{bin}: {text}"
        );
        assert!(shm_files(&ns).is_empty(), "{bin}: {:?}", shm_files(&ns));
    }
}

// `uav-swarm launch` of a namespace without a run: nothing to join, bad
// input (2), said once, before any UAV is started (it used to start twelve
// that each said so, and exit 1), and nothing left behind.
#[test]
fn a_launch_without_a_run_is_refused_once_with_code_2() {
    let ns = namespace();
    let mut launch = Cmd::new("uav-swarm")
        .arg("launch")
        .namespace(&ns)
        .guard(&ns)
        .start();
    let (status, stdout) = launch.wait();
    let text = launch.stderr.join("\n");
    assert_eq!(status.code(), Some(2), "{text}");
    assert_eq!(
        text.matches("no orchestrator is running").count(),
        1,
        "{text}"
    );
    assert!(!stdout.contains("started UAV"), "{stdout}");
    assert!(shm_files(&ns).is_empty(), "{:?}", shm_files(&ns));
}
