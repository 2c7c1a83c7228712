//! The server adapters: [`PlannerGrpc`] and [`PolicyGrpc`], their tonic services and the
//! router that serves both.

use std::sync::Arc;

use async_trait::async_trait;
use tonic::service::Routes;
use tonic::transport::server::Router;
use tonic::{Request, Response, Status};
use tonic_health::server::HealthReporter;
use tpmddn_core::planning::{Planner, Policy};
use tracing::Instrument;

use super::{
    PLANNER_SERVICE_NAME, POLICY_SERVICE_NAME, act_request_from_wire, correct_request_from_wire,
    correct_response_to_wire, plan_outcome_to_wire, plan_request_from_wire,
};
use crate::MAX_MESSAGE_BYTES;
use crate::bounds;
use crate::convert::action_to_wire;
use crate::server::{ServeError, grpc_router};
use crate::status::server_status;
use crate::v1 as pb;
use crate::v1::planner_server::PlannerServer;
use crate::v1::policy_server::PolicyServer;

/// The gRPC server adapter of a [`Planner`] (`tpmddn.v1.Planner`): each handler converts the
/// request, calls the port and converts the answer, inside a `tracing` span carrying the
/// episode id.
#[derive(Debug)]
pub struct PlannerGrpc<P: ?Sized> {
    inner: Arc<P>,
}

impl<P: ?Sized> Clone for PlannerGrpc<P> {
    fn clone(&self) -> Self {
        PlannerGrpc {
            inner: Arc::clone(&self.inner),
        }
    }
}

impl<P: ?Sized> PlannerGrpc<P> {
    /// An adapter serving `planner`.
    pub fn new(planner: Arc<P>) -> Self {
        PlannerGrpc { inner: planner }
    }
}

/// The gRPC server adapter of a [`Policy`] (`tpmddn.v1.Policy`).
#[derive(Debug)]
pub struct PolicyGrpc<Q: ?Sized> {
    inner: Arc<Q>,
}

impl<Q: ?Sized> Clone for PolicyGrpc<Q> {
    fn clone(&self) -> Self {
        PolicyGrpc {
            inner: Arc::clone(&self.inner),
        }
    }
}

impl<Q: ?Sized> PolicyGrpc<Q> {
    /// An adapter serving `policy`.
    pub fn new(policy: Arc<Q>) -> Self {
        PolicyGrpc { inner: policy }
    }
}

/// The tonic service of `planner`, with [`MAX_MESSAGE_BYTES`] limits.
pub fn planner_service<P>(planner: Arc<P>) -> PlannerServer<PlannerGrpc<P>>
where
    P: Planner + ?Sized + 'static,
{
    PlannerServer::new(PlannerGrpc::new(planner))
        .max_decoding_message_size(MAX_MESSAGE_BYTES)
        .max_encoding_message_size(MAX_MESSAGE_BYTES)
}

/// The tonic service of `policy`, with [`MAX_MESSAGE_BYTES`] limits.
pub fn policy_service<Q>(policy: Arc<Q>) -> PolicyServer<PolicyGrpc<Q>>
where
    Q: Policy + ?Sized + 'static,
{
    PolicyServer::new(PolicyGrpc::new(policy))
        .max_decoding_message_size(MAX_MESSAGE_BYTES)
        .max_encoding_message_size(MAX_MESSAGE_BYTES)
}

/// A router serving `planner` as `tpmddn.v1.Planner` and `policy` as `tpmddn.v1.Policy`, with
/// gRPC health (both SERVING) and reflection.
pub async fn planner_router<P, Q>(
    planner: Arc<P>,
    policy: Arc<Q>,
) -> Result<(Router, HealthReporter), ServeError>
where
    P: Planner + ?Sized + 'static,
    Q: Policy + ?Sized + 'static,
{
    let routes = Routes::new(planner_service(planner)).add_service(policy_service(policy));
    grpc_router(routes, &[PLANNER_SERVICE_NAME, POLICY_SERVICE_NAME]).await
}

fn span(service: &'static str, rpc: &'static str, episode_id: &str) -> tracing::Span {
    tracing::info_span!("grpc", service, rpc, episode_id)
}

#[async_trait]
impl<P> pb::planner_server::Planner for PlannerGrpc<P>
where
    P: Planner + ?Sized + 'static,
{
    async fn plan(
        &self,
        request: Request<pb::PlanRequest>,
    ) -> Result<Response<pb::PlanResponse>, Status> {
        let request = request.into_inner();
        let span = span(PLANNER_SERVICE_NAME, "Plan", &request.episode_id);
        async move {
            bounds::check_plan(&request).map_err(|e| server_status(&e))?;
            let request = plan_request_from_wire(request).map_err(|e| server_status(&e))?;
            let outcome = self
                .inner
                .plan(request)
                .await
                .map_err(|e| server_status(&e))?;
            Ok(Response::new(plan_outcome_to_wire(&outcome)))
        }
        .instrument(span)
        .await
    }

    async fn correct(
        &self,
        request: Request<pb::CorrectRequest>,
    ) -> Result<Response<pb::CorrectResponse>, Status> {
        let request = request.into_inner();
        let span = span(PLANNER_SERVICE_NAME, "Correct", &request.episode_id);
        async move {
            bounds::check_correct(&request).map_err(|e| server_status(&e))?;
            let request = correct_request_from_wire(request).map_err(|e| server_status(&e))?;
            let response = self
                .inner
                .correct(request)
                .await
                .map_err(|e| server_status(&e))?;
            Ok(Response::new(correct_response_to_wire(&response)))
        }
        .instrument(span)
        .await
    }
}

#[async_trait]
impl<Q> pb::policy_server::Policy for PolicyGrpc<Q>
where
    Q: Policy + ?Sized + 'static,
{
    async fn act(
        &self,
        request: Request<pb::ActRequest>,
    ) -> Result<Response<pb::ActResponse>, Status> {
        let request = request.into_inner();
        let span = span(POLICY_SERVICE_NAME, "Act", &request.episode_id);
        async move {
            bounds::check_act(&request).map_err(|e| server_status(&e))?;
            let request = act_request_from_wire(request).map_err(|e| server_status(&e))?;
            let response = self
                .inner
                .act(request)
                .await
                .map_err(|e| server_status(&e))?;
            Ok(Response::new(pb::ActResponse {
                action: action_to_wire(response.action),
                probabilities: response.probabilities,
                policy: response.policy,
            }))
        }
        .instrument(span)
        .await
    }
}
