//! Motion planning: the planner's grid, targets, plans, the Adaptive Error Corrector's answers,
//! and the two ports of the planning service — [`Planner`] (the slow-tempo generalist policy:
//! affordance map, A*, waypoints, actions, corrections) and [`Policy`] (the fast-tempo
//! specialist policy).
//!
//! Frames and units: the world frame of the crate (floor x–z, metres, yaw in degrees, 0 faces
//! +z, 90 faces +x). Grids cover the floor plane: cell (col, row) spans world
//! x ∈ [origin_x + col·cell_m, origin_x + (col + 1)·cell_m) and
//! z ∈ [origin_z + row·cell_m, origin_z + (row + 1)·cell_m); row-major storage, row 0 at the
//! smallest z (the same layout as the wire's `tpmddn.v1.Grid`).
//!
//! Long by design: the planner port's request and answer types belong together, with the grid
//! they are about; about a hundred lines are the grid's tests.

use async_trait::async_trait;
use serde::{Deserialize, Serialize};

use crate::{Action, ActionFeedback, AgentPose, CoreError, ErrorKind, Frame};

/// Most cells a planning grid may have (4096 × 4096): about 200 m × 200 m at 5 cm.
pub const MAX_GRID_CELLS: usize = 4096 * 4096;

/// Half the diagonal of a square cell of side `cell_m` metres, metres: how far the cell's
/// farthest point is from its centre (the planner's grids inflate obstacles by it).
pub fn half_diagonal(cell_m: f64) -> f64 {
    cell_m * std::f64::consts::FRAC_1_SQRT_2
}

/// The shape and placement of a grid on the floor plane (see the module docs for the layout).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GridGeometry {
    /// World (x, z) of the min-x, min-z corner of cell (0, 0), metres.
    pub origin_xz: [f64; 2],
    /// Side of a square cell, metres.
    pub cell_m: f64,
    /// Cells along +x.
    pub cols: usize,
    /// Cells along +z.
    pub rows: usize,
}

impl GridGeometry {
    /// Number of cells (`cols * rows`).
    pub fn len(&self) -> usize {
        self.cols * self.rows
    }

    /// Whether the grid has no cell.
    pub fn is_empty(&self) -> bool {
        self.cols == 0 || self.rows == 0
    }

    /// Checks the geometry: a finite origin, a cell side in [0.005, 5] m, at most
    /// [`MAX_GRID_CELLS`] cells. An empty grid (0 columns or rows) is allowed here; planners
    /// answer it with "no map".
    pub fn validate(&self) -> Result<(), CoreError> {
        if !(self.origin_xz[0].is_finite() && self.origin_xz[1].is_finite()) {
            return Err(CoreError::invalid_argument("grid origin must be finite"));
        }
        if !(self.cell_m.is_finite() && (0.005..=5.0).contains(&self.cell_m)) {
            return Err(CoreError::invalid_argument(format!(
                "grid cell_m is {} (must be in [0.005, 5] metres)",
                self.cell_m
            )));
        }
        match self.cols.checked_mul(self.rows) {
            Some(n) if n <= MAX_GRID_CELLS => Ok(()),
            _ => Err(CoreError::new(
                ErrorKind::ResourceExhausted,
                format!(
                    "grid of {} x {} cells is larger than {MAX_GRID_CELLS} cells",
                    self.cols, self.rows
                ),
            )),
        }
    }

    /// Row-major index of cell (`col`, `row`); the caller keeps them in range.
    pub fn index(&self, col: usize, row: usize) -> usize {
        row * self.cols + col
    }

    /// The cell (col, row) holding the floor point (`x`, `z`) metres, if it is on the grid.
    pub fn cell_of(&self, x: f64, z: f64) -> Option<(usize, usize)> {
        let c = ((x - self.origin_xz[0]) / self.cell_m).floor();
        let r = ((z - self.origin_xz[1]) / self.cell_m).floor();
        if !(c >= 0.0 && r >= 0.0 && c < self.cols as f64 && r < self.rows as f64) {
            return None;
        }
        Some((c as usize, r as usize))
    }

    /// World (x, z) of the centre of cell (`col`, `row`), metres.
    pub fn center_of(&self, col: usize, row: usize) -> [f64; 2] {
        [
            self.origin_xz[0] + (col as f64 + 0.5) * self.cell_m,
            self.origin_xz[1] + (row as f64 + 0.5) * self.cell_m,
        ]
    }

    /// World (min x, min z, max x, max z) covered by the grid, metres.
    pub fn bounds_xz(&self) -> [f64; 4] {
        [
            self.origin_xz[0],
            self.origin_xz[1],
            self.origin_xz[0] + self.cols as f64 * self.cell_m,
            self.origin_xz[1] + self.rows as f64 * self.cell_m,
        ]
    }
}

/// What the planner knows about one grid cell.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[repr(u8)]
pub enum GridCell {
    /// Neither known to be navigable nor an obstacle: unexplored floor, outside the house, or a
    /// cell too close to an obstacle for the agent's body. Not planned through.
    #[default]
    Unknown = 0,
    /// The agent can stand anywhere in the cell (the floor was seen and the body fits).
    Navigable = 1,
    /// An obstacle (wall, furniture) occupies the cell: the point set of the obstacle
    /// affordance.
    Obstacle = 2,
}

/// The planner's map of an episode: one [`GridCell`] a cell (layout in the module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanningGrid {
    /// Shape and placement.
    pub geometry: GridGeometry,
    /// Row-major cells, `geometry.len()` of them.
    pub cells: Vec<GridCell>,
}

impl PlanningGrid {
    /// A grid of `geometry` with every cell `cell`; an invalid geometry is an error.
    pub fn filled(geometry: GridGeometry, cell: GridCell) -> Result<Self, CoreError> {
        geometry.validate()?;
        Ok(PlanningGrid {
            geometry,
            cells: vec![cell; geometry.len()],
        })
    }

    /// A grid of `geometry` with `cells`; an invalid geometry or a cell count other than
    /// `cols * rows` is an error.
    pub fn new(geometry: GridGeometry, cells: Vec<GridCell>) -> Result<Self, CoreError> {
        let grid = PlanningGrid { geometry, cells };
        grid.validate()?;
        Ok(grid)
    }

    /// Checks the geometry and the cell count.
    pub fn validate(&self) -> Result<(), CoreError> {
        self.geometry.validate()?;
        if self.cells.len() != self.geometry.len() {
            return Err(CoreError::invalid_argument(format!(
                "grid has {} cells but {} x {} needs {}",
                self.cells.len(),
                self.geometry.cols,
                self.geometry.rows,
                self.geometry.len()
            )));
        }
        Ok(())
    }

    /// The cell at (`col`, `row`); [`GridCell::Unknown`] off the grid.
    pub fn get(&self, col: usize, row: usize) -> GridCell {
        if col < self.geometry.cols && row < self.geometry.rows {
            self.cells[self.geometry.index(col, row)]
        } else {
            GridCell::Unknown
        }
    }

    /// Sets the cell at (`col`, `row`) if it is on the grid.
    pub fn set(&mut self, col: usize, row: usize, cell: GridCell) {
        if col < self.geometry.cols && row < self.geometry.rows {
            let i = self.geometry.index(col, row);
            self.cells[i] = cell;
        }
    }

    /// The cell holding the floor point (`x`, `z`) metres; [`GridCell::Unknown`] off the grid.
    pub fn at(&self, x: f64, z: f64) -> GridCell {
        self.geometry
            .cell_of(x, z)
            .map_or(GridCell::Unknown, |(c, r)| self.get(c, r))
    }

    /// Number of navigable cells.
    pub fn navigable_count(&self) -> usize {
        self.cells
            .iter()
            .filter(|c| **c == GridCell::Navigable)
            .count()
    }

    /// Number of obstacle cells.
    pub fn obstacle_count(&self) -> usize {
        self.cells
            .iter()
            .filter(|c| **c == GridCell::Obstacle)
            .count()
    }
}

/// An affordance map: one value in [0, 1] a cell (0 not affordable, else in [0.1, 1]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AffordanceGrid {
    /// Shape and placement (the planning grid's).
    pub geometry: GridGeometry,
    /// Row-major values, `geometry.len()` of them.
    pub values: Vec<f32>,
}

/// What to plan towards.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanTarget {
    /// The goal point on the floor plane, world (x, z), metres.
    pub position: [f64; 2],
    /// The target object's floor extent (min x, min z, max x, max z), metres, when known: the
    /// target point set of the semantic affordance; `None`: the goal point alone.
    pub object_bbox: Option<[f64; 4]>,
    /// The target object class (for logs), or `explore`.
    pub object_class: String,
}

impl PlanTarget {
    /// A target at the floor point `position` (x, z) metres with no known extent.
    pub fn point(position: [f64; 2], object_class: impl Into<String>) -> Self {
        PlanTarget {
            position,
            object_bbox: None,
            object_class: object_class.into(),
        }
    }

    /// Planar distance in metres from (`x`, `z`) to the target point set (the box when given,
    /// 0 inside it; else the point).
    pub fn distance_xz(&self, x: f64, z: f64) -> f64 {
        match self.object_bbox {
            Some(b) => crate::memory::box_distance_xz(&b, x, z),
            None => ((self.position[0] - x).powi(2) + (self.position[1] - z).powi(2)).sqrt(),
        }
    }

    /// Checks that every coordinate is finite and the box is not inverted.
    pub fn validate(&self) -> Result<(), CoreError> {
        if !(self.position[0].is_finite() && self.position[1].is_finite()) {
            return Err(CoreError::invalid_argument(
                "target position must be finite",
            ));
        }
        if let Some(b) = self.object_bbox
            && (!b.iter().all(|v| v.is_finite()) || b[0] > b[2] || b[1] > b[3])
        {
            return Err(CoreError::invalid_argument(format!(
                "target object_bbox {b:?} must be finite with min <= max"
            )));
        }
        Ok(())
    }
}

/// Planner settings: the paper's values where it gives them (τ_obs = 0.25 m, MoveAhead 0.25 m,
/// Rotate 30°), otherwise the defaults of `tpmddn.v1.PlannerSettings` (planner.proto). The last
/// two fields are not on the wire; the service always uses their defaults.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PlannerSettings {
    /// Obstacle avoidance distance τ_obs, metres: navigable cells nearer an obstacle cell have
    /// affordance 0. Default 0.25 (the paper's).
    pub tau_obs_m: f64,
    /// Waypoint spacing n_waypoint in normal operation, in move steps along the path. Default 4.
    pub n_waypoint: u32,
    /// Finer waypoint spacing n_block on the initial segment of a corrected path, in move
    /// steps. Default 1.
    pub n_block: u32,
    /// Length of that initial segment, in waypoints. Default 3.
    pub block_segment_waypoints: u32,
    /// Whether BlockCorrect (replanning after Obstructed) is on. Default true.
    pub block_correct: bool,
    /// Whether BeyondCorrect (replanning after Out-of-Bounds) is on. Default true.
    pub beyond_correct: bool,
    /// Distance of one MoveAhead, metres; must match the simulator's. Default 0.25.
    pub move_step_m: f64,
    /// Angle of one rotation, degrees; must match the simulator's. Default 30.
    pub rotate_step_deg: f64,
    /// Agent radius, metres (the size of an obstacle marked after a collision). Default 0.2.
    pub agent_radius_m: f64,
    /// A failure repeats an earlier one of the same action and feedback within this distance,
    /// metres. Default 0.3.
    pub loop_radius_m: f64,
    /// How many repeats of a failure (besides its first occurrence) make a loop. Default 2
    /// (the paper's n_tolerance).
    pub loop_repeats: u32,
    /// "Near the target": goal cells lie within this distance of the target point set, metres.
    /// Default 1.35, so that the agent ends within the paper's ε_dis = 1.5 m even with the
    /// last move's rounding ([`goal_radius_for`] of another ε_dis).
    pub goal_radius_m: f64,
    /// Weight w of the affordance in the A* step cost `length · (1 + w · (1 − a))`. Default 1.
    /// Not on the wire.
    pub affordance_weight: f64,
    /// Most cells A* may expand before it answers "unreachable" (bounds the planning time).
    /// Default 2,000,000. Not on the wire.
    pub max_expansions: u32,
}

/// The largest ε_dis a run or a request may name, metres (a house is rarely wider).
pub const MAX_SUCCESS_DISTANCE_M: f64 = 20.0;

/// Checks a success distance ε_dis, metres: finite, positive and at most
/// [`MAX_SUCCESS_DISTANCE_M`]; the `InvalidArgument` message names `field`.
pub fn check_success_distance(success_distance_m: f64, field: &str) -> Result<(), CoreError> {
    if success_distance_m.is_finite()
        && success_distance_m > 0.0
        && success_distance_m <= MAX_SUCCESS_DISTANCE_M
    {
        Ok(())
    } else {
        Err(CoreError::invalid_argument(format!(
            "{field} must be in (0, {MAX_SUCCESS_DISTANCE_M}] metres, got {success_distance_m}"
        )))
    }
}

/// The margin between ε_dis and the planner's goal radius, metres: the last move's rounding.
pub const GOAL_RADIUS_MARGIN_M: f64 = 0.15;

/// The planner's goal radius for success distance `success_distance_m` (ε_dis, metres): ε_dis
/// less [`GOAL_RADIUS_MARGIN_M`], at least 0.05 m.
pub fn goal_radius_for(success_distance_m: f64) -> f64 {
    (success_distance_m - GOAL_RADIUS_MARGIN_M).max(0.05)
}

impl Default for PlannerSettings {
    fn default() -> Self {
        PlannerSettings {
            tau_obs_m: 0.25,
            n_waypoint: 4,
            n_block: 1,
            block_segment_waypoints: 3,
            block_correct: true,
            beyond_correct: true,
            move_step_m: crate::body::MOVE_STEP_M,
            rotate_step_deg: crate::body::ROTATE_STEP_DEG,
            agent_radius_m: crate::body::AGENT_RADIUS_M,
            loop_radius_m: 0.3,
            loop_repeats: 2,
            goal_radius_m: 1.35,
            affordance_weight: 1.0,
            max_expansions: 2_000_000,
        }
    }
}

impl PlannerSettings {
    /// Checks that every setting is in a usable range; the message names the setting.
    pub fn validate(&self) -> Result<(), CoreError> {
        let bad = |what: &str| Err(CoreError::invalid_argument(what.to_string()));
        if !(self.tau_obs_m.is_finite() && (0.0..=5.0).contains(&self.tau_obs_m)) {
            return bad("tau_obs_m must be in [0, 5] metres");
        }
        if !(1..=1000).contains(&self.n_waypoint) {
            return bad("n_waypoint must be in 1..=1000");
        }
        if !(1..=1000).contains(&self.n_block) {
            return bad("n_block must be in 1..=1000");
        }
        if self.block_segment_waypoints > 1000 {
            return bad("block_segment_waypoints must be at most 1000");
        }
        if !(self.move_step_m > 0.0 && self.move_step_m <= 2.0) {
            return bad("move_step_m must be in (0, 2] metres");
        }
        if !(self.rotate_step_deg >= 1.0 && self.rotate_step_deg <= 180.0) {
            return bad("rotate_step_deg must be in [1, 180] degrees");
        }
        if !(self.agent_radius_m > 0.0 && self.agent_radius_m < 2.0) {
            return bad("agent_radius_m must be in (0, 2) metres");
        }
        if !(self.loop_radius_m.is_finite() && (0.0..=10.0).contains(&self.loop_radius_m)) {
            return bad("loop_radius_m must be in [0, 10] metres");
        }
        if !(self.goal_radius_m.is_finite() && (0.0..=20.0).contains(&self.goal_radius_m)) {
            return bad("goal_radius_m must be in [0, 20] metres");
        }
        if !(self.affordance_weight.is_finite() && (0.0..=100.0).contains(&self.affordance_weight))
        {
            return bad("affordance_weight must be in [0, 100]");
        }
        if self.max_expansions == 0 {
            return bad("max_expansions must be positive");
        }
        Ok(())
    }
}

/// A plan: the A* path, its waypoints and the primitive actions that follow them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    /// The A* path, cell centres from the start to the goal, world (x, z), metres.
    pub path: Vec<[f64; 2]>,
    /// The sampled waypoints in order, world (x, z), metres; the last is the goal.
    pub waypoints: Vec<[f64; 2]>,
    /// The primitive actions that follow the waypoints from the start pose (MoveAhead,
    /// RotateLeft, RotateRight; never Done).
    pub actions: Vec<Action>,
    /// For each waypoint, the number of actions from the start after which it is reached.
    pub waypoint_action_ends: Vec<u32>,
    /// Length of `path`, metres.
    pub path_length_m: f64,
    /// The goal cell chosen (the most affordable reachable cell near the target), world (x, z).
    pub goal: [f64; 2],
    /// The affordance map planned on, when asked for.
    pub affordance: Option<AffordanceGrid>,
}

/// Why no plan exists (the wire's `NoPathReason`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum NoPathReason {
    /// The episode has no grid (none given, or an empty one).
    NoMap,
    /// The start is not on or near a navigable cell.
    StartNotNavigable,
    /// The target lies outside the mapped area.
    TargetOutsideMap,
    /// Every cell near the target has affordance 0.
    NoAffordance,
    /// No path joins the start to an affordable cell near the target (or the search budget
    /// ran out first).
    Unreachable,
}

/// No plan, and why.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct NoPath {
    /// The reason.
    pub reason: NoPathReason,
    /// Details for a person.
    pub detail: String,
}

/// A plan or the reason there is none.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum PlanOutcome {
    /// The plan.
    Plan(Plan),
    /// Why there is none.
    NoPath(NoPath),
}

/// Which corrector acted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Correction {
    /// Replanned after an Obstructed feedback.
    BlockCorrect,
    /// Replanned after an Out-of-Bounds feedback.
    BeyondCorrect,
    /// The corrector for this feedback is switched off; nothing was done.
    Disabled,
}

/// A failure the agent met earlier in the episode (for loop detection).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FailureEvent {
    /// The pose where the action failed, world frame.
    pub pose: AgentPose,
    /// The action that failed.
    pub action: Action,
    /// Its feedback (never Success).
    pub feedback: ActionFeedback,
    /// The episode step.
    pub step: u32,
}

/// The agent keeps failing in the same place: a new plan would not help.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LoopDetected {
    /// Where the loop is, world (x, z), metres.
    pub position: [f64; 2],
    /// How many times the same failure happened there (this one included).
    pub repeats: u32,
    /// Details for a person.
    pub detail: String,
}

/// What the corrector produced, when it acted.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum CorrectOutcome {
    /// The corrected plan (obstacle marked, finer waypoints on its initial segment).
    Plan(Plan),
    /// A loop: give the target up (LocateLLM should exclude it).
    Loop(LoopDetected),
    /// No plan could be found.
    NoPath(NoPath),
}

/// The corrector's answer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CorrectResponse {
    /// Which corrector acted.
    pub correction: Correction,
    /// The outcome; `None` when `correction` is [`Correction::Disabled`].
    pub outcome: Option<CorrectOutcome>,
}

/// A request to plan.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanRequest {
    /// The episode whose grid is used.
    pub episode_id: String,
    /// Where the agent is, world frame.
    pub start: AgentPose,
    /// Where to go.
    pub target: PlanTarget,
    /// Settings.
    pub settings: PlannerSettings,
    /// The grid to plan on; `None`: the episode's grid from the memory bank (where the
    /// implementation has one).
    pub grid: Option<PlanningGrid>,
    /// Whether to return the affordance map with the plan.
    pub include_affordance: bool,
}

/// A request to correct after a failed action.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CorrectRequest {
    /// The episode whose grid is used.
    pub episode_id: String,
    /// The agent's pose now (the failed action left it unchanged), world frame.
    pub pose: AgentPose,
    /// The action that failed.
    pub failed_action: Action,
    /// Its feedback (Obstructed or OutOfBounds).
    pub feedback: ActionFeedback,
    /// The target being pursued.
    pub target: PlanTarget,
    /// Settings, including the corrector switches.
    pub settings: PlannerSettings,
    /// Earlier failures in the episode, oldest first (this one excluded).
    pub history: Vec<FailureEvent>,
    /// The grid to plan on; `None`: the episode's grid from the memory bank.
    pub grid: Option<PlanningGrid>,
}

/// The slow-tempo planner: affordance map, A*, waypoints and actions, and the Adaptive Error
/// Corrector. Implementations are stateless between calls.
#[async_trait]
pub trait Planner: Send + Sync {
    /// Plans from `request.start` to `request.target`. "No path" is an answer
    /// ([`PlanOutcome::NoPath`]); errors are for malformed requests (`InvalidArgument`) and
    /// failures of the service.
    async fn plan(&self, request: PlanRequest) -> Result<PlanOutcome, CoreError>;
    /// Corrects after a failed action: marks what the failure revealed, detects loops and
    /// replans. A Success feedback is `InvalidArgument`. The marked grid is not part of the
    /// answer: a stateless service keeps it in the episode's memory bank; a caller that passes
    /// the grid inline keeps its own copy up to date (the planner crate offers the marking as a
    /// function for that).
    async fn correct(&self, request: CorrectRequest) -> Result<CorrectResponse, CoreError>;
}

/// A request to the fast-tempo policy.
#[derive(Debug, Clone, PartialEq)]
pub struct ActRequest {
    /// The episode (for tracing).
    pub episode_id: String,
    /// The current frame.
    pub frame: Frame,
    /// The subtask being pursued, as text (may be empty).
    pub subtask_text: String,
    /// Object types the subtask's target may be (AI2-THOR types such as `Sofa`).
    pub candidate_types: Vec<String>,
    /// Steps taken so far in the episode.
    pub step: u32,
    /// The policy to use, by name; empty: the service's default.
    pub policy: String,
    /// Seed for stochastic policies; `None`: the service's.
    pub seed: Option<u64>,
    /// ε_dis of the run, metres: the policy answers Done near a candidate within it; `None`:
    /// the policy's own (1.5, the paper's).
    pub success_distance_m: Option<f64>,
}

/// The fast policy's answer.
#[derive(Debug, Clone, PartialEq)]
pub struct ActResponse {
    /// One of the six actions.
    pub action: Action,
    /// The probability of each action in the order of [`Action::ALL`]; empty when the policy
    /// does not give them.
    pub probabilities: Vec<f32>,
    /// The policy that answered.
    pub policy: String,
}

/// The fast-tempo specialist policy: one of the six actions from the current frame and the
/// subtask's candidate object types. The paper uses a pretrained DDN network here; any learned
/// policy can implement this port.
#[async_trait]
pub trait Policy: Send + Sync {
    /// The next action. An unknown policy name or a malformed frame is `InvalidArgument`.
    async fn act(&self, request: ActRequest) -> Result<ActResponse, CoreError>;
}

#[cfg(test)]
mod tests {
    use super::*;

    fn geometry() -> GridGeometry {
        GridGeometry {
            origin_xz: [-1.0, 2.0],
            cell_m: 0.5,
            cols: 4,
            rows: 3,
        }
    }

    #[test]
    fn cells_map_to_the_floor_and_back() {
        let g = geometry();
        assert_eq!(g.cell_of(-1.0, 2.0), Some((0, 0)));
        assert_eq!(g.cell_of(0.99, 3.49), Some((3, 2)));
        assert_eq!(g.cell_of(1.0, 2.0), None);
        assert_eq!(g.cell_of(f64::NAN, 2.0), None);
        assert_eq!(g.center_of(1, 2), [-0.25, 3.25]);
        assert_eq!(g.bounds_xz(), [-1.0, 2.0, 1.0, 3.5]);
    }

    #[test]
    fn bad_grids_are_rejected_with_a_reason() {
        let mut g = geometry();
        g.cell_m = 0.0;
        assert!(g.validate().unwrap_err().message.contains("cell_m"));
        let mut g = geometry();
        g.cols = 1 << 20;
        g.rows = 1 << 20;
        assert_eq!(g.validate().unwrap_err().kind, ErrorKind::ResourceExhausted);
        let e = PlanningGrid::new(geometry(), vec![GridCell::Navigable; 5]).unwrap_err();
        assert!(e.message.contains("12"), "{}", e.message);
    }

    #[test]
    fn target_distance_uses_the_box_when_given() {
        let mut t = PlanTarget::point([1.0, 1.0], "Sofa");
        assert!((t.distance_xz(4.0, 5.0) - 5.0).abs() < 1e-12);
        t.object_bbox = Some([0.0, 0.0, 2.0, 2.0]);
        assert_eq!(t.distance_xz(1.5, 0.5), 0.0);
        assert!((t.distance_xz(5.0, 6.0) - 5.0).abs() < 1e-12);
        t.object_bbox = Some([3.0, 0.0, 2.0, 2.0]);
        assert!(t.validate().is_err());
    }

    #[test]
    fn default_settings_are_valid_and_the_papers() {
        let s = PlannerSettings::default();
        s.validate().unwrap();
        assert_eq!(s.tau_obs_m, 0.25);
        assert_eq!((s.move_step_m, s.rotate_step_deg), (0.25, 30.0));
        let bad = PlannerSettings { n_waypoint: 0, ..s };
        assert!(bad.validate().unwrap_err().message.contains("n_waypoint"));
    }

    #[test]
    fn the_goal_radius_follows_the_success_distance() {
        // The paper's ε_dis gives the default radius.
        assert_eq!(
            goal_radius_for(1.5),
            PlannerSettings::default().goal_radius_m
        );
        assert!((goal_radius_for(2.0) - 1.85).abs() < 1e-12);
        assert_eq!(goal_radius_for(0.1), 0.05);
    }

    #[test]
    fn success_distances_are_checked_naming_the_field() {
        assert!(check_success_distance(1.5, "d").is_ok());
        assert!(check_success_distance(MAX_SUCCESS_DISTANCE_M, "d").is_ok());
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY, 20.5] {
            let e = check_success_distance(bad, "success_distance_m").unwrap_err();
            assert_eq!(e.kind, crate::ErrorKind::InvalidArgument, "{bad}");
            assert!(
                e.message
                    .starts_with("success_distance_m must be in (0, 20]")
            );
        }
    }
}
