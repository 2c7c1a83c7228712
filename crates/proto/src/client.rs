//! Client-side plumbing shared by every gRPC client of the contract.

use std::time::Duration;

use tonic::transport::Endpoint;
use tpmddn_core::CoreError;

use crate::{CONNECTION_WINDOW_BYTES, MAX_FRAME_BYTES, STREAM_WINDOW_BYTES};

/// How long a client waits for the TCP connection to a server.
pub const CONNECT_TIMEOUT: Duration = Duration::from_secs(10);

/// A tonic endpoint for `endpoint` with this crate's HTTP/2 settings (flow-control windows,
/// [`CONNECT_TIMEOUT`], TCP_NODELAY); a bare `host:port` gets the `http://` scheme. A
/// malformed endpoint is `InvalidArgument`.
pub fn grpc_endpoint(endpoint: &str) -> Result<Endpoint, CoreError> {
    let uri = if endpoint.contains("://") {
        endpoint.to_string()
    } else {
        format!("http://{endpoint}")
    };
    let endpoint = Endpoint::from_shared(uri).map_err(|e| {
        CoreError::invalid_argument(format!("endpoint {endpoint:?} is not a valid URI: {e}"))
    })?;
    Ok(endpoint
        .connect_timeout(CONNECT_TIMEOUT)
        .tcp_nodelay(true)
        .initial_stream_window_size(STREAM_WINDOW_BYTES)
        .initial_connection_window_size(CONNECTION_WINDOW_BYTES)
        .max_frame_size(MAX_FRAME_BYTES))
}
