//! Plans, no-path answers and corrections, and the plan, correct and act requests.

use tpmddn_core::planning::{
    ActRequest, CorrectOutcome, CorrectRequest, CorrectResponse, Correction, FailureEvent,
    LoopDetected, NoPath, NoPathReason, Plan, PlanOutcome, PlanRequest,
};
use tpmddn_core::{AgentPose, CoreError};

use super::{
    affordance_from_wire, affordance_to_wire, grid_from_wire, grid_to_wire, invalid, required,
    settings_from_wire, settings_to_wire, target_from_wire, target_to_wire,
};
use crate::convert::{
    action_from_wire, action_to_wire, feedback_from_wire, feedback_to_wire, frame_from_wire,
};
use crate::v1 as pb;

fn reason_to_wire(r: NoPathReason) -> pb::NoPathReason {
    match r {
        NoPathReason::NoMap => pb::NoPathReason::NoMap,
        NoPathReason::StartNotNavigable => pb::NoPathReason::StartNotNavigable,
        NoPathReason::TargetOutsideMap => pb::NoPathReason::TargetOutsideMap,
        NoPathReason::NoAffordance => pb::NoPathReason::NoAffordance,
        NoPathReason::Unreachable => pb::NoPathReason::Unreachable,
    }
}

fn reason_from_wire(value: i32, field: &str) -> Result<NoPathReason, CoreError> {
    match pb::NoPathReason::try_from(value) {
        Ok(pb::NoPathReason::NoMap) => Ok(NoPathReason::NoMap),
        Ok(pb::NoPathReason::StartNotNavigable) => Ok(NoPathReason::StartNotNavigable),
        Ok(pb::NoPathReason::TargetOutsideMap) => Ok(NoPathReason::TargetOutsideMap),
        Ok(pb::NoPathReason::NoAffordance) => Ok(NoPathReason::NoAffordance),
        Ok(pb::NoPathReason::Unreachable) => Ok(NoPathReason::Unreachable),
        Ok(pb::NoPathReason::Unspecified) | Err(_) => {
            Err(invalid(field, format!("{value} is not a no-path reason")))
        }
    }
}

/// A no-path answer on the wire.
pub fn no_path_to_wire(n: &NoPath) -> pb::NoPath {
    pb::NoPath {
        reason: reason_to_wire(n.reason) as i32,
        detail: n.detail.clone(),
    }
}

/// A no-path answer from the wire.
pub fn no_path_from_wire(n: pb::NoPath, field: &str) -> Result<NoPath, CoreError> {
    Ok(NoPath {
        reason: reason_from_wire(n.reason, &format!("{field}.reason"))?,
        detail: n.detail,
    })
}

/// A plan on the wire.
pub fn plan_to_wire(p: &Plan) -> pb::Plan {
    pb::Plan {
        path: p.path.iter().map(|q| (*q).into()).collect(),
        waypoints: p.waypoints.iter().map(|q| (*q).into()).collect(),
        actions: p.actions.iter().map(|a| action_to_wire(*a)).collect(),
        waypoint_action_ends: p.waypoint_action_ends.clone(),
        path_length_m: p.path_length_m,
        goal: Some(p.goal.into()),
        affordance: p.affordance.as_ref().map(affordance_to_wire),
    }
}

/// A plan from the wire (actions valid, one action end per waypoint, the goal present).
pub fn plan_from_wire(p: pb::Plan, field: &str) -> Result<Plan, CoreError> {
    let actions = p
        .actions
        .iter()
        .enumerate()
        .map(|(i, a)| action_from_wire(*a, &format!("{field}.actions[{i}]")))
        .collect::<Result<Vec<_>, _>>()?;
    if p.waypoint_action_ends.len() != p.waypoints.len() {
        return Err(invalid(
            field,
            "needs one waypoint_action_ends entry per waypoint",
        ));
    }
    let affordance = p
        .affordance
        .as_ref()
        .map(|g| affordance_from_wire(g, &format!("{field}.affordance")))
        .transpose()?;
    Ok(Plan {
        path: p.path.into_iter().map(Into::into).collect(),
        waypoints: p.waypoints.into_iter().map(Into::into).collect(),
        actions,
        waypoint_action_ends: p.waypoint_action_ends,
        path_length_m: p.path_length_m,
        goal: required(p.goal, &format!("{field}.goal"))?.into(),
        affordance,
    })
}

/// A plan outcome on the wire.
pub fn plan_outcome_to_wire(o: &PlanOutcome) -> pb::PlanResponse {
    use pb::plan_response::Outcome;
    pb::PlanResponse {
        outcome: Some(match o {
            PlanOutcome::Plan(p) => Outcome::Plan(plan_to_wire(p)),
            PlanOutcome::NoPath(n) => Outcome::NoPath(no_path_to_wire(n)),
        }),
    }
}

/// A plan outcome from the wire.
pub fn plan_outcome_from_wire(r: pb::PlanResponse) -> Result<PlanOutcome, CoreError> {
    use pb::plan_response::Outcome;
    match required(r.outcome, "outcome")? {
        Outcome::Plan(p) => Ok(PlanOutcome::Plan(plan_from_wire(p, "plan")?)),
        Outcome::NoPath(n) => Ok(PlanOutcome::NoPath(no_path_from_wire(n, "no_path")?)),
    }
}

fn correction_to_wire(c: Correction) -> pb::Correction {
    match c {
        Correction::BlockCorrect => pb::Correction::BlockCorrect,
        Correction::BeyondCorrect => pb::Correction::BeyondCorrect,
        Correction::Disabled => pb::Correction::Disabled,
    }
}

/// A corrector's answer on the wire.
pub fn correct_response_to_wire(r: &CorrectResponse) -> pb::CorrectResponse {
    use pb::correct_response::Outcome;
    pb::CorrectResponse {
        correction: correction_to_wire(r.correction) as i32,
        outcome: r.outcome.as_ref().map(|o| match o {
            CorrectOutcome::Plan(p) => Outcome::Plan(plan_to_wire(p)),
            CorrectOutcome::Loop(l) => Outcome::Loop(pb::LoopDetected {
                position: Some(l.position.into()),
                repeats: l.repeats,
                detail: l.detail.clone(),
            }),
            CorrectOutcome::NoPath(n) => Outcome::NoPath(no_path_to_wire(n)),
        }),
    }
}

/// A corrector's answer from the wire.
pub fn correct_response_from_wire(r: pb::CorrectResponse) -> Result<CorrectResponse, CoreError> {
    use pb::correct_response::Outcome;
    let correction = match pb::Correction::try_from(r.correction) {
        Ok(pb::Correction::BlockCorrect) => Correction::BlockCorrect,
        Ok(pb::Correction::BeyondCorrect) => Correction::BeyondCorrect,
        Ok(pb::Correction::Disabled) => Correction::Disabled,
        _ => {
            return Err(invalid(
                "correction",
                format!("{} is not a correction", r.correction),
            ));
        }
    };
    let outcome = r
        .outcome
        .map(|o| -> Result<CorrectOutcome, CoreError> {
            Ok(match o {
                Outcome::Plan(p) => CorrectOutcome::Plan(plan_from_wire(p, "plan")?),
                Outcome::Loop(l) => CorrectOutcome::Loop(LoopDetected {
                    position: required(l.position, "loop.position")?.into(),
                    repeats: l.repeats,
                    detail: l.detail,
                }),
                Outcome::NoPath(n) => CorrectOutcome::NoPath(no_path_from_wire(n, "no_path")?),
            })
        })
        .transpose()?;
    Ok(CorrectResponse {
        correction,
        outcome,
    })
}

fn pose_from_wire(p: Option<pb::AgentPose>, field: &str) -> Result<AgentPose, CoreError> {
    let pose = AgentPose::from(required(p, field)?);
    if !pose.is_finite() {
        return Err(invalid(field, "has a non-finite field"));
    }
    Ok(pose)
}

/// A plan request from the wire.
pub fn plan_request_from_wire(r: pb::PlanRequest) -> Result<PlanRequest, CoreError> {
    Ok(PlanRequest {
        start: pose_from_wire(r.start, "start")?,
        target: target_from_wire(r.target, "target")?,
        settings: settings_from_wire(r.settings, "settings")?,
        grid: grid_from_wire(&r.grids, "grids")?,
        include_affordance: r.include_affordance,
        episode_id: r.episode_id,
    })
}

/// A plan request on the wire.
pub fn plan_request_to_wire(r: &PlanRequest) -> pb::PlanRequest {
    pb::PlanRequest {
        episode_id: r.episode_id.clone(),
        start: Some(r.start.into()),
        target: Some(target_to_wire(&r.target)),
        settings: Some(settings_to_wire(&r.settings)),
        grids: r.grid.as_ref().map(grid_to_wire).unwrap_or_default(),
        include_affordance: r.include_affordance,
    }
}

/// A correct request from the wire.
pub fn correct_request_from_wire(r: pb::CorrectRequest) -> Result<CorrectRequest, CoreError> {
    let history = r
        .history
        .iter()
        .enumerate()
        .map(|(i, e)| {
            let f = format!("history[{i}]");
            Ok(FailureEvent {
                pose: pose_from_wire(e.pose, &format!("{f}.pose"))?,
                action: action_from_wire(e.action, &format!("{f}.action"))?,
                feedback: feedback_from_wire(e.feedback, &format!("{f}.feedback"))?,
                step: e.step,
            })
        })
        .collect::<Result<Vec<_>, CoreError>>()?;
    Ok(CorrectRequest {
        pose: pose_from_wire(r.pose, "pose")?,
        failed_action: action_from_wire(r.failed_action, "failed_action")?,
        feedback: feedback_from_wire(r.feedback, "feedback")?,
        target: target_from_wire(r.target, "target")?,
        settings: settings_from_wire(r.settings, "settings")?,
        history,
        grid: grid_from_wire(&r.grids, "grids")?,
        episode_id: r.episode_id,
    })
}

/// A correct request on the wire.
pub fn correct_request_to_wire(r: &CorrectRequest) -> pb::CorrectRequest {
    pb::CorrectRequest {
        episode_id: r.episode_id.clone(),
        pose: Some(r.pose.into()),
        failed_action: action_to_wire(r.failed_action),
        feedback: feedback_to_wire(r.feedback),
        target: Some(target_to_wire(&r.target)),
        settings: Some(settings_to_wire(&r.settings)),
        history: r
            .history
            .iter()
            .map(|e| pb::FailureEvent {
                pose: Some(e.pose.into()),
                action: action_to_wire(e.action),
                feedback: feedback_to_wire(e.feedback),
                step: e.step,
            })
            .collect(),
        grids: r.grid.as_ref().map(grid_to_wire).unwrap_or_default(),
    }
}

/// An act request from the wire: the frame is required; the candidate types are the request's,
/// or the subtask's when the request lists none.
pub fn act_request_from_wire(r: pb::ActRequest) -> Result<ActRequest, CoreError> {
    let frame = frame_from_wire(required(r.frame, "frame")?, "frame")?;
    let (subtask_text, subtask_types) = r
        .subtask
        .map(|s| (s.text, s.candidate_types))
        .unwrap_or_default();
    let candidate_types = if r.candidate_types.is_empty() {
        subtask_types
    } else {
        r.candidate_types
    };
    Ok(ActRequest {
        episode_id: r.episode_id,
        frame,
        subtask_text,
        candidate_types,
        step: r.step,
        policy: r.policy,
        seed: r.seed,
        success_distance_m: r.success_distance_m,
    })
}

/// An act request on the wire (the subtask carries the text and the candidate types).
pub fn act_request_to_wire(r: &ActRequest) -> pb::ActRequest {
    pb::ActRequest {
        episode_id: r.episode_id.clone(),
        frame: Some(pb::Frame::from(&r.frame)),
        subtask: Some(pb::Subtask {
            text: r.subtask_text.clone(),
            candidate_types: r.candidate_types.clone(),
            ..Default::default()
        }),
        candidate_types: r.candidate_types.clone(),
        step: r.step,
        policy: r.policy.clone(),
        seed: r.seed,
        success_distance_m: r.success_distance_m,
    }
}
