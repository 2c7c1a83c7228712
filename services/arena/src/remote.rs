//! [`RemoteAgent`]: the bench [`Agent`] an Arena evaluation plays each episode with. It sends
//! the agent's sensors (what [`Sensors`] gives: frames and poses relative to the start) over the
//! evaluation's stream and waits for the answer within the phase's deadline, so the bench
//! evaluator scores the outside agent exactly as it scores any other.

use std::sync::Arc;
use std::time::Duration;

use async_trait::async_trait;
use tokio::sync::mpsc;
use tokio::time::Instant;
use tonic::Status;
use tpmddn_bench::agents::{Agent, AgentTask, Decision, Sensors};
use tpmddn_bench::error::BenchError;
use tpmddn_core::Action;
use tpmddn_proto::convert::{action_from_wire, action_to_wire, feedback_to_wire};
use tpmddn_proto::v1 as pb;
use tpmddn_proto::v1::arena_message::Message;

use crate::link::{Abandoned, Answer, Link};
use crate::view::view_of;

/// Largest subtask index a Done may declare (exclusive): instructions hold fewer subtasks.
pub const MAX_DECLARED_SUBTASKS: u32 = 16;

/// Plays one episode for the agent at the other end of a [`Link`].
pub struct RemoteAgent {
    link: Arc<Link>,
    name: String,
    index: u32,
    semantic: bool,
    run_length: bool,
    look_around: bool,
    deadline: Duration,
    episode_id: String,
    answers: Option<mpsc::Receiver<Answer>>,
    /// The episode's begin, and the stream generation it was last delivered on.
    begin: Option<(pb::ArenaMessage, Option<u64>)>,
    /// The observation awaiting an answer, and the generation it was last delivered on.
    pending: Option<(pb::ArenaMessage, u64)>,
}

impl RemoteAgent {
    /// The agent named `name` behind `link`, playing the evaluation's episode at `index`.
    pub fn new(link: Arc<Link>, name: &str, index: u32, sensors: &pb::SensorSpec) -> Self {
        RemoteAgent {
            link,
            name: name.to_string(),
            index,
            semantic: sensors.semantic,
            run_length: sensors.run_length,
            look_around: sensors.panorama_views > 0,
            deadline: Duration::from_millis(u64::from(sensors.step_deadline_ms)),
            episode_id: String::new(),
            answers: None,
            begin: None,
            pending: None,
        }
    }

    fn timed_out(&self, message: impl Into<String>) -> BenchError {
        BenchError::AgentTimedOut {
            episode: self.episode_id.clone(),
            message: message.into(),
        }
    }

    fn gone(&self) -> BenchError {
        self.timed_out("the agent's stream stayed away past the grace period")
    }

    /// Delivers `message` on the attached stream, after the episode's begin when that stream
    /// has not had it (a resumed stream); the episode times out when the agent stays away.
    /// Returns the generation of the stream that took both.
    async fn deliver(&mut self, message: pb::ArenaMessage) -> Result<u64, BenchError> {
        loop {
            if let Some((begin, on)) = self.begin.clone() {
                let now = self.link.generation();
                if on != Some(now) {
                    let got = self
                        .link
                        .send(begin)
                        .await
                        .map_err(|Abandoned| self.gone())?;
                    if let Some(b) = self.begin.as_mut() {
                        b.1 = Some(got);
                    }
                }
            }
            let got = self
                .link
                .send(message.clone())
                .await
                .map_err(|Abandoned| self.gone())?;
            if self.begin.as_ref().is_none_or(|(_, on)| *on == Some(got)) {
                return Ok(got);
            }
            // The stream changed between the begin and this message: deliver both again.
        }
    }

    /// Delivers the observation awaiting an answer again if the attached stream has not had
    /// it (a resume).
    async fn redeliver(&mut self) -> Result<(), BenchError> {
        if let Some((message, on)) = self.pending.clone()
            && on != self.link.generation()
            && self.link.is_attached()
        {
            let got = self.deliver(message.clone()).await?;
            self.pending = Some((message, got));
        }
        Ok(())
    }

    /// The next answer: within the deadline while a stream is attached (restarted whenever a
    /// stream attaches), within the grace period while none is.
    async fn answer(&mut self) -> Result<Answer, BenchError> {
        let mut changes = self.link.changes();
        let mut until = Instant::now() + self.deadline;
        loop {
            if self.link.is_abandoned() {
                return Err(self.gone());
            }
            let attached = changes.borrow_and_update().clone();
            let Some(answers) = self.answers.as_mut() else {
                return Err(BenchError::episode(
                    &self.episode_id,
                    "the episode has not begun",
                ));
            };
            // Away, the agent has the grace period to come back; attached, the deadline.
            let away = attached.out.is_none();
            let wake = if away {
                attached.since + self.link.grace()
            } else {
                until
            };
            tokio::select! {
                answer = answers.recv() => return answer.ok_or_else(|| self.gone()),
                changed = changes.changed() => {
                    if changed.is_err() {
                        return Err(self.gone());
                    }
                    // A stream attached or dropped: a resumed stream gets the observation
                    // again and a fresh deadline.
                    self.redeliver().await?;
                    until = Instant::now() + self.deadline;
                }
                () = tokio::time::sleep_until(wake) => {
                    if away {
                        self.link.abandon();
                        return Err(self.gone());
                    }
                    return Err(self.timed_out(format!(
                        "no answer within the step deadline of {} ms",
                        self.deadline.as_millis()
                    )));
                }
            }
        }
    }

    /// The decision of an action answer; a bad one ends the stream with a typed error (the
    /// evaluation goes on, the agent may come back and answer again).
    fn decision(&self, a: &pb::AgentAction) -> Result<Decision, Status> {
        let action = action_from_wire(a.action, "action.action")
            .map_err(|e| Status::invalid_argument(e.message))?;
        if let Some(i) = a.subtask_index {
            if action != Action::Done {
                return Err(Status::invalid_argument(
                    "action.subtask_index: only with ACTION_DONE",
                ));
            }
            if i >= MAX_DECLARED_SUBTASKS {
                return Err(Status::invalid_argument(format!(
                    "action.subtask_index: {i} is out of range (below {MAX_DECLARED_SUBTASKS})"
                )));
            }
        }
        Ok(Decision {
            action,
            subtask: a.subtask_index.map(|i| i as usize),
        })
    }
}

#[async_trait]
impl Agent for RemoteAgent {
    fn name(&self) -> &str {
        &self.name
    }

    async fn reset(&mut self, task: &AgentTask<'_>) -> Result<(), BenchError> {
        self.episode_id = task.episode.episode_id.clone();
        let begin = pb::EpisodeBegin {
            episode_id: self.episode_id.clone(),
            index: self.index,
            instruction: task.instruction.to_string(),
            max_steps: task.max_steps,
        };
        self.answers = Some(self.link.open_episode(&self.episode_id));
        let begin = pb::ArenaMessage {
            message: Some(Message::Begin(begin)),
        };
        self.begin = Some((begin.clone(), None));
        let got = self
            .link
            .send(begin)
            .await
            .map_err(|Abandoned| self.gone())?;
        self.begin = self.begin.take().map(|(b, _)| (b, Some(got)));
        Ok(())
    }

    async fn act(&mut self, sensors: &mut Sensors<'_>) -> Result<Option<Decision>, BenchError> {
        if self.link.is_abandoned() {
            return Err(self.gone());
        }
        let frame = sensors.observe().await?;
        let observation = pb::ArenaMessage {
            message: Some(Message::Observation(pb::Observation {
                episode_id: self.episode_id.clone(),
                step: sensors.steps,
                view: Some(view_of(frame, self.semantic, self.run_length)),
                last_action: sensors.last.map_or(0, |o| action_to_wire(o.action)),
                last_feedback: sensors.last.map_or(0, |o| feedback_to_wire(o.feedback)),
            })),
        };
        self.link.expect_answer(&self.episode_id, sensors.steps);
        let got = self.deliver(observation.clone()).await?;
        self.pending = Some((observation, got));
        loop {
            match self.answer().await? {
                Answer::Act(a) if a.give_up => return Ok(None),
                Answer::Act(a) => match self.decision(&a) {
                    Ok(d) => return Ok(Some(d)),
                    Err(status) => {
                        self.link.fail_stream(status).await;
                        self.link.expect_answer(&self.episode_id, sensors.steps);
                    }
                },
                Answer::LookAround(_) if !self.look_around => {
                    self.link
                        .fail_stream(Status::failed_precondition(
                            "look_around: this phase offers no LookAround (panorama_views 0)",
                        ))
                        .await;
                    self.link.expect_answer(&self.episode_id, sensors.steps);
                }
                Answer::LookAround(_) => {
                    let panorama = sensors.panorama().await?;
                    let views = panorama
                        .into_frames()
                        .map_err(BenchError::from)?
                        .into_iter()
                        .map(|f| view_of(f, self.semantic, self.run_length))
                        .collect();
                    self.link.expect_answer(&self.episode_id, sensors.steps);
                    self.deliver(pb::ArenaMessage {
                        message: Some(Message::Panorama(pb::Panorama {
                            episode_id: self.episode_id.clone(),
                            step: sensors.steps,
                            views,
                        })),
                    })
                    .await?;
                }
            }
        }
    }

    async fn finish(&mut self, _sensors: &Sensors<'_>) -> Result<(), BenchError> {
        self.link.close_episode(&self.episode_id);
        self.answers = None;
        self.pending = None;
        Ok(())
    }
}
