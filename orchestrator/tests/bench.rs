//! Smoke test of `orchestrator bench`: a tiny run produces a well-formed
//! table and files, and leaves nothing in shared memory. No timing is
//! checked: benchmarks are not tests.

use std::path::PathBuf;
use std::process::Command;

fn out_dir() -> PathBuf {
    std::env::temp_dir().join(format!("ap-bench-smoke-{}", std::process::id()))
}

fn leftovers(pid: u32) -> Vec<String> {
    let prefix = format!("iox2_ap-bench-{pid}_");
    let mut found = Vec::new();
    let mut dirs = vec![PathBuf::from("/dev/shm"), PathBuf::from("/tmp/iceoryx2")];
    while let Some(dir) = dirs.pop() {
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for entry in entries.flatten() {
            if entry.file_type().is_ok_and(|t| t.is_dir()) {
                dirs.push(entry.path());
            } else if entry.file_name().to_string_lossy().starts_with(&prefix) {
                found.push(entry.path().display().to_string());
            }
        }
    }
    found
}

#[test]
fn a_tiny_bench_prints_a_table_and_writes_csv_and_json() {
    let dir = out_dir();
    let _ = std::fs::remove_dir_all(&dir);
    let child = Command::new(env!("CARGO_BIN_EXE_orchestrator"))
        .args([
            "bench",
            "--round-trips",
            "50",
            "--steps",
            "0",
            "--uavs",
            "none",
            "--wait",
            "spin-then-block=20us",
            "--out",
        ])
        .arg(&dir)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("starting orchestrator bench");
    let pid = child.id();
    let output = child
        .wait_with_output()
        .expect("running orchestrator bench");
    let stdout = String::from_utf8_lossy(&output.stdout);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "bench failed:\n{stdout}\n{stderr}");
    assert!(stdout.contains("placement unpinned"), "{stdout}");
    assert!(stdout.contains("wait spin-then-block=20us"), "{stdout}");
    for what in [
        "iceoryx2 request-response round trip",
        "Unix socket round trip",
    ] {
        let line = stdout
            .lines()
            .find(|l| l.starts_with(what))
            .unwrap_or_else(|| panic!("no {what} row in\n{stdout}"));
        let numbers: Vec<f64> = line[what.len()..]
            .split_whitespace()
            .map(|x| x.parse().expect("a number"))
            .collect();
        assert_eq!(numbers.len(), 6, "{line}");
        assert_eq!(numbers[0], 50.0, "{line}");
        assert!(numbers[1..].windows(2).all(|w| w[0] <= w[1]), "{line}");
    }
    let csv = std::fs::read_to_string(dir.join("bench.csv")).expect("bench.csv");
    let lines: Vec<&str> = csv.lines().collect();
    assert!(lines[0].starts_with("name,count,p50_us"), "{csv}");
    assert_eq!(lines.len(), 3, "{csv}");
    for line in &lines[1..] {
        assert_eq!(
            line.split(',').count(),
            lines[0].split(',').count(),
            "{line}"
        );
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("bench.json")).expect("bench.json"))
            .expect("bench.json is JSON");
    assert_eq!(json["rows"].as_array().map(Vec::len), Some(2));
    assert_eq!(json["rows"][0]["name"], "iceoryx2-rtt");
    assert_eq!(json["rows"][1]["count"], 50);
    assert_eq!(json["placement"], "unpinned");
    assert!(leftovers(pid).is_empty(), "{:?}", leftovers(pid));
    std::fs::remove_dir_all(&dir).expect("removing the output folder");
}

#[test]
fn bad_bench_flags_are_errors_with_code_2() {
    for args in [
        &["bench", "--wait", "spin"][..],
        &["bench", "--pin", "numa"][..],
        &["bench", "--uavs", "12,x"][..],
        &["bench", "--budgets", "-1"][..],
        &["bench", "--round-trips", "0"][..],
        &["bench", "--uavs", "12,x"][..],
        &["bench", "--budgets", "-1"][..],
    ] {
        let output = Command::new(env!("CARGO_BIN_EXE_orchestrator"))
            .args(args)
            .output()
            .expect("running orchestrator bench");
        assert_eq!(output.status.code(), Some(2), "{args:?}");
        assert!(!output.stderr.is_empty(), "{args:?}");
    }
}
