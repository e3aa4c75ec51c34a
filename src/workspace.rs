//! The whole pipeline: a chain's workspace density by any method (paper §3: partition into
//! segments, a density per segment, convolve them).
//!
//! * [`Method::Enumerate`] — exact; [`Method::Sample`] — Monte Carlo;
//! * [`Method::Discrete`] — segments enumerated exactly on an R-times finer grid, powers and
//!   chains of histogram convolutions there, the result coarsened to the requested grid.
//!
//! [`choose`] picks a method for the user (the rule is in its docs).

use crate::convolution::{self, Kernel};
use crate::enumerate::{EnumerateOptions, chain_grid, enumerate};
use crate::error::Result;
use crate::grid::Spacing;
use crate::hermite::{
    Moments, RECOMMENDED_FIT_SPACING, Scale, Series, Sizes, Truncation, auto_scale, auto_scale_for, reduce,
};
use crate::histogram::Histogram;
use crate::manipulator::Chain;
use crate::progress::Progress;
use crate::sample::{SampleOptions, sample};
use crate::segment::{default_segment_length, segment_runs};
use std::time::Instant;

/// Chains up to this many configurations are enumerated by [`choose`] (2^30: about a second on
/// two cores, `BENCHMARKS-enumerate.md`).
pub const AUTO_ENUMERATE_LIMIT: f64 = 1_073_741_824.0;

/// How to compute a workspace.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Method {
    /// Exact enumeration.
    Enumerate,
    /// Monte Carlo with `samples` configurations from `seed`.
    Sample {
        /// Samples.
        samples: u64,
        /// Seed.
        seed: u64,
    },
    /// Hermite–Fourier series (paper §3.2): each `segment`-module segment fitted with `order`
    /// terms per axis at `scale` (from its exact frames, or from its exact histogram on
    /// [`RECOMMENDED_FIT_SPACING`]), powers and chains by the exact closed-form convolution,
    /// optionally reduced to `truncate` terms per axis after each convolution, bin averages on
    /// the grid.
    Hermite {
        /// Modules per segment (0: [`default_segment_length`]).
        segment: usize,
        /// Terms per axis N (x, y and θ).
        order: usize,
        /// Scale L of each segment's fit ([`Scale::Auto`] in a pipeline means
        /// [`Scale::AutoFor`] the chain's number of segments).
        scale: Scale,
        /// Reduce every convolution result to this many terms per axis.
        truncate: Option<usize>,
        /// How to reduce ([`Truncation::Project`] by default; the paper's is `Plain`).
        truncation: Truncation,
        /// Fit each segment to its exact frames (slow past N ≈ 20) instead of its fine histogram.
        exact_frames: bool,
    },
    /// Discrete histogram convolution of `segment`-module segments on an `refine`-times finer
    /// grid with the given splatting kernel.
    Discrete {
        /// Modules per segment (0: [`default_segment_length`]).
        segment: usize,
        /// Refinement factor R ≥ 1 in x and y.
        refine: usize,
        /// Refinement factor in θ (0: the same as `refine`). An odd factor nests the fine
        /// angle bins exactly in the coarse ones; even factors split straddling bins by a
        /// linear reconstruction, which suits smooth densities but not spiky ones.
        refine_theta: usize,
        /// Splatting kernel.
        kernel: Kernel,
    },
}

impl Method {
    /// Short name for reports and `density.json`.
    pub fn name(&self) -> &'static str {
        match self {
            Method::Enumerate => "enumerate",
            Method::Sample { .. } => "sample",
            Method::Discrete { .. } => "discrete",
            Method::Hermite { .. } => "hermite",
        }
    }

    /// The settings as JSON for `density.json`.
    pub fn settings(&self) -> serde_json::Value {
        match *self {
            Method::Enumerate => serde_json::json!({}),
            Method::Sample { samples, seed } => serde_json::json!({ "samples": samples, "seed": seed }),
            Method::Discrete { segment, refine, refine_theta, kernel } => serde_json::json!({
                "segment": segment, "refine": refine, "refine_theta": theta_factor(refine, refine_theta),
                "kernel": kernel_name(kernel)
            }),
            Method::Hermite { segment, order, scale, truncate, truncation, exact_frames } => serde_json::json!({
                "segment": segment, "order": order, "scale": scale_json(scale), "truncate": truncate,
                "truncation": format!("{truncation:?}").to_lowercase(),
                "fit": if exact_frames { "frames" } else { "fine-histogram" },
            }),
        }
    }

    /// One line describing the method and its settings.
    pub fn describe(&self) -> String {
        match *self {
            Method::Enumerate => "exact enumeration".into(),
            Method::Sample { samples, seed } => format!("Monte Carlo, {samples} samples, seed {seed}"),
            Method::Discrete { segment, refine, refine_theta, kernel } => {
                let rt = theta_factor(refine, refine_theta);
                format!(
                    "discrete convolution, {segment}-module segments, refine R = {refine}{}, {} kernel",
                    if rt == refine { String::new() } else { format!(" (θ: {rt})") },
                    kernel_name(kernel)
                )
            }
            Method::Hermite { segment, order, scale, truncate, truncation, exact_frames } => format!(
                "Hermite–Fourier series, {segment}-module segments, N = {order}, L = {}{}, fit to {}",
                scale_text(scale),
                truncate.map(|t| format!(", reduced to {t} ({truncation:?})")).unwrap_or_default(),
                if exact_frames { "exact frames" } else { "the fine exact histogram" }
            ),
        }
    }
}

fn scale_json(s: Scale) -> serde_json::Value {
    match s {
        Scale::Fixed(l) => serde_json::json!(l),
        Scale::Auto => serde_json::json!("auto"),
        Scale::AutoFor { factors } => serde_json::json!(format!("auto-for-{factors}")),
    }
}

/// A scale as text for reports.
pub fn scale_text(s: Scale) -> String {
    match s {
        Scale::Fixed(l) => format!("{l}"),
        Scale::Auto => "auto".into(),
        Scale::AutoFor { factors } => format!("auto for {factors} factors"),
    }
}

/// The scale of a fit of `chain` with `sizes`: the fixed one, [`auto_scale`] of the chain's
/// exact second moment `E[x² + y²]` ([`Chain::moments`]), or [`auto_scale_for`] a product of
/// `factors` copies.
pub fn resolve_scale(chain: &Chain, sizes: Sizes, scale: Scale) -> f64 {
    match scale {
        Scale::Fixed(l) => l,
        Scale::Auto => auto_scale(chain.moments().second, sizes),
        Scale::AutoFor { factors } => auto_scale_for(&chain.moments(), factors, sizes),
    }
}

/// The Hermite–Fourier fit of `segment` used by the pipeline: to its exact frames, or by
/// bin-centre quadrature to its exact histogram on [`RECOMMENDED_FIT_SPACING`] (about 100× faster
/// at N = 60, within 0.3–0.5% of the frame fit in coefficients; `ACCURACY-hermite.md`).
pub fn fit_segment(segment: &Chain, sizes: Sizes, scale: Scale, exact_frames: bool, limits: &Limits) -> Result<Series> {
    if exact_frames {
        return fit_chain(segment, sizes, scale, limits);
    }
    let l = resolve_scale(segment, sizes, scale);
    let eopts = EnumerateOptions {
        max_configurations: limits.max_configurations,
        memory_limit: limits.memory_limit,
        progress: limits.progress,
    };
    let h = enumerate(segment, RECOMMENDED_FIT_SPACING, &eopts)?;
    Series::fit_histogram(&h, sizes, Scale::Fixed(l))
}

/// `s^b` by binary powers (≤ 2·log2 b convolutions), each product reduced to `cut` terms (when
/// given) with `how`, using the exact moments of that partial product for the projection scale.
pub fn power_reduced(s: &Series, m: &Moments, b: u64, cut: Option<Sizes>, how: Truncation) -> Result<Series> {
    if b == 0 {
        return Err(crate::Error::invalid("Hermite power", "times", "must be at least 1, got 0"));
    }
    let product = |x: &(Series, Moments), y: &(Series, Moments)| {
        let mut c = crate::hermite::convolve(&x.0, &y.0).normalized();
        let mm = x.1.compose(&y.1);
        if let Some(sizes) = cut {
            c = reduce(&c, sizes, how, &mm);
        }
        (c, mm)
    };
    let mut base = (s.clone(), *m);
    let mut acc: Option<(Series, Moments)> = None;
    let mut e = b;
    loop {
        if e & 1 == 1 {
            acc = Some(match &acc {
                None => base.clone(),
                Some(a) => product(a, &base),
            });
        }
        e >>= 1;
        if e == 0 {
            break;
        }
        base = product(&base, &base);
    }
    Ok(acc.expect("b ≥ 1").0)
}

/// The exact Hermite–Fourier fit of every end frame of `chain` (no binning), chunk by chunk.
///
/// # Errors
/// Too many configurations to enumerate; a bad scale or sizes.
pub fn fit_chain(chain: &Chain, sizes: Sizes, scale: Scale, limits: &Limits) -> Result<Series> {
    crate::enumerate::check_enumerable(chain, limits.max_configurations)?;
    let l = resolve_scale(chain, sizes, scale);
    let mut total: Option<Series> = None;
    let mut err = None;
    crate::enumerate::for_each_frame_chunk(chain, 1 << 21, limits.progress, |frames| {
        if err.is_some() {
            return;
        }
        match Series::fit_frames(frames, sizes, Scale::Fixed(l)) {
            Ok(s) => match &mut total {
                None => total = Some(s),
                Some(t) => {
                    *t.a_mut() += s.a();
                    *t.b_mut() += s.b();
                }
            },
            Err(e) => err = Some(e),
        }
    });
    if let Some(e) = err {
        return Err(e);
    }
    Ok(total.expect("a chain has at least one frame"))
}

/// The θ refinement in force: `refine_theta`, or `refine` when it is 0.
pub fn theta_factor(refine: usize, refine_theta: usize) -> usize {
    if refine_theta == 0 { refine } else { refine_theta }
}

/// The kernel's name on the command line.
pub fn kernel_name(k: Kernel) -> &'static str {
    match k {
        Kernel::Bilinear => "bilinear",
        Kernel::MomentCorrected => "moment-corrected",
    }
}

/// The method [`workspace`] uses when the user names none:
/// 1. exact enumeration when the chain has at most [`AUTO_ENUMERATE_LIMIT`] configurations;
/// 2. otherwise discrete convolution with the moment-corrected kernel, which the comparison on
///    the paper's manipulator (`docs/compare-paper.md`) shows most accurate per second: R = 2
///    in x and y with R = 3 in θ (0.08% relative L1 of the xy-marginal, 0.34% in 3-D, about a
///    second) when the chain needs at most two convolutions, R = 1 (0.28%, 0.05 s a
///    convolution) otherwise.
pub fn choose(chain: &Chain) -> Method {
    if chain.configurations().as_f64() <= AUTO_ENUMERATE_LIMIT {
        return Method::Enumerate;
    }
    let segment = default_segment_length(chain);
    let runs = segment_runs(chain, segment);
    let convolutions = runs.iter().map(|r| power_steps(r.count)).sum::<usize>() + runs.len() - 1;
    let (refine, refine_theta) = if convolutions <= 2 { (2, 3) } else { (1, 1) };
    Method::Discrete { segment, refine, refine_theta, kernel: Kernel::MomentCorrected }
}

/// Convolutions used by binary powering to the power `b`.
pub fn power_steps(b: usize) -> usize {
    if b <= 1 { 0 } else { (usize::BITS - 1 - b.leading_zeros()) as usize + b.count_ones() as usize - 1 }
}

/// Limits and feedback for [`workspace`].
#[derive(Debug, Clone, Copy)]
pub struct Limits<'a> {
    /// Enumeration refuses chains (or segments) with more configurations.
    pub max_configurations: f64,
    /// Memory limit in bytes for any grid-sized work.
    pub memory_limit: u64,
    /// Progress of the current phase.
    pub progress: Option<&'a Progress>,
}

impl Default for Limits<'_> {
    fn default() -> Self {
        Limits {
            max_configurations: crate::enumerate::DEFAULT_MAX_CONFIGURATIONS,
            memory_limit: crate::grid::DEFAULT_MEMORY_LIMIT,
            progress: None,
        }
    }
}

/// A computed workspace.
#[derive(Debug, Clone)]
pub struct Workspace {
    /// The density on a grid of the requested spacing.
    pub histogram: Histogram,
    /// The method, with defaults resolved (e.g. the segment length).
    pub method: Method,
    /// Wall-clock seconds.
    pub seconds: f64,
    /// Convolutions performed.
    pub convolutions: usize,
    /// Expected relative L1 noise (3-D, xy) for Monte Carlo.
    pub noise: Option<(f64, f64)>,
}

/// Computes the workspace of `chain` on grids of `spacing` by `method`.
///
/// # Errors
/// Whatever the method's steps return: too many configurations to enumerate (a segment, for
/// the convolution methods), memory limits, mismatched grids.
pub fn workspace(chain: &Chain, spacing: Spacing, method: Method, limits: &Limits) -> Result<Workspace> {
    let start = Instant::now();
    let eopts = EnumerateOptions {
        max_configurations: limits.max_configurations,
        memory_limit: limits.memory_limit,
        progress: limits.progress,
    };
    let (histogram, method, convolutions, noise) = match method {
        Method::Enumerate => (enumerate(chain, spacing, &eopts)?, method, 0, None),
        Method::Sample { samples, seed } => {
            let s = sample(
                chain,
                spacing,
                &SampleOptions { samples, seed, memory_limit: limits.memory_limit, progress: limits.progress },
            )?;
            (s.histogram, method, 0, Some((s.noise_l1, s.noise_l1_xy)))
        }
        Method::Discrete { segment, refine, refine_theta, kernel } => {
            let segment = if segment == 0 { default_segment_length(chain) } else { segment };
            if refine == 0 {
                return Err(crate::Error::invalid("discrete convolution", "refine", "must be at least 1, got 0"));
            }
            let rt = theta_factor(refine, refine_theta);
            let fine = Spacing { angles: spacing.angles * rt, ..spacing.refined(refine) };
            let copts = convolution::Options { kernel, memory_limit: limits.memory_limit, threads: 0 };
            let mut parts = Vec::new();
            let mut convolutions = 0;
            for run in segment_runs(chain, segment) {
                let h = enumerate(&run.segment, fine, &eopts)?;
                convolutions += power_steps(run.count);
                parts.push(convolution::power(&h, run.count, &copts)?);
            }
            convolutions += parts.len() - 1;
            let fine_result = convolution::chain(&parts, &copts)?;
            let mut h = if refine == 1 && rt == 1 {
                fine_result
            } else {
                convolution::coarsen_axes(&fine_result, refine, refine, rt)?
            };
            // Coarsening multiplies the fine spacing back; make it bit-identical to the request.
            h.grid.spacing = spacing;
            h.counts = None;
            (h, Method::Discrete { segment, refine, refine_theta: rt, kernel }, convolutions, None)
        }
        Method::Hermite { segment, order, scale, truncate, truncation, exact_frames } => {
            let segment = if segment == 0 { default_segment_length(chain) } else { segment };
            let sizes = Sizes::cube(order);
            sizes.validate("Hermite order")?;
            let cut = truncate.map(Sizes::cube);
            let runs = segment_runs(chain, segment);
            let factors: usize = runs.iter().map(|r| r.count).sum();
            let scale = if scale == Scale::Auto { Scale::AutoFor { factors: factors as u64 } } else { scale };
            let mut parts: Vec<(Series, Moments)> = Vec::new();
            let mut convolutions = 0;
            for run in &runs {
                let s = fit_segment(&run.segment, sizes, scale, exact_frames, limits)?;
                let m = run.segment.moments();
                convolutions += power_steps(run.count);
                parts.push((power_reduced(&s, &m, run.count as u64, cut, truncation)?, m.power(run.count as u64)));
            }
            let (mut series, mut moments) = parts[0].clone();
            for (s, m) in &parts[1..] {
                series = crate::hermite::convolve(&series, s).normalized();
                moments = moments.compose(m);
                if let Some(c) = cut {
                    series = reduce(&series, c, truncation, &moments);
                }
                convolutions += 1;
            }
            let grid = chain_grid(chain, spacing);
            grid.check_memory(2, limits.memory_limit, "Hermite bin averages")?;
            let m = Method::Hermite { segment, order, scale, truncate, truncation, exact_frames };
            (series.bin_averages(&grid), m, convolutions, None)
        }
    };
    let mut histogram = histogram;
    // Report on a grid holding at least the chain's exact extent (methods may spill beyond it).
    let target = chain_grid(chain, spacing).union(&histogram.grid);
    if target != histogram.grid {
        let values = histogram.values_on(&target, histogram.log_factor);
        histogram = Histogram {
            grid: target,
            values,
            log_factor: histogram.log_factor,
            counts: None, // exact counts belong to the grid they were made on
        };
    }
    Ok(Workspace { histogram, method, seconds: start.elapsed().as_secs_f64(), convolutions, noise })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::manipulator::{Module, linspace};

    fn truss_chain(states: usize, n: usize) -> Chain {
        let l = linspace(states, 0.15, 0.25);
        Chain::repeat(Module::truss("vgt", 0.2, &l, &l, &l, false).unwrap(), n)
    }

    #[test]
    fn odd_theta_refinement_helps_spiky_densities() {
        // A binary truss chain (8 modules, 2^24 frames): its density is spiky in θ. Splitting
        // straddling angle bins (even factor) is worse in 3-D than nesting them exactly (odd).
        let chain = truss_chain(2, 8);
        let spacing = Spacing::default();
        let exact = workspace(&chain, spacing, Method::Enumerate, &Limits::default()).unwrap().histogram;
        let err = |refine_theta| {
            let m = Method::Discrete { segment: 4, refine: 2, refine_theta, kernel: Kernel::Bilinear };
            let ws = workspace(&chain, spacing, m, &Limits::default()).unwrap();
            assert!((ws.histogram.mass() / exact.mass() - 1.0).abs() < 1e-12);
            ws.histogram.relative_l1(&exact)
        };
        let (even, odd) = (err(2), err(3));
        assert!(odd < even, "3-D error with θ refined 3×: {odd}, 2×: {even}");
    }

    #[test]
    fn power_steps_counts() {
        assert_eq!([1, 2, 3, 4, 5, 8, 1024].map(power_steps), [0, 1, 2, 2, 3, 3, 10]);
    }

    #[test]
    fn discrete_matches_enumeration_of_a_small_chain() {
        let chain = truss_chain(3, 4);
        let spacing = Spacing { dx: 0.05, dy: 0.05, angles: 36 };
        let exact = workspace(&chain, spacing, Method::Enumerate, &Limits::default()).unwrap();
        assert_eq!(exact.histogram.counts.as_ref().unwrap().sum(), 27u64.pow(4));
        let mut last = f64::INFINITY;
        for refine in [1, 3] {
            let m = Method::Discrete { segment: 2, refine, refine_theta: 0, kernel: Kernel::Bilinear };
            let d = workspace(&chain, spacing, m, &Limits::default()).unwrap();
            assert_eq!(d.convolutions, 1);
            assert!((d.histogram.mass() / exact.histogram.mass() - 1.0).abs() < 1e-12);
            let e = d.histogram.relative_l1_xy(&exact.histogram);
            assert!(e < last, "refinement must reduce the error: {e} after {last}");
            last = e;
        }
        assert!(last < 0.02, "{last}");
    }

    #[test]
    fn power_reduced_matches_hermite_power() {
        let chain = truss_chain(2, 2);
        let sizes = Sizes::cube(6);
        let s = fit_chain(&chain, sizes, Scale::Auto, &Limits::default()).unwrap();
        let m = chain.moments();
        for b in [1u64, 2, 3, 5] {
            let ours = power_reduced(&s, &m, b, None, Truncation::Project).unwrap();
            let theirs = crate::hermite::power(&s, b, None).unwrap();
            let g =
                crate::grid::Grid { spacing: Spacing { dx: 0.1, dy: 0.1, angles: 8 }, i0: -10, nx: 21, j0: -5, ny: 21 };
            let (a, c) = (ours.bin_averages(&g), theirs.bin_averages(&g));
            assert!(a.relative_l1(&c) < 1e-10, "b = {b}");
            assert!((ours.log_mass() - theirs.log_mass()).abs() < 1e-10);
        }
        // With a cut, every result has the cut sizes.
        let r = power_reduced(&s, &m, 4, Some(Sizes::cube(6)), Truncation::Project).unwrap();
        assert_eq!(r.sizes(), Sizes::cube(6));
    }

    #[test]
    fn choose_rule() {
        assert_eq!(choose(&truss_chain(4, 4)), Method::Enumerate);
        assert_eq!(
            choose(&truss_chain(4, 8)),
            Method::Discrete { segment: 4, refine: 2, refine_theta: 3, kernel: Kernel::MomentCorrected }
        );
        assert!(matches!(choose(&truss_chain(4, 32)), Method::Discrete { refine: 1, .. }));
    }
}
