//! Building a [`Scene`]: from house JSON (rooms, deduplicated walls with their doors and
//! windows cut out, objects sized by the catalogue) or from an iTHOR layout, then the floors,
//! ceilings and room of every object.

use std::collections::BTreeMap;

use tpmddn_core::scene::SceneObject;

use crate::catalogue::{Catalogue, IthorRoom};
use crate::house::{House, HouseObject};

use super::{ObjectBox, RoomGeom, Scene, SceneError, WallGeom, WallOpening};

struct Builder<'a> {
    house: String,
    catalogue: &'a Catalogue,
    objects: Vec<SceneObject>,
    boxes: BTreeMap<u32, ObjectBox>,
}

impl Builder<'_> {
    fn next_id(&self) -> u32 {
        self.objects.len() as u32 + 1
    }

    fn invalid(&self, field: impl Into<String>, message: impl Into<String>) -> SceneError {
        SceneError::Invalid {
            house: self.house.clone(),
            field: field.into(),
            message: message.into(),
        }
    }

    fn add_object(
        &mut self,
        o: &HouseObject,
        field: String,
        parent: Option<u32>,
    ) -> Result<(), SceneError> {
        let asset = self
            .catalogue
            .asset(&o.asset_id)
            .ok_or_else(|| SceneError::UnknownAsset {
                house: self.house.clone(),
                field: format!("{field}.assetId"),
                asset_id: o.asset_id.clone(),
            })?;
        let p = o.position;
        if !(p.x.is_finite() && p.y.is_finite() && p.z.is_finite()) {
            return Err(self.invalid(format!("{field}.position"), "must be finite numbers"));
        }
        if !o.rotation.y.is_finite() {
            return Err(self.invalid(format!("{field}.rotation.y"), "must be a finite number"));
        }
        let typed = o.id.split('|').next().unwrap_or("");
        let object_type = if o.id.contains('|') && self.catalogue.placement(typed).is_some() {
            typed.to_string()
        } else {
            asset.object_type.clone()
        };
        let b = ObjectBox {
            center: [p.x, p.y, p.z],
            half_extents: [
                asset.size[0] / 2.0,
                asset.size[1] / 2.0,
                asset.size[2] / 2.0,
            ],
            rotation_y_deg: o.rotation.y,
        };
        let id = self.next_id();
        self.objects.push(SceneObject {
            id,
            name: o.id.clone(),
            object_type,
            asset_id: o.asset_id.clone(),
            center: b.center,
            aabb_size: b.aabb_size(),
            rotation_y_deg: o.rotation.y,
            room_id: None,
            parent,
            structural: false,
        });
        self.boxes.insert(id, b);
        for (k, child) in o.children.iter().enumerate() {
            self.add_object(child, format!("{field}.children[{k}]"), Some(id))?;
        }
        Ok(())
    }

    fn add_structure(
        &mut self,
        name: &str,
        object_type: &str,
        center: [f64; 3],
        size: [f64; 3],
    ) -> u32 {
        let id = self.next_id();
        self.objects.push(SceneObject {
            id,
            name: name.to_string(),
            object_type: object_type.to_string(),
            asset_id: String::new(),
            center,
            aabb_size: size,
            rotation_y_deg: 0.0,
            room_id: None,
            parent: None,
            structural: true,
        });
        id
    }
}

fn wall_key(a: [f64; 2], b: [f64; 2]) -> (i64, i64, i64, i64) {
    let q = |v: f64| (v * 1000.0).round() as i64;
    let (p, r) = ((q(a[0]), q(a[1])), (q(b[0]), q(b[1])));
    if p <= r {
        (p.0, p.1, r.0, r.1)
    } else {
        (r.0, r.1, p.0, p.1)
    }
}

impl Scene {
    /// Builds a scene from a house; `name` labels errors and becomes the house id. Object sizes
    /// come from `catalogue` by `assetId`.
    pub fn from_house(
        name: &str,
        house: &House,
        catalogue: &Catalogue,
    ) -> Result<Scene, SceneError> {
        let mut bld = Builder {
            house: name.to_string(),
            catalogue,
            objects: Vec::new(),
            boxes: BTreeMap::new(),
        };
        if house.rooms.is_empty() {
            return Err(bld.invalid("rooms", "a house needs at least one room"));
        }
        let mut rooms = Vec::new();
        for (i, r) in house.rooms.iter().enumerate() {
            if r.floor_polygon.len() < 3 {
                return Err(bld.invalid(
                    format!("rooms[{i}].floorPolygon"),
                    format!("needs at least 3 points, has {}", r.floor_polygon.len()),
                ));
            }
            if r.floor_polygon
                .iter()
                .any(|p| !(p.x.is_finite() && p.z.is_finite()))
            {
                return Err(
                    bld.invalid(format!("rooms[{i}].floorPolygon"), "points must be finite")
                );
            }
            let room = RoomGeom {
                id: r.id.clone(),
                room_type: r.room_type.clone(),
                polygon: r.floor_polygon.iter().map(|p| [p.x, p.z]).collect(),
            };
            if room.area_m2() < 1e-6 {
                return Err(bld.invalid(format!("rooms[{i}].floorPolygon"), "has zero area"));
            }
            rooms.push(room);
        }
        for (i, o) in house.objects.iter().enumerate() {
            bld.add_object(o, format!("objects[{i}]"), None)?;
        }

        // Walls, deduplicated by their floor segment; the first copy keeps its orientation.
        let mut walls: Vec<WallGeom> = Vec::new();
        let mut by_key: BTreeMap<(i64, i64, i64, i64), usize> = BTreeMap::new();
        let mut by_id: BTreeMap<&str, usize> = BTreeMap::new();
        let mut ceiling_height: f64 = 0.0;
        for (i, w) in house.walls.iter().enumerate() {
            let field = format!("walls[{i}].polygon");
            if w.polygon.len() < 4 {
                return Err(bld.invalid(field, format!("needs 4 points, has {}", w.polygon.len())));
            }
            if w.polygon
                .iter()
                .any(|p| !(p.x.is_finite() && p.y.is_finite() && p.z.is_finite()))
            {
                return Err(bld.invalid(field, "points must be finite"));
            }
            let min_y = w.polygon.iter().map(|p| p.y).fold(f64::INFINITY, f64::min);
            let height = w
                .polygon
                .iter()
                .map(|p| p.y)
                .fold(f64::NEG_INFINITY, f64::max)
                - min_y;
            let bottom: Vec<[f64; 2]> = w
                .polygon
                .iter()
                .filter(|p| (p.y - min_y).abs() < 1e-6)
                .map(|p| [p.x, p.z])
                .collect();
            if bottom.len() < 2 || height <= 0.0 {
                return Err(bld.invalid(field, "needs two bottom points and a positive height"));
            }
            let (a, b) = (bottom[0], bottom[1]);
            ceiling_height = ceiling_height.max(height);
            let key = wall_key(a, b);
            let idx = match by_key.get(&key) {
                Some(&k) => k,
                None => {
                    let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
                    if len < 1e-6 {
                        return Err(bld.invalid(field, "has zero length"));
                    }
                    let center = [(a[0] + b[0]) / 2.0, height / 2.0, (a[1] + b[1]) / 2.0];
                    let size = [(b[0] - a[0]).abs(), height, (b[1] - a[1]).abs()];
                    let instance_id = bld.add_structure(&w.id, "Wall", center, size);
                    walls.push(WallGeom {
                        id: w.id.clone(),
                        instance_id,
                        a,
                        b,
                        height,
                        openings: Vec::new(),
                    });
                    by_key.insert(key, walls.len() - 1);
                    walls.len() - 1
                }
            };
            by_id.insert(w.id.as_str(), idx);
        }
        if ceiling_height <= 0.0 {
            ceiling_height = 2.5;
        }

        // Doors and windows: the hole is in wall0's frame; cut it out of the deduplicated wall.
        for (kind, list, ty) in [
            ("doors", &house.doors, "Doorway"),
            ("windows", &house.windows, "Window"),
        ] {
            for (i, d) in list.iter().enumerate() {
                let field = format!("{kind}[{i}]");
                let Some(&wi) = by_id
                    .get(d.wall0.as_str())
                    .or_else(|| by_id.get(d.wall1.as_str()))
                else {
                    return Err(bld.invalid(
                        format!("{field}.wall0"),
                        format!("no wall with id {:?}", d.wall0),
                    ));
                };
                if d.hole_polygon.len() < 2 {
                    return Err(
                        bld.invalid(format!("{field}.holePolygon"), "needs two corner points")
                    );
                }
                let (h0, h1) = (d.hole_polygon[0], d.hole_polygon[1]);
                if ![h0.x, h0.y, h1.x, h1.y].iter().all(|v| v.is_finite()) {
                    return Err(
                        bld.invalid(format!("{field}.holePolygon"), "points must be finite")
                    );
                }
                // The hole is measured from the first point of the wall it names; find that
                // wall's own first point to orient it on the deduplicated wall.
                let named = house
                    .walls
                    .iter()
                    .find(|w| w.id == d.wall0)
                    .or_else(|| house.walls.iter().find(|w| w.id == d.wall1));
                let wall = &mut walls[wi];
                let len = wall.length();
                let (mut s0, mut s1) = (h0.x.min(h1.x), h0.x.max(h1.x));
                if let Some(nw) = named {
                    let first = [nw.polygon[0].x, nw.polygon[0].z];
                    let same =
                        (first[0] - wall.a[0]).abs() < 1e-3 && (first[1] - wall.a[1]).abs() < 1e-3;
                    if !same {
                        (s0, s1) = (len - s1, len - s0);
                    }
                }
                wall.openings.push(WallOpening {
                    along_min: s0,
                    along_max: s1,
                    y_min: h0.y.min(h1.y),
                    y_max: h0.y.max(h1.y),
                });
                let pa = wall.point_at(s0);
                let pb = wall.point_at(s1);
                let ymid = (h0.y + h1.y) / 2.0;
                bld.add_structure(
                    &d.id,
                    ty,
                    [(pa[0] + pb[0]) / 2.0, ymid, (pa[1] + pb[1]) / 2.0],
                    [
                        (pb[0] - pa[0]).abs(),
                        (h1.y - h0.y).abs(),
                        (pb[1] - pa[1]).abs(),
                    ],
                );
            }
        }

        let suggested_start = house.metadata.get("agent").and_then(|a| {
            let x = a.get("position")?.get("x")?.as_f64()?;
            let z = a.get("position")?.get("z")?.as_f64()?;
            let yaw = a
                .get("rotation")
                .and_then(|r| r.get("y"))
                .and_then(|y| y.as_f64())
                .unwrap_or(0.0);
            Some([x, z, yaw])
        });
        Ok(finish(bld, rooms, walls, ceiling_height, suggested_start))
    }

    /// Builds a scene from one of the iTHOR rooms: a rectangular floor from the room's Floor
    /// object, four walls around it, and the objects' axis-aligned boxes.
    pub fn from_ithor(room: &IthorRoom) -> Scene {
        let mut bld = Builder {
            house: room.scene.clone(),
            catalogue: Catalogue::embedded(),
            objects: Vec::new(),
            boxes: BTreeMap::new(),
        };
        let [x0, z0] = room.floor_min;
        let [x1, z1] = room.floor_max;
        let polygon = vec![[x0, z0], [x0, z1], [x1, z1], [x1, z0]];
        let rooms = vec![RoomGeom {
            id: "room|0".to_string(),
            room_type: room.room_type.to_string(),
            polygon: polygon.clone(),
        }];
        let mut ids_by_name: BTreeMap<&str, u32> = BTreeMap::new();
        let mut pending_parents = Vec::new();
        for o in &room.objects {
            let id = bld.next_id();
            let b = ObjectBox {
                center: [o.center[0], o.center[1] - room.floor_y, o.center[2]],
                half_extents: [o.size[0] / 2.0, o.size[1] / 2.0, o.size[2] / 2.0],
                rotation_y_deg: 0.0,
            };
            bld.objects.push(SceneObject {
                id,
                name: o.object_id.clone(),
                object_type: o.object_type.clone(),
                asset_id: o.asset_id.clone(),
                center: b.center,
                aabb_size: b.aabb_size(),
                rotation_y_deg: o.rotation_y_deg,
                room_id: None,
                parent: None,
                structural: false,
            });
            bld.boxes.insert(id, b);
            ids_by_name.insert(o.object_id.as_str(), id);
            pending_parents.push((id, o.parents.first().cloned()));
        }
        for (id, parent) in pending_parents {
            let parent_id = parent.and_then(|p| {
                // Parent ids may name a sub-part (`Bathtub|..|BathtubBasin`): match the prefix.
                ids_by_name.get(p.as_str()).copied().or_else(|| {
                    ids_by_name
                        .iter()
                        .find(|(name, _)| p.starts_with(*name))
                        .map(|(_, v)| *v)
                })
            });
            if let Some(o) = bld.objects.iter_mut().find(|o| o.id == id) {
                o.parent = parent_id.filter(|p| *p != id);
            }
        }
        let height = 2.5;
        let mut walls = Vec::new();
        for i in 0..4 {
            let (a, b) = (polygon[i], polygon[(i + 1) % 4]);
            let name = format!("wall|0|{:.2}|{:.2}|{:.2}|{:.2}", a[0], a[1], b[0], b[1]);
            let center = [(a[0] + b[0]) / 2.0, height / 2.0, (a[1] + b[1]) / 2.0];
            let size = [(b[0] - a[0]).abs(), height, (b[1] - a[1]).abs()];
            let instance_id = bld.add_structure(&name, "Wall", center, size);
            walls.push(WallGeom {
                id: name,
                instance_id,
                a,
                b,
                height,
                openings: Vec::new(),
            });
        }
        finish(bld, rooms, walls, height, None)
    }
}

fn finish(
    mut bld: Builder<'_>,
    rooms: Vec<RoomGeom>,
    walls: Vec<WallGeom>,
    ceiling_height_m: f64,
    suggested_start: Option<[f64; 3]>,
) -> Scene {
    let mut floor_ids = Vec::new();
    let mut ceiling_ids = Vec::new();
    for r in &rooms {
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for p in &r.polygon {
            lo = [lo[0].min(p[0]), lo[1].min(p[1])];
            hi = [hi[0].max(p[0]), hi[1].max(p[1])];
        }
        let c = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0];
        let size = [hi[0] - lo[0], 0.0, hi[1] - lo[1]];
        floor_ids.push(bld.add_structure(
            &format!("Floor|{}", r.id),
            "Floor",
            [c[0], 0.0, c[1]],
            size,
        ));
        ceiling_ids.push(bld.add_structure(
            &format!("Ceiling|{}", r.id),
            "Ceiling",
            [c[0], ceiling_height_m, c[1]],
            size,
        ));
    }
    let room_of = |x: f64, z: f64| {
        rooms
            .iter()
            .find(|r| r.contains(x, z))
            .map(|r| r.id.clone())
    };
    for i in 0..bld.objects.len() {
        let o = &bld.objects[i];
        let room = if o.object_type == "Floor" || o.object_type == "Ceiling" {
            o.name.split_once('|').map(|(_, r)| r.to_string())
        } else {
            room_of(o.center[0], o.center[2])
        };
        bld.objects[i].room_id = room;
    }
    Scene {
        house_id: bld.house,
        rooms,
        walls,
        objects: bld.objects,
        boxes: bld.boxes,
        floor_ids,
        ceiling_ids,
        ceiling_height_m,
        suggested_start,
    }
}
