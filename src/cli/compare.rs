//! `wsdensity compare`: every method at a few settings against one reference.

use super::CompareArgs;
use super::report::Reporter;
use super::result::{CountRecord, doc_link, load_spec};
use anyhow::Context;
use std::fmt::Write as _;
use wsdensity::convolution::Kernel;
use wsdensity::grid::Grid;
use wsdensity::hermite::{RECOMMENDED_ORDER, Scale, Truncation};
use wsdensity::histogram::Histogram;
use wsdensity::manipulator::Chain;
use wsdensity::output::{AtomicFiles, prepare_dir};
use wsdensity::segment::default_segment_length;
use wsdensity::spec::Spec;
use wsdensity::workspace::{AUTO_ENUMERATE_LIMIT, Limits, Method, Workspace, workspace};

/// One picture panel: label, xy-marginal, grid, log factor.
type Panel = (String, ndarray::Array2<f64>, Grid, f64);

/// One row of the comparison.
#[derive(Debug, serde::Serialize)]
struct Row {
    method: String,
    settings: serde_json::Value,
    seconds: f64,
    mass: f64,
    relative_l1_xy: f64,
    relative_l1_3d: f64,
    /// The result's own error estimate (`density.json`'s `error_estimate`), next to the
    /// measured error.
    error_estimate: Option<wsdensity::error_estimate::ErrorEstimate>,
    negative_mass: f64,
}

/// The reference every method is measured against.
struct Reference {
    method: Method,
    result: Workspace,
    /// Its own expected relative L1 noise (xy-marginal), for Monte Carlo.
    noise_xy: Option<f64>,
}

/// Everything `compare.json` records.
#[derive(Debug, serde::Serialize)]
struct CompareJson<'a> {
    spec: &'a str,
    #[serde(flatten)]
    count: CountRecord,
    reference: ReferenceJson,
    rows: &'a [Row],
}

/// The reference as `compare.json` records it.
#[derive(Debug, serde::Serialize)]
struct ReferenceJson {
    method: &'static str,
    settings: serde_json::Value,
    seconds: f64,
    noise_l1_xy: Option<f64>,
}

/// `wsdensity compare`: the reference, every method against it, the report.
pub fn compare(rep: &Reporter, a: &CompareArgs) -> anyhow::Result<()> {
    if super::spatial::is_spatial(&a.spec)? {
        return super::spatial::compare(rep, a);
    }
    let spec = load_spec(&a.spec)?;
    prepare_dir(&a.out).with_context(|| format!("cannot use output directory {}", a.out.display()))?;
    let limits: Limits = (&a.memory).into();
    let reference = compute_reference(rep, a, &spec, limits)?;
    let methods = methods_to_compare(&spec.chain, reference.method, a.seed);
    let (rows, panels) = run_methods(rep, &spec, &methods, &reference, limits);
    let md = markdown(a, &spec, &reference, &rows);
    let json = CompareJson {
        spec: &spec.name,
        count: CountRecord::of(Some(spec.chain.configurations())),
        reference: ReferenceJson {
            method: reference.method.name(),
            settings: reference.method.settings(),
            seconds: reference.result.seconds,
            noise_l1_xy: reference.noise_xy,
        },
        rows: &rows,
    };
    write_files(a, &spec, &md, &json, &panels)?;
    rep.say(format!("wrote {}/{{compare.md, compare.json, compare.png}}", a.out.display()));
    Ok(())
}

/// Exact enumeration when the chain is small enough, Monte Carlo otherwise.
fn compute_reference(rep: &Reporter, a: &CompareArgs, spec: &Spec, limits: Limits) -> anyhow::Result<Reference> {
    let count = spec.chain.configurations();
    let method = if count.as_f64() <= 16.0 * AUTO_ENUMERATE_LIMIT {
        Method::Enumerate
    } else {
        Method::Sample { samples: a.samples, seed: a.seed }
    };
    rep.say(format!("{}: {} configurations; reference: {}", spec.name, count, method.describe()));
    let result = rep
        .with_progress("reference", |p| {
            workspace(&spec.chain, spec.spacing, method, &Limits { progress: Some(p), ..limits })
        })
        .with_context(|| format!("{}: cannot compute the reference", spec.source))?;
    let noise_xy = result.noise.map(|n| n.1);
    Ok(Reference { method, result, noise_xy })
}

/// The methods and settings compared: Monte Carlo, the discrete kernels at R = 1 and 2, the
/// paper's Hermite settings and ours (exact enumeration first when it is affordable and not
/// already the reference).
fn methods_to_compare(chain: &Chain, reference: Method, seed: u64) -> Vec<Method> {
    let segment = Some(default_segment_length(chain));
    let mut methods = vec![Method::Sample { samples: 10_000_000, seed: seed + 1 }];
    for kernel in [Kernel::Bilinear, Kernel::MomentCorrected] {
        for refine in [1, 2] {
            methods.push(Method::Discrete { segment, refine, refine_theta: None, kernel });
        }
    }
    methods.push(Method::Discrete { segment, refine: 2, refine_theta: Some(3), kernel: Kernel::MomentCorrected });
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
    if reference != Method::Enumerate && chain.configurations().as_f64() <= 16.0 * AUTO_ENUMERATE_LIMIT {
        methods.insert(0, Method::Enumerate);
    }
    methods
}

/// Runs every method (skipping, with a message, those that fail: e.g. over the memory limit);
/// returns the table rows and the picture panels (the reference's first).
fn run_methods(
    rep: &Reporter,
    spec: &Spec,
    methods: &[Method],
    reference: &Reference,
    limits: Limits,
) -> (Vec<Row>, Vec<Panel>) {
    let ref_h = &reference.result.histogram;
    let mut rows = Vec::new();
    let mut panels =
        vec![(format!("reference: {}", reference.method.name()), ref_h.xy_marginal(), ref_h.grid, ref_h.log_factor)];
    for &m in methods {
        let label = m.describe();
        let ws = match rep.with_progress(m.name(), |p| {
            workspace(&spec.chain, spec.spacing, m, &Limits { progress: Some(p), ..limits })
        }) {
            Ok(ws) => ws,
            Err(e) => {
                rep.say(format!("  {label}: skipped ({e})"));
                continue;
            }
        };
        let mut row = row_of(&ws.histogram, m, ws.seconds, ref_h);
        row.error_estimate = ws.error_estimate.clone();
        rep.say(format!(
            "  {label}: {:.3} s, rel. L1 xy {:.3}%, 3-D {:.3}% (estimated {})",
            row.seconds,
            100.0 * row.relative_l1_xy,
            100.0 * row.relative_l1_3d,
            estimate_text(&row.error_estimate)
        ));
        panels.push((short_label(m), ws.histogram.xy_marginal(), ws.histogram.grid, ws.histogram.log_factor));
        rows.push(row);
    }
    (rows, panels)
}

/// `compare.md`.
fn markdown(a: &CompareArgs, spec: &Spec, reference: &Reference, rows: &[Row]) -> String {
    let mut md = String::new();
    let _ = writeln!(md, "# Method comparison: {}\n", spec.name);
    let _ = writeln!(
        md,
        "Configurations: {}. Grid: dx = {}, dy = {}, {} angles. Reference: {} ({:.2} s){}.\n",
        spec.chain.configurations(),
        spec.spacing.dx,
        spec.spacing.dy,
        spec.spacing.angles,
        reference.method.describe(),
        reference.result.seconds,
        reference
            .noise_xy
            .map(|n| format!(", whose own expected relative L1 noise is {:.3}% (xy-marginal)", 100.0 * n))
            .unwrap_or_default()
    );
    let _ = writeln!(
        md,
        "| method | settings | seconds | mass | rel. L1 xy | rel. L1 3-D | estimated xy / 3-D | negative mass |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|");
    for r in rows {
        let _ = writeln!(
            md,
            "| {} | `{}` | {:.3} | {:.6e} | {:.3}% | {:.3}% | {} | {:.2e} |",
            r.method,
            r.settings,
            r.seconds,
            r.mass,
            100.0 * r.relative_l1_xy,
            100.0 * r.relative_l1_3d,
            estimate_text(&r.error_estimate),
            r.negative_mass
        );
    }
    let _ = writeln!(
        md,
        "\nRelative L1: `Σ|est − ref| / Σ|ref|` over the bins of the xy-marginal (∫ dθ) or of the 3-D density ({}). Estimated: the result's own `error_estimate` (how it is obtained: {}), to set against the measured columns, which include the reference's own noise. Negative mass: mass in negative bins over total mass. Rerun: `wsdensity compare{} --samples {} --seed {}`.",
        doc_link(&a.out, "conventions, \"Accuracy measures\"", "conventions.md#accuracy-measures"),
        doc_link(&a.out, "error estimate", "error-estimate.md"),
        a.spec.spec.as_ref().map(|p| format!(" {}", p.display())).unwrap_or_default(),
        a.samples,
        a.seed
    );
    md
}

/// Writes compare.md, compare.json and compare.png, all or nothing.
fn write_files(a: &CompareArgs, spec: &Spec, md: &str, json: &CompareJson, panels: &[Panel]) -> anyhow::Result<()> {
    // Through a JSON value: keys sorted, as every JSON file the tool writes.
    let json = serde_json::to_value(json)?;
    let mut files = AtomicFiles::new();
    files.write(&a.out.join("compare.md"), md.as_bytes())?;
    files.write(&a.out.join("compare.json"), format!("{}\n", serde_json::to_string_pretty(&json)?).as_bytes())?;
    let png = wsdensity::render::side_by_side(panels, &format!("{}: xy-marginals", spec.name));
    files.write_picture(&a.out.join("compare.png"), png)?;
    files.commit()?;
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

/// An error estimate as `xy% / 3-D%`, or `—` when the result carries none.
fn estimate_text(e: &Option<wsdensity::error_estimate::ErrorEstimate>) -> String {
    match e {
        Some(e) => format!("{:.3}% / {:.3}%", 100.0 * e.xy, 100.0 * e.three_d),
        None => "—".into(),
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
        error_estimate: None,
        negative_mass: h.negative_value_mass() / h.value_mass().abs().max(f64::MIN_POSITIVE),
    }
}
