//! The simulator over gRPC: [`SimulatorGrpc`] serves any [`Simulator`] port behind a session
//! guard ([`SimulatorSessions`]: unguessable session tokens, a per-caller cap, idle expiry,
//! ground truth only on a trusted listener), and [`SimulatorClient`] implements the port
//! against a remote server, carrying each session's token for its caller.

mod sessions;

use std::collections::HashMap;
use std::sync::{Arc, Mutex};

use async_trait::async_trait;
use tonic::metadata::{AsciiMetadataValue, MetadataMap};
use tonic::transport::Channel;
use tonic::{Request, Response, Status};
use tpmddn_core::ports::Simulator;
use tpmddn_core::scene::{SceneInfo, SessionInfo, SessionSpec, StepOutcome};
use tpmddn_core::{Action, AgentPose, CoreError, ErrorKind, Frame, Panorama};
use tracing::Instrument;

pub use sessions::{
    AUTHORIZATION_METADATA, Caller, DEFAULT_MAX_SESSIONS_PER_CALLER, DEFAULT_SESSION_IDLE_TIMEOUT,
    Lease, Listener, MAX_BEARER_TOKEN_BYTES, MAX_SWEEP_PERIOD, MIN_SWEEP_PERIOD,
    SESSION_TOKEN_METADATA, SessionLimits, SimulatorSessions, format_duration,
};

use crate::MAX_MESSAGE_BYTES;
use crate::client::{CallPolicy, Safety, grpc_endpoint};
use crate::convert::{action_from_wire, action_to_wire, frame_from_wire, frames_from_wire};
use crate::status::{error_from_status, server_status};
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

/// A remote simulator: implements the [`Simulator`] port over a `tpmddn.v1.Simulator` gRPC
/// server, so callers run the same code in one process or across machines.
///
/// It keeps the token of every session it opened (from `CreateSession`) and sends it as
/// [`SESSION_TOKEN_METADATA`] on each later call of that session, so callers of the port never
/// see tokens; it forgets a token when its session is closed or answers `NotFound` (expired).
/// A session opened by another client is used after [`SimulatorClient::adopt_session`].
///
/// Clones share the underlying HTTP/2 connection, the tokens and the bearer token. Errors of
/// the server arrive as the [`CoreError`] it raised (same kind, same message); a response that
/// does not convert (a server bug) is [`ErrorKind::Internal`].
#[derive(Clone)]
pub struct SimulatorClient {
    inner: pb::simulator_client::SimulatorClient<Channel>,
    tokens: Arc<Mutex<HashMap<String, AsciiMetadataValue>>>,
    authorization: Option<AsciiMetadataValue>,
    calls: CallPolicy,
}

impl std::fmt::Debug for SimulatorClient {
    // Tokens are secrets: only their number is shown.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SimulatorClient")
            .field("sessions", &self.lock_tokens().len())
            .field("bearer_token", &self.authorization.is_some())
            .finish_non_exhaustive()
    }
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
            tokens: Arc::new(Mutex::new(HashMap::new())),
            authorization: None,
            calls: CallPolicy::default(),
        }
    }

    /// The same client sending `authorization: Bearer TOKEN` on every call, which names the
    /// caller whose sessions count against the server's per-caller cap. A token that is not
    /// visible ASCII is `InvalidArgument`. The clone keeps its own session tokens.
    pub fn with_bearer_token(mut self, token: &str) -> Result<Self, CoreError> {
        let value = AsciiMetadataValue::try_from(format!("Bearer {token}")).map_err(|_| {
            CoreError::invalid_argument("bearer token: must be visible ASCII without newlines")
        })?;
        self.authorization = Some(value);
        self.tokens = Arc::new(Mutex::new(HashMap::new()));
        Ok(self)
    }

    /// The token of `session_id`, if this client opened or adopted it and it is not closed.
    pub fn session_token(&self, session_id: &str) -> Option<String> {
        self.lock_tokens()
            .get(session_id)
            .and_then(|v| v.to_str().ok().map(str::to_string))
    }

    /// Uses `session_id` (opened by another client) with its `token` from now on. A token
    /// that is not visible ASCII is `InvalidArgument`.
    pub fn adopt_session(&self, session_id: &str, token: &str) -> Result<(), CoreError> {
        let value = AsciiMetadataValue::try_from(token).map_err(|_| {
            CoreError::invalid_argument("session_token: must be visible ASCII without newlines")
        })?;
        self.lock_tokens().insert(session_id.to_string(), value);
        Ok(())
    }

    fn lock_tokens(&self) -> std::sync::MutexGuard<'_, HashMap<String, AsciiMetadataValue>> {
        self.tokens.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The metadata of every call: the bearer token, if any, and the token of `session_id`,
    /// if one is given and known.
    fn metadata(&self, session_id: Option<&str>) -> MetadataMap {
        let mut metadata = MetadataMap::new();
        if let Some(value) = &self.authorization {
            metadata.insert(AUTHORIZATION_METADATA, value.clone());
        }
        if let Some(id) = session_id
            && let Some(token) = self.lock_tokens().get(id)
        {
            metadata.insert(SESSION_TOKEN_METADATA, token.clone());
        }
        metadata
    }

    /// Calls `rpc` on `session_id` (none for CreateSession) with the deadline and retries of
    /// [`CallPolicy`].
    async fn call<Req, Resp, F, Fut>(
        &self,
        rpc: &'static str,
        safety: Safety,
        session_id: Option<&str>,
        message: Req,
        call: F,
    ) -> Result<Resp, Status>
    where
        Req: Clone,
        F: FnMut(pb::simulator_client::SimulatorClient<Channel>, Request<Req>) -> Fut + Clone,
        Fut: std::future::Future<Output = Result<tonic::Response<Resp>, Status>>,
    {
        let metadata = self.metadata(session_id);
        self.calls
            .unary_with_metadata(rpc, safety, &self.inner, message, metadata, call)
            .await
            .map(tonic::Response::into_inner)
    }

    /// The domain error of a failed call on `session_id`; a session the server does not have
    /// (closed, expired) loses its token here.
    fn session_error(&self, session_id: &str, status: Status) -> CoreError {
        let error = call_error(status);
        if error.kind == ErrorKind::NotFound {
            self.lock_tokens().remove(session_id);
        }
        error
    }

    /// The panorama's frames as they came over the wire.
    async fn wire_panorama(&self, session_id: &str) -> Result<Vec<pb::Frame>, CoreError> {
        let message = pb::PanoramaRequest {
            session_id: session_id.to_string(),
        };
        let response = self
            .call(
                "Simulator/Panorama",
                Safety::Idempotent,
                Some(session_id),
                message,
                |mut c, r| async move { c.panorama(r).await },
            )
            .await
            .map_err(|s| self.session_error(session_id, s))?;
        Ok(response.frames)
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
            .call(
                "Simulator/CreateSession",
                Safety::UnsentOnly,
                None,
                pb::CreateSessionRequest::from(spec),
                |mut c, r| async move { c.create_session(r).await },
            )
            .await
            .map_err(call_error)?;
        let token = response.session_token.clone();
        let info = SessionInfo::try_from(response).map_err(|e| bad_response("CreateSession", e))?;
        if !token.is_empty() {
            let value = AsciiMetadataValue::try_from(token).map_err(|_| {
                CoreError::internal(
                    "malformed Simulator/CreateSession response: session_token is not ASCII",
                )
            })?;
            self.lock_tokens().insert(info.session_id.clone(), value);
        }
        Ok(info)
    }

    async fn reset(
        &self,
        session_id: &str,
        start_pose: Option<AgentPose>,
    ) -> Result<SessionInfo, CoreError> {
        let message = pb::ResetRequest {
            session_id: session_id.to_string(),
            start_pose: start_pose.map(Into::into),
        };
        let response = self
            .call(
                "Simulator/Reset",
                Safety::Idempotent,
                Some(session_id),
                message,
                |mut c, r| async move { c.reset(r).await },
            )
            .await
            .map_err(|s| self.session_error(session_id, s))?;
        SessionInfo::try_from(response).map_err(|e| bad_response("Reset", e))
    }

    async fn step(&self, session_id: &str, action: Action) -> Result<StepOutcome, CoreError> {
        let message = pb::StepRequest {
            session_id: session_id.to_string(),
            action: action_to_wire(action),
        };
        let response = self
            .call(
                "Simulator/Step",
                Safety::UnsentOnly,
                Some(session_id),
                message,
                |mut c, r| async move { c.step(r).await },
            )
            .await
            .map_err(|s| self.session_error(session_id, s))?;
        StepOutcome::try_from(response).map_err(|e| bad_response("Step", e))
    }

    async fn observe(&self, session_id: &str) -> Result<Frame, CoreError> {
        let message = pb::ObserveRequest {
            session_id: session_id.to_string(),
        };
        let response = self
            .call(
                "Simulator/Observe",
                Safety::Idempotent,
                Some(session_id),
                message,
                |mut c, r| async move { c.observe(r).await },
            )
            .await
            .map_err(|s| self.session_error(session_id, s))?;
        frame_from_wire(response, "frame").map_err(|e| bad_response("Observe", e))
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
        let message = pb::GetSceneInfoRequest {
            session_id: session_id.to_string(),
        };
        let response = self
            .call(
                "Simulator/GetSceneInfo",
                Safety::Idempotent,
                Some(session_id),
                message,
                |mut c, r| async move { c.get_scene_info(r).await },
            )
            .await
            .map_err(|s| self.session_error(session_id, s))?;
        SceneInfo::try_from(response).map_err(|e| bad_response("GetSceneInfo", e))
    }

    async fn geodesic_distance(
        &self,
        session_id: &str,
        from_xz: [f64; 2],
        to_xz: [f64; 2],
    ) -> Result<Option<f64>, CoreError> {
        let message = pb::GeodesicDistanceRequest {
            session_id: session_id.to_string(),
            from: Some(from_xz.into()),
            to: Some(to_xz.into()),
        };
        let response = self
            .call(
                "Simulator/GeodesicDistance",
                Safety::Idempotent,
                Some(session_id),
                message,
                |mut c, r| async move { c.geodesic_distance(r).await },
            )
            .await
            .map_err(|s| self.session_error(session_id, s))?;
        Ok(response.distance_m)
    }

    async fn close_session(&self, session_id: &str) -> Result<(), CoreError> {
        let message = pb::CloseSessionRequest {
            session_id: session_id.to_string(),
        };
        self.call(
            "Simulator/CloseSession",
            Safety::Idempotent,
            Some(session_id),
            message,
            |mut c, r| async move { c.close_session(r).await },
        )
        .await
        .map_err(|s| self.session_error(session_id, s))?;
        self.lock_tokens().remove(session_id);
        Ok(())
    }
}
