//! The conversions between the decision types of [`tpmddn_core::decision`] and the wire
//! messages: subtasks, reasoner specs and usage, target memory and feedback, episode contexts,
//! exclusions, and the requests and answers of the three modules.

use tpmddn_core::decision::{
    BreakRequest, Decomposition, EpisodeContext, Exclusion, ExploreDirection, LocateAnswer,
    LocateDecision, LocateRequest, LocateTarget, ReasonerSpec, ReasonerUsage, StatusAnswer,
    StatusRequest, Subtask,
};
use tpmddn_core::memory::{TargetFeedback, TargetMemoryEntry};
use tpmddn_core::{AgentPose, CoreError};

use crate::convert::frame_from_wire;
use crate::mapping::object_from_wire;
use crate::v1 as pb;

fn invalid(field: &str, what: impl std::fmt::Display) -> CoreError {
    CoreError::invalid_argument(format!("{field}: {what}"))
}

fn required<T>(value: Option<T>, field: &str) -> Result<T, CoreError> {
    value.ok_or_else(|| invalid(field, "is required but missing"))
}

impl From<Subtask> for pb::Subtask {
    fn from(s: Subtask) -> Self {
        pb::Subtask {
            index: s.index,
            text: s.text,
            requirement: s.requirement,
            preference: s.preference,
            candidate_types: s.candidate_types,
        }
    }
}

impl From<pb::Subtask> for Subtask {
    fn from(s: pb::Subtask) -> Self {
        Subtask {
            index: s.index,
            text: s.text,
            requirement: s.requirement,
            preference: s.preference,
            candidate_types: s.candidate_types,
        }
    }
}

impl From<ReasonerSpec> for pb::ReasonerSpec {
    fn from(s: ReasonerSpec) -> Self {
        pb::ReasonerSpec {
            backend: s.backend,
            model: s.model,
            temperature: s.temperature,
            seed: s.seed,
        }
    }
}

impl From<pb::ReasonerSpec> for ReasonerSpec {
    fn from(s: pb::ReasonerSpec) -> Self {
        ReasonerSpec {
            backend: s.backend,
            model: s.model,
            temperature: s.temperature,
            seed: s.seed,
        }
    }
}

impl From<ReasonerUsage> for pb::ReasonerUsage {
    fn from(u: ReasonerUsage) -> Self {
        pb::ReasonerUsage {
            backend: u.backend,
            model: u.model,
            calls: u.calls,
            failed_calls: u.failed_calls,
            prompt_tokens: u.prompt_tokens,
            completion_tokens: u.completion_tokens,
            latency_s: u.latency_s,
            fallback_used: u.fallback_used,
        }
    }
}

impl From<pb::ReasonerUsage> for ReasonerUsage {
    fn from(u: pb::ReasonerUsage) -> Self {
        ReasonerUsage {
            backend: u.backend,
            model: u.model,
            calls: u.calls,
            failed_calls: u.failed_calls,
            prompt_tokens: u.prompt_tokens,
            completion_tokens: u.completion_tokens,
            latency_s: u.latency_s,
            fallback_used: u.fallback_used,
        }
    }
}

/// The wire feedback of a target-memory outcome.
pub fn target_feedback_to_wire(f: &TargetFeedback) -> pb::TargetFeedback {
    let (kind, description) = match f {
        TargetFeedback::Success => (pb::FeedbackType::Success, String::new()),
        TargetFeedback::Obstructed => (pb::FeedbackType::Obstructed, String::new()),
        TargetFeedback::OutOfBounds => (pb::FeedbackType::OutOfBounds, String::new()),
        TargetFeedback::OtherFailure(d) => (pb::FeedbackType::OtherFailure, d.clone()),
    };
    pb::TargetFeedback {
        kind: kind as i32,
        description,
    }
}

/// The outcome of a wire feedback; `field` names it in errors (unspecified kinds are
/// `InvalidArgument`; an other failure without description is "other failure").
pub fn target_feedback_from_wire(
    f: Option<pb::TargetFeedback>,
    field: &str,
) -> Result<TargetFeedback, CoreError> {
    let f = required(f, field)?;
    match pb::FeedbackType::try_from(f.kind) {
        Ok(pb::FeedbackType::Success) => Ok(TargetFeedback::Success),
        Ok(pb::FeedbackType::Obstructed) => Ok(TargetFeedback::Obstructed),
        Ok(pb::FeedbackType::OutOfBounds) => Ok(TargetFeedback::OutOfBounds),
        Ok(pb::FeedbackType::OtherFailure) => Ok(TargetFeedback::OtherFailure(
            if f.description.trim().is_empty() {
                "other failure".to_string()
            } else {
                f.description
            },
        )),
        Ok(pb::FeedbackType::Unspecified) | Err(_) => Err(invalid(
            &format!("{field}.kind"),
            format!("{} is not a valid feedback type", f.kind),
        )),
    }
}

/// The wire form of a target-memory entry.
pub fn target_memory_to_wire(t: &TargetMemoryEntry) -> pb::TargetMemoryEntry {
    pb::TargetMemoryEntry {
        target_object: t.target_object.clone(),
        object_id: t.object_id,
        position: Some(t.position_xz.into()),
        feedback: Some(target_feedback_to_wire(&t.feedback)),
        subtask_index: t.subtask_index,
        step: t.step,
    }
}

/// The domain form of a wire target-memory entry; `field` names it in errors.
pub fn target_memory_from_wire(
    t: pb::TargetMemoryEntry,
    field: &str,
) -> Result<TargetMemoryEntry, CoreError> {
    Ok(TargetMemoryEntry {
        target_object: t.target_object,
        object_id: t.object_id,
        position_xz: required(t.position, &format!("{field}.position"))?.into(),
        feedback: target_feedback_from_wire(t.feedback, &format!("{field}.feedback"))?,
        subtask_index: t.subtask_index,
        step: t.step,
    })
}

impl From<EpisodeContext> for pb::EpisodeContext {
    fn from(c: EpisodeContext) -> Self {
        pb::EpisodeContext {
            instruction: c.instruction,
            subtasks: c.subtasks.into_iter().map(Into::into).collect(),
            status: c.status,
            target_memory: c.target_memory.iter().map(target_memory_to_wire).collect(),
            object_memory: c.object_memory.into_iter().map(Into::into).collect(),
            pose: c.pose.map(Into::into),
            step: c.step,
            max_steps: c.max_steps,
        }
    }
}

/// The domain form of a wire context; `field` names it in errors.
pub fn context_from_wire(c: pb::EpisodeContext, field: &str) -> Result<EpisodeContext, CoreError> {
    let target_memory = c
        .target_memory
        .into_iter()
        .enumerate()
        .map(|(i, t)| target_memory_from_wire(t, &format!("{field}.target_memory[{i}]")))
        .collect::<Result<_, _>>()?;
    let object_memory = c
        .object_memory
        .into_iter()
        .enumerate()
        .map(|(i, o)| object_from_wire(o, &format!("{field}.object_memory[{i}]")))
        .collect::<Result<_, _>>()?;
    Ok(EpisodeContext {
        instruction: c.instruction,
        subtasks: c.subtasks.into_iter().map(Into::into).collect(),
        status: c.status,
        target_memory,
        object_memory,
        pose: c.pose.map(AgentPose::from),
        step: c.step,
        max_steps: c.max_steps,
    })
}

impl From<Exclusion> for pb::Exclusion {
    fn from(e: Exclusion) -> Self {
        pb::Exclusion {
            object_class: e.object_class,
            object_id: e.object_id,
            position: e.position.map(Into::into),
            radius_m: e.radius_m,
            failures: e.failures,
        }
    }
}

impl From<pb::Exclusion> for Exclusion {
    fn from(e: pb::Exclusion) -> Self {
        Exclusion {
            object_class: e.object_class,
            object_id: e.object_id,
            position: e.position.map(Into::into),
            radius_m: e.radius_m,
            failures: e.failures,
        }
    }
}

impl From<BreakRequest> for pb::BreakRequest {
    fn from(r: BreakRequest) -> Self {
        pb::BreakRequest {
            episode_id: r.episode_id,
            instruction: r.instruction,
            reasoner: Some(r.reasoner.into()),
        }
    }
}

impl From<pb::BreakRequest> for BreakRequest {
    fn from(r: pb::BreakRequest) -> Self {
        BreakRequest {
            episode_id: r.episode_id,
            instruction: r.instruction,
            reasoner: r.reasoner.map(Into::into).unwrap_or_default(),
        }
    }
}

impl From<Decomposition> for pb::BreakResponse {
    fn from(d: Decomposition) -> Self {
        pb::BreakResponse {
            subtasks: d.subtasks.into_iter().map(Into::into).collect(),
            status: d.status,
            usage: Some(d.usage.into()),
        }
    }
}

impl TryFrom<pb::BreakResponse> for Decomposition {
    type Error = CoreError;
    fn try_from(r: pb::BreakResponse) -> Result<Self, CoreError> {
        if r.status.len() != r.subtasks.len() {
            return Err(invalid(
                "status",
                format!(
                    "{} entries for {} subtasks",
                    r.status.len(),
                    r.subtasks.len()
                ),
            ));
        }
        Ok(Decomposition {
            subtasks: r.subtasks.into_iter().map(Into::into).collect(),
            status: r.status,
            usage: r.usage.map(Into::into).unwrap_or_default(),
        })
    }
}

impl From<LocateRequest> for pb::LocateRequest {
    fn from(r: LocateRequest) -> Self {
        pb::LocateRequest {
            episode_id: r.episode_id,
            reasoner: Some(r.reasoner.into()),
            context: r.context.map(Into::into),
            do_not_select: r.do_not_select.into_iter().map(Into::into).collect(),
        }
    }
}

impl TryFrom<pb::LocateRequest> for LocateRequest {
    type Error = CoreError;
    fn try_from(r: pb::LocateRequest) -> Result<Self, CoreError> {
        Ok(LocateRequest {
            episode_id: r.episode_id,
            reasoner: r.reasoner.map(Into::into).unwrap_or_default(),
            context: r
                .context
                .map(|c| context_from_wire(c, "context"))
                .transpose()?,
            do_not_select: r.do_not_select.into_iter().map(Into::into).collect(),
        })
    }
}

impl From<LocateAnswer> for pb::LocateResponse {
    fn from(a: LocateAnswer) -> Self {
        let decision = match a.decision {
            LocateDecision::Target(t) => pb::locate_response::Decision::Target(pb::LocateTarget {
                object_class: t.object_class,
                object_id: t.object_id,
                position: Some(t.position.into()),
            }),
            LocateDecision::Explore(e) => {
                pb::locate_response::Decision::Explore(pb::ExploreDirection {
                    yaw_deg: e.yaw_deg,
                    position: e.position.map(Into::into),
                })
            }
        };
        pb::LocateResponse {
            subtask_index: a.subtask_index,
            decision: Some(decision),
            reason: a.reason,
            usage: Some(a.usage.into()),
        }
    }
}

impl TryFrom<pb::LocateResponse> for LocateAnswer {
    type Error = CoreError;
    fn try_from(r: pb::LocateResponse) -> Result<Self, CoreError> {
        let decision = match required(r.decision, "decision")? {
            pb::locate_response::Decision::Target(t) => LocateDecision::Target(LocateTarget {
                object_class: t.object_class,
                object_id: t.object_id,
                position: required(t.position, "target.position")?.into(),
            }),
            pb::locate_response::Decision::Explore(e) => {
                LocateDecision::Explore(ExploreDirection {
                    yaw_deg: e.yaw_deg,
                    position: e.position.map(Into::into),
                })
            }
        };
        Ok(LocateAnswer {
            subtask_index: r.subtask_index,
            decision,
            reason: r.reason,
            usage: r.usage.map(Into::into).unwrap_or_default(),
        })
    }
}

impl From<StatusRequest> for pb::StatusRequest {
    fn from(r: StatusRequest) -> Self {
        pb::StatusRequest {
            episode_id: r.episode_id,
            reasoner: Some(r.reasoner.into()),
            context: r.context.map(Into::into),
            frame: Some(r.frame.into()),
            success_distance_m: r.success_distance_m,
        }
    }
}

impl TryFrom<pb::StatusRequest> for StatusRequest {
    type Error = CoreError;
    fn try_from(r: pb::StatusRequest) -> Result<Self, CoreError> {
        Ok(StatusRequest {
            episode_id: r.episode_id,
            reasoner: r.reasoner.map(Into::into).unwrap_or_default(),
            context: r
                .context
                .map(|c| context_from_wire(c, "context"))
                .transpose()?,
            frame: frame_from_wire(required(r.frame, "frame")?, "frame")?,
            success_distance_m: r.success_distance_m,
        })
    }
}

impl From<StatusAnswer> for pb::StatusResponse {
    fn from(a: StatusAnswer) -> Self {
        pb::StatusResponse {
            completed_subtask: a.completed_subtask,
            reason: a.reason,
            status: a.status,
            usage: Some(a.usage.into()),
        }
    }
}

impl From<pb::StatusResponse> for StatusAnswer {
    fn from(r: pb::StatusResponse) -> Self {
        StatusAnswer {
            completed_subtask: r.completed_subtask,
            reason: r.reason,
            status: r.status,
            usage: r.usage.map(Into::into).unwrap_or_default(),
        }
    }
}
