//! Laguerre–Gauss (angular-momentum) functions of the plane and their relation to products of
//! Hermite functions; the tool that makes the convolution O(N^4) ([hermite-convolution.md §6](../../docs/hermite-convolution.md#6-the-algorithm),
//! last paragraph).
//!
//! For total degree `d` and angular momentum `q` (`|q| ≤ d`, `q ≡ d mod 2`) let
//!
//! `ψ_{d,q}(u, φ) = R_{d,|q|}(u) e^{iqφ}`,
//! `R_{d,α}(u) = π^{−1/2} sqrt(n!/(n+α)!) u^α L_n^{(α)}(u²) e^{−u²/2}`, `n = (d − α)/2`,
//!
//! orthonormal on the plane. Both `{h_i(x) h_{d−i}(y)}` and `{ψ_{d,q}}` are orthonormal bases of
//! the same eigenspace (energy `d`) of the 2-D harmonic oscillator, so
//! `h_i(x) h_{d−i}(y) = Σ_q T^{(d)}_{i,q} ψ_{d,q}` with a unitary `(d+1)×(d+1)` block `T^{(d)}`.
//! A rotation is diagonal on `ψ` — which is what the convolution needs — and a function's angular
//! harmonic `q` on the circle of radius `u` is `Σ_d s_{d,q} R_{d,|q|}(u)`.
//!
//! `T^{(d)}` is computed numerically from the angular harmonics
//! `Ĥ_i(u, q) = (1/M) Σ_b h_i(u cos φ_b) h_{d−i}(u sin φ_b) e^{−iqφ_b} = T_{i,q} R_{d,|q|}(u)`
//! (FFT, `M` the power of two `≥ 2d+1`, exact): for small `d` by the exact projection
//! `T_{i,q} = π Σ_a W_a R_{d,|q|}(√t_a) Ĥ_i(√t_a, q)` on the scaled Gauss–Laguerre rule with
//! `⌊d/2⌋ + 1` nodes, for large `d` by least squares over a few radii (see `compute_block`).
//! The tests check that every block is unitary and reproduces `h_i h_{d−i}` to 1e-12. Blocks are
//! cached process-wide: they depend on `d` only.

use super::functions::HermiteRecurrence;
use super::quadrature::gauss_laguerre_scaled;
use ndarray::Array2;
use rayon::prelude::*;
use rustfft::FftPlanner;
use rustfft::num_complex::Complex64;
use std::f64::consts::PI;
use std::sync::{Arc, Mutex};

/// Index of angular momentum `q` in a degree-`d` block: `s = (q + d)/2`, so `q = 2s − d`.
#[inline]
pub(crate) fn q_of(d: usize, s: usize) -> i64 {
    2 * s as i64 - d as i64
}

/// Radial functions: `table[d][[s, a]] = R_{d,|2s−d|}(us[a])` for `d ≤ dmax`.
pub(crate) fn radial_table(dmax: usize, us: &[f64]) -> Vec<Array2<f64>> {
    let mut table: Vec<Array2<f64>> = (0..=dmax).map(|d| Array2::zeros((d + 1, us.len()))).collect();
    let ln_fact: Vec<f64> = std::iter::once(0.0)
        .chain((1..=dmax).scan(0.0, |acc, k| {
            *acc += (k as f64).ln();
            Some(*acc)
        }))
        .collect();
    let norm = PI.sqrt().recip();
    for (a, &u) in us.iter().enumerate() {
        let t = u * u;
        for alpha in 0..=dmax {
            // φ_n = t^{α/2} e^{−t/2} sqrt(n!/(n+α)!) L_n^{(α)}(t), by the normalised recurrence.
            let af = alpha as f64;
            let mut p0 = if t == 0.0 {
                if alpha == 0 { 1.0 } else { 0.0 }
            } else {
                (0.5 * af * t.ln() - 0.5 * t - 0.5 * ln_fact[alpha]).exp()
            };
            let mut p1 = (1.0 + af - t) * p0 / (1.0 + af).sqrt();
            let mut n = 0usize;
            loop {
                let d = alpha + 2 * n;
                if d > dmax {
                    break;
                }
                let v = p0 * norm;
                table[d][[(d + alpha) / 2, a]] = v;
                table[d][[(d - alpha) / 2, a]] = v;
                // advance: p0 = φ_{n+1}, p1 = φ_{n+2}
                let nf = (n + 1) as f64;
                let p2 = ((2.0 * nf + 1.0 + af - t) * p1 - (nf * (nf + af)).sqrt() * p0)
                    / ((nf + 1.0) * (nf + 1.0 + af)).sqrt();
                p0 = p1;
                p1 = p2;
                n += 1;
            }
        }
    }
    table
}

/// Radii used by the least-squares path of [`compute_block`].
const LS_RADII: usize = 16;

/// One block `T^{(d)}`, shape `(d+1, d+1)`, indexed `[i, s]` (`q = 2s − d`).
///
/// Since `Ĥ_i(u, q) = T_{i,q} R_{d,|q|}(u)` holds at *every* radius, any set of radii determines
/// `T`. Up to `d = 2·LS_RADII − 1` the Gauss–Laguerre projection (exact quadrature) is used;
/// beyond, the least-squares fit `T = Σ_k Ĥ(u_k) R(u_k) / Σ_k R(u_k)²` over `LS_RADII` radii
/// spread over `(0, sqrt(2d+1))` (where every `R_{d,α}` lives), which is exact in exact
/// arithmetic and far cheaper (16 radii instead of `d/2 + 1`).
fn compute_block(d: usize) -> Array2<Complex64> {
    let n_quad = d / 2 + 1;
    let (radii, weights): (Vec<f64>, Vec<f64>) = if n_quad <= LS_RADII {
        let rule = gauss_laguerre_scaled(n_quad);
        (rule.nodes.iter().map(|t| t.sqrt()).collect(), rule.weights.iter().map(|w| PI * w).collect())
    } else {
        let top = (2.0 * d as f64 + 1.0).sqrt();
        ((0..LS_RADII).map(|k| top * (k as f64 + 0.5) / LS_RADII as f64).collect(), vec![1.0; LS_RADII])
    };
    let least_squares = n_quad > LS_RADII;
    let m = (2 * d + 1).next_power_of_two();
    let fft = FftPlanner::<f64>::new().plan_fft_forward(m);
    let rec = HermiteRecurrence::new(d + 1);
    let mut hx = vec![0.0; m * (d + 1)];
    let mut hy = vec![0.0; m * (d + 1)];
    let mut buf = vec![Complex64::new(0.0, 0.0); m];
    let mut out = Array2::<Complex64>::zeros((d + 1, d + 1));
    let mut norm = vec![0.0; d + 1];
    for (&u, &w) in radii.iter().zip(&weights) {
        for b in 0..m {
            let (s, c) = (2.0 * PI * b as f64 / m as f64).sin_cos();
            rec.eval_into(u * c, &mut hx[b * (d + 1)..(b + 1) * (d + 1)]);
            rec.eval_into(u * s, &mut hy[b * (d + 1)..(b + 1) * (d + 1)]);
        }
        let rad = radial_table(d, &[u]).pop().expect("degree d");
        for (s, nv) in norm.iter_mut().enumerate() {
            *nv += rad[[s, 0]] * rad[[s, 0]];
        }
        for i in 0..=d {
            for b in 0..m {
                buf[b] = Complex64::new(hx[b * (d + 1) + i] * hy[b * (d + 1) + d - i], 0.0);
            }
            fft.process(&mut buf);
            for s in 0..=d {
                let idx = q_of(d, s).rem_euclid(m as i64) as usize;
                out[[i, s]] += buf[idx] * (w * rad[[s, 0]] / m as f64);
            }
        }
    }
    if least_squares {
        for mut row in out.rows_mut() {
            for (z, nv) in row.iter_mut().zip(&norm) {
                *z /= *nv;
            }
        }
    }
    out
}

static BLOCKS: Mutex<Vec<Arc<Array2<Complex64>>>> = Mutex::new(Vec::new());

/// The blocks `T^{(0)} .. T^{(dmax)}`, computed once per process (in parallel) and shared.
pub(crate) fn blocks(dmax: usize) -> Vec<Arc<Array2<Complex64>>> {
    let mut cache = BLOCKS.lock().unwrap_or_else(|e| e.into_inner());
    if cache.len() <= dmax {
        let start = cache.len();
        let new: Vec<Arc<Array2<Complex64>>> =
            (start..=dmax).into_par_iter().map(|d| Arc::new(compute_block(d))).collect();
        cache.extend(new);
    }
    cache[..=dmax].to_vec()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hermite::functions::hermite_functions;

    #[test]
    fn blocks_are_unitary() {
        let bl = blocks(120);
        for (d, t) in bl.iter().enumerate().filter(|(d, _)| *d <= 40 || d % 9 == 0) {
            let p = t.dot(&t.t().mapv(|z| z.conj()));
            for i in 0..=d {
                for j in 0..=d {
                    let e = if i == j { 1.0 } else { 0.0 };
                    assert!((p[[i, j]] - e).norm() < 1e-12, "d={d} ({i},{j}) {}", p[[i, j]]);
                }
            }
        }
    }

    #[test]
    fn expansion_reproduces_hermite_products() {
        // h_i(x) h_{d−i}(y) = Σ_q T_{i,q} R_{d,|q|}(u) e^{iqφ} at scattered points.
        let dmax = 64; // exact-projection blocks up to 31, least-squares blocks beyond
        let bl = blocks(dmax);
        for &(x, y) in &[(0.3, -1.2), (2.5, 0.4), (-0.1, -0.05), (3.0, 3.5)] {
            let u = f64::hypot(x, y);
            let phi = f64::atan2(y, x);
            let rad = radial_table(dmax, &[u]);
            let hx = hermite_functions(x, dmax + 1);
            let hy = hermite_functions(y, dmax + 1);
            for d in 0..=dmax {
                for i in 0..=d {
                    let mut v = Complex64::new(0.0, 0.0);
                    for s in 0..=d {
                        v += bl[d][[i, s]] * rad[d][[s, 0]] * Complex64::from_polar(1.0, q_of(d, s) as f64 * phi);
                    }
                    let e = hx[i] * hy[d - i];
                    assert!((v.re - e).abs() < 1e-12 && v.im.abs() < 1e-12, "d={d} i={i}: {v} vs {e}");
                }
            }
        }
    }
}
