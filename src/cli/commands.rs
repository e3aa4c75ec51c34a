//! One function per subcommand: typed options in, library calls, a report out.

use super::report::Reporter;
use super::{
    ConvolveArgs, DiffArgs, EnumerateArgs, InfoArgs, MethodArg, PowerArgs, SampleArgs, SpecArg, WorkspaceArgs,
};
use anyhow::Context;
use std::path::Path;
use std::time::Instant;
use wsdensity::enumerate::{chain_grid, check_enumerable};
use wsdensity::histogram::Histogram;
use wsdensity::manipulator::{Chain, Count};
use wsdensity::output::{AtomicFiles, Metadata, prepare_dir, read_histogram, write_density, write_metadata};
use wsdensity::spec::Spec;
use wsdensity::workspace::{Limits as WsLimits, Method, choose};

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
    rep.say(format!("`wsdensity workspace` would use: {}", choose(chain).describe()));
    Ok(())
}

/// What a computing command hands to [`write_result`].
pub struct Outcome<'a> {
    /// Name recorded as `spec`.
    pub name: String,
    /// Configuration count.
    pub count: Count,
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
    let count = o.count;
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
        spec: o.name.clone(),
        tool_version: env!("CARGO_PKG_VERSION").to_string(),
    };
    let mut files = AtomicFiles::new();
    write_density(&mut files, dir, &hist)?;
    write_metadata(&mut files, dir, &meta)?;
    wsdensity::output::write_pictures(&mut files, dir, &hist, &format!("{} — {}", o.name, o.method))?;
    files.commit()?;
    Ok(())
}

pub fn enumerate(rep: &Reporter, a: &EnumerateArgs) -> anyhow::Result<()> {
    let spec = load_spec(&a.spec)?;
    let limits = WsLimits {
        max_configurations: a.max_configurations,
        memory_limit: a.limits.memory_limit << 20,
        progress: None,
    };
    run_method(rep, &spec, Method::Enumerate, limits, &a.out)
}

pub fn sample(rep: &Reporter, a: &SampleArgs) -> anyhow::Result<()> {
    let spec = load_spec(&a.spec)?;
    let limits = WsLimits { memory_limit: a.limits.memory_limit << 20, ..WsLimits::default() };
    run_method(rep, &spec, Method::Sample { samples: a.samples, seed: a.seed }, limits, &a.out)
}

/// The method the arguments ask for (`auto` resolved by [`wsdensity::workspace::choose`]).
pub fn method_of(a: &WorkspaceArgs, chain: &Chain) -> Method {
    let segment = a.segment.unwrap_or(0);
    match a.method {
        MethodArg::Auto => choose(chain),
        MethodArg::Enumerate => Method::Enumerate,
        MethodArg::Sample => Method::Sample { samples: a.samples, seed: a.seed },
        MethodArg::Discrete => Method::Discrete {
            segment,
            refine: a.refine,
            refine_theta: a.refine_theta.unwrap_or(0),
            kernel: a.kernel.into(),
        },
        MethodArg::Hermite => Method::Hermite {
            segment,
            order: a.hermite.order,
            scale: a.hermite.scale.0,
            truncate: a.hermite.truncate,
            truncation: a.hermite.truncation.into(),
            exact_frames: a.hermite.exact_frames,
        },
    }
}

pub fn workspace(rep: &Reporter, a: &WorkspaceArgs) -> anyhow::Result<()> {
    let spec = load_spec(&a.spec)?;
    if a.paper {
        return super::paper::reproduce(rep, a, &spec);
    }
    let method = method_of(a, &spec.chain);
    if a.method == MethodArg::Auto {
        rep.say(format!("chose {} (the rule: `wsdensity workspace --help`)", method.describe()));
    }
    let limits = WsLimits {
        max_configurations: a.max_configurations,
        memory_limit: a.limits.memory_limit << 20,
        progress: None,
    };
    run_method(rep, &spec, method, limits, &a.out)
}

/// Computes the workspace of `spec` by `method` (with a progress bar), reports it and writes
/// the result directory `out`.
fn run_method(rep: &Reporter, spec: &Spec, method: Method, limits: WsLimits, out: &Path) -> anyhow::Result<()> {
    let count = spec.chain.configurations();
    rep.say(format!("{}: {} configurations; {}", spec.name, count, method.describe()));
    let ws = rep
        .with_progress(method.name(), |p| {
            wsdensity::workspace::workspace(
                &spec.chain,
                spec.spacing,
                method,
                &WsLimits { progress: Some(p), ..limits },
            )
        })
        .with_context(|| format!("{}: cannot compute the workspace", spec.source))?;
    let rate = match ws.method {
        Method::Enumerate => format!(" ({:.3e} frames/s)", count.as_f64() / ws.seconds),
        Method::Sample { samples, .. } => format!(" ({:.3e} samples/s)", samples as f64 / ws.seconds),
        _ => format!(", {} convolution(s)", ws.convolutions),
    };
    rep.say(format!(
        "{:.3} s{rate}; grid {} × {} × {}; mass {:.6e} (configurations {:.6e})",
        ws.seconds,
        ws.histogram.grid.nx,
        ws.histogram.grid.ny,
        ws.histogram.grid.n_theta(),
        ws.histogram.mass(),
        count.as_f64()
    ));
    if let Some((n3, nxy)) = ws.noise {
        rep.say(format!("expected relative L1 noise: {:.3}% (3-D), {:.3}% (xy-marginal)", 100.0 * n3, 100.0 * nxy));
    }
    let o = Outcome {
        name: spec.name.clone(),
        count,
        hist: &ws.histogram,
        method: ws.method.name(),
        settings: ws.method.settings(),
        samples: match ws.method {
            Method::Sample { samples, .. } => Some(samples),
            _ => None,
        },
        noise: ws.noise,
        seconds: ws.seconds,
    };
    write_result(out, &o)?;
    rep.say(format!("wrote {}/{{density.npy, density.json, xy.png, theta.png}}", out.display()));
    Ok(())
}

/// The configuration count recorded in a result's metadata.
fn count_of(meta: &Metadata) -> Count {
    let exact = meta.configurations.as_ref().and_then(|s| s.parse::<u128>().ok());
    Count { exact, ln: meta.log10_configurations * std::f64::consts::LN_10 }
}

pub fn convolve(rep: &Reporter, a: &ConvolveArgs) -> anyhow::Result<()> {
    match (super::series::is_series_file(&a.a), super::series::is_series_file(&a.b)) {
        (true, true) => return super::series::convolve(rep, a),
        (false, false) => {}
        _ => anyhow::bail!(
            "cannot convolve a series file with a histogram: {} and {} must both be series files or both result directories",
            a.a.display(),
            a.b.display()
        ),
    }
    let (ha, ma) = read_histogram(&a.a)?;
    let (hb, mb) = read_histogram(&a.b)?;
    let opts = a.opts.convolution();
    let start = Instant::now();
    let h = wsdensity::convolution::convolve(&ha, &hb, &opts)
        .with_context(|| format!("cannot convolve {} with {}", a.a.display(), a.b.display()))?;
    let seconds = start.elapsed().as_secs_f64();
    rep.say(format!(
        "convolved in {seconds:.3} s; grid {} × {} × {}; mass {:.6e}",
        h.grid.nx,
        h.grid.ny,
        h.grid.n_theta(),
        h.mass()
    ));
    let o = Outcome {
        name: format!("({}) * ({})", ma.spec, mb.spec),
        count: count_of(&ma).times(&count_of(&mb)),
        hist: &h,
        method: "discrete-convolve",
        settings: serde_json::json!({ "kernel": wsdensity::workspace::kernel_name(opts.kernel), "a": a.a, "b": a.b }),
        samples: None,
        noise: None,
        seconds,
    };
    write_result(&a.opts.out, &o)?;
    rep.say(format!("wrote {}", a.opts.out.display()));
    Ok(())
}

pub fn power(rep: &Reporter, a: &PowerArgs) -> anyhow::Result<()> {
    if a.times == 0 {
        anyhow::bail!("--times must be at least 1, got 0");
    }
    if super::series::is_series_file(&a.a) {
        return super::series::power(rep, a);
    }
    let (ha, ma) = read_histogram(&a.a)?;
    let opts = a.opts.convolution();
    let start = Instant::now();
    let h = wsdensity::convolution::power(&ha, a.times, &opts)
        .with_context(|| format!("cannot power {}", a.a.display()))?;
    let seconds = start.elapsed().as_secs_f64();
    rep.say(format!(
        "{} convolution(s) in {seconds:.3} s; grid {} × {} × {}",
        wsdensity::workspace::power_steps(a.times),
        h.grid.nx,
        h.grid.ny,
        h.grid.n_theta()
    ));
    let o = Outcome {
        name: format!("({})^{}", ma.spec, a.times),
        count: count_of(&ma).pow(a.times),
        hist: &h,
        method: "discrete-power",
        settings: serde_json::json!({ "kernel": wsdensity::workspace::kernel_name(opts.kernel), "times": a.times, "a": a.a }),
        samples: None,
        noise: None,
        seconds,
    };
    write_result(&a.opts.out, &o)?;
    rep.say(format!("wrote {}", a.opts.out.display()));
    Ok(())
}

/// Prints the distance of one result from another (always, even with `--quiet`: it is the output).
pub fn diff(a: &DiffArgs) -> anyhow::Result<()> {
    let (est, me) = read_histogram(&a.estimate)?;
    let (reference, mr) = read_histogram(&a.reference)?;
    wsdensity::convolution::check_compatible(&est.grid, &reference.grid)
        .with_context(|| format!("cannot compare {} with {}", a.estimate.display(), a.reference.display()))?;
    println!("estimate:  {} ({}, {})", a.estimate.display(), me.spec, me.method);
    println!("reference: {} ({}, {})", a.reference.display(), mr.spec, mr.method);
    println!("relative L1, xy-marginal: {:.4}%", 100.0 * est.relative_l1_xy(&reference));
    println!("relative L1, 3-D:         {:.4}%", 100.0 * est.relative_l1(&reference));
    let ratio = (est.log_mass() - reference.log_mass()).exp_m1();
    println!("mass: {:.6e} (reference {:.6e}, ratio − 1 = {ratio:+.3e})", est.mass(), reference.mass());
    println!(
        "negative mass: {:.3e} of the total",
        est.negative_value_mass() / est.value_mass().abs().max(f64::MIN_POSITIVE)
    );
    Ok(())
}
