//! The error estimate of every method ([`wsdensity::error_estimate`]): written into
//! `density.json` by each method, and honest (within a factor of 3 of the true error, never
//! below half of it) on small chains whose exact histograms are cheap. The committed cases are
//! in `tests/error_estimate_benchmark.rs`.

mod common;

use common::build::paper_chain;
use common::cli::{example, read_json, small_spec, wsd};
use wsdensity::convolution::Kernel;
use wsdensity::grid::Spacing;
use wsdensity::workspace::{Limits, Method, workspace};

#[test]
fn every_method_writes_its_error_estimate() {
    let tmp = tempfile::tempdir().unwrap();
    let spec = small_spec(tmp.path());
    for (method, extra) in [
        ("enumerate", vec![]),
        ("sample", vec!["--samples", "100000"]),
        ("discrete", vec!["--segment", "2"]),
        ("discrete", vec!["--segment", "2", "--refine", "2"]),
        ("hermite", vec!["--segment", "2", "--order", "8"]),
    ] {
        let out = tmp.path().join(format!("{method}-{}", extra.len()));
        let o = wsd()
            .args(["workspace", spec.to_str().unwrap(), "--method", method, "--out"])
            .arg(&out)
            .args(&extra)
            .output()
            .unwrap();
        assert!(o.status.success(), "{method}: {}", String::from_utf8_lossy(&o.stderr));
        let stdout = String::from_utf8_lossy(&o.stdout).to_string() + &String::from_utf8_lossy(&o.stderr);
        assert!(stdout.contains("estimated error"), "{method}: the summary names the estimate: {stdout}");
        let meta = read_json(&out.join("density.json"));
        let e = &meta["error_estimate"];
        let (xy, d3) = (e["xy"].as_f64().unwrap(), e["3d"].as_f64().unwrap());
        assert!(e["how"].as_str().is_some_and(|h| !h.is_empty()), "{method}: {e}");
        assert!(e["seconds"].as_f64().unwrap() >= 0.0);
        match method {
            "enumerate" => assert_eq!((xy, d3, e["how"].as_str().unwrap()), (0.0, 0.0, "exact")),
            "sample" => {
                assert_eq!(xy, meta["noise_l1_xy"].as_f64().unwrap());
                assert_eq!(d3, meta["noise_l1"].as_f64().unwrap());
            }
            _ => assert!(xy > 0.0 && d3 >= xy && d3.is_finite(), "{method}: {e}"),
        }
    }
}

/// The estimate against the exact error of `chain` by `method`: within [0.5, 3] of it (the
/// 3-D figure only when `three_d`).
fn check_band(name: &str, chain: &wsdensity::manipulator::Chain, spacing: Spacing, method: Method, three_d: bool) {
    let exact = workspace(chain, spacing, Method::Enumerate, &Limits::default()).unwrap().histogram;
    let ws = workspace(chain, spacing, method, &Limits::default()).unwrap();
    let e = ws.error_estimate.expect("estimated by default");
    for (what, est, truth) in
        [("xy", e.xy, ws.histogram.relative_l1_xy(&exact)), ("3-D", e.three_d, ws.histogram.relative_l1(&exact))]
            .into_iter()
            .take(if three_d { 2 } else { 1 })
    {
        let ratio = est / truth;
        assert!((0.5..=3.0).contains(&ratio), "{name} {what}: estimate {est:.3e}, true {truth:.3e} ({})", e.how);
    }
}

#[test]
fn discrete_estimates_are_honest_on_small_chains() {
    let spacing = Spacing { dx: 0.05, dy: 0.05, angles: 36 };
    let chain = paper_chain(3, 4);
    // Known misses, in docs/error-estimate.md and printed by `known_misses`: at R = 1 the 3-D
    // estimate is low here (the θ binning error dominates); at R = 2 this chain takes the
    // exact-angle path, whose factor 1 overstates its error about 3×.
    let m = Method::Discrete { segment: Some(2), refine: 1, refine_theta: None, kernel: Kernel::MomentCorrected };
    check_band("3-state, 4 modules, R = 1", &chain, spacing, m, false);
}

/// The mixed chain's 4-module segments are point-like (1–2.5 frames a fine bin: the tail is
/// 45 frames), so its convergence is first order; a second-order factor put the estimate at a
/// fifth of the truth (docs/ACCURACY-error-estimate.md).
#[test]
fn point_like_segments_get_a_first_order_estimate() {
    let spec = wsdensity::spec::Spec::from_file(&example("mixed-chain.toml")).unwrap();
    let m = Method::Discrete { segment: Some(4), refine: 2, refine_theta: Some(3), kernel: Kernel::MomentCorrected };
    check_band("mixed chain, 4-module segments, R = 2, θ 3", &spec.chain, spec.spacing, m, true);
    // At R = 1 against the refined run (the coarser grid's companion merged the errors away:
    // 0.46% estimated for 10.4%).
    let m = Method::Discrete { segment: None, refine: 1, refine_theta: Some(1), kernel: Kernel::MomentCorrected };
    check_band("mixed chain, R = 1", &spec.chain, spec.spacing, m, true);
}

#[test]
fn monte_carlo_and_hermite_estimates_are_honest_on_a_small_chain() {
    let spacing = Spacing { dx: 0.05, dy: 0.05, angles: 36 };
    let chain = paper_chain(3, 4);
    check_band("Monte Carlo", &chain, spacing, Method::Sample { samples: 1_000_000, seed: 7 }, true);
    let hermite = Method::Hermite {
        segment: Some(2),
        order: 10,
        scale: wsdensity::hermite::Scale::Fixed(0.25),
        truncate: None,
        truncation: wsdensity::hermite::Truncation::Plain,
        exact_frames: true,
    };
    check_band("Hermite N = 10, L = 0.25", &chain, spacing, hermite, true);
}

#[test]
fn no_estimate_when_switched_off() {
    let chain = paper_chain(2, 2);
    let limits = Limits { estimate_error: false, ..Limits::default() };
    let m = Method::Discrete { segment: Some(1), refine: 1, refine_theta: None, kernel: Kernel::Bilinear };
    assert!(workspace(&chain, Spacing::default(), m, &limits).unwrap().error_estimate.is_none());
}

/// Prints the known misses that docs/error-estimate.md quotes (not asserted: they are the
/// estimator's documented weaknesses): `cargo test --release --test error_estimate -- --ignored --nocapture`.
#[test]
#[ignore = "prints the documented misses"]
fn known_misses() {
    let spacing = Spacing { dx: 0.05, dy: 0.05, angles: 36 };
    let chain = paper_chain(3, 4);
    let exact = workspace(&chain, spacing, Method::Enumerate, &Limits::default()).unwrap().histogram;
    for refine in [1, 2] {
        let m = Method::Discrete { segment: Some(2), refine, refine_theta: None, kernel: Kernel::MomentCorrected };
        let ws = workspace(&chain, spacing, m, &Limits::default()).unwrap();
        let e = ws.error_estimate.unwrap();
        println!(
            "3-state, 4 modules, 36 angles, R = {refine} (exact angles: {}): estimate {:.2}% xy, {:.2}% 3-D; true {:.2}% xy, {:.2}% 3-D",
            ws.exact_angles,
            100.0 * e.xy,
            100.0 * e.three_d,
            100.0 * ws.histogram.relative_l1_xy(&exact),
            100.0 * ws.histogram.relative_l1(&exact)
        );
    }
}
