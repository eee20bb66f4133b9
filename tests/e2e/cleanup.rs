//! Nothing is left behind: children inherit no descriptor of the
//! orchestrator, a robot without a run leaves nothing, `cleanup` and the run
//! itself remove what dead or half-started processes left.

use crate::util::{Cmd, endless_run, endless_run_with, namespace, shm_files};

/// What the descriptors of `pid` point at that only their owner should hold:
/// sockets (by inode) and the files of its iceoryx2 nodes (the node monitor
/// lock among them, whose holder iceoryx2 takes for alive). Pipes are left
/// out (a child's stderr is the parent's pipe by design), as are anonymous
/// inodes (epoll, eventfd), which all share one inode.
fn private_fds(pid: u32) -> std::collections::BTreeSet<String> {
    std::fs::read_dir(format!("/proc/{pid}/fd"))
        .map(|dir| {
            dir.flatten()
                .filter_map(|e| std::fs::read_link(e.path()).ok())
                .map(|l| l.to_string_lossy().into_owned())
                .filter(|l| l.starts_with("socket:") || l.contains("/nodes/"))
                .collect()
        })
        .unwrap_or_default()
}

// Children get only the descriptors they need, on either wake path: no robot
// or UAV process holds one of the orchestrator's sockets (its inbox's among
// them, on the socket path) or node files (iceoryx2 opens them without
// close-on-exec; a child holding the node's lock kept a dead orchestrator
// "alive").
#[test]
fn children_inherit_none_of_the_orchestrators_descriptors() {
    for wake in ["semaphore", "socket-event"] {
        let ns = namespace();
        let (mut run, pids) = endless_run_with(&ns, &["--wake", wake]);
        let own = private_fds(run.pid());
        assert!(
            own.iter().any(|f| f.ends_with("node_monitor_owner_lock")),
            "--wake {wake}: the orchestrator holds no node lock? {own:?}"
        );
        if wake == "socket-event" {
            assert!(
                own.iter().any(|f| f.starts_with("socket:")),
                "no socket? {own:?}"
            );
        }
        for pid in pids {
            let shared: Vec<_> = private_fds(pid).intersection(&own).cloned().collect();
            assert!(
                shared.is_empty(),
                "--wake {wake}: process {pid} inherited {shared:?}"
            );
        }
        run.signal(libc::SIGINT);
        let (status, _) = run.wait();
        assert_eq!(status.code(), Some(130), "{}", run.stderr.join("\n"));
    }
}

// A robot started where no run is says so (exit 2) and leaves nothing in
// /dev/shm (it used to leave the namespace's node counter file).
#[test]
fn a_robot_without_an_orchestrator_leaves_nothing_behind() {
    let ns = namespace();
    let mut robot = Cmd::robot(&ns).start();
    let (status, _) = robot.wait();
    assert_eq!(status.code(), Some(2), "{}", robot.stderr.join("\n"));
    assert!(
        robot
            .stderr
            .iter()
            .any(|l| l.contains("no orchestrator is running")),
        "{}",
        robot.stderr.join("\n")
    );
    let left = shm_files(&ns);
    // Whatever the outcome, leave nothing for the next test.
    ipc::remove_run_leftovers(&ipc::Namespace::new(&ns).unwrap());
    assert!(left.is_empty(), "left {left:?}");
}

// UAVs SIGKILLed while they start leave node files that iceoryx2 reports as
// neither alive nor dead (a `node_monitor*` without node details, a
// `service_tag`); `cleanup` removes everything of the dead run, says what it
// removed and exits 0.
#[test]
fn cleanup_removes_what_uavs_killed_during_start_up_left() {
    let ns = namespace();
    let mut run = Cmd::run(&ns).step_interval("1s").start();
    // Kill every UAV process as soon as it appears, until 1 s after the
    // first (at most 60 s).
    let started = std::time::Instant::now();
    let mut first: Option<std::time::Instant> = None;
    let mut killed = std::collections::BTreeSet::new();
    while started.elapsed() < std::time::Duration::from_secs(60)
        && first.is_none_or(|t| t.elapsed() < std::time::Duration::from_secs(1))
        && crate::util::alive(run.pid())
    {
        let tasks = std::fs::read_dir(format!("/proc/{}/task", run.pid()));
        for task in tasks.into_iter().flatten().flatten() {
            let children =
                std::fs::read_to_string(task.path().join("children")).unwrap_or_default();
            for pid in children
                .split_whitespace()
                .filter_map(|p| p.parse::<u32>().ok())
            {
                let cmdline = std::fs::read(format!("/proc/{pid}/cmdline")).unwrap_or_default();
                if String::from_utf8_lossy(&cmdline).contains("uav-swarm") && killed.insert(pid) {
                    // SAFETY: a plain kill(2) of our run's own child.
                    unsafe { libc::kill(pid as i32, libc::SIGKILL) };
                    first.get_or_insert_with(std::time::Instant::now);
                }
            }
        }
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    assert!(!killed.is_empty(), "no UAV process was seen");
    run.signal_group(libc::SIGKILL);
    run.wait();
    // What such a kill can leave, made certain: the monitor files of a node
    // that never wrote its details, and a service tag in its folder.
    let nodes = std::path::Path::new(ipc::ROOT_DIR).join("nodes");
    let id = "123456789012345678901234567890";
    std::fs::create_dir_all(nodes.join(id)).unwrap();
    for suffix in [
        "node_monitor",
        "node_monitor_context",
        "node_monitor_owner_lock",
    ] {
        std::fs::write(nodes.join(format!("iox2_ap-{ns}_{id}.{suffix}")), b"").unwrap();
    }
    let tag = nodes
        .join(id)
        .join(format!("iox2_ap-{ns}_0123abcd.service_tag"));
    std::fs::write(&tag, b"").unwrap();
    let left = shm_files(&ns);
    assert!(left.len() >= 4, "{left:?}");
    let mut cleanup = Cmd::orchestrator("cleanup").namespace(&ns).start();
    let (status, stdout) = cleanup.wait();
    assert_eq!(
        status.code(),
        Some(0),
        "{stdout}{}",
        cleanup.stderr.join("\n")
    );
    for path in &left {
        assert!(
            stdout.contains(&format!("removed {path}")),
            "{path}: {stdout}"
        );
    }
    assert!(shm_files(&ns).is_empty(), "{:?}", shm_files(&ns));
    assert!(!nodes.join(id).exists(), "the emptied node folder stays");
    // iceoryx2's own warnings about the dead nodes, if any, are one short
    // line each (no Debug dump of the object that spoke).
    for line in run.stderr.iter().chain(&cleanup.stderr) {
        assert!(line.len() < 1000, "{} bytes: {line}", line.len());
        if line.contains("iceoryx2 ") && !line.starts_with("orchestrator: iceoryx2 ") {
            assert!(!line.contains(" { "), "{line}");
        }
    }
}

// What a process killed while creating a service leaves (a `.service` file
// iceoryx2 cannot attribute to a dead node) is removed when the run ends:
// a soak that kills UAVs at random found one such file after 10^6 steps.
#[test]
fn a_run_removes_what_half_created_services_left_when_it_ends() {
    let ns = namespace();
    let (mut run, _) = endless_run(&ns);
    let stray = std::path::PathBuf::from(format!(
        "{}/services/iox2_ap-{ns}_0000000000000000000000000000000000000000.service",
        ipc::ROOT_DIR
    ));
    std::fs::write(&stray, b"half-created").unwrap();
    run.signal(libc::SIGINT);
    let (status, _) = run.wait();
    let left = shm_files(&ns);
    let _ = std::fs::remove_file(&stray);
    assert_eq!(status.code(), Some(130), "{}", run.stderr.join("\n"));
    assert!(left.is_empty(), "left {left:?}");
}
