//! Small objects on receptacles, drawn by ProcTHOR's receptacle statistics (and a television
//! on a TV stand).

use rand::Rng;
use rand::seq::IndexedRandom;
use rand_chacha::ChaCha8Rng;

use crate::catalogue::{Asset, AssetSplit, Catalogue};
use crate::house::{HouseObject, Vec3};

use super::objects::ObjectIds;
use super::{Rect, footprint, r4, uniform};

/// A receptacle about to receive small objects on its top.
pub(super) struct Receptacle<'a> {
    pub(super) object_type: &'a str,
    pub(super) footprint: Rect,
    /// Height of its top surface, metres.
    pub(super) top: f64,
    pub(super) rotation_deg: f64,
    pub(super) room_index: usize,
}

pub(super) fn place_children(
    catalogue: &Catalogue,
    parent: &Receptacle<'_>,
    split: Option<AssetSplit>,
    ids: &mut ObjectIds,
    rng: &mut ChaCha8Rng,
) -> Vec<HouseObject> {
    let (parent_type, parent_fp, parent_top, parent_rot, room_index) = (
        parent.object_type,
        &parent.footprint,
        parent.top,
        parent.rotation_deg,
        parent.room_index,
    );
    let mut children = Vec::new();
    let mut used: Vec<Rect> = Vec::new();
    // A TV stand carries a television (ProcTHOR's TV-stand group), the largest that fits.
    if parent_type == "TVStand" {
        let tvs = catalogue.assets_of_type("Television", split);
        let fits = |a: &&Asset| {
            let fp = footprint([0.0, 0.0], a.size, parent_rot);
            fp.w() <= parent_fp.w() - 0.02 && fp.d() <= parent_fp.d() - 0.02
        };
        let fitting: Vec<&Asset> = tvs.into_iter().filter(fits).collect();
        if let Some(tv) = fitting.choose(rng) {
            let c = [
                r4((parent_fp.x0 + parent_fp.x1) / 2.0),
                r4((parent_fp.z0 + parent_fp.z1) / 2.0),
            ];
            used.push(footprint(c, tv.size, parent_rot));
            let k = ids.take(room_index);
            children.push(HouseObject {
                id: format!("Television|surface|{}|{}", room_index + 2, k),
                asset_id: tv.id.clone(),
                position: Vec3::new(c[0], r4(parent_top + tv.size[1] / 2.0), c[1]),
                rotation: Vec3::new(0.0, parent_rot, 0.0),
                kinematic: false,
                children: Vec::new(),
                layer: Some("Procedural0".into()),
            });
        }
    }
    let stats = catalogue.receptacle_children(parent_type);
    if stats.is_empty() {
        return children;
    }
    let capacity = ((parent_fp.area() / 0.12).floor() as u32).min(5);
    if capacity == 0 {
        return children;
    }
    let count = rng.random_range(0..=capacity);
    let total_p: f64 = stats.iter().map(|c| c.p).sum();
    for _ in 0..count {
        let mut pick = rng.random_range(0.0..total_p.max(1e-9));
        let Some(kind) = stats.iter().find(|c| {
            pick -= c.p;
            pick <= 0.0
        }) else {
            continue;
        };
        let assets = catalogue.assets_of_type(&kind.object_type, split);
        let Some(asset) = assets.choose(rng) else {
            continue;
        };
        let rot = parent_rot;
        let fp0 = footprint([0.0, 0.0], asset.size, rot);
        let inner = Rect {
            x0: parent_fp.x0 + 0.03,
            x1: parent_fp.x1 - 0.03,
            z0: parent_fp.z0 + 0.03,
            z1: parent_fp.z1 - 0.03,
        };
        if inner.w() <= fp0.w() || inner.d() <= fp0.d() {
            continue;
        }
        for _ in 0..8 {
            let c = [
                r4(uniform(
                    rng,
                    inner.x0 + fp0.w() / 2.0,
                    inner.x1 - fp0.w() / 2.0,
                )),
                r4(uniform(
                    rng,
                    inner.z0 + fp0.d() / 2.0,
                    inner.z1 - fp0.d() / 2.0,
                )),
            ];
            let fp = footprint(c, asset.size, rot);
            if used.iter().any(|u| u.overlaps(&fp, 0.02)) {
                continue;
            }
            used.push(fp);
            let k = ids.take(room_index);
            children.push(HouseObject {
                id: format!("{}|surface|{}|{}", kind.object_type, room_index + 2, k),
                asset_id: asset.id.clone(),
                position: Vec3::new(c[0], r4(parent_top + asset.size[1] / 2.0), c[1]),
                rotation: Vec3::new(0.0, rot, 0.0),
                kinematic: false,
                children: Vec::new(),
                layer: Some("Procedural0".into()),
            });
            break;
        }
    }
    children
}
