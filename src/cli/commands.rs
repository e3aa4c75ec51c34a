//! One function per subcommand: typed options in, library calls, a report out.

use super::report::Reporter;
use super::{EnumerateArgs, InfoArgs, SampleArgs, SpecArg};
use anyhow::Context;
use std::path::Path;
use std::time::Instant;
use wsdensity::enumerate::{EnumerateOptions, chain_grid, check_enumerable};
use wsdensity::histogram::Histogram;
use wsdensity::manipulator::Chain;
use wsdensity::output::{AtomicFiles, Metadata, prepare_dir, write_density, write_metadata};
use wsdensity::sample::SampleOptions;
use wsdensity::spec::Spec;

/// Loads the spec named on the command line, or the built-in paper manipulator.
pub fn load_spec(arg: &SpecArg) -> anyhow::Result<Spec> {
    Ok(match &arg.spec {
        Some(p) => Spec::from_file(p)?,
        None => Spec::paper(),
    })
}

fn mib(bytes: u64) -> f64 {
    bytes as f64 / 1048576.0
}

/// Groups consecutive repeats of one module: `(first index, count, module)`.
fn runs(chain: &Chain) -> Vec<(usize, usize, &wsdensity::manipulator::Module)> {
    let mut out: Vec<(usize, usize, &wsdensity::manipulator::Module)> = Vec::new();
    for (i, m) in chain.modules.iter().enumerate() {
        match out.last_mut() {
            Some((_, n, last)) if std::ptr::eq(*last, m.as_ref()) => *n += 1,
            _ => out.push((i, 1, m)),
        }
    }
    out
}

pub fn info(rep: &Reporter, a: &InfoArgs) -> anyhow::Result<()> {
    let spec = load_spec(&a.spec)?;
    let chain = &spec.chain;
    rep.say(format!("spec: {} ({})", spec.name, spec.source));
    rep.say(format!("chain: {} modules, base first", chain.len()));
    for (first, n, m) in runs(chain) {
        let kind = match &m.kind {
            wsdensity::manipulator::ModuleKind::Truss { width, mirrored } => {
                format!("truss, width {width}{}", if *mirrored { ", mirrored" } else { "" })
            }
            wsdensity::manipulator::ModuleKind::Revolute { length } => format!("revolute, length {length}"),
            k => k.name().to_string(),
        };
        let range = if n == 1 { format!("{}", first + 1) } else { format!("{}–{}", first + 1, first + n) };
        rep.say(format!("  {range:>7}  {} ({kind}): {} states", m.name, m.len()));
    }
    let count = chain.configurations();
    rep.say(format!("configurations: {count} (log10 = {:.4})", count.log10()));
    let grid = chain_grid(chain, spec.spacing);
    let s = grid.spacing;
    rep.say(format!("grid: dx = {}, dy = {}, {} angles (dθ = {:.5} rad)", s.dx, s.dy, s.angles, s.dtheta()));
    rep.say(format!(
        "extent: x bins {}..={} (x ∈ [{:.4}, {:.4}]), y bins {}..={} (y ∈ [{:.4}, {:.4}]): {} × {} × {} bins",
        grid.i0,
        grid.i0 + grid.nx as i64 - 1,
        grid.x_centre(0) - s.dx / 2.0,
        grid.x_centre(grid.nx - 1) + s.dx / 2.0,
        grid.j0,
        grid.j0 + grid.ny as i64 - 1,
        grid.y_centre(0) - s.dy / 2.0,
        grid.y_centre(grid.ny - 1) + s.dy / 2.0,
        grid.nx,
        grid.ny,
        s.angles
    ));
    let threads = rayon::current_num_threads() as u64;
    rep.say(format!(
        "memory: {:.1} MiB per density array; enumeration or sampling needs about {:.1} MiB ({} threads)",
        mib(grid.bytes_f64()),
        mib(grid.bytes_f64() * (threads + 2)),
        threads
    ));
    match check_enumerable(chain, wsdensity::enumerate::DEFAULT_MAX_CONFIGURATIONS) {
        Ok(()) => rep.say("exact enumeration: possible (`wsdensity enumerate`)"),
        Err(e) => rep.say(format!("exact enumeration: not by default: {e}")),
    }
    Ok(())
}

/// What a computing command hands to [`write_result`].
pub struct Outcome<'a> {
    pub spec: &'a Spec,
    pub hist: &'a Histogram,
    pub method: &'a str,
    pub settings: serde_json::Value,
    pub samples: Option<u64>,
    pub noise: Option<(f64, f64)>,
    pub seconds: f64,
}

/// Writes density.npy, density.json and the pictures into `dir`, all or nothing.
pub fn write_result(dir: &Path, o: &Outcome) -> anyhow::Result<()> {
    prepare_dir(dir).with_context(|| format!("cannot use output directory {}", dir.display()))?;
    let mut hist = o.hist.clone();
    hist.absorb_factor();
    let count = o.spec.chain.configurations();
    let meta = Metadata {
        grid: hist.grid.into(),
        configurations: count.exact.map(|n| n.to_string()),
        log10_configurations: count.log10(),
        method: o.method.to_string(),
        settings: o.settings.clone(),
        samples: o.samples,
        noise_l1: o.noise.map(|n| n.0),
        noise_l1_xy: o.noise.map(|n| n.1),
        mass: hist.mass(),
        log_factor: hist.log_factor,
        seconds: o.seconds,
        spec: o.spec.name.clone(),
        tool_version: env!("CARGO_PKG_VERSION").to_string(),
    };
    let mut files = AtomicFiles::new();
    write_density(&mut files, dir, &hist)?;
    write_metadata(&mut files, dir, &meta)?;
    wsdensity::output::write_pictures(&mut files, dir, &hist, &format!("{} — {}", o.spec.name, o.method))?;
    files.commit()?;
    Ok(())
}

pub fn enumerate(rep: &Reporter, a: &EnumerateArgs) -> anyhow::Result<()> {
    let spec = load_spec(&a.spec)?;
    let count = spec.chain.configurations();
    rep.say(format!("enumerating {} configurations of {}", count, spec.name));
    let start = Instant::now();
    let hist = rep
        .with_progress("enumerating", |p| {
            let opts = EnumerateOptions {
                max_configurations: a.max_configurations,
                memory_limit: a.limits.memory_limit << 20,
                progress: Some(p),
            };
            wsdensity::enumerate::enumerate(&spec.chain, spec.spacing, &opts)
        })
        .with_context(|| format!("{}: cannot enumerate", spec.source))?;
    let seconds = start.elapsed().as_secs_f64();
    rep.say(format!(
        "{:.3} s ({:.3e} frames/s); grid {} × {} × {}; mass {:.6e}",
        seconds,
        count.as_f64() / seconds,
        hist.grid.nx,
        hist.grid.ny,
        hist.grid.n_theta(),
        hist.mass()
    ));
    let settings = serde_json::json!({ "max_configurations": a.max_configurations });
    write_result(
        &a.out,
        &Outcome { spec: &spec, hist: &hist, method: "enumerate", settings, samples: None, noise: None, seconds },
    )?;
    rep.say(format!("wrote {}/{{density.npy, density.json, xy.png, theta.png}}", a.out.display()));
    Ok(())
}

pub fn sample(rep: &Reporter, a: &SampleArgs) -> anyhow::Result<()> {
    let spec = load_spec(&a.spec)?;
    rep.say(format!(
        "sampling {} of {} configurations of {} (seed {})",
        a.samples,
        spec.chain.configurations(),
        spec.name,
        a.seed
    ));
    let start = Instant::now();
    let s = rep
        .with_progress("sampling", |p| {
            let opts = SampleOptions {
                samples: a.samples,
                seed: a.seed,
                memory_limit: a.limits.memory_limit << 20,
                progress: Some(p),
            };
            wsdensity::sample::sample(&spec.chain, spec.spacing, &opts)
        })
        .with_context(|| format!("{}: cannot sample", spec.source))?;
    let seconds = start.elapsed().as_secs_f64();
    rep.say(format!(
        "{:.3} s ({:.3e} samples/s); expected relative L1 noise: {:.3}% (3-D), {:.3}% (xy-marginal)",
        seconds,
        a.samples as f64 / seconds,
        100.0 * s.noise_l1,
        100.0 * s.noise_l1_xy
    ));
    let settings = serde_json::json!({ "seed": a.seed });
    let o = Outcome {
        spec: &spec,
        hist: &s.histogram,
        method: "sample",
        settings,
        samples: Some(a.samples),
        noise: Some((s.noise_l1, s.noise_l1_xy)),
        seconds,
    };
    write_result(&a.out, &o)?;
    rep.say(format!("wrote {}/{{density.npy, density.json, xy.png, theta.png}}", a.out.display()));
    Ok(())
}
