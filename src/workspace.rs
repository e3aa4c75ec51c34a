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
use crate::hermite::{Scale, Series, Sizes, auto_scale};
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
    /// Hermite–Fourier series (paper §3.2): each `segment`-module segment fitted exactly from
    /// its frames with `order` terms per axis at `scale`, powers and chains by exact
    /// closed-form convolution, optionally truncated to `truncate` terms per axis after each
    /// convolution (the paper truncates to N), bin averages on the grid.
    Hermite {
        /// Modules per segment (0: [`default_segment_length`]).
        segment: usize,
        /// Terms per axis N (x, y and θ).
        order: usize,
        /// Scale L of each segment's fit.
        scale: Scale,
        /// Truncate to this many terms per axis after each convolution.
        truncate: Option<usize>,
    },
    /// Discrete histogram convolution of `segment`-module segments on an `refine`-times finer
    /// grid with the given splatting kernel.
    Discrete {
        /// Modules per segment (0: [`default_segment_length`]).
        segment: usize,
        /// Refinement factor R ≥ 1.
        refine: usize,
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
            Method::Discrete { segment, refine, kernel } => {
                serde_json::json!({ "segment": segment, "refine": refine, "kernel": kernel_name(kernel) })
            }
            Method::Hermite { segment, order, scale, truncate } => {
                serde_json::json!({ "segment": segment, "order": order, "scale": scale_json(scale), "truncate": truncate })
            }
        }
    }

    /// One line describing the method and its settings.
    pub fn describe(&self) -> String {
        match *self {
            Method::Enumerate => "exact enumeration".into(),
            Method::Sample { samples, seed } => format!("Monte Carlo, {samples} samples, seed {seed}"),
            Method::Discrete { segment, refine, kernel } => {
                format!(
                    "discrete convolution, {segment}-module segments, refine R = {refine}, {} kernel",
                    kernel_name(kernel)
                )
            }
            Method::Hermite { segment, order, scale, truncate } => format!(
                "Hermite–Fourier series, {segment}-module segments, N = {order}, L = {}{}",
                match scale {
                    Scale::Fixed(l) => format!("{l}"),
                    Scale::Auto => "auto".into(),
                },
                truncate.map(|t| format!(", truncated to {t}")).unwrap_or_default()
            ),
        }
    }
}

fn scale_json(s: Scale) -> serde_json::Value {
    match s {
        Scale::Fixed(l) => serde_json::json!(l),
        Scale::Auto => serde_json::json!("auto"),
    }
}

/// The scale of a fit of `chain` with `sizes`: the fixed one, or [`auto_scale`] of the chain's
/// exact second moment `E[x² + y²]` ([`Chain::moments`]).
pub fn resolve_scale(chain: &Chain, sizes: Sizes, scale: Scale) -> f64 {
    match scale {
        Scale::Fixed(l) => l,
        Scale::Auto => auto_scale(chain.moments().second, sizes),
    }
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
///    the paper's manipulator (`BENCHMARKS-discrete.md`) shows most accurate per second: R = 2
///    (0.10% relative L1 of the xy-marginal in about half a second a convolution) when the
///    chain needs at most two convolutions, R = 1 (0.28%, 0.05 s a convolution) otherwise.
pub fn choose(chain: &Chain) -> Method {
    if chain.configurations().as_f64() <= AUTO_ENUMERATE_LIMIT {
        return Method::Enumerate;
    }
    let segment = default_segment_length(chain);
    let convolutions: usize = segment_runs(chain, segment).iter().map(|r| power_steps(r.count)).sum::<usize>()
        + segment_runs(chain, segment).len()
        - 1;
    Method::Discrete { segment, refine: if convolutions <= 2 { 2 } else { 1 }, kernel: Kernel::MomentCorrected }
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
        Method::Discrete { segment, refine, kernel } => {
            let segment = if segment == 0 { default_segment_length(chain) } else { segment };
            if refine == 0 {
                return Err(crate::Error::invalid("discrete convolution", "refine", "must be at least 1, got 0"));
            }
            let fine = spacing.refined(refine);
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
            let mut h = if refine == 1 { fine_result } else { convolution::coarsen(&fine_result, refine)? };
            // Coarsening multiplies the fine spacing back; make it bit-identical to the request.
            h.grid.spacing = spacing;
            h.counts = None;
            (h, Method::Discrete { segment, refine, kernel }, convolutions, None)
        }
        Method::Hermite { segment, order, scale, truncate } => {
            let segment = if segment == 0 { default_segment_length(chain) } else { segment };
            let sizes = Sizes::cube(order);
            let cut = truncate.map(Sizes::cube);
            let mut parts = Vec::new();
            let mut convolutions = 0;
            for run in segment_runs(chain, segment) {
                let s = fit_chain(&run.segment, sizes, scale, limits)?;
                convolutions += power_steps(run.count);
                parts.push(crate::hermite::power(&s, run.count as u64, cut)?);
            }
            convolutions += parts.len() - 1;
            let series = crate::hermite::chain(&parts, cut)?;
            let grid = chain_grid(chain, spacing);
            grid.check_memory(2, limits.memory_limit, "Hermite bin averages")?;
            (series.bin_averages(&grid), Method::Hermite { segment, order, scale, truncate }, convolutions, None)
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
            counts: histogram.counts.take().filter(|_| false),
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
            let m = Method::Discrete { segment: 2, refine, kernel: Kernel::Bilinear };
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
    fn choose_rule() {
        assert_eq!(choose(&truss_chain(4, 4)), Method::Enumerate);
        assert_eq!(
            choose(&truss_chain(4, 8)),
            Method::Discrete { segment: 4, refine: 2, kernel: Kernel::MomentCorrected }
        );
        assert!(matches!(choose(&truss_chain(4, 32)), Method::Discrete { refine: 1, .. }));
    }
}
