//! The cost model against measured times (a benchmark, not a timed test): writes
//! `docs/BENCHMARKS-cost.md`.
//!
//! `cargo test --release --test cost_model -- --ignored --nocapture` measures the calibration
//! on this machine ([`Calibration::measure`]), then for each committed case predicts the
//! seconds with the committed [`Calibration::MEASURED`] and with the fresh calibration, runs
//! the workspace (best of two) and records the ratio.

mod common;

use std::fmt::Write as _;
use std::path::Path;
use wsdensity::convolution::Kernel;
use wsdensity::cost::{Calibration, candidates, choose_within, predict};
use wsdensity::spec::Spec;
use wsdensity::workspace::{Limits, Method, workspace};

fn discrete(refine: usize, rt: usize) -> Method {
    segmented(None, refine, rt)
}

fn segmented(segment: Option<usize>, refine: usize, rt: usize) -> Method {
    Method::Discrete { segment, refine, refine_theta: Some(rt), kernel: Kernel::MomentCorrected }
}

#[test]
#[ignore = "benchmark: minutes; writes docs/BENCHMARKS-cost.md"]
fn cost_model_against_measured_times() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let threads = rayon::current_num_threads();
    let fresh = Calibration::measure();
    let committed = Calibration::MEASURED;
    eprintln!("measured calibration: {fresh:?}");
    let hermite40 = Method::Hermite {
        segment: None,
        order: 40,
        scale: wsdensity::hermite::Scale::Auto,
        truncate: None,
        truncation: wsdensity::hermite::Truncation::Project,
        exact_frames: false,
    };
    let cases: Vec<(&str, Method)> = vec![
        ("paper-section-4", discrete(1, 1)),
        ("paper-section-4", discrete(2, 1)),
        ("paper-section-4", discrete(2, 3)),
        ("paper-section-4", discrete(4, 3)),
        ("paper-section-4", Method::Sample { samples: 100_000_000, seed: 1 }),
        ("paper-section-4", hermite40),
        ("paper-12-modules", discrete(1, 1)),
        ("paper-12-modules", discrete(2, 1)),
        ("fig1-binary", Method::Enumerate),
        ("fig1-binary", discrete(1, 1)),
        ("fig1-binary", discrete(2, 3)),
        ("fig1-binary", discrete(4, 3)),
        ("binary-arm-20", discrete(1, 1)),
        ("binary-arm-20", discrete(2, 3)),
        ("mixed-chain", Method::Enumerate),
        ("mixed-chain", discrete(1, 1)),
        ("mixed-chain", discrete(2, 3)),
        ("mixed-chain", discrete(4, 3)),
        ("mixed-chain", segmented(Some(4), 2, 3)),
        ("mixed-chain", segmented(Some(4), 4, 5)),
    ];
    let mut md = String::new();
    writeln!(md, "# The cost model against measured times\n").unwrap();
    writeln!(
        md,
        "Written by `cargo test --release --test cost_model -- --ignored --nocapture` \
         (tests/cost_model.rs). {threads} threads.{}\n",
        std::env::var("WSD_BENCH_NOTE").map(|n| format!(" {n}")).unwrap_or_default()
    )
    .unwrap();
    writeln!(md, "Calibration measured in this run (`Calibration::measure`, seconds per unit on one core):\n").unwrap();
    writeln!(md, "```\n{fresh:#?}\n```\n").unwrap();
    writeln!(md, "Committed `Calibration::MEASURED` (used by `wsdensity workspace --time-budget`):\n").unwrap();
    writeln!(md, "```\n{committed:#?}\n```\n").unwrap();
    writeln!(
        md,
        "| spec | method | predicted s (committed) | predicted s (this run) | measured s | measured / predicted (committed) |"
    )
    .unwrap();
    writeln!(md, "|---|---|---|---|---|---|").unwrap();
    let mut ratios = Vec::new();
    for (name, method) in &cases {
        let spec = Spec::from_file(&root.join("examples").join(format!("{name}.toml"))).unwrap();
        let p = predict(&spec.chain, spec.spacing, *method, threads, &committed).unwrap();
        let pf = predict(&spec.chain, spec.spacing, *method, threads, &fresh).unwrap();
        let limits = Limits { max_configurations: 1e19, ..Limits::default() };
        let t = (0..2)
            .map(|_| workspace(&spec.chain, spec.spacing, *method, &limits).unwrap().seconds)
            .fold(f64::INFINITY, f64::min);
        let ratio = t / p.seconds;
        ratios.push(ratio);
        eprintln!("{name} {}: predicted {:.3} s, measured {t:.3} s", p.method.describe(), p.seconds);
        writeln!(
            md,
            "| {name} | {} | {:.3} | {:.3} | {t:.3} | {ratio:.2} |",
            p.method.describe(),
            p.seconds,
            pf.seconds
        )
        .unwrap();
    }
    writeln!(md, "\nThe budgeted choice (`wsdensity workspace` default budget 1 s) on each spec:\n").unwrap();
    writeln!(md, "| spec | chosen | predicted s |\n|---|---|---|").unwrap();
    for name in ["paper-section-4", "paper-12-modules", "fig1-binary", "binary-arm-20", "mixed-chain"] {
        let spec = Spec::from_file(&root.join("examples").join(format!("{name}.toml"))).unwrap();
        let ladder = candidates(&spec.chain, Limits::default().max_configurations);
        let c = choose_within(&spec.chain, spec.spacing, &ladder, 1.0, threads, &committed).unwrap();
        writeln!(md, "| {name} | {} | {:.3} |", c.chosen.method.describe(), c.chosen.seconds).unwrap();
    }
    let worst = ratios.iter().map(|r| r.max(1.0 / r)).fold(0.0, f64::max);
    writeln!(md, "\nWorst ratio either way: {worst:.2}.").unwrap();
    std::fs::write(root.join("docs/BENCHMARKS-cost.md"), md).unwrap();
}

/// What `wsdensity workspace SPEC` does with the default budget, end to end (the binary, wall
/// clock, best of three), against exact enumeration or the cached 10^10-sample reference
/// (`tests/common/truth.rs`): writes `docs/BENCHMARKS-defaults.md`.
#[test]
#[ignore = "benchmark: minutes (references); writes docs/BENCHMARKS-defaults.md"]
fn default_choices_speed_and_accuracy() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let bin = env!("CARGO_BIN_EXE_wsdensity");
    let cases: [(&str, &[&str], bool); 6] = [
        ("paper-section-4.toml", &[], false),
        ("paper-12-modules.toml", &[], false),
        ("fig1-binary.toml", &["--method", "discrete"], true),
        ("binary-arm-20.toml", &[], false),
        ("mixed-chain.toml", &["--method", "discrete"], true),
        ("mixed-chain.toml", &[], true),
    ];
    let mut md = String::new();
    writeln!(md, "# The default choice: speed and accuracy\n").unwrap();
    writeln!(
        md,
        "Written by `cargo test --release --test cost_model -- --ignored --nocapture` \
         (tests/cost_model.rs, `default_choices_speed_and_accuracy`): `wsdensity workspace SPEC \
         [FLAGS] --out DIR` with the default `--time-budget 1`, wall clock of the whole command, \
         best of three, {} threads.{} Errors: relative L1 against exact enumeration or a \
         10^10-sample Monte Carlo reference (its own expected noise in brackets: the true error \
         lies between the distance minus that noise and the distance).\n",
        rayon::current_num_threads(),
        std::env::var("WSD_BENCH_NOTE").map(|n| format!(" {n}")).unwrap_or_default()
    )
    .unwrap();
    writeln!(
        md,
        "| spec | flags | chosen | predicted s | wall s | xy error | 3-D error | estimate xy / 3-D | reference |"
    )
    .unwrap();
    writeln!(md, "|---|---|---|---|---|---|---|---|---|").unwrap();
    let tmp = tempfile::tempdir().unwrap();
    for (file, flags, exact) in cases {
        let out = tmp.path().join(file);
        let mut said = String::new();
        let mut wall = f64::INFINITY;
        for _ in 0..3 {
            let t = std::time::Instant::now();
            let o = std::process::Command::new(bin)
                .arg("workspace")
                .arg(root.join("examples").join(file))
                .args(flags)
                .arg("--out")
                .arg(&out)
                .output()
                .unwrap();
            wall = wall.min(t.elapsed().as_secs_f64());
            assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
            said = String::from_utf8_lossy(&o.stderr).into_owned() + &String::from_utf8_lossy(&o.stdout);
        }
        let chose = said.lines().find(|l| l.starts_with("chose ")).unwrap_or("").to_string();
        let (h, meta) = wsdensity::output::read_histogram(&out).unwrap();
        let predicted = chose.split("predicted ").nth(1).and_then(|s| s.split(' ').next()).unwrap_or("—").to_string();
        let chosen = chose.trim_start_matches("chose ").split(": predicted").next().unwrap_or("").to_string();
        let (errs, reference) = if file == "binary-arm-20.toml" {
            // 2^60 configurations: no exact histogram; a 10^10-sample reference of a 243 × 242 ×
            // 50 grid is not computed here (time only).
            ("— | —".to_string(), "none (time only)".to_string())
        } else {
            let t = common::truth::truth(file, exact);
            let xy = h.relative_l1_xy(&t.histogram);
            let d3 = h.relative_l1(&t.histogram);
            let (nx, n3) = (t.noise.1, t.noise.0);
            let f = |d: f64, n: f64| {
                if n > 0.0 { format!("{:.3}% (±{:.3}%)", 100.0 * d, 100.0 * n) } else { format!("{:.3}%", 100.0 * d) }
            };
            (format!("{} | {}", f(xy, nx), f(d3, n3)), t.what)
        };
        let est = meta
            .error_estimate
            .as_ref()
            .map(|e| format!("{:.3}% / {:.3}%", 100.0 * e.xy, 100.0 * e.three_d))
            .unwrap_or_else(|| "—".into());
        eprintln!("{file} {flags:?}: {chosen}, {wall:.3} s, {errs}");
        writeln!(
            md,
            "| {file} | `{}` | {chosen} | {predicted} | {wall:.3} | {errs} | {est} | {reference} |",
            flags.join(" ")
        )
        .unwrap();
    }
    std::fs::write(root.join("docs/BENCHMARKS-defaults.md"), md).unwrap();
}
