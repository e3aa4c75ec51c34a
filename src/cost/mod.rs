//! The cost model: predicted seconds of a method on a chain, before any work, and the most
//! accurate setting predicted to fit a time budget ([`choose_within`]).
//!
//! ## How a prediction is made
//! Each method's work is counted in the units its kernels spend time on ([`Work`]):
//! enumerated frames, Monte Carlo samples, FFT butterflies (`n·log2 n` per 1-D transform),
//! complex multiply-adds of spectra, splatted points, touched bins and Hermite `N^4` blocks.
//! The counts come from the chain and the grid alone:
//! * grid and FFT sizes exactly as the convolution computes them
//!   ([`crate::convolution::output_grid`], 5-smooth FFT sizes);
//! * the occupied angle bins and non-empty bins of every factor of the pipeline (a segment
//!   or a product of segments) estimated from a few thousand random configurations of that
//!   factor binned on the fine grid, with the Chao1 estimate `D + f1(f1−1)/(2(f2+1))` for the
//!   bins no sample hit (`D` distinct bins seen, `f1` seen once, `f2` twice) — capped by the
//!   factor's configurations and its grid. Chao1 is a lower bound: on a 4-module paper
//!   segment it finds a third of the non-empty bins (the test says so); those feed only the
//!   splat term. The occupied angles, which set the transform count, come out within a few
//!   per cent;
//! * the transform pairs of the exact-angle path from its own dry run on angle sets.
//!
//! Seconds are `Σ count × seconds-per-unit` ([`Calibration`]). A convolution pipeline prices
//! its kernels' counted seconds times a fitted scale, plus its full-grid passes and fresh
//! arrays at fitted prices ([`PipelinePrices`]); the kernels divide over the threads at a
//! measured efficiency, the memory-bound part stays serial. Everything is measured, not
//! guessed: [`Calibration::measure`] times each kernel of this crate on a small problem and
//! fits each pipeline's prices to its measured times on reference problems, and
//! [`Calibration::MEASURED`] holds the values it printed on the development machine. How and
//! why, in words: [the cost model](../../docs/cost-model.md); predictions against measured times
//! on the committed examples: `docs/BENCHMARKS-cost.md`, from
//! `cargo test --release --test cost_model -- --ignored --nocapture`.
//!
//! ## The budgeted choice
//! [`choose_within`] walks a ladder of settings from the most accurate down — exact
//! enumeration, then discrete convolution with the moment-corrected kernel at refinements
//! `(R, Rθ)` = (4, 5), (4, 3), (2, 3), (2, 1), (1, 1) (even `R` only: an odd `R` puts fine bin
//! centres on the lattice of chains whose lengths are multiples of the spacing, which measured
//! worse than the even neighbour on `examples/mixed-chain.toml`) — and takes the first whose
//! predicted time fits. When none fits it takes the cheapest and says so.

mod calibrate;

use crate::convolution::{self, Kernel};
use crate::error::Result;
use crate::grid::{Grid, Spacing, angle_index, bin_index};
use crate::manipulator::Chain;
use crate::powers::binary_power;
use crate::se2::Frame;
use crate::segment::{default_segment_length, segment_runs};
use crate::workspace::{Method, theta_factor};
use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use std::collections::HashMap;
use std::sync::Arc;

/// Seconds per unit of work on one core (see the module docs for how they are measured).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Calibration {
    /// Exact enumeration, per end frame binned.
    pub frame: f64,
    /// Monte Carlo, per sample.
    pub sample: f64,
    /// One butterfly unit: a 1-D complex transform of length `n` costs `n·log2 n` units (a
    /// real one half that).
    pub fft: f64,
    /// One complex multiply-add of two spectra.
    pub mac: f64,
    /// One point splatted with the bilinear kernel.
    pub splat_bilinear: f64,
    /// One point splatted with the moment-corrected kernel.
    pub splat_moment: f64,
    /// One bin touched (filled, summed, coarsened).
    pub bin: f64,
    /// One f64 element of a freshly allocated array, first touched (the page faults that
    /// dominate on fine grids of 10^7–10^8 bins).
    pub alloc: f64,
    /// One `N^4` unit of a Hermite–Fourier convolution with `N` terms per axis.
    pub hermite: f64,
    /// The binned-angle convolution pipeline's prices, fitted to its measured times
    /// ([`PipelinePrices`]).
    pub binned: PipelinePrices,
    /// The same for the exact-angle path.
    pub exact: PipelinePrices,
    /// Measured over counted seconds of a Hermite pipeline.
    pub scale_hermite: f64,
    /// Parallel efficiency of the convolution pipelines' kernels: each thread past the first
    /// adds this fraction of one (their memory-bound passes stay serial, [`Work::seconds`]).
    pub efficiency: f64,
    /// The same for enumeration and sampling.
    pub efficiency_direct: f64,
}

impl Calibration {
    /// The values [`Calibration::measure`] printed on the development machine (2-core Xeon,
    /// every other process stopped), rounded to three figures; `docs/BENCHMARKS-cost.md`
    /// prints a fresh calibration beside them.
    pub const MEASURED: Calibration = Calibration {
        frame: 1.65e-9,
        sample: 1.25e-8,
        fft: 3.40e-10,
        mac: 9.25e-10,
        splat_bilinear: 7.92e-9,
        splat_moment: 1.98e-8,
        bin: 4.74e-10,
        alloc: 3.01e-9,
        binned: PipelinePrices { scale: 0.880, bin: 2.43e-10, alloc: 2.83e-9 },
        exact: PipelinePrices { scale: 1.23, bin: 0.0, alloc: 0.0 },
        hermite: 1.53e-8,
        scale_hermite: 2.27,
        efficiency: 1.0,
        efficiency_direct: 0.97,
    };

    /// Times each kernel on a small problem and fits each convolution pipeline's
    /// [`PipelinePrices`] to reference runs (about ten seconds in all, `cost/calibrate.rs`);
    /// returns seconds per unit on one core and the measured parallel efficiencies.
    pub fn measure() -> Calibration {
        calibrate::measure()
    }
}

/// How a convolution pipeline's counted work turns into seconds, fitted by
/// [`Calibration::measure`] to the measured times of reference problems: `scale × (the
/// kernels' counted seconds) + bin × bins + alloc × allocations`. The kernels (FFT,
/// multiply-adds, splats, frames) are timed alone and scale together; the full-grid passes and
/// first touches of fresh arrays are priced by the fit itself, because their cost on grids of
/// 10^7–10^8 bins (memory traffic, page faults) is not what a small timed loop shows.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct PipelinePrices {
    /// Multiplies the kernels' counted seconds.
    pub scale: f64,
    /// Seconds per bin of a full-grid pass.
    pub bin: f64,
    /// Seconds per element of a freshly allocated grid-sized array.
    pub alloc: f64,
}

/// Which pipeline a [`Work`] belongs to (which measured scale applies).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub enum Path {
    /// Enumeration or sampling: the unit costs alone.
    #[default]
    Direct,
    /// Discrete convolution with angle bins.
    Binned,
    /// Discrete convolution with exact angles.
    ExactAngles,
    /// Hermite–Fourier series.
    Hermite,
}

/// Work counted in the units of [`Calibration`].
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct Work {
    /// The pipeline.
    pub path: Path,
    /// Frames enumerated.
    pub frames: f64,
    /// Samples drawn.
    pub samples: f64,
    /// FFT butterfly units.
    pub fft: f64,
    /// Spectrum multiply-adds.
    pub macs: f64,
    /// Points splatted with the bilinear kernel.
    pub splats_bilinear: f64,
    /// Points splatted with the moment-corrected kernel.
    pub splats_moment: f64,
    /// Bins touched.
    pub bins: f64,
    /// Elements of freshly allocated arrays (f64 or u64), first touched.
    pub allocs: f64,
    /// Hermite `N^4` units.
    pub hermite: f64,
}

impl Work {
    /// Predicted seconds on `threads` cores.
    pub fn seconds(&self, cal: &Calibration, threads: usize) -> f64 {
        let t = threads.max(1) as f64;
        let e = if self.path == Path::Direct { cal.efficiency_direct } else { cal.efficiency };
        let (parallel, serial) = self.split_seconds(cal);
        parallel / (1.0 + (t - 1.0) * e) + serial
    }

    /// Predicted seconds on one core: [`Work::cpu_seconds`] for enumeration and sampling, the
    /// pipeline's [`PipelinePrices`] for convolutions, the measured scale for a Hermite series.
    pub fn one_core_seconds(&self, cal: &Calibration) -> f64 {
        let (parallel, serial) = self.split_seconds(cal);
        parallel + serial
    }

    /// One core's seconds split into the part more threads speed up and the part they do not:
    /// a convolution pipeline's full-grid passes and fresh arrays are memory-bound (and the
    /// kernel serialises a process's page faults), so they stay serial; everything else
    /// divides over the threads.
    pub(super) fn split_seconds(&self, cal: &Calibration) -> (f64, f64) {
        let priced =
            |p: &PipelinePrices| (self.kernel_seconds(cal) * p.scale, self.bins * p.bin + self.allocs * p.alloc);
        match self.path {
            Path::Direct => (self.cpu_seconds(cal), 0.0),
            Path::Binned => priced(&cal.binned),
            Path::ExactAngles => priced(&cal.exact),
            Path::Hermite => (self.cpu_seconds(cal) * cal.scale_hermite, 0.0),
        }
    }

    /// Counted seconds on one core at the unit costs: `Σ count × unit cost`.
    pub fn cpu_seconds(&self, cal: &Calibration) -> f64 {
        self.kernel_seconds(cal) + self.bins * cal.bin + self.allocs * cal.alloc
    }

    /// The counted seconds of the timed kernels alone (everything but bins and allocations).
    pub fn kernel_seconds(&self, cal: &Calibration) -> f64 {
        self.frames * cal.frame
            + self.samples * cal.sample
            + self.fft * cal.fft
            + self.macs * cal.mac
            + self.splats_bilinear * cal.splat_bilinear
            + self.splats_moment * cal.splat_moment
            + self.hermite * cal.hermite
    }

    fn add(&mut self, o: &Work) {
        if o.path != Path::Direct {
            self.path = o.path;
        }
        self.frames += o.frames;
        self.samples += o.samples;
        self.fft += o.fft;
        self.macs += o.macs;
        self.splats_bilinear += o.splats_bilinear;
        self.splats_moment += o.splats_moment;
        self.bins += o.bins;
        self.allocs += o.allocs;
        self.hermite += o.hermite;
    }

    fn splats(&mut self, kernel: Kernel, n: f64) {
        match kernel {
            Kernel::Bilinear => self.splats_bilinear += n,
            Kernel::MomentCorrected => self.splats_moment += n,
        }
    }
}

/// A method with its predicted work and seconds.
#[derive(Debug, Clone, PartialEq)]
pub struct Prediction {
    /// The method (defaults resolved: the segment length).
    pub method: Method,
    /// Counted work.
    pub work: Work,
    /// Predicted seconds, the error estimate's companion run included.
    pub seconds: f64,
    /// Of which the companion run of the error estimate ([`crate::error_estimate`]).
    pub companion_seconds: f64,
}

/// The outcome of [`choose_within`].
#[derive(Debug, Clone, PartialEq)]
pub struct Choice {
    /// The chosen method and its prediction.
    pub chosen: Prediction,
    /// Every candidate considered, most accurate first (those that could not run at all —
    /// e.g. enumeration past the configuration limit — are left out).
    pub candidates: Vec<Prediction>,
    /// Whether the chosen prediction fits the budget (false: nothing did; the cheapest was
    /// taken).
    pub fits: bool,
}

/// The thread count the library's parallel work uses (rayon's current pool): what predictions
/// for this process should assume.
pub fn default_threads() -> usize {
    rayon::current_num_threads()
}

/// Random configurations drawn per factor to estimate its occupancy.
const PROBE_SAMPLES: usize = 20_000;

/// The discrete-convolution settings [`choose_within`] tries, most accurate first.
pub const LADDER: [(usize, usize); 5] = [(4, 5), (4, 3), (2, 3), (2, 1), (1, 1)];

/// Predicts `method` on `chain` at `spacing` with `threads` threads.
///
/// # Errors
/// [`crate::Error::GridTooLarge`] when a grid of the pipeline would be too large (the method
/// would fail the same way); [`crate::Error::InvalidValue`] for a zero segment length or
/// refinement.
pub fn predict(
    chain: &Chain,
    spacing: Spacing,
    method: Method,
    threads: usize,
    cal: &Calibration,
) -> Result<Prediction> {
    let mut probes = Probes::default();
    predict_with(chain, spacing, method, threads, cal, &mut probes)
}

fn predict_with(
    chain: &Chain,
    spacing: Spacing,
    method: Method,
    threads: usize,
    cal: &Calibration,
    probes: &mut Probes,
) -> Result<Prediction> {
    let (method, work) = main_work(chain, spacing, method, probes)?;
    let main = work.seconds(cal, threads);
    // The error estimate's companion run (`crate::error_estimate`): discrete at R = 1, θ 1 for
    // a refined discrete result or a Hermite series; for R = 1 itself the refined run when the
    // segments are point-like, else a run on a grid 3 times coarser in x and y (about a ninth
    // of the transform work).
    let unrefined = |segment, kernel| Method::Discrete { segment, refine: 1, refine_theta: Some(1), kernel };
    let companion = match method {
        Method::Discrete { segment: Some(segment), refine: 1, refine_theta: Some(1), kernel } => {
            let refined = if point_like(chain, spacing, segment, probes)? {
                let (r, rt) = crate::error_estimate::REFINED_COMPANION;
                let c = Method::Discrete { segment: Some(segment), refine: r, refine_theta: Some(rt), kernel };
                Some(main_work(chain, spacing, c, probes)?.1.seconds(cal, threads))
            } else {
                None
            };
            match refined {
                Some(t) if crate::error_estimate::refined_affordable(main, t) => t,
                _ => main / 9.0,
            }
        }
        Method::Discrete { segment, kernel, .. } => {
            main_work(chain, spacing, unrefined(segment, kernel), probes)?.1.seconds(cal, threads)
        }
        Method::Hermite { segment, .. } => {
            main_work(chain, spacing, unrefined(segment, Kernel::MomentCorrected), probes)?.1.seconds(cal, threads)
        }
        _ => 0.0,
    };
    Ok(Prediction { method, seconds: main + companion, companion_seconds: companion, work })
}

/// Whether the error estimate would find `chain`'s segments of `segment` modules point-like at
/// R = 1 ([`crate::error_estimate::POINT_LIKE_FRAMES_PER_BIN`]): configurations over the
/// estimated non-empty bins of each segment on the result's grid (exact for segments of at
/// most the probe's sample count).
fn point_like(chain: &Chain, spacing: Spacing, segment: usize, probes: &mut Probes) -> Result<bool> {
    for r in segment_runs(chain, segment) {
        let grid = r.segment.grid(spacing)?;
        let o = probes.occupancy(&r.segment.modules, spacing, &grid, false);
        if r.segment.configurations().as_f64() / o.bins.max(1.0) < crate::error_estimate::POINT_LIKE_FRAMES_PER_BIN {
            return Ok(true);
        }
    }
    Ok(false)
}

/// Whether the error estimate's refined companion ([`crate::error_estimate::REFINED_COMPANION`])
/// of an R = 1 discrete run of `chain` is affordable ([`crate::error_estimate::refined_affordable`]):
/// both runs predicted, sharing one set of occupancy probes.
///
/// # Errors
/// As [`predict`].
pub fn refined_companion_fits(
    chain: &Chain,
    spacing: Spacing,
    segment: Option<usize>,
    kernel: Kernel,
    threads: usize,
    cal: &Calibration,
) -> Result<bool> {
    let mut probes = Probes::default();
    let (r, rt) = crate::error_estimate::REFINED_COMPANION;
    let mut seconds = |refine, refine_theta| -> Result<f64> {
        let m = Method::Discrete { segment, refine, refine_theta: Some(refine_theta), kernel };
        Ok(main_work(chain, spacing, m, &mut probes)?.1.seconds(cal, threads))
    };
    let main = seconds(1, 1)?;
    Ok(crate::error_estimate::refined_affordable(main, seconds(r, rt)?))
}

/// The method with its defaults resolved and its counted work, without the error estimate.
fn main_work(chain: &Chain, spacing: Spacing, method: Method, probes: &mut Probes) -> Result<(Method, Work)> {
    let grid = chain.grid(spacing)?;
    let mut work = Work { bins: 3.0 * grid.len() as f64, ..Work::default() };
    let method = match method {
        Method::Enumerate => {
            work.frames = chain.configurations().as_f64();
            method
        }
        Method::Sample { samples, .. } => {
            work.samples = samples as f64;
            method
        }
        Method::Discrete { segment, refine, refine_theta, kernel } => {
            let segment = resolve(chain, segment)?;
            if refine == 0 {
                return Err(crate::Error::invalid("discrete convolution", "refine", "must be at least 1, got 0"));
            }
            let rt = theta_factor(refine, refine_theta);
            work.add(&discrete_work(chain, spacing, segment, refine, rt, kernel, probes)?);
            Method::Discrete { segment: Some(segment), refine, refine_theta: Some(rt), kernel }
        }
        Method::Hermite { segment, order, .. } => {
            let segment = resolve(chain, segment)?;
            let runs = segment_runs(chain, segment);
            let convolutions: usize =
                runs.iter().map(|r| crate::powers::power_steps(r.count)).sum::<usize>() + runs.len() - 1;
            let n = order as f64;
            // Fit (from the fine histogram: its frames), plan, convolutions, bin averages.
            work.frames = runs.iter().map(|r| r.segment.configurations().as_f64()).sum();
            work.hermite = n.powi(4) * (convolutions as f64 + 2.0);
            work.path = Path::Hermite;
            work.bins += grid.len() as f64 * n;
            match method {
                Method::Hermite { scale, truncate, truncation, exact_frames, .. } => {
                    Method::Hermite { segment: Some(segment), order, scale, truncate, truncation, exact_frames }
                }
                _ => unreachable!("matched above"),
            }
        }
    };
    Ok((method, work))
}

fn resolve(chain: &Chain, segment: Option<usize>) -> Result<usize> {
    let s = segment.unwrap_or_else(|| default_segment_length(chain));
    if s == 0 {
        return Err(crate::Error::invalid("workspace", "segment", "must be at least 1 module, got 0"));
    }
    Ok(s)
}

/// The ladder for `chain` when the user names no method: enumeration (when the chain has at
/// most `max_configurations`), then [`discrete_ladder`] with the moment-corrected kernel.
pub fn candidates(chain: &Chain, max_configurations: f64) -> Vec<Method> {
    let mut out = Vec::new();
    if chain.configurations().as_f64() <= max_configurations {
        out.push(Method::Enumerate);
    }
    out.extend(discrete_ladder(chain, None, Kernel::MomentCorrected));
    out
}

/// Discrete convolution at the refinements of [`LADDER`], most accurate first; at each
/// refinement, segment lengths that need fewer convolutions come first (every convolution adds
/// discretisation error: on `examples/mixed-chain.toml` at R = 2, θ 3, two convolutions of
/// 3-module segments measured 1.03% xy, one of 5 modules 0.76%). `segment: Some(s)` fixes the
/// length.
pub fn discrete_ladder(chain: &Chain, segment: Option<usize>, kernel: Kernel) -> Vec<Method> {
    let lengths = match segment {
        Some(s) => vec![s],
        None => segment_lengths(chain),
    };
    LADDER
        .iter()
        .flat_map(|&(refine, rt)| {
            lengths.iter().map(move |&s| Method::Discrete { segment: Some(s), refine, refine_theta: Some(rt), kernel })
        })
        .collect()
}

/// Segment lengths worth trying, fewest convolutions first: for each number of convolutions
/// below the default length's, the shortest length reaching it whose segments each have at
/// most [`crate::segment::DEFAULT_SEGMENT_CONFIGURATIONS`] configurations; then the default.
pub fn segment_lengths(chain: &Chain) -> Vec<usize> {
    let default = default_segment_length(chain);
    let convolutions = |s: usize| {
        let runs = segment_runs(chain, s);
        runs.iter().map(|r| crate::powers::power_steps(r.count)).sum::<usize>() + runs.len() - 1
    };
    let fits = |s: usize| {
        segment_runs(chain, s)
            .iter()
            .all(|r| r.segment.configurations().as_f64() <= crate::segment::DEFAULT_SEGMENT_CONFIGURATIONS)
    };
    let base = convolutions(default);
    let mut best: std::collections::BTreeMap<usize, usize> = std::collections::BTreeMap::new();
    for s in default + 1..chain.len() {
        if !fits(s) {
            break;
        }
        let c = convolutions(s);
        if c < base {
            best.entry(c).or_insert(s);
        }
    }
    let mut out: Vec<usize> = best.into_values().collect();
    out.push(default);
    out
}

/// The first of `candidates` (most accurate first) predicted to finish within `budget`
/// seconds on `threads` threads; the cheapest when none does. Candidates whose pipeline
/// cannot be built (a grid too large) are skipped.
///
/// # Errors
/// [`crate::Error::InvalidValue`] for a budget that is not a positive number or no
/// candidates; the last candidate's error when none can be built at all.
///
/// # Panics
/// Never: the list of predictions is checked non-empty before the cheapest is taken.
///
/// ```
/// use wsdensity::cost::{Calibration, candidates, choose_within};
/// use wsdensity::spec::Spec;
/// let paper = Spec::paper();
/// let ladder = candidates(&paper.chain, 1e10);
/// let c = choose_within(&paper.chain, paper.spacing, &ladder, 1e6, 2, &Calibration::MEASURED).unwrap();
/// assert!(c.fits && c.chosen.method == c.candidates[0].method); // ample time: the most accurate
/// let c = choose_within(&paper.chain, paper.spacing, &ladder, 1e-6, 2, &Calibration::MEASURED).unwrap();
/// assert!(!c.fits); // nothing fits a microsecond: the cheapest, flagged
/// ```
pub fn choose_within(
    chain: &Chain,
    spacing: Spacing,
    candidates: &[Method],
    budget: f64,
    threads: usize,
    cal: &Calibration,
) -> Result<Choice> {
    if !(budget.is_finite() && budget > 0.0) {
        return Err(crate::Error::invalid(
            "workspace",
            "time budget",
            format!("must be a positive number of seconds, got {budget}"),
        ));
    }
    let mut probes = Probes::default();
    let mut preds = Vec::new();
    let mut last_err = None;
    for m in candidates {
        match predict_with(chain, spacing, *m, threads, cal, &mut probes) {
            Ok(p) => preds.push(p),
            Err(e) => last_err = Some(e),
        }
    }
    if preds.is_empty() {
        return Err(
            last_err.unwrap_or_else(|| crate::Error::invalid("workspace", "methods", "no candidate to choose from"))
        );
    }
    let fit = preds.iter().find(|p| p.seconds <= budget).cloned();
    let fits = fit.is_some();
    let chosen =
        fit.unwrap_or_else(|| preds.iter().min_by(|a, b| a.seconds.total_cmp(&b.seconds)).cloned().expect("non-empty"));
    Ok(Choice { chosen, candidates: preds, fits })
}

/// A factor of the pipeline: a chain of modules (a segment power or a product of runs).
type Factor = Vec<Arc<crate::manipulator::Module>>;

/// Occupancy estimates already made, by factor and fine spacing.
#[derive(Default)]
struct Probes {
    frames: HashMap<usize, Vec<Frame>>,
    occupancy: HashMap<(usize, u64, u64, usize), Occupancy>,
    /// Each factor's distinct end angles (`None`: too many), computed once for all spacings.
    angle_sets: HashMap<usize, Option<Vec<f64>>>,
}

/// Estimated non-empty bins and occupied angle bins of a factor on a fine grid.
#[derive(Debug, Clone, Copy)]
struct Occupancy {
    bins: f64,
    angles: f64,
}

impl Probes {
    /// `spread`: the factor is a convolution product, whose splats spread every frame's mass
    /// over the 3 × 3 bins around it (the estimate counts that neighbourhood).
    fn occupancy(&mut self, factor: &Factor, spacing: Spacing, grid: &Grid, spread: bool) -> Occupancy {
        let key_f = factor_key(factor);
        let key = (key_f, spacing.dx.to_bits(), spacing.dy.to_bits(), spacing.angles * 2 + spread as usize);
        if let Some(o) = self.occupancy.get(&key) {
            return *o;
        }
        let frames = self.frames.entry(key_f).or_insert_with(|| probe_frames(factor));
        let configurations: f64 = factor.iter().map(|m| m.len() as f64).product();
        // Counted by sorting, not hashing: the probes run on every prediction (a default
        // `workspace` predicts a dozen settings before it starts), and a SipHash map of the
        // probe frames' bins was most of that time.
        let mut keys: Vec<(i64, i64, usize)> = frames
            .iter()
            .map(|f| (bin_index(f.x, spacing.dx), bin_index(f.y, spacing.dy), angle_index(f.theta, spacing.angles)))
            .collect();
        keys.sort_unstable();
        let bins = run_lengths(&keys);
        let mut angle_keys: Vec<usize> = keys.iter().map(|k| k.2).collect();
        angle_keys.sort_unstable();
        let angle_counts = run_lengths(&angle_keys);
        let exhaustive = frames.len() as f64 >= configurations;
        let mut est_bins = chao1(bins.iter(), exhaustive, configurations.min(grid.len() as f64));
        if spread {
            let seen = bins.len() as f64;
            keys.dedup();
            let wide = dilated_count(&keys);
            est_bins = (est_bins / seen.max(1.0) * wide as f64).min(grid.len() as f64 * 2.0);
        }
        let set = self
            .angle_sets
            .entry(key_f)
            .or_insert_with(|| convolution::exact_angles::distinct_angles(&Chain::new(factor.clone()), 4096));
        let angles = occupied_angles(factor, set.as_deref(), spacing.angles)
            .unwrap_or_else(|| chao1(angle_counts.iter(), exhaustive, spacing.angles as f64));
        let o = Occupancy { bins: est_bins, angles };
        self.occupancy.insert(key, o);
        o
    }
}

/// The angle bins (of `n`) a factor's end angles occupy: exactly from its distinct angles when
/// they are few (`distinct`, at most 4096, computed once a factor by the caller), else every bin
/// between the sums of the modules' least and greatest angles (exact for the dense angle sets
/// of many-state modules). `None` when a module's angles are not confined to less than a half
/// turn (no meaningful span).
fn occupied_angles(factor: &Factor, distinct: Option<&[f64]>, n: usize) -> Option<f64> {
    if let Some(set) = distinct {
        let mut bins: Vec<usize> = set.iter().map(|a| angle_index(*a, n)).collect();
        bins.sort_unstable();
        bins.dedup();
        return Some(bins.len() as f64);
    }
    let (mut lo, mut hi) = (0.0, 0.0);
    for m in factor {
        let t = m.states.iter().map(|s| crate::se2::wrap_angle(s.theta));
        let (a, b) = t.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(x), b.max(x)));
        if b - a >= std::f64::consts::PI {
            return None;
        }
        lo += a;
        hi += b;
    }
    let d = 2.0 * std::f64::consts::PI / n as f64;
    Some((((hi - lo) / d).ceil() + 1.0).min(n as f64))
}

/// The Chao1 estimate of the number of classes from the sample counts of those seen
/// (`D + f1(f1−1)/(2(f2+1))`), capped by `cap`; `D` itself when the sample was exhaustive.
fn chao1<'a>(counts: impl Iterator<Item = &'a u32>, exhaustive: bool, cap: f64) -> f64 {
    let (mut d, mut f1, mut f2) = (0.0, 0.0, 0.0);
    for c in counts {
        d += 1.0;
        match c {
            1 => f1 += 1.0,
            2 => f2 += 1.0,
            _ => {}
        }
    }
    if exhaustive {
        return d;
    }
    (d + f1 * (f1 - 1.0f64).max(0.0) / (2.0 * (f2 + 1.0))).min(cap).max(d)
}

/// The length of every run of equal values in sorted `v` (the multiplicity of each distinct
/// value, in order).
fn run_lengths<T: PartialEq>(v: &[T]) -> Vec<u32> {
    v.chunk_by(|a, b| a == b).map(|run| run.len() as u32).collect()
}

/// The number of distinct bins within one bin in x and y (the 3 × 3 neighbourhood, same angle)
/// of the distinct bins `keys` `(i, j, k)`: per angle, the neighbourhoods marked in a bit set
/// over the angle's bounding box (a sort of the nine neighbours of every key took most of a
/// prediction's time). An angle whose box would exceed 2^24 bits is counted by sorting.
fn dilated_count(keys: &[(i64, i64, usize)]) -> usize {
    const NEIGHBOURS: [(i64, i64); 9] = [(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 0), (0, 1), (1, -1), (1, 0), (1, 1)];
    let mut by_angle = keys.to_vec();
    by_angle.sort_unstable_by_key(|&(i, j, k)| (k, i, j));
    let mut bits: Vec<u64> = Vec::new();
    let mut total = 0;
    for run in by_angle.chunk_by(|a, b| a.2 == b.2) {
        let (i0, i1) = run.iter().fold((i64::MAX, i64::MIN), |(lo, hi), k| (lo.min(k.0), hi.max(k.0)));
        let (j0, j1) = run.iter().fold((i64::MAX, i64::MIN), |(lo, hi), k| (lo.min(k.1), hi.max(k.1)));
        let (w, h) = ((i1 - i0 + 3) as u64, (j1 - j0 + 3) as u64);
        if w.saturating_mul(h) > 1 << 24 {
            let mut wide: Vec<(i64, i64)> =
                run.iter().flat_map(|&(i, j, _)| NEIGHBOURS.map(|(di, dj)| (i + di, j + dj))).collect();
            wide.sort_unstable();
            wide.dedup();
            total += wide.len();
            continue;
        }
        bits.clear();
        bits.resize((w * h).div_ceil(64) as usize, 0);
        for &(i, j, _) in run {
            for (di, dj) in NEIGHBOURS {
                let n = ((i + di - i0 + 1) as u64 * h + (j + dj - j0 + 1) as u64) as usize;
                bits[n / 64] |= 1 << (n % 64);
            }
        }
        total += bits.iter().map(|b| b.count_ones() as usize).sum::<usize>();
    }
    total
}

/// Identity of a factor (its modules by address, in order).
fn factor_key(f: &Factor) -> usize {
    use std::hash::{Hash, Hasher};
    let mut h = std::collections::hash_map::DefaultHasher::new();
    for m in f {
        (Arc::as_ptr(m) as usize).hash(&mut h);
    }
    h.finish() as usize
}

/// End frames of a factor: all of them when there are at most [`PROBE_SAMPLES`], else that
/// many random configurations (seeded: predictions are reproducible).
fn probe_frames(factor: &Factor) -> Vec<Frame> {
    let configurations: f64 = factor.iter().map(|m| m.len() as f64).product();
    if configurations <= PROBE_SAMPLES as f64 {
        return Chain::new(factor.clone()).frames();
    }
    let states: Vec<Vec<Frame>> = factor.iter().map(|m| m.states.iter().map(Frame::from_pose).collect()).collect();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(0x5eed_c057);
    (0..PROBE_SAMPLES)
        .map(|_| states.iter().fold(Frame::IDENTITY, |acc, s| acc.compose(&s[rng.random_range(0..s.len())])))
        .collect()
}

/// 1-D transform units of a real 2-D transform of `rows` non-zero rows onto `(px, py)`.
fn transform_units(rows: usize, px: usize, py: usize) -> f64 {
    let lg = |n: usize| (n.max(2) as f64).log2();
    let hy = (py / 2 + 1) as f64;
    rows as f64 * 0.5 * py as f64 * lg(py) + hy * px as f64 * lg(px)
}

/// Bin units of everything done with the result (coarsening, sanity check, moments, writing
/// `density.npy`, the pictures): about ten passes over the result's bins. The result keeps
/// the pipeline's grid (`last`, on the fine xy spacing), which can be far larger than the
/// chain's own extent.
fn output_bins(last: &Grid, refine: usize, angles: usize) -> f64 {
    let xy = (last.nx * last.ny) as f64;
    xy * angles as f64 * (1.0 + 10.0 / (refine * refine) as f64)
}

/// One convolution of the pipeline: base-side factor `a` on grid `ga`, distal factor `b` on
/// `gb`, result on `out`.
struct Step {
    a: Factor,
    ga: Grid,
    b: Factor,
    gb: Grid,
    out: Grid,
}

/// The per-worker count arrays enumeration allocates for a segment, as counted by the model
/// (this machine's two cores; a share of the allocation term only).
const ENUMERATION_WORKERS: f64 = 2.0;

/// The convolutions of the discrete pipeline in order, with their grids laid out as the
/// pipeline lays them (segments on their chain's grid, products widened by the distal
/// factor's reach, [`convolution::output_grid`]).
fn pipeline_steps(runs: &[crate::segment::Run], spacing: Spacing, kernel: Kernel) -> Result<Vec<Step>> {
    let mut steps = Vec::new();
    let mut acc: Option<(Factor, Grid)> = None;
    for r in runs {
        let seg = (r.segment.modules.clone(), r.segment.grid(spacing)?);
        let mut mul = |x: &(Factor, Grid), y: &(Factor, Grid)| -> Result<(Factor, Grid)> {
            let out = convolution::output_grid(&x.1, &y.1, kernel)?;
            steps.push(Step { a: x.0.clone(), ga: x.1, b: y.0.clone(), gb: y.1, out });
            Ok(([x.0.clone(), y.0.clone()].concat(), out))
        };
        let p = binary_power(&seg, r.count as u64, &mut mul)?;
        acc = Some(match acc {
            None => p,
            Some(a) => mul(&a, &p)?,
        });
    }
    Ok(steps)
}

/// The work of the discrete pipeline (both the exact-angle and the binned path).
fn discrete_work(
    chain: &Chain,
    spacing: Spacing,
    segment: usize,
    refine: usize,
    rt: usize,
    kernel: Kernel,
    probes: &mut Probes,
) -> Result<Work> {
    let runs = segment_runs(chain, segment);
    let mut work = Work::default();
    // Every run's segment is enumerated once on the fine grid.
    for r in &runs {
        work.frames += r.segment.configurations().as_f64();
    }
    let seg_runs: Vec<(Chain, usize)> = runs.iter().map(|r| (r.segment.clone(), r.count)).collect();
    let fine_xy = Spacing { angles: 1, ..spacing.refined(refine) };
    let cap = convolution::exact_angles::angle_cap(spacing.angles * rt);
    let exact = convolution::exact_angles::exact_angle_plan(&seg_runs, spacing.angles, cap)?;
    let segments: Vec<Factor> = runs.iter().map(|r| r.segment.modules.clone()).collect();
    if let Some((_, _, transforms)) = exact {
        work.path = Path::ExactAngles;
        // Exact angles: the splat transforms from the dry run, shared out over the steps by
        // their sizes; each of the base factor's angles splats all of the distal factor's
        // points once. Products are laid out as the path does (bilinear reach).
        let steps = pipeline_steps(&runs, fine_xy, Kernel::Bilinear)?;
        let total = steps.len();
        let fine_t = Spacing { angles: spacing.angles * rt, ..fine_xy };
        let share = transforms as f64 / total.max(1) as f64;
        for (i, s) in steps.iter().enumerate() {
            let (px, py) = (convolution::discrete::smooth(s.out.nx), convolution::discrete::smooth(s.out.ny));
            let oa = probes.occupancy(&s.a, fine_t, &s.ga, !segments.contains(&s.a));
            let ob = probes.occupancy(&s.b, fine_t, &s.gb, !segments.contains(&s.b));
            let (ox, oy) = convolution::reach(&s.gb, Kernel::Bilinear);
            let (sx, sy) = (2 * ox as usize + 1, 2 * oy as usize + 1);
            let outputs = if i + 1 == total { spacing.angles as f64 } else { share.min(oa.angles * ob.angles) };
            work.fft += share * transform_units(sx, px, py)
                + oa.angles * transform_units(s.ga.nx, px, py)
                + outputs * transform_units(s.out.nx, px, py);
            work.macs += share * ((py / 2 + 1) * px) as f64;
            work.bins += share * (sx * sy) as f64 * 2.0 + outputs * (s.out.nx * s.out.ny) as f64;
            work.splats(kernel, oa.angles * ob.bins);
        }
        // The path enumerates its segments frame by frame (scalar, about 7 times the binning
        // kernel's cost per frame in a profile of a long prismatic chain).
        work.frames *= 7.0;
        let last = steps.last().map_or(chain.grid(fine_xy)?, |s| s.out);
        work.bins += output_bins(&last, refine, spacing.angles);
        return Ok(work);
    }
    work.path = Path::Binned;
    let fine = Spacing { angles: spacing.angles * rt, ..spacing.refined(refine) };
    let n = fine.angles;
    // Each segment's fine histogram, counted as enumeration allocates it: a u32 count array
    // per worker, their u64 sum, the values, and the normalised copy the chain starts from. On
    // fine grids of 10^7–10^8 bins the page faults of these cost more than the convolution of
    // a few-frame segment (the mixed chain at R = 4, θ 5: 0.83 s of its 2.2 s CPU time were
    // the kernel's).
    for r in &runs {
        let len = r.segment.grid(fine)?.len() as f64;
        work.allocs += (3.0 + 0.5 * ENUMERATION_WORKERS) * len;
        work.bins += 3.0 * len;
    }
    let steps = pipeline_steps(&runs, fine, kernel)?;
    let total = steps.len();
    for (i, s) in steps.iter().enumerate() {
        let (ox, oy) = convolution::reach(&s.gb, kernel);
        let (sx, sy) = (2 * ox as usize + 1, 2 * oy as usize + 1);
        let (px, py) = (convolution::discrete::smooth(s.out.nx), convolution::discrete::smooth(s.out.ny));
        let len = ((py / 2 + 1) * px) as f64;
        // The last convolution of an odd θ factor coarsens on the fly.
        let group = if i + 1 == total && rt % 2 == 1 { rt } else { 1 };
        let nc = (n / group) as f64;
        let oa = probes.occupancy(&s.a, fine, &s.ga, !segments.contains(&s.a));
        let ob = probes.occupancy(&s.b, fine, &s.gb, !segments.contains(&s.b));
        let reached = (ob.angles / group as f64 + 1.0).min(nc);
        let pairs = oa.angles * reached;
        // The convolution's own rule (convolution::discrete, "Sparse angle slices"), applied
        // to the mean slice: ρ1's slices summed in space cost one multiply-add per pair of
        // non-empty bins and splat values, priced as a touched bin.
        let per_point = kernel.stencil_bins() as f64;
        let splat_max =
            (per_point * ob.bins / ob.angles.max(1.0) * (group as f64).min(ob.angles)).min((sx * sy) as f64);
        let direct = oa.bins / oa.angles.max(1.0) * splat_max < convolution::discrete::DIRECT_RATIO * len;
        if direct {
            work.bins +=
                per_point * oa.bins * ob.bins + pairs * (sx * sy) as f64 * 2.0 + s.out.len() as f64 / group as f64;
        } else {
            work.fft += pairs * transform_units(sx, px, py)
                + oa.angles * transform_units(s.ga.nx, px, py)
                + nc * transform_units(s.out.nx, px, py);
            work.macs += pairs * len;
            work.bins += pairs * (sx * sy) as f64 * 2.0 + s.out.len() as f64 / group as f64;
        }
        work.splats(kernel, oa.angles * ob.bins);
        // Memory over the full grids: the output allocated twice (its angle slices, then its
        // array) and written, copied, clamped, summed, normalised and coarsened; ρ1 scanned
        // twice and, for the FFT path, gathered densely.
        let out_len = s.out.len() as f64 / group as f64;
        work.bins += 6.0 * out_len + 2.0 * s.ga.len() as f64;
        work.allocs += 2.0 * out_len;
        if !direct {
            work.allocs += s.ga.len() as f64;
        }
    }
    let last = steps.last().map_or(chain.grid(fine)?, |s| s.out);
    work.bins += output_bins(&last, refine, spacing.angles);
    Ok(work)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::manipulator::{Module, linspace};

    fn paper(n: usize) -> Chain {
        let l = linspace(4, 0.15, 0.25);
        Chain::repeat(Module::truss("vgt", 0.2, &l, &l, &l, false).unwrap(), n)
    }

    /// The bit-set count of the 3 × 3 neighbourhoods equals a sort of all nine neighbours of
    /// every key, with angles whose box is small and one whose box is too large for bits.
    #[test]
    fn dilated_count_matches_sorting_the_neighbours() {
        let mut keys: Vec<(i64, i64, usize)> = (0..3000u64)
            .map(|n| {
                let h = (n + 1).wrapping_mul(0x9e37_79b9_7f4a_7c15);
                ((h >> 40) as i64 % 60 - 30, (h >> 20) as i64 % 50 - 7, (h % 5) as usize)
            })
            .collect();
        keys.extend([(-5_000_000, 0, 7), (5_000_000, 3, 7), (0, 0, 7)]);
        keys.sort_unstable();
        keys.dedup();
        let mut wide: Vec<(i64, i64, usize)> = keys
            .iter()
            .flat_map(|&(i, j, k)| (-1..=1).flat_map(move |di| (-1..=1).map(move |dj| (i + di, j + dj, k))))
            .collect();
        wide.sort_unstable();
        wide.dedup();
        assert_eq!(dilated_count(&keys), wide.len());
        assert_eq!(dilated_count(&[]), 0);
    }

    #[test]
    fn occupancy_of_a_small_factor_is_exact() {
        // 64 frames: the probe enumerates them, so the estimate is the true count.
        let chain = paper(1);
        let spacing = Spacing { dx: 0.01, dy: 0.01, angles: 360 };
        let grid = chain.grid(spacing).unwrap();
        let o = Probes::default().occupancy(&chain.modules, spacing, &grid, false);
        let h = crate::enumerate::enumerate(&chain, spacing, &Default::default()).unwrap();
        let nonzero = h.values.iter().filter(|v| **v != 0.0).count();
        assert_eq!(o.bins, nonzero as f64);
        let angles = (0..360).filter(|k| h.values.slice(ndarray::s![.., .., *k]).iter().any(|v| *v != 0.0)).count();
        assert_eq!(o.angles, angles as f64);
    }

    #[test]
    fn occupancy_estimate_is_close_for_a_large_factor() {
        // 4 paper modules (16.7 million frames) on the default grid refined twice: the Chao1
        // estimate from 20 000 samples against the exact count of non-empty bins. Chao1 is a
        // lower bound and the factor's rare bins are many: measured 13 352 against 36 927. The
        // bins feed only the splat term (a small share of a prediction, BENCHMARKS-cost.md),
        // so a factor of three is tolerated; the angles feed the transform count and are
        // close.
        let chain = paper(4);
        let spacing = Spacing { dx: 0.025, dy: 0.025, angles: 100 };
        let grid = chain.grid(spacing).unwrap();
        let o = Probes::default().occupancy(&chain.modules, spacing, &grid, false);
        let h = crate::enumerate::enumerate(&chain, spacing, &Default::default()).unwrap();
        let nonzero = h.values.iter().filter(|v| **v != 0.0).count() as f64;
        assert!(o.bins <= nonzero && o.bins > nonzero / 3.0, "estimate {} against {nonzero}", o.bins);
        let angles = (0..100).filter(|k| h.values.slice(ndarray::s![.., .., *k]).iter().any(|v| *v != 0.0)).count();
        assert!((o.angles / angles as f64 - 1.0).abs() < 0.05, "angles {} against {angles}", o.angles);
    }

    #[test]
    fn ladder_is_most_accurate_first_and_budget_picks_what_fits() {
        let chain = paper(8);
        let spacing = Spacing::default();
        let cal = Calibration::MEASURED;
        let ladder = candidates(&chain, 1e10);
        let choice = choose_within(&chain, spacing, &ladder, 1e9, 2, &cal).unwrap();
        assert!(choice.fits);
        assert_eq!(choice.chosen.method, choice.candidates[0].method);
        // Predictions fall down the ladder (more refinement costs more).
        for w in choice.candidates.windows(2) {
            assert!(w[0].seconds > w[1].seconds, "{:?} then {:?}", w[0], w[1]);
        }
        // A budget between two rungs takes the lower one.
        let mid = 0.5 * (choice.candidates[1].seconds + choice.candidates[2].seconds);
        let c = choose_within(&chain, spacing, &ladder, mid, 2, &cal).unwrap();
        assert_eq!(c.chosen.method, choice.candidates[2].method);
        // Nothing fits: the cheapest, flagged.
        let c = choose_within(&chain, spacing, &ladder, 1e-9, 2, &cal).unwrap();
        assert!(!c.fits);
        assert_eq!(c.chosen.method, choice.candidates.last().unwrap().method);
        assert!(choose_within(&chain, spacing, &ladder, -1.0, 2, &cal).is_err());
        assert!(choose_within(&chain, spacing, &ladder, f64::NAN, 2, &cal).is_err());
        assert!(choose_within(&chain, spacing, &[], 1.0, 2, &cal).is_err());
    }

    #[test]
    fn enumeration_is_a_candidate_only_within_the_limit() {
        let chain = paper(3);
        assert_eq!(candidates(&chain, 1e10)[0], Method::Enumerate);
        assert_ne!(candidates(&chain, 1e3)[0], Method::Enumerate);
        let p = predict(&chain, Spacing::default(), Method::Enumerate, 1, &Calibration::MEASURED).unwrap();
        assert_eq!(p.work.frames, 262144.0);
    }
}
