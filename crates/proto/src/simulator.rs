//! The simulator over gRPC: [`SimulatorGrpc`] serves any [`Simulator`] port, and
//! [`SimulatorClient`] implements the port against a remote server.

use std::sync::Arc;

use async_trait::async_trait;
use tonic::transport::Channel;
use tonic::{Request, Response, Status};
use tpmddn_core::ports::Simulator;
use tpmddn_core::scene::{SceneInfo, SessionInfo, SessionSpec, StepOutcome};
use tpmddn_core::{Action, AgentPose, CoreError, ErrorKind, Frame, Panorama};
use tracing::Instrument;

use crate::MAX_MESSAGE_BYTES;
use crate::client::grpc_endpoint;
use crate::convert::{action_from_wire, action_to_wire, frame_from_wire, frames_from_wire};
use crate::status::{error_from_status, server_status};
use crate::v1 as pb;
use crate::v1::simulator_server::SimulatorServer;

/// The gRPC server adapter of a [`Simulator`]: each handler converts the request
/// (`TryFrom`), calls the port and converts the answer (`From`), inside a `tracing` span named
/// after the RPC that carries the session id.
#[derive(Debug)]
pub struct SimulatorGrpc<S: ?Sized> {
    inner: Arc<S>,
}

impl<S: ?Sized> Clone for SimulatorGrpc<S> {
    fn clone(&self) -> Self {
        SimulatorGrpc {
            inner: Arc::clone(&self.inner),
        }
    }
}

impl<S: ?Sized> SimulatorGrpc<S> {
    /// An adapter serving `simulator`.
    pub fn new(simulator: Arc<S>) -> Self {
        SimulatorGrpc { inner: simulator }
    }

    /// The simulator served.
    pub fn simulator(&self) -> &Arc<S> {
        &self.inner
    }
}

/// The tonic service of `simulator`, with [`MAX_MESSAGE_BYTES`] decode and encode limits, ready
/// for `Server::add_service` or [`crate::grpc_router`].
pub fn simulator_service<S>(simulator: Arc<S>) -> SimulatorServer<SimulatorGrpc<S>>
where
    S: Simulator + ?Sized + 'static,
{
    SimulatorServer::new(SimulatorGrpc::new(simulator))
        .max_decoding_message_size(MAX_MESSAGE_BYTES)
        .max_encoding_message_size(MAX_MESSAGE_BYTES)
}

/// The span of one simulator RPC.
fn rpc_span(rpc: &'static str, session_id: &str) -> tracing::Span {
    tracing::info_span!("grpc", service = "tpmddn.v1.Simulator", rpc, session_id)
}

/// Maps a domain failure to the status returned (logging server faults once).
fn fail(error: CoreError) -> Status {
    server_status(&error)
}

#[async_trait]
impl<S> pb::simulator_server::Simulator for SimulatorGrpc<S>
where
    S: Simulator + ?Sized + 'static,
{
    async fn create_session(
        &self,
        request: Request<pb::CreateSessionRequest>,
    ) -> Result<Response<pb::SessionInfo>, Status> {
        let span = tracing::info_span!(
            "grpc",
            service = "tpmddn.v1.Simulator",
            rpc = "CreateSession",
            session_id = tracing::field::Empty
        );
        async move {
            let spec = SessionSpec::try_from(request.into_inner()).map_err(fail)?;
            let info = self.inner.create_session(spec).await.map_err(fail)?;
            tracing::Span::current().record("session_id", info.session_id.as_str());
            Ok(Response::new(info.into()))
        }
        .instrument(span)
        .await
    }

    async fn reset(
        &self,
        request: Request<pb::ResetRequest>,
    ) -> Result<Response<pb::SessionInfo>, Status> {
        let request = request.into_inner();
        let span = rpc_span("Reset", &request.session_id);
        async move {
            let start = request.start_pose.map(AgentPose::from);
            let info = self
                .inner
                .reset(&request.session_id, start)
                .await
                .map_err(fail)?;
            Ok(Response::new(info.into()))
        }
        .instrument(span)
        .await
    }

    async fn step(
        &self,
        request: Request<pb::StepRequest>,
    ) -> Result<Response<pb::StepOutcome>, Status> {
        let request = request.into_inner();
        let span = rpc_span("Step", &request.session_id);
        async move {
            let action = action_from_wire(request.action, "action").map_err(fail)?;
            let outcome = self
                .inner
                .step(&request.session_id, action)
                .await
                .map_err(fail)?;
            Ok(Response::new(outcome.into()))
        }
        .instrument(span)
        .await
    }

    async fn observe(
        &self,
        request: Request<pb::ObserveRequest>,
    ) -> Result<Response<pb::Frame>, Status> {
        let request = request.into_inner();
        let span = rpc_span("Observe", &request.session_id);
        async move {
            let frame = self
                .inner
                .observe(&request.session_id)
                .await
                .map_err(fail)?;
            Ok(Response::new(frame.into()))
        }
        .instrument(span)
        .await
    }

    async fn panorama(
        &self,
        request: Request<pb::PanoramaRequest>,
    ) -> Result<Response<pb::PanoramaResponse>, Status> {
        let request = request.into_inner();
        let span = rpc_span("Panorama", &request.session_id);
        async move {
            let frames = self
                .inner
                .panorama(&request.session_id)
                .await
                .map_err(fail)?;
            Ok(Response::new(frames.into()))
        }
        .instrument(span)
        .await
    }

    async fn get_scene_info(
        &self,
        request: Request<pb::GetSceneInfoRequest>,
    ) -> Result<Response<pb::SceneInfo>, Status> {
        let request = request.into_inner();
        let span = rpc_span("GetSceneInfo", &request.session_id);
        async move {
            let info = self
                .inner
                .scene_info(&request.session_id)
                .await
                .map_err(fail)?;
            Ok(Response::new(info.into()))
        }
        .instrument(span)
        .await
    }

    async fn geodesic_distance(
        &self,
        request: Request<pb::GeodesicDistanceRequest>,
    ) -> Result<Response<pb::GeodesicDistanceResponse>, Status> {
        let request = request.into_inner();
        let span = rpc_span("GeodesicDistance", &request.session_id);
        async move {
            let from = request.from.ok_or_else(|| {
                fail(CoreError::invalid_argument("from: is required but missing"))
            })?;
            let to = request
                .to
                .ok_or_else(|| fail(CoreError::invalid_argument("to: is required but missing")))?;
            let distance_m = self
                .inner
                .geodesic_distance(&request.session_id, from.into(), to.into())
                .await
                .map_err(fail)?;
            Ok(Response::new(pb::GeodesicDistanceResponse { distance_m }))
        }
        .instrument(span)
        .await
    }

    async fn close_session(
        &self,
        request: Request<pb::CloseSessionRequest>,
    ) -> Result<Response<pb::CloseSessionResponse>, Status> {
        let request = request.into_inner();
        let span = rpc_span("CloseSession", &request.session_id);
        async move {
            self.inner
                .close_session(&request.session_id)
                .await
                .map_err(fail)?;
            Ok(Response::new(pb::CloseSessionResponse {}))
        }
        .instrument(span)
        .await
    }
}

/// A remote simulator: implements the [`Simulator`] port over a `tpmddn.v1.Simulator` gRPC
/// server, so callers run the same code in one process or across machines.
///
/// Clones share the underlying HTTP/2 connection. Errors of the server arrive as the
/// [`CoreError`] it raised (same kind, same message); a response that does not convert (a
/// server bug) is [`ErrorKind::Internal`].
#[derive(Debug, Clone)]
pub struct SimulatorClient {
    inner: pb::simulator_client::SimulatorClient<Channel>,
}

impl SimulatorClient {
    /// Connects to the server at `endpoint` (`http://host:port`; a bare `host:port` means
    /// `http://host:port`). A malformed endpoint is `InvalidArgument`; a server that cannot be
    /// reached is `Unavailable`.
    pub async fn connect(endpoint: &str) -> Result<Self, CoreError> {
        let channel = grpc_endpoint(endpoint)?.connect().await.map_err(|e| {
            CoreError::unavailable(format!("cannot connect to simulator at {endpoint}: {e}"))
        })?;
        Ok(Self::from_channel(channel))
    }

    /// A client that connects on first use (and reconnects after failures): for callers that
    /// start before the simulator is up. A malformed endpoint is `InvalidArgument`; an
    /// unreachable server shows as `Unavailable` on each call until it is reachable.
    pub fn connect_lazy(endpoint: &str) -> Result<Self, CoreError> {
        Ok(Self::from_channel(grpc_endpoint(endpoint)?.connect_lazy()))
    }

    /// A client over an existing channel (shared with other clients, or lazily connected).
    pub fn from_channel(channel: Channel) -> Self {
        SimulatorClient {
            inner: pb::simulator_client::SimulatorClient::new(channel)
                .max_decoding_message_size(MAX_MESSAGE_BYTES)
                .max_encoding_message_size(MAX_MESSAGE_BYTES),
        }
    }

    /// A fresh handle on the generated client (they take `&mut self`; clones share the channel).
    fn client(&self) -> pb::simulator_client::SimulatorClient<Channel> {
        self.inner.clone()
    }

    /// The panorama's frames as they came over the wire.
    async fn wire_panorama(&self, session_id: &str) -> Result<Vec<pb::Frame>, CoreError> {
        let response = self
            .client()
            .panorama(pb::PanoramaRequest {
                session_id: session_id.to_string(),
            })
            .await
            .map_err(call_error)?;
        Ok(response.into_inner().frames)
    }
}

/// A `Panorama` response's frames, decoded and validated.
fn panorama_from_wire(frames: Vec<pb::Frame>) -> Result<Vec<Frame>, CoreError> {
    frames_from_wire(frames, "frames").map_err(|e| bad_response("Panorama", e))
}

/// The error of a server response that does not convert to the domain (a server bug).
fn bad_response(rpc: &str, error: CoreError) -> CoreError {
    CoreError::new(
        ErrorKind::Internal,
        format!("malformed Simulator/{rpc} response: {}", error.message),
    )
}

/// The domain error of a failed call.
fn call_error(status: Status) -> CoreError {
    error_from_status(&status)
}

#[async_trait]
impl Simulator for SimulatorClient {
    async fn create_session(&self, spec: SessionSpec) -> Result<SessionInfo, CoreError> {
        let response = self
            .client()
            .create_session(pb::CreateSessionRequest::from(spec))
            .await
            .map_err(call_error)?;
        SessionInfo::try_from(response.into_inner()).map_err(|e| bad_response("CreateSession", e))
    }

    async fn reset(
        &self,
        session_id: &str,
        start_pose: Option<AgentPose>,
    ) -> Result<SessionInfo, CoreError> {
        let response = self
            .client()
            .reset(pb::ResetRequest {
                session_id: session_id.to_string(),
                start_pose: start_pose.map(Into::into),
            })
            .await
            .map_err(call_error)?;
        SessionInfo::try_from(response.into_inner()).map_err(|e| bad_response("Reset", e))
    }

    async fn step(&self, session_id: &str, action: Action) -> Result<StepOutcome, CoreError> {
        let response = self
            .client()
            .step(pb::StepRequest {
                session_id: session_id.to_string(),
                action: action_to_wire(action),
            })
            .await
            .map_err(call_error)?;
        StepOutcome::try_from(response.into_inner()).map_err(|e| bad_response("Step", e))
    }

    async fn observe(&self, session_id: &str) -> Result<Frame, CoreError> {
        let response = self
            .client()
            .observe(pb::ObserveRequest {
                session_id: session_id.to_string(),
            })
            .await
            .map_err(call_error)?;
        frame_from_wire(response.into_inner(), "frame").map_err(|e| bad_response("Observe", e))
    }

    async fn panorama(&self, session_id: &str) -> Result<Vec<Frame>, CoreError> {
        panorama_from_wire(self.wire_panorama(session_id).await?)
    }

    /// The panorama as it came over the wire (`Vec<pb::Frame>`, the `Bytes` views of the
    /// received message), decoded and validated only when its frames are asked for; a
    /// [`crate::mapping::MappingClient`] passes it on as it is.
    async fn panorama_to_relay(&self, session_id: &str) -> Result<Panorama, CoreError> {
        Ok(Panorama::from_wire(
            self.wire_panorama(session_id).await?,
            |frames: &Vec<pb::Frame>| panorama_from_wire(frames.clone()),
        ))
    }

    async fn scene_info(&self, session_id: &str) -> Result<SceneInfo, CoreError> {
        let response = self
            .client()
            .get_scene_info(pb::GetSceneInfoRequest {
                session_id: session_id.to_string(),
            })
            .await
            .map_err(call_error)?;
        SceneInfo::try_from(response.into_inner()).map_err(|e| bad_response("GetSceneInfo", e))
    }

    async fn geodesic_distance(
        &self,
        session_id: &str,
        from_xz: [f64; 2],
        to_xz: [f64; 2],
    ) -> Result<Option<f64>, CoreError> {
        let response = self
            .client()
            .geodesic_distance(pb::GeodesicDistanceRequest {
                session_id: session_id.to_string(),
                from: Some(from_xz.into()),
                to: Some(to_xz.into()),
            })
            .await
            .map_err(call_error)?;
        Ok(response.into_inner().distance_m)
    }

    async fn close_session(&self, session_id: &str) -> Result<(), CoreError> {
        self.client()
            .close_session(pb::CloseSessionRequest {
                session_id: session_id.to_string(),
            })
            .await
            .map_err(call_error)?;
        Ok(())
    }
}
