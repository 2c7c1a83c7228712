//! The error kinds every port returns, and the one table that maps them to gRPC and HTTP.

use std::fmt;

/// What kind of failure an operation met; decides the gRPC code and the HTTP status. Its
/// serde form is its name (`"NotFound"`), as `Display` prints it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum ErrorKind {
    /// The request itself is wrong (bad action, bad pose, malformed house).
    InvalidArgument,
    /// A named thing (session, episode, run, asset) does not exist.
    NotFound,
    /// The thing to create exists already.
    AlreadyExists,
    /// The request is valid but the system is not in a state to serve it.
    FailedPrecondition,
    /// A quota or size limit was hit.
    ResourceExhausted,
    /// The caller is known but may not do this (a session of another caller, ground truth on
    /// an agent-facing listener).
    PermissionDenied,
    /// The caller did not say who it is, or its credential is not valid.
    Unauthenticated,
    /// A dependency (a service, a model, a database) cannot be reached; retrying may help.
    Unavailable,
    /// A deadline passed before the answer came.
    DeadlineExceeded,
    /// The operation was cancelled by its caller.
    Cancelled,
    /// A bug or an unexpected failure on the server's side.
    Internal,
}

/// One row of the error table: the gRPC status code (as its number, see `tonic::Code`) and the
/// HTTP status for an [`ErrorKind`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ErrorMapping {
    /// The gRPC status code number (`google.rpc.Code`).
    pub grpc_code: i32,
    /// The HTTP status code.
    pub http_status: u16,
}

impl ErrorKind {
    /// The single error table shared by the gRPC and HTTP adapters.
    pub const fn mapping(self) -> ErrorMapping {
        let (grpc_code, http_status) = match self {
            ErrorKind::Cancelled => (1, 499),
            ErrorKind::InvalidArgument => (3, 400),
            ErrorKind::DeadlineExceeded => (4, 504),
            ErrorKind::NotFound => (5, 404),
            ErrorKind::AlreadyExists => (6, 409),
            ErrorKind::PermissionDenied => (7, 403),
            ErrorKind::ResourceExhausted => (8, 429),
            ErrorKind::FailedPrecondition => (9, 412),
            ErrorKind::Internal => (13, 500),
            ErrorKind::Unavailable => (14, 503),
            ErrorKind::Unauthenticated => (16, 401),
        };
        ErrorMapping {
            grpc_code,
            http_status,
        }
    }

    /// The kind for a gRPC status code number; unknown codes are [`ErrorKind::Internal`].
    pub const fn from_grpc_code(code: i32) -> ErrorKind {
        match code {
            1 => ErrorKind::Cancelled,
            3 | 11 => ErrorKind::InvalidArgument,
            4 => ErrorKind::DeadlineExceeded,
            5 => ErrorKind::NotFound,
            6 => ErrorKind::AlreadyExists,
            7 => ErrorKind::PermissionDenied,
            8 => ErrorKind::ResourceExhausted,
            9 | 10 => ErrorKind::FailedPrecondition,
            14 => ErrorKind::Unavailable,
            16 => ErrorKind::Unauthenticated,
            _ => ErrorKind::Internal,
        }
    }

    /// Every kind, in the order of the enum.
    pub const ALL: [ErrorKind; 11] = [
        ErrorKind::InvalidArgument,
        ErrorKind::NotFound,
        ErrorKind::AlreadyExists,
        ErrorKind::FailedPrecondition,
        ErrorKind::ResourceExhausted,
        ErrorKind::PermissionDenied,
        ErrorKind::Unauthenticated,
        ErrorKind::Unavailable,
        ErrorKind::DeadlineExceeded,
        ErrorKind::Cancelled,
        ErrorKind::Internal,
    ];

    /// The kind named `name` (its `Display` form, `NotFound`); `None` for any other text.
    pub fn from_name(name: &str) -> Option<ErrorKind> {
        Self::ALL.into_iter().find(|k| k.to_string() == name)
    }

    /// Whether this is the caller's fault (not logged by servers) rather than the server's.
    pub const fn is_client_error(self) -> bool {
        matches!(
            self,
            ErrorKind::InvalidArgument
                | ErrorKind::NotFound
                | ErrorKind::AlreadyExists
                | ErrorKind::FailedPrecondition
                | ErrorKind::PermissionDenied
                | ErrorKind::Unauthenticated
                | ErrorKind::Cancelled
        )
    }
}

/// An error from a port: its kind and a message for a person.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{message}")]
pub struct CoreError {
    /// What kind of failure this is.
    pub kind: ErrorKind,
    /// What went wrong, naming the offending input.
    pub message: String,
}

impl CoreError {
    /// An error of `kind` with `message`.
    pub fn new(kind: ErrorKind, message: impl Into<String>) -> Self {
        CoreError {
            kind,
            message: message.into(),
        }
    }
    /// A bad request.
    pub fn invalid_argument(message: impl Into<String>) -> Self {
        Self::new(ErrorKind::InvalidArgument, message)
    }
    /// A missing session, episode, asset...
    pub fn not_found(message: impl Into<String>) -> Self {
        Self::new(ErrorKind::NotFound, message)
    }
    /// An unreachable dependency.
    pub fn unavailable(message: impl Into<String>) -> Self {
        Self::new(ErrorKind::Unavailable, message)
    }
    /// A caller that may not do what it asked.
    pub fn permission_denied(message: impl Into<String>) -> Self {
        Self::new(ErrorKind::PermissionDenied, message)
    }
    /// A quota or size limit hit.
    pub fn resource_exhausted(message: impl Into<String>) -> Self {
        Self::new(ErrorKind::ResourceExhausted, message)
    }
    /// A server-side failure.
    pub fn internal(message: impl Into<String>) -> Self {
        Self::new(ErrorKind::Internal, message)
    }
}

impl fmt::Display for ErrorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Debug::fmt(self, f)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grpc_codes_round_trip_through_the_table() {
        for kind in ErrorKind::ALL {
            assert_eq!(ErrorKind::from_grpc_code(kind.mapping().grpc_code), kind);
        }
    }

    #[test]
    fn kinds_round_trip_through_their_names() {
        for kind in ErrorKind::ALL {
            assert_eq!(ErrorKind::from_name(&kind.to_string()), Some(kind));
        }
        assert_eq!(ErrorKind::from_name("NotFound"), Some(ErrorKind::NotFound));
        assert_eq!(ErrorKind::from_name("not_found"), None);
        assert_eq!(ErrorKind::from_name(""), None);
    }

    #[test]
    fn table_matches_the_usual_codes() {
        assert_eq!(ErrorKind::InvalidArgument.mapping().grpc_code, 3);
        assert_eq!(ErrorKind::InvalidArgument.mapping().http_status, 400);
        assert_eq!(ErrorKind::NotFound.mapping().grpc_code, 5);
        assert_eq!(ErrorKind::NotFound.mapping().http_status, 404);
        assert_eq!(ErrorKind::Unavailable.mapping().http_status, 503);
        assert_eq!(ErrorKind::PermissionDenied.mapping().grpc_code, 7);
        assert_eq!(ErrorKind::PermissionDenied.mapping().http_status, 403);
        assert_eq!(ErrorKind::Unauthenticated.mapping().grpc_code, 16);
        assert_eq!(ErrorKind::Unauthenticated.mapping().http_status, 401);
        assert!(!ErrorKind::Internal.is_client_error());
        assert!(ErrorKind::NotFound.is_client_error());
    }
}
