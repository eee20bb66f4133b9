//! Blocking in a WaitSet, never longer than `shared::ipc::inbox::RECHECK`
//! (callers re-check their sources after every wait: a wake-up may be lost).

use std::time::Duration;

use iceoryx2::prelude::ipc as iox;
use iceoryx2::prelude::*;
use shared::ipc;

/// Waits once (at most `timeout`, and at most `RECHECK`) and calls
/// `on_event` for every attachment that fired. Callers loop and re-check
/// their state whatever it returns.
pub fn wait_once(
    waitset: &WaitSet<iox::Service>,
    timeout: Option<Duration>,
    on_event: impl FnMut(WaitSetAttachmentId<iox::Service>),
) -> anyhow::Result<ipc::inbox::Waited> {
    Ok(ipc::inbox::wait_bounded(waitset, timeout, on_event)?)
}
