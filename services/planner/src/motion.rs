//! From a path to primitive actions: waypoints sampled along the path, and a small search over
//! the agent's discrete kinematics (MoveAhead by the move step, RotateLeft/RotateRight by the
//! rotation step) that reaches each waypoint in turn, so that the actions really track the path
//! and every move stays on navigable cells of the planner's grid.

use std::cmp::Reverse;
use std::collections::{BinaryHeap, HashMap};

use tpmddn_core::planning::{GridCell, PlanningGrid};
use tpmddn_core::pose::normalize_yaw_deg;
use tpmddn_core::{Action, AgentPose};

use crate::affordance::AffordanceMap;

/// Most kinematic states one waypoint's search may expand.
pub const SEGMENT_BUDGET: usize = 6000;

/// Length of a polyline, metres.
pub fn polyline_length(points: &[[f64; 2]]) -> f64 {
    points
        .windows(2)
        .map(|w| ((w[1][0] - w[0][0]).powi(2) + (w[1][1] - w[0][1]).powi(2)).sqrt())
        .sum()
}

/// Waypoints along `path` (metres): the k-th waypoint (from 0) is the first path point at least
/// `spacing_m(k)` metres of path beyond the previous one (the start for k = 0); the last is
/// always the path's end. A one-point path gives that point.
pub fn sample_waypoints(path: &[[f64; 2]], spacing_m: impl Fn(usize) -> f64) -> Vec<[f64; 2]> {
    let Some(&end) = path.last() else {
        return Vec::new();
    };
    let mut out = Vec::new();
    let mut since = 0.0;
    for w in path.windows(2) {
        since += ((w[1][0] - w[0][0]).powi(2) + (w[1][1] - w[0][1]).powi(2)).sqrt();
        if since + 1e-9 >= spacing_m(out.len()) {
            out.push(w[1]);
            since = 0.0;
        }
    }
    if out.last() != Some(&end) {
        out.push(end);
    }
    out
}

/// The pose after `action` from `pose` with no collision (the simulator's kinematics):
/// MoveAhead moves `move_step_m` along the yaw, rotations turn by `rotate_step_deg`
/// (RotateRight increases yaw), looks tilt the camera by `rotate_step_deg`.
pub fn kinematics(
    pose: &AgentPose,
    action: Action,
    move_step_m: f64,
    rotate_step_deg: f64,
) -> AgentPose {
    let mut next = *pose;
    match action {
        Action::MoveAhead => {
            let f = pose.forward_xz();
            next.x += f[0] * move_step_m;
            next.z += f[1] * move_step_m;
        }
        Action::RotateLeft => next.yaw_deg = normalize_yaw_deg(pose.yaw_deg - rotate_step_deg),
        Action::RotateRight => next.yaw_deg = normalize_yaw_deg(pose.yaw_deg + rotate_step_deg),
        Action::LookUp => next.horizon_deg -= rotate_step_deg,
        Action::LookDown => next.horizon_deg += rotate_step_deg,
        Action::Done => {}
    }
    next
}

/// Calls `visit` on every cell (col, row) the straight segment from `a` to `b` (metres) passes
/// through, in order (Amanatides–Woo traversal); stops early and returns false as soon as
/// `visit` does. Cells off the grid are passed as negative or out-of-range indices.
pub fn traverse(
    grid: &PlanningGrid,
    a: [f64; 2],
    b: [f64; 2],
    mut visit: impl FnMut(i64, i64) -> bool,
) -> bool {
    let g = grid.geometry;
    let (ax, az) = (
        (a[0] - g.origin_xz[0]) / g.cell_m,
        (a[1] - g.origin_xz[1]) / g.cell_m,
    );
    let (bx, bz) = (
        (b[0] - g.origin_xz[0]) / g.cell_m,
        (b[1] - g.origin_xz[1]) / g.cell_m,
    );
    if !(ax.is_finite() && az.is_finite() && bx.is_finite() && bz.is_finite()) {
        return false;
    }
    let (mut c, mut r) = (ax.floor() as i64, az.floor() as i64);
    let (ec, er) = (bx.floor() as i64, bz.floor() as i64);
    let (dx, dz) = (bx - ax, bz - az);
    let step_c = if dx > 0.0 { 1 } else { -1 };
    let step_r = if dz > 0.0 { 1 } else { -1 };
    let t_delta_c = if dx != 0.0 {
        (1.0 / dx).abs()
    } else {
        f64::INFINITY
    };
    let t_delta_r = if dz != 0.0 {
        (1.0 / dz).abs()
    } else {
        f64::INFINITY
    };
    let mut t_max_c = if dx > 0.0 {
        (c as f64 + 1.0 - ax) * t_delta_c
    } else if dx < 0.0 {
        (ax - c as f64) * t_delta_c
    } else {
        f64::INFINITY
    };
    let mut t_max_r = if dz > 0.0 {
        (r as f64 + 1.0 - az) * t_delta_r
    } else if dz < 0.0 {
        (az - r as f64) * t_delta_r
    } else {
        f64::INFINITY
    };
    let limit = (ec - c).abs() + (er - r).abs() + 2;
    for _ in 0..=limit {
        if !visit(c, r) {
            return false;
        }
        if c == ec && r == er {
            break;
        }
        if t_max_c < t_max_r {
            if t_max_c > 1.0 {
                break;
            }
            t_max_c += t_delta_c;
            c += step_c;
        } else {
            if t_max_r > 1.0 {
                break;
            }
            t_max_r += t_delta_r;
            r += step_r;
        }
    }
    true
}

/// Whether the straight move from `a` to `b` (metres) is safe on `grid`: every cell it passes
/// through is navigable. From a point that is not on a navigable cell (recovering into known
/// space), the move may instead cross any cell on the grid that is not an obstacle.
pub fn move_is_safe(grid: &PlanningGrid, a: [f64; 2], b: [f64; 2]) -> bool {
    move_is_safe_with(grid, a, b, false)
}

/// [`move_is_safe`], or with `relaxed` any cell on the grid that is not an obstacle (recovering
/// into known space).
pub fn move_is_safe_with(grid: &PlanningGrid, a: [f64; 2], b: [f64; 2], relaxed: bool) -> bool {
    let strict = !relaxed && grid.at(a[0], a[1]) == GridCell::Navigable;
    let g = grid.geometry;
    traverse(grid, a, b, |c, r| {
        if c < 0 || r < 0 || c as usize >= g.cols || r as usize >= g.rows {
            return false;
        }
        match grid.get(c as usize, r as usize) {
            GridCell::Navigable => true,
            GridCell::Unknown => !strict,
            GridCell::Obstacle => false,
        }
    })
}

/// Follows waypoints with the agent's discrete actions, checking every move on a grid.
#[derive(Debug, Clone, Copy)]
pub struct Tracker<'a> {
    /// The planner's grid (moves stay on its navigable cells).
    pub grid: &'a PlanningGrid,
    /// The affordance map (moves into cells of affordance 0 cost a little more).
    pub map: &'a AffordanceMap,
    /// Distance of one MoveAhead, metres.
    pub move_step_m: f64,
    /// Angle of one rotation, degrees.
    pub rotate_step_deg: f64,
}

/// The actions that follow a list of waypoints.
#[derive(Debug, Clone, PartialEq)]
pub struct Tracked {
    /// The actions, in order.
    pub actions: Vec<Action>,
    /// For each waypoint, the number of actions after which it is reached (or given up).
    pub waypoint_action_ends: Vec<u32>,
    /// The pose after every action (the simulated trajectory), starting with the start pose.
    pub poses: Vec<AgentPose>,
    /// Whether every waypoint was reached within its tolerance.
    pub reached_all: bool,
}

#[derive(Debug, Clone, Copy)]
struct Node {
    pose: AgentPose,
    g: f64,
    parent: usize,
    action: Action,
}

impl Tracker<'_> {
    /// Tolerance for intermediate waypoints, metres.
    pub fn waypoint_tolerance_m(&self) -> f64 {
        0.8 * self.move_step_m
    }

    /// Tolerance for the last waypoint (the goal), metres.
    pub fn goal_tolerance_m(&self) -> f64 {
        0.6 * self.move_step_m
    }

    /// The actions from `start` through `waypoints`. With `recover_first`, the moves toward
    /// the first waypoint may cross any cell that is not an obstacle (recovering into known
    /// space); every later move stays on navigable cells.
    pub fn follow(&self, start: AgentPose, waypoints: &[[f64; 2]], recover_first: bool) -> Tracked {
        let mut actions = Vec::new();
        let mut ends = Vec::with_capacity(waypoints.len());
        let mut poses = vec![start];
        let mut pose = start;
        let mut reached_all = true;
        for (k, w) in waypoints.iter().enumerate() {
            let tol = if k + 1 == waypoints.len() {
                self.goal_tolerance_m()
            } else {
                self.waypoint_tolerance_m()
            };
            let (segment, reached) = self.segment(pose, *w, tol, recover_first && k == 0);
            for a in segment {
                pose = kinematics(&pose, a, self.move_step_m, self.rotate_step_deg);
                actions.push(a);
                poses.push(pose);
            }
            reached_all &= reached;
            ends.push(actions.len() as u32);
        }
        Tracked {
            actions,
            waypoint_action_ends: ends,
            poses,
            reached_all,
        }
    }

    fn move_cost(&self, to: [f64; 2]) -> f64 {
        let g = self.grid.geometry;
        match g.cell_of(to[0], to[1]) {
            Some((c, r)) => {
                let mut cost = 1.0;
                if self.grid.get(c, r) != GridCell::Navigable {
                    cost += 2.0;
                } else if self.map.at(c, r) <= 0.0 {
                    cost += 0.5;
                }
                cost
            }
            None => f64::INFINITY,
        }
    }

    /// The cheapest action sequence (each action costs 1, moves into low-affordance cells a
    /// little more) from `start` to within `tol` metres of `goal`; when none is found within
    /// the budget, the one that ends nearest the goal, and `false`.
    fn segment(
        &self,
        start: AgentPose,
        goal: [f64; 2],
        tol: f64,
        relaxed: bool,
    ) -> (Vec<Action>, bool) {
        let dist = |p: &AgentPose| ((p.x - goal[0]).powi(2) + (p.z - goal[1]).powi(2)).sqrt();
        if dist(&start) <= tol {
            return (Vec::new(), true);
        }
        let h = |p: &AgentPose| ((dist(p) - tol).max(0.0) / self.move_step_m).floor();
        let key = |p: &AgentPose| {
            (
                (p.x / 0.02).round() as i64,
                (p.z / 0.02).round() as i64,
                (p.yaw_deg * 2.0).round() as i64 % 720,
            )
        };
        let mut nodes = vec![Node {
            pose: start,
            g: 0.0,
            parent: usize::MAX,
            action: Action::Done,
        }];
        let mut best_g: HashMap<(i64, i64, i64), f64> = HashMap::new();
        best_g.insert(key(&start), 0.0);
        let mut open = BinaryHeap::new();
        let f_key = |f: f64| (f * 1000.0).round() as u64;
        open.push(Reverse((f_key(h(&start)), 0usize)));
        let mut best = (dist(&start), 0usize);
        let mut found = None;
        let mut expanded = 0;
        while let Some(Reverse((_, i))) = open.pop() {
            let node = nodes[i];
            if best_g.get(&key(&node.pose)).is_some_and(|g| *g < node.g) {
                continue;
            }
            let d = dist(&node.pose);
            if d <= tol {
                found = Some(i);
                break;
            }
            if d < best.0 - 1e-9 {
                best = (d, i);
            }
            expanded += 1;
            if expanded > SEGMENT_BUDGET {
                break;
            }
            for a in [Action::MoveAhead, Action::RotateLeft, Action::RotateRight] {
                let next = kinematics(&node.pose, a, self.move_step_m, self.rotate_step_deg);
                let cost = if a == Action::MoveAhead {
                    let (from, to) = ([node.pose.x, node.pose.z], [next.x, next.z]);
                    if !move_is_safe_with(self.grid, from, to, relaxed) {
                        continue;
                    }
                    self.move_cost(to)
                } else {
                    1.0
                };
                let g = node.g + cost;
                let k = key(&next);
                if best_g.get(&k).is_some_and(|old| *old <= g) {
                    continue;
                }
                best_g.insert(k, g);
                nodes.push(Node {
                    pose: next,
                    g,
                    parent: i,
                    action: a,
                });
                open.push(Reverse((f_key(g + h(&next)), nodes.len() - 1)));
            }
        }
        let (end, reached) = match found {
            Some(i) => (i, true),
            None => (best.1, false),
        };
        let mut actions = Vec::new();
        let mut i = end;
        while nodes[i].parent != usize::MAX {
            actions.push(nodes[i].action);
            i = nodes[i].parent;
        }
        actions.reverse();
        // A search that gave up keeps only what brings the agent nearer (no useless turns).
        if !reached {
            while actions.last().is_some_and(|a| *a != Action::MoveAhead) {
                actions.pop();
            }
        }
        (actions, reached)
    }
}
