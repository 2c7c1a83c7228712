//! The planner's grid from the simulator's ground truth (until MASMap's grids land): built from
//! the same scene and collision world as the simulator's navigable grid
//! ([`tpmddn_simulator::nav::NavGrid`]), made conservative so that a move the planner finds safe
//! cannot collide in the simulator.
//!
//! * Navigable: a disc of the agent radius plus half a cell diagonal at the cell centre touches
//!   no obstacle (so a disc of the agent radius fits at every point of the cell, not only at its
//!   centre) and the cell's four corners are on the floor.
//! * Obstacle: a wall span or a blocking object's footprint comes within half a cell diagonal
//!   of the cell centre (it touches the cell).
//! * Unknown: the rest (outside the house, or too near an obstacle for the body).
//!
//! Objects can be hidden from the planner (`hidden`), to test the corrector against obstacles
//! the map does not know.

use tpmddn_core::planning::{GridCell, GridGeometry, PlanningGrid, half_diagonal};
use tpmddn_simulator::engine::PreparedHouse;
use tpmddn_simulator::nav::{CollisionWorld, NavGrid};

/// The ground-truth planning grid of `house` for an agent of `radius_m` metres on cells of
/// `cell_m` metres, without the objects whose instance ids are in `hidden`.
pub fn ground_truth_grid(
    house: &PreparedHouse,
    radius_m: f64,
    cell_m: f64,
    hidden: &[u32],
) -> PlanningGrid {
    let world = CollisionWorld {
        obstacles: house
            .world
            .obstacles
            .iter()
            .filter(|o| !hidden.contains(&o.instance_id))
            .cloned()
            .collect(),
    };
    let h = half_diagonal(cell_m);
    let nav = NavGrid::build(&house.scene, &world, radius_m + h, cell_m);
    let geometry = GridGeometry {
        origin_xz: nav.origin_xz,
        cell_m,
        cols: nav.cols,
        rows: nav.rows,
    };
    // Which cell corners are on the floor: (cols + 1) × (rows + 1).
    let corner_cols = nav.cols + 1;
    let mut corner_in = vec![false; corner_cols * (nav.rows + 1)];
    for r in 0..=nav.rows {
        let z = nav.origin_xz[1] + r as f64 * cell_m;
        for c in 0..=nav.cols {
            let x = nav.origin_xz[0] + c as f64 * cell_m;
            corner_in[r * corner_cols + c] = house.scene.in_bounds(x, z);
        }
    }
    let mut cells = vec![GridCell::Unknown; geometry.len()];
    for r in 0..nav.rows {
        for c in 0..nav.cols {
            let corners = [
                corner_in[r * corner_cols + c],
                corner_in[r * corner_cols + c + 1],
                corner_in[(r + 1) * corner_cols + c],
                corner_in[(r + 1) * corner_cols + c + 1],
            ];
            if nav.free[r * nav.cols + c] && corners.iter().all(|b| *b) {
                cells[r * nav.cols + c] = GridCell::Navigable;
            }
        }
    }
    for o in &world.obstacles {
        let c0 = (((o.bounds[0] - h - nav.origin_xz[0]) / cell_m)
            .floor()
            .max(0.0)) as usize;
        let r0 = (((o.bounds[1] - h - nav.origin_xz[1]) / cell_m)
            .floor()
            .max(0.0)) as usize;
        let c1 = ((((o.bounds[2] + h - nav.origin_xz[0]) / cell_m).ceil()).max(0.0) as usize)
            .min(nav.cols);
        let r1 = ((((o.bounds[3] + h - nav.origin_xz[1]) / cell_m).ceil()).max(0.0) as usize)
            .min(nav.rows);
        for r in r0..r1 {
            for c in c0..c1 {
                let [x, z] = geometry.center_of(c, r);
                if o.distance(x, z) <= h {
                    cells[r * nav.cols + c] = GridCell::Obstacle;
                }
            }
        }
    }
    PlanningGrid { geometry, cells }
}

/// Instance ids of the objects (not walls) that block the agent in `house`, sorted.
pub fn blocking_object_ids(house: &PreparedHouse) -> Vec<u32> {
    let mut ids: Vec<u32> = house
        .world
        .obstacles
        .iter()
        .map(|o| o.instance_id)
        .filter(|id| house.scene.object(*id).is_some_and(|o| !o.structural))
        .collect();
    ids.sort_unstable();
    ids.dedup();
    ids
}
