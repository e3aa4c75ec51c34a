//! The FFT path: per angle pair a 2-D convolution in x and y, summed in the frequency domain.
//!
//! For each non-empty angle bin `k` of ρ1 (angle `α_k`) and `l` of ρ2, ρ2's slice `l` is rotated
//! by `α_k` and splatted onto a local grid `S_{k,l}`; the output slice `n = (k + l) mod Nθ`
//! receives `ρ1_k ⊛ S_{k,l}`. All products for one `n` are summed as spectra and inverse
//! transformed once: `Nθ` forward transforms of ρ1, `Nθ²` of the splats, `Nθ` inverse ones.
//!
//! ## Coarsening θ on the fly
//! When the result is to be coarsened in θ by an odd factor `r` ([`convolve_theta_coarsened`]),
//! fine output angles `m` nest exactly in coarse ones `M = ⌊m/r + 1/2⌋ mod (Nθ/r)` and the
//! coarse value is the mean of the `r` fine ones. Everything is linear, so for one angle `k` of
//! ρ1 the `r` splats `S_{k,l}` whose products land in the same coarse angle are summed in space
//! *before* their one forward transform, and accumulated into `Nθ/r` spectra: `r` times fewer
//! splat transforms, multiply-adds, inverse transforms and spectrum memory, with the same sum
//! (the slow twin is the direct loop followed by [`super::coarsen_axes`]).
//!
//! ## Sparse angle slices: pairs summed directly
//! A pair's transform and spectrum multiply-add cost `O(Px·Py·log)` however few bins its
//! slices hold. When ρ1's slice `k` has `n_k` non-empty bins and the splats it meets hold at
//! most `s` non-zero values, adding `ρ1_k ⊛ S` in space costs `n_k·s` multiply-adds instead. A
//! chain whose distal segment is a few frames (the mixed chain's 45-frame elbow, slide and
//! tool) has `n_k·s` a hundred times below the spectrum length, and summing its pairs in space
//! made `--method discrete` on it several times faster. Each slice `k` of ρ1 takes the path
//! predicted cheaper ([`DIRECT_RATIO`], [`PairPath::Auto`]); the space sums of one output angle
//! are added to its inverse transform. Both paths compute the same linear convolution (the
//! test `pair_paths_agree` holds them to round-off, and each against [`super::convolve_direct`]).

use super::splat::{Rotation, Splatter};
use super::{Options, RoundOff, direct::nonzero_points, output_grid, reach};
use crate::error::{Error, Result};
use crate::histogram::Histogram;
use ndarray::Array3;
use rayon::prelude::*;
use realfft::num_complex::Complex;
use realfft::{ComplexToReal, RealFftPlanner, RealToComplex};
use rustfft::{Fft, FftPlanner};
use std::sync::Arc;

type C64 = Complex<f64>;

/// One angle slice of ρ1 as gathered from its array.
enum Gathered {
    /// Every bin, C order (FFT path).
    Dense(Vec<f64>),
    /// Its non-empty bins as `(output offset, value)` (space path).
    Bins(Vec<(usize, f64)>),
}

/// One angle slice of ρ1 as the pair loop uses it.
enum ASlice {
    /// Its spectrum (pairs by FFT).
    Spectrum(Vec<C64>),
    /// Its non-empty bins as `(output offset i·ny + j, value)` (pairs summed in space).
    Bins(Vec<(usize, f64)>),
}

/// FFT plans and sizes for linear 2-D convolutions whose result is `nx × ny`.
///
/// Spectra are stored transposed, `(Py/2 + 1) × Px` (the complex x-transforms run over
/// contiguous rows). Build once per output size and reuse for every slice.
pub struct FftPlan {
    px: usize,
    py: usize,
    hy: usize,
    r2c: Arc<dyn RealToComplex<f64>>,
    c2r: Arc<dyn ComplexToReal<f64>>,
    fwd: Arc<dyn Fft<f64>>,
    inv: Arc<dyn Fft<f64>>,
}

/// Scratch buffers for one thread using a [`FftPlan`].
pub struct Scratch {
    row: Vec<f64>,
    rowc: Vec<C64>,
    rscratch: Vec<C64>,
    cscratch: Vec<C64>,
}

/// The least `m ≥ n` whose prime factors are 2, 3 and 5 (the FFT size for `n`).
pub(crate) fn smooth(n: usize) -> usize {
    smooth_size(n)
}

/// The least `m ≥ n` whose prime factors are 2, 3 and 5.
fn smooth_size(n: usize) -> usize {
    let mut m = n.max(1);
    loop {
        let mut r = m;
        for p in [2, 3, 5] {
            while r % p == 0 {
                r /= p;
            }
        }
        if r == 1 {
            return m;
        }
        m += 1;
    }
}

impl FftPlan {
    /// Plans for results of `nx × ny` (FFT sizes: the next 5-smooth numbers).
    pub fn new(nx: usize, ny: usize) -> FftPlan {
        let px = smooth_size(nx);
        let py = smooth_size(ny);
        let mut rp = RealFftPlanner::<f64>::new();
        let mut cp = FftPlanner::<f64>::new();
        FftPlan {
            px,
            py,
            hy: py / 2 + 1,
            r2c: rp.plan_fft_forward(py),
            c2r: rp.plan_fft_inverse(py),
            fwd: cp.plan_fft_forward(px),
            inv: cp.plan_fft_inverse(px),
        }
    }

    /// The FFT size `(Px, Py)`.
    pub fn fft_size(&self) -> (usize, usize) {
        (self.px, self.py)
    }

    /// Length of one spectrum, `(Py/2 + 1)·Px` complex values.
    pub fn spectrum_len(&self) -> usize {
        self.hy * self.px
    }

    /// Fresh scratch buffers for one thread.
    pub fn scratch(&self) -> Scratch {
        let cs = self.fwd.get_inplace_scratch_len().max(self.inv.get_inplace_scratch_len());
        let rs = self.r2c.get_scratch_len().max(self.c2r.get_scratch_len());
        Scratch {
            row: vec![0.0; self.py],
            rowc: vec![C64::default(); self.hy],
            rscratch: vec![C64::default(); rs],
            cscratch: vec![C64::default(); cs],
        }
    }

    /// The spectrum of a `rows × cols` C-order real array (zero-padded to `Px × Py`).
    ///
    /// # Panics
    /// When `rows > Px`, `cols > Py` or the slices have the wrong lengths.
    pub fn forward(&self, data: &[f64], rows: usize, cols: usize, spec: &mut [C64], sc: &mut Scratch) {
        self.forward_rows(data, rows, cols, 0..rows, spec, sc);
    }

    /// [`FftPlan::forward`] of an array whose rows outside `nonzero` are known to be zero.
    ///
    /// # Panics
    /// As [`FftPlan::forward`], or when `nonzero` reaches past `rows`.
    pub fn forward_rows(
        &self,
        data: &[f64],
        rows: usize,
        cols: usize,
        nonzero: std::ops::Range<usize>,
        spec: &mut [C64],
        sc: &mut Scratch,
    ) {
        assert!(rows <= self.px && cols <= self.py, "expected at most {}×{}, got {rows}×{cols}", self.px, self.py);
        assert_eq!(data.len(), rows * cols, "expected {} values, got {}", rows * cols, data.len());
        assert_eq!(spec.len(), self.spectrum_len(), "expected a spectrum of {}", self.spectrum_len());
        assert!(nonzero.end <= rows, "rows {nonzero:?} past {rows}");
        spec.fill(C64::default());
        for x in nonzero {
            let src = &data[x * cols..(x + 1) * cols];
            if src.iter().all(|v| *v == 0.0) {
                continue;
            }
            sc.row[..cols].copy_from_slice(src);
            sc.row[cols..].fill(0.0);
            self.r2c.process_with_scratch(&mut sc.row, &mut sc.rowc, &mut sc.rscratch).expect("lengths match the plan");
            for (ky, v) in sc.rowc.iter().enumerate() {
                spec[ky * self.px + x] = *v;
            }
        }
        self.fwd.process_with_scratch(spec, &mut sc.cscratch);
    }

    /// The first `rows × cols` values (C order) of the real array whose spectrum is `spec`
    /// (destroyed), including the `1/(Px·Py)` normalisation.
    ///
    /// # Panics
    /// When the sizes do not fit the plan.
    pub fn inverse(&self, spec: &mut [C64], out: &mut [f64], rows: usize, cols: usize, sc: &mut Scratch) {
        assert!(rows <= self.px && cols <= self.py, "expected at most {}×{}, got {rows}×{cols}", self.px, self.py);
        assert_eq!(out.len(), rows * cols, "expected {} output values, got {}", rows * cols, out.len());
        self.inv.process_with_scratch(spec, &mut sc.cscratch);
        let scale = 1.0 / (self.px * self.py) as f64;
        for x in 0..rows {
            for ky in 0..self.hy {
                sc.rowc[ky] = spec[ky * self.px + x];
            }
            // The spectrum of a real signal has real DC (and Nyquist) terms; drop the round-off.
            sc.rowc[0].im = 0.0;
            if self.py % 2 == 0 {
                sc.rowc[self.hy - 1].im = 0.0;
            }
            self.c2r.process_with_scratch(&mut sc.rowc, &mut sc.row, &mut sc.rscratch).expect("lengths match the plan");
            for (o, v) in out[x * cols..(x + 1) * cols].iter_mut().zip(&sc.row[..cols]) {
                *o = v * scale;
            }
        }
    }
}

/// `a * b` by FFT (see the module docs of [`crate::convolution`]).
///
/// # Errors
/// [`Error::Mismatch`] for different spacings, [`Error::TooMuchMemory`] when the output and
/// the work arrays would exceed `opts.memory_limit`.
///
/// Mass multiplies: the convolution of densities of `m1` and `m2` frames holds `m1·m2`.
///
/// ```
/// use wsdensity::convolution::{Options, convolve};
/// use wsdensity::grid::{Grid, Spacing};
/// use wsdensity::histogram::Histogram;
/// let grid = Grid { spacing: Spacing { dx: 0.1, dy: 0.1, angles: 8 }, i0: -2, nx: 5, j0: 0, ny: 4 };
/// let a = Histogram::from_counts(grid, (0..grid.len() as u64).map(|n| n % 3).collect());
/// let b = Histogram::from_counts(grid, (0..grid.len() as u64).map(|n| n % 5).collect());
/// let c = convolve(&a, &b, &Options::default()).unwrap();
/// assert!((c.mass() / (a.mass() * b.mass()) - 1.0).abs() < 1e-12);
/// ```
pub fn convolve(a: &Histogram, b: &Histogram, opts: &Options) -> Result<Histogram> {
    convolve_with_report(a, b, opts).map(|(h, _)| h)
}

/// [`convolve`], also reporting what the round-off clamp removed.
///
/// # Errors
/// As [`convolve`].
pub fn convolve_with_report(a: &Histogram, b: &Histogram, opts: &Options) -> Result<(Histogram, RoundOff)> {
    let (mut h, tau) = convolve_raw(a, b, opts)?;
    let report = clamp_round_off(&mut h, &tau);
    Ok((h, report))
}

/// `a * b` coarsened in θ by the odd factor `r`, computed in one pass: equal (to round-off) to
/// [`super::coarsen_axes`]`(&convolve(a, b), 1, 1, r)` but with `r` times fewer transforms
/// (module docs). The result has `Nθ/r` angles and the fine `Δx`, `Δy`.
///
/// # Errors
/// [`Error::InvalidValue`] when `r` is even or does not divide `Nθ`; otherwise as [`convolve`].
pub fn convolve_theta_coarsened(
    a: &Histogram,
    b: &Histogram,
    r: usize,
    opts: &Options,
) -> Result<(Histogram, RoundOff)> {
    let (mut h, tau) = convolve_raw_grouped(a, b, r, opts)?;
    let report = clamp_round_off(&mut h, &tau);
    Ok((h, report))
}

/// Memory (bytes) the FFT path needs for `a * b` with `threads` workers and `angles` output
/// angles.
pub(crate) fn memory_needed(out: &crate::grid::Grid, threads: usize) -> u64 {
    memory_needed_angles(out, threads, out.n_theta())
}

/// [`memory_needed`] for an output of `angles` angles (θ coarsened on the fly).
pub(crate) fn memory_needed_angles(out: &crate::grid::Grid, threads: usize, angles: usize) -> u64 {
    let px = smooth_size(out.nx) as u64;
    let hy = (smooth_size(out.ny) / 2 + 1) as u64;
    // One spectrum per angle of ρ1 (at most Nθ of them), two per worker, and the output.
    let spectra = (out.n_theta() as u64 + 2 * threads as u64) * px * hy * 16;
    spectra + 2 * out.bytes_f64() / out.n_theta().max(1) as u64 * angles as u64
}

/// The unclamped FFT result and the round-off bound `τ_n` of each output angle.
pub(crate) fn convolve_raw(a: &Histogram, b: &Histogram, opts: &Options) -> Result<(Histogram, Vec<f64>)> {
    convolve_raw_grouped(a, b, 1, opts)
}

/// How the pairs of one angle slice of ρ1 are summed (module docs, "Sparse angle slices").
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(not(test), allow(dead_code))] // `Fft` and `Direct` force one path in the twin tests
pub(crate) enum PairPath {
    /// Per slice of ρ1, the cheaper of the two.
    Auto,
    /// Every pair by FFT.
    Fft,
    /// Every pair summed in space.
    Direct,
}

/// A slice of ρ1 is summed in space when `n_k · s` is below `DIRECT_RATIO` times the spectrum
/// length (`n_k` its non-empty bins, `s` the most non-zero values of a splat it meets): one
/// space multiply-add (a scattered read-modify-write) against a spectrum element's share of a
/// forward transform and a complex multiply-add.
pub(crate) const DIRECT_RATIO: f64 = 20.0;

/// One output angle's state in the pair loop: its spectrum sum, the splat of the current pair
/// and its transform, the pairs summed in space, the round-off bound.
struct Lane {
    acc: Vec<C64>,
    spec_s: Vec<C64>,
    splat: Vec<f64>,
    dirty: (std::ops::Range<usize>, std::ops::Range<usize>),
    nz: Vec<(usize, f64)>,
    out: Vec<f64>,
    tau: f64,
    any_fft: bool,
    any_space: bool,
}

impl Lane {
    fn new(len: usize, splat_len: usize) -> Lane {
        Lane {
            acc: vec![C64::default(); len],
            spec_s: vec![C64::default(); len],
            splat: vec![0.0; splat_len],
            dirty: (0..0, 0..0),
            nz: Vec::new(),
            out: Vec::new(),
            tau: 0.0,
            any_fft: false,
            any_space: false,
        }
    }

    /// Ready for a new output angle of `out_len` values (the splat buffer is kept zero between
    /// pairs by [`Lane::splat`]).
    fn reset(&mut self, out_len: usize) {
        self.acc.fill(C64::default());
        self.out = crate::zeroed::written_zeros(out_len, 0.0);
        self.tau = 0.0;
        self.any_fft = false;
        self.any_space = false;
    }

    /// Splats ρ2's slices `ls` rotated by `splatter` into the splat buffer (zeroing what the
    /// last pair wrote; only the box is touched) and returns the box written, or `None` when
    /// `ls` is empty.
    fn splat(
        &mut self,
        ls: impl Iterator<Item = usize>,
        splatter: &Splatter,
        b_slices: &[Vec<(f64, f64, f64)>],
        b_boxes: &[[f64; 4]],
        sx: usize,
        sy: usize,
    ) -> Option<(std::ops::Range<usize>, std::ops::Range<usize>)> {
        for r in self.dirty.0.clone() {
            self.splat[r * sy + self.dirty.1.start..r * sy + self.dirty.1.end].fill(0.0);
        }
        self.dirty = (0..0, 0..0);
        let (mut r0, mut r1, mut c0, mut c1) = (usize::MAX, 0, usize::MAX, 0);
        let mut any = false;
        for l in ls {
            any = true;
            let (rows, cols) = splatter.touched(b_boxes[l], sx, sy);
            (r0, r1, c0, c1) = (r0.min(rows.start), r1.max(rows.end), c0.min(cols.start), c1.max(cols.end));
            for &(ux, uy, v) in &b_slices[l] {
                splatter.add(ux, uy, v, &mut self.splat);
            }
        }
        if !any {
            return None;
        }
        let bx = (r0..r1.max(r0), c0..c1.max(c0));
        self.dirty = bx.clone();
        Some(bx)
    }

    /// Adds `ρ1_k ⊛ S` in space: output bin (i + r, j + c) = offset (i·ny + j) + (r·ny + c).
    fn add_in_space(
        &mut self,
        bins: &[(usize, f64)],
        bx: &(std::ops::Range<usize>, std::ops::Range<usize>),
        sy: usize,
        ny: usize,
    ) {
        self.any_space = true;
        self.nz.clear();
        for r in bx.0.clone() {
            for c in bx.1.clone() {
                let w = self.splat[r * sy + c];
                if w != 0.0 {
                    self.nz.push((r * ny + c, w));
                }
            }
        }
        for &(q, v) in bins {
            let o = &mut self.out[q..];
            for &(d, w) in self.nz.iter() {
                o[d] += v * w;
            }
        }
    }

    /// The output angle's values (inverse transform plus the space sums, scaled to a coarse
    /// mean) and its round-off bound.
    fn finish(&mut self, plan: &FftPlan, sc: &mut Scratch, nx: usize, ny: usize, vol_out: f64) -> (Vec<f64>, f64) {
        let mut out = std::mem::take(&mut self.out);
        if self.any_fft {
            if self.any_space {
                let mut f = vec![0.0; nx * ny];
                plan.inverse(&mut self.acc, &mut f, nx, ny, sc);
                out.iter_mut().zip(&f).for_each(|(o, v)| *o += v);
            } else {
                plan.inverse(&mut self.acc, &mut out, nx, ny, sc);
            }
        }
        if self.any_fft || self.any_space {
            out.iter_mut().for_each(|v| *v *= vol_out);
        }
        (out, self.tau)
    }
}

/// `acc0 += x · y0` and `acc1 += x · y1`: one pass over `x` for two output angles.
fn multiply_add2(acc0: &mut [C64], acc1: &mut [C64], x: &[C64], y0: &[C64], y1: &[C64]) {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
        // SAFETY: AVX2 and FMA were just detected on this processor.
        return unsafe { multiply_add2_fma(acc0, acc1, x, y0, y1) };
    }
    multiply_add_scalar(acc0, x, y0);
    multiply_add_scalar(acc1, x, y1);
}

/// [`multiply_add2`] in blocks that stay in the first-level cache: each block of `x` is read
/// from memory once and used for both products.
///
/// # Safety
/// AVX2 and FMA must be available.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn multiply_add2_fma(acc0: &mut [C64], acc1: &mut [C64], x: &[C64], y0: &[C64], y1: &[C64]) {
    const BLOCK: usize = 512; // 8 KiB of each array
    let n = acc0.len().min(acc1.len()).min(x.len()).min(y0.len()).min(y1.len());
    let mut i = 0;
    while i < n {
        let e = (i + BLOCK).min(n);
        // SAFETY: the caller guarantees AVX2 and FMA.
        unsafe {
            multiply_add_fma(&mut acc0[i..e], &x[i..e], &y0[i..e]);
            multiply_add_fma(&mut acc1[i..e], &x[i..e], &y1[i..e]);
        }
        i = e;
    }
}

/// `acc += x · y` element by element (complex), the spectrum product of every FFT pair.
fn multiply_add(acc: &mut [C64], x: &[C64], y: &[C64]) {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
        // SAFETY: AVX2 and FMA were just detected on this processor.
        return unsafe { multiply_add_fma(acc, x, y) };
    }
    multiply_add_scalar(acc, x, y)
}

fn multiply_add_scalar(acc: &mut [C64], x: &[C64], y: &[C64]) {
    for ((o, a), b) in acc.iter_mut().zip(x).zip(y) {
        *o += a * b;
    }
}

/// [`multiply_add_scalar`] two complex numbers at a time in 256-bit registers, the product's
/// real and imaginary parts formed by one fused multiply-add-subtract. Written by hand because
/// the compiler keeps `num_complex`'s scalar product (a profile of the paper's arm spent about
/// 30% of its time in this loop, about 10 cycles a complex multiply-add). Rounding differs
/// from the scalar loop by the fusion only (tested to 1e-15 relative).
///
/// # Safety
/// AVX2 and FMA must be available.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn multiply_add_fma(acc: &mut [C64], x: &[C64], y: &[C64]) {
    use std::arch::x86_64::*;
    let n = acc.len().min(x.len()).min(y.len());
    let (pa, px, py) = (acc.as_mut_ptr() as *mut f64, x.as_ptr() as *const f64, y.as_ptr() as *const f64);
    for i in 0..n / 2 {
        let o = 4 * i;
        // SAFETY: `Complex<f64>` is `repr(C)` (re, im), so complex element `2i + h` is the f64
        // pair at `4i + 2h`; `2i + 1 < n` keeps all four f64 of each load and store inside the
        // three slices.
        unsafe {
            let xv = _mm256_loadu_pd(px.add(o)); // a0 b0 a1 b1 (x = a + ib)
            let yv = _mm256_loadu_pd(py.add(o)); // c0 d0 c1 d1 (y = c + id)
            let yr = _mm256_movedup_pd(yv); // c0 c0 c1 c1
            let yi = _mm256_permute_pd(yv, 0b1111); // d0 d0 d1 d1
            let xs = _mm256_permute_pd(xv, 0b0101); // b0 a0 b1 a1
            let t = _mm256_mul_pd(xs, yi); // b0d0 a0d0 b1d1 a1d1
            let p = _mm256_fmaddsub_pd(xv, yr, t); // a0c0 − b0d0, b0c0 + a0d0, …
            _mm256_storeu_pd(pa.add(o), _mm256_add_pd(_mm256_loadu_pd(pa.add(o)), p));
        }
    }
    if n % 2 == 1 {
        acc[n - 1] += x[n - 1] * y[n - 1];
    }
}

/// [`convolve_raw`] with the output coarsened in θ by the odd factor `group`.
pub(crate) fn convolve_raw_grouped(
    a: &Histogram,
    b: &Histogram,
    group: usize,
    opts: &Options,
) -> Result<(Histogram, Vec<f64>)> {
    convolve_raw_paths(a, b, group, opts, PairPath::Auto)
}

/// [`convolve_raw_grouped`] with the pair path chosen by `path`.
pub(crate) fn convolve_raw_paths(
    a: &Histogram,
    b: &Histogram,
    group: usize,
    opts: &Options,
    path: PairPath,
) -> Result<(Histogram, Vec<f64>)> {
    let mut grid = output_grid(&a.grid, &b.grid, opts.kernel)?;
    let (ox, oy) = reach(&b.grid, opts.kernel);
    let (sx, sy) = (2 * ox as usize + 1, 2 * oy as usize + 1);
    let n = grid.n_theta();
    if group == 0 || group % 2 == 0 || n % group != 0 {
        return Err(Error::invalid(
            "discrete convolution",
            "theta coarsening",
            format!("must be odd and divide Nθ = {n}, got {group}"),
        ));
    }
    let nc = n / group;
    let half = (group / 2) as i64;
    let sp = grid.spacing;
    let vol = grid.bin_volume();
    let (nx1, ny1) = (a.grid.nx, a.grid.ny);

    // ρ1's angle slices: non-empty bins and squared L2 norm of each, in one pass in memory
    // order (θ is the fastest axis; a pass per slice would stride through the whole array).
    let a_std = a.values.as_standard_layout();
    let a_flat = a_std.as_slice().expect("standard layout");
    let mut a_stats = vec![(0usize, 0.0f64); n];
    for row in a_flat.chunks_exact(n) {
        for (st, v) in a_stats.iter_mut().zip(row) {
            if *v != 0.0 {
                st.0 += 1;
                st.1 += v * v;
            }
        }
    }
    // ρ2's non-zero bins grouped by angle.
    let mut b_slices: Vec<Vec<(f64, f64, f64)>> = vec![Vec::new(); n];
    for (x, y, l, v) in nonzero_points(b) {
        b_slices[l].push((x, y, v));
    }
    // Their boxes: a pair's splat touches only the rotated box of its slices.
    let b_boxes: Vec<[f64; 4]> = b_slices
        .iter()
        .map(|pts| {
            pts.iter().fold([f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY], |b, p| {
                [b[0].min(p.0), b[1].max(p.0), b[2].min(p.1), b[3].max(p.1)]
            })
        })
        .collect();

    // The most values a splat can hold: the kernel's points per frame times the largest number
    // of ρ2's bins whose products share one output angle with one angle of ρ1.
    let per_point = opts.kernel.stencil_bins();
    let window_points =
        (0..n).map(|l0| (0..group).map(|d| b_slices[(l0 + d) % n].len()).sum::<usize>()).max().unwrap_or(0);
    let splat_max = (per_point * window_points).min(sx * sy);

    // Each non-empty slice of ρ1 gathered once, in memory order: dense for the FFT path, its
    // non-empty bins as output offsets `i·ny + j` for the space path.
    let len = (smooth_size(grid.ny) / 2 + 1) * smooth_size(grid.nx);
    let ny = grid.ny;
    let mut a_slices: Vec<(usize, Gathered, f64)> = Vec::new();
    let mut slot = vec![usize::MAX; n];
    for (k, &(nnz, sq)) in a_stats.iter().enumerate() {
        if nnz == 0 {
            continue;
        }
        let direct = match path {
            PairPath::Fft => false,
            PairPath::Direct => true,
            PairPath::Auto => (nnz as f64) * (splat_max as f64) < DIRECT_RATIO * len as f64,
        };
        slot[k] = a_slices.len();
        let g = if direct { Gathered::Bins(Vec::with_capacity(nnz)) } else { Gathered::Dense(vec![0.0; nx1 * ny1]) };
        a_slices.push((k, g, sq.sqrt()));
    }
    for (q, row) in a_flat.chunks_exact(n).enumerate() {
        for (k, v) in row.iter().enumerate() {
            if *v == 0.0 {
                continue;
            }
            match &mut a_slices[slot[k]].1 {
                Gathered::Dense(d) => d[q] = *v,
                Gathered::Bins(b) => b.push(((q / ny1) * ny + q % ny1, *v)),
            }
        }
    }
    drop(a_std);

    let pool = if opts.threads == 0 { rayon::current_num_threads() } else { opts.threads };
    let threads = pool.clamp(1, a_slices.len().max(1));
    let need = memory_needed_angles(&grid, threads, nc);
    if need > opts.memory_limit {
        return Err(Error::TooMuchMemory {
            what: format!(
                "a discrete convolution onto a {}×{}×{} grid ({threads} FFT workers)",
                grid.nx,
                grid.ny,
                grid.n_theta()
            ),
            needed_mib: need as f64 / 1048576.0,
            limit_mib: opts.memory_limit as f64 / 1048576.0,
            hint: "; use a coarser grid or a smaller refinement, or raise the memory limit".into(),
        });
    }

    let plan = FftPlan::new(grid.nx, grid.ny);
    debug_assert_eq!(len, plan.spectrum_len());
    let kernel = opts.kernel;
    // `opts.threads` workers: the current pool, or a pool of that size.
    let local = (opts.threads != 0 && opts.threads != rayon::current_num_threads())
        .then(|| rayon::ThreadPoolBuilder::new().num_threads(opts.threads).build().ok())
        .flatten();
    // The coarse value is the mean of its fine ones.
    let vol_out = vol / group as f64;
    let (nx, ny) = (grid.nx, grid.ny);
    let compute = || {
        // Per slice of ρ1: its spectrum (FFT path) or its non-empty bins as offsets into the
        // output (`i·ny + j`, the space path), once each.
        let a_spectra: Vec<(usize, ASlice, f64, Splatter)> = a_slices
            .into_par_iter()
            .map_init(
                || plan.scratch(),
                |sc, (k, slice, norm_a)| {
                    let data = match slice {
                        Gathered::Bins(bins) => ASlice::Bins(bins),
                        Gathered::Dense(d) => {
                            let mut spec = vec![C64::default(); len];
                            plan.forward(&d, nx1, ny1, &mut spec, sc);
                            ASlice::Spectrum(spec)
                        }
                    };
                    (k, data, norm_a, Splatter::new(kernel, &Rotation::new(k, n, sp.dx, sp.dy), sy, ox, oy))
                },
            )
            .collect();
        // Output angles outermost, two at a time: each worker owns two output spectra (they stay
        // in cache while every angle of ρ1 adds to them, each of ρ1's spectra read once for
        // both), then inverts them.
        let blocks: Vec<Vec<(Vec<f64>, f64)>> = (0..nc.div_ceil(2))
            .into_par_iter()
            .map_init(
                || (plan.scratch(), [Lane::new(len, sx * sy), Lane::new(len, sx * sy)]),
                |(sc, lanes), block| {
                    let ms: Vec<usize> = (2 * block..(2 * block + 2).min(nc)).collect();
                    for lane in lanes.iter_mut() {
                        lane.reset(nx * ny);
                    }
                    for (k, a_data, norm_a, splatter) in &a_spectra {
                        let mut fft = [false; 2];
                        for (li, &m_c) in ms.iter().enumerate() {
                            // ρ2's angles l whose products with angle k land in coarse angle m_c.
                            let ls = (-half..=half)
                                .map(|d| ((m_c * group) as i64 + d - *k as i64).rem_euclid(n as i64) as usize)
                                .filter(|l| !b_slices[*l].is_empty());
                            let lane = &mut lanes[li];
                            let Some(bx) = lane.splat(ls, splatter, &b_slices, &b_boxes, sx, sy) else {
                                continue;
                            };
                            match a_data {
                                ASlice::Spectrum(_) => {
                                    lane.any_fft = true;
                                    let norm_s =
                                        bx.0.clone()
                                            .map(|r| {
                                                lane.splat[r * sy + bx.1.start..r * sy + bx.1.end]
                                                    .iter()
                                                    .map(|x| x * x)
                                                    .sum::<f64>()
                                            })
                                            .sum::<f64>()
                                            .sqrt();
                                    plan.forward_rows(&lane.splat, sx, sy, bx.0.clone(), &mut lane.spec_s, sc);
                                    lane.tau += norm_a * norm_s;
                                    fft[li] = true;
                                }
                                ASlice::Bins(bins) => lane.add_in_space(bins, &bx, sy, ny),
                            }
                        }
                        if let ASlice::Spectrum(spec_a) = a_data {
                            match fft {
                                [true, true] => {
                                    let [l0, l1] = lanes;
                                    multiply_add2(&mut l0.acc, &mut l1.acc, spec_a, &l0.spec_s, &l1.spec_s);
                                }
                                [true, false] => multiply_add(&mut lanes[0].acc, spec_a, &lanes[0].spec_s),
                                [false, true] => multiply_add(&mut lanes[1].acc, spec_a, &lanes[1].spec_s),
                                [false, false] => {}
                            }
                        }
                    }
                    lanes[..ms.len()].iter_mut().map(|lane| lane.finish(&plan, sc, nx, ny, vol_out)).collect()
                },
            )
            .collect();
        blocks.into_iter().flatten().collect::<Vec<_>>()
    };
    let slices = match &local {
        Some(pool) => pool.install(compute),
        None => compute(),
    };
    grid.spacing.angles = nc;
    let (slices, tau): (Vec<Vec<f64>>, Vec<f64>) = slices.into_iter().unzip();
    // Interleaved into (x, y, θ) with θ fastest: written in memory order, one x row per task
    // (written angle by angle, the stores strided the whole array; a tenth of a refined run).
    let mut flat = vec![0.0; nx * ny * nc];
    flat.par_chunks_mut(ny * nc).enumerate().for_each(|(i, plane)| {
        for (j, dst) in plane.chunks_exact_mut(nc).enumerate() {
            let q = i * ny + j;
            dst.iter_mut().zip(&slices).for_each(|(d, s)| *d = s[q]);
        }
    });
    drop(slices);
    let values = Array3::from_shape_vec(grid.shape(), flat).expect("one value a bin");
    let (px, py) = plan.fft_size();
    let c = 8.0 * f64::EPSILON * ((px * py) as f64).log2().max(1.0) * vol_out;
    let tau = tau.into_iter().map(|t| t * c).collect();
    Ok((Histogram { grid, values, log_factor: a.log_factor + b.log_factor, counts: None }, tau))
}

/// Sets values with `|v| < τ_n` to zero (per output angle `n`).
pub(crate) fn clamp_round_off(h: &mut Histogram, tau: &[f64]) -> RoundOff {
    let n = tau.len();
    let clamp = |row: &mut [f64], (total, removed, bins): (f64, f64, usize)| {
        let (mut t, mut r, mut b) = (total, removed, bins);
        for (v, &tm) in row.iter_mut().zip(tau) {
            t += *v;
            if *v != 0.0 && v.abs() < tm {
                r += v.abs();
                b += 1;
                *v = 0.0;
            }
        }
        (t, r, b)
    };
    let (total, removed, bins) = match h.values.as_slice_mut() {
        // Blocks of rows in parallel, their sums added in order (independent of the threads).
        Some(flat) if n > 0 => flat
            .par_chunks_mut(n * PASS_ROWS)
            .map(|block| block.chunks_exact_mut(n).fold((0.0, 0.0, 0), |acc, row| clamp(row, acc)))
            .collect::<Vec<_>>()
            .into_iter()
            .fold((0.0, 0.0, 0), |a, b| (a.0 + b.0, a.1 + b.1, a.2 + b.2)),
        // Any other layout: value by value, the same test.
        _ => h.values.indexed_iter_mut().fold((0.0, 0.0, 0), |(t, r, b), ((_, _, m), v)| {
            let t = t + *v;
            if *v != 0.0 && v.abs() < tau[m] {
                let r = r + v.abs();
                *v = 0.0;
                (t, r, b + 1)
            } else {
                (t, r, b)
            }
        }),
    };
    RoundOff {
        bound: tau.iter().copied().fold(0.0, f64::max),
        clamped_mass: if total != 0.0 { removed / total.abs() } else { 0.0 },
        clamped_bins: bins,
    }
}

/// Rows of θ values (one `(x, y)` bin each) a task of a parallel pass over a result takes.
pub(crate) const PASS_ROWS: usize = 4096;

#[cfg(test)]
mod tests {
    use super::*;

    /// A plan's FFT sizes and spectrum length are those of the smooth lengths (cargo-mutants
    /// `121:9`: `fft_size` returning a constant only shrank the round-off bound it scales).
    #[test]
    fn plans_report_their_fft_sizes() {
        for (nx, ny, px, py) in [(7, 11, 8, 12), (1, 1, 1, 1), (97, 64, 100, 64), (31, 121, 32, 125)] {
            let plan = FftPlan::new(nx, ny);
            assert_eq!(plan.fft_size(), (px, py), "{nx} × {ny}");
            assert_eq!(plan.spectrum_len(), (py / 2 + 1) * px, "{nx} × {ny}");
        }
    }

    /// The FFT length is the least 5-smooth number at or above `n`, against a brute-force
    /// search (cargo-mutants: `smooth` returning 0 or 1 passed the convolution tests, because
    /// only memory and cost estimates read it).
    #[test]
    fn fft_lengths_are_the_least_five_smooth_numbers_not_below_n() {
        let five_smooth = |mut m: usize| {
            for p in [2, 3, 5] {
                while m % p == 0 {
                    m /= p;
                }
            }
            m == 1
        };
        for n in 0..3000 {
            let want = (n.max(1)..).find(|&m| five_smooth(m)).unwrap();
            assert_eq!(smooth(n), want, "n = {n}");
        }
    }

    /// The parallel clamp of a standard-layout result and the value-by-value one of any other
    /// layout zero the same bins and report the same removed mass.
    #[test]
    fn round_off_clamp_is_the_same_in_any_layout() {
        // One task of at most `PASS_ROWS` rows, and three tasks, whose sums are added.
        for (nx, ny) in [(40, 30), (110, 90)] {
            let g = crate::grid::Grid {
                spacing: crate::grid::Spacing { dx: 0.1, dy: 0.1, angles: 6 },
                i0: 0,
                nx,
                j0: 0,
                ny,
            };
            let mut h = Histogram::zeros(g);
            for (n, v) in h.values.iter_mut().enumerate() {
                let k = (n as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15) >> 44;
                *v = ((k % 2001) as f64 - 500.0) * 1e-3;
            }
            let tau = [0.1, 0.0, 0.5, 0.05, 1.1, 0.3];
            // The removed mass relative to |total|, summed here directly (cargo-mutants `769:49`).
            let small = |((_, _, m), v): ((usize, usize, usize), &f64)| *v != 0.0 && v.abs() < tau[m];
            let removed: f64 = h.values.indexed_iter().filter(|&x| small(x)).map(|(_, v)| v.abs()).sum();
            let want = removed / h.values.sum().abs();
            let mut f = h.clone();
            f.values = ndarray::Array3::zeros(ndarray::ShapeBuilder::f((g.nx, g.ny, 6)));
            f.values.assign(&h.values);
            let (a, b) = (clamp_round_off(&mut h, &tau), clamp_round_off(&mut f, &tau));
            assert!(f.values.as_slice().is_none(), "the twin must take the other path");
            assert_eq!(h.values, f.values);
            assert_eq!(a.clamped_bins, b.clamped_bins);
            assert!(a.clamped_bins > 0 && h.values.indexed_iter().all(|((_, _, m), v)| *v == 0.0 || v.abs() >= tau[m]));
            assert!((a.clamped_mass - b.clamped_mass).abs() < 1e-12 * a.clamped_mass, "{a:?} {b:?}");
            assert!((a.clamped_mass / want - 1.0).abs() < 1e-12, "{a:?} against {want}");
            assert_eq!(a.bound, 1.1);
        }
    }

    /// The dispatched multiply-add (AVX2 and FMA where the processor has them) equals the scalar
    /// loop to the rounding of the fused operation, odd lengths included.
    #[test]
    fn multiply_add_matches_the_scalar_loop() {
        let v = |seed: u64, n: usize| -> Vec<C64> {
            (0..n as u64)
                .map(|i| {
                    let h = (i + 1).wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ seed;
                    C64::new((h % 1000) as f64 / 7.0 - 70.0, ((h >> 20) % 1000) as f64 / 3.0 - 150.0)
                })
                .collect()
        };
        for n in [0, 1, 2, 3, 17, 1024] {
            let (x, y) = (v(1, n), v(2, n));
            let mut want = v(3, n);
            let mut got = want.clone();
            multiply_add_scalar(&mut want, &x, &y);
            multiply_add(&mut got, &x, &y);
            for (i, (a, b)) in want.iter().zip(&got).enumerate() {
                let scale = 1.0 + x[i].norm() * y[i].norm();
                assert!((a - b).norm() <= 1e-15 * scale, "n = {n}, element {i}: {a} vs {b}");
            }
            // A wrong pairing of real and imaginary parts is far outside that.
            if n > 0 {
                assert!((want[0] - got[0]).norm() < 1e-9);
            }
        }
    }
}
