//! The fast tempo: the specialist policy near the target, stopping there (Done), and
//! StatusMLLM's judgement of what the stop completed; stopping in passing on a slow-tempo path.

use std::time::Instant;

use tpmddn_bench::agents::{Decision, Sensors};
use tpmddn_bench::error::BenchError;
use tpmddn_core::decision::StatusRequest;
use tpmddn_core::memory::{ObjectMemoryEntry, TargetFeedback};
use tpmddn_core::planning::ActRequest;
use tpmddn_core::{Action, AgentPose, Frame};

use super::exploration::visible_types_within;
use super::target::{Mode, Target};
use super::{TempoAgent, Variant, err};
use crate::executor::{EpisodeEvent, StatusJudgement, Tempo};

impl TempoAgent {
    /// Hands over to the fast tempo, after turning to face the target (slow-tempo turns).
    pub(super) fn approach(&mut self, pose: AgentPose) {
        let turns = match self.target.as_mut() {
            Some(t) if !t.faced => {
                t.faced = true;
                t.facing_turns(pose, self.settings.planner.rotate_step_deg)
            }
            _ => Vec::new(),
        };
        self.mode = if turns.is_empty() {
            Mode::Fast { spent: 0 }
        } else {
            let n = turns.len();
            Mode::Slow {
                actions: turns,
                cursor: 0,
                until_replan: n,
            }
        };
    }

    /// Declares the pursued subtask done without StatusMLLM.
    pub(super) async fn declare_done(&mut self, step: u32) -> Result<Decision, BenchError> {
        if let Some(t) = self.target.clone() {
            self.set_done(t.subtask_index, step).await?;
        }
        self.end_target(TargetFeedback::Success, step).await?;
        Ok(self.choose(Action::Done, Tempo::Fast))
    }

    pub(super) fn choose(&mut self, action: Action, tempo: Tempo) -> Decision {
        let subtask = self.target.as_ref().map_or(0, |t| t.subtask_index);
        self.log.choose(action, tempo, subtask)
    }

    /// One fast-tempo step: the policy's action, and StatusMLLM on Done.
    pub(super) async fn fast_step(
        &mut self,
        sensors: &mut Sensors<'_>,
        spent: u32,
    ) -> Result<Option<Decision>, BenchError> {
        let started = Instant::now();
        let step = sensors.steps;
        if spent >= self.settings.fast_max_steps {
            self.end_target(
                TargetFeedback::OtherFailure(
                    "the fast policy did not finish near the target".into(),
                ),
                step,
            )
            .await?;
            self.log.stats.fast_s += started.elapsed().as_secs_f64();
            return Ok(None);
        }
        let frame = sensors.observe().await?;
        let Some(target) = self.target.clone() else {
            self.mode = Mode::Idle;
            return Ok(None);
        };
        let mut candidates = vec![target.object_class.clone()];
        if let Some(sub) = self.log.subtasks.get(target.subtask_index as usize) {
            for t in &sub.candidate_types {
                if !candidates.iter().any(|c| c.eq_ignore_ascii_case(t)) {
                    candidates.push(t.clone());
                }
            }
        }
        let text = self
            .log
            .subtasks
            .get(target.subtask_index as usize)
            .map(|s| s.text.clone())
            .unwrap_or_default();
        let answer = self
            .services
            .policy
            .act(ActRequest {
                episode_id: self.log.episode_key.clone(),
                frame: frame.clone(),
                subtask_text: text,
                candidate_types: candidates,
                step,
                policy: self.settings.policy.clone(),
                seed: Some(self.settings.seed),
                success_distance_m: Some(self.settings.fast_radius_m),
            })
            .await
            .map_err(err)?;
        self.log.stats.fast_s += started.elapsed().as_secs_f64();
        // The agent's own map may already place it within ε_dis of the target, in view.
        let near = self.arrived(sensors.pose, &target);
        let in_view = near
            && visible_types_within(&frame, self.settings.fast_radius_m)
                .iter()
                .any(|t| t.eq_ignore_ascii_case(&target.object_class));
        if near && !in_view {
            // Near it and facing it, but it is out of the view: above or below. Look where
            // the map puts it.
            let camera_height_m = frame.world_from_camera.translation.vector.y;
            if let Some(look) = target.gaze_action(
                sensors.pose,
                camera_height_m,
                self.settings.planner.rotate_step_deg,
            ) {
                self.mode = Mode::Fast { spent: spent + 1 };
                return Ok(Some(self.choose(look, Tempo::Fast)));
            }
        }
        let arrived = in_view;
        if answer.action != Action::Done && !arrived {
            self.mode = Mode::Fast { spent: spent + 1 };
            return Ok(Some(self.choose(answer.action, Tempo::Fast)));
        }
        self.stop_at_target(frame, sensors.pose, step)
            .await
            .map(Some)
    }

    /// The agent has reached the pursued target: Done, and StatusMLLM judges from `frame` (a
    /// view from `pose` with the target in it) which subtask, if any, that completed.
    pub(super) async fn stop_at_target(
        &mut self,
        frame: Frame,
        pose: AgentPose,
        step: u32,
    ) -> Result<Decision, BenchError> {
        if !self.settings.status_mllm {
            return self.declare_done(step).await;
        }
        // The navigation to the target succeeded; StatusMLLM judges whether it completes a
        // subtask (a reached target that does not stays in memory, so it is not chosen again
        // for that subtask).
        if let Some(t) = self.target.take() {
            if let Some(id) = t.object_id {
                self.stopped_at.push(id);
            }
            self.record_target(&t, TargetFeedback::Success, step)
                .await?;
        }
        self.mode = Mode::Idle;
        self.judge_and_stop(frame, pose, step).await
    }

    /// Done at `pose`, StatusMLLM judging from `frame` which pending subtask, if any, that
    /// completed (the agent stops there whatever its verdict, as the paper's fast tempo does;
    /// the verdict only decides what is still pending).
    pub(super) async fn judge_and_stop(
        &mut self,
        frame: Frame,
        pose: AgentPose,
        step: u32,
    ) -> Result<Decision, BenchError> {
        let request = StatusRequest {
            episode_id: self.log.episode_key.clone(),
            reasoner: self.settings.reasoner.clone(),
            context: Some(self.context(pose, step)),
            frame,
            success_distance_m: Some(self.settings.fast_radius_m),
        };
        let judged = self
            .services
            .reasoner
            .update_status(request)
            .await
            .map_err(err)?;
        self.log.usage.add(&judged.usage);
        let judgement = StatusJudgement {
            step,
            completed_subtask: judged.completed_subtask,
            reason: judged.reason.clone(),
            status: judged.status.clone(),
        };
        self.log.judgements.push(judgement.clone());
        self.log.emit(EpisodeEvent::Status {
            episode_id: self.log.dataset_episode.clone(),
            repeat: self.log.repeat,
            judgement,
        });
        for k in newly_done(&self.log.status, judged.completed_subtask, &judged.status) {
            self.set_done(k, step).await?;
        }
        Ok(self.choose(Action::Done, Tempo::Fast))
    }

    /// On a slow-tempo path: when the agent at `pose` is within ε_dis (less a 0.15 m margin)
    /// of a remembered object of a pending subtask's candidate types that it has not stopped at
    /// yet, it stops there (Done, StatusMLLM judging the current view); `None` otherwise. A
    /// judgement that completes the pursued target's subtask ends that target; otherwise the
    /// plan goes on (a Done does not move the agent).
    pub(super) async fn stop_in_passing(
        &mut self,
        sensors: &Sensors<'_>,
    ) -> Result<Option<Decision>, BenchError> {
        if self.settings.variant != Variant::Awm || !self.settings.stop_in_passing {
            return Ok(None);
        }
        let pose = sensors.pose;
        let reach = self.settings.fast_radius_m - 0.15;
        // The types StatusMLLM can accept: each pending subtask's first candidate.
        let wanted: Vec<&str> = self
            .log
            .pending()
            .iter()
            .filter_map(|&i| self.log.subtasks.get(i as usize))
            .filter_map(|s| s.candidate_types.first().map(String::as_str))
            .collect();
        let Some(object_id) =
            object_in_reach(&self.objects, &wanted, &self.stopped_at, pose, reach)
        else {
            return Ok(None);
        };
        self.stopped_at.push(object_id);
        let frame = sensors.observe().await?;
        let pursued = self.target.as_ref().map(|t| t.subtask_index);
        let decision = self.judge_and_stop(frame, pose, sensors.steps).await?;
        if let Some(k) = pursued
            && self.log.status.get(k as usize) == Some(&true)
        {
            self.target = None;
            self.mode = Mode::Idle;
        }
        Ok(Some(decision))
    }

    /// The view of the latest panorama (taken at `pose`) that shows `target`'s class within
    /// ε_dis, when the remembered object is within ε_dis less a 0.15 m margin of `pose`; an
    /// error when the panorama's frames do not decode.
    pub(super) fn panorama_view(
        &self,
        pose: AgentPose,
        target: &Target,
    ) -> Result<Option<Frame>, BenchError> {
        if target.explore
            || target.plan_target().distance_xz(pose.x, pose.z) > self.settings.fast_radius_m - 0.15
        {
            return Ok(None);
        }
        Ok(self
            .panorama
            .frames()
            .map_err(err)?
            .iter()
            .find(|f| {
                visible_types_within(f, self.settings.fast_radius_m)
                    .iter()
                    .any(|t| t.eq_ignore_ascii_case(&target.object_class))
            })
            .cloned())
    }

    /// Whether the target's remembered floor box is within ε_dis (less a 0.15 m margin) of
    /// `pose` and within the camera's horizontal field of view (the caller also checks that its
    /// class is in view).
    pub(super) fn arrived(&self, pose: AgentPose, target: &Target) -> bool {
        if target.explore || target.bbox.is_none() {
            return false;
        }
        let d = target.plan_target().distance_xz(pose.x, pose.z);
        if d > self.settings.fast_radius_m - 0.15 {
            return false;
        }
        let turns = target.facing_turns(pose, self.settings.planner.rotate_step_deg);
        turns.len() <= 1
    }
}

/// The subtasks a StatusMLLM judgement completes, in index order: those pending in `status`
/// (the agent's status before the judgement) that the judgement names or its status marks done
/// (one view may satisfy several demands).
pub(super) fn newly_done(
    status: &[bool],
    completed: Option<u32>,
    judged_status: &[bool],
) -> Vec<u32> {
    (0..status.len() as u32)
        .filter(|&k| {
            !status[k as usize]
                && (completed == Some(k) || judged_status.get(k as usize) == Some(&true))
        })
        .collect()
}

/// The id of the remembered object nearest `pose` whose class is one of `wanted` (ASCII
/// case-insensitive), whose floor box is within `reach_m` metres of `pose`, and which is not in
/// `stopped_at`; `None` when there is none.
pub(super) fn object_in_reach(
    objects: &[ObjectMemoryEntry],
    wanted: &[&str],
    stopped_at: &[u64],
    pose: AgentPose,
    reach_m: f64,
) -> Option<u64> {
    objects
        .iter()
        .filter(|o| {
            !stopped_at.contains(&o.object_id)
                && wanted
                    .iter()
                    .any(|t| t.eq_ignore_ascii_case(&o.object_class))
        })
        .map(|o| (o.distance_xz(pose.x, pose.z), o.object_id))
        .filter(|(d, _)| *d <= reach_m)
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, id)| id)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_judgement_completes_every_pending_subtask_it_names_or_marks_done() {
        // Subtask 2 named, 1 marked too, 0 done before (marked again): 1 and 2.
        assert_eq!(
            newly_done(&[true, false, false], Some(2), &[true, true, true]),
            vec![1, 2]
        );
        // Named without its status marked (a backend's slip): still completed.
        assert_eq!(
            newly_done(&[false, false], Some(0), &[false, false]),
            vec![0]
        );
        // Nothing named, one marked.
        assert_eq!(newly_done(&[false, false], None, &[false, true]), vec![1]);
        // Named but already done, or out of range: nothing.
        assert!(newly_done(&[true, false], Some(0), &[true, false]).is_empty());
        assert!(newly_done(&[false], Some(3), &[false]).is_empty());
    }

    #[test]
    fn a_stop_in_passing_picks_the_nearest_wanted_object_not_stopped_at_yet() {
        let pose = AgentPose::new(0.0, 0.0, 0.0);
        let objects = [
            // A sofa whose near end is 1.2 m away (its centre is 2.2 m away).
            ObjectMemoryEntry::seen_once(1, "Sofa", [1.2, -1.0, 3.2, 1.0], 0.5),
            // An armchair 0.8 m away, and another 1.6 m away (out of reach).
            ObjectMemoryEntry::seen_once(2, "ArmChair", [0.0, 0.8, 0.5, 1.3], 0.5),
            ObjectMemoryEntry::seen_once(3, "ArmChair", [-2.1, -0.3, -1.6, 0.3], 0.5),
            // A television 0.5 m away, not wanted.
            ObjectMemoryEntry::seen_once(4, "Television", [-0.5, -0.9, 0.5, -0.5], 0.5),
        ];
        let wanted = ["sofa", "ArmChair"];
        assert_eq!(object_in_reach(&objects, &wanted, &[], pose, 1.35), Some(2));
        assert_eq!(
            object_in_reach(&objects, &wanted, &[2], pose, 1.35),
            Some(1)
        );
        assert_eq!(
            object_in_reach(&objects, &wanted, &[1, 2], pose, 1.35),
            None
        );
        assert_eq!(object_in_reach(&objects, &wanted, &[2], pose, 1.0), None);
        assert_eq!(
            object_in_reach(&objects, &["Television"], &[], pose, 0.4),
            None
        );
    }
}
