//! Exact convolution of two Hermite–Fourier series on SE(2) ([hermite-convolution.md §6](../../docs/hermite-convolution.md#6-the-algorithm)).
//!
//! `(f1*f2)(g) = ∫ f1(h) f2(h⁻¹g) dμ(h)`, `f1` on the base side (paper eq. 1). In the
//! frequency domain (FT in position only, `F(ω) = ∫ f(x) e^{−iω·x} d²x`), one θ-mode `m` of the
//! result is
//!
//! `R̂_m(ω) = 2π Σ_p F1_{m+p}(ω) g_{m,p}(|ω|) e^{ipφ_ω}` (§2),
//!
//! where `g_{m,p}` are the angular harmonics of `F2_m`. The result is again a series, at scale
//! `L' = sqrt(L1² + L2²)` (envelope `e^{−(L1²+L2²)|ω|²/2}`), with sizes (§3)
//!
//! * `nx' = N1x + D2`, `ny' = N1y + D2` (`D2 = N2x + N2y − 2`), total degree `≤ D1 + D2`
//!   (`3(N−1)+1` per axis and total `≤ 4(N−1)` for equal `N`); entries beyond are exactly 0,
//! * `nk' = K2` Fourier terms (modes of the distal factor `f2`; `K` for equal sizes).
//!
//! ## Algorithm (O(N^4), exact)
//! Instead of the O(N^5) polar grid of §5–6 this implementation works in the Laguerre–Gauss
//! basis ([`super::laguerre_gauss`]), where rotations are diagonal, as §6 suggests:
//!
//! 1. each θ-mode of each factor, `2π L² Σ c_ij (−i)^{i+j} h_i(Lω_x) h_j(Lω_y)`, is turned block
//!    by block (total degree d) into angular harmonics `F̂(ρ_a, q) = Σ_d s_{d,q} R_{d,|q|}(Lρ_a)`
//!    at the radial nodes `ρ_a` (no angular grid, no FFT);
//! 2. the α-integral becomes a convolution of harmonic sequences:
//!    `R̂_m(ρ_a, q) = 2π Σ_p F̂2_m(ρ_a, p) F̂1_{m+p}(ρ_a, q − p)`;
//! 3. projection (§4) `r_ijm = (i^{i+j}/2π) ∫ R̂_m h_i(L'ω_x) h_j(L'ω_y) d²ω` becomes
//!    `r_ijm = i^{i+j} Σ_q T_{ij,q} S_m(d, −q)` with the radial integrals
//!    `S_m(d, q) = Σ_a W_a R_{d,|q|}(L'ρ_a) R̂_m(ρ_a, q)`, `W_a = w_a e^{t_a} / (2L'²)`, on the
//!    Gauss–Laguerre rule in `t = L'²ρ²` with `⌊Dt/2⌋ + 1` nodes — exact, since every radial
//!    integrand is `e^{−t}` times a polynomial of degree `≤ Dt` in `t`;
//! 4. `a = 2 Re r` (`a_ij0 = Re r_ij0`), `b = −2 Im r`.
//!
//! Step 2 runs in parallel over result modes (rayon, vectorised real arithmetic); the radial
//! integrals of step 3 are one real matrix product `(n_d × nr)·(nr × K)` per angular momentum,
//! and the block transforms one complex matrix product `(rows × (d+1))·((d+1) × K)` per total
//! degree (matrixmultiply via ndarray's `dot`), both batched over all modes and parallel. Cost
//! O(N^4) (measured t ∝ N^3.96 for N = 14…60, [BENCHMARKS-hermite.md](../../docs/BENCHMARKS-hermite.md)).
//!
//! The result is renormalised (coefficients divided by their largest magnitude, log factor
//! raised to match): `λ' = λ1 + λ2 + ln max|coefficient|`.
//!
//! A [`ConvolutionPlan`] holds the radial rule, the radial-function tables and the blocks for
//! one pair of sizes and one scale ratio `L2/L1`; a [`Convolver`] caches plans, so repeated
//! squaring (ratio 1 every time) builds one plan per size.

use super::laguerre_gauss::{blocks, q_of, radial_table};
use super::quadrature::gauss_laguerre_scaled;
use super::series::{Series, Sizes};
use ndarray::{Array2, Array3};
use rayon::prelude::*;
use rustfft::num_complex::Complex64;
use std::collections::HashMap;
use std::f64::consts::PI;
use std::sync::{Arc, Mutex, OnceLock};

const ZERO: Complex64 = Complex64::new(0.0, 0.0);

/// `(−i)^d`.
fn minus_i_pow(d: usize) -> Complex64 {
    match d % 4 {
        0 => Complex64::new(1.0, 0.0),
        1 => Complex64::new(0.0, -1.0),
        2 => Complex64::new(-1.0, 0.0),
        _ => Complex64::new(0.0, 1.0),
    }
}

/// The output sizes of `f1 * f2` for factor sizes `s1` (base side) and `s2`
/// ([hermite-convolution.md §3](../../docs/hermite-convolution.md#3-sizes-of-the-result)).
pub fn convolution_sizes(s1: Sizes, s2: Sizes) -> Sizes {
    let d2 = s2.nx + s2.ny - 2;
    Sizes { nx: s1.nx + d2, ny: s1.ny + d2, nk: s2.nk }
}

/// Everything a convolution of two series of given sizes and scale ratio needs, computed once.
#[derive(Debug)]
pub struct ConvolutionPlan {
    s1: Sizes,
    s2: Sizes,
    ratio: f64,
    out: Sizes,
    d1: usize,
    d2: usize,
    dt: usize,
    /// Number of radial nodes.
    nr: usize,
    /// `rad1[d][[s, a]] = R_{d,|q|}(L1 ρ_a)` (argument `λ1 √t_a`, `λ1 = L1/L'`).
    rad1: Vec<Array2<f64>>,
    /// The same for the distal factor at `L2 ρ_a`.
    rad2: Vec<Array2<f64>>,
    /// `wq[α][[k, a]] = W_a R_{α+2k, α}(L' ρ_a)` (scaled Laguerre weights, without
    /// `1/(2L'²)`), for the radial projection of angular momentum `±α` as one matrix product.
    wq: Vec<Array2<f64>>,
    blocks: Vec<Arc<Array2<Complex64>>>,
    /// Real and imaginary parts of the output rows `lo..=hi` of each block (entries of `T` are
    /// purely real or purely imaginary), for the final matrix products.
    out_blocks: Vec<(Array2<f64>, Array2<f64>)>,
}

impl ConvolutionPlan {
    /// A plan for `f1 * f2` with `f1` of sizes `s1`, `f2` of sizes `s2` and `L2/L1 = ratio`.
    ///
    /// # Panics
    /// When a size is zero or the ratio is not finite and positive.
    pub fn new(s1: Sizes, s2: Sizes, ratio: f64) -> ConvolutionPlan {
        assert!(!s1.is_empty() && !s2.is_empty(), "expected non-zero sizes, got {s1} and {s2}");
        assert!(ratio.is_finite() && ratio > 0.0, "expected a finite positive scale ratio, got {ratio}");
        let d1 = s1.nx + s1.ny - 2;
        let d2 = s2.nx + s2.ny - 2;
        let dt = d1 + d2;
        let nr = dt / 2 + 1;
        let rule = gauss_laguerre_scaled(nr);
        let us: Vec<f64> = rule.nodes.iter().map(|t| t.sqrt()).collect();
        let norm = (1.0 + ratio * ratio).sqrt();
        let (lam1, lam2) = (1.0 / norm, ratio / norm);
        let scaled = |lam: f64| us.iter().map(|u| lam * u).collect::<Vec<f64>>();
        let rad1 = radial_table(d1, &scaled(lam1));
        let rad2 = radial_table(d2, &scaled(lam2));
        let rad_out = radial_table(dt, &us);
        let wq: Vec<Array2<f64>> = (0..=dt)
            .map(|alpha| {
                let nd = (dt - alpha) / 2 + 1;
                Array2::from_shape_fn((nd, nr), |(k, a)| {
                    let d = alpha + 2 * k;
                    rule.weights[a] * rad_out[d][[(d + alpha) / 2, a]]
                })
            })
            .collect();
        let blocks = blocks(dt);
        let out = convolution_sizes(s1, s2);
        let out_blocks = (0..=dt)
            .map(|d| {
                let lo = d.saturating_sub(out.ny - 1);
                let hi = d.min(out.nx - 1);
                let rows = if lo <= hi { hi - lo + 1 } else { 0 };
                let t = &blocks[d];
                (
                    Array2::from_shape_fn((rows, d + 1), |(r, c)| t[[lo + r, c]].re),
                    Array2::from_shape_fn((rows, d + 1), |(r, c)| t[[lo + r, c]].im),
                )
            })
            .collect();
        ConvolutionPlan { s1, s2, ratio, out, d1, d2, dt, nr, rad1, rad2, wq, blocks, out_blocks }
    }

    /// Sizes of the result.
    pub fn output_sizes(&self) -> Sizes {
        self.out
    }

    /// Sizes of the base-side factor.
    pub fn base_sizes(&self) -> Sizes {
        self.s1
    }

    /// Sizes of the distal factor.
    pub fn distal_sizes(&self) -> Sizes {
        self.s2
    }

    /// The scale ratio `L2/L1` the plan was made for.
    pub fn ratio(&self) -> f64 {
        self.ratio
    }

    /// Number of radial quadrature nodes.
    pub fn radial_nodes(&self) -> usize {
        self.nr
    }

    /// `f1 * f2` (f1 on the base side), renormalised.
    ///
    /// # Panics
    /// When the factors' sizes or scale ratio differ from the plan's.
    pub fn execute(&self, f1: &Series, f2: &Series) -> Series {
        assert_eq!(f1.sizes(), self.s1, "expected base-side sizes {}, got {}", self.s1, f1.sizes());
        assert_eq!(f2.sizes(), self.s2, "expected distal sizes {}, got {}", self.s2, f2.sizes());
        let ratio = f2.scale() / f1.scale();
        assert!(
            (ratio - self.ratio).abs() <= 1e-12 * self.ratio,
            "expected scale ratio L2/L1 = {}, got {ratio}",
            self.ratio
        );
        let (l1, l2) = (f1.scale(), f2.scale());
        let lp2 = l1 * l1 + l2 * l2;
        let k1 = self.s1.nk as i64;
        let k2 = self.s2.nk as i64;
        let f1h: Vec<Array2<Complex64>> = (-(k1 - 1)..k1)
            .into_par_iter()
            .map(|n| self.harmonics(f1, n, self.d1, &self.rad1, 2.0 * PI * l1 * l1))
            .collect();
        let f2h: Vec<Array2<Complex64>> =
            (0..k2).into_par_iter().map(|m| self.harmonics(f2, m, self.d2, &self.rad2, 2.0 * PI * l2 * l2)).collect();
        let (dt, nr, k2u) = (self.dt, self.nr, self.s2.nk);
        // Phase 1 (per result mode): R̂_m(ρ_a, q), real and imaginary parts.
        let modes: Vec<(Array2<f64>, Array2<f64>)> =
            (0..k2).into_par_iter().map(|m| self.combine(m, &f1h, &f2h[m as usize])).collect();
        // Phase 2 (per angular momentum q): S(d, q, m) = Σ_a W_a R_{d,|q|}(L'ρ_a) R̂_m(ρ_a, q), one
        // matrix product (n_d × nr)·(nr × K) each.
        let wscale = 1.0 / (2.0 * lp2);
        let sq: Vec<(Array2<f64>, Array2<f64>)> = (0..=2 * dt)
            .into_par_iter()
            .map(|qi| {
                let alpha = (qi as i64 - dt as i64).unsigned_abs() as usize;
                let gather = |part: usize| {
                    Array2::from_shape_fn(
                        (nr, k2u),
                        |(a, m)| if part == 0 { modes[m].0[[qi, a]] } else { modes[m].1[[qi, a]] },
                    )
                };
                let w = &self.wq[alpha];
                (w.dot(&gather(0)) * wscale, w.dot(&gather(1)) * wscale)
            })
            .collect();
        // Phase 3 (per total degree d): r_{i,d−i,m} = i^d Σ_s T_{i,s} S(d, −q(s), m), one complex
        // matrix product (rows × (d+1))·((d+1) × K) each.
        let out = self.out;
        let per_degree: Vec<(usize, Array2<f64>, Array2<f64>)> = (0..=dt)
            .into_par_iter()
            .filter(|&d| self.out_blocks[d].0.nrows() > 0)
            .map(|d| {
                // Row s of the right-hand side holds S(d, −q(s)) = S at momentum d − 2s.
                let (mut sre, mut sim) = (Array2::zeros((d + 1, k2u)), Array2::zeros((d + 1, k2u)));
                for s in 0..=d {
                    let qi = (dt as i64 - q_of(d, s)) as usize; // row of −q
                    let alpha = (qi as i64 - dt as i64).unsigned_abs() as usize;
                    let k = (d - alpha) / 2;
                    sre.row_mut(s).assign(&sq[qi].0.row(k));
                    sim.row_mut(s).assign(&sq[qi].1.row(k));
                }
                let (tre, tim) = &self.out_blocks[d];
                let re = tre.dot(&sre) - tim.dot(&sim);
                let im = tre.dot(&sim) + tim.dot(&sre);
                // multiply by i^d
                let (re, im) = match d % 4 {
                    0 => (re, im),
                    1 => (-im, re),
                    2 => (-re, -im),
                    _ => (im, -re),
                };
                (d, re, im)
            })
            .collect();
        let mut a = Array3::zeros(out.shape());
        let mut b = Array3::zeros(out.shape());
        for (d, re, im) in &per_degree {
            let lo = d.saturating_sub(out.ny - 1);
            for r in 0..re.nrows() {
                let (i, j) = (lo + r, d - lo - r);
                a[[i, j, 0]] = re[[r, 0]];
                for m in 1..k2u {
                    a[[i, j, m]] = 2.0 * re[[r, m]];
                    b[[i, j, m]] = -2.0 * im[[r, m]];
                }
            }
        }
        Series::from_parts(a, b, lp2.sqrt(), f1.log_factor() + f2.log_factor()).normalised()
    }

    /// Angular harmonics of θ-mode `n` of the FT of `f`, at the radial nodes: shape
    /// `(2·dmax + 1, nr)`, row `q + dmax`.
    fn harmonics(&self, f: &Series, n: i64, dmax: usize, rad: &[Array2<f64>], pref: f64) -> Array2<Complex64> {
        let sz = f.sizes();
        let nr = self.nr;
        let mut out = Array2::<Complex64>::zeros((2 * dmax + 1, nr));
        let mut lg = vec![ZERO; dmax + 1];
        for d in 0..=dmax {
            let lo = d.saturating_sub(sz.ny - 1);
            let hi = d.min(sz.nx - 1);
            if lo > hi {
                continue;
            }
            let t = &self.blocks[d];
            lg[..=d].fill(ZERO);
            let phase = minus_i_pow(d) * pref;
            for i in lo..=hi {
                let c = f.complex_mode(i, d - i, n) * phase;
                if c == ZERO {
                    continue;
                }
                let row = t.row(i);
                for (s, z) in lg[..=d].iter_mut().enumerate() {
                    *z += c * row[s];
                }
            }
            for (s, &z) in lg[..=d].iter().enumerate() {
                if z == ZERO {
                    continue;
                }
                let r = rad[d].row(s);
                let mut o = out.row_mut((q_of(d, s) + dmax as i64) as usize);
                for (ov, rv) in o.iter_mut().zip(r.iter()) {
                    *ov += z * *rv;
                }
            }
        }
        out
    }

    /// `R̂_m(ρ_a, q) = 2π Σ_p F̂2_m(ρ_a, p) F̂1_{m+p}(ρ_a, q − p)` as (real, imaginary) parts,
    /// shape `(2·Dt + 1, nr)`, row `q + Dt`.
    fn combine(&self, m: i64, f1h: &[Array2<Complex64>], g: &Array2<Complex64>) -> (Array2<f64>, Array2<f64>) {
        let (d1, d2, dt, nr) = (self.d1, self.d2, self.dt, self.nr);
        let k1 = self.s1.nk as i64;
        // R̂_m(ρ_a, q), rows q + dt, split into real and imaginary parts for vectorisation.
        let mut rre = Array2::<f64>::zeros((2 * dt + 1, nr));
        let mut rim = Array2::<f64>::zeros((2 * dt + 1, nr));
        let mut gre = vec![0.0; nr];
        let mut gim = vec![0.0; nr];
        for p in -(d2 as i64)..=d2 as i64 {
            let n = m + p;
            if n.abs() > k1 - 1 {
                continue;
            }
            let f = &f1h[(n + k1 - 1) as usize];
            let pidx = (p + d2 as i64) as usize;
            let grow = g.row(pidx);
            if grow.iter().all(|z| *z == ZERO) {
                continue;
            }
            for (a, z) in grow.iter().enumerate() {
                gre[a] = 2.0 * PI * z.re;
                gim[a] = 2.0 * PI * z.im;
            }
            for q1 in 0..=2 * d1 {
                let frow = f.row(q1);
                let frow = frow.as_slice().expect("standard layout");
                let mut rr = rre.row_mut(q1 + pidx);
                let rr = rr.as_slice_mut().expect("standard layout");
                let mut ri = rim.row_mut(q1 + pidx);
                let ri = ri.as_slice_mut().expect("standard layout");
                for a in 0..nr {
                    let (fr, fi) = (frow[a].re, frow[a].im);
                    rr[a] += gre[a] * fr - gim[a] * fi;
                    ri[a] += gre[a] * fi + gim[a] * fr;
                }
            }
        }
        (rre, rim)
    }
}

/// A cache of [`ConvolutionPlan`]s keyed by (sizes, sizes, scale ratio); thread-safe.
#[derive(Debug, Default)]
pub struct Convolver {
    plans: Mutex<HashMap<(Sizes, Sizes, u64), Arc<ConvolutionPlan>>>,
}

impl Convolver {
    /// An empty cache.
    pub fn new() -> Convolver {
        Convolver::default()
    }

    /// The plan for `f1 * f2` with these sizes and `L2/L1 = ratio`, built on first use.
    pub fn plan(&self, s1: Sizes, s2: Sizes, ratio: f64) -> Arc<ConvolutionPlan> {
        let key = (s1, s2, ratio.to_bits());
        if let Some(p) = self.plans.lock().unwrap_or_else(|e| e.into_inner()).get(&key) {
            return p.clone();
        }
        let plan = Arc::new(ConvolutionPlan::new(s1, s2, ratio));
        self.plans.lock().unwrap_or_else(|e| e.into_inner()).entry(key).or_insert(plan).clone()
    }

    /// `f1 * f2` (f1 on the base side) with a cached plan.
    pub fn convolve(&self, f1: &Series, f2: &Series) -> Series {
        self.plan(f1.sizes(), f2.sizes(), f2.scale() / f1.scale()).execute(f1, f2)
    }

    /// `f1 * f2` truncated to `sizes` (when given).
    pub fn convolve_truncated(&self, f1: &Series, f2: &Series, sizes: Option<Sizes>) -> Series {
        let r = self.convolve(f1, f2);
        match sizes {
            Some(s) => r.truncate(s),
            None => r,
        }
    }

    /// Number of cached plans.
    pub fn len(&self) -> usize {
        self.plans.lock().unwrap_or_else(|e| e.into_inner()).len()
    }

    /// True when no plan is cached.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// The process-wide plan cache used by [`convolve`] and [`super::power`].
pub fn global_convolver() -> &'static Convolver {
    static C: OnceLock<Convolver> = OnceLock::new();
    C.get_or_init(Convolver::new)
}

/// The exact convolution `f1 * f2` (f1 on the base side; [hermite-convolution.md](../../docs/hermite-convolution.md#6-the-algorithm)), at scale
/// `sqrt(L1² + L2²)`, sizes [`convolution_sizes`], renormalised; plans are cached process-wide.
///
/// ```
/// use wsdensity::hermite::{convolve, Series, Sizes};
/// // Gaussian * Gaussian ([hermite-convolution.md §8](../../docs/hermite-convolution.md#8-identities-the-tests-check)): a_000 = 2π L² √π at L √2.
/// let mut g = Series::zeros(Sizes::cube(1), 0.25);
/// g.a_mut()[[0, 0, 0]] = 1.0;
/// let r = convolve(&g, &g);
/// let a000 = r.a()[[0, 0, 0]] * r.log_factor().exp();
/// assert!((a000 - 0.6960409996).abs() < 1e-9);
/// assert!((r.scale() - 0.25 * 2f64.sqrt()).abs() < 1e-15);
/// ```
pub fn convolve(f1: &Series, f2: &Series) -> Series {
    global_convolver().convolve(f1, f2)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hermite::convolution_reference;
    use crate::hermite::test_support::{random_series, uniform};
    use crate::testing::max_nan;

    /// Max relative deviation of `convolve` from the quadrature reference at seeded points
    /// (relative to the largest reference value seen).
    fn check_against_reference(f1: &Series, f2: &Series, seed: u64) -> f64 {
        let r = convolve(f1, f2);
        let mut st = seed;
        let spread = r.scale() * 2.0;
        let (mut err, mut big) = (0.0f64, 0.0f64);
        for _ in 0..12 {
            let (x, y, t) = (spread * uniform(&mut st), spread * uniform(&mut st), PI * uniform(&mut st));
            let want = convolution_reference(f1, f2, x, y, t);
            let got = r.value(x, y, t);
            err = max_nan(err, (got - want).abs());
            big = big.max(want.abs());
        }
        err / big
    }

    /// The plan cache holds one plan a pair of sizes and scale ratio, and the process-wide
    /// cache is one instance (cargo-mutants `380:9`, `385:*`, `391:5`: a cache rebuilt on every
    /// call computes the same results, only slower, so only its counts can show it).
    #[test]
    fn plans_are_cached_once_a_pair_of_factors() {
        let c = Convolver::new();
        assert_eq!((c.is_empty(), c.len()), (true, 0));
        let (f, g) = (random_series(Sizes::cube(3), 0.3, 1), random_series(Sizes::cube(2), 0.2, 2));
        let _ = c.convolve(&f, &g);
        let _ = c.convolve(&f, &g);
        assert_eq!((c.is_empty(), c.len()), (false, 1));
        let _ = c.convolve(&g, &f);
        assert_eq!(c.len(), 2);
        assert!(std::ptr::eq(global_convolver(), global_convolver()));
    }

    /// A plan reports what it was made for, and `⌊(D1 + D2)/2⌋ + 1` radial nodes for total
    /// degrees `D = nx + ny − 2` (cargo-mutants `162:9`, `167:9`: the accessors were read by
    /// no test).
    #[test]
    fn plans_report_their_factors_ratio_and_nodes() {
        let (s1, s2) = (Sizes::new(3, 4, 2), Sizes::new(5, 3, 3));
        let p = ConvolutionPlan::new(s1, s2, 0.7);
        assert_eq!((p.base_sizes(), p.distal_sizes(), p.output_sizes()), (s1, s2, convolution_sizes(s1, s2)));
        assert_eq!(p.ratio(), 0.7);
        assert_eq!(p.radial_nodes(), (5 + 6) / 2 + 1);
    }

    #[test]
    fn equal_factors_match_reference() {
        let f = random_series(Sizes::cube(4), 0.3, 1);
        let e = check_against_reference(&f, &f, 10);
        assert!(e < 1e-10, "relative error {e}");
    }

    #[test]
    fn unequal_factors_and_scales_match_reference() {
        let f1 = random_series(Sizes::new(3, 4, 3), 0.25, 2);
        let f2 = random_series(Sizes::new(4, 2, 4), 0.4, 3);
        for (a, b) in [(&f1, &f2), (&f2, &f1)] {
            let e = check_against_reference(a, b, 11);
            assert!(e < 1e-10, "relative error {e}");
        }
        let g = random_series(Sizes::cube(4), 0.3, 4);
        let h = random_series(Sizes::cube(4), 0.3, 5);
        assert!(check_against_reference(&g, &h, 12) < 1e-10);
        // Non-commutative: g*h ≠ h*g.
        let (gh, hg) = (convolve(&g, &h), convolve(&h, &g));
        let d = (gh.value(0.1, 0.2, 0.3) - hg.value(0.1, 0.2, 0.3)).abs();
        assert!(d > 1e-3 * gh.value(0.1, 0.2, 0.3).abs().max(1e-3), "{d}");
    }

    #[test]
    fn larger_sizes_match_reference() {
        // N = 10: total degree 36 uses the least-squares Laguerre–Gauss blocks.
        let f = random_series(Sizes::cube(10), 0.25, 31);
        let g = random_series(Sizes::new(9, 10, 8), 0.3, 32);
        let r = convolve(&f, &g);
        let mut st = 77;
        let (mut err, mut big) = (0.0f64, 0.0f64);
        for _ in 0..4 {
            let (x, y, t) = (0.6 * uniform(&mut st), 0.6 * uniform(&mut st), PI * uniform(&mut st));
            let want = convolution_reference(&f, &g, x, y, t);
            err = max_nan(err, (r.value(x, y, t) - want).abs());
            big = big.max(want.abs());
        }
        assert!(err / big < 1e-10, "relative error {}", err / big);
    }

    #[test]
    fn large_n_moments_are_exact() {
        // N = 20 (total degree 76): mass and mean composition hold to rounding.
        let mut f1 = random_series(Sizes::cube(20), 0.25, 33);
        let mut f2 = random_series(Sizes::cube(20), 0.25, 34);
        f1.a_mut()[[0, 0, 0]] += 10.0;
        f2.a_mut()[[0, 0, 0]] += 10.0;
        let r = convolve(&f1, &f2);
        let want = f1.mass() * f2.mass();
        assert!(((r.mass() - want) / want).abs() < 1e-11, "{} vs {want}", r.mass());
        let ([x1, y1], [c1, s1]) = (f1.mean(), f1.mean_rotation());
        let [x2, y2] = f2.mean();
        let [x, y] = r.mean();
        assert!((x - (x1 + c1 * x2 - s1 * y2)).abs() < 1e-11 && (y - (y1 + s1 * x2 + c1 * y2)).abs() < 1e-11);
    }

    #[test]
    fn sizes_and_exact_zeros() {
        let n = 5;
        let f = random_series(Sizes::cube(n), 0.3, 6);
        let r = convolve(&f, &f);
        assert_eq!(r.sizes(), Sizes::new(3 * (n - 1) + 1, 3 * (n - 1) + 1, n));
        assert_eq!(convolution_sizes(Sizes::new(3, 4, 2), Sizes::new(2, 5, 7)), Sizes::new(8, 9, 7));
        let (a, b) = (r.a(), r.b());
        let top = 3 * (n - 1);
        let mut edge = 0.0f64;
        let mut corner = 0.0f64;
        for i in 0..=top {
            for j in 0..=top {
                for k in 0..n {
                    let v = max_nan(a[[i, j, k]].abs(), b[[i, j, k]].abs());
                    if i + j > 4 * (n - 1) {
                        assert_eq!(v, 0.0);
                    } else if i == top || i + j == 4 * (n - 1) {
                        edge = max_nan(edge, v);
                    }
                    if i + j <= 4 * (n - 1) {
                        corner = max_nan(corner, v);
                    }
                }
            }
        }
        // the bounds are attained
        assert!(edge > 1e-6 * corner, "{edge} vs {corner}");
    }

    #[test]
    fn padded_factors_give_numerical_zeros_beyond_the_bounds() {
        // Factors of true size 4 padded with zero coefficients to 6: the plan computes up to
        // 3·5+1 = 16 terms an axis; everything beyond the true bounds (per axis 3·3, total 4·3)
        // must come out zero to rounding.
        let f = random_series(Sizes::cube(4), 0.3, 41).truncate(Sizes::cube(6));
        let g = random_series(Sizes::cube(4), 0.3, 42).truncate(Sizes::cube(6));
        let r = convolve(&f, &g);
        assert_eq!(r.sizes(), Sizes::new(16, 16, 6));
        let scale = r.max_abs_coefficient();
        let mut beyond = 0.0f64;
        for ((i, j, k), v) in r.a().indexed_iter() {
            if i > 9 || j > 9 || i + j > 12 || k > 3 {
                beyond = max_nan(max_nan(beyond, v.abs()), r.b()[[i, j, k]].abs());
            }
        }
        assert!(beyond < 1e-13 * scale, "{beyond} vs {scale}");
    }

    #[test]
    fn gaussian_identity() {
        let mut g = Series::zeros(Sizes::cube(1), 0.25);
        g.a_mut()[[0, 0, 0]] = 1.0;
        let r = convolve(&g, &g);
        let a000 = r.a()[[0, 0, 0]] * r.log_factor().exp();
        assert!((a000 - 2.0 * PI * 0.0625 * PI.sqrt()).abs() < 1e-14);
        assert!((a000 - 0.6960409996).abs() < 1e-10);
        assert!((r.scale() - 0.25 * 2f64.sqrt()).abs() < 1e-16);
    }

    #[test]
    fn mass_multiplies() {
        let mut f1 = random_series(Sizes::new(6, 5, 4), 0.3, 7);
        let mut f2 = random_series(Sizes::new(5, 6, 5), 0.2, 8);
        f1.a_mut()[[0, 0, 0]] += 3.0;
        f2.a_mut()[[0, 0, 0]] += 3.0;
        f1.set_log_factor(2.0);
        let r = convolve(&f1, &f2);
        let want = f1.mass() * f2.mass();
        assert!(((r.mass() - want) / want).abs() < 1e-12, "{} vs {want}", r.mass());
    }

    #[test]
    fn mean_follows_pose_composition() {
        // For independent g1, g2: E[t] = E[t1] + E[R(θ1)] E[t2], E[e^{iθ}] = E[e^{iθ1}] E[e^{iθ2}].
        let mut f1 = random_series(Sizes::new(5, 5, 3), 0.3, 9);
        let mut f2 = random_series(Sizes::new(4, 6, 4), 0.25, 10);
        f1.a_mut()[[0, 0, 0]] += 4.0;
        f2.a_mut()[[0, 0, 0]] += 4.0;
        let r = convolve(&f1, &f2);
        let ([x1, y1], [c1, s1]) = (f1.mean(), f1.mean_rotation());
        let ([x2, y2], [c2, s2]) = (f2.mean(), f2.mean_rotation());
        let [x, y] = r.mean();
        assert!((x - (x1 + c1 * x2 - s1 * y2)).abs() < 1e-12, "{x}");
        assert!((y - (y1 + s1 * x2 + c1 * y2)).abs() < 1e-12, "{y}");
        let [c, s] = r.mean_rotation();
        assert!((c - (c1 * c2 - s1 * s2)).abs() < 1e-12 && (s - (s1 * c2 + c1 * s2)).abs() < 1e-12);
    }

    #[test]
    fn plans_are_cached_and_reused() {
        let conv = Convolver::new();
        let f = random_series(Sizes::cube(3), 0.3, 11);
        let r = conv.convolve(&f, &f);
        let _ = conv.convolve(&r.truncate(Sizes::cube(3)), &r.truncate(Sizes::cube(3)));
        assert_eq!(conv.len(), 1, "equal scales give ratio 1 at every squaring");
    }
}
