//! Integration tests of the pipeline commands: workspace (every method), compare, fit,
//! evaluate, and convolve/power of series files and of histograms.

mod common;

use common::cli::{diff_percent, fails, read_json as json, small_spec, wsd};

#[test]
fn workspace_every_method() {
    let tmp = tempfile::tempdir().unwrap();
    let spec = small_spec(tmp.path());
    let spec = spec.to_str().unwrap();
    // Relative L1 (xy) bounds against the exact row: a small multiple of what each method
    // measures on this spiky binary chain (sample: of its own expected noise; the others
    // deterministic: 25.3%, 44.1% and 60.3% measured).
    let exact = tmp.path().join("ws-enumerate-0");
    for (method, extra, bound) in [
        ("enumerate", vec![], 0.0),
        ("auto", vec![], 0.0),
        ("sample", vec!["--samples", "100000"], f64::NAN),
        ("discrete", vec!["--segment", "2", "--refine", "2"], 30.0),
        ("hermite", vec!["--segment", "2", "--order", "8", "--scale", "auto"], 50.0),
        ("hermite", vec!["--segment", "2", "--order", "8", "--scale", "0.2", "--truncate", "8"], 70.0),
    ] {
        let out = tmp.path().join(format!("ws-{method}-{}", extra.len()));
        let mut cmd = wsd();
        cmd.args(["workspace", spec, "--method", method, "--out"]).arg(&out).args(&extra);
        let o = cmd.output().unwrap();
        assert!(o.status.success(), "{method}: {}", String::from_utf8_lossy(&o.stderr));
        let meta = json(&out.join("density.json"));
        let expect = if method == "auto" { "enumerate" } else { method };
        assert_eq!(meta["method"], expect);
        assert!(out.join("xy.png").is_file() && out.join("theta.png").is_file());
        let mass = meta["mass"].as_f64().unwrap();
        // Hermite's mass is off by the series' ripples (−2.7% and +1.3% measured).
        let tol = if method == "hermite" { 0.05 } else { 1e-9 };
        assert!((mass / 4096.0 - 1.0).abs() < tol, "{method}: mass {mass}");
        let l1 = diff_percent(&out, &exact, "xy");
        let bound = if bound.is_nan() { 130.0 * meta["noise_l1_xy"].as_f64().unwrap() } else { bound };
        if bound == 0.0 {
            assert_eq!(l1, 0.0, "{method} is exact");
        } else {
            assert!(l1 < bound, "{method} {extra:?}: {l1}% against the exact row (bound {bound}%)");
        }
        if method == "auto" {
            assert!(String::from_utf8_lossy(&o.stdout).contains("chose exact enumeration"));
        }
    }
}

#[test]
fn compare_writes_table_and_picture() {
    let tmp = tempfile::tempdir().unwrap();
    let spec = small_spec(tmp.path());
    let out = tmp.path().join("cmp");
    wsd().args(["-q", "compare"]).arg(&spec).arg("--out").arg(&out).assert().success();
    let md = std::fs::read_to_string(out.join("compare.md")).unwrap();
    assert!(md.contains("| discrete |") && md.contains("| hermite |") && md.contains("exact enumeration"), "{md}");
    let j = json(&out.join("compare.json"));
    let rows = j["rows"].as_array().unwrap();
    assert!(rows.len() >= 7);
    // Bounds a small multiple of the measured errors on this spiky binary chain (sample 0.39%
    // from 10^7 samples; discrete 22–41%; Hermite 25–64%, N = 10 the worst).
    for r in rows {
        let (l1, mass) = (r["relative_l1_xy"].as_f64().unwrap(), r["mass"].as_f64().unwrap() / 4096.0);
        let (bound, mass_tol) = match r["method"].as_str().unwrap() {
            "sample" => (0.01, 1e-9),
            "discrete" => (0.5, 1e-9),
            "hermite" => (0.8, 0.06),
            m => panic!("unexpected method {m}"),
        };
        assert!(l1 < bound, "{r}");
        assert!((mass - 1.0).abs() < mass_tol, "{r}");
        assert!(r["seconds"].as_f64().unwrap() >= 0.0);
        // Every row carries its own error estimate beside the measured error.
        let e = &r["error_estimate"];
        assert!(e["xy"].as_f64().unwrap() > 0.0 && e["3d"].as_f64().unwrap() > 0.0, "{r}");
    }
    assert!(md.contains("estimated xy / 3-D"), "{md}");
    let xy = |method: &str, key: &str, value: serde_json::Value| {
        rows.iter()
            .find(|r| r["method"] == method && r["settings"][key] == value)
            .map(|r| r["relative_l1_xy"].as_f64().unwrap())
            .unwrap()
    };
    // Refinement and more terms help (measured 26.8% → 22.5%, 64% → 25%).
    assert!(xy("discrete", "refine", 2.into()) < xy("discrete", "refine", 1.into()));
    assert!(xy("hermite", "order", 60.into()) < xy("hermite", "order", 10.into()));
    assert!(out.join("compare.png").is_file());
}

#[test]
fn series_fit_power_convolve_evaluate() {
    let tmp = tempfile::tempdir().unwrap();
    let p = |n: &str| tmp.path().join(n);
    let spec = small_spec(tmp.path());
    let half = tmp.path().join("half.toml");
    std::fs::write(&half, std::fs::read_to_string(&spec).unwrap().replace("count = 4", "count = 2")).unwrap();
    wsd()
        .args(["-q", "fit"])
        .arg(&half)
        .args(["--order", "8", "--scale", "auto", "--out"])
        .arg(p("a.json"))
        .assert()
        .success();
    let a = json(&p("a.json"));
    assert_eq!(a["format"], "wsdensity-hermite-series-1");
    assert_eq!(a["shape"], serde_json::json!([8, 8, 8]));
    wsd().args(["-q", "convolve"]).arg(p("a.json")).arg(p("a.json")).arg("--out").arg(p("c.json")).assert().success();
    wsd().args(["-q", "power"]).arg(p("a.json")).args(["--times", "2", "--out"]).arg(p("d.json")).assert().success();
    let (c, d) = (json(&p("c.json")), json(&p("d.json")));
    assert_eq!(c["shape"], serde_json::json!([22, 22, 8]));
    assert_eq!(c["a"], d["a"], "power 2 is one convolution of the series with itself");
    assert_eq!(c["provenance"]["configurations"], "4096");
    wsd()
        .args(["-q", "power"])
        .arg(p("a.json"))
        .args(["--times", "3", "--truncate", "8", "--out"])
        .arg(p("e.json"))
        .assert()
        .success();
    assert_eq!(json(&p("e.json"))["shape"], serde_json::json!([8, 8, 8]));
    // Evaluate on the grid of an exact result and on a default grid.
    wsd().args(["-q", "enumerate"]).arg(&spec).arg("--out").arg(p("exact")).assert().success();
    wsd()
        .args(["-q", "evaluate"])
        .arg(p("c.json"))
        .arg("--like")
        .arg(p("exact/density.json"))
        .arg("--out")
        .arg(p("ev"))
        .assert()
        .success();
    let (ev, ex) = (json(&p("ev/density.json")), json(&p("exact/density.json")));
    assert_eq!(ev["grid"], ex["grid"]);
    assert_eq!(ev["configurations"], "4096");
    wsd().args(["-q", "evaluate"]).arg(p("a.json")).arg("--out").arg(p("ev2")).assert().success();
    assert!(p("ev2/xy.png").is_file());
}

#[test]
fn histogram_convolve_and_power() {
    let tmp = tempfile::tempdir().unwrap();
    let p = |n: &str| tmp.path().join(n);
    let spec = small_spec(tmp.path());
    let half = tmp.path().join("half.toml");
    std::fs::write(&half, std::fs::read_to_string(&spec).unwrap().replace("count = 4", "count = 2")).unwrap();
    wsd().args(["-q", "enumerate"]).arg(&half).arg("--out").arg(p("h")).assert().success();
    wsd().args(["-q", "convolve"]).arg(p("h")).arg(p("h/density.json")).arg("--out").arg(p("hh")).assert().success();
    wsd().args(["-q", "power"]).arg(p("h")).args(["--times", "2", "--out"]).arg(p("hp")).assert().success();
    let (a, b) = (json(&p("hh/density.json")), json(&p("hp/density.json")));
    assert_eq!(a["configurations"], "4096");
    assert!((a["mass"].as_f64().unwrap() - 4096.0).abs() < 1e-8);
    assert_eq!(a["grid"], b["grid"]);
    // `diff` measures the distance of the convolution from the exact whole.
    wsd().args(["-q", "enumerate"]).arg(&spec).arg("--out").arg(p("exact")).assert().success();
    let l1 = diff_percent(&p("hh"), &p("exact"), "xy");
    // Sparse binary halves on a coarse grid: far from exact (measured 26.8%, the bilinear
    // discrete row of `compare`), but bounded.
    assert!(l1 > 10.0 && l1 < 32.0, "{l1}%");
    // Mismatched grids: a clear error naming both spacings.
    let other = tmp.path().join("other.toml");
    std::fs::write(&other, std::fs::read_to_string(&half).unwrap().replace("angles = 24", "angles = 36")).unwrap();
    wsd().args(["-q", "enumerate"]).arg(&other).arg("--out").arg(p("o")).assert().success();
    let err =
        fails(&["convolve", p("h").to_str().unwrap(), p("o").to_str().unwrap(), "--out", p("bad").to_str().unwrap()]);
    assert!(err.contains("Nθ = 24") && err.contains("Nθ = 36"), "{err}");
    assert!(!p("bad/density.npy").exists());
    let err = fails(&["diff", p("h").to_str().unwrap(), p("o").to_str().unwrap()]);
    assert!(err.contains("Nθ = 36"), "{err}");
}

#[test]
fn bad_series_files_are_named() {
    let tmp = tempfile::tempdir().unwrap();
    let good = serde_json::json!({
        "format": "wsdensity-hermite-series-1", "scale": 0.2, "shape": [1, 1, 2], "log_factor": 0.0,
        "a": [1.0, 0.5], "b": [0.0, 0.1], "provenance": {}
    });
    let cases = [
        ("shape", serde_json::json!([2, 1, 2]), "shape"),
        ("scale", serde_json::json!(-1.0), "scale"),
        ("a", serde_json::json!([1.0]), "a"),
        ("format", serde_json::json!("something-else"), "format"),
    ];
    for (field, value, needle) in cases {
        let mut v = good.clone();
        v[field] = value;
        let f = tmp.path().join(format!("bad-{field}.json"));
        std::fs::write(&f, v.to_string()).unwrap();
        let err = fails(&["evaluate", f.to_str().unwrap(), "--out", tmp.path().join("o").to_str().unwrap()]);
        assert!(err.contains(needle) && err.contains(&format!("bad-{field}.json")), "{field}: {err}");
    }
    // NaN is not JSON; a file with it is refused by the parser, naming the file.
    let f = tmp.path().join("nan.json");
    std::fs::write(&f, good.to_string().replace("0.5", "NaN")).unwrap();
    let err =
        fails(&["power", f.to_str().unwrap(), "--times", "2", "--out", tmp.path().join("x.json").to_str().unwrap()]);
    assert!(err.contains("nan.json"), "{err}");
}

#[test]
fn paper_reproduction_writes_figures_and_report() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("paper");
    wsd()
        .args(["-q", "workspace", "--method", "hermite", "--paper", "--samples", "2000000", "--out"])
        .arg(&out)
        .assert()
        .success();
    for f in [
        "fig6-histogram-4.png",
        "fig7-series-4.png",
        "fig8-convolution.png",
        "fig9-truncated.png",
        "fig10-reference-8.png",
        "report.md",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    // The paper's settings are poor and the report says by how much (a percentage per stage).
    for stage in ["| 7 |", "| 8 |", "| 9 |"] {
        let line =
            report.lines().find(|l| l.starts_with(stage)).unwrap_or_else(|| panic!("{stage} row missing:\n{report}"));
        let pct: f64 = line.split('|').nth(5).unwrap().trim().trim_end_matches('%').parse().unwrap();
        // Measured 75.1%, 45.5% and 105.2% (2·10^6-sample reference, 1.6% noise): within 20%.
        let measured = [("| 7 |", 75.1), ("| 8 |", 45.5), ("| 9 |", 105.2)].iter().find(|m| m.0 == stage).unwrap().1;
        assert!((pct / measured - 1.0).abs() < 0.2, "the paper's N = 10 stage moved: {line}");
    }
    // The contrast rows (N = 60, reduced N = 60, discrete R = 2) are limited by the reference's
    // own 1.6% noise (measured 1.68%, 1.71%, 1.62%).
    let contrast: Vec<f64> = report
        .lines()
        .filter(|l| l.starts_with("| Hermite–Fourier series") || l.starts_with("| discrete convolution"))
        .map(|l| l.split('|').nth(3).unwrap().trim().trim_end_matches('%').parse().unwrap())
        .collect();
    assert_eq!(contrast.len(), 3, "{report}");
    assert!(contrast.iter().all(|&p| p < 2.5), "{contrast:?}");
    assert!(report.contains("N = 60"), "{report}");
}
