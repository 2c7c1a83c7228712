//! The affordance map of the paper (section 4.1.3, "Calculation of Affordance Map").
//!
//! For every navigable cell n (the paper's navigable points, at cell centres):
//!
//! * d_obs(n): Euclidean distance from n to the nearest obstacle cell (exact distance
//!   transform, [`crate::edt`]), metres;
//! * a_obs(n) = 0 if d_obs(n) < τ_obs, else (d_obs(n) − d_min) / (d_max − d_min), with d_min
//!   and d_max the smallest and largest d_obs over the navigable cells;
//! * d_tgt(n): distance from n to the target point set (the target's box when known, else its
//!   point), metres;
//! * a_tgt(n) = 1 − (d_tgt(n) − d'_min) / (d'_max − d'_min), with d'_min and d'_max over the
//!   navigable cells;
//! * a_final(n) = 0 if a_obs(n) = 0, else clip(a_tgt(n), 0.1, 1).
//!
//! Cells that are not navigable are not among the paper's points and get 0 everywhere.
//! Degenerate ranges, which the paper leaves open: with no obstacle cell at all, or when every
//! navigable cell has the same d_obs, a_obs is 1 on the cells at or beyond τ_obs; when every
//! navigable cell is equally far from the target, a_tgt is 1. Read literally, the formula also
//! gives a_obs = 0 (so a_final = 0) on the cells at exactly d_min when d_min ≥ τ_obs; that is
//! kept as written.

use tpmddn_core::planning::{AffordanceGrid, GridCell, GridGeometry, PlanTarget, PlanningGrid};

use crate::edt::squared_edt_into;

/// An affordance map: the final layer and the distances it was computed from, row-major over
/// the planning grid. The intermediate affordances a_obs and a_tgt are given by
/// [`AffordanceMap::obstacle_affordance`] and [`AffordanceMap::semantic_affordance`].
#[derive(Debug, Clone, PartialEq)]
pub struct AffordanceMap {
    /// The grid's shape and placement.
    pub geometry: GridGeometry,
    /// d_obs: distance from each cell centre to the nearest obstacle cell centre, metres;
    /// infinite when the grid has no obstacle cell.
    pub obstacle_distance_m: Vec<f32>,
    /// d_tgt: distance from each cell centre to the target point set, metres.
    pub target_distance_m: Vec<f32>,
    /// a_final: 0, or in [0.1, 1].
    pub value: Vec<f32>,
    /// Which cells are navigable (the paper's points n_i).
    navigable: Vec<bool>,
    /// τ_obs, metres.
    pub tau_obs_m: f64,
    /// (d_min, d_max) of d_obs over the navigable cells, metres; `None` without navigable cells
    /// or obstacles.
    pub obstacle_range_m: Option<(f64, f64)>,
    /// (d'_min, d'_max) of d_tgt over the navigable cells, metres; `None` without navigable
    /// cells.
    pub target_range_m: Option<(f64, f64)>,
}

thread_local! {
    /// The distance transform's output, reused between maps of a thread (no fresh pages).
    static SQUARED: std::cell::RefCell<Vec<f64>> = const { std::cell::RefCell::new(Vec::new()) };
}

fn obstacle_affordance(d: f64, tau: f64, range: Option<(f64, f64)>) -> f64 {
    if d < tau {
        0.0
    } else {
        match range {
            Some((lo, hi)) if hi > lo => (d - lo) / (hi - lo),
            _ => 1.0,
        }
    }
}

fn semantic_affordance(d: f64, range: Option<(f64, f64)>) -> f64 {
    match range {
        Some((lo, hi)) if hi > lo => 1.0 - (d - lo) / (hi - lo),
        _ => 1.0,
    }
}

impl AffordanceMap {
    /// The affordance map of `grid` for `target` with obstacle avoidance distance `tau_obs_m`
    /// metres.
    pub fn compute(grid: &PlanningGrid, target: &PlanTarget, tau_obs_m: f64) -> AffordanceMap {
        let g = grid.geometry;
        let n = g.len();
        let mut d_obs = vec![0.0f32; n];
        let mut d_tgt = vec![0.0f32; n];
        let navigable: Vec<bool> = grid
            .cells
            .iter()
            .map(|c| *c == GridCell::Navigable)
            .collect();
        let (mut omin, mut omax) = (f64::INFINITY, f64::NEG_INFINITY);
        let (mut tmin, mut tmax) = (f64::INFINITY, f64::NEG_INFINITY);
        SQUARED.with_borrow_mut(|sq| {
            squared_edt_into(g.cols, g.rows, |i| grid.cells[i] == GridCell::Obstacle, sq);
            for r in 0..g.rows {
                let z = g.origin_xz[1] + (r as f64 + 0.5) * g.cell_m;
                for c in 0..g.cols {
                    let i = r * g.cols + c;
                    let x = g.origin_xz[0] + (c as f64 + 0.5) * g.cell_m;
                    d_obs[i] = (sq[i].sqrt() * g.cell_m) as f32;
                    d_tgt[i] = target.distance_xz(x, z) as f32;
                    if navigable[i] {
                        let (dob, dt) = (f64::from(d_obs[i]), f64::from(d_tgt[i]));
                        if dob.is_finite() {
                            omin = omin.min(dob);
                            omax = omax.max(dob);
                        }
                        tmin = tmin.min(dt);
                        tmax = tmax.max(dt);
                    }
                }
            }
        });
        let obstacle_range_m = omin.is_finite().then_some((omin, omax));
        let target_range_m = tmin.is_finite().then_some((tmin, tmax));
        let mut value = vec![0.0f32; n];
        for i in 0..n {
            if !navigable[i] {
                continue;
            }
            let ao = obstacle_affordance(f64::from(d_obs[i]), tau_obs_m, obstacle_range_m);
            if ao != 0.0 {
                let at = semantic_affordance(f64::from(d_tgt[i]), target_range_m);
                value[i] = at.clamp(0.1, 1.0) as f32;
            }
        }
        AffordanceMap {
            geometry: g,
            obstacle_distance_m: d_obs,
            target_distance_m: d_tgt,
            value,
            navigable,
            tau_obs_m,
            obstacle_range_m,
            target_range_m,
        }
    }

    /// a_obs of the cell with row-major index `i`: 0 below τ_obs or off the navigable cells,
    /// else the normalised obstacle distance.
    pub fn obstacle_affordance(&self, i: usize) -> f32 {
        if !self.navigable.get(i).copied().unwrap_or(false) {
            return 0.0;
        }
        obstacle_affordance(
            f64::from(self.obstacle_distance_m[i]),
            self.tau_obs_m,
            self.obstacle_range_m,
        ) as f32
    }

    /// a_tgt of the cell with row-major index `i`: 0 off the navigable cells, else one minus
    /// the normalised target distance.
    pub fn semantic_affordance(&self, i: usize) -> f32 {
        if !self.navigable.get(i).copied().unwrap_or(false) {
            return 0.0;
        }
        semantic_affordance(f64::from(self.target_distance_m[i]), self.target_range_m) as f32
    }

    /// a_final at cell (`col`, `row`); 0 off the grid.
    pub fn at(&self, col: usize, row: usize) -> f32 {
        if col < self.geometry.cols && row < self.geometry.rows {
            self.value[self.geometry.index(col, row)]
        } else {
            0.0
        }
    }

    /// Number of cells with a_final > 0.
    pub fn affordable_count(&self) -> usize {
        self.value.iter().filter(|v| **v > 0.0).count()
    }

    /// The final layer alone, as the port's [`AffordanceGrid`].
    pub fn to_grid(&self) -> AffordanceGrid {
        AffordanceGrid {
            geometry: self.geometry,
            values: self.value.clone(),
        }
    }
}
