//! The simulator's model of a house: rooms, walls with their holes, objects with their boxes,
//! built from house JSON (with sizes from the asset catalogue) or from an iTHOR layout.
//!
//! World frame: y up, floor x–z, metres; rotations about +y in degrees, Unity's sense (an
//! object rotated by θ has its local +z along (sin θ, cos θ) in x–z).
//!
//! This module holds the model and its queries; `build` makes a scene from either source.

mod build;

use std::collections::BTreeMap;

use tpmddn_core::scene::{RoomInfo, SceneInfo, SceneObject};

/// Why a house could not be turned into a scene. Every message names the house and the field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SceneError {
    /// A field has a value the simulator cannot use.
    #[error("house {house}: {field}: {message}")]
    Invalid {
        /// The house's name.
        house: String,
        /// The offending field (`rooms[2].floorPolygon`).
        field: String,
        /// What is wrong.
        message: String,
    },
    /// An object names an asset the catalogue does not have.
    #[error("house {house}: {field}: unknown assetId {asset_id:?}")]
    UnknownAsset {
        /// The house's name.
        house: String,
        /// The offending field (`objects[4].children[1].assetId`).
        field: String,
        /// The unknown asset id.
        asset_id: String,
    },
}

/// A room's floor.
#[derive(Debug, Clone, PartialEq)]
pub struct RoomGeom {
    /// Room id (`room|3`).
    pub id: String,
    /// AI2-THOR room type.
    pub room_type: String,
    /// Floor polygon (x, z), metres.
    pub polygon: Vec<[f64; 2]>,
}

impl RoomGeom {
    /// Whether the floor point (`x`, `z`) lies inside the room (even–odd rule).
    pub fn contains(&self, x: f64, z: f64) -> bool {
        point_in_polygon(&self.polygon, x, z)
    }

    /// Floor area, square metres.
    pub fn area_m2(&self) -> f64 {
        let n = self.polygon.len();
        let mut twice = 0.0;
        for i in 0..n {
            let a = self.polygon[i];
            let b = self.polygon[(i + 1) % n];
            twice += a[0] * b[1] - b[0] * a[1];
        }
        twice.abs() / 2.0
    }
}

/// A rectangular opening in a wall, in the wall's frame: `along` from the wall's first point,
/// `y` up, metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WallOpening {
    /// Start of the opening along the wall, metres.
    pub along_min: f64,
    /// End of the opening along the wall, metres.
    pub along_max: f64,
    /// Bottom of the opening, metres above the floor.
    pub y_min: f64,
    /// Top of the opening, metres above the floor.
    pub y_max: f64,
}

/// A wall: a vertical quad from `a` to `b` on the floor up to `height`, minus its openings.
#[derive(Debug, Clone, PartialEq)]
pub struct WallGeom {
    /// Wall id.
    pub id: String,
    /// Instance id in segmentation frames.
    pub instance_id: u32,
    /// First floor point (x, z), metres.
    pub a: [f64; 2],
    /// Second floor point (x, z), metres.
    pub b: [f64; 2],
    /// Height, metres.
    pub height: f64,
    /// Doors and windows cut into it.
    pub openings: Vec<WallOpening>,
}

impl WallGeom {
    /// Length along the floor, metres.
    pub fn length(&self) -> f64 {
        ((self.b[0] - self.a[0]).powi(2) + (self.b[1] - self.a[1]).powi(2)).sqrt()
    }

    /// The solid parts of the wall as rectangles (along_min, along_max, y_min, y_max) in the
    /// wall's frame.
    pub fn solid_rects(&self) -> Vec<[f64; 4]> {
        let len = self.length();
        let mut cuts = vec![0.0, len];
        for o in &self.openings {
            cuts.push(o.along_min.clamp(0.0, len));
            cuts.push(o.along_max.clamp(0.0, len));
        }
        cuts.sort_by(f64::total_cmp);
        cuts.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
        let mut rects = Vec::new();
        for w in cuts.windows(2) {
            let (s0, s1) = (w[0], w[1]);
            let mid = (s0 + s1) / 2.0;
            let mut holes: Vec<(f64, f64)> = self
                .openings
                .iter()
                .filter(|o| o.along_min <= mid && mid <= o.along_max)
                .map(|o| (o.y_min.max(0.0), o.y_max.min(self.height)))
                .collect();
            holes.sort_by(|p, q| p.0.total_cmp(&q.0));
            let mut y = 0.0;
            for (h0, h1) in holes {
                if h0 > y + 1e-9 {
                    rects.push([s0, s1, y, h0]);
                }
                y = y.max(h1);
            }
            if self.height > y + 1e-9 {
                rects.push([s0, s1, y, self.height]);
            }
        }
        rects
    }

    /// The parts of the wall's floor line that block walking: everything but the openings that
    /// reach down to the floor. Pairs of (along_min, along_max), metres.
    pub fn blocking_spans(&self, clearance_height_m: f64) -> Vec<(f64, f64)> {
        let len = self.length();
        let mut gaps: Vec<(f64, f64)> = self
            .openings
            .iter()
            .filter(|o| o.y_min <= 0.05 && o.y_max >= clearance_height_m.min(self.height))
            .map(|o| (o.along_min.max(0.0), o.along_max.min(len)))
            .collect();
        gaps.sort_by(|p, q| p.0.total_cmp(&q.0));
        let mut spans = Vec::new();
        let mut s = 0.0;
        for (g0, g1) in gaps {
            if g0 > s + 1e-6 {
                spans.push((s, g0));
            }
            s = s.max(g1);
        }
        if len > s + 1e-6 {
            spans.push((s, len));
        }
        spans
    }

    /// The floor point (x, z) at `along` metres from `a`.
    pub fn point_at(&self, along: f64) -> [f64; 2] {
        let len = self.length().max(1e-12);
        let t = along / len;
        [
            self.a[0] + (self.b[0] - self.a[0]) * t,
            self.a[1] + (self.b[1] - self.a[1]) * t,
        ]
    }
}

/// An object's oriented box.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObjectBox {
    /// Centre, world metres.
    pub center: [f64; 3],
    /// Half extents in the object's own frame (x, y, z), metres.
    pub half_extents: [f64; 3],
    /// Rotation about +y, degrees.
    pub rotation_y_deg: f64,
}

impl ObjectBox {
    /// The object's local x and z axes as floor vectors (x, z).
    pub fn axes_xz(&self) -> ([f64; 2], [f64; 2]) {
        let t = self.rotation_y_deg.to_radians();
        ([t.cos(), -t.sin()], [t.sin(), t.cos()])
    }

    /// Extents (x, y, z) of the world-axis-aligned box around it, metres.
    pub fn aabb_size(&self) -> [f64; 3] {
        let (u, v) = self.axes_xz();
        let [hx, hy, hz] = self.half_extents;
        [
            2.0 * (u[0].abs() * hx + v[0].abs() * hz),
            2.0 * hy,
            2.0 * (u[1].abs() * hx + v[1].abs() * hz),
        ]
    }

    /// The four floor corners (x, z) of the box's footprint, counter-clockwise seen from above.
    pub fn footprint(&self) -> [[f64; 2]; 4] {
        let (u, v) = self.axes_xz();
        let [hx, _, hz] = self.half_extents;
        let c = [self.center[0], self.center[2]];
        let p = |su: f64, sv: f64| {
            [
                c[0] + u[0] * hx * su + v[0] * hz * sv,
                c[1] + u[1] * hx * su + v[1] * hz * sv,
            ]
        };
        [p(-1.0, -1.0), p(1.0, -1.0), p(1.0, 1.0), p(-1.0, 1.0)]
    }

    /// Height of the box's bottom above the floor, metres.
    pub fn bottom_y(&self) -> f64 {
        self.center[1] - self.half_extents[1]
    }

    /// Height of the box's top above the floor, metres.
    pub fn top_y(&self) -> f64 {
        self.center[1] + self.half_extents[1]
    }
}

/// A house ready to simulate.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// An identifier of the house.
    pub house_id: String,
    /// Rooms.
    pub rooms: Vec<RoomGeom>,
    /// Walls, deduplicated (a wall shared by two rooms appears once).
    pub walls: Vec<WallGeom>,
    /// Every object with its ground truth, structure included, sorted by instance id.
    pub objects: Vec<SceneObject>,
    /// Oriented boxes of the non-structural objects, by instance id.
    pub boxes: BTreeMap<u32, ObjectBox>,
    /// Instance ids of the floors, one per room (same order as `rooms`).
    pub floor_ids: Vec<u32>,
    /// Instance ids of the ceilings, one per room (same order as `rooms`).
    pub ceiling_ids: Vec<u32>,
    /// Ceiling height, metres.
    pub ceiling_height_m: f64,
    /// A start pose suggested by the house file (x, z, yaw), if it has one.
    pub suggested_start: Option<[f64; 3]>,
}

/// The even–odd point-in-polygon test on the floor plane.
pub fn point_in_polygon(polygon: &[[f64; 2]], x: f64, z: f64) -> bool {
    let n = polygon.len();
    let mut inside = false;
    let mut j = n.wrapping_sub(1);
    for i in 0..n {
        let (a, b) = (polygon[i], polygon[j]);
        if (a[1] > z) != (b[1] > z) {
            let t = (z - a[1]) / (b[1] - a[1]);
            if x < a[0] + t * (b[0] - a[0]) {
                inside = !inside;
            }
        }
        j = i;
    }
    inside
}

impl Scene {
    /// The ground truth for clients of the simulator.
    pub fn info(&self, navigable_area_m2: f64) -> SceneInfo {
        SceneInfo {
            house_id: self.house_id.clone(),
            rooms: self
                .rooms
                .iter()
                .map(|r| RoomInfo {
                    id: r.id.clone(),
                    room_type: r.room_type.clone(),
                    floor_polygon: r.polygon.clone(),
                })
                .collect(),
            objects: self.objects.clone(),
            navigable_area_m2,
            bounds_xz: self.bounds_xz(),
        }
    }

    /// (min x, min z, max x, max z) of the room floors, metres.
    pub fn bounds_xz(&self) -> [f64; 4] {
        let mut b = [
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        ];
        for p in self.rooms.iter().flat_map(|r| r.polygon.iter()) {
            b[0] = b[0].min(p[0]);
            b[1] = b[1].min(p[1]);
            b[2] = b[2].max(p[0]);
            b[3] = b[3].max(p[1]);
        }
        b
    }

    /// The room containing the floor point (`x`, `z`), if any.
    pub fn room_at(&self, x: f64, z: f64) -> Option<&RoomGeom> {
        self.rooms.iter().find(|r| r.contains(x, z))
    }

    /// Whether the floor point (`x`, `z`) lies on some room's floor.
    pub fn in_bounds(&self, x: f64, z: f64) -> bool {
        self.room_at(x, z).is_some()
    }

    /// The object with instance id `id`.
    pub fn object(&self, id: u32) -> Option<&SceneObject> {
        self.objects
            .get((id as usize).wrapping_sub(1))
            .filter(|o| o.id == id)
    }

    /// Non-structural objects.
    pub fn items(&self) -> impl Iterator<Item = &SceneObject> {
        self.objects.iter().filter(|o| !o.structural)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wall_with_a_door_keeps_the_lintel_and_blocks_beside_it() {
        let w = WallGeom {
            id: "w".into(),
            instance_id: 1,
            a: [0.0, 0.0],
            b: [4.0, 0.0],
            height: 2.5,
            openings: vec![WallOpening {
                along_min: 1.0,
                along_max: 2.0,
                y_min: 0.0,
                y_max: 2.1,
            }],
        };
        let rects = w.solid_rects();
        assert!(rects.contains(&[0.0, 1.0, 0.0, 2.5]));
        assert!(rects.contains(&[1.0, 2.0, 2.1, 2.5]));
        assert!(rects.contains(&[2.0, 4.0, 0.0, 2.5]));
        assert_eq!(rects.len(), 3);
        assert_eq!(w.blocking_spans(1.8), vec![(0.0, 1.0), (2.0, 4.0)]);
    }

    #[test]
    fn window_does_not_open_the_wall_for_walking() {
        let w = WallGeom {
            id: "w".into(),
            instance_id: 1,
            a: [0.0, 0.0],
            b: [4.0, 0.0],
            height: 2.5,
            openings: vec![WallOpening {
                along_min: 1.0,
                along_max: 2.0,
                y_min: 0.8,
                y_max: 2.0,
            }],
        };
        assert_eq!(w.blocking_spans(1.8), vec![(0.0, 4.0)]);
        assert_eq!(w.solid_rects().len(), 4);
    }

    #[test]
    fn rotated_box_footprint_and_aabb() {
        let b = ObjectBox {
            center: [1.0, 0.5, 2.0],
            half_extents: [1.0, 0.5, 0.25],
            rotation_y_deg: 90.0,
        };
        let s = b.aabb_size();
        assert!(
            (s[0] - 0.5).abs() < 1e-9 && (s[2] - 2.0).abs() < 1e-9,
            "{s:?}"
        );
        let (u, v) = b.axes_xz();
        // Unity: rotating by +90 about y turns local +z into world +x.
        assert!((v[0] - 1.0).abs() < 1e-9 && v[1].abs() < 1e-9);
        assert!(u[0].abs() < 1e-9 && (u[1] + 1.0).abs() < 1e-9);
    }

    #[test]
    fn point_in_l_shaped_room() {
        let l = vec![
            [0.0, 0.0],
            [0.0, 4.0],
            [2.0, 4.0],
            [2.0, 2.0],
            [4.0, 2.0],
            [4.0, 0.0],
        ];
        assert!(point_in_polygon(&l, 1.0, 3.0));
        assert!(point_in_polygon(&l, 3.0, 1.0));
        assert!(!point_in_polygon(&l, 3.0, 3.0));
        let r = RoomGeom {
            id: "r".into(),
            room_type: "Kitchen".into(),
            polygon: l,
        };
        assert!((r.area_m2() - 12.0).abs() < 1e-9);
    }
}
