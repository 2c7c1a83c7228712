//! The planner's grid from MASMap's grids (the mapper's `Navigable` and `Obstacle` layers),
//! so that the slow tempo plans on what the agent has seen rather than on ground truth.
//!
//! MASMap's obstacle layer is already dilated by the agent radius and its navigable layer is
//! floor that was seen outside that dilation, so the mapping is cell by cell: an obstacle cell
//! is [`GridCell::Obstacle`], a navigable cell [`GridCell::Navigable`], the rest (unseen floor,
//! outside the house) [`GridCell::Unknown`]. τ_obs then applies on top in the affordance map.

use tpmddn_core::CoreError;
use tpmddn_core::perception::{Grid, GridCells, GridLayer};
use tpmddn_core::planning::{FailureEvent, GridCell, GridGeometry, PlannerSettings, PlanningGrid};

use crate::corrector::mark_failure;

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
