//! Scene ground truth: rooms, objects and the scene info.

use tpmddn_core::CoreError;
use tpmddn_core::scene::{RoomInfo, SceneInfo, SceneObject};

use super::{path, required};
use crate::v1 as pb;

impl From<RoomInfo> for pb::RoomInfo {
    fn from(room: RoomInfo) -> Self {
        pb::RoomInfo {
            id: room.id,
            room_type: room.room_type,
            floor_polygon: room.floor_polygon.into_iter().map(Into::into).collect(),
        }
    }
}

impl From<pb::RoomInfo> for RoomInfo {
    fn from(room: pb::RoomInfo) -> Self {
        RoomInfo {
            id: room.id,
            room_type: room.room_type,
            floor_polygon: room.floor_polygon.into_iter().map(Into::into).collect(),
        }
    }
}

impl From<SceneObject> for pb::SceneObject {
    fn from(o: SceneObject) -> Self {
        pb::SceneObject {
            id: o.id,
            name: o.name,
            object_type: o.object_type,
            asset_id: o.asset_id,
            center: Some(o.center.into()),
            aabb_size: Some(o.aabb_size.into()),
            rotation_y_deg: o.rotation_y_deg,
            room_id: o.room_id,
            parent: o.parent,
            structural: o.structural,
        }
    }
}

impl TryFrom<pb::SceneObject> for SceneObject {
    type Error = CoreError;
    fn try_from(o: pb::SceneObject) -> Result<Self, Self::Error> {
        scene_object_from_wire(o, "object")
    }
}

fn scene_object_from_wire(o: pb::SceneObject, field: &str) -> Result<SceneObject, CoreError> {
    Ok(SceneObject {
        id: o.id,
        name: o.name,
        object_type: o.object_type,
        asset_id: o.asset_id,
        center: required(o.center, &path(field, "center"))?.into(),
        aabb_size: required(o.aabb_size, &path(field, "aabb_size"))?.into(),
        rotation_y_deg: o.rotation_y_deg,
        room_id: o.room_id,
        parent: o.parent,
        structural: o.structural,
    })
}

impl From<SceneInfo> for pb::SceneInfo {
    fn from(info: SceneInfo) -> Self {
        pb::SceneInfo {
            house_id: info.house_id,
            rooms: info.rooms.into_iter().map(Into::into).collect(),
            objects: info.objects.into_iter().map(Into::into).collect(),
            navigable_area_m2: info.navigable_area_m2,
            bounds: Some(info.bounds_xz.into()),
        }
    }
}

impl TryFrom<pb::SceneInfo> for SceneInfo {
    type Error = CoreError;
    fn try_from(info: pb::SceneInfo) -> Result<Self, Self::Error> {
        let objects = info
            .objects
            .into_iter()
            .enumerate()
            .map(|(i, o)| scene_object_from_wire(o, &format!("scene_info.objects[{i}]")))
            .collect::<Result<_, _>>()?;
        Ok(SceneInfo {
            house_id: info.house_id,
            rooms: info.rooms.into_iter().map(Into::into).collect(),
            objects,
            navigable_area_m2: info.navigable_area_m2,
            bounds_xz: required(info.bounds, "scene_info.bounds")?.into(),
        })
    }
}
