//! The ports (traits) that services implement and the orchestrator talks to, all in one list.
//!
//! The simulator's ports are defined here; every other port lives beside the types it speaks
//! of and is re-exported below, so `tpmddn_core::ports` names them all:
//!
//! | port | what it is | defined in |
//! | --- | --- | --- |
//! | [`Simulator`], [`EpisodeResolver`] | the homes, sessions, frames; episode ids to runnable episodes | here |
//! | [`Mapper`], [`Detector`] | MASMap; a detector of objects in a frame | [`crate::perception`] |
//! | [`Reasoner`] ([`BreakLlm`], [`LocateLlm`], [`StatusMllm`]), [`CallLog`], [`ResponseCache`], [`EpisodeContextSource`] | the decision modules and what they keep | [`crate::decision`] |
//! | [`Planner`], [`Policy`] | affordance map, A*, corrector; the fast-tempo policy | [`crate::planning`] |
//! | [`MemoryBank`] ([`EpisodeMemory`], [`ObjectMemory`], [`TargetMemory`], [`TrajectoryMemory`], [`ReasonerMemory`]) | an episode's state, shared by the services | [`crate::memory`] |
//! | [`RunStore`] | the episodes API's runs | [`crate::runs`] |
//! | [`SubmissionStore`] | the leaderboard's submissions | [`crate::leaderboard`] |
//! | [`ParticipantStore`], [`EvaluationStore`] | participants and their tokens; the Arena's evaluations | [`crate::arena`] |

pub use crate::arena::{EvaluationStore, ParticipantStore};
pub use crate::decision::{
    BreakLlm, CallLog, EpisodeContextSource, LocateLlm, Reasoner, ResponseCache, StatusMllm,
};
pub use crate::leaderboard::SubmissionStore;
pub use crate::memory::{
    EpisodeMemory, MemoryBank, ObjectMemory, ReasonerMemory, TargetMemory, TrajectoryMemory,
};
pub use crate::perception::{Detector, Mapper};
pub use crate::planning::{Planner, Policy};
pub use crate::runs::RunStore;

use async_trait::async_trait;

use crate::scene::{SceneInfo, SceneSource, SessionInfo, SessionSpec, StepOutcome};
use crate::{Action, AgentPose, CoreError, Frame, Panorama};

/// A simulator of homes: many concurrent sessions, each one house and one agent, by id.
///
/// `scene_info` and `geodesic_distance` expose ground truth: they are for the evaluator, the
/// oracle and tests, never for an agent under evaluation.
#[async_trait]
pub trait Simulator: Send + Sync {
    /// Opens a session; `INVALID_ARGUMENT` for a malformed house, an unknown asset or a bad
    /// pose or setting.
    async fn create_session(&self, spec: SessionSpec) -> Result<SessionInfo, CoreError>;
    /// Puts the agent back at `start_pose` (or the session's start) and zeroes the step count.
    async fn reset(
        &self,
        session_id: &str,
        start_pose: Option<AgentPose>,
    ) -> Result<SessionInfo, CoreError>;
    /// Executes one action and returns its feedback.
    async fn step(&self, session_id: &str, action: Action) -> Result<StepOutcome, CoreError>;
    /// The current camera frame.
    async fn observe(&self, session_id: &str) -> Result<Frame, CoreError>;
    /// Frames at evenly spaced yaws starting at the current one (12 × 30° by default), taken
    /// without moving the agent or counting steps.
    async fn panorama(&self, session_id: &str) -> Result<Vec<Frame>, CoreError>;
    /// [`Simulator::panorama`] for a caller that passes the frames on ([`Panorama`]): a client
    /// may keep them in the form they arrived in and decode them only if asked; by default the
    /// frames, decoded.
    async fn panorama_to_relay(&self, session_id: &str) -> Result<Panorama, CoreError> {
        Ok(Panorama::from_frames(self.panorama(session_id).await?))
    }
    /// Ground truth of the session's house.
    async fn scene_info(&self, session_id: &str) -> Result<SceneInfo, CoreError>;
    /// Geodesic distance in metres on the navigable grid between two floor points (x, z);
    /// `None` when no path joins them.
    async fn geodesic_distance(
        &self,
        session_id: &str,
        from_xz: [f64; 2],
        to_xz: [f64; 2],
    ) -> Result<Option<f64>, CoreError>;
    /// Closes the session and frees it.
    async fn close_session(&self, session_id: &str) -> Result<(), CoreError>;
}

/// Looks up dataset episodes for a simulator, so a session can be opened from an episode id.
pub trait EpisodeResolver: Send + Sync {
    /// The house of episode `episode_id` of `split` (never itself an `Episode` source) and its
    /// start pose; `NOT_FOUND` for an unknown split or episode.
    fn resolve(&self, split: &str, episode_id: &str)
    -> Result<(SceneSource, AgentPose), CoreError>;
}
