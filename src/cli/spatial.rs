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
