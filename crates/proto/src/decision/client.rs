//! The client: [`DecisionClient`] implements the three ports against a remote server.

use async_trait::async_trait;
use tonic::transport::Channel;
use tpmddn_core::decision::{
    BreakLlm, BreakRequest, Decomposition, LocateAnswer, LocateLlm, LocateRequest, StatusAnswer,
    StatusMllm, StatusRequest,
};
use tpmddn_core::{CoreError, ErrorKind};

use crate::MAX_MESSAGE_BYTES;
use crate::client::{CallPolicy, Safety, grpc_endpoint};
use crate::status::error_from_status;
use crate::v1 as pb;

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
