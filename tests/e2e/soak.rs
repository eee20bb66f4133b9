//! The chaos soak (`orchestrator soak`): every check holds through kills
//! and stops, Ctrl-C ends everything, bad input exits 2.

use crate::util::{Cmd, Proc, namespace, shm_files, temp_path};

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
    let mut soak = Cmd::orchestrator("soak")
        .namespace(&ns)
        .flag("--duration", "8s")
        .seed(5)
        .flag("--interval", "400ms")
        .out(out.display())
        .guard(&ns)
        .start();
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
    assert!(pids.iter().all(|&p| !crate::util::alive(p)), "{pids:?}");
    assert!(shm_files(&ns).is_empty(), "{:?}", shm_files(&ns));
}

// Ctrl-C of the soak alone: it ends the run and every UAV, leaves nothing in
// /dev/shm or /tmp/iceoryx2, still writes its report, and exits 130.
#[test]
fn an_interrupted_soak_ends_everything_and_exits_130() {
    let ns = namespace();
    let out = temp_path("soak-int");
    let mut soak = Cmd::orchestrator("soak")
        .namespace(&ns)
        .flag("--duration", "10m")
        .flag("--interval", "200ms")
        .flag("--hogs", 1)
        .out(out.display())
        .guard(&ns)
        .start();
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
    assert!(pids.iter().all(|&p| !crate::util::alive(p)), "{pids:?}");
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
