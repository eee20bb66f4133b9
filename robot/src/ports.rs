//! The robot's iceoryx2 ports (`Ports`): opened once, in the run's
//! namespace, after checking that an orchestrator is there.

use anyhow::bail;
use ipc::{self, BeliefSnapshot, Capacity, IpcErrorKind, Namespace, Open, RosterEntry};

/// The robot's iceoryx2 ports.
pub struct Ports {
    _node: ipc::RunNode,
    pub client: ipc::ControlClient,
    pub listener: ipc::Inbox,
    /// The robot's inbox service (its wake-up watcher rings it too).
    pub inbox: ipc::InboxService,
    pub notifier: ipc::Bell,
    pub roster: ipc::Subscriber<RosterEntry>,
    /// The live view's belief stream, if the orchestrator watches.
    pub belief: Option<ipc::Publisher<BeliefSnapshot>>,
    /// The run's wake-up path (its node, on the semaphore path).
    pub _wakes: ipc::Wakes,
}

impl Ports {
    pub fn open(namespace: &Namespace) -> anyhow::Result<Ports> {
        let config = ipc::config(namespace, ipc::Role::Peer)?;
        // Look before creating a node: a node leaves the namespace's node
        // counter file in /dev/shm, which a robot without a run must not.
        let control_name = ipc::service_name(ipc::CONTROL)?;
        let exists = ipc::service_exists::<ipc::Transport>(
            &config,
            &control_name,
            iceoryx2::prelude::MessagingPattern::RequestResponse,
        );
        if !exists {
            bail!(
                "no orchestrator is running in namespace {namespace}: start one with `orchestrator run --namespace {namespace}`"
            );
        }
        let node = ipc::node(&config, "robot")?;
        let wakes = ipc::Wakes::new(ipc::Wakes::detect(&config)?, &config, "robot")?;
        let capacity = Capacity::new(1)?;
        let control = ipc::control_service(&node, capacity, Open::Existing).map_err(|e| {
            if e.kind == IpcErrorKind::NotFound {
                anyhow::anyhow!(
                    "no orchestrator is running in namespace {namespace}: start one with `orchestrator run --namespace {namespace}`"
                )
            } else {
                e.into()
            }
        })?;
        let client = ipc::batch::control_client(&control)?;
        let inbox = wakes.robot_inbox(&node, capacity, Open::Existing)?;
        let listener = inbox.listener()?;
        let notifier = wakes
            .orchestrator_inbox(&node, capacity, Open::Existing)?
            .bell()?;
        let roster = ipc::roster_updates_service(&node, capacity, Open::Existing)?
            .subscriber_builder()
            .create()
            .map_err(|e| ipc::IpcError::from_iox("subscribing to the roster", e))?;
        // The orchestrator creates the belief stream only when it watches.
        let belief = match ipc::robot_belief_service(&node, capacity, Open::Existing) {
            Ok(service) => Some(
                service
                    .publisher_builder()
                    .create()
                    .map_err(|e| ipc::IpcError::from_iox("creating the belief publisher", e))?,
            ),
            Err(e) if e.kind == IpcErrorKind::NotFound => None,
            Err(e) => return Err(e.into()),
        };
        Ok(Ports {
            _node: node,
            client,
            listener,
            inbox,
            notifier,
            roster,
            belief,
            _wakes: wakes,
        })
    }
}
