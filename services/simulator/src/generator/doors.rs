//! Openings: a door on every edge of a spanning tree of the room adjacency graph (so every
//! room is reachable), maybe an exterior door, and windows in exterior walls.

use rand::Rng;
use rand::seq::IndexedRandom;
use rand_chacha::ChaCha8Rng;

use crate::catalogue::{Catalogue, RoomType};
use crate::house::{Vec3, WallHoleObject};

use super::layout::{Piece, line, room_id, wall_id};
use super::room_plan::RoomPlan;
use super::{Rect, r4, uniform};

pub(super) fn hole_assets<'a>(
    catalogue: &'a Catalogue,
    ids: Vec<&'a str>,
) -> Vec<(&'a str, f64, f64)> {
    ids.into_iter()
        .filter_map(|id| {
            catalogue
                .wall_hole(id)
                .map(|h| (id, h.max[0] - h.min[0], h.max[1] - h.min[1]))
        })
        .filter(|(_, w, h)| *w > 0.3 && *h > 0.2)
        .collect()
}

/// The pieces that get a door: a spanning tree of the room adjacency graph, then maybe one
/// exterior door.
pub(super) fn door_tree(
    rects: &[Rect],
    types: &[RoomType],
    pieces: &[Piece],
    rng: &mut ChaCha8Rng,
) -> Vec<usize> {
    // Doors: a spanning tree grown from the first living room (room 0), preferring not to pass
    // through bathrooms, then maybe one exterior door.
    let n = rects.len();
    let mut in_tree = vec![false; n];
    in_tree[0] = true;
    let mut door_pieces: Vec<usize> = Vec::new();
    while in_tree.iter().any(|t| !t) {
        let mut best: Option<(f64, usize)> = None;
        for (pi, p) in pieces.iter().enumerate() {
            let Some(other) = p.across else { continue };
            if !in_tree[p.room] || in_tree[other] || p.len() < 1.5 {
                continue;
            }
            let mut cost = rng.random_range(0.0..1.0);
            if types[p.room] == RoomType::Bathroom {
                cost += 10.0;
            }
            if types[p.room] == RoomType::Bedroom {
                cost += 2.0;
            }
            if best.is_none_or(|(c, _)| cost < c) {
                best = Some((cost, pi));
            }
        }
        match best {
            Some((_, pi)) => {
                if let Some(o) = pieces[pi].across {
                    in_tree[o] = true;
                }
                door_pieces.push(pi);
            }
            None => {
                // No wide enough shared wall: take the longest one to any room outside the tree.
                let fallback = pieces
                    .iter()
                    .enumerate()
                    .filter(|(_, p)| {
                        p.across.is_some_and(|o| in_tree[p.room] && !in_tree[o]) && p.len() >= 1.0
                    })
                    .max_by(|a, b| a.1.len().total_cmp(&b.1.len()));
                match fallback {
                    Some((pi, p)) => {
                        if let Some(o) = p.across {
                            in_tree[o] = true;
                        }
                        door_pieces.push(pi);
                    }
                    None => break,
                }
            }
        }
    }
    let exterior_door = if rng.random_bool(0.5) {
        let candidates: Vec<usize> = pieces
            .iter()
            .enumerate()
            .filter(|(_, p)| p.across.is_none() && p.room == 0 && p.len() >= 1.6)
            .map(|(i, _)| i)
            .collect();
        candidates.choose(rng).copied()
    } else {
        None
    };
    if let Some(e) = exterior_door {
        door_pieces.push(e);
    }
    door_pieces
}

/// Cuts a door into each of `door_pieces`, recording each opening in `taken` and keeping its
/// approach clear, and its points reachable, in the plans of the rooms on both sides.
pub(super) fn cut_doors(
    door_assets: &[(&str, f64, f64)],
    pieces: &[Piece],
    door_pieces: &[usize],
    plans: &mut [RoomPlan],
    taken: &mut Vec<([f64; 4], f64, f64)>,
    rng: &mut ChaCha8Rng,
) -> Vec<WallHoleObject> {
    let single_doors: Vec<(&str, f64, f64)> = door_assets
        .iter()
        .copied()
        .filter(|(id, w, _)| id.starts_with("Doorway") && !id.contains("Double") && *w <= 1.2)
        .collect();
    let mut doors = Vec::new();
    for &pi in door_pieces {
        let p = &pieces[pi];
        let Some(&(asset_id, width, height)) = single_doors
            .iter()
            .filter(|(_, w, _)| *w <= p.len() - 0.4)
            .collect::<Vec<_>>()
            .choose(rng)
            .copied()
            .or_else(|| {
                door_assets
                    .iter()
                    .filter(|(_, w, _)| *w <= p.len() - 0.2)
                    .min_by(|a, b| a.1.total_cmp(&b.1))
            })
        else {
            continue;
        };
        let s0 = r4(rng.random_range(0.2..=(p.len() - width - 0.2).max(0.2)));
        let s1 = r4(s0 + width);
        taken.push((line(p), s0, s1));
        let (wall1, room1) = match p.across {
            Some(o) => {
                let twin = pieces
                    .iter()
                    .position(|q| q.room == o && (q.a == p.a && q.b == p.b));
                match twin {
                    Some(t) => (pieces[t].wall_id.clone(), room_id(o)),
                    // The neighbour's wall piece is cut differently; name its wall by our span.
                    None => (wall_id(Some(o), p.a, p.b), room_id(o)),
                }
            }
            None => (wall_id(None, p.a, p.b), room_id(p.room)),
        };
        let id = match p.across {
            Some(o) => format!("door|{}|{}", p.room + 2, o + 2),
            None => format!("door|{}|exterior", p.room + 2),
        };
        doors.push(WallHoleObject {
            id,
            asset_id: asset_id.to_string(),
            room0: room_id(p.room),
            room1,
            wall0: p.wall_id.clone(),
            wall1,
            hole_polygon: vec![Vec3::new(s0, 0.0, 0.0), Vec3::new(s1, r4(height), 0.0)],
            asset_position: Vec3::new(r4((s0 + s1) / 2.0), r4(height / 2.0), 0.0),
            openable: Some(false),
            openness: Some(0.0),
        });
        // Keep the approach clear on both sides and remember the points that must stay reachable.
        let a = p.at(s0 - 0.1);
        let b = p.at(s1 + 0.1);
        let mid = p.at((s0 + s1) / 2.0);
        let mut sides = vec![(p.room, p.inward)];
        if let Some(o) = p.across {
            sides.push((o, [-p.inward[0], -p.inward[1]]));
        }
        for (room, inward) in sides {
            let depth = 0.9;
            let c = [a[0] + inward[0] * depth, a[1] + inward[1] * depth];
            let d = [b[0], b[1]];
            plans[room].keep_clear.push(Rect {
                x0: c[0].min(d[0]),
                x1: c[0].max(d[0]),
                z0: c[1].min(d[1]),
                z1: c[1].max(d[1]),
            });
            plans[room]
                .door_points
                .push([mid[0] + inward[0] * 0.45, mid[1] + inward[1] * 0.45]);
        }
    }
    doors
}

/// Windows in some exterior wall pieces, clear of the openings already `taken` (which they
/// join).
pub(super) fn cut_windows(
    window_assets: &[(&str, f64, f64)],
    pieces: &[Piece],
    wall_height: f64,
    taken: &mut Vec<([f64; 4], f64, f64)>,
    rng: &mut ChaCha8Rng,
) -> Vec<WallHoleObject> {
    let mut windows = Vec::new();
    for p in pieces {
        if p.across.is_some() || p.len() < 1.6 || !rng.random_bool(0.45) {
            continue;
        }
        let fitting: Vec<&(&str, f64, f64)> = window_assets
            .iter()
            .filter(|(_, w, h)| *w <= p.len() - 0.4 && 0.8 + h <= wall_height - 0.15)
            .collect();
        let Some(&&(asset_id, width, height)) = fitting.choose(rng) else {
            continue;
        };
        let s0 = r4(rng.random_range(0.2..=(p.len() - width - 0.2).max(0.2)));
        let s1 = r4(s0 + width);
        if taken
            .iter()
            .any(|(q, a, b)| *q == line(p) && s0 < *b + 0.1 && *a < s1 + 0.1)
        {
            continue;
        }
        taken.push((line(p), s0, s1));
        let y0 = r4(uniform(rng, 0.8, wall_height - 0.15 - height));
        windows.push(WallHoleObject {
            id: format!("window|{}|{}", p.room + 2, windows.len()),
            asset_id: asset_id.to_string(),
            room0: room_id(p.room),
            room1: room_id(p.room),
            wall0: p.wall_id.clone(),
            wall1: wall_id(None, p.a, p.b),
            hole_polygon: vec![Vec3::new(s0, y0, 0.0), Vec3::new(s1, r4(y0 + height), 0.0)],
            asset_position: Vec3::new(r4((s0 + s1) / 2.0), r4(y0 + height / 2.0), 0.0),
            openable: None,
            openness: None,
        });
    }
    windows
}
