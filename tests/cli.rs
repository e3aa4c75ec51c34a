//! Integration tests of the `wsdensity` command line: outputs exist and parse; bad input
//! exits non-zero with a message naming the problem.

mod common;

use common::cli::{example, fails, read_json, read_npy, write_spec, wsd};
use std::path::Path;

fn check_result_dir(dir: &Path, method: &str) -> serde_json::Value {
    for f in ["density.npy", "density.json", "xy.png", "theta.png"] {
        assert!(dir.join(f).is_file(), "{f} missing in {}", dir.display());
    }
    let meta = read_json(&dir.join("density.json"));
    assert_eq!(meta["method"], method);
    let g = &meta["grid"];
    let (shape, data) = read_npy(&dir.join("density.npy"));
    assert_eq!(
        shape,
        vec![
            g["nx"].as_u64().unwrap() as usize,
            g["ny"].as_u64().unwrap() as usize,
            g["angles"].as_u64().unwrap() as usize
        ]
    );
    let vol = g["dx"].as_f64().unwrap() * g["dy"].as_f64().unwrap() * 2.0 * std::f64::consts::PI
        / g["angles"].as_f64().unwrap();
    let mass: f64 = data.iter().sum::<f64>() * vol;
    assert!((mass / meta["mass"].as_f64().unwrap() - 1.0).abs() < 1e-9);
    for f in ["xy.png", "theta.png"] {
        let png = std::fs::read(dir.join(f)).unwrap();
        assert_eq!(&png[1..4], b"PNG");
    }
    meta
}

#[test]
fn info_defaults_to_the_paper() {
    let out = wsd().arg("info").output().unwrap();
    assert!(out.status.success());
    let s = String::from_utf8_lossy(&out.stdout);
    assert!(s.contains("281474976710656") && s.contains("64 states"), "{s}");
}

#[test]
fn enumerate_writes_exact_counts() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("half");
    wsd()
        .args(["--quiet", "enumerate"])
        .arg(example("paper-section-4-half.toml"))
        .arg("--out")
        .arg(&out)
        .assert()
        .success();
    let meta = check_result_dir(&out, "enumerate");
    assert_eq!(meta["configurations"], "16777216");
    assert!((meta["mass"].as_f64().unwrap() - 16777216.0).abs() < 1e-3);
}

#[test]
fn sample_writes_scaled_density_and_noise() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("mc");
    wsd().args(["sample", "--samples", "200000", "--seed", "5", "--out"]).arg(&out).assert().success();
    let meta = check_result_dir(&out, "sample");
    assert_eq!(meta["samples"], 200000);
    assert!(meta["noise_l1"].as_f64().unwrap() > 0.0);
    assert!((meta["mass"].as_f64().unwrap() / 2.81474976710656e14 - 1.0).abs() < 1e-9);
}

#[test]
fn mixed_chain_example_runs() {
    let tmp = tempfile::tempdir().unwrap();
    wsd().args(["-q", "enumerate"]).arg(example("mixed-chain.toml")).arg("--out").arg(tmp.path()).assert().success();
    check_result_dir(tmp.path(), "enumerate");
}

#[test]
fn enumeration_limit_suggests_sampling() {
    let tmp = tempfile::tempdir().unwrap();
    let err = fails(&["enumerate", "--out", tmp.path().to_str().unwrap()]);
    assert!(err.contains("wsdensity sample"), "{err}");
    assert!(!tmp.path().join("density.npy").exists());
}

#[test]
fn bad_specs_are_named() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("o");
    let out = out.to_str().unwrap();
    let base = "name = \"x\"\n[[module]]\nname = \"m\"\nkind = \"truss\"\nwidth = 0.2\n";
    let cases: Vec<(String, Vec<&str>)> = vec![
        (
            format!("{base}legs = {{ states = 2, min = 0.15, max = 0.25 }}\nheight = 2\n"),
            vec!["unknown field `height`", "line 7"],
        ),
        ("name = \"x\"\n[[module]]\nname = \"m\"\nwidth = 0.2\n".into(), vec!["missing field `kind`"]),
        (format!("{base}legs = {{ states = \"four\", min = 0.15, max = 0.25 }}\n"), vec!["line 6"]),
        (format!("{base}legs = {{ states = 2, min = nan, max = 0.25 }}\n"), vec!["legs.min", "finite"]),
        (format!("{base}legs = {{ states = 2, min = -0.1, max = 0.25 }}\n"), vec!["legs.min", "negative"]),
        (format!("{base}legs = {{ states = 2, min = 0.3, max = 0.25 }}\n"), vec!["min = 0.3 > max = 0.25"]),
        (format!("{base}legs = {{ states = 0, min = 0.15, max = 0.25 }}\n"), vec!["legs.states", "got 0"]),
        (
            format!("{base}legs = {{ states = 2, min = 0.01, max = 0.02 }}\n"),
            vec!["infeasible truss state", "\"m\"", "left = 0.01"],
        ),
        (
            format!("{base}legs = {{ states = 2, min = 0.15, max = 0.25 }}\n[[chain]]\nmodule = \"arm\"\n"),
            vec!["unknown module \"arm\""],
        ),
        (
            format!(
                "name = \"x\"\n[grid]\ndx = 1e-5\ndy = 1e-5\nangles = 5000\n{}legs = {{ states = 2, min = 0.15, max = 0.25 }}\n",
                &base[11..]
            ),
            vec!["MiB", "fixed limit", "2^31", "does not raise", "coarser [grid]"],
        ),
        (
            format!(
                "name = \"x\"\n[grid]\ndx = 1e-4\ndy = 1e-4\nangles = 200\n{}legs = {{ states = 2, min = 0.15, max = 0.25 }}\n",
                &base[11..]
            ),
            vec!["MiB", "limit", "--memory-limit"],
        ),
        (
            "name = \"x\"\n[[module]]\nname = \"m\"\nkind = \"prismatic\"\nextensions = [0.1, inf]\n".into(),
            vec!["extensions[1]", "finite"],
        ),
        (
            "name = \"x\"\n[[module]]\nname = \"m\"\nkind = \"revolute\"\nlength = -1.0\nangles = [0.0]\n".into(),
            vec!["length", "negative"],
        ),
        (
            "name = \"x\"\n[[module]]\nname = \"m\"\nkind = \"table\"\nstates = [[0.0, 0.1]]\n".into(),
            vec!["states[0]", "got 2 values"],
        ),
        (
            "name = \"x\"\n[[module]]\nname = \"m\"\nkind = \"table\"\nfile = \"missing.csv\"\n".into(),
            vec!["missing.csv"],
        ),
    ];
    for (text, needles) in cases {
        let spec = write_spec(tmp.path(), &text);
        let err = fails(&["enumerate", spec.to_str().unwrap(), "--out", out]);
        for n in needles {
            assert!(err.contains(n), "expected {n:?} in {err:?} for spec:\n{text}");
        }
        assert!(err.contains("spec.toml"), "the file is named: {err}");
    }
    assert!(!Path::new(out).join("density.npy").exists(), "nothing written on errors");
}

#[test]
fn unwritable_output_is_reported() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("plain-file");
    std::fs::write(&file, "x").unwrap();
    let err =
        fails(&["enumerate", example("paper-section-4-half.toml").to_str().unwrap(), "--out", file.to_str().unwrap()]);
    assert!(err.contains("plain-file"), "{err}");
}

#[test]
fn missing_spec_file_is_reported() {
    let err = fails(&["info", "/nonexistent/spec.toml"]);
    assert!(err.contains("/nonexistent/spec.toml"), "{err}");
}

#[test]
fn bad_time_budgets_are_named() {
    let d = tempfile::tempdir().unwrap();
    let o = d.path().join("o").display().to_string();
    for bad in ["0", "-1", "nan", "inf", "soon"] {
        let err = fails(&["workspace", &format!("--time-budget={bad}"), "-o", &o]);
        assert!(err.contains("--time-budget") && err.contains("positive number of seconds"), "{bad}: {err}");
    }
    assert!(!d.path().join("o").exists());
}
