//! `uav-swarm gateway`: a local process of a run that presents the run's
//! remote UAVs to it as local UAVs.
//!
//! It listens on one Zenoh endpoint (loopback unless told otherwise; port 0
//! picks a free port, printed once bound), declares the run's gateway token
//! and watches remote UAVs' liveliness tokens. A new token
//! (`active-perception/uav/<id>/<zid>`) starts a stand-in
//! ([`super::proxy`]) that joins the run as UAV `id`, with the gateway's pid
//! (the orchestrator watches that pid for every remote UAV: the gateway's
//! death is theirs); a second session claiming an id already served is
//! refused with a logged reason, and so is an announcement that names
//! another id than its token. A token that goes makes its stand-in leave the
//! run; a UAV that comes back gets a fresh stand-in and roster entry.
//!
//! The main thread blocks on one channel fed by Zenoh's callbacks, the
//! Ctrl-C handler and the stand-ins; every [`RUN_CHECK`] it also looks
//! whether the run still exists (one file lookup), so that a gateway
//! without UAVs ends with its run.

use std::collections::HashMap;
use std::net::TcpListener;
use std::process::ExitCode;
use std::sync::mpsc;
use std::time::Duration;

use anyhow::Context;
use cmdline::exit;
use ipc::Namespace;
use zenoh::Wait;
use zenoh::sample::SampleKind;
use zenoh::session::ZenohId;

use super::config::{Endpoint, Side, session_config};
use super::keys;
use super::proxy::{Ended, RemoteUav, StandIn};
use super::wire::Bye;
use crate::cli::GatewayArgs;
use crate::uav::{Outcome, no_orchestrator, run_exists};

/// How often the gateway looks whether its run still exists.
const RUN_CHECK: Duration = Duration::from_secs(1);

/// What the main thread waits for.
enum Event {
    /// A remote UAV's token came or went.
    Token(SampleKind, String),
    /// A stand-in ended.
    Ended(Ended),
    /// SIGINT or SIGTERM.
    Stop,
}

/// A remote UAV being served.
struct Served {
    zid: ZenohId,
    stand_in: StandIn,
    /// Its token went: it is leaving.
    leaving: bool,
}

/// Runs the gateway. Exit codes: 0 when the run is over, 1 if its
/// orchestrator died, 2 on bad input or no run, 130 on Ctrl-C.
pub fn run(args: &GatewayArgs) -> anyhow::Result<ExitCode> {
    let ns = &args.namespace;
    if !run_exists(ns)? {
        return Err(no_orchestrator(ns));
    }
    let endpoint = bound_endpoint(&args.listen)?;
    let (tx, events) = mpsc::channel();
    let stop = tx.clone();
    ctrlc::set_handler(move || {
        let _ = stop.send(Event::Stop);
    })
    .context("installing the Ctrl-C handler")?;
    let config = session_config(Side::Listen(&endpoint), args.zenoh_config.as_deref())?;
    let session = zenoh::open(config)
        .wait()
        .map_err(|e| anyhow::anyhow!("listening on {endpoint}: {e}"))?;
    let _token = session
        .liveliness()
        .declare_token(keys::gateway(ns.as_str()))
        .wait()
        .map_err(|e| anyhow::anyhow!("declaring the gateway's token: {e}"))?;
    let tokens = tx.clone();
    let _tokens = session
        .liveliness()
        .declare_subscriber(keys::uavs())
        .history(true)
        .callback(move |sample| {
            let key = sample.key_expr().as_str().to_string();
            let _ = tokens.send(Event::Token(sample.kind(), key));
        })
        .wait()
        .map_err(|e| anyhow::anyhow!("watching remote UAVs: {e}"))?;
    log::info!(
        "uav-swarm gateway: listening on {endpoint} for run {ns} (session {})",
        session.zid()
    );
    let (ended_tx, ended_rx) = mpsc::channel::<Ended>();
    let forward = tx;
    std::thread::Builder::new()
        .name("ended".into())
        .spawn(move || {
            while let Ok(ended) = ended_rx.recv() {
                if forward.send(Event::Ended(ended)).is_err() {
                    break;
                }
            }
        })
        .context("starting a thread")?;

    let mut gateway = Gateway {
        session: &session,
        run: ns,
        wait: args.wait,
        ended: ended_tx,
        served: HashMap::new(),
        waiting: HashMap::new(),
    };
    let code = gateway.serve(&events)?;
    drop(gateway);
    let _ = session.close().wait();
    Ok(ExitCode::from(code))
}

/// `--listen` with port 0 replaced by a free port (so that the endpoint
/// can be printed, and a test can connect to it).
fn bound_endpoint(listen: &Endpoint) -> anyhow::Result<Endpoint> {
    if listen.port() != 0 {
        return Ok(listen.clone());
    }
    let host = listen.host().trim_start_matches('[').trim_end_matches(']');
    let port = TcpListener::bind((host, 0))
        .and_then(|l| l.local_addr())
        .with_context(|| format!("finding a free port on {host}"))?
        .port();
    Ok(listen.with_port(port))
}

struct Gateway<'a> {
    session: &'a zenoh::Session,
    run: &'a Namespace,
    wait: ipc::wake::mode::WaitMode,
    ended: mpsc::Sender<Ended>,
    served: HashMap<u32, Served>,
    /// A session whose token came while the id's last stand-in was still
    /// leaving: served when it has left.
    waiting: HashMap<u32, ZenohId>,
}

impl Gateway<'_> {
    fn serve(&mut self, events: &mpsc::Receiver<Event>) -> anyhow::Result<u8> {
        let mut stopping: Option<u8> = None;
        loop {
            if let Some(code) = stopping
                && self.served.is_empty()
            {
                return Ok(code);
            }
            let event = match events.recv_timeout(RUN_CHECK) {
                Ok(event) => event,
                Err(mpsc::RecvTimeoutError::Timeout) => {
                    if stopping.is_none() && self.served.is_empty() && !run_exists(self.run)? {
                        log::info!("uav-swarm gateway: run {} is over", self.run);
                        return Ok(0);
                    }
                    continue;
                }
                Err(mpsc::RecvTimeoutError::Disconnected) => return Ok(exit::FAILED),
            };
            match event {
                Event::Token(kind, key) => {
                    let Some((id, zid)) = keys::parse_uav(&key) else {
                        continue;
                    };
                    match kind {
                        SampleKind::Put if stopping.is_none() => self.arrived(id, zid),
                        SampleKind::Put => {}
                        SampleKind::Delete => self.gone(id, zid),
                    }
                }
                Event::Ended(ended) => {
                    let code = self.ended(ended);
                    if let Some(code) = code
                        && stopping.is_none()
                    {
                        stopping = Some(code);
                        self.stop_all(if code == 0 {
                            Bye::RunOver
                        } else {
                            Bye::OrchestratorDied
                        });
                    }
                }
                Event::Stop if stopping.is_none() => {
                    log::info!(
                        "uav-swarm gateway: stopping; its UAVs leave run {}",
                        self.run
                    );
                    stopping = Some(exit::INTERRUPTED);
                    self.stop_all(Bye::GatewayStopped);
                }
                Event::Stop => {}
            }
        }
    }

    fn remote(&self, id: u32, zid: ZenohId) -> RemoteUav {
        RemoteUav {
            session: self.session.clone(),
            run: self.run.clone(),
            id,
            zid,
        }
    }

    /// A remote UAV's token came.
    fn arrived(&mut self, id: u32, zid: ZenohId) {
        if let Some(served) = self.served.get(&id) {
            if served.zid == zid {
                return;
            }
            if served.leaving && !self.waiting.contains_key(&id) {
                self.waiting.insert(id, zid);
                return;
            }
            let why = format!(
                "UAV {id} is already served for session {} (two sessions claim one id)",
                served.zid
            );
            self.refuse(id, zid, why);
            return;
        }
        let remote = self.remote(id, zid);
        match remote.start(self.wait, self.ended.clone()) {
            Ok(stand_in) => {
                self.served.insert(
                    id,
                    Served {
                        zid,
                        stand_in,
                        leaving: false,
                    },
                );
            }
            Err(e) => log::error!("uav-swarm gateway: UAV {id}: {e:#}"),
        }
    }

    /// Refuses a session's UAV, logged, and tells it why (off this thread:
    /// the query may take a while).
    fn refuse(&self, id: u32, zid: ZenohId, why: String) {
        log::warn!("uav-swarm gateway: refusing UAV {id} of session {zid}: {why}");
        let remote = self.remote(id, zid);
        let _ = std::thread::Builder::new()
            .name("refuse".into())
            .spawn(move || remote.say_bye(&Bye::Refused(why)));
    }

    /// A remote UAV's token went.
    fn gone(&mut self, id: u32, zid: ZenohId) {
        if self.waiting.get(&id) == Some(&zid) {
            self.waiting.remove(&id);
            return;
        }
        if let Some(served) = self.served.get_mut(&id)
            && served.zid == zid
            && !served.leaving
        {
            log::warn!(
                "uav-swarm gateway: UAV {id} (session {zid}) is gone: its liveliness token was dropped (its process ended or its network was lost); it leaves run {}",
                self.run
            );
            served.leaving = true;
            served.stand_in.trigger.trigger();
        }
    }

    /// A stand-in ended; `Some(exit code)` if the gateway should end too.
    fn ended(&mut self, ended: Ended) -> Option<u8> {
        let id = ended.id;
        if self.served.get(&id).is_some_and(|s| s.zid == ended.zid)
            && let Some(served) = self.served.remove(&id)
        {
            let _ = served.stand_in.thread.join();
        }
        let code = match ended.outcome {
            Ok(Outcome::RunOver) => Some(0),
            Ok(Outcome::OrchestratorDied) => Some(exit::FAILED),
            Ok(Outcome::Left | Outcome::Interrupted) => None,
            Err(why) => {
                log::warn!(
                    "uav-swarm gateway: refusing UAV {id} of session {}: {why}",
                    ended.zid
                );
                None
            }
        };
        if code.is_none()
            && let Some(zid) = self.waiting.remove(&id)
        {
            self.arrived(id, zid);
        }
        code
    }

    /// Makes every stand-in leave and tells its UAV why.
    fn stop_all(&mut self, bye: Bye) {
        self.waiting.clear();
        let mut told = Vec::new();
        for (&id, served) in &mut self.served {
            served.leaving = true;
            served.stand_in.trigger.trigger();
            told.push((id, served.zid));
        }
        for (id, zid) in told {
            let remote = self.remote(id, zid);
            let bye = bye.clone();
            let _ = std::thread::Builder::new()
                .name("bye".into())
                .spawn(move || remote.say_bye(&bye));
        }
    }
}
