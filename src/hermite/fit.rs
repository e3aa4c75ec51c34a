//! Fitting a series to frames or to a histogram (paper §3.2.3; [conventions](../../docs/conventions.md#hermite-fourier-series)):
//!
//! `a_ijk = (1/(π L² (1 + δ_k0))) Σ_p w_p h_i(x_p/L) h_j(y_p/L) cos kθ_p`,
//! `b_ijk = (1/(π L²)) Σ_p w_p h_i(x_p/L) h_j(y_p/L) sin kθ_p`,
//!
//! the orthogonal projection of the measure `Σ_p w_p δ(g − g_p)`. For an exact list of frames
//! the points are the frames themselves (no binning); for a histogram they are the bin centres
//! with weights = counts (or values × bin volume).
//!
//! The frame fit is batched: per chunk of frames it forms the row-wise products
//! `P[p, (i,j)] = h_i(x_p/L) h_j(y_p/L)` and `Θ[p, t] = (cos kθ_p | sin kθ_p)` and accumulates
//! `Pᵀ Θ` with one matrix product (matrixmultiply), chunks in parallel (rayon).

use super::evaluate::{BIN_POINTS, trig_into};
use super::functions::HermiteRecurrence;
use super::quadrature::gauss_legendre;
use super::scale_rule::Moments;
use super::series::{Series, Sizes};
use crate::error::{Error, Result};
use crate::histogram::Histogram;
use crate::se2::{Frame, Pose};
use ndarray::{Array2, Array3, ArrayView2, Axis};
use rayon::prelude::*;
use std::f64::consts::PI;

/// How to choose the scale `L` of a fitted series.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Scale {
    /// This scale.
    Fixed(f64),
    /// [`auto_scale`] of the data.
    Auto,
    /// [`super::auto_scale_for`] of the data: the scale for a segment of which `factors`
    /// copies are composed (binary powers, the result at `sqrt(factors)·L`), chosen so that
    /// the *result* is well covered by the fitted sizes. `factors = 1` is [`Scale::Auto`].
    /// Recommended for pipelines that truncate or project the result back to N terms
    /// ([ACCURACY-hermite.md](../../docs/ACCURACY-hermite.md): the 8-module square of the paper's truss with `factors = 2`,
    /// N = 60, truncated back to N: relative L1 (xy) 0.0040).
    AutoFor {
        /// Number of copies of the fitted segment composed in the pipeline.
        factors: u64,
    },
}

/// The multiplier of the automatic scale rule [`auto_scale`] (see there for how it was chosen).
pub const AUTO_FACTOR: f64 = 0.9;

/// The automatic scale rule: `L = AUTO_FACTOR · sqrt(E[x² + y²] / max(nx, ny))` with
/// [`AUTO_FACTOR`] `= 0.9` (weighted second
/// moment about the origin, where the Hermite functions are centred).
///
/// Chosen by the accuracy study `examples/hermite_accuracy.rs` (paper 4-module truss fitted
/// from its 16.7M frames, squared to 8 modules, bin averages on the paper grid against an exact
/// 4-module histogram and a 32M-sample 8-module Monte Carlo): over multipliers 0.5–1.2 of
/// `sqrt(E r²/N)` the errors are flat between 0.8 and 1.0 and rise steeply below 0.8 (the
/// Hermite functions, reaching `|x| ≈ L sqrt(2N)`, stop covering the support); 0.9 was best or
/// within 5% of best for N = 10, 14, 20 (e.g. N = 20: relative L1 of the 4-module fit 0.152,
/// of the 8-module convolution 0.050 in the xy-marginal), the paper's `L = 0.25` gives 0.30 and
/// 0.11 there. For the 4-module truss it gives `L = 0.218` at `N = 10`.
pub fn auto_scale(second_moment: f64, sizes: Sizes) -> f64 {
    AUTO_FACTOR * (second_moment / sizes.nx.max(sizes.ny) as f64).sqrt()
}

/// The scale `L` a fit with `sizes` uses: the fixed one, [`auto_scale`] of the exact second
/// moment `E[x² + y²]` of what is fitted, or [`super::auto_scale_for`] a product of `factors`
/// copies; `moments` is called only for the automatic rules.
///
/// # Errors
/// [`Error::InvalidValue`] (naming `context`) when the scale is not a finite positive length.
pub fn resolve_scale(scale: Scale, sizes: Sizes, moments: impl FnOnce() -> Moments, context: &str) -> Result<f64> {
    let l = match scale {
        Scale::Fixed(l) => l,
        Scale::Auto => auto_scale(moments().second, sizes),
        Scale::AutoFor { factors } => super::auto_scale_for(&moments(), factors, sizes),
    };
    super::series::check_scale(context, l)?;
    Ok(l)
}

/// A histogram's bin weights for the fits: its exact counts where it has them, else
/// `values × bin volume` (the mass of each bin).
fn bin_weights(hist: &Histogram) -> Array3<f64> {
    match &hist.counts {
        Some(c) => c.mapv(|v| v as f64),
        None => hist.values.mapv(|v| v * hist.grid.bin_volume()),
    }
}

/// `T[bin, n] = (1/Δ) ∫_bin h_n(x/L) dx` by Gauss–Legendre with [`BIN_POINTS`] points a bin.
pub(crate) fn bin_average_table(
    bins: usize,
    width: f64,
    centre: impl Fn(usize) -> f64,
    l: f64,
    n: usize,
) -> Array2<f64> {
    let rule = gauss_legendre(BIN_POINTS);
    let rec = HermiteRecurrence::new(n);
    let mut h = vec![0.0; n];
    let mut out = Array2::zeros((bins, n));
    let inv_l = 1.0 / l;
    for bin in 0..bins {
        let c = centre(bin);
        let mut row = out.row_mut(bin);
        for (&xi, &wq) in rule.nodes.iter().zip(&rule.weights) {
            rec.eval_into((c + 0.5 * width * xi) * inv_l, &mut h);
            for (r, &v) in row.iter_mut().zip(&h) {
                *r += 0.5 * wq * v;
            }
        }
    }
    out
}

/// `(Nθ, 2K−1)`: `cos kθ_t` (k < K) then `sin kθ_t` (1 ≤ k < K) at bin centres, times
/// `sinc(kΔθ/2)` (the exact bin average) when `averaged`.
fn angle_table(g: &crate::grid::Grid, nk: usize, averaged: bool) -> Array2<f64> {
    let nt = 2 * nk - 1;
    let half = 0.5 * g.spacing.dtheta();
    let mut trig = Array2::zeros((g.n_theta(), nt));
    let (mut cs, mut sn) = (vec![0.0; nk], vec![0.0; nk]);
    for t in 0..g.n_theta() {
        trig_into(g.theta_centre(t), &mut cs, &mut sn);
        for k in 0..nk {
            let f = if averaged && k > 0 {
                let z = k as f64 * half;
                z.sin() / z
            } else {
                1.0
            };
            trig[[t, k]] = cs[k] * f;
            if k > 0 {
                trig[[t, nk + k - 1]] = sn[k] * f;
            }
        }
    }
    trig
}

/// `Σ_{x,y,θ bins} w · hx[x, i] · hy[y, j] · trig[θ, t]`, rows `i·ny + j`: contract θ, then y,
/// then x (three matrix products); empty x rows are skipped.
fn contract(w: &Array3<f64>, hx: &Array2<f64>, hy: &Array2<f64>, trig: &Array2<f64>, sizes: Sizes) -> Array2<f64> {
    let (gx, gy, gt) = w.dim();
    let (nx, ny, _) = sizes.shape();
    let nt = trig.ncols();
    let w2 = w.view().into_shape_with_order((gx * gy, gt)).expect("standard layout");
    let t1 = w2.dot(trig).into_shape_with_order((gx, gy, nt)).expect("standard layout");
    let mut t2 = Array3::zeros((gx, ny, nt));
    t2.axis_iter_mut(Axis(0)).into_par_iter().enumerate().for_each(|(i, mut out)| {
        out.assign(&hy.t().dot(&t1.index_axis(Axis(0), i)));
    });
    let t2 = t2.into_shape_with_order((gx, ny * nt)).expect("standard layout");
    hx.t().dot(&t2).into_shape_with_order((nx * ny, nt)).expect("standard layout")
}

/// Frames a chunk in the batched fit (small enough for the products to stay in cache).
const CHUNK: usize = 256;

/// Most leaves of the fit's summation tree ([`sum_tree`]): enough for load balance on many
/// cores, few enough that the leaves' sums (`nx·ny·(2K − 1)` values each) are a small part
/// of the work. Chosen by the frame count alone, so the sum is the same for any thread count.
const FIT_LEAVES: usize = 64;

/// Levels of the summation tree over [`FIT_LEAVES`] leaves.
pub(crate) const FIT_TREE_LEVELS: u32 = FIT_LEAVES.ilog2();

/// `leaf(lo) + … + leaf(hi − 1)` added along the binary tree that splits every range at its
/// midpoint, the halves in parallel: the same additions in the same order however rayon
/// schedules them. At most one pending sum a tree level waits on each thread
/// ([`FIT_TREE_LEVELS`]; [`super::budget::fit_bytes`] counts them).
fn sum_tree(lo: usize, hi: usize, leaf: &(dyn Fn(usize) -> Array2<f64> + Sync)) -> Array2<f64> {
    if hi - lo == 1 {
        return leaf(lo);
    }
    let mid = lo + (hi - lo) / 2;
    let (mut a, b) = rayon::join(|| sum_tree(lo, mid, leaf), || sum_tree(mid, hi, leaf));
    a += &b;
    a
}

struct Accumulator {
    acc: Array2<f64>,
    p: Vec<f64>,
    trig: Vec<f64>,
}

/// Below this |x/L| the fit evaluates Hermite functions without their Gaussian (`h_n e^{u²/2}`
/// stays below `e^{313}`… well inside `f64`) and applies one shared Gaussian per frame.
const UNSCALED_LIMIT: f64 = 25.0;

impl Series {
    /// Fits a series to an exact list of frames, each of weight 1.
    ///
    /// # Errors
    /// [`Error::InvalidValue`] for a zero size or a scale that is not finite and positive or
    /// outside [`super::SCALE_RANGE`] (also when [`Scale::Auto`] meets an empty or degenerate
    /// list); [`Error::TooMuchMemory`] when [`super::budget::fit_bytes`] exceeds
    /// [`crate::grid::DEFAULT_MEMORY_LIMIT`].
    pub fn fit_frames(frames: &[Frame], sizes: Sizes, scale: Scale) -> Result<Series> {
        Series::fit_weighted_frames(frames, None, sizes, scale)
    }

    /// Fits a series to poses (converted to frames), each of weight 1.
    ///
    /// # Errors
    /// As [`Series::fit_frames`].
    pub fn fit_poses(poses: &[Pose], sizes: Sizes, scale: Scale) -> Result<Series> {
        let frames: Vec<Frame> = poses.iter().map(Frame::from_pose).collect();
        Series::fit_frames(&frames, sizes, scale)
    }

    /// Fits a series to frames with optional weights (the measure `Σ w_p δ_{g_p}`).
    ///
    /// # Errors
    /// As [`Series::fit_frames`], and [`Error::Mismatch`] when the weights' length differs.
    ///
    /// # Panics
    /// Never: the chunk buffers are sized for the chunks.
    pub fn fit_weighted_frames(
        frames: &[Frame],
        weights: Option<&[f64]>,
        sizes: Sizes,
        scale: Scale,
    ) -> Result<Series> {
        let ctx = "Hermite fit to frames";
        sizes.validate(ctx)?;
        super::budget::check(
            super::budget::fit_bytes(sizes, rayon::current_num_threads() as u64),
            crate::grid::DEFAULT_MEMORY_LIMIT,
            &format!("{ctx} with {sizes} terms"),
        )?;
        if let Some(w) = weights
            && w.len() != frames.len()
        {
            return Err(Error::Mismatch(format!("{} weights for {} frames", w.len(), frames.len())));
        }
        let weight = |p: usize| weights.map_or(1.0, |w| w[p]);
        let l = resolve_scale(scale, sizes, || Moments::of_weighted_frames(frames, weights), ctx)?;
        let (nx, ny, nk) = sizes.shape();
        let nt = 2 * nk - 1;
        let rx = HermiteRecurrence::new(nx);
        let ry = HermiteRecurrence::new(ny);
        let inv_l = 1.0 / l;
        let np = nx * ny;
        let new_acc =
            || Accumulator { acc: Array2::zeros((np, nt)), p: vec![0.0; CHUNK * np], trig: vec![0.0; CHUNK * nt] };
        // Adds the chunk of frames starting at frame `first` into `st`.
        let add_chunk = |st: &mut Accumulator, first: usize, chunk: &[Frame]| {
            let mut hx = vec![0.0; nx];
            let mut hy = vec![0.0; ny];
            for (q, f) in chunk.iter().enumerate() {
                let (ux, uy) = (f.x * inv_l, f.y * inv_l);
                // One shared Gaussian: h_i(ux) h_j(uy) = e^{−(ux²+uy²)/2} ĥ_i(ux) ĥ_j(uy).
                let g = if ux.abs().max(uy.abs()) < UNSCALED_LIMIT {
                    rx.eval_unscaled_into(ux, &mut hx);
                    ry.eval_unscaled_into(uy, &mut hy);
                    (-0.5 * (ux * ux + uy * uy)).exp()
                } else {
                    rx.eval_into(ux, &mut hx);
                    ry.eval_into(uy, &mut hy);
                    1.0
                };
                let w = g * weight(first + q);
                let row = &mut st.p[q * np..(q + 1) * np];
                for (i, &h) in hx.iter().enumerate() {
                    let hi = w * h;
                    for (r, &hj) in row[i * ny..(i + 1) * ny].iter_mut().zip(&hy) {
                        *r = hi * hj;
                    }
                }
                let tr = &mut st.trig[q * nt..(q + 1) * nt];
                // cos kθ, sin kθ from the frame's cached (cos θ, sin θ), re-anchored every 16.
                let (mut ck, mut sk) = (1.0, 0.0);
                for k in 0..nk {
                    tr[k] = ck;
                    if k > 0 {
                        tr[nk + k - 1] = sk;
                    }
                    if (k + 1) % 16 == 0 {
                        (sk, ck) = ((k + 1) as f64 * f.theta).sin_cos();
                    } else {
                        (ck, sk) = (ck * f.c - sk * f.s, sk * f.c + ck * f.s);
                    }
                }
            }
            let n = chunk.len();
            let p = ArrayView2::from_shape((n, np), &st.p[..n * np]).expect("chunk buffer");
            let t = ArrayView2::from_shape((n, nt), &st.trig[..n * nt]).expect("chunk buffer");
            ndarray::linalg::general_mat_mul(1.0, &p.t(), &t, 1.0, &mut st.acc);
        };
        // Deterministic sum (the same bits on every run and for any thread count): the chunks
        // are split into at most FIT_LEAVES leaves by their count alone, each leaf summed in
        // order into its own accumulator, the leaves' sums added along a fixed binary tree
        // (rayon's `fold`/`reduce` would split the sum wherever work stealing happened to).
        let chunks = frames.len().div_ceil(CHUNK);
        let leaves = chunks.clamp(1, FIT_LEAVES);
        let leaf = |l: usize| {
            let mut st = new_acc();
            for c in l * chunks / leaves..(l + 1) * chunks / leaves {
                let first = c * CHUNK;
                add_chunk(&mut st, first, &frames[first..(first + CHUNK).min(frames.len())]);
            }
            st.acc
        };
        let total = sum_tree(0, leaves, &leaf);
        Ok(Series::from_accumulated(&total, sizes, l, 0.0))
    }

    /// Fits a series to a histogram by bin-centre quadrature (paper §3.2.3): the weights are
    /// the exact counts where the histogram has them, else `values × bin volume`; the series
    /// inherits the histogram's log factor. Separable: three matrix products.
    ///
    /// # Errors
    /// As [`Series::fit_frames`].
    pub fn fit_histogram(hist: &Histogram, sizes: Sizes, scale: Scale) -> Result<Series> {
        let ctx = "Hermite fit to a histogram";
        sizes.validate(ctx)?;
        super::budget::check(
            super::budget::fit_bytes(sizes, rayon::current_num_threads() as u64),
            crate::grid::DEFAULT_MEMORY_LIMIT,
            &format!("{ctx} with {sizes} terms"),
        )?;
        let g = &hist.grid;
        let w = bin_weights(hist);
        let l = resolve_scale(scale, sizes, || Moments::of_histogram(hist), ctx)?;
        let (nx, ny, nk) = sizes.shape();
        let xs: Vec<f64> = (0..g.nx).map(|i| g.x_centre(i) / l).collect();
        let ys: Vec<f64> = (0..g.ny).map(|j| g.y_centre(j) / l).collect();
        let hx = super::functions::hermite_table(&xs, nx); // (gx, nx)
        let hy = super::functions::hermite_table(&ys, ny); // (gy, ny)
        let trig = angle_table(g, nk, false);
        let acc = contract(&w, &hx, &hy, &trig, sizes);
        Ok(Series::from_accumulated(&acc, sizes, l, hist.log_factor))
    }

    /// Fits a series to a histogram with **bin-integrated** basis functions: each bin's mass
    /// is taken as spread uniformly over the bin, so the weight of bin `b` multiplies the
    /// exact bin average `(1/Δx)∫_bin h_i(x/L) dx` (Gauss–Legendre, [`BIN_POINTS`] points a
    /// bin; exact for the polynomial-times-Gaussian integrands to far below the fit error at
    /// the bin widths used here) and likewise in y, and the exact angular average
    /// `cos kθ_c · sinc(kΔθ/2)` (`sin` likewise). Weights as in [`Series::fit_histogram`].
    ///
    /// Against the exact frame fit ([`Series::fit_frames`]) the error falls as the grid is
    /// refined, so a fine exact histogram stands in for millions of frames at a cost
    /// independent of the frame count: three matrix products, `O(bins · (2K−1))` for the first.
    /// For a density smooth on the bin scale the uniform spread reproduces the `Δ²/24`
    /// second-order term that bin centres miss; **measured on the paper's truss, though, the
    /// frames cluster inside bins (few distinct leg lengths) and plain bin centres
    /// ([`Series::fit_histogram`]) are 1.1–1.9× closer to the frame fit** (ACCURACY-hermite.md),
    /// so pipelines use [`Series::fit_histogram`] on [`super::RECOMMENDED_FIT_SPACING`].
    /// [`Scale::Auto`] uses the second moment of the spread mass (bin centres plus `Δ²/12` an
    /// axis).
    ///
    /// # Errors
    /// As [`Series::fit_frames`].
    pub fn fit_histogram_binned(hist: &Histogram, sizes: Sizes, scale: Scale) -> Result<Series> {
        let ctx = "Hermite fit to a histogram (bin-integrated)";
        sizes.validate(ctx)?;
        super::budget::check(
            super::budget::fit_bytes(sizes, rayon::current_num_threads() as u64),
            crate::grid::DEFAULT_MEMORY_LIMIT,
            &format!("{ctx} with {sizes} terms"),
        )?;
        let g = &hist.grid;
        let w = bin_weights(hist);
        let (dx, dy) = (g.spacing.dx, g.spacing.dy);
        let spread = || {
            let mut m = Moments::of_histogram(hist);
            m.second += (dx * dx + dy * dy) / 12.0;
            m
        };
        let l = resolve_scale(scale, sizes, spread, ctx)?;
        let (nx, ny, nk) = sizes.shape();
        let hx = bin_average_table(g.nx, dx, |i| g.x_centre(i), l, nx);
        let hy = bin_average_table(g.ny, dy, |j| g.y_centre(j), l, ny);
        let trig = angle_table(g, nk, true);
        let acc = contract(&w, &hx, &hy, &trig, sizes);
        Ok(Series::from_accumulated(&acc, sizes, l, hist.log_factor))
    }

    /// Turns accumulated sums `Σ w h_i h_j (cos kθ | sin kθ)` (rows `i·ny + j`) into coefficients.
    fn from_accumulated(acc: &Array2<f64>, sizes: Sizes, l: f64, log_factor: f64) -> Series {
        let (nx, ny, nk) = sizes.shape();
        let mut a = Array3::zeros(sizes.shape());
        let mut b = Array3::zeros(sizes.shape());
        let norm = 1.0 / (PI * l * l);
        for i in 0..nx {
            for j in 0..ny {
                let r = i * ny + j;
                a[[i, j, 0]] = 0.5 * norm * acc[[r, 0]];
                for k in 1..nk {
                    a[[i, j, k]] = norm * acc[[r, k]];
                    b[[i, j, k]] = norm * acc[[r, nk + k - 1]];
                }
            }
        }
        Series::from_parts(a, b, l, log_factor)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::{Grid, Spacing};
    use crate::hermite::functions::hermite_functions;

    /// The mean of `f` over `[c − w/2, c + w/2]` by the midpoint rule on `steps` sub-intervals
    /// (the slow twin of the fits' bin averages).
    fn midpoint_mean(c: f64, w: f64, steps: usize, f: impl Fn(f64) -> f64) -> f64 {
        (0..steps).map(|s| f(c - 0.5 * w + w * (s as f64 + 0.5) / steps as f64)).sum::<f64>() / steps as f64
    }

    /// The rule as documented: `0.9 · sqrt(E[x² + y²] / max(nx, ny))`, whichever of nx, ny is
    /// larger (cargo-mutants `61:17`, `61:34`: the rule's arithmetic passed every test, whose
    /// fits are accurate over a range of scales).
    #[test]
    fn auto_scale_is_the_documented_rule() {
        for (second, nx, ny) in [(0.5, 10, 8), (0.5, 8, 10), (2.0, 20, 20), (0.03, 1, 3)] {
            let want = 0.9 * (second / nx.max(ny) as f64).sqrt();
            let got = auto_scale(second, Sizes { nx, ny, nk: 5 });
            assert!((got - want).abs() <= 1e-15 * want, "{second} {nx} {ny}: {got} against {want}");
        }
    }

    /// The angle table's columns, `cos kθ` for `k < K` then `sin kθ` for `1 ≤ k < K`: at bin
    /// centres, and with `averaged` the mean over each θ bin by the midpoint rule (slow twin
    /// of the `sinc(kΔθ/2)` factor). Kills cargo-mutants `116:38` (never averaged) and
    /// `122:34` (divided by the factor): the fits' tests hold them to tolerances the factor
    /// is well inside at their angle counts; and `123:18` (`k ≥ 0` writes `sin 0θ = 0` over
    /// the last cosine column, which a later `k` rewrites unless `K = 1`).
    #[test]
    fn angle_table_holds_point_values_or_exact_bin_means() {
        let grid = Grid { spacing: Spacing { dx: 0.1, dy: 0.1, angles: 6 }, i0: 0, nx: 1, j0: 0, ny: 1 };
        let steps = 4000;
        let d = grid.spacing.dtheta();
        for (nk, averaged) in [(1, false), (1, true), (4, false), (4, true)] {
            let t = angle_table(&grid, nk, averaged);
            assert_eq!(t.dim(), (6, 2 * nk - 1));
            for b in 0..6 {
                let c = grid.theta_centre(b);
                let mean = |f: &dyn Fn(f64) -> f64| if averaged { midpoint_mean(c, d, steps, f) } else { f(c) };
                for k in 0..nk {
                    let kf = k as f64;
                    let want = mean(&|th| (kf * th).cos());
                    assert!(
                        (t[[b, k]] - want).abs() < 1e-7,
                        "{averaged} K = {nk} bin {b}, cos {k}θ: {} against {want}",
                        t[[b, k]]
                    );
                    if k > 0 {
                        let want = mean(&|th| (kf * th).sin());
                        let got = t[[b, nk + k - 1]];
                        assert!(
                            (got - want).abs() < 1e-7,
                            "{averaged} K = {nk} bin {b}, sin {k}θ: {got} against {want}"
                        );
                    }
                }
            }
        }
    }

    /// `T[bin, n] = (1/Δ) ∫_bin h_n(x/L) dx` against a slow twin: the midpoint rule on 4000
    /// sub-intervals of each bin, with the Hermite functions from the recurrence. Kills
    /// cargo-mutants `99:20` (the table negated: the fits use it for x and y, so the sign
    /// cancels in every product and no fit test could see it).
    #[test]
    fn bin_average_table_is_the_bin_mean_of_each_hermite_function() {
        let (bins, width, l, n) = (7, 0.3, 0.7, 9);
        let centre = |b: usize| -0.95 + width * b as f64;
        let t = bin_average_table(bins, width, centre, l, n);
        assert_eq!(t.dim(), (bins, n));
        let steps = 4000;
        for b in 0..bins {
            for k in 0..n {
                let want = midpoint_mean(centre(b), width, steps, |x| hermite_functions(x / l, n)[k]);
                let got = t[[b, k]];
                assert!((got - want).abs() < 1e-8, "bin {b}, h_{k}: {got} against the midpoint rule's {want}");
            }
        }
    }

    fn frames(n: usize) -> Vec<Frame> {
        (0..n)
            .map(|p| {
                let t = p as f64 * 0.7391;
                Frame::from_pose(&Pose::new(
                    0.3 * (1.3 * t).sin(),
                    0.2 + 0.25 * (0.9 * t).cos(),
                    2.0 * (0.37 * t).sin(),
                ))
            })
            .collect()
    }

    /// Frames beyond [`UNSCALED_LIMIT`] scale lengths take the scaled functions: there the
    /// shared Gaussian underflows to 0 while the unscaled `ĥ_n(u) = h_n(u) e^{u²/2}`, about
    /// `(√2·u)^n/√(n!)`, overflows for a few hundred terms (`∞ · 0 = NaN`). Two frames 60 scale
    /// lengths out add their `h_i ≈ 0` and nothing else (cargo-mutants `225:55`, the branch
    /// turned around; with a dozen terms the unscaled value stays finite and `· 0` hides it).
    #[test]
    fn frames_far_beyond_the_scale_add_nothing() {
        let near = frames(300);
        let mut all = near.clone();
        all.push(Frame::from_pose(&Pose::new(60.0 * 0.3, 0.1, 0.5)));
        all.push(Frame::from_pose(&Pose::new(0.05, -60.0 * 0.3, -1.0)));
        let sizes = Sizes::new(400, 3, 2);
        let a = Series::fit_frames(&near, sizes, Scale::Fixed(0.3)).unwrap();
        let b = Series::fit_frames(&all, sizes, Scale::Fixed(0.3)).unwrap();
        let worst = a.a().iter().chain(a.b()).zip(b.a().iter().chain(b.b())).map(|(x, y)| (x - y).abs());
        let worst = crate::testing::worst(worst);
        assert!(worst < 1e-12, "two frames 60 scale lengths out changed a coefficient by {worst}");
    }

    /// A coefficient does not depend on how many others are fitted: `K = 1` gives the `k = 0`
    /// terms of `K = 3` (cargo-mutants `247:30`: `k ≥ 0` wrote `sin 0θ = 0` over the only
    /// column when `K = 1`; the direct-sum test fits `K = 3`).
    #[test]
    fn one_angular_term_is_the_mean_term_of_more() {
        let fr = frames(700);
        let one = Series::fit_frames(&fr, Sizes::new(4, 3, 1), Scale::Fixed(0.3)).unwrap();
        let three = Series::fit_frames(&fr, Sizes::new(4, 3, 3), Scale::Fixed(0.3)).unwrap();
        for i in 0..4 {
            for j in 0..3 {
                let (a, b) = (one.a()[[i, j, 0]], three.a()[[i, j, 0]]);
                assert!((a - b).abs() <= 1e-12 * b.abs().max(1.0), "a{i}{j}0: {a} with K = 1, {b} with K = 3");
            }
        }
        assert!(one.a()[[0, 0, 0]] > 0.0);
    }

    /// Many angular terms against the direct sum with `cos kθ`, `sin kθ` from the library:
    /// the recurrence is re-anchored at the exact angle every 16 terms, so the error stays at
    /// rounding level however many terms are fitted (cargo-mutants `251:*`: a wrong anchor
    /// angle; the other tests fit at most 3 terms and never reach an anchor). Which terms are
    /// anchored is not observable here: with no anchor at all the error at K = 3000 was
    /// 3.6e-12, the reference's own rounding (cargo-mutants `250:*`, accepted as equivalent).
    #[test]
    fn many_angular_terms_match_the_direct_sum() {
        let fr = frames(40);
        for nk in [40, 3000] {
            let s = Series::fit_frames(&fr, Sizes::new(1, 1, nk), Scale::Fixed(0.3)).unwrap();
            let norm = 1.0 / (PI * 0.09);
            let mut errors = Vec::new();
            for k in 1..nk {
                let (mut ea, mut eb) = (0.0, 0.0);
                for f in &fr {
                    let hh = hermite_functions(f.x / 0.3, 1)[0] * hermite_functions(f.y / 0.3, 1)[0];
                    ea += hh * (k as f64 * f.theta).cos();
                    eb += hh * (k as f64 * f.theta).sin();
                }
                errors.extend([(s.a()[[0, 0, k]] - norm * ea).abs(), (s.b()[[0, 0, k]] - norm * eb).abs()]);
            }
            let worst = crate::testing::worst(errors);
            // The reference's own angle `k·θ` is rounded by about `k·θ·ε`, so the tolerance
            // grows with K (measured: 2.2e-14 at K = 40, 5.2e-12 at K = 3000, a000 = 22.5).
            let tol = 1e-12 * nk as f64 / 40.0;
            assert!(worst < tol, "K = {nk}: a coefficient off by {worst} (tolerance {tol})");
        }
    }

    /// The fit is the same bit for bit on every run and in pools of 1, 2 and 3 threads (the
    /// leaves' sums are added along a fixed tree; rayon's `fold`/`reduce` split the sum where
    /// work stealing happened to, so `wsdensity fit` differed in the last bits from run to run).
    #[test]
    fn fit_is_the_same_bit_for_bit_for_any_thread_count() {
        let fr = frames(5000);
        let w: Vec<f64> = (0..fr.len()).map(|p| 1.0 + (p % 5) as f64 * 0.25).collect();
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| Series::fit_weighted_frames(&fr, Some(&w), Sizes::new(6, 5, 4), Scale::Fixed(0.3)).unwrap())
        };
        let bits = |s: &Series| s.a().iter().chain(s.b()).map(|v| v.to_bits()).collect::<Vec<_>>();
        let one = bits(&run(1));
        for threads in [2, 3, 2, 1] {
            assert!(bits(&run(threads)) == one, "{threads} threads gave other bits than 1");
        }
    }

    #[test]
    fn batched_fit_matches_direct_sum() {
        let fr = frames(1500);
        let w: Vec<f64> = (0..fr.len()).map(|p| 1.0 + (p % 7) as f64).collect();
        let sizes = Sizes::new(5, 4, 3);
        let s = Series::fit_weighted_frames(&fr, Some(&w), sizes, Scale::Fixed(0.3)).unwrap();
        for &(i, j, k) in &[(0, 0, 0), (4, 3, 2), (2, 1, 1), (3, 0, 2)] {
            let (mut ea, mut eb) = (0.0, 0.0);
            for (f, wp) in fr.iter().zip(&w) {
                let hh = hermite_functions(f.x / 0.3, 5)[i] * hermite_functions(f.y / 0.3, 4)[j] * wp;
                ea += hh * (k as f64 * f.theta).cos();
                eb += hh * (k as f64 * f.theta).sin();
            }
            let norm = 1.0 / (PI * 0.09 * if k == 0 { 2.0 } else { 1.0 });
            assert!((s.a()[[i, j, k]] - norm * ea).abs() < 1e-10, "a{i}{j}{k}");
            let eb = if k == 0 { 0.0 } else { norm * eb };
            assert!((s.b()[[i, j, k]] - eb).abs() < 1e-10, "b{i}{j}{k}");
        }
    }

    #[test]
    fn histogram_fit_equals_frame_fit_at_bin_centres() {
        // Frames sitting exactly on bin centres: both fits must agree.
        let spacing = Spacing { dx: 0.05, dy: 0.05, angles: 8 };
        let grid = Grid { spacing, i0: -5, nx: 11, j0: -2, ny: 9 };
        let mut counts = vec![0u64; grid.len()];
        let mut fr = Vec::new();
        for (idx, c) in counts.iter_mut().enumerate() {
            let n = ((idx * 7919) % 5) as u64;
            *c = n;
            let (i, j, k) = (idx / (grid.ny * 8), (idx / 8) % grid.ny, idx % 8);
            for _ in 0..n {
                fr.push(Frame::from_pose(&Pose::new(grid.x_centre(i), grid.y_centre(j), grid.theta_centre(k))));
            }
        }
        let h = Histogram::from_counts(grid, counts);
        let sizes = Sizes::new(6, 5, 4);
        let a = Series::fit_histogram(&h, sizes, Scale::Auto).unwrap();
        let b = Series::fit_frames(&fr, sizes, Scale::Auto).unwrap();
        assert!((a.scale() - b.scale()).abs() < 1e-14);
        let d = (a.a() - b.a()).mapv(f64::abs).sum() + (a.b() - b.b()).mapv(f64::abs).sum();
        assert!(d < 1e-9 * a.max_abs_coefficient(), "{d}");
        // Without counts, values × volume gives the same.
        let mut h2 = h.clone();
        h2.counts = None;
        let c = Series::fit_histogram(&h2, sizes, Scale::Fixed(a.scale())).unwrap();
        assert!((c.a() - a.a()).mapv(f64::abs).sum() < 1e-9 * a.max_abs_coefficient());
    }

    /// The bin-integrated fit's automatic scale takes the second moment of the spread mass:
    /// the bin centres' plus `(Δx² + Δy²)/12` (cargo-mutants `340:*`; the only other test of
    /// this fit uses a fixed scale).
    #[test]
    fn binned_fit_scales_by_the_spread_second_moment() {
        let grid = Grid { spacing: Spacing { dx: 0.2, dy: 0.1, angles: 4 }, i0: -3, nx: 7, j0: -2, ny: 5 };
        let h = Histogram::from_counts(grid, (0..grid.len()).map(|n| (n % 3) as u64).collect());
        let sizes = Sizes::new(5, 6, 3);
        let got = Series::fit_histogram_binned(&h, sizes, Scale::Auto).unwrap().scale();
        let want = auto_scale(Moments::of_histogram(&h).second + (0.2 * 0.2 + 0.1 * 0.1) / 12.0, sizes);
        assert!((got - want).abs() < 1e-14 * want, "{got} against {want}");
        let centres = Series::fit_histogram(&h, sizes, Scale::Auto).unwrap().scale();
        assert!((centres - want).abs() > 1e-3 * want, "the spread should move the scale: {centres} and {want}");
    }

    #[test]
    fn fit_of_a_series_sampled_densely_reproduces_it() {
        // Fitting the measure ρ dμ given on a fine product quadrature recovers the coefficients.
        let s = crate::hermite::test_support::random_series(Sizes::new(4, 4, 3), 0.3, 9);
        let rule = crate::hermite::quadrature::gauss_hermite_scaled(12);
        let l = 0.3; // ρ·h_i(x/L) carries e^{−x²/L²}: x = L s
        let m = 8;
        let (mut fr, mut w) = (Vec::new(), Vec::new());
        for (&u, &wu) in rule.nodes.iter().zip(&rule.weights) {
            for (&v, &wv) in rule.nodes.iter().zip(&rule.weights) {
                for t in 0..m {
                    let th = 2.0 * PI * t as f64 / m as f64;
                    fr.push(Frame::from_pose(&Pose::new(l * u, l * v, th)));
                    w.push(wu * wv * l * l * 2.0 * PI / m as f64 * s.value(l * u, l * v, th));
                }
            }
        }
        let f = Series::fit_weighted_frames(&fr, Some(&w), s.sizes(), Scale::Fixed(0.3)).unwrap();
        let d = (f.a() - s.a()).mapv(f64::abs).sum() + (f.b() - s.b()).mapv(f64::abs).sum();
        assert!(d < 1e-12, "{d}");
    }

    #[test]
    fn binned_histogram_fits_approach_the_frame_fit_as_the_grid_is_refined() {
        let chain = crate::spec::Spec::paper().chain.slice(0..3);
        let fr = chain.frames();
        let sizes = Sizes::cube(8);
        let exact = Series::fit_frames(&fr, sizes, Scale::Fixed(0.12)).unwrap();
        let dist = |s: &Series| {
            let d = (s.a() - exact.a()).mapv(|v| v * v).sum() + (s.b() - exact.b()).mapv(|v| v * v).sum();
            (d / (exact.a().mapv(|v| v * v).sum() + exact.b().mapv(|v| v * v).sum())).sqrt()
        };
        let mut last = (f64::INFINITY, f64::INFINITY);
        for r in [1usize, 2, 4] {
            let sp = crate::grid::Spacing { dx: 0.04, dy: 0.04, angles: 40 }.refined(r);
            let h = crate::enumerate::enumerate(&chain, sp, &Default::default()).unwrap();
            let b = dist(&Series::fit_histogram_binned(&h, sizes, Scale::Fixed(0.12)).unwrap());
            let c = dist(&Series::fit_histogram(&h, sizes, Scale::Fixed(0.12)).unwrap());
            assert!(
                b < 0.6 * last.0 && c < 0.6 * last.1,
                "refinement {r}: binned {b} (was {}), centre {c} (was {})",
                last.0,
                last.1
            );
            last = (b, c);
        }
        assert!(last.0 < 5e-3 && last.1 < 5e-3, "{last:?}");
    }

    #[test]
    fn bad_inputs_are_refused() {
        let fr = frames(10);
        assert!(Series::fit_frames(&fr, Sizes::new(0, 3, 3), Scale::Auto).is_err());
        assert!(Series::fit_frames(&fr, Sizes::cube(3), Scale::Fixed(-1.0)).is_err());
        assert!(Series::fit_frames(&[], Sizes::cube(3), Scale::Auto).is_err());
        assert!(Series::fit_weighted_frames(&fr, Some(&[1.0]), Sizes::cube(3), Scale::Auto).is_err());
    }
}
