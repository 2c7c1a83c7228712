//! The error table between [`CoreError`] and [`tonic::Status`].
//!
//! Both directions go through the core's single table ([`ErrorKind::mapping`] and
//! [`ErrorKind::from_grpc_code`]), so an error raised by a port implementation arrives at a
//! remote caller with the same kind and message.

use tonic::{Code, Status};
use tpmddn_core::{CoreError, ErrorKind};

/// The gRPC status of a domain error: the code from the core error table, the error's message.
pub fn status_from_error(error: &CoreError) -> Status {
    Status::new(
        Code::from_i32(error.kind.mapping().grpc_code),
        error.message.clone(),
    )
}

/// The domain error of a gRPC status: the kind from the core error table (codes it does not
/// know, `UNKNOWN` included, are [`ErrorKind::Internal`]), the status message.
pub fn error_from_status(status: &Status) -> CoreError {
    CoreError::new(
        ErrorKind::from_grpc_code(i32::from(status.code())),
        status.message(),
    )
}

/// What a server adapter returns for a failed request: [`status_from_error`], after logging
/// the error once with `tracing::error!` when it is the server's fault (not a client error, see
/// [`ErrorKind::is_client_error`]). Client errors are not logged. Call it inside the request's
/// span so the log line carries the request's context.
pub fn server_status(error: &CoreError) -> Status {
    if !error.kind.is_client_error() {
        tracing::error!(kind = %error.kind, error = %error.message, "request failed");
    }
    status_from_error(error)
}
