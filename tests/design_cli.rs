//! Integration tests of `wsdensity design`: a small planted recovery through the binary, the
//! result files (design.toml runs as a spec), and bad input named in the message.

mod common;

use common::cli::{fails, wsd};
use std::path::{Path, PathBuf};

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

fn design_json(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("design.json")).unwrap()).unwrap()
}

fn values(j: &serde_json::Value, side: &str) -> Vec<f64> {
    j[side]["values"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect()
}

/// The density of a result directory at the bins holding `frames` (x, y, θ).
fn density_at(dir: &Path, frames: &[(f64, f64, f64)]) -> Vec<f64> {
    let (h, _) = wsdensity::output::read_histogram(dir).unwrap();
    let g = h.grid;
    let f = h.log_factor.exp();
    frames
        .iter()
        .map(|&(x, y, t)| {
            let i = (x / g.spacing.dx).round() as i64 - g.i0;
            let j = (y / g.spacing.dy).round() as i64 - g.j0;
            let k = (t.rem_euclid(std::f64::consts::TAU) / g.spacing.dtheta()).round() as usize % g.n_theta();
            if i < 0 || j < 0 || i as usize >= g.nx || j as usize >= g.ny {
                0.0
            } else {
                h.values[[i as usize, j as usize, k]] * f
            }
        })
        .collect()
}

#[test]
fn frames_objective_with_mean_and_min_aggregates_is_the_density_at_the_frames() {
    let t = tempfile::tempdir().unwrap();
    let d = t.path();
    let sp = spec(d, "s", 0.15, 0.25, 36);
    // Frames on bin centres (Δ = 0.05, Δθ = 10°) that the 3-module arm reaches.
    let frames = [(0.0, 0.55, 0.0), (0.05, 0.5, 0.0), (-0.1, 0.55, std::f64::consts::PI / 18.0)];
    let csv = d.join("frames.csv");
    let text: String = frames.iter().map(|(x, y, th)| format!("{x},{y},{th}\n")).collect();
    std::fs::write(&csv, format!("x,y,theta\n{text}")).unwrap();
    let ws = d.join("ws");
    wsd().args(["workspace", s(&sp), "--out", s(&ws)]).assert().success();
    let dens = density_at(&ws, &frames);
    assert!(dens.iter().all(|&v| v > 0.0), "the start reaches every frame: {dens:?}");
    for (aggregate, expect) in
        [("mean", dens.iter().sum::<f64>() / 3.0), ("min", dens.iter().copied().fold(f64::INFINITY, f64::min))]
    {
        let out = d.join(format!("design-{aggregate}"));
        wsd()
            .args(["design", s(&sp), "--objective", "region", "--frames", s(&csv), "--aggregate", aggregate])
            .args(["--require-reach", "--vary", "vgt.legs.max=0.20..0.30", "--evaluations", "40", "--out", s(&out)])
            .assert()
            .success();
        let j = design_json(&out);
        assert_eq!(j["objective"]["aggregate"], aggregate);
        assert_eq!(j["objective"]["require_reach"], true);
        assert_eq!(j["objective"]["region"]["frames"].as_array().unwrap().len(), 3);
        let start = j["start"]["objective"].as_f64().unwrap();
        assert!((start - expect).abs() <= 1e-9 * expect, "{aggregate}: {start} vs {expect} from `workspace`");
        let best = j["best"]["objective"].as_f64().unwrap();
        assert!(best >= start, "{aggregate}: best {best} < start {start}");
        // The reported best is the density at the frames of the best design's own result.
        let at_best = density_at(&out, &frames);
        let agg = if aggregate == "mean" {
            at_best.iter().sum::<f64>() / 3.0
        } else {
            at_best.iter().copied().fold(f64::INFINITY, f64::min)
        };
        assert!((best - agg).abs() <= 1e-9 * agg, "{aggregate}: {best} vs {agg}");
        // --require-reach: every feasible evaluation reaches every frame; infeasible ones say why.
        for e in j["evaluations"].as_array().unwrap() {
            if e["score"].is_object() {
                assert_eq!(e["score"]["unreached"], 0, "{e}");
            } else {
                let why = e["infeasible"].as_str().unwrap();
                assert!(why.contains("unreached") || why.contains("truss"), "{why}");
            }
        }
    }
    // A frame the start cannot reach makes the start infeasible under --require-reach.
    std::fs::write(&csv, "0,0.55,0\n5,5,0\n").unwrap();
    let e = fails(&[
        "design",
        s(&sp),
        "--objective",
        "region",
        "--frames",
        s(&csv),
        "--require-reach",
        "--vary",
        "vgt.legs.max=0.20..0.30",
        "--out",
        s(&d.join("x")),
    ]);
    assert!(e.contains("start design is infeasible") && e.contains("unreached"), "{e}");
    // A bad frames file names the file and the line.
    std::fs::write(&csv, "0,0.55,0\n1,oops,0\n").unwrap();
    let e = fails(&[
        "design",
        s(&sp),
        "--objective",
        "region",
        "--frames",
        s(&csv),
        "--vary",
        "vgt.legs.max=0.20..0.30",
        "--out",
        s(&d.join("x")),
    ]);
    assert!(e.contains("frames.csv") && e.contains('2'), "{e}");
}

#[test]
fn absolute_compares_densities_and_the_default_their_shapes() {
    let t = tempfile::tempdir().unwrap();
    let d = t.path();
    let sp = spec(d, "s", 0.15, 0.25, 36);
    let target = d.join("target");
    wsd().args(["enumerate", s(&sp), "--out", s(&target)]).assert().success();
    // The same shape, twice the density.
    let mut a: ndarray::Array3<f64> = ndarray_npy::read_npy(target.join("density.npy")).unwrap();
    a *= 2.0;
    ndarray_npy::write_npy(target.join("density.npy"), &a).unwrap();
    for (absolute, expect) in [(false, 0.0), (true, 0.5)] {
        let out = d.join(format!("design-{absolute}"));
        let mut cmd = wsd();
        cmd.args(["design", s(&sp), "--target", s(&target), "--vary", "vgt.width=0.15..0.25"]).args([
            "--evaluations",
            "3",
            "--out",
            s(&out),
        ]);
        if absolute {
            cmd.arg("--absolute");
        }
        cmd.assert().success();
        let j = design_json(&out);
        assert_eq!(j["objective"]["absolute"], absolute);
        let start = j["start"]["objective"].as_f64().unwrap();
        assert!((start - expect).abs() < 1e-12, "absolute = {absolute}: {start}");
    }
}

#[test]
fn integer_states_are_searched_over_their_values() {
    let t = tempfile::tempdir().unwrap();
    let d = t.path();
    let truth = spec(d, "truth", 0.15, 0.25, 36);
    let start = std::fs::read_to_string(&truth).unwrap().replace("states = 3", "states = 2");
    let start_path = d.join("start.toml");
    std::fs::write(&start_path, start).unwrap();
    let target = d.join("target");
    wsd().args(["enumerate", s(&truth), "--out", s(&target)]).assert().success();
    let out = d.join("design");
    wsd()
        .args(["design", s(&start_path), "--target", s(&target), "--vary", "vgt.legs.states=1..6"])
        .args(["--vary", "vgt.legs.max=0.20..0.30", "--evaluations", "200", "--out", s(&out)])
        .assert()
        .success();
    let j = design_json(&out);
    let best = values(&j, "best");
    assert_eq!(best[0], 3.0, "{best:?}");
    assert!((best[1] - 0.25).abs() < 0.004, "{best:?}");
    assert_eq!(j["parameters"][0]["integer"], true);
    for e in j["evaluations"].as_array().unwrap() {
        let v = e["values"][0].as_f64().unwrap();
        assert!(v.fract() == 0.0 && (1.0..=6.0).contains(&v), "{e}");
    }
    let toml_text = std::fs::read_to_string(out.join("design.toml")).unwrap();
    assert!(toml_text.contains("states = 3"), "{toml_text}");
}

#[test]
fn a_module_used_several_times_varies_everywhere_and_separate_modules_separately() {
    let t = tempfile::tempdir().unwrap();
    let d = t.path();
    // Chain a, a, b: two definitions of the same truss; `a` used twice.
    let two = |a_max: f64, b_max: f64| {
        format!(
            "name = \"two\"\n[grid]\ndx = 0.05\ndy = 0.05\nangles = 36\n\
             [[module]]\nname = \"a\"\nkind = \"truss\"\nwidth = 0.2\nlegs = {{ states = 3, min = 0.15, max = {a_max} }}\n\
             [[module]]\nname = \"b\"\nkind = \"truss\"\nwidth = 0.2\nlegs = {{ states = 3, min = 0.15, max = {b_max} }}\n\
             [[chain]]\nmodule = \"a\"\ncount = 2\n[[chain]]\nmodule = \"b\"\n"
        )
    };
    std::fs::write(d.join("truth.toml"), two(0.25, 0.21)).unwrap();
    std::fs::write(d.join("start.toml"), two(0.21, 0.21)).unwrap();
    let target = d.join("target");
    wsd().args(["enumerate", s(&d.join("truth.toml")), "--out", s(&target)]).assert().success();
    let out = d.join("design");
    wsd()
        .args(["design", s(&d.join("start.toml")), "--target", s(&target), "--vary", "a.legs.max=0.18..0.30"])
        .args(["--evaluations", "150", "--out", s(&out)])
        .assert()
        .success();
    let j = design_json(&out);
    let best = values(&j, "best")[0];
    assert!((best - 0.25).abs() < 0.002, "{best}");
    // Only both uses of `a` changing reproduces the target; `b` keeps its value.
    assert!(j["best"]["objective"].as_f64().unwrap() < 0.05, "{}", j["best"]["objective"]);
    let spec = wsdensity::spec::Spec::from_file(&out.join("design.toml")).unwrap();
    assert_eq!(spec.chain.len(), 3);
    let toml: toml::Table = toml::from_str(&std::fs::read_to_string(out.join("design.toml")).unwrap()).unwrap();
    let modules = toml["module"].as_array().unwrap();
    let max_of = |name: &str| {
        let m = modules.iter().find(|m| m["name"].as_str() == Some(name)).unwrap();
        m["legs"]["max"].as_float().unwrap()
    };
    assert_eq!(max_of("a"), best);
    assert_eq!(max_of("b"), 0.21);
}

#[test]
fn time_limit_stops_the_search() {
    let t = tempfile::tempdir().unwrap();
    let d = t.path();
    let sp = spec(d, "s", 0.15, 0.25, 36);
    let target = d.join("target");
    wsd().args(["enumerate", s(&sp), "--out", s(&target)]).assert().success();
    let out = d.join("design");
    wsd()
        .args(["design", s(&sp), "--target", s(&target), "--vary", "vgt.width=0.15..0.25"])
        .args(["--evaluations", "1000", "--time-limit", "1e-9", "--out", s(&out)])
        .assert()
        .success();
    let j = design_json(&out);
    assert_eq!(j["evaluation_count"], 1, "only the start");
    assert!(j["termination"].as_str().unwrap().contains("budget"), "{}", j["termination"]);
    assert!(
        fails(&["design", s(&sp), "--target", s(&target), "--vary", "vgt.width=0.15..0.25", "--time-limit", "0"])
            .contains("time-limit")
    );
}
