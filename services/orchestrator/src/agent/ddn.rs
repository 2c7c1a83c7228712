//! The DDN-like baseline, its own [`Agent`]: the fast policy alone over the candidate types of
//! every subtask BreakLLM found in the instruction (no map, no planner, no StatusMLLM: a
//! stand-in for DDN).

use std::time::Instant;

use async_trait::async_trait;
use tokio::sync::mpsc::UnboundedSender;
use tpmddn_bench::agents::{Agent, AgentTask, Decision, Sensors};
use tpmddn_bench::error::BenchError;
use tpmddn_core::Action;
use tpmddn_core::planning::ActRequest;

use super::episode::EpisodeLog;
use super::exploration::visible_types_within;
use super::{AgentSettings, LoggedAgent, Services, err};
use crate::executor::{EpisodeEvent, Tempo};

/// The DDN-like baseline (see the module docs).
pub struct DdnAgent {
    name: String,
    services: Services,
    settings: AgentSettings,
    log: EpisodeLog,
    /// The object types still sought: every subtask's candidates, without those reached.
    sought: Vec<String>,
}

impl DdnAgent {
    /// The baseline named `name` (for reports) over `services` with `settings` (the policy,
    /// the reasoner for BreakLLM, ε_dis, the seed and the episode prefix are used).
    pub fn new(name: impl Into<String>, services: Services, settings: AgentSettings) -> Self {
        DdnAgent {
            name: name.into(),
            services,
            settings,
            log: EpisodeLog::default(),
            sought: Vec::new(),
        }
    }
}

impl LoggedAgent for DdnAgent {
    fn log(&self) -> &EpisodeLog {
        &self.log
    }

    fn set_events(&mut self, events: Option<UnboundedSender<EpisodeEvent>>) {
        self.log.events = events;
    }
}

#[async_trait]
impl Agent for DdnAgent {
    fn name(&self) -> &str {
        &self.name
    }

    async fn reset(&mut self, task: &AgentTask<'_>) -> Result<(), BenchError> {
        self.log.clear_for(task, &self.settings.episode_prefix);
        self.log
            .begin(&self.services, &self.settings.reasoner, task)
            .await?;
        self.sought.clear();
        for s in &self.log.subtasks {
            for t in &s.candidate_types {
                if !self.sought.iter().any(|d| d.eq_ignore_ascii_case(t)) {
                    self.sought.push(t.clone());
                }
            }
        }
        self.log.announce_start();
        Ok(())
    }

    async fn finish(&mut self, sensors: &Sensors<'_>) -> Result<(), BenchError> {
        self.log.record_outcome(&self.services, sensors).await?;
        Ok(())
    }

    /// The policy's action on the current frame; after a Done, the types in reach are no
    /// longer sought.
    async fn act(&mut self, sensors: &mut Sensors<'_>) -> Result<Option<Decision>, BenchError> {
        self.log.record_outcome(&self.services, sensors).await?;
        let started = Instant::now();
        let frame = sensors.observe().await?;
        let answer = self
            .services
            .policy
            .act(ActRequest {
                episode_id: self.log.episode_key.clone(),
                frame: frame.clone(),
                subtask_text: self.log.instruction.clone(),
                candidate_types: self.sought.clone(),
                step: sensors.steps,
                policy: self.settings.policy.clone(),
                seed: Some(self.settings.seed),
                success_distance_m: Some(self.settings.fast_radius_m),
            })
            .await
            .map_err(err)?;
        self.log.stats.fast_s += started.elapsed().as_secs_f64();
        if answer.action == Action::Done {
            // Move on from what was just reached: its types are no longer sought.
            let near = visible_types_within(&frame, self.settings.fast_radius_m);
            self.sought
                .retain(|t| !near.iter().any(|n| n.eq_ignore_ascii_case(t)));
        }
        Ok(Some(self.log.choose(answer.action, Tempo::Fast, 0)))
    }
}
