//! Discrete convolution of spatial histograms, for chains far beyond enumeration
//! ([docs/se3.md](../../docs/se3.md), "Convolution").
//!
//! The density of a chain is the convolution of its segments' densities, base first:
//! `(ρ_A * ρ_B)(g) = ∫ ρ_A(h) ρ_B(h⁻¹g) dh`. On histograms this is the **bin-centre model**,
//! as in the planar discrete path: every occupied bin of a factor is replaced by one frame
//! carrying its mass, at its voxel centre with its orientation cell's centre rotation
//! ([`OrientationGrid::centre`]); the product composes every pair of such frames exactly and
//! bins the result. Two products are used:
//!
//! * [`convolve`] — the full product on voxels × orientation cells. A dense FFT over every pair
//!   of orientation cells (576² at level 1) is far too slow in SE(3); instead only the occupied
//!   bins are visited: the cost is (occupied bins of A) × (occupied bins of B) pair
//!   compositions, each one the enumeration kernel's `prefix · leaf` product
//!   ([`super::enumerate`], vectorised), summed in `f64`.
//! * [`position_product`] — the final product of a chain needs only the position marginal:
//!   `P(p) = Σ_{head bins (v, c)} m · P_tail(R_c⁻¹ (p − p_v))`, so the tail's position marginal
//!   is rotated once per occupied head orientation cell and shifted to every occupied head
//!   voxel of that cell: (occupied head bins) × (occupied tail voxels) additions, no orientation
//!   cells in the output.
//!
//! [`discrete`] cuts a chain into segments (the planar rule,
//! [`crate::segment::default_segment_length_of`]), enumerates each exactly, and for a run of
//! `k` identical segments computes the head `S^⌈k/2⌉` by binary powers
//! ([`crate::powers::binary_power`], `O(log k)` full products) and the tail `S^⌊k/2⌋` (the
//! exact marginal of `S` when it is one segment, else a power), then one position product.
//! Chains of different segments fold the head left to right.
//!
//! Masses are summed exactly as products of the factors' masses, so the total is the
//! configuration count to rounding; totals past `1e200` are renormalised into the log factor.
//! The model's error (replacing each bin by its centre) is measured against exact enumeration
//! in the tests and in docs/BENCHMARKS-se3.md.

use super::cell_binner::CellBinner;
use super::enumerate::{
    Leaves, SpatialEnumerateOptions, VoxelBinner, enumerate, enumerate_with_means, leaf_indices_dispatch,
};
use super::histogram::{
    CENTROID, PositionMarginal, STATS, SpatialHistogram, covariance, covariance_blocks, frame_stats,
};
use super::module::SpatialChain;
use super::orientation::OrientationGrid;
use super::se3::{Pose3, mat_mul, mat_vec};
use super::voxel::{Box3, VoxelGrid, VoxelSpacing};
use crate::counter::{balanced_ranges, sum_parts};
use crate::error::{Error, Result};
use crate::progress::Progress;
use ndarray::Array3;
use rayon::prelude::*;
use std::sync::Arc;

/// Totals above this are moved into the log factor.
const RENORMALISE_ABOVE: f64 = 1e200;

/// How a factor's occupied bin is represented in a product.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Model {
    /// The bin's voxel centre and orientation-cell centre (the paper's model).
    BinCentre,
    /// The mass-weighted mean frame of the bin's frames (mean position, mean rotation matrix),
    /// where the factor records it ([`SpatialHistogram::means`]; centres otherwise). The mean
    /// of a pair product is the product of the means, so the products carry exact first
    /// moments; only the bin each pair's mass lands in is approximate.
    #[default]
    BinMean,
}

/// Options of [`convolve`], [`position_product`] and [`discrete`].
#[derive(Debug, Clone, Copy)]
pub struct SpatialConvolutionOptions<'a> {
    /// The representative of a bin.
    pub model: Model,
    /// Modules per segment (`None`: the planar default rule).
    pub segment: Option<usize>,
    /// Refuse when the arrays of one product would exceed this many bytes.
    pub memory_limit: u64,
    /// Refuse segments with more configurations than this.
    pub max_configurations: f64,
    /// The factors (segments and their products) are binned on voxels of edge `Δ/refine`
    /// (the output keeps `Δ`).
    pub refine: usize,
    /// Orientation level of the factors (`None`: the output grid's level plus
    /// [`DEFAULT_FACTOR_LEVELS`] — [`DEFAULT_FACTOR_LEVELS_TWO_SEGMENTS`] for two segments —
    /// at most [`MAX_DEFAULT_FACTOR_LEVEL`], lowered while a segment's enumeration would not
    /// fit `memory_limit`, not below the output's level).
    pub factor_level: Option<u32>,
    /// Advanced as segments are enumerated.
    pub progress: Option<&'a Progress>,
}

/// Default: the factors' orientation cells are this many levels finer than the output's when
/// the chain needs full products ([`convolve`]: their cost grows with the square of the
/// occupied bins, 64× per level).
pub const DEFAULT_FACTOR_LEVELS: u32 = 1;

/// Default for chains of two segments (head one enumerated segment, no full product): the
/// factors are this many levels finer. The head's orientation cells are then the only
/// quantisation of its rotations, and one level more (8× the head bins, 8× the final product)
/// halves the error of 8 twisted paper trusses (2.05 % → 1.15 % relative L1 of the position
/// marginal against Monte Carlo, docs/BENCHMARKS-se3.md).
pub const DEFAULT_FACTOR_LEVELS_TWO_SEGMENTS: u32 = 2;

/// The default factor level is at most this (72·8^3 = 36 864 cells, about 7°).
pub const MAX_DEFAULT_FACTOR_LEVEL: u32 = 3;

impl Default for SpatialConvolutionOptions<'_> {
    fn default() -> Self {
        SpatialConvolutionOptions {
            model: Model::BinMean,
            segment: None,
            memory_limit: crate::grid::DEFAULT_MEMORY_LIMIT,
            max_configurations: crate::enumerate::DEFAULT_MAX_CONFIGURATIONS,
            refine: 1,
            factor_level: None,
            progress: None,
        }
    }
}

/// What [`discrete`] computed.
#[derive(Debug, Clone)]
pub struct SpatialDiscrete {
    /// The chain's position marginal.
    pub position: PositionMarginal,
    /// Modules per segment.
    pub segment: usize,
    /// Full products ([`convolve`]) performed.
    pub full_products: usize,
    /// Position products ([`position_product`]) performed (0 or 1).
    pub position_products: usize,
    /// Largest number of occupied bins of a full factor.
    pub largest_factor_bins: usize,
    /// The factors' voxel edges.
    pub factor_spacing: VoxelSpacing,
    /// The factors' orientation cells.
    pub factor_orientation: OrientationGrid,
}

/// The representative frames of a histogram's occupied bins under `model` and their masses.
fn representatives(h: &SpatialHistogram, model: Model) -> (Vec<Pose3>, Vec<f64>) {
    let poses = match (&h.means, model) {
        (Some(means), Model::BinMean) => means
            .iter()
            .map(|m| Pose3::new([m[0], m[1], m[2]], [[m[3], m[4], m[5]], [m[6], m[7], m[8]], [m[9], m[10], m[11]]]))
            .collect(),
        _ => {
            let centres: Vec<_> = (0..h.orientation.len()).map(|c| h.orientation.centre(c)).collect();
            h.keys
                .iter()
                .map(|&k| {
                    let (v, c) = h.split_key(k);
                    Pose3::new(h.voxels.centre(v), centres[c])
                })
                .collect()
        }
    };
    (poses, h.mass.clone())
}

/// The box of the occupied voxels' centres.
fn centre_box(h: &SpatialHistogram) -> Box3 {
    let mut b = Box3::EMPTY;
    let n = h.orientation.len() as u64;
    let mut last = u64::MAX;
    for &k in &h.keys {
        if k / n != last {
            last = k / n;
            b = b.with(&h.voxels.centre(last as usize));
        }
    }
    b
}

/// The grid holding every `p_a + R q` with `p_a` in `a` and `|q| ≤ r`, one voxel of padding.
fn product_voxels(spacing: VoxelSpacing, a: &Box3, r: f64) -> VoxelGrid {
    let b = Box3 { lo: a.lo.map(|v| v - r), hi: a.hi.map(|v| v + r) };
    VoxelGrid::covering(spacing, &b, 1)
}

fn norm(p: &[f64; 3]) -> f64 {
    (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt()
}

fn check_factors(a: &VoxelGrid, b: &VoxelGrid, oa: &OrientationGrid, ob: Option<&OrientationGrid>) -> Result<()> {
    if a.spacing != b.spacing {
        return Err(Error::Mismatch(format!("voxel spacings {:?} and {:?} differ", a.spacing, b.spacing)));
    }
    if let Some(ob) = ob.filter(|ob| *ob != oa) {
        return Err(Error::Mismatch(format!("orientation levels {} and {} differ", oa.level, ob.level)));
    }
    Ok(())
}

/// Refuses `copies` dense `f64` arrays of `bins` bins past `limit`.
fn check_dense(voxels: &VoxelGrid, per_voxel: u64, limit: u64, what: &str) -> Result<()> {
    let copies = rayon::current_num_threads() as u64 + 1;
    voxels.check_memory(per_voxel * 8, copies, limit, what)
}

/// Moves a total past [`RENORMALISE_ABOVE`] into the log factor.
fn renormalise(mass: &mut [f64], log_factor: &mut f64) {
    let total: f64 = mass.iter().sum();
    if total > RENORMALISE_ABOVE && total.is_finite() {
        let inv = 1.0 / total;
        mass.iter_mut().for_each(|m| *m *= inv);
        *log_factor += total.ln();
    }
}

/// The full product `a * b` (a on the base side) in the bin-centre model, cropped to its
/// occupied voxels.
///
/// # Errors
/// [`Error::Mismatch`] for different voxel spacings or orientation levels,
/// [`Error::TooMuchMemory`] when the per-worker dense arrays over the product's voxels × cells
/// would exceed `opts.memory_limit`, [`Error::GridTooLarge`] past 2^31 bins.
///
/// # Panics
/// Never: every mass is added to an entry pushed just before.
pub fn convolve(
    a: &SpatialHistogram,
    b: &SpatialHistogram,
    opts: &SpatialConvolutionOptions,
) -> Result<SpatialHistogram> {
    check_factors(&a.voxels, &b.voxels, &a.orientation, Some(&b.orientation))?;
    let o = a.orientation;
    let (pa, ma) = representatives(a, opts.model);
    let (pb, mb) = representatives(b, opts.model);
    let rb = pb.iter().map(|p| norm(&p.p)).fold(0.0, f64::max);
    let voxels = product_voxels(a.voxels.spacing, &centre_box(a), rb);
    let bins = voxels.len() * o.len();
    if bins >= i32::MAX as usize {
        return Err(Error::GridTooLarge {
            context: "spatial product".into(),
            reason: format!("{bins} bins exceed 2^31"),
        });
    }
    let mut log_factor = a.log_factor + b.log_factor;
    let (vb, cb) = (VoxelBinner::new(&voxels), CellBinner::new(&o));
    let ncell = o.len() as f64;
    let parts = rayon::current_num_threads();
    let h = match opts.model {
        Model::BinCentre => {
            let what = format!("a full spatial product with {} orientation cells", o.len());
            check_dense(&voxels, o.len() as u64 * 8, opts.memory_limit, &what)?;
            let leaves = Leaves::new(&pb);
            let dense = sum_parts(balanced_ranges(&vec![1; pa.len()], parts), bins, |range, out| {
                let mut idx = vec![0u32; pb.len()];
                for i in range {
                    leaf_indices_dispatch(&pa[i], &leaves, &vb, &cb, ncell, &mut idx);
                    let w = ma[i];
                    for (&k, &m) in idx.iter().zip(&mb) {
                        out[k as usize] += w * m;
                    }
                }
            });
            let (mut keys, mut mass) = (Vec::new(), Vec::new());
            for (k, &m) in dense.iter().enumerate() {
                if m != 0.0 {
                    keys.push(k as u64);
                    mass.push(m);
                }
            }
            renormalise(&mut mass, &mut log_factor);
            SpatialHistogram { voxels, orientation: o, keys, mass, log_factor, exact: false, means: None }
        }
        Model::BinMean => {
            // Per worker: a bin → record map and records (mass, Σ m·p, Σ m·R).
            let what = format!("a full spatial product (bin means) with {} orientation cells", o.len());
            check_dense(&voxels, o.len() as u64 * 4, opts.memory_limit, &what)?;
            let q = super::orientation::offset();
            let records: Vec<Vec<(u64, [f64; STATS + 1])>> = balanced_ranges(&vec![1; pa.len()], parts)
                .into_par_iter()
                .map(|range| {
                    let mut slot = vec![u32::MAX; bins];
                    let mut recs: Vec<(u64, [f64; STATS + 1])> = Vec::new();
                    for i in range {
                        let x = &pa[i];
                        let qx = mat_mul(&q, &x.r);
                        for (y, &my) in pb.iter().zip(&mb) {
                            let f = x.compose(y);
                            let m = mat_mul(&qx, &y.r);
                            let n = (m[0][2] * m[0][2] + m[1][2] * m[1][2] + m[2][2] * m[2][2]).sqrt();
                            let axis = [m[0][2] / n, m[1][2] / n, m[2][2] / n];
                            let cell = cb.cell(axis, m[2][0], m[2][1], m[1][0], m[1][1]);
                            let key = (vb.index_f64(f.p[0], f.p[1], f.p[2]) * ncell + cell) as usize;
                            if slot[key] == u32::MAX {
                                slot[key] = recs.len() as u32;
                                recs.push((key as u64, [0.0; STATS + 1]));
                            }
                            let w = ma[i] * my;
                            let r = &mut recs[slot[key] as usize].1;
                            r[0] += w;
                            // The pair's mean frame (the spread within a pair is not carried).
                            let st = frame_stats(&f.p, &f.r);
                            r[1..].iter_mut().zip(&st).for_each(|(a, b)| *a += w * b);
                        }
                    }
                    recs
                })
                .collect();
            let mut all: Vec<(u64, [f64; STATS + 1])> = records.into_iter().flatten().collect();
            all.sort_by_key(|r| r.0);
            let (mut keys, mut mass, mut means) = (Vec::new(), Vec::new(), Vec::new());
            let mut sums: Vec<[f64; STATS]> = Vec::new();
            for (k, r) in all {
                if keys.last() != Some(&k) {
                    keys.push(k);
                    mass.push(0.0);
                    sums.push([0.0; STATS]);
                }
                *mass.last_mut().expect("pushed") += r[0];
                let s = sums.last_mut().expect("pushed");
                (0..STATS).for_each(|e| s[e] += r[1 + e]);
            }
            for (s, &m) in sums.iter().zip(&mass) {
                means.push(std::array::from_fn(|e| s[e] / m));
            }
            renormalise(&mut mass, &mut log_factor);
            SpatialHistogram { voxels, orientation: o, keys, mass, log_factor, exact: false, means: Some(means) }
        }
    };
    Ok(h.cropped())
}

/// `erf(x)` to about 1.5e-7 (Abramowitz & Stegun 7.1.26).
fn erf(x: f64) -> f64 {
    let t = 1.0 / (1.0 + 0.327_591_1 * x.abs());
    let y = 1.0
        - (((((1.061_405_429 * t - 1.453_152_027) * t) + 1.421_413_741) * t - 0.284_496_736) * t + 0.254_829_592)
            * t
            * (-x * x).exp();
    if x < 0.0 { -y } else { y }
}

/// Largest stencil half-width (voxels) of [`GaussSplat`].
const MAX_HALF_WIDTH: i64 = 3;

/// The bin masses of a small Gaussian cloud on a voxel grid: a mass at mean `μ` with variance
/// `σ²` per axis is shared by the voxels around `μ` in proportion to the Gaussian's integral
/// over each (separable, cut at [`MAX_HALF_WIDTH`] voxels and renormalised, so mass is kept).
/// With `σ → 0` it is the nearest-voxel rule. Indices are clamped to the grid (callers pass
/// grids with room).
struct GaussSplat {
    inv: [f64; 3],
    first: [f64; 3],
    n: [i64; 3],
    ny: usize,
    nz: usize,
}

impl GaussSplat {
    fn new(g: &VoxelGrid) -> GaussSplat {
        GaussSplat {
            inv: [1.0 / g.spacing.dx, 1.0 / g.spacing.dy, 1.0 / g.spacing.dz],
            first: [g.i0 as f64, g.j0 as f64, g.k0 as f64],
            n: [g.nx as i64, g.ny as i64, g.nz as i64],
            ny: g.ny,
            nz: g.nz,
        }
    }

    /// Weights along axis `a`: first index and up to `2·MAX_HALF_WIDTH + 1` weights.
    #[inline(always)]
    fn axis(&self, a: usize, x: f64, var: f64, w: &mut [f64; 7]) -> (usize, usize) {
        let u = x * self.inv[a] - self.first[a];
        let c = (u + 0.5).floor();
        let s = var.max(0.0).sqrt() * self.inv[a];
        let clamp = |i: i64| i.clamp(0, self.n[a] - 1) as usize;
        if s < 0.02 {
            w[0] = 1.0;
            return (clamp(c as i64), 1);
        }
        let k = ((3.0 * s + 0.5).ceil() as i64).min(MAX_HALF_WIDTH);
        let lo = (c as i64 - k).clamp(0, self.n[a] - 1);
        let hi = (c as i64 + k).clamp(0, self.n[a] - 1);
        let z = std::f64::consts::FRAC_1_SQRT_2 / s;
        let mut prev = erf((lo as f64 - 0.5 - u) * z);
        let mut total = 0.0;
        for (o, i) in (lo..=hi).enumerate() {
            let next = erf((i as f64 + 0.5 - u) * z);
            w[o] = next - prev;
            total += w[o];
            prev = next;
        }
        let len = (hi - lo + 1) as usize;
        if total > 0.0 {
            w[..len].iter_mut().for_each(|v| *v /= total);
        } else {
            w[..len].iter_mut().for_each(|v| *v = 0.0);
            w[((c as i64).clamp(lo, hi) - lo) as usize] = 1.0;
        }
        (lo as usize, len)
    }

    #[inline(always)]
    fn add(&self, p: [f64; 3], var: [f64; 3], m: f64, out: &mut [f64]) {
        let (mut wx, mut wy, mut wz) = ([0.0; 7], [0.0; 7], [0.0; 7]);
        let (i0, ni) = self.axis(0, p[0], var[0], &mut wx);
        let (j0, nj) = self.axis(1, p[1], var[1], &mut wy);
        let (k0, nk) = self.axis(2, p[2], var[2], &mut wz);
        for (di, &a) in wx[..ni].iter().enumerate() {
            for (dj, &b) in wy[..nj].iter().enumerate() {
                let base = ((i0 + di) * self.ny + j0 + dj) * self.nz + k0;
                let ab = m * a * b;
                for (dk, &c) in wz[..nk].iter().enumerate() {
                    out[base + dk] += ab * c;
                }
            }
        }
    }
}

/// Spreads a mass with a given mean and full covariance over the voxels: the Gaussian of the
/// covariance's diagonal integrated over each voxel ([`GaussSplat`]), plus, for each pair of
/// axes, a quarter of their covariance (voxel units) times the cross stencil (+1 at `(±1, ±1)`,
/// −1 at `(±1, ∓1)` around the nearest voxel, in the plane of the two axes). The cross stencil
/// sums to zero and has no first moments and no second moments along single axes, so it
/// changes only that covariance: mass and mean are kept (away from the grid's border), and the
/// voxel masses carry the correlation that rotating the tail by a spread of head rotations
/// produces (displacements `δω × q` perpendicular to the lever `q`). It may make a few
/// weights slightly negative, as the planar moment-corrected kernel does.
///
/// Measured against exact enumeration (4 twisted paper trusses, 2 + 2 modules, Δ = 0.1): the
/// diagonal alone gives 4.97 % relative L1 at factor level 2, with the cross stencil 3.34 %. A
/// 27-voxel stencil matching mean and covariance plus `Δ²/12` per axis (the planar
/// moment-corrected recipe) was worse, 5.46 %: the frames of one pair are far from a smooth
/// density at the voxel scale, and the Gaussian integral over each voxel follows them better.
struct CovarianceSplat {
    /// The diagonal part, and the grid constants both use.
    gauss: GaussSplat,
}

impl CovarianceSplat {
    fn new(g: &VoxelGrid) -> CovarianceSplat {
        CovarianceSplat { gauss: GaussSplat::new(g) }
    }

    #[inline(always)]
    fn flat(&self, i: [i64; 3]) -> usize {
        let c = |a: usize| i[a].clamp(0, self.gauss.n[a] - 1) as usize;
        (c(0) * self.gauss.ny + c(1)) * self.gauss.nz + c(2)
    }

    #[inline(always)]
    fn add(&self, mu: [f64; 3], cov: &[[f64; 3]; 3], m: f64, out: &mut [f64]) {
        self.gauss.add(mu, [cov[0][0], cov[1][1], cov[2][2]], m, out);
        let c: [i64; 3] =
            std::array::from_fn(|a| (mu[a] * self.gauss.inv[a] - self.gauss.first[a] + 0.5).floor() as i64);
        for (a, b) in [(0usize, 1usize), (0, 2), (1, 2)] {
            let k = 0.25 * m * cov[a][b] * self.gauss.inv[a] * self.gauss.inv[b];
            if k == 0.0 {
                continue;
            }
            for (da, db, sign) in [(1i64, 1i64, 1.0), (-1, -1, 1.0), (1, -1, -1.0), (-1, 1, -1.0)] {
                let mut i = c;
                i[a] += da;
                i[b] += db;
                out[self.flat(i)] += sign * k;
            }
        }
    }
}

/// The position marginal of `head * tail` (head on the base side) from the head's full
/// histogram and the tail's position marginal only, binned on voxels of edges `out` (the
/// factors' may be finer), under `opts.model`; cropped.
///
/// # Errors
/// [`Error::Mismatch`] for different voxel spacings, [`Error::TooMuchMemory`] when the
/// per-worker arrays over the product's voxels would exceed `opts.memory_limit`.
///
/// # Panics
/// Never: the dense buffer has the voxel grid's size by construction.
pub fn position_product(
    head: &SpatialHistogram,
    tail: &PositionMarginal,
    out: VoxelSpacing,
    opts: &SpatialConvolutionOptions,
) -> Result<PositionMarginal> {
    check_factors(&head.voxels, &tail.voxels, &head.orientation, None)?;
    let o = head.orientation;
    let means = opts.model == Model::BinMean;
    // Occupied tail voxels: centres (or centroids) and masses, as coordinate arrays, with each
    // voxel's position covariance (from its second moments, or a uniform cube's).
    let sp = tail.voxels.spacing;
    let cube = [[sp.dx * sp.dx / 12.0, 0.0, 0.0], [0.0, sp.dy * sp.dy / 12.0, 0.0], [0.0, 0.0, sp.dz * sp.dz / 12.0]];
    let (mut q, mut w, mut tail_cov) = (Vec::new(), Vec::new(), Vec::new());
    for (v, &m) in tail.mass.iter().enumerate() {
        if m != 0.0 {
            match (&tail.centroids, means) {
                (Some(c), true) => {
                    let c: &[f64; CENTROID] = &c[v];
                    q.push([c[0], c[1], c[2]]);
                    let e = |a: usize, b: usize| {
                        let n = super::histogram::CENTROID_PAIRS.iter().position(|&p| p == (a.min(b), a.max(b)));
                        c[3 + n.expect("a listed pair")] - c[a] * c[b]
                    };
                    tail_cov.push(std::array::from_fn(|a| std::array::from_fn(|b| e(a, b))));
                }
                _ => {
                    q.push(tail.voxels.centre(v));
                    tail_cov.push(cube);
                }
            }
            w.push(m);
        }
    }
    let rt = q.iter().map(norm).fold(0.0, f64::max);
    let voxels = product_voxels(
        out,
        &centre_box(head),
        rt + norm(&[head.voxels.spacing.dx, head.voxels.spacing.dy, head.voxels.spacing.dz]),
    );
    check_dense(&voxels, 1, opts.memory_limit, "a spatial position product")?;
    let vb = VoxelBinner::new(&voxels);
    let parts = 4 * rayon::current_num_threads();
    let n = q.len();
    let (qx, qy, qz): (Vec<f64>, Vec<f64>, Vec<f64>) =
        (q.iter().map(|p| p[0]).collect(), q.iter().map(|p| p[1]).collect(), q.iter().map(|p| p[2]).collect());
    // Bin means: each pair's mass is spread over the voxels with the first and second moments
    // of the pair's frames ([`CovarianceSplat`]): mean `p̄ + R̄ q̄`, covariance that of `p + R q̄`
    // over the head bin's frames ([`covariance`], exact from the bin's second moments) plus
    // the tail voxel's own covariance rotated by the head bin's mean rotation.
    let splat = CovarianceSplat::new(&voxels);
    let head_means = head.means.as_ref().filter(|_| means);
    let dense = if let Some(means) = head_means {
        // Bin means: every head bin rotates the tail by its own mean rotation.
        let (poses, mass) = representatives(head, Model::BinMean);
        sum_parts(balanced_ranges(&vec![1; poses.len()], parts), voxels.len(), |range, out| {
            for i in range {
                let (p, r, m) = (&poses[i].p, &poses[i].r, mass[i]);
                let blocks = covariance_blocks(&means[i]);
                for s in 0..n {
                    let (u, v, t) = (qx[s], qy[s], qz[s]);
                    let x = [
                        p[0] + r[0][0] * u + r[0][1] * v + r[0][2] * t,
                        p[1] + r[1][0] * u + r[1][1] * v + r[1][2] * t,
                        p[2] + r[2][0] * u + r[2][1] * v + r[2][2] * t,
                    ];
                    let mut cov = covariance(&blocks, &[u, v, t]);
                    let rc = mat_mul(r, &tail_cov[s]);
                    for a in 0..3 {
                        for b in a..3 {
                            let e = rc[a][0] * r[b][0] + rc[a][1] * r[b][1] + rc[a][2] * r[b][2];
                            cov[a][b] += e;
                            if b != a {
                                cov[b][a] += e;
                            }
                        }
                    }
                    splat.add(x, &cov, m * w[s], out);
                }
            }
        })
    } else {
        // Bin centres: the tail is rotated once per occupied head cell, then shifted to every
        // occupied head voxel of that cell.
        let mut by_cell: Vec<Vec<([f64; 3], f64)>> = vec![Vec::new(); o.len()];
        for (&k, &m) in head.keys.iter().zip(&head.mass) {
            let (v, c) = head.split_key(k);
            by_cell[c].push((head.voxels.centre(v), m));
        }
        let cells: Vec<usize> = (0..o.len()).filter(|&c| !by_cell[c].is_empty()).collect();
        let weights: Vec<usize> = cells.iter().map(|&c| by_cell[c].len()).collect();
        sum_parts(balanced_ranges(&weights, parts), voxels.len(), |range, out| {
            let mut idx = vec![0.0f64; n];
            let (mut rx, mut ry, mut rz) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
            for &c in &cells[range] {
                let r = o.centre(c);
                for s in 0..n {
                    let t = mat_vec(&r, &[qx[s], qy[s], qz[s]]);
                    (rx[s], ry[s], rz[s]) = (t[0], t[1], t[2]);
                }
                for &(p, m) in &by_cell[c] {
                    for s in 0..n {
                        idx[s] = vb.index_f64(p[0] + rx[s], p[1] + ry[s], p[2] + rz[s]);
                    }
                    for (&k, &ws) in idx.iter().zip(&w) {
                        out[k as usize] += m * ws;
                    }
                }
            }
        })
    };
    let mut mass = Array3::from_shape_vec(voxels.shape(), dense).expect("voxel-sized");
    let mut log_factor = head.log_factor + tail.log_factor;
    renormalise(mass.as_slice_mut().expect("standard layout"), &mut log_factor);
    Ok(PositionMarginal { voxels, mass, log_factor, centroids: None }.cropped())
}

/// The exact position marginal of a chain short enough to be one segment.
fn exact_on(
    chain: &SpatialChain,
    spacing: VoxelSpacing,
    orientation: OrientationGrid,
    eopts: &SpatialEnumerateOptions,
) -> Result<PositionMarginal> {
    Ok(enumerate(chain, spacing, orientation, eopts)?.position())
}

/// Cuts `chain` into segments of `length` modules (the last may be shorter), grouping runs of
/// identical neighbours: `(segment, copies)`, base first.
///
/// # Panics
/// If `length` is 0.
pub fn segment_runs(chain: &SpatialChain, length: usize) -> Vec<(SpatialChain, usize)> {
    assert!(length > 0, "expected a positive segment length, got 0");
    let same = |a: &SpatialChain, b: &SpatialChain| {
        a.len() == b.len() && a.modules.iter().zip(&b.modules).all(|(x, y)| Arc::ptr_eq(x, y) || x == y)
    };
    let mut runs: Vec<(SpatialChain, usize)> = Vec::new();
    let mut start = 0;
    while start < chain.len() {
        let seg = chain.slice(start..(start + length).min(chain.len()));
        match runs.last_mut() {
            Some((s, n)) if same(s, &seg) => *n += 1,
            _ => runs.push((seg, 1)),
        }
        start += length;
    }
    runs
}

/// The position marginal of `chain` by discrete convolution of its segments (module docs).
///
/// # Errors
/// As [`enumerate`] for the segments, [`convolve`] and [`position_product`].
///
/// # Panics
/// Never: a chain has at least one segment.
pub fn discrete(
    chain: &SpatialChain,
    spacing: VoxelSpacing,
    orientation: OrientationGrid,
    opts: &SpatialConvolutionOptions,
) -> Result<SpatialDiscrete> {
    let segment = opts.segment.unwrap_or_else(|| {
        crate::segment::default_segment_length_of(chain.modules.iter().map(|m| m.len()), chain.len())
    });
    if opts.refine == 0 {
        return Err(Error::invalid("discrete convolution", "refine", "must be at least 1, got 0"));
    }
    let r = opts.refine as f64;
    let fspacing = VoxelSpacing { dx: spacing.dx / r, dy: spacing.dy / r, dz: spacing.dz / r };
    let two_segments = chain.len().div_ceil(segment) == 2;
    let finer = if two_segments { DEFAULT_FACTOR_LEVELS_TWO_SEGMENTS } else { DEFAULT_FACTOR_LEVELS };
    let eopts = SpatialEnumerateOptions {
        max_configurations: opts.max_configurations,
        memory_limit: opts.memory_limit,
        progress: opts.progress,
    };
    let runs = segment_runs(chain, segment);
    let flevel = match opts.factor_level {
        Some(l) => l,
        None => {
            // The default level, lowered (not below the output's) until every segment's
            // enumeration fits the memory limit: a finer grid that cannot be counted is no
            // default.
            let mut l = (orientation.level + finer).min(MAX_DEFAULT_FACTOR_LEVEL).max(orientation.level);
            let with_means = opts.model == Model::BinMean;
            let fits = |l: u32| {
                let o = OrientationGrid::new(l);
                runs.iter().all(|(s, _)| super::enumerate::enumeration_fits(s, fspacing, &o, &eopts, with_means))
            };
            while l > orientation.level && !fits(l) {
                l -= 1;
            }
            l
        }
    };
    if flevel > super::orientation::MAX_LEVEL {
        return Err(Error::invalid(
            "discrete convolution",
            "factor_level",
            format!("must be at most {}, got {flevel}", super::orientation::MAX_LEVEL),
        ));
    }
    let forient = OrientationGrid::new(flevel);
    let mut full_products = 0;
    let mut largest = 0;
    let mut mul = |x: &SpatialHistogram, y: &SpatialHistogram| -> Result<SpatialHistogram> {
        full_products += 1;
        largest = largest.max(x.occupied()).max(y.occupied());
        convolve(x, y, opts)
    };
    let enumerate_seg = |s: &SpatialChain| match opts.model {
        Model::BinCentre => enumerate(s, fspacing, forient, &eopts),
        Model::BinMean => enumerate_with_means(s, fspacing, forient, &eopts),
    };
    let (head, tail) = if runs.len() == 1 && runs[0].1 >= 2 {
        // One run of k identical segments: head S^⌈k/2⌉, tail S^⌊k/2⌋.
        let (seg, k) = &runs[0];
        let s = enumerate_seg(seg)?;
        let (h, t) = (k.div_ceil(2), k / 2);
        let head = crate::powers::binary_power(&s, h as u64, &mut mul)?;
        let tail = if t == 1 {
            s.position()
        } else if t == h {
            head.position()
        } else {
            crate::powers::binary_power(&s, t as u64, &mut mul)?.position()
        };
        (Some(head), tail)
    } else {
        // Head: every segment but the last (runs by binary powers); tail: the last, exact.
        let mut pieces: Vec<(SpatialChain, usize)> = runs;
        let last = {
            let (seg, n) = pieces.last_mut().expect("a chain has a segment");
            *n -= 1;
            seg.clone()
        };
        if pieces.last().is_some_and(|p| p.1 == 0) {
            pieces.pop();
        }
        let mut head: Option<SpatialHistogram> = None;
        for (seg, n) in &pieces {
            let s = enumerate_seg(seg)?;
            let p = crate::powers::binary_power(&s, *n as u64, &mut mul)?;
            head = Some(match head {
                None => p,
                Some(h) => mul(&h, &p)?,
            });
        }
        (head, enumerate_seg(&last)?.position())
    };
    let (position, position_products) = match &head {
        None => (exact_on(chain, spacing, orientation, &eopts)?, 0),
        Some(h) => {
            largest = largest.max(h.occupied());
            (position_product(h, &tail, spacing, opts)?, 1)
        }
    };
    Ok(SpatialDiscrete {
        position,
        segment,
        full_products,
        position_products,
        largest_factor_bins: largest,
        factor_spacing: fspacing,
        factor_orientation: forient,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spatial::histogram::spread_along;
    use crate::spatial::module::SpatialModule;
    use crate::spatial::module::tests::twisted_truss;
    use std::f64::consts::FRAC_PI_2;

    /// The bin-centre model's product written out: every pair of representative frames
    /// composed with `Pose3::compose`, located with `VoxelGrid::locate` and `OrientationGrid::cell`.
    fn brute_product(a: &SpatialHistogram, b: &SpatialHistogram, grid: &VoxelGrid) -> SpatialHistogram {
        let (pa, ma) = representatives(a, Model::BinCentre);
        let (pb, mb) = representatives(b, Model::BinCentre);
        let n = a.orientation.len() as u64;
        let mut pairs = Vec::new();
        for (x, wx) in pa.iter().zip(&ma) {
            for (y, wy) in pb.iter().zip(&mb) {
                let f = x.compose(y);
                let key = grid.locate(&f.p).expect("inside") as u64 * n + a.orientation.cell(&f.r) as u64;
                pairs.push((key, wx * wy));
            }
        }
        SpatialHistogram::from_pairs(*grid, a.orientation, pairs)
    }

    fn exact(chain: &SpatialChain, d: f64, level: u32) -> SpatialHistogram {
        enumerate(chain, VoxelSpacing::cubic(d), OrientationGrid::new(level), &Default::default()).unwrap()
    }

    fn with_means(chain: &SpatialChain, d: f64, level: u32) -> SpatialHistogram {
        enumerate_with_means(chain, VoxelSpacing::cubic(d), OrientationGrid::new(level), &Default::default()).unwrap()
    }

    fn two_chains() -> (SpatialChain, SpatialChain) {
        let r = SpatialModule::revolute3(
            "r",
            [1.0, 0.0, 1.0],
            [0.0, 0.1, 0.05],
            &crate::manipulator::linspace(7, -1.2, 1.2),
        )
        .unwrap();
        (
            SpatialChain::repeat(twisted_truss(3, FRAC_PI_2), 2),
            SpatialChain::new(vec![Arc::new(twisted_truss(3, 0.4)), Arc::new(r)]),
        )
    }

    #[test]
    fn bin_centre_products_match_their_slow_twins() {
        let (ca, cb) = two_chains();
        let (a, b) = (exact(&ca, 0.05, 1), exact(&cb, 0.05, 1));
        let opts = SpatialConvolutionOptions { model: Model::BinCentre, ..Default::default() };
        let ab = convolve(&a, &b, &opts).unwrap();
        let slow = brute_product(&a, &b, &ab.voxels);
        let total = a.total() * b.total();
        assert!((ab.total() - total).abs() < 1e-9 * total);
        // Only pairs within rounding of a face may land differently.
        assert!(ab.l1_bins(&slow) < 1e-6 * total, "{}", ab.l1_bins(&slow));
        // The position product (tail rotated once per head cell) is the full product's marginal.
        let p = position_product(&a, &b.position(), a.voxels.spacing, &opts).unwrap();
        assert!(p.relative_l1(&ab.position()) < 1e-6);
        assert!((p.mass_sum() - total).abs() < 1e-9 * total);
    }

    #[test]
    fn bin_means_carry_exact_first_moments() {
        let (ca, cb) = two_chains();
        // A grid off the trusses' 0.05 lattice, so no frame sits on a voxel face.
        let (a, b) = (with_means(&ca, 0.0937, 0), with_means(&cb, 0.0937, 0));
        let ab = convolve(&a, &b, &Default::default()).unwrap();
        // The mean end frame of the product equals that of every frame of the joined chain.
        let joined = SpatialChain::new(ca.modules.iter().chain(&cb.modules).cloned().collect());
        let frames = joined.frames();
        let n = frames.len() as f64;
        let total: f64 = ab.mass.iter().sum();
        assert!((total - n).abs() < 1e-9 * n);
        let means = ab.means.as_ref().unwrap();
        for e in 0..12 {
            let exact: f64 =
                frames.iter().map(|f| if e < 3 { f.p[e] } else { f.r[(e - 3) / 3][(e - 3) % 3] }).sum::<f64>() / n;
            let got: f64 = ab.mass.iter().zip(means).map(|(m, s)| m * s[e]).sum::<f64>() / total;
            assert!((exact - got).abs() < 1e-12, "entry {e}: {got} vs {exact}");
        }
        // Per bin, the recorded spread is the frames' variance (enumerated segment).
        let sp = a.voxels;
        let (k, st) = (a.keys[a.occupied() / 2], &a.means.as_ref().unwrap()[a.occupied() / 2]);
        let inside: Vec<Pose3> = ca
            .frames()
            .into_iter()
            .filter(|f| {
                sp.locate(&f.p).map(|v| v as u64 * a.orientation.len() as u64 + a.orientation.cell(&f.r) as u64)
                    == Some(k)
            })
            .collect();
        assert!(!inside.is_empty());
        let q = [0.3, -0.2, 0.5];
        // The full covariance of p + R q over the bin's frames.
        let cov = covariance(&covariance_blocks(st), &q);
        let xs: Vec<[f64; 3]> = inside
            .iter()
            .map(|f| std::array::from_fn(|a| f.p[a] + (0..3).map(|j| f.r[a][j] * q[j]).sum::<f64>()))
            .collect();
        let nf = xs.len() as f64;
        let mean: [f64; 3] = std::array::from_fn(|a| xs.iter().map(|x| x[a]).sum::<f64>() / nf);
        for a in 0..3 {
            for b in 0..3 {
                let c = xs.iter().map(|x| (x[a] - mean[a]) * (x[b] - mean[b])).sum::<f64>() / nf;
                assert!((cov[a][b] - c).abs() < 1e-10, "covariance ({a}, {b}): {} vs {c}", cov[a][b]);
            }
        }
        for ax in 0..3 {
            let vals: Vec<f64> =
                inside.iter().map(|f| f.p[ax] + (0..3).map(|j| f.r[ax][j] * q[j]).sum::<f64>()).collect();
            let m = vals.iter().sum::<f64>() / vals.len() as f64;
            let var = vals.iter().map(|v| (v - m).powi(2)).sum::<f64>() / vals.len() as f64;
            assert!(
                (spread_along(st, ax, &q) - var).abs() < 1e-10,
                "axis {ax}: {} vs {var}, {} frames of {}",
                spread_along(st, ax, &q),
                inside.len(),
                a.mass[a.occupied() / 2]
            );
        }
    }

    #[test]
    fn gaussian_splat_keeps_mass_and_mean() {
        let g = VoxelGrid { spacing: VoxelSpacing::cubic(0.1), i0: -5, nx: 11, j0: -5, ny: 11, k0: -5, nz: 11 };
        let s = GaussSplat::new(&g);
        for (p, var) in [([0.013, -0.04, 0.12], [0.0, 0.0, 0.0]), ([0.013, -0.04, 0.12], [0.005, 0.008, 0.006])] {
            let mut out = vec![0.0; g.len()];
            s.add(p, var, 2.0, &mut out);
            let total: f64 = out.iter().sum();
            assert!((total - 2.0).abs() < 1e-12);
            let mean: Vec<f64> =
                (0..3).map(|a| out.iter().enumerate().map(|(v, m)| m * g.centre(v)[a]).sum::<f64>() / total).collect();
            if var[0] == 0.0 {
                // The nearest-voxel rule.
                assert_eq!(out[g.locate(&p).unwrap()], 2.0);
            } else {
                for a in 0..3 {
                    assert!((mean[a] - p[a]).abs() < 2e-3, "axis {a}: {} vs {}", mean[a], p[a]);
                }
            }
        }
    }

    #[test]
    fn covariance_splat_adds_the_cross_covariance_only() {
        let g = VoxelGrid { spacing: VoxelSpacing::cubic(0.1), i0: -5, nx: 11, j0: -5, ny: 11, k0: -5, nz: 11 };
        let (gauss, full) = (GaussSplat::new(&g), CovarianceSplat::new(&g));
        let mu = [0.013, -0.04, 0.12];
        let cov = [[0.004, 0.0015, -0.001], [0.0015, 0.006, 0.002], [-0.001, 0.002, 0.005]];
        let (mut a, mut b) = (vec![0.0; g.len()], vec![0.0; g.len()]);
        gauss.add(mu, [cov[0][0], cov[1][1], cov[2][2]], 2.0, &mut a);
        full.add(mu, &cov, 2.0, &mut b);
        let moments = |h: &[f64]| {
            let m: f64 = h.iter().sum();
            let mean: [f64; 3] =
                std::array::from_fn(|x| h.iter().enumerate().map(|(v, w)| w * g.centre(v)[x]).sum::<f64>() / m);
            let c: [[f64; 3]; 3] = std::array::from_fn(|x| {
                std::array::from_fn(|y| {
                    h.iter()
                        .enumerate()
                        .map(|(v, w)| w * (g.centre(v)[x] - mean[x]) * (g.centre(v)[y] - mean[y]))
                        .sum::<f64>()
                        / m
                })
            });
            (m, mean, c)
        };
        let ((ma, mean_a, ca), (mb, mean_b, cb)) = (moments(&a), moments(&b));
        assert!((ma - 2.0).abs() < 1e-12 && (mb - 2.0).abs() < 1e-12);
        for x in 0..3 {
            assert!((mean_a[x] - mean_b[x]).abs() < 1e-15);
            for y in 0..3 {
                let added = if x == y { 0.0 } else { cov[x][y] };
                assert!((cb[x][y] - ca[x][y] - added).abs() < 1e-12, "({x}, {y})");
            }
        }
    }

    #[test]
    fn discrete_against_exact_enumeration() {
        // 4 twisted trusses of 3 leg lengths (3^12 = 531441 frames), 2 segments of 2; and 6 of
        // 2 leg lengths (2^18), 3 segments of 2 (head S² by a full product, tail S).
        let chain = SpatialChain::repeat(twisted_truss(3, FRAC_PI_2), 4);
        let sp = VoxelSpacing::cubic(0.1);
        let reference = exact(&chain, 0.1, 1).position();
        let total = chain.configurations().as_f64();
        for (model, bound) in [(Model::BinMean, 0.05), (Model::BinCentre, 0.35)] {
            let opts = SpatialConvolutionOptions { model, ..Default::default() };
            let d = discrete(&chain, sp, OrientationGrid::new(1), &opts).unwrap();
            assert_eq!((d.segment, d.full_products, d.position_products), (2, 0, 1));
            assert!((d.position.mass_sum() - total).abs() < 1e-9 * total);
            let l1 = d.position.relative_l1(&reference);
            println!("4 modules, 2 + 2, {model:?}: relative L1 of the position marginal {l1:.4}");
            assert!(l1 < bound, "{model:?}: {l1}");
        }
        let chain = SpatialChain::repeat(twisted_truss(2, FRAC_PI_2), 6);
        let reference = exact(&chain, 0.1, 1).position();
        let opts = SpatialConvolutionOptions { segment: Some(2), ..Default::default() };
        let d = discrete(&chain, sp, OrientationGrid::new(1), &opts).unwrap();
        assert_eq!((d.full_products, d.position_products), (1, 1));
        assert!((d.position.mass_sum() - 262144.0).abs() < 1e-6);
        let l1 = d.position.relative_l1(&reference);
        println!("6 modules, S² ⊗ S, BinMean: relative L1 of the position marginal {l1:.4}");
        assert!(l1 < 0.08, "{l1}");
    }

    /// The default factor level steps down to the finest that fits the memory limit; an
    /// explicit level is kept (and refused when it does not fit).
    #[test]
    fn default_factor_level_fits_the_memory_limit() {
        let chain = SpatialChain::repeat(twisted_truss(2, FRAC_PI_2), 4);
        let sp = VoxelSpacing::cubic(0.1);
        let seg = chain.slice(0..2);
        let eo = SpatialEnumerateOptions::default();
        let need = |l: u32| {
            let o = OrientationGrid::new(l);
            let v = super::super::enumerate::chain_voxels(&seg, sp);
            let threads = rayon::current_num_threads() as u64;
            super::super::enumerate::counting_bytes(&v, &o, threads, false) + (v.len() * o.len() * 4) as u64
        };
        assert!(super::super::enumerate::enumeration_fits(&seg, sp, &OrientationGrid::new(2), &eo, true));
        let limit = need(2) + 1;
        assert!(need(3) > limit);
        let opts = SpatialConvolutionOptions { memory_limit: limit, ..Default::default() };
        let d = discrete(&chain, sp, OrientationGrid::new(1), &opts).unwrap();
        assert_eq!(d.factor_orientation.level, 2, "level 3 (the two-segment default) does not fit, 2 does");
        let unlimited = discrete(&chain, sp, OrientationGrid::new(1), &Default::default()).unwrap();
        assert_eq!(unlimited.factor_orientation.level, 3);
        let forced = SpatialConvolutionOptions { factor_level: Some(3), ..opts };
        assert!(matches!(discrete(&chain, sp, OrientationGrid::new(1), &forced), Err(Error::TooMuchMemory { .. })));
    }

    #[test]
    fn renormalises_huge_totals() {
        let mut m = vec![1e150, 3e150, 1e201];
        let mut lf = 2.0;
        renormalise(&mut m, &mut lf);
        assert!((m.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        assert!((lf - 2.0 - (1e201f64 + 4e150).ln()).abs() < 1e-9);
        let mut small = vec![1.0, 2.0];
        renormalise(&mut small, &mut lf);
        assert_eq!(small, vec![1.0, 2.0]);
    }
}
