//! Integration tests of the pipeline commands: workspace (every method), compare, fit,
//! evaluate, and convolve/power of series files and of histograms.

use assert_cmd::Command;
use std::path::{Path, PathBuf};

fn wsd() -> Command {
    Command::cargo_bin("wsdensity").unwrap()
}

/// A small chain: four binary-leg trusses (4096 configurations) on a coarse grid.
fn small_spec(dir: &Path) -> PathBuf {
    let p = dir.join("small.toml");
    std::fs::write(
        &p,
        "name = \"small\"\n[grid]\ndx = 0.05\ndy = 0.05\nangles = 24\n[[module]]\nname = \"vgt\"\nkind = \"truss\"\nwidth = 0.2\n\
         legs = { states = 2, min = 0.15, max = 0.25 }\n[[chain]]\nmodule = \"vgt\"\ncount = 4\n",
    )
    .unwrap();
    p
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn fails(args: &[&str]) -> String {
    let out = wsd().args(args).output().unwrap();
    assert!(!out.status.success(), "expected failure for {args:?}");
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(!err.contains("panicked"), "{err}");
    err
}

#[test]
fn workspace_every_method() {
    let tmp = tempfile::tempdir().unwrap();
    let spec = small_spec(tmp.path());
    let spec = spec.to_str().unwrap();
    for (method, extra) in [
        ("auto", vec![]),
        ("enumerate", vec![]),
        ("sample", vec!["--samples", "100000"]),
        ("discrete", vec!["--segment", "2", "--refine", "2"]),
        ("hermite", vec!["--segment", "2", "--order", "8", "--scale", "auto"]),
        ("hermite", vec!["--segment", "2", "--order", "8", "--scale", "0.2", "--truncate", "8"]),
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
        let tol = if method == "hermite" { 0.5 } else { 1e-9 };
        assert!((mass / 4096.0 - 1.0).abs() < tol, "{method}: mass {mass}");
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
    for r in rows {
        assert!(r["relative_l1_xy"].as_f64().unwrap().is_finite());
        assert!(r["seconds"].as_f64().unwrap() >= 0.0);
    }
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
    let out = wsd().arg("diff").arg(p("hh")).arg(p("exact")).output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    let l1: f64 = text
        .lines()
        .find(|l| l.starts_with("relative L1, xy"))
        .unwrap()
        .split(':')
        .nth(1)
        .unwrap()
        .trim()
        .trim_end_matches('%')
        .parse()
        .unwrap();
    // Sparse binary halves on a coarse grid: far from exact, but finite and measured.
    assert!(l1 > 0.0 && l1 < 60.0, "{text}");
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
        assert!(pct > 10.0, "the paper's N = 10 is far from the density: {line}");
    }
    assert!(report.contains("N = 60"), "{report}");
}
