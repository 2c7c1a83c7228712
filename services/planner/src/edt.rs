//! The exact Euclidean distance transform of Felzenszwalb and Huttenlocher ("Distance
//! Transforms of Sampled Functions", Theory of Computing 8, 2012): two passes of the 1D
//! lower-envelope-of-parabolas transform, linear in the number of cells.
//!
//! Distances are between cell centres, in cells; multiply by the cell side for metres.

/// The squared Euclidean distance, in cells², from every cell of a `cols` × `rows` row-major
/// grid to the nearest cell where `site` is true; `f64::INFINITY` everywhere when no cell is a
/// site. Exact (not a chamfer approximation) and O(cols · rows).
pub fn squared_edt(cols: usize, rows: usize, site: impl Fn(usize) -> bool) -> Vec<f64> {
    let mut out = Vec::new();
    squared_edt_into(cols, rows, site, &mut out);
    out
}

/// [`squared_edt`] into `out` (resized to `cols * rows`), reusing its allocation.
pub fn squared_edt_into(
    cols: usize,
    rows: usize,
    site: impl Fn(usize) -> bool,
    out: &mut Vec<f64>,
) {
    let n = cols * rows;
    out.clear();
    out.resize(n, f64::INFINITY);
    if n == 0 {
        return;
    }
    // Pass 1, down the columns: the squared distance to the nearest site in the same column.
    // The input is binary, so two sweeps give it exactly; they run over whole rows with one
    // state a column, so memory is read in order.
    let mut last = vec![usize::MAX; cols];
    for r in 0..rows {
        let row = &mut out[r * cols..(r + 1) * cols];
        for (c, v) in row.iter_mut().enumerate() {
            if site(r * cols + c) {
                last[c] = r;
            }
            if last[c] != usize::MAX {
                let d = r - last[c];
                *v = (d * d) as f64;
            }
        }
    }
    let mut next = vec![usize::MAX; cols];
    for r in (0..rows).rev() {
        let row = &mut out[r * cols..(r + 1) * cols];
        for (v, n) in row.iter_mut().zip(next.iter_mut()) {
            if *v == 0.0 {
                *n = r;
            } else if *n != usize::MAX {
                let d = *n - r;
                *v = v.min((d * d) as f64);
            }
        }
    }
    // Pass 2, along each row (contiguous): the lower envelope of parabolas over the column
    // distances.
    let mut scratch = Scratch::new(cols);
    let mut d = vec![0.0; cols];
    for r in 0..rows {
        let row = &mut out[r * cols..(r + 1) * cols];
        scratch.transform(row, &mut d);
        row.copy_from_slice(&d);
    }
}

/// Buffers of the 1D transform: the parabolas of the lower envelope and their boundaries.
struct Scratch {
    v: Vec<usize>,
    z: Vec<f64>,
}

impl Scratch {
    fn new(len: usize) -> Self {
        Scratch {
            v: vec![0; len],
            z: vec![0.0; len + 1],
        }
    }

    /// d[q] = min over p of (q − p)² + f[p]. Samples with f = ∞ contribute no parabola, so
    /// infinite values never enter the arithmetic.
    fn transform(&mut self, f: &[f64], d: &mut [f64]) {
        let n = f.len();
        let (v, z) = (&mut self.v, &mut self.z);
        let mut k: Option<usize> = None;
        for q in 0..n {
            if !f[q].is_finite() {
                continue;
            }
            let fq = f[q] + (q * q) as f64;
            loop {
                match k {
                    None => {
                        k = Some(0);
                        v[0] = q;
                        z[0] = f64::NEG_INFINITY;
                        z[1] = f64::INFINITY;
                        break;
                    }
                    Some(kk) => {
                        let p = v[kk];
                        let s = (fq - (f[p] + (p * p) as f64)) / (2.0 * (q - p) as f64);
                        if s <= z[kk] {
                            k = kk.checked_sub(1);
                            if k.is_none() {
                                // The new parabola is below every earlier one.
                                k = Some(0);
                                v[0] = q;
                                z[0] = f64::NEG_INFINITY;
                                z[1] = f64::INFINITY;
                                break;
                            }
                        } else {
                            v[kk + 1] = q;
                            z[kk + 1] = s;
                            z[kk + 2] = f64::INFINITY;
                            k = Some(kk + 1);
                            break;
                        }
                    }
                }
            }
        }
        let Some(_) = k else {
            d.fill(f64::INFINITY);
            return;
        };
        let mut j = 0;
        for (q, dq) in d.iter_mut().enumerate() {
            let qf = q as f64;
            while z[j + 1] < qf {
                j += 1;
            }
            let p = v[j];
            let diff = qf - p as f64;
            *dq = diff * diff + f[p];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn brute(cols: usize, rows: usize, sites: &[bool]) -> Vec<f64> {
        (0..cols * rows)
            .map(|i| {
                let (c, r) = ((i % cols) as f64, (i / cols) as f64);
                (0..cols * rows)
                    .filter(|&j| sites[j])
                    .map(|j| {
                        let (cj, rj) = ((j % cols) as f64, (j / cols) as f64);
                        (c - cj).powi(2) + (r - rj).powi(2)
                    })
                    .fold(f64::INFINITY, f64::min)
            })
            .collect()
    }

    #[test]
    fn matches_brute_force_on_pseudo_random_grids() {
        let mut state = 0x9E37_79B9_7F4A_7C15_u64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        for trial in 0..60 {
            let cols = 1 + (next() % 23) as usize;
            let rows = 1 + (next() % 19) as usize;
            let density = [2, 5, 20, 60, 100][trial % 5];
            let sites: Vec<bool> = (0..cols * rows).map(|_| next() % 100 < density).collect();
            let got = squared_edt(cols, rows, |i| sites[i]);
            let want = brute(cols, rows, &sites);
            for i in 0..cols * rows {
                assert!(
                    got[i] == want[i],
                    "trial {trial} ({cols}x{rows}) cell {i}: {} vs {}",
                    got[i],
                    want[i]
                );
            }
        }
    }

    #[test]
    fn no_site_is_infinite_and_a_single_site_gives_exact_squares() {
        assert!(squared_edt(4, 3, |_| false).iter().all(|d| d.is_infinite()));
        let d = squared_edt(5, 4, |i| i == 0);
        assert_eq!(d[4], 16.0);
        assert_eq!(d[3 * 5 + 4], 25.0);
        assert_eq!(d[5 + 1], 2.0);
        assert!(squared_edt(0, 3, |_| true).is_empty());
    }
}
