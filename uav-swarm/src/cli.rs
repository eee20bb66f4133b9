//! The command line: one UAV (the default; with `--connect`, a remote one),
//! `launch` for a scenario's swarm, or `gateway` for the remote UAVs of a
//! run. Every value is checked here, before any IPC happens.

use std::path::PathBuf;

use clap::{ArgGroup, Args, Parser, Subcommand};
use ipc::{DEFAULT_NAMESPACE, Namespace};
use shared::limits::{MAX_COST, MAX_FOV, MAX_RING_LEN, MAX_RING_NAME, MIN_COST, echo, echo_number};

/// Tolerance on `hit + in_view_other <= 1`, the same as the scenario
/// checks use.
const SUM_TOLERANCE: f64 = 1e-12;

/// What `--version` says: the version and whether this build has remote
/// UAVs (`orchestrator bench` reads it to know whether it can measure its
/// remote rows).
#[cfg(feature = "remote")]
pub const VERSION: &str = concat!(env!("CARGO_PKG_VERSION"), " (remote UAVs: built in)");
#[cfg(not(feature = "remote"))]
pub const VERSION: &str = concat!(
    env!("CARGO_PKG_VERSION"),
    " (remote UAVs: not built in; cargo build --release -p uav-swarm --features remote)"
);

/// A UAV of the active-perception simulator: it joins an orchestrator's run
/// and answers its requests for readings of the robot's cell.
#[derive(Debug, Parser)]
#[command(
    name = "uav-swarm",
    version = VERSION,
    about,
    args_conflicts_with_subcommands = true,
    subcommand_negates_reqs = true
)]
pub struct Cli {
    /// `launch`: start one UAV process per UAV of a scenario.
    #[command(subcommand)]
    pub command: Option<Command>,
    /// One UAV (when no subcommand is given).
    #[command(flatten)]
    pub uav: UavArgs,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Start one `uav-swarm` process per UAV of a scenario and wait for them.
    Launch(LaunchArgs),
    /// On the run's host: present the UAVs that connect over Zenoh
    /// (`uav-swarm --connect ...` on other hosts) to the run as local UAVs.
    Gateway(GatewayArgs),
}

/// `uav-swarm gateway`.
#[derive(Debug, Args)]
pub struct GatewayArgs {
    /// The run whose remote UAVs to serve (the orchestrator's
    /// `--namespace`).
    #[arg(long, default_value = DEFAULT_NAMESPACE, value_parser = parse_namespace)]
    pub namespace: Namespace,
    /// The Zenoh endpoint to listen on, `tcp/HOST:PORT` (port 0: any free
    /// port, printed once bound). Loopback unless told otherwise: see the
    /// docs/remote.md on securing it before listening on a network.
    #[arg(long, default_value = crate::endpoint::DEFAULT_LISTEN, value_parser = parse_endpoint)]
    pub listen: crate::endpoint::Endpoint,
    /// A Zenoh configuration file (JSON5) to start from, e.g. for TLS or
    /// user-password authentication; scouting stays off and the endpoint is
    /// `--listen`'s.
    #[arg(long, value_name = "FILE")]
    pub zenoh_config: Option<PathBuf>,
    /// How every remote UAV's stand-in waits for requests (the
    /// orchestrator's `--wait`).
    #[arg(long, default_value = "blocking")]
    pub wait: ipc::wake::mode::WaitMode,
}

/// `uav-swarm launch`.
#[derive(Debug, Args)]
pub struct LaunchArgs {
    /// The run to join (the orchestrator's `--namespace`).
    #[arg(long, default_value = DEFAULT_NAMESPACE, value_parser = parse_namespace)]
    pub namespace: Namespace,
    /// The run's problem (the orchestrator's): a scenario's UAVs, or one
    /// UAV per declared source of a model file's sources.
    #[command(flatten)]
    pub problem: cmdline::problem::ProblemArgs,
    /// How every UAV waits for requests: blocking (the WaitSet), busy-poll
    /// or spin-then-block[=DURATION] (the orchestrator's `--wait`).
    #[arg(long, default_value = "blocking")]
    pub wait: ipc::wake::mode::WaitMode,
}

/// One UAV: its id, patrol (exactly one of `--ring`, `--ring-cells`,
/// `--cell`), cost and sensor; or, in a model file's run, one of its
/// declared sources (`--pomdp`, `--sources`, `--source`).
#[derive(Debug, Args)]
#[command(group(
    ArgGroup::new("patrol")
        .required(true)
        .multiple(false)
        .args(["ring", "ring_cells", "cell", "source"])
))]
pub struct UavArgs {
    /// The run to join (the orchestrator's `--namespace`).
    #[arg(long, default_value = DEFAULT_NAMESPACE, value_parser = parse_namespace)]
    pub namespace: Namespace,
    /// This UAV's id, unique in the run (with `--source`: the source's id in
    /// the sources file, which it must match if given).
    #[arg(long, required_unless_present = "source", value_parser = clap::value_parser!(u32).range(..=i64::from(shared::limits::MAX_UAV_ID)))]
    pub id: Option<u32>,
    /// Serve the declared source of this name of a model file's run (with
    /// the orchestrator's `--pomdp` and `--sources`); id and cost are the
    /// sources file's.
    #[arg(long, value_name = "NAME", requires_all = ["pomdp", "sources"], conflicts_with_all = ["phase", "connect", "cost", "fov", "hit", "in_view_other"])]
    pub source: Option<String>,
    /// The run's model (Cassandra's `.pomdp` format), with `--source`.
    #[arg(long, value_name = "FILE", requires = "source")]
    pub pomdp: Option<PathBuf>,
    /// The run's sources file (TOML), with `--source`.
    #[arg(long, value_name = "FILE", requires = "source")]
    pub sources: Option<PathBuf>,
    /// Patrol the ring of this name of the orchestrator's scenario.
    #[arg(long, value_name = "NAME", value_parser = parse_ring_name)]
    pub ring: Option<String>,
    /// Patrol these cells, in order (comma-separated cell numbers).
    #[arg(long, value_name = "CELLS", value_parser = parse_ring_cell, value_delimiter = ',', num_args = 1, action = clap::ArgAction::Set)]
    pub ring_cells: Option<Vec<usize>>,
    /// Hover over this cell.
    #[arg(long, value_name = "CELL")]
    pub cell: Option<usize>,
    /// Offset into the ring at step 0 (with `--ring` or `--ring-cells`).
    #[arg(long, value_name = "P", conflicts_with = "cell")]
    pub phase: Option<usize>,
    /// Cost of one reading (finite, > 0).
    #[arg(long, default_value_t = 1.0, value_parser = parse_cost)]
    pub cost: f64,
    /// Side of the square field of view, in cells (odd).
    #[arg(long, default_value_t = 3, value_parser = parse_fov)]
    pub fov: usize,
    /// Probability of reporting the true cell when it is in view.
    #[arg(long, default_value_t = 0.75, value_parser = parse_probability)]
    pub hit: f64,
    /// Total probability of reporting another in-view cell when the robot is
    /// in view.
    #[arg(long, default_value_t = 0.2, value_parser = parse_probability)]
    pub in_view_other: f64,
    /// Fault injection for tests: on the N-th observe request, die at once
    /// by SIGKILL, without replying (a UAV lost mid-step).
    #[arg(long, value_name = "N", hide = true)]
    pub die_on_request: Option<u64>,
    /// Fault injection for tests: answer the N-th observe request with
    /// garbage (a reading no source has), which the orchestrator must
    /// refuse and count.
    #[arg(long, value_name = "N", hide = true)]
    pub garbage_on_request: Option<u64>,
    /// Fault injection for tests: send every N-th reading without its
    /// wake-up event (a lost wake-up), to show the run recovers and counts
    /// it.
    #[arg(long, value_name = "N", hide = true, value_parser = clap::value_parser!(u64).range(1..))]
    pub drop_wakeups: Option<u64>,
    /// For tests and the bench: wake and be woken through iceoryx2's
    /// standard event, whatever the run's `--wake` (`InboxKind::Standard`),
    /// as a UAV written with iceoryx2's C, C++ or Python bindings does.
    #[arg(long, hide = true)]
    pub standard_inbox: bool,
    /// How to wait for requests: blocking (the WaitSet), busy-poll or
    /// spin-then-block[=DURATION].
    #[arg(long, default_value = "blocking")]
    pub wait: ipc::wake::mode::WaitMode,
    /// Join from another host: connect to the run's gateway (`uav-swarm
    /// gateway` on the run's host) at this Zenoh endpoint, `tcp/HOST:PORT`.
    /// The run is the gateway's (no `--namespace`).
    #[arg(
        long,
        value_name = "ENDPOINT",
        value_parser = parse_endpoint,
        conflicts_with_all = ["namespace", "wait", "drop_wakeups", "standard_inbox"]
    )]
    pub connect: Option<crate::endpoint::Endpoint>,
    /// With `--connect`: a Zenoh configuration file (JSON5) to start from,
    /// e.g. for TLS or user-password authentication.
    #[arg(long, value_name = "FILE", requires = "connect")]
    pub zenoh_config: Option<PathBuf>,
}

/// The patrol a UAV asks for.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum PatrolArg {
    /// A ring of the orchestrator's scenario, by name.
    Named { ring: String, phase: usize },
    /// Explicit ring cells.
    Cells { cells: Vec<usize>, phase: usize },
    /// One cell.
    Fixed { cell: usize },
}

impl UavArgs {
    /// The patrol (clap guarantees exactly one of the three flags; a ring of
    /// `--ring-cells` has at most [`MAX_RING_LEN`] cells).
    pub fn patrol(&self) -> anyhow::Result<PatrolArg> {
        let phase = self.phase.unwrap_or(0);
        match (&self.ring, &self.ring_cells, self.cell) {
            (Some(ring), None, None) => Ok(PatrolArg::Named {
                ring: ring.clone(),
                phase,
            }),
            (None, Some(cells), None) if cells.len() > MAX_RING_LEN => anyhow::bail!(
                "--ring-cells: a ring has at most {MAX_RING_LEN} cells, got {}",
                cells.len()
            ),
            (None, Some(cells), None) => Ok(PatrolArg::Cells {
                cells: cells.clone(),
                phase,
            }),
            (None, None, Some(cell)) => Ok(PatrolArg::Fixed { cell }),
            _ => anyhow::bail!("give exactly one of --ring, --ring-cells, --cell or --source"),
        }
    }

    /// The sensor of the flags.
    pub fn sensor(&self) -> shared::scenario::UavSensor {
        shared::scenario::UavSensor {
            fov: self.fov,
            hit: self.hit,
            in_view_other: self.in_view_other,
        }
    }

    /// Checks what the per-flag parsers cannot see: the two probabilities
    /// together.
    pub fn check_sensor(&self) -> anyhow::Result<()> {
        let sum = self.hit + self.in_view_other;
        if sum > 1.0 + SUM_TOLERANCE {
            anyhow::bail!(
                "--hit {} + --in-view-other {} = {sum} must be <= 1 (the rest goes to the cells out of view)",
                self.hit,
                self.in_view_other
            );
        }
        Ok(())
    }
}

fn parse_endpoint(s: &str) -> Result<crate::endpoint::Endpoint, String> {
    crate::endpoint::Endpoint::parse(s)
}

fn parse_namespace(s: &str) -> Result<Namespace, String> {
    Namespace::new(s).map_err(|e| e.to_string())
}

fn parse_ring_name(s: &str) -> Result<String, String> {
    if s.is_empty() || s.len() > MAX_RING_NAME {
        Err(format!(
            "ring name '{}' must have 1 to {MAX_RING_NAME} bytes",
            echo(s)
        ))
    } else {
        Ok(s.to_string())
    }
}

/// One cell of `--ring-cells` (clap splits the list at the commas; one
/// occurrence of the flag, as with a single value).
fn parse_ring_cell(part: &str) -> Result<usize, String> {
    let part = part.trim();
    part.parse::<u16>().map(usize::from).map_err(|_| {
        if part.is_empty() {
            "an empty entry: give cell numbers separated by commas, e.g. 9,10,11".to_string()
        } else {
            format!("'{}' is not a cell number (0 to {})", echo(part), u16::MAX)
        }
    })
}

fn parse_cost(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(c) if (MIN_COST..=MAX_COST).contains(&c) => Ok(c),
        Ok(c) => Err(format!(
            "{} is not a cost: it must be in [{MIN_COST:e}, {MAX_COST:e}] (limits::MIN_COST, MAX_COST)",
            echo_number(c)
        )),
        Err(_) => Err(format!("'{}' is not a number", echo(s))),
    }
}

fn parse_probability(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(p) if (0.0..=1.0).contains(&p) => Ok(p),
        Ok(p) => Err(format!(
            "{} is not a probability: it must be in [0, 1]",
            echo_number(p)
        )),
        Err(_) => Err(format!("'{}' is not a number", echo(s))),
    }
}

fn parse_fov(s: &str) -> Result<usize, String> {
    match s.parse::<usize>() {
        Ok(f) if !f.is_multiple_of(2) && f <= MAX_FOV => Ok(f),
        Ok(f) => Err(format!(
            "{f} must be odd and in 1..={MAX_FOV} (the UAV sits at the centre of its view)"
        )),
        Err(_) => Err(format!("'{}' is not a whole number", echo(s))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ring_cells_parse_and_name_the_bad_entry() {
        use clap::Parser;
        let parse = |cells: &str| {
            Cli::try_parse_from(["uav-swarm", "--id", "3", "--ring-cells", cells])
                .map_err(|e| e.render().to_string())
                .and_then(|cli| cli.uav.patrol().map_err(|e| e.to_string()))
        };
        assert_eq!(
            parse("9, 10,11"),
            Ok(PatrolArg::Cells {
                cells: vec![9, 10, 11],
                phase: 0
            })
        );
        let err = parse("1,x").unwrap_err();
        assert!(err.contains("'x' for '--ring-cells"), "{err}");
        assert!(err.contains("'x' is not a cell number"), "{err}");
        for empty in ["1,,2", "", "1,"] {
            let err = parse(empty).unwrap_err();
            assert!(err.contains("empty entry"), "{empty:?}: {err}");
        }
        let long = vec!["1"; MAX_RING_LEN + 1].join(",");
        assert!(parse(&long).unwrap_err().contains("at most"));
        assert!(parse(&vec!["1"; MAX_RING_LEN].join(",")).is_ok());
        let twice = Cli::try_parse_from([
            "uav-swarm",
            "--id",
            "3",
            "--ring-cells",
            "1",
            "--ring-cells",
            "2",
        ]);
        assert!(twice.is_err(), "one occurrence, as with a single value");
    }

    #[test]
    fn numbers_are_checked() {
        assert!(parse_cost("0").is_err());
        assert!(parse_cost("inf").is_err());
        assert!(parse_cost("NaN").is_err());
        for absurd in ["1e-300", "1e308", "-1"] {
            let e = parse_cost(absurd).unwrap_err();
            assert!(
                e.ends_with("must be in [1e-6, 1e6] (limits::MIN_COST, MAX_COST)"),
                "{e}"
            );
        }
        let e = parse_ring_name(&"r".repeat(100_000)).unwrap_err();
        assert!(e.len() < 200 && e.contains("(100000 bytes)"), "{e}");
        assert_eq!(parse_cost("2.5"), Ok(2.5));
        assert!(parse_probability("1.5").is_err());
        assert!(parse_probability("NaN").is_err());
        assert!(parse_fov("4").is_err());
        assert!(parse_fov("0").is_err());
        assert_eq!(parse_fov("5"), Ok(5));
    }

    #[test]
    fn the_command_line_needs_exactly_one_patrol_except_for_launch() {
        use clap::Parser;
        assert!(Cli::try_parse_from(["uav-swarm", "--id", "3", "--cell", "5"]).is_ok());
        assert!(Cli::try_parse_from(["uav-swarm", "--id", "3"]).is_err());
        assert!(Cli::try_parse_from(["uav-swarm", "--cell", "5"]).is_err());
        assert!(
            Cli::try_parse_from(["uav-swarm", "--id", "3", "--cell", "5", "--ring", "a"]).is_err()
        );
        assert!(
            Cli::try_parse_from(["uav-swarm", "--id", "3", "--cell", "5", "--phase", "1"]).is_err()
        );
        let cli = Cli::try_parse_from(["uav-swarm", "launch", "--namespace", "t1"]).unwrap();
        assert!(matches!(cli.command, Some(Command::Launch(_))));
        assert!(
            Cli::try_parse_from(["uav-swarm", "--id", "3", "launch"]).is_err(),
            "UAV flags and launch do not mix"
        );
    }
}
