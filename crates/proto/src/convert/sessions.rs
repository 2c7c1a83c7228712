//! Sessions: agent settings, scene sources, the create-session request, session info and step
//! outcomes.

use tpmddn_core::scene::{SessionInfo, StepOutcome};
use tpmddn_core::{AgentConfig, CoreError, SceneSource, SessionSpec};

use super::{
    action_from_wire, action_to_wire, feedback_from_wire, feedback_to_wire, invalid, path, required,
};
use crate::v1 as pb;

impl From<AgentConfig> for pb::AgentConfig {
    fn from(c: AgentConfig) -> Self {
        pb::AgentConfig {
            radius_m: Some(c.radius_m),
            camera_height_m: Some(c.camera_height_m),
            move_step_m: Some(c.move_step_m),
            rotate_step_deg: Some(c.rotate_step_deg),
            look_step_deg: Some(c.look_step_deg),
            min_horizon_deg: Some(c.min_horizon_deg),
            max_horizon_deg: Some(c.max_horizon_deg),
            width: Some(c.width),
            height: Some(c.height),
            hfov_deg: Some(c.hfov_deg),
            panorama_views: Some(c.panorama_views),
            grid_cell_m: Some(c.grid_cell_m),
        }
    }
}

/// Unset fields take [`AgentConfig::default`] values.
impl From<pb::AgentConfig> for AgentConfig {
    fn from(c: pb::AgentConfig) -> Self {
        let d = AgentConfig::default();
        AgentConfig {
            radius_m: c.radius_m.unwrap_or(d.radius_m),
            camera_height_m: c.camera_height_m.unwrap_or(d.camera_height_m),
            move_step_m: c.move_step_m.unwrap_or(d.move_step_m),
            rotate_step_deg: c.rotate_step_deg.unwrap_or(d.rotate_step_deg),
            look_step_deg: c.look_step_deg.unwrap_or(d.look_step_deg),
            min_horizon_deg: c.min_horizon_deg.unwrap_or(d.min_horizon_deg),
            max_horizon_deg: c.max_horizon_deg.unwrap_or(d.max_horizon_deg),
            width: c.width.unwrap_or(d.width),
            height: c.height.unwrap_or(d.height),
            hfov_deg: c.hfov_deg.unwrap_or(d.hfov_deg),
            panorama_views: c.panorama_views.unwrap_or(d.panorama_views),
            grid_cell_m: c.grid_cell_m.unwrap_or(d.grid_cell_m),
        }
    }
}

impl From<SceneSource> for pb::SceneSource {
    fn from(source: SceneSource) -> Self {
        use pb::scene_source::Source;
        let source = match source {
            SceneSource::Generated {
                seed,
                rooms,
                asset_split,
            } => Source::Generated(pb::GeneratedScene {
                seed,
                rooms,
                asset_split,
            }),
            SceneSource::HouseJson { name, json } => {
                Source::HouseJson(pb::HouseJson { name, json })
            }
            SceneSource::Ithor { scene } => Source::Ithor(pb::IthorScene { scene }),
            SceneSource::Episode { split, episode_id } => {
                Source::Episode(pb::EpisodeScene { split, episode_id })
            }
        };
        pb::SceneSource {
            source: Some(source),
        }
    }
}

impl TryFrom<pb::SceneSource> for SceneSource {
    type Error = CoreError;
    fn try_from(source: pb::SceneSource) -> Result<Self, Self::Error> {
        scene_source_from_wire(source, "scene")
    }
}

/// A scene source from the wire; a missing `source` is `InvalidArgument` naming
/// `field.source`.
pub fn scene_source_from_wire(
    source: pb::SceneSource,
    field: &str,
) -> Result<SceneSource, CoreError> {
    use pb::scene_source::Source;
    let source = source.source.ok_or_else(|| {
        invalid(
            &path(field, "source"),
            "is required: one of generated, house_json, ithor, episode",
        )
    })?;
    Ok(match source {
        Source::Generated(g) => SceneSource::Generated {
            seed: g.seed,
            rooms: g.rooms,
            asset_split: g.asset_split,
        },
        Source::HouseJson(h) => SceneSource::HouseJson {
            name: h.name,
            json: h.json,
        },
        Source::Ithor(i) => SceneSource::Ithor { scene: i.scene },
        Source::Episode(e) => SceneSource::Episode {
            split: e.split,
            episode_id: e.episode_id,
        },
    })
}

impl From<SessionSpec> for pb::CreateSessionRequest {
    fn from(spec: SessionSpec) -> Self {
        pb::CreateSessionRequest {
            scene: Some(spec.scene.into()),
            agent: Some(spec.agent.into()),
            start_pose: spec.start_pose.map(Into::into),
            start_seed: spec.start_seed,
        }
    }
}

/// `scene` is required; an unset `agent` (or any unset field of it) takes
/// [`AgentConfig::default`] values. Every bound is checked ([`SessionSpec::validate`]): a
/// field out of range, a text too long, or a frame or panorama with too many pixels is
/// `InvalidArgument` naming the field or fields (`agent.width × agent.height × ...`).
impl TryFrom<pb::CreateSessionRequest> for SessionSpec {
    type Error = CoreError;
    fn try_from(request: pb::CreateSessionRequest) -> Result<Self, Self::Error> {
        let scene = scene_source_from_wire(required(request.scene, "scene")?, "scene")?;
        let spec = SessionSpec {
            scene,
            agent: request.agent.map(AgentConfig::from).unwrap_or_default(),
            start_pose: request.start_pose.map(Into::into),
            start_seed: request.start_seed,
        };
        spec.validate()?;
        Ok(spec)
    }
}

impl From<SessionInfo> for pb::SessionInfo {
    fn from(info: SessionInfo) -> Self {
        pb::SessionInfo {
            session_id: info.session_id,
            house_id: info.house_id,
            pose: Some(info.pose.into()),
            rooms: info.rooms,
            objects: info.objects,
            navigable_area_m2: info.navigable_area_m2,
            // The gRPC adapter sets it in its answer to CreateSession.
            session_token: String::new(),
        }
    }
}

/// The session token (`session_token`) is not part of the domain's session: the
/// [`crate::SimulatorClient`] keeps it.
impl TryFrom<pb::SessionInfo> for SessionInfo {
    type Error = CoreError;
    fn try_from(info: pb::SessionInfo) -> Result<Self, Self::Error> {
        Ok(SessionInfo {
            session_id: info.session_id,
            house_id: info.house_id,
            pose: required(info.pose, "session_info.pose")?.into(),
            rooms: info.rooms,
            objects: info.objects,
            navigable_area_m2: info.navigable_area_m2,
        })
    }
}

impl From<StepOutcome> for pb::StepOutcome {
    fn from(outcome: StepOutcome) -> Self {
        pb::StepOutcome {
            action: action_to_wire(outcome.action),
            feedback: feedback_to_wire(outcome.feedback),
            pose: Some(outcome.pose.into()),
            steps_taken: outcome.steps_taken,
        }
    }
}

impl TryFrom<pb::StepOutcome> for StepOutcome {
    type Error = CoreError;
    fn try_from(outcome: pb::StepOutcome) -> Result<Self, Self::Error> {
        Ok(StepOutcome {
            action: action_from_wire(outcome.action, "step_outcome.action")?,
            feedback: feedback_from_wire(outcome.feedback, "step_outcome.feedback")?,
            pose: required(outcome.pose, "step_outcome.pose")?.into(),
            steps_taken: outcome.steps_taken,
        })
    }
}
