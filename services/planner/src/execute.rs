//! Executes plans in a simulator, with the Adaptive Error Corrector in the loop: plan, take the
//! actions one by one, and on a failed action ask the corrector (which marks the planner's grid
//! and replans). The simulator is a closure, so callers drive any `Simulator` port (in process
//! or remote) without this crate doing IO.

use std::time::Instant;

use tpmddn_core::planning::{
    CorrectOutcome, Correction, FailureEvent, LoopDetected, NoPath, PlanOutcome, PlanTarget,
    PlannerSettings, PlanningGrid,
};
use tpmddn_core::{Action, ActionFeedback, AgentPose, CoreError};

use crate::planner::{AffordancePlanner, Sampling};

/// Limits of one execution.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ExecutionLimits {
    /// Most primitive actions taken. Default 600.
    pub max_actions: u32,
    /// Most corrections (replans after failures). Default 30.
    pub max_corrections: u32,
}

impl Default for ExecutionLimits {
    fn default() -> Self {
        ExecutionLimits {
            max_actions: 600,
            max_corrections: 30,
        }
    }
}

/// How an execution ended.
#[derive(Debug, Clone, PartialEq)]
pub enum ExecutionEnd {
    /// Every action of the last plan was taken.
    PlanDone,
    /// The planner (or the corrector) found no path.
    NoPath(NoPath),
    /// The corrector detected a loop.
    Loop(LoopDetected),
    /// The action or correction budget ran out.
    BudgetSpent,
}

/// What happened in one execution.
#[derive(Debug, Clone, PartialEq)]
pub struct Execution {
    /// How it ended.
    pub end: ExecutionEnd,
    /// The agent's pose at the end.
    pub final_pose: AgentPose,
    /// Every pose the agent took, the start first.
    pub poses: Vec<AgentPose>,
    /// Primitive actions taken.
    pub actions: u32,
    /// Actions that ended Obstructed (collisions).
    pub collisions: u32,
    /// Actions that ended Out-of-Bounds.
    pub out_of_bounds: u32,
    /// Corrections made (BlockCorrect and BeyondCorrect replans).
    pub corrections: u32,
    /// Wall time of each planning call (the plan, then each correction), milliseconds.
    pub plan_ms: Vec<f64>,
}

/// Plans on `grid` from `start` to `target` and executes the actions through `step` (which
/// takes an action and returns its feedback and the agent's new pose). With the corrector's
/// switches in `settings`, failures are corrected and the marks stay on `grid`.
pub fn execute(
    planner: &AffordancePlanner,
    grid: &mut PlanningGrid,
    start: AgentPose,
    target: &PlanTarget,
    settings: &PlannerSettings,
    limits: ExecutionLimits,
    mut step: impl FnMut(Action) -> Result<(ActionFeedback, AgentPose), CoreError>,
) -> Result<Execution, CoreError> {
    let mut run = Execution {
        end: ExecutionEnd::PlanDone,
        final_pose: start,
        poses: vec![start],
        actions: 0,
        collisions: 0,
        out_of_bounds: 0,
        corrections: 0,
        plan_ms: Vec::new(),
    };
    let t = Instant::now();
    let report = planner.plan_on(grid, &start, target, settings, Sampling::Normal)?;
    run.plan_ms.push(t.elapsed().as_secs_f64() * 1e3);
    let mut actions = match report.outcome {
        PlanOutcome::Plan(p) => p.actions,
        PlanOutcome::NoPath(n) => {
            run.end = ExecutionEnd::NoPath(n);
            return Ok(run);
        }
    };
    let mut history: Vec<FailureEvent> = Vec::new();
    let mut pose = start;
    let mut k = 0;
    while k < actions.len() {
        if run.actions >= limits.max_actions {
            run.end = ExecutionEnd::BudgetSpent;
            break;
        }
        let action = actions[k];
        k += 1;
        let (feedback, next) = step(action)?;
        run.actions += 1;
        pose = next;
        run.poses.push(pose);
        if feedback == ActionFeedback::Success {
            continue;
        }
        match feedback {
            ActionFeedback::Obstructed => run.collisions += 1,
            _ => run.out_of_bounds += 1,
        }
        if run.corrections >= limits.max_corrections {
            run.end = ExecutionEnd::BudgetSpent;
            break;
        }
        let t = Instant::now();
        let corrected =
            planner.correct_in_place(grid, &pose, action, feedback, target, settings, &history)?;
        history.push(FailureEvent {
            pose,
            action,
            feedback,
            step: run.actions,
        });
        match corrected.response.correction {
            Correction::Disabled => continue,
            Correction::BlockCorrect | Correction::BeyondCorrect => {}
        }
        run.plan_ms.push(t.elapsed().as_secs_f64() * 1e3);
        run.corrections += 1;
        match corrected.response.outcome {
            Some(CorrectOutcome::Plan(p)) => {
                actions = p.actions;
                k = 0;
            }
            Some(CorrectOutcome::Loop(l)) => {
                run.end = ExecutionEnd::Loop(l);
                break;
            }
            Some(CorrectOutcome::NoPath(n)) => {
                run.end = ExecutionEnd::NoPath(n);
                break;
            }
            None => continue,
        }
    }
    run.final_pose = pose;
    Ok(run)
}
