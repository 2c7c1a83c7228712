//! The `tpmddn.v1.Leaderboard` gRPC service over a [`LeaderboardService`]: thin handlers (wire
//! → domain → service call → wire), errors through the core error table
//! ([`tpmddn_proto::server_status`]), and [`leaderboard_router`] with health and reflection.
//! Metrics, episode records and timestamps are converted as the episodes API converts them
//! (`leaderboard.proto` imports those messages from `episodes.proto`).

use tonic::service::Routes;
use tonic::transport::server::Router;
use tonic::{Request, Response, Status};
use tonic_health::server::HealthReporter;
use tpmddn_api::{EpisodeRecordView, MetricsView, metrics_to_wire, record_to_wire, timestamp};
use tpmddn_core::CoreError;
use tpmddn_core::decision::ReasonerUsage;
use tpmddn_core::leaderboard::{
    DeclaredColumns, EpisodeActions, RankBy, ReplayStep, SubmissionRequest, SubmissionState,
};
use tpmddn_proto::convert::action_from_wire;
use tpmddn_proto::v1 as pb;
use tpmddn_proto::v1::leaderboard_server::{Leaderboard, LeaderboardServer};
use tpmddn_proto::{MAX_MESSAGE_BYTES, ServeError, server_status};
use tracing::Instrument;

use crate::model::{LeaderboardView, SubmissionView};
use crate::service::LeaderboardService;

/// Fully-qualified gRPC name of the leaderboard service (`tpmddn.v1.Leaderboard`).
pub const LEADERBOARD_SERVICE_NAME: &str = tpmddn_proto::v1::leaderboard_server::SERVICE_NAME;

/// The gRPC adapter of a [`LeaderboardService`].
#[derive(Debug, Clone)]
pub struct LeaderboardGrpc {
    service: LeaderboardService,
}

impl LeaderboardGrpc {
    /// The adapter over `service`.
    pub fn new(service: LeaderboardService) -> Self {
        LeaderboardGrpc { service }
    }
}

/// `service` as a tonic service with this workspace's message limits.
pub fn leaderboard_service(service: LeaderboardService) -> LeaderboardServer<LeaderboardGrpc> {
    LeaderboardServer::new(LeaderboardGrpc::new(service))
        .max_decoding_message_size(MAX_MESSAGE_BYTES)
        .max_encoding_message_size(MAX_MESSAGE_BYTES)
}

/// A router serving `service` as `tpmddn.v1.Leaderboard`, with gRPC health (SERVING) and
/// reflection; serve it with [`tpmddn_proto::serve_router`].
pub async fn leaderboard_router(
    service: LeaderboardService,
) -> Result<(Router, HealthReporter), ServeError> {
    tpmddn_proto::grpc_router(
        Routes::new(leaderboard_service(service)),
        &[LEADERBOARD_SERVICE_NAME],
    )
    .await
}

// ---------------------------------------------------------------------------------------------
// Wire → domain.

/// The domain request of a `SubmitRequest`; an unknown or unspecified action is
/// `InvalidArgument` naming its field (`episodes[2].steps[7].action`).
pub fn request_from_wire(r: pb::SubmitRequest) -> Result<SubmissionRequest, CoreError> {
    let episodes = r
        .episodes
        .into_iter()
        .enumerate()
        .map(|(i, e)| {
            let steps = e
                .steps
                .into_iter()
                .enumerate()
                .map(|(j, s)| {
                    Ok(ReplayStep {
                        action: action_from_wire(
                            s.action,
                            &format!("episodes[{i}].steps[{j}].action"),
                        )?,
                        subtask_index: s.subtask_index,
                    })
                })
                .collect::<Result<Vec<_>, CoreError>>()?;
            Ok(EpisodeActions {
                episode_id: e.episode_id,
                steps,
            })
        })
        .collect::<Result<Vec<_>, CoreError>>()?;
    Ok(SubmissionRequest {
        participant: r.participant,
        method: r.method,
        description: r.description,
        split: r.split,
        declared: DeclaredColumns {
            zero_shot: r.zero_shot,
            large_model_inference: r.large_model_inference,
            explicit_history: r.explicit_history,
        },
        episodes,
    })
}

/// The ranking of a wire `RankBy` (`UNSPECIFIED` is SR; unknown numbers are
/// `InvalidArgument`).
pub fn rank_by_from_wire(value: i32) -> Result<RankBy, CoreError> {
    match pb::RankBy::try_from(value) {
        Ok(pb::RankBy::Unspecified | pb::RankBy::Sr) => Ok(RankBy::Sr),
        Ok(pb::RankBy::Isr) => Ok(RankBy::Isr),
        Ok(pb::RankBy::Ispl) => Ok(RankBy::Ispl),
        Err(_) => Err(CoreError::invalid_argument(format!(
            "rank_by: {value} is not a ranking (RANK_BY_SR, RANK_BY_ISR, RANK_BY_ISPL)"
        ))),
    }
}

// ---------------------------------------------------------------------------------------------
// Domain → wire.

fn state_to_wire(s: SubmissionState) -> pb::SubmissionState {
    match s {
        SubmissionState::Pending => pb::SubmissionState::Pending,
        SubmissionState::Scoring => pb::SubmissionState::Scoring,
        SubmissionState::Scored => pb::SubmissionState::Scored,
        SubmissionState::Rejected => pb::SubmissionState::Rejected,
    }
}

/// The wire form of a submission.
pub fn submission_to_wire(v: &SubmissionView) -> pb::Submission {
    pb::Submission {
        submission_id: v.submission_id.clone(),
        state: state_to_wire(v.state) as i32,
        participant: v.participant.clone(),
        method: v.method.clone(),
        description: v.description.clone(),
        split: v.split.clone(),
        metrics: v.metrics.as_ref().map(|m| {
            metrics_to_wire(&MetricsView {
                metrics: m.clone(),
                usage: ReasonerUsage::default(),
            })
        }),
        episodes: v
            .episodes
            .iter()
            .map(|r| record_to_wire(&EpisodeRecordView::without_cost(r.clone())))
            .collect(),
        submitted_at: Some(timestamp(v.submitted_ms)),
        scored_at: v.scored_ms.map(timestamp),
        error: v.error.as_ref().map(|e| pb::ErrorDetail {
            kind: e.code.clone(),
            message: e.message.clone(),
            field: String::new(),
        }),
        zero_shot: v.zero_shot,
        large_model_inference: v.large_model_inference,
        explicit_history: v.explicit_history,
    }
}

/// The wire form of a leaderboard page.
pub fn leaderboard_to_wire(v: &LeaderboardView) -> pb::ListEntriesResponse {
    pb::ListEntriesResponse {
        entries: v
            .entries
            .iter()
            .map(|e| pb::LeaderboardEntry {
                rank: e.rank,
                submission: Some(submission_to_wire(&e.submission)),
            })
            .collect(),
        next_page_token: v.next_page_token.clone(),
    }
}

// ---------------------------------------------------------------------------------------------
// The service.

fn status(e: CoreError) -> Status {
    server_status(&e)
}

#[tonic::async_trait]
impl Leaderboard for LeaderboardGrpc {
    async fn submit(
        &self,
        request: Request<pb::SubmitRequest>,
    ) -> Result<Response<pb::Submission>, Status> {
        let r = request.into_inner();
        let span = tracing::info_span!("Submit", split = %r.split, participant = %r.participant);
        let request = request_from_wire(r).map_err(status)?;
        let submission = self
            .service
            .submit(request)
            .instrument(span)
            .await
            .map_err(status)?;
        Ok(Response::new(submission_to_wire(&submission)))
    }

    async fn get_submission(
        &self,
        request: Request<pb::GetSubmissionRequest>,
    ) -> Result<Response<pb::Submission>, Status> {
        let r = request.into_inner();
        let span = tracing::info_span!("GetSubmission", submission_id = %r.submission_id);
        let submission = self
            .service
            .get(&r.submission_id, r.include_episodes)
            .instrument(span)
            .await
            .map_err(status)?;
        Ok(Response::new(submission_to_wire(&submission)))
    }

    async fn list_entries(
        &self,
        request: Request<pb::ListEntriesRequest>,
    ) -> Result<Response<pb::ListEntriesResponse>, Status> {
        let r = request.into_inner();
        let span = tracing::info_span!("ListEntries", split = %r.split);
        let rank_by = rank_by_from_wire(r.rank_by).map_err(status)?;
        let page = self
            .service
            .leaderboard(&r.split, rank_by, r.page_size, &r.page_token)
            .instrument(span)
            .await
            .map_err(status)?;
        Ok(Response::new(leaderboard_to_wire(&page)))
    }
}
