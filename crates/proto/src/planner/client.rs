//! The clients: [`PlannerClient`] and [`PolicyClient`] implement the [`Planner`] and
//! [`Policy`] ports against a remote server.

use async_trait::async_trait;
use tonic::transport::Channel;
use tpmddn_core::planning::{
    ActRequest, ActResponse, CorrectRequest, CorrectResponse, PlanOutcome, PlanRequest, Planner,
    Policy,
};
use tpmddn_core::{CoreError, ErrorKind};

use super::{
    act_request_to_wire, correct_request_to_wire, correct_response_from_wire,
    plan_outcome_from_wire, plan_request_to_wire,
};
use crate::MAX_MESSAGE_BYTES;
use crate::client::{CallPolicy, Safety, grpc_endpoint};
use crate::convert::action_from_wire;
use crate::status::error_from_status;
use crate::v1 as pb;

fn bad_response(rpc: &str, error: CoreError) -> CoreError {
    CoreError::new(
        ErrorKind::Internal,
        format!("malformed {rpc} response: {}", error.message),
    )
}

/// A remote planner: implements the [`Planner`] port over a `tpmddn.v1.Planner` server. Clones
/// share the connection; server errors arrive with their kind and message.
#[derive(Debug, Clone)]
pub struct PlannerClient {
    inner: pb::planner_client::PlannerClient<Channel>,
    calls: CallPolicy,
}

impl PlannerClient {
    /// Connects to `endpoint` (`http://host:port` or `host:port`); a malformed endpoint is
    /// `InvalidArgument`, an unreachable server `Unavailable`.
    pub async fn connect(endpoint: &str) -> Result<Self, CoreError> {
        let channel = grpc_endpoint(endpoint)?.connect().await.map_err(|e| {
            CoreError::unavailable(format!("cannot connect to planner at {endpoint}: {e}"))
        })?;
        Ok(Self::from_channel(channel))
    }

    /// A client over an existing channel.
    pub fn from_channel(channel: Channel) -> Self {
        PlannerClient {
            inner: pb::planner_client::PlannerClient::new(channel)
                .max_decoding_message_size(MAX_MESSAGE_BYTES)
                .max_encoding_message_size(MAX_MESSAGE_BYTES),
            calls: CallPolicy::default(),
        }
    }
}

#[async_trait]
impl Planner for PlannerClient {
    async fn plan(&self, request: PlanRequest) -> Result<PlanOutcome, CoreError> {
        let response = self
            .calls
            .unary(
                "Planner/Plan",
                Safety::Idempotent,
                &self.inner,
                plan_request_to_wire(&request),
                |mut c, r| async move { c.plan(r).await },
            )
            .await
            .map_err(|s| error_from_status(&s))?;
        plan_outcome_from_wire(response.into_inner()).map_err(|e| bad_response("Planner/Plan", e))
    }

    async fn correct(&self, request: CorrectRequest) -> Result<CorrectResponse, CoreError> {
        let response = self
            .calls
            .unary(
                "Planner/Correct",
                Safety::Idempotent,
                &self.inner,
                correct_request_to_wire(&request),
                |mut c, r| async move { c.correct(r).await },
            )
            .await
            .map_err(|s| error_from_status(&s))?;
        correct_response_from_wire(response.into_inner())
            .map_err(|e| bad_response("Planner/Correct", e))
    }
}

/// A remote fast policy: implements the [`Policy`] port over a `tpmddn.v1.Policy` server.
#[derive(Debug, Clone)]
pub struct PolicyClient {
    inner: pb::policy_client::PolicyClient<Channel>,
    calls: CallPolicy,
}

impl PolicyClient {
    /// Connects to `endpoint` (`http://host:port` or `host:port`).
    pub async fn connect(endpoint: &str) -> Result<Self, CoreError> {
        let channel = grpc_endpoint(endpoint)?.connect().await.map_err(|e| {
            CoreError::unavailable(format!("cannot connect to policy at {endpoint}: {e}"))
        })?;
        Ok(Self::from_channel(channel))
    }

    /// A client over an existing channel.
    pub fn from_channel(channel: Channel) -> Self {
        PolicyClient {
            inner: pb::policy_client::PolicyClient::new(channel)
                .max_decoding_message_size(MAX_MESSAGE_BYTES)
                .max_encoding_message_size(MAX_MESSAGE_BYTES),
            calls: CallPolicy::default(),
        }
    }
}

#[async_trait]
impl Policy for PolicyClient {
    async fn act(&self, request: ActRequest) -> Result<ActResponse, CoreError> {
        let response = self
            .calls
            .unary(
                "Policy/Act",
                Safety::Idempotent,
                &self.inner,
                act_request_to_wire(&request),
                |mut c, r| async move { c.act(r).await },
            )
            .await
            .map_err(|s| error_from_status(&s))?
            .into_inner();
        Ok(ActResponse {
            action: action_from_wire(response.action, "action")
                .map_err(|e| bad_response("Policy/Act", e))?,
            probabilities: response.probabilities,
            policy: response.policy,
        })
    }
}
