//! Series-file commands: `fit`, `evaluate`, and the series forms of `convolve` and `power`.

use super::commands::{Outcome, load_spec, write_result};
use super::report::Reporter;
use super::{ConvolveArgs, EvaluateArgs, FitArgs, PowerArgs};
use anyhow::Context;
use serde_json::json;
use std::path::Path;
use std::time::Instant;
use wsdensity::grid::{Grid, Spacing};
use wsdensity::hermite::{Series, Sizes, read_series_file, write_series};
use wsdensity::manipulator::Count;
use wsdensity::output::read_histogram;
use wsdensity::workspace::{Limits, fit_chain, power_steps, resolve_scale};

/// True when `path` names a series file: a `.json` file other than a result's `density.json`
/// (its contents are validated by the series reader, which names what is wrong).
pub fn is_series_file(path: &Path) -> bool {
    path.extension().is_some_and(|e| e == "json")
        && path.file_name().is_some_and(|n| n != "density.json")
        && !path.is_dir()
}

/// The configuration count a series file records in its provenance, if any.
fn count_of(prov: &serde_json::Value) -> Option<Count> {
    let log10 = prov.get("log10_configurations")?.as_f64()?;
    let exact = prov.get("configurations").and_then(|c| c.as_str()).and_then(|s| s.parse::<u128>().ok());
    Some(Count { exact, ln: log10 * std::f64::consts::LN_10 })
}

fn count_json(c: Option<Count>) -> (serde_json::Value, serde_json::Value) {
    match c {
        Some(c) => (json!(c.exact.map(|n| n.to_string())), json!(c.log10())),
        None => (serde_json::Value::Null, serde_json::Value::Null),
    }
}

pub fn fit(rep: &Reporter, a: &FitArgs) -> anyhow::Result<()> {
    let spec = load_spec(&a.spec)?;
    let sizes = Sizes::cube(a.order);
    sizes.validate("--order")?;
    let l = resolve_scale(&spec.chain, sizes, a.scale.0);
    let count = spec.chain.configurations();
    rep.say(format!("fitting N = {} terms per axis at L = {l:.6} to the {} frames of {}", a.order, count, spec.name));
    let start = Instant::now();
    let series = rep
        .with_progress("fitting", |p| {
            let limits = Limits { max_configurations: a.max_configurations, progress: Some(p), ..Limits::default() };
            fit_chain(&spec.chain, sizes, a.scale.0, &limits)
        })
        .with_context(|| format!("{}: cannot fit", spec.source))?;
    let seconds = start.elapsed().as_secs_f64();
    let (c, l10) = count_json(Some(count));
    let prov = json!({
        "operation": "fit-frames", "spec": spec.name, "order": a.order, "scale": l,
        "configurations": c, "log10_configurations": l10, "seconds": seconds,
        "tool_version": env!("CARGO_PKG_VERSION"),
    });
    write_series(&a.out, &series, &prov)?;
    rep.say(format!(
        "{seconds:.3} s; series mass {:.6e} (configurations {:.6e}); wrote {}",
        series.mass(),
        count.as_f64(),
        a.out.display()
    ));
    Ok(())
}

/// The default evaluation grid of a series: centred on the origin, wide enough for the
/// Hermite functions' support (`(sqrt(2N + 1) + 3)·L` each side).
fn default_grid(series: &Series, dx: f64, angles: usize) -> anyhow::Result<Grid> {
    let spacing = Spacing { dx, dy: dx, angles };
    spacing.validate("evaluate")?;
    let n = series.sizes().nx.max(series.sizes().ny) as f64;
    let half = ((2.0 * n + 1.0).sqrt() + 3.0) * series.scale();
    let b = wsdensity::grid::Bounds { x_min: -half, x_max: half, y_min: -half, y_max: half };
    Ok(Grid::covering(spacing, &b, 0))
}

pub fn evaluate(rep: &Reporter, a: &EvaluateArgs) -> anyhow::Result<()> {
    let file = read_series_file(&a.series)?;
    let grid = match &a.like {
        Some(p) => read_histogram(p)?.0.grid,
        None => default_grid(&file.series, a.dx, a.angles)?,
    };
    grid.check_memory(2, a.limits.memory_limit << 20, "series evaluation")?;
    let start = Instant::now();
    let hist = file.series.bin_averages(&grid);
    let seconds = start.elapsed().as_secs_f64();
    let count = count_of(&file.provenance).unwrap_or(Count { exact: None, ln: file.series.log_mass() });
    rep.say(format!(
        "bin averages on {} × {} × {} bins in {seconds:.3} s; mass on the grid {:.6e} (series mass {:.6e})",
        grid.nx,
        grid.ny,
        grid.n_theta(),
        hist.mass(),
        file.series.mass()
    ));
    let name = file.provenance.get("spec").and_then(|s| s.as_str()).unwrap_or("series").to_string();
    let o = Outcome {
        name,
        count,
        hist: &hist,
        method: "hermite-evaluate",
        settings: json!({ "series": a.series, "provenance": file.provenance }),
        samples: None,
        noise: None,
        seconds,
    };
    write_result(&a.out, &o)?;
    rep.say(format!("wrote {}", a.out.display()));
    Ok(())
}

fn cut(truncate: Option<usize>) -> anyhow::Result<Option<Sizes>> {
    truncate
        .map(|n| {
            let s = Sizes::cube(n);
            s.validate("--truncate")?;
            Ok(s)
        })
        .transpose()
}

pub fn convolve(rep: &Reporter, a: &ConvolveArgs) -> anyhow::Result<()> {
    let fa = read_series_file(&a.a)?;
    let fb = read_series_file(&a.b)?;
    let start = Instant::now();
    let mut c = wsdensity::hermite::convolve(&fa.series, &fb.series);
    if let Some(s) = cut(a.opts.truncate)? {
        c = c.truncate(s);
    }
    let seconds = start.elapsed().as_secs_f64();
    let count = count_of(&fa.provenance).zip(count_of(&fb.provenance)).map(|(x, y)| x.times(&y));
    let (cc, l10) = count_json(count);
    let sz = c.sizes();
    let prov = json!({
        "operation": "convolve", "a": a.a, "b": a.b, "truncate": a.opts.truncate,
        "spec": format!("({}) * ({})", fa.provenance.get("spec").and_then(|s| s.as_str()).unwrap_or("?"), fb.provenance.get("spec").and_then(|s| s.as_str()).unwrap_or("?")),
        "configurations": cc, "log10_configurations": l10, "seconds": seconds, "tool_version": env!("CARGO_PKG_VERSION"),
    });
    write_series(&a.opts.out, &c, &prov)?;
    rep.say(format!(
        "convolved in {seconds:.4} s: {}×{}×{} terms at L = {:.6}; mass {:.6e}; wrote {}",
        sz.nx,
        sz.ny,
        sz.nk,
        c.scale(),
        c.mass(),
        a.opts.out.display()
    ));
    Ok(())
}

pub fn power(rep: &Reporter, a: &PowerArgs) -> anyhow::Result<()> {
    let fa = read_series_file(&a.a)?;
    let start = Instant::now();
    let c = wsdensity::hermite::power(&fa.series, a.times as u64, cut(a.opts.truncate)?)?;
    let seconds = start.elapsed().as_secs_f64();
    let count = count_of(&fa.provenance).map(|x| x.pow(a.times));
    let (cc, l10) = count_json(count);
    let sz = c.sizes();
    let prov = json!({
        "operation": "power", "a": a.a, "times": a.times, "truncate": a.opts.truncate,
        "spec": format!("({})^{}", fa.provenance.get("spec").and_then(|s| s.as_str()).unwrap_or("?"), a.times),
        "configurations": cc, "log10_configurations": l10, "seconds": seconds, "tool_version": env!("CARGO_PKG_VERSION"),
    });
    write_series(&a.opts.out, &c, &prov)?;
    rep.say(format!(
        "{} convolution(s) in {seconds:.4} s: {}×{}×{} terms at L = {:.6}; log mass {:.4}; wrote {}",
        power_steps(a.times),
        sz.nx,
        sz.ny,
        sz.nk,
        c.scale(),
        c.log_mass(),
        a.opts.out.display()
    ));
    Ok(())
}
