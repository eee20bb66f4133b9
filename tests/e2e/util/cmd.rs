//! The command lines the tests start, built flag by flag rather than spelled
//! out as argument lists: `Cmd::run(&ns).seed(7).episodes(3).trace(path)`
//! then `.start()`. A run's namespace is also the one its [`Proc`] cleans
//! when it drops.

use std::fmt::Display;

use super::Proc;

/// A command line of one of the workspace's binaries.
#[derive(Clone, Debug)]
pub struct Cmd {
    bin: &'static str,
    args: Vec<String>,
    guard: Option<String>,
}

impl Cmd {
    /// `bin` (`orchestrator`, `robot` or `uav-swarm`), no arguments yet.
    pub fn new(bin: &'static str) -> Cmd {
        Cmd {
            bin,
            args: Vec::new(),
            guard: None,
        }
    }

    /// `orchestrator SUBCOMMAND`.
    pub fn orchestrator(subcommand: &str) -> Cmd {
        Cmd::new("orchestrator").arg(subcommand)
    }

    /// `orchestrator run --namespace NS`, whose leftovers in NS are removed
    /// when its process is dropped.
    pub fn run(ns: &str) -> Cmd {
        Cmd::orchestrator("run").namespace(ns).guard(ns)
    }

    /// `orchestrator simulate`.
    pub fn simulate() -> Cmd {
        Cmd::orchestrator("simulate")
    }

    /// `orchestrator experiment`.
    pub fn experiment() -> Cmd {
        Cmd::orchestrator("experiment")
    }

    /// `robot --namespace NS`.
    pub fn robot(ns: &str) -> Cmd {
        Cmd::new("robot").namespace(ns)
    }

    /// `uav-swarm --namespace NS`.
    pub fn uav(ns: &str) -> Cmd {
        Cmd::new("uav-swarm").namespace(ns)
    }

    /// `python -m ap_uav --namespace NS`: the Python UAV.
    pub fn python_uav(ns: &str) -> Cmd {
        Cmd::new(super::PYTHON_UAV).namespace(ns)
    }

    /// One more argument.
    pub fn arg(mut self, arg: impl Display) -> Cmd {
        self.args.push(arg.to_string());
        self
    }

    /// More arguments.
    pub fn extend(mut self, args: impl IntoIterator<Item = impl Display>) -> Cmd {
        self.args.extend(args.into_iter().map(|a| a.to_string()));
        self
    }

    /// `NAME VALUE`.
    pub fn flag(self, name: &str, value: impl Display) -> Cmd {
        self.arg(name).arg(value)
    }

    /// `--namespace NS`.
    pub fn namespace(self, ns: &str) -> Cmd {
        self.flag("--namespace", ns)
    }

    /// `--seed SEED`.
    pub fn seed(self, seed: impl Display) -> Cmd {
        self.flag("--seed", seed)
    }

    /// `--episodes N`.
    pub fn episodes(self, n: impl Display) -> Cmd {
        self.flag("--episodes", n)
    }

    /// `--trace FILE`.
    pub fn trace(self, file: impl Display) -> Cmd {
        self.flag("--trace", file)
    }

    /// `--scenario FILE`.
    pub fn scenario(self, file: impl Display) -> Cmd {
        self.flag("--scenario", file)
    }

    /// `--policy POLICY`.
    pub fn policy(self, policy: impl Display) -> Cmd {
        self.flag("--policy", policy)
    }

    /// `--batch K`.
    pub fn batch(self, k: impl Display) -> Cmd {
        self.flag("--batch", k)
    }

    /// `--step-interval DURATION`.
    pub fn step_interval(self, interval: impl Display) -> Cmd {
        self.flag("--step-interval", interval)
    }

    /// `--id ID`.
    pub fn id(self, id: impl Display) -> Cmd {
        self.flag("--id", id)
    }

    /// `--out DIR`.
    pub fn out(self, dir: impl Display) -> Cmd {
        self.flag("--out", dir)
    }

    /// The namespace whose leftovers are removed when the process drops.
    pub fn guard(mut self, ns: &str) -> Cmd {
        self.guard = Some(ns.to_string());
        self
    }

    /// The arguments so far.
    pub fn args(&self) -> Vec<&str> {
        self.args.iter().map(String::as_str).collect()
    }

    /// Starts the process.
    pub fn start(&self) -> Proc {
        Proc::start(self.bin, &self.args(), self.guard.as_deref())
    }
}
