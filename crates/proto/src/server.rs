//! Serving: a tonic server with this crate's settings, routers that add gRPC health
//! (`grpc.health.v1.Health`) and reflection (`grpc.reflection.v1` and `v1alpha`, so `grpcurl`
//! works without proto files) behind the guards of [`crate::serving`], and
//! [`serve_simulator`]. The functions without `_with` use [`ServeSettings::default`].

use std::future::Future;
use std::sync::Arc;

use tokio::net::TcpListener;
use tonic::service::Routes;
use tonic::transport::Server;
use tonic::transport::server::Router;
use tonic_health::ServingStatus;
use tonic_health::server::HealthReporter;
use tpmddn_core::ports::Simulator;

use crate::serving::connections::ConnectionCap;
use crate::serving::{ServeSettings, Shutdown, guard_grpc_routes};
use crate::simulator::simulator_service;
use crate::{
    CONNECTION_WINDOW_BYTES, FILE_DESCRIPTOR_SET, MAX_FRAME_BYTES, MAX_MESSAGE_BYTES,
    SIMULATOR_SERVICE_NAME, STREAM_WINDOW_BYTES,
};

/// Why a server could not be built or stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// The reflection service rejected the file descriptor sets.
    #[error("building the gRPC reflection service: {0}")]
    Reflection(#[from] tonic_reflection::server::Error),
    /// The transport failed while serving.
    #[error("gRPC server: {0}")]
    Transport(#[from] tonic::transport::Error),
}

/// A tonic server builder with this crate's HTTP/2 settings and `settings`' request timeout
/// (a caller's shorter `grpc-timeout` wins; an expired call ends `CANCELLED`, as tonic
/// answers), with HTTP/2 keep-alive pings that close connections whose peer is gone, and
/// TCP keep-alive. Message size limits are per service: use the crate's service constructors
/// ([`simulator_service`]), which decode at most [`MAX_MESSAGE_BYTES`]; the guards of
/// [`grpc_router_with`] refuse smaller `settings.max_request_bytes`.
pub fn grpc_server_with(settings: &ServeSettings) -> Server {
    Server::builder()
        .tcp_nodelay(true)
        .initial_stream_window_size(STREAM_WINDOW_BYTES)
        .initial_connection_window_size(CONNECTION_WINDOW_BYTES)
        .max_frame_size(MAX_FRAME_BYTES)
        .timeout(settings.request_timeout)
        .http2_keepalive_interval(Some(HTTP2_KEEPALIVE_INTERVAL))
        .http2_keepalive_timeout(Some(HTTP2_KEEPALIVE_TIMEOUT))
        .tcp_keepalive(Some(HTTP2_KEEPALIVE_INTERVAL))
}

/// How often a server pings an HTTP/2 connection's peer.
const HTTP2_KEEPALIVE_INTERVAL: std::time::Duration = std::time::Duration::from_secs(30);

/// How long a server waits for the answer to a ping before closing the connection.
const HTTP2_KEEPALIVE_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(10);

/// A router serving `routes` (the application services, built with their message limits) plus
/// gRPC health, reporting SERVING for the overall server (`""`) and for each name in
/// `serving` (fully-qualified service names such as [`SIMULATOR_SERVICE_NAME`]), plus gRPC
/// reflection v1 and v1alpha over the `tpmddn.v1` descriptors and the health service's.
///
/// Returns the health reporter too, so the caller can report NOT_SERVING when shutting down.
/// With the default [`ServeSettings`]: see [`grpc_router_with`].
pub async fn grpc_router(
    routes: Routes,
    serving: &[&str],
) -> Result<(Router, HealthReporter), ServeError> {
    grpc_router_with(routes, serving, &ServeSettings::default()).await
}

/// As [`grpc_router`], every service (health and reflection too) behind the guards of
/// `settings` ([`guard_grpc_routes`]) on a server of [`grpc_server_with`].
pub async fn grpc_router_with(
    routes: Routes,
    serving: &[&str],
    settings: &ServeSettings,
) -> Result<(Router, HealthReporter), ServeError> {
    let (reporter, health) = tonic_health::server::health_reporter();
    for name in serving {
        reporter
            .set_service_status(*name, ServingStatus::Serving)
            .await;
    }
    let health = health
        .max_decoding_message_size(MAX_MESSAGE_BYTES)
        .max_encoding_message_size(MAX_MESSAGE_BYTES);
    let reflection_v1 = reflection_builder()
        .build_v1()?
        .max_decoding_message_size(MAX_MESSAGE_BYTES)
        .max_encoding_message_size(MAX_MESSAGE_BYTES);
    let reflection_v1alpha = reflection_builder()
        .build_v1alpha()?
        .max_decoding_message_size(MAX_MESSAGE_BYTES)
        .max_encoding_message_size(MAX_MESSAGE_BYTES);
    let routes = routes
        .add_service(health)
        .add_service(reflection_v1)
        .add_service(reflection_v1alpha);
    let routes = guard_grpc_routes(routes, settings);
    Ok((grpc_server_with(settings).add_routes(routes), reporter))
}

/// The reflection builder over the `tpmddn.v1` and health descriptor sets.
fn reflection_builder() -> tonic_reflection::server::Builder<'static> {
    tonic_reflection::server::Builder::configure()
        .register_encoded_file_descriptor_set(FILE_DESCRIPTOR_SET)
        .register_encoded_file_descriptor_set(tonic_health::pb::FILE_DESCRIPTOR_SET)
}

/// A router serving `simulator` as `tpmddn.v1.Simulator`, with health (SERVING) and
/// reflection.
pub async fn simulator_router<S>(simulator: Arc<S>) -> Result<(Router, HealthReporter), ServeError>
where
    S: Simulator + ?Sized + 'static,
{
    grpc_router(
        Routes::new(simulator_service(simulator)),
        &[SIMULATOR_SERVICE_NAME],
    )
    .await
}

/// Serves `router` on `listener` until `shutdown` completes, then drains open connections.
/// Bind the listener first (port 0 in tests) and read its address before calling this.
/// Connections are capped at the default [`ServeSettings::max_connections`].
pub async fn serve_router(
    router: Router,
    listener: TcpListener,
    shutdown: impl Future<Output = ()>,
) -> Result<(), ServeError> {
    let cap = ConnectionCap::new(ServeSettings::default().max_connections);
    router
        .serve_with_incoming_shutdown(cap.incoming(listener), shutdown)
        .await?;
    Ok(())
}

/// Serves `router` on `listener`, at most `settings.max_connections` connections at once,
/// until `shutdown` is triggered; then stops accepting, lets calls in flight finish for up to
/// `settings.shutdown_grace`, and returns (open streams are cut when the grace ends).
pub async fn serve_router_with(
    router: Router,
    listener: TcpListener,
    settings: &ServeSettings,
    shutdown: &Shutdown,
) -> Result<(), ServeError> {
    let cap = ConnectionCap::new(settings.max_connections);
    let serving = router.serve_with_incoming_shutdown(cap.incoming(listener), shutdown.wait());
    let grace = settings.shutdown_grace;
    let deadline = {
        let stopped = shutdown.wait();
        async move {
            stopped.await;
            tokio::time::sleep(grace).await;
        }
    };
    tokio::select! {
        served = serving => served?,
        () = deadline => tracing::warn!(?grace, "calls still open when the shutdown grace ended"),
    }
    Ok(())
}

/// Serves `router` in a background task on a freshly bound `127.0.0.1` port 0 until the
/// runtime stops (a failure is logged, not returned); returns the bound address. For tests and
/// for the gRPC wiring on one machine.
pub async fn spawn_on_loopback(router: Router) -> std::io::Result<std::net::SocketAddr> {
    let listener = TcpListener::bind("127.0.0.1:0").await?;
    let addr = listener.local_addr()?;
    tokio::spawn(async move {
        if let Err(e) = serve_router(router, listener, std::future::pending()).await {
            tracing::error!(error = %e, %addr, "a loopback gRPC server failed");
        }
    });
    Ok(addr)
}

/// Serves `simulator` (with health and reflection) on `listener` until `shutdown` completes.
pub async fn serve_simulator<S>(
    simulator: Arc<S>,
    listener: TcpListener,
    shutdown: impl Future<Output = ()>,
) -> Result<(), ServeError>
where
    S: Simulator + ?Sized + 'static,
{
    let (router, _health) = simulator_router(simulator).await?;
    serve_router(router, listener, shutdown).await
}
