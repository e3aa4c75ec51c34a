//! Orthonormal Hermite functions by their three-term recurrence.
//!
//! `h_n(u) = H_n(u) e^{−u²/2} / sqrt(2^n n! sqrt(π))` (paper §3.2.2; [conventions](../../docs/conventions.md#hermite-fourier-series)), computed
//! only with the recurrence ([hermite-convolution.md §1](../../docs/hermite-convolution.md#1-series-complex-modes-and-the-fourier-transform))
//!
//! `h_0 = π^{−1/4} e^{−u²/2}`, `h_1 = sqrt(2) u h_0`,
//! `h_{n+1} = sqrt(2/(n+1)) u h_n − sqrt(n/(n+1)) h_{n−1}`,
//!
//! never from explicit polynomial coefficients (those cancel catastrophically beyond n ≈ 20).
//! The recurrence stays finite and accurate for the orders used here (hundreds), since every
//! `|h_n| ≤ π^{−1/4}`; for `|u| ≳ 37` the Gaussian underflows and all values are 0, which is
//! correct to far below `f64` resolution for `n < 600`.

use ndarray::Array2;
use std::f64::consts::{PI, SQRT_2};

/// `π^{−1/4}`, the value `h_0(0)`.
pub fn pi_quarter_inv() -> f64 {
    PI.powf(-0.25)
}

/// Recurrence coefficients `(sqrt(2/(n+1)), sqrt(n/(n+1)))` for `n = 0..len`, shared by the
/// hot loops.
#[derive(Debug, Clone)]
pub struct HermiteRecurrence {
    up: Vec<f64>,
    down: Vec<f64>,
}

impl HermiteRecurrence {
    /// Coefficients for evaluating `h_0..h_{n−1}`.
    pub fn new(n: usize) -> HermiteRecurrence {
        let up = (0..n).map(|k| (2.0 / (k as f64 + 1.0)).sqrt()).collect();
        let down = (0..n).map(|k| (k as f64 / (k as f64 + 1.0)).sqrt()).collect();
        HermiteRecurrence { up, down }
    }

    /// Number of functions this recurrence evaluates.
    pub fn len(&self) -> usize {
        self.up.len()
    }

    /// True when it evaluates no function.
    pub fn is_empty(&self) -> bool {
        self.up.is_empty()
    }

    /// Writes `h_n(u) e^{u²/2}` (the Hermite functions without their Gaussian) for
    /// `n = 0..len` into `out`; finite for `|u| ≲ 37`, meant for `|u| ≤ 25`.
    ///
    /// # Panics
    /// When `out.len() < self.len()`.
    #[inline]
    pub fn eval_unscaled_into(&self, u: f64, out: &mut [f64]) {
        self.run(u, pi_quarter_inv(), out);
    }

    #[inline]
    fn run(&self, u: f64, h0: f64, out: &mut [f64]) {
        let n = self.up.len();
        assert!(out.len() >= n, "expected an output of length {n}, got {}", out.len());
        if n == 0 {
            return;
        }
        out[0] = h0;
        if n == 1 {
            return;
        }
        out[1] = SQRT_2 * u * out[0];
        for k in 1..n - 1 {
            out[k + 1] = self.up[k] * u * out[k] - self.down[k] * out[k - 1];
        }
    }

    /// Writes `h_0(u) .. h_{n−1}(u)` into `out[..n]`.
    ///
    /// # Panics
    /// When `out.len() < self.len()`.
    #[inline]
    pub fn eval_into(&self, u: f64, out: &mut [f64]) {
        self.run(u, pi_quarter_inv() * (-0.5 * u * u).exp(), out);
    }
}

/// `h_0(u) .. h_{n−1}(u)`.
///
/// ```
/// use wsdensity::hermite::hermite_functions;
/// let h = hermite_functions(0.0, 3);
/// let q = std::f64::consts::PI.powf(-0.25);
/// assert!((h[0] - q).abs() < 1e-15 && h[1] == 0.0 && (h[2] + q / 2f64.sqrt()).abs() < 1e-15);
/// ```
///
/// They are orthonormal, `∫ h_i h_j du = δ_ij`, which Gauss–Hermite quadrature with enough
/// nodes integrates exactly:
///
/// ```
/// use wsdensity::hermite::{gauss_hermite_scaled, hermite_functions};
/// let n = 12;
/// let rule = gauss_hermite_scaled(n); // exact for e^{−u²}·(degree ≤ 2n − 1)
/// let h: Vec<Vec<f64>> = rule.nodes.iter().map(|&u| hermite_functions(u, n)).collect();
/// for i in 0..n {
///     for j in 0..n {
///         let dot: f64 = rule.weights.iter().zip(&h).map(|(w, hu)| w * hu[i] * hu[j]).sum();
///         assert!((dot - if i == j { 1.0 } else { 0.0 }).abs() < 1e-12, "({i}, {j}): {dot}");
///     }
/// }
/// ```
pub fn hermite_functions(u: f64, n: usize) -> Vec<f64> {
    let mut out = vec![0.0; n];
    HermiteRecurrence::new(n).eval_into(u, &mut out);
    out
}

/// The table `T[p, n] = h_n(points[p])`, shape `(points.len(), n)`.
///
/// # Panics
/// Never: the table is allocated in standard layout.
pub fn hermite_table(points: &[f64], n: usize) -> Array2<f64> {
    let rec = HermiteRecurrence::new(n);
    let mut t = Array2::zeros((points.len(), n));
    for (p, &u) in points.iter().enumerate() {
        rec.eval_into(u, t.row_mut(p).as_slice_mut().expect("standard layout"));
    }
    t
}

/// `∫ h_n(u) du` for `n = 0..len`: `sqrt(2π) (−i)^n h_n(0)` (zero for odd n;
/// [hermite-convolution.md §8](../../docs/hermite-convolution.md#8-identities-the-tests-check)).
pub fn hermite_integrals(len: usize) -> Vec<f64> {
    let h0 = hermite_functions(0.0, len);
    (0..len)
        .map(|n| if n % 2 == 1 { 0.0 } else { (2.0 * PI).sqrt() * if n % 4 == 0 { h0[n] } else { -h0[n] } })
        .collect()
}

/// `∫ u^p h_n(u) du` for `p = 0, 1, 2` and `n = 0..len`, by `u h_n = sqrt((n+1)/2) h_{n+1} +
/// sqrt(n/2) h_{n−1}` applied to [`hermite_integrals`]. Returns `[I, J, K]`.
pub fn hermite_moments(len: usize) -> [Vec<f64>; 3] {
    let i = hermite_integrals(len + 2);
    let raise = |v: &[f64], n: usize| {
        let up = ((n as f64 + 1.0) / 2.0).sqrt() * v.get(n + 1).copied().unwrap_or(0.0);
        let down = if n == 0 { 0.0 } else { (n as f64 / 2.0).sqrt() * v[n - 1] };
        up + down
    };
    let j: Vec<f64> = (0..len + 1).map(|n| raise(&i, n)).collect();
    let k: Vec<f64> = (0..len).map(|n| raise(&j, n)).collect();
    [i[..len].to_vec(), j[..len].to_vec(), k]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hermite::quadrature::gauss_hermite_scaled;

    #[test]
    fn low_orders_match_closed_forms() {
        for &u in &[-2.3, -0.4, 0.0, 0.7, 3.1] {
            let h = hermite_functions(u, 4);
            let g = (-0.5 * u * u).exp() * pi_quarter_inv();
            let closed =
                [g, SQRT_2 * u * g, (2.0 * u * u - 1.0) / SQRT_2 * g, (2.0 * u * u * u - 3.0 * u) / 3f64.sqrt() * g];
            for n in 0..4 {
                assert!((h[n] - closed[n]).abs() < 1e-14, "n={n} u={u}: {} vs {}", h[n], closed[n]);
            }
        }
    }

    #[test]
    fn orthonormal_up_to_order_90() {
        let n = 90;
        let rule = gauss_hermite_scaled(n + 5);
        let t = hermite_table(&rule.nodes, n);
        let gram = t.t().dot(&ndarray::Array2::from_diag(&ndarray::Array1::from(rule.weights.clone()))).dot(&t);
        for i in 0..n {
            for j in 0..n {
                let e = if i == j { 1.0 } else { 0.0 };
                assert!((gram[[i, j]] - e).abs() < 1e-12, "({i},{j}) = {}", gram[[i, j]]);
            }
        }
    }

    #[test]
    fn high_orders_finite_and_bounded() {
        for &u in &[0.0, 5.0, 14.0, 25.0, 40.0] {
            let h = hermite_functions(u, 300);
            assert!(h.iter().all(|v| v.is_finite() && v.abs() <= pi_quarter_inv() + 1e-12), "u={u}");
        }
    }

    #[test]
    fn integrals_match_quadrature() {
        // ∫ f(u) du with u = √2 s turns e^{−u²/2}·poly into e^{−s²}·poly.
        let rule = gauss_hermite_scaled(40);
        let nodes: Vec<f64> = rule.nodes.iter().map(|s| SQRT_2 * s).collect();
        let weights: Vec<f64> = rule.weights.iter().map(|w| SQRT_2 * w).collect();
        let t = hermite_table(&nodes, 12);
        let [i, j, k] = hermite_moments(12);
        for n in 0..12 {
            let mut s = [0.0; 3];
            for (p, (&x, &w)) in nodes.iter().zip(&weights).enumerate() {
                s[0] += w * t[[p, n]];
                s[1] += w * x * t[[p, n]];
                s[2] += w * x * x * t[[p, n]];
            }
            assert!((s[0] - i[n]).abs() < 1e-12 && (s[1] - j[n]).abs() < 1e-12 && (s[2] - k[n]).abs() < 1e-12, "n={n}");
        }
    }
}
