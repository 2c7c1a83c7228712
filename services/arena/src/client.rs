//! The other end of the Arena for a Rust agent: [`play`] drives any bench [`Agent`]
//! (AWMSystem, the reference agents) through an evaluation over `tpmddn.v1.Arena`, giving it
//! only what the Arena sends: the instruction, frames and poses relative to the start, each
//! action's feedback, panoramas on request.

use std::sync::Arc;

use async_trait::async_trait;
use tokio::sync::{Mutex, mpsc};
use tokio_stream::wrappers::ReceiverStream;
use tonic::metadata::MetadataValue;
use tonic::transport::Channel;
use tonic::{Request, Streaming};
use tpmddn_bench::agents::{Agent, AgentTask, Sensors};
use tpmddn_bench::episode::{Episode, EpisodeHouse};
use tpmddn_bench::error::BenchError;
use tpmddn_core::ports::Simulator;
use tpmddn_core::scene::{SceneInfo, SessionInfo, SessionSpec, StepOutcome};
use tpmddn_core::{Action, AgentPose, CoreError, ErrorKind, Frame};
use tpmddn_proto::convert::{action_from_wire, action_to_wire, feedback_from_wire};
use tpmddn_proto::error_from_status;
use tpmddn_proto::v1 as pb;
use tpmddn_proto::v1::arena_client::ArenaClient;
use tpmddn_proto::v1::{agent_message, arena_message};

use crate::view::{agent_config_of, frame_of};

/// The house id an agent is told through the Arena (the Arena names no house).
pub const ARENA_HOUSE_ID: &str = "arena";

/// A request carrying `token` as `authorization: Bearer TOKEN`; `InvalidArgument` for a token
/// that cannot be a header value.
pub fn authorized<T>(message: T, token: &str) -> Result<Request<T>, CoreError> {
    let mut request = Request::new(message);
    let value: MetadataValue<_> = format!("Bearer {token}")
        .parse()
        .map_err(|_| CoreError::invalid_argument("token: not a valid header value"))?;
    request.metadata_mut().insert("authorization", value);
    Ok(request)
}

/// What an evaluation played by [`play`] gave.
#[derive(Debug, Clone, PartialEq)]
pub struct Played {
    /// The evaluation as it ended (state DONE, its metrics).
    pub evaluation: pb::Evaluation,
    /// Every episode's record, in the order they ended.
    pub records: Vec<pb::EpisodeRecord>,
}

/// The stream's two ends, shared by the play loop and the agent's sensors.
struct Wire {
    inbound: Streaming<pb::ArenaMessage>,
    /// Messages that arrived while a panorama was awaited.
    early: std::collections::VecDeque<pb::ArenaMessage>,
}

/// The Arena as the [`Simulator`] under an agent's [`Sensors`]: the current frame is the last
/// observation's, a panorama is a LookAround; nothing else is offered (no ground truth).
struct ArenaSensors {
    wire: Mutex<Wire>,
    outbound: mpsc::Sender<pb::AgentMessage>,
    sensors: pb::SensorSpec,
    current: std::sync::Mutex<Option<(String, u32, Frame)>>,
}

fn no_ground_truth(what: &str) -> CoreError {
    CoreError::new(
        ErrorKind::FailedPrecondition,
        format!("{what}: the Arena gives an agent its sensors only"),
    )
}

fn closed() -> CoreError {
    CoreError::new(ErrorKind::Unavailable, "the Arena stream ended")
}

impl ArenaSensors {
    async fn next(&self) -> Result<Option<pb::ArenaMessage>, CoreError> {
        let mut wire = self.wire.lock().await;
        if let Some(m) = wire.early.pop_front() {
            return Ok(Some(m));
        }
        wire.inbound
            .message()
            .await
            .map_err(|s| error_from_status(&s))
    }

    async fn send(&self, message: agent_message::Message) -> Result<(), CoreError> {
        self.outbound
            .send(pb::AgentMessage {
                message: Some(message),
            })
            .await
            .map_err(|_| closed())
    }

    fn current(&self) -> Result<(String, u32, Frame), CoreError> {
        self.current
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .clone()
            .ok_or_else(|| CoreError::new(ErrorKind::FailedPrecondition, "no observation yet"))
    }
}

#[async_trait]
impl Simulator for ArenaSensors {
    async fn create_session(&self, _spec: SessionSpec) -> Result<SessionInfo, CoreError> {
        Err(no_ground_truth("create_session"))
    }
    async fn reset(&self, _: &str, _: Option<AgentPose>) -> Result<SessionInfo, CoreError> {
        Err(no_ground_truth("reset"))
    }
    async fn step(&self, _: &str, _: Action) -> Result<StepOutcome, CoreError> {
        Err(no_ground_truth("step"))
    }
    async fn observe(&self, _: &str) -> Result<Frame, CoreError> {
        Ok(self.current()?.2)
    }
    async fn panorama(&self, _: &str) -> Result<Vec<Frame>, CoreError> {
        let (episode_id, step, _) = self.current()?;
        self.send(agent_message::Message::LookAround(pb::LookAround {
            episode_id: episode_id.clone(),
            step,
        }))
        .await?;
        let mut wire = self.wire.lock().await;
        loop {
            let m = wire
                .inbound
                .message()
                .await
                .map_err(|s| error_from_status(&s))?
                .ok_or_else(closed)?;
            match m.message {
                Some(arena_message::Message::Panorama(p)) if p.episode_id == episode_id => {
                    return p
                        .views
                        .iter()
                        .enumerate()
                        .map(|(i, v)| frame_of(v, &self.sensors, &format!("panorama.views[{i}]")))
                        .collect();
                }
                _ => wire.early.push_back(m),
            }
        }
    }
    async fn scene_info(&self, _: &str) -> Result<SceneInfo, CoreError> {
        Err(no_ground_truth("scene_info"))
    }
    async fn geodesic_distance(
        &self,
        _: &str,
        _: [f64; 2],
        _: [f64; 2],
    ) -> Result<Option<f64>, CoreError> {
        Err(no_ground_truth("geodesic_distance"))
    }
    async fn close_session(&self, _: &str) -> Result<(), CoreError> {
        Ok(())
    }
}

/// The episode an agent is told about through the Arena: its id, the split and the
/// instruction; no house, no subtasks (the ground truth stays on the server).
fn blind_episode(begin: &pb::EpisodeBegin, split: &str, start: AgentPose) -> Episode {
    Episode {
        episode_id: begin.episode_id.clone(),
        split: split.to_string(),
        house: EpisodeHouse {
            house_id: ARENA_HOUSE_ID.to_string(),
            generator_version: 0,
            seed: 0,
            rooms: 0,
            asset_split: String::new(),
            scene: None,
        },
        start_pose: start,
        start_room: String::new(),
        max_steps: begin.max_steps,
        instruction: begin.instruction.clone(),
        subtasks: Vec::new(),
        oracle_steps: 0,
    }
}

fn agent_error(e: BenchError) -> CoreError {
    match e {
        BenchError::Simulator(e) => e,
        other => CoreError::internal(other.to_string()),
    }
}

/// Plays evaluation `evaluation` (started with concurrency 1) with `agent`, over `client`
/// with `token`; `on_record` sees each episode's record as it ends.
pub async fn play(
    client: &mut ArenaClient<Channel>,
    token: &str,
    evaluation: &pb::Evaluation,
    agent: &mut dyn Agent,
    on_record: &mut (dyn FnMut(&pb::EpisodeRecord) + Send),
) -> Result<Played, CoreError> {
    let sensors_spec = evaluation
        .sensors
        .ok_or_else(|| CoreError::internal("the evaluation names no sensors"))?;
    let config = agent_config_of(&sensors_spec);
    let (outbound, rx) = mpsc::channel(4);
    outbound
        .send(pb::AgentMessage {
            message: Some(agent_message::Message::Attach(pb::Attach {
                evaluation_id: evaluation.evaluation_id.clone(),
            })),
        })
        .await
        .map_err(|_| closed())?;
    let inbound = client
        .play(authorized(ReceiverStream::new(rx), token)?)
        .await
        .map_err(|s| error_from_status(&s))?
        .into_inner();
    let link = Arc::new(ArenaSensors {
        wire: Mutex::new(Wire {
            inbound,
            early: Default::default(),
        }),
        outbound,
        sensors: sensors_spec,
        current: std::sync::Mutex::new(None),
    });
    let sim: &dyn Simulator = link.as_ref();
    let mut records = Vec::new();
    let mut begin: Option<pb::EpisodeBegin> = None;
    let mut episode: Option<Episode> = None;
    let mut sensors: Option<Sensors<'_>> = None;
    while let Some(message) = link.next().await? {
        match message.message {
            Some(arena_message::Message::Begin(b)) => {
                begin = Some(b);
                episode = None;
                sensors = None;
            }
            Some(arena_message::Message::Observation(o)) => {
                let frame = frame_of(
                    o.view
                        .as_ref()
                        .ok_or_else(|| CoreError::internal("observation without a view"))?,
                    &sensors_spec,
                    "observation.view",
                )?;
                let pose = frame.agent_pose;
                *link
                    .current
                    .lock()
                    .unwrap_or_else(std::sync::PoisonError::into_inner) =
                    Some((o.episode_id.clone(), o.step, frame));
                if o.step == 0 {
                    let b = begin
                        .as_ref()
                        .filter(|b| b.episode_id == o.episode_id)
                        .ok_or_else(|| {
                            CoreError::internal("an observation before its episode began")
                        })?;
                    let ep = episode.insert(blind_episode(b, &evaluation.split, pose));
                    let task = AgentTask {
                        episode: ep,
                        instruction: &b.instruction,
                        start_pose: pose,
                        max_steps: b.max_steps,
                        success_distance_m: sensors_spec.success_distance_m,
                        agent: &config,
                        repeat: 0,
                    };
                    agent.reset(&task).await.map_err(agent_error)?;
                    sensors = Some(Sensors::new(sim, ARENA_HOUSE_ID, pose));
                } else if let Some(s) = sensors.as_mut() {
                    s.record_step(StepOutcome {
                        action: action_from_wire(o.last_action, "observation.last_action")?,
                        feedback: feedback_from_wire(o.last_feedback, "observation.last_feedback")?,
                        pose,
                        steps_taken: o.step,
                    });
                }
                let s = sensors.as_mut().ok_or_else(|| {
                    CoreError::internal("an observation before its episode began")
                })?;
                let decision = agent.act(s).await.map_err(agent_error)?;
                let answer = match decision {
                    Some(d) => pb::AgentAction {
                        episode_id: o.episode_id.clone(),
                        step: o.step,
                        action: action_to_wire(d.action),
                        subtask_index: d.subtask.map(|i| i as u32),
                        give_up: false,
                    },
                    None => pb::AgentAction {
                        episode_id: o.episode_id.clone(),
                        step: o.step,
                        action: action_to_wire(Action::Done),
                        subtask_index: None,
                        give_up: true,
                    },
                };
                link.send(agent_message::Message::Action(answer)).await?;
            }
            Some(arena_message::Message::End(end)) => {
                if let Some(s) = sensors.as_ref() {
                    agent.finish(s).await.map_err(agent_error)?;
                }
                if let Some(r) = end.record {
                    on_record(&r);
                    records.push(r);
                }
                sensors = None;
            }
            Some(arena_message::Message::EvaluationEnd(end)) => {
                let evaluation = end.evaluation.ok_or_else(|| {
                    CoreError::internal("an evaluation end without its evaluation")
                })?;
                return Ok(Played {
                    evaluation,
                    records,
                });
            }
            Some(arena_message::Message::Panorama(_)) | None => {}
        }
    }
    Err(closed())
}
