//! The command line with spatial specs (`space = "SE3"`, docs/se3.md): results on disk in the
//! documented formats, and every bad input of issue 13 refused with a message naming it.

mod common;

use common::cli::{example, fails, read_json, read_npy, succeeds, write_spec};
use std::path::{Path, PathBuf};

/// Four twisted binary-leg trusses (8 states each, 4096 configurations) on a coarse grid.
fn small(dir: &Path, count: usize, extra_grid: &str) -> PathBuf {
    let p = dir.join(format!("small{count}.toml"));
    std::fs::write(
        &p,
        format!(
            "name = \"small\"\nspace = \"SE3\"\n[grid]\ndx = 0.1\ndy = 0.1\ndz = 0.1\n{extra_grid}\
             [[module]]\nname = \"vgt\"\nkind = \"truss\"\ntwist = 1.5707963267948966\nwidth = 0.2\n\
             legs = {{ states = 2, min = 0.15, max = 0.25 }}\n[[chain]]\nmodule = \"vgt\"\ncount = {count}\n"
        ),
    )
    .unwrap();
    p
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Checks the files of a spatial result and returns its metadata.
fn check_spatial_dir(dir: &Path, method: &str, full: bool) -> serde_json::Value {
    let meta = read_json(&dir.join("density.json"));
    assert_eq!(meta["space"], "SE3");
    assert_eq!(meta["method"], method);
    let g = &meta["grid"];
    let dim = |k: &str| g[k].as_u64().unwrap() as usize;
    let (shape, data) = read_npy(&dir.join("position.npy"));
    assert_eq!(shape, vec![dim("nx"), dim("ny"), dim("nz")]);
    let vol = g["dx"].as_f64().unwrap() * g["dy"].as_f64().unwrap() * g["dz"].as_f64().unwrap();
    let mass = data.iter().sum::<f64>() * vol;
    assert!((mass / meta["mass"].as_f64().unwrap() - 1.0).abs() < 1e-9);
    let configs: f64 = meta["configurations"].as_str().unwrap().parse().unwrap();
    assert!((mass * meta["log_factor"].as_f64().unwrap().exp() / configs - 1.0).abs() < 1e-9, "mass {mass}");
    let vti = std::fs::read_to_string(dir.join("position.vti")).unwrap();
    assert!(vti.starts_with("<?xml") && vti.contains("ImageData") && vti.trim_end().ends_with("</VTKFile>"));
    for f in ["xy.png", "xz.png", "yz.png"] {
        assert_eq!(&std::fs::read(dir.join(f)).unwrap()[1..4], b"PNG", "{f}");
    }
    assert_eq!(dir.join("histogram.npy").exists(), full);
    assert_eq!(dir.join("orientation.png").exists(), full);
    if full {
        let (hs, rows) = read_npy(&dir.join("histogram.npy"));
        assert_eq!(hs[1], 3);
        assert_eq!(hs[0] as u64, meta["occupied_bins"].as_u64().unwrap());
        let cell_volume = meta["orientation"]["cell_volume"].as_f64().unwrap();
        let from_rows: f64 = rows.chunks_exact(3).map(|r| r[2]).sum::<f64>() * vol * cell_volume;
        assert!((from_rows / mass - 1.0).abs() < 1e-9);
        let (rs, reach) = read_npy(&dir.join("reachability.npy"));
        assert_eq!(rs, shape);
        assert!(reach.iter().all(|r| (0.0..=1.0).contains(r)));
    }
    meta
}

#[test]
fn spatial_commands_write_their_results() {
    let dir = tempfile::tempdir().unwrap();
    let spec = small(dir.path(), 4, "orientation_level = 0\n");
    let info = succeeds(&["info", s(&spec)]);
    assert!(info.contains("space SE3") && info.contains("configurations: 4096") && info.contains("72 cells"), "{info}");
    let e = dir.path().join("e");
    succeeds(&["enumerate", s(&spec), "-o", s(&e)]);
    check_spatial_dir(&e, "enumerate", true);
    let m = dir.path().join("m");
    succeeds(&["sample", s(&spec), "-o", s(&m), "-n", "400000"]);
    let meta = check_spatial_dir(&m, "sample", true);
    assert!(meta["noise_l1_position"].as_f64().unwrap() > 0.0);
    let out = succeeds(&["diff", s(&m), s(&e)]);
    assert!(out.contains("relative L1, position marginal"), "{out}");
    let w = dir.path().join("w");
    let out = succeeds(&["workspace", s(&spec), "-o", s(&w)]);
    assert!(out.contains("chose exact enumeration"), "{out}");
    check_spatial_dir(&w, "enumerate", true);
    let d = dir.path().join("d");
    succeeds(&["workspace", s(&spec), "-o", s(&d), "--method", "discrete", "--segment", "2"]);
    let meta = check_spatial_dir(&d, "discrete", false);
    assert_eq!(meta["settings"]["model"], "bin-mean");
    assert!(meta["error_model"].as_str().unwrap().contains("BENCHMARKS-se3"));
    // Mixing spatial and planar results is refused.
    let planar = dir.path().join("p");
    succeeds(&["enumerate", s(&common::cli::small_spec(dir.path())), "-o", s(&planar)]);
    assert!(fails(&["diff", s(&d), s(&planar)]).contains("spatial result with a planar one"));
}

#[test]
fn compare_runs_the_spatial_methods_against_the_reference() {
    let dir = tempfile::tempdir().unwrap();
    let spec = small(dir.path(), 4, "orientation_level = 0\n");
    let c = dir.path().join("c");
    let out = succeeds(&["compare", s(&spec), "-o", s(&c)]);
    assert!(out.contains("reference: exact"), "{out}");
    let json = read_json(&c.join("compare.json"));
    assert_eq!(json["space"], "SE3");
    assert_eq!(json["reference"]["method"], "enumerate");
    let rows = json["rows"].as_array().unwrap();
    let methods: Vec<&str> = rows.iter().map(|r| r["method"].as_str().unwrap()).collect();
    assert_eq!(methods, ["sample", "discrete", "discrete", "discrete"]);
    for r in rows {
        assert!((r["mass"].as_f64().unwrap() / 4096.0 - 1.0).abs() < 1e-9, "{r}");
        assert!(r["relative_l1_position"].as_f64().unwrap() > 0.0, "{r}");
    }
    // Monte Carlo: its measured error is near its own expected noise.
    let (l1, noise) =
        (rows[0]["relative_l1_position"].as_f64().unwrap(), rows[0]["noise_l1_position"].as_f64().unwrap());
    assert!(l1 > 0.5 * noise && l1 < 1.5 * noise, "{l1} vs {noise}");
    // The default discrete row is what `workspace --method discrete` and `diff` measure.
    assert_eq!(rows[2]["settings"]["model"], "bin-mean");
    let (e, d) = (dir.path().join("e"), dir.path().join("d"));
    succeeds(&["enumerate", s(&spec), "-o", s(&e)]);
    succeeds(&["workspace", s(&spec), "-o", s(&d), "--method", "discrete"]);
    let diff = succeeds(&["diff", s(&d), s(&e)]);
    let shown = format!("{:.4}%", 100.0 * rows[2]["relative_l1_position"].as_f64().unwrap());
    assert!(diff.contains(&shown), "{diff} vs {shown}");
    let md = std::fs::read_to_string(c.join("compare.md")).unwrap();
    assert!(md.contains("| method | settings | seconds | mass | rel. L1 position | expected noise |"), "{md}");
    assert_eq!(md.matches("\n| discrete |").count(), 3, "{md}");
    assert_eq!(&std::fs::read(c.join("compare.png")).unwrap()[1..4], b"PNG");
}

#[test]
fn powers_keep_the_configuration_count() {
    // 8 modules as 4 identical segments of 2: head S² (one full product), tail its marginal.
    let dir = tempfile::tempdir().unwrap();
    let spec = small(dir.path(), 8, "");
    let d = dir.path().join("d");
    let out = succeeds(&["workspace", s(&spec), "-o", s(&d), "--method", "discrete", "--segment", "2"]);
    assert!(out.contains("1 full product(s), 1 position product(s)"), "{out}");
    let meta = check_spatial_dir(&d, "discrete", false);
    assert_eq!(meta["configurations"], "16777216");
    assert_eq!(meta["settings"]["full_products"], 1);
}

#[test]
fn the_joints_example_runs() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("j");
    succeeds(&["enumerate", s(&example("spatial-joints.toml")), "-o", s(&out)]);
    check_spatial_dir(&out, "enumerate", true);
}

#[test]
fn bad_spatial_input_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    let o = s(&out).to_string();
    let head = "name = \"x\"\nspace = \"SE3\"\n";
    let truss =
        "[[module]]\nname = \"vgt\"\nkind = \"truss\"\nwidth = 0.2\nlegs = { states = 2, min = 0.15, max = 0.25 }\n";
    let cases: Vec<(String, Vec<&str>, Vec<&str>)> = vec![
        // `space` misspelt.
        (format!("name = \"x\"\nspace = \"SE4\"\n{truss}"), vec!["info"], vec!["`space`", "\"SE2\" or \"SE3\"", "SE4"]),
        // A zero axis.
        (
            format!(
                "{head}[[module]]\nname = \"j\"\nkind = \"revolute3\"\naxis = [0.0, 0.0, 0.0]\nangles = [0.0, 1.0]\n"
            ),
            vec!["enumerate", "-o", &o],
            vec!["module \"j\"", "`axis`", "non-zero"],
        ),
        // A non-unit quaternion row.
        (
            format!(
                "{head}[[module]]\nname = \"t\"\nkind = \"table3\"\nstates = [[0.0, 0.0, 0.1, 1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.1, 1.0, 0.5, 0.0, 0.0]]\n"
            ),
            vec!["info"],
            vec!["module \"t\"", "states[1]", "norm", "not 1"],
        ),
        // A planar-only key on a spatial spec, and the reverse.
        (format!("{head}[grid]\nangles = 50\n{truss}"), vec!["info"], vec!["`angles`", "planar key"]),
        (format!("name = \"x\"\n[grid]\ndz = 0.1\n{truss}"), vec!["info"], vec!["`dz`", "spatial specs only"]),
        (
            "name = \"x\"\n[[module]]\nname = \"v\"\nkind = \"truss\"\ntwist = 1.0\nwidth = 0.2\nlegs = { states = 2, min = 0.15, max = 0.25 }\n".to_string(),
            vec!["info"],
            vec!["module \"v\"", "`twist`", "spatial specs only"],
        ),
        // An orientation level that would not fit in memory.
        (
            format!("{head}[grid]\norientation_level = 9\n{truss}"),
            vec!["info"],
            vec!["orientation_level", "would not fit in memory"],
        ),
    ];
    for (text, args, needles) in cases {
        let spec = write_spec(dir.path(), &text);
        let mut all: Vec<&str> = args.clone();
        all.insert(1, s(&spec));
        let err = fails(&all);
        assert!(err.contains("spec.toml"), "{args:?}: {err}");
        for n in needles {
            assert!(err.contains(n), "expected {n:?} in {err}");
        }
    }
    // A level that parses but whose counting arrays exceed the memory limit: refused before
    // allocating, naming the grid and the limit.
    let spec = small(dir.path(), 4, "orientation_level = 4\n");
    let err = fails(&["enumerate", s(&spec), "-o", &o, "--memory-limit", "256"]);
    assert!(err.contains("294912 orientation cells") && err.contains("MiB") && err.contains("256.0 MiB"), "{err}");
    assert!(!out.exists(), "nothing written after a refusal");
    // Planar-only options on a spatial spec, and a spatial-only option on a planar spec.
    let spec = small(dir.path(), 4, "");
    for (flags, needle) in [
        (vec!["--kernel", "bilinear"], "--kernel is planar only"),
        (vec!["--paper"], "--paper is planar only"),
        (vec!["--order", "12", "--exact-frames"], "--order, --exact-frames are planar only"),
        (vec!["--method", "hermite"], "--method hermite is planar only"),
    ] {
        let mut args = vec!["workspace", s(&spec), "-o", &o];
        args.extend(flags);
        let err = fails(&args);
        assert!(err.contains(needle), "expected {needle:?} in {err}");
    }
    let planar = common::cli::small_spec(dir.path());
    for flag in [["--model", "bin-centre"], ["--factor-level", "2"]] {
        let err = fails(&["workspace", s(&planar), "-o", &o, flag[0], flag[1]]);
        assert!(err.contains(&format!("{} is an option of spatial specs only", flag[0])), "{err}");
    }
    // Commands without a spatial form say so.
    let err = fails(&["fit", s(&spec), "-o", &o]);
    assert!(err.contains("spatial spec, which this command does not take"), "{err}");
    let err = fails(&["workspace", s(&planar), "-o", &o, "--paper", "--model", "bin-mean"]);
    assert!(err.contains("--model is an option of spatial specs only"), "{err}");
}
