//! Navigation tasks drawn from a simulator house's ground truth, for evaluation and tests: a
//! random navigable start pose and a random object to reach, with whether the object is
//! reachable (the simulator's navigable grid has a cell within ε_dis of the object's centre
//! joined to the start), and the choice of an obstacle to hide from the planner.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tpmddn_core::AgentPose;
use tpmddn_core::planning::{GridCell, Plan, PlanTarget, PlannerSettings, PlanningGrid};
use tpmddn_core::scene::{AgentConfig, SceneObject};
use tpmddn_simulator::engine::PreparedHouse;

use super::grid::{blocking_object_ids, ground_truth_grid};
use crate::measures::DEFAULT_SUCCESS_DISTANCE_M as EPSILON_DIS_M;

/// One task: go from `start` to within ε_dis of an object.
#[derive(Debug, Clone, PartialEq)]
pub struct Task {
    /// The start pose (a navigable cell centre of the planner's grid, yaw a multiple of the
    /// rotation step).
    pub start: AgentPose,
    /// The object's instance id.
    pub object_id: u32,
    /// The object's type.
    pub object_type: String,
    /// The object's centre on the floor, world (x, z), metres.
    pub object_xz: [f64; 2],
    /// Whether the simulator's ground-truth grid has a cell within ε_dis of the object's centre
    /// that a path joins to the start.
    pub reachable: bool,
}

impl Task {
    /// The planner target of the task: the object's centre (the semantic affordance's target
    /// point), classed by its type.
    pub fn target(&self) -> PlanTarget {
        PlanTarget::point(self.object_xz, self.object_type.clone())
    }

    /// Whether `pose` is within ε_dis of the object's centre.
    pub fn reached_by(&self, pose: &AgentPose) -> bool {
        pose.distance_xz(self.object_xz[0], self.object_xz[1]) <= EPSILON_DIS_M
    }
}

/// `count` tasks in `house`, drawn with `seed`: starts on the navigable cells of `grid` where the
/// simulator also accepts the agent, objects among the house's non-structural objects.
pub fn sample_tasks(
    house: &PreparedHouse,
    agent: &AgentConfig,
    grid: &PlanningGrid,
    count: usize,
    seed: u64,
) -> Vec<Task> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let starts: Vec<usize> = (0..grid.cells.len())
        .filter(|&i| grid.cells[i] == GridCell::Navigable)
        .collect();
    let objects: Vec<_> = house.scene.items().collect();
    let mut out = Vec::new();
    if starts.is_empty() || objects.is_empty() {
        return out;
    }
    let g = grid.geometry;
    let turns = (360.0 / agent.rotate_step_deg).round().max(1.0) as u32;
    let mut attempts = 0;
    while out.len() < count && attempts < count * 50 {
        attempts += 1;
        let i = starts[rng.random_range(0..starts.len())];
        let [x, z] = g.center_of(i % g.cols, i / g.cols);
        let yaw = f64::from(rng.random_range(0..turns)) * agent.rotate_step_deg;
        let start = AgentPose::new(x, z, yaw);
        if house.pose_error(&start, agent).is_some() {
            continue;
        }
        let o = objects[rng.random_range(0..objects.len())];
        out.push(task(house, start, o));
    }
    out
}

/// The task from `start` to `o`: reachable when a free cell within ε_dis of the object's
/// centre has a geodesic path from the start.
fn task(house: &PreparedHouse, start: AgentPose, o: &SceneObject) -> Task {
    let object_xz = [o.center[0], o.center[2]];
    let reachable = house
        .grid
        .nearest_free(object_xz[0], object_xz[1], EPSILON_DIS_M)
        .is_some_and(|(c, r)| {
            house
                .grid
                .geodesic_distance([start.x, start.z], house.grid.center_of(c, r))
                .is_some()
        });
    Task {
        start,
        object_id: o.id,
        object_type: o.object_type.clone(),
        object_xz,
        reachable,
    }
}

/// The task of going from `start` to the object `object_id` of `house`, with its
/// reachability judged as [`sample_tasks`] does; `None` for an unknown object.
pub fn task_to_object(house: &PreparedHouse, start: AgentPose, object_id: u32) -> Option<Task> {
    house.scene.object(object_id).map(|o| task(house, start, o))
}

/// Of `object_ids`, the task to the object nearest `start` along the navigable grid (the
/// nearest reachable one; an unreachable one when none is).
pub fn nearest_object_task(
    house: &PreparedHouse,
    start: AgentPose,
    object_ids: &[u32],
) -> Option<Task> {
    let geodesic = |t: &Task| {
        house
            .grid
            .nearest_free(t.object_xz[0], t.object_xz[1], EPSILON_DIS_M)
            .and_then(|(c, r)| {
                house
                    .grid
                    .geodesic_distance([start.x, start.z], house.grid.center_of(c, r))
            })
            .unwrap_or(f64::INFINITY)
    };
    object_ids
        .iter()
        .filter_map(|&id| task_to_object(house, start, id))
        .min_by(|a, b| geodesic(a).total_cmp(&geodesic(b)))
}

/// An object to hide from the planner for `task`: a blocking object (not the target, not what
/// the target rests on) whose absence from the grid sends the planner's path through the
/// object's real footprint, preferring objects near the straight line from the start to the
/// target; `None` when no candidate does. Returns the id and the planner grid without it.
///
/// `plan` is the planner: from `task.start` to `task.target()` on the grid it is given, its
/// plan and the agent's poses along the plan's actions as it simulated them (start first),
/// world frame; `None` when it has no plan (an error or "no path").
pub fn choose_hidden_obstacle(
    house: &PreparedHouse,
    task: &Task,
    settings: &PlannerSettings,
    cell_m: f64,
    mut plan: impl FnMut(&PlanningGrid) -> Option<(Plan, Vec<AgentPose>)>,
) -> Option<(u32, PlanningGrid)> {
    let parent = house.scene.object(task.object_id).and_then(|o| o.parent);
    let a = [task.start.x, task.start.z];
    let b = task.object_xz;
    let seg = |p: [f64; 2]| {
        let (vx, vz) = (b[0] - a[0], b[1] - a[1]);
        let len2 = (vx * vx + vz * vz).max(1e-12);
        let t = (((p[0] - a[0]) * vx + (p[1] - a[1]) * vz) / len2).clamp(0.0, 1.0);
        ((p[0] - a[0] - t * vx).powi(2) + (p[1] - a[1] - t * vz).powi(2)).sqrt()
    };
    let mut candidates: Vec<(f64, u32)> = blocking_object_ids(house)
        .into_iter()
        .filter(|id| *id != task.object_id && Some(*id) != parent)
        .filter_map(|id| {
            let o = house.scene.object(id)?;
            Some((seg([o.center[0], o.center[2]]), id))
        })
        .collect();
    candidates.sort_by(|x, y| x.0.total_cmp(&y.0));
    for &(_, id) in candidates.iter().take(6) {
        let grid = ground_truth_grid(house, settings.agent_radius_m, cell_m, &[id]);
        let Some((plan, trajectory)) = plan(&grid) else {
            continue;
        };
        let crosses = trajectory.iter().any(|p| {
            house
                .world
                .obstacles
                .iter()
                .filter(|o| o.instance_id == id)
                .any(|o| o.distance(p.x, p.z) < settings.agent_radius_m)
        }) || plan.path.iter().any(|p| {
            house
                .world
                .obstacles
                .iter()
                .filter(|o| o.instance_id == id)
                .any(|o| o.distance(p[0], p[1]) < settings.agent_radius_m)
        });
        if crosses {
            return Some((id, grid));
        }
    }
    None
}
