//! Series-file commands: `fit`, `evaluate`, and the series forms of `convolve` and `power`.

use super::report::{Reporter, mass_text};
use super::result::{
    EvaluateSettings, Outcome, ProvenanceSummary, SeriesOperation, SeriesProvenance, load_spec, settings_json,
    write_result,
};
use super::{ConvolveArgs, EvaluateArgs, FitArgs, PowerArgs};
use anyhow::Context;
use std::time::Instant;
use wsdensity::grid::{Grid, Spacing};
use wsdensity::hermite::{Series, Sizes, fit_chain, read_series_file, resolve_scale, write_series};
use wsdensity::manipulator::Count;
use wsdensity::output::read_histogram;
use wsdensity::workspace::{Limits, power_steps};

pub fn fit(rep: &Reporter, a: &FitArgs) -> anyhow::Result<()> {
    let spec = load_spec(&a.spec)?;
    let sizes = Sizes::cube(a.order);
    sizes.validate("--order")?;
    let l = resolve_scale(a.scale.0, sizes, || spec.chain.moments(), "--scale")?;
    let count = spec.chain.configurations();
    rep.say(format!("fitting N = {} terms per axis at L = {l:.6} to the {} frames of {}", a.order, count, spec.name));
    let start = Instant::now();
    let series = rep
        .with_progress("fitting", |p| {
            fit_chain(&spec.chain, sizes, a.scale.0, &(&Limits { progress: Some(p), ..a.limits() }).into())
        })
        .with_context(|| format!("{}: cannot fit", spec.source))?;
    let seconds = start.elapsed().as_secs_f64();
    let prov = SeriesProvenance::new(
        SeriesOperation::Fit { order: a.order, scale: l },
        spec.name.clone(),
        Some(count),
        seconds,
    );
    write_series(&a.out, &series, &prov.to_json())?;
    rep.say(format!(
        "{seconds:.3} s; series mass {} (configurations {count}); wrote {}",
        mass_text(series.log_mass()),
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
    Ok(Grid::covering(spacing, &b, 0)?)
}

pub fn evaluate(rep: &Reporter, a: &EvaluateArgs) -> anyhow::Result<()> {
    let file = read_series_file(&a.series)?;
    let grid = match &a.like {
        Some(p) => read_histogram(p)?.0.grid,
        None => default_grid(&file.series, a.dx, a.angles).with_context(|| {
            format!(
                "{}: cannot lay the default evaluation grid for a series of scale L = {:e}",
                a.series.display(),
                file.series.scale()
            )
        })?,
    };
    grid.check_memory(2, a.memory.bytes(), "series evaluation")?;
    let start = Instant::now();
    let hist = file.series.bin_averages(&grid);
    let seconds = start.elapsed().as_secs_f64();
    let summary = ProvenanceSummary::of(&file.provenance);
    let count = summary.count.count().unwrap_or(Count { exact: None, ln: file.series.log_mass() });
    rep.say(format!(
        "bin averages on {} × {} × {} bins in {seconds:.3} s; mass on the grid {} (series mass {})",
        grid.nx,
        grid.ny,
        grid.n_theta(),
        mass_text(hist.log_mass()),
        mass_text(file.series.log_mass())
    ));
    let o = Outcome {
        name: summary.spec.unwrap_or_else(|| "series".to_string()),
        count,
        hist: &hist,
        method: "hermite-evaluate",
        settings: settings_json(&EvaluateSettings { series: &a.series, provenance: &file.provenance }),
        samples: None,
        noise: None,
        error_estimate: None,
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
    let (pa, pb) = (ProvenanceSummary::of(&fa.provenance), ProvenanceSummary::of(&fb.provenance));
    let count = pa.count.count().zip(pb.count.count()).map(|(x, y)| x.times(&y));
    let sz = c.sizes();
    let prov = SeriesProvenance::new(
        SeriesOperation::Convolve { a: a.a.clone(), b: a.b.clone(), truncate: a.opts.truncate },
        format!("({}) * ({})", pa.spec.as_deref().unwrap_or("?"), pb.spec.as_deref().unwrap_or("?")),
        count,
        seconds,
    );
    write_series(&a.opts.out, &c, &prov.to_json())?;
    rep.say(format!(
        "convolved in {seconds:.4} s: {}×{}×{} terms at L = {:.6}; mass {}; wrote {}",
        sz.nx,
        sz.ny,
        sz.nk,
        c.scale(),
        mass_text(c.log_mass()),
        a.opts.out.display()
    ));
    Ok(())
}

pub fn power(rep: &Reporter, a: &PowerArgs) -> anyhow::Result<()> {
    let fa = read_series_file(&a.a)?;
    let start = Instant::now();
    let c = wsdensity::hermite::power(&fa.series, a.times as u64, cut(a.opts.truncate)?)?;
    let seconds = start.elapsed().as_secs_f64();
    let pa = ProvenanceSummary::of(&fa.provenance);
    let count = pa.count.count().map(|x| x.pow(a.times));
    let sz = c.sizes();
    let prov = SeriesProvenance::new(
        SeriesOperation::Power { a: a.a.clone(), times: a.times, truncate: a.opts.truncate },
        format!("({})^{}", pa.spec.as_deref().unwrap_or("?"), a.times),
        count,
        seconds,
    );
    write_series(&a.opts.out, &c, &prov.to_json())?;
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
