//! A camera prepared for one render: validation, vertex transform and frustum outcodes,
//! projection to snapped screen coordinates and each triangle's inverse-depth plane.

use super::camera::{Basis, focal_px};
use super::clip::GUARD_PX;
use super::raster::{DepthPlane, snap};
use super::{Camera, MAX_IMAGE_DIM, TriData, dot, sub};

/// Smallest near-plane distance used, in metres (smaller or negative values are raised to it).
const MIN_NEAR_M: f64 = 1e-4;
/// Triangles whose plane passes closer than this to the camera centre are seen edge-on and
/// skipped (metres).
const MIN_PLANE_DIST_M: f64 = 1e-7;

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
pub(super) const REJECT_MASK: u8 = OUT_NEAR | OUT_FAR | OUT_LEFT | OUT_RIGHT | OUT_TOP | OUT_BOTTOM;
/// A triangle with a vertex carrying one of these bits must be clipped before projection.
pub(super) const CLIP_MASK: u8 = OUT_NEAR | OUT_GUARD;

/// Per-render camera data derived from a valid [`Camera`].
#[derive(Debug, Clone, Copy)]
pub(super) struct View {
    pub(super) basis: Basis,
    pub(super) fx: f64,
    pub(super) fy: f64,
    pub(super) cx: f64,
    pub(super) cy: f64,
    pub(super) near: f64,
    pub(super) far: f64,
    /// `1/far` as stored in the inverse-depth buffer (0 for an infinite far plane).
    pub(super) inv_far: f32,
    pub(super) width: i64,
    pub(super) height: i64,
    /// Outward unit normals (camera frame) of the left, right, top and bottom frustum planes,
    /// which pass through the optical centre.
    pub(super) side_normals: [[f64; 3]; 4],
}

impl View {
    pub(super) fn new(camera: &Camera) -> Option<Self> {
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
    pub(super) fn camera_vertex(&self, v: [f32; 3]) -> CamVert {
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
    pub(super) fn project(&self, p: [f64; 3]) -> (i64, i64) {
        let px = self.cx + self.fx * p[0] / p[2];
        let py = self.cy - self.fy * p[1] / p[2];
        (snap(px), snap(py))
    }

    /// The inverse planar depth of a triangle's plane as an affine function of pixel indices, or
    /// `None` when the plane passes through the optical centre (seen edge-on).
    #[inline]
    pub(super) fn depth_plane(&self, tri: &TriData) -> Option<DepthPlane> {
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

/// A vertex in the camera frame with its outcode and, if unclipped, snapped screen position.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct CamVert {
    /// Camera-frame position, metres.
    pub(super) p: [f64; 3],
    /// Snapped screen column, sub-pixels (valid when `code & CLIP_MASK == 0`).
    pub(super) sx: i64,
    /// Snapped screen row, sub-pixels (valid when `code & CLIP_MASK == 0`).
    pub(super) sy: i64,
    pub(super) code: u8,
}

#[cfg(test)]
mod tests {
    use super::super::camera::Basis;
    use super::super::test_support::*;
    use super::super::*;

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
}
