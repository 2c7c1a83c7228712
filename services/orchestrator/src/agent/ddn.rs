//! The DDN-like baseline's step: the fast policy alone over the instruction's candidate types.

use std::time::Instant;

use tpmddn_bench::agents::{Decision, Sensors};
use tpmddn_bench::error::BenchError;
use tpmddn_core::Action;
use tpmddn_core::planning::ActRequest;

use super::exploration::visible_types_within;
use super::{TempoAgent, err};
use crate::executor::Tempo;

impl TempoAgent {
    /// The DDN-like baseline's step: the policy over the instruction's candidate types.
    pub(super) async fn ddn_step(
        &mut self,
        sensors: &mut Sensors<'_>,
    ) -> Result<Option<Decision>, BenchError> {
        let started = Instant::now();
        let frame = sensors.observe().await?;
        let answer = self
            .services
            .policy
            .act(ActRequest {
                episode_id: self.episode_key.clone(),
                frame: frame.clone(),
                subtask_text: self.instruction.clone(),
                candidate_types: self.ddn_types.clone(),
                step: sensors.steps,
                policy: self.settings.policy.clone(),
                seed: Some(self.settings.seed),
                success_distance_m: Some(self.settings.fast_radius_m),
            })
            .await
            .map_err(err)?;
        self.stats.fast_s += started.elapsed().as_secs_f64();
        if answer.action == Action::Done {
            // Move on from what was just reached: its types are no longer sought.
            let near = visible_types_within(&frame, self.settings.fast_radius_m);
            self.ddn_types
                .retain(|t| !near.iter().any(|n| n.eq_ignore_ascii_case(t)));
        }
        Ok(Some(self.choose(answer.action, Tempo::Fast)))
    }
}
