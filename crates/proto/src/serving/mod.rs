//! The guards every TP-MDDN server sits behind, gRPC and REST alike, assembled from
//! [`ServeSettings`] in one place:
//!
//! * a request timeout (to the response headers; streams that have started are not cut; a
//!   gRPC caller's shorter `grpc-timeout` is honoured),
//! * a cap on requests in flight across the whole server, beyond which requests are shed at
//!   once (gRPC `UNAVAILABLE` with `grpc-retry-pushback-ms`, HTTP 503 with `retry-after`),
//! * a cap on open connections ([`connections`]: a connection over it is closed at accept),
//! * a largest request message (gRPC, [`message_limit`]: `RESOURCE_EXHAUSTED`) or body (REST:
//!   413), the same number for both,
//! * on HTTP/1, a header-read timeout that also closes idle keep-alive connections,
//! * per-token rate limits for requests carrying `authorization: Bearer TOKEN`
//!   ([`rate_limit`]: `RESOURCE_EXHAUSTED` / 429 with `retry-after`).
//!
//! The REST half (axum) is in `tpmddn-api`'s `serve` module, over the same settings.

pub mod connections;
pub mod message_limit;
pub mod rate_limit;
mod settings;
mod shutdown;

pub use settings::{API_MAX_REQUEST_BYTES, ServeSettings, TokenRate, parse_duration};
pub use shutdown::Shutdown;

use std::time::Duration;

use tonic::Status;
use tonic::metadata::MetadataValue;
use tower::BoxError;

/// The gRPC status of a request shed because `max_in_flight` requests are running:
/// `UNAVAILABLE`, with `grpc-retry-pushback-ms` (gRPC's retry-after) set to `retry_after`.
pub fn overloaded_status(max_in_flight: usize, retry_after: Duration) -> Status {
    let mut status = Status::unavailable(format!(
        "the server is busy ({max_in_flight} requests in flight); retry later"
    ));
    if let Ok(v) = MetadataValue::try_from(retry_after.as_millis().to_string()) {
        status.metadata_mut().insert("grpc-retry-pushback-ms", v);
    }
    status
}

/// The gRPC answer to an error of a guard layer: a shed request is [`overloaded_status`], a
/// token over its rate `RESOURCE_EXHAUSTED` with its pushback, a status passes as it is,
/// anything else is `INTERNAL`.
fn grpc_guard_response(error: BoxError, max_in_flight: usize) -> http::Response<axum::body::Body> {
    let status = if error.is::<tower::load_shed::error::Overloaded>() {
        overloaded_status(max_in_flight, settings::RETRY_AFTER)
    } else if let Some(limited) = error.downcast_ref::<rate_limit::RateLimited>() {
        let mut status = Status::resource_exhausted(limited.to_string());
        if let Ok(v) = MetadataValue::try_from(limited.retry_after.as_millis().max(1).to_string()) {
            status.metadata_mut().insert("grpc-retry-pushback-ms", v);
        }
        status
    } else {
        match error.downcast::<Status>() {
            Ok(status) => *status,
            Err(other) => Status::internal(format!("serving the request: {other}")),
        }
    };
    status.into_http()
}

/// `routes` behind the gRPC guards of `settings`: load shedding over `max_in_flight` requests
/// in flight (server-wide), the per-token rate limit, the largest request message. (The
/// request timeout, and `grpc-timeout`, are the tonic server's: see
/// [`crate::server::grpc_server_with`]; the connection cap is the listener's:
/// [`connections`].)
pub fn guard_grpc_routes(
    routes: tonic::service::Routes,
    settings: &ServeSettings,
) -> tonic::service::Routes {
    let max_in_flight = settings.max_in_flight;
    let guards = tower::ServiceBuilder::new()
        .layer(axum::error_handling::HandleErrorLayer::new(
            move |error: BoxError| async move { grpc_guard_response(error, max_in_flight) },
        ))
        .load_shed()
        .layer(tower::limit::GlobalConcurrencyLimitLayer::new(
            max_in_flight,
        ))
        .layer(rate_limit::TokenRateLimitLayer::new(settings.token_rate))
        .layer(message_limit::MessageLimitLayer::new(
            settings.max_request_bytes,
        ));
    tonic::service::Routes::from(routes.into_axum_router().layer(guards))
}
