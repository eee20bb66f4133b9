//! The run's shared services and the orchestrator's ports on them: the
//! orchestrator creates every service of the run (the robot and the UAVs
//! open them), and holds them open as long as the run.

use ipc::{self, Announce, AnnounceReply, Capacity, InboxService, Open, RosterEntry, Wakes};

/// The orchestrator's ports: it creates every shared service.
pub(super) struct Ports {
    pub(super) control: ipc::ControlServer,
    pub(super) roster: ipc::Server<Announce, AnnounceReply>,
    pub(super) roster_updates: ipc::Publisher<RosterEntry>,
    pub(super) inbox: ipc::Inbox,
    pub(super) robot_inbox: ipc::Bell,
    /// The orchestrator's inbox service (the wake-up watcher rings it too).
    pub(super) inbox_service: InboxService,
    /// On the semaphore path, the inbox that UAVs of iceoryx2's standard
    /// event ring (`InboxKind::Standard`), and its descriptor, which the
    /// watcher thread watches: a wake-up there ends the wait as `Watched`,
    /// and the event loop drains it as the own inbox.
    pub(super) standard: Option<StandardInbox>,
    _services: SharedServices,
}

/// The orchestrator's standard-event inbox on the semaphore path.
pub(super) struct StandardInbox {
    pub(super) listener: ipc::Inbox,
    pub(super) attachment: ipc::os::Attachment,
    _service: ipc::EventService,
}

impl StandardInbox {
    fn create(wakes: &Wakes, capacity: Capacity) -> Result<Option<StandardInbox>, ipc::IpcError> {
        let Some(service) = wakes.standard_orchestrator_inbox(capacity, Open::Create)? else {
            return Ok(None);
        };
        let listener = service
            .listener_builder()
            .create()
            .map_err(|e| ipc::IpcError::from_iox("creating the standard inbox's listener", e))?;
        let attachment = ipc::os::Attachment::of_listener(&listener)
            .map_err(|e| ipc::IpcError::new(format!("watching the standard inbox: {e}")))?;
        Ok(Some(StandardInbox {
            listener: ipc::Inbox::Socket(listener),
            attachment,
            _service: service,
        }))
    }
}

/// The shared services, open as long as the run.
struct SharedServices {
    _control: ipc::ControlService,
    _roster: ipc::RrService<Announce, AnnounceReply>,
    _roster_updates: ipc::PubSubService<RosterEntry>,
    _robot_inbox: InboxService,
}

impl Ports {
    pub(super) fn create(
        node: &ipc::RunNode,
        wakes: &Wakes,
        capacity: Capacity,
    ) -> Result<Ports, ipc::IpcError> {
        let control_service = ipc::control_service(node, capacity, Open::Create)?;
        let roster_service = ipc::roster_service(node, capacity, Open::Create)?;
        let updates_service = ipc::roster_updates_service(node, capacity, Open::Create)?;
        let inbox_service = wakes.orchestrator_inbox(node, capacity, Open::Create)?;
        let robot_inbox_service = wakes.robot_inbox(node, capacity, Open::Create)?;
        let err = |what: &str| {
            let what = what.to_string();
            move |e: &dyn std::fmt::Debug| ipc::IpcError::new(format!("creating {what}: {e:?}"))
        };
        Ok(Ports {
            control: ipc::batch::control_server(&control_service)?,
            roster: roster_service
                .server_builder()
                .create()
                .map_err(|e| err("the roster server")(&e))?,
            roster_updates: updates_service
                .publisher_builder()
                .max_loaned_samples(4)
                .create()
                .map_err(|e| err("the roster publisher")(&e))?,
            inbox: inbox_service.listener()?,
            standard: StandardInbox::create(wakes, capacity)?,
            robot_inbox: robot_inbox_service.bell()?,
            inbox_service,
            _services: SharedServices {
                _control: control_service,
                _roster: roster_service,
                _roster_updates: updates_service,
                _robot_inbox: robot_inbox_service,
            },
        })
    }
}
