//! Navigable and obstacle grids from point heights (paper §4.1.3, affordance-map paragraph):
//! depth points are classed by their height above the floor (world y = 0) into floor points
//! (y ≤ `floor_max_height_m`) and obstacle points (up to `obstacle_max_height_m`; higher points,
//! ceilings and hanging lamps, are ignored), projected onto a floor grid, and the obstacle
//! cells dilated by the agent radius.
//!
//! The memory bank keeps two count layers per episode, [`FLOOR_HITS`] and [`OBSTACLE_HITS`]
//! (one saturating byte a cell, on a grid whose cell centres lie on multiples of the cell size,
//! growing as the agent sees more); the wire grids are derived from them when asked for. The
//! frame's origin, where an agent sensing its start frame starts, is thus a cell's centre.

use tpmddn_core::memory::{MapLayer, ObjectMemoryEntry};
use tpmddn_core::perception::{Grid, GridCells, GridLayer, MappingSettings};
use tpmddn_core::{CoreError, Frame};

use crate::cloud::{Unprojector, floor_i64};

/// Layer name of the floor-point counts.
pub const FLOOR_HITS: &str = "floor_hits";
/// Layer name of the obstacle-point counts.
pub const OBSTACLE_HITS: &str = "obstacle_hits";
/// Depth beyond which points are not used for grids, metres (far depth is noisy).
pub const MAX_GRID_DEPTH_M: f32 = 10.0;
/// Every `PIXEL_STRIDE`-th pixel along rows and columns feeds the grids.
pub const PIXEL_STRIDE: u32 = 2;
/// Largest grid kept, cells (a 200 m × 200 m area at 0.1 m).
pub const MAX_CELLS: u64 = 4_000_000;
/// Obstacle points a cell needs to count as an obstacle.
pub const OBSTACLE_MIN_HITS: u8 = 1;
/// Obstacle counts are kept on cells this many times finer than the grid (so that dilation by
/// the agent radius measures from where the obstacle points are, to half a grid cell).
pub const OBSTACLE_SUBDIVISION: u32 = 2;
/// Half a cell, in cells: cell `c` covers x in [(c − ½)·cell_m, (c + ½)·cell_m).
const HALF_CELL: f64 = 0.5;
// Fine obstacle cells then start on multiples of the fine size too (an even subdivision).
const _: () = assert!(OBSTACLE_SUBDIVISION.is_multiple_of(2));

/// The geometry of an episode's grids: cell size, and cell centres on multiples of it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridGeometry {
    /// Side of a cell, metres.
    pub cell_m: f64,
    /// Column of cell 0 in units of cells from x = 0 (its centre is at `col0 · cell_m`).
    pub col0: i64,
    /// Row of cell 0 in units of cells from z = 0 (its centre is at `row0 · cell_m`).
    pub row0: i64,
    /// Cells along +x.
    pub cols: u32,
    /// Cells along +z.
    pub rows: u32,
}

impl GridGeometry {
    /// (x, z) of the min corner of cell (0, 0), half a cell below its centre.
    pub fn origin_xz(&self) -> [f64; 2] {
        [
            (self.col0 as f64 - HALF_CELL) * self.cell_m,
            (self.row0 as f64 - HALF_CELL) * self.cell_m,
        ]
    }
}

/// The count layers of an episode.
#[derive(Debug, Clone, PartialEq)]
pub struct CountGrids {
    /// Geometry.
    pub geometry: GridGeometry,
    /// Floor points a cell (saturating), row-major.
    pub floor: Vec<u8>,
    /// Obstacle points a fine cell (saturating), row-major on the grid subdivided by
    /// [`OBSTACLE_SUBDIVISION`] (`cols · SUB` columns).
    pub obstacle: Vec<u8>,
}

/// Floor and obstacle points of some frames projected to the floor plane, before binning.
#[derive(Debug, Clone, Default)]
pub struct ProjectedPoints {
    /// Floor points (x, z).
    pub floor: Vec<[f32; 2]>,
    /// Obstacle points (x, z).
    pub obstacle: Vec<[f32; 2]>,
}

/// Projects the depth of `frames` into floor and obstacle points by height.
pub fn project(
    frames: &[Frame],
    unprojectors: &[Unprojector],
    s: &MappingSettings,
) -> ProjectedPoints {
    let (fmax, omax) = (s.floor_max_height_m as f32, s.obstacle_max_height_m as f32);
    let stride = PIXEL_STRIDE as usize;
    let sampled: usize = frames
        .iter()
        .map(|f| (f.width as usize).div_ceil(stride) * (f.height as usize).div_ceil(stride))
        .sum();
    // Most sampled pixels are floor or obstacle points: one allocation each.
    let mut out = ProjectedPoints {
        floor: Vec::with_capacity(sampled / 2),
        obstacle: Vec::with_capacity(sampled / 2),
    };
    for (frame, u) in frames.iter().zip(unprojectors) {
        let w = frame.width as usize;
        if w == 0 {
            continue;
        }
        for (row, depths) in frame.depth_m.chunks_exact(w).enumerate().step_by(stride) {
            for (col, &d) in depths.iter().enumerate().step_by(stride) {
                if d <= 0.0 || d > MAX_GRID_DEPTH_M {
                    continue;
                }
                let p = u.world_at(col, row, d);
                if p[1] <= fmax {
                    out.floor.push([p[0], p[2]]);
                } else if p[1] <= omax {
                    out.obstacle.push([p[0], p[2]]);
                }
            }
        }
    }
    out
}

/// Widens `lo` / `hi` (x, z) to the extremes of `points` (finite), in lanes of four points that
/// the compiler vectorises.
fn bounds(points: &[[f32; 2]], lo: &mut [f32; 2], hi: &mut [f32; 2]) {
    let flat = points.as_flattened();
    let (mut l, mut h) = ([f32::INFINITY; 8], [f32::NEG_INFINITY; 8]);
    let mut chunks = flat.chunks_exact(8);
    for c in chunks.by_ref() {
        for k in 0..8 {
            l[k] = if c[k] < l[k] { c[k] } else { l[k] };
            h[k] = if c[k] > h[k] { c[k] } else { h[k] };
        }
    }
    // Chunks start at even offsets: even lanes are x, odd lanes z.
    for (k, &v) in chunks.remainder().iter().enumerate() {
        l[k] = if v < l[k] { v } else { l[k] };
        h[k] = if v > h[k] { v } else { h[k] };
    }
    for k in 0..8 {
        lo[k % 2] = lo[k % 2].min(l[k]);
        hi[k % 2] = hi[k % 2].max(h[k]);
    }
}

/// The stored count layers of an episode, if it has any (both must be present and agree).
pub fn from_layers(layers: &[MapLayer]) -> Result<Option<CountGrids>, CoreError> {
    let find = |name: &str| layers.iter().find(|l| l.name == name);
    let (Some(f), Some(o)) = (find(FLOOR_HITS), find(OBSTACLE_HITS)) else {
        return Ok(None);
    };
    let sub = OBSTACLE_SUBDIVISION;
    if (f.cols * sub, f.rows * sub, f.origin_xz) != (o.cols, o.rows, o.origin_xz)
        || (f.cell_m / f64::from(sub) - o.cell_m).abs() > 1e-12
        || f.cell_bytes != 1
        || o.cell_bytes != 1
    {
        return Err(CoreError::internal(
            "stored floor and obstacle layers disagree in geometry",
        ));
    }
    let geometry = GridGeometry {
        cell_m: f.cell_m,
        col0: (f.origin_xz[0] / f.cell_m + HALF_CELL).round() as i64,
        row0: (f.origin_xz[1] / f.cell_m + HALF_CELL).round() as i64,
        cols: f.cols,
        rows: f.rows,
    };
    Ok(Some(CountGrids {
        geometry,
        floor: f.data.clone(),
        obstacle: o.data.clone(),
    }))
}

impl CountGrids {
    /// The two layers to store.
    pub fn to_layers(&self) -> Vec<MapLayer> {
        let g = &self.geometry;
        let sub = OBSTACLE_SUBDIVISION;
        let layer = |name: &str, data: &Vec<u8>, k: u32| MapLayer {
            name: name.to_string(),
            cols: g.cols * k,
            rows: g.rows * k,
            cell_m: g.cell_m / f64::from(k),
            origin_xz: g.origin_xz(),
            cell_bytes: 1,
            data: data.clone(),
        };
        vec![
            layer(FLOOR_HITS, &self.floor, 1),
            layer(OBSTACLE_HITS, &self.obstacle, sub),
        ]
    }

    /// `existing` (or nothing) with `points` added, on a grid grown to cover them; the cell
    /// size is the existing grid's, else `cell_m`.
    pub fn accumulate(
        existing: Option<&CountGrids>,
        points: &ProjectedPoints,
        cell_m: f64,
    ) -> Result<CountGrids, CoreError> {
        let cell_m = existing.map(|e| e.geometry.cell_m).unwrap_or(cell_m);
        let inv = 1.0 / cell_m;
        let (mut c0, mut r0, mut c1, mut r1) = (i64::MAX, i64::MAX, i64::MIN, i64::MIN);
        if let Some(e) = existing {
            let g = e.geometry;
            c0 = g.col0;
            r0 = g.row0;
            c1 = g.col0 + i64::from(g.cols);
            r1 = g.row0 + i64::from(g.rows);
        }
        // The cells of the extreme coordinates bound every point's cell (`floor(v · inv + ½)`
        // is monotone in v): one vectorisable min/max pass instead of a floor a point.
        let (mut lo, mut hi) = ([f32::INFINITY; 2], [f32::NEG_INFINITY; 2]);
        bounds(&points.floor, &mut lo, &mut hi);
        bounds(&points.obstacle, &mut lo, &mut hi);
        if lo[0] <= hi[0] && lo[1] <= hi[1] {
            c0 = c0.min(floor_i64(f64::from(lo[0]) * inv + HALF_CELL));
            r0 = r0.min(floor_i64(f64::from(lo[1]) * inv + HALF_CELL));
            c1 = c1.max(floor_i64(f64::from(hi[0]) * inv + HALF_CELL) + 1);
            r1 = r1.max(floor_i64(f64::from(hi[1]) * inv + HALF_CELL) + 1);
        }
        if c0 == i64::MAX {
            return Ok(existing.cloned().unwrap_or(CountGrids {
                geometry: GridGeometry {
                    cell_m,
                    col0: 0,
                    row0: 0,
                    cols: 0,
                    rows: 0,
                },
                floor: Vec::new(),
                obstacle: Vec::new(),
            }));
        }
        let (cols, rows) = ((c1 - c0) as u64, (r1 - r0) as u64);
        if cols * rows > MAX_CELLS {
            return Err(CoreError::invalid_argument(format!(
                "the frames' points span {:.0} m × {:.0} m, more than the mapper keeps \
                 ({MAX_CELLS} cells of {cell_m} m); check world_from_camera",
                cols as f64 * cell_m,
                rows as f64 * cell_m
            )));
        }
        let geometry = GridGeometry {
            cell_m,
            col0: c0,
            row0: r0,
            cols: cols as u32,
            rows: rows as u32,
        };
        let n = (cols * rows) as usize;
        let sub = OBSTACLE_SUBDIVISION as usize;
        let fine_cols = cols as usize * sub;
        let mut out = CountGrids {
            geometry,
            floor: vec![0; n],
            obstacle: vec![0; n * sub * sub],
        };
        if let Some(e) = existing {
            let g = e.geometry;
            let (dc, dr) = ((g.col0 - c0) as usize, (g.row0 - r0) as usize);
            let w = g.cols as usize;
            for r in 0..g.rows as usize {
                let (src, dst) = (r * w, (r + dr) * cols as usize + dc);
                out.floor[dst..dst + w].copy_from_slice(&e.floor[src..src + w]);
            }
            let fw = w * sub;
            for r in 0..g.rows as usize * sub {
                let (src, dst) = (r * fw, (r + dr * sub) * fine_cols + dc * sub);
                out.obstacle[dst..dst + fw].copy_from_slice(&e.obstacle[src..src + fw]);
            }
        }
        // Cell c of k-times finer cells covers [(c − ½k)·cell_m / k, …): the coarse cell's
        // corner, ½k a whole number (k is 1 or the even subdivision).
        let index = |p: &[f32; 2], k: i64, width: usize| {
            let half = HALF_CELL * k as f64;
            let c = floor_i64(f64::from(p[0]) * inv * k as f64 + half) - c0 * k;
            let r = floor_i64(f64::from(p[1]) * inv * k as f64 + half) - r0 * k;
            (r.max(0) as usize * width + c.max(0) as usize)
                .min(width * rows as usize * k as usize - 1)
        };
        for p in &points.floor {
            let i = index(p, 1, cols as usize);
            out.floor[i] = out.floor[i].saturating_add(1);
        }
        for p in &points.obstacle {
            let i = index(p, sub as i64, fine_cols);
            out.obstacle[i] = out.obstacle[i].saturating_add(1);
        }
        Ok(out)
    }

    /// The wire grids for `layers` (every mapped layer when empty), with `objects` for the
    /// semantic layer and obstacles dilated by `dilation_m`.
    pub fn grids(
        &self,
        layers: &[GridLayer],
        objects: &[ObjectMemoryEntry],
        dilation_m: f64,
    ) -> Vec<Grid> {
        let g = self.geometry;
        let (cols, rows) = (g.cols as usize, g.rows as usize);
        let raw: Vec<bool> = self
            .obstacle
            .iter()
            .map(|&h| h >= OBSTACLE_MIN_HITS)
            .collect();
        let dilated = dilate(&raw, cols, rows, dilation_m / g.cell_m);
        let sub = OBSTACLE_SUBDIVISION as usize;
        let seen_obstacle: Vec<bool> = (0..cols * rows)
            .map(|i| {
                let (c, r) = (i % cols, i / cols);
                (0..sub).any(|dr| {
                    (0..sub).any(|dc| self.obstacle[(r * sub + dr) * cols * sub + c * sub + dc] > 0)
                })
            })
            .collect();
        let wanted: &[GridLayer] = if layers.is_empty() {
            &GridLayer::MAPPED
        } else {
            layers
        };
        let grid = |layer, cells| Grid {
            layer,
            cols: g.cols,
            rows: g.rows,
            cell_m: g.cell_m,
            origin_xz: g.origin_xz(),
            cells,
        };
        wanted
            .iter()
            .map(|&layer| match layer {
                GridLayer::Obstacle => grid(
                    layer,
                    GridCells::U8(dilated.iter().map(|&b| u8::from(b)).collect()),
                ),
                GridLayer::Navigable => grid(
                    layer,
                    GridCells::U8(
                        self.floor
                            .iter()
                            .zip(&dilated)
                            .map(|(&f, &o)| u8::from(f > 0 && !o))
                            .collect(),
                    ),
                ),
                GridLayer::Explored => grid(
                    layer,
                    GridCells::U8(
                        self.floor
                            .iter()
                            .zip(&seen_obstacle)
                            .map(|(&f, &o)| u8::from(f > 0 || o))
                            .collect(),
                    ),
                ),
                GridLayer::Semantic | GridLayer::Affordance => {
                    grid(GridLayer::Semantic, GridCells::U32(semantic(&g, objects)))
                }
            })
            .collect()
    }
}

/// The grid cells (`cols` × `rows`) whose centre lies within `radius_cells` (in grid cells) of
/// the centre of a set fine cell of `raw` (the grid subdivided by [`OBSTACLE_SUBDIVISION`]).
fn dilate(raw: &[bool], cols: usize, rows: usize, radius_cells: f64) -> Vec<bool> {
    let sub = OBSTACLE_SUBDIVISION as i64;
    let k = sub as f64;
    // Offsets (in grid cells) from the grid cell holding a fine cell, for each position of the
    // fine cell inside it, of the grid cells within reach.
    let reach = radius_cells.ceil() as i64 + 1;
    let offsets: Vec<Vec<(i64, i64)>> = (0..sub * sub)
        .map(|q| {
            let (fx, fz) = ((q % sub) as f64, (q / sub) as f64);
            // Fine-cell centre within its grid cell, in grid cells from the cell's min corner.
            let (px, pz) = ((fx + 0.5) / k, (fz + 0.5) / k);
            let mut v = Vec::new();
            for dr in -reach..=reach {
                for dc in -reach..=reach {
                    let (cx, cz) = (dc as f64 + 0.5, dr as f64 + 0.5);
                    if ((cx - px).powi(2) + (cz - pz).powi(2)).sqrt() < radius_cells + 1e-9 {
                        v.push((dc, dr));
                    }
                }
            }
            v
        })
        .collect();
    let fine_cols = cols * sub as usize;
    let mut out = vec![false; cols * rows];
    for (i, &set) in raw.iter().enumerate() {
        if !set {
            continue;
        }
        let (fc, fr) = ((i % fine_cols) as i64, (i / fine_cols) as i64);
        let (c, r) = (fc / sub, fr / sub);
        let q = ((fr % sub) * sub + fc % sub) as usize;
        out[r as usize * cols + c as usize] = true;
        for &(dc, dr) in &offsets[q] {
            let (cc, rr) = (c + dc, r + dr);
            if cc >= 0 && rr >= 0 && (cc as usize) < cols && (rr as usize) < rows {
                out[rr as usize * cols + cc as usize] = true;
            }
        }
    }
    out
}

/// The semantic layer: each cell the id of the smallest object box covering its centre.
fn semantic(g: &GridGeometry, objects: &[ObjectMemoryEntry]) -> Vec<u32> {
    let (cols, rows) = (g.cols as usize, g.rows as usize);
    let mut ids = vec![0u32; cols * rows];
    let mut area = vec![f64::INFINITY; cols * rows];
    let origin = g.origin_xz();
    for o in objects {
        let b = o.bbox_xz;
        let a = o.bbox_area_m2();
        let c0 = (((b[0] - origin[0]) / g.cell_m - 0.5).ceil().max(0.0)) as usize;
        let r0 = (((b[1] - origin[1]) / g.cell_m - 0.5).ceil().max(0.0)) as usize;
        let c1 =
            ((((b[2] - origin[0]) / g.cell_m - 0.5).floor() + 1.0).max(0.0) as usize).min(cols);
        let r1 =
            ((((b[3] - origin[1]) / g.cell_m - 0.5).floor() + 1.0).max(0.0) as usize).min(rows);
        for r in r0..r1 {
            for c in c0..c1 {
                let i = r * cols + c;
                if a < area[i] {
                    area[i] = a;
                    ids[i] = u32::try_from(o.object_id).unwrap_or(u32::MAX);
                }
            }
        }
    }
    ids
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_accumulate_on_a_growing_aligned_grid() {
        let pts = ProjectedPoints {
            floor: vec![[0.0, 0.0], [0.0, 0.01]],
            obstacle: vec![[0.2, 0.0]],
        };
        let a = CountGrids::accumulate(None, &pts, 0.1).unwrap();
        assert_eq!(
            (a.geometry.col0, a.geometry.cols, a.geometry.rows),
            (0, 3, 1)
        );
        assert_eq!(a.floor, vec![2, 0, 0]);
        // Obstacles on the grid subdivided in two: 6 x 2 fine cells.
        assert_eq!(a.obstacle.len(), 12);
        assert_eq!(a.obstacle.iter().map(|&v| u32::from(v)).sum::<u32>(), 1);
        assert_eq!(a.obstacle[6 + 5], 1);
        let more = ProjectedPoints {
            floor: vec![[-0.2, 0.1]],
            obstacle: vec![],
        };
        let b = CountGrids::accumulate(Some(&a), &more, 0.5).unwrap();
        assert_eq!(b.geometry.cell_m, 0.1, "the first cell size stays");
        assert_eq!(
            (
                b.geometry.col0,
                b.geometry.row0,
                b.geometry.cols,
                b.geometry.rows
            ),
            (-2, 0, 5, 2)
        );
        assert_eq!(b.floor, vec![0, 0, 2, 0, 0, 1, 0, 0, 0, 0]);
        assert_eq!(b.obstacle.len(), 40);
        assert_eq!(b.obstacle[10 + 5 + 4], 1);
        let back = from_layers(&b.to_layers()).unwrap().unwrap();
        assert_eq!(back, b);
    }

    #[test]
    fn obstacles_dilate_and_navigable_excludes_them() {
        let mut floor = vec![1u8; 25];
        floor[0] = 0;
        // The four fine cells of grid cell (2, 2).
        let mut obstacle = vec![0u8; 100];
        for i in [44, 45, 54, 55] {
            obstacle[i] = 3;
        }
        let g = CountGrids {
            geometry: GridGeometry {
                cell_m: 0.1,
                col0: 0,
                row0: 0,
                cols: 5,
                rows: 5,
            },
            floor,
            obstacle,
        };
        let grids = g.grids(
            &[
                GridLayer::Obstacle,
                GridLayer::Navigable,
                GridLayer::Explored,
            ],
            &[],
            0.1,
        );
        let GridCells::U8(o) = &grids[0].cells else {
            panic!()
        };
        assert_eq!(
            o.iter().filter(|v| **v == 1).count(),
            5,
            "a plus of radius one cell"
        );
        let GridCells::U8(n) = &grids[1].cells else {
            panic!()
        };
        assert_eq!(n[0], 0);
        assert_eq!(n[12], 0);
        assert_eq!(n.iter().filter(|v| **v == 1).count(), 19);
        let GridCells::U8(e) = &grids[2].cells else {
            panic!()
        };
        assert_eq!(e.iter().filter(|v| **v == 1).count(), 24);
    }
}
