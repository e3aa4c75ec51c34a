//! Orthogonal projection of a series onto the Hermite basis at another scale.
//!
//! [`Series::truncate`] projects onto fewer terms at the *same* scale. After a convolution the
//! scale grows to `sqrt(L1² + L2²)`, which may not be where `N` terms represent the density
//! best; [`Series::project`] projects onto `N` terms at any scale `L2`:
//!
//! `a'_{k l m} = Σ_{ij} M^x_{ki} a_{ijm} M^y_{lj}`, `M_{ki} = (1/L2) ∫ h_k(x/L2) h_i(x/L1) dx`,
//!
//! exactly, by Gauss–Hermite quadrature matched to the product Gaussian
//! `e^{−x²(1/L1² + 1/L2²)/2}` (the integrand is that Gaussian times a polynomial of degree
//! `≤ n1 + n2 − 2`). The θ-part is untouched.

use super::functions::hermite_table;
use super::quadrature::gauss_hermite_scaled;
use super::series::{Series, Sizes};
use ndarray::{Array2, Array3, Axis, s};

/// `M[k, i] = (1/L2) ∫ h_k(x/L2) h_i(x/L1) dx` for `k < n2`, `i < n1`.
fn change_of_scale(n1: usize, l1: f64, n2: usize, l2: f64) -> Array2<f64> {
    let sigma = 1.0 / (1.0 / (l1 * l1) + 1.0 / (l2 * l2)).sqrt();
    let h = std::f64::consts::SQRT_2 * sigma;
    let rule = gauss_hermite_scaled((n1 + n2) / 2 + 1);
    let u1: Vec<f64> = rule.nodes.iter().map(|s| h * s / l1).collect();
    let u2: Vec<f64> = rule.nodes.iter().map(|s| h * s / l2).collect();
    let t1 = hermite_table(&u1, n1); // (q, n1)
    let mut t2 = hermite_table(&u2, n2); // (q, n2)
    for (mut row, w) in t2.rows_mut().into_iter().zip(&rule.weights) {
        row *= *w * h / l2;
    }
    t2.t().dot(&t1)
}

impl Series {
    /// The orthogonal projection onto `sizes` terms at scale `scale` (the same function when
    /// `sizes` is large enough; [`Series::truncate`] when `scale` is the series' own).
    ///
    /// # Panics
    /// When a size is zero or the scale is not finite and positive.
    pub fn project(&self, sizes: Sizes, scale: f64) -> Series {
        assert!(!sizes.is_empty(), "expected non-zero sizes, got {sizes}");
        assert!(scale.is_finite() && scale > 0.0, "expected a finite positive scale, got {scale}");
        let own = self.sizes();
        let mx = change_of_scale(own.nx, self.scale(), sizes.nx, scale);
        let my = change_of_scale(own.ny, self.scale(), sizes.ny, scale);
        let kk = own.nk.min(sizes.nk);
        let mut a = Array3::zeros(sizes.shape());
        let mut b = Array3::zeros(sizes.shape());
        for (src, dst) in [(self.a(), &mut a), (self.b(), &mut b)] {
            for k in 0..kk {
                let c = src.index_axis(Axis(2), k);
                dst.slice_mut(s![.., .., k]).assign(&mx.dot(&c).dot(&my.t()));
            }
        }
        Series::from_parts(a, b, scale, self.log_factor())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hermite::test_support::random_series;

    #[test]
    fn same_scale_is_truncation_and_scale_changes_invert() {
        let f = random_series(Sizes::new(5, 4, 3), 0.3, 51);
        let t = f.project(Sizes::new(3, 4, 2), 0.3);
        let d = (t.a() - f.truncate(Sizes::new(3, 4, 2)).a()).mapv(f64::abs).sum();
        assert!(d < 1e-13, "{d}");
        // Up to a nearby scale with many terms and back: the function is recovered.
        let up = f.project(Sizes::new(60, 60, 3), 0.33);
        for &(x, y, th) in &[(0.1, -0.2, 0.3), (0.5, 0.4, -1.0)] {
            assert!((up.value(x, y, th) - f.value(x, y, th)).abs() < 1e-10);
        }
        let back = up.project(f.sizes(), 0.3);
        let e = (back.a() - f.a()).mapv(f64::abs).sum() + (back.b() - f.b()).mapv(f64::abs).sum();
        assert!(e < 1e-9, "{e}");
    }
}
