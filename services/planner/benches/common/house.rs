//! The synthetic house of the planner's benchmarks.

use tpmddn_core::planning::{GridCell, GridGeometry, PlanningGrid};
use tpmddn_planner::edt::squared_edt;

/// A 20 m × 20 m house at 5 cm: outer walls, a 4 × 4 grid of 5 m rooms with 1 m doorways, and
/// furniture blocks in every room. Obstacle cells are the walls and furniture; navigable cells
/// are those at least 0.25 m (agent radius plus half a cell diagonal) from them.
pub fn house() -> PlanningGrid {
    let n = 400usize;
    let cell = 0.05;
    let geometry = GridGeometry {
        origin_xz: [0.0, 0.0],
        cell_m: cell,
        cols: n,
        rows: n,
    };
    let mut obstacle = vec![false; n * n];
    let fill = |obstacle: &mut [bool], c0: usize, r0: usize, c1: usize, r1: usize, v: bool| {
        for r in r0..r1.min(n) {
            for c in c0..c1.min(n) {
                obstacle[r * n + c] = v;
            }
        }
    };
    // Walls two cells thick every 5 m, the outer ones included.
    for k in 0..=4 {
        let at = (k * 100).min(n - 2);
        fill(&mut obstacle, at, 0, at + 2, n, true);
        fill(&mut obstacle, 0, at, n, at + 2, true);
    }
    // A 1 m doorway in every inner wall of every room.
    for k in 1..4 {
        for room in 0..4 {
            let (c, r) = (k * 100, room * 100 + 40);
            fill(&mut obstacle, c, r, c + 2, r + 20, false);
            let (c, r) = (room * 100 + 60, k * 100);
            fill(&mut obstacle, c, r, c + 20, r + 2, false);
        }
    }
    // A sofa and a table in every room.
    for i in 0..4 {
        for j in 0..4 {
            let (c, r) = (i * 100, j * 100);
            fill(&mut obstacle, c + 15, r + 15, c + 45, r + 30, true);
            fill(&mut obstacle, c + 60, r + 55, c + 80, r + 85, true);
        }
    }
    let sq = squared_edt(n, n, |i| obstacle[i]);
    let clear = ((0.2 + cell * std::f64::consts::FRAC_1_SQRT_2) / cell).powi(2);
    let cells = (0..n * n)
        .map(|i| {
            if obstacle[i] {
                GridCell::Obstacle
            } else if sq[i] >= clear {
                GridCell::Navigable
            } else {
                GridCell::Unknown
            }
        })
        .collect();
    PlanningGrid::new(geometry, cells).expect("grid")
}
