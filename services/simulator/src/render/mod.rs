//! Software renderer for the simulator: RGB, planar depth and instance segmentation.
//!
//! Conventions (AI2-THOR's): world frame with y up and the floor in the x–z plane, left-handed
//! like Unity (x right/east, y up, z forward/north), lengths in metres. The camera frame has x
//! right, y up and z forward (same handedness as the world). Yaw is the rotation about +y in
//! degrees (yaw 0 looks along +z, yaw 90 along +x); the horizon is the camera pitch in degrees,
//! positive looking down.
//!
//! The scene is a triangle soup prepared once by [`Renderer::new`] (flat Lambert shading is
//! baked per triangle, so a face's colour never depends on the view). [`Renderer::render`] then
//! rasterizes it for a [`Camera`] into [`FrameBuffers`]:
//!
//! * chunks of up to 32 triangles of one instance are culled against the view frustum by their
//!   bounding spheres, then triangles by vertex outcodes;
//! * triangles crossing the near plane (or leaving a wide guard band around the image) are
//!   clipped in the camera frame, never dropped;
//! * vertices are snapped to 1/256 pixel and coverage is decided with exact integer edge
//!   functions and the top-left fill rule, so triangles sharing an edge leave no cracks and
//!   never write a pixel twice;
//! * coverage is computed per row as an exact span, and the depth test compares the inverse
//!   planar depth `1/z`, which is affine in pixel coordinates and taken from the triangle's
//!   camera-frame plane (so it stays exact after clipping), evaluated at pixel centres.
//!
//! Rendering is single-threaded, deterministic (bitwise identical output for identical input)
//! and allocation-free once the output buffers have the camera's size.
//!
//! The pieces: `camera` (the public pinhole camera), `view` (a camera prepared for one
//! render: frustum outcodes, projection, depth planes), `prepare` (baked shading and culling
//! chunks), `clip` (near plane and guard band) and `raster` (snapping, edge functions, spans).

mod camera;
mod clip;
mod prepare;
mod raster;
#[cfg(test)]
mod test_support;
mod view;

pub use camera::{Camera, Intrinsics};

use clip::clip_and_raster;
use raster::{Target, raster_triangle};
use view::{CLIP_MASK, CamVert, REJECT_MASK, View};

/// Colour (8-bit RGB) of pixels that see no geometry within the camera's depth range, e.g. through
/// a window or beyond [`Camera::far_m`]; such pixels also get depth 0.0 and instance id 0.
pub const SKY_COLOR: [u8; 3] = [135, 206, 235];

/// Largest supported image width and height, in pixels; a [`Camera`] exceeding it renders an
/// empty frame (see [`Renderer::render`]).
pub const MAX_IMAGE_DIM: u32 = 8192;

/// Most triangles per culling chunk.
const MAX_CHUNK_TRIS: usize = 32;
/// Most distinct vertices per culling chunk.
const MAX_CHUNK_VERTS: usize = 3 * MAX_CHUNK_TRIS;

/// One scene triangle: vertex positions in the world frame (metres), the instance it belongs to
/// (`instance_id > 0`; 0 is reserved for "nothing" in [`FrameBuffers::instance`]) and its base
/// colour (8-bit RGB) before shading. Winding does not matter: triangles are double-sided.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Triangle {
    /// Vertex positions, world frame, metres.
    pub vertices: [[f32; 3]; 3],
    /// Instance (object) id written to the segmentation buffer; must be > 0.
    pub instance_id: u32,
    /// Base colour (8-bit RGB) before shading.
    pub color: [u8; 3],
}

/// Output images of one render, all row-major with row 0 at the top.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameBuffers {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Shaded colour, 8-bit RGB, `height × width × 3` bytes; [`SKY_COLOR`] where nothing is seen.
    pub rgb: Vec<u8>,
    /// Planar depth (camera-frame z of the surface seen at each pixel centre), metres,
    /// `height × width`; 0.0 where nothing is seen.
    pub depth_m: Vec<f32>,
    /// Instance id of the surface seen at each pixel, `height × width`; 0 where nothing is seen.
    pub instance: Vec<u32>,
}

impl FrameBuffers {
    /// Zero-filled buffers for a `width × height` pixel image.
    pub fn new(width: u32, height: u32) -> Self {
        let n = pixel_count(width, height);
        Self {
            width,
            height,
            rgb: vec![0; 3 * n],
            depth_m: vec![0.0; n],
            instance: vec![0; n],
        }
    }

    /// Sets the size to `width × height`, reusing the allocations when they are large enough.
    fn resize(&mut self, width: u32, height: u32) {
        let n = pixel_count(width, height);
        self.width = width;
        self.height = height;
        self.rgb.resize(3 * n, 0);
        self.depth_m.resize(n, 0.0);
        self.instance.resize(n, 0);
    }

    /// Marks every pixel as seeing nothing.
    fn fill_empty(&mut self) {
        self.depth_m.fill(0.0);
        self.instance.fill(0);
        for px in self.rgb.chunks_exact_mut(3) {
            px.copy_from_slice(&SKY_COLOR);
        }
    }
}

fn pixel_count(width: u32, height: u32) -> usize {
    width as usize * height as usize
}

/// A triangle's world-frame plane and its local vertex indices within its chunk.
#[derive(Debug, Clone, Copy)]
struct TriData {
    /// Indices into the chunk's vertices.
    idx: [u8; 3],
    /// Unit normal, world frame.
    normal: [f64; 3],
    /// Plane offset: `normal · x = offset` on the plane, metres.
    offset: f64,
}

/// A group of up to [`MAX_CHUNK_TRIS`] triangles of one instance with a bounding sphere.
#[derive(Debug, Clone, Copy)]
struct Chunk {
    /// Bounding sphere centre, world frame, metres.
    center: [f64; 3],
    /// Bounding sphere radius, metres.
    radius: f64,
    /// Range of the chunk's vertices in `Renderer::verts`.
    vert_start: usize,
    vert_end: usize,
    /// Range of the chunk's triangles in `Renderer::tris`.
    tri_start: usize,
    tri_end: usize,
}

/// What a pixel shows when a given triangle wins it.
#[derive(Debug, Clone, Copy)]
struct PixelValue {
    instance: u32,
    rgb: [u8; 3],
}

/// A scene prepared for rendering: triangles grouped into culling chunks with baked shading.
/// Immutable after construction, so it can be shared across threads (`Send + Sync`).
#[derive(Debug, Clone)]
pub struct Renderer {
    chunks: Vec<Chunk>,
    /// Distinct vertices of every chunk, world frame, metres.
    verts: Vec<[f32; 3]>,
    /// Triangles in draw order; triangle `k` is written as id `k + 1` while rasterizing.
    tris: Vec<TriData>,
    /// Pixel values indexed by triangle id; entry 0 is "nothing".
    lut: Vec<PixelValue>,
}

impl Renderer {
    /// Number of triangles held (input triangles minus the degenerate or non-finite ones).
    pub fn triangle_count(&self) -> usize {
        self.tris.len()
    }

    /// Renders the scene seen by `camera` into `out`, overwriting all of it and resizing it to
    /// the camera's image size if needed: shaded RGB, planar depth in metres (0.0 where nothing
    /// is seen) and instance ids (0 where nothing is seen). No allocation happens once `out`
    /// has had this size.
    ///
    /// A camera with a zero or too large ([`MAX_IMAGE_DIM`]) image size, a non-finite pose, a
    /// field of view outside (0, 180) degrees, a non-finite near distance or a far distance not
    /// beyond the near one sees nothing: every pixel is set to "nothing".
    pub fn render(&self, camera: &Camera, out: &mut FrameBuffers) {
        out.resize(camera.width, camera.height);
        let Some(view) = View::new(camera) else {
            out.fill_empty();
            return;
        };
        // Rasterize into the output buffers: `depth_m` holds the inverse depth 1/z and
        // `instance` the id of the winning triangle (0 = none) until they are resolved.
        out.depth_m.fill(view.inv_far);
        out.instance.fill(0);
        {
            let mut target = Target {
                inv_z: &mut out.depth_m,
                ids: &mut out.instance,
                width: view.width,
                height: view.height,
            };
            let mut cam_verts = [CamVert::default(); MAX_CHUNK_VERTS];
            for chunk in &self.chunks {
                self.draw_chunk(chunk, &view, &mut cam_verts, &mut target);
            }
        }
        let inv_far = view.inv_far;
        for d in out.depth_m.iter_mut() {
            *d = if *d > inv_far { 1.0 / *d } else { 0.0 };
        }
        let none = self.lut[0];
        for (id, rgb) in out.instance.iter_mut().zip(out.rgb.chunks_exact_mut(3)) {
            let v = self.lut.get(*id as usize).copied().unwrap_or(none);
            *id = v.instance;
            rgb.copy_from_slice(&v.rgb);
        }
    }

    fn draw_chunk(
        &self,
        chunk: &Chunk,
        view: &View,
        cam_verts: &mut [CamVert; MAX_CHUNK_VERTS],
        target: &mut Target<'_>,
    ) {
        let c = view.basis.rotate_in(sub(chunk.center, view.basis.position));
        let r = chunk.radius;
        if c[2] + r < view.near || c[2] - r > view.far {
            return;
        }
        if view.side_normals.iter().any(|n| dot(*n, c) > r) {
            return;
        }
        let verts = &self.verts[chunk.vert_start..chunk.vert_end];
        for (dst, v) in cam_verts.iter_mut().zip(verts) {
            *dst = view.camera_vertex(*v);
        }
        let tris = &self.tris[chunk.tri_start..chunk.tri_end];
        for (k, tri) in tris.iter().enumerate() {
            let [a, b, c] = tri.idx.map(|i| cam_verts[usize::from(i)]);
            if a.code & b.code & c.code & REJECT_MASK != 0 {
                continue;
            }
            let Some(plane) = view.depth_plane(tri) else {
                continue;
            };
            // Triangle ids fit u32: the LUT is indexed by them.
            let id = (chunk.tri_start + k + 1) as u32;
            if (a.code | b.code | c.code) & CLIP_MASK == 0 {
                raster_triangle(target, [a.sx, b.sx, c.sx], [a.sy, b.sy, c.sy], &plane, id);
            } else {
                clip_and_raster(target, view, [a.p, b.p, c.p], &plane, id);
            }
        }
    }
}

#[inline]
fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[inline]
fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[inline]
fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

#[cfg(test)]
mod tests {
    use super::test_support::*;
    use super::*;

    #[test]
    fn pixels_without_geometry_are_empty() {
        let cam = camera([0.0, 1.5, 0.0], 0.0, 0.0);
        let out = render(Vec::new(), &cam);
        assert!(out.depth_m.iter().all(|d| *d == 0.0));
        assert!(out.instance.iter().all(|id| *id == 0));
        assert!(out.rgb.chunks_exact(3).all(|c| c == SKY_COLOR));

        // A wall with a window: the window's pixels see nothing.
        let z = 2.0;
        let mut wall = Vec::new();
        wall.extend(quad(
            [-9.0, -9.0, z],
            [9.0, -9.0, z],
            [9.0, 1.0, z],
            [-9.0, 1.0, z],
            8,
        ));
        wall.extend(quad(
            [-9.0, 2.0, z],
            [9.0, 2.0, z],
            [9.0, 9.0, z],
            [-9.0, 9.0, z],
            8,
        ));
        wall.extend(quad(
            [-9.0, 1.0, z],
            [-0.5, 1.0, z],
            [-0.5, 2.0, z],
            [-9.0, 2.0, z],
            8,
        ));
        wall.extend(quad(
            [0.5, 1.0, z],
            [9.0, 1.0, z],
            [9.0, 2.0, z],
            [0.5, 2.0, z],
            8,
        ));
        let out = render(wall, &cam);
        let centre = ((H / 2) * W + W / 2) as usize;
        assert_eq!(out.instance[centre], 0);
        assert_eq!(out.depth_m[centre], 0.0);
        assert_eq!(out.rgb[3 * centre..3 * centre + 3], SKY_COLOR);
        assert_eq!(out.instance[0], 8);
        assert!((out.depth_m[0] - 2.0).abs() < 1e-3);
    }

    #[test]
    fn renders_are_deterministic_and_reuse_buffers() {
        let mut tris = floor(10.0, 1);
        for k in 0..20u32 {
            let x = -4.0 + 0.4 * k as f32;
            let z = 1.0 + 0.37 * (k % 7) as f32;
            tris.extend(cuboid(
                [x, 0.0, z],
                [x + 0.5, 0.3 + 0.1 * (k % 5) as f32, z + 0.6],
                2 + k,
            ));
        }
        let r = Renderer::new(tris);
        let cam = camera([0.2, 1.5, -1.0], 12.0, 25.0);
        let mut a = FrameBuffers::new(W, H);
        r.render(&cam, &mut a);
        let mut b = FrameBuffers::new(5, 7);
        r.render(&camera([3.0, 1.0, 2.0], 200.0, -10.0), &mut b);
        r.render(&cam, &mut b);
        assert_eq!(a.rgb, b.rgb);
        assert_eq!(a.instance, b.instance);
        let bits = |f: &FrameBuffers| f.depth_m.iter().map(|d| d.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&a), bits(&b));
        assert_eq!(
            (b.width, b.height, b.rgb.len()),
            (W, H, (3 * W * H) as usize)
        );
    }

    #[test]
    fn renderer_is_send_and_sync() {
        fn check<T: Send + Sync>() {}
        check::<Renderer>();
        check::<FrameBuffers>();
    }
}
