//! The attached UAVs: their announcements served (join, leave; identities
//! checked), their ports opened, their deaths noticed through pidfds, and
//! every roster change published to the robot. The roster's faults
//! (departures, suspensions) are in [`super::faults`], its pure bookkeeping
//! in [`super::roster`].

use std::time::Instant;

use anyhow::bail;
use ipc::{
    self, Announce, AnnounceKind, AnnounceReply, AnnounceStatus, InboxKind, Open, PatrolWire,
    RosterChange, RosterEntry, SensorWire, Wake,
};

use super::Run;
use super::children::ROBOT_KEY;
use super::roster;

/// An attached UAV, as announced.
pub(super) struct Attached {
    pub(super) pid: u32,
    pub(super) cost: f64,
    /// Where it is at each step, and its view's side (for the live view).
    pub(super) patrol: PatrolWire,
    pub(super) fov: usize,
    /// When its last reading came (the watchdog's report).
    pub(super) last_reply: Option<Instant>,
    /// As announced (for a resumed roster entry).
    pub(super) sensor: SensorWire,
    /// As announced: [`ipc::GRID_SENSOR`] or a declared source's index + 1.
    pub(super) source: u32,
    /// Out of the roster after a missed deadline, until it answers.
    pub(super) suspended: bool,
    /// The request whose deadline it missed: its reply ends the suspension.
    pub(super) late: Option<ipc::ObservePending>,
    pub(super) client: ipc::ObserveClient,
    pub(super) notifier: ipc::Bell,
    _services: (ipc::ObserveService, ipc::InboxService),
}

/// The run's error when its robot is gone: how it exited, if it was ours;
/// out of room ([`cmdline::exit::OUT_OF_ROOM`]) if it found none.
fn robot_died(status: Option<std::process::ExitStatus>) -> anyhow::Error {
    use std::os::unix::process::ExitStatusExt;
    let see = "see its messages above";
    match status.map(|s| (s.code(), s.signal())) {
        Some((Some(code), _)) if code == i32::from(cmdline::exit::OUT_OF_ROOM) => {
            cmdline::exit::out_of_room(format!(
                "the robot process found no room for an output (exit code {code}; {see})"
            ))
        }
        Some((Some(code), _)) => {
            anyhow::anyhow!("the robot process exited unexpectedly with code {code} ({see})")
        }
        Some((None, Some(signal))) => {
            anyhow::anyhow!(
                "the robot process exited unexpectedly: killed by signal {signal} ({see})"
            )
        }
        _ => anyhow::anyhow!("the robot process exited unexpectedly ({see})"),
    }
}

/// Announcements served in one pass of the event loop. A join opens the
/// UAV's two iceoryx2 services and their ports (milliseconds in a release
/// build, up to a quarter of a second in a debug build on a loaded machine);
/// a swarm joining at once served in one pass held the robot's next step
/// for seconds and counted as a stall (4 joins in one pass still took 1.03 s
/// there). Between two joins the robot's requests and the readings are
/// served; the rest of the queue waits for the next pass, which comes
/// without waiting.
const ANNOUNCES_PER_PASS: usize = 1;

impl Run<'_, '_> {
    pub(super) fn handle_deaths(&mut self) -> anyhow::Result<()> {
        let mut dead = self.deaths.drain();
        // The epoll set is level-triggered: a dead process stays reported
        // until forgotten. Polling every pidfd (`exited`, one syscall per
        // process) only after a report keeps a wake-up's cost independent
        // of the swarm's size.
        if dead.is_empty() {
            return Ok(());
        }
        dead.extend(self.deaths.exited());
        dead.sort_unstable();
        dead.dedup();
        for key in dead {
            if !self.deaths.is_watched(key) {
                continue;
            }
            self.deaths.forget(key);
            if key == ROBOT_KEY {
                return Err(robot_died(self.children.robot_exit()));
            }
            let id = key as u32;
            if let Some(uav) = self.uavs.remove(&id) {
                log::warn!(
                    "orchestrator: UAV {id} (pid {}) died; it is dropped from the roster",
                    uav.pid
                );
                self.depart(id, uav.cost, uav.suspended);
                drop(uav);
                self.health.stats.deaths += 1;
                self.health.progressed = true;
                self.mark_missing(id);
                // Off the event loop: iceoryx2's cleanup can take seconds.
                self.janitor.sweep();
                self.publish_roster(RosterChange::Died, id, 0.0, None)?;
            } else if self.expected_uavs > 0 && key <= u64::from(u32::MAX) {
                bail!("UAV process {id} exited before it joined (see its messages above)");
            }
        }
        Ok(())
    }

    /// Records a roster change and sends it to the robot if it listens.
    pub(super) fn publish_roster(
        &mut self,
        change: RosterChange,
        uav_id: u32,
        cost: f64,
        details: Option<roster::Details>,
    ) -> anyhow::Result<()> {
        let from = self.position();
        let entry = self.roster.record(change, uav_id, from, cost, details)?;
        if self.roster.subscribed() {
            self.send_roster_entry(entry)?;
        }
        Ok(())
    }

    fn send_roster_entry(&self, entry: RosterEntry) -> anyhow::Result<()> {
        self.ports
            .roster_updates
            .loan_uninit()
            .map_err(|e| ipc::IpcError::from_iox("loaning a roster entry", e))?
            .write_payload(entry)
            .send()
            .map_err(|e| ipc::IpcError::from_iox("publishing a roster entry", e))?;
        Ok(())
    }

    /// The robot subscribed before its `Hello`: connect it and send it the
    /// whole roster so far (entries published before a subscriber connects
    /// would be lost).
    pub(super) fn connect_robot_to_roster(&mut self) -> anyhow::Result<()> {
        use iceoryx2::port::update_connections::UpdateConnections;
        self.ports
            .roster_updates
            .update_connections()
            .map_err(|e| ipc::IpcError::from_iox("connecting the robot to the roster", e))?;
        for &entry in self.roster.entries() {
            self.send_roster_entry(entry)?;
        }
        self.roster.set_subscribed(true);
        Ok(())
    }

    /// Starts the run's children: the robot, then the scenario's UAVs one by
    /// one, serving the joins that came meanwhile after each (on a loaded
    /// machine, starting hundreds of UAV processes takes longer than a UAV
    /// waits for the answer to its join).
    pub(super) fn start_children(&mut self) -> anyhow::Result<()> {
        let (problem, args, hooks, deaths) = (self.problem, self.args, self.hooks, self.deaths);
        let count = self.task.source_count();
        if !self.children.start(args, hooks, count, deaths)? {
            return Ok(());
        }
        let uav = super::children::uav_exe()?;
        for k in 0..count {
            if self.shutdown.requested() {
                return Ok(());
            }
            self.children.start_uav(&uav, args, problem, k, deaths)?;
            self.roster_backlog = self.serve_roster()?;
        }
        if !hooks.quiet {
            log::info!("orchestrator: started {count} UAV process(es)");
        }
        Ok(())
    }

    /// Serves the announcements in the roster server's queue, at most
    /// [`ANNOUNCES_PER_PASS`]; whether more are waiting.
    pub(super) fn serve_roster(&mut self) -> anyhow::Result<bool> {
        for _ in 0..ANNOUNCES_PER_PASS {
            let Some(active) = self
                .ports
                .roster
                .receive()
                .map_err(|e| ipc::IpcError::from_iox("receiving an announcement", e))?
            else {
                return Ok(false);
            };
            let announce = *active;
            let from = ipc::sender_pid(&active);
            let (reply, departed) = match AnnounceKind::from_code(announce.kind) {
                Ok(AnnounceKind::Join) if from != Some(announce.pid) => {
                    self.rogue(format_args!(
                        "a join of UAV {} claiming pid {} from process {from:?}",
                        announce.uav_id, announce.pid
                    ));
                    let patrol = PatrolWire::fixed(0)?;
                    (self.announce_reply(AnnounceStatus::NotYours, patrol), None)
                }
                Ok(AnnounceKind::Join) => (self.join(&announce)?, None),
                Ok(AnnounceKind::Leave)
                    if self
                        .uavs
                        .get(&announce.uav_id)
                        .is_some_and(|u| Some(u.pid) != from) =>
                {
                    self.rogue(format_args!(
                        "a leave of UAV {} from process {from:?}, which does not own it",
                        announce.uav_id
                    ));
                    let patrol = PatrolWire::fixed(0)?;
                    (self.announce_reply(AnnounceStatus::NotYours, patrol), None)
                }
                Ok(AnnounceKind::Leave) => self.leave(announce.uav_id)?,
                Err(e) => {
                    log::warn!("orchestrator: ignoring an announcement: {e}");
                    continue;
                }
            };
            let sent = active
                .loan_uninit()
                .map_err(|e| ipc::IpcError::from_iox("loaning an announce reply", e))?
                .write_payload(reply)
                .send();
            if let Err(e) = sent {
                log::warn!(
                    "orchestrator: could not answer UAV {}: {e:?}",
                    announce.uav_id
                );
            }
            self.wake_announcer(&announce, departed.as_ref());
            drop(departed);
        }
        Ok(self.ports.roster.has_requests().unwrap_or(true))
    }

    /// Wakes the UAV through its own inbox: the notifier we hold (or held,
    /// `departed`), or, for a UAV refused before it was attached, a passing
    /// one.
    fn wake_announcer(&self, announce: &Announce, departed: Option<&Attached>) {
        match departed.or_else(|| self.uavs.get(&announce.uav_id)) {
            Some(uav) => {
                let _ = uav.notifier.ring(Wake::Reply);
            }
            None => {
                let id = announce.uav_id;
                let passing = InboxKind::from_code(announce.inbox)
                    .ok()
                    .and_then(|kind| {
                        self.wakes
                            .uav_inbox(self.node, id, kind, Open::Existing)
                            .ok()
                    })
                    .and_then(|s| s.bell().ok());
                if let Some(n) = passing {
                    let _ = n.ring(Wake::Reply);
                }
            }
        }
    }

    fn announce_reply(&self, status: AnnounceStatus, patrol: PatrolWire) -> AnnounceReply {
        AnnounceReply {
            status: status.code(),
            orchestrator_pid: std::process::id(),
            seed: self.args.experiment.seed,
            width: self.problem.grid().map_or(0, |g| g.width() as u32),
            height: self.problem.grid().map_or(0, |g| g.height() as u32),
            patrol,
        }
    }

    /// A UAV's join: checked ([`roster::admit`]), its services and ports
    /// opened, its process watched, the roster entry published.
    fn join(&mut self, a: &Announce) -> anyhow::Result<AnnounceReply> {
        let id = a.uav_id;
        let admitted = roster::admit(
            a,
            self.uavs.contains_key(&id),
            self.uavs.len(),
            self.args.max_uavs,
            self.problem,
        )
        .and_then(|patrol| {
            let roster = self.uavs.values().map(|u| (u.cost, u.source, u.fov));
            let policy = &self.args.experiment.policy;
            roster::within_selection_caps(policy, self.budget, self.problem, roster, a)?;
            Ok(patrol)
        })
        .and_then(|patrol| Ok((self.attach(a, patrol)?, patrol)));
        let patrol = match admitted {
            Ok((uav, patrol)) => {
                self.uavs.insert(id, uav);
                patrol
            }
            Err((status, why)) => {
                log::warn!("orchestrator: UAV {id} refused: {why}");
                return Ok(self.announce_reply(status, a.patrol));
            }
        };
        let details = (a.source, a.sensor, patrol);
        self.publish_roster(RosterChange::Joined, id, a.cost, Some(details))?;
        self.health.stats.joins += 1;
        self.health.progressed = true;
        let (episode, from) = self.position();
        self.say(format_args!(
            "orchestrator: UAV {id} joined (pid {}, cost {}, {} patrol cell(s)); the robot sees it from episode {episode} step {from}",
            a.pid,
            a.cost,
            patrol.cells().len(),
        ));
        if self.expected_uavs > 0 {
            self.expected_uavs -= 1;
            if self.expected_uavs == 0 {
                self.say(format_args!("orchestrator: all scenario UAVs joined"));
            }
        }
        self.send_welcome_if_ready()?;
        Ok(self.announce_reply(AnnounceStatus::Accepted, patrol))
    }

    /// Opens an admitted UAV's services and ports and watches its process.
    fn attach(
        &self,
        a: &Announce,
        patrol: PatrolWire,
    ) -> Result<Attached, (AnnounceStatus, String)> {
        let id = a.uav_id;
        let kind = InboxKind::from_code(a.inbox).map_err(|e| {
            (
                AnnounceStatus::Unreachable,
                format!("{e} (1: the run's wake-up path, 2: iceoryx2's standard event)"),
            )
        })?;
        let observe = ipc::uav_observe_service(self.node, id, Open::Existing);
        let inbox = self.wakes.uav_inbox(self.node, id, kind, Open::Existing);
        let (Ok(observe), Ok(inbox)) = (observe, inbox) else {
            return Err((
                AnnounceStatus::Unreachable,
                "its services cannot be opened".into(),
            ));
        };
        let client = ipc::batch::observe_client(&observe);
        let notifier = inbox.bell();
        let (Ok(client), Ok(notifier)) = (client, notifier) else {
            return Err((
                AnnounceStatus::Unreachable,
                "its ports cannot be created".into(),
            ));
        };
        if let Err(e) = self.deaths.watch(u64::from(id), a.pid) {
            return Err((
                AnnounceStatus::Unreachable,
                format!("process {}: {e}", a.pid),
            ));
        }
        Ok(Attached {
            pid: a.pid,
            cost: a.cost,
            patrol,
            fov: a.sensor.fov as usize,
            last_reply: None,
            sensor: a.sensor,
            source: a.source,
            suspended: false,
            late: None,
            client,
            notifier,
            _services: (observe, inbox),
        })
    }

    /// A UAV leaves cleanly; returns its ports, to wake it once more.
    fn leave(&mut self, id: u32) -> anyhow::Result<(AnnounceReply, Option<Attached>)> {
        let patrol = PatrolWire::fixed(0)?;
        match self.uavs.remove(&id) {
            Some(uav) => {
                self.deaths.forget(u64::from(id));
                self.depart(id, uav.cost, uav.suspended);
                self.mark_missing(id);
                self.publish_roster(RosterChange::Left, id, 0.0, None)?;
                // Its process answered: the UAVs suspended with it are back.
                if uav.suspended && uav.late.is_some() {
                    self.resume_siblings(uav.pid)?;
                }
                self.health.stats.leaves += 1;
                self.health.progressed = true;
                self.say(format_args!("orchestrator: UAV {id} left"));
                Ok((
                    self.announce_reply(AnnounceStatus::Accepted, patrol),
                    Some(uav),
                ))
            }
            None => Ok((self.announce_reply(AnnounceStatus::BadPatrol, patrol), None)),
        }
    }
}
