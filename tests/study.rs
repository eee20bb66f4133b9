//! End-to-end tests of what the study's concurrency rests on: a run that
//! starts at episode `e` (`run --first-episode`) plays episode `e` exactly
//! as a run from episode 0 does.

// Test code: a failed unwrap is a failed test.
#![allow(clippy::unwrap_used)]
#[allow(dead_code)]
mod util;

use util::{Proc, namespace, read_trace, shm_files, temp_path};

// Episodes 2 and 3 through the processes, started at episode 2, are the
// in-process run's episodes 2 and 3, step for step (random-2: the robot's
// draws use the episode's real number too).
#[test]
fn a_run_from_episode_e_plays_episode_e() {
    let ns = namespace();
    let (process_trace, simulated_trace) = (temp_path("from2.jsonl"), temp_path("sim4.jsonl"));
    let common = ["--seed", "7", "--policy", "random-2"];
    let mut run = Proc::start(
        "orchestrator",
        &[
            &["run", "--namespace", &ns, "--first-episode", "2"],
            &common[..],
            &[
                "--episodes",
                "2",
                "--trace",
                process_trace.to_str().unwrap(),
            ],
        ]
        .concat(),
        Some(&ns),
    );
    let (status, stdout) = run.wait();
    assert!(status.success(), "{stdout}\n{}", run.stderr.join("\n"));
    assert!(stdout.contains("episode 2: return"), "{stdout}");
    assert!(stdout.contains("episode 3: return"), "{stdout}");
    let mut sim = Proc::start(
        "orchestrator",
        &[
            &["simulate", "--episodes", "4"],
            &common[..],
            &["--trace", simulated_trace.to_str().unwrap()],
        ]
        .concat(),
        None,
    );
    let (status, _) = sim.wait();
    assert!(status.success(), "{}", sim.stderr.join("\n"));
    let record = |l: &serde_json::Value| serde_json::json!([l["episode"], l["step"]]);
    let got: Vec<_> = read_trace(&process_trace).iter().map(record).collect();
    let want: Vec<_> = read_trace(&simulated_trace)
        .iter()
        .filter(|l| l["episode"].as_u64().unwrap() >= 2)
        .map(record)
        .collect();
    assert!(!got.is_empty());
    assert_eq!(got, want, "episodes 2 and 3 differ");
    assert!(shm_files(&ns).is_empty(), "{:?}", shm_files(&ns));
}
