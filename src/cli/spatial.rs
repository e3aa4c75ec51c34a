//! Spatial specs (`space = "SE3"`, docs/se3.md) on the command line: `info`, `enumerate`,
//! `sample` and `workspace` hand a spatial spec to these functions ([`is_spatial`] decides).
//! Results are written through the planar atomic writer ([`wsdensity::output::AtomicFiles`]).

use super::report::{Reporter, mass_text};
use super::{EnumerateArgs, InfoArgs, KernelArg, MethodArg, SampleArgs, SpecArg, WorkspaceArgs};
use anyhow::Context;
use std::path::Path;
use std::time::Instant;
use wsdensity::manipulator::Count;
use wsdensity::output::{AtomicFiles, prepare_dir};
use wsdensity::spatial::convolution::{SpatialConvolutionOptions, discrete};
use wsdensity::spatial::enumerate::{SpatialEnumerateOptions, chain_voxels, counting_bytes, enumerate};
use wsdensity::spatial::module::SpatialKind;
use wsdensity::spatial::output::{SpatialMetadata, SpatialResult, write_spatial};
use wsdensity::spatial::sample::{SpatialSampleOptions, sample};
use wsdensity::spatial::spec::{Space, SpatialSpec, space_of};

/// `workspace --method auto` enumerates chains up to this many configurations (as planar) and
/// convolves longer ones.
const AUTO_ENUMERATE_MAX: f64 = (1u64 << 30) as f64;

/// The error model `density.json` records for the discrete convolution.
const ERROR_MODEL: &str = "each occupied bin of a factor enters a product as one frame (settings.model: bin-mean = the mean frame of its frames, bin-centre = voxel and orientation-cell centres); error against exact enumeration and Monte Carlo measured in docs/BENCHMARKS-se3.md";

/// True when the spec file names `space = "SE3"` (the built-in default spec is planar).
///
/// # Errors
/// An unreadable spec, bad TOML, a misspelt `space`, or keys of the other space.
pub fn is_spatial(arg: &SpecArg) -> anyhow::Result<bool> {
    let Some(p) = &arg.spec else { return Ok(false) };
    // The same capped read as every spec (a spec at /dev/zero is refused, not read forever).
    let text = wsdensity::input::read_text(p, wsdensity::spec::MAX_SPEC_BYTES)?;
    Ok(space_of(&text, &p.display().to_string())? == Space::Se3)
}

fn load(arg: &SpecArg) -> anyhow::Result<SpatialSpec> {
    Ok(SpatialSpec::from_file(arg.spec.as_deref().expect("is_spatial checked the path"))?)
}

fn mib(b: u64) -> f64 {
    b as f64 / 1048576.0
}

/// `info` for a spatial spec.
pub fn info(rep: &Reporter, a: &InfoArgs) -> anyhow::Result<()> {
    let spec = load(&a.spec)?;
    rep.say(format!("spec: {} ({}), space SE3", spec.name, spec.source));
    rep.say(format!("chain: {} modules, base first", spec.chain.len()));
    for (i, m) in spec.chain.modules.iter().enumerate() {
        let extra = match &m.kind {
            SpatialKind::Planar { twist, .. } => format!(", twist {twist:.4} rad"),
            SpatialKind::Revolute3 { axis, link } => format!(", axis {axis:?}, link {link:?}"),
            SpatialKind::Prismatic3 { axis } => format!(", axis {axis:?}"),
            SpatialKind::Table3 => String::new(),
        };
        rep.say(format!("  {:>5}  {} ({}{extra}): {} states", i + 1, m.name, m.kind.name(), m.len()));
    }
    let count = spec.chain.configurations();
    rep.say(format!("configurations: {count} (log10 = {:.4})", count.log10()));
    let v = chain_voxels(&spec.chain, spec.spacing);
    let o = spec.orientation;
    rep.say(format!(
        "grid: dx = {}, dy = {}, dz = {}; orientation level {} ({} cells ≈ {:.1}°)",
        v.spacing.dx,
        v.spacing.dy,
        v.spacing.dz,
        o.level,
        o.len(),
        o.resolution().to_degrees()
    ));
    rep.say(format!("extent (bound): {} × {} × {} voxels from index ({}, {}, {})", v.nx, v.ny, v.nz, v.i0, v.j0, v.k0));
    let threads = rayon::current_num_threads() as u64;
    rep.say(format!(
        "memory: enumeration or sampling counts on voxels × cells: about {:.1} MiB ({threads} threads)",
        mib(counting_bytes(&v, &o, threads, count.as_f64() >= u32::MAX as f64))
    ));
    rep.say(format!(
        "`wsdensity workspace` would use: {}",
        if count.as_f64() <= AUTO_ENUMERATE_MAX { "exact enumeration" } else { "discrete convolution" }
    ));
    Ok(())
}

/// What one spatial run computed, ready to be written.
struct Computed {
    method: &'static str,
    settings: serde_json::Value,
    sampled: Option<(u64, f64, f64)>,
    error_model: Option<String>,
    seconds: f64,
}

fn write(
    rep: &Reporter,
    spec: &SpatialSpec,
    out: &Path,
    r: &SpatialResult,
    count: &Count,
    c: Computed,
) -> anyhow::Result<()> {
    let meta = SpatialMetadata::of(r, count, c.method, c.settings, c.sampled, c.error_model, c.seconds, &spec.name);
    prepare_dir(out)?;
    let mut files = AtomicFiles::new();
    write_spatial(&mut files, out, r, &meta)?;
    files.commit()?;
    let log_mass = r.position.log_total();
    rep.say(format!(
        "grid {} × {} × {} voxels; mass {} (configurations {count})",
        r.position.voxels.nx,
        r.position.voxels.ny,
        r.position.voxels.nz,
        mass_text(log_mass)
    ));
    let full = if r.full.is_some() { ", histogram.npy, reachability.npy, orientation.png" } else { "" };
    rep.say(format!("wrote {}: position.npy, density.json, position.vti, xy/xz/yz.png{full}", out.display()));
    Ok(())
}

fn run_enumerate(rep: &Reporter, spec: &SpatialSpec, out: &Path, max: f64, memory: u64) -> anyhow::Result<()> {
    let t = Instant::now();
    let h = rep
        .with_progress("enumerate", |p| {
            enumerate(
                &spec.chain,
                spec.spacing,
                spec.orientation,
                &SpatialEnumerateOptions { max_configurations: max, memory_limit: memory, progress: Some(p) },
            )
        })
        .with_context(|| format!("{}: cannot enumerate the workspace", spec.source))?;
    let seconds = t.elapsed().as_secs_f64();
    let count = spec.chain.configurations();
    rep.say(format!("enumerated {count} frames in {seconds:.3} s ({:.3e} frames/s)", count.as_f64() / seconds));
    let pos = h.position();
    let r = SpatialResult { position: &pos, full: Some(&h), orientation: h.orientation };
    let c =
        Computed { method: "enumerate", settings: serde_json::json!({}), sampled: None, error_model: None, seconds };
    write(rep, spec, out, &r, &count, c)
}

fn run_sample(
    rep: &Reporter,
    spec: &SpatialSpec,
    out: &Path,
    samples: u64,
    seed: u64,
    memory: u64,
) -> anyhow::Result<()> {
    let t = Instant::now();
    let s = rep
        .with_progress("sample", |p| {
            sample(
                &spec.chain,
                spec.spacing,
                spec.orientation,
                &SpatialSampleOptions { samples, seed, memory_limit: memory, progress: Some(p) },
            )
        })
        .with_context(|| format!("{}: cannot sample the workspace", spec.source))?;
    let seconds = t.elapsed().as_secs_f64();
    rep.say(format!(
        "sampled {samples} configurations in {seconds:.3} s ({:.3e} samples/s); expected relative L1 noise {:.3}% (full), {:.3}% (position)",
        samples as f64 / seconds,
        100.0 * s.noise_l1,
        100.0 * s.noise_l1_position
    ));
    let pos = s.histogram.position();
    let r = SpatialResult { position: &pos, full: Some(&s.histogram), orientation: s.histogram.orientation };
    let c = Computed {
        method: "sample",
        settings: serde_json::json!({ "seed": seed }),
        sampled: Some((samples, s.noise_l1, s.noise_l1_position)),
        error_model: None,
        seconds,
    };
    write(rep, spec, out, &r, &spec.chain.configurations(), c)
}

fn run_discrete(rep: &Reporter, spec: &SpatialSpec, out: &Path, a: &WorkspaceArgs) -> anyhow::Result<()> {
    let t = Instant::now();
    let d = rep
        .with_progress("discrete", |p| {
            discrete(
                &spec.chain,
                spec.spacing,
                spec.orientation,
                &SpatialConvolutionOptions {
                    model: a.model.map(Into::into).unwrap_or_default(),
                    segment: a.segment,
                    refine: a.refine.unwrap_or(1),
                    factor_level: a.factor_level,
                    memory_limit: a.memory.bytes(),
                    max_configurations: a.max_configurations,
                    progress: Some(p),
                },
            )
        })
        .with_context(|| format!("{}: cannot convolve the workspace", spec.source))?;
    let seconds = t.elapsed().as_secs_f64();
    rep.say(format!(
        "discrete convolution in {seconds:.3} s: segments of {} modules, {} full product(s), {} position product(s), largest factor {} occupied bins",
        d.segment, d.full_products, d.position_products, d.largest_factor_bins
    ));
    let r = SpatialResult { position: &d.position, full: None, orientation: spec.orientation };
    let c = Computed {
        method: "discrete",
        settings: serde_json::json!({
            "segment": d.segment,
            "full_products": d.full_products,
            "position_products": d.position_products,
            "largest_factor_bins": d.largest_factor_bins,
            "refine": a.refine.unwrap_or(1),
            "factor_spacing": [d.factor_spacing.dx, d.factor_spacing.dy, d.factor_spacing.dz],
            "factor_orientation_level": d.factor_orientation.level,
            "factor_orientation_cells": d.factor_orientation.len(),
            "model": a.model.map(wsdensity::spatial::convolution::Model::from).unwrap_or_default(),
        }),
        sampled: None,
        error_model: Some(ERROR_MODEL.into()),
        seconds,
    };
    write(rep, spec, out, &r, &spec.chain.configurations(), c)
}

/// `enumerate` for a spatial spec.
pub fn enumerate_cmd(rep: &Reporter, a: &EnumerateArgs) -> anyhow::Result<()> {
    run_enumerate(rep, &load(&a.spec)?, &a.out, a.max_configurations, a.memory.bytes())
}

/// `sample` for a spatial spec.
pub fn sample_cmd(rep: &Reporter, a: &SampleArgs) -> anyhow::Result<()> {
    run_sample(rep, &load(&a.spec)?, &a.out, a.samples, a.seed, a.memory.bytes())
}

/// The planar-only `workspace` options given with a spatial spec (refused rather than ignored).
fn planar_only_options(a: &WorkspaceArgs) -> Vec<&'static str> {
    let h = &a.hermite;
    [
        ("--paper", a.paper),
        ("--refine-theta", a.refine_theta.is_some()),
        ("--kernel", a.kernel != KernelArg::MomentCorrected),
        ("--order", h.order != wsdensity::hermite::RECOMMENDED_ORDER),
        ("--scale", h.scale.0 != wsdensity::hermite::Scale::Auto),
        ("--truncate", h.truncate.is_some()),
        ("--exact-frames", h.exact_frames),
    ]
    .into_iter()
    .filter_map(|(name, given)| given.then_some(name))
    .collect()
}

/// `workspace` for a spatial spec: `auto` enumerates up to 2^30 configurations and convolves
/// longer chains; `enumerate`, `sample` and `discrete` as named; `hermite` is planar only.
pub fn workspace(rep: &Reporter, a: &WorkspaceArgs) -> anyhow::Result<()> {
    let spec = load(&a.spec)?;
    let planar = planar_only_options(a);
    anyhow::ensure!(
        planar.is_empty(),
        "{}: {} planar only (space = \"SE2\"); spatial specs take --method auto|enumerate|sample|discrete, --segment, --refine, --factor-level, --model, --samples, --seed, --max-configurations, --memory-limit",
        spec.source,
        if planar.len() == 1 { format!("{} is", planar[0]) } else { format!("{} are", planar.join(", ")) }
    );
    let n = spec.chain.configurations().as_f64();
    let memory = a.memory.bytes();
    match a.method {
        MethodArg::Enumerate => run_enumerate(rep, &spec, &a.out, a.max_configurations, memory),
        MethodArg::Auto if n <= AUTO_ENUMERATE_MAX => {
            rep.say("chose exact enumeration (at most 2^30 configurations)");
            run_enumerate(rep, &spec, &a.out, a.max_configurations, memory)
        }
        MethodArg::Auto => {
            rep.say("chose discrete convolution (more than 2^30 configurations)");
            run_discrete(rep, &spec, &a.out, a)
        }
        MethodArg::Discrete => run_discrete(rep, &spec, &a.out, a),
        MethodArg::Sample => run_sample(rep, &spec, &a.out, a.samples, a.seed, memory),
        MethodArg::Hermite => anyhow::bail!(
            "{}: --method hermite is planar only; spatial specs (space = \"SE3\") take auto, enumerate, sample and discrete",
            spec.source
        ),
    }
}

/// One row of a spatial `compare`.
#[derive(Debug, serde::Serialize)]
struct CompareRow {
    method: String,
    settings: serde_json::Value,
    seconds: f64,
    mass: f64,
    /// Relative L1 distance of the position marginal from the reference's.
    relative_l1_position: f64,
    /// The row's own expected relative L1 sampling noise (Monte Carlo rows).
    noise_l1_position: Option<f64>,
}

/// What a spatial method computed for `compare`: the position marginal and its noise.
struct Computed3 {
    position: wsdensity::spatial::histogram::PositionMarginal,
    noise: Option<f64>,
    seconds: f64,
}

/// A method `compare` runs on a spatial spec.
#[derive(Debug, Clone, Copy)]
enum Method3 {
    Enumerate,
    Sample { samples: u64, seed: u64 },
    Discrete { model: wsdensity::spatial::convolution::Model, factor_level: Option<u32> },
}

impl Method3 {
    fn name(&self) -> &'static str {
        match self {
            Method3::Enumerate => "enumerate",
            Method3::Sample { .. } => "sample",
            Method3::Discrete { .. } => "discrete",
        }
    }

    fn settings(&self) -> serde_json::Value {
        match self {
            Method3::Enumerate => serde_json::json!({}),
            Method3::Sample { samples, seed } => serde_json::json!({ "samples": samples, "seed": seed }),
            Method3::Discrete { model, factor_level } => {
                serde_json::json!({ "model": model, "factor_level": factor_level })
            }
        }
    }

    fn label(&self) -> String {
        match self {
            Method3::Enumerate => "exact".into(),
            Method3::Sample { samples, .. } => format!("Monte Carlo {samples:.0e}"),
            Method3::Discrete { model, factor_level } => format!(
                "discrete {}{}",
                serde_json::to_value(model).ok().and_then(|v| v.as_str().map(String::from)).unwrap_or_default(),
                factor_level.map(|l| format!(" level {l}")).unwrap_or_default()
            ),
        }
    }

    fn run(&self, rep: &Reporter, spec: &SpatialSpec, a: &super::CompareArgs) -> anyhow::Result<Computed3> {
        let memory = a.memory.bytes();
        let t = Instant::now();
        let (position, noise) = match *self {
            Method3::Enumerate => {
                let h = rep.with_progress("enumerate", |p| {
                    enumerate(
                        &spec.chain,
                        spec.spacing,
                        spec.orientation,
                        &SpatialEnumerateOptions { memory_limit: memory, progress: Some(p), ..Default::default() },
                    )
                })?;
                (h.position(), None)
            }
            Method3::Sample { samples, seed } => {
                let s = rep.with_progress("sample", |p| {
                    sample(
                        &spec.chain,
                        spec.spacing,
                        spec.orientation,
                        &SpatialSampleOptions { samples, seed, memory_limit: memory, progress: Some(p) },
                    )
                })?;
                (s.histogram.position(), Some(s.noise_l1_position))
            }
            Method3::Discrete { model, factor_level } => {
                let d = rep.with_progress("discrete", |p| {
                    discrete(
                        &spec.chain,
                        spec.spacing,
                        spec.orientation,
                        &SpatialConvolutionOptions {
                            model,
                            factor_level,
                            memory_limit: memory,
                            progress: Some(p),
                            ..Default::default()
                        },
                    )
                })?;
                (d.position, None)
            }
        };
        Ok(Computed3 { position, noise, seconds: t.elapsed().as_secs_f64() })
    }
}

/// The methods a spatial `compare` runs besides its reference: exact enumeration when
/// affordable (and not the reference), Monte Carlo with 10^7 samples, and the discrete
/// convolution in both models (bin-mean also with the factors one orientation level finer than
/// the output, the default of chains that need full products).
fn spatial_methods(spec: &SpatialSpec, reference: Method3, seed: u64) -> Vec<Method3> {
    use wsdensity::spatial::convolution::{DEFAULT_FACTOR_LEVELS, Model};
    let mut out = Vec::new();
    if !matches!(reference, Method3::Enumerate) && spec.chain.configurations().as_f64() <= AUTO_ENUMERATE_MAX {
        out.push(Method3::Enumerate);
    }
    out.push(Method3::Sample { samples: 10_000_000, seed: seed + 1 });
    out.push(Method3::Discrete { model: Model::BinCentre, factor_level: None });
    out.push(Method3::Discrete { model: Model::BinMean, factor_level: None });
    let coarser = spec.orientation.level + DEFAULT_FACTOR_LEVELS;
    out.push(Method3::Discrete { model: Model::BinMean, factor_level: Some(coarser) });
    out
}

/// `compare` for a spatial spec: the reference (exact enumeration up to 2^30 configurations,
/// Monte Carlo with `--samples` beyond), then every method of [`spatial_methods`] against it
/// (relative L1 of the position marginals); writes compare.md, compare.json and compare.png
/// (the position marginals projected on xy), all or nothing.
pub fn compare(rep: &Reporter, a: &super::CompareArgs) -> anyhow::Result<()> {
    use std::fmt::Write as _;
    let spec = load(&a.spec)?;
    prepare_dir(&a.out).with_context(|| format!("cannot use output directory {}", a.out.display()))?;
    let count = spec.chain.configurations();
    let reference = if count.as_f64() <= AUTO_ENUMERATE_MAX {
        Method3::Enumerate
    } else {
        Method3::Sample { samples: a.samples, seed: a.seed }
    };
    rep.say(format!("{}: {count} configurations (SE3); reference: {}", spec.name, reference.label()));
    let r = reference.run(rep, &spec, a).with_context(|| format!("{}: cannot compute the reference", spec.source))?;
    let mut panels = vec![(format!("reference: {}", reference.label()), xy_panel(&r.position)?)];
    let mut rows = Vec::new();
    for m in spatial_methods(&spec, reference, a.seed) {
        let c = match m.run(rep, &spec, a) {
            Ok(c) => c,
            Err(e) => {
                rep.say(format!("  {}: skipped ({e:#})", m.label()));
                continue;
            }
        };
        let row = CompareRow {
            method: m.name().into(),
            settings: m.settings(),
            seconds: c.seconds,
            mass: c.position.mass_sum() * c.position.log_factor.exp(),
            relative_l1_position: c.position.relative_l1(&r.position),
            noise_l1_position: c.noise,
        };
        rep.say(format!(
            "  {}: {:.3} s, rel. L1 position {:.3}%{}",
            m.label(),
            row.seconds,
            100.0 * row.relative_l1_position,
            row.noise_l1_position.map(|n| format!(" (expected noise {:.3}%)", 100.0 * n)).unwrap_or_default()
        ));
        panels.push((m.label(), xy_panel(&c.position)?));
        rows.push(row);
    }
    let mut md = String::new();
    let _ = writeln!(md, "# Method comparison: {} (SE3)\n", spec.name);
    let _ = writeln!(
        md,
        "Configurations: {count}. Grid: dx = {}, dy = {}, dz = {}, orientation level {} ({} cells). Reference: {} ({:.2} s){}.\n",
        spec.spacing.dx,
        spec.spacing.dy,
        spec.spacing.dz,
        spec.orientation.level,
        spec.orientation.len(),
        reference.label(),
        r.seconds,
        r.noise
            .map(|n| format!(", whose own expected relative L1 noise is {:.3}% (position marginal)", 100.0 * n))
            .unwrap_or_default()
    );
    let _ = writeln!(md, "| method | settings | seconds | mass | rel. L1 position | expected noise |");
    let _ = writeln!(md, "|---|---|---|---|---|---|");
    for row in &rows {
        let _ = writeln!(
            md,
            "| {} | `{}` | {:.3} | {:.6e} | {:.3}% | {} |",
            row.method,
            row.settings,
            row.seconds,
            row.mass,
            100.0 * row.relative_l1_position,
            row.noise_l1_position.map(|n| format!("{:.3}%", 100.0 * n)).unwrap_or_else(|| "—".into())
        );
    }
    let _ = writeln!(
        md,
        "\nRelative L1: `Σ|est − ref| / Σ|ref|` over the voxels of the position marginal ({}); it includes the reference's own noise. Rerun: `wsdensity compare {} --samples {} --seed {}`.",
        super::result::doc_link(&a.out, "docs/se3.md", "se3.md"),
        a.spec.spec.as_ref().map(|p| p.display().to_string()).unwrap_or_default(),
        a.samples,
        a.seed
    );
    let json = serde_json::json!({
        "spec": spec.name,
        "space": "SE3",
        "configurations": count.to_string(),
        "reference": {
            "method": reference.name(),
            "settings": reference.settings(),
            "seconds": r.seconds,
            "noise_l1_position": r.noise,
        },
        "rows": rows,
    });
    let mut files = AtomicFiles::new();
    files.write(&a.out.join("compare.md"), md.as_bytes())?;
    files.write(&a.out.join("compare.json"), format!("{}\n", serde_json::to_string_pretty(&json)?).as_bytes())?;
    let panels: Vec<_> = panels.into_iter().map(|(l, (v, g, lf))| (l, v, g, lf)).collect();
    let png = wsdensity::render::side_by_side(&panels, &format!("{}: position marginals projected on xy", spec.name));
    files.write_picture(&a.out.join("compare.png"), png)?;
    files.commit()?;
    rep.say(format!("wrote {}/{{compare.md, compare.json, compare.png}}", a.out.display()));
    Ok(())
}

/// The position marginal projected on xy (frames per length², times `e^log_factor`), its planar
/// grid and its log factor: a panel of the comparison picture.
fn xy_panel(
    p: &wsdensity::spatial::histogram::PositionMarginal,
) -> anyhow::Result<(ndarray::Array2<f64>, wsdensity::grid::Grid, f64)> {
    use wsdensity::grid::{Grid, Spacing};
    let g = p.voxels;
    let values = p.mass.sum_axis(ndarray::Axis(2)) / (g.spacing.dx * g.spacing.dy);
    let grid = Grid::new(Spacing { dx: g.spacing.dx, dy: g.spacing.dy, angles: 1 }, g.i0, g.nx, g.j0, g.ny)?;
    Ok((values, grid, p.log_factor))
}
