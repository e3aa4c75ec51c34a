//! `wsdensity workspace --method hermite --paper`: the paper's Section 4 example, stage by
//! stage (Figs. 6–10), with the error of each stage measured.

use super::WorkspaceArgs;
use super::report::Reporter;
use anyhow::Context;
use std::fmt::Write as _;
use std::time::Instant;
use wsdensity::enumerate::{EnumerateOptions, chain_grid, enumerate};
use wsdensity::hermite::{RECOMMENDED_ORDER, Scale, Sizes, Truncation};
use wsdensity::histogram::Histogram;
use wsdensity::output::{AtomicFiles, prepare_dir};
use wsdensity::spec::Spec;
use wsdensity::workspace::{Limits, Method, fit_chain, workspace};

struct Stage {
    figure: &'static str,
    what: String,
    seconds: f64,
    against: &'static str,
    l1_xy: f64,
    l1_3d: f64,
    mass_error: f64,
}

pub fn reproduce(rep: &Reporter, a: &WorkspaceArgs, spec: &Spec) -> anyhow::Result<()> {
    let chain = &spec.chain;
    let seg = a.segment.unwrap_or(4);
    anyhow::ensure!(
        seg > 0 && chain.len() % seg == 0 && chain.len() / seg == 2,
        "--paper squares one segment: the chain of {} modules must be two segments of --segment {} modules",
        chain.len(),
        seg
    );
    prepare_dir(&a.out).with_context(|| format!("cannot use output directory {}", a.out.display()))?;
    let limits = Limits { memory_limit: a.limits.memory_limit << 20, ..Limits::default() };
    let half = chain.slice(0..seg);
    let (n, l) = (10, 0.25);
    let sizes = Sizes::cube(n);
    let mut stages = Vec::new();
    let mut files = AtomicFiles::new();
    let picture = |files: &mut AtomicFiles, name: &str, h: &Histogram, title: String| -> anyhow::Result<()> {
        let tmp = files.reserve(&a.out.join(name));
        wsdensity::render::xy_heatmap(&tmp, &h.xy_marginal(), &h.grid, h.log_factor, &title)?;
        Ok(())
    };

    rep.say(format!("Fig. 6: enumerating the {seg}-module segment ({} frames)", half.configurations()));
    let t = Instant::now();
    let hist4 =
        enumerate(&half, spec.spacing, &EnumerateOptions { memory_limit: limits.memory_limit, ..Default::default() })?;
    let t_enum = t.elapsed().as_secs_f64();
    picture(&mut files, "fig6-histogram-4.png", &hist4, format!("Fig. 6 analogue: exact histogram, {seg} modules"))?;

    rep.say(format!("Fig. 7: fitting N = {n}, L = {l} to every frame"));
    let t = Instant::now();
    let fit = rep.with_progress("fitting", |p| {
        fit_chain(&half, sizes, Scale::Fixed(l), &Limits { progress: Some(p), ..limits })
    })?;
    let t_fit = t.elapsed().as_secs_f64();
    let fit_h = fit.bin_averages(&hist4.grid);
    picture(
        &mut files,
        "fig7-series-4.png",
        &fit_h,
        format!("Fig. 7 analogue: series N = {n}, L = {l}, {seg} modules"),
    )?;
    stages.push(Stage {
        figure: "7",
        what: format!("fit N = {n}, L = {l} ({seg} modules)"),
        seconds: t_fit,
        against: "exact histogram (Fig. 6)",
        l1_xy: fit_h.relative_l1_xy(&hist4),
        l1_3d: fit_h.relative_l1(&hist4),
        mass_error: fit.mass() / hist4.mass() - 1.0,
    });

    let full_grid = chain_grid(chain, spec.spacing);
    let t = Instant::now();
    let sq = wsdensity::hermite::convolve(&fit, &fit);
    let t_conv = t.elapsed().as_secs_f64();
    let sq_h = sq.bin_averages(&full_grid);
    let cut = sq.truncate(sizes);
    let cut_h = cut.bin_averages(&full_grid);

    rep.say(format!("Fig. 10: reference, {} Monte Carlo samples of {} modules", a.samples, chain.len()));
    let reference = rep.with_progress("reference", |p| {
        workspace(
            chain,
            spec.spacing,
            Method::Sample { samples: a.samples, seed: a.seed },
            &Limits { progress: Some(p), ..limits },
        )
    })?;
    let ref_h = &reference.histogram;
    let (_, ref_noise_xy) = reference.noise.unwrap_or((0.0, 0.0));
    picture(
        &mut files,
        "fig10-reference-8.png",
        ref_h,
        format!("Fig. 10 analogue: Monte Carlo, {} samples", a.samples),
    )?;
    let sz = sq.sizes();
    picture(
        &mut files,
        "fig8-convolution.png",
        &sq_h,
        format!("Fig. 8 analogue: series squared, {}×{}×{} terms", sz.nx, sz.ny, sz.nk),
    )?;
    picture(&mut files, "fig9-truncated.png", &cut_h, format!("Fig. 9 analogue: squared series cut to {n} terms"))?;
    let ref_mass = chain.configurations().as_f64();
    for (figure, what, h, s, secs) in [
        ("8", format!("square, untruncated ({}×{}×{} terms at L√2)", sz.nx, sz.ny, sz.nk), &sq_h, &sq, t_conv),
        ("9", format!("square truncated to {n} terms"), &cut_h, &cut, t_conv),
    ] {
        stages.push(Stage {
            figure,
            what,
            seconds: secs,
            against: "Monte Carlo reference (Fig. 10)",
            l1_xy: h.relative_l1_xy(ref_h),
            l1_3d: h.relative_l1(ref_h),
            mass_error: s.mass() / ref_mass - 1.0,
        });
    }
    // Our best settings, for contrast.
    let mut better = Vec::new();
    for m in [
        Method::Hermite {
            segment: seg,
            order: RECOMMENDED_ORDER,
            scale: Scale::Auto,
            truncate: None,
            truncation: Truncation::Project,
            exact_frames: false,
        },
        Method::Hermite {
            segment: seg,
            order: RECOMMENDED_ORDER,
            scale: Scale::Auto,
            truncate: Some(RECOMMENDED_ORDER),
            truncation: Truncation::Project,
            exact_frames: false,
        },
        wsdensity::workspace::choose(chain),
    ] {
        let ws = workspace(chain, spec.spacing, m, &limits)?;
        better.push((
            m.describe(),
            ws.seconds,
            ws.histogram.relative_l1_xy(ref_h),
            ws.histogram.relative_l1(ref_h),
            ws.histogram.mass() / ref_mass - 1.0,
        ));
    }

    let mut md = String::new();
    let _ = writeln!(md, "# The paper's Section 4 example, reproduced\n");
    let _ = writeln!(
        md,
        "Manipulator `{}`: {} truss modules, {} configurations; grid dx = {}, dy = {}, {} angles. The {}-module segment \
         ({} frames) is enumerated exactly in {:.3} s (Fig. 6), fitted with the paper's N = {n}, L = {l} (Fig. 7), squared \
         by the exact closed-form convolution (Fig. 8) and truncated back to {n} terms per axis as the paper does (Fig. 9). \
         Reference (Fig. 10): {} uniformly random configurations (seed {}), expected relative L1 noise {:.3}% of the xy-marginal.\n",
        spec.name,
        chain.len(),
        chain.configurations(),
        spec.spacing.dx,
        spec.spacing.dy,
        spec.spacing.angles,
        seg,
        half.configurations(),
        t_enum,
        a.samples,
        a.seed,
        100.0 * ref_noise_xy
    );
    let _ = writeln!(md, "| Fig. | stage | seconds | compared with | rel. L1 xy | rel. L1 3-D | mass error |");
    let _ = writeln!(md, "|---|---|---|---|---|---|---|");
    for s in &stages {
        let _ = writeln!(
            md,
            "| {} | {} | {:.4} | {} | {:.1}% | {:.1}% | {:+.2}% |",
            s.figure,
            s.what,
            s.seconds,
            s.against,
            100.0 * s.l1_xy,
            100.0 * s.l1_3d,
            100.0 * s.mass_error
        );
    }
    let _ = writeln!(
        md,
        "\nThe paper's settings capture the shape only: the truncated result (Fig. 9) is off by the L1 figure above, the ripples the paper mentions. For contrast, against the same reference:\n"
    );
    let _ = writeln!(md, "| method | seconds | rel. L1 xy | rel. L1 3-D | mass error |");
    let _ = writeln!(md, "|---|---|---|---|---|");
    for (d, secs, xy, d3, me) in &better {
        let _ = writeln!(md, "| {d} | {secs:.3} | {:.2}% | {:.2}% | {:+.2}% |", 100.0 * xy, 100.0 * d3, 100.0 * me);
    }
    let _ = writeln!(
        md,
        "\nRelative L1 of bin averages against the reference histogram (CONVENTIONS.md). Rerun: `wsdensity workspace --method hermite --paper --samples {} --seed {} --out DIR`.",
        a.samples, a.seed
    );
    files.write(&a.out.join("report.md"), md.as_bytes())?;
    files.commit()?;
    rep.say(md);
    rep.say(format!("wrote {}/{{fig6..fig10 *.png, report.md}}", a.out.display()));
    Ok(())
}
