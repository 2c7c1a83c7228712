//! Collision (with parry2d) and the navigable grid with its geodesic distances.
//!
//! Floor coordinates (x, z) in metres map to parry's 2D (x, y). The agent is a disc of radius
//! `radius_m`; it collides when the disc meets a wall's blocking span or the footprint of an
//! object whose vertical extent meets the agent's body.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use parry2d::math::{Pose, Vector};
use parry2d::query::PointQuery;
use parry2d::shape::{Cuboid, Segment};

use tpmddn_core::body::{AGENT_BODY_HEIGHT_M, MIN_BLOCKING_HEIGHT_M};

use crate::scene::Scene;

#[derive(Debug, Clone)]
enum Shape {
    Segment(Segment),
    Box(Pose, Cuboid),
}

/// One obstacle on the floor plane.
#[derive(Debug, Clone)]
pub struct Obstacle {
    shape: Shape,
    /// Instance id of the wall or object.
    pub instance_id: u32,
    /// Bounding box on the floor: (min x, min z, max x, max z), metres.
    pub bounds: [f64; 4],
}

impl Obstacle {
    /// Distance in metres from the floor point (`x`, `z`) to the obstacle (0 inside it).
    pub fn distance(&self, x: f64, z: f64) -> f64 {
        let p = Vector::new(x as f32, z as f32);
        let d = match &self.shape {
            Shape::Segment(s) => s.distance_to_point(&Pose::identity(), p, true),
            Shape::Box(pose, c) => c.distance_to_point(pose, p, true),
        };
        f64::from(d)
    }
}

/// Everything the agent can bump into, and the floor it may stand on.
#[derive(Debug, Clone)]
pub struct CollisionWorld {
    /// Walls' blocking spans and blocking objects' footprints.
    pub obstacles: Vec<Obstacle>,
}

impl CollisionWorld {
    /// The obstacles of `scene` for an agent whose doors need `clearance_height_m` of headroom.
    pub fn new(scene: &Scene) -> Self {
        let mut obstacles = Vec::new();
        for w in &scene.walls {
            for (s0, s1) in w.blocking_spans(AGENT_BODY_HEIGHT_M) {
                let a = w.point_at(s0);
                let b = w.point_at(s1);
                obstacles.push(Obstacle {
                    shape: Shape::Segment(Segment::new(
                        Vector::new(a[0] as f32, a[1] as f32),
                        Vector::new(b[0] as f32, b[1] as f32),
                    )),
                    instance_id: w.instance_id,
                    bounds: [
                        a[0].min(b[0]),
                        a[1].min(b[1]),
                        a[0].max(b[0]),
                        a[1].max(b[1]),
                    ],
                });
            }
        }
        for o in scene.items() {
            if o.parent.is_some() {
                continue;
            }
            let Some(b) = scene.boxes.get(&o.id) else {
                continue;
            };
            if b.bottom_y() >= AGENT_BODY_HEIGHT_M || b.top_y() <= MIN_BLOCKING_HEIGHT_M {
                continue;
            }
            let fp = b.footprint();
            let mut bounds = [
                f64::INFINITY,
                f64::INFINITY,
                f64::NEG_INFINITY,
                f64::NEG_INFINITY,
            ];
            for p in fp {
                bounds = [
                    bounds[0].min(p[0]),
                    bounds[1].min(p[1]),
                    bounds[2].max(p[0]),
                    bounds[3].max(p[1]),
                ];
            }
            // parry's rotation is counter-clockwise from +x towards +y (= +z); Unity's yaw
            // turns +z towards +x, the other way round.
            let pose = Pose::new(
                Vector::new(b.center[0] as f32, b.center[2] as f32),
                -(b.rotation_y_deg.to_radians() as f32),
            );
            let cuboid = Cuboid::new(Vector::new(
                b.half_extents[0] as f32,
                b.half_extents[2] as f32,
            ));
            obstacles.push(Obstacle {
                shape: Shape::Box(pose, cuboid),
                instance_id: o.id,
                bounds,
            });
        }
        CollisionWorld { obstacles }
    }

    /// The first obstacle a disc of `radius_m` at (`x`, `z`) overlaps, if any.
    pub fn hit(&self, x: f64, z: f64, radius_m: f64) -> Option<&Obstacle> {
        self.obstacles.iter().find(|o| {
            x >= o.bounds[0] - radius_m
                && x <= o.bounds[2] + radius_m
                && z >= o.bounds[1] - radius_m
                && z <= o.bounds[3] + radius_m
                && o.distance(x, z) < radius_m
        })
    }

    /// The first obstacle met when a disc of `radius_m` slides in a straight line from `from` to
    /// `to` (x, z), sampled at most every quarter radius.
    pub fn hit_along(&self, from: [f64; 2], to: [f64; 2], radius_m: f64) -> Option<&Obstacle> {
        let len = ((to[0] - from[0]).powi(2) + (to[1] - from[1]).powi(2)).sqrt();
        let n = ((len / (radius_m * 0.25)).ceil() as usize).max(1);
        (1..=n).find_map(|i| {
            let t = i as f64 / n as f64;
            self.hit(
                from[0] + (to[0] - from[0]) * t,
                from[1] + (to[1] - from[1]) * t,
                radius_m,
            )
        })
    }
}

/// Cells where the agent can stand, on a regular grid over the house.
#[derive(Debug, Clone, PartialEq)]
pub struct NavGrid {
    /// World (x, z) of the corner of cell (0, 0), metres.
    pub origin_xz: [f64; 2],
    /// Cell side, metres.
    pub cell_m: f64,
    /// Cells along x.
    pub cols: usize,
    /// Cells along z.
    pub rows: usize,
    /// Row-major (row = z index), true where a disc of the agent's radius at the cell centre is
    /// on the floor and touches no obstacle.
    pub free: Vec<bool>,
}

const STRAIGHT: u32 = 1000;
const DIAGONAL: u32 = 1414;

impl NavGrid {
    /// The grid for an agent of `radius_m` over `scene`, with `cell_m` cells.
    pub fn build(scene: &Scene, world: &CollisionWorld, radius_m: f64, cell_m: f64) -> NavGrid {
        let b = scene.bounds_xz();
        let origin_xz = [b[0], b[1]];
        let cols = (((b[2] - b[0]) / cell_m).ceil() as usize).max(1);
        let rows = (((b[3] - b[1]) / cell_m).ceil() as usize).max(1);
        let mut free = vec![false; cols * rows];
        for r in 0..rows {
            let z = origin_xz[1] + (r as f64 + 0.5) * cell_m;
            for c in 0..cols {
                let x = origin_xz[0] + (c as f64 + 0.5) * cell_m;
                free[r * cols + c] = scene.in_bounds(x, z);
            }
        }
        for o in &world.obstacles {
            let c0 = (((o.bounds[0] - radius_m - origin_xz[0]) / cell_m)
                .floor()
                .max(0.0)) as usize;
            let r0 = (((o.bounds[1] - radius_m - origin_xz[1]) / cell_m)
                .floor()
                .max(0.0)) as usize;
            let c1 =
                ((((o.bounds[2] + radius_m - origin_xz[0]) / cell_m).ceil()) as usize).min(cols);
            let r1 =
                ((((o.bounds[3] + radius_m - origin_xz[1]) / cell_m).ceil()) as usize).min(rows);
            for r in r0..r1 {
                let z = origin_xz[1] + (r as f64 + 0.5) * cell_m;
                for c in c0..c1 {
                    let i = r * cols + c;
                    if free[i] {
                        let x = origin_xz[0] + (c as f64 + 0.5) * cell_m;
                        if o.distance(x, z) < radius_m {
                            free[i] = false;
                        }
                    }
                }
            }
        }
        NavGrid {
            origin_xz,
            cell_m,
            cols,
            rows,
            free,
        }
    }

    /// The cell (col, row) holding the floor point (`x`, `z`), if it is on the grid.
    pub fn cell_of(&self, x: f64, z: f64) -> Option<(usize, usize)> {
        let c = ((x - self.origin_xz[0]) / self.cell_m).floor();
        let r = ((z - self.origin_xz[1]) / self.cell_m).floor();
        if c < 0.0 || r < 0.0 || c >= self.cols as f64 || r >= self.rows as f64 {
            return None;
        }
        Some((c as usize, r as usize))
    }

    /// World (x, z) of the centre of cell (`col`, `row`), metres.
    pub fn center_of(&self, col: usize, row: usize) -> [f64; 2] {
        [
            self.origin_xz[0] + (col as f64 + 0.5) * self.cell_m,
            self.origin_xz[1] + (row as f64 + 0.5) * self.cell_m,
        ]
    }

    /// Whether cell (`col`, `row`) is free.
    pub fn is_free(&self, col: usize, row: usize) -> bool {
        col < self.cols && row < self.rows && self.free[row * self.cols + col]
    }

    /// Number of free cells.
    pub fn free_count(&self) -> usize {
        self.free.iter().filter(|f| **f).count()
    }

    /// Free floor area, square metres.
    pub fn free_area_m2(&self) -> f64 {
        self.free_count() as f64 * self.cell_m * self.cell_m
    }

    /// The free cell nearest to (`x`, `z`) within `max_dist_m`, if any.
    pub fn nearest_free(&self, x: f64, z: f64, max_dist_m: f64) -> Option<(usize, usize)> {
        let reach = (max_dist_m / self.cell_m).ceil() as i64;
        let cx = ((x - self.origin_xz[0]) / self.cell_m).floor() as i64;
        let cz = ((z - self.origin_xz[1]) / self.cell_m).floor() as i64;
        let mut best: Option<((usize, usize), f64)> = None;
        for r in (cz - reach)..=(cz + reach) {
            for c in (cx - reach)..=(cx + reach) {
                if r < 0 || c < 0 || !self.is_free(c as usize, r as usize) {
                    continue;
                }
                let p = self.center_of(c as usize, r as usize);
                let d = ((p[0] - x).powi(2) + (p[1] - z).powi(2)).sqrt();
                if d <= max_dist_m && best.is_none_or(|(_, bd)| d < bd) {
                    best = Some(((c as usize, r as usize), d));
                }
            }
        }
        best.map(|(cell, _)| cell)
    }

    fn neighbours(&self, i: usize) -> impl Iterator<Item = (usize, u32)> + '_ {
        let (c, r) = ((i % self.cols) as i64, (i / self.cols) as i64);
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
        STEPS.into_iter().filter_map(move |(dc, dr, cost)| {
            let (nc, nr) = (c + dc, r + dr);
            if nc < 0 || nr < 0 || nc >= self.cols as i64 || nr >= self.rows as i64 {
                return None;
            }
            let free = |cc: i64, rr: i64| self.free[rr as usize * self.cols + cc as usize];
            if !free(nc, nr) {
                return None;
            }
            // No corner cutting: a diagonal needs both orthogonal neighbours free.
            if dc != 0 && dr != 0 && !(free(c + dc, r) && free(c, r + dr)) {
                return None;
            }
            Some((nr as usize * self.cols + nc as usize, cost))
        })
    }

    /// Geodesic distance in metres from every free cell to the free cells nearest `from`
    /// (8-connected, octile steps); `f64::INFINITY` where unreachable. `None` when no free cell
    /// lies within 1 m of `from`.
    pub fn distance_field(&self, from_xz: [f64; 2]) -> Option<Vec<f64>> {
        let (c, r) = self.nearest_free(from_xz[0], from_xz[1], 1.0)?;
        let mut dist = vec![u32::MAX; self.free.len()];
        let start = r * self.cols + c;
        dist[start] = 0;
        let mut heap = BinaryHeap::new();
        heap.push(Reverse((0u32, start)));
        while let Some(Reverse((d, i))) = heap.pop() {
            if d > dist[i] {
                continue;
            }
            for (j, cost) in self.neighbours(i) {
                let nd = d + cost;
                if nd < dist[j] {
                    dist[j] = nd;
                    heap.push(Reverse((nd, j)));
                }
            }
        }
        let scale = self.cell_m / f64::from(STRAIGHT);
        Some(
            dist.into_iter()
                .map(|d| {
                    if d == u32::MAX {
                        f64::INFINITY
                    } else {
                        f64::from(d) * scale
                    }
                })
                .collect(),
        )
    }

    /// Geodesic distance in metres between two floor points, each snapped to the nearest free
    /// cell within 1 m (A* with the octile heuristic); `None` if no path joins them.
    pub fn geodesic_distance(&self, from_xz: [f64; 2], to_xz: [f64; 2]) -> Option<f64> {
        let (sc, sr) = self.nearest_free(from_xz[0], from_xz[1], 1.0)?;
        let (gc, gr) = self.nearest_free(to_xz[0], to_xz[1], 1.0)?;
        let goal = gr * self.cols + gc;
        let heuristic = |i: &usize| {
            let dc = (i % self.cols).abs_diff(gc) as u32;
            let dr = (i / self.cols).abs_diff(gr) as u32;
            let (lo, hi) = if dc < dr { (dc, dr) } else { (dr, dc) };
            lo * DIAGONAL + (hi - lo) * STRAIGHT
        };
        let (_, cost) = pathfinding::directed::astar::astar(
            &(sr * self.cols + sc),
            |&i| self.neighbours(i).collect::<Vec<_>>(),
            heuristic,
            |&i| i == goal,
        )?;
        Some(f64::from(cost) * self.cell_m / f64::from(STRAIGHT))
    }

    /// Connected components of free cells (8-connected as above): a label per cell, `u32::MAX`
    /// for blocked cells, and the number of components.
    pub fn components(&self) -> (Vec<u32>, u32) {
        let mut label = vec![u32::MAX; self.free.len()];
        let mut n = 0;
        let mut stack = Vec::new();
        for s in 0..self.free.len() {
            if !self.free[s] || label[s] != u32::MAX {
                continue;
            }
            label[s] = n;
            stack.push(s);
            while let Some(i) = stack.pop() {
                let next: Vec<usize> = self.neighbours(i).map(|(j, _)| j).collect();
                for j in next {
                    if label[j] == u32::MAX {
                        label[j] = n;
                        stack.push(j);
                    }
                }
            }
            n += 1;
        }
        (label, n)
    }
}
