//! What the soak reads of processes in `/proc` (children, names, ids,
//! memory, descriptors) and of a run's files, and how it signals a process
//! it did not start: by pid *and* start time, so that a reused pid is never
//! hit.

use std::path::{Path, PathBuf};

/// A process: its pid and its start time (clock ticks since boot, field 22
/// of `/proc/PID/stat`), which together name it for good.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ProcId {
    /// The pid.
    pub pid: u32,
    /// Its start time.
    pub start: u64,
}

/// The fields of `/proc/PID/stat` the soak uses (`ipc::os`'s reader).
pub use ipc::os::ProcStat as Stat;

/// The stat of `pid`, if it exists.
pub fn stat(pid: u32) -> Option<Stat> {
    Stat::of(pid)
}

impl ProcId {
    /// The process `pid` as it is now.
    pub fn of(pid: u32) -> Option<ProcId> {
        stat(pid).map(|s| ProcId {
            pid,
            start: s.start,
        })
    }

    /// Whether it is still running (not a zombie, and its pid not reused).
    pub fn alive(&self) -> bool {
        stat(self.pid).is_some_and(|s| s.start == self.start && !matches!(s.state, 'Z' | 'X'))
    }

    /// Sends `signal` if it is still running; whether it was sent.
    pub fn signal(&self, signal: i32) -> bool {
        self.alive() && ipc::os::send_signal(self.pid, signal).is_ok()
    }
}

/// The children of `pid` (of all its threads).
pub fn children(pid: u32) -> Vec<u32> {
    let mut out = Vec::new();
    let Ok(tasks) = std::fs::read_dir(format!("/proc/{pid}/task")) else {
        return out;
    };
    for task in tasks.flatten() {
        if let Ok(text) = std::fs::read_to_string(task.path().join("children")) {
            out.extend(
                text.split_whitespace()
                    .filter_map(|p| p.parse::<u32>().ok()),
            );
        }
    }
    out.sort_unstable();
    out.dedup();
    out
}

/// The value of `--id` in a NUL-separated command line.
pub fn parse_id_arg(cmdline: &[u8]) -> Option<u32> {
    let mut args = cmdline.split(|b| *b == 0);
    while let Some(arg) = args.next() {
        if arg == b"--id" {
            return std::str::from_utf8(args.next()?).ok()?.parse().ok();
        }
        if let Some(v) = arg.strip_prefix(b"--id=") {
            return std::str::from_utf8(v).ok()?.parse().ok();
        }
    }
    None
}

/// The `--id` of process `pid`.
pub fn id_arg(pid: u32) -> Option<u32> {
    parse_id_arg(&std::fs::read(format!("/proc/{pid}/cmdline")).ok()?)
}

/// `VmRSS` (kB) in a `/proc/PID/status` text.
pub fn parse_rss_kb(status: &str) -> Option<u64> {
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

/// The resident memory of `pid`, in kB.
pub fn rss_kb(pid: u32) -> Option<u64> {
    parse_rss_kb(&std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?)
}

/// The number of open descriptors of `pid`.
pub fn fd_count(pid: u32) -> Option<u64> {
    Some(std::fs::read_dir(format!("/proc/{pid}/fd")).ok()?.count() as u64)
}

/// Where iceoryx2 keeps a run's files.
pub const SHM_DIR: &str = "/dev/shm";
/// See [`SHM_DIR`]: services, nodes and event sockets.
pub const IOX_DIR: &str = ipc::ROOT_DIR;

/// The files whose name starts with `prefix` in `/dev/shm` and, at any
/// depth, under [`IOX_DIR`].
pub fn run_files(prefix: &str) -> (Vec<PathBuf>, Vec<PathBuf>) {
    let shm = files_with(Path::new(SHM_DIR), prefix, false);
    let iox = files_with(Path::new(IOX_DIR), prefix, true);
    (shm, iox)
}

fn files_with(root: &Path, prefix: &str, recurse: bool) -> Vec<PathBuf> {
    let mut found = Vec::new();
    let mut dirs = vec![root.to_path_buf()];
    while let Some(dir) = dirs.pop() {
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for entry in entries.flatten() {
            let is_dir = entry.file_type().is_ok_and(|t| t.is_dir());
            if is_dir && recurse {
                dirs.push(entry.path());
            } else if entry.file_name().to_string_lossy().starts_with(prefix) {
                found.push(entry.path());
            }
        }
    }
    found
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stat_lines_parse_even_with_odd_names() {
        let line = "4242 (uav (x) y) S 10 4242 10 0 -1 4194560 200 0 0 0 1 2 0 0 20 0 1 0 987654 1000 50 18446744073709551615";
        let s = Stat::parse(line).unwrap();
        assert_eq!(s.comm, "uav (x) y");
        assert_eq!(s.state, 'S');
        assert_eq!(s.start, 987654);
        assert!(Stat::parse("12 (x) S 1 2").is_none());
    }

    #[test]
    fn this_process_is_alive_and_has_no_id_argument() {
        let me = ProcId::of(std::process::id()).unwrap();
        assert!(me.alive());
        let reused = ProcId {
            start: me.start + 1,
            ..me
        };
        assert!(!reused.alive(), "another start time is another process");
        assert!(rss_kb(me.pid).unwrap() > 0);
        assert!(fd_count(me.pid).unwrap() >= 3);
    }

    #[test]
    fn the_id_argument_is_found_in_a_command_line() {
        assert_eq!(
            parse_id_arg(b"uav-swarm\0--namespace\0x\0--id\x00107\0--ring\0outer\0"),
            Some(107)
        );
        assert_eq!(parse_id_arg(b"uav-swarm\0--id=3\0"), Some(3));
        assert_eq!(parse_id_arg(b"uav-swarm\0--id\0"), None);
        assert_eq!(parse_id_arg(b"robot\0--namespace\0x\0"), None);
    }

    #[test]
    fn rss_is_read_from_a_status_text() {
        assert_eq!(
            parse_rss_kb("Name:\tx\nVmPeak:\t 9 kB\nVmRSS:\t    1684 kB\n"),
            Some(1684)
        );
        assert_eq!(parse_rss_kb("Name:\tx\n"), None);
    }
}
