//! Fusion of the global semantic map (paper §4.1.1): the accumulated objects of one integration,
//! reduced to 2D records (class, centre, box on the floor plane; the 3D points are dropped), are
//! matched to the object memory by 2D IoU with the Hungarian algorithm (pathfinding's
//! Kuhn–Munkres). A match updates the remembered object; an unmatched object is added.

use pathfinding::kuhn_munkres::kuhn_munkres;
use pathfinding::matrix::Matrix;
use tpmddn_core::memory::{ObjectMemoryEntry, box_area, box_iou};

use crate::accumulate::Accumulated;

/// IoU at or above which objects of different classes may still match (the detector confused
/// similar types); their weight is halved so that same-class matches win.
pub const CROSS_CLASS_IOU: f64 = 0.6;

/// An object of the current integration on the floor plane (world frame, metres).
#[derive(Debug, Clone, PartialEq)]
pub struct Observed2D {
    /// Class.
    pub class: String,
    /// Best detection score.
    pub score: f32,
    /// Centre (x, z): the centre of `bbox_xz`.
    pub center_xz: [f64; 2],
    /// Box (min x, min z, max x, max z).
    pub bbox_xz: [f64; 4],
    /// Height (world y) of the centre of the points' vertical extent.
    pub center_y: f64,
    /// Views it was detected in.
    pub views: u32,
}

impl Observed2D {
    /// The 2D record of an accumulated object (its points are not kept).
    pub fn of(acc: &Accumulated) -> Observed2D {
        let b = acc.cloud.aabb;
        let bbox_xz = [
            f64::from(b.min[0]),
            f64::from(b.min[2]),
            f64::from(b.max[0]),
            f64::from(b.max[2]),
        ];
        Observed2D {
            class: acc.class.clone(),
            score: acc.score,
            center_xz: [
                (bbox_xz[0] + bbox_xz[2]) / 2.0,
                (bbox_xz[1] + bbox_xz[3]) / 2.0,
            ],
            bbox_xz,
            center_y: f64::from(b.min[1] + b.max[1]) / 2.0,
            views: acc.views.len() as u32,
        }
    }
}

/// What fusion decided.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Fusion {
    /// Objects to write: updated remembered ones (with their ids), then new ones (id 0).
    pub writes: Vec<ObjectMemoryEntry>,
    /// How many of `writes` are updates.
    pub updated: u32,
    /// How many are additions.
    pub added: u32,
    /// Remembered objects absorbed into an updated one (parts of one object), to remove.
    pub removed: Vec<u64>,
}

/// The matching weight of a current object against a remembered one, in millionths of IoU;
/// 0 when they cannot match.
fn weight(cur: &Observed2D, mem: &ObjectMemoryEntry, match_iou: f64) -> i64 {
    let (a, b) = (padded(&cur.bbox_xz), padded(&mem.bbox_xz));
    let iou = box_iou(&a, &b);
    let w = if cur.class.eq_ignore_ascii_case(&mem.object_class) {
        // A partial view of a remembered object lies inside its box: IoU is small but the
        // box is contained; such a match counts at half its containment.
        let contained = containment(&a, &b);
        if iou >= match_iou {
            iou.max(contained / 2.0)
        } else if contained >= CONTAINED {
            contained / 2.0
        } else {
            0.0
        }
    } else if iou >= CROSS_CLASS_IOU {
        iou / 2.0
    } else {
        0.0
    };
    (w * 1e6).round() as i64
}

/// Least share of the smaller box inside the larger for a same-class match below `match_iou`.
pub const CONTAINED: f64 = 0.6;

/// Smallest side of a box when matching, metres: a face seen edge-on has a box of no width.
pub const MIN_MATCH_SIDE_M: f64 = 0.1;

/// `b` grown about its centre to sides of at least [`MIN_MATCH_SIDE_M`].
fn padded(b: &[f64; 4]) -> [f64; 4] {
    let grow = |lo: f64, hi: f64| {
        let pad = ((MIN_MATCH_SIDE_M - (hi - lo)) / 2.0).max(0.0);
        (lo - pad, hi + pad)
    };
    let (x0, x1) = grow(b[0], b[2]);
    let (z0, z1) = grow(b[1], b[3]);
    [x0, z0, x1, z1]
}

/// Area of the intersection of two boxes, square metres.
fn intersection(a: &[f64; 4], b: &[f64; 4]) -> f64 {
    (a[2].min(b[2]) - a[0].max(b[0])).max(0.0) * (a[3].min(b[3]) - a[1].max(b[1])).max(0.0)
}

/// Whether two same-class floor boxes belong to one object: IoU at least `match_iou`, or the
/// smaller mostly inside the larger (see [`CONTAINED`]).
fn same_object(a: &[f64; 4], b: &[f64; 4], match_iou: f64) -> bool {
    let (a, b) = (padded(a), padded(b));
    box_iou(&a, &b) >= match_iou || containment(&a, &b) >= CONTAINED
}

/// The share of the smaller (padded) box inside the larger one grown by half the least side
/// (a sliver seen along the larger box's edge lies half outside it once padded).
fn containment(a: &[f64; 4], b: &[f64; 4]) -> f64 {
    let (small, large) = if box_area(a) <= box_area(b) {
        (a, b)
    } else {
        (b, a)
    };
    let m = MIN_MATCH_SIDE_M / 2.0;
    let grown = [large[0] - m, large[1] - m, large[2] + m, large[3] + m];
    intersection(small, &grown) / box_area(small).max(1e-12)
}

/// Joins the current objects that are parts of one object: same class and overlapping floor
/// boxes (views of one location can split an object whose parts barely overlap in 3D, which
/// the os* rule then records apart). The joined record covers both boxes.
pub fn consolidate(current: Vec<Observed2D>, match_iou: f64) -> Vec<Observed2D> {
    let mut out: Vec<Observed2D> = Vec::with_capacity(current.len());
    for cur in current {
        let mut cur = cur;
        // Absorb every kept record it overlaps (repeat: the union may reach further ones).
        while let Some(k) = out.iter().position(|o| {
            o.class.eq_ignore_ascii_case(&cur.class)
                && same_object(&o.bbox_xz, &cur.bbox_xz, match_iou)
        }) {
            let o = out.swap_remove(k);
            let b = [
                o.bbox_xz[0].min(cur.bbox_xz[0]),
                o.bbox_xz[1].min(cur.bbox_xz[1]),
                o.bbox_xz[2].max(cur.bbox_xz[2]),
                o.bbox_xz[3].max(cur.bbox_xz[3]),
            ];
            let (wo, wc) = (f64::from(o.views.max(1)), f64::from(cur.views.max(1)));
            cur = Observed2D {
                class: cur.class,
                score: o.score.max(cur.score),
                center_xz: [(b[0] + b[2]) / 2.0, (b[1] + b[3]) / 2.0],
                bbox_xz: b,
                center_y: (o.center_y * wo + cur.center_y * wc) / (wo + wc),
                views: o.views.max(cur.views),
            };
        }
        out.push(cur);
    }
    out
}

/// Matches `current` to `memory` (Hungarian on 2D IoU, at least `match_iou`) and returns the
/// writes for step `step`.
pub fn fuse(
    memory: &[ObjectMemoryEntry],
    current: &[Observed2D],
    step: u32,
    match_iou: f64,
) -> Fusion {
    let mut fusion = Fusion::default();
    let mut matched: Vec<Option<usize>> = vec![None; current.len()];
    if !current.is_empty() && !memory.is_empty() {
        let n = current.len().max(memory.len());
        // Rows: current objects; columns: remembered ones, padded to a square with zeros.
        let weights = Matrix::from_fn(current.len(), n, |(r, c)| {
            memory
                .get(c)
                .map(|m| weight(&current[r], m, match_iou))
                .unwrap_or(0)
        });
        let (_, assignment) = kuhn_munkres(&weights);
        for (r, &c) in assignment.iter().enumerate() {
            if c < memory.len() && weights[(r, c)] > 0 {
                matched[r] = Some(c);
            }
        }
    }
    // Updated entries by memory index, in first-update order.
    let mut updated: Vec<(usize, ObjectMemoryEntry)> = Vec::new();
    let mut new = Vec::new();
    for (r, cur) in current.iter().enumerate() {
        let target = matched[r].or_else(|| {
            // Unmatched, but a part of a remembered object of its class (Hungarian gave that
            // object to another part): it joins that object rather than duplicating it.
            (0..memory.len()).find(|&k| {
                let box_now = updated
                    .iter()
                    .find(|(i, _)| *i == k)
                    .map_or(&memory[k].bbox_xz, |(_, e)| &e.bbox_xz);
                memory[k].object_class.eq_ignore_ascii_case(&cur.class)
                    && same_object(box_now, &cur.bbox_xz, match_iou)
            })
        });
        match target {
            Some(k) => match updated.iter_mut().find(|(i, _)| *i == k) {
                Some((_, e)) => *e = merge(e, cur, step),
                None => updated.push((k, merge(&memory[k], cur, step))),
            },
            None => new.push(ObjectMemoryEntry {
                object_id: 0,
                object_class: cur.class.clone(),
                center_xz: cur.center_xz,
                bbox_xz: cur.bbox_xz,
                center_y: cur.center_y,
                score: cur.score,
                observations: cur.views,
                first_seen_step: step,
                last_seen_step: step,
            }),
        }
    }
    // A grown entry may now cover remembered parts of the same object that were recorded
    // apart: it absorbs them, and they are removed in the same commit.
    let touched: Vec<usize> = updated.iter().map(|(k, _)| *k).collect();
    for (k, entry) in &mut updated {
        while let Some(j) = (0..memory.len()).find(|&j| {
            j != *k
                && !touched.contains(&j)
                && !fusion.removed.contains(&memory[j].object_id)
                && memory[j]
                    .object_class
                    .eq_ignore_ascii_case(&entry.object_class)
                && same_object(&memory[j].bbox_xz, &entry.bbox_xz, match_iou)
        }) {
            *entry = absorb(entry, &memory[j]);
            fusion.removed.push(memory[j].object_id);
        }
    }
    fusion.updated = updated.len() as u32;
    fusion.added = new.len() as u32;
    fusion.writes = updated.into_iter().map(|(_, e)| e).collect();
    fusion.writes.extend(new);
    fusion
}

/// A remembered object updated by a matching observation: the box grows to cover both (each
/// view shows a part of the object), the centre is the box's, the height a mean weighted by
/// views, the class the better-scored one's.
fn merge(mem: &ObjectMemoryEntry, cur: &Observed2D, step: u32) -> ObjectMemoryEntry {
    let b = [
        mem.bbox_xz[0].min(cur.bbox_xz[0]),
        mem.bbox_xz[1].min(cur.bbox_xz[1]),
        mem.bbox_xz[2].max(cur.bbox_xz[2]),
        mem.bbox_xz[3].max(cur.bbox_xz[3]),
    ];
    let (wm, wc) = (
        f64::from(mem.observations.max(1)),
        f64::from(cur.views.max(1)),
    );
    let object_class = if cur.class != mem.object_class && cur.score > mem.score {
        cur.class.clone()
    } else {
        mem.object_class.clone()
    };
    ObjectMemoryEntry {
        object_id: mem.object_id,
        object_class,
        center_xz: [(b[0] + b[2]) / 2.0, (b[1] + b[3]) / 2.0],
        bbox_xz: b,
        center_y: (mem.center_y * wm + cur.center_y * wc) / (wm + wc),
        score: mem.score.max(cur.score),
        observations: mem.observations.saturating_add(cur.views),
        first_seen_step: mem.first_seen_step,
        last_seen_step: step.max(mem.last_seen_step),
    }
}

/// `a` extended by `b`, another record of the same object.
fn absorb(a: &ObjectMemoryEntry, b: &ObjectMemoryEntry) -> ObjectMemoryEntry {
    let bb = [
        a.bbox_xz[0].min(b.bbox_xz[0]),
        a.bbox_xz[1].min(b.bbox_xz[1]),
        a.bbox_xz[2].max(b.bbox_xz[2]),
        a.bbox_xz[3].max(b.bbox_xz[3]),
    ];
    let (wa, wb) = (
        f64::from(a.observations.max(1)),
        f64::from(b.observations.max(1)),
    );
    ObjectMemoryEntry {
        object_id: a.object_id,
        object_class: a.object_class.clone(),
        center_xz: [(bb[0] + bb[2]) / 2.0, (bb[1] + bb[3]) / 2.0],
        bbox_xz: bb,
        center_y: (a.center_y * wa + b.center_y * wb) / (wa + wb),
        score: a.score.max(b.score),
        observations: a.observations.saturating_add(b.observations),
        first_seen_step: a.first_seen_step.min(b.first_seen_step),
        last_seen_step: a.last_seen_step.max(b.last_seen_step),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn obs(class: &str, b: [f64; 4]) -> Observed2D {
        Observed2D {
            class: class.into(),
            score: 1.0,
            center_xz: [(b[0] + b[2]) / 2.0, (b[1] + b[3]) / 2.0],
            bbox_xz: b,
            center_y: 0.5,
            views: 1,
        }
    }

    fn mem(id: u64, class: &str, b: [f64; 4]) -> ObjectMemoryEntry {
        ObjectMemoryEntry::seen_once(id, class, b, 0.5)
    }

    #[test]
    fn hungarian_matching_takes_the_best_assignment() {
        let memory = vec![
            mem(1, "Chair", [0.0, 0.0, 1.0, 1.0]),
            mem(2, "Chair", [0.8, 0.0, 1.8, 1.0]),
        ];
        // The first observation overlaps both; greedy would give it object 2 (IoU 0.667)
        // and leave the second unmatched.
        let current = vec![
            obs("Chair", [0.6, 0.0, 1.6, 1.0]),
            obs("Chair", [0.0, 0.0, 0.9, 1.0]),
        ];
        let f = fuse(&memory, &current, 3, 0.1);
        assert_eq!((f.updated, f.added), (2, 0));
        assert_eq!(f.writes[0].object_id, 2);
        assert_eq!(f.writes[1].object_id, 1);
        assert_eq!(f.writes[0].bbox_xz, [0.6, 0.0, 1.8, 1.0]);
        assert_eq!(f.writes[0].last_seen_step, 3);
        assert_eq!(f.writes[0].observations, 2);
    }

    #[test]
    fn other_classes_and_far_objects_are_new() {
        let memory = vec![mem(1, "Television", [0.0, 0.0, 1.0, 0.3])];
        let current = vec![
            obs("TVStand", [0.0, 0.0, 1.2, 0.6]),
            obs("Television", [5.0, 5.0, 6.0, 5.3]),
        ];
        let f = fuse(&memory, &current, 1, 0.1);
        assert_eq!((f.updated, f.added), (0, 2));
        assert!(f.writes.iter().all(|w| w.object_id == 0));
    }
}
