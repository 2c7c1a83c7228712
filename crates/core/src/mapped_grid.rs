//! The planning grid an agent plans on, from what it has seen: MASMap's grids (the mapper's
//! `Navigable` and `Obstacle` layers) turned into a [`PlanningGrid`], and the failures the
//! Adaptive Error Corrector marks on it (paper section 4.1.3). Pure functions over grids: the
//! planner service and the orchestrator's agent both use them, so the agent builds the grid it
//! sends the planner without calling the planner in process.
//!
//! MASMap's obstacle layer is already dilated by the agent radius and its navigable layer is
//! floor that was seen outside that dilation, so the mapping is cell by cell: an obstacle cell
//! is [`GridCell::Obstacle`], a navigable cell [`GridCell::Navigable`], the rest (unseen floor,
//! outside the house) [`GridCell::Unknown`]. τ_obs then applies on top in the planner's
//! affordance map.
//!
//! * **BlockCorrect** (after Obstructed): the obstacle that stopped the move lies in the region
//!   the agent's disc would have swept, beyond its current disc. [`mark_failure`] marks that
//!   region's cells as obstacles and makes every cell within the agent radius plus half a cell
//!   diagonal of them not navigable (the same inflation the ground-truth grid uses), keeping
//!   the agent's own cell.
//! * **BeyondCorrect** (after Out-of-Bounds): the move's destination is outside known space;
//!   the cells around it become unknown.
//!
//! World (x, z) in metres; cells as (col, row) of the grid's geometry.

use crate::error::CoreError;
use crate::perception::{Grid, GridCells, GridLayer};
use crate::planning::{
    FailureEvent, GridCell, GridGeometry, PlannerSettings, PlanningGrid, half_diagonal,
};
use crate::{Action, ActionFeedback, AgentPose};

/// The planning grid of MASMap `grids` (which must hold a `Navigable` and an `Obstacle` layer
/// of one geometry); `Ok(None)` when `grids` is empty (nothing mapped yet), `InvalidArgument`
/// when a layer is missing, of another type, or of another geometry.
pub fn planning_grid_from_mapped(grids: &[Grid]) -> Result<Option<PlanningGrid>, CoreError> {
    if grids.is_empty() {
        return Ok(None);
    }
    let layer = |which: GridLayer| -> Result<&Grid, CoreError> {
        grids.iter().find(|g| g.layer == which).ok_or_else(|| {
            CoreError::invalid_argument(format!("no {which:?} layer among the grids"))
        })
    };
    let nav = layer(GridLayer::Navigable)?;
    let obs = layer(GridLayer::Obstacle)?;
    if (nav.cols, nav.rows, nav.cell_m, nav.origin_xz)
        != (obs.cols, obs.rows, obs.cell_m, obs.origin_xz)
    {
        return Err(CoreError::invalid_argument(
            "the Navigable and Obstacle layers have different geometries",
        ));
    }
    let (GridCells::U8(nav_cells), GridCells::U8(obs_cells)) = (&nav.cells, &obs.cells) else {
        return Err(CoreError::invalid_argument(
            "the Navigable and Obstacle layers must hold one byte a cell",
        ));
    };
    let geometry = GridGeometry {
        origin_xz: nav.origin_xz,
        cell_m: nav.cell_m,
        cols: nav.cols as usize,
        rows: nav.rows as usize,
    };
    if nav_cells.len() != geometry.len() || obs_cells.len() != geometry.len() {
        return Err(CoreError::invalid_argument(format!(
            "grid layers hold {} and {} cells but {}x{} are declared",
            nav_cells.len(),
            obs_cells.len(),
            nav.cols,
            nav.rows
        )));
    }
    let cells = nav_cells
        .iter()
        .zip(obs_cells)
        .map(|(&n, &o)| {
            if o != 0 {
                GridCell::Obstacle
            } else if n != 0 {
                GridCell::Navigable
            } else {
                GridCell::Unknown
            }
        })
        .collect();
    PlanningGrid::new(geometry, cells).map(Some)
}

/// [`planning_grid_from_mapped`] with the failures of `history` marked on it as the Adaptive
/// Error Corrector marks them (what they revealed stays on every later grid of the episode).
pub fn planning_grid_with_failures(
    grids: &[Grid],
    history: &[FailureEvent],
    settings: &PlannerSettings,
) -> Result<Option<PlanningGrid>, CoreError> {
    let mut grid = planning_grid_from_mapped(grids)?;
    if let Some(g) = grid.as_mut() {
        mark_failures(g, history, settings);
    }
    Ok(grid)
}

/// Marks the failures of `history` on `grid` as the Adaptive Error Corrector marks them
/// (obstacle cells ahead of a blocked move, unknown cells where the body would not fit). Mark
/// last: whatever else edits the grid afterwards could undo the marks.
pub fn mark_failures(
    grid: &mut PlanningGrid,
    history: &[FailureEvent],
    settings: &PlannerSettings,
) {
    for f in history {
        mark_failure(grid, &f.pose, f.action, f.feedback, settings);
    }
}

/// What [`mark_failure`] changed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Marked {
    /// Cells newly set to [`GridCell::Obstacle`].
    pub obstacle_cells: usize,
    /// Navigable cells that are no longer navigable.
    pub cleared_cells: usize,
}

fn distance_to_segment(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (vx, vz) = (b[0] - a[0], b[1] - a[1]);
    let len2 = vx * vx + vz * vz;
    let t = if len2 > 0.0 {
        (((p[0] - a[0]) * vx + (p[1] - a[1]) * vz) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    ((p[0] - a[0] - t * vx).powi(2) + (p[1] - a[1] - t * vz).powi(2)).sqrt()
}

/// Cells (col, row) whose centres lie within `reach_m` of the floor point `p`, clipped to the
/// grid.
fn cells_near(grid: &PlanningGrid, p: [f64; 2], reach_m: f64) -> Vec<(usize, usize)> {
    let g = grid.geometry;
    let lo_c = ((p[0] - reach_m - g.origin_xz[0]) / g.cell_m)
        .floor()
        .max(0.0) as usize;
    let lo_r = ((p[1] - reach_m - g.origin_xz[1]) / g.cell_m)
        .floor()
        .max(0.0) as usize;
    let hi_c = (((p[0] + reach_m - g.origin_xz[0]) / g.cell_m)
        .ceil()
        .max(0.0) as usize)
        .min(g.cols);
    let hi_r = (((p[1] + reach_m - g.origin_xz[1]) / g.cell_m)
        .ceil()
        .max(0.0) as usize)
        .min(g.rows);
    let mut out = Vec::new();
    for r in lo_r..hi_r {
        for c in lo_c..hi_c {
            let q = g.center_of(c, r);
            if ((q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2)).sqrt() <= reach_m {
                out.push((c, r));
            }
        }
    }
    out
}

/// Marks on `grid` what the failure of `action` with `feedback` at `pose` revealed (see the
/// module docs). Only MoveAhead failures change the grid; a failed look changes nothing.
pub fn mark_failure(
    grid: &mut PlanningGrid,
    pose: &AgentPose,
    action: Action,
    feedback: ActionFeedback,
    settings: &PlannerSettings,
) -> Marked {
    let mut marked = Marked::default();
    if action != Action::MoveAhead || feedback == ActionFeedback::Success {
        return marked;
    }
    let g = grid.geometry;
    let h = half_diagonal(g.cell_m);
    let r = settings.agent_radius_m;
    let s = settings.move_step_m;
    let p = [pose.x, pose.z];
    let f = pose.forward_xz();
    let end = [p[0] + f[0] * s, p[1] + f[1] * s];
    let own = g.cell_of(p[0], p[1]);
    match feedback {
        ActionFeedback::Obstructed => {
            // The swept region beyond the agent's disc (kept 2h clear of it so that the
            // inflation below leaves the agent's own cell).
            let inner = r + 2.0 * h;
            let mut blob: Vec<(usize, usize)> = cells_near(grid, end, r + s)
                .into_iter()
                .filter(|&(c, rr)| {
                    let q = g.center_of(c, rr);
                    let (dx, dz) = (q[0] - p[0], q[1] - p[1]);
                    (dx * dx + dz * dz).sqrt() >= inner
                        && dx * f[0] + dz * f[1] > 0.0
                        && distance_to_segment(q, p, end) <= r
                })
                .collect();
            if blob.is_empty()
                && let Some(cell) = g.cell_of(p[0] + f[0] * (r + s), p[1] + f[1] * (r + s))
            {
                blob.push(cell);
            }
            for &(c, rr) in &blob {
                if grid.get(c, rr) != GridCell::Obstacle {
                    if grid.get(c, rr) == GridCell::Navigable {
                        marked.cleared_cells += 1;
                    }
                    grid.set(c, rr, GridCell::Obstacle);
                    marked.obstacle_cells += 1;
                }
            }
            for &(c, rr) in &blob {
                for (cc, r2) in cells_near(grid, g.center_of(c, rr), r + h) {
                    if Some((cc, r2)) != own && grid.get(cc, r2) == GridCell::Navigable {
                        grid.set(cc, r2, GridCell::Unknown);
                        marked.cleared_cells += 1;
                    }
                }
            }
        }
        ActionFeedback::OutOfBounds => {
            for (c, rr) in cells_near(grid, end, 0.5 * s + h) {
                let q = g.center_of(c, rr);
                let ahead = (q[0] - p[0]) * f[0] + (q[1] - p[1]) * f[1] > 0.0;
                if ahead && Some((c, rr)) != own && grid.get(c, rr) == GridCell::Navigable {
                    grid.set(c, rr, GridCell::Unknown);
                    marked.cleared_cells += 1;
                }
            }
        }
        ActionFeedback::Success => {}
    }
    marked
}

#[cfg(test)]
mod tests {
    use super::*;

    fn layer(which: GridLayer, cells: Vec<u8>) -> Grid {
        Grid {
            layer: which,
            cols: 3,
            rows: 2,
            cell_m: 0.1,
            origin_xz: [1.0, -2.0],
            cells: GridCells::U8(cells),
        }
    }

    #[test]
    fn cells_map_obstacle_first_then_navigable_then_unknown() {
        let grids = [
            layer(GridLayer::Navigable, vec![1, 1, 0, 0, 1, 0]),
            layer(GridLayer::Obstacle, vec![0, 1, 0, 1, 0, 0]),
        ];
        let grid = planning_grid_from_mapped(&grids).ok().flatten();
        let grid = grid.expect("a grid");
        assert_eq!(grid.geometry.origin_xz, [1.0, -2.0]);
        use GridCell::*;
        assert_eq!(
            grid.cells,
            vec![Navigable, Obstacle, Unknown, Obstacle, Navigable, Unknown]
        );
        assert!(matches!(planning_grid_from_mapped(&[]), Ok(None)));
        assert!(planning_grid_from_mapped(&grids[..1]).is_err());
        let mut other = grids.clone();
        other[1].cols = 2;
        other[1].cells = GridCells::U8(vec![0; 4]);
        assert!(planning_grid_from_mapped(&other).is_err());
    }
}
