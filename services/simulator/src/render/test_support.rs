//! Scene and camera builders shared by the renderer's unit tests.

use super::camera::Basis;
use super::{Camera, FrameBuffers, Renderer, Triangle};

pub(super) const W: u32 = 96;

pub(super) const H: u32 = 72;

pub(super) fn camera(position: [f32; 3], yaw_deg: f32, horizon_deg: f32) -> Camera {
    Camera {
        position,
        yaw_deg,
        horizon_deg,
        width: W,
        height: H,
        hfov_deg: 90.0,
        near_m: 0.05,
        far_m: 50.0,
    }
}

pub(super) fn tri(a: [f32; 3], b: [f32; 3], c: [f32; 3], id: u32) -> Triangle {
    Triangle {
        vertices: [a, b, c],
        instance_id: id,
        color: [200, 150, 100],
    }
}

pub(super) fn quad(a: [f32; 3], b: [f32; 3], c: [f32; 3], d: [f32; 3], id: u32) -> Vec<Triangle> {
    vec![tri(a, b, c, id), tri(a, c, d, id)]
}

/// Axis-aligned box as 12 triangles.
pub(super) fn cuboid(lo: [f32; 3], hi: [f32; 3], id: u32) -> Vec<Triangle> {
    let v = |i: usize| {
        [
            if i & 1 == 0 { lo[0] } else { hi[0] },
            if i & 2 == 0 { lo[1] } else { hi[1] },
            if i & 4 == 0 { lo[2] } else { hi[2] },
        ]
    };
    let faces = [
        [0, 1, 3, 2],
        [4, 5, 7, 6],
        [0, 1, 5, 4],
        [2, 3, 7, 6],
        [0, 2, 6, 4],
        [1, 3, 7, 5],
    ];
    faces
        .iter()
        .flat_map(|f| quad(v(f[0]), v(f[1]), v(f[2]), v(f[3]), id))
        .collect()
}

pub(super) fn floor(half: f32, id: u32) -> Vec<Triangle> {
    quad(
        [-half, 0.0, -half],
        [half, 0.0, -half],
        [half, 0.0, half],
        [-half, 0.0, half],
        id,
    )
}

pub(super) fn render(tris: Vec<Triangle>, cam: &Camera) -> FrameBuffers {
    let r = Renderer::new(tris);
    let mut out = FrameBuffers::new(1, 1);
    r.render(cam, &mut out);
    out
}

/// World-frame direction of the camera ray through the centre of pixel (col, row), scaled
/// so that its camera-frame z is 1 (ray parameter = planar depth).
pub(super) fn ray(cam: &Camera, col: u32, row: u32) -> [f64; 3] {
    let k = cam.intrinsics();
    let b = Basis::of(cam);
    let dc = [
        (f64::from(col) + 0.5 - f64::from(k.cx)) / f64::from(k.fx),
        -(f64::from(row) + 0.5 - f64::from(k.cy)) / f64::from(k.fy),
        1.0,
    ];
    [0, 1, 2].map(|i| dc[0] * b.right[i] + dc[1] * b.up[i] + dc[2] * b.forward[i])
}

pub(super) fn add(a: [f32; 3], b: [f64; 3], s: f64) -> [f32; 3] {
    [0, 1, 2].map(|i| (f64::from(a[i]) + s * b[i]) as f32)
}
