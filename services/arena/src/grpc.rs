//! The `tpmddn.v1.Arena` gRPC service over an [`ArenaService`]: every call authenticated by its
//! bearer token; `Play` attaches the caller's stream to its evaluation and routes each answer
//! to the episode it answers.

use std::pin::Pin;

use tokio::sync::mpsc;
use tokio_stream::wrappers::ReceiverStream;
use tokio_stream::{Stream, StreamExt};
use tonic::service::Routes;
use tonic::transport::server::Router;
use tonic::{Request, Response, Status, Streaming};
use tonic_health::server::HealthReporter;
use tpmddn_core::CoreError;
use tpmddn_proto::v1 as pb;
use tpmddn_proto::v1::agent_message::Message;
use tpmddn_proto::v1::arena_server::{Arena, ArenaServer};
use tpmddn_proto::{MAX_MESSAGE_BYTES, ServeError, server_status};

use crate::phases::DEFAULT_MAX_AGENT_MESSAGE_BYTES;
use crate::service::{ArenaService, EvaluationRequest};

/// Fully-qualified gRPC name of the Arena service (`tpmddn.v1.Arena`).
pub const ARENA_SERVICE_NAME: &str = tpmddn_proto::v1::arena_server::SERVICE_NAME;

/// Messages queued for one stream before the server waits for the agent to read.
const STREAM_QUEUE: usize = 8;

/// The gRPC adapter of an [`ArenaService`].
#[derive(Debug, Clone)]
pub struct ArenaGrpc {
    service: ArenaService,
}

/// `service` as a tonic service: frames out up to the workspace's message limit, agent
/// messages in up to the phases' limit.
pub fn arena_service(service: ArenaService) -> ArenaServer<ArenaGrpc> {
    ArenaServer::new(ArenaGrpc { service })
        .max_decoding_message_size(DEFAULT_MAX_AGENT_MESSAGE_BYTES as usize)
        .max_encoding_message_size(MAX_MESSAGE_BYTES)
}

/// A router serving `service` as `tpmddn.v1.Arena`, with gRPC health (SERVING) and reflection;
/// serve it with [`tpmddn_proto::serve_router`].
pub async fn arena_router(service: ArenaService) -> Result<(Router, HealthReporter), ServeError> {
    tpmddn_proto::grpc_router(Routes::new(arena_service(service)), &[ARENA_SERVICE_NAME]).await
}

fn status(e: CoreError) -> Status {
    server_status(&e)
}

impl ArenaGrpc {
    async fn participant<T>(&self, request: &Request<T>) -> Result<String, Status> {
        let authorization = match request.metadata().get("authorization") {
            Some(v) => Some(v.to_str().map_err(|_| {
                Status::unauthenticated("authorization: not of the form `Bearer TOKEN`")
            })?),
            None => None,
        };
        self.service
            .authenticate(authorization)
            .await
            .map_err(status)
    }
}

type ArenaStream = Pin<Box<dyn Stream<Item = Result<pb::ArenaMessage, Status>> + Send>>;

#[tonic::async_trait]
impl Arena for ArenaGrpc {
    async fn start_evaluation(
        &self,
        request: Request<pb::StartEvaluationRequest>,
    ) -> Result<Response<pb::Evaluation>, Status> {
        let participant = self.participant(&request).await?;
        let r = request.into_inner();
        let evaluation = self
            .service
            .start(
                &participant,
                EvaluationRequest {
                    phase: r.phase,
                    split: r.split,
                    episode_ids: r.episode_ids,
                    agent_name: r.agent_name,
                    concurrency: r.concurrency,
                    run_length: r.run_length,
                },
            )
            .await
            .map_err(status)?;
        Ok(Response::new(evaluation))
    }

    type PlayStream = ArenaStream;

    async fn play(
        &self,
        request: Request<Streaming<pb::AgentMessage>>,
    ) -> Result<Response<Self::PlayStream>, Status> {
        let participant = self.participant(&request).await?;
        let mut inbound = request.into_inner();
        let first = inbound
            .message()
            .await?
            .ok_or_else(|| Status::invalid_argument("attach: the stream ended before it"))?;
        let Some(Message::Attach(attach)) = first.message else {
            return Err(Status::invalid_argument(
                "attach: the first message of a stream must be `attach`",
            ));
        };
        let link = self
            .service
            .link(&participant, &attach.evaluation_id)
            .await
            .map_err(status)?;
        let (out, rx) = mpsc::channel(STREAM_QUEUE);
        link.attach(out.clone())?;
        tokio::spawn(async move {
            loop {
                let next = tokio::select! {
                    next = inbound.next() => next,
                    () = out.closed() => break,
                };
                match next {
                    Some(Ok(pb::AgentMessage { message: Some(m) })) => {
                        if let Err(s) = link.route(m) {
                            let _ = out.send(Err(s)).await;
                            break;
                        }
                    }
                    Some(Ok(pb::AgentMessage { message: None })) => {
                        let s = Status::invalid_argument("message: empty AgentMessage");
                        let _ = out.send(Err(s)).await;
                        break;
                    }
                    // The agent hung up or the transport failed: it may come back.
                    Some(Err(_)) | None => break,
                }
            }
            link.detach(&out);
        });
        Ok(Response::new(
            Box::pin(ReceiverStream::new(rx)) as ArenaStream
        ))
    }

    async fn cancel_evaluation(
        &self,
        request: Request<pb::CancelEvaluationRequest>,
    ) -> Result<Response<pb::Evaluation>, Status> {
        let participant = self.participant(&request).await?;
        let id = request.into_inner().evaluation_id;
        let evaluation = self
            .service
            .cancel(&participant, &id)
            .await
            .map_err(status)?;
        Ok(Response::new(evaluation))
    }

    async fn get_evaluation(
        &self,
        request: Request<pb::GetEvaluationRequest>,
    ) -> Result<Response<pb::Evaluation>, Status> {
        let participant = self.participant(&request).await?;
        let id = request.into_inner().evaluation_id;
        let evaluation = self.service.get(&participant, &id).await.map_err(status)?;
        Ok(Response::new(evaluation))
    }
}
