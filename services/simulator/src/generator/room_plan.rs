//! A room being furnished: the footprints reserved in it, what must stay clear, and the check
//! that a new footprint leaves the room one walkable region.

use crate::catalogue::RoomType;

use super::Rect;

/// A footprint reserved in a room, with whether it must keep walking space around it.
#[derive(Debug, Clone, Copy)]
pub(super) struct Placed {
    pub(super) rect: Rect,
}

pub(super) struct RoomPlan {
    pub(super) rect: Rect,
    pub(super) room_type: RoomType,
    /// Rectangles that must stay empty (door approaches).
    pub(super) keep_clear: Vec<Rect>,
    /// Points just inside each door that must stay reachable.
    pub(super) door_points: Vec<[f64; 2]>,
    pub(super) placed: Vec<Placed>,
}

const CHECK_CELL: f64 = 0.1;
/// The radius of the disc that must fit where the room stays walkable: the agent's body.
const AGENT_RADIUS: f64 = tpmddn_core::body::AGENT_RADIUS_M;

impl RoomPlan {
    /// Whether, with `extra` added, the room stays one walkable region: every door point is
    /// free, and at least 97% of the cells where a 0.2 m disc fits lie next to a cell reached
    /// from the first door by a 0.26 m disc (4-connected). The wider disc keeps passages
    /// comfortably wider than the agent, whatever the alignment of the simulator's grid.
    pub(super) fn stays_connected(&self, extra: &Rect) -> bool {
        let cols = (self.rect.w() / CHECK_CELL).floor() as usize;
        let rows = (self.rect.d() / CHECK_CELL).floor() as usize;
        if cols == 0 || rows == 0 {
            return false;
        }
        let clearance_at = |x: f64, z: f64| {
            let walls = (x - self.rect.x0)
                .min(self.rect.x1 - x)
                .min(z - self.rect.z0)
                .min(self.rect.z1 - z);
            self.placed
                .iter()
                .map(|p| p.rect.distance_to_point(x, z))
                .fold(walls.min(extra.distance_to_point(x, z)), f64::min)
        };
        let n = cols * rows;
        let mut loose = vec![false; n];
        let mut strict = vec![false; n];
        let mut total = 0usize;
        for r in 0..rows {
            for c in 0..cols {
                let x = self.rect.x0 + (c as f64 + 0.5) * CHECK_CELL;
                let z = self.rect.z0 + (r as f64 + 0.5) * CHECK_CELL;
                let clear = clearance_at(x, z);
                loose[r * cols + c] = clear >= AGENT_RADIUS;
                strict[r * cols + c] = clear >= AGENT_RADIUS + 0.06;
                total += usize::from(loose[r * cols + c]);
            }
        }
        let cell_of = |p: [f64; 2]| {
            let c = ((p[0] - self.rect.x0) / CHECK_CELL)
                .floor()
                .clamp(0.0, (cols - 1) as f64) as usize;
            let r = ((p[1] - self.rect.z0) / CHECK_CELL)
                .floor()
                .clamp(0.0, (rows - 1) as f64) as usize;
            r * cols + c
        };
        let seed = match self.door_points.first() {
            Some(p) => cell_of(*p),
            None => match strict.iter().position(|f| *f) {
                Some(i) => i,
                None => return false,
            },
        };
        if !strict[seed] {
            return false;
        }
        let mut seen = vec![false; n];
        let mut stack = vec![seed];
        seen[seed] = true;
        while let Some(i) = stack.pop() {
            let (c, r) = (i % cols, i / cols);
            let mut next = Vec::with_capacity(4);
            if c > 0 {
                next.push(i - 1);
            }
            if c + 1 < cols {
                next.push(i + 1);
            }
            if r > 0 {
                next.push(i - cols);
            }
            if r + 1 < rows {
                next.push(i + cols);
            }
            for j in next {
                if strict[j] && !seen[j] {
                    seen[j] = true;
                    stack.push(j);
                }
            }
        }
        if !self.door_points.iter().all(|p| seen[cell_of(*p)]) {
            return false;
        }
        let near_seen = |i: usize| {
            let (c, r) = ((i % cols) as i64, (i / cols) as i64);
            (-1..=1).any(|dr| {
                (-1..=1).any(|dc| {
                    let (cc, rr) = (c + dc, r + dr);
                    cc >= 0
                        && rr >= 0
                        && cc < cols as i64
                        && rr < rows as i64
                        && seen[rr as usize * cols + cc as usize]
                })
            })
        };
        let reached = (0..n).filter(|&i| loose[i] && near_seen(i)).count();
        reached * 100 >= total * 97
    }

    pub(super) fn fits(&self, rect: &Rect, gap: f64) -> bool {
        rect.inside(&self.rect, 1e-6)
            && self.placed.iter().all(|p| !p.rect.overlaps(rect, gap))
            && self.keep_clear.iter().all(|k| !k.overlaps(rect, 0.0))
    }
}
