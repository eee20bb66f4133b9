//! [`IpcError`]: an IPC failure with what was being done, and the kinds of
//! failure a caller acts on (a run that is not there, a name already taken).

use iceoryx2::service::builder::event::{EventCreateError, EventOpenError};
use iceoryx2::service::builder::publish_subscribe::{
    PublishSubscribeCreateError, PublishSubscribeOpenError,
};
use iceoryx2::service::builder::request_response::{
    RequestResponseCreateError, RequestResponseOpenError,
};

/// An IPC failure, with what was being done.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{message}")]
pub struct IpcError {
    /// What went wrong.
    pub message: String,
    /// What kind of failure.
    pub kind: IpcErrorKind,
}

/// The failures a caller acts on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum IpcErrorKind {
    /// A service to open does not exist (no run of that namespace, or not
    /// yet set up).
    NotFound,
    /// A service to create exists already (the namespace or UAV id is in
    /// use).
    AlreadyExists,
    /// Anything else.
    Other,
}

impl IpcError {
    /// An error with this message.
    pub fn new(message: impl Into<String>) -> Self {
        IpcError {
            message: message.into(),
            kind: IpcErrorKind::Other,
        }
    }

    /// Wraps an iceoryx2 error (they print best with `{:?}`) with context.
    pub fn from_iox(context: &str, err: impl core::fmt::Debug) -> Self {
        IpcError::new(format!("{context}: {err:?}"))
    }

    pub(crate) fn with_kind(mut self, kind: IpcErrorKind) -> Self {
        self.kind = kind;
        self
    }
}

/// An iceoryx2 service-builder error: whether it was creating or opening,
/// and the one variant a caller acts on.
pub(crate) trait BuilderError: core::fmt::Debug {
    /// "creating" or "opening".
    const DOING: &'static str;
    /// The kind of this error.
    fn kind(&self) -> IpcErrorKind;
}

macro_rules! builder_errors {
    ($($error:ident: $doing:literal, $variant:ident => $kind:ident;)+) => {$(
        impl BuilderError for $error {
            const DOING: &'static str = $doing;
            fn kind(&self) -> IpcErrorKind {
                if matches!(self, $error::$variant) {
                    IpcErrorKind::$kind
                } else {
                    IpcErrorKind::Other
                }
            }
        }
    )+};
}

builder_errors! {
    RequestResponseCreateError: "creating", AlreadyExists => AlreadyExists;
    RequestResponseOpenError: "opening", DoesNotExist => NotFound;
    PublishSubscribeCreateError: "creating", AlreadyExists => AlreadyExists;
    PublishSubscribeOpenError: "opening", DoesNotExist => NotFound;
    EventCreateError: "creating", AlreadyExists => AlreadyExists;
    EventOpenError: "opening", DoesNotExist => NotFound;
}

/// The error of creating or opening service `name`.
pub(crate) fn service_error<E: BuilderError>(name: &str, e: E) -> IpcError {
    let kind = e.kind();
    IpcError::from_iox(&format!("{} service {name}", E::DOING), e).with_kind(kind)
}
