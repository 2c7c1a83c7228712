//! Serving the REST (axum) and gRPC (tonic) routers of an API.

use std::future::Future;
use std::net::SocketAddr;

use axum::Router;
use tokio::net::TcpListener;

/// Serves `router` on `listener` until `shutdown` completes. Bind the listener first (port 0
/// in tests) and read its address before calling this.
pub async fn serve_rest(
    router: Router,
    listener: TcpListener,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> std::io::Result<()> {
    axum::serve(listener, router)
        .with_graceful_shutdown(shutdown)
        .await
}

/// Serves `rest` (an axum router) in a background task on a freshly bound `127.0.0.1` port 0
/// until the runtime stops (a failure is logged); returns the bound address.
pub async fn spawn_rest_on_loopback(rest: Router) -> std::io::Result<SocketAddr> {
    let listener = TcpListener::bind("127.0.0.1:0").await?;
    let addr = listener.local_addr()?;
    tokio::spawn(async move {
        if let Err(e) = serve_rest(rest, listener, std::future::pending()).await {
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
