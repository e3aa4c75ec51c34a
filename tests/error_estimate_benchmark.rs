//! The error-estimate benchmark: every committed case's estimate against its true error,
//! written to `docs/ACCURACY-error-estimate.md`, then the honesty band asserted (estimate
//! within 3× of the truth, never below half of it, xy and 3-D).
//!
//! `cargo test --release --test error_estimate_benchmark -- --ignored --nocapture`
//!
//! Truth: exact enumeration where feasible; otherwise a 10^10-sample Monte Carlo reference
//! (cached under `target/error-estimate-references/`, keyed by spec, samples, seed and a hash of
//! the sampling code). A reference's own noise `N` (its expected relative L1 noise) enters the
//! measured distance `D`: the truth `T` satisfies `D − N ≤ T ≤ D` in expectation (triangle
//! inequality; Jensen: a zero-mean noise can only add distance on average). Verdicts: ✓ the
//! estimate is in the band for every truth in the interval (estimate ≥ D/2 and ≤ 3·(D − N));
//! ✗ for none (estimate < (D − N)/2 or > 3·D); `?` the reference cannot tell (the interval
//! straddles a band edge: a larger reference is needed). The test fails on any ✗.

use std::fmt::Write as _;
use std::path::Path;
use wsdensity::convolution::Kernel;
use wsdensity::hermite::{Scale, Truncation};
use wsdensity::spec::Spec;
use wsdensity::workspace::{Limits, Method, workspace};

mod common;
use common::truth::{Truth, example, truth};

fn discrete(refine: usize, refine_theta: usize) -> Method {
    Method::Discrete { segment: None, refine, refine_theta: Some(refine_theta), kernel: Kernel::MomentCorrected }
}

fn discrete_segments(segment: usize, refine: usize, refine_theta: usize) -> Method {
    Method::Discrete {
        segment: Some(segment),
        refine,
        refine_theta: Some(refine_theta),
        kernel: Kernel::MomentCorrected,
    }
}

fn hermite_paper() -> Method {
    Method::Hermite {
        segment: None,
        order: 10,
        scale: Scale::Fixed(0.25),
        truncate: None,
        truncation: Truncation::Plain,
        exact_frames: true,
    }
}

fn hermite_40() -> Method {
    Method::Hermite {
        segment: None,
        order: 40,
        scale: Scale::Auto,
        truncate: None,
        truncation: Truncation::Project,
        exact_frames: false,
    }
}

struct Line {
    case: String,
    how: String,
    est: (f64, f64),
    measured: (f64, f64),
    noise: (f64, f64),
    truth: String,
    main_seconds: f64,
    extra_seconds: f64,
}

impl Line {
    /// `(lower, upper)` of the truth, xy and 3-D.
    fn truth_interval(&self) -> [(f64, f64); 2] {
        [
            ((self.measured.0 - self.noise.0).max(0.0), self.measured.0),
            ((self.measured.1 - self.noise.1).max(0.0), self.measured.1),
        ]
    }

    /// ✓, ✗ or ? (see the module docs), xy and 3-D.
    fn verdict(&self) -> [char; 2] {
        let t = self.truth_interval();
        let e = [self.est.0, self.est.1];
        [0, 1].map(|i| {
            if e[i] >= 0.5 * t[i].1 && e[i] <= 3.0 * t[i].0 {
                '✓'
            } else if e[i] < 0.5 * t[i].0 || e[i] > 3.0 * t[i].1 {
                '✗'
            } else {
                '?'
            }
        })
    }
}

fn pct(x: f64) -> String {
    format!("{:.3}%", 100.0 * x)
}

#[test]
#[ignore = "benchmark: minutes, 10^10-sample references; writes docs/ACCURACY-error-estimate.md"]
fn error_estimate_table() {
    let cases: Vec<(&str, &str, bool, Method)> = vec![
        ("paper 8 modules, discrete R = 2, θ 3", "paper-section-4.toml", false, discrete(2, 3)),
        ("paper 8 modules, discrete R = 1", "paper-section-4.toml", false, discrete(1, 1)),
        ("paper 12 modules, discrete R = 2, θ 3", "paper-12-modules.toml", false, discrete(2, 3)),
        ("paper 12 modules, discrete R = 1", "paper-12-modules.toml", false, discrete(1, 1)),
        ("Fig. 1 binary arm, discrete R = 1", "fig1-binary.toml", true, discrete(1, 1)),
        ("Fig. 1 binary arm, discrete R = 2", "fig1-binary.toml", true, discrete(2, 2)),
        ("Fig. 1 binary arm, discrete R = 2, θ 3", "fig1-binary.toml", true, discrete(2, 3)),
        ("mixed chain, discrete R = 1", "mixed-chain.toml", true, discrete(1, 1)),
        ("mixed chain, discrete R = 2, θ 3, 4-module segments", "mixed-chain.toml", true, discrete_segments(4, 2, 3)),
        ("mixed chain, discrete R = 4, θ 5, 4-module segments", "mixed-chain.toml", true, discrete_segments(4, 4, 5)),
        ("paper 8 modules, Hermite N = 10, L = 0.25 (paper)", "paper-section-4.toml", false, hermite_paper()),
        ("paper 8 modules, Hermite N = 40, L auto", "paper-section-4.toml", false, hermite_40()),
        (
            "paper 8 modules, Monte Carlo 10^7",
            "paper-section-4.toml",
            false,
            Method::Sample { samples: 10_000_000, seed: 1 },
        ),
    ];
    // `ERROR_ESTIMATE_CASES=text`: only the cases whose name holds `text`, and no table written.
    let only = std::env::var("ERROR_ESTIMATE_CASES").ok();
    let cases: Vec<_> = cases.into_iter().filter(|c| only.as_ref().is_none_or(|o| c.0.contains(o.as_str()))).collect();
    let mut truths: Vec<(String, bool, Truth)> = Vec::new();
    let mut lines = Vec::new();
    for (case, file, exact, method) in cases {
        if !truths.iter().any(|(f, _, _)| f == file) {
            truths.push((file.to_string(), exact, truth(file, exact)));
        }
        let t = &truths.iter().find(|(f, _, _)| f == file).unwrap().2;
        let spec = Spec::from_file(&example(file)).unwrap();
        let ws = workspace(&spec.chain, spec.spacing, method, &Limits::default()).unwrap();
        let e = ws.error_estimate.clone().unwrap();
        let line = Line {
            case: case.into(),
            how: e.how.clone(),
            est: (e.xy, e.three_d),
            measured: (ws.histogram.relative_l1_xy(&t.histogram), ws.histogram.relative_l1(&t.histogram)),
            noise: (t.noise.1, t.noise.0),
            truth: t.what.clone(),
            main_seconds: ws.seconds - e.seconds,
            extra_seconds: e.seconds,
        };
        eprintln!(
            "{case}: estimate {} / {}, measured {} / {}, extra {:.3} s of {:.3} s",
            pct(line.est.0),
            pct(line.est.1),
            pct(line.measured.0),
            pct(line.measured.1),
            line.extra_seconds,
            line.main_seconds
        );
        lines.push(line);
    }
    let load = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    let mut md = String::new();
    let _ = writeln!(md, "# Error estimate against the true error\n");
    let _ = writeln!(
        md,
        "Written by `cargo test --release --test error_estimate_benchmark -- --ignored --nocapture` \
         (tests/error_estimate_benchmark.rs). Machine load (`/proc/loadavg`) at the end: {}. \
         How the estimates are made: [error-estimate.md](error-estimate.md).\n",
        load.split_whitespace().take(3).collect::<Vec<_>>().join(" ")
    );
    let _ = writeln!(
        md,
        "Truth: exact enumeration, or a 10^10-sample Monte Carlo reference whose own expected noise N is \
         given; the measured distance D then bounds the truth as D − N ≤ T ≤ D. Honest (✓): estimate ≥ D/2 \
         and ≤ 3·(D − N), for xy and 3-D; ✗: outside it for every truth in the interval; ?: the \
         reference's noise leaves it open. Ratio: estimate over the truth interval's ends. Seconds (wall clock, \
         loaded machine): the main run, and what the estimate added.\n"
    );
    let _ = writeln!(
        md,
        "| case | estimate xy | truth xy | ratio xy | estimate 3-D | truth 3-D | ratio 3-D | truth from | main s | extra s | how |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|---|---|");
    for l in &lines {
        let t = l.truth_interval();
        let ok = l.verdict();
        let cell = |i: usize| {
            if t[i].0 == t[i].1 { pct(t[i].1) } else { format!("{}–{}", pct(t[i].0), pct(t[i].1)) }
        };
        let ratio = |e: f64, i: usize| {
            let r = if t[i].0 == t[i].1 || t[i].0 == 0.0 {
                format!("{:.2}", e / t[i].1)
            } else {
                format!("{:.2}–{:.2}", e / t[i].1, e / t[i].0)
            };
            format!("{r} {}", ok[i])
        };
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {:.3} | {:.3} | {} |",
            l.case,
            pct(l.est.0),
            cell(0),
            ratio(l.est.0, 0),
            pct(l.est.1),
            cell(1),
            ratio(l.est.1, 1),
            l.truth,
            l.main_seconds,
            l.extra_seconds,
            l.how
        );
    }
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/ACCURACY-error-estimate.md");
    if only.is_none() {
        std::fs::write(&path, md).unwrap();
    } else {
        eprintln!("{md}");
    }
    let failed: Vec<_> = lines.iter().filter(|l| l.verdict().contains(&'✗')).map(|l| l.case.as_str()).collect();
    assert!(failed.is_empty(), "outside the honesty band: {failed:?} (table in {})", path.display());
}
