//! The whole pipeline: a chain's workspace density by any method (paper §3: partition into
//! segments, a density per segment, convolve them).
//!
//! * [`Method::Enumerate`] — exact; [`Method::Sample`] — Monte Carlo;
//! * [`Method::Discrete`] — segments enumerated exactly on an R-times finer grid, powers and
//!   chains of histogram convolutions there, the result coarsened to the requested grid.
//!
//! [`choose`] picks a method for the user (the rule is in its docs).

use crate::convolution::{self, Kernel};
use crate::enumerate::{EnumerateOptions, enumerate};
use crate::error::Result;
use crate::error_estimate::ErrorEstimate;
use crate::grid::Spacing;
use crate::hermite::{Moments, Scale, Series, Sizes, Truncation, fit_segment, power_reduced};
use crate::histogram::Histogram;
use crate::manipulator::Chain;
use crate::progress::Progress;
use crate::sample::{SampleOptions, sample};
use crate::segment::{Run, default_segment_length, segment_runs};
use serde::Serialize;
use std::time::Instant;

pub use crate::powers::power_steps;

/// Chains up to this many configurations are enumerated by [`choose`] (2^30: about a second on
/// two cores, [the enumeration benchmark](../docs/BENCHMARKS-enumerate.md)).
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
    /// [`crate::hermite::RECOMMENDED_FIT_SPACING`]), powers and chains by the exact closed-form convolution,
    /// optionally reduced to `truncate` terms per axis after each convolution, bin averages on
    /// the grid.
    Hermite {
        /// Modules per segment (`None`: [`default_segment_length`]).
        segment: Option<usize>,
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
        /// Modules per segment (`None`: [`default_segment_length`]).
        segment: Option<usize>,
        /// Refinement factor R ≥ 1 in x and y.
        refine: usize,
        /// Refinement factor in θ (`None`: the same as `refine`). An odd factor nests the fine
        /// angle bins exactly in the coarse ones; even factors split straddling bins by a
        /// linear reconstruction, which suits smooth densities but not spiky ones.
        refine_theta: Option<usize>,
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

    /// The settings as JSON for `density.json` (see [`Settings`]).
    ///
    /// # Panics
    /// Never: the settings are plain data.
    pub fn settings(&self) -> serde_json::Value {
        serde_json::to_value(Settings::of(self)).expect("settings serialise")
    }

    /// One line describing the method and its settings.
    pub fn describe(&self) -> String {
        match *self {
            Method::Enumerate => "exact enumeration".into(),
            Method::Sample { samples, seed } => format!("Monte Carlo, {samples} samples, seed {seed}"),
            Method::Discrete { segment, refine, refine_theta, kernel } => {
                let rt = theta_factor(refine, refine_theta);
                format!(
                    "discrete convolution, {} segments, refine R = {refine}{}, {} kernel",
                    segment_text(segment),
                    if rt == refine { String::new() } else { format!(" (θ: {rt})") },
                    kernel_name(kernel)
                )
            }
            Method::Hermite { segment, order, scale, truncate, truncation, exact_frames } => format!(
                "Hermite–Fourier series, {} segments, N = {order}, L = {}{}, fit to {}",
                segment_text(segment),
                scale_text(scale),
                truncate.map(|t| format!(", reduced to {t} ({truncation:?})")).unwrap_or_default(),
                if exact_frames { "exact frames" } else { "the fine exact histogram" }
            ),
        }
    }
}

/// A segment length as text: `4-module`, or `default-length` before it is resolved.
fn segment_text(segment: Option<usize>) -> String {
    segment.map_or_else(|| "default-length".to_string(), |s| format!("{s}-module"))
}

/// A method's settings as recorded in `density.json` and `compare.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Settings {
    /// Exact enumeration: no settings (`{}`).
    Enumerate {},
    /// Monte Carlo.
    Sample {
        /// Samples.
        samples: u64,
        /// Seed.
        seed: u64,
    },
    /// Discrete convolution.
    Discrete {
        /// Modules per segment (`null` before it is resolved).
        segment: Option<usize>,
        /// Refinement in x and y.
        refine: usize,
        /// Refinement in θ in force.
        refine_theta: usize,
        /// Kernel name ([`kernel_name`]).
        kernel: &'static str,
    },
    /// Hermite–Fourier series.
    Hermite {
        /// Modules per segment (`null` before it is resolved).
        segment: Option<usize>,
        /// Terms per axis.
        order: usize,
        /// The scale: a length, `"auto"` or `"auto-for-B"`.
        scale: serde_json::Value,
        /// Terms per axis after each product, if reduced.
        truncate: Option<usize>,
        /// `plain` or `project`.
        truncation: String,
        /// `frames` or `fine-histogram`.
        fit: &'static str,
    },
}

impl Settings {
    /// The settings of `method`.
    pub fn of(method: &Method) -> Settings {
        match *method {
            Method::Enumerate => Settings::Enumerate {},
            Method::Sample { samples, seed } => Settings::Sample { samples, seed },
            Method::Discrete { segment, refine, refine_theta, kernel } => Settings::Discrete {
                segment,
                refine,
                refine_theta: theta_factor(refine, refine_theta),
                kernel: kernel_name(kernel),
            },
            Method::Hermite { segment, order, scale, truncate, truncation, exact_frames } => Settings::Hermite {
                segment,
                order,
                scale: match scale {
                    Scale::Fixed(l) => serde_json::json!(l),
                    Scale::Auto => "auto".into(),
                    Scale::AutoFor { factors } => format!("auto-for-{factors}").into(),
                },
                truncate,
                truncation: format!("{truncation:?}").to_lowercase(),
                fit: if exact_frames { "frames" } else { "fine-histogram" },
            },
        }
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

/// The θ refinement in force: `refine_theta`, or `refine` when it is `None`.
pub fn theta_factor(refine: usize, refine_theta: Option<usize>) -> usize {
    refine_theta.unwrap_or(refine)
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
///    the paper's manipulator ([compare-paper.md](../docs/compare-paper.md), where the measured
///    errors and times are) shows most accurate per second: R = 2 in x and y with R = 3 in θ
///    (about a second) when the chain needs at most two convolutions, R = 1 otherwise.
pub fn choose(chain: &Chain) -> Method {
    if chain.configurations().as_f64() <= AUTO_ENUMERATE_LIMIT {
        return Method::Enumerate;
    }
    let segment = default_segment_length(chain);
    let runs = segment_runs(chain, segment);
    let convolutions = runs.iter().map(|r| power_steps(r.count)).sum::<usize>() + runs.len() - 1;
    let (refine, refine_theta) = if convolutions <= 2 { (2, 3) } else { (1, 1) };
    Method::Discrete {
        segment: Some(segment),
        refine,
        refine_theta: Some(refine_theta),
        kernel: Kernel::MomentCorrected,
    }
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
    /// Estimate the result's error ([`Workspace::error_estimate`]; costs a cheap companion run
    /// for the convolution methods). Searches that only compare results switch it off.
    pub estimate_error: bool,
}

impl<'a> From<&Limits<'a>> for EnumerateOptions<'a> {
    fn from(l: &Limits<'a>) -> Self {
        EnumerateOptions {
            max_configurations: l.max_configurations,
            memory_limit: l.memory_limit,
            progress: l.progress,
        }
    }
}

impl Default for Limits<'_> {
    fn default() -> Self {
        Limits {
            max_configurations: crate::enumerate::DEFAULT_MAX_CONFIGURATIONS,
            memory_limit: crate::grid::DEFAULT_MEMORY_LIMIT,
            progress: None,
            estimate_error: true,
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
    /// Discrete convolution ran with exact angles ([`convolution::exact_angles`]: every
    /// segment and product had few distinct angles) rather than angle bins.
    pub exact_angles: bool,
    /// How wrong the density is estimated to be ([`crate::error_estimate`]); its seconds are
    /// included in `seconds`. `None` when [`Limits::estimate_error`] is off.
    pub error_estimate: Option<ErrorEstimate>,
}

impl Workspace {
    /// The method's settings for `density.json`, with `"angles": "exact" | "binned"` for
    /// discrete convolution.
    pub fn settings(&self) -> serde_json::Value {
        let mut s = self.method.settings();
        if let (Method::Discrete { .. }, Some(o)) = (self.method, s.as_object_mut()) {
            o.insert("angles".into(), (if self.exact_angles { "exact" } else { "binned" }).into());
        }
        s
    }
}

/// What one method computed: the density, the method with its defaults resolved, the
/// number of convolutions and (Monte Carlo) the expected noise.
pub(crate) struct Computed {
    pub(crate) histogram: Histogram,
    pub(crate) method: Method,
    pub(crate) convolutions: usize,
    pub(crate) noise: Option<(f64, f64)>,
    pub(crate) exact_angles: bool,
    /// The angle-binned discrete path's segment histograms and run counts (on its fine grid),
    /// kept for the error estimate's companion; empty otherwise.
    pub(crate) segments: Vec<(Histogram, usize)>,
}

/// Computes the workspace of `chain` on grids of `spacing` by `method`.
///
/// # Errors
/// Whatever the method's steps return: too many configurations to enumerate (a segment, for
/// the convolution methods), memory limits, mismatched grids.
pub fn workspace(chain: &Chain, spacing: Spacing, method: Method, limits: &Limits) -> Result<Workspace> {
    let start = Instant::now();
    let c = match method {
        Method::Enumerate => Computed {
            histogram: enumerate(chain, spacing, &limits.into())?,
            method,
            convolutions: 0,
            noise: None,
            exact_angles: false,
            segments: Vec::new(),
        },
        Method::Sample { samples, seed } => by_sampling(chain, spacing, samples, seed, limits)?,
        Method::Discrete { segment, refine, refine_theta, kernel } => {
            by_discrete_convolution(chain, spacing, segment, refine, refine_theta, kernel, limits)?
        }
        Method::Hermite { segment, order, scale, truncate, truncation, exact_frames } => {
            let settings = HermiteSettings { order, scale, truncate, truncation, exact_frames };
            by_hermite_series(chain, spacing, segment, settings, limits)?
        }
    };
    // A companion that cannot run (memory) leaves the result without an estimate rather than
    // failing it.
    let error_estimate = if limits.estimate_error {
        let estimate_start = Instant::now();
        crate::error_estimate::estimate(chain, spacing, &c, limits).ok().map(|mut e| {
            // Exact and Monte Carlo estimates cost nothing: their seconds stay exactly 0.
            if !matches!(c.method, Method::Enumerate | Method::Sample { .. }) {
                e.seconds = estimate_start.elapsed().as_secs_f64();
            }
            e
        })
    } else {
        None
    };
    let histogram = on_chain_grid(c.histogram, chain, spacing)?;
    Ok(Workspace {
        histogram,
        method: c.method,
        seconds: start.elapsed().as_secs_f64(),
        convolutions: c.convolutions,
        noise: c.noise,
        exact_angles: c.exact_angles,
        error_estimate,
    })
}

/// The histogram on a grid holding at least the chain's exact extent (methods may spill
/// beyond it, and must not lose what they spilled).
fn on_chain_grid(histogram: Histogram, chain: &Chain, spacing: Spacing) -> Result<Histogram> {
    let target = chain.grid(spacing)?.union(&histogram.grid)?;
    if target == histogram.grid {
        return Ok(histogram);
    }
    let values = histogram.values_on(&target, histogram.log_factor);
    Ok(Histogram {
        grid: target,
        values,
        log_factor: histogram.log_factor,
        counts: None, // exact counts belong to the grid they were made on
    })
}

/// [`Method::Sample`].
fn by_sampling(chain: &Chain, spacing: Spacing, samples: u64, seed: u64, limits: &Limits) -> Result<Computed> {
    let opts = SampleOptions { samples, seed, memory_limit: limits.memory_limit, progress: limits.progress };
    let s = sample(chain, spacing, &opts)?;
    Ok(Computed {
        histogram: s.histogram,
        method: Method::Sample { samples, seed },
        convolutions: 0,
        noise: Some((s.noise_l1, s.noise_l1_xy)),
        exact_angles: false,
        segments: Vec::new(),
    })
}

/// The segment runs of `chain` for a segment length (`None`: [`default_segment_length`]).
///
/// # Errors
/// [`crate::Error::InvalidValue`] for a zero length.
fn runs_of(chain: &Chain, segment: Option<usize>) -> Result<(usize, Vec<Run>)> {
    let segment = segment.unwrap_or_else(|| default_segment_length(chain));
    if segment == 0 {
        return Err(crate::Error::invalid("workspace", "segment", "must be at least 1 module, got 0"));
    }
    Ok((segment, segment_runs(chain, segment)))
}

/// [`Method::Discrete`]: segments enumerated on the refined grid, powers and a chain of
/// histogram convolutions there, the result coarsened to `spacing`.
pub(crate) fn by_discrete_convolution(
    chain: &Chain,
    spacing: Spacing,
    segment: Option<usize>,
    refine: usize,
    refine_theta: Option<usize>,
    kernel: Kernel,
    limits: &Limits,
) -> Result<Computed> {
    if refine == 0 {
        return Err(crate::Error::invalid("discrete convolution", "refine", "must be at least 1, got 0"));
    }
    let (segment, runs) = runs_of(chain, segment)?;
    let rt = theta_factor(refine, refine_theta);
    let fine = Spacing { angles: spacing.angles * rt, ..spacing.refined(refine) };
    let copts = convolution::Options { kernel, memory_limit: limits.memory_limit, threads: 0 };
    let method = Method::Discrete { segment: Some(segment), refine, refine_theta: Some(rt), kernel };
    // Segments with few distinct angles (binary manipulators): exact angles, binned once.
    let seg_runs: Vec<_> = runs.iter().map(|r| (r.segment.clone(), r.count)).collect();
    for (seg, _) in &seg_runs {
        crate::enumerate::check_enumerable(seg, limits.max_configurations)?;
    }
    convolution::sanity::check_segments(seg_runs.iter().map(|(seg, _)| seg), spacing.refined(refine))?;
    let cap = convolution::exact_angles::angle_cap(spacing.angles * rt);
    let fine_xy = Spacing { angles: 1, ..spacing.refined(refine) };
    if let Some((fine_result, convolutions)) =
        convolution::exact_angles::runs_exact_angles(&seg_runs, fine_xy, spacing.angles, cap, &copts)?
    {
        convolution::sanity::check_result(&fine_result, &chain.moments(), convolutions)?;
        let mut h = if refine == 1 { fine_result } else { convolution::coarsen_axes(&fine_result, refine, refine, 1)? };
        h.grid.spacing = spacing;
        h.counts = None;
        return Ok(Computed {
            histogram: h,
            method,
            convolutions,
            noise: None,
            exact_angles: true,
            segments: Vec::new(),
        });
    }
    let mut parts = Vec::new();
    let mut convolutions = 0;
    for run in runs {
        let h = crate::enumerate::enumerate_normalised(&run.segment, fine, &limits.into())?;
        convolutions += power_steps(run.count);
        parts.push((h, run.count));
    }
    convolutions += parts.len() - 1;
    // An odd θ factor is coarsened during the last convolution (r times cheaper).
    let (fine_result, rt_left) = if rt % 2 == 1 {
        (convolution::runs_coarsened(&parts, rt, &copts)?, 1)
    } else {
        let powers = parts.iter().map(|(h, c)| convolution::power(h, *c, &copts)).collect::<Result<Vec<_>>>()?;
        (convolution::chain(&powers, &copts)?, rt)
    };
    convolution::sanity::check_result(&fine_result, &chain.moments(), convolutions)?;
    let mut h = if refine == 1 && rt_left == 1 {
        fine_result
    } else {
        convolution::coarsen_axes(&fine_result, refine, refine, rt_left)?
    };
    // Coarsening multiplies the fine spacing back; make it bit-identical to the request.
    h.grid.spacing = spacing;
    h.counts = None;
    Ok(Computed { histogram: h, method, convolutions, noise: None, exact_angles: false, segments: parts })
}

/// The series settings of [`Method::Hermite`].
#[derive(Debug, Clone, Copy)]
pub(crate) struct HermiteSettings {
    order: usize,
    scale: Scale,
    truncate: Option<usize>,
    truncation: Truncation,
    exact_frames: bool,
}

/// [`Method::Hermite`]: every segment run fitted and powered ([`power_reduced`]), the runs
/// chained base first, bin averages on the chain's grid.
pub(crate) fn by_hermite_series(
    chain: &Chain,
    spacing: Spacing,
    segment: Option<usize>,
    h: HermiteSettings,
    limits: &Limits,
) -> Result<Computed> {
    let (segment, runs) = runs_of(chain, segment)?;
    let sizes = Sizes::cube(h.order);
    sizes.validate("Hermite order")?;
    let cut = h.truncate.map(Sizes::cube);
    let counts: Vec<u64> = runs.iter().map(|r| r.count as u64).collect();
    crate::hermite::budget::check_chain(sizes, &counts, cut, limits.memory_limit)?;
    let factors: usize = runs.iter().map(|r| r.count).sum();
    let scale = if h.scale == Scale::Auto { Scale::AutoFor { factors: factors as u64 } } else { h.scale };
    let mut parts: Vec<(Series, Moments)> = Vec::new();
    let mut convolutions = 0;
    for run in &runs {
        let s = fit_segment(&run.segment, sizes, scale, h.exact_frames, &limits.into())?;
        let m = run.segment.moments();
        convolutions += power_steps(run.count);
        parts.push((power_reduced(&s, &m, run.count as u64, cut, h.truncation)?, m.power(run.count as u64)));
    }
    let mut acc = parts[0].clone();
    for part in &parts[1..] {
        acc = crate::hermite::reduced_product(&acc, part, cut, h.truncation);
        convolutions += 1;
    }
    let grid = chain.grid(spacing)?;
    grid.check_memory(2, limits.memory_limit, "Hermite bin averages")?;
    let method = Method::Hermite {
        segment: Some(segment),
        order: h.order,
        scale,
        truncate: h.truncate,
        truncation: h.truncation,
        exact_frames: h.exact_frames,
    };
    Ok(Computed {
        histogram: acc.0.bin_averages(&grid),
        method,
        convolutions,
        noise: None,
        exact_angles: false,
        segments: Vec::new(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::manipulator::{Module, linspace};
    use std::sync::Arc;

    fn truss_chain(states: usize, n: usize) -> Chain {
        let l = linspace(states, 0.15, 0.25);
        Chain::repeat(Module::truss("vgt", 0.2, &l, &l, &l, false).unwrap(), n)
    }

    /// The names and one-line descriptions reports and `density.json` show, in full (the CLI
    /// tests read them, but cargo-mutants' lib-only run of this file replaced them with "" and
    /// "xyzzy" unseen, docs/mutants.md).
    #[test]
    fn methods_name_and_describe_themselves() {
        let d = |segment, refine, refine_theta, kernel| Method::Discrete { segment, refine, refine_theta, kernel };
        assert_eq!(Method::Enumerate.name(), "enumerate");
        assert_eq!(Method::Enumerate.describe(), "exact enumeration");
        let mc = Method::Sample { samples: 1000, seed: 7 };
        assert_eq!((mc.name(), mc.describe().as_str()), ("sample", "Monte Carlo, 1000 samples, seed 7"));
        let m = d(Some(4), 2, Some(3), Kernel::MomentCorrected);
        assert_eq!(m.name(), "discrete");
        assert_eq!(
            m.describe(),
            "discrete convolution, 4-module segments, refine R = 2 (θ: 3), moment-corrected kernel"
        );
        assert_eq!(
            d(None, 1, None, Kernel::Bilinear).describe(),
            "discrete convolution, default-length segments, refine R = 1, bilinear kernel"
        );
        let h = Method::Hermite {
            segment: Some(4),
            order: 40,
            scale: Scale::Fixed(0.25),
            truncate: Some(20),
            truncation: Truncation::Plain,
            exact_frames: true,
        };
        assert_eq!(h.name(), "hermite");
        assert_eq!(
            h.describe(),
            "Hermite–Fourier series, 4-module segments, N = 40, L = 0.25, reduced to 20 (Plain), fit to exact frames"
        );
        assert_eq!(scale_text(Scale::Auto), "auto");
        assert_eq!(scale_text(Scale::AutoFor { factors: 2 }), "auto for 2 factors");
    }

    #[test]
    fn odd_theta_refinement_helps_spiky_densities() {
        // A binary truss chain (8 modules, 2^24 frames): its density is spiky in θ. Splitting
        // straddling angle bins (even factor) is worse in 3-D than nesting them exactly (odd).
        let chain = truss_chain(2, 8);
        let spacing = Spacing::default();
        let exact = workspace(&chain, spacing, Method::Enumerate, &Limits::default()).unwrap().histogram;
        // The histogram path (angle bins), as the pipeline runs it.
        let copts = convolution::Options { kernel: Kernel::Bilinear, ..Default::default() };
        let err = |refine_theta: usize| {
            let fine = Spacing { angles: spacing.angles * refine_theta, ..spacing.refined(2) };
            let seg = enumerate(&chain.slice(0..4), fine, &(&Limits::default()).into()).unwrap();
            let h = convolution::power(&seg, 2, &copts).unwrap();
            let h = convolution::coarsen_axes(&h, 2, 2, refine_theta).unwrap();
            assert!((h.mass() / exact.mass() - 1.0).abs() < 1e-12);
            h.relative_l1(&exact)
        };
        let (even, odd) = (err(2), err(3));
        // The pipeline keeps this chain's few angles exact, which beats both.
        let m = Method::Discrete { segment: Some(4), refine: 2, refine_theta: Some(3), kernel: Kernel::Bilinear };
        let ws = workspace(&chain, spacing, m, &Limits::default()).unwrap();
        assert!(ws.exact_angles);
        assert_eq!(ws.settings()["angles"], "exact");
        let e = ws.histogram.relative_l1(&exact);
        assert!(e < 0.5 * odd, "exact angles: {e}, angle bins: {odd}");
        assert!(odd < even, "3-D error with θ refined 3×: {odd}, 2×: {even}");
    }

    #[test]
    fn discrete_matches_enumeration_of_a_small_chain() {
        let chain = truss_chain(3, 4);
        let spacing = Spacing { dx: 0.05, dy: 0.05, angles: 36 };
        let exact = workspace(&chain, spacing, Method::Enumerate, &Limits::default()).unwrap();
        assert_eq!(exact.histogram.counts.as_ref().unwrap().sum(), 27u64.pow(4));
        let mut last = f64::INFINITY;
        for refine in [1, 3] {
            let m = Method::Discrete { segment: Some(2), refine, refine_theta: None, kernel: Kernel::Bilinear };
            let d = workspace(&chain, spacing, m, &Limits::default()).unwrap();
            assert_eq!(d.convolutions, 1);
            assert!((d.histogram.mass() / exact.histogram.mass() - 1.0).abs() < 1e-12);
            let e = d.histogram.relative_l1_xy(&exact.histogram);
            assert!(e < last, "refinement must reduce the error: {e} after {last}");
            last = e;
        }
        assert!(last < 0.02, "{last}");
    }

    /// The angle-binned discrete path for every refinement R ∈ {1, 2} and θ factor r ∈ {1, 2, 3}
    /// against its twin: the segment enumerated on the grid refined R times in x and y and `r`
    /// times in θ, squared with [`convolution::power`], coarsened back with
    /// [`convolution::coarsen_axes`]: for an odd `r` in θ first (what the pipeline's coarsening
    /// during the last convolution gives, to round-off), then in x and y; for an even `r` all
    /// at once. The order matters where the even split's clamp binds (0.48% here at R = 2,
    /// r = 3). cargo-mutants: the θ factor dropped from the fine grid, odd and even factors
    /// swapped, the coarsening skipped, passed every earlier test (docs/mutants.md).
    #[test]
    fn binned_discrete_path_refines_and_coarsens_as_documented() {
        // Segments of two links of 25 angles at incommensurate spacings: 625 distinct angles,
        // more than the exact-angle path takes at any r here (4 · 36 · 3 = 432).
        let a = Arc::new(Module::revolute("a", 0.1, &linspace(25, -1.0, 1.0)).unwrap());
        let b = Arc::new(Module::revolute("b", 0.12, &linspace(25, -0.5, 0.5 * 2f64.sqrt())).unwrap());
        let chain = Chain::new(vec![a.clone(), b.clone(), a, b]);
        let spacing = Spacing { dx: 0.05, dy: 0.05, angles: 36 };
        let limits = Limits { estimate_error: false, ..Limits::default() };
        let copts = convolution::Options { kernel: Kernel::MomentCorrected, ..Default::default() };
        for (refine, rt) in [(1, 1), (1, 2), (1, 3), (2, 1), (2, 2), (2, 3)] {
            let m =
                Method::Discrete { segment: Some(2), refine, refine_theta: Some(rt), kernel: Kernel::MomentCorrected };
            let ws = workspace(&chain, spacing, m, &limits).unwrap();
            assert!(!ws.exact_angles, "R = {refine}, r = {rt}: the segments have too many angles for the exact path");
            assert_eq!(ws.method, m);
            assert_eq!(ws.convolutions, 1);
            let fine = Spacing { angles: spacing.angles * rt, ..spacing.refined(refine) };
            let seg = enumerate(&chain.slice(0..2), fine, &(&limits).into()).unwrap();
            let twin = convolution::power(&seg, 2, &copts).unwrap();
            let twin = if rt % 2 == 1 {
                let theta = convolution::coarsen_axes(&twin, 1, 1, rt).unwrap();
                convolution::coarsen_axes(&theta, refine, refine, 1).unwrap()
            } else {
                convolution::coarsen_axes(&twin, refine, refine, rt).unwrap()
            };
            let h = &ws.histogram;
            assert_eq!(h.values.shape(), twin.values.shape(), "R = {refine}, r = {rt}");
            assert_eq!(h.values.shape()[2], spacing.angles);
            assert_eq!((h.grid.i0, h.grid.j0, h.grid.spacing), (twin.grid.i0, twin.grid.j0, spacing));
            let e = h.relative_l1(&twin);
            assert!(e < 1e-12, "R = {refine}, r = {rt}: {e:e} from the twin");
        }
    }

    /// The exact-angle path is taken while a factor has at most `4 · Nθ · r` distinct angles
    /// ([`convolution::exact_angles::angle_cap`] of the fine angle count), binned beyond.
    #[test]
    fn exact_angle_path_is_capped_by_the_refined_angle_count() {
        let spacing = Spacing { dx: 0.05, dy: 0.05, angles: 36 };
        let limits = Limits { estimate_error: false, ..Limits::default() };
        let m = Method::Discrete { segment: Some(1), refine: 1, refine_theta: Some(3), kernel: Kernel::Bilinear };
        for (states, exact) in [(4 * 36 * 3, true), (4 * 36 * 3 + 1, false)] {
            let link = Module::revolute("r", 0.1, &linspace(states, -3.0, 3.0)).unwrap();
            let ws = workspace(&Chain::repeat(link, 2), spacing, m, &limits).unwrap();
            assert_eq!(ws.exact_angles, exact, "{states} angles");
            assert_eq!(ws.convolutions, 1);
        }
    }

    /// `choose` counts the convolutions as the pipeline does (powers, plus one between runs):
    /// three identical segments take two, the most for the refined default.
    #[test]
    fn choose_counts_convolutions_like_the_pipeline() {
        let chain = truss_chain(4, 12);
        let refined =
            Method::Discrete { segment: Some(4), refine: 2, refine_theta: Some(3), kernel: Kernel::MomentCorrected };
        assert_eq!(choose(&chain), refined);
        assert!(matches!(choose(&truss_chain(4, 20)), Method::Discrete { segment: Some(4), refine: 1, .. }));
    }

    /// The limits reach enumeration: a configuration limit one below the chain's refuses it.
    #[test]
    fn enumeration_obeys_the_limits() {
        let chain = truss_chain(3, 2);
        let at = |max_configurations| Limits { max_configurations, estimate_error: false, ..Limits::default() };
        assert!(workspace(&chain, Spacing::default(), Method::Enumerate, &at(729.0)).is_ok());
        let e = workspace(&chain, Spacing::default(), Method::Enumerate, &at(728.0)).unwrap_err();
        assert!(matches!(e, crate::Error::TooManyConfigurations { .. }), "{e}");
    }

    /// Exact and Monte Carlo error estimates cost nothing (their seconds stay exactly 0, as
    /// documented); a convolution method's companion run is timed.
    #[test]
    fn estimate_seconds_are_zero_only_for_exact_and_sampled_results() {
        let chain = truss_chain(3, 4);
        let spacing = Spacing { dx: 0.05, dy: 0.05, angles: 36 };
        let seconds = |m| workspace(&chain, spacing, m, &Limits::default()).unwrap().error_estimate.unwrap().seconds;
        assert_eq!(seconds(Method::Enumerate), 0.0);
        assert_eq!(seconds(Method::Sample { samples: 10_000, seed: 1 }), 0.0);
        let d = Method::Discrete { segment: Some(2), refine: 1, refine_theta: None, kernel: Kernel::Bilinear };
        assert!(seconds(d) > 0.0);
    }

    /// Hermite counts its convolutions as the discrete method does: the powers of every run,
    /// plus one product between runs (two runs of different segments here: 1 + 0 + 1).
    #[test]
    fn hermite_counts_convolutions_like_discrete() {
        let l = linspace(3, 0.15, 0.25);
        let truss = Arc::new(Module::truss("vgt", 0.2, &l, &l, &l, false).unwrap());
        let link = Arc::new(Module::revolute("r", 0.1, &linspace(8, -1.0, 1.0)).unwrap());
        let chain = Chain::new(vec![truss.clone(), truss.clone(), truss.clone(), truss, link.clone(), link]);
        let spacing = Spacing { dx: 0.05, dy: 0.05, angles: 36 };
        let limits = Limits { estimate_error: false, ..Limits::default() };
        let h = Method::Hermite {
            segment: Some(2),
            order: 8,
            scale: Scale::Auto,
            truncate: None,
            truncation: Truncation::Plain,
            exact_frames: false,
        };
        let d = Method::Discrete { segment: Some(2), refine: 1, refine_theta: None, kernel: Kernel::Bilinear };
        assert_eq!(workspace(&chain, spacing, h, &limits).unwrap().convolutions, 2);
        assert_eq!(workspace(&chain, spacing, d, &limits).unwrap().convolutions, 2);
    }

    #[test]
    fn choose_rule() {
        assert_eq!(choose(&truss_chain(4, 4)), Method::Enumerate);
        assert_eq!(
            choose(&truss_chain(4, 8)),
            Method::Discrete { segment: Some(4), refine: 2, refine_theta: Some(3), kernel: Kernel::MomentCorrected }
        );
        assert!(matches!(choose(&truss_chain(4, 32)), Method::Discrete { refine: 1, .. }));
    }
}
