//! Serving: a tonic server with this crate's settings, routers that add gRPC health
//! (`grpc.health.v1.Health`) and reflection (`grpc.reflection.v1` and `v1alpha`, so `grpcurl`
//! works without proto files), and [`serve_simulator`].

use std::future::Future;
use std::sync::Arc;

use tokio::net::TcpListener;
use tonic::service::Routes;
use tonic::transport::Server;
use tonic::transport::server::{Router, TcpIncoming};
use tonic_health::ServingStatus;
use tonic_health::server::HealthReporter;
use tpmddn_core::ports::Simulator;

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

/// A tonic server builder with this crate's HTTP/2 settings (larger flow-control windows for
/// panoramas, TCP_NODELAY). Message size limits are per service: use the crate's service
/// constructors ([`simulator_service`]) which set [`MAX_MESSAGE_BYTES`].
pub fn grpc_server() -> Server {
    Server::builder()
        .tcp_nodelay(true)
        .initial_stream_window_size(STREAM_WINDOW_BYTES)
        .initial_connection_window_size(CONNECTION_WINDOW_BYTES)
        .max_frame_size(MAX_FRAME_BYTES)
}

/// A router serving `routes` (the application services, built with their message limits) plus
/// gRPC health, reporting SERVING for the overall server (`""`) and for each name in
/// `serving` (fully-qualified service names such as [`SIMULATOR_SERVICE_NAME`]), plus gRPC
/// reflection v1 and v1alpha over the `tpmddn.v1` descriptors and the health service's.
///
/// Returns the health reporter too, so the caller can report NOT_SERVING when shutting down.
pub async fn grpc_router(
    routes: Routes,
    serving: &[&str],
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
    Ok((grpc_server().add_routes(routes), reporter))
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
pub async fn serve_router(
    router: Router,
    listener: TcpListener,
    shutdown: impl Future<Output = ()>,
) -> Result<(), ServeError> {
    let incoming = TcpIncoming::from(listener).with_nodelay(Some(true));
    router
        .serve_with_incoming_shutdown(incoming, shutdown)
        .await?;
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
