//! What every backend checks and derives before answering a role, so all backends see the
//! same inputs: a validated context, and LocateLLM's exclusions (those of the request plus the
//! loop-avoidance rule's, `n_CFE >= n_tolerance`) with their `Extra_info` text.

use tpmddn_core::decision::{
    EpisodeContext, Exclusion, LocateRequest, StatusRequest, extra_info, loop_exclusions,
    merge_exclusions,
};
use tpmddn_core::{CoreError, ErrorKind};

/// The context of a request, or `FailedPrecondition` when it carries none (the decision
/// service fills it from the memory bank before a backend sees it).
fn context_of(context: Option<&EpisodeContext>, role: &str) -> Result<EpisodeContext, CoreError> {
    let context = context.cloned().ok_or_else(|| {
        CoreError::new(
            ErrorKind::FailedPrecondition,
            format!("{role}: the request carries no episode context and no memory bank is configured to read it from"),
        )
    })?;
    context.validate()?;
    if context.subtasks.is_empty() {
        return Err(CoreError::invalid_argument(format!(
            "{role}: the context has no subtasks; decompose the instruction first"
        )));
    }
    Ok(context)
}

/// LocateLLM's inputs: the context (at least one pending subtask), the exclusions in force and
/// the `Extra_info` prompt (`None` when there is nothing to exclude).
pub fn prepare_locate(
    request: &LocateRequest,
    n_tolerance: u32,
) -> Result<(EpisodeContext, Vec<Exclusion>, Option<String>), CoreError> {
    let context = context_of(request.context.as_ref(), "locate")?;
    if context.pending().is_empty() {
        return Err(CoreError::new(
            ErrorKind::FailedPrecondition,
            "locate: every subtask is done already",
        ));
    }
    for (i, e) in request.do_not_select.iter().enumerate() {
        if e.position
            .is_some_and(|p| !(p[0].is_finite() && p[1].is_finite()))
            || !e.radius_m.is_finite()
            || e.radius_m < 0.0
        {
            return Err(CoreError::invalid_argument(format!(
                "do_not_select[{i}]: position and radius_m must be finite, radius_m >= 0"
            )));
        }
    }
    let exclusions = merge_exclusions(
        request.do_not_select.clone(),
        loop_exclusions(&context.target_memory, n_tolerance),
    );
    let extra = extra_info(&exclusions);
    Ok((context, exclusions, extra))
}

/// StatusMLLM's context (validated, with subtasks), after checking the frame and the
/// request's ε_dis.
pub fn prepare_status(request: &StatusRequest) -> Result<EpisodeContext, CoreError> {
    request
        .frame
        .validate()
        .map_err(|e| CoreError::invalid_argument(format!("frame: {}", e.message)))?;
    if let Some(d) = request.success_distance_m {
        tpmddn_core::planning::check_success_distance(d, "success_distance_m")?;
    }
    context_of(request.context.as_ref(), "status")
}
