//! The slow, obviously correct twin of [`super::convolve`]: direct quadrature of the
//! convolution integral (paper eq. 1; [hermite-convolution.md §8](../../docs/hermite-convolution.md#8-identities-the-tests-check))
//!
//! `(f1*f2)(x, θ) = ∫ d²ξ ∫_{−π}^{π} dα f1(ξ, α) f2(R(−α)(x − ξ), θ − α)`.
//!
//! In `ξ` the integrand is a Gaussian `e^{−|ξ−c|²/(2σ²)}` with `c = x L1²/(L1²+L2²)`,
//! `σ² = L1²L2²/(L1²+L2²)` (`c = x/2`, `σ = L/√2` for equal scales) times a polynomial of degree
//! `≤ max(N1x, N1y) − 1 + D2` per axis: tensor Gauss–Hermite with `ξ = c + √2 σ s` is exact with
//! enough nodes. In `α` it is a trigonometric polynomial of degree `≤ (K1−1) + (K2−1) + D2`: the
//! uniform (trapezoid) rule with more points than twice that is exact. Cost
//! `O(n_ξ² n_α N²K)` a point — for tests only.

use super::quadrature::gauss_hermite_scaled;
use super::series::Series;
use std::f64::consts::PI;

/// `(f1 * f2)(x, y, θ)` by direct quadrature (including both log factors).
pub fn convolution_reference(f1: &Series, f2: &Series, x: f64, y: f64, theta: f64) -> f64 {
    let (s1, s2) = (f1.sizes(), f2.sizes());
    let d2 = s2.nx + s2.ny - 2;
    let deg = s1.nx.max(s1.ny) - 1 + d2;
    let n_xi = deg / 2 + 2;
    let n_alpha = 2 * ((s1.nk - 1) + (s2.nk - 1) + d2) + 2;
    let (l1, l2) = (f1.scale(), f2.scale());
    let lp2 = l1 * l1 + l2 * l2;
    let (cx, cy) = (x * l1 * l1 / lp2, y * l1 * l1 / lp2);
    let sigma = l1 * l2 / lp2.sqrt();
    let h = std::f64::consts::SQRT_2 * sigma;
    let rule = gauss_hermite_scaled(n_xi);
    let mut total = 0.0;
    for (&u, &wu) in rule.nodes.iter().zip(&rule.weights) {
        for (&v, &wv) in rule.nodes.iter().zip(&rule.weights) {
            let (xi, eta) = (cx + h * u, cy + h * v);
            let mut inner = 0.0;
            for t in 0..n_alpha {
                let alpha = -PI + 2.0 * PI * t as f64 / n_alpha as f64;
                let (s, c) = alpha.sin_cos();
                let (dx, dy) = (x - xi, y - eta);
                // R(−α) (x − ξ)
                let (rx, ry) = (c * dx + s * dy, -s * dx + c * dy);
                inner += f1.unscaled_value(xi, eta, alpha) * f2.unscaled_value(rx, ry, theta - alpha);
            }
            total += wu * wv * h * h * inner * 2.0 * PI / n_alpha as f64;
        }
    }
    total * (f1.log_factor() + f2.log_factor()).exp()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hermite::Sizes;

    fn gaussian(l: f64) -> Series {
        let mut g = Series::zeros(Sizes::cube(1), l);
        g.a_mut()[[0, 0, 0]] = 1.0;
        g
    }

    #[test]
    fn gaussian_times_gaussian_closed_form() {
        // h0 h0 at L1 and L2 convolve to 4π σ² e^{−|x|²/(2(L1²+L2²))}, σ² = L1²L2²/(L1²+L2²).
        for &(l1, l2) in &[(0.25, 0.25), (0.2, 0.45)] {
            let lp2: f64 = l1 * l1 + l2 * l2;
            let s2 = l1 * l1 * l2 * l2 / lp2;
            for &(x, y, t) in &[(0.0, 0.0, 0.0), (0.3, -0.1, 1.0), (-0.5, 0.6, -2.0)] {
                let got = convolution_reference(&gaussian(l1), &gaussian(l2), x, y, t);
                let want = 4.0 * PI * s2 * (-(x * x + y * y) / (2.0 * lp2)).exp();
                assert!((got - want).abs() < 1e-14, "{got} vs {want}");
            }
        }
    }

    #[test]
    fn reference_matches_brute_force_riemann_sum() {
        // A factor with a θ-mode (f1 = g·(1 + 0.5 cos α)) rotating an anisotropic one
        // (f2 = h0(x) h1(y)): the quadrature reference against an independent midpoint sum
        // (200×200 in ξ over [−2, 2]², 64 angles; spectrally accurate for these Gaussians).
        let mut f1 = Series::zeros(Sizes::new(1, 1, 2), 0.3);
        f1.a_mut()[[0, 0, 0]] = 1.0;
        f1.a_mut()[[0, 0, 1]] = 0.5;
        let mut f2 = Series::zeros(Sizes::new(1, 2, 1), 0.3);
        f2.a_mut()[[0, 1, 0]] = 1.0;
        let (x, y, t) = (0.2, 0.1, 0.4);
        // brute force: 200×200 Riemann sum in ξ over [−2, 2]² and 64 α points
        let n = 200;
        let hstep = 4.0 / n as f64;
        let m = 64;
        let mut v = 0.0;
        for i in 0..n {
            for j in 0..n {
                let (xi, eta) = (-2.0 + (i as f64 + 0.5) * hstep, -2.0 + (j as f64 + 0.5) * hstep);
                for k in 0..m {
                    let a = 2.0 * PI * k as f64 / m as f64;
                    let (s, c) = a.sin_cos();
                    let (dx, dy) = (x - xi, y - eta);
                    v += f1.value(xi, eta, a) * f2.value(c * dx + s * dy, -s * dx + c * dy, t - a);
                }
            }
        }
        v *= hstep * hstep * 2.0 * PI / m as f64;
        let got = convolution_reference(&f1, &f2, x, y, t);
        assert!((got - v).abs() < 1e-9, "{got} vs {v}");
    }
}
