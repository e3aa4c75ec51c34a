//! The histogram commands (`info`, `enumerate`, `sample`, `workspace`, the histogram forms of
//! `convolve` and `power`, `diff`): typed options in, library calls, a report out.

use super::report::{Reporter, mass_text};
use super::result::{CountRecord, Outcome, ProductSettings, load_spec, settings_json, write_result};
use super::{ConvolveArgs, DiffArgs, EnumerateArgs, InfoArgs, PowerArgs, SampleArgs, WorkspaceArgs};
use anyhow::Context;
use std::path::Path;
use std::time::Instant;
use wsdensity::cost::{Calibration, choose_within};
use wsdensity::enumerate::check_enumerable;
use wsdensity::manipulator::Chain;
use wsdensity::output::read_histogram;
use wsdensity::spec::Spec;
use wsdensity::workspace::{Limits, Method};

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
    if super::spatial::is_spatial(&a.spec)? {
        return super::spatial::info(rep, a);
    }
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
    let grid =
        chain.grid(spec.spacing).with_context(|| format!("{}: cannot lay a grid over the chain", spec.source))?;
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
    let threads = wsdensity::cost::default_threads();
    let cal = Calibration::MEASURED;
    let ladder = wsdensity::cost::candidates(chain, wsdensity::enumerate::DEFAULT_MAX_CONFIGURATIONS);
    match choose_within(chain, spec.spacing, &ladder, 1.0, threads, &cal) {
        Ok(c) => {
            rep.say(format!(
                "predicted seconds ({threads} threads, cost model `wsdensity::cost`), most accurate first:"
            ));
            for p in &c.candidates {
                rep.say(format!("  {:>9.3} s  {}", p.seconds, p.method.describe()));
            }
            let mc = Method::Sample { samples: 100_000_000, seed: 1 };
            if let Ok(p) = wsdensity::cost::predict(chain, spec.spacing, mc, threads, &cal) {
                rep.say(format!("  {:>9.3} s  {}", p.seconds, p.method.describe()));
            }
            rep.say(format!(
                "`wsdensity workspace` would use (default --time-budget 1 s): {}{}",
                c.chosen.method.describe(),
                if c.fits { "" } else { " (nothing fits 1 s: the cheapest)" }
            ));
        }
        Err(e) => rep.say(format!("predictions: none ({e})")),
    }
    Ok(())
}

pub fn enumerate(rep: &Reporter, a: &EnumerateArgs) -> anyhow::Result<()> {
    if super::spatial::is_spatial(&a.spec)? {
        return super::spatial::enumerate_cmd(rep, a);
    }
    let spec = load_spec(&a.spec)?;
    run_method(rep, &spec, Method::Enumerate, a.limits(), &a.out, None)
}

pub fn sample(rep: &Reporter, a: &SampleArgs) -> anyhow::Result<()> {
    if super::spatial::is_spatial(&a.spec)? {
        return super::spatial::sample_cmd(rep, a);
    }
    let spec = load_spec(&a.spec)?;
    let limits = (&a.memory).into();
    run_method(rep, &spec, Method::Sample { samples: a.samples, seed: a.seed }, limits, &a.out, None)
}

pub fn workspace(rep: &Reporter, a: &WorkspaceArgs) -> anyhow::Result<()> {
    if super::spatial::is_spatial(&a.spec)? {
        return super::spatial::workspace(rep, a);
    }
    anyhow::ensure!(
        a.model.is_none() && a.factor_level.is_none(),
        "{} is an option of spatial specs only (space = \"SE3\"); {} is planar",
        if a.model.is_some() { "--model" } else { "--factor-level" },
        a.spec
            .spec
            .as_ref()
            .map(|p| p.display().to_string())
            .unwrap_or_else(|| "the built-in paper manipulator".into())
    );
    let spec = load_spec(&a.spec)?;
    let (method, predicted) = match a.budget_candidates(&spec.chain) {
        Some(ladder) => {
            let threads = wsdensity::cost::default_threads();
            let cal = Calibration::MEASURED;
            let c = choose_within(&spec.chain, spec.spacing, &ladder, a.time_budget, threads, &cal)
                .with_context(|| format!("{}: cannot choose a method within the time budget", spec.source))?;
            rep.say(format!(
                "chose {}: predicted {:.2} s {} the {} s budget (--time-budget; `wsdensity info` lists the predictions)",
                c.chosen.method.describe(),
                c.chosen.seconds,
                if c.fits { "within" } else { "— nothing fits" },
                a.time_budget
            ));
            (c.chosen.method, Some(c.chosen.seconds))
        }
        None => (a.method(&spec.chain), None),
    };
    run_method(rep, &spec, method, a.limits(), &a.out, predicted)
}

/// Computes the workspace of `spec` by `method` (with a progress bar), reports it and writes
/// the result directory `out`.
fn run_method(
    rep: &Reporter,
    spec: &Spec,
    method: Method,
    limits: Limits,
    out: &Path,
    predicted: Option<f64>,
) -> anyhow::Result<()> {
    let count = spec.chain.configurations();
    rep.say(format!("{}: {} configurations; {}", spec.name, count, method.describe()));
    let ws = rep
        .with_progress(method.name(), |p| {
            wsdensity::workspace::workspace(&spec.chain, spec.spacing, method, &Limits { progress: Some(p), ..limits })
        })
        .with_context(|| format!("{}: cannot compute the workspace", spec.source))?;
    let rate = match ws.method {
        Method::Enumerate => format!(" ({:.3e} frames/s)", count.as_f64() / ws.seconds),
        Method::Sample { samples, .. } => format!(" ({:.3e} samples/s)", samples as f64 / ws.seconds),
        _ => format!(", {} convolution(s){}", ws.convolutions, if ws.exact_angles { ", exact angles" } else { "" }),
    };
    rep.say(format!(
        "{:.3} s{}{rate}; grid {} × {} × {}; mass {} (configurations {count})",
        ws.seconds,
        predicted.map(|p| format!(" (predicted {p:.3} s)")).unwrap_or_default(),
        ws.histogram.grid.nx,
        ws.histogram.grid.ny,
        ws.histogram.grid.n_theta(),
        mass_text(ws.histogram.log_mass()),
    ));
    if let Some((n3, nxy)) = ws.noise {
        rep.say(format!("expected relative L1 noise: {:.3}% (3-D), {:.3}% (xy-marginal)", 100.0 * n3, 100.0 * nxy));
    }
    if let Some(e) = &ws.error_estimate {
        rep.say(format!(
            "estimated error (relative L1): {:.3}% xy, {:.3}% 3-D — {} ({:.3} s of the total)",
            100.0 * e.xy,
            100.0 * e.three_d,
            e.how,
            e.seconds
        ));
    }
    let o = Outcome {
        name: spec.name.clone(),
        count,
        hist: &ws.histogram,
        method: ws.method.name(),
        settings: ws.settings(),
        samples: match ws.method {
            Method::Sample { samples, .. } => Some(samples),
            _ => None,
        },
        noise: ws.noise,
        error_estimate: ws.error_estimate.clone(),
        seconds: ws.seconds,
    };
    write_result(out, &o)?;
    rep.say(format!("wrote {}/{{density.npy, density.json, xy.png, theta.png}}", out.display()));
    Ok(())
}

pub fn convolve(rep: &Reporter, a: &ConvolveArgs) -> anyhow::Result<()> {
    let (ha, ma) = read_histogram(&a.a)?;
    let (hb, mb) = read_histogram(&a.b)?;
    let opts = a.opts.convolution();
    let start = Instant::now();
    let h = wsdensity::convolution::convolve(&ha, &hb, &opts)
        .with_context(|| format!("cannot convolve {} with {}", a.a.display(), a.b.display()))?;
    let seconds = start.elapsed().as_secs_f64();
    rep.say(format!(
        "convolved in {seconds:.3} s; grid {} × {} × {}; mass {}",
        h.grid.nx,
        h.grid.ny,
        h.grid.n_theta(),
        mass_text(h.log_mass())
    ));
    let o = Outcome {
        name: format!("({}) * ({})", ma.spec, mb.spec),
        count: CountRecord::of_metadata(&ma).times(&CountRecord::of_metadata(&mb)),
        hist: &h,
        method: "discrete-convolve",
        settings: settings_json(&ProductSettings::Convolve {
            kernel: wsdensity::workspace::kernel_name(opts.kernel),
            a: &a.a,
            b: &a.b,
        }),
        samples: None,
        noise: None,
        error_estimate: None,
        seconds,
    };
    write_result(&a.opts.out, &o)?;
    rep.say(format!("wrote {}", a.opts.out.display()));
    Ok(())
}

pub fn power(rep: &Reporter, a: &PowerArgs) -> anyhow::Result<()> {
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
        count: CountRecord::of_metadata(&ma).pow(a.times),
        hist: &h,
        method: "discrete-power",
        settings: settings_json(&ProductSettings::Power {
            kernel: wsdensity::workspace::kernel_name(opts.kernel),
            times: a.times,
            a: &a.a,
        }),
        samples: None,
        noise: None,
        error_estimate: None,
        seconds,
    };
    write_result(&a.opts.out, &o)?;
    rep.say(format!("wrote {}", a.opts.out.display()));
    Ok(())
}

/// Prints the distance of one result from another (always, even with `--quiet`: it is the output).
pub fn diff(a: &DiffArgs) -> anyhow::Result<()> {
    use wsdensity::spatial::output::{is_spatial_result, read_spatial_position};
    match (is_spatial_result(&a.estimate), is_spatial_result(&a.reference)) {
        (true, true) => {
            let limit = wsdensity::grid::DEFAULT_MEMORY_LIMIT;
            let (est, me) = read_spatial_position(&a.estimate, limit)?;
            let (reference, mr) = read_spatial_position(&a.reference, limit)?;
            anyhow::ensure!(
                est.voxels.spacing == reference.voxels.spacing,
                "cannot compare {} with {}: voxel spacings {:?} and {:?} differ",
                a.estimate.display(),
                a.reference.display(),
                est.voxels.spacing,
                reference.voxels.spacing
            );
            println!("estimate:  {} ({}, {})", a.estimate.display(), me.spec, me.method);
            println!("reference: {} ({}, {})", a.reference.display(), mr.spec, mr.method);
            println!("relative L1, position marginal: {}", percent(est.relative_l1(&reference)));
            println!(
                "mass: {} (reference {}, {})",
                mass_text(est.log_total()),
                mass_text(reference.log_total()),
                ratio_text(est.log_total() - reference.log_total())
            );
            return Ok(());
        }
        (false, false) => {}
        _ => anyhow::bail!(
            "cannot compare a spatial result with a planar one: {} and {}",
            a.estimate.display(),
            a.reference.display()
        ),
    }
    let (est, me) = read_histogram(&a.estimate)?;
    let (reference, mr) = read_histogram(&a.reference)?;
    wsdensity::convolution::check_compatible(&est.grid, &reference.grid)
        .with_context(|| format!("cannot compare {} with {}", a.estimate.display(), a.reference.display()))?;
    println!("estimate:  {} ({}, {})", a.estimate.display(), me.spec, me.method);
    println!("reference: {} ({}, {})", a.reference.display(), mr.spec, mr.method);
    println!("relative L1, xy-marginal: {}", percent(est.relative_l1_xy(&reference)));
    println!("relative L1, 3-D:         {}", percent(est.relative_l1(&reference)));
    println!(
        "mass: {} (reference {}, {})",
        mass_text(est.log_mass()),
        mass_text(reference.log_mass()),
        ratio_text(est.log_mass() - reference.log_mass())
    );
    println!(
        "negative mass: {:.3e} of the total",
        est.negative_value_mass() / est.value_mass().abs().max(f64::MIN_POSITIVE)
    );
    Ok(())
}

/// A relative distance as a percentage; an infinite one says why rather than printing `inf%`.
fn percent(x: f64) -> String {
    if x.is_finite() {
        format!("{:.4}%", 100.0 * x)
    } else if x.is_nan() {
        "undefined (a non-finite value)".to_string()
    } else {
        "beyond 1e308 (the estimate is more than f64 can scale times the reference)".to_string()
    }
}

/// `ratio − 1` of two masses from the difference of their logs, as a power of ten past `f64`.
fn ratio_text(d: f64) -> String {
    if d.is_finite() && d.abs() < 700.0 {
        format!("ratio − 1 = {:+.3e}", d.exp_m1())
    } else if d.is_finite() {
        format!("ratio = 10^{:.4}", d / std::f64::consts::LN_10)
    } else {
        "ratio undefined (an empty result)".to_string()
    }
}
