//! Point clouds: depth pixels to world points, voxel down-sampling, pruning, and the overlap
//! score between clouds through an R*-tree (rstar).
//!
//! Points are world-frame metres (x, y up, z); a pixel (col, row) at planar depth d becomes
//! `world_from_camera * Intrinsics::unproject(col, row, d)`.

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

use nalgebra::Isometry3;
use rstar::{RStarInsertionStrategy, RTree, RTreeParams};
use tpmddn_core::Frame;

/// A world-frame point, metres.
pub type P3 = [f32; 3];

/// `v.floor()` as an integer, without a libm call (the x86-64 baseline has no SSE4.1 round).
#[inline]
pub fn floor_i64(v: f64) -> i64 {
    let i = v as i64;
    if (i as f64) > v { i - 1 } else { i }
}

/// `v.floor()` as an i32, without a libm call.
#[inline]
pub fn floor_i32(v: f32) -> i32 {
    let i = v as i32;
    if (i as f32) > v { i - 1 } else { i }
}

/// Splits row-major pixel indices into (col, row) for images `width` wide without a hardware
/// division (a multiply and a shift; exact for every u32 index).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PixelDivider {
    width: u32,
    magic: u64,
    shift: u32,
}

impl PixelDivider {
    /// The divider for images `width` (> 0) pixels wide.
    pub fn new(width: u32) -> Self {
        let width = width.max(1);
        // shift = 32 + ceil(log2 width); magic = ceil(2^shift / width) < 2^33.
        let l = 32 - (width - 1).leading_zeros();
        let shift = 32 + l;
        let magic = (1u128 << shift).div_ceil(u128::from(width)) as u64;
        PixelDivider {
            width,
            magic,
            shift,
        }
    }

    /// (col, row) of pixel index `i`.
    #[inline]
    pub fn split(&self, i: u32) -> (u32, u32) {
        let row = ((u128::from(i) * u128::from(self.magic)) >> self.shift) as u32;
        (i - row * self.width, row)
    }
}

/// Per-frame unprojection: the camera-frame ray of every pixel (for depth 1) and the pose as a
/// rotation matrix and translation.
#[derive(Debug, Clone)]
pub struct Unprojector {
    /// Camera-frame x of the ray through each column at depth 1.
    col_x: Vec<f64>,
    /// Camera-frame y of the ray through each row at depth 1.
    row_y: Vec<f64>,
    divider: PixelDivider,
    /// Row-major rotation of `world_from_camera`.
    rot: [[f64; 3]; 3],
    /// Translation of `world_from_camera`, metres.
    t: [f64; 3],
}

impl Unprojector {
    /// The unprojector of `frame` (its intrinsics and `world_from_camera`).
    pub fn new(frame: &Frame) -> Self {
        let k = &frame.intrinsics;
        let col_x = (0..frame.width)
            .map(|c| (f64::from(c) + 0.5 - k.cx) / k.fx)
            .collect();
        let row_y = (0..frame.height)
            .map(|r| -(f64::from(r) + 0.5 - k.cy) / k.fy)
            .collect();
        let pose: &Isometry3<f64> = &frame.world_from_camera;
        let m = pose.rotation.to_rotation_matrix();
        let m = m.matrix();
        let rot = [
            [m[(0, 0)], m[(0, 1)], m[(0, 2)]],
            [m[(1, 0)], m[(1, 1)], m[(1, 2)]],
            [m[(2, 0)], m[(2, 1)], m[(2, 2)]],
        ];
        let tv = pose.translation.vector;
        Unprojector {
            col_x,
            row_y,
            divider: PixelDivider::new(frame.width),
            rot,
            t: [tv.x, tv.y, tv.z],
        }
    }

    /// The world point of pixel index `i` (`row * width + col`) at planar depth `depth_m`:
    /// `world_from_camera * unproject(col, row, depth_m)`.
    #[inline]
    pub fn world(&self, i: u32, depth_m: f32) -> P3 {
        let (col, row) = self.divider.split(i);
        self.world_at(col as usize, row as usize, depth_m)
    }

    /// The world point of pixel (`col`, `row`) at planar depth `depth_m`.
    #[inline]
    pub fn world_at(&self, col: usize, row: usize, depth_m: f32) -> P3 {
        let d = f64::from(depth_m);
        let c = [self.col_x[col] * d, self.row_y[row] * d, d];
        let r = &self.rot;
        [
            (r[0][0] * c[0] + r[0][1] * c[1] + r[0][2] * c[2] + self.t[0]) as f32,
            (r[1][0] * c[0] + r[1][1] * c[1] + r[1][2] * c[2] + self.t[1]) as f32,
            (r[2][0] * c[0] + r[2][1] * c[1] + r[2][2] * c[2] + self.t[2]) as f32,
        ]
    }
}

/// A fast, deterministic hasher for voxel keys (FxHash's multiply-rotate; keys are not
/// attacker-chosen in any way that matters: a bad frame only slows its own request).
#[derive(Debug, Default, Clone, Copy)]
pub struct VoxelHasher(u64);

impl Hasher for VoxelHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.write_u64(u64::from(*b));
        }
    }
    fn write_u32(&mut self, v: u32) {
        self.write_u64(u64::from(v));
    }
    fn write_i32(&mut self, v: i32) {
        self.write_u64(v as u32 as u64);
    }
    fn write_u64(&mut self, v: u64) {
        self.0 = (self.0.rotate_left(5) ^ v).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }
}

/// A hash map keyed by voxels.
pub type VoxelMap<V> = HashMap<(i32, i32, i32), V, BuildHasherDefault<VoxelHasher>>;

/// The voxel of `p` for voxels of side `1 / inv`, packed into one sortable integer (21 bits an
/// axis: ±10 km at 1 cm; farther points wrap, which only merges far-apart voxels).
#[inline]
fn voxel_key(p: &P3, inv: f32) -> u64 {
    let axis = |v: f32| (i64::from(floor_i32(v * inv)) + (1 << 20)) as u64 & 0x1f_ffff;
    (axis(p[0]) << 42) | (axis(p[1]) << 21) | axis(p[2])
}

/// Keeps one point (the centroid) per occupied voxel of side `voxel_m`, in voxel order.
pub fn voxel_downsample(points: &[P3], voxel_m: f32) -> Vec<P3> {
    if points.len() < 2 {
        return points.to_vec();
    }
    let inv = 1.0 / voxel_m;
    let mut keyed: Vec<(u64, u32)> = points
        .iter()
        .enumerate()
        .map(|(i, p)| (voxel_key(p, inv), i as u32))
        .collect();
    keyed.sort_unstable();
    let mut out = Vec::with_capacity(points.len() / 2);
    let mut k = 0;
    while k < keyed.len() {
        let key = keyed[k].0;
        let (mut sx, mut sy, mut sz, mut n) = (0.0f32, 0.0f32, 0.0f32, 0.0f32);
        while k < keyed.len() && keyed[k].0 == key {
            let p = &points[keyed[k].1 as usize];
            sx += p[0];
            sy += p[1];
            sz += p[2];
            n += 1.0;
            k += 1;
        }
        out.push([sx / n, sy / n, sz / n]);
    }
    out
}

/// Prunes outliers: points are binned in cells of side `link_m`; cells touching (26
/// neighbours) form clusters; the largest cluster is kept, plus every other cluster holding at
/// least `keep_fraction` of the points. A cloud of fewer than `min_points` points is kept
/// whole, so small objects survive.
pub fn prune(points: Vec<P3>, link_m: f32, keep_fraction: f32, min_points: usize) -> Vec<P3> {
    let n = points.len();
    if n < min_points.max(3) {
        return points;
    }
    let inv = 1.0 / link_m;
    let cell = |p: &P3| {
        (
            floor_i32(p[0] * inv),
            floor_i32(p[1] * inv),
            floor_i32(p[2] * inv),
        )
    };
    // Occupied cells, each with its index and point count.
    let mut cells: VoxelMap<u32> = VoxelMap::with_capacity_and_hasher(n, Default::default());
    let mut point_cell = Vec::with_capacity(n);
    let mut counts: Vec<usize> = Vec::new();
    for p in &points {
        let next = cells.len() as u32;
        let c = *cells.entry(cell(p)).or_insert(next);
        if c as usize == counts.len() {
            counts.push(0);
        }
        counts[c as usize] += 1;
        point_cell.push(c);
    }
    let mut parent: Vec<u32> = (0..cells.len() as u32).collect();
    fn find(parent: &mut [u32], mut i: u32) -> u32 {
        while parent[i as usize] != i {
            parent[i as usize] = parent[parent[i as usize] as usize];
            i = parent[i as usize];
        }
        i
    }
    for (&(cx, cy, cz), &a) in &cells {
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    if let Some(&b) = cells.get(&(cx + dx, cy + dy, cz + dz)) {
                        let (ra, rb) = (find(&mut parent, a), find(&mut parent, b));
                        if ra != rb {
                            parent[ra.max(rb) as usize] = ra.min(rb);
                        }
                    }
                }
            }
        }
    }
    let mut sizes = vec![0usize; cells.len()];
    let roots: Vec<u32> = (0..cells.len() as u32)
        .map(|c| find(&mut parent, c))
        .collect();
    for (c, &r) in roots.iter().enumerate() {
        sizes[r as usize] += counts[c];
    }
    let largest = sizes.iter().copied().max().unwrap_or(0);
    let keep = ((n as f32) * keep_fraction).ceil() as usize;
    points
        .into_iter()
        .zip(point_cell)
        .filter(|(_, c)| {
            let s = sizes[roots[*c as usize] as usize];
            s == largest || s >= keep
        })
        .map(|(p, _)| p)
        .collect()
}

/// An axis-aligned box around points: (min, max), metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Aabb {
    /// Smallest x, y, z.
    pub min: P3,
    /// Largest x, y, z.
    pub max: P3,
}

impl Aabb {
    /// The box of `points`; `None` when empty.
    pub fn of(points: &[P3]) -> Option<Aabb> {
        let first = points.first()?;
        let mut b = Aabb {
            min: *first,
            max: *first,
        };
        for p in points {
            for ((lo, hi), v) in b.min.iter_mut().zip(b.max.iter_mut()).zip(p) {
                *lo = lo.min(*v);
                *hi = hi.max(*v);
            }
        }
        Some(b)
    }

    /// Whether the boxes come within `margin` of each other.
    pub fn near(&self, other: &Aabb, margin: f32) -> bool {
        (0..3).all(|k| self.min[k] <= other.max[k] + margin && other.min[k] <= self.max[k] + margin)
    }
}

/// Node sizes of the clouds' R*-trees: wider nodes than rstar's default (6) make the
/// "any point within d" queries of the overlap score visit fewer levels; the trees are
/// bulk-loaded, never inserted into.
#[derive(Debug, Clone, Copy)]
pub struct CloudTreeParams;

impl RTreeParams for CloudTreeParams {
    const MIN_SIZE: usize = 6;
    const MAX_SIZE: usize = 16;
    const REINSERTION_COUNT: usize = 4;
    type DefaultInsertionStrategy = RStarInsertionStrategy;
}

/// A cloud with its spatial index, for overlap queries.
#[derive(Debug, Clone)]
pub struct IndexedCloud {
    /// The points.
    pub points: Vec<P3>,
    /// Their bounding box.
    pub aabb: Aabb,
    tree: RTree<P3, CloudTreeParams>,
}

impl IndexedCloud {
    /// Indexes `points` (non-empty); `None` when empty.
    pub fn new(points: Vec<P3>) -> Option<Self> {
        let aabb = Aabb::of(&points)?;
        let tree = RTree::bulk_load_with_params(points.clone());
        Some(IndexedCloud { points, aabb, tree })
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether the cloud is empty (never, for a constructed one).
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Marks which of `query` lie within `distance_m` of a point of this cloud.
    pub fn overlapping(&self, query: &[P3], distance_m: f32) -> Vec<bool> {
        if !self.aabb.near(
            &Aabb::of(query).unwrap_or(Aabb {
                min: [f32::MAX; 3],
                max: [f32::MIN; 3],
            }),
            distance_m,
        ) {
            return vec![false; query.len()];
        }
        let d2 = distance_m * distance_m;
        let (lo, hi) = (self.aabb.min, self.aabb.max);
        let near =
            |q: &P3| (0..3).all(|k| q[k] >= lo[k] - distance_m && q[k] <= hi[k] + distance_m);
        query
            .iter()
            .map(|q| near(q) && self.tree.locate_within_distance(*q, d2).next().is_some())
            .collect()
    }
}

/// The overlap score of the paper: how many points of `query` have a point of `reference`
/// within `distance_m`.
pub fn overlap_score(query: &[P3], reference: &IndexedCloud, distance_m: f32) -> usize {
    reference
        .overlapping(query, distance_m)
        .into_iter()
        .filter(|b| *b)
        .count()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_divider_divides_exactly() {
        for w in [1u32, 2, 3, 7, 299, 300, 301, 640, 1920, 4096, 65_535] {
            let d = PixelDivider::new(w);
            for i in (0..2_000_000u32)
                .step_by(97)
                .chain([u32::MAX, u32::MAX - 1, w * w])
            {
                assert_eq!(d.split(i), (i % w, i / w), "w {w} i {i}");
            }
        }
    }

    #[test]
    fn voxels_keep_one_point_each() {
        let pts: Vec<P3> = (0..100).map(|i| [i as f32 * 0.001, 0.0, 0.0]).collect();
        let down = voxel_downsample(&pts, 0.05);
        assert_eq!(down.len(), 2);
    }

    #[test]
    fn pruning_drops_stray_points_but_keeps_small_clouds() {
        let mut pts: Vec<P3> = (0..50).map(|i| [i as f32 * 0.01, 0.0, 0.0]).collect();
        pts.push([3.0, 0.0, 0.0]);
        let kept = prune(pts, 0.05, 0.2, 8);
        assert_eq!(kept.len(), 50);
        let small: Vec<P3> = vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]];
        assert_eq!(prune(small, 0.05, 0.2, 8).len(), 2);
    }

    #[test]
    fn overlap_counts_close_points() {
        let a = IndexedCloud::new((0..10).map(|i| [i as f32 * 0.1, 0.0, 0.0]).collect()).unwrap();
        let q: Vec<P3> = vec![[0.0, 0.01, 0.0], [0.5, 0.0, 0.02], [0.5, 1.0, 0.0]];
        assert_eq!(overlap_score(&q, &a, 0.05), 2);
    }
}
