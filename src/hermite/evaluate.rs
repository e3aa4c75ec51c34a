//! Evaluating a series: point values, marginals and bin averages on a grid.

use super::functions::HermiteRecurrence;
use super::quadrature::gauss_legendre;
use super::series::Series;
use crate::grid::Grid;
use crate::histogram::Histogram;
use ndarray::{Array2, Array3, Axis};

/// Gauss–Legendre points a bin and axis used by [`Series::bin_averages`] ([conventions, "Accuracy measures"](../../docs/conventions.md#accuracy-measures)).
pub const BIN_POINTS: usize = 8;

/// `(cos kθ, sin kθ)` for `k = 0..n`, by complex multiplication.
pub(crate) fn trig_into(theta: f64, cos: &mut [f64], sin: &mut [f64]) {
    let (s1, c1) = theta.sin_cos();
    let (mut c, mut s) = (1.0, 0.0);
    for k in 0..cos.len() {
        cos[k] = c;
        sin[k] = s;
        // Re-anchor every 16 steps to keep rounding from accumulating.
        if (k + 1) % 16 == 0 {
            let (sk, ck) = ((k + 1) as f64 * theta).sin_cos();
            c = ck;
            s = sk;
        } else {
            let nc = c * c1 - s * s1;
            s = s * c1 + c * s1;
            c = nc;
        }
    }
}

/// `sin z / z`.
fn sinc(z: f64) -> f64 {
    if z.abs() < 1e-8 { 1.0 - z * z / 6.0 } else { z.sin() / z }
}

impl Series {
    /// The density `ρ(x, y, θ)` (including `e^log_factor`).
    pub fn value(&self, x: f64, y: f64, theta: f64) -> f64 {
        self.unscaled_value(x, y, theta) * self.log_factor().exp()
    }

    /// `ρ(x, y, θ) e^{−log_factor}`: the series without its log factor.
    pub fn unscaled_value(&self, x: f64, y: f64, theta: f64) -> f64 {
        let sz = self.sizes();
        let l = self.scale();
        let hx = super::functions::hermite_functions(x / l, sz.nx);
        let hy = super::functions::hermite_functions(y / l, sz.ny);
        let mut c = vec![0.0; sz.nk];
        let mut s = vec![0.0; sz.nk];
        trig_into(theta, &mut c, &mut s);
        let (a, b) = (self.a(), self.b());
        let mut v = 0.0;
        for (i, &hi) in hx.iter().enumerate() {
            for (j, &hj) in hy.iter().enumerate() {
                let w = hi * hj;
                let mut t = 0.0;
                for k in 0..sz.nk {
                    t += a[[i, j, k]] * c[k] + b[[i, j, k]] * s[k];
                }
                v += w * t;
            }
        }
        v
    }

    /// The xy-marginal `∫ ρ dθ = 2π e^λ Σ_ij a_ij0 h_i(x/L) h_j(y/L)`.
    pub fn xy_marginal(&self, x: f64, y: f64) -> f64 {
        let sz = self.sizes();
        let l = self.scale();
        let hx = super::functions::hermite_functions(x / l, sz.nx);
        let hy = super::functions::hermite_functions(y / l, sz.ny);
        let mut v = 0.0;
        for (i, &hi) in hx.iter().enumerate() {
            for (j, &hj) in hy.iter().enumerate() {
                v += hi * hj * self.a()[[i, j, 0]];
            }
        }
        2.0 * std::f64::consts::PI * v * self.log_factor().exp()
    }

    /// The θ-marginal `∫∫ ρ dx dy = e^λ L² Σ_ijk I_i I_j (a_ijk cos kθ + b_ijk sin kθ)` with
    /// `I_n = ∫ h_n` ([`super::hermite_integrals`]).
    pub fn theta_marginal(&self, theta: f64) -> f64 {
        let sz = self.sizes();
        let ix = super::functions::hermite_integrals(sz.nx);
        let iy = super::functions::hermite_integrals(sz.ny);
        let mut c = vec![0.0; sz.nk];
        let mut s = vec![0.0; sz.nk];
        trig_into(theta, &mut c, &mut s);
        let mut v = 0.0;
        for i in (0..sz.nx).step_by(2) {
            for j in (0..sz.ny).step_by(2) {
                for k in 0..sz.nk {
                    v += ix[i] * iy[j] * (self.a()[[i, j, k]] * c[k] + self.b()[[i, j, k]] * s[k]);
                }
            }
        }
        v * self.scale() * self.scale() * self.log_factor().exp()
    }

    /// The series' **bin averages** on `grid` (its integral over each bin divided by the bin
    /// volume; [conventions, "Accuracy measures"](../../docs/conventions.md#accuracy-measures)): Gauss–Legendre with [`BIN_POINTS`] points a
    /// bin in x and y, exact in θ (`(1/Δθ)∫ cos kθ = cos kθ_c · sinc(kΔθ/2)` over a bin centred
    /// at `θ_c`). Separable: three matrix products. The histogram carries the series' log
    /// factor and no counts.
    ///
    /// # Panics
    /// Never: the coefficient arrays are in standard layout by construction.
    pub fn bin_averages(&self, grid: &Grid) -> Histogram {
        let sz = self.sizes();
        let nt = grid.n_theta();
        let ax = self.axis_averages(grid.nx, grid.spacing.dx, |i| grid.x_centre(i), sz.nx);
        let ay = self.axis_averages(grid.ny, grid.spacing.dy, |j| grid.y_centre(j), sz.ny);
        // Angular averages, (nk, Nθ).
        let half = 0.5 * grid.spacing.dtheta();
        let mut ct = Array2::zeros((sz.nk, nt));
        let mut st = Array2::zeros((sz.nk, nt));
        for bt in 0..nt {
            let tc = grid.theta_centre(bt);
            for k in 0..sz.nk {
                let f = sinc(k as f64 * half);
                ct[[k, bt]] = (k as f64 * tc).cos() * f;
                st[[k, bt]] = (k as f64 * tc).sin() * f;
            }
        }
        let a2 = self.a().view().into_shape_with_order((sz.nx * sz.ny, sz.nk)).expect("standard layout");
        let b2 = self.b().view().into_shape_with_order((sz.nx * sz.ny, sz.nk)).expect("standard layout");
        let t1 = a2.dot(&ct) + b2.dot(&st); // (nx·ny, Nθ)
        let t1 = t1.into_shape_with_order((sz.nx, sz.ny, nt)).expect("standard layout");
        // Contract y: for each i, (nby, ny)·(ny, Nθ).
        let mut t2 = Array3::zeros((sz.nx, grid.ny, nt));
        for (i, mut out) in t2.axis_iter_mut(Axis(0)).enumerate() {
            out.assign(&ay.dot(&t1.index_axis(Axis(0), i)));
        }
        let t2 = t2.into_shape_with_order((sz.nx, grid.ny * nt)).expect("standard layout");
        let values = ax.dot(&t2).into_shape_with_order((grid.nx, grid.ny, nt)).expect("standard layout");
        Histogram { grid: *grid, values, log_factor: self.log_factor(), counts: None }
    }

    /// `A[bin, n] = (1/Δ) ∫_bin h_n(x/L) dx` by Gauss–Legendre.
    fn axis_averages(&self, bins: usize, width: f64, centre: impl Fn(usize) -> f64, n: usize) -> Array2<f64> {
        let rule = gauss_legendre(BIN_POINTS);
        let rec = HermiteRecurrence::new(n);
        let mut h = vec![0.0; n];
        let mut out = Array2::zeros((bins, n));
        let inv_l = 1.0 / self.scale();
        for bin in 0..bins {
            let c = centre(bin);
            let mut row = out.row_mut(bin);
            for (&xi, &w) in rule.nodes.iter().zip(&rule.weights) {
                rec.eval_into((c + 0.5 * width * xi) * inv_l, &mut h);
                for k in 0..n {
                    row[k] += 0.5 * w * h[k];
                }
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::Spacing;
    use crate::hermite::Sizes;
    use crate::hermite::test_support::random_series;

    #[test]
    fn bin_average_matches_fine_quadrature() {
        let s = random_series(Sizes::new(5, 4, 3), 0.3, 7);
        let grid = Grid { spacing: Spacing { dx: 0.1, dy: 0.07, angles: 6 }, i0: -4, nx: 8, j0: -3, ny: 7 };
        let h = s.bin_averages(&grid);
        let rule = gauss_legendre(24);
        for &(bx, by, bt) in &[(0usize, 0usize, 0usize), (3, 2, 5), (7, 6, 2), (4, 3, 3)] {
            let (xc, yc, tc) = (grid.x_centre(bx), grid.y_centre(by), grid.theta_centre(bt));
            let (dx, dy, dt) = (grid.spacing.dx, grid.spacing.dy, grid.spacing.dtheta());
            let mut v = 0.0;
            for (&u, &wu) in rule.nodes.iter().zip(&rule.weights) {
                for (&w, &ww) in rule.nodes.iter().zip(&rule.weights) {
                    for (&z, &wz) in rule.nodes.iter().zip(&rule.weights) {
                        v += wu * ww * wz / 8.0 * s.value(xc + 0.5 * dx * u, yc + 0.5 * dy * w, tc + 0.5 * dt * z);
                    }
                }
            }
            let got = h.values[[bx, by, bt]];
            assert!((got - v).abs() < 1e-12 * s.max_abs_coefficient(), "bin ({bx},{by},{bt}): {got} vs {v}");
        }
    }

    #[test]
    fn bin_averages_carry_the_mass() {
        let s = random_series(Sizes::new(6, 6, 4), 0.2, 3);
        let grid = Grid { spacing: Spacing { dx: 0.05, dy: 0.05, angles: 10 }, i0: -40, nx: 81, j0: -40, ny: 81 };
        let h = s.bin_averages(&grid);
        assert!((h.mass() - s.mass()).abs() < 1e-10 * s.mass().abs().max(1.0), "{} vs {}", h.mass(), s.mass());
    }

    #[test]
    fn marginals_integrate_point_values() {
        let s = random_series(Sizes::new(4, 5, 4), 0.4, 11);
        let m = 16;
        let (x, y) = (0.3, -0.2);
        let xy: f64 = (0..m).map(|b| s.value(x, y, 2.0 * std::f64::consts::PI * b as f64 / m as f64)).sum::<f64>()
            * 2.0
            * std::f64::consts::PI
            / m as f64;
        assert!((xy - s.xy_marginal(x, y)).abs() < 1e-12);
        let rule = crate::hermite::quadrature::gauss_hermite_scaled(20);
        let th = 0.7;
        let l = s.scale() * std::f64::consts::SQRT_2;
        let mut v = 0.0;
        for (&u, &wu) in rule.nodes.iter().zip(&rule.weights) {
            for (&w, &ww) in rule.nodes.iter().zip(&rule.weights) {
                v += wu * ww * l * l * s.value(l * u, l * w, th);
            }
        }
        assert!((v - s.theta_marginal(th)).abs() < 1e-12, "{v} vs {}", s.theta_marginal(th));
    }
}
