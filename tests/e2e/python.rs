//! The Python UAV (`python/`, over iceoryx2's own Python bindings) in a run
//! of the Rust processes: it joins through the standard wake path, is asked
//! and counted, gives the Rust UAV's trace for a seed, and costs at most a
//! deadline when killed, stopped or answering garbage.

use crate::util::{
    Cmd, Proc, asked_steps, namespace, paced_run_without_uavs_with, read_trace, shm_files,
    stats_when, temp_path,
};

/// The Python UAV of run `ns`: `id` hovering over `cell`, `extra` flags
/// added.
fn python_uav(ns: &str, id: u32, cell: u32, extra: &[&str]) -> Proc {
    Cmd::python_uav(ns)
        .id(id)
        .flag("--cell", cell)
        .extend(extra)
        .start()
}

/// The paper's scenario cut to its first UAV, and that UAV's command line.
fn scenario_with_one_uav() -> (
    crate::util::TempPath,
    shared::scenario::Scenario,
    Vec<String>,
) {
    let mut scenario = shared::scenario::Scenario::paper();
    scenario.uavs.truncate(1);
    let file = temp_path(&format!("python-scenario-{}.toml", namespace()));
    std::fs::write(&file, scenario.to_toml()).expect("writing a scenario");
    let args = scenario.uavs[0]
        .command_line(&scenario)
        .expect("a command line");
    (file, scenario, args)
}

/// A traced run of `scenario` (3 episodes, seed 11), `extra` flags added.
fn traced_run(
    ns: &str,
    scenario: &std::path::Path,
    trace: &std::path::Path,
    extra: &[&str],
) -> Proc {
    // The virtual environment first: made or refreshed, it takes seconds.
    crate::util::python();
    Cmd::run(ns)
        .scenario(scenario.display())
        .episodes(3)
        .seed(11)
        .trace(trace.display())
        .extend(extra)
        .start()
}

/// The stats file's JSON.
fn stats(path: &std::path::Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).expect("a stats file")).expect("JSON")
}

// A Python UAV attached to a running run is admitted, appears on the
// roster, is asked, and its readings count: no entry of it missing, none
// refused; it stops when the run is over.
#[test]
fn a_python_uav_joins_is_asked_and_its_readings_count() {
    let ns = namespace();
    let (file, scenario, uav_args) = scenario_with_one_uav();
    let id = scenario.uavs[0].id;
    let (stats_file, trace) = (temp_path("python-stats.json"), temp_path("python.jsonl"));
    let stats_flag = stats_file.display().to_string();
    // The run waits for the scenario's UAV: this Python one.
    let mut run = traced_run(&ns, &file, &trace, &["--no-uavs", "--stats", &stats_flag]);
    run.wait_for_line("waiting for");
    let mut uav = Cmd::python_uav(&ns).extend(&uav_args).start();
    run.wait_for_line(&format!("UAV {id} joined"));
    uav.wait_for_line("answered its first request");
    let (status, stdout) = run.wait();
    assert!(status.success(), "{stdout}\n{}", run.stderr.join("\n"));
    let (status, _) = uav.wait();
    assert!(status.success(), "{}", uav.stderr.join("\n"));
    assert!(
        uav.stderr
            .iter()
            .any(|l| l.contains("is over; leaving after")),
        "{}",
        uav.stderr.join("\n")
    );
    let (asked, missing) = asked_steps(&read_trace(&trace), u64::from(id));
    assert!(asked.len() >= 3, "asked {asked:?}");
    assert!(missing.is_empty(), "missing at {missing:?}");
    let stats = stats(&stats_file);
    assert_eq!(stats["joins"], 1, "{stats}");
    assert_eq!(stats["bad_readings"], 0, "{stats}");
    assert_eq!(stats["missing_readings"], 0, "{stats}");
    assert!(shm_files(&ns).is_empty(), "{:?}", shm_files(&ns));
}

// One seed, one trace: the Python UAV in place of the scenario's Rust UAV
// of the same id, sensor and patrol (the orchestrator waits for it with
// --no-uavs) gives exactly the Rust UAV's trace, ledger included: its
// readings are the inverse CDF of the orchestrator's draws.
#[test]
fn a_python_uav_gives_the_trace_of_the_rust_uav() {
    let (file, scenario, uav_args) = scenario_with_one_uav();
    let rust_ns = namespace();
    let rust_trace = temp_path(&format!("rust-trace-{rust_ns}.jsonl"));
    let mut rust = traced_run(&rust_ns, &file, &rust_trace, &[]);
    let (status, stdout) = rust.wait();
    assert!(status.success(), "{stdout}\n{}", rust.stderr.join("\n"));

    let ns = namespace();
    let python_trace = temp_path(&format!("python-trace-{ns}.jsonl"));
    let mut run = traced_run(&ns, &file, &python_trace, &["--no-uavs"]);
    run.wait_for_line("waiting for");
    let mut uav = Cmd::python_uav(&ns).extend(&uav_args).start();
    let (status, stdout) = run.wait();
    assert!(status.success(), "{stdout}\n{}", run.stderr.join("\n"));
    assert!(uav.wait().0.success(), "{}", uav.stderr.join("\n"));

    // Every field of every line but the count of lost wake-ups recovered
    // (the processes' timing, not the episode's).
    let lines = |path: &std::path::Path| crate::util::timeless(&read_trace(path));
    let (rust_lines, python_lines) = (lines(&rust_trace), lines(&python_trace));
    let (asked, _) = asked_steps(&rust_lines, u64::from(scenario.uavs[0].id));
    assert!(asked.len() > 5, "the UAV was asked only at {asked:?}");
    assert_eq!(rust_lines, python_lines, "the traces differ");
    assert!(shm_files(&ns).is_empty() && shm_files(&rust_ns).is_empty());
}

// Faults, as for a Rust UAV: a SIGSTOPped Python UAV costs one deadline and
// is suspended until it answers (SIGCONT), a SIGKILLed one is dropped at
// once, a SIGTERMed one leaves cleanly; the run goes on throughout.
#[test]
fn a_python_uav_stopped_killed_or_terminated_costs_at_most_a_deadline() {
    let ns = namespace();
    crate::util::python();
    let stats_file = temp_path("python-faults-stats.json");
    let stats_flag = stats_file.display().to_string();
    let (mut run, _scenario, _trace) = paced_run_without_uavs_with(
        &ns,
        "0",
        "5ms",
        &["--stats", &stats_flag, "--uav-deadline", "300ms"],
    );
    let mut uavs: Vec<Proc> = [(5, 27), (6, 36), (7, 18)]
        .iter()
        .map(|&(id, cell)| python_uav(&ns, id, cell, &[]))
        .collect();
    for uav in &mut uavs {
        uav.wait_for_line("answered its first request");
    }
    uavs[0].signal(libc::SIGSTOP);
    let suspended = stats_when(&stats_file, |s| s["suspensions"].as_u64() >= Some(1));
    uavs[0].signal(libc::SIGCONT);
    let back = stats_when(&stats_file, |s| s["resumptions"].as_u64() >= Some(1));
    assert!(
        back["missing_readings"].as_u64() >= Some(1),
        "the missed deadline's entry: {suspended}"
    );
    uavs[1].signal(libc::SIGKILL);
    let (status, _) = uavs[1].wait();
    assert_eq!(status.code(), None, "killed by a signal");
    run.wait_for_line("UAV 6 (pid");
    uavs[2].signal(libc::SIGTERM);
    let (status, _) = uavs[2].wait();
    assert!(status.success(), "{}", uavs[2].stderr.join("\n"));
    let after = stats_when(&stats_file, |s| s["leaves"].as_u64() >= Some(1));
    let steps = after["steps"].as_u64().unwrap();
    let later = stats_when(&stats_file, |s| s["steps"].as_u64() >= Some(steps + 50));
    assert_eq!(later["deaths"], 1, "{later}");
    assert_eq!(later["steps_over_budget"], 0, "{later}");
    run.signal(libc::SIGINT);
    let (status, _) = run.wait();
    assert_eq!(status.code(), Some(130), "{}", run.stderr.join("\n"));
    uavs[0].signal(libc::SIGTERM);
    assert!(uavs[0].wait().0.success(), "{}", uavs[0].stderr.join("\n"));
    assert!(shm_files(&ns).is_empty(), "{:?}", shm_files(&ns));
}

// Garbage from a Python UAV (a reading off the map, an entry for an
// episode it was not asked, an entry in another UAV's name) is refused and
// counted, its entry missing and never folded into the belief; the UAV
// stays on the roster and is asked again.
#[test]
fn garbage_from_a_python_uav_is_refused_and_counted() {
    let (file, scenario, uav_args) = scenario_with_one_uav();
    let id = scenario.uavs[0].id;
    for kind in ["reading", "episode", "uav"] {
        let ns = namespace();
        let stats_file = temp_path(&format!("python-garbage-{kind}.json"));
        let trace = temp_path(&format!("python-garbage-{kind}.jsonl"));
        let stats_flag = stats_file.display().to_string();
        let mut run = traced_run(&ns, &file, &trace, &["--no-uavs", "--stats", &stats_flag]);
        run.wait_for_line("waiting for");
        let mut uav = Cmd::python_uav(&ns)
            .extend(&uav_args)
            .extend(["--garbage-on-request", "2", "--garbage", kind])
            .start();
        let (status, stdout) = run.wait();
        assert!(
            status.success(),
            "{kind}: {stdout}\n{}",
            run.stderr.join("\n")
        );
        assert!(
            stdout.contains("missing readings 1 (1 refused as garbage)"),
            "{kind}: {stdout}"
        );
        assert!(
            run.stderr
                .iter()
                .any(|l| l.contains(&format!("refused a reply of UAV {id}"))),
            "{kind}: {}",
            run.stderr.join("\n")
        );
        assert_eq!(stats(&stats_file)["bad_readings"], 1, "{kind}");
        let (asked, missing) = asked_steps(&read_trace(&trace), u64::from(id));
        assert!(
            asked.len() >= 3,
            "{kind}: asked again after the garbage: {asked:?}"
        );
        assert_eq!(
            missing,
            vec![asked[1]],
            "{kind}: only the garbage step is missing"
        );
        assert!(uav.wait().0.success(), "{kind}: {}", uav.stderr.join("\n"));
        assert!(shm_files(&ns).is_empty(), "{kind}: {:?}", shm_files(&ns));
    }
}

// What a user gets wrong with the Python UAV: a clear error and exit code 2,
// as with `uav-swarm`: no run to join, bad flags, an id already attached.
#[test]
fn a_python_uav_refuses_bad_input_with_exit_code_2() {
    let ns = namespace();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (
            vec!["--id", "3", "--cell", "27"],
            "no orchestrator is running",
        ),
        (
            vec!["--id", "3", "--cell", "27", "--cost", "-1"],
            "a cost is finite and > 0",
        ),
        (
            vec!["--id", "3", "--cell", "27", "--fov", "4"],
            "a field of view is odd",
        ),
        (vec!["--id", "99999999999", "--cell", "27"], "an id is 0 to"),
        (vec!["--id", "3"], "one of the arguments"),
    ];
    for (args, needle) in cases {
        let mut uav = Cmd::python_uav(&ns).extend(&args).start();
        let (status, _) = uav.wait();
        assert_eq!(
            status.code(),
            Some(2),
            "{args:?}: {}",
            uav.stderr.join("\n")
        );
        assert!(
            uav.stderr.iter().any(|l| l.contains(needle)),
            "{args:?}: no {needle:?} in {}",
            uav.stderr.join("\n")
        );
    }
    let mut bad_ns = Cmd::new(crate::util::PYTHON_UAV)
        .flag("--namespace", "no/such")
        .extend(["--id", "3", "--cell", "27"])
        .start();
    assert_eq!(bad_ns.wait().0.code(), Some(2));
    assert!(bad_ns.stderr.iter().any(|l| l.contains("is not valid")));

    // An id the run already has: the paper's UAV 3.
    let mut run = Cmd::run(&ns).episodes(0).step_interval("10ms").start();
    run.wait_for_line("episode 0 starts");
    let mut twin = Cmd::python_uav(&ns)
        .extend(["--id", "3", "--cell", "27"])
        .start();
    let (status, _) = twin.wait();
    assert_eq!(status.code(), Some(2), "{}", twin.stderr.join("\n"));
    assert!(
        twin.stderr.iter().any(|l| l.contains("already attached")),
        "{}",
        twin.stderr.join("\n")
    );
    run.signal(libc::SIGINT);
    assert_eq!(run.wait().0.code(), Some(130));
    assert!(shm_files(&ns).is_empty(), "{:?}", shm_files(&ns));
}

// The Python package's own unit tests (python/tests: the sensor against its
// definition, the inverse CDF against shared::rng's cases), in the tests'
// virtual environment.
#[test]
fn the_python_packages_unit_tests_pass() {
    let out = std::process::Command::new(crate::util::python())
        .args(["-m", "unittest", "discover", "-s", "tests"])
        .current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/python"))
        .env("PYTHONDONTWRITEBYTECODE", "1")
        .output()
        .expect("running python -m unittest");
    let text = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{text}");
    assert!(text.contains("OK"), "{text}");
}
