//! Runs that several test modules start the same way: an endless paced run
//! and its children's pids, a paced run of the paper's map without UAVs, and
//! what their traces say.

use super::{Proc, namespace, temp_path};

/// The `step` objects of a trace, in order.
pub fn steps(trace: &[serde_json::Value]) -> Vec<serde_json::Value> {
    trace
        .iter()
        .map(|l| serde_json::json!({"episode": l["episode"], "step": l["step"]}))
        .collect()
}

/// The pids the orchestrator logged for the robot and the UAVs it started.
pub fn child_pids(run: &Proc) -> Vec<u32> {
    run.stderr
        .iter()
        .filter(|l| l.starts_with("orchestrator:"))
        .filter_map(|l| l.split("(pid ").nth(1))
        .filter_map(|rest| rest.split(|c: char| !c.is_ascii_digit()).next())
        .filter_map(|digits| digits.parse().ok())
        .collect()
}

/// A paced run of the default scenario that goes on until stopped, once its
/// first episode has started; and the pids of the robot and the 12 UAVs.
pub fn endless_run(ns: &str) -> (Proc, Vec<u32>) {
    endless_run_with(ns, &[])
}

/// [`endless_run`] with more arguments.
pub fn endless_run_with(ns: &str, extra: &[&str]) -> (Proc, Vec<u32>) {
    let mut args = vec![
        "run",
        "--namespace",
        ns,
        "--episodes",
        "0",
        "--step-interval",
        "20ms",
    ];
    args.extend_from_slice(extra);
    let mut run = Proc::start("orchestrator", &args, Some(ns));
    run.wait_for_line("episode 0 starts");
    let pids = child_pids(&run);
    assert_eq!(pids.len(), 13, "robot and 12 UAVs: {:?}", run.stderr);
    assert!(pids.iter().all(|&p| super::alive(p)));
    (run, pids)
}

/// The paper's scenario without its UAVs, written to a file: UAVs attached
/// by hand are then the only sources.
pub fn scenario_without_uavs() -> super::TempPath {
    let mut scenario = shared::scenario::Scenario::paper();
    scenario.uavs.clear();
    let path = temp_path(&format!("no-uavs-{}.toml", namespace()));
    std::fs::write(&path, scenario.to_toml()).unwrap();
    path
}

/// A paced run of the paper's scenario without UAVs, writing a trace, once
/// its first episode has started; and the scenario and trace files.
pub fn paced_run_without_uavs(
    ns: &str,
    episodes: &str,
    interval: &str,
) -> (Proc, super::TempPath, super::TempPath) {
    paced_run_without_uavs_with(ns, episodes, interval, &[])
}

/// [`paced_run_without_uavs`] with more arguments.
pub fn paced_run_without_uavs_with(
    ns: &str,
    episodes: &str,
    interval: &str,
    extra: &[&str],
) -> (Proc, super::TempPath, super::TempPath) {
    let scenario = scenario_without_uavs();
    let trace = temp_path(&format!("trace-{ns}.jsonl"));
    let mut args = vec![
        "run",
        "--namespace",
        ns,
        "--scenario",
        scenario.to_str().unwrap(),
        "--episodes",
        episodes,
        "--step-interval",
        interval,
        "--trace",
        trace.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let mut run = Proc::start("orchestrator", &args, Some(ns));
    run.wait_for_line("episode 0 starts");
    (run, scenario, trace)
}

/// The steps of a trace that asked `uav`, and those with a missing reading.
pub fn asked_steps(trace: &[serde_json::Value], uav: u64) -> (Vec<usize>, Vec<usize>) {
    let mut asked = Vec::new();
    let mut missing = Vec::new();
    for (i, line) in trace.iter().enumerate() {
        let step = &line["step"];
        if step["asked"]
            .as_array()
            .unwrap()
            .iter()
            .any(|v| v.as_u64() == Some(uav))
        {
            asked.push(i);
        }
        if step["readings"]
            .as_array()
            .unwrap()
            .iter()
            .any(|v| v.is_null())
        {
            missing.push(i);
        }
    }
    (asked, missing)
}
