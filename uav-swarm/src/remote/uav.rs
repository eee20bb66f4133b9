//! A remote UAV (`uav-swarm --connect tcp/HOST:PORT --id N PATROL ...`): a
//! Zenoh client of the run's gateway. It declares its queryable and its
//! liveliness token, hands the gateway its announcement when asked, builds
//! its [`Sensor`] from the run's welcome and answers every observe query with
//! its own seeded reading, exactly as a local UAV would. It ends when the
//! gateway says goodbye (the run is over: exit 0; refused: 2), when the
//! gateway goes away (1), or on Ctrl-C (130; its token goes, and the gateway
//! takes it off the roster).
//!
//! One thread blocks on one channel that Zenoh's callbacks and the Ctrl-C
//! handler feed; it never polls.

use std::process::ExitCode;
use std::sync::mpsc;
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use cmdline::exit;
use zenoh::Wait;
use zenoh::query::Query;
use zenoh::sample::SampleKind;

use super::config::{CONNECT_TIMEOUT, Side, session_config};
use super::keys;
use super::wire::{self, Announcement, Bye, Observe, Patrol, Welcome};
use crate::cli::UavArgs;
use crate::sensor::{Sensor, describe_patrol};

/// How long the run has to welcome a remote UAV once it is connected (the
/// gateway joins it to the run meanwhile).
const WELCOME_TIMEOUT: Duration = Duration::from_secs(30);

/// What the one thread waits for.
enum Event {
    /// The gateway asks something.
    Query(Query),
    /// A gateway's liveliness token came or went.
    Gateway(SampleKind, String),
    /// SIGINT or SIGTERM.
    Stop,
}

/// Runs a remote UAV. Exit codes: 0 when the run is over, 1 if the gateway
/// or the run died, 2 on bad input, no gateway or a refused join, 130 on
/// Ctrl-C.
// Long: the remote UAV's session, subscriptions and join in one scope, set up
// in order and dropped in reverse after the serve loop that borrows them.
pub fn run(args: &UavArgs) -> anyhow::Result<ExitCode> {
    let endpoint = args.connect.as_ref().context("--connect is required")?;
    if endpoint.port() == 0 {
        bail!(
            "--connect {endpoint}: port 0 only means any free port to a listener; give the port the gateway printed (`uav-swarm gateway: listening on ...`)"
        );
    }
    let id = args.id.context("--id is required")?;
    args.check_sensor()?;
    let patrol_arg = args.patrol()?;
    // The same checks as a local UAV's, before any network.
    crate::uav::patrol_wire(patrol_arg.clone())?;
    let announcement = Announcement {
        id,
        cost: args.cost,
        fov: u32::try_from(args.fov).context("--fov is too large")?,
        hit: args.hit,
        in_view_other: args.in_view_other,
        patrol: Patrol::from_arg(&patrol_arg)?,
    };
    let (tx, events) = mpsc::channel();
    let stop = tx.clone();
    ctrlc::set_handler(move || {
        let _ = stop.send(Event::Stop);
    })
    .context("installing the Ctrl-C handler")?;

    let config = session_config(Side::Connect(endpoint), args.zenoh_config.as_deref())?;
    let no_gateway = |why: String| {
        anyhow::anyhow!(
            "no uav-swarm gateway answered at {endpoint} within {} s ({why}): on the run's host, start `uav-swarm gateway --namespace RUN --listen {endpoint}` and try again",
            CONNECT_TIMEOUT.as_secs()
        )
    };
    let session = zenoh::open(config)
        .wait()
        .map_err(|e| no_gateway(e.to_string()))?;
    let zid = session.zid();
    let gateways = tx.clone();
    let _gateways = session
        .liveliness()
        .declare_subscriber(keys::gateways())
        .history(true)
        .callback(move |sample| {
            let key = sample.key_expr().as_str().to_string();
            let _ = gateways.send(Event::Gateway(sample.kind(), key));
        })
        .wait()
        .map_err(|e| anyhow::anyhow!("watching the gateway: {e}"))?;
    let queries = tx;
    let _queryable = session
        .declare_queryable(keys::uav_queries(id, &zid))
        .callback(move |query| {
            let _ = queries.send(Event::Query(query));
        })
        .wait()
        .map_err(|e| anyhow::anyhow!("declaring the UAV's queryable: {e}"))?;

    // A gateway's token first (the session may have reached a Zenoh node
    // that is no gateway), then ours, which the gateway answers.
    let deadline = Instant::now() + CONNECT_TIMEOUT;
    let run = loop {
        let left = deadline.saturating_duration_since(Instant::now());
        match events.recv_timeout(left) {
            Ok(Event::Gateway(SampleKind::Put, key)) => match keys::gateway_run(&key) {
                Some(run) => break run.to_string(),
                None => continue,
            },
            Ok(Event::Stop) => return Ok(ExitCode::from(exit::INTERRUPTED)),
            Ok(_) => continue,
            Err(_) => {
                return Err(no_gateway(
                    "a Zenoh session opened, but no gateway token came".into(),
                ));
            }
        }
    };
    let token = session
        .liveliness()
        .declare_token(keys::uav(id, &zid))
        .wait()
        .map_err(|e| anyhow::anyhow!("declaring the UAV's liveliness token: {e}"))?;
    log::info!(
        "uav-swarm[{id}]: connected to the gateway of run {run} at {endpoint} (session {zid}); joining"
    );

    let mut remote = Remote {
        id,
        announcement,
        sensor: None,
        received: 0,
        answered: 0,
        die_on_request: args.die_on_request,
    };
    let welcome_by = Instant::now() + WELCOME_TIMEOUT;
    let code = loop {
        let event = if remote.sensor.is_some() {
            events.recv().ok()
        } else {
            events
                .recv_timeout(welcome_by.saturating_duration_since(Instant::now()))
                .ok()
        };
        let Some(event) = event else {
            bail!(
                "run {run} did not welcome UAV {id} within {} s (see the gateway's log)",
                WELCOME_TIMEOUT.as_secs()
            );
        };
        match event {
            Event::Query(query) => {
                if let Some(end) = remote.answer(&query)? {
                    break end;
                }
            }
            Event::Gateway(SampleKind::Delete, key) if keys::gateway_run(&key) == Some(&run) => {
                log::error!("uav-swarm[{id}]: the gateway of run {run} went away; exiting");
                break exit::FAILED;
            }
            Event::Gateway(..) => {}
            Event::Stop => {
                log::info!(
                    "uav-swarm[{id}]: leaving run {run} after {} readings",
                    remote.answered
                );
                break exit::INTERRUPTED;
            }
        }
    };
    let _ = token.undeclare().wait();
    let _ = session.close().wait();
    Ok(ExitCode::from(code))
}

/// The remote UAV's state.
struct Remote {
    id: u32,
    announcement: Announcement,
    /// Once welcomed: its sensor and the run's seed (a remote UAV gets no
    /// draw with its requests: it makes the orchestrator's,
    /// `shared::episode::uav_draw`).
    sensor: Option<(Sensor, u64)>,
    received: u64,
    answered: u64,
    die_on_request: Option<u64>,
}

impl Remote {
    /// Answers one query; `Some(exit code)` when the gateway said goodbye.
    fn answer(&mut self, query: &Query) -> anyhow::Result<Option<u8>> {
        let id = self.id;
        let payload = query.payload().map(|p| p.to_bytes()).unwrap_or_default();
        let reply = match keys::what(query.key_expr().as_str()) {
            keys::ANNOUNCE => wire::encode(&self.announcement),
            keys::WELCOME => {
                let result = wire::decode::<Welcome>(&payload)
                    .and_then(|w| self.welcome(&w).map_err(|e| format!("{e:#}")));
                wire::encode(&result)
            }
            keys::OBSERVE => {
                self.received += 1;
                if self.die_on_request == Some(self.received) {
                    // Fault injection (`--die-on-request`): lost mid-step.
                    let _ = ipc::os::send_signal(std::process::id(), libc::SIGKILL);
                }
                let result = wire::decode::<Observe>(&payload).and_then(|o| match &self.sensor {
                    Some((sensor, seed)) => {
                        let draw = shared::episode::uav_draw(*seed, id, o.episode, o.step);
                        sensor.reading(o.step, o.true_cell, draw)
                    }
                    None => Err("not welcomed yet".to_string()),
                });
                if let Err(why) = &result {
                    log::warn!("uav-swarm[{id}]: no reading: {why}");
                } else {
                    self.answered += 1;
                }
                wire::encode(&result)
            }
            keys::BYE => {
                let _ = query.reply(query.key_expr().clone(), Vec::new()).wait();
                return match wire::decode::<Bye>(&payload) {
                    Ok(Bye::RunOver) => {
                        log::info!(
                            "uav-swarm[{id}]: the run is over; leaving after {} readings",
                            self.answered
                        );
                        Ok(Some(0))
                    }
                    Ok(Bye::Refused(why)) => bail!("the run refused UAV {id}: {why}"),
                    Ok(Bye::OrchestratorDied) => {
                        log::error!("uav-swarm[{id}]: the run's orchestrator died; exiting");
                        Ok(Some(exit::FAILED))
                    }
                    Ok(Bye::GatewayStopped) => {
                        log::error!("uav-swarm[{id}]: the gateway stopped; exiting");
                        Ok(Some(exit::FAILED))
                    }
                    Err(why) => {
                        log::warn!("uav-swarm[{id}]: ignoring a goodbye: {why}");
                        Ok(None)
                    }
                };
            }
            other => {
                log::warn!(
                    "uav-swarm[{id}]: ignoring a query for {:?}",
                    shared::limits::echo(other)
                );
                return Ok(None);
            }
        };
        if let Err(e) = query.reply(query.key_expr().clone(), reply).wait() {
            log::warn!("uav-swarm[{id}]: could not reply: {e}");
        }
        Ok(None)
    }

    /// Builds the sensor from the run's welcome.
    fn welcome(&mut self, w: &Welcome) -> anyhow::Result<()> {
        let patrol = w.patrol()?;
        let map = (w.width as usize, w.height as usize);
        let sensor = Sensor::new(self.id, map, &self.announcement.sensor(), patrol)?;
        log::info!(
            "uav-swarm[{}]: joined run {}, patrol {}",
            self.id,
            w.run,
            describe_patrol(&patrol)
        );
        self.sensor = Some((sensor, w.seed));
        Ok(())
    }
}
