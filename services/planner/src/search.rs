//! A* over the affordance map, toward the best reachable cells near the target.
//!
//! * Nodes are the navigable cells, 8-connected without cutting corners (a diagonal step needs
//!   both orthogonal neighbours navigable).
//! * A step into cell j of length ℓ (1 or √2 cells) costs `ℓ · (1 + w · (1 − a_final(j)))`,
//!   w = [`PlannerSettings::affordance_weight`]: high affordance is cheap. A navigable cell
//!   with a_final = 0 (nearer an obstacle than τ_obs) costs `ℓ · (1 + w + 4)`: crossed only
//!   where no affordable way exists (a doorway narrower than 2·τ_obs, say).
//! * Goal cells are the navigable cells with a_final > 0 within
//!   [`PlannerSettings::goal_radius_m`] of the target point set. Each joins a virtual sink at a
//!   cost of `2 · (1 − a_tgt) · (d'_max − d'_min) = 2 · (d_tgt − d'_min)`: a metre nearer the
//!   target is worth two metres of path, so the search ends at the most affordable goal cell
//!   it can reach at a fair price.
//! * The heuristic integrates the least step-cost factor over the distance still to cover to
//!   the target, plus the least goal cost; it is admissible and consistent (see
//!   `Graph::heuristic`). The reference search uses the plainer
//!   `d_tgt(n) + min_goal d_tgt − 2 · d'_min`.
//! * At most [`PlannerSettings::max_expansions`] cells are expanded; then the answer is "no
//!   path" (so planning time is bounded).
//!
//! [`plan_path`] is A* over flat arrays (costs, parents, a closed set, a binary heap, ties to
//! the deeper node). The `pathfinding` crate's A* ([`plan_path_reference`], same graph, costs
//! and heuristic) spent 14 ms on a 20 m house at 5 cm, most of it hashing nodes into its index
//! map, against a 10 ms budget for the whole plan; the tests check that both find paths of the
//! same cost.

use std::cell::Cell;
use std::cmp::Reverse;
use std::collections::BinaryHeap;

use pathfinding::directed::astar::astar;
use tpmddn_core::planning::{GridCell, NoPath, NoPathReason, PlannerSettings, PlanningGrid};

use crate::affordance::AffordanceMap;

/// Cost units per cell length.
const SCALE: f64 = 1000.0;
/// Extra step-cost factor of navigable cells with affordance 0.
pub const ZERO_AFFORDANCE_PENALTY: f64 = 4.0;
/// Weight of the goal cost (metres of path a metre nearer the target is worth).
pub const GOAL_WEIGHT: f64 = 2.0;

/// A non-negative cost in whole units, rounded up (without a libm call: the baseline x86-64
/// target has no rounding instruction, and `ceil` showed in the profile).
fn units(x: f64) -> u64 {
    let t = x as u64;
    if (t as f64) < x { t + 1 } else { t }
}

/// A path found by A*.
#[derive(Debug, Clone, PartialEq)]
pub struct GridPath {
    /// Cells (col, row) from the start to the goal.
    pub cells: Vec<(usize, usize)>,
    /// The goal cell.
    pub goal: (usize, usize),
    /// Cells expanded.
    pub expansions: u32,
    /// The path's cost in the search's units (1000 a cell length, affordance factors and the
    /// goal cost included).
    pub cost: u64,
}

/// The cell nearest to (`x`, `z`) metres that is navigable, within `max_m` metres; the cell
/// holding the point first.
pub fn nearest_navigable(
    grid: &PlanningGrid,
    x: f64,
    z: f64,
    max_m: f64,
) -> Option<(usize, usize)> {
    let g = grid.geometry;
    if let Some((c, r)) = g.cell_of(x, z)
        && grid.get(c, r) == GridCell::Navigable
    {
        return Some((c, r));
    }
    let reach = (max_m / g.cell_m).ceil() as i64 + 1;
    let cx = ((x - g.origin_xz[0]) / g.cell_m).floor() as i64;
    let cz = ((z - g.origin_xz[1]) / g.cell_m).floor() as i64;
    let mut best: Option<((usize, usize), f64)> = None;
    for r in (cz - reach).max(0)..=(cz + reach).min(g.rows as i64 - 1) {
        for c in (cx - reach).max(0)..=(cx + reach).min(g.cols as i64 - 1) {
            let (c, r) = (c as usize, r as usize);
            if grid.get(c, r) != GridCell::Navigable {
                continue;
            }
            let p = g.center_of(c, r);
            let d = ((p[0] - x).powi(2) + (p[1] - z).powi(2)).sqrt();
            if d <= max_m && best.is_none_or(|(_, bd)| d < bd) {
                best = Some(((c, r), d));
            }
        }
    }
    best.map(|(cell, _)| cell)
}

/// [`plan_path`] over the `pathfinding` crate's A*: the same graph, costs and heuristic, for
/// cross-checking the flat-array search (tests) and for the benchmark that showed it is too slow
/// here (about 330 ns an expansion against the flat search's tens).
pub fn plan_path_reference(
    grid: &PlanningGrid,
    map: &AffordanceMap,
    start: (usize, usize),
    settings: &PlannerSettings,
) -> Result<GridPath, NoPath> {
    let g = grid.geometry;
    let n = g.len();
    let sink = n as u32;
    let d0 = map.target_range_m.map_or(0.0, |(lo, _)| lo);
    let radius = settings.goal_radius_m;
    let mut goal_min = f64::INFINITY;
    let mut goals = 0usize;
    for i in 0..n {
        if map.value[i] > 0.0 && f64::from(map.target_distance_m[i]) <= radius {
            goals += 1;
            goal_min = goal_min.min(f64::from(map.target_distance_m[i]));
        }
    }
    if goals == 0 {
        return Err(NoPath {
            reason: NoPathReason::NoAffordance,
            detail: format!(
                "no navigable cell with affordance > 0 lies within {radius} m of the target"
            ),
        });
    }
    let per_m = SCALE / g.cell_m;
    let w = settings.affordance_weight;
    let factor = |j: usize| {
        let a = f64::from(map.value[j]);
        if a > 0.0 {
            1.0 + w * (1.0 - a)
        } else {
            1.0 + w + ZERO_AFFORDANCE_PENALTY
        }
    };
    let is_goal = |i: usize| map.value[i] > 0.0 && f64::from(map.target_distance_m[i]) <= radius;
    let nav = |c: i64, r: i64| {
        c >= 0
            && r >= 0
            && (c as usize) < g.cols
            && (r as usize) < g.rows
            && grid.cells[r as usize * g.cols + c as usize] == GridCell::Navigable
    };
    let expansions = Cell::new(0u32);
    let exhausted = Cell::new(false);
    let max = settings.max_expansions;
    const STEPS: [(i64, i64, f64); 8] = [
        (1, 0, 1.0),
        (-1, 0, 1.0),
        (0, 1, 1.0),
        (0, -1, 1.0),
        (1, 1, std::f64::consts::SQRT_2),
        (1, -1, std::f64::consts::SQRT_2),
        (-1, 1, std::f64::consts::SQRT_2),
        (-1, -1, std::f64::consts::SQRT_2),
    ];
    let successors = |&i: &u32| {
        let mut out = [(0u32, 0u64); 9];
        let mut k = 0;
        if i == sink {
            return out.into_iter().take(0);
        }
        let e = expansions.get() + 1;
        expansions.set(e);
        if e > max {
            exhausted.set(true);
            return out.into_iter().take(0);
        }
        let i = i as usize;
        let (c, r) = ((i % g.cols) as i64, (i / g.cols) as i64);
        for (dc, dr, len) in STEPS {
            let (nc, nr) = (c + dc, r + dr);
            if !nav(nc, nr) || (dc != 0 && dr != 0 && !(nav(c + dc, r) && nav(c, r + dr))) {
                continue;
            }
            let j = nr as usize * g.cols + nc as usize;
            out[k] = (j as u32, units(len * SCALE * factor(j)));
            k += 1;
        }
        if is_goal(i) {
            let extra = GOAL_WEIGHT * (f64::from(map.target_distance_m[i]) - d0).max(0.0);
            out[k] = (sink, units(extra * per_m));
            k += 1;
        }
        out.into_iter().take(k)
    };
    let heuristic = |&i: &u32| {
        if i == sink {
            return 0;
        }
        let h = f64::from(map.target_distance_m[i as usize]) + goal_min - 2.0 * d0;
        (h.max(0.0) * per_m * 0.999) as u64
    };
    let start_index = g.index(start.0, start.1) as u32;
    let found = astar(&start_index, successors, heuristic, |&i| i == sink);
    let expansions = expansions.get();
    match found {
        Some((nodes, cost)) => {
            let cells: Vec<(usize, usize)> = nodes
                .into_iter()
                .filter(|&i| i != sink)
                .map(|i| (i as usize % g.cols, i as usize / g.cols))
                .collect();
            let goal = *cells.last().unwrap_or(&start);
            Ok(GridPath {
                cells,
                goal,
                expansions,
                cost,
            })
        }
        None if exhausted.get() => Err(NoPath {
            reason: NoPathReason::Unreachable,
            detail: format!(
                "A* expanded its budget of {max} cells without reaching a cell near the target"
            ),
        }),
        None => Err(NoPath {
            reason: NoPathReason::Unreachable,
            detail: format!(
                "none of the {goals} affordable cells near the target is reachable from the start \
                 ({expansions} cells explored)"
            ),
        }),
    }
}

/// The graph of the search: goal cells, costs and the heuristic (see the module docs).
struct Graph<'a> {
    grid: &'a PlanningGrid,
    map: &'a AffordanceMap,
    radius: f64,
    d0: f64,
    goal_min: f64,
    per_m: f64,
    w: f64,
    /// d'_max − d'_min, metres.
    span: f64,
    /// One diagonal step, metres.
    delta: f64,
}

impl Graph<'_> {
    fn is_goal(&self, i: usize) -> bool {
        self.map.value[i] > 0.0 && f64::from(self.map.target_distance_m[i]) <= self.radius
    }

    fn factor(&self, j: usize) -> f64 {
        let a = f64::from(self.map.value[j]);
        if a > 0.0 {
            1.0 + self.w * (1.0 - a)
        } else {
            1.0 + self.w + ZERO_AFFORDANCE_PENALTY
        }
    }

    fn goal_cost(&self, i: usize) -> u64 {
        let extra = GOAL_WEIGHT * (f64::from(self.map.target_distance_m[i]) - self.d0).max(0.0);
        units(extra * self.per_m)
    }

    /// F(x) = ∫ from d'_min to x of the least step-cost factor of a cell at target distance ξ,
    /// `1 + w · min((ξ − d'_min) / (d'_max − d'_min), 0.9)`, metres.
    fn integral(&self, x: f64) -> f64 {
        let t = x - self.d0;
        if t <= 0.0 || self.span <= 0.0 {
            return t;
        }
        let u = t / self.span;
        let shape = if u <= 0.9 {
            u * u / 2.0
        } else {
            0.405 + 0.9 * (u - 0.9)
        };
        t + self.w * self.span * shape
    }

    /// A lower bound of the cost from cell `i` to the sink: a path that ends at a goal cell at
    /// target distance d_g costs at least F(d_i − δ) − F(d_g) (each metre nearer the target
    /// costs at least the factor there; δ, one diagonal step, keeps the bound consistent) plus
    /// the goal cost 2 · (d_g − d'_min), minimised over d_g in [nearest goal, goal radius].
    fn heuristic(&self, i: usize) -> u64 {
        let di = f64::from(self.map.target_distance_m[i]) - self.delta;
        let (lo, hi) = (self.goal_min, self.radius.max(self.goal_min));
        let fi = self.integral(di);
        let phi = |dg: f64| (fi - self.integral(dg)).max(0.0) + GOAL_WEIGHT * (dg - self.d0);
        // Goals at least as near as d_i − δ: no path cost is bounded, only the goal cost.
        let mut h = if di <= hi {
            GOAL_WEIGHT * (di.max(lo) - self.d0)
        } else {
            f64::INFINITY
        };
        // Goals farther in: φ is concave in d_g, so its least value is at an end.
        if di > lo {
            h = h.min(phi(lo)).min(phi(di.min(hi)));
        }
        (h.max(0.0) * self.per_m * 0.999) as u64
    }
}

/// Runs A* from `start` (a navigable cell) on `map` toward the target whose distances `map`
/// holds. "No path" answers: [`NoPathReason::NoAffordance`] when no goal cell exists,
/// [`NoPathReason::Unreachable`] when none is reached (or the budget runs out).
pub fn plan_path(
    grid: &PlanningGrid,
    map: &AffordanceMap,
    start: (usize, usize),
    settings: &PlannerSettings,
) -> Result<GridPath, NoPath> {
    let geo = grid.geometry;
    let n = geo.len();
    let radius = settings.goal_radius_m;
    let mut goal_min = f64::INFINITY;
    let mut goals = 0usize;
    for i in 0..n {
        if map.value[i] > 0.0 && f64::from(map.target_distance_m[i]) <= radius {
            goals += 1;
            goal_min = goal_min.min(f64::from(map.target_distance_m[i]));
        }
    }
    if goals == 0 {
        return Err(NoPath {
            reason: NoPathReason::NoAffordance,
            detail: format!(
                "no navigable cell with affordance > 0 lies within {radius} m of the target"
            ),
        });
    }
    let graph = Graph {
        grid,
        map,
        radius,
        d0: map.target_range_m.map_or(0.0, |(lo, _)| lo),
        goal_min,
        per_m: SCALE / geo.cell_m,
        w: settings.affordance_weight,
        span: map.target_range_m.map_or(0.0, |(lo, hi)| hi - lo),
        delta: geo.cell_m * std::f64::consts::SQRT_2,
    };
    SCRATCH.with_borrow_mut(|scratch| {
        let Scratch { g, parent, heap } = scratch;
        g.clear();
        g.resize(n + 1, u64::MAX);
        parent.clear();
        parent.resize(n + 1, u32::MAX);
        heap.clear();
        search(&graph, start, settings, goals, g, parent, heap)
    })
}

/// Buffers of the flat search, reused between searches of a thread (no fresh pages each time).
#[derive(Default)]
struct Scratch {
    g: Vec<u64>,
    parent: Vec<u32>,
    heap: BinaryHeap<Reverse<(u64, Reverse<u64>, u32)>>,
}

thread_local! {
    static SCRATCH: std::cell::RefCell<Scratch> = std::cell::RefCell::new(Scratch::default());
}

fn search(
    graph: &Graph<'_>,
    start: (usize, usize),
    settings: &PlannerSettings,
    goals: usize,
    g: &mut [u64],
    parent: &mut [u32],
    heap: &mut BinaryHeap<Reverse<(u64, Reverse<u64>, u32)>>,
) -> Result<GridPath, NoPath> {
    let geo = graph.grid.geometry;
    let n = geo.len();
    let sink = n;
    let cols = geo.cols as i64;
    let rows = geo.rows as i64;
    let nav = |c: i64, r: i64| {
        c >= 0
            && r >= 0
            && c < cols
            && r < rows
            && graph.grid.cells[(r * cols + c) as usize] == GridCell::Navigable
    };
    let s = geo.index(start.0, start.1);
    g[s] = 0;
    // Min-heap on f, ties to the larger g (the deeper node).
    heap.push(Reverse((graph.heuristic(s), Reverse(0u64), s as u32)));
    let straight = SCALE;
    let diagonal = SCALE * std::f64::consts::SQRT_2;
    let mut expansions = 0u32;
    let mut exhausted = false;
    let mut reached = false;
    while let Some(Reverse((_, Reverse(gi), i))) = heap.pop() {
        let i = i as usize;
        // Lazy deletion: an entry whose cost was improved since is stale. With a consistent
        // heuristic a node popped at its cost is final.
        if gi > g[i] {
            continue;
        }
        if i == sink {
            reached = true;
            break;
        }
        expansions += 1;
        if expansions > settings.max_expansions {
            exhausted = true;
            break;
        }
        let (c, r) = ((i % geo.cols) as i64, (i / geo.cols) as i64);
        let mut relax = |j: usize, cost: u64, heap: &mut BinaryHeap<_>| {
            let nj = gi + cost;
            if nj < g[j] {
                g[j] = nj;
                parent[j] = i as u32;
                let h = if j == sink { 0 } else { graph.heuristic(j) };
                heap.push(Reverse((nj + h, Reverse(nj), j as u32)));
            }
        };
        let east = nav(c + 1, r);
        let west = nav(c - 1, r);
        let north = nav(c, r + 1);
        let south = nav(c, r - 1);
        for (ok, dc, dr, len) in [
            (east, 1, 0, straight),
            (west, -1, 0, straight),
            (north, 0, 1, straight),
            (south, 0, -1, straight),
            (east && north && nav(c + 1, r + 1), 1, 1, diagonal),
            (east && south && nav(c + 1, r - 1), 1, -1, diagonal),
            (west && north && nav(c - 1, r + 1), -1, 1, diagonal),
            (west && south && nav(c - 1, r - 1), -1, -1, diagonal),
        ] {
            if ok {
                let j = ((r + dr) * cols + (c + dc)) as usize;
                relax(j, units(len * graph.factor(j)), heap);
            }
        }
        if graph.is_goal(i) {
            relax(sink, graph.goal_cost(i), heap);
        }
    }
    if !reached {
        return Err(if exhausted {
            NoPath {
                reason: NoPathReason::Unreachable,
                detail: format!(
                    "A* expanded its budget of {} cells without reaching a cell near the target",
                    settings.max_expansions
                ),
            }
        } else {
            NoPath {
                reason: NoPathReason::Unreachable,
                detail: format!(
                    "none of the {goals} affordable cells near the target is reachable from the \
                     start ({expansions} cells explored)"
                ),
            }
        });
    }
    let mut cells = Vec::new();
    let mut k = parent[sink];
    while k != u32::MAX {
        let i = k as usize;
        cells.push((i % geo.cols, i / geo.cols));
        k = parent[i];
    }
    cells.reverse();
    let goal = *cells.last().unwrap_or(&start);
    Ok(GridPath {
        cells,
        goal,
        expansions,
        cost: g[sink],
    })
}
