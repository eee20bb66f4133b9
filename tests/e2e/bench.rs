//! Smoke test of `orchestrator bench` through the real processes: a quick
//! run (baselines on both wake-up paths, the step's socket twin in both
//! shapes, the paper's scenario on both paths, its first two UAVs local and
//! remote (a gateway on loopback TCP), as Rust UAVs on the standard event
//! and as Python UAVs, one small scaling run with
//! greedy and lazy greedy, a tiny timed study) prints every row, floor and
//! ratio and writes well-formed files, and leaves nothing in shared memory.
//! No timing is checked: benchmarks are not tests. And every waiting mode
//! and wake-up path gives one trace for one seed.

use std::process::{Command, Stdio};

#[test]
fn a_quick_bench_through_the_processes_reports_every_phase() {
    let dir = crate::util::temp_path("bench-out");
    let _ = std::fs::remove_dir_all(&dir);
    // The Python UAV's virtual environment beside the build: the bench
    // finds it there for its Python rows.
    crate::util::python();
    let child = Command::new(crate::util::bin_dir().join("orchestrator"))
        .args(["bench", "--quick", "--round-trips", "50", "--out"])
        .arg(&dir)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let pid = child.id();
    let output = child.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "bench failed:\n{stdout}\n{stderr}");
    let mut rows = vec![
        "iceoryx2 request-response round trip, semaphore",
        "iceoryx2 request-response round trip, socket-event",
        "Unix socket round trip",
        "socket twin step, relay",
        "socket twin step, direct",
        "12 UAVs, budget 2, greedy: step IPC",
        "12 UAVs, budget 2, lazy: step IPC",
        "relay step: 6 x iceoryx2 semaphore one-way wake-up",
        "relay step: 6 x iceoryx2 socket-event one-way wake-up",
        "relay step: 6 x Unix socket one-way wake-up",
        "direct step: 5 x Unix socket one-way wake-up",
        "step IPC p50 (semaphore) / 3 iceoryx2 semaphore round trips p50",
        "step IPC p50 (semaphore) / 3 Unix socket round trips p50",
        "step IPC p50 (semaphore) / socket twin (relay",
        "step IPC p50 (socket-event) / socket twin (relay",
        "step IPC p50 (semaphore) / hand-off floor (relay: 6 x iceoryx2 semaphore one-way)",
        "step IPC p50, semaphore / socket-event",
        "socket twin p50, direct / relay",
        "simulate, 5 arms x 4 episodes in one process (s)",
        "experiment --jobs 1, 5 arms x 4 runs (s)",
        "experiment --jobs 1 / simulate, wall time",
        "2 Rust UAVs: perception round trip",
        "2 Rust UAVs on the standard event: perception round trip",
        "2 Python UAVs: perception round trip",
        "2 Python UAVs: whole step",
    ];
    // The remote rows need a uav-swarm with remote UAVs (`--features
    // remote`); without it the bench says why it has none.
    let remote_rows = [
        "2 local UAVs: perception round trip",
        "2 local UAVs: whole step",
        "2 remote UAVs: perception round trip",
        "2 remote UAVs: whole step",
    ];
    if cfg!(feature = "remote") {
        rows.extend(remote_rows);
    } else {
        assert!(
            stdout.contains("remote rows not measured") && stdout.contains("--features remote"),
            "{stdout}"
        );
        for row in remote_rows {
            assert!(!stdout.contains(row), "{row} in\n{stdout}");
        }
    }
    let phases = [
        "action round trip",
        "selection (robot)",
        "perception round trip",
        "belief updates (robot)",
        "whole step",
        "step IPC (step - robot compute)",
    ];
    let paper: Vec<String> = ["semaphore", "socket-event"]
        .iter()
        .flat_map(|path| {
            phases
                .iter()
                .map(move |p| format!("paper step, {path}: {p}"))
        })
        .collect();
    rows.extend(paper.iter().map(String::as_str));
    for row in rows {
        assert!(
            stdout.lines().any(|l| l.starts_with(row)),
            "no {row} in\n{stdout}"
        );
    }
    assert!(stdout.contains("placement unpinned, wait "), "{stdout}");
    for what in [
        "iceoryx2 request-response round trip, semaphore",
        "iceoryx2 request-response round trip, socket-event",
        "Unix socket round trip",
        "socket twin step, relay (the orchestrator relays the readings)",
        "socket twin step, direct (the UAVs reply to the robot too)",
    ] {
        let line = stdout.lines().find(|l| l.starts_with(what)).unwrap();
        let numbers: Vec<f64> = line[what.len()..]
            .split_whitespace()
            .map(|x| x.parse().expect("a number"))
            .collect();
        assert_eq!(numbers.len(), 6, "{line}");
        assert!(numbers[0] > 0.0, "{line}");
        assert!(numbers[1..].windows(2).all(|w| w[0] <= w[1]), "{line}");
    }
    let csv = std::fs::read_to_string(dir.join("bench.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert!(lines[0].starts_with("name,count,p50_us"), "{csv}");
    let columns = lines[0].split(',').count();
    // The ping-pongs, the twin's shapes, the paper runs, greedy and lazy.
    assert!(lines.len() >= 1 + 3 + 2 + 2 * 6 + 3 + 3, "{csv}");
    for name in ["twin-step-relay,", "twin-step-direct,"] {
        assert!(lines.iter().any(|l| l.starts_with(name)), "{csv}");
    }
    assert!(
        lines.iter().all(|l| l.split(',').count() == columns),
        "{csv}"
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("bench.json")).unwrap()).unwrap();
    assert_eq!(json["scaling"][0]["uavs"], 12);
    assert_eq!(json["scaling"][0]["name"], "scale-n12-b2-greedy");
    assert_eq!(json["scaling"][1]["name"], "scale-n12-b2-lazy");
    assert_eq!(json["scaling"][1]["steps"], json["scaling"][0]["steps"]);
    let names = |key: &str| -> Vec<String> {
        json[key]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x["name"].as_str().unwrap().to_string())
            .collect()
    };
    assert_eq!(
        names("floors"),
        [
            "handoff-floor-relay-iceoryx2-semaphore",
            "handoff-floor-relay-iceoryx2-socket-event",
            "handoff-floor-relay-socket",
            "handoff-floor-direct-iceoryx2-semaphore",
            "handoff-floor-direct-iceoryx2-socket-event",
            "handoff-floor-direct-socket"
        ]
    );
    for ratio in [
        "step-ipc-semaphore-vs-twin-relay",
        "step-ipc-socket-event-vs-twin-relay",
        "step-ipc-semaphore-vs-handoff-floor-relay-iceoryx2-semaphore",
        "step-ipc-semaphore-vs-step-ipc-socket-event",
        "step-ipc-semaphore-vs-3-socket-rtt",
        "twin-direct-vs-twin-relay",
        "study-simulate-s",
        "study-jobs-1-s",
        "study-jobs-1-vs-simulate",
    ] {
        assert!(names("ratios").iter().any(|n| n == ratio), "no {ratio}");
    }
    let rows = names("rows");
    assert_eq!(rows[3..5], ["twin-step-relay", "twin-step-direct"]);
    assert!(rows.iter().any(|r| r == "step-ipc-semaphore"), "{rows:?}");
    for key in ["remote-step-perceive-local", "remote-step-perceive-remote"] {
        let found = rows.iter().any(|r| r == key);
        assert_eq!(found, cfg!(feature = "remote"), "{key} in {rows:?}");
    }
    assert!(
        rows.iter().any(|r| r == "step-ipc-socket-event"),
        "{rows:?}"
    );
    assert_eq!(json["rows"][3]["count"], 40);
    assert_eq!(json["twin_steps"], 40);
    assert_eq!(
        json["scaling"][0]["steps"].as_u64().map(|n| n > 0),
        Some(true)
    );
    assert_eq!(json["ratios"].as_array().map(|r| r.len() >= 2), Some(true));
    assert_eq!(json["rows"][0]["name"], "iceoryx2-semaphore-rtt");
    assert_eq!(json["rows"][1]["name"], "iceoryx2-socket-event-rtt");
    assert_eq!(json["rows"][2]["count"], json["rows"][0]["count"]);
    assert_eq!(json["placement"], "unpinned");
    assert_eq!(
        json["wakes"],
        serde_json::json!(["semaphore", "socket-event"])
    );
    let prefix = format!("bench-{pid}");
    assert!(
        crate::util::shm_files(&prefix).is_empty(),
        "{:?}",
        crate::util::shm_files(&prefix)
    );
    let study = crate::util::study_files(&format!("{prefix}-j"));
    assert!(study.is_empty(), "{study:?}");
    for suffix in ["-p0", "-p1", "-s0", "-s1"] {
        let ns = format!("{prefix}{suffix}");
        assert!(
            crate::util::shm_files(&ns).is_empty(),
            "{:?}",
            crate::util::shm_files(&ns)
        );
    }
    // The scratch folder (policy, phase files, the twin's sockets) is gone.
    let scratch = std::env::temp_dir().join(format!("ap-bench-{pid}"));
    assert!(!scratch.exists(), "{} is still there", scratch.display());
    std::fs::remove_dir_all(&dir).unwrap();
}

// One seed, one trace, in every mode: blocking or spinning first, on either
// wake-up path.
#[test]
fn every_waiting_mode_and_wake_path_gives_one_trace_bit_for_bit() {
    let mut traces = Vec::new();
    for (wait, wake) in [
        ("blocking", "semaphore"),
        ("spin-then-block=20us", "semaphore"),
        ("blocking", "socket-event"),
        ("spin-then-block=20us", "socket-event"),
    ] {
        let ns = crate::util::namespace();
        let trace = crate::util::temp_path(&format!("wait-{ns}.jsonl"));
        let output = Command::new(crate::util::bin_dir().join("orchestrator"))
            .args(["run", "--namespace", &ns, "--episodes", "2", "--wait", wait])
            .args(["--wake", wake])
            .arg("--trace")
            .arg(&trace)
            .stdin(Stdio::null())
            .output()
            .unwrap();
        assert!(
            output.status.success(),
            "run --wait {wait} --wake {wake} failed:\n{}",
            String::from_utf8_lossy(&output.stderr)
        );
        assert!(
            crate::util::shm_files(&ns).is_empty(),
            "{:?}",
            crate::util::shm_files(&ns)
        );
        traces.push(crate::util::timeless(&crate::util::read_trace(&trace)));
        std::fs::remove_file(&trace).unwrap();
    }
    assert!(!traces[0].is_empty());
    for other in &traces[1..] {
        assert_eq!(&traces[0], other);
    }
}
