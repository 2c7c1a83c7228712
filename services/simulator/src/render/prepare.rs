//! Scene preparation: flat double-sided Lambert shading baked per triangle, and the
//! triangles of each instance grouped into spatially coherent culling chunks.

use super::{
    Chunk, MAX_CHUNK_TRIS, PixelValue, Renderer, SKY_COLOR, TriData, Triangle, cross, dot, sub,
};

/// Unnormalised world-frame direction towards the light used for flat shading.
const LIGHT_DIR: [f64; 3] = [0.4, 1.0, 0.25];
/// Shading factor of a face perpendicular to the light.
const AMBIENT: f64 = 0.45;
/// Shading factor added for a face facing the light (`|n·l| = 1`).
const DIFFUSE: f64 = 0.55;

/// A triangle during preparation.
#[derive(Debug, Clone, Copy)]
struct Prep {
    vertices: [[f32; 3]; 3],
    centroid: [f64; 3],
    normal: [f64; 3],
    offset: f64,
    value: PixelValue,
}

impl Prep {
    /// Returns `None` for degenerate (zero-area) or non-finite triangles.
    fn new(t: &Triangle, light: [f64; 3]) -> Option<Self> {
        let v = t.vertices.map(|p| p.map(f64::from));
        let n = cross(sub(v[1], v[0]), sub(v[2], v[0]));
        let len = dot(n, n).sqrt();
        if !len.is_finite() || len <= 1e-12 {
            return None;
        }
        let normal = n.map(|c| c / len);
        let offset = (dot(normal, v[0]) + dot(normal, v[1]) + dot(normal, v[2])) / 3.0;
        let centroid = [0, 1, 2].map(|k| (v[0][k] + v[1][k] + v[2][k]) / 3.0);
        let shade = AMBIENT + DIFFUSE * dot(normal, light).abs();
        let rgb = t
            .color
            .map(|c| (f64::from(c) * shade).round().clamp(0.0, 255.0) as u8);
        Some(Self {
            vertices: t.vertices,
            centroid,
            normal,
            offset,
            value: PixelValue {
                instance: t.instance_id,
                rgb,
            },
        })
    }
}

/// Splits one instance's triangles into spatially coherent chunks (median splits along the
/// longest centroid extent), pushing each chunk's index range (offset by `base`) to `out`.
fn split_into_chunks(items: &mut [Prep], base: usize, out: &mut Vec<(usize, usize)>) {
    if items.len() <= MAX_CHUNK_TRIS {
        if !items.is_empty() {
            out.push((base, base + items.len()));
        }
        return;
    }
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in items.iter() {
        for k in 0..3 {
            lo[k] = lo[k].min(p.centroid[k]);
            hi[k] = hi[k].max(p.centroid[k]);
        }
    }
    let extent = [0, 1, 2].map(|k| hi[k] - lo[k]);
    let axis = if extent[0] >= extent[1] && extent[0] >= extent[2] {
        0
    } else if extent[1] >= extent[2] {
        1
    } else {
        2
    };
    items.sort_by(|a, b| a.centroid[axis].total_cmp(&b.centroid[axis]));
    let mid = items.len() / 2;
    let (left, right) = items.split_at_mut(mid);
    split_into_chunks(left, base, out);
    split_into_chunks(right, base + mid, out);
}

impl Renderer {
    /// Prepares a scene (world-frame triangles, metres) for rendering: drops degenerate or
    /// non-finite triangles, bakes flat double-sided Lambert shading (fixed world light plus
    /// ambient) into each triangle's colour and groups triangles into culling chunks.
    pub fn new(triangles: Vec<Triangle>) -> Self {
        let ln = dot(LIGHT_DIR, LIGHT_DIR).sqrt();
        let light = LIGHT_DIR.map(|c| c / ln);
        let mut prep: Vec<Prep> = triangles
            .iter()
            .filter_map(|t| Prep::new(t, light))
            .collect();
        // Stable: triangles of one instance keep their input order before chunking.
        prep.sort_by_key(|p| p.value.instance);

        let mut ranges = Vec::new();
        let mut start = 0;
        while start < prep.len() {
            let instance = prep[start].value.instance;
            let len = prep[start..]
                .iter()
                .take_while(|p| p.value.instance == instance)
                .count();
            split_into_chunks(&mut prep[start..start + len], start, &mut ranges);
            start += len;
        }

        let mut chunks = Vec::with_capacity(ranges.len());
        let mut verts: Vec<[f32; 3]> = Vec::new();
        let mut tris = Vec::with_capacity(prep.len());
        let mut lut = Vec::with_capacity(prep.len() + 1);
        lut.push(PixelValue {
            instance: 0,
            rgb: SKY_COLOR,
        });
        for (s, e) in ranges {
            let vert_start = verts.len();
            let tri_start = tris.len();
            for p in &prep[s..e] {
                let mut idx = [0u8; 3];
                for (slot, v) in idx.iter_mut().zip(p.vertices.iter()) {
                    let local = match verts[vert_start..].iter().position(|w| w == v) {
                        Some(i) => i,
                        None => {
                            verts.push(*v);
                            verts.len() - 1 - vert_start
                        }
                    };
                    // At most MAX_CHUNK_VERTS (96) distinct vertices per chunk.
                    *slot = local as u8;
                }
                tris.push(TriData {
                    idx,
                    normal: p.normal,
                    offset: p.offset,
                });
                lut.push(p.value);
            }
            let vs = &verts[vert_start..];
            let mut lo = [f64::INFINITY; 3];
            let mut hi = [f64::NEG_INFINITY; 3];
            for v in vs {
                for k in 0..3 {
                    lo[k] = lo[k].min(f64::from(v[k]));
                    hi[k] = hi[k].max(f64::from(v[k]));
                }
            }
            let center = [0, 1, 2].map(|k| 0.5 * (lo[k] + hi[k]));
            let radius = vs
                .iter()
                .map(|v| {
                    let d = sub(v.map(f64::from), center);
                    dot(d, d).sqrt()
                })
                .fold(0.0f64, f64::max);
            chunks.push(Chunk {
                center,
                radius: radius * (1.0 + 1e-9) + 1e-6,
                vert_start,
                vert_end: verts.len(),
                tri_start,
                tri_end: tris.len(),
            });
        }
        Self {
            chunks,
            verts,
            tris,
            lut,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_support::*;
    use super::super::*;
    use super::*;

    #[test]
    fn shading_is_flat_stable_and_double_sided() {
        let light = LIGHT_DIR.map(|c| c / dot(LIGHT_DIR, LIGHT_DIR).sqrt());
        let base = [200.0, 150.0, 100.0];
        let shaded = |n_dot_l: f64| {
            base.map(|c: f64| (c * (AMBIENT + DIFFUSE * n_dot_l.abs())).round() as u8)
        };
        let r = Renderer::new(cuboid([-0.5, 0.0, 2.0], [0.5, 1.0, 3.0], 1));
        let mut out = FrameBuffers::new(W, H);
        let mut top_colours = Vec::new();
        for (pos, yaw, horizon) in [
            ([0.0f32, 2.5f32, 0.5f32], 0.0f32, 50.0f32),
            ([1.0, 3.0, 1.0], -20.0, 60.0),
        ] {
            r.render(&camera(pos, yaw, horizon), &mut out);
            let px = out
                .instance
                .iter()
                .zip(&out.depth_m)
                .position(|(id, _)| *id == 1)
                .map(|i| out.rgb[3 * i..3 * i + 3].to_vec());
            assert!(px.is_some());
            // The top face is nearest the top of the image: check its colour.
            top_colours.push(px);
        }
        assert_eq!(top_colours[0], top_colours[1]);
        assert_eq!(top_colours[0], Some(shaded(light[1]).to_vec()));
        // Front face (normal −z, seen from inside the room) and its back side share a colour.
        let front = shaded(light[2]);
        let out = render(
            cuboid([-0.5, 0.0, 2.0], [0.5, 3.0, 3.0], 1),
            &camera([0.0, 1.5, 0.0], 0.0, 0.0),
        );
        let c = ((H / 2) * W + W / 2) as usize;
        assert_eq!(out.rgb[3 * c..3 * c + 3], front);
        let out = render(
            cuboid([-0.5, 0.0, 2.0], [0.5, 3.0, 3.0], 1),
            &camera([0.0, 1.5, 2.5], 0.0, 0.0),
        );
        assert_eq!(out.instance[c], 1);
        assert!(
            (out.depth_m[c] - 0.5).abs() < 1e-3,
            "inside the box: back side of the far face"
        );
        assert_eq!(out.rgb[3 * c..3 * c + 3], front);
    }

    #[test]
    fn degenerate_triangles_are_dropped() {
        let mut tris = floor(1.0, 1);
        tris.push(tri([0.0; 3], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0], 2));
        tris.push(tri(
            [f32::NAN, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0],
            3,
        ));
        let r = Renderer::new(tris);
        assert_eq!(r.triangle_count(), 2);
    }

    #[test]
    fn large_instances_are_split_into_chunks() {
        let mut tris = Vec::new();
        for i in 0..100 {
            let x = i as f32 * 0.5;
            tris.push(tri([x, 0.0, 0.0], [x + 0.5, 0.0, 0.0], [x, 0.0, 1.0], 1));
        }
        let r = Renderer::new(tris);
        assert_eq!(r.triangle_count(), 100);
        assert!(r.chunks.len() >= 4);
        assert!(
            r.chunks
                .iter()
                .all(|c| c.tri_end - c.tri_start <= MAX_CHUNK_TRIS)
        );
        assert!(
            r.chunks
                .iter()
                .all(|c| c.vert_end - c.vert_start <= MAX_CHUNK_VERTS)
        );
    }
}
