//! Perception and mapping ports: the detector (segmenter) MASMap calls, and the mapper
//! (MASMap itself: frames in, object memory and grids out).
//!
//! Pixel conventions are [`Frame`]'s: row 0 at the top, pixel (col, row) centred at
//! (col + 0.5, row + 0.5), buffers row-major. World conventions: y up, floor x–z, metres.

use async_trait::async_trait;
use serde::{Deserialize, Serialize};

use crate::memory::ObjectMemoryEntry;
use crate::{CoreError, Frame, Panorama};

/// A box in pixel coordinates, measured in pixel edges from the top-left corner (a box over a
/// whole `w`×`h` image is `[0, w] × [0, h]`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PixelBox {
    /// Left edge, pixels.
    pub x_min: f32,
    /// Top edge, pixels.
    pub y_min: f32,
    /// Right edge, pixels.
    pub x_max: f32,
    /// Bottom edge, pixels.
    pub y_max: f32,
}

impl PixelBox {
    /// Whether the box is finite with `x_min <= x_max` and `y_min <= y_max`.
    pub fn is_valid(&self) -> bool {
        [self.x_min, self.y_min, self.x_max, self.y_max]
            .iter()
            .all(|v| v.is_finite())
            && self.x_min <= self.x_max
            && self.y_min <= self.y_max
    }
}

/// One detected object in one image.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Detection {
    /// The class label (an AI2-THOR object type where the detector maps to them).
    pub class_name: String,
    /// Confidence in [0, 1].
    pub score: f32,
    /// Bounding box, pixels.
    pub bbox: PixelBox,
    /// The segmentation mask as the row-major indices (`row * width + col`) of the pixels
    /// inside the object, increasing; `None` when the detector gives boxes only (MASMap then
    /// takes the box's pixels near its median depth).
    pub pixels: Option<Vec<u32>>,
}

/// What a detector is.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DetectorInfo {
    /// Short name (`ground-truth`, `noisy`, `grounded-sam`...).
    pub name: String,
    /// Version or model identifier, for reports.
    pub version: String,
    /// Whether it produces masks (else boxes only).
    pub produces_masks: bool,
}

/// An object detector / segmenter over camera frames.
///
/// Implementations may look only at what a real segmenter could use: the RGB image. The
/// ground-truth and noisy detectors, which stand in for a segmenter in the benchmark, read the
/// frame's instance segmentation (a simulated segmentation sensor) instead.
#[async_trait]
pub trait Detector: Send + Sync {
    /// What the detector is.
    fn info(&self) -> DetectorInfo;
    /// Detects objects in each frame; one list per frame, in order, highest score first.
    async fn detect(&self, frames: &[Frame]) -> Result<Vec<Vec<Detection>>, CoreError>;
}

/// Which map a grid holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum GridLayer {
    /// U8: 1 where floor was seen and no (dilated) obstacle is, else 0.
    Navigable,
    /// U8: 1 where an obstacle was seen, after dilation by the agent radius, else 0.
    Obstacle,
    /// U8: 1 where any depth point at or below the obstacle height fell, else 0.
    Explored,
    /// U32: the object memory id whose floor box covers the cell (the smallest), 0 none.
    Semantic,
    /// F32: affordance value in [0, 1]; the planner's, never stored by the mapper.
    Affordance,
}

impl GridLayer {
    /// The layers the mapper serves, in wire order.
    pub const MAPPED: [GridLayer; 4] = [
        GridLayer::Navigable,
        GridLayer::Obstacle,
        GridLayer::Explored,
        GridLayer::Semantic,
    ];
}

/// The cells of a grid, row-major.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum GridCells {
    /// One byte a cell.
    U8(Vec<u8>),
    /// One u32 a cell.
    U32(Vec<u32>),
    /// One f32 a cell.
    F32(Vec<f32>),
}

impl GridCells {
    /// Number of cells.
    pub fn len(&self) -> usize {
        match self {
            GridCells::U8(v) => v.len(),
            GridCells::U32(v) => v.len(),
            GridCells::F32(v) => v.len(),
        }
    }
    /// Whether there are no cells.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// A 2D grid on the floor plane, world frame. Cell (col, row) covers world
/// x in [origin_x + col·cell_m, origin_x + (col+1)·cell_m) and z likewise along rows (row 0 at
/// the smallest z).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Grid {
    /// What the grid holds.
    pub layer: GridLayer,
    /// Cells along +x.
    pub cols: u32,
    /// Cells along +z.
    pub rows: u32,
    /// Side of a square cell, metres.
    pub cell_m: f64,
    /// World (x, z) of the min corner of cell (0, 0), metres.
    pub origin_xz: [f64; 2],
    /// The cells, `rows · cols` of them.
    pub cells: GridCells,
}

impl Grid {
    /// The cell (col, row) holding floor point (`x`, `z`), if it is on the grid.
    pub fn cell_of(&self, x: f64, z: f64) -> Option<(u32, u32)> {
        let c = ((x - self.origin_xz[0]) / self.cell_m).floor();
        let r = ((z - self.origin_xz[1]) / self.cell_m).floor();
        if c < 0.0 || r < 0.0 || c >= f64::from(self.cols) || r >= f64::from(self.rows) {
            return None;
        }
        Some((c as u32, r as u32))
    }

    /// World (x, z) of the centre of cell (`col`, `row`), metres.
    pub fn center_of(&self, col: u32, row: u32) -> [f64; 2] {
        [
            self.origin_xz[0] + (f64::from(col) + 0.5) * self.cell_m,
            self.origin_xz[1] + (f64::from(row) + 0.5) * self.cell_m,
        ]
    }

    /// The byte value of U8 cell (`col`, `row`); `None` off the grid or for other cell types.
    pub fn u8_at(&self, col: u32, row: u32) -> Option<u8> {
        if col >= self.cols || row >= self.rows {
            return None;
        }
        match &self.cells {
            GridCells::U8(v) => v
                .get(row as usize * self.cols as usize + col as usize)
                .copied(),
            _ => None,
        }
    }
}

/// The ground-truth detector's name in [`MappingSettings::segmenter`]: the simulator's
/// instance segmentation, a mapper's default.
pub const GROUND_TRUTH_SEGMENTER: &str = "ground-truth";

/// The seeded noisy detector's name in [`MappingSettings::segmenter`] (misses, false
/// positives, confusions, depth noise).
pub const NOISY_SEGMENTER: &str = "noisy";

/// How MASMap processes frames (the wire's `MappingSettings`, with its defaults).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MappingSettings {
    /// The detector by name (`ground-truth`, or one configured on the mapper); empty: the
    /// mapper's default.
    pub segmenter: String,
    /// Detections scoring below this are ignored, in [0, 1].
    pub min_score: f32,
    /// A detection whose largest overlap share os* is below this is a new object (0.25).
    pub new_object_os: f64,
    /// A detection with os* above this (and ros* above `merge_ros`) merges and relabels (0.8).
    pub merge_os: f64,
    /// See `merge_os` (0.8).
    pub merge_ros: f64,
    /// Points closer than this overlap when computing overlap scores, metres (0.05).
    pub overlap_distance_m: f64,
    /// Least 2D IoU for matching a current object to a remembered one (0.1).
    pub match_iou: f64,
    /// Grid cell size, metres (0.1); fixed for an episode by its first integration.
    pub grid_cell_m: f64,
    /// Points at most this high above the floor are floor, metres (0.15).
    pub floor_max_height_m: f64,
    /// Points above the floor band and at most this high are obstacles, metres (1.8).
    pub obstacle_max_height_m: f64,
    /// Obstacle cells are dilated by this radius, metres (0.2, the agent radius).
    pub obstacle_dilation_m: f64,
    /// Classes never recorded (case-insensitive): `Floor`, `Wall`, `Ceiling` by default.
    pub ignored_classes: Vec<String>,
}

impl Default for MappingSettings {
    fn default() -> Self {
        MappingSettings {
            segmenter: String::new(),
            min_score: 0.3,
            new_object_os: 0.25,
            merge_os: 0.8,
            merge_ros: 0.8,
            overlap_distance_m: 0.05,
            match_iou: 0.1,
            grid_cell_m: 0.1,
            floor_max_height_m: 0.15,
            obstacle_max_height_m: crate::body::AGENT_BODY_HEIGHT_M,
            obstacle_dilation_m: crate::body::AGENT_RADIUS_M,
            ignored_classes: vec!["Floor".into(), "Wall".into(), "Ceiling".into()],
        }
    }
}

impl MappingSettings {
    /// Checks every setting's range; the message names the setting.
    pub fn validate(&self) -> Result<(), CoreError> {
        let bad = |what: &str| Err(CoreError::invalid_argument(what.to_string()));
        let unit = |v: f64| v.is_finite() && (0.0..=1.0).contains(&v);
        if !unit(f64::from(self.min_score)) {
            return bad("min_score must be in [0, 1]");
        }
        if !unit(self.new_object_os) || !unit(self.merge_os) || !unit(self.merge_ros) {
            return bad("new_object_os, merge_os and merge_ros must be in [0, 1]");
        }
        if !unit(self.match_iou) {
            return bad("match_iou must be in [0, 1]");
        }
        if !(self.overlap_distance_m > 0.0 && self.overlap_distance_m <= 1.0) {
            return bad("overlap_distance_m must be in (0, 1]");
        }
        if !(self.grid_cell_m >= 0.02 && self.grid_cell_m <= 1.0) {
            return bad("grid_cell_m must be in [0.02, 1]");
        }
        if !(self.floor_max_height_m.is_finite()
            && self.obstacle_max_height_m.is_finite()
            && self.floor_max_height_m > -1.0
            && self.floor_max_height_m < self.obstacle_max_height_m
            && self.obstacle_max_height_m <= 10.0)
        {
            return bad("need -1 < floor_max_height_m < obstacle_max_height_m <= 10");
        }
        if !(self.obstacle_dilation_m >= 0.0 && self.obstacle_dilation_m <= 2.0) {
            return bad("obstacle_dilation_m must be in [0, 2]");
        }
        Ok(())
    }

    /// Whether `class` is ignored (case-insensitive).
    pub fn is_ignored(&self, class: &str) -> bool {
        self.ignored_classes
            .iter()
            .any(|c| c.eq_ignore_ascii_case(class))
    }
}

/// What one integration changed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IntegrateReport {
    /// Detections kept after the score and class filters, over all frames.
    pub detections: u32,
    /// Objects added to memory.
    pub objects_added: u32,
    /// Remembered objects updated (matched).
    pub objects_updated: u32,
    /// Objects in memory afterwards.
    pub objects_total: u32,
    /// The objects added or updated, as they are now.
    pub changed: Vec<ObjectMemoryEntry>,
}

/// MASMap: integrates frames into an episode's object memory and grids, held in the memory
/// bank so that any replica serves any episode.
#[async_trait]
pub trait Mapper: Send + Sync {
    /// Integrates `frames` (a panorama, usually) taken at episode step `step`. Frames are
    /// validated first: a bad frame is `InvalidArgument` and nothing is written; an unknown
    /// episode is `NotFound`.
    async fn integrate(
        &self,
        episode_id: &str,
        step: u32,
        frames: &[Frame],
        settings: &MappingSettings,
    ) -> Result<IntegrateReport, CoreError>;
    /// [`Mapper::integrate`] of a panorama that may still be in the form a transport delivered
    /// it in: a client of the same transport may pass that form on unchanged; by default the
    /// frames are decoded (a decoding error is returned) and integrated.
    async fn integrate_panorama(
        &self,
        episode_id: &str,
        step: u32,
        panorama: &Panorama,
        settings: &MappingSettings,
    ) -> Result<IntegrateReport, CoreError> {
        self.integrate(episode_id, step, panorama.frames()?, settings)
            .await
    }
    /// The episode's object memory (only `classes`, case-insensitive, unless empty).
    async fn objects(
        &self,
        episode_id: &str,
        classes: &[String],
    ) -> Result<Vec<ObjectMemoryEntry>, CoreError>;
    /// The episode's grids for `layers` (all mapped layers when empty), sharing one geometry;
    /// empty when nothing was integrated. `Affordance` is `InvalidArgument` (the planner's).
    async fn grids(&self, episode_id: &str, layers: &[GridLayer]) -> Result<Vec<Grid>, CoreError>;
    /// Forgets the episode's object memory and grids; returns the objects removed.
    async fn reset(&self, episode_id: &str) -> Result<u32, CoreError>;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_settings_are_valid_and_checked() {
        let s = MappingSettings::default();
        assert!(s.validate().is_ok());
        assert!(s.is_ignored("wall"));
        let bad = MappingSettings {
            merge_os: 1.5,
            ..MappingSettings::default()
        };
        assert!(bad.validate().unwrap_err().message.contains("merge_os"));
    }

    #[test]
    fn grid_cells_are_addressed_like_the_wire() {
        let g = Grid {
            layer: GridLayer::Obstacle,
            cols: 4,
            rows: 2,
            cell_m: 0.5,
            origin_xz: [-1.0, 0.0],
            cells: GridCells::U8(vec![0, 1, 0, 0, 0, 0, 0, 1]),
        };
        assert_eq!(g.cell_of(-0.4, 0.2), Some((1, 0)));
        assert_eq!(g.u8_at(1, 0), Some(1));
        assert_eq!(g.u8_at(3, 1), Some(1));
        assert_eq!(g.cell_of(1.0, 0.0), None);
        assert_eq!(g.center_of(0, 0), [-0.75, 0.25]);
    }
}
