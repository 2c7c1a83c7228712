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

/// Colour (8-bit RGB) of pixels that see no geometry within the camera's depth range, e.g. through
/// a window or beyond [`Camera::far_m`]; such pixels also get depth 0.0 and instance id 0.
pub const SKY_COLOR: [u8; 3] = [135, 206, 235];

/// Largest supported image width and height, in pixels; a [`Camera`] exceeding it renders an
/// empty frame (see [`Renderer::render`]).
pub const MAX_IMAGE_DIM: u32 = 8192;

/// Unnormalised world-frame direction towards the light used for flat shading.
const LIGHT_DIR: [f64; 3] = [0.4, 1.0, 0.25];
/// Shading factor of a face perpendicular to the light.
const AMBIENT: f64 = 0.45;
/// Shading factor added for a face facing the light (`|n·l| = 1`).
const DIFFUSE: f64 = 0.55;

/// Sub-pixel precision of snapped screen coordinates (bits).
const SUB_BITS: u32 = 8;
/// Sub-pixel units per pixel.
const SUB: i64 = 1 << SUB_BITS;
/// Half a pixel in sub-pixel units (pixel centres sit at `k * SUB + HALF_SUB`).
const HALF_SUB: i64 = SUB / 2;
/// Half-extent of the guard band around the principal point, in pixels. Vertices beyond it are
/// clipped away, which bounds snapped coordinates well below 2^23 sub-pixels so that all edge
/// function arithmetic is exact in `i64` (and in `f64`).
const GUARD_PX: f64 = 16384.0;
/// Most triangles per culling chunk.
const MAX_CHUNK_TRIS: usize = 32;
/// Most distinct vertices per culling chunk.
const MAX_CHUNK_VERTS: usize = 3 * MAX_CHUNK_TRIS;
/// Smallest near-plane distance used, in metres (smaller or negative values are raised to it).
const MIN_NEAR_M: f64 = 1e-4;
/// Triangles whose plane passes closer than this to the camera centre are seen edge-on and
/// skipped (metres).
const MIN_PLANE_DIST_M: f64 = 1e-7;
/// Adding and subtracting 1.5 * 2^52 rounds an `f64` of magnitude below 2^51 to the nearest
/// integer (ties to even) without a libm call.
const ROUND_MAGIC: f64 = 6_755_399_441_055_744.0;

/// Vertex outcode: in front of the near plane.
const OUT_NEAR: u8 = 1;
/// Vertex outcode: beyond the far plane.
const OUT_FAR: u8 = 2;
/// Vertex outcode: left of the image.
const OUT_LEFT: u8 = 4;
/// Vertex outcode: right of the image.
const OUT_RIGHT: u8 = 8;
/// Vertex outcode: above the image.
const OUT_TOP: u8 = 16;
/// Vertex outcode: below the image.
const OUT_BOTTOM: u8 = 32;
/// Vertex outcode: outside the guard band (only meaningful without `OUT_NEAR`).
const OUT_GUARD: u8 = 64;
/// A triangle whose three vertices share one of these bits is invisible.
const REJECT_MASK: u8 = OUT_NEAR | OUT_FAR | OUT_LEFT | OUT_RIGHT | OUT_TOP | OUT_BOTTOM;
/// A triangle with a vertex carrying one of these bits must be clipped before projection.
const CLIP_MASK: u8 = OUT_NEAR | OUT_GUARD;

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

/// A pinhole camera: pose in the world frame and image geometry.
///
/// With yaw ψ and horizon θ the camera axes in the world frame are
/// forward `f = (sin ψ cos θ, −sin θ, cos ψ cos θ)`, right `r = (cos ψ, 0, −sin ψ)` and
/// up `u = (sin ψ sin θ, cos θ, cos ψ sin θ)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// Optical centre, world frame, metres.
    pub position: [f32; 3],
    /// Rotation about +y, degrees; 0 looks along +z, 90 along +x.
    pub yaw_deg: f32,
    /// Pitch, degrees; positive looks down.
    pub horizon_deg: f32,
    /// Image width, pixels (at most [`MAX_IMAGE_DIM`]).
    pub width: u32,
    /// Image height, pixels (at most [`MAX_IMAGE_DIM`]).
    pub height: u32,
    /// Horizontal field of view, degrees, in (0, 180).
    pub hfov_deg: f32,
    /// Near clipping distance (planar depth), metres; values below 1e-4 m are raised to it.
    pub near_m: f32,
    /// Far clipping distance (planar depth), metres; surfaces beyond it are not seen. May be
    /// `f32::INFINITY`.
    pub far_m: f32,
}

/// Pinhole intrinsics of a [`Camera`], in pixels: `fx = (W/2)/tan(hfov/2)`, `fy = fx` (square
/// pixels), `cx = W/2`, `cy = H/2`. The camera-frame ray through the centre of pixel
/// `(col, row)` (row 0 at the top) is `((col+0.5−cx)/fx, −(row+0.5−cy)/fy, 1)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    /// Horizontal focal length, pixels.
    pub fx: f32,
    /// Vertical focal length, pixels (equal to `fx`).
    pub fy: f32,
    /// Principal point column, pixels (`W/2`).
    pub cx: f32,
    /// Principal point row, pixels (`H/2`).
    pub cy: f32,
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
}

/// Camera axes and optical centre in the world frame, in `f64`.
#[derive(Debug, Clone, Copy)]
struct Basis {
    right: [f64; 3],
    up: [f64; 3],
    forward: [f64; 3],
    position: [f64; 3],
}

impl Basis {
    fn of(camera: &Camera) -> Self {
        let (sy, cy) = f64::from(camera.yaw_deg).to_radians().sin_cos();
        let (st, ct) = f64::from(camera.horizon_deg).to_radians().sin_cos();
        Self {
            right: [cy, 0.0, -sy],
            up: [sy * st, ct, cy * st],
            forward: [sy * ct, -st, cy * ct],
            position: camera.position.map(f64::from),
        }
    }

    /// Camera-frame coordinates of a world-frame direction.
    fn rotate_in(&self, d: [f64; 3]) -> [f64; 3] {
        [dot(d, self.right), dot(d, self.up), dot(d, self.forward)]
    }
}

/// Focal length in pixels for an image `width` pixels wide with horizontal FoV `hfov_deg`.
fn focal_px(width: u32, hfov_deg: f32) -> f64 {
    (f64::from(width) / 2.0) / (f64::from(hfov_deg).to_radians() / 2.0).tan()
}

impl Camera {
    /// The pinhole intrinsics (pixels) of this camera's image.
    pub fn intrinsics(&self) -> Intrinsics {
        let f = focal_px(self.width, self.hfov_deg) as f32;
        Intrinsics {
            fx: f,
            fy: f,
            cx: self.width as f32 / 2.0,
            cy: self.height as f32 / 2.0,
            width: self.width,
            height: self.height,
        }
    }

    /// The row-major 4×4 rigid transform `[r u f | position]` mapping camera-frame points
    /// (metres, x right, y up, z forward) to world-frame points (metres).
    pub fn world_from_camera(&self) -> [[f32; 4]; 4] {
        let b = Basis::of(self);
        let mut m = [[0.0f32; 4]; 4];
        for (i, row) in m.iter_mut().take(3).enumerate() {
            *row = [
                b.right[i] as f32,
                b.up[i] as f32,
                b.forward[i] as f32,
                self.position[i],
            ];
        }
        m[3] = [0.0, 0.0, 0.0, 1.0];
        m
    }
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

/// Per-render camera data derived from a valid [`Camera`].
#[derive(Debug, Clone, Copy)]
struct View {
    basis: Basis,
    fx: f64,
    fy: f64,
    cx: f64,
    cy: f64,
    near: f64,
    far: f64,
    /// `1/far` as stored in the inverse-depth buffer (0 for an infinite far plane).
    inv_far: f32,
    width: i64,
    height: i64,
    /// Outward unit normals (camera frame) of the left, right, top and bottom frustum planes,
    /// which pass through the optical centre.
    side_normals: [[f64; 3]; 4],
}

impl View {
    fn new(camera: &Camera) -> Option<Self> {
        let (w, h) = (camera.width, camera.height);
        if w == 0 || h == 0 || w > MAX_IMAGE_DIM || h > MAX_IMAGE_DIM {
            return None;
        }
        let finite_pose = camera.position.iter().all(|c| c.is_finite())
            && camera.yaw_deg.is_finite()
            && camera.horizon_deg.is_finite();
        let hfov = camera.hfov_deg;
        if !finite_pose || !hfov.is_finite() || hfov <= 0.0 || hfov >= 180.0 {
            return None;
        }
        if !camera.near_m.is_finite() || camera.far_m.is_nan() {
            return None;
        }
        let near = f64::from(camera.near_m).max(MIN_NEAR_M);
        let far = f64::from(camera.far_m);
        if far <= near {
            return None;
        }
        let fx = focal_px(w, hfov);
        if !fx.is_finite() || fx <= 0.0 {
            return None;
        }
        let fy = fx;
        let (wf, hf) = (f64::from(w), f64::from(h));
        let (cx, cy) = (wf / 2.0, hf / 2.0);
        let unit = |n: [f64; 3]| {
            let l = dot(n, n).sqrt();
            n.map(|c| c / l)
        };
        Some(Self {
            basis: Basis::of(camera),
            fx,
            fy,
            cx,
            cy,
            near,
            far,
            inv_far: (1.0 / far) as f32,
            width: i64::from(w),
            height: i64::from(h),
            side_normals: [
                unit([-fx, 0.0, -cx]),
                unit([fx, 0.0, -(wf - cx)]),
                unit([0.0, fy, -cy]),
                unit([0.0, -fy, -(hf - cy)]),
            ],
        })
    }

    /// Transforms a world-frame vertex to the camera frame, classifies it and, when it needs no
    /// clipping, projects it to snapped screen coordinates.
    #[inline]
    fn camera_vertex(&self, v: [f32; 3]) -> CamVert {
        let p = self
            .basis
            .rotate_in(sub(v.map(f64::from), self.basis.position));
        let [x, y, z] = p;
        let mut code = 0u8;
        if z < self.near {
            code |= OUT_NEAR;
        }
        if z > self.far {
            code |= OUT_FAR;
        }
        if -self.fx * x - self.cx * z > 0.0 {
            code |= OUT_LEFT;
        }
        if self.fx * x - (self.width as f64 - self.cx) * z > 0.0 {
            code |= OUT_RIGHT;
        }
        if self.fy * y - self.cy * z > 0.0 {
            code |= OUT_TOP;
        }
        if -self.fy * y - (self.height as f64 - self.cy) * z > 0.0 {
            code |= OUT_BOTTOM;
        }
        if (self.fx * x).abs() > GUARD_PX * z || (self.fy * y).abs() > GUARD_PX * z {
            code |= OUT_GUARD;
        }
        let (sx, sy) = if code & CLIP_MASK == 0 {
            self.project(p)
        } else {
            (0, 0)
        };
        CamVert { p, sx, sy, code }
    }

    /// Snapped screen coordinates (sub-pixels) of a camera-frame point with `z > 0` inside the
    /// guard band.
    #[inline]
    fn project(&self, p: [f64; 3]) -> (i64, i64) {
        let px = self.cx + self.fx * p[0] / p[2];
        let py = self.cy - self.fy * p[1] / p[2];
        (snap(px), snap(py))
    }

    /// The inverse planar depth of a triangle's plane as an affine function of pixel indices, or
    /// `None` when the plane passes through the optical centre (seen edge-on).
    #[inline]
    fn depth_plane(&self, tri: &TriData) -> Option<DepthPlane> {
        let n = self.basis.rotate_in(tri.normal);
        let d = tri.offset - dot(tri.normal, self.basis.position);
        if d.abs() < MIN_PLANE_DIST_M {
            return None;
        }
        // On the plane n·p = d with p = z (u, v, 1): 1/z = (n.x u + n.y v + n.z) / d, where
        // u = (col + 0.5 − cx)/fx and v = −(row + 0.5 − cy)/fy.
        let p = n[0] / (self.fx * d);
        let q = -n[1] / (self.fy * d);
        let r = (n[0] * (0.5 - self.cx) / self.fx - n[1] * (0.5 - self.cy) / self.fy + n[2]) / d;
        Some(DepthPlane {
            p,
            q,
            r,
            p32: p as f32,
        })
    }
}

/// Rounds a pixel coordinate to sub-pixel units (ties to even).
#[inline]
fn snap(px: f64) -> i64 {
    ((px * SUB as f64 + ROUND_MAGIC) - ROUND_MAGIC) as i64
}

/// A vertex in the camera frame with its outcode and, if unclipped, snapped screen position.
#[derive(Debug, Clone, Copy, Default)]
struct CamVert {
    /// Camera-frame position, metres.
    p: [f64; 3],
    /// Snapped screen column, sub-pixels (valid when `code & CLIP_MASK == 0`).
    sx: i64,
    /// Snapped screen row, sub-pixels (valid when `code & CLIP_MASK == 0`).
    sy: i64,
    code: u8,
}

/// Inverse planar depth `1/z = p·col + q·row + r` (1/metres) over pixel indices.
#[derive(Debug, Clone, Copy)]
struct DepthPlane {
    p: f64,
    q: f64,
    r: f64,
    p32: f32,
}

/// Buffers being rasterized into.
struct Target<'a> {
    /// Inverse planar depth, 1/metres (larger is nearer).
    inv_z: &'a mut [f32],
    /// Winning triangle id + 1, 0 for none.
    ids: &'a mut [u32],
    width: i64,
    height: i64,
}

/// A clip plane `a·p + d ≤ 0` (inside) in the camera frame.
type ClipPlane = ([f64; 3], f64);

/// Clips a camera-frame triangle against the near plane and the guard band, projects the
/// resulting convex polygon and rasterizes it as a fan.
fn clip_and_raster(
    target: &mut Target<'_>,
    view: &View,
    tri: [[f64; 3]; 3],
    plane: &DepthPlane,
    id: u32,
) {
    const CAP: usize = 8;
    let planes: [ClipPlane; 5] = [
        ([0.0, 0.0, -1.0], view.near),
        ([view.fx, 0.0, -GUARD_PX], 0.0),
        ([-view.fx, 0.0, -GUARD_PX], 0.0),
        ([0.0, view.fy, -GUARD_PX], 0.0),
        ([0.0, -view.fy, -GUARD_PX], 0.0),
    ];
    let mut poly = [[0.0f64; 3]; CAP];
    poly[..3].copy_from_slice(&tri);
    let mut n = 3;
    let mut next = [[0.0f64; 3]; CAP];
    for (a, d) in planes {
        let dist = |p: [f64; 3]| dot(a, p) + d;
        let mut any_out = false;
        let mut any_in = false;
        for p in &poly[..n] {
            if dist(*p) > 0.0 {
                any_out = true;
            } else {
                any_in = true;
            }
        }
        if !any_in {
            return;
        }
        if !any_out {
            continue;
        }
        let mut m = 0;
        for i in 0..n {
            let pc = poly[i];
            let pn = poly[(i + 1) % n];
            let (dc, dn) = (dist(pc), dist(pn));
            let (cin, nin) = (dc <= 0.0, dn <= 0.0);
            if cin && m < CAP {
                next[m] = pc;
                m += 1;
            }
            if cin != nin && m < CAP {
                // Always interpolate from the inside vertex so that triangles sharing this
                // edge compute the bitwise same intersection.
                let (pi, di, po, dout) = if cin {
                    (pc, dc, pn, dn)
                } else {
                    (pn, dn, pc, dc)
                };
                let t = di / (di - dout);
                next[m] = [0, 1, 2].map(|k| pi[k] + t * (po[k] - pi[k]));
                m += 1;
            }
        }
        poly = next;
        n = m;
        if n < 3 {
            return;
        }
    }
    let mut xs = [0i64; CAP];
    let mut ys = [0i64; CAP];
    for i in 0..n {
        (xs[i], ys[i]) = view.project(poly[i]);
    }
    for i in 1..n - 1 {
        raster_triangle(
            target,
            [xs[0], xs[i], xs[i + 1]],
            [ys[0], ys[i], ys[i + 1]],
            plane,
            id,
        );
    }
}

/// Floor division by a positive divisor.
#[inline]
fn floor_div(a: i64, b: i64) -> i64 {
    a.div_euclid(b)
}

/// Ceiling division by a positive divisor.
#[inline]
fn ceil_div(a: i64, b: i64) -> i64 {
    -(-a).div_euclid(b)
}

/// One edge's bound on the covered pixel columns, walked exactly from row to row.
///
/// For an edge constraint `a·i + r_j ≥ 0` with `r_{j+1} = r_j + b`, the bound is a column
/// `q_j` (the first covered column for `a > 0`, the last for `a < 0`) kept as an exact
/// quotient `q` with remainder `rem ∈ [0, |a|)`, so stepping a row costs an add, a compare
/// and a conditional adjustment, with no division.
#[derive(Debug, Clone, Copy)]
struct EdgeWalk {
    q: i64,
    rem: i64,
    dq: i64,
    dr: i64,
    /// `|a|`.
    a: i64,
}

impl EdgeWalk {
    /// A bound that never constrains (lower: far left; upper: far right).
    const fn unbounded(q: i64) -> Self {
        Self {
            q,
            rem: 0,
            dq: 0,
            dr: 0,
            a: 1,
        }
    }

    /// First column `q = ceil(−r/a)` with `a·q + r ≥ 0`, for `a > 0`.
    fn lower(a: i64, r: i64, b: i64) -> Self {
        // −r = a·q − rem, 0 ≤ rem < a; each row −r changes by −b = a·dq + dr.
        let q = ceil_div(-r, a);
        let dq = floor_div(-b, a);
        Self {
            q,
            rem: a * q + r,
            dq,
            dr: -b - a * dq,
            a,
        }
    }

    /// Steps a lower bound to the next row.
    #[inline]
    fn step_lower(&mut self) {
        self.rem -= self.dr;
        self.q += self.dq;
        if self.rem < 0 {
            self.rem += self.a;
            self.q += 1;
        }
    }

    /// Last column `q = floor(r/|a|)` with `a·q + r ≥ 0`, for `a < 0`.
    fn upper(a: i64, r: i64, b: i64) -> Self {
        // r = |a|·q + rem, 0 ≤ rem < |a|; each row r changes by b = |a|·dq + dr.
        let na = -a;
        let q = floor_div(r, na);
        let dq = floor_div(b, na);
        Self {
            q,
            rem: r - na * q,
            dq,
            dr: b - na * dq,
            a: na,
        }
    }

    /// Steps an upper bound to the next row.
    #[inline]
    fn step_upper(&mut self) {
        self.rem += self.dr;
        self.q += self.dq;
        if self.rem >= self.a {
            self.rem -= self.a;
            self.q += 1;
        }
    }
}

/// Rasterizes a screen triangle given in snapped sub-pixel coordinates: exact integer edge
/// functions with the top-left rule, one span per row, depth test on inverse depth.
fn raster_triangle(
    target: &mut Target<'_>,
    mut xs: [i64; 3],
    mut ys: [i64; 3],
    plane: &DepthPlane,
    id: u32,
) {
    let area = (xs[1] - xs[0]) * (ys[2] - ys[0]) - (ys[1] - ys[0]) * (xs[2] - xs[0]);
    if area == 0 {
        return;
    }
    if area < 0 {
        xs.swap(1, 2);
        ys.swap(1, 2);
    }
    let (w, h) = (target.width, target.height);
    // Pixel index ranges whose centres lie within the bounding box, clamped to the image.
    let min_x = xs[0].min(xs[1]).min(xs[2]);
    let max_x = xs[0].max(xs[1]).max(xs[2]);
    let min_y = ys[0].min(ys[1]).min(ys[2]);
    let max_y = ys[0].max(ys[1]).max(ys[2]);
    let i0 = ceil_div(min_x - HALF_SUB, SUB).max(0);
    let i1 = floor_div(max_x - HALF_SUB, SUB).min(w - 1);
    let mut j0 = ceil_div(min_y - HALF_SUB, SUB).max(0);
    let mut j1 = floor_div(max_y - HALF_SUB, SUB).min(h - 1);
    if i0 > i1 || j0 > j1 {
        return;
    }

    // Edge k from vertex k to k+1: E(P) = dx (P.y − a.y) − dy (P.x − a.x) > 0 inside. At the
    // centre of pixel (i, j): E = a·i + b·j + c, with a = −dy·SUB and b = dx·SUB. Top-left
    // edges also own E = 0, so the constraint is E − bias ≥ 0 with bias 0 or 1. A triangle has
    // at most two edges bounding columns from the left (a > 0) and two from the right (a < 0);
    // a horizontal edge (a = 0) bounds the rows instead.
    let mut edges = [(0i64, 0i64, 0i64); 3];
    for (k, edge) in edges.iter_mut().enumerate() {
        let (ax, ay) = (xs[k], ys[k]);
        let (bx, by) = (xs[(k + 1) % 3], ys[(k + 1) % 3]);
        let (dx, dy) = (bx - ax, by - ay);
        let top_left = dy < 0 || (dy == 0 && dx > 0);
        let c = dx * (HALF_SUB - ay) - dy * (HALF_SUB - ax) - i64::from(!top_left);
        *edge = (-dy * SUB, dx * SUB, c);
    }
    for &(a, b, c) in &edges {
        if a == 0 {
            // Horizontal edge: b·j + c ≥ 0 bounds the rows (b ≠ 0: not degenerate).
            if b > 0 {
                j0 = j0.max(ceil_div(-c, b));
            } else if b < 0 {
                j1 = j1.min(floor_div(c, -b));
            }
        }
    }
    if j0 > j1 {
        return;
    }
    let mut lowers = [EdgeWalk::unbounded(i64::MIN / 4); 2];
    let mut uppers = [EdgeWalk::unbounded(i64::MAX / 4); 2];
    let (mut nl, mut nu) = (0, 0);
    for &(a, b, c) in &edges {
        let r0 = b * j0 + c;
        if a > 0 && nl < 2 {
            lowers[nl] = EdgeWalk::lower(a, r0, b);
            nl += 1;
        } else if a < 0 && nu < 2 {
            uppers[nu] = EdgeWalk::upper(a, r0, b);
            nu += 1;
        }
    }

    let p32 = plane.p32;
    for j in j0..=j1 {
        let lo = i0.max(lowers[0].q).max(lowers[1].q);
        let hi = i1.min(uppers[0].q).min(uppers[1].q);
        if lo <= hi {
            let s = (j * w + lo) as usize;
            let len = (hi - lo + 1) as usize;
            let start = (plane.q * j as f64 + plane.r + plane.p * lo as f64) as f32;
            fill_span(
                &mut target.inv_z[s..],
                &mut target.ids[s..],
                len,
                start,
                p32,
                id,
            );
        }
        for e in lowers.iter_mut() {
            e.step_lower();
        }
        for e in uppers.iter_mut() {
            e.step_upper();
        }
    }
}

/// Depth-tests and writes the first `len` pixels of `inv_z`/`ids`: pixel `k` has inverse
/// depth `start + step·k`.
///
/// Written with full-width bit masks and unconditional stores so that it vectorizes.
#[inline]
fn fill_span(inv_z: &mut [f32], ids: &mut [u32], len: usize, start: f32, step: f32, id: u32) {
    let n = len.min(inv_z.len()).min(ids.len());
    let (inv_z, ids) = (&mut inv_z[..n], &mut ids[..n]);
    for k in 0..n {
        // Spans are at most MAX_IMAGE_DIM long, so `k` fits i32 (which converts in SIMD).
        let v = start + step * (k as i32 as f32);
        let old = inv_z[k];
        let write = u32::from(v > old).wrapping_neg();
        inv_z[k] = f32::from_bits((v.to_bits() & write) | (old.to_bits() & !write));
        ids[k] = (id & write) | (ids[k] & !write);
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
    use super::*;

    const W: u32 = 96;
    const H: u32 = 72;

    fn camera(position: [f32; 3], yaw_deg: f32, horizon_deg: f32) -> Camera {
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

    fn tri(a: [f32; 3], b: [f32; 3], c: [f32; 3], id: u32) -> Triangle {
        Triangle {
            vertices: [a, b, c],
            instance_id: id,
            color: [200, 150, 100],
        }
    }

    fn quad(a: [f32; 3], b: [f32; 3], c: [f32; 3], d: [f32; 3], id: u32) -> Vec<Triangle> {
        vec![tri(a, b, c, id), tri(a, c, d, id)]
    }

    /// Axis-aligned box as 12 triangles.
    fn cuboid(lo: [f32; 3], hi: [f32; 3], id: u32) -> Vec<Triangle> {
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

    fn floor(half: f32, id: u32) -> Vec<Triangle> {
        quad(
            [-half, 0.0, -half],
            [half, 0.0, -half],
            [half, 0.0, half],
            [-half, 0.0, half],
            id,
        )
    }

    fn render(tris: Vec<Triangle>, cam: &Camera) -> FrameBuffers {
        let r = Renderer::new(tris);
        let mut out = FrameBuffers::new(1, 1);
        r.render(cam, &mut out);
        out
    }

    /// World-frame direction of the camera ray through the centre of pixel (col, row), scaled
    /// so that its camera-frame z is 1 (ray parameter = planar depth).
    fn ray(cam: &Camera, col: u32, row: u32) -> [f64; 3] {
        let k = cam.intrinsics();
        let b = Basis::of(cam);
        let dc = [
            (f64::from(col) + 0.5 - f64::from(k.cx)) / f64::from(k.fx),
            -(f64::from(row) + 0.5 - f64::from(k.cy)) / f64::from(k.fy),
            1.0,
        ];
        [0, 1, 2].map(|i| dc[0] * b.right[i] + dc[1] * b.up[i] + dc[2] * b.forward[i])
    }

    fn add(a: [f32; 3], b: [f64; 3], s: f64) -> [f32; 3] {
        [0, 1, 2].map(|i| (f64::from(a[i]) + s * b[i]) as f32)
    }

    #[test]
    fn wall_facing_camera_has_exact_depth_and_id() {
        let cam = camera([0.3, 1.5, -0.2], 0.0, 0.0);
        let wall = quad(
            [-20.0, -20.0, 3.7],
            [20.0, -20.0, 3.7],
            [20.0, 20.0, 3.7],
            [-20.0, 20.0, 3.7],
            7,
        );
        let out = render(wall, &cam);
        for (d, id) in out.depth_m.iter().zip(&out.instance) {
            assert!((d - 3.9).abs() < 1e-3, "depth {d}");
            assert_eq!(*id, 7);
        }
    }

    #[test]
    fn wall_facing_rotated_camera_has_exact_depth() {
        for (yaw, horizon, d) in [
            (37.0f32, 0.0f32, 2.5f64),
            (-123.0, 20.0, 6.25),
            (90.0, -35.0, 1.1),
        ] {
            let cam = camera([1.0, 1.2, -2.0], yaw, horizon);
            let b = Basis::of(&cam);
            let c = add(cam.position, b.forward, d);
            let corner = |sr: f64, su: f64| {
                let p = add(c, b.right, 30.0 * sr);
                add(p, b.up, 30.0 * su)
            };
            let wall = quad(
                corner(-1.0, -1.0),
                corner(1.0, -1.0),
                corner(1.0, 1.0),
                corner(-1.0, 1.0),
                3,
            );
            let out = render(wall, &cam);
            for (depth, id) in out.depth_m.iter().zip(&out.instance) {
                assert!(
                    (f64::from(*depth) - d).abs() < 1e-3,
                    "yaw {yaw}: depth {depth} vs {d}"
                );
                assert_eq!(*id, 3);
            }
        }
    }

    #[test]
    fn partial_wall_covers_exactly_the_pixels_whose_rays_hit_it() {
        let cam = camera([0.0, 1.5, 0.0], 0.0, 0.0);
        let (x0, x1, y0, y1, z) = (-0.7f64, 1.3f64, 0.9f64, 2.4f64, 2.0f64);
        let wall = quad(
            [x0 as f32, y0 as f32, z as f32],
            [x1 as f32, y0 as f32, z as f32],
            [x1 as f32, y1 as f32, z as f32],
            [x0 as f32, y1 as f32, z as f32],
            5,
        );
        let out = render(wall, &cam);
        let mut covered = 0;
        for row in 0..H {
            for col in 0..W {
                let dir = ray(&cam, col, row);
                let (x, y) = (z * dir[0], 1.5 + z * dir[1]);
                let i = (row * W + col) as usize;
                let margin = 1e-3;
                if x > x0 + margin && x < x1 - margin && y > y0 + margin && y < y1 - margin {
                    assert_eq!(out.instance[i], 5, "pixel {col},{row}");
                    assert!((f64::from(out.depth_m[i]) - z).abs() < 1e-3);
                    covered += 1;
                } else if x < x0 - margin || x > x1 + margin || y < y0 - margin || y > y1 + margin {
                    assert_eq!(out.instance[i], 0, "pixel {col},{row}");
                    assert_eq!(out.depth_m[i], 0.0);
                }
            }
        }
        assert!(covered > 100);
    }

    /// Checks every pixel against the analytic depth of the floor plane y = 0 (within
    /// `half` of the origin), returning the number of floor pixels.
    fn check_floor(out: &FrameBuffers, cam: &Camera, half: f64, id: u32) -> usize {
        let mut seen = 0;
        let far = f64::from(cam.far_m);
        let mut max_err = 0.0f64;
        for row in 0..cam.height {
            for col in 0..cam.width {
                let i = (row * cam.width + col) as usize;
                let dir = ray(cam, col, row);
                let t = if dir[1] < 0.0 {
                    -f64::from(cam.position[1]) / dir[1]
                } else {
                    f64::INFINITY
                };
                let hx = f64::from(cam.position[0]) + t * dir[0];
                let hz = f64::from(cam.position[2]) + t * dir[2];
                let on_floor = hx.abs() < half - 1e-3 && hz.abs() < half - 1e-3;
                if on_floor && t < far * (1.0 - 1e-4) {
                    let err = (f64::from(out.depth_m[i]) - t).abs();
                    max_err = max_err.max(err);
                    assert!(
                        err < 1e-3,
                        "pixel {col},{row}: depth {} vs {t}",
                        out.depth_m[i]
                    );
                    assert_eq!(out.instance[i], id, "pixel {col},{row}");
                    seen += 1;
                } else if t > far * (1.0 + 1e-4) || t.is_infinite() {
                    assert_eq!(out.depth_m[i], 0.0, "pixel {col},{row}");
                    assert_eq!(out.instance[i], 0, "pixel {col},{row}");
                    assert_eq!(out.rgb[3 * i..3 * i + 3], SKY_COLOR);
                }
            }
        }
        assert!(max_err < 1e-3);
        seen
    }

    #[test]
    fn floor_from_tilted_camera_matches_ray_plane_depth() {
        for yaw in [0.0f32, 33.0, 90.0, 211.0] {
            let cam = camera([0.1, 1.5, 0.2], yaw, 30.0);
            let out = render(floor(200.0, 9), &cam);
            let seen = check_floor(&out, &cam, 200.0, 9);
            assert!(seen > (W * H / 2) as usize, "yaw {yaw}: {seen}");
        }
    }

    #[test]
    fn floor_triangle_crossing_near_plane_has_no_holes() {
        // One big triangle reaching far behind the camera: it must be clipped, not dropped.
        let big = vec![tri(
            [-30.0, 0.0, -30.0],
            [30.0, 0.0, -30.0],
            [0.0, 0.0, 60.0],
            4,
        )];
        for (yaw, horizon) in [(0.0f32, 0.0f32), (0.0, 45.0), (180.0, 60.0), (70.0, 89.0)] {
            let cam = camera([0.0, 1.5, 0.0], yaw, horizon);
            let out = render(big.clone(), &cam);
            let mut seen = 0;
            for row in 0..H {
                for col in 0..W {
                    let dir = ray(&cam, col, row);
                    if dir[1] >= 0.0 {
                        continue;
                    }
                    let t = -1.5 / dir[1];
                    let (hx, hz) = (t * dir[0], t * dir[2]);
                    // Inside the triangle with a margin.
                    let inside = hz > -30.0 + 0.01
                        && hz < 60.0 - 0.01
                        && hx.abs() < (60.0 - hz) / 3.0 - 0.01;
                    if inside && t < 49.9 {
                        let i = (row * W + col) as usize;
                        assert_eq!(
                            out.instance[i], 4,
                            "hole at {col},{row} (yaw {yaw}, horizon {horizon})"
                        );
                        assert!((f64::from(out.depth_m[i]) - t).abs() < 1e-3);
                        seen += 1;
                    }
                }
            }
            assert!(seen > 0);
        }
    }

    #[test]
    fn wall_grazing_the_camera_is_clipped_exactly() {
        // The camera stands 2 cm from a long wall and looks along it, with a tiny near plane,
        // so the wall is clipped by the near plane and by the guard band.
        for near in [0.05f32, 1e-4] {
            let mut cam = camera([0.0, 1.5, 0.0], 0.0, 0.0);
            cam.near_m = near;
            let x = 0.02f64;
            let wall = quad(
                [x as f32, -5.0, -10.0],
                [x as f32, -5.0, 40.0],
                [x as f32, 8.0, 40.0],
                [x as f32, 8.0, -10.0],
                6,
            );
            let out = render(wall, &cam);
            for row in 0..H {
                for col in 0..W {
                    let dir = ray(&cam, col, row);
                    let i = (row * W + col) as usize;
                    if dir[0] <= 0.0 {
                        assert_eq!(out.instance[i], 0);
                        continue;
                    }
                    let t = x / dir[0];
                    let (y, z) = (1.5 + t * dir[1], t * dir[2]);
                    let in_range = t > f64::from(near) * 1.001 && t < 49.9;
                    if y > -5.0 + 1e-3 && y < 8.0 - 1e-3 && z < 40.0 - 1e-3 && in_range {
                        assert_eq!(out.instance[i], 6, "hole at {col},{row}, near {near}");
                        assert!((f64::from(out.depth_m[i]) - t).abs() < 1e-3);
                    }
                }
            }
        }
    }

    #[test]
    fn shared_edges_leave_no_cracks() {
        // A wall tessellated into many irregular triangles (jittered grid) plus a fan.
        let mut tris = Vec::new();
        let n = 13;
        let jitter = |i: usize, j: usize| -> [f32; 3] {
            let h = ((i * 7919 + j * 104_729) % 1000) as f32 / 1000.0 - 0.5;
            let g = ((i * 6151 + j * 31_337) % 1000) as f32 / 1000.0 - 0.5;
            let interior = i > 0 && i < n && j > 0 && j < n;
            let (dx, dy) = if interior {
                (0.3 * h, 0.3 * g)
            } else {
                (0.0, 0.0)
            };
            [
                -6.0 + 12.0 * (i as f32 + dx) / n as f32,
                -4.5 + 12.0 * (j as f32 + dy) / n as f32,
                3.0,
            ]
        };
        for i in 0..n {
            for j in 0..n {
                let (a, b, c, d) = (
                    jitter(i, j),
                    jitter(i + 1, j),
                    jitter(i + 1, j + 1),
                    jitter(i, j + 1),
                );
                if (i + j) % 2 == 0 {
                    tris.extend(quad(a, b, c, d, 1 + (i * n + j) as u32));
                } else {
                    tris.push(tri(a, b, d, 1 + (i * n + j) as u32));
                    tris.push(tri(b, c, d, 1 + (i * n + j) as u32));
                }
            }
        }
        let cam = camera([0.0, 1.5, 0.0], 0.0, 0.0);
        let out = render(tris, &cam);
        for (i, (d, id)) in out.depth_m.iter().zip(&out.instance).enumerate() {
            assert!(*id != 0, "crack at pixel {i}");
            assert!((d - 3.0).abs() < 1e-3);
        }

        let centre = [0.013f32, 1.49, 2.0];
        let k = 37;
        let fan: Vec<Triangle> = (0..k)
            .map(|i| {
                let a0 = i as f32 / k as f32 * std::f32::consts::TAU;
                let a1 = (i + 1) as f32 / k as f32 * std::f32::consts::TAU;
                let rim = |a: f32| [centre[0] + 9.0 * a.cos(), centre[1] + 9.0 * a.sin(), 2.0];
                tri(centre, rim(a0), rim(a1), 1 + i)
            })
            .collect();
        let out = render(fan, &cam);
        assert!(out.instance.iter().all(|id| *id != 0), "crack in fan");
    }

    #[test]
    fn nearer_box_wins_in_instance_and_depth() {
        let near_box = cuboid([-0.3, 1.2, 2.0], [0.3, 1.8, 2.5], 1);
        let far_box = cuboid([-1.0, 0.5, 4.0], [1.0, 2.5, 5.0], 2);
        let cam = camera([0.0, 1.5, 0.0], 0.0, 0.0);
        for order in [true, false] {
            let tris = if order {
                [near_box.clone(), far_box.clone()].concat()
            } else {
                [far_box.clone(), near_box.clone()].concat()
            };
            let out = render(tris, &cam);
            let centre = ((H / 2) * W + W / 2) as usize;
            assert_eq!(out.instance[centre], 1);
            assert!((out.depth_m[centre] - 2.0).abs() < 1e-3);
            // Beside the near box, the far box shows through.
            let side = ((H / 2) * W + W / 2 + 8) as usize;
            assert_eq!(out.instance[side], 2);
            assert!((out.depth_m[side] - 4.0).abs() < 1e-3);
        }
    }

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
    fn surfaces_beyond_far_are_not_seen() {
        let cam = camera([0.0, 1.5, 0.0], 0.0, 0.0);
        let wall = quad(
            [-99.0, -99.0, 60.0],
            [99.0, -99.0, 60.0],
            [99.0, 99.0, 60.0],
            [-99.0, 99.0, 60.0],
            2,
        );
        let out = render(wall.clone(), &cam);
        assert!(out.instance.iter().all(|id| *id == 0));
        assert!(out.depth_m.iter().all(|d| *d == 0.0));
        let mut far = cam;
        far.far_m = f32::INFINITY;
        let out = render(wall, &far);
        assert!(out.instance.iter().all(|id| *id == 2));
        assert!(out.depth_m.iter().all(|d| (d - 60.0).abs() < 1e-3));
    }

    #[test]
    fn invalid_cameras_render_empty_frames() {
        let r = Renderer::new(floor(10.0, 1));
        let good = camera([0.0, 1.5, 0.0], 0.0, 30.0);
        let mut bad = [good; 5];
        bad[0].hfov_deg = 180.0;
        bad[1].position[0] = f32::NAN;
        bad[2].far_m = 0.01;
        bad[3].width = 0;
        bad[4].near_m = f32::INFINITY;
        for cam in bad {
            let mut out = FrameBuffers::new(3, 3);
            r.render(&cam, &mut out);
            assert_eq!((out.width, out.height), (cam.width, cam.height));
            assert_eq!(out.depth_m.len(), pixel_count(cam.width, cam.height));
            assert!(out.instance.iter().all(|id| *id == 0));
        }
    }

    #[test]
    fn world_from_camera_maps_optical_axis_to_forward() {
        for (yaw, horizon) in [(0.0f32, 0.0f32), (90.0, 0.0), (33.0, 30.0), (-140.0, -20.0)] {
            let cam = camera([1.0, 1.5, -2.0], yaw, horizon);
            let m = cam.world_from_camera();
            let apply = |p: [f32; 4]| -> [f32; 3] {
                [0, 1, 2].map(|i| (0..4).map(|k| m[i][k] * p[k]).sum())
            };
            let (ps, pc) = yaw.to_radians().sin_cos();
            let (ts, tc) = horizon.to_radians().sin_cos();
            let f = [ps * tc, -ts, pc * tc];
            let got = apply([0.0, 0.0, 1.0, 1.0]);
            for i in 0..3 {
                assert!((got[i] - (cam.position[i] + f[i])).abs() < 1e-6);
            }
            assert_eq!(apply([0.0, 0.0, 0.0, 1.0]), cam.position);
            assert_eq!(m[3], [0.0, 0.0, 0.0, 1.0]);
            // Right is horizontal; the rotation is orthonormal.
            assert!(m[1][0].abs() < 1e-7);
            for a in 0..3 {
                for b in 0..3 {
                    let d: f32 = (0..3).map(|i| m[i][a] * m[i][b]).sum();
                    assert!((d - if a == b { 1.0 } else { 0.0 }).abs() < 1e-6);
                }
            }
        }
        let cam = camera([0.0; 3], 0.0, 0.0);
        let k = cam.intrinsics();
        assert_eq!((k.cx, k.cy, k.width, k.height), (48.0, 36.0, W, H));
        assert!((k.fx - 48.0).abs() < 1e-4 && k.fx == k.fy);
    }

    #[test]
    fn yaw_90_looks_along_plus_x() {
        let target = cuboid([4.0, 1.0, -0.5], [5.0, 2.0, 0.5], 11);
        let centre = ((H / 2) * W + W / 2) as usize;
        let out = render(target.clone(), &camera([0.0, 1.5, 0.0], 90.0, 0.0));
        assert_eq!(out.instance[centre], 11);
        assert!((out.depth_m[centre] - 4.0).abs() < 1e-3);
        let out = render(target.clone(), &camera([0.0, 1.5, 0.0], 0.0, 0.0));
        assert_eq!(out.instance[centre], 0);
        // Yaw 90: +z is on the camera's left, so a box at +z appears in the left half.
        let left_box = cuboid([-0.5, 1.0, 4.0], [0.5, 2.0, 5.0], 12);
        let out = render(left_box, &camera([0.0, 1.5, 0.0], 45.0, 0.0));
        let row = (H / 2 * W) as usize;
        let cols: Vec<usize> = (0..W as usize)
            .filter(|c| out.instance[row + c] == 12)
            .collect();
        assert!(!cols.is_empty() && cols.iter().all(|c| *c < W as usize / 2));
    }

    #[test]
    fn positive_horizon_looks_down() {
        let count_floor_rows = |horizon: f32| {
            let cam = camera([0.0, 1.5, 0.0], 0.0, horizon);
            let out = render(floor(40.0, 1), &cam);
            let row_has_floor = |r: u32| (0..W).any(|c| out.instance[(r * W + c) as usize] == 1);
            let centre = out.instance[((H / 2) * W + W / 2) as usize] == 1;
            let top_half = (0..H / 2).filter(|r| row_has_floor(*r)).count();
            let bottom_half = (H / 2..H).filter(|r| row_has_floor(*r)).count();
            (centre, top_half, bottom_half)
        };
        // Level: the floor is in the bottom half only.
        let (centre, top, bottom) = count_floor_rows(0.0);
        assert!(!centre && top == 0 && bottom > 0);
        // Looking down: the floor also fills the centre and reaches into the top half.
        let (centre, top, bottom) = count_floor_rows(30.0);
        assert!(centre && top > 0 && bottom == (H / 2) as usize);
        // Looking up: less floor, none at the centre.
        let (centre, top_up, bottom_up) = count_floor_rows(-30.0);
        assert!(!centre && top_up == 0 && bottom_up < bottom);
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

    /// Deterministic pseudo-random numbers for the rasterizer tests.
    struct Lcg(u64);

    impl Lcg {
        fn next(&mut self) -> u64 {
            self.0 = self
                .0
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            self.0 >> 33
        }
        fn range(&mut self, lo: i64, hi: i64) -> i64 {
            lo + (self.next() % (hi - lo) as u64) as i64
        }
    }

    /// Pixels covered by a snapped triangle according to a direct evaluation of the edge
    /// functions at every pixel centre with the top-left rule.
    fn reference_coverage(xs: [i64; 3], ys: [i64; 3], w: i64, h: i64) -> Vec<bool> {
        let area = (xs[1] - xs[0]) * (ys[2] - ys[0]) - (ys[1] - ys[0]) * (xs[2] - xs[0]);
        let mut out = vec![false; (w * h) as usize];
        if area == 0 {
            return out;
        }
        let order = if area > 0 { [0, 1, 2] } else { [0, 2, 1] };
        for j in 0..h {
            for i in 0..w {
                let (px, py) = (i * SUB + HALF_SUB, j * SUB + HALF_SUB);
                out[(j * w + i) as usize] = (0..3).all(|k| {
                    let (a, b) = (order[k], order[(k + 1) % 3]);
                    let (dx, dy) = (xs[b] - xs[a], ys[b] - ys[a]);
                    let e = dx * (py - ys[a]) - dy * (px - xs[a]);
                    e > 0 || (e == 0 && (dy < 0 || (dy == 0 && dx > 0)))
                });
            }
        }
        out
    }

    /// Pixels the rasterizer covers for a snapped triangle.
    fn raster_coverage(xs: [i64; 3], ys: [i64; 3], w: i64, h: i64) -> Vec<bool> {
        let mut inv_z = vec![0.0f32; (w * h) as usize];
        let mut ids = vec![0u32; (w * h) as usize];
        let mut target = Target {
            inv_z: &mut inv_z,
            ids: &mut ids,
            width: w,
            height: h,
        };
        let plane = DepthPlane {
            p: 0.0,
            q: 0.0,
            r: 1.0,
            p32: 0.0,
        };
        raster_triangle(&mut target, xs, ys, &plane, 1);
        ids.iter().map(|id| *id == 1).collect()
    }

    #[test]
    fn rasterizer_matches_direct_edge_function_evaluation() {
        let (w, h) = (37i64, 29i64);
        let mut rng = Lcg(42);
        for case in 0..4000 {
            let coord = |rng: &mut Lcg, extent: i64| -> i64 {
                match case % 4 {
                    // Anywhere, including well outside the image.
                    0 => rng.range(-20 * SUB, (extent + 20) * SUB),
                    // On pixel centres, so that edges pass exactly through many of them.
                    1 => rng.range(-3, extent + 3) * SUB + HALF_SUB,
                    // On pixel corners.
                    2 => rng.range(-3, extent + 3) * SUB,
                    // Small triangles near a random point.
                    _ => rng.range(0, extent * SUB) + rng.range(-SUB, SUB),
                }
            };
            let mut xs = [0i64; 3];
            let mut ys = [0i64; 3];
            for k in 0..3 {
                xs[k] = coord(&mut rng, w);
                ys[k] = coord(&mut rng, h);
            }
            if case % 16 == 5 {
                ys[1] = ys[0]; // horizontal edge
            }
            if case % 16 == 9 {
                xs[2] = xs[1]; // vertical edge
            }
            assert_eq!(
                raster_coverage(xs, ys, w, h),
                reference_coverage(xs, ys, w, h),
                "triangle {xs:?} {ys:?}"
            );
        }
    }

    #[test]
    fn triangulated_region_covers_each_pixel_exactly_once() {
        let (w, h) = (41i64, 31i64);
        let mut rng = Lcg(7);
        for round in 0..6 {
            // A jittered vertex grid over a region larger than the image; on even rounds
            // vertices sit on pixel centres so that shared edges pass through them.
            let n = 9;
            let mut grid = vec![[0i64; 2]; (n + 1) * (n + 1)];
            for gj in 0..=n {
                for gi in 0..=n {
                    let bx = -3 * SUB + (gi as i64) * (w + 6) * SUB / n as i64;
                    let by = -3 * SUB + (gj as i64) * (h + 6) * SUB / n as i64;
                    let interior = gi > 0 && gi < n && gj > 0 && gj < n;
                    let (jx, jy) = if interior {
                        (rng.range(-SUB, SUB), rng.range(-SUB, SUB))
                    } else {
                        (0, 0)
                    };
                    let mut p = [bx + jx, by + jy];
                    if round % 2 == 0 {
                        p = p.map(|c| c.div_euclid(SUB) * SUB + HALF_SUB);
                    }
                    grid[gj * (n + 1) + gi] = p;
                }
            }
            let mut count = vec![0u32; (w * h) as usize];
            for gj in 0..n {
                for gi in 0..n {
                    let v = |a: usize, b: usize| grid[(gj + b) * (n + 1) + gi + a];
                    let (p00, p10, p11, p01) = (v(0, 0), v(1, 0), v(1, 1), v(0, 1));
                    let tris = if (gi + gj + round) % 2 == 0 {
                        [[p00, p10, p11], [p00, p11, p01]]
                    } else {
                        [[p00, p10, p01], [p01, p11, p10]]
                    };
                    for t in tris {
                        let cov = raster_coverage(t.map(|p| p[0]), t.map(|p| p[1]), w, h);
                        for (c, hit) in count.iter_mut().zip(cov) {
                            *c += u32::from(hit);
                        }
                    }
                }
            }
            assert!(count.iter().all(|c| *c == 1), "round {round}: {count:?}");
        }
    }

    #[test]
    fn renderer_is_send_and_sync() {
        fn check<T: Send + Sync>() {}
        check::<Renderer>();
        check::<FrameBuffers>();
    }
}
