//! `wsdensity compare`: every method at a few settings against one reference.

use super::CompareArgs;
use super::commands::load_spec;
use super::report::Reporter;
use anyhow::Context;
use std::fmt::Write as _;
use wsdensity::convolution::Kernel;
use wsdensity::hermite::{RECOMMENDED_ORDER, Scale, Truncation};
use wsdensity::histogram::Histogram;
use wsdensity::output::{AtomicFiles, prepare_dir};
use wsdensity::segment::default_segment_length;
use wsdensity::workspace::{AUTO_ENUMERATE_LIMIT, Limits, Method, workspace};

/// One row of the comparison.
#[derive(Debug, serde::Serialize)]
struct Row {
    method: String,
    settings: serde_json::Value,
    seconds: f64,
    mass: f64,
    relative_l1_xy: f64,
    relative_l1_3d: f64,
    negative_mass: f64,
}

pub fn compare(rep: &Reporter, a: &CompareArgs) -> anyhow::Result<()> {
    let spec = load_spec(&a.spec)?;
    prepare_dir(&a.out).with_context(|| format!("cannot use output directory {}", a.out.display()))?;
    let chain = &spec.chain;
    let limits = Limits { memory_limit: a.limits.memory_limit << 20, ..Limits::default() };
    let count = chain.configurations();
    let reference_method = if count.as_f64() <= 16.0 * AUTO_ENUMERATE_LIMIT {
        Method::Enumerate
    } else {
        Method::Sample { samples: a.samples, seed: a.seed }
    };
    rep.say(format!("{}: {} configurations; reference: {}", spec.name, count, reference_method.describe()));
    let reference = rep
        .with_progress("reference", |p| {
            workspace(chain, spec.spacing, reference_method, &Limits { progress: Some(p), ..limits })
        })
        .with_context(|| format!("{}: cannot compute the reference", spec.source))?;
    let ref_noise = reference.noise.map(|n| n.1);
    let segment = default_segment_length(chain);
    let mut methods = vec![Method::Sample { samples: 10_000_000, seed: a.seed + 1 }];
    for kernel in [Kernel::Bilinear, Kernel::MomentCorrected] {
        for refine in [1, 2] {
            methods.push(Method::Discrete { segment, refine, refine_theta: 0, kernel });
        }
    }
    methods.push(Method::Discrete { segment, refine: 2, refine_theta: 3, kernel: Kernel::MomentCorrected });
    let paper = |truncate| Method::Hermite {
        segment,
        order: 10,
        scale: Scale::Fixed(0.25),
        truncate,
        truncation: Truncation::Plain,
        exact_frames: true,
    };
    methods.push(paper(Some(10)));
    methods.push(paper(None));
    for (order, truncate) in [(40, None), (RECOMMENDED_ORDER, None), (RECOMMENDED_ORDER, Some(RECOMMENDED_ORDER))] {
        methods.push(Method::Hermite {
            segment,
            order,
            scale: Scale::Auto,
            truncate,
            truncation: Truncation::Project,
            exact_frames: false,
        });
    }
    if reference_method != Method::Enumerate && count.as_f64() <= 16.0 * AUTO_ENUMERATE_LIMIT {
        methods.insert(0, Method::Enumerate);
    }
    let mut rows = Vec::new();
    let mut panels = vec![(
        format!("reference: {}", reference_method.name()),
        reference.histogram.xy_marginal(),
        reference.histogram.grid,
        reference.histogram.log_factor,
    )];
    let ref_h = &reference.histogram;
    for m in methods {
        let label = m.describe();
        let ws = match rep
            .with_progress(m.name(), |p| workspace(chain, spec.spacing, m, &Limits { progress: Some(p), ..limits }))
        {
            Ok(ws) => ws,
            Err(e) => {
                rep.say(format!("  {label}: skipped ({e})"));
                continue;
            }
        };
        let row = row_of(&ws.histogram, m, ws.seconds, ref_h);
        rep.say(format!(
            "  {label}: {:.3} s, rel. L1 xy {:.3}%, 3-D {:.3}%",
            row.seconds,
            100.0 * row.relative_l1_xy,
            100.0 * row.relative_l1_3d
        ));
        panels.push((short_label(m), ws.histogram.xy_marginal(), ws.histogram.grid, ws.histogram.log_factor));
        rows.push(row);
    }
    let mut md = String::new();
    let _ = writeln!(md, "# Method comparison: {}\n", spec.name);
    let _ = writeln!(
        md,
        "Configurations: {count}. Grid: dx = {}, dy = {}, {} angles. Reference: {} ({:.2} s){}.\n",
        spec.spacing.dx,
        spec.spacing.dy,
        spec.spacing.angles,
        reference_method.describe(),
        reference.seconds,
        ref_noise
            .map(|n| format!(", whose own expected relative L1 noise is {:.3}% (xy-marginal)", 100.0 * n))
            .unwrap_or_default()
    );
    let _ = writeln!(md, "| method | settings | seconds | mass | rel. L1 xy | rel. L1 3-D | negative mass |");
    let _ = writeln!(md, "|---|---|---|---|---|---|---|");
    for r in &rows {
        let _ = writeln!(
            md,
            "| {} | `{}` | {:.3} | {:.6e} | {:.3}% | {:.3}% | {:.2e} |",
            r.method,
            r.settings,
            r.seconds,
            r.mass,
            100.0 * r.relative_l1_xy,
            100.0 * r.relative_l1_3d,
            r.negative_mass
        );
    }
    let _ = writeln!(
        md,
        "\nRelative L1: `Σ|est − ref| / Σ|ref|` over the bins of the xy-marginal (∫ dθ) or of the 3-D density. Negative mass: mass in negative bins over total mass. Rerun: `wsdensity compare{} --samples {} --seed {}`.",
        a.spec.spec.as_ref().map(|p| format!(" {}", p.display())).unwrap_or_default(),
        a.samples,
        a.seed
    );
    let json = serde_json::json!({
        "spec": spec.name,
        "configurations": count.exact.map(|n| n.to_string()),
        "log10_configurations": count.log10(),
        "reference": { "method": reference_method.name(), "settings": reference_method.settings(), "seconds": reference.seconds, "noise_l1_xy": ref_noise },
        "rows": rows,
    });
    let mut files = AtomicFiles::new();
    files.write(&a.out.join("compare.md"), md.as_bytes())?;
    files.write(&a.out.join("compare.json"), format!("{}\n", serde_json::to_string_pretty(&json)?).as_bytes())?;
    let png = a.out.join("compare.png");
    let tmp = files.reserve(&png);
    wsdensity::render::side_by_side(&tmp, &panels, &format!("{}: xy-marginals", spec.name))?;
    files.commit()?;
    rep.say(format!("wrote {}/{{compare.md, compare.json, compare.png}}", a.out.display()));
    Ok(())
}

fn short_label(m: Method) -> String {
    match m {
        Method::Enumerate => "exact".into(),
        Method::Sample { samples, .. } => format!("Monte Carlo {samples:.0e}"),
        Method::Discrete { refine, refine_theta, kernel, .. } => {
            let rt = wsdensity::workspace::theta_factor(refine, refine_theta);
            let theta = if rt == refine { String::new() } else { format!("/{rt}") };
            format!("discrete {} R={refine}{theta}", wsdensity::workspace::kernel_name(kernel))
        }
        Method::Hermite { order, scale, truncate, .. } => format!(
            "Hermite N={order} L={}{}",
            wsdensity::workspace::scale_text(scale),
            truncate.map(|t| format!(" cut {t}")).unwrap_or_default()
        ),
    }
}

fn row_of(h: &Histogram, m: Method, seconds: f64, reference: &Histogram) -> Row {
    let mass = h.mass();
    Row {
        method: m.name().into(),
        settings: m.settings(),
        seconds,
        mass,
        relative_l1_xy: h.relative_l1_xy(reference),
        relative_l1_3d: h.relative_l1(reference),
        negative_mass: h.negative_value_mass() / h.value_mass().abs().max(f64::MIN_POSITIVE),
    }
}
