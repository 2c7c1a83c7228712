//! The server adapter: [`DecisionGrpc`], the tonic service of each module, the router and
//! [`serve_decision`].

use std::sync::Arc;

use async_trait::async_trait;
use tonic::service::Routes;
use tonic::transport::server::Router;
use tonic::{Request, Response, Status};
use tonic_health::server::HealthReporter;
use tpmddn_core::CoreError;
use tpmddn_core::decision::{
    BreakLlm, BreakRequest, LocateLlm, LocateRequest, StatusMllm, StatusRequest,
};
use tracing::Instrument;

use super::{BREAK_LLM_SERVICE_NAME, LOCATE_LLM_SERVICE_NAME, STATUS_MLLM_SERVICE_NAME};
use crate::MAX_MESSAGE_BYTES;
use crate::bounds;
use crate::server::{ServeError, grpc_router, serve_router};
use crate::status::server_status;
use crate::v1 as pb;
use crate::v1::break_llm_server::BreakLlmServer;
use crate::v1::locate_llm_server::LocateLlmServer;
use crate::v1::status_mllm_server::StatusMllmServer;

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
