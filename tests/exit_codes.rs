//! The exit-code table (README "Exit codes", `shared::exit`), end to end:
//! the same codes from every binary for the same kind of ending.

// Test code: a failed unwrap is a failed test.
#![allow(clippy::unwrap_used)]

// Shared with the other end-to-end tests, which use more of it.
#[allow(dead_code)]
mod util;

use util::{Proc, namespace, shm_files};

// A run with no processes of its own: a UAV launcher and a robot started by
// hand join it. Ctrl-C of the launcher: it and its UAVs say "interrupted"
// (130). The orchestrator stopped (SIGSTOP) mid-run: the robot, past its
// reply timeout, says "the run failed" (1), not "bad input" (2), and so does
// the run it left. A second robot is refused: bad input (2).
#[test]
fn every_binary_ends_with_the_tables_codes() {
    let ns = namespace();
    let mut run = Proc::start(
        "orchestrator",
        &[
            "run",
            "--namespace",
            &ns,
            "--no-uavs",
            "--no-robot",
            "--episodes",
            "0",
            "--step-interval",
            "5ms",
        ],
        Some(&ns),
    );
    run.wait_for_line("waiting for a robot");
    let mut swarm = Proc::start("uav-swarm", &["launch", "--namespace", &ns], Some(&ns));
    swarm.wait_for_line("joined run");
    let mut robot = Proc::start(
        "robot",
        &["--namespace", &ns, "--reply-timeout", "1"],
        Some(&ns),
    );
    robot.wait_for_line("robot: joined");
    let mut second = Proc::start("robot", &["--namespace", &ns], Some(&ns));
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
