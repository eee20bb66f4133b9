//! The gateway's stand-in for one remote UAV: a thread that joins the run
//! through [`crate::uav::attend`], the code of a local UAV, with the remote
//! UAV as its [`Readings`]: the welcome and every observe request become a
//! Zenoh query to that UAV's own session, whose reply (checked to come from
//! that session) is the reading.
//!
//! The thread's [`ShutdownSignal`] is triggered by the gateway when the
//! remote UAV's liveliness token goes (its process died, was killed or lost
//! its network): the stand-in then leaves the run like a local UAV on
//! Ctrl-C, and the orchestrator counts a reading it still waited for as
//! missing. A query to a UAV whose session closed ends at once with no
//! reply; one to a UAV that went silent ends after [`QUERY_TIMEOUT`] (the
//! orchestrator's `--uav-deadline` may have suspended it before).

use std::sync::mpsc::Sender;
use std::thread::JoinHandle;
use std::time::Duration;

use anyhow::Context;
use ipc::os::{ShutdownSignal, ShutdownTrigger};
use ipc::wake::mode::WaitMode;
use ipc::{AnnounceReply, Namespace, ObserveRequest};
use serde::de::DeserializeOwned;
use zenoh::Wait;
use zenoh::session::ZenohId;

use super::keys;
use super::wire::{self, Announcement, Bye, Observe, Welcome};
use crate::uav::{Outcome, Plan, Readings, attend};

/// How long a query to a remote UAV may take.
pub const QUERY_TIMEOUT: Duration = Duration::from_secs(5);

/// A remote UAV, as the gateway reaches it.
#[derive(Clone)]
pub struct RemoteUav {
    /// The gateway's session.
    pub session: zenoh::Session,
    /// The run.
    pub run: Namespace,
    /// The UAV's id, from its token.
    pub id: u32,
    /// Its session, from its token.
    pub zid: ZenohId,
}

/// What the stand-in thread tells the gateway when it ends.
pub struct Ended {
    /// The UAV's id.
    pub id: u32,
    /// Its session.
    pub zid: ZenohId,
    /// How it ended: `Err` (with why) if it was never let in or failed.
    pub outcome: Result<Outcome, String>,
}

/// A running stand-in.
pub struct StandIn {
    /// Tells it to leave.
    pub trigger: ShutdownTrigger,
    /// The thread.
    pub thread: JoinHandle<()>,
}

impl RemoteUav {
    /// Asks the remote UAV `what` with `payload`; its reply, decoded. Replies
    /// from any other session are ignored (logged).
    fn ask<T: DeserializeOwned>(&self, what: &str, payload: Vec<u8>) -> Result<T, String> {
        let (id, zid) = (self.id, self.zid);
        let replies = self
            .session
            .get(keys::uav_query(id, &zid, what))
            .payload(payload)
            .timeout(QUERY_TIMEOUT)
            .wait()
            .map_err(|e| format!("querying UAV {id}: {e}"))?;
        while let Ok(reply) = replies.recv() {
            let from = reply.replier_id().map(|g| g.zid());
            if from != Some(zid) {
                log::warn!(
                    "uav-swarm gateway: ignoring a reply for UAV {id} from session {from:?}, not its own ({zid})"
                );
                continue;
            }
            return match reply.into_result() {
                Ok(sample) => wire::decode(&sample.payload().to_bytes()),
                Err(e) => Err(format!("UAV {id} replied with an error: {e:?}")),
            };
        }
        Err(format!(
            "no reply from UAV {id} to its {what} query (its session is gone, or it did not answer within {} s)",
            QUERY_TIMEOUT.as_secs()
        ))
    }

    /// Tells the remote UAV why the gateway is done with it (best effort).
    pub fn say_bye(&self, bye: &Bye) {
        let key = keys::uav_query(self.id, &self.zid, keys::BYE);
        if let Ok(replies) = self
            .session
            .get(key)
            .payload(wire::encode(bye))
            .timeout(QUERY_TIMEOUT)
            .wait()
        {
            // The first reply, or the query's end.
            let _ = replies.recv();
        }
    }

    /// Starts the stand-in thread; it reports to `ended` when done.
    pub fn start(self, wait: WaitMode, ended: Sender<Ended>) -> anyhow::Result<StandIn> {
        let (signal, trigger) = ShutdownSignal::manual().context("creating an eventfd")?;
        let thread = std::thread::Builder::new()
            .name(format!("uav-{}", self.id))
            .spawn(move || {
                let outcome = self.attend(&signal, wait);
                let bye = match &outcome {
                    Ok(Outcome::RunOver) => Some(Bye::RunOver),
                    Ok(Outcome::OrchestratorDied) => Some(Bye::OrchestratorDied),
                    // Its token went, or the gateway stops (and says so).
                    Ok(Outcome::Left | Outcome::Interrupted) => None,
                    Err(why) => Some(Bye::Refused(why.clone())),
                };
                if let Some(bye) = bye {
                    self.say_bye(&bye);
                }
                let _ = ended.send(Ended {
                    id: self.id,
                    zid: self.zid,
                    outcome,
                });
            })
            .context("starting a thread")?;
        Ok(StandIn { trigger, thread })
    }

    /// Fetches and checks the announcement, then joins and serves.
    fn attend(&self, signal: &ShutdownSignal, wait: WaitMode) -> Result<Outcome, String> {
        let (id, zid) = (self.id, self.zid);
        let announcement: Announcement = self.ask(keys::ANNOUNCE, Vec::new())?;
        if announcement.id != id {
            return Err(format!(
                "its announcement names UAV {} but its liveliness token UAV {id}",
                announcement.id
            ));
        }
        let patrol = announcement
            .patrol
            .to_wire()
            .map_err(|e| format!("{e:#}"))?;
        let plan = Plan {
            namespace: self.run.clone(),
            id,
            cost: announcement.cost,
            sensor: announcement.sensor(),
            patrol,
            die_on_request: None,
            garbage_on_request: None,
            drop_wakeups: None,
            standard_inbox: false,
            source: ipc::GRID_SENSOR,
            fingerprint: 0,
        };
        log::info!(
            "uav-swarm gateway: UAV {id} of session {zid} announced; joining it to run {}",
            self.run
        );
        let mut readings = self.clone();
        attend(&plan, signal, &mut readings, wait).map_err(|e| format!("{e:#}"))
    }
}

impl Readings for RemoteUav {
    fn joined(&mut self, _plan: &Plan, reply: &AnnounceReply) -> anyhow::Result<()> {
        let welcome = Welcome::of(
            self.run.as_str(),
            reply.seed,
            (reply.width, reply.height),
            &reply.patrol,
        );
        let taken: Result<(), String> = self
            .ask(keys::WELCOME, wire::encode(&welcome))
            .map_err(|e| anyhow::anyhow!(e))?;
        taken.map_err(|e| anyhow::anyhow!("UAV {} could not take the run's welcome: {e}", self.id))
    }

    fn reading(&mut self, request: &ObserveRequest) -> Result<u32, String> {
        let observe = Observe {
            episode: request.episode,
            step: request.step,
            true_cell: request.true_cell,
        };
        self.ask::<Result<u32, String>>(keys::OBSERVE, wire::encode(&observe))?
    }
}
