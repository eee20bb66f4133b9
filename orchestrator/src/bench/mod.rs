//! `orchestrator bench`: latency benchmarks with baselines measured in the
//! same run, on the same machine, with the same payload sizes, waiting
//! discipline and CPU placement.
//!
//! Baselines: a request-response ping-pong with a peer process (this
//! binary, started as the hidden `bench-peer` subcommand) over raw iceoryx2
//! (the run's control channel and inboxes, in a namespace of its own) and
//! over a Unix domain socket ([`pingpong`]).

mod pingpong;
mod report;
mod wait;

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::Args;
use shared::ipc::Namespace;

use pingpong::{REPLY_BYTES, REQUEST_BYTES, Transport};
use report::{Machine, Report, Row};
use wait::{PinGuard, Placement, WaitMode};

/// `orchestrator bench`.
#[derive(Clone, Debug, Args)]
pub struct BenchArgs {
    /// Round trips of each baseline ping-pong (after a warm-up of a tenth as
    /// many, at least 10).
    #[arg(long, default_value_t = 20_000, value_parser = clap::value_parser!(u64).range(1..=100_000_000))]
    pub round_trips: u64,
    /// How every receive path waits: blocking (a WaitSet, a blocking read),
    /// busy-poll (check in a loop; block after 1 s without data) or
    /// spin-then-block[=DURATION] (check in a loop for DURATION, default
    /// 100us, then block).
    #[arg(long, default_value = "blocking", value_parser = parse_wait)]
    pub wait: WaitMode,
    /// Pin the processes: same-core (all on one CPU) or cross-core (the two
    /// ends of a ping-pong on two CPUs). Default: unpinned.
    #[arg(long, value_parser = parse_placement)]
    pub pin: Option<Placement>,
    /// Write bench.csv and bench.json into DIR.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// A smoke run: 200 round trips (overrides --round-trips).
    #[arg(long)]
    pub quick: bool,
}

/// `orchestrator bench-peer` (hidden): the other end of a baseline
/// ping-pong, started by `orchestrator bench`.
#[derive(Clone, Debug, Args)]
pub struct PeerArgs {
    /// The mechanism.
    #[arg(long, value_enum)]
    pub transport: Transport,
    /// The iceoryx2 namespace (iceoryx2).
    #[arg(long)]
    pub namespace: Option<String>,
    /// The socket file (socket).
    #[arg(long)]
    pub socket: Option<PathBuf>,
    /// The waiting discipline.
    #[arg(long, value_parser = parse_wait)]
    pub wait: WaitMode,
    /// Pin this process to this CPU.
    #[arg(long)]
    pub cpu: Option<usize>,
    /// The benchmark process (the peer leaves when it is gone).
    #[arg(long)]
    pub parent: u32,
}

fn parse_wait(s: &str) -> Result<WaitMode, String> {
    s.parse()
}

fn parse_placement(s: &str) -> Result<Placement, String> {
    s.parse()
}

/// Runs the benchmarks and prints the table.
pub fn run(args: &BenchArgs) -> anyhow::Result<ExitCode> {
    let count = if args.quick { 200 } else { args.round_trips };
    let warmup = (count / 10).max(10);
    let placement = args.pin.unwrap_or_default();
    let (own_cpu, peer_cpu) = placement.cpus()?;
    let namespace = Namespace::new(&format!("bench-{}", std::process::id()))?;
    let mut rows = Vec::new();
    {
        let _pinned = PinGuard::pin(own_cpu)?;
        eprintln!(
            "orchestrator bench: iceoryx2 ping-pong, {count} round trips ({}, {placement})",
            args.wait
        );
        let iox = pingpong::iceoryx2_client(&namespace, args.wait, warmup, count, peer_cpu)
            .context("the iceoryx2 ping-pong")?;
        rows.push(Row::from_histogram(
            "iceoryx2-rtt",
            "iceoryx2 request-response round trip",
            &iox.round_trips,
        ));
        eprintln!(
            "orchestrator bench: Unix socket ping-pong, {count} round trips ({}, {placement})",
            args.wait
        );
        let uds =
            pingpong::socket_client(&std::env::temp_dir(), args.wait, warmup, count, peer_cpu)
                .context("the Unix socket ping-pong")?;
        rows.push(Row::from_histogram(
            "socket-rtt",
            "Unix socket round trip",
            &uds.round_trips,
        ));
    }
    let report = Report {
        machine: Machine::here(),
        wait: args.wait.to_string(),
        placement: placement.to_string(),
        round_trips: count,
        warmup,
        request_bytes: REQUEST_BYTES,
        reply_bytes: REPLY_BYTES,
        rows,
        ratios: Vec::new(),
        notes: Vec::new(),
    };
    print!("{}", report.table());
    if let Some(dir) = &args.out {
        report.write_files(dir)?;
        eprintln!(
            "orchestrator bench: wrote {} and {}",
            dir.join("bench.csv").display(),
            dir.join("bench.json").display()
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// The peer of a baseline ping-pong.
pub fn run_peer(args: &PeerArgs) -> anyhow::Result<ExitCode> {
    if let Some(cpu) = args.cpu {
        wait::pin_to(&[cpu]).with_context(|| format!("pinning the peer to CPU {cpu}"))?;
    }
    match args.transport {
        Transport::Iceoryx2 => {
            let name = args
                .namespace
                .as_deref()
                .context("bench-peer --transport iceoryx2 needs --namespace")?;
            pingpong::iceoryx2_server(&Namespace::new(name)?, args.wait, args.parent)?;
        }
        Transport::Socket => {
            let path = args
                .socket
                .as_deref()
                .context("bench-peer --transport socket needs --socket")?;
            pingpong::socket_server(path, args.wait)?;
        }
    }
    Ok(ExitCode::SUCCESS)
}
