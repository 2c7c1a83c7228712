//! Rasterization of snapped screen triangles: sub-pixel snapping, exact integer edge functions
//! with the top-left fill rule, one exact span per row and the inverse-depth test.

/// Sub-pixel precision of snapped screen coordinates (bits).
const SUB_BITS: u32 = 8;
/// Sub-pixel units per pixel.
const SUB: i64 = 1 << SUB_BITS;
/// Half a pixel in sub-pixel units (pixel centres sit at `k * SUB + HALF_SUB`).
const HALF_SUB: i64 = SUB / 2;

/// Adding and subtracting 1.5 * 2^52 rounds an `f64` of magnitude below 2^51 to the nearest
/// integer (ties to even) without a libm call.
const ROUND_MAGIC: f64 = 6_755_399_441_055_744.0;

/// Rounds a pixel coordinate to sub-pixel units (ties to even).
#[inline]
pub(super) fn snap(px: f64) -> i64 {
    ((px * SUB as f64 + ROUND_MAGIC) - ROUND_MAGIC) as i64
}

/// Inverse planar depth `1/z = p·col + q·row + r` (1/metres) over pixel indices.
#[derive(Debug, Clone, Copy)]
pub(super) struct DepthPlane {
    pub(super) p: f64,
    pub(super) q: f64,
    pub(super) r: f64,
    pub(super) p32: f32,
}

/// Buffers being rasterized into.
pub(super) struct Target<'a> {
    /// Inverse planar depth, 1/metres (larger is nearer).
    pub(super) inv_z: &'a mut [f32],
    /// Winning triangle id + 1, 0 for none.
    pub(super) ids: &'a mut [u32],
    pub(super) width: i64,
    pub(super) height: i64,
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
pub(super) fn raster_triangle(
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

#[cfg(test)]
mod tests {
    use super::super::test_support::*;
    use super::super::*;
    use super::*;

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
}
