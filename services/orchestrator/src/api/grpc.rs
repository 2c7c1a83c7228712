//! The `tpmddn.v1.Episodes` gRPC service over a [`RunManager`]: thin handlers (wire →
//! [`super::model`] → manager call → wire), errors through the core error table
//! ([`tpmddn_proto::server_status`]), and [`episodes_router`] with health and reflection.

use std::pin::Pin;

use tokio_stream::Stream;
use tokio_stream::wrappers::ReceiverStream;
use tonic::service::Routes;
use tonic::transport::server::Router;
use tonic::{Request, Response, Status};
use tonic_health::server::HealthReporter;
use tpmddn_core::CoreError;
use tpmddn_core::runs::RunState;
use tpmddn_proto::convert::{action_to_wire, feedback_to_wire};
use tpmddn_proto::decision::target_memory_to_wire;
use tpmddn_proto::v1 as pb;
use tpmddn_proto::v1::episodes_server::{Episodes, EpisodesServer};
use tpmddn_proto::{MAX_MESSAGE_BYTES, ServeError, server_status};
use tracing::Instrument;

pub use tpmddn_api::{metrics_to_wire, record_to_wire, timestamp};

use super::manager::RunManager;
use super::model::{
    AgentSpecBody, CustomEpisodeBody, DatasetSelection, EpisodeScene, GeneratedScene, HouseJson,
    IthorScene, PlannerBody, ReasonerBody, RunEvent, RunEventKind, RunView, SceneSourceBody,
    SubmitRun, SubtaskGoal, TrajectoryView,
};
use super::submitter::Submitter;
use crate::executor::{Capabilities, StatusJudgement, StepRecord, Tempo, TopDownPicture};

/// Fully-qualified gRPC name of the episodes service (`tpmddn.v1.Episodes`).
pub const EPISODES_SERVICE_NAME: &str = tpmddn_proto::v1::episodes_server::SERVICE_NAME;

/// The gRPC adapter of a [`RunManager`].
#[derive(Debug, Clone)]
pub struct EpisodesGrpc {
    manager: RunManager,
}

impl EpisodesGrpc {
    /// The service over `manager`.
    pub fn new(manager: RunManager) -> Self {
        EpisodesGrpc { manager }
    }
}

/// `manager` as a tonic service with this workspace's message limits.
pub fn episodes_service(manager: RunManager) -> EpisodesServer<EpisodesGrpc> {
    EpisodesServer::new(EpisodesGrpc::new(manager))
        .max_decoding_message_size(MAX_MESSAGE_BYTES)
        .max_encoding_message_size(MAX_MESSAGE_BYTES)
}

/// A router serving `manager` as `tpmddn.v1.Episodes`, with gRPC health (SERVING) and
/// reflection; serve it with [`tpmddn_proto::serve_router`].
pub async fn episodes_router(manager: RunManager) -> Result<(Router, HealthReporter), ServeError> {
    tpmddn_proto::grpc_router(
        Routes::new(episodes_service(manager)),
        &[EPISODES_SERVICE_NAME],
    )
    .await
}

// ---------------------------------------------------------------------------------------------
// Wire → model.

fn scene_from_wire(s: pb::SceneSource) -> SceneSourceBody {
    use pb::scene_source::Source;
    let mut body = SceneSourceBody::default();
    match s.source {
        Some(Source::Generated(g)) => {
            body.generated = Some(GeneratedScene {
                seed: g.seed,
                rooms: g.rooms,
                asset_split: g.asset_split,
            });
        }
        Some(Source::HouseJson(h)) => {
            body.house_json = Some(HouseJson {
                name: h.name,
                json: h.json,
            });
        }
        Some(Source::Ithor(i)) => body.ithor = Some(IthorScene { scene: i.scene }),
        Some(Source::Episode(e)) => {
            body.episode = Some(EpisodeScene {
                split: e.split,
                episode_id: e.episode_id,
            });
        }
        None => {}
    }
    body
}

impl From<pb::SubmitRunRequest> for SubmitRun {
    /// The request as the API's model; validation happens in [`SubmitRun::to_spec`].
    fn from(r: pb::SubmitRunRequest) -> Self {
        use pb::submit_run_request::Episodes as E;
        let (dataset, custom) = match r.episodes {
            Some(E::Dataset(d)) => (
                Some(DatasetSelection {
                    split: d.split,
                    episode_ids: d.episode_ids,
                    limit: d.limit,
                }),
                None,
            ),
            Some(E::Custom(c)) => (
                None,
                Some(CustomEpisodeBody {
                    instruction: c.instruction,
                    scene: c.scene.map(scene_from_wire),
                    start_pose: c.start_pose.map(Into::into),
                    start_seed: c.start_seed,
                    goals: c
                        .goals
                        .into_iter()
                        .map(|g| SubtaskGoal {
                            text: g.text,
                            object_types: g.object_types,
                        })
                        .collect(),
                }),
            ),
            None => (None, None),
        };
        let agent = r
            .agent
            .map_or_else(AgentSpecBody::default, |a| AgentSpecBody {
                method: a.method,
                reasoner: a.reasoner.map(|s| ReasonerBody {
                    backend: s.backend,
                    model: s.model,
                    temperature: s.temperature,
                    seed: s.seed,
                }),
                segmenter: a.segmenter,
                planner: a.planner.map(|p| PlannerBody {
                    tau_obs_m: p.tau_obs_m,
                    n_waypoint: p.n_waypoint,
                    n_block: p.n_block,
                    block_segment_waypoints: p.block_segment_waypoints,
                    block_correct: p.block_correct,
                    beyond_correct: p.beyond_correct,
                    move_step_m: p.move_step_m,
                    rotate_step_deg: p.rotate_step_deg,
                    agent_radius_m: p.agent_radius_m,
                    loop_radius_m: p.loop_radius_m,
                    loop_repeats: p.loop_repeats,
                }),
                n_tolerance: a.n_tolerance,
                policy: a.policy,
            });
        SubmitRun {
            dataset,
            custom,
            agent,
            max_steps: r.max_steps,
            success_distance_m: r.success_distance_m,
            repeats: r.repeats,
            seed: r.seed,
            label: r.label,
            request_id: r.request_id,
        }
    }
}

/// Run states from the wire (`UNSPECIFIED` and unknown numbers are `InvalidArgument`; at most
/// one entry per state).
pub fn states_from_wire(states: &[i32]) -> Result<Vec<RunState>, CoreError> {
    tpmddn_core::limits::check_items("states", states.len(), RunState::ALL.len())?;
    states
        .iter()
        .map(|&s| match pb::RunState::try_from(s) {
            Ok(pb::RunState::Queued) => Ok(RunState::Queued),
            Ok(pb::RunState::Running) => Ok(RunState::Running),
            Ok(pb::RunState::Succeeded) => Ok(RunState::Succeeded),
            Ok(pb::RunState::Degraded) => Ok(RunState::Degraded),
            Ok(pb::RunState::Failed) => Ok(RunState::Failed),
            Ok(pb::RunState::Cancelled) => Ok(RunState::Cancelled),
            _ => Err(CoreError::invalid_argument(format!(
                "states: {s} is not a run state"
            ))),
        })
        .collect()
}

// ---------------------------------------------------------------------------------------------
// Model → wire.

fn scene_to_wire(s: &SceneSourceBody) -> pb::SceneSource {
    use pb::scene_source::Source;
    let source = if let Some(g) = &s.generated {
        Some(Source::Generated(pb::GeneratedScene {
            seed: g.seed,
            rooms: g.rooms,
            asset_split: g.asset_split.clone(),
        }))
    } else if let Some(h) = &s.house_json {
        Some(Source::HouseJson(pb::HouseJson {
            name: h.name.clone(),
            json: h.json.clone(),
        }))
    } else if let Some(i) = &s.ithor {
        Some(Source::Ithor(pb::IthorScene {
            scene: i.scene.clone(),
        }))
    } else {
        s.episode.as_ref().map(|e| {
            Source::Episode(pb::EpisodeScene {
                split: e.split.clone(),
                episode_id: e.episode_id.clone(),
            })
        })
    };
    pb::SceneSource { source }
}

/// The wire form of a request (for `Run.request`).
pub fn request_to_wire(r: &SubmitRun) -> pb::SubmitRunRequest {
    use pb::submit_run_request::Episodes as E;
    let episodes = if let Some(d) = &r.dataset {
        Some(E::Dataset(pb::DatasetSelection {
            split: d.split.clone(),
            episode_ids: d.episode_ids.clone(),
            limit: d.limit,
        }))
    } else {
        r.custom.as_ref().map(|c| {
            E::Custom(pb::CustomEpisode {
                instruction: c.instruction.clone(),
                scene: c.scene.as_ref().map(scene_to_wire),
                start_pose: c.start_pose.map(Into::into),
                start_seed: c.start_seed,
                goals: c
                    .goals
                    .iter()
                    .map(|g| pb::SubtaskGoal {
                        text: g.text.clone(),
                        object_types: g.object_types.clone(),
                    })
                    .collect(),
            })
        })
    };
    let a = &r.agent;
    pb::SubmitRunRequest {
        episodes,
        agent: Some(pb::AgentSpec {
            method: a.method.clone(),
            reasoner: a.reasoner.as_ref().map(|s| pb::ReasonerSpec {
                backend: s.backend.clone(),
                model: s.model.clone(),
                temperature: s.temperature,
                seed: s.seed,
            }),
            segmenter: a.segmenter.clone(),
            planner: a.planner.map(super::model::planner_to_wire),
            body: None,
            n_tolerance: a.n_tolerance,
            policy: a.policy.clone(),
        }),
        max_steps: r.max_steps,
        success_distance_m: r.success_distance_m,
        repeats: r.repeats,
        seed: r.seed,
        label: r.label.clone(),
        request_id: r.request_id.clone(),
    }
}

fn state_to_wire(s: RunState) -> pb::RunState {
    match s {
        RunState::Queued => pb::RunState::Queued,
        RunState::Running => pb::RunState::Running,
        RunState::Succeeded => pb::RunState::Succeeded,
        RunState::Degraded => pb::RunState::Degraded,
        RunState::Failed => pb::RunState::Failed,
        RunState::Cancelled => pb::RunState::Cancelled,
    }
}

/// The wire form of a run.
pub fn run_to_wire(v: &RunView) -> pb::Run {
    pb::Run {
        run_id: v.run_id.clone(),
        state: state_to_wire(v.state) as i32,
        request: Some(request_to_wire(&v.request)),
        episodes_total: v.episodes_total,
        episodes_done: v.episodes_done,
        episodes_failed: v.episodes_failed,
        metrics: v.metrics.as_ref().map(metrics_to_wire),
        episodes: v.episodes.iter().map(record_to_wire).collect(),
        created_at: Some(timestamp(v.created_ms)),
        started_at: v.started_ms.map(timestamp),
        finished_at: v.finished_ms.map(timestamp),
        error: v.error.as_ref().map(|e| pb::ErrorDetail {
            kind: e.code.clone(),
            message: e.message.clone(),
            field: String::new(),
        }),
    }
}

fn step_to_wire(s: &StepRecord) -> pb::TrajectoryStep {
    pb::TrajectoryStep {
        step: s.step,
        action: action_to_wire(s.action),
        feedback: feedback_to_wire(s.feedback),
        pose: Some(s.pose.into()),
        tempo: match s.tempo {
            Tempo::Unspecified => pb::Tempo::Unspecified,
            Tempo::Slow => pb::Tempo::Slow,
            Tempo::Fast => pb::Tempo::Fast,
        } as i32,
        subtask_index: s.subtask_index,
    }
}

fn status_to_wire(j: &StatusJudgement) -> pb::StatusEvent {
    pb::StatusEvent {
        step: j.step,
        completed_subtask: j.completed_subtask,
        reason: j.reason.clone(),
        status: j.status.clone(),
    }
}

/// The wire form of a run event.
pub fn event_to_wire(e: &RunEvent) -> pb::RunEvent {
    use pb::run_event::Event;
    let event = match &e.event {
        RunEventKind::Run(r) => Event::Run(run_to_wire(r)),
        RunEventKind::EpisodeStarted {
            episode_id,
            repeat,
            subtasks,
        } => Event::EpisodeStarted(pb::EpisodeStarted {
            episode_id: episode_id.clone(),
            repeat: *repeat,
            subtasks: subtasks.iter().cloned().map(Into::into).collect(),
        }),
        RunEventKind::EpisodeStep {
            episode_id,
            repeat,
            step,
        } => Event::EpisodeStep(pb::EpisodeStep {
            episode_id: episode_id.clone(),
            repeat: *repeat,
            step: Some(step_to_wire(step)),
        }),
        RunEventKind::Status { judgement, .. } => Event::Status(status_to_wire(judgement)),
        RunEventKind::EpisodeFinished(r) => Event::EpisodeFinished(record_to_wire(r)),
    };
    pb::RunEvent {
        run_id: e.run_id.clone(),
        sequence: e.sequence,
        at: Some(timestamp(e.at_ms)),
        event: Some(event),
    }
}

/// The wire form of a trajectory.
pub fn trajectory_to_wire(t: &TrajectoryView) -> pb::Trajectory {
    pb::Trajectory {
        run_id: t.run_id.clone(),
        episode_id: t.episode_id.clone(),
        repeat: t.repeat,
        house_id: t.house_id.clone(),
        instruction: t.instruction.clone(),
        subtasks: t.subtasks.iter().cloned().map(Into::into).collect(),
        start_pose: Some(t.start_pose.into()),
        steps: t.steps.iter().map(step_to_wire).collect(),
        targets: t.targets.iter().map(target_memory_to_wire).collect(),
        status_events: t.status_events.iter().map(status_to_wire).collect(),
        record: Some(record_to_wire(&t.record)),
    }
}

fn top_down_to_wire(p: TopDownPicture) -> pb::TopDownImage {
    pb::TopDownImage {
        png: p.png,
        width: p.width,
        height: p.height,
        metres_per_pixel: p.metres_per_pixel,
        left_x: p.left_x,
        top_z: p.top_z,
    }
}

fn capabilities_to_wire(c: Capabilities) -> pb::Capabilities {
    pb::Capabilities {
        methods: c
            .methods
            .into_iter()
            .map(|m| pb::MethodInfo {
                name: m.name,
                description: m.description,
            })
            .collect(),
        reasoner_backends: c.reasoner_backends,
        segmenters: c.segmenters,
        dataset_splits: Default::default(),
    }
}

// ---------------------------------------------------------------------------------------------
// The service.

fn status(e: CoreError) -> Status {
    server_status(&e)
}

/// Who sent `request`: its `authorization: Bearer TOKEN` metadata, else its peer address.
fn submitter_of<T>(request: &Request<T>) -> Submitter {
    Submitter::of(
        request
            .metadata()
            .get("authorization")
            .map(|v| v.as_bytes()),
        request.remote_addr().map(|a| a.ip()),
    )
}

type EventStream = Pin<Box<dyn Stream<Item = Result<pb::RunEvent, Status>> + Send + 'static>>;

#[tonic::async_trait]
impl Episodes for EpisodesGrpc {
    async fn submit_run(
        &self,
        request: Request<pb::SubmitRunRequest>,
    ) -> Result<Response<pb::Run>, Status> {
        let submitter = submitter_of(&request);
        let body = SubmitRun::from(request.into_inner());
        let span = tracing::info_span!("SubmitRun", request_id = %body.request_id);
        let run = self
            .manager
            .submit(body, &submitter)
            .instrument(span)
            .await
            .map_err(status)?;
        Ok(Response::new(run_to_wire(&run)))
    }

    async fn list_runs(
        &self,
        request: Request<pb::ListRunsRequest>,
    ) -> Result<Response<pb::ListRunsResponse>, Status> {
        let r = request.into_inner();
        let states = states_from_wire(&r.states).map_err(status)?;
        let page = self
            .manager
            .list(&states, r.page_size, &r.page_token)
            .await
            .map_err(status)?;
        Ok(Response::new(pb::ListRunsResponse {
            runs: page.runs.iter().map(run_to_wire).collect(),
            next_page_token: page.next_page_token,
        }))
    }

    async fn get_run(
        &self,
        request: Request<pb::GetRunRequest>,
    ) -> Result<Response<pb::Run>, Status> {
        let r = request.into_inner();
        let span = tracing::info_span!("GetRun", run_id = %r.run_id);
        let run = self
            .manager
            .get(&r.run_id, r.include_episodes)
            .instrument(span)
            .await
            .map_err(status)?;
        Ok(Response::new(run_to_wire(&run)))
    }

    type WatchRunStream = EventStream;

    async fn watch_run(
        &self,
        request: Request<pb::WatchRunRequest>,
    ) -> Result<Response<Self::WatchRunStream>, Status> {
        use tokio_stream::StreamExt;
        let r = request.into_inner();
        let events = self
            .manager
            .watch(&r.run_id, r.include_steps)
            .await
            .map_err(status)?;
        let stream = ReceiverStream::new(events).map(|e| Ok(event_to_wire(&e)));
        Ok(Response::new(Box::pin(stream)))
    }

    async fn cancel_run(
        &self,
        request: Request<pb::CancelRunRequest>,
    ) -> Result<Response<pb::Run>, Status> {
        let r = request.into_inner();
        let span = tracing::info_span!("CancelRun", run_id = %r.run_id);
        let run = self
            .manager
            .cancel(&r.run_id)
            .instrument(span)
            .await
            .map_err(status)?;
        Ok(Response::new(run_to_wire(&run)))
    }

    async fn get_trajectory(
        &self,
        request: Request<pb::GetTrajectoryRequest>,
    ) -> Result<Response<pb::Trajectory>, Status> {
        let r = request.into_inner();
        let span =
            tracing::info_span!("GetTrajectory", run_id = %r.run_id, episode_id = %r.episode_id);
        let run = self
            .manager
            .episode(&r.run_id, &r.episode_id, r.repeat)
            .instrument(span)
            .await
            .map_err(status)?;
        Ok(Response::new(trajectory_to_wire(&TrajectoryView::new(
            &r.run_id, &run,
        ))))
    }

    async fn get_top_down(
        &self,
        request: Request<pb::GetTopDownRequest>,
    ) -> Result<Response<pb::TopDownImage>, Status> {
        let r = request.into_inner();
        let span =
            tracing::info_span!("GetTopDown", run_id = %r.run_id, episode_id = %r.episode_id);
        let picture = self
            .manager
            .top_down(&r.run_id, &r.episode_id, r.repeat, r.max_side_px)
            .instrument(span)
            .await
            .map_err(status)?;
        Ok(Response::new(top_down_to_wire(picture)))
    }

    async fn get_capabilities(
        &self,
        _request: Request<pb::GetCapabilitiesRequest>,
    ) -> Result<Response<pb::Capabilities>, Status> {
        Ok(Response::new(capabilities_to_wire(
            self.manager.capabilities(),
        )))
    }
}
