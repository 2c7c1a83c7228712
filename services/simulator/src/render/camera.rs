//! The public pinhole camera: pose, image geometry, intrinsics and the camera-to-world
//! transform.

use super::dot;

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
    /// Image width, pixels (at most [`MAX_IMAGE_DIM`](super::MAX_IMAGE_DIM)).
    pub width: u32,
    /// Image height, pixels (at most [`MAX_IMAGE_DIM`](super::MAX_IMAGE_DIM)).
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
pub(super) struct Basis {
    pub(super) right: [f64; 3],
    pub(super) up: [f64; 3],
    pub(super) forward: [f64; 3],
    pub(super) position: [f64; 3],
}

impl Basis {
    pub(super) fn of(camera: &Camera) -> Self {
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
    pub(super) fn rotate_in(&self, d: [f64; 3]) -> [f64; 3] {
        [dot(d, self.right), dot(d, self.up), dot(d, self.forward)]
    }
}

/// Focal length in pixels for an image `width` pixels wide with horizontal FoV `hfov_deg`.
pub(super) fn focal_px(width: u32, hfov_deg: f32) -> f64 {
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

#[cfg(test)]
mod tests {
    use super::super::test_support::*;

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
}
