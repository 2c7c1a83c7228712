//! The decision modules over gRPC: [`DecisionGrpc`] serves any implementation of the
//! [`BreakLlm`], [`LocateLlm`] and [`StatusMllm`] ports as `tpmddn.v1.BreakLlm`,
//! `tpmddn.v1.LocateLlm` and `tpmddn.v1.StatusMllm`, and [`DecisionClient`] implements the
//! three ports against a remote server. The conversions between the decision types of
//! [`tpmddn_core::decision`] and the wire messages are here too.

use std::sync::Arc;

use async_trait::async_trait;
use tonic::service::Routes;
use tonic::transport::Channel;
use tonic::transport::server::Router;
use tonic::{Request, Response, Status};
use tonic_health::server::HealthReporter;
use tpmddn_core::decision::{
    BreakLlm, BreakRequest, Decomposition, EpisodeContext, Exclusion, ExploreDirection,
    LocateAnswer, LocateDecision, LocateLlm, LocateRequest, LocateTarget, ReasonerSpec,
    ReasonerUsage, StatusAnswer, StatusMllm, StatusRequest, Subtask,
};
use tpmddn_core::memory::{TargetFeedback, TargetMemoryEntry};
use tpmddn_core::{AgentPose, CoreError, ErrorKind};
use tracing::Instrument;

use crate::MAX_MESSAGE_BYTES;
use crate::bounds;
use crate::client::{CallPolicy, Safety, grpc_endpoint};
use crate::convert::frame_from_wire;
use crate::mapping::object_from_wire;
use crate::server::{ServeError, grpc_router, serve_router};
use crate::status::{error_from_status, server_status};
use crate::v1 as pb;
use crate::v1::break_llm_server::BreakLlmServer;
use crate::v1::locate_llm_server::LocateLlmServer;
use crate::v1::status_mllm_server::StatusMllmServer;

/// Fully-qualified gRPC name of BreakLLM (`tpmddn.v1.BreakLlm`).
pub const BREAK_LLM_SERVICE_NAME: &str = pb::break_llm_server::SERVICE_NAME;
/// Fully-qualified gRPC name of LocateLLM (`tpmddn.v1.LocateLlm`).
pub const LOCATE_LLM_SERVICE_NAME: &str = pb::locate_llm_server::SERVICE_NAME;
/// Fully-qualified gRPC name of StatusMLLM (`tpmddn.v1.StatusMllm`).
pub const STATUS_MLLM_SERVICE_NAME: &str = pb::status_mllm_server::SERVICE_NAME;

// ---------------------------------------------------------------------------------------
// Conversions.

fn invalid(field: &str, what: impl std::fmt::Display) -> CoreError {
    CoreError::invalid_argument(format!("{field}: {what}"))
}

fn required<T>(value: Option<T>, field: &str) -> Result<T, CoreError> {
    value.ok_or_else(|| invalid(field, "is required but missing"))
}

impl From<Subtask> for pb::Subtask {
    fn from(s: Subtask) -> Self {
        pb::Subtask {
            index: s.index,
            text: s.text,
            requirement: s.requirement,
            preference: s.preference,
            candidate_types: s.candidate_types,
        }
    }
}

impl From<pb::Subtask> for Subtask {
    fn from(s: pb::Subtask) -> Self {
        Subtask {
            index: s.index,
            text: s.text,
            requirement: s.requirement,
            preference: s.preference,
            candidate_types: s.candidate_types,
        }
    }
}

impl From<ReasonerSpec> for pb::ReasonerSpec {
    fn from(s: ReasonerSpec) -> Self {
        pb::ReasonerSpec {
            backend: s.backend,
            model: s.model,
            temperature: s.temperature,
            seed: s.seed,
        }
    }
}

impl From<pb::ReasonerSpec> for ReasonerSpec {
    fn from(s: pb::ReasonerSpec) -> Self {
        ReasonerSpec {
            backend: s.backend,
            model: s.model,
            temperature: s.temperature,
            seed: s.seed,
        }
    }
}

impl From<ReasonerUsage> for pb::ReasonerUsage {
    fn from(u: ReasonerUsage) -> Self {
        pb::ReasonerUsage {
            backend: u.backend,
            model: u.model,
            calls: u.calls,
            failed_calls: u.failed_calls,
            prompt_tokens: u.prompt_tokens,
            completion_tokens: u.completion_tokens,
            latency_s: u.latency_s,
            fallback_used: u.fallback_used,
        }
    }
}

impl From<pb::ReasonerUsage> for ReasonerUsage {
    fn from(u: pb::ReasonerUsage) -> Self {
        ReasonerUsage {
            backend: u.backend,
            model: u.model,
            calls: u.calls,
            failed_calls: u.failed_calls,
            prompt_tokens: u.prompt_tokens,
            completion_tokens: u.completion_tokens,
            latency_s: u.latency_s,
            fallback_used: u.fallback_used,
        }
    }
}

/// The wire feedback of a target-memory outcome.
pub fn target_feedback_to_wire(f: &TargetFeedback) -> pb::TargetFeedback {
    let (kind, description) = match f {
        TargetFeedback::Success => (pb::FeedbackType::Success, String::new()),
        TargetFeedback::Obstructed => (pb::FeedbackType::Obstructed, String::new()),
        TargetFeedback::OutOfBounds => (pb::FeedbackType::OutOfBounds, String::new()),
        TargetFeedback::OtherFailure(d) => (pb::FeedbackType::OtherFailure, d.clone()),
    };
    pb::TargetFeedback {
        kind: kind as i32,
        description,
    }
}

/// The outcome of a wire feedback; `field` names it in errors (unspecified kinds are
/// `InvalidArgument`; an other failure without description is "other failure").
pub fn target_feedback_from_wire(
    f: Option<pb::TargetFeedback>,
    field: &str,
) -> Result<TargetFeedback, CoreError> {
    let f = required(f, field)?;
    match pb::FeedbackType::try_from(f.kind) {
        Ok(pb::FeedbackType::Success) => Ok(TargetFeedback::Success),
        Ok(pb::FeedbackType::Obstructed) => Ok(TargetFeedback::Obstructed),
        Ok(pb::FeedbackType::OutOfBounds) => Ok(TargetFeedback::OutOfBounds),
        Ok(pb::FeedbackType::OtherFailure) => Ok(TargetFeedback::OtherFailure(
            if f.description.trim().is_empty() {
                "other failure".to_string()
            } else {
                f.description
            },
        )),
        Ok(pb::FeedbackType::Unspecified) | Err(_) => Err(invalid(
            &format!("{field}.kind"),
            format!("{} is not a valid feedback type", f.kind),
        )),
    }
}

/// The wire form of a target-memory entry.
pub fn target_memory_to_wire(t: &TargetMemoryEntry) -> pb::TargetMemoryEntry {
    pb::TargetMemoryEntry {
        target_object: t.target_object.clone(),
        object_id: t.object_id,
        position: Some(t.position_xz.into()),
        feedback: Some(target_feedback_to_wire(&t.feedback)),
        subtask_index: t.subtask_index,
        step: t.step,
    }
}

/// The domain form of a wire target-memory entry; `field` names it in errors.
pub fn target_memory_from_wire(
    t: pb::TargetMemoryEntry,
    field: &str,
) -> Result<TargetMemoryEntry, CoreError> {
    Ok(TargetMemoryEntry {
        target_object: t.target_object,
        object_id: t.object_id,
        position_xz: required(t.position, &format!("{field}.position"))?.into(),
        feedback: target_feedback_from_wire(t.feedback, &format!("{field}.feedback"))?,
        subtask_index: t.subtask_index,
        step: t.step,
    })
}

impl From<EpisodeContext> for pb::EpisodeContext {
    fn from(c: EpisodeContext) -> Self {
        pb::EpisodeContext {
            instruction: c.instruction,
            subtasks: c.subtasks.into_iter().map(Into::into).collect(),
            status: c.status,
            target_memory: c.target_memory.iter().map(target_memory_to_wire).collect(),
            object_memory: c.object_memory.into_iter().map(Into::into).collect(),
            pose: c.pose.map(Into::into),
            step: c.step,
            max_steps: c.max_steps,
        }
    }
}

/// The domain form of a wire context; `field` names it in errors.
pub fn context_from_wire(c: pb::EpisodeContext, field: &str) -> Result<EpisodeContext, CoreError> {
    let target_memory = c
        .target_memory
        .into_iter()
        .enumerate()
        .map(|(i, t)| target_memory_from_wire(t, &format!("{field}.target_memory[{i}]")))
        .collect::<Result<_, _>>()?;
    let object_memory = c
        .object_memory
        .into_iter()
        .enumerate()
        .map(|(i, o)| object_from_wire(o, &format!("{field}.object_memory[{i}]")))
        .collect::<Result<_, _>>()?;
    Ok(EpisodeContext {
        instruction: c.instruction,
        subtasks: c.subtasks.into_iter().map(Into::into).collect(),
        status: c.status,
        target_memory,
        object_memory,
        pose: c.pose.map(AgentPose::from),
        step: c.step,
        max_steps: c.max_steps,
    })
}

impl From<Exclusion> for pb::Exclusion {
    fn from(e: Exclusion) -> Self {
        pb::Exclusion {
            object_class: e.object_class,
            object_id: e.object_id,
            position: e.position.map(Into::into),
            radius_m: e.radius_m,
            failures: e.failures,
        }
    }
}

impl From<pb::Exclusion> for Exclusion {
    fn from(e: pb::Exclusion) -> Self {
        Exclusion {
            object_class: e.object_class,
            object_id: e.object_id,
            position: e.position.map(Into::into),
            radius_m: e.radius_m,
            failures: e.failures,
        }
    }
}

impl From<BreakRequest> for pb::BreakRequest {
    fn from(r: BreakRequest) -> Self {
        pb::BreakRequest {
            episode_id: r.episode_id,
            instruction: r.instruction,
            reasoner: Some(r.reasoner.into()),
        }
    }
}

impl From<pb::BreakRequest> for BreakRequest {
    fn from(r: pb::BreakRequest) -> Self {
        BreakRequest {
            episode_id: r.episode_id,
            instruction: r.instruction,
            reasoner: r.reasoner.map(Into::into).unwrap_or_default(),
        }
    }
}

impl From<Decomposition> for pb::BreakResponse {
    fn from(d: Decomposition) -> Self {
        pb::BreakResponse {
            subtasks: d.subtasks.into_iter().map(Into::into).collect(),
            status: d.status,
            usage: Some(d.usage.into()),
        }
    }
}

impl TryFrom<pb::BreakResponse> for Decomposition {
    type Error = CoreError;
    fn try_from(r: pb::BreakResponse) -> Result<Self, CoreError> {
        if r.status.len() != r.subtasks.len() {
            return Err(invalid(
                "status",
                format!(
                    "{} entries for {} subtasks",
                    r.status.len(),
                    r.subtasks.len()
                ),
            ));
        }
        Ok(Decomposition {
            subtasks: r.subtasks.into_iter().map(Into::into).collect(),
            status: r.status,
            usage: r.usage.map(Into::into).unwrap_or_default(),
        })
    }
}

impl From<LocateRequest> for pb::LocateRequest {
    fn from(r: LocateRequest) -> Self {
        pb::LocateRequest {
            episode_id: r.episode_id,
            reasoner: Some(r.reasoner.into()),
            context: r.context.map(Into::into),
            do_not_select: r.do_not_select.into_iter().map(Into::into).collect(),
        }
    }
}

impl TryFrom<pb::LocateRequest> for LocateRequest {
    type Error = CoreError;
    fn try_from(r: pb::LocateRequest) -> Result<Self, CoreError> {
        Ok(LocateRequest {
            episode_id: r.episode_id,
            reasoner: r.reasoner.map(Into::into).unwrap_or_default(),
            context: r
                .context
                .map(|c| context_from_wire(c, "context"))
                .transpose()?,
            do_not_select: r.do_not_select.into_iter().map(Into::into).collect(),
        })
    }
}

impl From<LocateAnswer> for pb::LocateResponse {
    fn from(a: LocateAnswer) -> Self {
        let decision = match a.decision {
            LocateDecision::Target(t) => pb::locate_response::Decision::Target(pb::LocateTarget {
                object_class: t.object_class,
                object_id: t.object_id,
                position: Some(t.position.into()),
            }),
            LocateDecision::Explore(e) => {
                pb::locate_response::Decision::Explore(pb::ExploreDirection {
                    yaw_deg: e.yaw_deg,
                    position: e.position.map(Into::into),
                })
            }
        };
        pb::LocateResponse {
            subtask_index: a.subtask_index,
            decision: Some(decision),
            reason: a.reason,
            usage: Some(a.usage.into()),
        }
    }
}

impl TryFrom<pb::LocateResponse> for LocateAnswer {
    type Error = CoreError;
    fn try_from(r: pb::LocateResponse) -> Result<Self, CoreError> {
        let decision = match required(r.decision, "decision")? {
            pb::locate_response::Decision::Target(t) => LocateDecision::Target(LocateTarget {
                object_class: t.object_class,
                object_id: t.object_id,
                position: required(t.position, "target.position")?.into(),
            }),
            pb::locate_response::Decision::Explore(e) => {
                LocateDecision::Explore(ExploreDirection {
                    yaw_deg: e.yaw_deg,
                    position: e.position.map(Into::into),
                })
            }
        };
        Ok(LocateAnswer {
            subtask_index: r.subtask_index,
            decision,
            reason: r.reason,
            usage: r.usage.map(Into::into).unwrap_or_default(),
        })
    }
}

impl From<StatusRequest> for pb::StatusRequest {
    fn from(r: StatusRequest) -> Self {
        pb::StatusRequest {
            episode_id: r.episode_id,
            reasoner: Some(r.reasoner.into()),
            context: r.context.map(Into::into),
            frame: Some(r.frame.into()),
            success_distance_m: r.success_distance_m,
        }
    }
}

impl TryFrom<pb::StatusRequest> for StatusRequest {
    type Error = CoreError;
    fn try_from(r: pb::StatusRequest) -> Result<Self, CoreError> {
        Ok(StatusRequest {
            episode_id: r.episode_id,
            reasoner: r.reasoner.map(Into::into).unwrap_or_default(),
            context: r
                .context
                .map(|c| context_from_wire(c, "context"))
                .transpose()?,
            frame: frame_from_wire(required(r.frame, "frame")?, "frame")?,
            success_distance_m: r.success_distance_m,
        })
    }
}

impl From<StatusAnswer> for pb::StatusResponse {
    fn from(a: StatusAnswer) -> Self {
        pb::StatusResponse {
            completed_subtask: a.completed_subtask,
            reason: a.reason,
            status: a.status,
            usage: Some(a.usage.into()),
        }
    }
}

impl From<pb::StatusResponse> for StatusAnswer {
    fn from(r: pb::StatusResponse) -> Self {
        StatusAnswer {
            completed_subtask: r.completed_subtask,
            reason: r.reason,
            status: r.status,
            usage: r.usage.map(Into::into).unwrap_or_default(),
        }
    }
}

// ---------------------------------------------------------------------------------------
// Server.

/// The gRPC server adapter of the decision ports: each handler converts the request, calls
/// the port and converts the answer, inside a `tracing` span carrying the episode id.
#[derive(Debug)]
pub struct DecisionGrpc<D: ?Sized> {
    inner: Arc<D>,
}

impl<D: ?Sized> Clone for DecisionGrpc<D> {
    fn clone(&self) -> Self {
        DecisionGrpc {
            inner: Arc::clone(&self.inner),
        }
    }
}

impl<D: ?Sized> DecisionGrpc<D> {
    /// An adapter serving `decision`.
    pub fn new(decision: Arc<D>) -> Self {
        DecisionGrpc { inner: decision }
    }
}

fn span(service: &'static str, rpc: &'static str, episode_id: &str) -> tracing::Span {
    tracing::info_span!("grpc", service, rpc, episode_id)
}

fn fail(error: CoreError) -> Status {
    server_status(&error)
}

#[async_trait]
impl<D> pb::break_llm_server::BreakLlm for DecisionGrpc<D>
where
    D: BreakLlm + ?Sized + 'static,
{
    async fn r#break(
        &self,
        request: Request<pb::BreakRequest>,
    ) -> Result<Response<pb::BreakResponse>, Status> {
        let request = request.into_inner();
        let span = span(BREAK_LLM_SERVICE_NAME, "Break", &request.episode_id);
        async move {
            bounds::check_break(&request).map_err(fail)?;
            let request = BreakRequest::from(request);
            let answer = self.inner.decompose(request).await.map_err(fail)?;
            Ok(Response::new(answer.into()))
        }
        .instrument(span)
        .await
    }
}

#[async_trait]
impl<D> pb::locate_llm_server::LocateLlm for DecisionGrpc<D>
where
    D: LocateLlm + ?Sized + 'static,
{
    async fn locate(
        &self,
        request: Request<pb::LocateRequest>,
    ) -> Result<Response<pb::LocateResponse>, Status> {
        let request = request.into_inner();
        let span = span(LOCATE_LLM_SERVICE_NAME, "Locate", &request.episode_id);
        async move {
            bounds::check_locate(&request).map_err(fail)?;
            let request = LocateRequest::try_from(request).map_err(fail)?;
            let answer = self.inner.locate(request).await.map_err(fail)?;
            Ok(Response::new(answer.into()))
        }
        .instrument(span)
        .await
    }
}

#[async_trait]
impl<D> pb::status_mllm_server::StatusMllm for DecisionGrpc<D>
where
    D: StatusMllm + ?Sized + 'static,
{
    async fn update_status(
        &self,
        request: Request<pb::StatusRequest>,
    ) -> Result<Response<pb::StatusResponse>, Status> {
        let request = request.into_inner();
        let span = span(
            STATUS_MLLM_SERVICE_NAME,
            "UpdateStatus",
            &request.episode_id,
        );
        async move {
            bounds::check_status(&request).map_err(fail)?;
            let request = StatusRequest::try_from(request).map_err(fail)?;
            let answer = self.inner.update_status(request).await.map_err(fail)?;
            Ok(Response::new(answer.into()))
        }
        .instrument(span)
        .await
    }
}

/// The tonic service of BreakLLM over `decision`, with [`MAX_MESSAGE_BYTES`] limits.
pub fn break_llm_service<D>(decision: Arc<D>) -> BreakLlmServer<DecisionGrpc<D>>
where
    D: BreakLlm + ?Sized + 'static,
{
    BreakLlmServer::new(DecisionGrpc::new(decision))
        .max_decoding_message_size(MAX_MESSAGE_BYTES)
        .max_encoding_message_size(MAX_MESSAGE_BYTES)
}

/// The tonic service of LocateLLM over `decision`, with [`MAX_MESSAGE_BYTES`] limits.
pub fn locate_llm_service<D>(decision: Arc<D>) -> LocateLlmServer<DecisionGrpc<D>>
where
    D: LocateLlm + ?Sized + 'static,
{
    LocateLlmServer::new(DecisionGrpc::new(decision))
        .max_decoding_message_size(MAX_MESSAGE_BYTES)
        .max_encoding_message_size(MAX_MESSAGE_BYTES)
}

/// The tonic service of StatusMLLM over `decision`, with [`MAX_MESSAGE_BYTES`] limits.
pub fn status_mllm_service<D>(decision: Arc<D>) -> StatusMllmServer<DecisionGrpc<D>>
where
    D: StatusMllm + ?Sized + 'static,
{
    StatusMllmServer::new(DecisionGrpc::new(decision))
        .max_decoding_message_size(MAX_MESSAGE_BYTES)
        .max_encoding_message_size(MAX_MESSAGE_BYTES)
}

/// A router serving `decision` as BreakLlm, LocateLlm and StatusMllm, with health (SERVING
/// for each) and reflection.
pub async fn decision_router<D>(decision: Arc<D>) -> Result<(Router, HealthReporter), ServeError>
where
    D: BreakLlm + LocateLlm + StatusMllm + ?Sized + 'static,
{
    let routes = Routes::new(break_llm_service(Arc::clone(&decision)))
        .add_service(locate_llm_service(Arc::clone(&decision)))
        .add_service(status_mllm_service(decision));
    grpc_router(
        routes,
        &[
            BREAK_LLM_SERVICE_NAME,
            LOCATE_LLM_SERVICE_NAME,
            STATUS_MLLM_SERVICE_NAME,
        ],
    )
    .await
}

/// Serves `decision` (with health and reflection) on `listener` until `shutdown` completes.
pub async fn serve_decision<D>(
    decision: Arc<D>,
    listener: tokio::net::TcpListener,
    shutdown: impl std::future::Future<Output = ()>,
) -> Result<(), ServeError>
where
    D: BreakLlm + LocateLlm + StatusMllm + ?Sized + 'static,
{
    let (router, _health) = decision_router(decision).await?;
    serve_router(router, listener, shutdown).await
}

// ---------------------------------------------------------------------------------------
// Client.

/// Remote decision modules: implements [`BreakLlm`], [`LocateLlm`] and [`StatusMllm`] over a
/// server of the three services (one channel; clones share it). Server errors arrive as the
/// [`CoreError`] raised there; a response that does not convert is `Internal`.
#[derive(Debug, Clone)]
pub struct DecisionClient {
    break_llm: pb::break_llm_client::BreakLlmClient<Channel>,
    locate_llm: pb::locate_llm_client::LocateLlmClient<Channel>,
    status_mllm: pb::status_mllm_client::StatusMllmClient<Channel>,
    calls: CallPolicy,
}

impl DecisionClient {
    /// Connects to `endpoint` (`http://host:port` or `host:port`); `InvalidArgument` for a
    /// malformed endpoint, `Unavailable` when it cannot be reached.
    pub async fn connect(endpoint: &str) -> Result<Self, CoreError> {
        let channel = grpc_endpoint(endpoint)?.connect().await.map_err(|e| {
            CoreError::unavailable(format!(
                "cannot connect to the decision service at {endpoint}: {e}"
            ))
        })?;
        Ok(Self::from_channel(channel))
    }

    /// A client that connects on first use (and reconnects after failures).
    pub fn connect_lazy(endpoint: &str) -> Result<Self, CoreError> {
        Ok(Self::from_channel(grpc_endpoint(endpoint)?.connect_lazy()))
    }

    /// A client over an existing channel.
    pub fn from_channel(channel: Channel) -> Self {
        DecisionClient {
            break_llm: pb::break_llm_client::BreakLlmClient::new(channel.clone())
                .max_decoding_message_size(MAX_MESSAGE_BYTES)
                .max_encoding_message_size(MAX_MESSAGE_BYTES),
            locate_llm: pb::locate_llm_client::LocateLlmClient::new(channel.clone())
                .max_decoding_message_size(MAX_MESSAGE_BYTES)
                .max_encoding_message_size(MAX_MESSAGE_BYTES),
            status_mllm: pb::status_mllm_client::StatusMllmClient::new(channel)
                .max_decoding_message_size(MAX_MESSAGE_BYTES)
                .max_encoding_message_size(MAX_MESSAGE_BYTES),
            calls: CallPolicy::default(),
        }
    }
}

fn bad_response(rpc: &str, e: CoreError) -> CoreError {
    CoreError::new(
        ErrorKind::Internal,
        format!("malformed {rpc} response: {}", e.message),
    )
}

#[async_trait]
impl BreakLlm for DecisionClient {
    async fn decompose(&self, request: BreakRequest) -> Result<Decomposition, CoreError> {
        let response = self
            .calls
            .unary(
                "BreakLlm/Break",
                Safety::Idempotent,
                &self.break_llm,
                pb::BreakRequest::from(request),
                |mut c, r| async move { c.r#break(r).await },
            )
            .await
            .map_err(|s| error_from_status(&s))?;
        Decomposition::try_from(response.into_inner())
            .map_err(|e| bad_response("BreakLlm/Break", e))
    }
}

#[async_trait]
impl LocateLlm for DecisionClient {
    async fn locate(&self, request: LocateRequest) -> Result<LocateAnswer, CoreError> {
        let response = self
            .calls
            .unary(
                "LocateLlm/Locate",
                Safety::Idempotent,
                &self.locate_llm,
                pb::LocateRequest::from(request),
                |mut c, r| async move { c.locate(r).await },
            )
            .await
            .map_err(|s| error_from_status(&s))?;
        LocateAnswer::try_from(response.into_inner())
            .map_err(|e| bad_response("LocateLlm/Locate", e))
    }
}

#[async_trait]
impl StatusMllm for DecisionClient {
    async fn update_status(&self, request: StatusRequest) -> Result<StatusAnswer, CoreError> {
        let response = self
            .calls
            .unary(
                "StatusMllm/UpdateStatus",
                Safety::Idempotent,
                &self.status_mllm,
                pb::StatusRequest::from(request),
                |mut c, r| async move { c.update_status(r).await },
            )
            .await
            .map_err(|s| error_from_status(&s))?;
        Ok(StatusAnswer::from(response.into_inner()))
    }
}
