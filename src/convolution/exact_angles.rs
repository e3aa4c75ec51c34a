//! Spiky densities: segments whose end frames take only a few distinct angles, convolved with
//! their angles kept exact.
//!
//! ## Why
//! The histogram path puts every frame of the base-side factor at its angle bin's centre. For a
//! smooth density the errors cancel (second order), but a binary manipulator's frames sit on a
//! few exact angles (a binary truss module turns by 0, `±a` or `±b`, so five modules take the
//! 61 angles `n1·a + n2·b`, `|n1| + |n2| ≤ 5`): all the mass of one angle is rotated by the same wrong angle, and with levers of
//! about a length unit that moves it by more than a bin. The 3-D density is wrong by 15–20%
//! there (`docs/BENCHMARKS-spiky.md`).
//!
//! ## The model
//! An [`AngleMeasure`] is a list of exact angles `α_c`, each with point masses at the centres of
//! an xy grid (usually finer than the result's). A segment is enumerated frame by frame; each
//! frame's mass goes to its exact angle and is spread onto the xy bins around its position by a
//! point splat that keeps mass and mean — and, with [`Kernel::MomentCorrected`], the covariance
//! too (1-D quadratic Lagrange weights `e(e−1)/2, 1−e², e(e+1)/2` for the offset `e` from the
//! nearest centre, per axis: zero added variance). The product of angles `α` and `φ` has the
//! exact angle `α + φ` and positions `A_α ⊛ R(α)B_φ`, the rotated factor splatted the same way,
//! by FFT as in the histogram path. So every output angle's mass, mean and (moment-corrected)
//! covariance are exactly those of the true product; only higher moments see the grid.
//! The last convolution of a pipeline bins the product angles straight into the result's angle
//! bins (products landing in one bin are summed before their transform): angles are binned once.
//!
//! The path applies when every segment and every intermediate product has at most a cap of
//! distinct angles ([`distinct_angles`]); then it also costs less than the histogram path,
//! whose pair count is the square of the fine angle count.
//!
//! ## Slow twin
//! [`convolve_measures_direct`] is the plain double loop over non-empty bin pairs; tests hold the
//! two equal to 1e-10 and the moments of every output angle equal to exact enumeration.

use super::discrete::FftPlan;
use super::splat::point_stencil;
use super::{Kernel, Options, reach};
use crate::error::{Error, Result};
use crate::grid::{Grid, Spacing, angle_index};
use crate::histogram::Histogram;
use crate::manipulator::Chain;
use crate::se2::wrap_angle;
use ndarray::{Array2, Array3};
use rayon::prelude::*;
use realfft::num_complex::Complex;
use std::collections::BTreeMap;

type C64 = Complex<f64>;

/// Angles closer than this (radians) are one angle.
pub const SAME_ANGLE: f64 = 1e-9;

/// A measure on SE(2) concentrated on a few exact angles: per angle, point masses at the centres
/// of the xy bins of `grid` (its `angles` field is unused).
#[derive(Debug, Clone, PartialEq)]
pub struct AngleMeasure {
    /// The xy spacing and box.
    pub grid: Grid,
    /// The exact angles, wrapped to `[−π, π)`.
    pub angles: Vec<f64>,
    /// Masses per angle, each `(nx, ny)`.
    pub slices: Vec<Array2<f64>>,
    /// Natural log of the factor multiplying every mass.
    pub log_factor: f64,
}

/// Sorted distinct angles (within [`SAME_ANGLE`]) of a set.
fn dedup_angles(mut v: Vec<f64>) -> Vec<f64> {
    v.sort_by(f64::total_cmp);
    let mut out: Vec<f64> = Vec::with_capacity(v.len());
    for a in v {
        if out.last().is_none_or(|l| a - l > SAME_ANGLE) {
            out.push(a);
        }
    }
    // −π and π − ε are the same angle.
    if out.len() > 1 && out[0] + 2.0 * std::f64::consts::PI - out[out.len() - 1] <= SAME_ANGLE {
        out.pop();
    }
    out
}

/// The distinct angles of `{wrap(a + b)}` for `a` in `x`, `b` in `y`, or `None` past `cap`.
pub fn angle_sums(x: &[f64], y: &[f64], cap: usize) -> Option<Vec<f64>> {
    let mut v = Vec::with_capacity(x.len() * y.len());
    for a in x {
        for b in y {
            v.push(wrap_angle(a + b));
        }
        if v.len() > 4 * cap.max(1) * y.len().max(1) {
            let d = dedup_angles(std::mem::take(&mut v));
            if d.len() > cap {
                return None;
            }
            v = d;
        }
    }
    let d = dedup_angles(v);
    (d.len() <= cap).then_some(d)
}

/// The distinct end angles of `chain` (module by module), or `None` when there are more than
/// `cap`.
pub fn distinct_angles(chain: &Chain, cap: usize) -> Option<Vec<f64>> {
    let mut set = vec![0.0];
    for m in &chain.modules {
        let states: Vec<f64> = dedup_angles(m.states.iter().map(|s| wrap_angle(s.theta)).collect());
        set = angle_sums(&set, &states, cap)?;
    }
    Some(set)
}

/// Index of the angle in the sorted `angles` nearest to `theta` (circularly).
fn nearest(angles: &[f64], theta: f64) -> usize {
    let i = angles.partition_point(|a| *a < theta);
    let tau = 2.0 * std::f64::consts::PI;
    let dist = |k: usize| {
        let d = (angles[k] - theta).abs();
        d.min(tau - d)
    };
    let mut best = if i < angles.len() { i } else { 0 };
    for k in [i.wrapping_sub(1), i, 0, angles.len() - 1] {
        if k < angles.len() && dist(k) < dist(best) {
            best = k;
        }
    }
    best
}

impl AngleMeasure {
    /// Every end frame of `chain`, mass 1 each, at its exact angle (one of `angles`, from
    /// [`distinct_angles`]) and splatted onto the xy bins of `spacing` by the point stencil of `splat.rs`.
    /// Masses are normalised (sum 1, the count in the log factor).
    ///
    /// # Errors
    /// [`Error::TooMuchMemory`] when the slices would exceed `memory_limit` bytes.
    pub fn from_chain(
        chain: &Chain,
        spacing: Spacing,
        angles: &[f64],
        kernel: Kernel,
        memory_limit: u64,
    ) -> Result<AngleMeasure> {
        let grid = Grid::covering(Spacing { angles: 1, ..spacing }, &chain.position_bounds(), 2)?;
        let bytes = (grid.nx * grid.ny * angles.len() * 8) as u64;
        if bytes > memory_limit {
            return Err(Error::TooMuchMemory {
                what: format!("{} exact-angle slices of {}×{} bins", angles.len(), grid.nx, grid.ny),
                needed_mib: bytes as f64 / 1048576.0,
                limit_mib: memory_limit as f64 / 1048576.0,
                hint: "; use a coarser grid or a smaller refinement, or raise the memory limit".into(),
            });
        }
        let mut slices = vec![Array2::<f64>::zeros((grid.nx, grid.ny)); angles.len()];
        let (ix, iy) = (1.0 / spacing.dx, 1.0 / spacing.dy);
        let mut count = 0u64;
        crate::enumerate::for_each_frame_chunk(chain, 1 << 20, None, |frames| {
            for f in frames {
                let s = &mut slices[nearest(angles, f.theta)];
                let st = point_stencil(kernel, f.x * ix, f.y * iy);
                for p in 0..st.size {
                    let i = (st.i + p as i64 - grid.i0) as usize;
                    for q in 0..st.size {
                        s[[i, (st.j + q as i64 - grid.j0) as usize]] += st.w[p][q];
                    }
                }
            }
            count += frames.len() as u64;
        });
        let inv = 1.0 / count as f64;
        slices.iter_mut().for_each(|s| s.mapv_inplace(|v| v * inv));
        Ok(AngleMeasure { grid, angles: angles.to_vec(), slices, log_factor: (count as f64).ln() })
    }

    /// Total mass without the log factor.
    pub fn value_mass(&self) -> f64 {
        self.slices.iter().map(|s| s.sum()).sum()
    }

    /// Masses summing to one, the scale moved into the log factor.
    pub fn normalised(mut self) -> AngleMeasure {
        let s = self.value_mass();
        if s > 0.0 && s.is_finite() {
            self.slices.iter_mut().for_each(|x| x.mapv_inplace(|v| v / s));
            self.log_factor += s.ln();
        }
        self
    }

    /// The histogram on `angles` angle bins: each exact angle's masses go to the bin holding
    /// it, as densities (mass over `Δx Δy Δθ`).
    pub fn to_histogram(&self, angles: usize) -> Histogram {
        let grid = Grid { spacing: Spacing { angles, ..self.grid.spacing }, ..self.grid };
        let mut values = Array3::<f64>::zeros(grid.shape());
        let inv = 1.0 / grid.bin_volume();
        for (a, s) in self.angles.iter().zip(&self.slices) {
            let k = angle_index(*a, angles);
            let mut dst = values.slice_mut(ndarray::s![.., .., k]);
            dst.zip_mut_with(s, |d, v| *d += v * inv);
        }
        Histogram { grid, values, log_factor: self.log_factor, counts: None }
    }
}

/// Where the products of `a` and `b` go: the output angles, and for each angle of `a` the
/// lists `(output index, [angles of b])`.
type Targets = (Vec<f64>, Vec<Vec<(usize, Vec<usize>)>>);

fn targets(a: &[f64], b: &[f64], bins: Option<usize>) -> Targets {
    let sums: Vec<Vec<f64>> = a.iter().map(|x| b.iter().map(|y| wrap_angle(x + y)).collect()).collect();
    let out: Vec<f64> = match bins {
        Some(n) => {
            let mut used: Vec<usize> = sums.iter().flatten().map(|t| angle_index(*t, n)).collect();
            used.sort_unstable();
            used.dedup();
            used.into_iter().map(|k| wrap_angle(k as f64 * 2.0 * std::f64::consts::PI / n as f64)).collect()
        }
        None => dedup_angles(sums.iter().flatten().copied().collect()),
    };
    let index = |t: f64| match bins {
        Some(n) => {
            let k = angle_index(t, n);
            out.iter().position(|o| angle_index(*o, n) == k).expect("every used bin is listed")
        }
        None => nearest(&out, t),
    };
    let per_a = sums
        .iter()
        .map(|row| {
            let mut m: BTreeMap<usize, Vec<usize>> = BTreeMap::new();
            for (j, t) in row.iter().enumerate() {
                m.entry(index(*t)).or_default().push(j);
            }
            m.into_iter().collect()
        })
        .collect();
    (out, per_a)
}

/// The xy box of the product: `a`'s widened by the reach of `b` rotated by any angle.
fn product_grid(a: &Grid, b: &Grid) -> (Grid, i64, i64) {
    let (ox, oy) = reach(b, Kernel::Bilinear);
    (Grid { i0: a.i0 - ox, nx: a.nx + 2 * ox as usize, j0: a.j0 - oy, ny: a.ny + 2 * oy as usize, ..*a }, ox, oy)
}

fn check_spacing(a: &Grid, b: &Grid) -> Result<()> {
    if a.spacing.dx != b.spacing.dx || a.spacing.dy != b.spacing.dy {
        return Err(Error::Mismatch(format!(
            "exact-angle convolution needs equal xy spacings, got Δx = {}, Δy = {} and Δx = {}, Δy = {}",
            a.spacing.dx, a.spacing.dy, b.spacing.dx, b.spacing.dy
        )));
    }
    Ok(())
}

/// The non-zero bins of `s` (on `g`) as `(x, y, mass)`.
fn points(g: &Grid, s: &Array2<f64>) -> Vec<(f64, f64, f64)> {
    s.indexed_iter().filter(|(_, v)| **v != 0.0).map(|((i, j), v)| (g.x_centre(i), g.y_centre(j), *v)).collect()
}

/// Memory (bytes) of the FFT path for `a * b` with `outputs` output angles and `threads` workers.
pub(crate) fn memory_needed(out: &Grid, outputs: usize, threads: usize) -> u64 {
    let plan_len = |n: usize| super::discrete::smooth(n) as u64;
    let len = (plan_len(out.ny) / 2 + 1) * plan_len(out.nx);
    (threads as u64 + 1) * outputs as u64 * len * 16 + 2 * (out.nx * out.ny * outputs * 8) as u64
}

/// `a * b` with exact angles (module docs); `bins: Some(n)` bins the product angles into `n`
/// angle bins (the output's angles are then the bin centres). Masses come out normalised.
///
/// # Errors
/// [`Error::Mismatch`] for different xy spacings; [`Error::TooMuchMemory`].
///
/// # Panics
/// Never: every array is built with the shape it is indexed by.
pub fn convolve_measures(
    a: &AngleMeasure,
    b: &AngleMeasure,
    bins: Option<usize>,
    opts: &Options,
) -> Result<AngleMeasure> {
    check_spacing(&a.grid, &b.grid)?;
    let (grid, ox, oy) = product_grid(&a.grid, &b.grid);
    let (out_angles, per_a) = targets(&a.angles, &b.angles, bins);
    let no = out_angles.len();
    let pool = if opts.threads == 0 { rayon::current_num_threads() } else { opts.threads };
    let threads = pool.clamp(1, a.angles.len().max(1));
    let need = memory_needed(&grid, no, threads);
    if need > opts.memory_limit {
        return Err(Error::TooMuchMemory {
            what: format!("an exact-angle convolution onto {no} angles of {}×{} bins", grid.nx, grid.ny),
            needed_mib: need as f64 / 1048576.0,
            limit_mib: opts.memory_limit as f64 / 1048576.0,
            hint: "; use a coarser grid or a smaller refinement, or raise the memory limit".into(),
        });
    }
    let (sx, sy) = (2 * ox as usize + 1, 2 * oy as usize + 1);
    let b_points: Vec<_> = b.slices.iter().map(|s| points(&b.grid, s)).collect();
    let sp = grid.spacing;
    let plan = FftPlan::new(grid.nx, grid.ny);
    let len = plan.spectrum_len();
    let kernel = opts.kernel;
    let work = |t: usize| {
        let mut acc = vec![C64::default(); no * len];
        let mut tau = vec![0.0; no];
        let mut sc = plan.scratch();
        let mut spec_a = vec![C64::default(); len];
        let mut spec_s = vec![C64::default(); len];
        let mut splat = vec![0.0; sx * sy];
        let mut slice = Vec::new();
        for i in (t..a.angles.len()).step_by(threads) {
            slice.clear();
            slice.extend(a.slices[i].iter().copied());
            let norm_a = slice.iter().map(|x| x * x).sum::<f64>().sqrt();
            if norm_a == 0.0 {
                continue;
            }
            plan.forward(&slice, a.grid.nx, a.grid.ny, &mut spec_a, &mut sc);
            let (s, c) = a.angles[i].sin_cos();
            for (o, js) in &per_a[i] {
                splat.fill(0.0);
                let mut any = false;
                for &j in js {
                    for &(ux, uy, v) in &b_points[j] {
                        any = true;
                        let st = point_stencil(kernel, (c * ux - s * uy) / sp.dx, (s * ux + c * uy) / sp.dy);
                        for p in 0..st.size {
                            let row = ((st.i + p as i64 + ox) as usize) * sy;
                            for q in 0..st.size {
                                splat[row + (st.j + q as i64 + oy) as usize] += v * st.w[p][q];
                            }
                        }
                    }
                }
                if !any {
                    continue;
                }
                let norm_s = splat.iter().map(|x| x * x).sum::<f64>().sqrt();
                plan.forward(&splat, sx, sy, &mut spec_s, &mut sc);
                for ((x, y), z) in acc[o * len..(o + 1) * len].iter_mut().zip(&spec_a).zip(&spec_s) {
                    *x += y * z;
                }
                tau[*o] += norm_a * norm_s;
            }
        }
        (acc, tau)
    };
    let sum = |(mut a1, mut t1): (Vec<C64>, Vec<f64>), (a2, t2): (Vec<C64>, Vec<f64>)| {
        a1.iter_mut().zip(&a2).for_each(|(x, y)| *x += y);
        t1.iter_mut().zip(&t2).for_each(|(x, y)| *x += y);
        (a1, t1)
    };
    let (mut acc, tau) = (0..threads)
        .into_par_iter()
        .map(work)
        .reduce_with(sum)
        .unwrap_or_else(|| (vec![C64::default(); no * len], vec![0.0; no]));
    let (px, py) = plan.fft_size();
    let bound = 8.0 * f64::EPSILON * ((px * py) as f64).log2().max(1.0);
    let (nx, ny) = (grid.nx, grid.ny);
    let slices: Vec<Array2<f64>> = acc
        .par_chunks_mut(len)
        .zip(tau.par_iter())
        .map(|(spec, t)| {
            let mut out = vec![0.0; nx * ny];
            if spec.iter().any(|c| *c != C64::default()) {
                let mut sc = plan.scratch();
                plan.inverse(spec, &mut out, nx, ny, &mut sc);
                // Values below the round-off bound are indistinguishable from zero.
                let tb = t * bound;
                out.iter_mut().filter(|v| v.abs() < tb).for_each(|v| *v = 0.0);
            }
            Array2::from_shape_vec((nx, ny), out).expect("shape")
        })
        .collect();
    let m = AngleMeasure { grid, angles: out_angles, slices, log_factor: a.log_factor + b.log_factor };
    Ok(m.normalised())
}

/// The slow twin of [`convolve_measures`]: the direct double loop over non-empty bin pairs with
/// the same splat, no FFT and no round-off clamp; masses not normalised.
///
/// # Errors
/// [`Error::Mismatch`] for different xy spacings.
pub fn convolve_measures_direct(
    a: &AngleMeasure,
    b: &AngleMeasure,
    bins: Option<usize>,
    kernel: Kernel,
) -> Result<AngleMeasure> {
    check_spacing(&a.grid, &b.grid)?;
    let (grid, _, _) = product_grid(&a.grid, &b.grid);
    let (out_angles, per_a) = targets(&a.angles, &b.angles, bins);
    let mut slices = vec![Array2::<f64>::zeros((grid.nx, grid.ny)); out_angles.len()];
    let sp = grid.spacing;
    for (i, alpha) in a.angles.iter().enumerate() {
        let (s, c) = alpha.sin_cos();
        let pa = points(&a.grid, &a.slices[i]);
        for (o, js) in &per_a[i] {
            for &j in js {
                for (ux, uy, v) in points(&b.grid, &b.slices[j]) {
                    let st = point_stencil(kernel, (c * ux - s * uy) / sp.dx, (s * ux + c * uy) / sp.dy);
                    for &(xa, ya, va) in &pa {
                        let (ia, ja) = ((xa / sp.dx).round() as i64, (ya / sp.dy).round() as i64);
                        for p in 0..st.size {
                            for q in 0..st.size {
                                let oi = (ia + st.i + p as i64 - grid.i0) as usize;
                                let oj = (ja + st.j + q as i64 - grid.j0) as usize;
                                slices[*o][[oi, oj]] += va * v * st.w[p][q];
                            }
                        }
                    }
                }
            }
        }
    }
    Ok(AngleMeasure { grid, angles: out_angles, slices, log_factor: a.log_factor + b.log_factor })
}

/// Most distinct angles a factor or intermediate product may have for [`runs_exact_angles`]
/// when the histogram path would use `fine_angles` angle bins: four times as many (memory
/// stays within a few times the histogram path's).
pub fn angle_cap(fine_angles: usize) -> usize {
    4 * fine_angles.max(2)
}

/// What [`exact_angle_plan`] finds: the number of convolutions, each segment's distinct angles
/// and the number of splat transforms.
pub(crate) type ExactAnglePlan = (usize, Vec<Vec<f64>>, usize);

/// The dry run of [`runs_exact_angles`] on angle sets only: `None` when the path does not
/// apply, else the number of convolutions, each segment's distinct angles and the number of
/// splat transforms the convolutions will do (the work the cost model counts, [`crate::cost`]).
///
/// # Errors
/// [`Error::InvalidValue`] for no runs or a zero count.
pub(crate) fn exact_angle_plan(runs: &[(Chain, usize)], angles: usize, cap: usize) -> Result<Option<ExactAnglePlan>> {
    if runs.is_empty() {
        return Err(Error::invalid("chain", "segments", "must hold at least one segment, got none"));
    }
    if let Some((_, c)) = runs.iter().find(|(_, c)| *c == 0) {
        return Err(Error::invalid("power", "segments", format!("must be at least 1, got {c}")));
    }
    // Dry run on the angle sets: every factor and intermediate product must stay under the
    // cap (the last product is binned), and the transform pairs under twice the histogram
    // path's.
    let mut total = 0usize;
    for (_, count) in runs {
        crate::powers::binary_power(&(), *count as u64, |_, _| {
            total += 1;
            Ok(())
        })?;
    }
    total += runs.len() - 1;
    let fine_angles = cap / 4;
    let mut sets = Vec::new();
    let (mut step, mut pairs, mut over, mut transforms) = (0usize, 0usize, false, 0usize);
    let mut product = |x: &Vec<f64>, y: &Vec<f64>| -> Result<Vec<f64>> {
        step += 1;
        pairs += x.len() * y.len().min(if step == total { angles } else { usize::MAX });
        if step == total {
            // The transforms the binned last product really does: one per distinct bin.
            for a in x {
                let mut bins: Vec<usize> = y.iter().map(|b| angle_index(wrap_angle(a + b), angles)).collect();
                bins.sort_unstable();
                bins.dedup();
                transforms += bins.len();
            }
            return Ok(Vec::new());
        }
        transforms += x.len() * y.len();
        let r = angle_sums(x, y, cap);
        over |= r.is_none();
        Ok(r.unwrap_or_default())
    };
    let mut acc: Option<Vec<f64>> = None;
    for (seg, count) in runs {
        let Some(s) = distinct_angles(seg, cap) else { return Ok(None) };
        sets.push(s.clone());
        let p = crate::powers::binary_power(&s, *count as u64, &mut product)?;
        acc = Some(match acc {
            None => p,
            Some(a) => product(&a, &p)?,
        });
    }
    let binned_pairs = total * fine_angles * fine_angles;
    if over || pairs > 2 * binned_pairs.max(1) {
        return Ok(None);
    }
    Ok(Some((total, sets, transforms)))
}

/// The workspace of runs of identical segments (`(segment, count)`, base first) by exact-angle
/// convolution on the xy spacing `fine`, the last product binned into `angles` angle bins:
/// a histogram on `fine`'s xy bins and `angles` angles, normalised. `None` when a segment or
/// an intermediate product has more than `cap` distinct angles ([`angle_cap`]), or when the
/// transform pairs would exceed twice the histogram path's (`total · (cap/4)²`): the histogram
/// path is then cheaper. Also returns the number of convolutions.
///
/// # Errors
/// [`Error::TooMuchMemory`]; [`Error::InvalidValue`] for no runs or a zero count.
///
/// # Panics
/// Never: the empty case is refused first.
pub fn runs_exact_angles(
    runs: &[(Chain, usize)],
    fine: Spacing,
    angles: usize,
    cap: usize,
    opts: &Options,
) -> Result<Option<(Histogram, usize)>> {
    let Some((total, sets, _)) = exact_angle_plan(runs, angles, cap)? else { return Ok(None) };
    let mut done = 0usize;
    let mut mul = |x: &AngleMeasure, y: &AngleMeasure| -> Result<AngleMeasure> {
        done += 1;
        convolve_measures(x, y, (done == total).then_some(angles), opts)
    };
    let mut result: Option<AngleMeasure> = None;
    for ((seg, count), set) in runs.iter().zip(&sets) {
        let m = AngleMeasure::from_chain(seg, fine, set, opts.kernel, opts.memory_limit)?;
        let p = crate::powers::binary_power(&m, *count as u64, &mut mul)?;
        result = Some(match result {
            None => p,
            Some(a) => mul(&a, &p)?,
        });
    }
    let result = result.expect("at least one run");
    Ok(Some((result.to_histogram(angles), total)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::Spacing;
    use crate::manipulator::{Module, linspace};

    fn binary_chain(n: usize) -> Chain {
        let l = linspace(2, 0.15, 0.25);
        Chain::repeat(Module::truss("vgt", 0.2, &l, &l, &l, false).unwrap(), n)
    }

    /// Angles at most [`SAME_ANGLE`] apart are one, farther apart two, and `−π` is the same
    /// angle as `π − ε` (cargo-mutants `70:44`, `75:18`).
    #[test]
    fn dedup_merges_angles_within_same_angle_and_across_the_seam() {
        use std::f64::consts::PI;
        assert_eq!(dedup_angles(vec![0.5, 0.0, 0.5 * SAME_ANGLE, 0.5]), vec![0.0, 0.5]);
        assert_eq!(dedup_angles(vec![SAME_ANGLE, 0.0]), vec![0.0]);
        assert_eq!(dedup_angles(vec![2.0 * SAME_ANGLE, 0.0]), vec![0.0, 2.0 * SAME_ANGLE]);
        assert_eq!(dedup_angles(vec![PI - 0.5 * SAME_ANGLE, 0.0, -PI]), vec![-PI, 0.0]);
        assert_eq!(dedup_angles(vec![-PI]), vec![-PI]);
    }

    /// `angle_sums` against its twin, every sum at once deduplicated: on long lists of
    /// repeated angles its intermediate deduplication runs (and holds exactly `cap`, or fewer
    /// than `cap`, angles midway) without changing the answer.
    #[test]
    fn angle_sums_equal_every_sum_deduplicated() {
        use rand::{RngExt, SeedableRng};
        let twin = |x: &[f64], y: &[f64], cap: usize| {
            let d = dedup_angles(x.iter().flat_map(|a| y.iter().map(move |b| wrap_angle(a + b))).collect());
            (d.len() <= cap).then_some(d)
        };
        assert_eq!(angle_sums(&[0.0; 100], &[0.0], 1), Some(vec![0.0]));
        assert_eq!(angle_sums(&[0.0; 100], &[0.0], 2), Some(vec![0.0]));
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(9);
        for case in 0..300 {
            let pool: Vec<f64> = (0..rng.random_range(1..6)).map(|_| rng.random_range(-3.2..3.2)).collect();
            let pick = |rng: &mut rand_xoshiro::Xoshiro256PlusPlus, n| -> Vec<f64> {
                (0..n).map(|_| pool[rng.random_range(0..pool.len())]).collect()
            };
            let (nx, ny) = (rng.random_range(1..80), rng.random_range(1..4));
            let (x, y) = (pick(&mut rng, nx), pick(&mut rng, ny));
            let cap = rng.random_range(1..20);
            assert_eq!(angle_sums(&x, &y, cap), twin(&x, &y, cap), "case {case}: cap {cap}, {x:?} + {y:?}");
        }
    }

    /// `nearest` against a scan of every angle's circular distance: targets past the last
    /// angle, before the first, and across the ±π seam (where the nearest is at the other end).
    #[test]
    fn nearest_is_the_circularly_nearest_angle() {
        use rand::{RngExt, SeedableRng};
        use std::f64::consts::{PI, TAU};
        let circ = |a: f64, t: f64| {
            let d = (a - t).abs();
            d.min(TAU - d)
        };
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(4);
        for case in 0..2000 {
            let n = rng.random_range(1..7);
            let angles = dedup_angles((0..n).map(|_| rng.random_range(-PI..PI)).collect());
            let theta = match case % 4 {
                0 => rng.random_range(-PI..PI),
                1 => rng.random_range(angles[angles.len() - 1]..PI),
                2 => rng.random_range(-PI..angles[0]),
                _ => angles[rng.random_range(0..angles.len())],
            };
            let want = (0..angles.len()).map(|k| circ(angles[k], theta)).fold(f64::INFINITY, f64::min);
            let got = nearest(&angles, theta);
            assert!(
                got < angles.len() && circ(angles[got], theta) == want,
                "case {case}: {theta} in {angles:?} gave {got}"
            );
        }
        // Across the seam: −π + 0.1 is nearest to 3.0, not to −1.
        assert_eq!(nearest(&[-1.0, 3.0], -PI + 0.1), 1);
        assert_eq!(nearest(&[-3.0, 1.0], PI - 0.1), 0);
    }

    /// The slices' memory is `nx · ny · angles · 8` bytes of the position box padded by two
    /// bins: allowed at exactly that limit, refused a byte below it with the size named.
    #[test]
    fn from_chain_refuses_slices_past_the_memory_limit() {
        let chain = binary_chain(2);
        let spacing = Spacing::default();
        let angles = distinct_angles(&chain, 100).unwrap();
        let grid = Grid::covering(Spacing { angles: 1, ..spacing }, &chain.position_bounds(), 2).unwrap();
        let bytes = (grid.nx * grid.ny * angles.len() * 8) as u64;
        let m = AngleMeasure::from_chain(&chain, spacing, &angles, Kernel::Bilinear, bytes).unwrap();
        assert_eq!((m.grid.i0, m.grid.nx, m.grid.j0, m.grid.ny), (grid.i0, grid.nx, grid.j0, grid.ny));
        assert_eq!(m.slices.len(), angles.len());
        match AngleMeasure::from_chain(&chain, spacing, &angles, Kernel::Bilinear, bytes - 1) {
            Err(Error::TooMuchMemory { what, needed_mib, limit_mib, .. }) => {
                assert_eq!((needed_mib, limit_mib), (bytes as f64 / 1048576.0, (bytes - 1) as f64 / 1048576.0));
                assert_eq!(what, format!("{} exact-angle slices of {}×{} bins", angles.len(), grid.nx, grid.ny));
            }
            other => panic!("expected TooMuchMemory, got {other:?}"),
        }
    }

    /// A hand-made measure: a 3×2 box, four angles (two sharing a bin of 12), known masses.
    fn small_measure() -> AngleMeasure {
        let grid = Grid { spacing: Spacing { dx: 0.1, dy: 0.2, angles: 1 }, i0: -1, nx: 3, j0: 2, ny: 2 };
        let slices = (0..4).map(|a| Array2::from_shape_fn((3, 2), |(i, j)| (1 + a * 6 + i * 2 + j) as f64)).collect();
        AngleMeasure { grid, angles: vec![-3.0, 0.1, 0.12, 2.0], slices, log_factor: 1.5 }
    }

    #[test]
    fn to_histogram_bins_each_angle_as_a_density() {
        let m = small_measure();
        let h = m.to_histogram(12);
        let g = h.grid;
        assert_eq!((g.i0, g.nx, g.j0, g.ny, g.spacing.angles, h.log_factor), (-1, 3, 2, 2, 12, 1.5));
        let mut want = Array3::<f64>::zeros((3, 2, 12));
        let vol = 0.1 * 0.2 * (std::f64::consts::TAU / 12.0);
        for (a, s) in m.angles.iter().zip(&m.slices) {
            let k = angle_index(*a, 12);
            for ((i, j), v) in s.indexed_iter() {
                want[[i, j, k]] += v / vol;
            }
        }
        assert!((&h.values - &want).iter().all(|d| d.abs() < 1e-9), "{:?}", h.values);
        assert_eq!(want.iter().filter(|v| **v > 0.0).count(), 3 * 2 * 3, "0.1 and 0.12 share a bin");
        assert!((h.mass() - 1.5f64.exp() * m.value_mass()).abs() < 1e-9 * h.mass());
    }

    #[test]
    fn normalised_moves_the_scale_into_the_log_factor() {
        let m = small_measure();
        let total = m.value_mass();
        assert_eq!(total, (1..=24).sum::<usize>() as f64);
        let n = m.clone().normalised();
        assert!((n.value_mass() - 1.0).abs() < 1e-15);
        assert!((n.log_factor - (1.5 + total.ln())).abs() < 1e-15);
        assert!((&n.slices[3] * total - &m.slices[3]).iter().all(|d| d.abs() < 1e-12));
        // An empty measure has no scale to move.
        let mut z = small_measure();
        z.slices.iter_mut().for_each(|s| s.fill(0.0));
        assert_eq!(z.clone().normalised(), z);
    }

    #[test]
    fn convolve_measures_refuses_other_spacings_and_past_the_memory_limit() {
        let seg = binary_chain(2);
        let sp = Spacing { dx: 0.05, dy: 0.04, angles: 1 };
        let set = distinct_angles(&seg, 100).unwrap();
        let m = AngleMeasure::from_chain(&seg, sp, &set, Kernel::Bilinear, 1 << 30).unwrap();
        let other =
            AngleMeasure::from_chain(&seg, Spacing { dy: 0.05, ..sp }, &set, Kernel::Bilinear, 1 << 30).unwrap();
        for (a, b) in [(&m, &other), (&other, &m)] {
            let e = convolve_measures(a, b, None, &Options::default()).unwrap_err();
            assert!(matches!(e, Error::Mismatch(_)) && e.to_string().contains("equal xy spacings"), "{e}");
            assert!(convolve_measures_direct(a, b, None, Kernel::Bilinear).is_err());
        }
        let wider =
            AngleMeasure::from_chain(&seg, Spacing { dx: 0.06, ..sp }, &set, Kernel::Bilinear, 1 << 30).unwrap();
        assert!(convolve_measures(&m, &wider, None, &Options::default()).is_err());
        // The memory estimate: per worker and one more, an output spectrum per angle, and two
        // real output planes per angle.
        let (grid, _, _) = product_grid(&m.grid, &m.grid);
        let outputs = targets(&m.angles, &m.angles, None).0.len();
        let smooth = super::super::discrete::smooth;
        let spectrum = (smooth(grid.ny) / 2 + 1) * smooth(grid.nx);
        for threads in [1, 3] {
            let need = ((threads + 1) * outputs * spectrum * 16 + 2 * grid.nx * grid.ny * outputs * 8) as u64;
            assert_eq!(memory_needed(&grid, outputs, threads), need);
        }
        let need = memory_needed(&grid, outputs, 1);
        let opts = |memory_limit| Options { threads: 1, memory_limit, ..Options::default() };
        assert!(convolve_measures(&m, &m, None, &opts(need)).is_ok());
        match convolve_measures(&m, &m, None, &opts(need - 1)) {
            Err(Error::TooMuchMemory { what, needed_mib, .. }) => {
                assert_eq!(needed_mib, need as f64 / 1048576.0);
                assert!(what.contains(&format!("onto {outputs} angles of {}×{} bins", grid.nx, grid.ny)), "{what}");
            }
            other => panic!("expected TooMuchMemory, got {:?}", other.map(|m| m.angles.len())),
        }
    }

    #[test]
    fn plans_count_convolutions_and_transforms_and_refuse_empty_runs() {
        let seg = binary_chain(2);
        assert!(exact_angle_plan(&[], 36, 400).unwrap_err().to_string().contains("at least one segment"));
        let e = exact_angle_plan(&[(seg.clone(), 2), (seg.clone(), 0)], 36, 400).unwrap_err().to_string();
        assert!(e.contains("must be at least 1, got 0"), "{e}");
        // seg^2 · seg: two convolutions; the first keeps exact angles (one transform a pair),
        // the last bins them (one transform a distinct bin a left angle).
        let set = distinct_angles(&seg, 400).unwrap();
        let (total, sets, transforms) =
            exact_angle_plan(&[(seg.clone(), 2), (seg.clone(), 1)], 36, 400).unwrap().unwrap();
        assert_eq!((total, sets.clone()), (2, vec![set.clone(), set.clone()]));
        let square = angle_sums(&set, &set, 400).unwrap();
        let binned: usize = square
            .iter()
            .map(|a| {
                let mut b: Vec<usize> = set.iter().map(|x| angle_index(wrap_angle(a + x), 36)).collect();
                b.sort_unstable();
                b.dedup();
                b.len()
            })
            .sum();
        assert_eq!(transforms, set.len() * set.len() + binned);
        // The pipeline does what the plan counted.
        let opts = Options::default();
        let (h, convs) = runs_exact_angles(
            &[(seg.clone(), 2), (seg.clone(), 1)],
            Spacing { dx: 0.05, dy: 0.05, angles: 1 },
            36,
            400,
            &opts,
        )
        .unwrap()
        .unwrap();
        assert_eq!(convs, 2);
        assert!((h.mass() / 4096.0f64.powf(1.5) - 1.0).abs() < 1e-9, "{}", h.mass());
        // A cap below the segment's angles, or below a product's, is no plan.
        assert!(exact_angle_plan(&[(seg.clone(), 2)], 36, set.len() - 1).unwrap().is_none());
        assert!(exact_angle_plan(&[(seg.clone(), 3)], 36, square.len() - 1).unwrap().is_none());
    }

    #[test]
    fn binary_truss_angles_are_few() {
        // A binary truss module turns by 0, ±a or ±b; n modules by n1·a + n2·b, |n1| + |n2| ≤ n.
        let one = distinct_angles(&binary_chain(1), 100).unwrap();
        assert_eq!(one.len(), 5, "{one:?}");
        let five = distinct_angles(&binary_chain(5), 100).unwrap();
        assert_eq!(five.len(), 61, "{five:?}");
        assert!(distinct_angles(&binary_chain(5), 60).is_none());
        // The paper's 4-state module has many.
        let l = linspace(4, 0.15, 0.25);
        let paper = Chain::repeat(Module::truss("vgt", 0.2, &l, &l, &l, false).unwrap(), 4);
        assert!(distinct_angles(&paper, angle_cap(150)).is_none());
    }

    /// Per output angle: mass, mean and covariance of the positions of a measure.
    fn angle_moments(m: &AngleMeasure) -> Vec<(f64, [f64; 5])> {
        m.angles
            .iter()
            .zip(&m.slices)
            .map(|(a, s)| {
                let mut r = [0.0; 6];
                for ((i, j), v) in s.indexed_iter() {
                    let (x, y) = (m.grid.x_centre(i), m.grid.y_centre(j));
                    for (k, t) in [1.0, x, y, x * x, x * y, y * y].into_iter().enumerate() {
                        r[k] += v * t;
                    }
                }
                let w = r[0];
                let (mx, my) = (r[1] / w, r[2] / w);
                (*a, [w, mx, my, r[3] / w - mx * mx, r[4] / w - mx * my])
            })
            .collect()
    }

    fn exact_moments(chain: &Chain, angles: &[f64]) -> Vec<[f64; 6]> {
        let mut r = vec![[0.0; 6]; angles.len()];
        for f in chain.frames() {
            let k = nearest(angles, f.theta);
            for (n, t) in [1.0, f.x, f.y, f.x * f.x, f.x * f.y, f.y * f.y].into_iter().enumerate() {
                r[k][n] += t;
            }
        }
        r
    }

    /// Per angle of `m`: its share of the mass (to 1e-12), mean (to `mean_tol`) and, with the
    /// moment-corrected kernel, covariance (to `cov_tol`) equal the enumerated `want`.
    fn assert_moments(m: &AngleMeasure, want: &[[f64; 6]], kernel: Kernel, mean_tol: f64, cov_tol: f64) {
        let total: f64 = want.iter().map(|w| w[0]).sum();
        for ((a, got), w) in angle_moments(m).iter().zip(want) {
            let (mx, my) = (w[1] / w[0], w[2] / w[0]);
            assert!((got[0] - w[0] / total).abs() < 1e-12, "{kernel:?}, angle {a}: share");
            assert!((got[1] - mx).abs() < mean_tol && (got[2] - my).abs() < mean_tol, "{kernel:?}, angle {a}: mean");
            if kernel == Kernel::MomentCorrected {
                let (cxx, cxy) = (w[3] / w[0] - mx * mx, w[4] / w[0] - mx * my);
                assert!((got[3] - cxx).abs() < cov_tol, "angle {a}: cxx {} vs {cxx}", got[3]);
                assert!((got[4] - cxy).abs() < cov_tol, "angle {a}: cxy {} vs {cxy}", got[4]);
            }
        }
    }

    /// One measure straight from `from_chain`: every slice non-negative, and per angle the
    /// share of frames, their mean and (moment-corrected) covariance those of enumeration.
    #[test]
    fn from_chain_keeps_each_angles_share_mean_and_covariance() {
        let sp = Spacing { dx: 0.05, dy: 0.04, angles: 1 };
        let chain = binary_chain(3);
        let set = distinct_angles(&chain, 100).unwrap();
        let want = exact_moments(&chain, &set);
        for kernel in [Kernel::Bilinear, Kernel::MomentCorrected] {
            let m = AngleMeasure::from_chain(&chain, sp, &set, kernel, 1 << 30).unwrap();
            assert_eq!((m.angles.clone(), m.log_factor), (set.clone(), 512f64.ln()));
            if kernel == Kernel::Bilinear {
                assert!(m.slices.iter().all(|s| s.iter().all(|v| *v >= 0.0)));
            }
            assert_moments(&m, &want, kernel, 1e-12, 1e-10);
        }
    }

    /// FFT = direct twin; every output angle's mass, mean and (moment-corrected) covariance
    /// equal exact enumeration's.
    #[test]
    fn fft_matches_direct_and_moments_are_exact() {
        let sp = Spacing { dx: 0.05, dy: 0.04, angles: 1 };
        let seg = binary_chain(2);
        let set = distinct_angles(&seg, 100).unwrap();
        for kernel in [Kernel::Bilinear, Kernel::MomentCorrected] {
            let m = AngleMeasure::from_chain(&seg, sp, &set, kernel, 1 << 30).unwrap();
            let opts = Options { kernel, ..Options::default() };
            let fast = convolve_measures(&m, &m, None, &opts).unwrap();
            let slow = convolve_measures_direct(&m, &m, None, kernel).unwrap();
            assert_eq!(fast.angles, slow.angles);
            let scale = slow.value_mass();
            for (f, s) in fast.slices.iter().zip(&slow.slices) {
                let d: f64 = (f - &(s / scale)).iter().map(|v| v.abs()).sum();
                assert!(d < 1e-10, "{kernel:?}: {d:e}");
            }
            let chain = binary_chain(4);
            let want = exact_moments(&chain, &fast.angles);
            let total: f64 = want.iter().map(|w| w[0]).sum();
            assert!((fast.log_factor - total.ln()).abs() < 1e-12);
            assert_moments(&fast, &want, kernel, 1e-9, 1e-9);
        }
    }

    /// Binned output: the twin with bins, and mass conservation into the histogram.
    #[test]
    fn binned_output_matches_twin() {
        let sp = Spacing { dx: 0.05, dy: 0.05, angles: 1 };
        let seg = binary_chain(2);
        let set = distinct_angles(&seg, 100).unwrap();
        let m = AngleMeasure::from_chain(&seg, sp, &set, Kernel::MomentCorrected, 1 << 30).unwrap();
        let opts = Options { kernel: Kernel::MomentCorrected, ..Options::default() };
        let fast = convolve_measures(&m, &m, Some(12), &opts).unwrap();
        let slow = convolve_measures_direct(&m, &m, Some(12), Kernel::MomentCorrected).unwrap();
        assert_eq!(fast.angles, slow.angles);
        let h = fast.to_histogram(12);
        assert!((h.mass() / 4096.0 - 1.0).abs() < 1e-12, "{}", h.mass());
        let hs = slow.to_histogram(12);
        assert!(h.relative_l1(&hs) < 1e-10);
    }

    /// The pipeline against exact enumeration of a 6-module binary arm: far closer than the
    /// histogram path in 3-D, and refuses (None) chains with too many angles.
    #[test]
    fn pipeline_beats_binned_angles_on_a_binary_arm() {
        use crate::enumerate::{EnumerateOptions, enumerate};
        let chain = binary_chain(6);
        let spacing = Spacing { dx: 0.05, dy: 0.05, angles: 36 };
        let exact = enumerate(&chain, spacing, &EnumerateOptions::default()).unwrap();
        let opts = Options { kernel: Kernel::MomentCorrected, ..Options::default() };
        let runs = vec![(chain.slice(0..3), 2usize)];
        let fine = spacing.refined(3);
        let (h, convs) = runs_exact_angles(&runs, fine, 36, angle_cap(108), &opts).unwrap().unwrap();
        assert_eq!(convs, 1);
        let h = crate::convolution::coarsen_axes(&h, 3, 3, 1).unwrap();
        assert!((h.mass() / exact.mass() - 1.0).abs() < 1e-12);
        let (xy, d3) = (h.relative_l1_xy(&exact), h.relative_l1(&exact));
        // The histogram path, same xy refinement, θ refined 3×.
        let fine_h = Spacing { angles: 108, ..fine };
        let seg = enumerate(&chain.slice(0..3), fine_h, &EnumerateOptions::default()).unwrap();
        let binned = crate::convolution::runs_coarsened(&[(seg, 2)], 3, &opts).unwrap();
        let binned = crate::convolution::coarsen_axes(&binned, 3, 3, 1).unwrap();
        let (bxy, b3) = (binned.relative_l1_xy(&exact), binned.relative_l1(&exact));
        assert!(d3 < 0.5 * b3 && xy < bxy, "exact angles: {xy} / {d3}, binned: {bxy} / {b3}");
        assert!(runs_exact_angles(&runs, fine, 36, 20, &opts).unwrap().is_none());
    }
}
