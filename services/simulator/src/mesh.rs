//! Turns a [`Scene`] into the triangles the renderer draws: wall quads (with their openings
//! cut out), floor and ceiling polygons, and one box per object. World frame, metres.

use crate::render::Triangle;
use crate::scene::Scene;

/// Base colour of walls.
pub const WALL_COLOR: [u8; 3] = [205, 198, 186];
/// Base colour of floors.
pub const FLOOR_COLOR: [u8; 3] = [150, 112, 78];
/// Base colour of ceilings.
pub const CEILING_COLOR: [u8; 3] = [236, 236, 232];

/// A stable colour for an object type: FNV-1a of the type name mapped to a saturated hue, so
/// the same type has the same colour in every house and run.
pub fn type_color(object_type: &str) -> [u8; 3] {
    let mut h: u32 = 0x811c_9dc5;
    for b in object_type.bytes() {
        h ^= u32::from(b);
        h = h.wrapping_mul(0x0100_0193);
    }
    let hue = f64::from(h % 360);
    let sat = 0.55 + f64::from((h >> 9) % 40) / 100.0;
    let val = 0.65 + f64::from((h >> 17) % 35) / 100.0;
    hsv_to_rgb(hue, sat, val)
}

/// HSV (hue in degrees, saturation and value in [0, 1]) to 8-bit RGB.
pub fn hsv_to_rgb(hue_deg: f64, sat: f64, val: f64) -> [u8; 3] {
    let c = val * sat;
    let hp = (hue_deg.rem_euclid(360.0)) / 60.0;
    let x = c * (1.0 - (hp % 2.0 - 1.0).abs());
    let (r, g, b) = match hp as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = val - c;
    let to = |v: f64| ((v + m) * 255.0).round().clamp(0.0, 255.0) as u8;
    [to(r), to(g), to(b)]
}

fn quad(out: &mut Vec<Triangle>, p: [[f64; 3]; 4], instance_id: u32, color: [u8; 3]) {
    let v = |q: [f64; 3]| [q[0] as f32, q[1] as f32, q[2] as f32];
    out.push(Triangle {
        vertices: [v(p[0]), v(p[1]), v(p[2])],
        instance_id,
        color,
    });
    out.push(Triangle {
        vertices: [v(p[0]), v(p[2]), v(p[3])],
        instance_id,
        color,
    });
}

/// Triangulates a floor polygon (x, z) with earcut; an empty list if it cannot.
pub fn triangulate_polygon(polygon: &[[f64; 2]]) -> Vec<[usize; 3]> {
    let flat: Vec<f64> = polygon.iter().flat_map(|p| [p[0], p[1]]).collect();
    match earcutr::earcut(&flat, &[], 2) {
        Ok(idx) => idx.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect(),
        Err(_) => Vec::new(),
    }
}

/// All triangles of `scene`.
pub fn scene_triangles(scene: &Scene) -> Vec<Triangle> {
    let mut out = Vec::new();
    for w in &scene.walls {
        for [s0, s1, y0, y1] in w.solid_rects() {
            let a = w.point_at(s0);
            let b = w.point_at(s1);
            quad(
                &mut out,
                [
                    [a[0], y0, a[1]],
                    [b[0], y0, b[1]],
                    [b[0], y1, b[1]],
                    [a[0], y1, a[1]],
                ],
                w.instance_id,
                WALL_COLOR,
            );
        }
    }
    for (i, room) in scene.rooms.iter().enumerate() {
        let tris = triangulate_polygon(&room.polygon);
        for (y, id, color) in [
            (0.0, scene.floor_ids[i], FLOOR_COLOR),
            (scene.ceiling_height_m, scene.ceiling_ids[i], CEILING_COLOR),
        ] {
            for t in &tris {
                let v = |k: usize| {
                    let p = room.polygon[t[k]];
                    [p[0] as f32, y as f32, p[1] as f32]
                };
                out.push(Triangle {
                    vertices: [v(0), v(1), v(2)],
                    instance_id: id,
                    color,
                });
            }
        }
    }
    for o in scene.items() {
        let Some(b) = scene.boxes.get(&o.id) else {
            continue;
        };
        let color = type_color(&o.object_type);
        let fp = b.footprint();
        let (y0, y1) = (b.bottom_y(), b.top_y());
        let lo: Vec<[f64; 3]> = fp.iter().map(|p| [p[0], y0, p[1]]).collect();
        let hi: Vec<[f64; 3]> = fp.iter().map(|p| [p[0], y1, p[1]]).collect();
        quad(&mut out, [lo[0], lo[1], lo[2], lo[3]], o.id, color);
        quad(&mut out, [hi[0], hi[1], hi[2], hi[3]], o.id, color);
        for k in 0..4 {
            let n = (k + 1) % 4;
            quad(&mut out, [lo[k], lo[n], hi[n], hi[k]], o.id, color);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn type_colors_are_stable_and_distinct() {
        assert_eq!(type_color("Sofa"), type_color("Sofa"));
        assert_ne!(type_color("Sofa"), type_color("Bed"));
    }

    #[test]
    fn l_shape_triangulates_to_its_area() {
        let l = [
            [0.0, 0.0],
            [0.0, 4.0],
            [2.0, 4.0],
            [2.0, 2.0],
            [4.0, 2.0],
            [4.0, 0.0],
        ];
        let tris = triangulate_polygon(&l);
        let area: f64 = tris
            .iter()
            .map(|t| {
                let (a, b, c) = (l[t[0]], l[t[1]], l[t[2]]);
                ((b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1])).abs() / 2.0
            })
            .sum();
        assert!((area - 12.0).abs() < 1e-9);
    }
}
