//! A failed request as callers see it, over HTTP and in stored runs and submissions.

use axum::Json;
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use serde::{Deserialize, Serialize};
use tpmddn_core::{CoreError, ErrorKind};

/// An error as callers see it (`ErrorDetail` on the wire): the error kind's name and what went
/// wrong.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ErrorView {
    /// The error kind (`InvalidArgument`, `NotFound`, ..., `Internal`).
    pub code: String,
    /// What went wrong.
    pub message: String,
}

impl ErrorView {
    /// An error of `kind` saying `message`.
    pub fn new(kind: ErrorKind, message: impl Into<String>) -> Self {
        ErrorView {
            code: kind.to_string(),
            message: message.into(),
        }
    }
}

impl From<&CoreError> for ErrorView {
    fn from(e: &CoreError) -> Self {
        ErrorView::new(e.kind, e.message.clone())
    }
}

/// An API error: a [`CoreError`] answered as an [`ErrorView`] JSON body with its table HTTP
/// status. Server-side errors are logged once here; client errors are not logged.
#[derive(Debug)]
pub struct ApiError(pub CoreError);

impl ApiError {
    /// An `InvalidArgument` error about `what` (a body, a path, a query) that could not be
    /// read.
    pub fn bad_request(what: &str, e: impl std::fmt::Display) -> Self {
        ApiError(CoreError::invalid_argument(format!("{what}: {e}")))
    }
}

/// The fallback handler of an API's router: `NotFound`, "no such route".
pub async fn no_such_route() -> ApiError {
    ApiError(CoreError::not_found("no such route"))
}

impl From<CoreError> for ApiError {
    fn from(e: CoreError) -> Self {
        ApiError(e)
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let e = self.0;
        if !e.kind.is_client_error() {
            tracing::error!(kind = %e.kind, error = %e.message, "request failed");
        }
        let status = StatusCode::from_u16(e.kind.mapping().http_status)
            .unwrap_or(StatusCode::INTERNAL_SERVER_ERROR);
        (status, Json(ErrorView::from(&e))).into_response()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_api_error_answers_with_the_table_status_and_its_kind() {
        let r = ApiError(CoreError::not_found("no run r-1")).into_response();
        assert_eq!(r.status(), StatusCode::NOT_FOUND);
        let r = ApiError::bad_request("the body", "expected a JSON object").into_response();
        assert_eq!(r.status(), StatusCode::BAD_REQUEST);
        let v = ErrorView::from(&CoreError::unavailable("down"));
        assert_eq!(v.code, "Unavailable");
        let json = serde_json::to_string(&ErrorView::new(ErrorKind::Internal, "x")).unwrap();
        assert_eq!(json, r#"{"code":"Internal","message":"x"}"#);
    }
}
