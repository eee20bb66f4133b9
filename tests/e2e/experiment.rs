//! The study through the processes (`orchestrator experiment`): its files
//! agree with each other and the table, one seed gives one table, Ctrl-C
//! stops it cleanly.

use crate::util::{Cmd, StudyNamespaces, comparable, namespace, study_files, temp_path};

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
    let mut exp = Cmd::experiment()
        .flag("--runs", 4)
        .seed(3)
        .flag("--arms", arms.join(","))
        .namespace(&ns)
        .out(out.display())
        .start();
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
        let mut exp = Cmd::experiment()
            .flag("--runs", 3)
            .seed(11)
            .flag("--arms", "random-1,greedy-2")
            .namespace(&ns)
            .arg("--no-figures")
            .arg("--quiet")
            .out(out.display())
            .start();
        let (status, _) = exp.wait();
        assert!(status.success(), "{}", exp.stderr.join("\n"));
        let csv = std::fs::read_to_string(out.join("runs.csv")).unwrap();
        let table = std::fs::read_to_string(out.join("table.txt")).unwrap();
        tables.push((csv, comparable(&table)));
        let _ = std::fs::remove_dir_all(&out);
    }
    assert_eq!(tables[0], tables[1]);
}

// Ctrl-C during a study: the arm's processes stop, nothing is left in shared
// memory, no result files are written and the exit code says interrupted.
#[test]
fn an_interrupted_experiment_stops_cleanly() {
    let ns = namespace();
    let _cleanup = StudyNamespaces(ns.clone());
    let out = temp_path("experiment-interrupted");
    let _ = std::fs::remove_dir_all(&out);
    let mut exp = Cmd::experiment()
        .flag("--runs", 100000)
        .namespace(&ns)
        .arg("--no-figures")
        .out(out.display())
        .start();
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
