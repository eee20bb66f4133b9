//! Batches on the wire: the ports of the control channel and of the UAVs'
//! observe services, whose payloads are slices of at most
//! [`MAX_BATCH`] entries, and the one way to send a batch (loaned at its
//! length from shared memory and written in place).
//!
//! The slice's memory is reserved once per port for [`MAX_BATCH`] entries
//! (iceoryx2's static allocation: no reallocation mid-run, bounded memory);
//! a message carries only the entries it has.

use core::fmt::Debug;

use iceoryx2::prelude::*;

use super::*;
use shared::limits::MAX_BATCH;

/// The robot's client on the control channel.
pub fn control_client(service: &ControlService) -> Result<ControlClient, IpcError> {
    service
        .client_builder()
        .initial_max_slice_len(MAX_BATCH)
        .allocation_strategy(AllocationStrategy::Static)
        .create()
        .map_err(|e| IpcError::from_iox("creating the control client", e))
}

/// The orchestrator's server on the control channel.
pub fn control_server(service: &ControlService) -> Result<ControlServer, IpcError> {
    service
        .server_builder()
        .initial_max_slice_len(MAX_BATCH)
        .allocation_strategy(AllocationStrategy::Static)
        .create()
        .map_err(|e| IpcError::from_iox("creating the control server", e))
}

/// The orchestrator's client on a UAV's observe service.
pub fn observe_client(service: &ObserveService) -> Result<ObserveClient, IpcError> {
    service
        .client_builder()
        .initial_max_slice_len(MAX_BATCH)
        .allocation_strategy(AllocationStrategy::Static)
        .create()
        .map_err(|e| IpcError::from_iox("creating an observe client", e))
}

/// A UAV's server on its observe service.
pub fn observe_server(service: &ObserveService) -> Result<ObserveServer, IpcError> {
    service
        .server_builder()
        .initial_max_slice_len(MAX_BATCH)
        .allocation_strategy(AllocationStrategy::Static)
        .create()
        .map_err(|e| IpcError::from_iox("creating an observe server", e))
}

/// Sends `entries` (1 to [`MAX_BATCH`]) as one request.
pub fn send<Req, Resp>(
    client: &Client<[Req], [Resp]>,
    entries: &[Req],
) -> Result<Pending<[Req], [Resp]>, IpcError>
where
    Req: Debug + ZeroCopySend + Copy + 'static,
    Resp: Debug + ZeroCopySend + 'static,
{
    check_len(entries.len())?;
    client
        .loan_slice_uninit(entries.len())
        .map_err(|e| IpcError::from_iox("loaning a request", e))?
        .write_from_slice(entries)
        .send()
        .map_err(|e| IpcError::from_iox("sending a request", e))
}

/// Answers `active` with `entries` (0 to [`MAX_BATCH`]) as one response.
pub fn respond<Req, Resp>(active: &Active<[Req], [Resp]>, entries: &[Resp]) -> Result<(), IpcError>
where
    Req: Debug + ZeroCopySend + 'static,
    Resp: Debug + ZeroCopySend + Copy + 'static,
{
    if entries.len() > MAX_BATCH {
        return Err(too_long(entries.len()));
    }
    active
        .loan_slice_uninit(entries.len())
        .map_err(|e| IpcError::from_iox("loaning a reply", e))?
        .write_from_slice(entries)
        .send()
        .map_err(|e| IpcError::from_iox("sending a reply", e))
}

/// The first response to `pending`, copied out of shared memory.
pub fn receive<Req, Resp>(pending: &Pending<[Req], [Resp]>) -> Result<Option<Vec<Resp>>, IpcError>
where
    Req: Debug + ZeroCopySend + 'static,
    Resp: Debug + ZeroCopySend + Copy + 'static,
{
    pending
        .receive()
        .map(|reply| reply.map(|r| r.payload().to_vec()))
        .map_err(|e| IpcError::from_iox("receiving a reply", e))
}

fn check_len(len: usize) -> Result<(), IpcError> {
    if len == 0 || len > MAX_BATCH {
        return Err(too_long(len));
    }
    Ok(())
}

fn too_long(len: usize) -> IpcError {
    IpcError::new(format!(
        "a batch of {len} entries: a message carries 1 to {MAX_BATCH}"
    ))
}
