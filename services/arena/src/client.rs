//! The other end of the Arena for a Rust agent: [`play`] drives any bench [`Agent`]
//! (AWMSystem, the reference agents) through an evaluation over `tpmddn.v1.Arena`, giving it
//! only what the Arena sends: the instruction, frames and poses relative to the start, each
//! action's feedback, panoramas on request.

use std::collections::{HashMap, VecDeque};
use std::sync::Arc;

use async_trait::async_trait;
use tokio::sync::{Mutex, mpsc};
use tokio_stream::wrappers::ReceiverStream;
use tonic::Request;
use tonic::metadata::MetadataValue;
use tonic::transport::Channel;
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

/// One slot's inbound messages: the begin, observations, panoramas and end of the episodes the
/// play loop hands it, in the order they arrived.
struct SlotInbound {
    messages: mpsc::UnboundedReceiver<pb::ArenaMessage>,
    /// Messages that arrived while a panorama was awaited.
    early: VecDeque<pb::ArenaMessage>,
}

/// The Arena as the [`Simulator`] under one slot's agent's [`Sensors`]: the current frame is
/// the last observation's, a panorama is a LookAround; nothing else is offered (no ground
/// truth).
struct ArenaSensors {
    inbound: Mutex<SlotInbound>,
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
    /// The slot's next message; `None` once the play loop is done with the slot.
    async fn next(&self) -> Option<pb::ArenaMessage> {
        let mut inbound = self.inbound.lock().await;
        match inbound.early.pop_front() {
            Some(m) => Some(m),
            None => inbound.messages.recv().await,
        }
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
        let mut inbound = self.inbound.lock().await;
        loop {
            let m = inbound.messages.recv().await.ok_or_else(closed)?;
            match m.message {
                Some(arena_message::Message::Panorama(p)) if p.episode_id == episode_id => {
                    return p
                        .views
                        .iter()
                        .enumerate()
                        .map(|(i, v)| frame_of(v, &self.sensors, &format!("panorama.views[{i}]")))
                        .collect();
                }
                _ => inbound.early.push_back(m),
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

/// Plays evaluation `evaluation` with `agents`, one episode at a time each (start the
/// evaluation with a concurrency of at most `agents.len()`), over `client` with `token`;
/// `on_record` sees each episode's record as it ends. Each agent plays in a task of its own,
/// so agents run in parallel; they are given back with what the evaluation gave.
pub async fn play(
    client: &mut ArenaClient<Channel>,
    token: &str,
    evaluation: &pb::Evaluation,
    agents: Vec<Box<dyn Agent>>,
    on_record: &mut (dyn FnMut(&pb::EpisodeRecord) + Send),
) -> Result<(Played, Vec<Box<dyn Agent>>), CoreError> {
    if agents.is_empty() {
        return Err(CoreError::invalid_argument("agents: at least one"));
    }
    let sensors_spec = evaluation
        .sensors
        .ok_or_else(|| CoreError::internal("the evaluation names no sensors"))?;
    let (outbound, rx) = mpsc::channel(4 + agents.len());
    outbound
        .send(pb::AgentMessage {
            message: Some(agent_message::Message::Attach(pb::Attach {
                evaluation_id: evaluation.evaluation_id.clone(),
            })),
        })
        .await
        .map_err(|_| closed())?;
    let mut inbound = client
        .play(authorized(ReceiverStream::new(rx), token)?)
        .await
        .map_err(|s| error_from_status(&s))?
        .into_inner();
    // One task a slot, fed the messages of the episodes it plays.
    let mut slots = Vec::with_capacity(agents.len());
    let mut tasks = tokio::task::JoinSet::new();
    for (slot, agent) in agents.into_iter().enumerate() {
        let (tx, messages) = mpsc::unbounded_channel();
        let sensors = Arc::new(ArenaSensors {
            inbound: Mutex::new(SlotInbound {
                messages,
                early: VecDeque::new(),
            }),
            outbound: outbound.clone(),
            sensors: sensors_spec,
            current: std::sync::Mutex::new(None),
        });
        let split = evaluation.split.clone();
        tasks.spawn(async move { (slot, play_slot(agent, sensors, &split).await) });
        slots.push(Some(tx));
    }
    drop(outbound);
    let mut playing: HashMap<String, usize> = HashMap::new();
    let mut free: Vec<usize> = (0..slots.len()).rev().collect();
    let mut records = Vec::new();
    let routed: Result<pb::Evaluation, CoreError> = loop {
        let message = tokio::select! {
            m = inbound.message() => match m {
                Ok(Some(m)) => m,
                Ok(None) => break Err(closed()),
                Err(s) => break Err(error_from_status(&s)),
            },
            // A slot that ends early failed: stop the evaluation's play with its error.
            Some(done) = tasks.join_next() => {
                break Err(slot_failure(done));
            }
        };
        let (episode_id, ends) = match &message.message {
            Some(arena_message::Message::Begin(b)) => (b.episode_id.clone(), false),
            Some(arena_message::Message::Observation(o)) => (o.episode_id.clone(), false),
            Some(arena_message::Message::Panorama(p)) => (p.episode_id.clone(), false),
            Some(arena_message::Message::End(e)) => {
                if let Some(r) = &e.record {
                    on_record(r);
                    records.push(r.clone());
                }
                (e.episode_id.clone(), true)
            }
            Some(arena_message::Message::EvaluationEnd(end)) => {
                break end.evaluation.clone().ok_or_else(|| {
                    CoreError::internal("an evaluation end without its evaluation")
                });
            }
            None => continue,
        };
        let slot = match playing.get(&episode_id) {
            Some(&slot) => slot,
            None if matches!(message.message, Some(arena_message::Message::Begin(_))) => {
                let Some(slot) = free.pop() else {
                    break Err(CoreError::invalid_argument(format!(
                        "the evaluation plays more episodes at once than the {} agents given",
                        slots.len()
                    )));
                };
                playing.insert(episode_id.clone(), slot);
                slot
            }
            // An end without a begin on this stream (a resume): nothing to hand on.
            None => continue,
        };
        if ends {
            playing.remove(&episode_id);
            free.push(slot);
        }
        if let Some(tx) = &slots[slot]
            && tx.send(message).is_err()
        {
            slots[slot] = None;
        }
    };
    // The slots end once their messages do; their agents come back.
    slots.clear();
    let mut agents: Vec<Option<Box<dyn Agent>>> = Vec::new();
    let mut failure = None;
    while let Some(done) = tasks.join_next().await {
        match done {
            Ok((slot, Ok(agent))) => {
                if agents.len() <= slot {
                    agents.resize_with(slot + 1, || None);
                }
                agents[slot] = Some(agent);
            }
            other => failure = failure.or(Some(slot_failure(other))),
        }
    }
    let evaluation = routed?;
    if let Some(e) = failure {
        return Err(e);
    }
    Ok((
        Played {
            evaluation,
            records,
        },
        agents.into_iter().flatten().collect(),
    ))
}

type SlotResult = Result<(usize, Result<Box<dyn Agent>, CoreError>), tokio::task::JoinError>;

/// Why a slot's task ended before the evaluation did.
fn slot_failure(done: SlotResult) -> CoreError {
    match done {
        Ok((slot, Err(e))) => CoreError::new(e.kind, format!("agent {slot}: {}", e.message)),
        Ok((slot, Ok(_))) => CoreError::internal(format!("agent {slot} stopped early")),
        Err(e) => CoreError::internal(format!("an agent's task failed: {e}")),
    }
}

/// Plays the episodes the play loop hands `sensors` with `agent`, until it hands no more.
async fn play_slot(
    mut agent: Box<dyn Agent>,
    link: Arc<ArenaSensors>,
    split: &str,
) -> Result<Box<dyn Agent>, CoreError> {
    let sensors_spec = link.sensors;
    let config = agent_config_of(&sensors_spec);
    let sim: &dyn Simulator = link.as_ref();
    let mut begin: Option<pb::EpisodeBegin> = None;
    let mut episode: Option<Episode> = None;
    let mut sensors: Option<Sensors<'_>> = None;
    while let Some(message) = link.next().await {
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
                    let ep = episode.insert(blind_episode(b, split, pose));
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
            Some(arena_message::Message::End(_)) => {
                if let Some(s) = sensors.as_ref() {
                    agent.finish(s).await.map_err(agent_error)?;
                }
                sensors = None;
            }
            _ => {}
        }
    }
    Ok(agent)
}
