//! Blocking in a WaitSet.

use std::time::Duration;

use iceoryx2::prelude::ipc as iox;
use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;
use shared::ipc;

/// Waits once (with an optional timeout) and calls `on_event` for every
/// attachment that fired. A wait interrupted by a signal (EINTR) returns
/// with nothing fired: callers loop and re-check their state.
pub fn wait_once(
    waitset: &WaitSet<iox::Service>,
    timeout: Option<Duration>,
    on_event: impl FnMut(WaitSetAttachmentId<iox::Service>) -> CallbackProgression,
) -> anyhow::Result<()> {
    let result = match timeout {
        Some(timeout) => waitset.wait_and_process_once_with_timeout(on_event, timeout),
        None => waitset.wait_and_process_once(on_event),
    };
    match result {
        Ok(
            WaitSetRunResult::AllEventsHandled
            | WaitSetRunResult::Interrupt
            | WaitSetRunResult::StopRequest
            | WaitSetRunResult::TerminationRequest,
        ) => Ok(()),
        Err(e) => Err(ipc::IpcError::from_iox("waiting in the WaitSet", e).into()),
    }
}
