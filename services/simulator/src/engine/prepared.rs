//! A prepared house (scene, collision world, renderer, navigable grid) shared by the sessions on
//! it: pose checks, random start poses, the agent's camera and frames, and the effect of an
//! action.

use std::collections::BTreeMap;

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tpmddn_core::pose::normalize_yaw_deg;
use tpmddn_core::scene::AgentConfig;
use tpmddn_core::{Action, ActionFeedback, AgentPose, Frame, Intrinsics};

use crate::mesh::scene_triangles;
use crate::nav::{CollisionWorld, NavGrid};
use crate::render::{Camera, FrameBuffers, Renderer};
use crate::scene::Scene;

use super::{FAR_M, NEAR_M};

/// A house with everything a session needs, shared by all sessions on it.
pub struct PreparedHouse {
    /// The scene.
    pub scene: Scene,
    /// Obstacles for collision.
    pub world: CollisionWorld,
    /// The prepared renderer.
    pub renderer: Renderer,
    /// The navigable grid for the agent radius it was built with.
    pub grid: NavGrid,
}

impl PreparedHouse {
    /// Prepares `scene` for an agent of `radius_m` on a grid of `cell_m` cells.
    pub fn new(scene: Scene, radius_m: f64, cell_m: f64) -> Self {
        let world = CollisionWorld::new(&scene);
        let grid = NavGrid::build(&scene, &world, radius_m, cell_m);
        let renderer = Renderer::new(scene_triangles(&scene));
        PreparedHouse {
            scene,
            world,
            renderer,
            grid,
        }
    }

    /// Why the agent cannot stand at `pose`, if it cannot.
    pub fn pose_error(&self, pose: &AgentPose, agent: &AgentConfig) -> Option<String> {
        if !pose.is_finite() {
            return Some("pose has a non-finite field".into());
        }
        if pose.horizon_deg < agent.min_horizon_deg - 1e-9
            || pose.horizon_deg > agent.max_horizon_deg + 1e-9
        {
            return Some(format!(
                "horizon {} is outside [{}, {}]",
                pose.horizon_deg, agent.min_horizon_deg, agent.max_horizon_deg
            ));
        }
        if !self.scene.in_bounds(pose.x, pose.z) {
            return Some(format!(
                "({:.3}, {:.3}) is not on any room's floor",
                pose.x, pose.z
            ));
        }
        if let Some(o) = self.world.hit(pose.x, pose.z, agent.radius_m) {
            let name = self
                .scene
                .object(o.instance_id)
                .map(|o| o.name.as_str())
                .unwrap_or("?");
            return Some(format!(
                "({:.3}, {:.3}) collides with {name}",
                pose.x, pose.z
            ));
        }
        None
    }

    /// A random navigable pose: a free cell's centre, yaw a multiple of `yaw_step_deg`, level
    /// camera. `None` if the house has no free cell.
    pub fn random_pose(
        &self,
        seed: u64,
        yaw_step_deg: f64,
        agent: &AgentConfig,
    ) -> Option<AgentPose> {
        let free: Vec<usize> = (0..self.grid.free.len())
            .filter(|&i| self.grid.free[i])
            .collect();
        if free.is_empty() {
            return None;
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        for _ in 0..64 {
            let i = free[rng.random_range(0..free.len())];
            let [x, z] = self.grid.center_of(i % self.grid.cols, i / self.grid.cols);
            let turns = (360.0 / yaw_step_deg).round().max(1.0) as u32;
            let yaw = f64::from(rng.random_range(0..turns)) * yaw_step_deg;
            let pose = AgentPose::new(x, z, yaw);
            if self.pose_error(&pose, agent).is_none() {
                return Some(pose);
            }
        }
        None
    }

    /// The camera of an agent at `pose`.
    pub fn camera(pose: &AgentPose, agent: &AgentConfig) -> Camera {
        Camera {
            position: [pose.x as f32, agent.camera_height_m as f32, pose.z as f32],
            yaw_deg: pose.yaw_deg as f32,
            horizon_deg: pose.horizon_deg as f32,
            width: agent.width,
            height: agent.height,
            hfov_deg: agent.hfov_deg as f32,
            near_m: NEAR_M,
            far_m: FAR_M,
        }
    }

    /// Renders the frame an agent at `pose` sees, using `buffers` as scratch (the frame gets
    /// copies of them).
    pub fn frame(
        &self,
        pose: &AgentPose,
        agent: &AgentConfig,
        buffers: &mut FrameBuffers,
    ) -> Frame {
        let camera = Self::camera(pose, agent);
        self.renderer.render(&camera, buffers);
        Frame {
            width: buffers.width,
            height: buffers.height,
            rgb: buffers.rgb.clone(),
            depth_m: buffers.depth_m.clone(),
            instance: buffers.instance.clone(),
            instance_types: self.instance_types(&buffers.instance),
            intrinsics: Intrinsics::from_hfov(agent.width, agent.height, agent.hfov_deg),
            world_from_camera: world_from_camera(pose, agent.camera_height_m),
            agent_pose: *pose,
        }
    }

    /// Renders the frame an agent at `pose` sees into buffers of its own, which the frame then
    /// owns (no scratch kept, nothing copied): what a session call uses, so that an open session
    /// holds no image memory between calls.
    pub fn render_frame(&self, pose: &AgentPose, agent: &AgentConfig) -> Frame {
        let mut buffers = FrameBuffers::new(agent.width, agent.height);
        self.renderer
            .render(&Self::camera(pose, agent), &mut buffers);
        let instance_types = self.instance_types(&buffers.instance);
        Frame {
            width: buffers.width,
            height: buffers.height,
            rgb: buffers.rgb,
            depth_m: buffers.depth_m,
            instance: buffers.instance,
            instance_types,
            intrinsics: Intrinsics::from_hfov(agent.width, agent.height, agent.hfov_deg),
            world_from_camera: world_from_camera(pose, agent.camera_height_m),
            agent_pose: *pose,
        }
    }

    /// The id → type map of the instance ids in `instance` (0, nothing, left out).
    fn instance_types(&self, instance: &[u32]) -> BTreeMap<u32, String> {
        let mut seen = vec![false; self.scene.objects.len() + 1];
        for &id in instance {
            if let Some(s) = seen.get_mut(id as usize) {
                *s = true;
            }
        }
        seen.iter()
            .enumerate()
            .filter(|(id, s)| **s && *id > 0)
            .filter_map(|(id, _)| {
                self.scene
                    .object(id as u32)
                    .map(|o| (id as u32, o.object_type.clone()))
            })
            .collect()
    }

    /// Applies `action` to `pose` and returns the feedback and the new pose.
    pub fn apply(
        &self,
        pose: &AgentPose,
        action: Action,
        agent: &AgentConfig,
    ) -> (ActionFeedback, AgentPose) {
        let mut next = *pose;
        match action {
            Action::MoveAhead => {
                let f = pose.forward_xz();
                let to = [
                    pose.x + f[0] * agent.move_step_m,
                    pose.z + f[1] * agent.move_step_m,
                ];
                if self
                    .world
                    .hit_along([pose.x, pose.z], to, agent.radius_m)
                    .is_some()
                {
                    return (ActionFeedback::Obstructed, *pose);
                }
                if !self.scene.in_bounds(to[0], to[1]) {
                    return (ActionFeedback::OutOfBounds, *pose);
                }
                next.x = to[0];
                next.z = to[1];
            }
            Action::RotateLeft => {
                next.yaw_deg = normalize_yaw_deg(pose.yaw_deg - agent.rotate_step_deg)
            }
            Action::RotateRight => {
                next.yaw_deg = normalize_yaw_deg(pose.yaw_deg + agent.rotate_step_deg)
            }
            Action::LookUp | Action::LookDown => {
                let sign = if action == Action::LookDown {
                    1.0
                } else {
                    -1.0
                };
                let h = pose.horizon_deg + sign * agent.look_step_deg;
                if h < agent.min_horizon_deg - 1e-9 || h > agent.max_horizon_deg + 1e-9 {
                    return (ActionFeedback::OutOfBounds, *pose);
                }
                next.horizon_deg = h;
            }
            Action::Done => {}
        }
        (ActionFeedback::Success, next)
    }
}

/// The camera pose of an agent at `pose` with its camera `camera_height_m` above the floor:
/// maps camera-frame points (x right, y up, z forward; metres) to the world frame.
pub fn world_from_camera(pose: &AgentPose, camera_height_m: f64) -> Isometry3<f64> {
    let (ys, yc) = pose.yaw_deg.to_radians().sin_cos();
    let (hs, hc) = pose.horizon_deg.to_radians().sin_cos();
    let right = [yc, 0.0, -ys];
    let up = [ys * hs, hc, yc * hs];
    let forward = [ys * hc, -hs, yc * hc];
    let m = Matrix3::new(
        right[0], up[0], forward[0], //
        right[1], up[1], forward[1], //
        right[2], up[2], forward[2],
    );
    let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(m));
    Isometry3::from_parts(Translation3::new(pose.x, camera_height_m, pose.z), rotation)
}
