//! Integration tests of `wsdensity design`: a small planted recovery through the binary, the
//! result files (design.toml runs as a spec), and bad input named in the message.

use assert_cmd::Command;
use std::path::{Path, PathBuf};

fn wsd() -> Command {
    Command::cargo_bin("wsdensity").unwrap()
}

/// Runs and expects failure; returns stderr.
fn fails(args: &[&str]) -> String {
    let out = wsd().args(args).output().unwrap();
    assert!(!out.status.success(), "expected failure for {args:?}");
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(!err.contains("panicked"), "panic for {args:?}: {err}");
    err
}

/// A 3-module truss chain (19683 configurations).
fn spec(dir: &Path, name: &str, min: f64, max: f64, angles: usize) -> PathBuf {
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(
        &p,
        format!(
            "name = \"{name}\"\n[grid]\ndx = 0.05\ndy = 0.05\nangles = {angles}\n[[module]]\nname = \"vgt\"\n\
             kind = \"truss\"\nwidth = 0.2\nlegs = {{ states = 3, min = {min}, max = {max} }}\n\
             [[chain]]\nmodule = \"vgt\"\ncount = 3\n"
        ),
    )
    .unwrap();
    p
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn design_recovers_a_planted_target_and_writes_a_runnable_spec() {
    let t = tempfile::tempdir().unwrap();
    let d = t.path();
    let truth = spec(d, "truth", 0.15, 0.25, 36);
    let start = spec(d, "start", 0.17, 0.23, 36);
    let target = d.join("target");
    wsd().args(["enumerate", s(&truth), "--out", s(&target)]).assert().success();
    let out = d.join("design");
    wsd()
        .args(["design", s(&start), "--target", s(&target), "--vary", "vgt.legs.min=0.10..0.30"])
        .args(["--vary", "vgt.legs.max=0.10..0.30", "--evaluations", "300", "--out", s(&out)])
        .assert()
        .success();
    for f in ["design.toml", "design.json", "density.npy", "density.json", "design.png", "xy.png", "theta.png"] {
        assert!(out.join(f).is_file(), "{f}");
    }
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("design.json")).unwrap()).unwrap();
    let best: Vec<f64> = j["best"]["values"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    assert!((best[0] - 0.15).abs() < 0.004 && (best[1] - 0.25).abs() < 0.004, "{best:?}");
    assert!(j["evaluation_count"].as_u64().unwrap() <= 300);
    assert_eq!(j["seed"], 1);
    // design.toml is a spec `workspace` runs as is, giving the design's density.
    let again = d.join("again");
    wsd().args(["workspace", s(&out.join("design.toml")), "--out", s(&again)]).assert().success();
    wsd().args(["diff", s(&again), s(&out)]).assert().success();
    let a = std::fs::read(again.join("density.npy")).unwrap();
    let b = std::fs::read(out.join("density.npy")).unwrap();
    assert_eq!(a, b, "the same density");
}

#[test]
fn design_bad_input_is_named() {
    let t = tempfile::tempdir().unwrap();
    let d = t.path();
    let sp = spec(d, "s", 0.15, 0.25, 36);
    let other = spec(d, "o", 0.15, 0.25, 40);
    let target40 = d.join("t40");
    wsd().args(["enumerate", s(&other), "--out", s(&target40)]).assert().success();
    let missing = d.join("missing");
    let v = ["--vary", "vgt.legs.min=0.10..0.20"];
    let base = |extra: &[&str]| -> String {
        let mut args = vec!["design", s(&sp)];
        args.extend_from_slice(extra);
        fails(&args)
    };
    let cases: Vec<(Vec<&str>, Vec<&str>)> = vec![
        (vec![v[0], v[1]], vec!["--target"]),
        (vec![v[0], v[1], "--objective", "region"], vec!["--region"]),
        (
            vec!["--vary", "arm.width=0.1..0.3", "--objective", "region", "--region", "0..1,0..1"],
            vec!["names no module", "vgt"],
        ),
        (vec!["--vary", "vgt.colour=0.1..0.3", "--objective", "region", "--region", "0..1,0..1"], vec!["legs.min"]),
        (vec!["--vary", "vgt.legs.min=0.3..0.1", "--objective", "region", "--region", "0..1,0..1"], vec!["reversed"]),
        (vec!["--vary", "vgt.legs.min=0.1..0.1", "--objective", "region", "--region", "0..1,0..1"], vec!["empty"]),
        (vec!["--vary", "vgt.legs.min=-1..0.2", "--objective", "region", "--region", "0..1,0..1"], vec!["negative"]),
        (vec!["--vary", "vgt.legs.states=0..3", "--objective", "region", "--region", "0..1,0..1"], vec!["at least 1"]),
        (vec!["--vary", "vgt.name=0..3", "--objective", "region", "--region", "0..1,0..1"], vec!["not numeric"]),
        (vec![v[0], v[1], "--target", s(&target40)], vec!["40 angle bins", "36"]),
        (vec![v[0], v[1], "--target", s(&missing)], vec!["missing"]),
        (vec![v[0], v[1], "--objective", "region", "--region", "1..0,0..1"], vec!["reversed"]),
    ];
    for (extra, needles) in cases {
        let e = base(&extra);
        for n in needles {
            assert!(e.contains(n), "{extra:?}: expected {n:?} in {e}");
        }
    }
    // A corrupt target and a target holding NaN.
    let bad = d.join("bad");
    std::fs::create_dir_all(&bad).unwrap();
    std::fs::copy(target40.join("density.npy"), bad.join("density.npy")).unwrap();
    std::fs::write(bad.join("density.json"), "{ not json").unwrap();
    let e = base(&[v[0], v[1], "--target", s(&bad)]);
    assert!(e.contains("density.json"), "{e}");
    let nan = d.join("nan");
    wsd().args(["enumerate", s(&sp), "--out", s(&nan)]).assert().success();
    let mut a: ndarray::Array3<f64> = ndarray_npy::read_npy(nan.join("density.npy")).unwrap();
    a[[0, 0, 0]] = f64::NAN;
    ndarray_npy::write_npy(nan.join("density.npy"), &a).unwrap();
    let e = base(&[v[0], v[1], "--target", s(&nan)]);
    assert!(e.contains("NaN"), "{e}");
}
