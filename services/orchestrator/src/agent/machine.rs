//! The [`Agent`] impl: the episode's start (BreakLLM, the memory bank's episode) and `act` as
//! a state machine over the agent's mode.

use async_trait::async_trait;
use tpmddn_bench::agents::{Agent, AgentTask, Decision, Sensors};
use tpmddn_bench::error::BenchError;
use tpmddn_core::memory::TargetFeedback;
use tpmddn_core::{Action, Panorama};

use super::target::Mode;
use super::{TempoAgent, Variant};
use crate::executor::Tempo;

#[async_trait]
impl Agent for TempoAgent {
    fn name(&self) -> &str {
        &self.name
    }

    async fn reset(&mut self, task: &AgentTask<'_>) -> Result<(), BenchError> {
        self.log.clear_for(task, &self.settings.episode_prefix);
        self.start = Some(task.start_pose);
        self.panorama = Panorama::default();
        self.stopped_at.clear();
        self.unplannable.clear();
        self.objects.clear();
        self.grid = None;
        self.failures.clear();
        self.target = None;
        self.mode = Mode::Idle;
        self.log
            .begin(&self.services, &self.settings.reasoner, task)
            .await?;
        self.log.announce_start();
        Ok(())
    }

    async fn finish(&mut self, sensors: &Sensors<'_>) -> Result<(), BenchError> {
        self.observe_outcome(sensors).await
    }

    async fn act(&mut self, sensors: &mut Sensors<'_>) -> Result<Option<Decision>, BenchError> {
        self.observe_outcome(sensors).await?;
        for _ in 0..MAX_TRANSITIONS_PER_ACTION {
            match self.transition(sensors).await? {
                Transition::Act(decision) => return Ok(Some(decision)),
                Transition::Finish => return Ok(None),
                Transition::Again => {}
            }
        }
        // Undecided after several transitions: look around.
        Ok(Some(self.choose(Action::RotateRight, Tempo::Slow)))
    }
}

/// What one transition of the agent's state machine ends in.
enum Transition {
    /// An action (or Done) for the evaluator: the step is decided.
    Act(Decision),
    /// Nothing is pending, or nothing is left to try: the episode ends.
    Finish,
    /// The mode changed without an action (a plan spent, a slow round that set up a plan or
    /// handed over to the fast tempo): the next transition decides.
    Again,
}

/// Transitions (slow → fast → slow) one [`Agent::act`] may take before it decides; past them
/// the agent looks around (one RotateRight).
const MAX_TRANSITIONS_PER_ACTION: usize = 6;

impl TempoAgent {
    /// One transition from the current mode.
    async fn transition(&mut self, sensors: &mut Sensors<'_>) -> Result<Transition, BenchError> {
        if self.log.pending().is_empty() {
            return Ok(Transition::Finish);
        }
        match self.mode.clone() {
            Mode::Slow {
                actions,
                cursor,
                until_replan,
            } => {
                if cursor < actions.len() && until_replan > 0 {
                    if let Some(stop) = self.stop_in_passing(sensors).await? {
                        return Ok(Transition::Act(stop));
                    }
                    let action = actions[cursor];
                    self.mode = Mode::Slow {
                        actions,
                        cursor: cursor + 1,
                        until_replan: until_replan - 1,
                    };
                    return Ok(Transition::Act(self.choose(action, Tempo::Slow)));
                }
                if cursor >= actions.len() {
                    // The plan is spent: at an object the fast tempo takes over.
                    match self.target.clone() {
                        Some(t) if t.explore => {
                            self.end_target(TargetFeedback::Success, sensors.steps)
                                .await?;
                        }
                        Some(t) if t.via.is_some() => {
                            // Only near the object's floor: look again (a slow round).
                            self.mode = Mode::Idle;
                        }
                        Some(_) if self.settings.variant == Variant::InstructNavLike => {
                            return Ok(Transition::Act(self.declare_done(sensors.steps).await?));
                        }
                        Some(_) => {
                            self.approach(sensors.pose);
                            return Ok(Transition::Again);
                        }
                        None => self.mode = Mode::Idle,
                    }
                }
                // A waypoint is reached: a new slow-tempo round.
                self.slow_transition(sensors).await
            }
            Mode::Fast { spent } => Ok(match self.fast_step(sensors, spent).await? {
                Some(decision) => Transition::Act(decision),
                None => Transition::Again,
            }),
            Mode::Idle => self.slow_transition(sensors).await,
        }
    }

    /// A slow-tempo round as a transition.
    async fn slow_transition(
        &mut self,
        sensors: &mut Sensors<'_>,
    ) -> Result<Transition, BenchError> {
        Ok(match self.slow_round(sensors).await? {
            Some(decision) => Transition::Act(decision),
            None if self.log.pending().is_empty() => Transition::Finish,
            None => Transition::Again,
        })
    }
}
