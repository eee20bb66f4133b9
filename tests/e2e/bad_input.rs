//! Bad input on every binary's command line and in every file: a clear
//! message naming what is wrong, exit code 2, nothing started, nothing left.

use crate::util::{Proc, namespace, shm_files, temp_path};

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
    let p = |path: &crate::util::TempPath| path.to_str().unwrap().to_owned();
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
