//! Summing the bins of a fine histogram into the bins of a coarser one.
//!
//! With centred bins at both resolutions, fine bin `f` (centre `f·δ`, `δ = Δ/r`) lies in coarse
//! bin `floor(f/r + 1/2)`. For odd `r` every fine bin nests in exactly one coarse bin. For even
//! `r` the fine bins with `f ≡ r/2 (mod r)` are centred on a coarse bin edge and straddle it;
//! half of their mass goes to each side (exact for a density that is uniform within the fine
//! bin, and a second-order error in `δ` otherwise). Mass is conserved exactly either way.

use crate::error::{Error, Result};
use crate::grid::{Grid, Spacing};
use crate::histogram::Histogram;
use ndarray::Array3;

/// The coarse bins of fine bin `f` for ratio `r`: one bin, or two halves for a straddler.
fn targets(f: i64, r: i64) -> ([(i64, f64); 2], usize) {
    let num = 2 * f + r;
    let den = 2 * r;
    let c = num.div_euclid(den);
    if r % 2 == 0 && num.rem_euclid(den) == 0 { ([(c - 1, 0.5), (c, 0.5)], 2) } else { ([(c, 1.0), (c, 0.0)], 1) }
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
/// mass goes to the coarse bin holding its centre (straddling fine bins of an even ratio are
/// split equally, see the module docs). The log factor is kept; exact counts are dropped.
///
/// # Errors
/// [`Error::InvalidValue`] when a ratio is 0 or `rθ` does not divide `Nθ`.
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
    let ci0 = targets(g.i0, rxi).0[0].0;
    let ci1 = targets(g.i0 + g.nx as i64 - 1, rxi).0[0].0 + 1;
    let cj0 = targets(g.j0, ryi).0[0].0;
    let cj1 = targets(g.j0 + g.ny as i64 - 1, ryi).0[0].0 + 1;
    let nc = n / rt;
    let spacing = Spacing { dx: g.spacing.dx * rx as f64, dy: g.spacing.dy * ry as f64, angles: nc };
    let grid = Grid { spacing, i0: ci0, nx: (ci1 - ci0 + 1) as usize, j0: cj0, ny: (cj1 - cj0 + 1) as usize };
    let mut values = Array3::<f64>::zeros(grid.shape());
    let scale = 1.0 / (rx * ry * rt) as f64;
    let tt: Vec<_> = (0..n as i64).map(|k| targets(k, rti)).collect();
    for i in 0..g.nx {
        let (ti, ni) = targets(g.i0 + i as i64, rxi);
        for j in 0..g.ny {
            let (tj, nj) = targets(g.j0 + j as i64, ryi);
            for (k, &v) in h.values.slice(ndarray::s![i, j, ..]).iter().enumerate() {
                if v == 0.0 {
                    continue;
                }
                let (tk, nk) = tt[k];
                for &(a, wa) in &ti[..ni] {
                    for &(b, wb) in &tj[..nj] {
                        for &(c, wc) in &tk[..nk] {
                            let ck = c.rem_euclid(nc as i64) as usize;
                            values[[(a - ci0) as usize, (b - cj0) as usize, ck]] += v * wa * wb * wc * scale;
                        }
                    }
                }
            }
        }
    }
    Ok(Histogram { grid, values, log_factor: h.log_factor, counts: None })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn targets_nest_and_split() {
        // r = 3: fine -1, 0, 1 -> coarse 0; 2..4 -> 1.
        assert_eq!(targets(-1, 3).0[0].0, 0);
        assert_eq!(targets(1, 3).0[0].0, 0);
        assert_eq!(targets(2, 3).0[0].0, 1);
        assert_eq!(targets(-2, 3).0[0].0, -1);
        // r = 2: fine 1 (centre δ = Δ/2) straddles coarse 0 and 1.
        let (t, n) = targets(1, 2);
        assert_eq!((n, t[0], t[1]), (2, (0, 0.5), (1, 0.5)));
        assert_eq!(targets(0, 2).1, 1);
        assert_eq!(targets(2, 2).0[0], (1, 1.0));
        let (t, n) = targets(-1, 2);
        assert_eq!((n, t[0].0, t[1].0), (2, -1, 0));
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
    }
}
