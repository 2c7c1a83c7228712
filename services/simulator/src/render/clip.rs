//! Clipping of camera-frame triangles against the near plane and the guard band, before
//! projection.

use super::dot;
use super::raster::{DepthPlane, Target, raster_triangle};
use super::view::View;

/// Half-extent of the guard band around the principal point, in pixels. Vertices beyond it are
/// clipped away, which bounds snapped coordinates well below 2^23 sub-pixels so that all edge
/// function arithmetic is exact in `i64` (and in `f64`).
pub(super) const GUARD_PX: f64 = 16384.0;

/// A clip plane `a·p + d ≤ 0` (inside) in the camera frame.
type ClipPlane = ([f64; 3], f64);

/// Clips a camera-frame triangle against the near plane and the guard band, projects the
/// resulting convex polygon and rasterizes it as a fan.
pub(super) fn clip_and_raster(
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

#[cfg(test)]
mod tests {
    use super::super::test_support::*;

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
}
