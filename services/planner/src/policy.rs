//! The fast-tempo specialist policy behind the [`Policy`] port.
//!
//! **This is a stand-in for the paper's pretrained DDN network**, which is not available here.
//! [`DetectionPolicy`] reads the frame's ground-truth instance segmentation
//! (`Frame::instance_types`, the labels a segmentation sensor gives) as its object detector and
//! the depth image for distances, and follows simple rules: turn toward and approach the visible
//! candidate object, explore (move where the way is clear, else turn, one way all episode) when
//! none is visible, and answer Done once the candidate is estimated within ε_dis, or when it is
//! straight ahead within [`PolicySettings::blocked_stop_extra_m`] more but something stands in
//! the way (as near as the way allows). A learned policy can implement the same port later.

use std::collections::BTreeMap;

use async_trait::async_trait;
use nalgebra::Point3;
use tpmddn_core::body::{AGENT_BODY_HEIGHT_M, MIN_BLOCKING_HEIGHT_M};
use tpmddn_core::planning::{ActRequest, ActResponse, Policy, check_success_distance};
use tpmddn_core::{Action, CoreError, Frame};

/// The name of [`DetectionPolicy`] on the wire (`ActRequest.policy`).
pub const POLICY_NAME: &str = "gt-detection";

/// Settings of [`DetectionPolicy`]: the paper's ε_dis, the simulator's step sizes and a few
/// documented choices.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PolicySettings {
    /// ε_dis: the success distance of the task, metres. Default 1.5 (the paper's).
    pub epsilon_dis_m: f64,
    /// Done is answered when the estimated distance is within ε_dis minus this margin, metres
    /// (depth sees only the object's near surface). Default 0.15.
    pub done_margin_m: f64,
    /// Distance of one MoveAhead, metres. Default 0.25.
    pub move_step_m: f64,
    /// Angle of one rotation or look, degrees. Default 30.
    pub rotate_step_deg: f64,
    /// Agent radius, metres (the width of the corridor checked ahead). Default 0.2.
    pub agent_radius_m: f64,
    /// Camera pitch while approaching a candidate, degrees, positive down: 30 shows the floor
    /// from 0.4 m ahead of a 1.5 m camera. Default 30.
    pub approach_horizon_deg: f64,
    /// Fewest pixels of a candidate for it to count as seen. Default 12.
    pub min_pixels: usize,
    /// Clear distance ahead needed to explore forward, metres. Default 1.0.
    pub explore_clearance_m: f64,
    /// Seed of the exploration choices when the request has none. Default 0.
    pub seed: u64,
    /// A candidate straight ahead with the way to it blocked is answered Done (as near as
    /// the way allows) within ε_dis plus this much, metres. Default 0.35 (BENCHMARKS.md has
    /// what 0.35 and 0.5 measured).
    pub blocked_stop_extra_m: f64,
}

impl Default for PolicySettings {
    fn default() -> Self {
        PolicySettings {
            epsilon_dis_m: 1.5,
            done_margin_m: 0.15,
            move_step_m: tpmddn_core::body::MOVE_STEP_M,
            rotate_step_deg: tpmddn_core::body::ROTATE_STEP_DEG,
            agent_radius_m: tpmddn_core::body::AGENT_RADIUS_M,
            approach_horizon_deg: 30.0,
            min_pixels: 12,
            explore_clearance_m: 1.0,
            seed: 0,
            blocked_stop_extra_m: 0.35,
        }
    }
}

/// A candidate object seen in the frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Sighting {
    /// Its instance id in the segmentation.
    pub instance_id: u32,
    /// Its object type.
    pub object_type: String,
    /// Pixels it covers.
    pub pixels: usize,
    /// World (x, z) of the centroid of its visible points, metres.
    pub position_xz: [f64; 2],
    /// Planar distance from the agent to that centroid, metres.
    pub distance_m: f64,
    /// Angle from the agent's heading to that centroid, degrees, positive to the right.
    pub bearing_deg: f64,
}

/// Why the policy chose its action.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reason {
    /// A candidate is within ε_dis.
    Arrived,
    /// Turning toward a visible candidate.
    TurnToward,
    /// Tilting the camera to the approach (or exploration) pitch.
    Tilt,
    /// The way ahead is blocked: turning away.
    Blocked,
    /// Moving toward a visible candidate.
    Approach,
    /// No candidate visible: exploring.
    Explore,
}

/// The policy's choice with its grounds.
#[derive(Debug, Clone, PartialEq)]
pub struct Decision {
    /// The action.
    pub action: Action,
    /// Why.
    pub reason: Reason,
    /// The candidate it went for, if one is visible.
    pub sighting: Option<Sighting>,
    /// Free distance ahead in the body's corridor, metres (infinite when nothing was seen
    /// there), and the instance id of what ends it.
    pub clear_ahead: (f64, u32),
}

/// The rule-based specialist policy over ground-truth detections (see the module docs).
#[derive(Debug, Clone, Copy, Default)]
pub struct DetectionPolicy {
    /// Settings.
    pub settings: PolicySettings,
}

fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl DetectionPolicy {
    /// A policy with `settings`.
    pub fn new(settings: PolicySettings) -> Self {
        DetectionPolicy { settings }
    }

    /// The action for `frame` given the subtask's `candidate_types` (AI2-THOR object types,
    /// compared without case) at episode step `step`; `seed` drives exploration (the settings'
    /// seed when `None`). A malformed frame is `InvalidArgument`.
    pub fn decide(
        &self,
        frame: &Frame,
        candidate_types: &[String],
        step: u32,
        seed: Option<u64>,
    ) -> Result<Decision, CoreError> {
        frame.validate()?;
        let s = &self.settings;
        let pose = frame.agent_pose;
        let wanted: Vec<String> = candidate_types.iter().map(|t| t.to_lowercase()).collect();
        let is_candidate = |id: u32| {
            frame
                .instance_types
                .get(&id)
                .is_some_and(|t| wanted.contains(&t.to_lowercase()))
        };
        // The three headings one action away: turn left, straight on, turn right.
        let headings: [[f64; 2]; 3] = [-1.0, 0.0, 1.0].map(|k: f64| {
            let yaw = (pose.yaw_deg + k * s.rotate_step_deg).to_radians();
            [yaw.sin(), yaw.cos()]
        });
        let fwd = headings[1];
        let right = [fwd[1], -fwd[0]];
        let half_width = s.agent_radius_m + 0.05;
        // Per candidate instance: pixels, nearest planar distance, floor bbox of its points.
        let mut seen: BTreeMap<u32, (usize, f64, [f64; 4])> = BTreeMap::new();
        // Free distance along each heading's body corridor; what ends the straight one.
        let mut clear = [f64::INFINITY; 3];
        let mut blocked_by = 0u32;
        let mut target_ahead = f64::INFINITY;
        let (mut left_hits, mut right_hits) = (0usize, 0usize);
        let w = frame.width as usize;
        for (i, (&d, &id)) in frame.depth_m.iter().zip(&frame.instance).enumerate() {
            if d <= 0.0 {
                continue;
            }
            let (col, row) = ((i % w) as u32, (i / w) as u32);
            let cam = frame.intrinsics.unproject(col, row, f64::from(d));
            let p = frame.world_from_camera * Point3::new(cam[0], cam[1], cam[2]);
            let (rx, rz) = (p.x - pose.x, p.z - pose.z);
            let candidate = id != 0 && is_candidate(id);
            if candidate {
                let planar = (rx * rx + rz * rz).sqrt();
                let e = seen.entry(id).or_insert((
                    0,
                    f64::INFINITY,
                    [
                        f64::INFINITY,
                        f64::INFINITY,
                        f64::NEG_INFINITY,
                        f64::NEG_INFINITY,
                    ],
                ));
                e.0 += 1;
                e.1 = e.1.min(planar);
                e.2 = [
                    e.2[0].min(p.x),
                    e.2[1].min(p.z),
                    e.2[2].max(p.x),
                    e.2[3].max(p.z),
                ];
            }
            if p.y <= MIN_BLOCKING_HEIGHT_M || p.y >= AGENT_BODY_HEIGHT_M {
                continue;
            }
            for (k, h) in headings.iter().enumerate() {
                let ahead = rx * h[0] + rz * h[1];
                let side = rx * h[1] - rz * h[0];
                if ahead > 0.0 && side.abs() < half_width {
                    if candidate {
                        if k == 1 {
                            target_ahead = target_ahead.min(ahead);
                        }
                    } else if ahead < clear[k] {
                        clear[k] = ahead;
                        if k == 1 {
                            blocked_by = id;
                        }
                    }
                }
            }
            let ahead = rx * fwd[0] + rz * fwd[1];
            if !candidate && ahead > 0.0 && ahead < s.explore_clearance_m {
                if rx * right[0] + rz * right[1] < 0.0 {
                    left_hits += 1;
                } else {
                    right_hits += 1;
                }
            }
        }
        let sighting = seen
            .into_iter()
            .filter(|(_, (n, _, _))| *n >= s.min_pixels)
            .map(|(id, (n, nearest, b))| {
                // The centre of the visible points' floor box, but no nearer than the nearest
                // point plus half the visible extent (a long object seen end-on).
                let c = [(b[0] + b[2]) / 2.0, (b[1] + b[3]) / 2.0];
                let (rx, rz) = (c[0] - pose.x, c[1] - pose.z);
                let extent = (b[2] - b[0]).max(b[3] - b[1]).min(2.0);
                Sighting {
                    instance_id: id,
                    object_type: frame.instance_types.get(&id).cloned().unwrap_or_default(),
                    pixels: n,
                    position_xz: c,
                    distance_m: (rx * rx + rz * rz).sqrt().max(nearest + extent / 2.0),
                    bearing_deg: (rx * right[0] + rz * right[1])
                        .atan2(rx * fwd[0] + rz * fwd[1])
                        .to_degrees(),
                }
            })
            .min_by(|a, b| a.distance_m.total_cmp(&b.distance_m));
        let decision = |action, reason, sighting| Decision {
            action,
            reason,
            sighting,
            clear_ahead: (clear[1], blocked_by),
        };
        let near_block = s.move_step_m + s.agent_radius_m + 0.1;
        let free = |k: usize| clear[k] >= near_block;
        let turn = |k: usize| {
            if k == 0 {
                Action::RotateLeft
            } else {
                Action::RotateRight
            }
        };
        if let Some(t) = sighting {
            // Away from the side more of the near obstacle points are on, when blocked.
            let turn_away = if left_hits > right_hits {
                Action::RotateRight
            } else {
                Action::RotateLeft
            };
            // Arrived: estimated within ε_dis (less the margin), or as near as the way allows
            // (the candidate itself fills the corridor ahead).
            if t.distance_m <= s.epsilon_dis_m - s.done_margin_m
                || (target_ahead < near_block && t.bearing_deg.abs() <= s.rotate_step_deg)
            {
                return Ok(decision(Action::Done, Reason::Arrived, Some(t)));
            }
            if pose.horizon_deg < s.approach_horizon_deg - 1e-6 {
                return Ok(decision(Action::LookDown, Reason::Tilt, Some(t)));
            }
            // The heading nearest the candidate; straight on while the bearing is within three
            // quarters of a step (the estimate moves as the view does: no dithering).
            // A candidate up to one and a half steps aside is approached obliquely while the
            // way ahead is free (the near field of a side heading is not in view).
            let wanted = if t.bearing_deg.abs() <= 0.75 * s.rotate_step_deg
                || (t.bearing_deg.abs() <= 1.5 * s.rotate_step_deg && free(1))
            {
                1
            } else if t.bearing_deg > 0.0 {
                2
            } else {
                0
            };
            let choose = |k: usize| match k {
                1 => (Action::MoveAhead, Reason::Approach),
                k => (turn(k), Reason::TurnToward),
            };
            if free(wanted) || (wanted != 1 && !free(1)) {
                let (a, r) = choose(wanted);
                return Ok(decision(a, r, Some(t)));
            }
            // Facing it with something in between, and near: as near as the way allows.
            // (Side-stepping here turns it half a step aside, where turning back toward it is
            // free: a two-step cycle the agent would repeat until its budget ran out.)
            if wanted == 1 && t.distance_m <= s.epsilon_dis_m + s.blocked_stop_extra_m {
                return Ok(decision(Action::Done, Reason::Arrived, Some(t)));
            }
            // The way toward it is blocked: the free heading nearest it (side-stepping).
            let best = (0..3).filter(|&k| free(k)).min_by(|&a, &b| {
                let off = |k: usize| (t.bearing_deg - (k as f64 - 1.0) * s.rotate_step_deg).abs();
                off(a).total_cmp(&off(b))
            });
            // Now and then turn away instead, so that no two-step cycle lasts.
            let roll = mix(seed.unwrap_or(s.seed) ^ mix(u64::from(step)));
            return Ok(match best {
                Some(k) if !roll.is_multiple_of(4) => {
                    let (a, _) = choose(k);
                    decision(a, Reason::Blocked, Some(t))
                }
                _ => decision(turn_away, Reason::Blocked, Some(t)),
            });
        }
        let seed = seed.unwrap_or(s.seed);
        let roll = mix(seed ^ mix(u64::from(step)));
        if clear[1] >= s.explore_clearance_m.max(near_block) && !roll.is_multiple_of(4) {
            return Ok(decision(Action::MoveAhead, Reason::Explore, None));
        }
        // One sweep direction for the whole episode (by the seed), blocked ahead or not: turns
        // that went one way and then the other at random scanned the same few headings again
        // and again, and turning away from the nearer side when blocked, the sweep's way when
        // not, went back and forth between a blocked heading and a free one.
        let a = if mix(seed) & 8 == 0 {
            Action::RotateRight
        } else {
            Action::RotateLeft
        };
        Ok(decision(a, Reason::Explore, None))
    }
}

#[async_trait]
impl Policy for DetectionPolicy {
    async fn act(&self, request: ActRequest) -> Result<ActResponse, CoreError> {
        if !(request.policy.is_empty() || request.policy == POLICY_NAME) {
            return Err(CoreError::invalid_argument(format!(
                "unknown policy {:?}: this service has {POLICY_NAME:?} (ground-truth detections \
                 standing in for the pretrained DDN network)",
                request.policy
            )));
        }
        // The run's ε_dis, when it names one, in place of the configured one.
        let policy = match request.success_distance_m {
            None => *self,
            Some(d) => {
                check_success_distance(d, "success_distance_m")?;
                DetectionPolicy::new(PolicySettings {
                    epsilon_dis_m: d,
                    ..self.settings
                })
            }
        };
        let d = policy.decide(
            &request.frame,
            &request.candidate_types,
            request.step,
            request.seed,
        )?;
        Ok(ActResponse {
            action: d.action,
            probabilities: Vec::new(),
            policy: POLICY_NAME.to_string(),
        })
    }
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;

    use nalgebra::{Isometry3, Translation3, UnitQuaternion};
    use tpmddn_core::{AgentPose, Intrinsics};

    use super::*;

    const SIDE: u32 = 30;

    /// A level camera 1.5 m above the floor at the origin, facing +z (yaw 0): nothing seen
    /// but the pixels `fill` sets (rows and columns, the depth there and the instance).
    fn frame(fill: &[(std::ops::Range<u32>, std::ops::Range<u32>, f32, u32)]) -> Frame {
        let n = (SIDE * SIDE) as usize;
        let (mut depth_m, mut instance) = (vec![0.0f32; n], vec![0u32; n]);
        for (rows, cols, depth, id) in fill {
            for r in rows.clone() {
                for c in cols.clone() {
                    let i = (r * SIDE + c) as usize;
                    depth_m[i] = *depth;
                    instance[i] = *id;
                }
            }
        }
        Frame {
            width: SIDE,
            height: SIDE,
            rgb: vec![128; n * 3],
            depth_m,
            instance,
            instance_types: BTreeMap::from([
                (5, "DiningTable".to_string()),
                (7, "Chair".to_string()),
            ]),
            intrinsics: Intrinsics::from_hfov(SIDE, SIDE, 90.0),
            world_from_camera: Isometry3::from_parts(
                Translation3::new(0.0, 1.5, 0.0),
                UnitQuaternion::identity(),
            ),
            agent_pose: AgentPose::new(0.0, 0.0, 0.0),
        }
    }

    /// The policy with the camera pitch it wants at 0, so that the level camera approaches.
    fn level_policy() -> DetectionPolicy {
        DetectionPolicy::new(PolicySettings {
            approach_horizon_deg: 0.0,
            ..PolicySettings::default()
        })
    }

    #[tokio::test]
    async fn a_run_s_success_distance_moves_where_the_policy_answers_done() {
        let policy = level_policy();
        let request = |success_distance_m| ActRequest {
            episode_id: "e".into(),
            // A chair 1.6 m ahead (about 1.7 m by its centroid), the way to it free.
            frame: frame(&[(11..15, 13..17, 1.6, 7)]),
            subtask_text: String::new(),
            candidate_types: vec!["Chair".into()],
            step: 3,
            policy: String::new(),
            seed: Some(1),
            success_distance_m,
        };
        // The paper's 1.5 m: walk on.
        let paper = policy.act(request(None)).await.unwrap();
        assert_eq!(paper.action, Action::MoveAhead);
        assert_eq!(policy.act(request(Some(1.5))).await.unwrap(), paper);
        // Within a run's 2 m less the margin: Done.
        let wider = policy.act(request(Some(2.0))).await.unwrap();
        assert_eq!(wider.action, Action::Done);
        for bad in [0.0, -1.0, f64::INFINITY, 21.0] {
            let e = policy.act(request(Some(bad))).await.unwrap_err();
            assert_eq!(e.kind, tpmddn_core::ErrorKind::InvalidArgument, "{bad}");
            assert!(e.message.contains("success_distance_m"), "{}", e.message);
        }
    }

    #[test]
    fn a_near_candidate_behind_an_obstacle_straight_ahead_is_as_near_as_the_way_allows() {
        let chair = |depth| (11..15, 13..17, depth, 7);
        // A table edge 0.35 m ahead, 1.2 to 1.5 m high, across the body's corridor.
        let table = || (16..30, 10..20, 0.35, 5);
        let policy = level_policy();
        let wanted = ["Chair".to_string()];
        let d = policy
            .decide(&frame(&[chair(1.6), table()]), &wanted, 3, Some(1))
            .unwrap();
        let seen = d.sighting.as_ref().expect("the chair is seen");
        // The centroid 1.6 m away, pushed back by half the visible width (0.32 m): beyond
        // ε_dis less the margin, within ε_dis + 0.35.
        assert!((1.6..=1.8).contains(&seen.distance_m), "{seen:?}");
        assert!(d.clear_ahead.0 < 0.4, "{d:?}");
        assert_eq!((d.action, d.reason), (Action::Done, Reason::Arrived));
        // Farther than ε_dis + 0.35: it looks for a way round instead.
        let far = policy
            .decide(&frame(&[chair(2.4), table()]), &wanted, 3, Some(1))
            .unwrap();
        assert_ne!(far.action, Action::Done, "{far:?}");
        // With the way free it walks on.
        let free = policy
            .decide(&frame(&[chair(1.6)]), &wanted, 3, Some(1))
            .unwrap();
        assert_eq!(
            (free.action, free.reason),
            (Action::MoveAhead, Reason::Approach)
        );
    }

    #[test]
    fn exploring_turns_one_way_all_episode() {
        // A wall 0.8 m ahead filling the view: nothing to approach, room to turn, but not
        // the clear metre ahead that exploring walks into.
        let wall = frame(&[(0..SIDE, 0..SIDE, 0.8, 0)]);
        let policy = level_policy();
        for seed in 0..8u64 {
            let turns: Vec<Action> = (0..20u32)
                .map(|step| policy.decide(&wall, &[], step, Some(seed)).unwrap())
                .filter(|d| d.reason == Reason::Explore && d.action != Action::MoveAhead)
                .map(|d| d.action)
                .collect();
            assert!(turns.len() >= 5, "seed {seed}: {turns:?}");
            assert!(
                turns.windows(2).all(|w| w[0] == w[1]),
                "seed {seed}: {turns:?}"
            );
            // Blocked 0.4 m ahead by something on the left (open to the right): the same way.
            // (Turning away from the blocked side here and the sweep's way one step later
            // went back and forth between the two headings: test-0015's last eight steps.)
            let blocked = frame(&[(0..SIDE, 0..15, 0.4, 0), (0..SIDE, 15..SIDE, 3.0, 0)]);
            let d = policy.decide(&blocked, &[], 3, Some(seed)).unwrap();
            assert!(d.clear_ahead.0 < 0.5, "{d:?}");
            assert_eq!(
                (d.action, d.reason),
                (turns[0], Reason::Explore),
                "seed {seed}"
            );
        }
    }
}
