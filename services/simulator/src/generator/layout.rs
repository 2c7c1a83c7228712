//! The floor plan: room types and target areas, the guillotine split of the house rectangle
//! into rooms, and the rooms' boundaries cut into wall pieces where neighbours meet.

use rand::Rng;
use rand::seq::IndexedRandom;
use rand_chacha::ChaCha8Rng;

use crate::catalogue::RoomType;

use super::{Rect, r2};

/// Target floor area range of a room type, square metres.
fn area_range(t: RoomType) -> (f64, f64) {
    match t {
        RoomType::Kitchen => (9.0, 16.0),
        RoomType::LivingRoom => (14.0, 28.0),
        RoomType::Bedroom => (10.0, 18.0),
        RoomType::Bathroom => (4.5, 8.0),
    }
}

pub(super) fn room_types(k: u32, rng: &mut ChaCha8Rng) -> Vec<RoomType> {
    if k == 1 {
        return vec![
            *[
                RoomType::Kitchen,
                RoomType::LivingRoom,
                RoomType::Bedroom,
                RoomType::Bathroom,
            ]
            .choose(rng)
            .unwrap_or(&RoomType::LivingRoom),
        ];
    }
    let mut types = vec![RoomType::LivingRoom, RoomType::Kitchen];
    for i in 2..k {
        let t = if k >= 7 && i == 6 && rng.random_bool(0.5) {
            RoomType::LivingRoom
        } else if i % 2 == 0 {
            RoomType::Bedroom
        } else {
            RoomType::Bathroom
        };
        types.push(t);
    }
    types
}

/// Splits `rect` among `rooms` (index, area) by recursive guillotine cuts.
fn partition(
    rect: Rect,
    rooms: &[(usize, f64)],
    rng: &mut ChaCha8Rng,
    out: &mut Vec<(usize, Rect)>,
) {
    if rooms.len() == 1 {
        out.push((rooms[0].0, rect));
        return;
    }
    let total: f64 = rooms.iter().map(|r| r.1).sum();
    let mut best = 1;
    let mut best_err = f64::INFINITY;
    let mut acc = 0.0;
    for i in 1..rooms.len() {
        acc += rooms[i - 1].1;
        let err = (acc - total / 2.0).abs();
        if err < best_err {
            best_err = err;
            best = i;
        }
    }
    let (left, right) = rooms.split_at(best);
    let ratio = left.iter().map(|r| r.1).sum::<f64>() / total;
    let along_x = if (rect.w() - rect.d()).abs() < 0.5 {
        rng.random_bool(0.5)
    } else {
        rect.w() > rect.d()
    };
    let (a, b) = if along_x {
        let cut = r2(rect.x0 + rect.w() * ratio);
        (Rect { x1: cut, ..rect }, Rect { x0: cut, ..rect })
    } else {
        let cut = r2(rect.z0 + rect.d() * ratio);
        (Rect { z1: cut, ..rect }, Rect { z0: cut, ..rect })
    };
    partition(a, left, rng, out);
    partition(b, right, rng, out);
}

/// The rooms' rectangles, in room order: the house rectangle split among the rooms' drawn
/// areas, drawn again (up to 40 times) until every room is wide enough.
pub(super) fn floor_plan(types: &[RoomType], rng: &mut ChaCha8Rng) -> Vec<Rect> {
    // Floor plan: retry the split until every room is at least 2.2 m (bathrooms 1.8 m) wide.
    let mut rects = Vec::new();
    for attempt in 0..40 {
        let mut rooms: Vec<(usize, f64)> = types
            .iter()
            .enumerate()
            .map(|(i, t)| {
                let (lo, hi) = area_range(*t);
                (i, rng.random_range(lo..hi))
            })
            .collect();
        // Shuffle the order so the living room is not always in the same corner.
        for i in (1..rooms.len()).rev() {
            let j = rng.random_range(0..=i);
            rooms.swap(i, j);
        }
        let total: f64 = rooms.iter().map(|r| r.1).sum();
        let aspect = rng.random_range(1.0..1.6);
        let w = r2((total * aspect).sqrt());
        let d = r2(total / w);
        let mut out = Vec::new();
        partition(
            Rect {
                x0: 0.0,
                z0: 0.0,
                x1: w,
                z1: d,
            },
            &rooms,
            rng,
            &mut out,
        );
        out.sort_by_key(|(i, _)| *i);
        let ok = out.iter().all(|(i, r)| {
            let min = if types[*i] == RoomType::Bathroom {
                1.8
            } else {
                2.2
            };
            r.w().min(r.d()) >= min - if attempt > 30 { 0.4 } else { 0.0 }
        });
        rects = out.into_iter().map(|(_, r)| r).collect();
        if ok {
            break;
        }
    }
    rects
}

/// One straight piece of a room's boundary, from `a` to `b` (sorted: a < b along the axis).
#[derive(Debug, Clone)]
pub(super) struct Piece {
    pub(super) room: usize,
    pub(super) a: [f64; 2],
    pub(super) b: [f64; 2],
    /// The room across the piece, or None for an exterior wall.
    pub(super) across: Option<usize>,
    /// Direction into `room` (unit, axis-aligned).
    pub(super) inward: [f64; 2],
    pub(super) wall_id: String,
}

impl Piece {
    pub(super) fn len(&self) -> f64 {
        (self.b[0] - self.a[0]).abs() + (self.b[1] - self.a[1]).abs()
    }
    pub(super) fn at(&self, s: f64) -> [f64; 2] {
        let l = self.len().max(1e-12);
        [
            self.a[0] + (self.b[0] - self.a[0]) * s / l,
            self.a[1] + (self.b[1] - self.a[1]) * s / l,
        ]
    }
}

/// The wall line a piece lies on, as its end points: both rooms' pieces of a shared wall give
/// the same line.
pub(super) fn line(p: &Piece) -> [f64; 4] {
    [p.a[0], p.a[1], p.b[0], p.b[1]]
}

pub(super) fn room_id(i: usize) -> String {
    format!("room|{}", i + 2)
}

pub(super) fn wall_id(room: Option<usize>, a: [f64; 2], b: [f64; 2]) -> String {
    let who = room
        .map(|r| (r + 2).to_string())
        .unwrap_or_else(|| "exterior".into());
    format!("wall|{who}|{:.2}|{:.2}|{:.2}|{:.2}", a[0], a[1], b[0], b[1])
}

pub(super) fn boundary_pieces(rects: &[Rect]) -> Vec<Piece> {
    let mut pieces = Vec::new();
    for (i, r) in rects.iter().enumerate() {
        // (fixed coordinate, is the side along x, range lo, range hi, inward)
        let sides = [
            (r.z0, true, r.x0, r.x1, [0.0, 1.0]),
            (r.z1, true, r.x0, r.x1, [0.0, -1.0]),
            (r.x0, false, r.z0, r.z1, [1.0, 0.0]),
            (r.x1, false, r.z0, r.z1, [-1.0, 0.0]),
        ];
        for (fixed, along_x, lo, hi, inward) in sides {
            let mut cuts = vec![lo, hi];
            for (j, o) in rects.iter().enumerate() {
                if j == i {
                    continue;
                }
                for (px, pz) in [(o.x0, o.z0), (o.x0, o.z1), (o.x1, o.z0), (o.x1, o.z1)] {
                    let (f, t) = if along_x { (pz, px) } else { (px, pz) };
                    if (f - fixed).abs() < 1e-6 && t > lo + 1e-6 && t < hi - 1e-6 {
                        cuts.push(t);
                    }
                }
            }
            cuts.sort_by(f64::total_cmp);
            cuts.dedup_by(|a, b| (*a - *b).abs() < 1e-6);
            for w in cuts.windows(2) {
                let (a, b) = if along_x {
                    ([w[0], fixed], [w[1], fixed])
                } else {
                    ([fixed, w[0]], [fixed, w[1]])
                };
                let mid = [
                    (a[0] + b[0]) / 2.0 - inward[0] * 0.01,
                    (a[1] + b[1]) / 2.0 - inward[1] * 0.01,
                ];
                let across = rects.iter().enumerate().position(|(j, o)| {
                    j != i && mid[0] > o.x0 && mid[0] < o.x1 && mid[1] > o.z0 && mid[1] < o.z1
                });
                pieces.push(Piece {
                    room: i,
                    a,
                    b,
                    across,
                    inward,
                    wall_id: wall_id(Some(i), a, b),
                });
            }
        }
    }
    pieces
}
