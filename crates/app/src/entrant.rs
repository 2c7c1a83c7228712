//! A built-in method entering the Arena by the door every outside agent takes (`tpmddn arena
//! run`): the method's agent, wired to its services as `tpmddn bench` wires it, plays an
//! evaluation through [`tpmddn_arena::client::play`], so it senses only what the Arena sends.
//! Several agents of the method (one per episode played at once) share its services.

use tonic::transport::Channel;
use tpmddn_arena::client::{Played, authorized, play};
use tpmddn_bench::agents::{Agent, RandomAgent};
use tpmddn_core::{CoreError, ErrorKind};
use tpmddn_orchestrator::Method;
use tpmddn_orchestrator::agent::{Services, method_agent};
use tpmddn_orchestrator::executor::RunSpec;
use tpmddn_orchestrator::runner::agent_settings;
use tpmddn_proto::client::grpc_endpoint;
use tpmddn_proto::error_from_status;
use tpmddn_proto::v1 as pb;
use tpmddn_proto::v1::arena_client::ArenaClient;

/// Where the memory-bank episodes of methods played through the Arena are named.
pub const ARENA_RUN_PREFIX: &str = "arena/";

/// The agent of `spec`'s method, as `tpmddn bench` builds it for the run's first repeat, on
/// `services`. The oracle reads the ground truth, which the Arena never sends:
/// `InvalidArgument`.
pub fn entrant_agent(spec: &RunSpec, services: Services) -> Result<Box<dyn Agent>, CoreError> {
    match spec.method {
        Method::Oracle => Err(CoreError::invalid_argument(
            "method: the oracle reads the house's ground truth, which the Arena never sends",
        )),
        Method::Random => Ok(Box::new(RandomAgent::new(spec.seed))),
        method => {
            let settings = agent_settings(spec, 0, ARENA_RUN_PREFIX);
            Ok(method_agent(method.name(), services, settings))
        }
    }
}

/// A client of the Arena at `server` (`http://HOST:PORT`, or `HOST:PORT`), with the HTTP/2
/// settings of every client of the contract (`tpmddn_proto::client::grpc_endpoint`: flow-control
/// windows sized for frames, TCP_NODELAY).
pub async fn arena_client(server: &str) -> Result<ArenaClient<Channel>, CoreError> {
    let channel = grpc_endpoint(server)?.connect().await.map_err(|e| {
        CoreError::new(
            ErrorKind::Unavailable,
            format!("connecting to the Arena at {server}: {e}"),
        )
    })?;
    Ok(ArenaClient::new(channel)
        .max_decoding_message_size(tpmddn_proto::MAX_MESSAGE_BYTES)
        .max_encoding_message_size(tpmddn_proto::MAX_MESSAGE_BYTES))
}

/// Starts the evaluation `request` as the participant of `token` and plays it with `agents`,
/// as many episodes at once as there are agents, asking for run-length coded views; `on_start` sees the evaluation once started,
/// `on_record` each episode's record as it ends.
pub async fn enter(
    client: &mut ArenaClient<Channel>,
    token: &str,
    request: pb::StartEvaluationRequest,
    agents: Vec<Box<dyn Agent>>,
    on_start: &mut (dyn FnMut(&pb::Evaluation) + Send),
    on_record: &mut (dyn FnMut(&pb::EpisodeRecord) + Send),
) -> Result<Played, CoreError> {
    let concurrency =
        u32::try_from(agents.len()).map_err(|_| CoreError::invalid_argument("agents: too many"))?;
    let evaluation = client
        .start_evaluation(authorized(
            pb::StartEvaluationRequest {
                concurrency,
                // The views' frames are decoded here (`tpmddn_arena::view::frame_of`).
                run_length: true,
                ..request
            },
            token,
        )?)
        .await
        .map_err(|s| error_from_status(&s))?
        .into_inner();
    on_start(&evaluation);
    let (played, _agents) = play(client, token, &evaluation, agents, on_record).await?;
    Ok(played)
}
