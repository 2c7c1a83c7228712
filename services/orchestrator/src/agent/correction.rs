//! Each action's outcome: the trajectory (memory bank, events) and, on a failed slow-tempo
//! action, the Adaptive Error Corrector's replan.

use tpmddn_bench::agents::Sensors;
use tpmddn_bench::error::BenchError;
use tpmddn_core::ActionFeedback;
use tpmddn_core::mapped_grid::mark_failure;
use tpmddn_core::memory::TargetFeedback;
use tpmddn_core::planning::{CorrectOutcome, CorrectRequest, Correction, FailureEvent};

use super::target::Mode;
use super::{TempoAgent, Variant, err};
use crate::executor::Tempo;

impl TempoAgent {
    /// Handles the outcome of the previous action (trajectory, corrector).
    pub(super) async fn observe_outcome(
        &mut self,
        sensors: &Sensors<'_>,
    ) -> Result<(), BenchError> {
        let Some(record) = self.log.record_outcome(&self.services, sensors).await? else {
            return Ok(());
        };
        let (action, tempo) = (record.action, record.tempo);
        if record.feedback == ActionFeedback::Success || tempo != Tempo::Slow {
            return Ok(());
        }
        let Mode::Slow { .. } = self.mode else {
            return Ok(());
        };
        let Some(target) = self.target.clone() else {
            return Ok(());
        };
        let failure = FailureEvent {
            pose: sensors.pose,
            action,
            feedback: record.feedback,
            step: sensors.steps,
        };
        let Some(grid) = self.grid.as_mut() else {
            return Ok(());
        };
        let before = grid.clone();
        if self.settings.planner.block_correct || self.settings.planner.beyond_correct {
            mark_failure(
                grid,
                &failure.pose,
                failure.action,
                failure.feedback,
                &self.settings.planner,
            );
        }
        let request = CorrectRequest {
            episode_id: self.log.episode_key.clone(),
            pose: sensors.pose,
            failed_action: action,
            feedback: record.feedback,
            target: target.plan_target(),
            settings: self.settings.planner,
            history: self.failures.clone(),
            grid: Some(before),
        };
        self.failures.push(failure);
        if matches!(self.settings.variant, Variant::InstructNavLike) {
            // No corrector: the next step replans anyway.
            return Ok(());
        }
        self.log.stats.corrections += 1;
        let response = self.services.planner.correct(request).await.map_err(err)?;
        match (response.correction, response.outcome) {
            (Correction::Disabled, _) | (_, None) => {}
            (_, Some(CorrectOutcome::Plan(plan))) if !plan.actions.is_empty() => {
                let n_block = plan
                    .waypoint_action_ends
                    .get(self.settings.planner.block_segment_waypoints as usize)
                    .or(plan.waypoint_action_ends.last())
                    .map_or(plan.actions.len(), |&e| (e as usize).max(1));
                self.mode = Mode::Slow {
                    actions: plan.actions,
                    cursor: 0,
                    until_replan: n_block,
                };
            }
            (_, Some(CorrectOutcome::Plan(_))) => {
                self.mode = Mode::Idle;
            }
            (_, Some(CorrectOutcome::Loop(l))) => {
                let feedback = TargetFeedback::from(record.feedback);
                tracing::debug!(episode = %self.log.episode_key, "loop: {}", l.detail);
                self.end_target(feedback, sensors.steps).await?;
            }
            (_, Some(CorrectOutcome::NoPath(n))) => {
                let _ = n;
                self.end_target(TargetFeedback::from(record.feedback), sensors.steps)
                    .await?;
            }
        }
        Ok(())
    }
}
