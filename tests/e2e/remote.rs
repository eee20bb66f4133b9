//! End-to-end tests of remote UAVs over Zenoh, on loopback only: the run's
//! gateway (`uav-swarm gateway`) listens on 127.0.0.1 on a free port it
//! prints, remote UAVs (`uav-swarm --connect`) connect to it; Zenoh's
//! scouting is off in every session, so nothing else is contacted. They
//! need remote UAVs in the build: `cargo test --workspace --features
//! remote` (the README's test command).
#![cfg(feature = "remote")]

use crate::util::{Cmd, Proc, namespace, read_trace, shm_files, stats_when, temp_path};

/// The paper's scenario with `uavs` of its UAVs (the first ones), written to
/// a file.
fn scenario_with_uavs(uavs: usize) -> crate::util::TempPath {
    let mut scenario = shared::scenario::Scenario::paper();
    scenario.uavs.truncate(uavs);
    let path = temp_path(&format!("remote-scenario-{}.toml", namespace()));
    std::fs::write(&path, scenario.to_toml()).expect("writing a scenario");
    path
}

/// Starts the gateway of run `ns` on a free loopback port; returns it and
/// the endpoint it printed.
fn gateway(ns: &str) -> (Proc, String) {
    let mut gateway = Cmd::new("uav-swarm")
        .arg("gateway")
        .namespace(ns)
        .flag("--listen", "tcp/127.0.0.1:0")
        .start();
    let line = gateway.wait_for_line("listening on ");
    let endpoint = line
        .split("listening on ")
        .nth(1)
        .and_then(|rest| rest.split_whitespace().next())
        .expect("an endpoint")
        .to_string();
    assert!(endpoint.starts_with("tcp/127.0.0.1:"), "{line}");
    (gateway, endpoint)
}

/// A remote UAV at `endpoint` with `args`.
fn remote(endpoint: &str, args: &[&str]) -> Proc {
    let mut all = vec!["--connect", endpoint];
    all.extend_from_slice(args);
    Proc::start("uav-swarm", &all, None)
}

/// A run of the paper's scenario without UAVs, paced, with a trace; once
/// its first episode has started.
fn paced_run(
    ns: &str,
    episodes: &str,
    interval: &str,
) -> (Proc, crate::util::TempPath, crate::util::TempPath) {
    let scenario = scenario_with_uavs(0);
    let trace = temp_path(&format!("remote-trace-{ns}.jsonl"));
    let mut run = Cmd::run(ns)
        .scenario(scenario.to_str().expect("utf-8"))
        .episodes(episodes)
        .step_interval(interval)
        .trace(trace.to_str().expect("utf-8"))
        .start();
    run.wait_for_line("episode 0 starts");
    (run, scenario, trace)
}

/// The trace lines that asked `uav`, and those with a missing reading.
fn asked_steps(trace: &[serde_json::Value], uav: u64) -> (Vec<usize>, Vec<usize>) {
    let mut asked = Vec::new();
    let mut missing = Vec::new();
    for (i, line) in trace.iter().enumerate() {
        let step = &line["step"];
        let has = |field: &str, f: &dyn Fn(&serde_json::Value) -> bool| {
            step[field].as_array().is_some_and(|v| v.iter().any(f))
        };
        if has("asked", &|v| v.as_u64() == Some(uav)) {
            asked.push(i);
        }
        if has("readings", &|v| v.is_null()) {
            missing.push(i);
        }
    }
    (asked, missing)
}

// A remote UAV joins a running run through the gateway and is asked from
// the next step; a second session claiming its id is refused; killed while
// the orchestrator waits for its reading, it is noticed through Zenoh
// liveliness: the reading is missing, it leaves the roster, the run goes
// on; started again, it gets a fresh roster entry; when the run ends, the
// gateway and the UAV end too and nothing is left in shared memory.
#[test]
fn a_remote_uav_joins_is_asked_dies_and_rejoins() {
    let ns = namespace();
    let (mut run, _scenario, trace) = paced_run(&ns, "12", "25ms");
    let (mut gateway, endpoint) = gateway(&ns);
    // Dies by SIGKILL on its 3rd request, without replying.
    let mut first = remote(
        &endpoint,
        &["--id", "20", "--cell", "27", "--die-on-request", "3"],
    );
    first.wait_for_line("joined run");
    run.wait_for_line("UAV 20 joined");
    let mut twin = remote(&endpoint, &["--id", "20", "--cell", "28"]);
    let (status, _) = twin.wait();
    assert_eq!(status.code(), Some(2), "{}", twin.stderr.join("\n"));
    assert!(
        twin.stderr.iter().any(|l| l.contains("already served")),
        "{}",
        twin.stderr.join("\n")
    );
    gateway.wait_for_line("refusing UAV 20");
    run.wait_for_line("UAV 20 left");
    let (status, _) = first.wait();
    assert_eq!(status.code(), None, "killed by a signal");
    gateway.wait_for_line("is gone");
    let mut again = remote(&endpoint, &["--id", "20", "--cell", "27"]);
    again.wait_for_line("joined run");
    run.wait_for_line("UAV 20 joined");
    let (status, stdout) = run.wait();
    assert!(status.success(), "{stdout}\n{}", run.stderr.join("\n"));
    assert!(stdout.contains("missing readings 1"), "{stdout}");
    let (status, _) = again.wait();
    assert!(status.success(), "{}", again.stderr.join("\n"));
    let (status, _) = gateway.wait();
    assert!(status.success(), "{}", gateway.stderr.join("\n"));
    let lines = read_trace(&trace);
    let (asked, missing) = asked_steps(&lines, 20);
    assert!(asked.len() > 3, "asked {asked:?}");
    assert_eq!(missing, vec![asked[2]], "the fatal third request");
    assert!(shm_files(&ns).is_empty(), "{:?}", shm_files(&ns));
}

// The gateway is a process of the run: SIGKILLed, it is noticed like a dead
// local UAV process (the orchestrator watches its pid for each of its
// UAVs), its UAVs are dropped from the roster, the run goes on to its end,
// and the remote UAV, its gateway gone, exits with code 1.
#[test]
fn a_killed_gateway_is_a_dead_uav_process_and_the_run_goes_on() {
    let ns = namespace();
    let (mut run, _scenario, _trace) = paced_run(&ns, "6", "25ms");
    let (gateway, endpoint) = gateway(&ns);
    let mut uav = remote(&endpoint, &["--id", "21", "--cell", "27"]);
    uav.wait_for_line("joined run");
    run.wait_for_line("UAV 21 joined");
    gateway.signal(libc::SIGKILL);
    run.wait_for_line("UAV 21 (pid");
    let (status, _) = uav.wait();
    assert_eq!(status.code(), Some(1), "{}", uav.stderr.join("\n"));
    assert!(
        uav.stderr.iter().any(|l| l.contains("went away")),
        "{}",
        uav.stderr.join("\n")
    );
    let (status, stdout) = run.wait();
    assert!(status.success(), "{stdout}\n{}", run.stderr.join("\n"));
    assert!(
        run.stderr
            .iter()
            .any(|l| l.contains("UAV 21") && l.contains("died")),
        "{}",
        run.stderr.join("\n")
    );
    assert!(shm_files(&ns).is_empty(), "{:?}", shm_files(&ns));
}

/// `orchestrator run` of `scenario` writing `trace`, `extra` flags added.
fn traced_run(
    ns: &str,
    scenario: &std::path::Path,
    trace: &std::path::Path,
    extra: &[&str],
) -> Proc {
    let mut args = vec![
        "run",
        "--namespace",
        ns,
        "--scenario",
        scenario.to_str().expect("utf-8"),
        "--episodes",
        "2",
        "--trace",
        trace.to_str().expect("utf-8"),
    ];
    args.extend_from_slice(extra);
    Proc::start("orchestrator", &args, Some(ns))
}

// One seed, one trace: a scenario's UAV run remotely (the orchestrator
// waits for it with --no-uavs) gives exactly the trace of the same UAV run
// locally.
#[test]
fn a_remote_uav_gives_the_trace_of_a_local_one() {
    let scenario = scenario_with_uavs(1);
    let spec = shared::scenario::Scenario::load(&*scenario).expect("a scenario");
    let uav_args = spec.uavs[0].command_line(&spec).expect("a command line");

    let local_ns = namespace();
    let local_trace = temp_path(&format!("local-trace-{local_ns}.jsonl"));
    let mut local = traced_run(&local_ns, &scenario, &local_trace, &[]);
    let (status, stdout) = local.wait();
    assert!(status.success(), "{stdout}\n{}", local.stderr.join("\n"));

    let ns = namespace();
    let remote_trace = temp_path(&format!("remote-trace-{ns}.jsonl"));
    let mut run = traced_run(&ns, &scenario, &remote_trace, &["--no-uavs"]);
    run.wait_for_line("waiting for");
    let (mut gateway, endpoint) = gateway(&ns);
    let args: Vec<&str> = uav_args.iter().map(String::as_str).collect();
    let mut uav = remote(&endpoint, &args);
    let (status, stdout) = run.wait();
    assert!(status.success(), "{stdout}\n{}", run.stderr.join("\n"));
    assert!(uav.wait().0.success(), "{}", uav.stderr.join("\n"));
    assert!(gateway.wait().0.success(), "{}", gateway.stderr.join("\n"));

    // Every field of every line, the ledger included, but the count of
    // lost wake-ups recovered: a health counter of the run's processes
    // (timing), not of the episode.
    let lines = |path: &std::path::Path| crate::util::timeless(&read_trace(path));
    let (local_lines, remote_lines) = (lines(&local_trace), lines(&remote_trace));
    assert!(local_lines.len() > 10, "{local_lines:?}");
    assert_eq!(local_lines, remote_lines, "the traces differ");
    assert!(shm_files(&ns).is_empty() && shm_files(&local_ns).is_empty());
}

// Bad endpoints, flags that make no sense with --connect, a remote UAV with
// no gateway to reach and a gateway without a run: clear errors, exit 2.
#[test]
fn bad_endpoints_and_a_missing_gateway_exit_with_code_2() {
    let free_port = std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("a free port")
        .port();
    let nobody = format!("tcp/127.0.0.1:{free_port}");
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (
            vec!["--connect", "nonsense", "--id", "1", "--cell", "3"],
            "is not a Zenoh endpoint",
        ),
        (
            vec![
                "--connect",
                "udp/127.0.0.1:7447",
                "--id",
                "1",
                "--cell",
                "3",
            ],
            "is not supported",
        ),
        (
            vec![
                "--connect",
                "tcp/127.0.0.1:70000",
                "--id",
                "1",
                "--cell",
                "3",
            ],
            "is not a port",
        ),
        (
            vec![
                "--connect",
                &nobody,
                "--namespace",
                "x",
                "--id",
                "1",
                "--cell",
                "3",
            ],
            "cannot be used with",
        ),
        (
            vec!["--connect", "tcp/127.0.0.1:0", "--id", "1", "--cell", "3"],
            "port 0 only means any free port",
        ),
        (
            vec!["--connect", &nobody, "--id", "1", "--cell", "3"],
            "start `uav-swarm gateway",
        ),
        (vec!["gateway", "--listen", "tcp/127.0.0.1"], "has no port"),
        (
            vec![
                "gateway",
                "--namespace",
                "no-such-run-here",
                "--listen",
                "tcp/127.0.0.1:0",
            ],
            "no orchestrator is running",
        ),
    ];
    for (args, expected) in cases {
        let mut p = Proc::start("uav-swarm", &args, None);
        let (status, _) = p.wait();
        let stderr = p.stderr.join("\n");
        assert_eq!(status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains(expected), "{args:?}: {stderr}");
    }
}

// A SIGSTOPped gateway is one hung process: the first of its UAVs to miss a
// deadline takes the others with it (they share its pid), so the run pays
// one deadline for the gateway, not one per remote UAV behind it; when it
// answers again, they are all back.
#[test]
fn a_stopped_gateway_costs_one_deadline_for_all_its_uavs() {
    let ns = namespace();
    let scenario = scenario_with_uavs(0);
    let stats = temp_path(&format!("remote-stats-{ns}.json"));
    let mut run = Cmd::run(&ns)
        .scenario(scenario.to_str().expect("utf-8"))
        .episodes(0)
        .step_interval("10ms")
        .flag("--uav-deadline", "300ms")
        .flag("--stats", stats.to_str().expect("utf-8"))
        .start();
    run.wait_for_line("episode 0 starts");
    let (gateway, endpoint) = gateway(&ns);
    let mut uavs = Vec::new();
    for (id, cell) in [("30", "27"), ("31", "28"), ("32", "35"), ("33", "36")] {
        let mut uav = remote(&endpoint, &["--id", id, "--cell", cell]);
        uav.wait_for_line("joined run");
        run.wait_for_line(&format!("UAV {id} joined"));
        uavs.push(uav);
    }
    gateway.signal(libc::SIGSTOP);
    let line = run.wait_for_line("more UAV(s) of process");
    assert!(line.contains("3 more UAV(s)"), "{line}");
    stats_when(&stats, |s| s["suspensions"].as_u64() == Some(4));
    // Steps go on without them for a while: still one deadline paid.
    std::thread::sleep(std::time::Duration::from_secs(1));
    gateway.signal(libc::SIGCONT);
    stats_when(&stats, |s| s["resumptions"].as_u64() == Some(4));
    run.signal(libc::SIGINT);
    let (status, _) = run.wait();
    let text = run.stderr.join("\n");
    assert_eq!(status.code(), Some(130), "{text}");
    assert_eq!(text.matches("missed its deadline").count(), 1, "{text}");
    assert_eq!(
        stats_when(&stats, |_| true)["suspensions"].as_u64(),
        Some(4),
        "{text}"
    );
    for mut uav in uavs {
        uav.wait();
    }
    let mut gateway = gateway;
    gateway.wait();
    assert!(shm_files(&ns).is_empty(), "{:?}", shm_files(&ns));
}
