//! The slow twin: a plain double loop over non-empty bin pairs.

use super::{Kernel, output_grid, reach, splat::Rotation};
use crate::error::Result;
use crate::histogram::Histogram;
use ndarray::Array3;

/// `a * b` by the direct `O(M1·M2)` double loop over non-empty bin pairs, with the same
/// bin-centre model and splat as [`super::convolve`]; no FFT, no round-off clamp.
///
/// Meant for tests and small histograms.
///
/// # Errors
/// [`crate::Error::Mismatch`] when the spacings differ.
pub fn convolve_direct(a: &Histogram, b: &Histogram, kernel: Kernel) -> Result<Histogram> {
    let grid = output_grid(&a.grid, &b.grid, kernel)?;
    let (ox, oy) = reach(&b.grid, kernel);
    let n = grid.n_theta();
    let s = grid.spacing;
    let vol = grid.bin_volume();
    let mut out = Array3::<f64>::zeros(grid.shape());
    let b_points = nonzero_points(b);
    for k in 0..n {
        let rot = Rotation::new(k, n, s.dx, s.dy);
        for &(ux, uy, l, v2) in &b_points {
            let st = kernel.stencil(&rot, ux, uy);
            let m = (k + l) % n;
            for ai in 0..a.grid.nx {
                for aj in 0..a.grid.ny {
                    let v1 = a.values[[ai, aj, k]];
                    if v1 == 0.0 {
                        continue;
                    }
                    let mass = v1 * v2 * vol;
                    for p in 0..st.size {
                        for q in 0..st.size {
                            let oi = (ai as i64 + st.i + p as i64 + ox) as usize;
                            let oj = (aj as i64 + st.j + q as i64 + oy) as usize;
                            out[[oi, oj, m]] += mass * st.w[p][q];
                        }
                    }
                }
            }
        }
    }
    Ok(Histogram { grid, values: out, log_factor: a.log_factor + b.log_factor, counts: None })
}

/// The non-zero bins of `h` as `(x, y, angle index, value)`.
pub(crate) fn nonzero_points(h: &Histogram) -> Vec<(f64, f64, usize, f64)> {
    let mut pts = Vec::new();
    for ((i, j, l), &v) in h.values.indexed_iter() {
        if v != 0.0 {
            pts.push((h.grid.x_centre(i), h.grid.y_centre(j), l, v));
        }
    }
    pts
}
