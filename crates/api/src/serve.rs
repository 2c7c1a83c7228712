//! Serving the REST (axum) and gRPC (tonic) routers of an API, behind the guards of
//! [`tpmddn_proto::serving`] and their [`ServeSettings`]:
//!
//! * every request: the request timeout (to the response headers; a server-sent event stream
//!   that has started is not cut) answering 504 `DeadlineExceeded`; the cap on requests in
//!   flight, over which requests are shed with 503 `Unavailable` and `retry-after: 1`; the
//!   per-token rate limit (429 `ResourceExhausted` with `retry-after`); the largest body (413
//!   `ResourceExhausted`, see [`crate::JsonBody`] for bodies sent without a length);
//! * every connection: HTTP/1 with a header-read timeout (which also closes idle keep-alive
//!   connections) and the connection cap; on shutdown, requests in flight finish within the
//!   grace period.
//!
//! Every request carries its peer's address as axum's `ConnectInfo<SocketAddr>`.

use std::net::SocketAddr;
use std::time::Duration;

use axum::Router;
use axum::error_handling::HandleErrorLayer;
use axum::extract::{ConnectInfo, DefaultBodyLimit};
use axum::http::{HeaderValue, header};
use axum::response::{IntoResponse, Response};
use hyper_util::rt::{TokioIo, TokioTimer};
use hyper_util::server::graceful::GracefulShutdown;
use hyper_util::service::TowerToHyperService;
use tokio::net::TcpListener;
use tokio_stream::StreamExt;
use tower::{BoxError, ServiceExt};
use tpmddn_core::CoreError;
use tpmddn_proto::serving::connections::ConnectionCap;
use tpmddn_proto::serving::rate_limit::{RateLimited, TokenRateLimitLayer};
use tpmddn_proto::serving::{ServeSettings, Shutdown};

use crate::ApiError;

/// What a shed request is told to wait, seconds.
const RETRY_AFTER_S: u64 = 1;

/// The answer to an error of a guard layer, as an [`ApiError`] body with its status.
fn rest_guard_response(error: BoxError, settings: &GuardNumbers) -> Response {
    if error.is::<tower::load_shed::error::Overloaded>() {
        let mut r = ApiError(CoreError::unavailable(format!(
            "the server is busy ({} requests in flight); retry later",
            settings.max_in_flight
        )))
        .into_response();
        r.headers_mut()
            .insert(header::RETRY_AFTER, HeaderValue::from(RETRY_AFTER_S));
        r
    } else if error.is::<tower::timeout::error::Elapsed>() {
        ApiError(CoreError::new(
            tpmddn_core::ErrorKind::DeadlineExceeded,
            format!(
                "the request took longer than {} s",
                settings.request_timeout.as_secs_f64()
            ),
        ))
        .into_response()
    } else if let Some(limited) = error.downcast_ref::<RateLimited>() {
        let mut r = ApiError(CoreError::resource_exhausted(limited.to_string())).into_response();
        let seconds = limited.retry_after.as_secs_f64().ceil().max(1.0) as u64;
        r.headers_mut()
            .insert(header::RETRY_AFTER, HeaderValue::from(seconds));
        r
    } else {
        ApiError(CoreError::internal(format!("serving the request: {error}"))).into_response()
    }
}

/// The numbers the guards' answers quote.
#[derive(Debug, Clone, Copy)]
struct GuardNumbers {
    max_in_flight: usize,
    request_timeout: Duration,
}

/// `router` behind the request guards of `settings` (timeout, in-flight cap with shedding,
/// per-token rate limit, body limit); the connection guards are [`serve_rest_with`]'s.
pub fn guard_rest_router(router: Router, settings: &ServeSettings) -> Router {
    let numbers = GuardNumbers {
        max_in_flight: settings.max_in_flight,
        request_timeout: settings.request_timeout,
    };
    let guards = tower::ServiceBuilder::new()
        .layer(HandleErrorLayer::new(move |error: BoxError| async move {
            rest_guard_response(error, &numbers)
        }))
        .load_shed()
        .layer(tower::limit::GlobalConcurrencyLimitLayer::new(
            settings.max_in_flight,
        ))
        .layer(TokenRateLimitLayer::new(settings.token_rate))
        .timeout(settings.request_timeout)
        .layer(tower_http::limit::RequestBodyLimitLayer::new(
            settings.max_request_bytes,
        ))
        .layer(DefaultBodyLimit::max(settings.max_request_bytes));
    router.layer(guards).layer(axum::middleware::map_response(
        crate::body::json_payload_too_large,
    ))
}

/// Serves `router` on `listener` behind every guard of `settings` until `shutdown` is
/// triggered; then stops accepting, lets requests in flight finish for up to
/// `settings.shutdown_grace` (open event streams are cut when it ends), and returns.
pub async fn serve_rest_with(
    router: Router,
    listener: TcpListener,
    settings: &ServeSettings,
    shutdown: &Shutdown,
) -> std::io::Result<()> {
    let router = guard_rest_router(router, settings);
    let cap = ConnectionCap::new(settings.max_connections);
    let graceful = GracefulShutdown::new();
    let mut http1 = hyper::server::conn::http1::Builder::new();
    http1
        .timer(TokioTimer::new())
        .header_read_timeout(settings.header_read_timeout)
        .keep_alive(true);
    let mut incoming = Box::pin(cap.incoming(listener));
    let stop = shutdown.wait();
    tokio::pin!(stop);
    loop {
        let stream = tokio::select! {
            next = incoming.next() => match next {
                Some(Ok(stream)) => stream,
                // Logged by the stream, which paused.
                Some(Err(_)) => continue,
                None => break,
            },
            () = &mut stop => break,
        };
        let Ok(peer) = stream.peer_addr() else {
            continue;
        };
        let service =
            router
                .clone()
                .map_request(move |mut request: http::Request<hyper::body::Incoming>| {
                    request.extensions_mut().insert(ConnectInfo(peer));
                    request.map(axum::body::Body::new)
                });
        let connection =
            http1.serve_connection(TokioIo::new(stream), TowerToHyperService::new(service));
        let connection = graceful.watch(connection);
        tokio::spawn(async move {
            if let Err(e) = connection.await {
                tracing::debug!(error = %e, %peer, "an HTTP connection ended with an error");
            }
        });
    }
    // Dropping the stream closes the listener.
    drop(incoming);
    tokio::select! {
        () = graceful.shutdown() => {}
        () = tokio::time::sleep(settings.shutdown_grace) => {
            tracing::warn!(grace = ?settings.shutdown_grace, "HTTP requests still open when the shutdown grace ended");
        }
    }
    Ok(())
}

/// Serves `rest` (an axum router) in a background task on a freshly bound `127.0.0.1` port 0
/// until the runtime stops (a failure is logged); returns the bound address.
pub async fn spawn_rest_on_loopback(rest: Router) -> std::io::Result<SocketAddr> {
    spawn_rest_on_loopback_with(rest, ServeSettings::api()).await
}

/// As [`spawn_rest_on_loopback`], with `settings`.
pub async fn spawn_rest_on_loopback_with(
    rest: Router,
    settings: ServeSettings,
) -> std::io::Result<SocketAddr> {
    let listener = TcpListener::bind("127.0.0.1:0").await?;
    let addr = listener.local_addr()?;
    tokio::spawn(async move {
        let never = Shutdown::new();
        if let Err(e) = serve_rest_with(rest, listener, &settings, &never).await {
            tracing::error!(error = %e, %addr, "a loopback REST server failed");
        }
    });
    Ok(addr)
}

/// Serves `grpc` (a tonic router) and `rest` (an axum router) each on its own loopback port 0
/// ([`tpmddn_proto::server::spawn_on_loopback`], [`spawn_rest_on_loopback`]); returns the gRPC
/// address and the REST address (what the end-to-end tests of the episodes API and the
/// leaderboard need).
pub async fn spawn_api_on_loopback(
    grpc: tonic::transport::server::Router,
    rest: Router,
) -> std::io::Result<(SocketAddr, SocketAddr)> {
    let grpc_addr = tpmddn_proto::server::spawn_on_loopback(grpc).await?;
    let rest_addr = spawn_rest_on_loopback(rest).await?;
    Ok((grpc_addr, rest_addr))
}
