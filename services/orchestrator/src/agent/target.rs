//! The target the agent pursues and what it is doing about it (its mode).

use tpmddn_core::decision::EXPLORE_TARGET;
use tpmddn_core::planning::PlanTarget;
use tpmddn_core::{Action, AgentPose};

/// The target being pursued.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Target {
    pub(super) subtask_index: u32,
    pub(super) object_class: String,
    pub(super) object_id: Option<u64>,
    pub(super) position: [f64; 2],
    pub(super) bbox: Option<[f64; 4]>,
    /// Height (world y) of the remembered object's centre, metres.
    pub(super) center_y: Option<f64>,
    pub(super) explore: bool,
    /// Whether the slow tempo already turned the agent to face it.
    pub(super) faced: bool,
    /// The known floor point the current plan heads for instead, when the map has no
    /// navigable cell near the object yet (world x, z, metres).
    pub(super) via: Option<[f64; 2]>,
}

impl Target {
    /// An exploration target at `position` (world x, z, metres) for subtask `subtask_index`.
    pub(super) fn exploring(subtask_index: u32, position: [f64; 2]) -> Self {
        Target {
            subtask_index,
            object_class: EXPLORE_TARGET.to_string(),
            object_id: None,
            position,
            bbox: None,
            center_y: None,
            explore: true,
            faced: false,
            via: None,
        }
    }

    /// The rotations that turn an agent at `pose` to face the target (`rotate_step_deg` each),
    /// empty when it is within half a step of facing it.
    pub(super) fn facing_turns(&self, pose: AgentPose, rotate_step_deg: f64) -> Vec<Action> {
        let (dx, dz) = (self.position[0] - pose.x, self.position[1] - pose.z);
        if dx.hypot(dz) < 0.3 {
            return Vec::new();
        }
        let want = dx.atan2(dz).to_degrees();
        let diff = (want - pose.yaw_deg + 540.0).rem_euclid(360.0) - 180.0;
        let n = (diff / rotate_step_deg).round() as i64;
        let turn = if n > 0 {
            Action::RotateRight
        } else {
            Action::RotateLeft
        };
        vec![turn; n.unsigned_abs() as usize]
    }

    /// The camera tilt (LookUp or LookDown, `tilt_step_deg` each) that brings the remembered
    /// object's centre nearer the middle of the view of a camera `camera_height_m` above the
    /// floor at `pose`, within the camera's tilt range; `None` when the current tilt is already
    /// the nearest to it, or the object's height is unknown.
    pub(super) fn gaze_action(
        &self,
        pose: AgentPose,
        camera_height_m: f64,
        tilt_step_deg: f64,
    ) -> Option<Action> {
        let height = self.center_y?;
        let planar = (self.position[0] - pose.x)
            .hypot(self.position[1] - pose.z)
            .max(0.1);
        // Horizon is positive looking down.
        let want = -(height - camera_height_m).atan2(planar).to_degrees();
        // The robot's tilt range (AI2-THOR's, -30° to 60°).
        let body = tpmddn_core::scene::AgentConfig::default();
        let want = ((want / tilt_step_deg).round() * tilt_step_deg)
            .clamp(body.min_horizon_deg, body.max_horizon_deg);
        if (want - pose.horizon_deg).abs() < 0.5 * tilt_step_deg {
            None
        } else if want < pose.horizon_deg {
            Some(Action::LookUp)
        } else {
            Some(Action::LookDown)
        }
    }

    pub(super) fn plan_target(&self) -> PlanTarget {
        PlanTarget {
            position: self.position,
            object_bbox: self.bbox,
            object_class: if self.explore {
                EXPLORE_TARGET.to_string()
            } else {
                self.object_class.clone()
            },
        }
    }
}

/// What the agent is doing.
#[derive(Debug, Clone, PartialEq)]
pub(super) enum Mode {
    /// Nothing under way: the next act starts a slow tempo.
    Idle,
    /// Following a plan: the actions left, and how many to take before the next slow tempo.
    Slow {
        actions: Vec<Action>,
        cursor: usize,
        until_replan: usize,
    },
    /// The specialist policy, with the actions it spent so far.
    Fast { spent: u32 },
}

#[cfg(test)]
mod tests {
    use super::*;

    fn target_at(position: [f64; 2], center_y: Option<f64>) -> Target {
        Target {
            subtask_index: 0,
            object_class: "Pot".into(),
            object_id: Some(1),
            position,
            bbox: None,
            center_y,
            explore: false,
            faced: true,
            via: None,
        }
    }

    #[test]
    fn the_agent_looks_toward_the_remembered_height_of_its_target() {
        let pose = AgentPose::new(0.0, 0.0, 0.0);
        // A pot on a high shelf 0.7 m ahead (2.33 m up) is 52° above a level camera 1.5 m up,
        // out of its 45° half field of view: look up (one step of 30°, the most allowed).
        let high = target_at([0.0, 0.7], Some(2.33));
        assert_eq!(high.gaze_action(pose, 1.5, 30.0), Some(Action::LookUp));
        let looking_up = AgentPose {
            horizon_deg: -30.0,
            ..pose
        };
        assert_eq!(high.gaze_action(looking_up, 1.5, 30.0), None);
        // A cup on a low table 0.8 m ahead (0.45 m up) is 53° below: look down twice.
        let low = target_at([0.0, 0.8], Some(0.45));
        assert_eq!(low.gaze_action(pose, 1.5, 30.0), Some(Action::LookDown));
        let down_once = AgentPose {
            horizon_deg: 30.0,
            ..pose
        };
        assert_eq!(
            low.gaze_action(down_once, 1.5, 30.0),
            Some(Action::LookDown)
        );
        // At eye height, or with no remembered height: nothing to do.
        assert_eq!(
            target_at([0.0, 1.0], Some(1.4)).gaze_action(pose, 1.5, 30.0),
            None
        );
        assert_eq!(
            target_at([0.0, 1.0], None).gaze_action(pose, 1.5, 30.0),
            None
        );
    }
}
