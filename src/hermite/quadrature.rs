//! Gauss quadrature rules: Legendre, Hermite and Laguerre.
//!
//! Nodes come from Golub–Welsch (the eigenvalues of the symmetric tridiagonal Jacobi matrix,
//! via nalgebra), refined by Newton's method on the three-term recurrence; weights come from
//! closed formulas in terms of the *normalised* functions (Hermite functions, Laguerre
//! functions), never from eigenvector components, so that they keep full relative accuracy
//! even where they are astronomically small.
//!
//! The Hermite and Laguerre rules are returned **scaled**: their weights already carry the
//! factor `e^{x²}` (resp. `e^{t}`), so `Σ W_a f(x_a) = ∫ f` exactly whenever `f` is
//! `e^{−x²}` (resp. `e^{−t}`) times a polynomial of degree `≤ 2n − 1`. This is how they are used
//! here: the Hermite functions carry their Gaussians themselves ([hermite-convolution.md §5](../../docs/hermite-convolution.md#5-why-it-is-exact)).

use super::functions::hermite_functions;
use nalgebra::DMatrix;

/// A quadrature rule: nodes and weights, nodes ascending.
#[derive(Debug, Clone, PartialEq)]
pub struct Rule {
    /// The nodes, ascending.
    pub nodes: Vec<f64>,
    /// The weights, one a node.
    pub weights: Vec<f64>,
}

/// Eigenvalues of the symmetric tridiagonal matrix with diagonal `diag` and off-diagonal `off`
/// (`off[k]` couples `k` and `k+1`), ascending.
fn tridiagonal_eigenvalues(diag: &[f64], off: &[f64]) -> Vec<f64> {
    let n = diag.len();
    let mut m = DMatrix::<f64>::zeros(n, n);
    for k in 0..n {
        m[(k, k)] = diag[k];
        if k + 1 < n {
            m[(k, k + 1)] = off[k];
            m[(k + 1, k)] = off[k];
        }
    }
    let mut e: Vec<f64> = m.symmetric_eigenvalues().iter().copied().collect();
    e.sort_by(f64::total_cmp);
    e
}

/// Gauss–Legendre on `[−1, 1]` with `n` nodes: exact for polynomials of degree `≤ 2n − 1`;
/// weights `2 / ((1 − x²) P_n'(x)²)`.
///
/// # Panics
/// When `n == 0`.
pub fn gauss_legendre(n: usize) -> Rule {
    assert!(n > 0, "expected at least one node, got 0");
    let off: Vec<f64> = (1..n).map(|k| k as f64 / ((4 * k * k - 1) as f64).sqrt()).collect();
    let mut nodes = tridiagonal_eigenvalues(&vec![0.0; n], &off);
    let legendre = |x: f64| {
        // (P_n, P_{n−1})
        let (mut p0, mut p1) = (1.0, x);
        if n == 1 {
            return (p1, p0);
        }
        for k in 1..n {
            let p2 = ((2 * k + 1) as f64 * x * p1 - k as f64 * p0) / (k + 1) as f64;
            p0 = p1;
            p1 = p2;
        }
        (p1, p0)
    };
    let derivative = |x: f64| {
        let (pn, pm) = legendre(x);
        (pn, n as f64 * (x * pn - pm) / (x * x - 1.0))
    };
    let mut weights = Vec::with_capacity(n);
    for x in nodes.iter_mut() {
        for _ in 0..3 {
            let (p, d) = derivative(*x);
            *x -= p / d;
        }
        let (_, d) = derivative(*x);
        weights.push(2.0 / ((1.0 - *x * *x) * d * d));
    }
    Rule { nodes, weights }
}

/// Gauss–Hermite (weight `e^{−x²}`) with `n` nodes, weights scaled by `e^{x²}`:
/// `W = 1 / (n h_{n−1}(x)²)` (from `w = 2^{n−1} n! √π / (n² H_{n−1}(x)²)`).
/// `Σ W f(x) = ∫ f dx` for `f = e^{−x²} · polynomial of degree ≤ 2n − 1`.
///
/// # Panics
/// When `n == 0`.
pub fn gauss_hermite_scaled(n: usize) -> Rule {
    assert!(n > 0, "expected at least one node, got 0");
    let off: Vec<f64> = (1..n).map(|k| (k as f64 / 2.0).sqrt()).collect();
    let mut nodes = tridiagonal_eigenvalues(&vec![0.0; n], &off);
    let mut weights = Vec::with_capacity(n);
    for x in nodes.iter_mut() {
        // h_n' = sqrt(2n) h_{n−1} − x h_n.
        for _ in 0..3 {
            let h = hermite_functions(*x, n + 1);
            let d = (2.0 * n as f64).sqrt() * h[n - 1] - *x * h[n];
            if d != 0.0 {
                *x -= h[n] / d;
            }
        }
        let h = hermite_functions(*x, n);
        weights.push(1.0 / (n as f64 * h[n - 1] * h[n - 1]));
    }
    Rule { nodes, weights }
}

/// `(e^{−t/2} L_n(t), e^{−t/2} L_{n−1}(t))` by the Laguerre recurrence (`n ≥ 1`).
fn laguerre_functions(n: usize, t: f64) -> (f64, f64) {
    let g = (-0.5 * t).exp();
    let (mut l0, mut l1) = (g, (1.0 - t) * g);
    for k in 1..n {
        let l2 = ((2 * k + 1) as f64 - t) * l1 / (k + 1) as f64 - k as f64 * l0 / (k + 1) as f64;
        l0 = l1;
        l1 = l2;
    }
    (l1, l0)
}

/// Gauss–Laguerre (weight `e^{−t}` on `[0, ∞)`) with `n` nodes, weights scaled by `e^{t}`:
/// `W = t / ((n+1)² (e^{−t/2} L_{n+1}(t))²)`. Golub–Welsch matrix: diagonal `2k+1`,
/// off-diagonal `k` ([hermite-convolution.md §5](../../docs/hermite-convolution.md#5-why-it-is-exact)). `Σ W f(t) = ∫_0^∞ f dt` for
/// `f = e^{−t} · polynomial of degree ≤ 2n − 1`.
///
/// # Panics
/// When `n == 0`.
pub fn gauss_laguerre_scaled(n: usize) -> Rule {
    assert!(n > 0, "expected at least one node, got 0");
    let diag: Vec<f64> = (0..n).map(|k| (2 * k + 1) as f64).collect();
    let off: Vec<f64> = (1..n).map(|k| k as f64).collect();
    let mut nodes = tridiagonal_eigenvalues(&diag, &off);
    let mut weights = Vec::with_capacity(n);
    for t in nodes.iter_mut() {
        // L_n'(t) = n (L_n − L_{n−1}) / t, so the Newton step is t L_n / (n (L_n − L_{n−1})).
        for _ in 0..4 {
            let (ln, lm) = laguerre_functions(n, *t);
            let d = n as f64 * (ln - lm);
            if d != 0.0 {
                *t -= *t * ln / d;
            }
        }
        let (l, _) = laguerre_functions(n + 1, *t);
        weights.push(*t / ((n + 1) as f64 * (n + 1) as f64 * l * l));
    }
    Rule { nodes, weights }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn factorial(k: usize) -> f64 {
        (1..=k).map(|v| v as f64).product()
    }

    #[test]
    fn legendre_exact_to_degree_2n_minus_1() {
        for n in [1, 2, 8, 20] {
            let r = gauss_legendre(n);
            for p in 0..2 * n {
                let q: f64 = r.nodes.iter().zip(&r.weights).map(|(x, w)| w * x.powi(p as i32)).sum();
                let exact = if p % 2 == 1 { 0.0 } else { 2.0 / (p + 1) as f64 };
                assert!((q - exact).abs() < 1e-14, "n={n} p={p}: {q}");
            }
        }
    }

    #[test]
    fn laguerre_exact_to_degree_2n_minus_1() {
        for n in [1, 3, 10, 30] {
            let r = gauss_laguerre_scaled(n);
            for p in 0..(2 * n).min(40) {
                let q: f64 = r.nodes.iter().zip(&r.weights).map(|(t, w)| w * (-t).exp() * t.powi(p as i32)).sum();
                let exact = factorial(p);
                assert!(((q - exact) / exact).abs() < 1e-12, "n={n} p={p}: {q} vs {exact}");
            }
        }
    }

    #[test]
    fn laguerre_large_rule_weights_finite_and_consistent() {
        // Σ W e^{−t} = 1 and Σ W e^{−t} t = 1 for n = 150; every scaled weight finite.
        let r = gauss_laguerre_scaled(150);
        assert!(r.weights.iter().all(|w| w.is_finite() && *w > 0.0));
        let s0: f64 = r.nodes.iter().zip(&r.weights).map(|(t, w)| w * (-t).exp()).sum();
        let s1: f64 = r.nodes.iter().zip(&r.weights).map(|(t, w)| w * (-t).exp() * t).sum();
        assert!((s0 - 1.0).abs() < 1e-11 && (s1 - 1.0).abs() < 1e-11, "{s0} {s1}");
    }

    #[test]
    fn hermite_exact_to_degree_2n_minus_1() {
        for n in [1, 4, 15, 40] {
            let r = gauss_hermite_scaled(n);
            for p in 0..(2 * n).min(30) {
                let q: f64 = r.nodes.iter().zip(&r.weights).map(|(x, w)| w * (-x * x).exp() * x.powi(p as i32)).sum();
                // ∫ x^p e^{−x²} = Γ((p+1)/2) for even p.
                let exact = if p % 2 == 1 {
                    0.0
                } else {
                    std::f64::consts::PI.sqrt() * (1..=p / 2).map(|k| (2 * k - 1) as f64 / 2.0).product::<f64>()
                };
                let size: f64 =
                    r.nodes.iter().zip(&r.weights).map(|(x, w)| (w * (-x * x).exp() * x.powi(p as i32)).abs()).sum();
                assert!((q - exact).abs() < 1e-13 * size.max(1.0), "n={n} p={p}: {q} vs {exact}");
            }
        }
    }
}
