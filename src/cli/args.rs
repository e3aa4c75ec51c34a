//! Command-line arguments (clap) and their conversion, once, into the library's typed options:
//! [`MemoryArgs`] into [`wsdensity::workspace::Limits`], [`WorkspaceArgs`] into a
//! [`wsdensity::workspace::Method`], [`ProductOpts`] into [`wsdensity::convolution::Options`].
//! Commands receive these types and never convert units themselves.

use clap::{Args, Parser, Subcommand};
use std::path::{Path, PathBuf};
use wsdensity::manipulator::Chain;
use wsdensity::workspace::{Limits, Method, choose};

/// Workspace densities of discretely actuated manipulators on SE(2).
///
/// Every SPEC argument is optional: without it the paper's Section 4 manipulator (8 truss
/// modules, 4^24 ≈ 2.8e14 configurations) is used. Spec format: see examples/*.toml.
#[derive(Debug, Parser)]
#[command(name = "wsdensity", version, about, long_about = None, propagate_version = true)]
pub struct Cli {
    /// Print nothing but errors.
    #[arg(long, short, global = true)]
    pub quiet: bool,
    /// The subcommand.
    #[command(subcommand)]
    pub command: Command,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Describe a manipulator: states per module, configuration count, grid extent, memory.
    Info(InfoArgs),
    /// Exact workspace histogram by brute-force enumeration of every configuration.
    Enumerate(EnumerateArgs),
    /// Monte Carlo workspace histogram from uniformly random configurations.
    Sample(SampleArgs),
    /// The whole pipeline: a workspace by the method named (or chosen for you).
    Workspace(WorkspaceArgs),
    /// Every method at a few settings against a reference: compare.md, compare.json, compare.png.
    Compare(CompareArgs),
    /// Convolve two densities, base-side factor first: two series files, or two histogram
    /// result directories.
    Convolve(ConvolveArgs),
    /// A density convolved with itself B times (binary powers, O(log B) convolutions).
    Power(PowerArgs),
    /// Fit a Hermite–Fourier series to every frame of the spec's chain (exact, no binning).
    Fit(FitArgs),
    /// Evaluate a series file on a grid (bin averages): density.npy, density.json, pictures.
    Evaluate(EvaluateArgs),
    /// Relative L1 distance of one result from another (xy-marginal and 3-D), mass and
    /// negative mass: how far an estimate is from a reference.
    Diff(DiffArgs),
    /// Build an inverse-kinematics plan (tail densities, settings, fingerprint) for `ik --plan`.
    IkPlan(super::ik::IkPlanArgs),
    /// Inverse kinematics: the module states reaching a target frame best (docs/ik.md).
    Ik(super::ik::IkArgs),
    /// Design for a prescribed density: module parameters (--vary PATH=LO..HI) that match a
    /// target density or make a region dense; design.toml, design.json, density, design.png.
    Design(super::design::DesignArgs),
}

/// Workspace methods on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum MethodArg {
    /// The most accurate of exact enumeration and discrete convolution (moment-corrected,
    /// refinements (R, Rθ) = (4, 5), (4, 3), (2, 3), (2, 1), (1, 1)) predicted by the cost
    /// model to finish within --time-budget (prints the choice, its predicted and its actual
    /// time; `wsdensity info` lists every prediction).
    Auto,
    /// Exact brute-force enumeration.
    Enumerate,
    /// Monte Carlo sampling (--samples, --seed).
    Sample,
    /// Discrete histogram convolution of enumerated segments (--segment, --refine, --kernel).
    Discrete,
    /// Hermite–Fourier series of segments convolved in closed form (--order, --scale, --truncate).
    Hermite,
}

/// The spatial discrete convolution's bin representative ([`wsdensity::spatial::convolution::Model`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum SpatialModelArg {
    /// Each bin's mass-weighted mean frame (exact first moments through every product).
    BinMean,
    /// Each bin's voxel centre and orientation-cell centre (the paper's bin-centre model).
    BinCentre,
}

impl From<SpatialModelArg> for wsdensity::spatial::convolution::Model {
    fn from(m: SpatialModelArg) -> Self {
        match m {
            SpatialModelArg::BinMean => wsdensity::spatial::convolution::Model::BinMean,
            SpatialModelArg::BinCentre => wsdensity::spatial::convolution::Model::BinCentre,
        }
    }
}

/// `--scale`: a positive length or `auto`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScaleArg(pub wsdensity::hermite::Scale);

impl std::str::FromStr for ScaleArg {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        if s.eq_ignore_ascii_case("auto") {
            return Ok(ScaleArg(wsdensity::hermite::Scale::Auto));
        }
        match s.parse::<f64>() {
            Ok(l) if l.is_finite() && l > 0.0 => Ok(ScaleArg(wsdensity::hermite::Scale::Fixed(l))),
            _ => Err(format!("expected a positive length or `auto`, got `{s}`")),
        }
    }
}

/// How a convolution result is reduced to fewer terms.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum TruncationArg {
    /// Orthogonal projection onto N terms at the scale the result's exact moments call for.
    Project,
    /// The paper's: keep the first N terms at the result's own scale.
    Plain,
}

impl From<TruncationArg> for wsdensity::hermite::Truncation {
    fn from(t: TruncationArg) -> Self {
        match t {
            TruncationArg::Project => wsdensity::hermite::Truncation::Project,
            TruncationArg::Plain => wsdensity::hermite::Truncation::Plain,
        }
    }
}

/// Options of the Hermite method.
#[derive(Debug, Args, Clone, Copy)]
pub struct HermiteOpts {
    /// Hermite–Fourier terms per axis N (x, y and θ); 60 is the measured best within ~1 s for
    /// the paper's manipulator (the paper used 10).
    #[arg(long, default_value_t = wsdensity::hermite::RECOMMENDED_ORDER, value_name = "N")]
    pub order: usize,
    /// Scale L of each segment's fit: a length, or `auto` (chosen from the exact moments so
    /// that the composed result is covered by N terms).
    #[arg(long, default_value = "auto", value_name = "L|auto")]
    pub scale: ScaleArg,
    /// Reduce every convolution result to N terms per axis (the paper does, to its N).
    #[arg(long, value_name = "N")]
    pub truncate: Option<usize>,
    /// How --truncate reduces.
    #[arg(long, value_enum, default_value_t = TruncationArg::Project)]
    pub truncation: TruncationArg,
    /// Fit segments to their exact frames (slow past N ≈ 20) rather than to their exact
    /// histogram on a fine grid (dx = 0.02, 200 angles).
    #[arg(long)]
    pub exact_frames: bool,
}

/// Splatting kernels of the discrete convolution.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum KernelArg {
    /// Bilinear, mass-conserving, non-negative weights (the paper's bin-centre model).
    Bilinear,
    /// 3×3 stencil whose moments cancel the bin-centre blur (more accurate; tiny negative weights).
    MomentCorrected,
}

impl From<KernelArg> for wsdensity::convolution::Kernel {
    fn from(k: KernelArg) -> Self {
        match k {
            KernelArg::Bilinear => wsdensity::convolution::Kernel::Bilinear,
            KernelArg::MomentCorrected => wsdensity::convolution::Kernel::MomentCorrected,
        }
    }
}

/// A count flag that must be at least 1 (refused by the parser, before anything is printed).
/// `--time-budget`: a positive, finite number of seconds.
fn positive_seconds(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(t) if t.is_finite() && t > 0.0 => Ok(t),
        _ => Err(format!("expected a positive number of seconds, got `{s}`")),
    }
}

fn at_least_one() -> clap::builder::RangedU64ValueParser<usize> {
    clap::builder::RangedU64ValueParser::<usize>::new().range(1..)
}

/// The `workspace` options `--paper` fixes itself: giving one with `--paper` is an error
/// rather than silently ignored (`--method` is checked in `paper.rs`: `hermite`, the documented
/// form, is allowed; `--segment` and `--memory-limit` are used).
const PAPER_FIXES: [&str; 8] =
    ["refine", "refine_theta", "kernel", "order", "scale", "truncate", "truncation", "exact_frames"];

/// `workspace`.
#[derive(Debug, Args)]
pub struct WorkspaceArgs {
    #[command(flatten)]
    pub spec: SpecArg,
    /// Output directory: density.npy, density.json, xy.png, theta.png.
    #[arg(long, short, value_name = "DIR")]
    pub out: PathBuf,
    /// Method.
    #[arg(long, value_enum, default_value_t = MethodArg::Auto)]
    pub method: MethodArg,
    /// Modules per segment for the convolution methods (default: the largest ≤ half the chain
    /// with at most 2^24 configurations).
    #[arg(long, value_name = "S", value_parser = at_least_one())]
    pub segment: Option<usize>,
    /// Discrete: convolve on an R-times finer grid (Δ/R, R·Nθ) and coarsen the result
    /// (default: with neither --refine nor --refine-theta, the most accurate refinement
    /// predicted to fit --time-budget, as for `auto`).
    #[arg(long, value_name = "R", value_parser = at_least_one())]
    pub refine: Option<usize>,
    /// Discrete: refinement in θ (default: R). Odd factors nest angle bins exactly, which
    /// matters for spiky densities (binary manipulators).
    #[arg(long, value_name = "R", value_parser = at_least_one())]
    pub refine_theta: Option<usize>,
    /// Seconds the default choices (`--method auto`, or `discrete` without --refine) may
    /// take: the most accurate setting the cost model predicts to fit is used.
    #[arg(long, default_value_t = 1.0, value_name = "SECONDS", value_parser = positive_seconds)]
    pub time_budget: f64,
    /// Discrete: splatting kernel.
    #[arg(long, value_enum, default_value_t = KernelArg::MomentCorrected)]
    pub kernel: KernelArg,
    #[command(flatten)]
    pub hermite: HermiteOpts,
    /// Hermite: reproduce the paper's Figs. 6–10 (N = 10, L = 0.25, 4-module segments) with a
    /// report of each stage's error against a Monte Carlo reference (--samples).
    #[arg(long, conflicts_with_all = PAPER_FIXES)]
    pub paper: bool,
    /// Spatial specs only (space = "SE3"), discrete method: how a factor's bin enters a
    /// product (default bin-mean).
    #[arg(long, value_enum, value_name = "MODEL")]
    pub model: Option<SpatialModelArg>,
    /// Spatial specs only, discrete method: orientation level of the segments and their
    /// products (default: the spec's level + 2 for chains of two segments, + 1 for longer ones,
    /// at most 3).
    #[arg(long, value_name = "L")]
    pub factor_level: Option<u32>,
    /// Monte Carlo samples (the sample method, and the reference of --paper).
    #[arg(long, short = 'n', default_value_t = 100_000_000)]
    pub samples: u64,
    /// Monte Carlo seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Enumeration refuses chains (or segments) with more configurations.
    #[arg(long, default_value_t = wsdensity::enumerate::DEFAULT_MAX_CONFIGURATIONS, value_name = "N")]
    pub max_configurations: f64,
    #[command(flatten)]
    pub memory: MemoryArgs,
}

/// `compare`.
#[derive(Debug, Args)]
pub struct CompareArgs {
    #[command(flatten)]
    pub spec: SpecArg,
    /// Output directory: compare.md, compare.json, compare.png.
    #[arg(long, short, value_name = "DIR")]
    pub out: PathBuf,
    /// Monte Carlo samples of the reference (used when the chain is too large to enumerate).
    #[arg(long, short = 'n', default_value_t = 1_000_000_000)]
    pub samples: u64,
    /// Seed of the reference.
    #[arg(long, default_value_t = 12345)]
    pub seed: u64,
    #[command(flatten)]
    pub memory: MemoryArgs,
}

/// `fit`.
#[derive(Debug, Args)]
pub struct FitArgs {
    #[command(flatten)]
    pub spec: SpecArg,
    /// Terms per axis N.
    #[arg(long, default_value_t = 10, value_name = "N")]
    pub order: usize,
    /// Scale L: a length or `auto` (L = 0.9·sqrt(E[x²+y²]/N)).
    #[arg(long, default_value = "auto", value_name = "L|auto")]
    pub scale: ScaleArg,
    /// Output series file (JSON).
    #[arg(long, short, value_name = "FILE")]
    pub out: PathBuf,
    /// Refuse chains with more configurations than this.
    #[arg(long, default_value_t = wsdensity::enumerate::DEFAULT_MAX_CONFIGURATIONS, value_name = "N")]
    pub max_configurations: f64,
}

/// `diff`.
#[derive(Debug, Args)]
pub struct DiffArgs {
    /// The estimate: a result directory (or its density.json).
    pub estimate: PathBuf,
    /// The reference: a result directory (or its density.json) on the same spacing.
    pub reference: PathBuf,
}

/// `evaluate`.
#[derive(Debug, Args)]
pub struct EvaluateArgs {
    /// The series file.
    pub series: PathBuf,
    /// Evaluate on the grid of this result (a directory or its density.json).
    #[arg(long, value_name = "DENSITY_JSON")]
    pub like: Option<PathBuf>,
    /// Without --like: bin width in x and y.
    #[arg(long, default_value_t = 0.05)]
    pub dx: f64,
    /// Without --like: angle bins.
    #[arg(long, default_value_t = 50)]
    pub angles: usize,
    /// Output directory.
    #[arg(long, short, value_name = "DIR")]
    pub out: PathBuf,
    #[command(flatten)]
    pub memory: MemoryArgs,
}

/// Options shared by `convolve` and `power`.
#[derive(Debug, Args)]
pub struct ProductOpts {
    /// Output: a series file for series, a directory for histograms.
    #[arg(long, short, value_name = "PATH")]
    pub out: PathBuf,
    /// Series: truncate every convolution result to N terms per axis.
    #[arg(long, value_name = "N")]
    pub truncate: Option<usize>,
    /// Splatting kernel for histograms.
    #[arg(long, value_enum, default_value_t = KernelArg::Bilinear)]
    pub kernel: KernelArg,
    #[command(flatten)]
    pub memory: MemoryArgs,
}

impl ProductOpts {
    /// The discrete-convolution options these arguments ask for.
    pub fn convolution(&self) -> wsdensity::convolution::Options {
        wsdensity::convolution::Options { kernel: self.kernel.into(), memory_limit: self.memory.bytes(), threads: 0 }
    }
}

/// `convolve`.
#[derive(Debug, Args)]
pub struct ConvolveArgs {
    /// Base-side factor: a series file, or a result directory (or its density.json).
    pub a: PathBuf,
    /// Distal factor, of the same kind.
    pub b: PathBuf,
    #[command(flatten)]
    pub opts: ProductOpts,
}

/// `power`.
#[derive(Debug, Args)]
pub struct PowerArgs {
    /// The density: a series file, or a result directory (or its density.json).
    pub a: PathBuf,
    /// How many copies to chain (B ≥ 1).
    #[arg(long, value_name = "B")]
    pub times: usize,
    #[command(flatten)]
    pub opts: ProductOpts,
}

/// Options shared by the commands that read a spec.
#[derive(Debug, Args)]
pub struct SpecArg {
    /// Manipulator spec (TOML). Default: the paper's Section 4 manipulator (built in).
    pub spec: Option<PathBuf>,
}

/// The memory limit shared by the computing commands.
#[derive(Debug, Args, Clone, Copy)]
pub struct MemoryArgs {
    /// Refuse any grid-sized array set larger than this many MiB.
    #[arg(long, default_value_t = 4096, value_name = "MIB")]
    pub memory_limit: u64,
}

/// `info`.
#[derive(Debug, Args)]
pub struct InfoArgs {
    #[command(flatten)]
    pub spec: SpecArg,
}

/// `enumerate`.
#[derive(Debug, Args)]
pub struct EnumerateArgs {
    #[command(flatten)]
    pub spec: SpecArg,
    /// Output directory (created if missing): density.npy, density.json, xy.png, theta.png.
    #[arg(long, short, value_name = "DIR")]
    pub out: PathBuf,
    /// Refuse chains with more configurations than this (default 2^34 ≈ 1.7e10, ~30 s).
    #[arg(long, default_value_t = wsdensity::enumerate::DEFAULT_MAX_CONFIGURATIONS, value_name = "N")]
    pub max_configurations: f64,
    #[command(flatten)]
    pub memory: MemoryArgs,
}

/// `sample`.
#[derive(Debug, Args)]
pub struct SampleArgs {
    #[command(flatten)]
    pub spec: SpecArg,
    /// Output directory (created if missing): density.npy, density.json, xy.png, theta.png.
    #[arg(long, short, value_name = "DIR")]
    pub out: PathBuf,
    /// Number of random configurations.
    #[arg(long, short = 'n', default_value_t = 100_000_000, value_name = "N")]
    pub samples: u64,
    /// Seed of the random generator (results depend on seed and sample count only).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    #[command(flatten)]
    pub memory: MemoryArgs,
}

impl MemoryArgs {
    /// The limit in bytes (the flag is in MiB).
    pub fn bytes(&self) -> u64 {
        self.memory_limit.saturating_mul(1 << 20)
    }
}

/// The one conversion of the memory flag into the library's limits (other limits at their
/// defaults, no progress).
impl From<&MemoryArgs> for Limits<'static> {
    fn from(m: &MemoryArgs) -> Self {
        Limits { memory_limit: m.bytes(), ..Limits::default() }
    }
}

impl WorkspaceArgs {
    /// The limits these arguments ask for.
    pub fn limits(&self) -> Limits<'static> {
        Limits { max_configurations: self.max_configurations, ..(&self.memory).into() }
    }

    /// The candidates the time budget chooses among, or `None` when the arguments fix the
    /// method (`auto`: [`wsdensity::cost::candidates`]; `discrete` without --refine or
    /// --refine-theta: its refinement ladder).
    pub fn budget_candidates(&self, chain: &Chain) -> Option<Vec<Method>> {
        match self.method {
            MethodArg::Auto => Some(wsdensity::cost::candidates(chain, self.max_configurations)),
            MethodArg::Discrete if self.refine.is_none() && self.refine_theta.is_none() => {
                Some(wsdensity::cost::discrete_ladder(chain, self.segment, self.kernel.into()))
            }
            _ => None,
        }
    }

    /// The method these arguments fix (`auto` and an open refinement resolved by the old
    /// configuration-count rule, [`choose`], and R = 1; the CLI resolves them by the time
    /// budget instead, [`Self::budget_candidates`]).
    pub fn method(&self, chain: &Chain) -> Method {
        match self.method {
            MethodArg::Auto => choose(chain),
            MethodArg::Enumerate => Method::Enumerate,
            MethodArg::Sample => Method::Sample { samples: self.samples, seed: self.seed },
            MethodArg::Discrete => Method::Discrete {
                segment: self.segment,
                refine: self.refine.unwrap_or(1),
                refine_theta: self.refine_theta,
                kernel: self.kernel.into(),
            },
            MethodArg::Hermite => Method::Hermite {
                segment: self.segment,
                order: self.hermite.order,
                scale: self.hermite.scale.0,
                truncate: self.hermite.truncate,
                truncation: self.hermite.truncation.into(),
                exact_frames: self.hermite.exact_frames,
            },
        }
    }
}

impl EnumerateArgs {
    /// The limits these arguments ask for.
    pub fn limits(&self) -> Limits<'static> {
        Limits { max_configurations: self.max_configurations, ..(&self.memory).into() }
    }
}

impl FitArgs {
    /// The limits these arguments ask for (fitting holds no grid: default memory limit).
    pub fn limits(&self) -> Limits<'static> {
        Limits { max_configurations: self.max_configurations, ..Limits::default() }
    }
}

/// What a density argument names: a series file or a histogram result.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Input {
    /// A Hermite–Fourier series file.
    Series,
    /// A result directory (or its `density.json` / `density.npy`).
    Histogram,
}

impl Input {
    /// Classifies `path`: a series file is a `.json` file other than a result's
    /// `density.json` (its contents are validated by the series reader, which names what is
    /// wrong).
    pub fn of(path: &Path) -> Input {
        let series = path.extension().is_some_and(|e| e == "json")
            && path.file_name().is_some_and(|n| n != "density.json")
            && !path.is_dir();
        if series { Input::Series } else { Input::Histogram }
    }
}
