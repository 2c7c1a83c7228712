//! Ground-truth goal geometry: object footprints, the success test and geodesic distances to a
//! subtask's goal region on the simulator's navigable grid.
//!
//! Floor plane x–z, metres. An object's *footprint* is its world axis-aligned bounding box
//! projected on the floor (`SceneObject::center` ± `aabb_size / 2` in x and z). The distance
//! from the agent to an object is the 2D distance from the agent's centre to that rectangle
//! (0 inside it). A subtask's *goal region* is the set of navigable grid cells whose centre
//! lies within ε_dis of the footprint of one of its satisfying objects.

use std::cmp::Reverse;
use std::collections::{BTreeSet, BinaryHeap};
use std::sync::Arc;

use tpmddn_core::scene::SceneObject;
use tpmddn_simulator::engine::PreparedHouse;
use tpmddn_simulator::nav::NavGrid;

/// An object's footprint on the floor: an axis-aligned rectangle, metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Footprint {
    /// Smallest x, metres.
    pub min_x: f64,
    /// Smallest z, metres.
    pub min_z: f64,
    /// Largest x, metres.
    pub max_x: f64,
    /// Largest z, metres.
    pub max_z: f64,
}

impl Footprint {
    /// The footprint of `object`'s world bounding box.
    pub fn of(object: &SceneObject) -> Self {
        let [cx, _, cz] = object.center;
        let [sx, _, sz] = object.aabb_size;
        Footprint {
            min_x: cx - sx / 2.0,
            min_z: cz - sz / 2.0,
            max_x: cx + sx / 2.0,
            max_z: cz + sz / 2.0,
        }
    }

    /// A footprint from its corners (x0, z0) and (x1, z1), metres.
    pub fn from_corners(x0: f64, z0: f64, x1: f64, z1: f64) -> Self {
        Footprint {
            min_x: x0.min(x1),
            min_z: z0.min(z1),
            max_x: x0.max(x1),
            max_z: z0.max(z1),
        }
    }

    /// 2D distance in metres from the floor point (`x`, `z`) to the rectangle; 0 inside.
    pub fn distance(&self, x: f64, z: f64) -> f64 {
        let dx = (self.min_x - x).max(0.0).max(x - self.max_x);
        let dz = (self.min_z - z).max(0.0).max(z - self.max_z);
        (dx * dx + dz * dz).sqrt()
    }
}

/// One object that satisfies a subtask, with its footprint.
#[derive(Debug, Clone, PartialEq)]
pub struct GoalObject {
    /// Instance id.
    pub id: u32,
    /// The object's id in the house (`Sofa|2|3`).
    pub name: String,
    /// Its footprint.
    pub footprint: Footprint,
}

/// What satisfies one subtask.
#[derive(Debug, Clone, PartialEq)]
pub struct SubtaskGoal {
    /// The subtask text.
    pub text: String,
    /// The satisfying objects present in the house.
    pub objects: Vec<GoalObject>,
}

impl SubtaskGoal {
    /// The nearest satisfying object to (`x`, `z`) and its footprint distance, metres.
    pub fn nearest(&self, x: f64, z: f64) -> Option<(&GoalObject, f64)> {
        self.objects
            .iter()
            .map(|o| (o, o.footprint.distance(x, z)))
            .min_by(|a, b| a.1.total_cmp(&b.1))
    }

    /// Whether an agent centred at (`x`, `z`) is within `eps_m` of a satisfying object.
    pub fn reached(&self, x: f64, z: f64, eps_m: f64) -> bool {
        self.nearest(x, z).is_some_and(|(_, d)| d <= eps_m)
    }
}

/// Geodesic distances to goal regions, for the path-length measures.
pub trait GoalDistance: Send + Sync {
    /// Geodesic distance in metres from the floor point `from_xz` to the goal region of
    /// subtask `subtask` (0 when the point itself is within ε_dis of a satisfying object);
    /// `None` when the region cannot be reached.
    fn to_goal(&self, subtask: usize, from_xz: [f64; 2]) -> Option<f64>;
}

const STRAIGHT: u32 = 1000;
const DIAGONAL: u32 = 1414;

/// Distances on a navigable grid from every free cell to a goal region (multi-source
/// Dijkstra; 8-connected with octile steps and no corner cutting, as `NavGrid`).
#[derive(Debug, Clone, PartialEq)]
pub struct GoalField {
    /// Per cell (row-major like `NavGrid::free`), metres; `f64::INFINITY` when unreachable
    /// or blocked.
    pub distance_m: Vec<f64>,
    /// The region's cells, as indices into the grid.
    pub region: Vec<usize>,
}

impl GoalField {
    /// The field of the region of free cells whose centre lies within `eps_m` of one of
    /// `footprints`.
    pub fn new(grid: &NavGrid, footprints: &[Footprint], eps_m: f64) -> Self {
        Self::from_region(grid, goal_region(grid, footprints, eps_m))
    }

    /// The field of the region made of the free cells `region` (indices into the grid).
    pub fn from_region(grid: &NavGrid, region: Vec<usize>) -> Self {
        let mut dist = vec![u32::MAX; grid.free.len()];
        let mut heap = BinaryHeap::new();
        for &i in &region {
            dist[i] = 0;
            heap.push(Reverse((0u32, i)));
        }
        while let Some(Reverse((d, i))) = heap.pop() {
            if d > dist[i] {
                continue;
            }
            for (j, cost) in neighbours(grid, i) {
                let nd = d + cost;
                if nd < dist[j] {
                    dist[j] = nd;
                    heap.push(Reverse((nd, j)));
                }
            }
        }
        let scale = grid.cell_m / f64::from(STRAIGHT);
        GoalField {
            distance_m: dist
                .into_iter()
                .map(|d| {
                    if d == u32::MAX {
                        f64::INFINITY
                    } else {
                        f64::from(d) * scale
                    }
                })
                .collect(),
            region,
        }
    }

    /// Geodesic distance in metres from the floor point (`x`, `z`), snapped to the nearest
    /// free cell within 1 m; `None` when no free cell is that near or the region is
    /// unreachable from it.
    pub fn at(&self, grid: &NavGrid, x: f64, z: f64) -> Option<f64> {
        let (c, r) = grid.nearest_free(x, z, 1.0)?;
        let d = self.distance_m[r * grid.cols + c];
        d.is_finite().then_some(d)
    }
}

/// The free cells of `grid` (indices, ascending) whose centre lies within `eps_m` of one of
/// `footprints`: the goal region.
pub fn goal_region(grid: &NavGrid, footprints: &[Footprint], eps_m: f64) -> Vec<usize> {
    let mut region = BTreeSet::new();
    let cell = grid.cell_m;
    let [ox, oz] = grid.origin_xz;
    for f in footprints {
        let c0 = ((f.min_x - eps_m - ox) / cell).floor().max(0.0) as usize;
        let r0 = ((f.min_z - eps_m - oz) / cell).floor().max(0.0) as usize;
        let c1 = (((f.max_x + eps_m - ox) / cell).ceil().max(0.0) as usize).min(grid.cols);
        let r1 = (((f.max_z + eps_m - oz) / cell).ceil().max(0.0) as usize).min(grid.rows);
        for r in r0..r1 {
            for c in c0..c1 {
                if !grid.is_free(c, r) {
                    continue;
                }
                let [x, z] = grid.center_of(c, r);
                if f.distance(x, z) <= eps_m {
                    region.insert(r * grid.cols + c);
                }
            }
        }
    }
    region.into_iter().collect()
}

fn neighbours(grid: &NavGrid, i: usize) -> impl Iterator<Item = (usize, u32)> + '_ {
    let (c, r) = ((i % grid.cols) as i64, (i / grid.cols) as i64);
    const STEPS: [(i64, i64, u32); 8] = [
        (1, 0, STRAIGHT),
        (-1, 0, STRAIGHT),
        (0, 1, STRAIGHT),
        (0, -1, STRAIGHT),
        (1, 1, DIAGONAL),
        (1, -1, DIAGONAL),
        (-1, 1, DIAGONAL),
        (-1, -1, DIAGONAL),
    ];
    let free = move |cc: i64, rr: i64| {
        cc >= 0
            && rr >= 0
            && cc < grid.cols as i64
            && rr < grid.rows as i64
            && grid.free[rr as usize * grid.cols + cc as usize]
    };
    STEPS.into_iter().filter_map(move |(dc, dr, cost)| {
        let (nc, nr) = (c + dc, r + dr);
        if !free(nc, nr) {
            return None;
        }
        if dc != 0 && dr != 0 && !(free(c + dc, r) && free(c, r + dr)) {
            return None;
        }
        Some((nr as usize * grid.cols + nc as usize, cost))
    })
}

/// [`GoalDistance`] on a navigable grid: one [`GoalField`] per subtask.
pub struct GridGoalDistance {
    house: Arc<PreparedHouse>,
    goals: Vec<SubtaskGoal>,
    fields: Vec<GoalField>,
    eps_m: f64,
}

impl GridGoalDistance {
    /// Fields for `goals` on the navigable grid of `house` with success distance `eps_m`.
    pub fn new(house: Arc<PreparedHouse>, goals: Vec<SubtaskGoal>, eps_m: f64) -> Self {
        let fields = goals
            .iter()
            .map(|g| {
                let fps: Vec<Footprint> = g.objects.iter().map(|o| o.footprint).collect();
                GoalField::new(&house.grid, &fps, eps_m)
            })
            .collect();
        GridGoalDistance {
            house,
            goals,
            fields,
            eps_m,
        }
    }
}

impl GoalDistance for GridGoalDistance {
    fn to_goal(&self, subtask: usize, from_xz: [f64; 2]) -> Option<f64> {
        let goal = self.goals.get(subtask)?;
        if goal.reached(from_xz[0], from_xz[1], self.eps_m) {
            return Some(0.0);
        }
        self.fields
            .get(subtask)?
            .at(&self.house.grid, from_xz[0], from_xz[1])
    }
}
