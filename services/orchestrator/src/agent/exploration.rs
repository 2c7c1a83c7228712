//! Pure grid and frontier algorithms of the agent: the floor it stood on, the cells it can
//! reach, path distances, and where to explore next. World (x, z) in metres; grid cells as
//! (col, row) of a [`PlanningGrid`].

use std::collections::HashMap;

use nalgebra::Point3;
use tpmddn_core::decision::{EXPLORE_TARGET, is_failure};
use tpmddn_core::memory::TargetMemoryEntry;
use tpmddn_core::planning::{GridCell, PlanningGrid};
use tpmddn_core::{AgentPose, Frame};

/// Marks the unknown cells of `grid` within `radius_m` of any point of `stood` (x, z) as
/// navigable; obstacles stay.
pub fn fill_unknown_near(grid: &mut PlanningGrid, stood: &[[f64; 2]], radius_m: f64) {
    let g = grid.geometry;
    let reach = (radius_m / g.cell_m).ceil() as i64;
    let mut seen_cells = std::collections::HashSet::new();
    for p in stood {
        let Some((c0, r0)) = g.cell_of(p[0], p[1]) else {
            continue;
        };
        if !seen_cells.insert((c0, r0)) {
            continue;
        }
        for dr in -reach..=reach {
            for dc in -reach..=reach {
                let (c, r) = (c0 as i64 + dc, r0 as i64 + dr);
                if c < 0 || r < 0 || c >= g.cols as i64 || r >= g.rows as i64 {
                    continue;
                }
                let (c, r) = (c as usize, r as usize);
                let q = g.center_of(c, r);
                if (q[0] - p[0]).hypot(q[1] - p[1]) <= radius_m
                    && grid.get(c, r) == GridCell::Unknown
                {
                    grid.set(c, r, GridCell::Navigable);
                }
            }
        }
    }
}

/// The navigable cell of `grid` under `pose`, (col, row); `None` off the grid or on another
/// cell.
pub(super) fn navigable_cell_under(grid: &PlanningGrid, pose: AgentPose) -> Option<(usize, usize)> {
    grid.geometry
        .cell_of(pose.x, pose.z)
        .filter(|&(c, r)| grid.get(c, r) == GridCell::Navigable)
}

/// The navigable 8-neighbours of cell (c, r) of `grid`, each with the cost of the step in
/// tenths of a cell (10 to a side neighbour, 14 to a diagonal one).
pub(super) fn navigable_neighbours(
    grid: &PlanningGrid,
    (c, r): (usize, usize),
) -> Vec<((usize, usize), u32)> {
    let g = grid.geometry;
    let (c, r) = (c as i64, r as i64);
    (-1..=1)
        .flat_map(|dr| (-1..=1).map(move |dc| (dc, dr)))
        .filter(|&d| d != (0, 0))
        .map(|(dc, dr)| (c + dc, r + dr, if dc != 0 && dr != 0 { 14 } else { 10 }))
        .filter(|&(cc, rr, _)| cc >= 0 && rr >= 0)
        .map(|(cc, rr, w)| ((cc as usize, rr as usize), w))
        .filter(|&((cc, rr), _)| {
            cc < g.cols && rr < g.rows && grid.get(cc, rr) == GridCell::Navigable
        })
        .collect()
}

/// The navigable cells of `grid` joined to the cell under `pose` by navigable cells (8-connected),
/// as (col, row); empty when `pose` is not on a navigable cell.
pub fn reachable_cells(grid: &PlanningGrid, pose: AgentPose) -> Vec<(usize, usize)> {
    let Some(start) = navigable_cell_under(grid, pose) else {
        return Vec::new();
    };
    pathfinding::directed::bfs::bfs_reach(start, |&cell| {
        navigable_neighbours(grid, cell).into_iter().map(|(n, _)| n)
    })
    .collect()
}

/// Path distances (metres, along 8-connected navigable cells, diagonals √2 cells) from the cell
/// under `pose` to every navigable cell joined to it, by (col, row); empty when `pose` is not on
/// a navigable cell.
pub fn path_distances(grid: &PlanningGrid, pose: AgentPose) -> HashMap<(usize, usize), f64> {
    let Some(start) = navigable_cell_under(grid, pose) else {
        return HashMap::new();
    };
    let cell_m = grid.geometry.cell_m;
    let mut out: HashMap<(usize, usize), f64> =
        pathfinding::directed::dijkstra::dijkstra_all(&start, |&cell| {
            navigable_neighbours(grid, cell)
        })
        .into_iter()
        .map(|(cell, (_, cost))| (cell, f64::from(cost) / 10.0 * cell_m))
        .collect();
    out.insert(start, 0.0);
    out
}

/// Fraction of the cells of `grid` within `radius_cells` (a square window) of (col, row) that
/// are unknown, from the summed-area table `unknown_sums` of [`unknown_sums`].
pub(super) fn unknown_fraction(
    unknown_sums: &[u32],
    cols: usize,
    rows: usize,
    (c, r): (usize, usize),
    radius_cells: usize,
) -> f64 {
    let (c0, r0) = (
        c.saturating_sub(radius_cells),
        r.saturating_sub(radius_cells),
    );
    let (c1, r1) = (
        (c + radius_cells + 1).min(cols),
        (r + radius_cells + 1).min(rows),
    );
    let at = |c: usize, r: usize| unknown_sums[r * (cols + 1) + c];
    let n = at(c1, r1) + at(c0, r0) - at(c0, r1) - at(c1, r0);
    f64::from(n) / ((c1 - c0) * (r1 - r0)) as f64
}

/// The summed-area table of `grid`'s unknown cells: (cols + 1) × (rows + 1), row-major, entry
/// (c, r) counting the unknown cells of columns < c and rows < r.
pub(super) fn unknown_sums(grid: &PlanningGrid) -> Vec<u32> {
    let g = grid.geometry;
    let w = g.cols + 1;
    let mut sums = vec![0u32; w * (g.rows + 1)];
    for r in 0..g.rows {
        let mut row = 0u32;
        for c in 0..g.cols {
            row += u32::from(grid.get(c, r) == GridCell::Unknown);
            sums[(r + 1) * w + c + 1] = sums[r * w + c + 1] + row;
        }
    }
    sums
}

/// Half the side of the window around a frontier cell in which [`explore_goal`] counts unknown
/// cells, metres.
pub const EXPLORE_GAIN_RADIUS_M: f64 = 1.0;

/// Weight of the unknown fraction around a frontier cell in [`explore_goal`]'s score.
pub const EXPLORE_GAIN_WEIGHT: f64 = 2.0;

/// Weight in [`explore_goal`]'s score of a frontier's alignment with the reasoner's heading (the
/// cosine of the angle between them): a preference, below the unknown space it opens on.
pub const EXPLORE_ALIGN_WEIGHT: f64 = 0.5;

/// Cost in [`explore_goal`]'s scores of each metre between the agent and a candidate cell.
pub const EXPLORE_COST_PER_M: f64 = 0.1;

/// [`explore_goal`] leaves out cells within this distance of an exploration target that
/// failed (no path to it, say), metres.
pub const EXPLORE_FAILED_RADIUS_M: f64 = 1.0;

/// Where the exploration targets in `targets` that failed lay (world x, z, metres). Unlike an
/// unplannable object, which may be reached from elsewhere, a failed exploration goal is left
/// out from anywhere: another frontier serves as well (in test-0004 the same unplannable
/// frontier was chosen thirty times, the agent turning on the spot between).
pub(super) fn failed_explorations(targets: &[TargetMemoryEntry]) -> Vec<[f64; 2]> {
    targets
        .iter()
        .filter(|t| t.target_object == EXPLORE_TARGET && is_failure(&t.feedback))
        .map(|t| t.position_xz)
        .collect()
}

/// Whether `p` lies within [`EXPLORE_FAILED_RADIUS_M`] of one of `failed` (world x, z, metres).
pub(super) fn near_failed(failed: &[[f64; 2]], p: [f64; 2]) -> bool {
    failed
        .iter()
        .any(|f| (f[0] - p[0]).hypot(f[1] - p[1]) < EXPLORE_FAILED_RADIUS_M)
}

/// The best frontier cell (navigable, next to unknown) to explore towards heading `yaw_deg`
/// from `pose`: aligned with the heading, opening on much unknown space (within
/// [`EXPLORE_GAIN_RADIUS_M`]), near, and away from earlier exploration targets (and not near
/// one that failed: [`EXPLORE_FAILED_RADIUS_M`]). Frontiers are
/// judged by their path over known floor from the agent's cell (at least 1 m; those not joined
/// to it are left out); with none, the least visited reachable cell (`least_visited_cell`).
/// Only when the agent does not stand on a navigable cell (no path from it is known) is every
/// frontier 1–8 m away in a straight line a candidate. World (x, z), metres; `None` when there
/// is none of these.
pub fn explore_goal(
    grid: &PlanningGrid,
    pose: AgentPose,
    yaw_deg: f64,
    targets: &[TargetMemoryEntry],
) -> Option<[f64; 2]> {
    let paths = path_distances(grid, pose);
    let failed = failed_explorations(targets);
    if paths.is_empty() {
        return best_frontier(grid, pose, yaw_deg, targets, &failed, |_, straight| {
            Some(straight).filter(|d| (1.0..=8.0).contains(d))
        });
    }
    best_frontier(grid, pose, yaw_deg, targets, &failed, |cell, _| {
        paths.get(&cell).copied().filter(|&d| d >= 1.0)
    })
    .or_else(|| least_visited_cell(grid, pose, yaw_deg, targets, &failed, &paths))
}

/// With no frontier left (the reachable floor all known): the reachable cell 1–4 m of path
/// away that lies farthest from every target the agent has pursued (up to 3 m counted),
/// preferring the heading `yaw_deg`, to look again from somewhere new, and not near a `failed`
/// exploration target ([`failed_explorations`]). World (x, z), metres.
pub(super) fn least_visited_cell(
    grid: &PlanningGrid,
    pose: AgentPose,
    yaw_deg: f64,
    targets: &[TargetMemoryEntry],
    failed: &[[f64; 2]],
    paths: &HashMap<(usize, usize), f64>,
) -> Option<[f64; 2]> {
    let g = grid.geometry;
    let dir = AgentPose { yaw_deg, ..pose }.forward_xz();
    paths
        .iter()
        .filter(|&(&(c, r), &d)| {
            (1.0..=4.0).contains(&d) && !near_failed(failed, g.center_of(c, r))
        })
        .map(|(&(c, r), &d)| {
            let p = g.center_of(c, r);
            let align = alignment(dir, pose, p);
            let away = targets
                .iter()
                .map(|t| (t.position_xz[0] - p[0]).hypot(t.position_xz[1] - p[1]))
                .fold(3.0f64, f64::min);
            (
                away + EXPLORE_ALIGN_WEIGHT * align - EXPLORE_COST_PER_M * d,
                p,
            )
        })
        .max_by(|a, b| {
            a.0.total_cmp(&b.0)
                .then(b.1[0].total_cmp(&a.1[0]))
                .then(b.1[1].total_cmp(&a.1[1]))
        })
        .map(|(_, p)| p)
}

/// The cosine of the angle between the heading `dir` (unit, x–z) and the direction from `pose`
/// to `p` (world x, z, metres); 0 when `p` is at the pose.
pub(super) fn alignment(dir: [f64; 2], pose: AgentPose, p: [f64; 2]) -> f64 {
    let (dx, dz) = (p[0] - pose.x, p[1] - pose.z);
    (dx * dir[0] + dz * dir[1]) / dx.hypot(dz).max(1e-9)
}

/// The frontier cell of `grid` with the best exploration score, `distance(cell, straight-line
/// metres)` giving each cell's distance in metres or `None` to leave it out; cells near a
/// `failed` exploration target ([`failed_explorations`]) are left out too.
pub(super) fn best_frontier(
    grid: &PlanningGrid,
    pose: AgentPose,
    yaw_deg: f64,
    targets: &[TargetMemoryEntry],
    failed: &[[f64; 2]],
    distance: impl Fn((usize, usize), f64) -> Option<f64>,
) -> Option<[f64; 2]> {
    let g = grid.geometry;
    let dir = AgentPose { yaw_deg, ..pose }.forward_xz();
    let sums = unknown_sums(grid);
    let radius_cells = (EXPLORE_GAIN_RADIUS_M / g.cell_m).round().max(1.0) as usize;
    let mut best: Option<(f64, [f64; 2])> = None;
    for r in 1..g.rows.saturating_sub(1) {
        for c in 1..g.cols.saturating_sub(1) {
            if grid.get(c, r) != GridCell::Navigable {
                continue;
            }
            let frontier = [(c - 1, r), (c + 1, r), (c, r - 1), (c, r + 1)]
                .iter()
                .any(|&(cc, rr)| grid.get(cc, rr) == GridCell::Unknown);
            if !frontier {
                continue;
            }
            let p = g.center_of(c, r);
            let (dx, dz) = (p[0] - pose.x, p[1] - pose.z);
            let straight = dx.hypot(dz);
            if straight < 1e-9 {
                continue;
            }
            let Some(d) = distance((c, r), straight) else {
                continue;
            };
            if near_failed(failed, p) {
                continue;
            }
            let align = alignment(dir, pose, p);
            let gain = unknown_fraction(&sums, g.cols, g.rows, (c, r), radius_cells);
            let visited = targets
                .iter()
                .filter(|t| t.target_object == EXPLORE_TARGET)
                .any(|t| (t.position_xz[0] - p[0]).hypot(t.position_xz[1] - p[1]) < 1.0);
            let score = EXPLORE_ALIGN_WEIGHT * align + EXPLORE_GAIN_WEIGHT * gain
                - EXPLORE_COST_PER_M * d
                - if visited { 5.0 } else { 0.0 };
            if best.as_ref().is_none_or(|(s, _)| score > *s) {
                best = Some((score, p));
            }
        }
    }
    best.map(|(_, p)| p)
}

/// The object types of `frame`'s segmentation with a visible point within `max_m` metres
/// (planar) of the agent.
pub fn visible_types_within(frame: &Frame, max_m: f64) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    let pose = frame.agent_pose;
    let w = frame.width as usize;
    for (i, (&d, &id)) in frame.depth_m.iter().zip(&frame.instance).enumerate() {
        if id == 0 || d <= 0.0 {
            continue;
        }
        let Some(t) = frame.instance_types.get(&id) else {
            continue;
        };
        if out.contains(t) {
            continue;
        }
        let cam = frame
            .intrinsics
            .unproject((i % w) as u32, (i / w) as u32, f64::from(d));
        let p = frame.world_from_camera * Point3::new(cam[0], cam[1], cam[2]);
        if (p.x - pose.x).hypot(p.z - pose.z) <= max_m {
            out.push(t.clone());
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use tpmddn_core::memory::TargetFeedback;
    use tpmddn_core::planning::GridGeometry;
    #[test]
    fn reachable_cells_stop_at_obstacles_and_unknown_cells() {
        // 5 × 3 cells of 0.5 m: a navigable left patch, a wall column, a navigable right patch.
        let geometry = GridGeometry {
            origin_xz: [0.0, 0.0],
            cell_m: 0.5,
            cols: 5,
            rows: 3,
        };
        let mut grid = PlanningGrid::filled(geometry, GridCell::Navigable).unwrap();
        for r in 0..3 {
            grid.set(2, r, GridCell::Obstacle);
        }
        grid.set(0, 2, GridCell::Unknown);
        let left = reachable_cells(&grid, AgentPose::new(0.25, 0.25, 0.0));
        assert_eq!(left.len(), 5, "{left:?}");
        assert!(left.iter().all(|&(c, _)| c < 2));
        assert!(!left.contains(&(0, 2)));
        let right = reachable_cells(&grid, AgentPose::new(2.25, 1.25, 0.0));
        assert_eq!(right.len(), 6);
        assert!(right.iter().all(|&(c, _)| c > 2));
        // Standing on the wall or off the grid: nothing.
        assert!(reachable_cells(&grid, AgentPose::new(1.25, 0.25, 0.0)).is_empty());
        assert!(reachable_cells(&grid, AgentPose::new(-1.0, 0.25, 0.0)).is_empty());
    }

    /// A grid of 0.1 m cells, `cols` × `rows`, every cell `fill`.
    fn grid_of(cols: usize, rows: usize, fill: GridCell) -> PlanningGrid {
        let geometry = GridGeometry {
            origin_xz: [0.0, 0.0],
            cell_m: 0.1,
            cols,
            rows,
        };
        PlanningGrid::filled(geometry, fill).unwrap()
    }

    #[test]
    fn path_distances_go_around_walls() {
        // 30 × 10 cells; a wall at column 10 open only in row 9.
        let mut grid = grid_of(30, 10, GridCell::Navigable);
        for r in 0..9 {
            grid.set(10, r, GridCell::Obstacle);
        }
        let d = path_distances(&grid, AgentPose::new(0.55, 0.05, 0.0));
        // Straight along row 0 to (4, 0): 0.1 m a cell.
        assert!((d[&(9, 0)] - 0.4).abs() < 1e-9, "{}", d[&(9, 0)]);
        // Across the wall: up 9 rows (4 diagonal steps and 5 straight ones) and back down.
        let across = d[&(11, 0)];
        assert!(across > 1.5 && across < 2.5, "{across}");
        assert!(!d.contains_key(&(10, 0)));
        assert_eq!(d.len(), 30 * 10 - 9);
        assert!(path_distances(&grid, AgentPose::new(1.05, 0.05, 0.0)).is_empty());
    }

    #[test]
    fn exploration_heads_for_a_reachable_frontier_opening_on_unknown_space() {
        // 60 × 40 cells of 0.1 m, all known floor; the agent at (1.0, 2.0) heading +x.
        let agent = AgentPose::new(1.0, 2.0, 90.0);
        let mut grid = grid_of(60, 40, GridCell::Navigable);
        // A single unknown cell straight ahead, 3 m away (a pocket behind furniture), and a
        // large unknown region off to the side (rows 0..8, x beyond 3 m): without the unknown
        // space counted, the pocket's frontier is the better aligned and nearer.
        grid.set(40, 20, GridCell::Unknown);
        for r in 0..8 {
            for c in 30..60 {
                grid.set(c, r, GridCell::Unknown);
            }
        }
        let goal = explore_goal(&grid, agent, 90.0, &[]).unwrap();
        assert!(goal[1] < 1.0 && goal[0] > 3.0, "{goal:?}");

        // Walled off at x = 2.5 m: nothing beyond is reachable, so a frontier on the agent's
        // side is chosen although it lies behind the agent.
        for r in 0..40 {
            grid.set(25, r, GridCell::Obstacle);
        }
        for r in 15..25 {
            grid.set(0, r, GridCell::Unknown);
        }
        let goal = explore_goal(&grid, agent, 90.0, &[]).unwrap();
        assert!(goal[0] < 0.5, "{goal:?}");

        // Every cell known: a reachable cell 1–4 m of path away at least 3 m from the target
        // pursued 1 m ahead (so past it, ahead being preferred).
        let known = grid_of(60, 40, GridCell::Navigable);
        let pursued = TargetMemoryEntry {
            target_object: "Sofa".into(),
            object_id: Some(1),
            position_xz: [2.0, 2.0],
            feedback: TargetFeedback::Success,
            subtask_index: 0,
            step: 3,
        };
        let goal = explore_goal(&known, agent, 90.0, std::slice::from_ref(&pursued)).unwrap();
        let from_agent = (goal[0] - agent.x).hypot(goal[1] - agent.z);
        let from_pursued = (goal[0] - 2.0).hypot(goal[1] - 2.0);
        assert!((0.9..=4.1).contains(&from_agent), "{goal:?}");
        assert!(from_pursued >= 3.0, "{goal:?}");
        // Standing off the known floor (no path from there is known): frontiers by straight
        // line, 1–8 m away.
        let mut off = grid_of(60, 40, GridCell::Navigable);
        off.set(10, 20, GridCell::Obstacle);
        for r in 0..40 {
            off.set(45, r, GridCell::Unknown);
        }
        let goal = explore_goal(&off, agent, 90.0, &[]).unwrap();
        assert!(
            (goal[0] - 4.45).abs() < 0.11 || (goal[0] - 4.65).abs() < 0.11,
            "{goal:?}"
        );
        // No navigable cell at all: none.
        let unknown = grid_of(60, 40, GridCell::Unknown);
        assert_eq!(explore_goal(&unknown, agent, 90.0, &[]), None);
    }

    #[test]
    fn exploration_does_not_choose_again_where_it_failed() {
        // 60 × 40 cells of 0.1 m, known floor; unknown beyond x = 5 m and a small unknown
        // pocket at (3.0, 0.5). The agent at (1.0, 2.0) heading +x.
        let agent = AgentPose::new(1.0, 2.0, 90.0);
        let mut grid = grid_of(60, 40, GridCell::Navigable);
        for r in 0..40 {
            for c in 50..60 {
                grid.set(c, r, GridCell::Unknown);
            }
        }
        grid.set(30, 5, GridCell::Unknown);
        let first = explore_goal(&grid, agent, 90.0, &[]).unwrap();
        assert!(first[0] > 4.8, "{first:?}");
        let failed = |p: [f64; 2]| TargetMemoryEntry {
            target_object: EXPLORE_TARGET.into(),
            object_id: None,
            position_xz: p,
            feedback: TargetFeedback::OtherFailure("no path: NoAffordance".into()),
            subtask_index: 0,
            step: 7,
        };
        // That frontier failed: the next is at least a metre from it.
        let memory = vec![failed(first)];
        let second = explore_goal(&grid, agent, 90.0, &memory).unwrap();
        let apart = (second[0] - first[0]).hypot(second[1] - first[1]);
        assert!(
            apart >= EXPLORE_FAILED_RADIUS_M,
            "{first:?} then {second:?}"
        );
        // A reached exploration target only lowers a frontier's score; a failed one rules out
        // every frontier near it: with the whole unknown band failed, the pocket is chosen.
        let band: Vec<TargetMemoryEntry> = (0..40)
            .step_by(5)
            .map(|r| failed([4.95, r as f64 * 0.1 + 0.05]))
            .collect();
        let third = explore_goal(&grid, agent, 90.0, &band).unwrap();
        assert!((third[0] - 3.05).abs() < 0.2 && third[1] < 0.8, "{third:?}");
        // Every frontier failed: the least visited reachable cell, away from the failures.
        let mut all = band.clone();
        all.push(failed([3.05, 0.55]));
        let fourth = explore_goal(&grid, agent, 90.0, &all).unwrap();
        assert!(all.iter().all(|t| {
            (t.position_xz[0] - fourth[0]).hypot(t.position_xz[1] - fourth[1])
                >= EXPLORE_FAILED_RADIUS_M
        }));
    }
}
