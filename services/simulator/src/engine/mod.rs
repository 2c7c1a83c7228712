//! The simulator itself: prepared houses (scene, collision, renderer, navigable grid), many
//! concurrent sessions addressed by id, and the [`Simulator`] port over them.
//!
//! A prepared house and what an agent does in it are in `prepared`; this module holds the
//! engine: the cache of prepared houses, the sessions and the port.

mod prepared;

use std::collections::{HashMap, VecDeque};
use std::sync::{Arc, Mutex, MutexGuard};

use async_trait::async_trait;
use tpmddn_core::ports::{EpisodeResolver, Simulator};
use tpmddn_core::pose::normalize_yaw_deg;
use tpmddn_core::scene::{
    AgentConfig, SceneInfo, SceneSource, SessionInfo, SessionSpec, StepOutcome,
};
use tpmddn_core::{Action, AgentPose, CoreError, Frame, limits};

use crate::catalogue::{AssetSplit, Catalogue};
use crate::generator::{GeneratorConfig, generate_house};
use crate::house::parse_house;
use crate::scene::Scene;

pub use prepared::{PreparedHouse, world_from_camera};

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
