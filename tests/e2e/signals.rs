//! Signals: Ctrl-C and SIGTERM stop the whole run and leave nothing behind,
//! also while the robot plans; a SIGKILLed orchestrator takes its run down
//! and `cleanup` recovers.

use crate::util::{Cmd, child_pids, endless_run, namespace, shm_files, temp_path};

// Ctrl-C (SIGINT to the whole process group, as a terminal sends it) or
// SIGTERM of the orchestrator alone: every process of the run stops and
// nothing is left in /dev/shm.
#[test]
fn ctrl_c_or_sigterm_stops_the_whole_run_and_leaves_nothing_behind() {
    for (signal, whole_group) in [(libc::SIGTERM, false), (libc::SIGINT, true)] {
        let ns = namespace();
        let (mut run, pids) = endless_run(&ns);
        let sent = std::time::Instant::now();
        if whole_group {
            run.signal_group(signal);
        } else {
            run.signal(signal);
        }
        let (status, _) = run.wait();
        eprintln!("signal {signal}: the run ended in {:?}", sent.elapsed());
        assert_eq!(status.code(), Some(130), "{}", run.stderr.join("\n"));
        assert!(
            pids.iter().all(|&p| !crate::util::alive(p)),
            "children still alive: {:?}",
            pids.iter()
                .filter(|&&p| crate::util::alive(p))
                .collect::<Vec<_>>()
        );
        assert!(shm_files(&ns).is_empty(), "{:?}", shm_files(&ns));
    }
}

// SIGKILL of the orchestrator: the robot and the UAVs notice and exit; the
// `cleanup` command removes what the dead orchestrator left; a new run in the
// same namespace starts cleanly.
#[test]
fn a_killed_orchestrator_takes_its_run_down_and_cleanup_recovers() {
    let ns = namespace();
    let (mut run, pids) = endless_run(&ns);
    run.signal(libc::SIGKILL);
    let _ = run.wait();
    let deadline = std::time::Instant::now() + crate::util::PATIENCE;
    while pids.iter().any(|&p| crate::util::alive(p)) {
        assert!(
            std::time::Instant::now() < deadline,
            "children outlived the orchestrator"
        );
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    assert!(
        !shm_files(&ns).is_empty(),
        "a SIGKILLed orchestrator leaves its files"
    );
    let mut cleanup = Cmd::orchestrator("cleanup").namespace(&ns).start();
    let (status, stdout) = cleanup.wait();
    assert!(status.success(), "{stdout}");
    assert!(shm_files(&ns).is_empty(), "{:?}", shm_files(&ns));
    let mut again = Cmd::run(&ns).start();
    let (status, _) = again.wait();
    assert!(status.success(), "{}", again.stderr.join("\n"));
}

// Ctrl-C while the robot is still planning (a long PBVI run): every process
// stops and nothing is left behind.
#[test]
fn ctrl_c_while_the_robot_plans_stops_everything() {
    let ns = namespace();
    let mut scenario = shared::scenario::Scenario::paper();
    // Minutes of planning, within the planning-work cap
    // (limits::MAX_PLANNING_WORK: 100 x 1200^2 x 64 cells = 9.2e9).
    scenario.planning.beliefs = shared::scenario::PlanningBeliefs::Uniform {
        count: 1200,
        seed: 1,
    };
    scenario.planning.epsilon = 1e-12;
    scenario.planning.max_iterations = 100;
    let path = temp_path(&format!("slow-plan-{ns}.toml"));
    std::fs::write(&path, scenario.to_toml()).unwrap();
    let mut run = Cmd::run(&ns).scenario(path.display()).start();
    run.wait_for_line("all scenario UAVs joined");
    assert!(
        !run.stderr.iter().any(|l| l.contains("robot: planned")),
        "planning should still be running"
    );
    let pids = child_pids(&run);
    assert_eq!(pids.len(), 13);
    let sent = std::time::Instant::now();
    run.signal_group(libc::SIGINT);
    let (status, _) = run.wait();
    eprintln!(
        "Ctrl-C during planning: the run ended in {:?}",
        sent.elapsed()
    );
    assert_eq!(status.code(), Some(130), "{}", run.stderr.join("\n"));
    assert!(pids.iter().all(|&p| !crate::util::alive(p)));
    assert!(shm_files(&ns).is_empty(), "{:?}", shm_files(&ns));
    let _ = std::fs::remove_file(path);
}
