//! One running evaluation's link to its agent: the stream attached now (if any), the episodes
//! being played with what was last sent to each, and the routing of the agent's answers to the
//! episode they answer.
//!
//! A stream may drop and come back: while none is attached, senders wait up to the phase's
//! grace period (counted from the drop, or from the start for a stream never attached); past
//! it the evaluation is abandoned and its remaining episodes end as timed out.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use std::sync::{Mutex, MutexGuard, PoisonError};
use std::time::Duration;

use tokio::sync::{mpsc, watch};
use tokio::time::Instant;
use tonic::Status;
use tpmddn_proto::v1 as pb;
use tpmddn_proto::v1::agent_message;

/// What the server sends on a stream (an error ends the stream).
pub type Outbound = mpsc::Sender<Result<pb::ArenaMessage, Status>>;

/// An agent's answer, routed to the episode it answers.
#[derive(Debug, Clone, PartialEq)]
pub enum Answer {
    /// An action for the observation.
    Act(pb::AgentAction),
    /// A LookAround before answering.
    LookAround(pb::LookAround),
}

/// The stream attached now.
#[derive(Clone)]
pub(crate) struct Attached {
    pub(crate) out: Option<Outbound>,
    /// Incremented at every attach and detach.
    pub(crate) generation: u64,
    /// When the last stream went away (or the evaluation started).
    pub(crate) since: Instant,
}

/// One episode being played.
struct Slot {
    to_agent: mpsc::Sender<Answer>,
    /// The step an answer is awaited for; `None` while none is.
    awaiting: Option<u32>,
}

/// Why nothing can be sent any more: the agent stayed away past the grace period.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Abandoned;

/// The link of one running evaluation.
pub struct Link {
    evaluation_id: String,
    grace: Duration,
    attached: watch::Sender<Attached>,
    slots: Mutex<BTreeMap<String, Slot>>,
    abandoned: AtomicBool,
    /// Episodes scored so far.
    pub done: AtomicU32,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

impl Link {
    /// The link of evaluation `evaluation_id`, no stream attached yet, waiting up to `grace`
    /// for one.
    pub fn new(evaluation_id: &str, grace: Duration) -> Self {
        let (attached, _) = watch::channel(Attached {
            out: None,
            generation: 0,
            since: Instant::now(),
        });
        Link {
            evaluation_id: evaluation_id.to_string(),
            grace,
            attached,
            slots: Mutex::new(BTreeMap::new()),
            abandoned: AtomicBool::new(false),
            done: AtomicU32::new(0),
        }
    }

    /// The evaluation's id.
    pub fn evaluation_id(&self) -> &str {
        &self.evaluation_id
    }

    /// The grace period a dropped stream has to come back.
    pub fn grace(&self) -> Duration {
        self.grace
    }

    /// Gives up on the agent (it stayed away past the grace period, or cancelled): whoever
    /// waits for it stops waiting, and the attached stream ends.
    pub fn abandon(&self) {
        self.abandoned.store(true, Ordering::SeqCst);
        self.attached.send_modify(|a| {
            a.out = None;
            a.generation += 1;
        });
    }

    /// Whether the agent stayed away past the grace period.
    pub fn is_abandoned(&self) -> bool {
        self.abandoned.load(Ordering::SeqCst)
    }

    /// Attaches the stream `out` (each running episode then sends it its begin and the
    /// observation awaiting an answer: a resume); `FailedPrecondition` while another stream
    /// is attached, or when the evaluation was abandoned.
    pub fn attach(&self, out: Outbound) -> Result<(), Status> {
        if self.is_abandoned() {
            return Err(Status::failed_precondition(format!(
                "evaluation {}: the agent stayed away past the grace period; its remaining \
                 episodes were scored as failures",
                self.evaluation_id
            )));
        }
        let mut taken = false;
        self.attached.send_if_modified(|a| {
            if a.out.as_ref().is_some_and(|o| !o.is_closed()) {
                taken = true;
                return false;
            }
            a.out = Some(out.clone());
            a.generation += 1;
            true
        });
        if taken {
            return Err(Status::failed_precondition(format!(
                "evaluation {}: another stream is playing it",
                self.evaluation_id
            )));
        }
        Ok(())
    }

    /// Detaches `out` if it is the stream attached now.
    pub fn detach(&self, out: &Outbound) {
        self.attached.send_if_modified(|a| {
            if a.out.as_ref().is_some_and(|o| o.same_channel(out)) {
                a.out = None;
                a.generation += 1;
                a.since = Instant::now();
                true
            } else {
                false
            }
        });
    }

    /// Ends the attached stream with `status` (a protocol error); the evaluation goes on and
    /// the agent may come back within the grace period.
    pub async fn fail_stream(&self, status: Status) {
        let out = self.attached.borrow().out.clone();
        if let Some(out) = out {
            let _ = out.send(Err(status)).await;
            self.detach(&out);
        }
    }

    /// Ends the attached stream normally (the evaluation is over).
    pub fn close(&self) {
        self.attached.send_modify(|a| {
            a.out = None;
            a.generation += 1;
        });
    }

    /// The stream attached now, waiting up to the grace period for one; past it the
    /// evaluation is abandoned.
    async fn attached_stream(&self) -> Result<(Outbound, u64), Abandoned> {
        let mut rx = self.attached.subscribe();
        loop {
            if self.is_abandoned() {
                return Err(Abandoned);
            }
            let now = rx.borrow_and_update().clone();
            if let Some(out) = now.out.filter(|o| !o.is_closed()) {
                return Ok((out, now.generation));
            }
            let until = now.since + self.grace;
            tokio::select! {
                changed = rx.changed() => {
                    if changed.is_err() {
                        return Err(Abandoned);
                    }
                }
                () = tokio::time::sleep_until(until) => {
                    self.abandon();
                    return Err(Abandoned);
                }
            }
        }
    }

    /// Sends `message` on the attached stream, waiting for one within the grace period; a
    /// stream that fails to take it is detached and the next one waited for. Returns the
    /// generation of the stream that took it.
    pub async fn send(&self, message: pb::ArenaMessage) -> Result<u64, Abandoned> {
        loop {
            let (out, generation) = self.attached_stream().await?;
            if out.send(Ok(message.clone())).await.is_ok() {
                return Ok(generation);
            }
            self.detach(&out);
        }
    }

    /// A receiver that sees every attach and detach (for an answer's deadline to restart).
    pub(crate) fn changes(&self) -> watch::Receiver<Attached> {
        self.attached.subscribe()
    }

    /// The generation of the stream attached now (or of the last detach).
    pub fn generation(&self) -> u64 {
        self.attached.borrow().generation
    }

    /// Whether a stream is attached now.
    pub fn is_attached(&self) -> bool {
        self.attached
            .borrow()
            .out
            .as_ref()
            .is_some_and(|o| !o.is_closed())
    }

    /// Registers episode `episode_id` and returns where its answers arrive.
    pub fn open_episode(&self, episode_id: &str) -> mpsc::Receiver<Answer> {
        let (to_agent, rx) = mpsc::channel(2);
        lock(&self.slots).insert(
            episode_id.to_string(),
            Slot {
                to_agent,
                awaiting: None,
            },
        );
        rx
    }

    /// Awaits an answer to `episode_id`'s step `step` (an observation of it is being sent, or
    /// a LookAround of it was answered).
    pub fn expect_answer(&self, episode_id: &str, step: u32) {
        if let Some(slot) = lock(&self.slots).get_mut(episode_id) {
            slot.awaiting = Some(step);
        }
    }

    /// Forgets episode `episode_id` (it ended).
    pub fn close_episode(&self, episode_id: &str) {
        lock(&self.slots).remove(episode_id);
    }

    /// Routes an agent message to its episode; the status (for the stream) when it answers no
    /// observation awaiting one: an episode not running, a step other than the awaited one, a
    /// second answer. A LookAround keeps the observation awaiting its action.
    pub fn route(&self, message: agent_message::Message) -> Result<(), Status> {
        let (episode_id, step, answer) = match message {
            agent_message::Message::Attach(_) => {
                return Err(Status::failed_precondition(format!(
                    "attach: evaluation {}: the stream is attached already",
                    self.evaluation_id
                )));
            }
            agent_message::Message::Action(a) => (a.episode_id.clone(), a.step, Answer::Act(a)),
            agent_message::Message::LookAround(l) => {
                (l.episode_id.clone(), l.step, Answer::LookAround(l))
            }
        };
        let mut slots = lock(&self.slots);
        let slot = slots.get_mut(&episode_id).ok_or_else(|| {
            Status::failed_precondition(format!(
                "episode_id: episode {episode_id:?} is not being played in evaluation {} \
                 (it ended, or never began)",
                self.evaluation_id
            ))
        })?;
        match slot.awaiting {
            Some(s) if s == step => {}
            Some(s) => {
                return Err(Status::failed_precondition(format!(
                    "step: episode {episode_id} awaits an answer to step {s}, got one for step \
                     {step}"
                )));
            }
            None => {
                return Err(Status::failed_precondition(format!(
                    "step: episode {episode_id} awaits no answer now (one was given to step \
                     {step} already)"
                )));
            }
        }
        slot.awaiting = None;
        slot.to_agent.try_send(answer).map_err(|_| {
            Status::failed_precondition(format!(
                "episode {episode_id}: an answer is already waiting to be taken"
            ))
        })
    }
}
