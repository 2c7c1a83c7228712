//! The affordance formula of the paper on hand-made grids, value by value.

use tpmddn_core::planning::{GridCell, GridGeometry, PlanTarget, PlanningGrid};
use tpmddn_planner::AffordanceMap;

const EPS: f32 = 1e-6;

/// One row of 12 cells of 1 m: an obstacle at col 0, navigable cols 1..=10, unknown col 11.
fn corridor() -> PlanningGrid {
    let geometry = GridGeometry {
        origin_xz: [0.0, 0.0],
        cell_m: 1.0,
        cols: 12,
        rows: 1,
    };
    let mut cells = vec![GridCell::Navigable; 12];
    cells[0] = GridCell::Obstacle;
    cells[11] = GridCell::Unknown;
    PlanningGrid::new(geometry, cells).unwrap()
}

#[test]
fn affordance_values_follow_the_papers_formula() {
    let grid = corridor();
    // Target at the centre of the obstacle's neighbour (col 1): d_tgt(k) = k - 1 for k = 1..10.
    let target = PlanTarget::point([1.5, 0.5], "Sofa");
    let tau = 1.5;
    let m = AffordanceMap::compute(&grid, &target, tau);
    // d_obs(k) = k metres; over the navigable cells d_min = 1, d_max = 10.
    assert_eq!(m.obstacle_range_m, Some((1.0, 10.0)));
    assert_eq!(m.target_range_m, Some((0.0, 9.0)));
    for k in 1..=10usize {
        assert!((m.obstacle_distance_m[k] - k as f32).abs() < EPS);
        assert!((m.target_distance_m[k] - (k as f32 - 1.0)).abs() < EPS);
        // a_obs = 0 below tau (col 1: 1 m < 1.5 m), else (d - 1) / 9.
        let a_obs = if k == 1 { 0.0 } else { (k as f32 - 1.0) / 9.0 };
        assert!(
            (m.obstacle_affordance(k) - a_obs).abs() < EPS,
            "a_obs col {k}"
        );
        // a_tgt = 1 - (d_tgt - 0) / 9.
        let a_tgt = 1.0 - (k as f32 - 1.0) / 9.0;
        assert!(
            (m.semantic_affordance(k) - a_tgt).abs() < EPS,
            "a_tgt col {k}"
        );
        // a_final = 0 where a_obs = 0, else clip(a_tgt, 0.1, 1).
        let want = if a_obs == 0.0 {
            0.0
        } else {
            a_tgt.clamp(0.1, 1.0)
        };
        assert!(
            (m.value[k] - want).abs() < EPS,
            "a_final col {k}: {}",
            m.value[k]
        );
    }
    // The nearest navigable cell has the highest semantic affordance but is too near the
    // obstacle; the farthest is clipped up to 0.1.
    assert_eq!(m.value[1], 0.0);
    assert!((m.semantic_affordance(1) - 1.0).abs() < EPS);
    assert!((m.value[10] - 0.1).abs() < EPS);
    assert!(m.semantic_affordance(10).abs() < EPS);
    // Cells that are not navigable are not among the paper's points.
    assert_eq!(m.value[0], 0.0);
    assert_eq!(m.value[11], 0.0);
    assert_eq!(m.affordable_count(), 9);
}

#[test]
fn obstacle_distance_is_exact_euclidean_in_two_dimensions() {
    // 5 x 4 cells of 0.5 m, an obstacle in the corner cell (0, 0).
    let geometry = GridGeometry {
        origin_xz: [-1.0, -1.0],
        cell_m: 0.5,
        cols: 5,
        rows: 4,
    };
    let mut grid = PlanningGrid::filled(geometry, GridCell::Navigable).unwrap();
    grid.set(0, 0, GridCell::Obstacle);
    let m = AffordanceMap::compute(&grid, &PlanTarget::point([0.0, 0.0], "x"), 0.25);
    let d = |c: usize, r: usize| m.obstacle_distance_m[geometry.index(c, r)];
    assert!((d(4, 3) - 0.5 * 5.0).abs() < EPS); // (4, 3): 5 cells
    assert!((d(1, 1) - 0.5 * 2f32.sqrt()).abs() < EPS);
    assert!((d(2, 3) - 0.5 * 13f32.sqrt()).abs() < EPS);
    assert_eq!(d(0, 0), 0.0);
}

#[test]
fn a_box_target_and_degenerate_ranges() {
    // No obstacle at all: a_obs is 1 on every navigable cell.
    let geometry = GridGeometry {
        origin_xz: [0.0, 0.0],
        cell_m: 1.0,
        cols: 4,
        rows: 1,
    };
    let grid = PlanningGrid::filled(geometry, GridCell::Navigable).unwrap();
    let mut target = PlanTarget::point([0.5, 0.5], "Bed");
    target.object_bbox = Some([0.0, 0.0, 2.0, 1.0]);
    let m = AffordanceMap::compute(&grid, &target, 0.25);
    assert_eq!(m.obstacle_range_m, None);
    assert!((0..4).all(|i| m.obstacle_affordance(i) == 1.0));
    // Distances to the box: cols 0 and 1 inside (0), col 2 at 0.5, col 3 at 1.5.
    assert_eq!(m.target_distance_m, vec![0.0, 0.0, 0.5, 1.5]);
    let want = [1.0, 1.0, 1.0 - 0.5 / 1.5, 0.1];
    for (got, want) in m.value.iter().zip(want) {
        assert!((got - want).abs() < EPS, "{got} vs {want}");
    }
    // One navigable cell: both ranges are a single value.
    let mut one = PlanningGrid::filled(geometry, GridCell::Unknown).unwrap();
    one.set(2, 0, GridCell::Navigable);
    one.set(0, 0, GridCell::Obstacle);
    let m = AffordanceMap::compute(&one, &target, 0.25);
    assert_eq!(m.value[2], 1.0);
}
