//! Summing the bins of a fine histogram into the bins of a coarser one.
//!
//! With centred bins at both resolutions, fine bin `f` (centre `f·δ`, `δ = Δ/r`) lies in coarse
//! bin `floor(f/r + 1/2)`. For odd `r` every fine bin nests in exactly one coarse bin and the
//! coarse mass is the exact sum. For even `r` the fine bins with `f ≡ r/2 (mod r)` are centred on
//! a coarse bin edge and straddle it. Splitting them equally is a second-order error as large as
//! the convolution's own (it halves the gain of R = 2), so the split follows the linear
//! reconstruction of the density inside the straddling bin from its two neighbours along the
//! axis: the left part is `M/2 − (v₊ − v₋)·δ/16` (`M` its mass, `v±` the neighbours' values),
//! exact for any quadratic density, clamped to `[0, M]`. Mass is conserved exactly either way.
//! The three axes are coarsened one after the other (θ periodically).

use crate::error::{Error, Result};
use crate::grid::{Grid, Spacing};
use crate::histogram::Histogram;
use ndarray::{Array3, Axis};
use rayon::prelude::*;

/// The coarse bin of fine bin `f` for ratio `r`, and whether `f` straddles the edge between
/// coarse bins `c − 1` and `c`.
fn target(f: i64, r: i64) -> (i64, bool) {
    let num = 2 * f + r;
    let den = 2 * r;
    (num.div_euclid(den), r % 2 == 0 && num.rem_euclid(den) == 0)
}

/// Coarsens one line of fine values starting at absolute index `f0` into `out` (starting at
/// absolute coarse index `c0`; `None` for a periodic line of `n` coarse bins starting at 0).
fn coarsen_line(fine: &[f64], f0: i64, r: i64, c0: i64, periodic: bool, out: &mut [f64]) {
    let n = fine.len() as i64;
    let scale = 1.0 / r as f64;
    let at = |m: i64| -> f64 {
        if periodic {
            fine[m.rem_euclid(n) as usize]
        } else if (0..n).contains(&m) {
            fine[m as usize]
        } else {
            0.0
        }
    };
    let nc = out.len() as i64;
    let mut put = |c: i64, v: f64| {
        let i = if periodic { c.rem_euclid(nc) } else { c - c0 };
        out[i as usize] += v * scale;
    };
    for m in 0..n {
        let v = fine[m as usize];
        if v == 0.0 {
            continue;
        }
        let (c, straddles) = target(f0 + m, r);
        if straddles {
            let d = ((at(m + 1) - at(m - 1)) / 16.0).clamp(-0.5 * v.abs(), 0.5 * v.abs());
            put(c - 1, 0.5 * v - d);
            put(c, 0.5 * v + d);
        } else {
            put(c, v);
        }
    }
}

/// Coarsens `values` along `axis` (fine first index `f0`, ratio `r`), giving `nc` coarse bins
/// from `c0`.
fn coarsen_axis(values: &Array3<f64>, axis: usize, f0: i64, r: i64, c0: i64, nc: usize, periodic: bool) -> Array3<f64> {
    let mut shape = [values.shape()[0], values.shape()[1], values.shape()[2]];
    shape[axis] = nc;
    let mut out = Array3::<f64>::zeros(shape);
    let mut line = vec![0.0; values.shape()[axis]];
    let mut res = vec![0.0; nc];
    for (src, mut dst) in values.lanes(Axis(axis)).into_iter().zip(out.lanes_mut(Axis(axis))) {
        if src.iter().all(|v| *v == 0.0) {
            continue;
        }
        line.iter_mut().zip(src.iter()).for_each(|(l, s)| *l = *s);
        res.fill(0.0);
        coarsen_line(&line, f0, r, c0, periodic, &mut res);
        dst.iter_mut().zip(&res).for_each(|(d, s)| *d = *s);
    }
    out
}

/// [`coarsen_axis`] for the x or y axis of standard-layout values seen as `[outer][n][inner]`
/// (`n` fine bins along the axis, `inner` contiguous values per bin): every coarse bin's
/// `inner` values gathered from the fine bins that reach it, whole rows at a time, in parallel
/// over coarse bins. The additions into each value are those of [`coarsen_line`] in the same
/// order (fine bins ascending), so the result is bit for bit the same; the lanes of
/// [`coarsen_axis`] stride through memory and were a tenth of a refined run.
#[allow(clippy::too_many_arguments)] // the geometry of one axis
fn coarsen_rows(fine: &[f64], outer: usize, n: usize, inner: usize, f0: i64, r: i64, c0: i64, nc: usize) -> Vec<f64> {
    let scale = 1.0 / r as f64;
    let mut out = crate::zeroed::written_zeros(outer * nc * inner, 0.0);
    if inner == 0 || nc == 0 {
        return out;
    }
    let row = |o: usize, m: i64| -> Option<&[f64]> {
        (0..n as i64).contains(&m).then(|| &fine[(o * n + m as usize) * inner..][..inner])
    };
    out.par_chunks_mut(inner).enumerate().for_each(|(q, dst)| {
        let (o, c) = (q / nc, c0 + (q % nc) as i64);
        // Fine bins reaching coarse bin c: their centres lie within one coarse bin of it.
        let lo = (c - 1) * r - f0;
        let hi = (c + 1) * r - f0;
        for m in lo.max(0)..=hi.min(n as i64 - 1) {
            let (t, straddles) = target(f0 + m, r);
            let v = row(o, m).expect("m in range");
            if !straddles {
                if t == c {
                    dst.iter_mut().zip(v).for_each(|(d, v)| *d += v * scale);
                }
                continue;
            }
            // Straddling bin between coarse t − 1 and t: the left part to t − 1, the right to t.
            let sign = if t == c {
                1.0
            } else if t - 1 == c {
                -1.0
            } else {
                continue;
            };
            let (prev, next) = (row(o, m - 1), row(o, m + 1));
            for (k, (d, &v)) in dst.iter_mut().zip(v).enumerate() {
                if v == 0.0 {
                    continue;
                }
                let a = next.map_or(0.0, |x| x[k]);
                let b = prev.map_or(0.0, |x| x[k]);
                let h = ((a - b) / 16.0).clamp(-0.5 * v.abs(), 0.5 * v.abs());
                *d += (0.5 * v + sign * h) * scale;
            }
        }
    });
    out
}

/// [`coarsen_axes`] with the same ratio `r` on all three axes (the inverse of
/// [`Spacing::refined`]).
///
/// # Errors
/// As [`coarsen_axes`].
pub fn coarsen(h: &Histogram, r: usize) -> Result<Histogram> {
    coarsen_axes(h, r, r, r)
}

/// The histogram on the spacing `(rx·Δx, ry·Δy, Nθ/rθ)` holding the same mass: each fine bin's
/// mass goes to the coarse bin holding its centre; straddling fine bins of an even ratio are
/// split by linear reconstruction (see the module docs). The log factor is kept; exact counts
/// are dropped.
///
/// # Errors
/// [`Error::InvalidValue`] when a ratio is 0 or `rθ` does not divide `Nθ`.
///
/// # Panics
/// Never: the values are made standard layout first and the coarse shape is the one the
/// coarse grid was built with (the `expect`s restate that).
pub fn coarsen_axes(h: &Histogram, rx: usize, ry: usize, rt: usize) -> Result<Histogram> {
    let g = h.grid;
    let n = g.n_theta();
    if rx == 0 || ry == 0 || rt == 0 || n % rt != 0 {
        return Err(Error::invalid(
            "coarsening",
            "ratio",
            format!("must be positive and divide Nθ = {n}, got {rx}, {ry}, {rt}"),
        ));
    }
    let (rxi, ryi, rti) = (rx as i64, ry as i64, rt as i64);
    let range = |f0: i64, len: usize, r: i64| {
        let (a, sa) = target(f0, r);
        let (b, _) = target(f0 + len as i64 - 1, r);
        let a = if sa { a - 1 } else { a };
        (a, (b - a + 1) as usize)
    };
    let (ci0, cnx) = range(g.i0, g.nx, rxi);
    let (cj0, cny) = range(g.j0, g.ny, ryi);
    let nc = n / rt;
    let spacing = Spacing { dx: g.spacing.dx * rx as f64, dy: g.spacing.dy * ry as f64, angles: nc };
    let grid = Grid::new(spacing, ci0, cnx, cj0, cny)?;
    // x and y by whole rows (ratio 1 is the identity), θ (periodic, contiguous) by lines.
    let std = h.values.as_standard_layout();
    let fine = std.as_slice().expect("standard layout");
    let (nx, ny) = (g.nx, g.ny);
    let v = if rx == 1 { fine.to_vec() } else { coarsen_rows(fine, 1, nx, ny * n, g.i0, rxi, ci0, cnx) };
    let v = if ry == 1 { v } else { coarsen_rows(&v, cnx, ny, n, g.j0, ryi, cj0, cny) };
    let v = Array3::from_shape_vec((cnx, cny, n), v).expect("coarse shape");
    let v = if rt == 1 { v } else { coarsen_axis(&v, 2, 0, rti, 0, nc, true) };
    Ok(Histogram { grid, values: v, log_factor: h.log_factor, counts: None })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn targets_nest_and_split() {
        // r = 3: fine -1, 0, 1 -> coarse 0; 2..4 -> 1.
        assert_eq!(target(-1, 3), (0, false));
        assert_eq!(target(1, 3), (0, false));
        assert_eq!(target(2, 3), (1, false));
        assert_eq!(target(-2, 3), (-1, false));
        // r = 2: fine 1 (centre δ = Δ/2) straddles coarse 0 and 1.
        assert_eq!(target(1, 2), (1, true));
        assert_eq!(target(0, 2), (0, false));
        assert_eq!(target(2, 2), (1, false));
        assert_eq!(target(-1, 2), (0, true));
    }

    /// The row-wise gather of x and y equals the line-wise coarsening bit for bit, for odd and
    /// even ratios, at any grid offset, with empty bins and bins whose neighbours are missing.
    #[test]
    fn rows_match_lines_bit_for_bit() {
        let shape = (11, 9, 4);
        let mut fine = Array3::<f64>::zeros(shape);
        for (n, v) in fine.iter_mut().enumerate() {
            // Zeros, negatives and a spread of magnitudes.
            let h = (n as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15) >> 40;
            *v = if h % 5 == 0 { 0.0 } else { (h % 1000) as f64 / 37.0 - 6.0 };
        }
        let flat = fine.as_slice().unwrap();
        for r in 1..=4i64 {
            for f0 in [-7i64, -2, 0, 3] {
                let range = |len: usize| {
                    let (a, sa) = target(f0, r);
                    let (b, _) = target(f0 + len as i64 - 1, r);
                    let a = if sa { a - 1 } else { a };
                    (a, (b - a + 1) as usize)
                };
                let (c0, nc) = range(shape.0);
                let lines = coarsen_axis(&fine, 0, f0, r, c0, nc, false);
                let rows = coarsen_rows(flat, 1, shape.0, shape.1 * shape.2, f0, r, c0, nc);
                assert!(lines.iter().zip(&rows).all(|(a, b)| a.to_bits() == b.to_bits()), "x: r = {r}, f0 = {f0}");
                let (c0, nc) = range(shape.1);
                let lines = coarsen_axis(&fine, 1, f0, r, c0, nc, false);
                let rows = coarsen_rows(flat, shape.0, shape.1, shape.2, f0, r, c0, nc);
                assert!(lines.iter().zip(&rows).all(|(a, b)| a.to_bits() == b.to_bits()), "y: r = {r}, f0 = {f0}");
            }
        }
    }

    /// No values a bin (an empty y or θ axis) or no coarse bins give an empty result rather
    /// than a zero chunk size, which rayon refuses with a panic (cargo-mutants `92:19`).
    #[test]
    fn rows_of_empty_axes_are_empty() {
        assert!(coarsen_rows(&[], 3, 4, 0, 0, 2, 0, 2).is_empty());
        assert!(coarsen_rows(&[1.0; 60], 3, 4, 5, 0, 2, 0, 0).is_empty());
    }

    #[test]
    fn mass_is_kept() {
        let g = Grid { spacing: Spacing { dx: 0.05, dy: 0.04, angles: 12 }, i0: -5, nx: 9, j0: 2, ny: 7 };
        let mut h = Histogram::zeros(g);
        for (n, v) in h.values.iter_mut().enumerate() {
            *v = ((n * 7919) % 13) as f64;
        }
        for r in [1, 2, 3, 4] {
            let c = coarsen(&h, r).unwrap();
            assert!((c.mass() / h.mass() - 1.0).abs() < 1e-13, "r = {r}");
            assert_eq!(c.grid.spacing.angles, 12 / r);
        }
        assert!(coarsen(&h, 5).is_err());
        // Each ratio is checked on its own (cargo-mutants `158:16`, `158:27`: `||` made `&&`
        // let a single zero through, and a zero ratio divides by zero below).
        for (rx, ry, rt) in [(0, 1, 1), (1, 0, 1), (1, 1, 0), (2, 2, 5)] {
            let msg = coarsen_axes(&h, rx, ry, rt).unwrap_err().to_string();
            assert!(msg.contains("ratio") && msg.contains(&format!("{rx}, {ry}, {rt}")), "{rx} {ry} {rt}: {msg}");
        }
        assert_eq!(coarsen_axes(&h, 3, 1, 4).unwrap().grid.spacing.angles, 3);
    }

    /// The split of straddling bins is exact for a quadratic density: coarsening the exact
    /// fine bin averages gives the exact coarse bin averages, for odd and even ratios.
    #[test]
    fn exact_for_quadratic_densities() {
        // f(x, y, θ) = 2 + x − 3x² + 0.5y + y²  (θ-independent), on a box well inside.
        let prim = |a: f64, b: f64, c: f64, d: f64| {
            let fx = |x: f64| 2.0 * x + x * x / 2.0 - x.powi(3);
            let gx = |x: f64| x;
            let fy = |y: f64| 0.25 * y * y + y.powi(3) / 3.0;
            let gy = |y: f64| y;
            (fx(b) - fx(a)) * (gy(d) - gy(c)) + (gx(b) - gx(a)) * (fy(d) - fy(c))
        };
        let avg = |g: &Grid, i: usize, j: usize| {
            let (x, y) = (g.x_centre(i), g.y_centre(j));
            let (hx, hy) = (g.spacing.dx / 2.0, g.spacing.dy / 2.0);
            prim(x - hx, x + hx, y - hy, y + hy) / (g.spacing.dx * g.spacing.dy)
        };
        let coarse = Spacing { dx: 0.1, dy: 0.2, angles: 4 };
        for r in [2usize, 3, 4] {
            let fine = coarse.refined(r);
            // Fine grid covering coarse bins -3..=3 × -2..=2 exactly (plus straddlers).
            let g =
                Grid { spacing: fine, i0: -(7 * r as i64) / 2, nx: 7 * r + 1, j0: -(5 * r as i64) / 2, ny: 5 * r + 1 };
            let mut h = Histogram::zeros(g);
            for ((i, j, _), v) in h.values.indexed_iter_mut() {
                *v = avg(&g, i, j);
            }
            let c = coarsen(&h, r).unwrap();
            // Interior coarse bins (next to the edges of the fine box a neighbour is missing).
            for ci in 2..c.grid.nx - 2 {
                for cj in 2..c.grid.ny - 2 {
                    let want = avg(&c.grid, ci, cj);
                    for k in 0..c.grid.n_theta() {
                        let got = c.values[[ci, cj, k]];
                        assert!((got - want).abs() < 1e-12 * want.abs().max(1.0), "r = {r}: {got} vs {want}");
                    }
                }
            }
        }
    }
}
