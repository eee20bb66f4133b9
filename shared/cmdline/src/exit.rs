//! The exit codes of every binary in the workspace (`orchestrator`, `robot`,
//! `uav-swarm`), in one table:
//!
//! | code | meaning |
//! |------|---------|
//! | 0    | success (also `--help`, `--version`, and a closed standard output) |
//! | 1    | the run started and then failed: a peer died or stopped answering, an IPC error mid-run, a failed check |
//! | 2    | bad input or nothing to work with: a bad flag, file or scenario, no run to join, a refused join |
//! | 74   | an output could not be written for want of room: the disk or the quota is full, or a file size limit was hit (`EX_IOERR` of sysexits.h) |
//! | 130  | interrupted (Ctrl-C, SIGTERM) |
//!
//! An error is bad input (2) unless it was marked with [`failed`] where the
//! run had already started: a binary marks the errors of its running phase,
//! everything before it is the user's input or environment. An error caused,
//! at any depth, by a full disk ([`is_out_of_room`]) is [`OUT_OF_ROOM`]
//! whatever its mark: the user must free room, not fix an input.

use std::process::ExitCode;

/// Success.
pub const SUCCESS: u8 = 0;
/// The run started and then failed.
pub const FAILED: u8 = 1;
/// Bad input, or nothing to work with (no run to join).
pub const BAD_INPUT: u8 = 2;
/// An output could not be written: no room on the disk, the quota, or the
/// file size limit (sysexits.h's `EX_IOERR`).
pub const OUT_OF_ROOM: u8 = 74;
/// Interrupted by Ctrl-C or SIGTERM (128 + SIGINT, the shells' convention).
pub const INTERRUPTED: u8 = 130;

/// The marker [`failed`] puts on an error: it shows as the error it wraps
/// (same message, same causes), and [`code`] maps it to [`FAILED`].
#[derive(Debug)]
struct RunFailed(anyhow::Error);

impl std::fmt::Display for RunFailed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.0.fmt(f)
    }
}

impl std::error::Error for RunFailed {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        self.0.source()
    }
}

/// Marks `err` as a failure of a run that had started (exit code 1). Its
/// message and causes are unchanged.
pub fn failed(err: anyhow::Error) -> anyhow::Error {
    if err.chain().any(|cause| cause.is::<RunFailed>()) {
        return err;
    }
    anyhow::Error::new(RunFailed(err))
}

/// The exit code of a binary that ends with `err`: [`FAILED`] if it was
/// marked with [`failed`] (at any depth), else [`BAD_INPUT`].
pub fn code(err: &anyhow::Error) -> ExitCode {
    ExitCode::from(code_number(err))
}

/// Parses the command line of `binary` with clap: a bad flag prints
/// `<binary>: error: ...` (clap's message, a long value cut, see
/// [`shared::limits::bad_command_line`]) and gives [`BAD_INPUT`]; `--help`
/// and `--version` print and give [`SUCCESS`].
pub fn parse_command_line<C: clap::Parser>(binary: &str) -> Result<C, ExitCode> {
    use clap::error::{ContextKind, ContextValue};
    C::try_parse().map_err(|err| {
        if !err.use_stderr() {
            let _ = err.print();
            return ExitCode::SUCCESS;
        }
        let value = match err.get(ContextKind::InvalidValue) {
            Some(ContextValue::String(value)) => Some(value.as_str()),
            _ => None,
        };
        shared::limits::bad_command_line(binary, &err.render().to_string(), value)
    })
}

/// [`code`] as a number (for tests and logs).
pub fn code_number(err: &anyhow::Error) -> u8 {
    // A mark shows as the error it wraps, so it hides that error from the
    // chain: look inside.
    let room = |cause: &(dyn std::error::Error + 'static)| {
        is_out_of_room(cause)
            || cause
                .downcast_ref::<RunFailed>()
                .is_some_and(|marked| marked.0.chain().any(is_out_of_room))
    };
    if err.chain().any(room) {
        OUT_OF_ROOM
    } else if err.chain().any(|cause| cause.is::<RunFailed>()) {
        FAILED
    } else {
        BAD_INPUT
    }
}

/// An error that is [`OUT_OF_ROOM`] and says `what`: for a failure seen from
/// outside, such as a child process that exited with code 74.
pub fn out_of_room(what: impl std::fmt::Display) -> anyhow::Error {
    anyhow::Error::new(std::io::Error::new(
        std::io::ErrorKind::StorageFull,
        what.to_string(),
    ))
}

/// Whether `cause` is an I/O error for want of room: `ENOSPC`, `EDQUOT`,
/// `EFBIG` (a file size limit, `ulimit -f`).
pub fn is_out_of_room(cause: &(dyn std::error::Error + 'static)) -> bool {
    use std::io::ErrorKind;
    cause.downcast_ref::<std::io::Error>().is_some_and(|e| {
        matches!(
            e.kind(),
            ErrorKind::StorageFull | ErrorKind::QuotaExceeded | ErrorKind::FileTooLarge
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use anyhow::Context;

    #[test]
    fn a_full_disk_is_out_of_room_at_any_depth_and_mark() {
        let full = std::io::Error::from(std::io::ErrorKind::StorageFull);
        let err = anyhow::Error::new(full).context("writing results.csv");
        assert_eq!(code_number(&err), OUT_OF_ROOM);
        assert_eq!(code_number(&failed(err)), OUT_OF_ROOM);
        let other = anyhow::Error::new(std::io::Error::from(std::io::ErrorKind::PermissionDenied));
        assert_eq!(code_number(&other), BAD_INPUT);
        let child = out_of_room("the robot found no room (exit code 74)");
        assert_eq!(child.to_string(), "the robot found no room (exit code 74)");
        assert_eq!(code_number(&failed(child)), OUT_OF_ROOM);
    }

    #[test]
    fn unmarked_errors_are_bad_input() {
        let err = anyhow::anyhow!("--runs must be at least 1");
        assert_eq!(code_number(&err), BAD_INPUT);
    }

    #[test]
    fn marked_errors_fail_with_the_same_words_at_any_depth() {
        let inner = std::io::Error::other("connection reset");
        let err = anyhow::Error::new(inner).context("sending a reading");
        let before = format!("{err:#}");
        let marked = failed(err);
        assert_eq!(format!("{marked:#}"), before);
        assert_eq!(code_number(&marked), FAILED);
        let wrapped = Err::<(), _>(marked).context("step 3").unwrap_err();
        assert_eq!(format!("{wrapped:#}"), format!("step 3: {before}"));
        assert_eq!(code_number(&wrapped), FAILED);
        // Marking twice adds nothing.
        let twice = failed(wrapped);
        assert_eq!(twice.chain().filter(|c| c.is::<RunFailed>()).count(), 1);
    }
}
