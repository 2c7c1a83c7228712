//! The simulator itself: prepared houses (scene, collision, renderer, navigable grid), many
//! concurrent sessions addressed by id, and the [`Simulator`] port over them.

use std::collections::{BTreeMap, HashMap, VecDeque};
use std::sync::{Arc, Mutex, MutexGuard};

use async_trait::async_trait;
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tpmddn_core::ports::{EpisodeResolver, Simulator};
use tpmddn_core::pose::normalize_yaw_deg;
use tpmddn_core::scene::{
    AgentConfig, SceneInfo, SceneSource, SessionInfo, SessionSpec, StepOutcome,
};
use tpmddn_core::{Action, ActionFeedback, AgentPose, CoreError, Frame, Intrinsics, limits};

use crate::catalogue::{AssetSplit, Catalogue};
use crate::generator::{GeneratorConfig, generate_house};
use crate::house::parse_house;
use crate::mesh::scene_triangles;
use crate::nav::{CollisionWorld, NavGrid};
use crate::render::{Camera, FrameBuffers, Renderer};
use crate::scene::Scene;

/// Near clipping distance of the camera, metres.
pub const NEAR_M: f32 = 0.05;
/// Far clipping distance of the camera, metres.
pub const FAR_M: f32 = 50.0;

/// Most cells of a house's navigable grid (2048 × 2048: a house 204.8 m across at the default
/// 0.1 m cell, 41 m at the finest, 0.02 m). The grid is built when a session opens and every
/// geodesic distance walks it (4 bytes a cell), so a house JSON with a floor kilometres wide,
/// or a fine cell on a large house, is refused at `CreateSession` instead of allocating
/// without bound. The largest ProcTHOR houses are about 30 m across.
pub const MAX_NAV_GRID_CELLS: u64 = 2048 * 2048;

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

/// Refuses a house whose navigable grid at `cell_m` would have more than
/// [`MAX_NAV_GRID_CELLS`] cells (or whose floor has no finite extent), naming its size.
fn check_grid_size(scene: &Scene, cell_m: f64) -> Result<(), CoreError> {
    let b = scene.bounds_xz();
    let (w, d) = (b[2] - b[0], b[3] - b[1]);
    if !(w.is_finite() && d.is_finite() && w >= 0.0 && d >= 0.0) {
        return Err(CoreError::invalid_argument(format!(
            "scene: house {:?} has no floor of finite extent",
            scene.house_id
        )));
    }
    let cols = (w / cell_m).ceil().max(1.0);
    let rows = (d / cell_m).ceil().max(1.0);
    let cells = cols * rows;
    if cells > MAX_NAV_GRID_CELLS as f64 {
        return Err(CoreError::invalid_argument(format!(
            "scene: house {:?} spans {w:.1} m × {d:.1} m: at agent.grid_cell_m {cell_m} m its \
             navigable grid would have {cells:.0} cells, at most {MAX_NAV_GRID_CELLS}",
            scene.house_id
        )));
    }
    Ok(())
}

/// An open session: its house (shared), settings and pose. It keeps no image buffers: each
/// observation renders into buffers of its own that leave with the answer.
struct Session {
    house: Arc<PreparedHouse>,
    agent: AgentConfig,
    start: AgentPose,
    pose: AgentPose,
    steps: u32,
}

/// How many prepared houses the engine keeps for reuse.
const HOUSE_CACHE: usize = 32;

/// The in-process simulator: implements the [`Simulator`] port.
///
/// Session ids are unguessable ([`limits::unguessable_id`], `s-` and 32 hex digits). The engine
/// itself trusts its caller (any caller may use any session id it holds); the gRPC adapter
/// (`tpmddn_proto::simulator`) binds sessions to the caller that opened them.
pub struct SimulatorEngine {
    catalogue: &'static Catalogue,
    sessions: Mutex<HashMap<String, Arc<Mutex<Session>>>>,
    houses: Mutex<VecDeque<(String, Arc<PreparedHouse>)>>,
    max_sessions: usize,
    episodes: Option<Arc<dyn EpisodeResolver>>,
}

impl Default for SimulatorEngine {
    fn default() -> Self {
        Self::new(Catalogue::embedded(), 1024)
    }
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    // A panic while holding the lock leaves plain data behind; keep serving.
    m.lock().unwrap_or_else(|e| e.into_inner())
}

impl SimulatorEngine {
    /// An engine over `catalogue` holding at most `max_sessions` open sessions.
    pub fn new(catalogue: &'static Catalogue, max_sessions: usize) -> Self {
        SimulatorEngine {
            catalogue,
            sessions: Mutex::new(HashMap::new()),
            houses: Mutex::new(VecDeque::new()),
            max_sessions,
            episodes: None,
        }
    }

    /// The same engine, able to open sessions from dataset episodes through `episodes`.
    pub fn with_episodes(mut self, episodes: Arc<dyn EpisodeResolver>) -> Self {
        self.episodes = Some(episodes);
        self
    }

    /// Builds (or reuses) the prepared house for `source` and `agent`.
    pub fn prepare(
        &self,
        source: &SceneSource,
        agent: &AgentConfig,
    ) -> Result<Arc<PreparedHouse>, CoreError> {
        let key = match source {
            SceneSource::Generated {
                seed,
                rooms,
                asset_split,
            } => {
                format!("gen:{seed}:{rooms:?}:{asset_split:?}")
            }
            SceneSource::Ithor { scene } => format!("ithor:{scene}"),
            // A house JSON is cached only under its exact text (its SHA-256) and name.
            SceneSource::HouseJson { name, json } => {
                use sha2::{Digest, Sha256};
                let digest: String = Sha256::digest(json.as_bytes())
                    .iter()
                    .map(|b| format!("{b:02x}"))
                    .collect();
                format!("json:{}:{name}:{digest}", name.len())
            }
            SceneSource::Episode { split, episode_id } => {
                let (inner, _) = self.resolve_episode(split, episode_id)?;
                return self.prepare(&inner, agent);
            }
        };
        let key = format!("{}:{}:{key}", agent.radius_m, agent.grid_cell_m);
        if let Some((_, h)) = lock(&self.houses).iter().find(|(k, _)| *k == key) {
            return Ok(h.clone());
        }
        let scene = match source {
            SceneSource::Generated {
                seed,
                rooms,
                asset_split,
            } => {
                let split = asset_split
                    .as_deref()
                    .map(|s| s.parse::<AssetSplit>())
                    .transpose()
                    .map_err(|e| CoreError::invalid_argument(format!("asset_split: {e}")))?;
                let config = GeneratorConfig {
                    rooms: *rooms,
                    asset_split: split,
                };
                let house = generate_house(*seed, &config, self.catalogue)
                    .map_err(|e| CoreError::invalid_argument(e.to_string()))?;
                Scene::from_house(
                    &crate::generator::house_id(*seed, &config),
                    &house,
                    self.catalogue,
                )
                .map_err(|e| CoreError::internal(format!("generated house does not load: {e}")))?
            }
            SceneSource::HouseJson { name, json } => {
                let house = parse_house(name, json)
                    .map_err(|e| CoreError::invalid_argument(e.to_string()))?;
                Scene::from_house(name, &house, self.catalogue)
                    .map_err(|e| CoreError::invalid_argument(e.to_string()))?
            }
            SceneSource::Episode { .. } => {
                return Err(CoreError::internal(
                    "an episode resolved to another episode",
                ));
            }
            SceneSource::Ithor { scene } => {
                let room = self
                    .catalogue
                    .ithor_rooms()
                    .iter()
                    .find(|r| r.scene == *scene)
                    .ok_or_else(|| {
                        CoreError::not_found(format!("no iTHOR room named {scene:?}"))
                    })?;
                Scene::from_ithor(room)
            }
        };
        check_grid_size(&scene, agent.grid_cell_m)?;
        let prepared = Arc::new(PreparedHouse::new(scene, agent.radius_m, agent.grid_cell_m));
        let mut cache = lock(&self.houses);
        cache.push_back((key, prepared.clone()));
        while cache.len() > HOUSE_CACHE {
            cache.pop_front();
        }
        Ok(prepared)
    }

    fn resolve_episode(
        &self,
        split: &str,
        episode_id: &str,
    ) -> Result<(SceneSource, AgentPose), CoreError> {
        let resolver = self.episodes.as_ref().ok_or_else(|| {
            CoreError::new(
                tpmddn_core::ErrorKind::FailedPrecondition,
                "this simulator was started without a dataset: it cannot open episodes",
            )
        })?;
        let (source, pose) = resolver.resolve(split, episode_id)?;
        if matches!(source, SceneSource::Episode { .. }) {
            return Err(CoreError::internal(
                "an episode resolved to another episode",
            ));
        }
        Ok((source, pose))
    }

    fn session(&self, session_id: &str) -> Result<Arc<Mutex<Session>>, CoreError> {
        lock(&self.sessions)
            .get(session_id)
            .cloned()
            .ok_or_else(|| CoreError::not_found(format!("no session {session_id:?}")))
    }

    fn info(session_id: &str, s: &Session) -> SessionInfo {
        SessionInfo {
            session_id: session_id.to_string(),
            house_id: s.house.scene.house_id.clone(),
            pose: s.pose,
            rooms: s.house.scene.rooms.len() as u32,
            objects: s.house.scene.items().count() as u32,
            navigable_area_m2: s.house.grid.free_area_m2(),
        }
    }

    /// Opens a session (the synchronous core of [`Simulator::create_session`]); the spec is
    /// checked first ([`SessionSpec::validate`]: every bound, before any house is built).
    pub fn open(&self, spec: SessionSpec) -> Result<SessionInfo, CoreError> {
        spec.validate()?;
        if lock(&self.sessions).len() >= self.max_sessions {
            return Err(CoreError::new(
                tpmddn_core::ErrorKind::ResourceExhausted,
                format!("{} sessions are open; close some first", self.max_sessions),
            ));
        }
        let house = self.prepare(&spec.scene, &spec.agent)?;
        let episode_start = match &spec.scene {
            SceneSource::Episode { split, episode_id } => {
                Some(self.resolve_episode(split, episode_id)?.1)
            }
            _ => None,
        };
        let start = match spec.start_pose.or(episode_start) {
            Some(p) => {
                let p = AgentPose {
                    yaw_deg: normalize_yaw_deg(p.yaw_deg),
                    ..p
                };
                if let Some(why) = house.pose_error(&p, &spec.agent) {
                    return Err(CoreError::invalid_argument(format!("start pose: {why}")));
                }
                p
            }
            None => house
                .random_pose(spec.start_seed, spec.agent.rotate_step_deg, &spec.agent)
                .ok_or_else(|| CoreError::invalid_argument("the house has no navigable cell"))?,
        };
        let id = limits::unguessable_id("s")?;
        let session = Session {
            house,
            agent: spec.agent,
            start,
            pose: start,
            steps: 0,
        };
        let info = Self::info(&id, &session);
        lock(&self.sessions).insert(id, Arc::new(Mutex::new(session)));
        Ok(info)
    }

    /// Resets a session to `start_pose` or its start.
    pub fn reset_session(
        &self,
        session_id: &str,
        start_pose: Option<AgentPose>,
    ) -> Result<SessionInfo, CoreError> {
        let s = self.session(session_id)?;
        let mut s = lock(&s);
        if let Some(p) = start_pose {
            let p = AgentPose {
                yaw_deg: normalize_yaw_deg(p.yaw_deg),
                ..p
            };
            if let Some(why) = s.house.pose_error(&p, &s.agent) {
                return Err(CoreError::invalid_argument(format!("start pose: {why}")));
            }
            s.start = p;
        }
        s.pose = s.start;
        s.steps = 0;
        Ok(Self::info(session_id, &s))
    }

    /// Executes one action.
    pub fn step_session(&self, session_id: &str, action: Action) -> Result<StepOutcome, CoreError> {
        let s = self.session(session_id)?;
        let mut s = lock(&s);
        let (feedback, pose) = s.house.apply(&s.pose, action, &s.agent);
        s.pose = pose;
        s.steps += 1;
        Ok(StepOutcome {
            action,
            feedback,
            pose,
            steps_taken: s.steps,
        })
    }

    /// The current frame.
    pub fn observe_session(&self, session_id: &str) -> Result<Frame, CoreError> {
        let s = self.session(session_id)?;
        let s = lock(&s);
        Ok(s.house.render_frame(&s.pose, &s.agent))
    }

    /// A panorama: `panorama_views` frames at evenly spaced yaws from the current one.
    pub fn panorama_session(&self, session_id: &str) -> Result<Vec<Frame>, CoreError> {
        let s = self.session(session_id)?;
        let s = lock(&s);
        let n = s.agent.panorama_views;
        Ok((0..n)
            .map(|k| {
                let pose = AgentPose {
                    yaw_deg: normalize_yaw_deg(
                        s.pose.yaw_deg + 360.0 * f64::from(k) / f64::from(n),
                    ),
                    ..s.pose
                };
                s.house.render_frame(&pose, &s.agent)
            })
            .collect())
    }

    /// The ground truth of the session's house.
    pub fn scene_info_of(&self, session_id: &str) -> Result<SceneInfo, CoreError> {
        let s = self.session(session_id)?;
        let s = lock(&s);
        Ok(s.house.scene.info(s.house.grid.free_area_m2()))
    }

    /// Geodesic distance between two floor points of the session's house, metres.
    pub fn geodesic(
        &self,
        session_id: &str,
        from_xz: [f64; 2],
        to_xz: [f64; 2],
    ) -> Result<Option<f64>, CoreError> {
        if !from_xz.iter().chain(to_xz.iter()).all(|v| v.is_finite()) {
            return Err(CoreError::invalid_argument(
                "geodesic distance endpoints must be finite",
            ));
        }
        let session = self.session(session_id)?;
        let house = lock(&session).house.clone();
        Ok(house.grid.geodesic_distance(from_xz, to_xz))
    }

    /// Closes a session.
    pub fn close(&self, session_id: &str) -> Result<(), CoreError> {
        lock(&self.sessions)
            .remove(session_id)
            .map(|_| ())
            .ok_or_else(|| CoreError::not_found(format!("no session {session_id:?}")))
    }

    /// Number of open sessions.
    pub fn session_count(&self) -> usize {
        lock(&self.sessions).len()
    }
}

#[async_trait]
impl Simulator for SimulatorEngine {
    async fn create_session(&self, spec: SessionSpec) -> Result<SessionInfo, CoreError> {
        self.open(spec)
    }
    async fn reset(
        &self,
        session_id: &str,
        start_pose: Option<AgentPose>,
    ) -> Result<SessionInfo, CoreError> {
        self.reset_session(session_id, start_pose)
    }
    async fn step(&self, session_id: &str, action: Action) -> Result<StepOutcome, CoreError> {
        self.step_session(session_id, action)
    }
    async fn observe(&self, session_id: &str) -> Result<Frame, CoreError> {
        self.observe_session(session_id)
    }
    async fn panorama(&self, session_id: &str) -> Result<Vec<Frame>, CoreError> {
        self.panorama_session(session_id)
    }
    async fn scene_info(&self, session_id: &str) -> Result<SceneInfo, CoreError> {
        self.scene_info_of(session_id)
    }
    async fn geodesic_distance(
        &self,
        session_id: &str,
        from_xz: [f64; 2],
        to_xz: [f64; 2],
    ) -> Result<Option<f64>, CoreError> {
        self.geodesic(session_id, from_xz, to_xz)
    }
    async fn close_session(&self, session_id: &str) -> Result<(), CoreError> {
        self.close(session_id)
    }
}
