//! The client: [`SimulatorClient`] implements the [`Simulator`] port against a remote server,
//! carrying each session's token for its caller.

use std::collections::HashMap;
use std::sync::{Arc, Mutex};

use async_trait::async_trait;
use tonic::metadata::{AsciiMetadataValue, MetadataMap};
use tonic::transport::Channel;
use tonic::{Request, Status};
use tpmddn_core::ports::Simulator;
use tpmddn_core::scene::{SceneInfo, SessionInfo, SessionSpec, StepOutcome};
use tpmddn_core::{Action, AgentPose, CoreError, ErrorKind, Frame, Panorama};

use super::{AUTHORIZATION_METADATA, SESSION_TOKEN_METADATA};
use crate::MAX_MESSAGE_BYTES;
use crate::client::{CallPolicy, Safety, grpc_endpoint};
use crate::convert::{action_to_wire, frame_from_wire, frames_from_wire};
use crate::status::error_from_status;
use crate::v1 as pb;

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
