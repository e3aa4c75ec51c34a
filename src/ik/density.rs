//! The tail densities `ρ_m` (the density of the last `m` modules) and the fields the solvers
//! read from them ([docs/ik.md](../../docs/ik.md), "Tail densities" and "Ranking").
//!
//! `ρ_m` comes from the project's own methods: exact enumeration ([`crate::enumerate`]) while
//! the tail has at most [`TailOptions::enumerate_limit`] configurations, else one discrete
//! convolution ([`crate::convolution::convolve`], [`TAIL_KERNEL`]) of the module's own
//! density with `ρ_{m−1}`, cropped to the tail's exact position bounds — so every `ρ_m` reuses
//! the one before it, and identical modules share one module histogram.
//!
//! Besides `ln ρ_m` (what the 1996a rule maximises) each tail keeps a *cost* field: an
//! estimate of the distance `d` the tail can still reach from a residual target in each bin,
//! `cost = D + e(ρ)`. `D` is the distance (in `(x, y, ℓθ)`, θ periodic) from the bin centre to
//! the nearest occupied bin centre, so residual targets outside the tail's workspace rank by
//! how far outside they are instead of all alike (computed exactly for every bin at once by a
//! separable distance transform, [`distance_transform`]); `e(ρ)` is the mean nearest-neighbour distance
//! of a Poisson cloud of that density (`0.554·(ℓ/ρ)^{1/3}` in 3-D, `0.5·ρ_xy^{−1/2}` for the
//! position-only fields over the xy-marginal), floored at one frame a bin.

use crate::convolution::{self, Kernel};
use crate::enumerate::{EnumerateOptions, enumerate};
use crate::error::Result;
use crate::grid::{Grid, Spacing};
use crate::histogram::Histogram;
use crate::manipulator::Chain;
use crate::se2::Pose;
use std::f64::consts::TAU;
use std::sync::Arc;

/// The splat kernel of the convolved tails: bilinear, whose weights are never negative, so no
/// tail density is ever negative. The moment-corrected kernel (more accurate for one
/// convolution) has negative weights, and over a chain of convolutions its negative values grow:
/// for paper trusses the most negative bin was 0.3% of the peak at 6 modules, 4.5% at 12, and at
/// 31 modules whole xy bins of empty (negative) values lay beside bins at the peak density. Those
/// "holes" read as outside the workspace, and the beam routed around them into the rim of the
/// tails' workspaces: on 32 paper modules the worst of 10^4 targets ended 0.155 off where a wider
/// beam found 2.3e-5 (docs/ik.md, "Tail densities"). Bilinear splatting blurs a little instead
/// (variance `Δ²/6` an axis a convolution), which a ranking does not mind.
pub const TAIL_KERNEL: Kernel = Kernel::Bilinear;

/// Bins kept beyond a convolved tail's position bounds (each convolution's kernel spreads a
/// little mass past them: ~1e-5 of it beyond one bin for binary trusses on the paper grid).
const CROP_PAD: i64 = 3;

/// Options for computing the tail densities.
#[derive(Debug, Clone, Copy)]
pub struct TailOptions {
    /// Bin spacing of every `ρ_m`.
    pub spacing: Spacing,
    /// Tails with at most this many configurations are enumerated exactly.
    pub enumerate_limit: f64,
    /// Memory limit for any one grid-sized step, in bytes.
    pub memory_limit: u64,
}

/// One tail's density and cost fields, `f32`, C order over the grid (3-D) or its xy bins (2-D).
#[derive(Debug, Clone, PartialEq)]
pub struct TailField {
    /// Number of modules `m` in the tail.
    pub modules: usize,
    /// How `ρ_m` was computed: `enumerate` or `discrete`.
    pub method: String,
    /// The grid.
    pub grid: Grid,
    /// `ln ρ_m` per bin (`−∞` where empty).
    pub log_density: Vec<f32>,
    /// Estimated reachable distance `d` per bin (see the module docs).
    pub cost: Vec<f32>,
    /// `ln` of the xy-marginal `∫ρ_m dθ` per xy bin.
    pub log_density_xy: Vec<f32>,
    /// Estimated reachable position error per xy bin.
    pub cost_xy: Vec<f32>,
}

/// The tail histograms `ρ_1 … ρ_B` of `chain` (index `m − 1`; `ρ_B` is the whole chain, for
/// pictures), with how each was made.
///
/// # Errors
/// Memory limits of enumeration or convolution.
pub fn tail_histograms(chain: &Chain, opts: &TailOptions) -> Result<Vec<(Histogram, &'static str)>> {
    let mut out = Vec::with_capacity(chain.len());
    for_each_tail(chain, opts, |_, h, method| {
        out.push((h.clone(), method));
        Ok(())
    })?;
    Ok(out)
}

/// Calls `f(m, ρ_m, method)` for `m = 1 … B` in turn, keeping only the histogram the next tail
/// is convolved from (a long chain's tails together would not fit in memory). `ρ_1` is always
/// enumerated, whatever [`TailOptions::enumerate_limit`] says.
///
/// # Errors
/// Memory limits of enumeration or convolution; whatever `f` returns.
///
/// # Panics
/// Never: tails past the first always have a previous tail.
pub fn for_each_tail(
    chain: &Chain,
    opts: &TailOptions,
    f: impl FnMut(usize, &Histogram, &'static str) -> Result<()>,
) -> Result<()> {
    for_each_tail_with(chain, opts, TAIL_KERNEL, f)
}

/// [`for_each_tail`] with another splat kernel (the tests compare kernels).
fn for_each_tail_with(
    chain: &Chain,
    opts: &TailOptions,
    kernel: Kernel,
    mut f: impl FnMut(usize, &Histogram, &'static str) -> Result<()>,
) -> Result<()> {
    let b = chain.len();
    let eopts = EnumerateOptions { max_configurations: f64::INFINITY, memory_limit: opts.memory_limit, progress: None };
    let copts = convolution::Options { kernel, memory_limit: opts.memory_limit, threads: 0 };
    let mut modules: Vec<(Arc<crate::manipulator::Module>, Histogram)> = Vec::new();
    let mut prev: Option<Histogram> = None;
    for m in 1..=b {
        let tail = chain.slice(b - m..b);
        // The one-module tail is always enumerated (it is what a convolution would start from;
        // an `enumerate_limit` below one module's state count, or NaN, must not reach the
        // convolution branch without a previous tail).
        let (h, method) = if m == 1 || tail.configurations().as_f64() <= opts.enumerate_limit {
            (enumerate(&tail, opts.spacing, &eopts)?, "enumerate")
        } else {
            let module = &chain.modules[b - m];
            let mh = match modules.iter().find(|(x, _)| Arc::ptr_eq(x, module) || **x == **module) {
                Some((_, h)) => h.clone(),
                None => {
                    let h = enumerate(&Chain::new(vec![module.clone()]), opts.spacing, &eopts)?;
                    modules.push((module.clone(), h.clone()));
                    h
                }
            };
            let h = convolution::convolve(&mh, prev.as_ref().expect("m ≥ 2: a previous tail"), &copts)?;
            // The output grid is the module's box widened by the previous tail's box turned
            // any way (its corner radius): cropped back to the tail's own position bounds, or
            // each tail's grid would grow by √2 a module.
            let grid = Grid::covering(opts.spacing, &tail.position_bounds(), CROP_PAD)?;
            let values = h.values_on(&grid, h.log_factor);
            (Histogram { grid, values, log_factor: h.log_factor, counts: None }, "discrete")
        };
        f(m, &h, method)?;
        prev = Some(h);
    }
    Ok(())
}

/// Squared distance transform along one line (Felzenszwalb & Huttenlocher, "Distance transforms
/// of sampled functions", 2012): `out[q] = min_p (s·(q − p))² + f[p]` over the finite `f[p]`
/// (`+∞` where none), for sample spacing `s > 0`. `v`, `z` are scratch.
fn line_transform(f: &[f64], s: f64, out: &mut [f64], v: &mut Vec<usize>, z: &mut Vec<f64>) {
    let s2 = s * s;
    v.clear();
    z.clear();
    // Parabolas in index units: (q − p)² + f[p]/s².
    let g = |p: usize| f[p] / s2;
    for (q, fq) in f.iter().enumerate() {
        if !fq.is_finite() {
            continue;
        }
        loop {
            let Some(&p) = v.last() else {
                v.push(q);
                z.push(f64::NEG_INFINITY);
                break;
            };
            let x = ((g(q) + (q * q) as f64) - (g(p) + (p * p) as f64)) / (2.0 * (q - p) as f64);
            if x <= *z.last().expect("one boundary per parabola") {
                v.pop();
                z.pop();
                continue;
            }
            v.push(q);
            z.push(x);
            break;
        }
    }
    if v.is_empty() {
        out.iter_mut().for_each(|o| *o = f64::INFINITY);
        return;
    }
    let mut k = 0;
    for (q, o) in out.iter_mut().enumerate() {
        while k + 1 < v.len() && z[k + 1] < q as f64 {
            k += 1;
        }
        let p = v[k];
        let d = q as f64 - p as f64;
        *o = s2 * (d * d) + f[p];
    }
}

/// Squared distance from every bin centre of an `(nx, ny, nt)` C-order grid to the nearest bin
/// centre marked `occupied`, in `(x, y, ℓθ)` with spacings `(dx, dy, ℓ·dθ)`, θ periodic (`ℓ = 0`:
/// θ ignored). Exact, separable: one line transform per axis (`line_transform`); the periodic
/// axis is transformed over three copies of each line, the middle copy kept.
///
/// # Panics
/// If `occupied.len()` is not the product of `shape`.
pub fn distance_transform(occupied: &[bool], shape: (usize, usize, usize), spacing: (f64, f64, f64)) -> Vec<f64> {
    let (nx, ny, nt) = shape;
    assert_eq!(occupied.len(), nx * ny * nt, "expected one flag per bin");
    let (dx, dy, dt) = spacing;
    let mut d: Vec<f64> = occupied.iter().map(|&o| if o { 0.0 } else { f64::INFINITY }).collect();
    let (mut v, mut z) = (Vec::new(), Vec::new());
    // θ, periodic (contiguous lines).
    if nt > 1 {
        let mut line = vec![0.0; 3 * nt];
        let mut out = vec![0.0; 3 * nt];
        for chunk in d.chunks_exact_mut(nt) {
            if dt == 0.0 {
                let m = chunk.iter().copied().fold(f64::INFINITY, f64::min);
                chunk.iter_mut().for_each(|c| *c = m);
                continue;
            }
            for r in 0..3 {
                line[r * nt..(r + 1) * nt].copy_from_slice(chunk);
            }
            line_transform(&line, dt, &mut out, &mut v, &mut z);
            chunk.copy_from_slice(&out[nt..2 * nt]);
        }
    }
    // y (stride nt), then x (stride ny·nt).
    let mut pass = |n: usize, stride: usize, outer: usize, outer_stride: usize, s: f64, d: &mut Vec<f64>| {
        let mut line = vec![0.0; n];
        let mut out = vec![0.0; n];
        for o in 0..outer {
            for inner in 0..stride {
                let base = o * outer_stride + inner;
                for (q, l) in line.iter_mut().enumerate() {
                    *l = d[base + q * stride];
                }
                line_transform(&line, s, &mut out, &mut v, &mut z);
                for (q, x) in out.iter().enumerate() {
                    d[base + q * stride] = *x;
                }
            }
        }
    };
    pass(ny, nt, nx, ny * nt, dy, &mut d);
    pass(nx, ny * nt, 1, 0, dx, &mut d);
    d
}

/// Distance from every query to the nearest of `points` in `(x, y, ℓθ)` (θ periodic with period
/// `2π·ℓ` when `l > 0`); points and queries carry raw `(x, y, θ)`. The slow twin of
/// [`distance_transform`].
#[cfg(test)]
fn nearest_distances(points: &[[f64; 3]], queries: &[[f64; 3]], l: f64) -> Vec<f64> {
    use crate::se2::wrap_angle;
    use kiddo::{ImmutableKdTree, SquaredEuclidean};
    use std::f64::consts::PI;
    if points.is_empty() {
        return vec![f64::INFINITY; queries.len()];
    }
    let scaled: Vec<[f64; 3]> = points.iter().map(|p| [p[0], p[1], l * p[2]]).collect();
    let tree: ImmutableKdTree<f64, 3> = ImmutableKdTree::new_from_slice(&scaled).expect("finite points");
    use rayon::prelude::*;
    queries
        .par_iter()
        .map(|q| {
            let t = wrap_angle(q[2]);
            let mut best = tree.query(&[q[0], q[1], l * t]).nearest_one::<SquaredEuclidean<f64>>().execute().distance;
            if l > 0.0 {
                let gap = l * (PI - t.abs());
                if gap * gap < best {
                    let image = if t >= 0.0 { t - TAU } else { t + TAU };
                    let d =
                        tree.query(&[q[0], q[1], l * image]).nearest_one::<SquaredEuclidean<f64>>().execute().distance;
                    best = best.min(d);
                }
            }
            best.sqrt()
        })
        .collect()
}

impl TailField {
    /// The fields of one tail histogram for angle weight `ℓ`.
    ///
    /// # Panics
    /// Never: histograms are in standard (C) layout.
    pub fn new(h: &Histogram, modules: usize, method: &str, angle_weight: f64) -> TailField {
        let g = h.grid;
        let (nx, ny, nt) = g.shape();
        let vol = g.bin_volume();
        let area = g.spacing.dx * g.spacing.dy;
        // A bin is occupied when it holds at least half a frame (convolution leaves tiny values
        // at the edges, and the FFT's round-off clamp zeroes values below its bound).
        let occupied = |v: f64| v * vol >= 0.5 * (-h.log_factor).exp();
        let lf = h.log_factor;
        let mut log_density = vec![f32::NEG_INFINITY; g.len()];
        let mut xy = vec![0.0f64; nx * ny];
        let mut empty: Vec<(usize, [f64; 3])> = Vec::new();
        for i in 0..nx {
            for j in 0..ny {
                for k in 0..nt {
                    let idx = (i * ny + j) * nt + k;
                    let v = h.values.as_slice().expect("C order")[idx];
                    let c = [g.x_centre(i), g.y_centre(j), g.theta_centre(k)];
                    if occupied(v) {
                        log_density[idx] = (v.ln() + lf) as f32;
                    } else {
                        empty.push((idx, c));
                    }
                    if v > 0.0 {
                        xy[i * ny + j] += v;
                    }
                }
            }
        }
        let l = angle_weight;
        let floor3 = -(vol.ln()); // ln of one frame a bin
        let e3 = |ld: f64| 0.554 * ((l.max(1e-12).ln() - ld.max(floor3)) / 3.0).exp();
        let mut cost = vec![0.0f32; g.len()];
        for (c, ld) in cost.iter_mut().zip(&log_density) {
            *c = e3(*ld as f64) as f32;
        }
        let flags: Vec<bool> = log_density.iter().map(|v| v.is_finite()).collect();
        let d2 = distance_transform(&flags, (nx, ny, nt), (g.spacing.dx, g.spacing.dy, l * g.spacing.dtheta()));
        for (idx, _) in &empty {
            cost[*idx] += d2[*idx].sqrt() as f32;
        }
        // Position-only fields over the xy-marginal.
        let dt = g.spacing.dtheta();
        let floor2 = -(area.ln());
        let mut log_density_xy = vec![f32::NEG_INFINITY; nx * ny];
        let mut empty2 = Vec::new();
        for i in 0..nx {
            for j in 0..ny {
                let v = xy[i * ny + j] * dt;
                let c = [g.x_centre(i), g.y_centre(j), 0.0];
                if v * area >= 0.5 * (-lf).exp() {
                    log_density_xy[i * ny + j] = (v.ln() + lf) as f32;
                } else {
                    empty2.push((i * ny + j, c));
                }
            }
        }
        let e2 = |ld: f64| 0.5 * (-0.5 * ld.max(floor2)).exp();
        let mut cost_xy: Vec<f32> = log_density_xy.iter().map(|ld| e2(*ld as f64) as f32).collect();
        let flags2: Vec<bool> = log_density_xy.iter().map(|v| v.is_finite()).collect();
        let d2 = distance_transform(&flags2, (nx, ny, 1), (g.spacing.dx, g.spacing.dy, 0.0));
        for (idx, _) in &empty2 {
            cost_xy[*idx] += d2[*idx].sqrt() as f32;
        }
        TailField { modules, method: method.into(), grid: g, log_density, cost, log_density_xy, cost_xy }
    }

    /// `ln ρ_m` (3-D) or `ln` of its xy-marginal (`position_only`) in the bin holding `r`
    /// (`−∞` outside the grid or in an empty bin).
    #[inline]
    pub fn log_density_at(&self, r: &Pose, position_only: bool) -> f64 {
        let g = &self.grid;
        let i = crate::grid::bin_index(r.x, g.spacing.dx) - g.i0;
        let j = crate::grid::bin_index(r.y, g.spacing.dy) - g.j0;
        if i < 0 || j < 0 || i >= g.nx as i64 || j >= g.ny as i64 {
            return f64::NEG_INFINITY;
        }
        let ij = i as usize * g.ny + j as usize;
        if position_only {
            return self.log_density_xy[ij] as f64;
        }
        let k = crate::grid::angle_index(r.theta, g.spacing.angles);
        self.log_density[ij * g.spacing.angles + k] as f64
    }

    /// The cost field at `r`, interpolated trilinearly (bilinearly for `position_only`) between
    /// bin centres, θ periodic; outside the grid, the cost at the nearest border point plus the
    /// distance to it.
    #[inline]
    pub fn cost_at(&self, r: &Pose, position_only: bool) -> f64 {
        let g = &self.grid;
        let u = r.x / g.spacing.dx - g.i0 as f64;
        let v = r.y / g.spacing.dy - g.j0 as f64;
        let (umax, vmax) = ((g.nx - 1) as f64, (g.ny - 1) as f64);
        let (uc, vc) = (u.clamp(0.0, umax), v.clamp(0.0, vmax));
        let outside = ((u - uc) * g.spacing.dx).hypot((v - vc) * g.spacing.dy);
        let (i, j) =
            ((uc.floor() as usize).min(g.nx.saturating_sub(2)), (vc.floor() as usize).min(g.ny.saturating_sub(2)));
        let (fu, fv) = ((uc - i as f64).min(1.0), (vc - j as f64).min(1.0));
        let (i1, j1) = ((i + 1).min(g.nx - 1), (j + 1).min(g.ny - 1));
        let ny = g.ny;
        if position_only {
            let c = |a: usize, b: usize| self.cost_xy[a * ny + b] as f64;
            let val =
                (1.0 - fu) * ((1.0 - fv) * c(i, j) + fv * c(i, j1)) + fu * ((1.0 - fv) * c(i1, j) + fv * c(i1, j1));
            return val + outside;
        }
        let nt = g.spacing.angles;
        let w = r.theta.rem_euclid(TAU) / g.spacing.dtheta();
        let k = (w.floor() as usize) % nt;
        let fw = w - w.floor();
        let k1 = (k + 1) % nt;
        let c = |a: usize, b: usize, t: usize| self.cost[(a * ny + b) * nt + t] as f64;
        let plane = |t: usize| {
            (1.0 - fu) * ((1.0 - fv) * c(i, j, t) + fv * c(i, j1, t))
                + fu * ((1.0 - fv) * c(i1, j, t) + fv * c(i1, j1, t))
        };
        (1.0 - fw) * plane(k) + fw * plane(k1) + outside
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::manipulator::{Module, linspace};
    use crate::se2::wrap_angle;

    fn truss(states: usize, n: usize) -> Chain {
        let l = linspace(states, 0.15, 0.25);
        Chain::repeat(Module::truss("vgt", 0.2, &l, &l, &l, false).unwrap(), n)
    }

    #[test]
    fn enumerated_tails_are_exact_and_convolved_tails_keep_the_mass() {
        let chain = truss(2, 5);
        let opts = TailOptions { spacing: Spacing::default(), enumerate_limit: 600.0, memory_limit: 1 << 30 };
        let tails = tail_histograms(&chain, &opts).unwrap();
        assert_eq!(
            tails.iter().map(|t| t.1).collect::<Vec<_>>(),
            ["enumerate", "enumerate", "enumerate", "discrete", "discrete"]
        );
        for (m, (h, _)) in tails.iter().enumerate() {
            let rel = (h.mass() / 8f64.powi(m as i32 + 1) - 1.0).abs();
            assert!(rel < 1e-9, "m = {}: mass off by {rel:e}", m + 1);
        }
        let exact = enumerate(&chain.slice(1..5), Spacing::default(), &EnumerateOptions::default()).unwrap();
        // One convolution of spiky binary-truss densities on the paper grid is coarse (~30% in the
        // xy-marginal): good enough to rank by, which is all the solvers use it for.
        assert!(tails[3].0.relative_l1_xy(&exact) < 0.4, "{}", tails[3].0.relative_l1_xy(&exact));
    }

    /// Empty bins (less than half a frame) of `h` whose six neighbours (θ periodic) all hold at
    /// least `1e-4` of the peak value: holes deep in the interior of the workspace; and the most
    /// negative value over the peak.
    fn holes(h: &Histogram) -> (usize, f64) {
        let v = &h.values;
        let (nx, ny, nt) = h.grid.shape();
        let peak = v.iter().copied().fold(0.0, f64::max);
        let half = 0.5 * (-h.log_factor).exp() / h.grid.bin_volume();
        let mut n = 0;
        for i in 1..nx - 1 {
            for j in 1..ny - 1 {
                for k in 0..nt {
                    let nb = [
                        v[[i + 1, j, k]],
                        v[[i - 1, j, k]],
                        v[[i, j + 1, k]],
                        v[[i, j - 1, k]],
                        v[[i, j, (k + 1) % nt]],
                        v[[i, j, (k + nt - 1) % nt]],
                    ];
                    if v[[i, j, k]] < half && nb.iter().all(|&x| x >= 1e-4 * peak) {
                        n += 1;
                    }
                }
            }
        }
        (n, v.iter().copied().fold(0.0, f64::min) / peak)
    }

    #[test]
    fn convolved_tails_have_no_negative_values_and_no_holes() {
        // Paper trusses (64 states a module), tails from 4 modules on convolved: with the
        // tails' kernel no value is negative and no empty bin lies inside the workspace; the
        // moment-corrected kernel's negative values grow along the chain until they punch such
        // holes (what misled the beam, see TAIL_KERNEL) — the check is one that can fail.
        let l = linspace(4, 0.15, 0.25);
        let chain = Chain::repeat(Module::truss("vgt", 0.2, &l, &l, &l, false).unwrap(), 12);
        let opts = TailOptions { spacing: Spacing::default(), enumerate_limit: 64f64.powi(3), memory_limit: 1 << 32 };
        let mut seen = Vec::new();
        for kernel in [TAIL_KERNEL, Kernel::MomentCorrected] {
            let (mut total, mut last) = (0, 0.0);
            for_each_tail_with(&chain, &opts, kernel, |m, h, method| {
                if method == "discrete" {
                    let (n, neg) = holes(h);
                    if kernel == TAIL_KERNEL {
                        assert_eq!((n, neg), (0, 0.0), "m = {m}: holes, most negative value / peak");
                    }
                    total += n;
                    last = neg;
                }
                Ok(())
            })
            .unwrap();
            seen.push((total, last));
        }
        // Measured: 7 holes over m = 4 … 6, the most negative value −4.5% of the peak at m = 12.
        assert!(seen[1].0 > 0 && seen[1].1 < -0.03, "moment-corrected: {:?}", seen[1]);
    }

    #[test]
    fn distance_transform_equals_nearest_neighbour_search() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(3);
        let (nx, ny, nt) = (7, 5, 9);
        let (dx, dy, dt) = (0.05, 0.04, TAU / nt as f64);
        for (l, density) in [(0.2, 0.1), (0.0, 0.05), (1.0, 0.02), (0.3, 0.0)] {
            let occ: Vec<bool> = (0..nx * ny * nt).map(|_| rng.random_bool(density)).collect();
            let centre = |i: usize| {
                let (a, b, c) = (i / (ny * nt), (i / nt) % ny, i % nt);
                [a as f64 * dx, b as f64 * dy, wrap_angle(c as f64 * dt)]
            };
            let points: Vec<[f64; 3]> = (0..occ.len()).filter(|&i| occ[i]).map(centre).collect();
            let queries: Vec<[f64; 3]> = (0..occ.len()).map(centre).collect();
            let slow = nearest_distances(&points, &queries, l);
            let fast = distance_transform(&occ, (nx, ny, nt), (dx, dy, l * dt));
            for (a, b) in slow.iter().zip(&fast) {
                assert!(a == &b.sqrt() || (a - b.sqrt()).abs() < 1e-12, "ℓ = {l}: {a} vs {}", b.sqrt());
            }
            // The same in 2-D.
            let occ2: Vec<bool> = (0..nx * ny).map(|_| rng.random_bool(0.1)).collect();
            let p2: Vec<[f64; 3]> =
                (0..nx * ny).filter(|&i| occ2[i]).map(|i| [(i / ny) as f64 * dx, (i % ny) as f64 * dy, 0.0]).collect();
            let q2: Vec<[f64; 3]> = (0..nx * ny).map(|i| [(i / ny) as f64 * dx, (i % ny) as f64 * dy, 0.0]).collect();
            let slow = nearest_distances(&p2, &q2, 0.0);
            let fast = distance_transform(&occ2, (nx, ny, 1), (dx, dy, 0.0));
            for (a, b) in slow.iter().zip(&fast) {
                assert!(a == &b.sqrt() || (a - b.sqrt()).abs() < 1e-12, "2-D: {a} vs {}", b.sqrt());
            }
        }
    }

    /// A chain of three different modules (a truss, a revolute, a prismatic, a revolute):
    /// a tail built from the wrong module, or in the wrong order, has another density.
    fn mixed() -> Chain {
        let l = linspace(2, 0.15, 0.25);
        Chain::new(vec![
            Arc::new(Module::truss("t", 0.2, &l, &l, &l, false).unwrap()),
            Arc::new(Module::revolute("r", 0.15, &linspace(5, -1.0, 1.2)).unwrap()),
            Arc::new(Module::prismatic("p", &[0.05, 0.12, 0.2]).unwrap()),
            Arc::new(Module::revolute("r", 0.15, &linspace(5, -1.0, 1.2)).unwrap()),
        ])
    }

    #[test]
    fn convolved_tails_are_the_modules_convolved_in_order_and_cropped() {
        // The slow twin spells the recursion out: ρ_1 enumerated, ρ_m = crop(ρ(module B−m) ∗
        // ρ_{m−1}) to the tail's position bounds padded by CROP_PAD bins. An enumerate limit
        // of 0 (or NaN) convolves every tail but the first, which is always enumerated.
        let chain = mixed();
        let spacing = Spacing::default();
        let b = chain.len();
        let eopts = EnumerateOptions::default();
        let copts = convolution::Options { kernel: TAIL_KERNEL, memory_limit: 1 << 30, threads: 0 };
        let mut want: Vec<Histogram> = vec![enumerate(&chain.slice(b - 1..b), spacing, &eopts).unwrap()];
        for m in 2..=b {
            let module = enumerate(&chain.slice(b - m..b - m + 1), spacing, &eopts).unwrap();
            let h = convolution::convolve(&module, want.last().unwrap(), &copts).unwrap();
            let grid = Grid::covering(spacing, &chain.slice(b - m..b).position_bounds(), 3).unwrap();
            let values = h.values_on(&grid, h.log_factor);
            want.push(Histogram { grid, values, log_factor: h.log_factor, counts: None });
        }
        for limit in [0.0, f64::NAN] {
            let tails =
                tail_histograms(&chain, &TailOptions { spacing, enumerate_limit: limit, memory_limit: 1 << 30 })
                    .unwrap();
            assert_eq!(
                tails.iter().map(|t| t.1).collect::<Vec<_>>(),
                ["enumerate", "discrete", "discrete", "discrete"]
            );
            for (m, ((h, _), w)) in tails.iter().zip(&want).enumerate() {
                assert_eq!((h.grid, h.log_factor), (w.grid, w.log_factor), "m = {}", m + 1);
                assert_eq!(h.values, w.values, "m = {}", m + 1);
            }
            // The last tail is the whole chain: its mass is every configuration.
            assert!((tails[3].0.mass() / chain.configurations().as_f64() - 1.0).abs() < 1e-9);
        }
        // A limit at a tail's configuration count enumerates it (and every shorter one).
        let counts: Vec<f64> = (1..=b).map(|m| chain.slice(b - m..b).configurations().as_f64()).collect();
        let tails =
            tail_histograms(&chain, &TailOptions { spacing, enumerate_limit: counts[1], memory_limit: 1 << 30 })
                .unwrap();
        assert_eq!(tails.iter().map(|t| t.1).collect::<Vec<_>>(), ["enumerate", "enumerate", "discrete", "discrete"]);
        assert_eq!(tails[1].0.counts, enumerate(&chain.slice(b - 2..b), spacing, &eopts).unwrap().counts);
    }

    /// The centres `(x, y, θ)` of the occupied bins.
    fn occupied_centres(g: &Grid, occupied: &[bool], nt: usize) -> Vec<[f64; 3]> {
        (0..occupied.len())
            .filter(|&idx| occupied[idx])
            .map(|idx| {
                let (i, j, k) = (idx / (g.ny * nt), (idx / nt) % g.ny, idx % nt);
                [g.x_centre(i), g.y_centre(j), if nt == 1 { 0.0 } else { g.theta_centre(k) }]
            })
            .collect()
    }

    /// Distance to the nearest of `centres` by brute force, `(x, y, ℓθ)`, θ periodic.
    fn nearest_of(centres: &[[f64; 3]], c: [f64; 3], l: f64) -> f64 {
        centres
            .iter()
            .map(|p| {
                let t = wrap_angle(p[2] - c[2]).abs();
                (p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2) + (l * t).powi(2)
            })
            .fold(f64::INFINITY, f64::min)
            .sqrt()
    }

    #[test]
    fn fields_equal_their_definitions_bin_by_bin() {
        // The twin evaluates the module docs' definitions bin by bin: ln ρ where a bin holds half
        // a frame, cost = e(ρ) + distance to the nearest occupied bin, the xy-marginal and its
        // cost likewise; on an enumerated tail and on a scaled, convolved one (log_factor ≠ 0).
        let chain = mixed();
        let spacing = Spacing::default();
        let opts = TailOptions { spacing, enumerate_limit: 100.0, memory_limit: 1 << 30 };
        let tails = tail_histograms(&chain, &opts).unwrap();
        assert_eq!((tails[2].1, tails[3].1), ("enumerate", "discrete"));
        let mut scaled = tails[3].0.clone();
        scaled.values.mapv_inplace(|v| v * (-2.5f64).exp());
        scaled.log_factor += 2.5;
        for (h, l) in [(&tails[2].0, 0.2), (&scaled, 0.7)] {
            let f = TailField::new(h, 2, "x", l);
            let g = h.grid;
            let (nx, ny, nt) = g.shape();
            let (vol, area, dt) = (g.bin_volume(), g.spacing.dx * g.spacing.dy, g.spacing.dtheta());
            let frames = |v: f64, measure: f64| v * h.log_factor.exp() * measure;
            let occ: Vec<bool> = h.values.iter().map(|&v| frames(v, vol) >= 0.5).collect();
            let centres = occupied_centres(&g, &occ, nt);
            let xy: Vec<f64> = (0..nx * ny)
                .map(|ij| (0..nt).map(|k| h.values.as_slice().unwrap()[ij * nt + k].max(0.0)).sum::<f64>() * dt)
                .collect();
            let occ_xy: Vec<bool> = xy.iter().map(|&v| frames(v, area) >= 0.5).collect();
            let centres_xy = occupied_centres(&g, &occ_xy, 1);
            let (mut empty, mut full) = (0, 0);
            let close = |a: f32, b: f64| ((a as f64) - b).abs() <= 2e-6 * b.abs().max(1e-3);
            for (idx, &v) in h.values.iter().enumerate() {
                let (i, j, k) = (idx / (ny * nt), (idx / nt) % ny, idx % nt);
                let c = [g.x_centre(i), g.y_centre(j), g.theta_centre(k)];
                let rho = v * h.log_factor.exp();
                let (ld, e) = if occ[idx] {
                    full += 1;
                    (rho.ln(), 0.554 * (l / rho).cbrt())
                } else {
                    empty += 1;
                    (f64::NEG_INFINITY, 0.554 * (l * vol).cbrt() + nearest_of(&centres, c, l))
                };
                // At most one frame a bin in the density term: ρ floored at 1 / volume.
                let e = if occ[idx] && rho < 1.0 / vol { 0.554 * (l * vol).cbrt() } else { e };
                assert!(
                    f.log_density[idx] == ld as f32 || close(f.log_density[idx], ld),
                    "ln ρ at {idx}: {} vs {ld}",
                    f.log_density[idx]
                );
                assert!(close(f.cost[idx], e), "cost at {idx}: {} vs {e}", f.cost[idx]);
            }
            for ij in 0..nx * ny {
                let rho = xy[ij] * h.log_factor.exp();
                let c = [g.x_centre(ij / ny), g.y_centre(ij % ny), 0.0];
                let (ld, e) = if occ_xy[ij] {
                    (rho.ln(), 0.5 / rho.max(1.0 / area).sqrt())
                } else {
                    (f64::NEG_INFINITY, 0.5 * area.sqrt() + nearest_of(&centres_xy, c, 0.0))
                };
                assert!(f.log_density_xy[ij] == ld as f32 || close(f.log_density_xy[ij], ld), "xy ln ρ at {ij}");
                assert!(close(f.cost_xy[ij], e), "xy cost at {ij}: {} vs {e}", f.cost_xy[ij]);
            }
            assert!(empty > 100 && full > 40, "{empty} empty, {full} occupied bins");
            assert_eq!((f.modules, f.method.as_str(), f.grid), (2, "x", g));
        }
    }

    #[test]
    fn lookups_equal_their_definitions() {
        // log_density_at: the bin whose centre is nearest (θ on the circle); cost_at: the
        // hat-function (tent) interpolation of the bin-centre values, θ periodic, with the
        // position clamped to the grid and the distance to the clamped point added.
        use rand::{RngExt, SeedableRng};
        let chain = mixed().slice(1..4);
        let h = enumerate(&chain, Spacing::default(), &EnumerateOptions::default()).unwrap();
        let f = TailField::new(&h, 3, "enumerate", 0.3);
        let g = f.grid;
        let (nx, ny, nt) = g.shape();
        let (dx, dy, dt) = (g.spacing.dx, g.spacing.dy, g.spacing.dtheta());
        let hat = |d: f64| (1.0 - d.abs()).max(0.0);
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(5);
        let (x0, x1) = (g.x_centre(0), g.x_centre(nx - 1));
        let (y0, y1) = (g.y_centre(0), g.y_centre(ny - 1));
        let mut hits = 0;
        for n in 0..3000 {
            let mut r = Pose::new(
                rng.random_range(x0 - 0.3..x1 + 0.3),
                rng.random_range(y0 - 0.3..y1 + 0.3),
                rng.random_range(-7.0..7.0),
            );
            if n % 10 == 0 {
                // Exactly on a bin centre: the lookups return that bin's values.
                let (i, j, k) = (rng.random_range(0..nx), rng.random_range(0..ny), rng.random_range(0..nt));
                r = Pose::new(g.x_centre(i), g.y_centre(j), g.theta_centre(k));
                let idx = (i * ny + j) * nt + k;
                assert!((f.cost_at(&r, false) - f.cost[idx] as f64).abs() < 1e-6, "cost at centre {idx}");
                assert!((f.cost_at(&r, true) - f.cost_xy[i * ny + j] as f64).abs() < 1e-6);
            }
            // Nearest centre (x, y); outside the grid: −∞.
            let near = |v: f64, d: f64, i0: i64, n: usize| {
                (0..n)
                    .min_by(|a, b| {
                        (v - (i0 + *a as i64) as f64 * d).abs().total_cmp(&(v - (i0 + *b as i64) as f64 * d).abs())
                    })
                    .filter(|&i| (v - (i0 + i as i64) as f64 * d).abs() <= 0.5 * d)
            };
            let kn = (0..nt).min_by(|a, b| {
                wrap_angle(r.theta - *a as f64 * dt).abs().total_cmp(&wrap_angle(r.theta - *b as f64 * dt).abs())
            });
            match (near(r.x, dx, g.i0, nx), near(r.y, dy, g.j0, ny)) {
                (Some(i), Some(j)) => {
                    hits += 1;
                    let idx = (i * ny + j) * nt + kn.unwrap();
                    assert_eq!(f.log_density_at(&r, false), f.log_density[idx] as f64, "{r:?}");
                    assert_eq!(f.log_density_at(&r, true), f.log_density_xy[i * ny + j] as f64, "{r:?}");
                }
                _ => {
                    assert_eq!(f.log_density_at(&r, false), f64::NEG_INFINITY, "{r:?}");
                    assert_eq!(f.log_density_at(&r, true), f64::NEG_INFINITY, "{r:?}");
                }
            }
            // Tent interpolation over every bin.
            let (cx, cy) = (r.x.clamp(x0, x1), r.y.clamp(y0, y1));
            let outside = (r.x - cx).hypot(r.y - cy);
            let (mut c3, mut c2) = (0.0, 0.0);
            for i in 0..nx {
                let wi = hat((cx - g.x_centre(i)) / dx);
                if wi == 0.0 {
                    continue;
                }
                for j in 0..ny {
                    let wj = hat((cy - g.y_centre(j)) / dy);
                    if wj == 0.0 {
                        continue;
                    }
                    c2 += wi * wj * f.cost_xy[i * ny + j] as f64;
                    for k in 0..nt {
                        let wk = hat(wrap_angle(r.theta - k as f64 * dt) / dt);
                        c3 += wi * wj * wk * f.cost[(i * ny + j) * nt + k] as f64;
                    }
                }
            }
            let (a, b) = (f.cost_at(&r, false), f.cost_at(&r, true));
            assert!((a - c3 - outside).abs() < 1e-9 * (1.0 + a), "{r:?}: {a} vs {}", c3 + outside);
            assert!((b - c2 - outside).abs() < 1e-9 * (1.0 + b), "{r:?}: {b} vs {}", c2 + outside);
        }
        assert!(hits > 1000 && hits < 2900, "{hits}");
    }

    #[test]
    fn cost_grows_with_the_distance_outside_the_workspace() {
        let chain = truss(2, 3);
        let h = enumerate(&chain, Spacing::default(), &EnumerateOptions::default()).unwrap();
        let f = TailField::new(&h, 3, "enumerate", 0.2);
        let frame = crate::ik::distance::end_frame(&chain, &[0, 3, 5]);
        let inside = f.cost_at(&frame, false);
        let far = f.cost_at(&Pose::new(frame.x + 2.0, frame.y, frame.theta), false);
        let farther = f.cost_at(&Pose::new(frame.x + 3.0, frame.y, frame.theta), false);
        assert!(inside < 0.1 && far > 1.5 && (farther - far - 1.0).abs() < 0.05, "{inside} {far} {farther}");
        assert!(f.log_density_at(&frame, false).is_finite() && f.log_density_at(&frame, true).is_finite());
        assert_eq!(f.log_density_at(&Pose::new(9.0, 9.0, 0.0), false), f64::NEG_INFINITY);
        let p = f.cost_at(&Pose::new(frame.x, frame.y + 2.0, 1.0), true);
        assert!(p > 1.5, "{p}");
    }
}
