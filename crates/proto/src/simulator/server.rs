//! The server adapter: [`SimulatorGrpc`] on one listener, the tonic services of a session
//! table, and the handlers of every RPC.

use std::sync::Arc;

use async_trait::async_trait;
use tonic::metadata::MetadataMap;
use tonic::{Request, Response, Status};
use tpmddn_core::ports::Simulator;
use tpmddn_core::scene::SessionSpec;
use tpmddn_core::{AgentPose, CoreError};
use tracing::Instrument;

use super::{Caller, Listener, SESSION_TOKEN_METADATA, SessionLimits, SimulatorSessions};
use crate::MAX_MESSAGE_BYTES;
use crate::convert::action_from_wire;
use crate::status::server_status;
use crate::v1 as pb;
use crate::v1::simulator_server::SimulatorServer;

/// The gRPC server adapter of a [`Simulator`] on one listener: each handler admits the call
/// through the shared [`SimulatorSessions`] (the session token, the caller's cap; on a
/// [`Listener::Agent`], no ground truth), converts the request (`TryFrom`), calls the port and
/// converts the answer (`From`), inside a `tracing` span named after the RPC that carries the
/// session id.
#[derive(Debug)]
pub struct SimulatorGrpc<S: ?Sized> {
    sessions: SimulatorSessions<S>,
    listener: Listener,
}

impl<S: ?Sized> Clone for SimulatorGrpc<S> {
    fn clone(&self) -> Self {
        SimulatorGrpc {
            sessions: self.sessions.clone(),
            listener: self.listener,
        }
    }
}

impl<S> SimulatorGrpc<S>
where
    S: Simulator + ?Sized + 'static,
{
    /// A trusted adapter (every call, ground truth included) serving `simulator` with a session
    /// table of its own and the default [`SessionLimits`].
    pub fn new(simulator: Arc<S>) -> Self {
        Self::with_sessions(
            SimulatorSessions::new(simulator, SessionLimits::default()),
            Listener::Trusted,
        )
    }

    /// An adapter for `listener` over the session table `sessions` (shared with the server's
    /// other listeners).
    pub fn with_sessions(sessions: SimulatorSessions<S>, listener: Listener) -> Self {
        SimulatorGrpc { sessions, listener }
    }

    /// The simulator served.
    pub fn simulator(&self) -> &Arc<S> {
        self.sessions.simulator()
    }

    /// The session table.
    pub fn sessions(&self) -> &SimulatorSessions<S> {
        &self.sessions
    }

    /// Which calls this adapter serves.
    pub fn listener(&self) -> Listener {
        self.listener
    }

    /// `PermissionDenied` for ground truth asked of an agent-facing listener.
    fn ground_truth_allowed(&self, rpc: &str) -> Result<(), Status> {
        match self.listener {
            Listener::Trusted => Ok(()),
            Listener::Agent => Err(fail(CoreError::permission_denied(format!(
                "{rpc} exposes the scene's ground truth: it is served only on the simulator's \
                 trusted listener (`tpmddn serve simulator --trusted-listen`), not on this one"
            )))),
        }
    }
}

impl<S> SimulatorSessions<S>
where
    S: Simulator + ?Sized + 'static,
{
    /// The tonic service of this table on `listener`, with [`MAX_MESSAGE_BYTES`] decode and
    /// encode limits, ready for `Server::add_service` or [`crate::grpc_router`].
    pub fn service(&self, listener: Listener) -> SimulatorServer<SimulatorGrpc<S>> {
        SimulatorServer::new(SimulatorGrpc::with_sessions(self.clone(), listener))
            .max_decoding_message_size(MAX_MESSAGE_BYTES)
            .max_encoding_message_size(MAX_MESSAGE_BYTES)
    }
}

/// The trusted tonic service of `simulator` (every call, ground truth included) with a session
/// table of its own and the default [`SessionLimits`], with [`MAX_MESSAGE_BYTES`] decode and
/// encode limits: for servers whose callers are all trusted (the loopback wiring of the bench,
/// tests). A server facing agents builds one [`SimulatorSessions`] and serves
/// [`Listener::Agent`] and [`Listener::Trusted`] from it on separate addresses.
pub fn simulator_service<S>(simulator: Arc<S>) -> SimulatorServer<SimulatorGrpc<S>>
where
    S: Simulator + ?Sized + 'static,
{
    SimulatorSessions::new(simulator, SessionLimits::default()).service(Listener::Trusted)
}

/// The span of one simulator RPC.
fn rpc_span(rpc: &'static str, session_id: &str) -> tracing::Span {
    tracing::info_span!("grpc", service = "tpmddn.v1.Simulator", rpc, session_id)
}

/// Maps a domain failure to the status returned (logging server faults once).
fn fail(error: CoreError) -> Status {
    server_status(&error)
}

/// The session token a request carries, if any (a value that is not ASCII counts as a wrong
/// token: it can match none).
fn session_token(metadata: &MetadataMap) -> Option<String> {
    metadata
        .get(SESSION_TOKEN_METADATA)
        .map(|v| v.to_str().map(str::to_string).unwrap_or_default())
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
            let caller = Caller::of(request.metadata(), request.remote_addr()).map_err(fail)?;
            let spec = SessionSpec::try_from(request.into_inner()).map_err(fail)?;
            let (info, token) = self.sessions.create(caller, spec).await.map_err(fail)?;
            tracing::Span::current().record("session_id", info.session_id.as_str());
            let mut info = pb::SessionInfo::from(info);
            info.session_token = token;
            Ok(Response::new(info))
        }
        .instrument(span)
        .await
    }

    async fn reset(
        &self,
        request: Request<pb::ResetRequest>,
    ) -> Result<Response<pb::SessionInfo>, Status> {
        let token = session_token(request.metadata());
        let request = request.into_inner();
        let span = rpc_span("Reset", &request.session_id);
        async move {
            let _lease = self
                .sessions
                .lease(&request.session_id, token.as_deref())
                .await
                .map_err(fail)?;
            let start = request.start_pose.map(AgentPose::from);
            let info = self
                .simulator()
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
        let token = session_token(request.metadata());
        let request = request.into_inner();
        let span = rpc_span("Step", &request.session_id);
        async move {
            let _lease = self
                .sessions
                .lease(&request.session_id, token.as_deref())
                .await
                .map_err(fail)?;
            let action = action_from_wire(request.action, "action").map_err(fail)?;
            let outcome = self
                .simulator()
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
        let token = session_token(request.metadata());
        let request = request.into_inner();
        let span = rpc_span("Observe", &request.session_id);
        async move {
            let _lease = self
                .sessions
                .lease(&request.session_id, token.as_deref())
                .await
                .map_err(fail)?;
            let frame = self
                .simulator()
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
        let token = session_token(request.metadata());
        let request = request.into_inner();
        let span = rpc_span("Panorama", &request.session_id);
        async move {
            let _lease = self
                .sessions
                .lease(&request.session_id, token.as_deref())
                .await
                .map_err(fail)?;
            let frames = self
                .simulator()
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
        let token = session_token(request.metadata());
        let request = request.into_inner();
        let span = rpc_span("GetSceneInfo", &request.session_id);
        async move {
            self.ground_truth_allowed("GetSceneInfo")?;
            let _lease = self
                .sessions
                .lease(&request.session_id, token.as_deref())
                .await
                .map_err(fail)?;
            let info = self
                .simulator()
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
        let token = session_token(request.metadata());
        let request = request.into_inner();
        let span = rpc_span("GeodesicDistance", &request.session_id);
        async move {
            self.ground_truth_allowed("GeodesicDistance")?;
            let _lease = self
                .sessions
                .lease(&request.session_id, token.as_deref())
                .await
                .map_err(fail)?;
            let from = request.from.ok_or_else(|| {
                fail(CoreError::invalid_argument("from: is required but missing"))
            })?;
            let to = request
                .to
                .ok_or_else(|| fail(CoreError::invalid_argument("to: is required but missing")))?;
            let distance_m = self
                .simulator()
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
        let token = session_token(request.metadata());
        let request = request.into_inner();
        let span = rpc_span("CloseSession", &request.session_id);
        async move {
            let lease = self
                .sessions
                .lease(&request.session_id, token.as_deref())
                .await
                .map_err(fail)?;
            self.sessions.close(lease).await.map_err(fail)?;
            Ok(Response::new(pb::CloseSessionResponse {}))
        }
        .instrument(span)
        .await
    }
}
