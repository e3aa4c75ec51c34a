//! Regression tests of issue 8's defects, one named test each, through the command line
//! (library-level reproducers are unit tests next to the code they guard).

mod common;

use common::cli::{errors as fails, example, succeeds_all as succeeds, wsd};
use std::path::Path;

fn spec(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.display().to_string()
}

fn module_spec(module: &str) -> String {
    format!("name = \"x\"\n[[module]]\nname = \"m\"\n{module}\n")
}

#[test]
fn defect_01_bin_index_overflow_is_refused_with_the_field() {
    let d = tempfile::tempdir().unwrap();
    let cases = [
        ("kind = \"prismatic\"\nextensions = [0.0, 1e19]", "extensions"),
        ("kind = \"prismatic\"\nextensions = [0.0, 1e18]", "extensions"),
        ("kind = \"table\"\nstates = [[1e300, -1e300, 0.0], [0.0, 0.0, 0.0]]", "states"),
        ("kind = \"revolute\"\nlength = 1e300\nangles = [0.0, 1.0]", "length"),
    ];
    for (i, (m, field)) in cases.iter().enumerate() {
        let p = spec(d.path(), &format!("s{i}.toml"), &module_spec(m));
        let out = d.path().join(format!("o{i}")).display().to_string();
        for cmd in [&["info", &p][..], &["enumerate", &p, "-o", &out], &["sample", &p, "-o", &out, "-n", "1000"]] {
            let e = fails(cmd);
            assert!(e.contains(&format!("`{field}`")) && e.contains(&format!("s{i}.toml")), "{cmd:?}: {e}");
        }
    }
}

#[test]
fn defect_02_saturating_indices_and_tiny_dx_are_refused() {
    let d = tempfile::tempdir().unwrap();
    let p = spec(d.path(), "t.toml", &module_spec("kind = \"table\"\nstates = [[1e300, 0, 0], [-1e300, 0, 0]]"));
    let out = d.path().join("o").display().to_string();
    fails(&["enumerate", &p, "-o", &out]);
    assert!(!d.path().join("o/density.json").exists());
    let p = spec(
        d.path(),
        "dx.toml",
        "name = \"x\"\n[grid]\ndx = 1e-300\n[[module]]\nname = \"m\"\nkind = \"prismatic\"\nextensions = [0.1]\n",
    );
    let e = fails(&["enumerate", &p, "-o", &out]);
    assert!(e.contains("dx"), "{e}");
}

#[test]
fn defect_03_raised_memory_limit_past_2_31_bins_is_an_error() {
    let d = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(example("paper-section-4-half.toml")).unwrap();
    let text = text.replace("\ndx = 0.05\ndy = 0.05\n", "\ndx = 1e-4\ndy = 1e-4\n");
    assert!(text.contains("dx = 1e-4"), "the half spec's [grid] has dx = dy = 0.05");
    let p = spec(d.path(), "half.toml", &text);
    let out = d.path().join("o").display().to_string();
    let e = fails(&["sample", &p, "-o", &out, "-n", "1000", "--memory-limit", "10000000"]);
    assert!(e.contains("2^31"), "{e}");
}

#[test]
fn defect_04_truncate_zero_is_refused() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("o").display().to_string();
    let e = fails(&[
        "workspace",
        example("paper-section-4-half.toml").to_str().unwrap(),
        "-o",
        &out,
        "--method",
        "hermite",
        "--order",
        "10",
        "--truncate",
        "0",
    ]);
    assert!(e.contains("truncate") || e.contains("at least 1"), "{e}");
}

#[test]
fn defect_05_series_memory_is_estimated_before_allocating() {
    let d = tempfile::tempdir().unwrap();
    let s = d.path().join("s.json").display().to_string();
    let half = example("paper-section-4-half.toml");
    for order in ["1000000", "1000"] {
        let e = fails(&["fit", half.to_str().unwrap(), "--order", order, "-o", &s]);
        assert!(e.contains("MiB"), "{e}");
    }
    let out = d.path().join("o").display().to_string();
    let e = fails(&["workspace", half.to_str().unwrap(), "-o", &out, "--method", "hermite", "--order", "200"]);
    assert!(e.contains("MiB"), "{e}");
}

#[test]
fn defect_06_untruncated_powers_are_refused_up_front() {
    let d = tempfile::tempdir().unwrap();
    let p = spec(
        d.path(),
        "b.toml",
        "name = \"b\"\n[[module]]\nname = \"t\"\nkind = \"truss\"\nwidth = 0.2\nlegs = { states = 2, min = 0.15, max = 0.25 }\n",
    );
    let s = d.path().join("s.json").display().to_string();
    succeeds(&["fit", &p, "--order", "10", "-o", &s]);
    let out = d.path().join("p.json").display().to_string();
    let t = std::time::Instant::now();
    let e = fails(&["power", &s, "--times", "1024", "-o", &out]);
    assert!(e.contains("MiB") && e.contains("truncate"), "{e}");
    assert!(t.elapsed().as_secs() < 20, "refused before any work");
    succeeds(&["power", &s, "--times", "1024", "--truncate", "10", "-o", &out]);
}

#[test]
fn defect_07_no_nan_series_is_written() {
    let d = tempfile::tempdir().unwrap();
    let small = spec(
        d.path(),
        "b3.toml",
        "name = \"b3\"\n[[module]]\nname = \"t\"\nkind = \"truss\"\nwidth = 0.2\nlegs = { states = 2, min = 0.15, max = 0.25 }\n[[chain]]\nmodule = \"t\"\ncount = 3\n",
    );
    let s = d.path().join("s.json").display().to_string();
    for scale in ["1e300", "1e-300"] {
        let e = fails(&["fit", &small, "--order", "4", "--scale", scale, "-o", &s]);
        assert!(e.contains("scale"), "{e}");
        assert!(!d.path().join("s.json").exists());
    }
    succeeds(&["fit", &small, "--order", "4", "-o", &s]);
    // A power of 2^40 copies: a huge but finite log mass, never NaN.
    let p = d.path().join("p.json").display().to_string();
    succeeds(&["power", &s, "--times", "1099511627776", "--truncate", "4", "-o", &p]);
    let doc: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
    let lf = doc["log_factor"].as_f64().unwrap();
    assert!(lf.is_finite() && lf > 1e12, "{lf}");
    let e = fails(&["evaluate", &p, "-o", d.path().join("ep").to_str().unwrap()]);
    assert!(e.contains("p.json"), "{e}");
    // A series file with a huge log factor is evaluated, and its pictures refused cleanly
    // (before the fix: a panic inside plotters).
    let mut doc: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&s).unwrap()).unwrap();
    doc["log_factor"] = serde_json::json!(1e308);
    std::fs::write(&s, doc.to_string()).unwrap();
    let e = fails(&["evaluate", &s, "-o", d.path().join("e").to_str().unwrap()]);
    assert!(e.contains("log factor"), "{e}");
    assert!(!d.path().join("e").join("density.json").exists(), "nothing half-written");
}

/// Past 1.8e308 configurations every number in density.json stays finite (the log factor
/// carries the size), the messages print the mass as a power of ten (not `inf`), and the
/// result reads back. (`fit --scale 1e-300`, the other half of the defect, is in defect 7.)
#[test]
fn defect_08_written_files_never_hold_null() {
    let d = tempfile::tempdir().unwrap();
    // 300 prismatic modules of 16 states: 2^1200 ≈ 10^361 configurations; segments reach
    // several bins, so the grid resolves them.
    let ext: Vec<String> = (0..16).map(|i| format!("{}", i as f64 / 16.0)).collect();
    let p = spec(
        d.path(),
        "long.toml",
        &format!(
            "name = \"long\"\n[grid]\ndx = 1.0\ndy = 1.0\nangles = 4\n[[module]]\nname = \"m\"\nkind = \"prismatic\"\nextensions = [{}]\n[[chain]]\nmodule = \"m\"\ncount = 300\n",
            ext.join(", ")
        ),
    );
    let out = d.path().join("o");
    let o = out.display().to_string();
    let said = succeeds(&["workspace", &p, "-o", &o, "--method", "discrete", "--kernel", "bilinear"]);
    assert!(said.contains("mass 10^361.") && !said.replace("wsdensity info", "").contains("inf"), "{said}");
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("density.json")).unwrap()).unwrap();
    for field in ["mass", "log_factor", "log10_configurations", "seconds"] {
        let v = doc[field].as_f64().unwrap_or_else(|| panic!("{field} is not a number: {doc}"));
        assert!(v.is_finite(), "{field} = {v}");
    }
    assert!(doc["log10_configurations"].as_f64().unwrap() > 361.0);
    let said = succeeds(&["diff", &o, &o]);
    assert!(said.contains("0.0000%") && said.contains("10^361.") && !said.contains("inf"), "{said}");
}

#[test]
fn defect_09_coarse_grid_discrete_garbage_is_refused() {
    let d = tempfile::tempdir().unwrap();
    // A 1024-module binary truss chain at dx = 4.
    let chain = "name = \"c\"\n[grid]\ndx = 4.0\ndy = 4.0\n[[module]]\nname = \"t\"\nkind = \"truss\"\nwidth = 0.2\nlegs = { states = 2, min = 0.15, max = 0.25 }\n[[chain]]\nmodule = \"t\"\ncount = 1024\n";
    let p = spec(d.path(), "long.toml", chain);
    let out = d.path().join("o").display().to_string();
    for kernel in ["moment-corrected", "bilinear"] {
        let e = fails(&["workspace", &p, "-o", &out, "--method", "discrete", "--kernel", kernel]);
        assert!(e.contains("too coarse"), "{kernel}: {e}");
    }
}

#[test]
fn defect_10_long_chains_are_linear() {
    let d = tempfile::tempdir().unwrap();
    let p = spec(
        d.path(),
        "l.toml",
        "name = \"l\"\n[grid]\ndx = 1000.0\ndy = 1000.0\nangles = 4\n[[module]]\nname = \"m\"\nkind = \"revolute\"\nlength = 0.1\nangles = [-0.1, 0.0, 0.1]\n[[chain]]\nmodule = \"m\"\ncount = 10000\n",
    );
    let t = std::time::Instant::now();
    succeeds(&["info", &p]);
    eprintln!("info on 10^4 revolute modules: {:?}", t.elapsed());
    assert!(t.elapsed().as_secs() < 60, "info on 10^4 modules took {:?}", t.elapsed());
    let p2 = spec(d.path(), "l2.toml", &std::fs::read_to_string(&p).unwrap().replace("10000", "10001"));
    let e = fails(&["info", &p2]);
    assert!(e.contains("10000 modules"), "{e}");
}

/// Every file of a result directory, name → bytes (temporaries and backups included, so a
/// leftover shows up as a difference).
fn snapshot(dir: &Path) -> std::collections::BTreeMap<String, Vec<u8>> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file())
        .map(|p| (p.file_name().unwrap().to_string_lossy().into_owned(), std::fs::read(&p).unwrap()))
        .collect()
}

/// A result directory ends up wholly old or wholly new: a rename that fails half-way restores
/// the files already replaced, and Ctrl-C (or SIGTERM) leaves the earlier result and no
/// temporaries behind.
#[test]
fn defect_11_result_directories_are_wholly_old_or_wholly_new() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("o");
    let out_s = out.to_str().unwrap();
    let half = example("paper-section-4-half.toml");
    let half = half.to_str().unwrap();
    succeeds(&["sample", half, "--samples", "100000", "--seed", "1", "--out", out_s]);
    // A failed rename: theta.png is a non-empty directory, so its rename fails after
    // density.npy, density.json and xy.png were moved in; they must be restored.
    std::fs::remove_file(out.join("theta.png")).unwrap();
    std::fs::create_dir(out.join("theta.png")).unwrap();
    std::fs::write(out.join("theta.png").join("x"), "x").unwrap();
    let before = snapshot(&out);
    assert!(before.contains_key("density.npy") && before.contains_key("xy.png"), "{:?}", before.keys());
    let e = fails(&["sample", half, "--samples", "100000", "--seed", "2", "--out", out_s]);
    assert!(e.contains("theta.png") && e.contains("no file of this result was changed"), "{e}");
    assert_eq!(snapshot(&out), before, "the earlier result is intact, no temporaries");
    std::fs::remove_dir_all(out.join("theta.png")).unwrap();
    succeeds(&["sample", half, "--samples", "100000", "--seed", "3", "--out", out_s]);
    let before = snapshot(&out);

    // Interrupted runs: a sample far too long to finish, stopped by SIGINT and by SIGTERM.
    for signal in ["-INT", "-TERM"] {
        let child = std::process::Command::new(assert_cmd::cargo::cargo_bin("wsdensity"))
            .args(["sample", half, "--samples", "1000000000000", "--out", out_s])
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        std::thread::sleep(std::time::Duration::from_millis(1500));
        let killed = std::process::Command::new("kill").args([signal, &child.id().to_string()]).status().unwrap();
        assert!(killed.success());
        let o = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(130), "{signal}: {:?}, {err}", o.status);
        assert!(err.contains("interrupted") && !err.contains("panicked"), "{err}");
        assert_eq!(snapshot(&out), before, "{signal}: the earlier result is intact, no temporaries");
    }
}

#[test]
fn defect_12_csv_first_rows_are_not_dropped() {
    let d = tempfile::tempdir().unwrap();
    std::fs::write(d.path().join("bom.csv"), "\u{feff}0.1,0,0\n0.2,0,0\n").unwrap();
    std::fs::write(d.path().join("typo.csv"), "0.1,0,0o\n0.2,0,0\n").unwrap();
    let p = spec(d.path(), "c.toml", &module_spec("kind = \"table\"\nfile = \"bom.csv\""));
    let out = succeeds(&["info", &p]);
    assert!(out.contains("2 states"), "{out}");
    let p = spec(d.path(), "t.toml", &module_spec("kind = \"table\"\nfile = \"typo.csv\""));
    let e = fails(&["info", &p]);
    assert!(e.contains("typo.csv") && e.contains("line 1"), "{e}");
}

#[test]
fn defect_13_lying_npy_headers_and_huge_i0_are_refused() {
    let d = tempfile::tempdir().unwrap();
    let dir = d.path().join("r");
    let r = dir.display().to_string();
    succeeds(&["enumerate", example("fig1-binary.toml").to_str().unwrap(), "-o", &r]);
    let json_path = dir.join("density.json");
    let orig = std::fs::read_to_string(&json_path).unwrap();
    // A header and JSON claiming a big array over a small file: 14 GB (past the memory
    // limit) and 16 MB (within it, but the file is too short).
    let npy = dir.join("density.npy");
    let bytes = std::fs::read(&npy).unwrap();
    for (n, needle) in [(6000, "MiB"), (200, "density.npy")] {
        let mut doc: serde_json::Value = serde_json::from_str(&orig).unwrap();
        doc["grid"]["nx"] = serde_json::json!(n);
        doc["grid"]["ny"] = serde_json::json!(n);
        let angles = doc["grid"]["angles"].as_u64().unwrap();
        std::fs::write(&json_path, doc.to_string()).unwrap();
        let hlen = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
        let header = String::from_utf8_lossy(&bytes[10..10 + hlen]).to_string();
        let shape_start = header.find("'shape': (").unwrap() + 10;
        let shape_end = shape_start + header[shape_start..].find(')').unwrap();
        let mut h =
            format!("{}{n}, {n}, {angles}{}", &header[..shape_start], &header[shape_end..]).trim_end().to_string();
        while (10 + h.len() + 1) % 64 != 0 {
            h.push(' ');
        }
        h.push('\n');
        let mut out = bytes[..8].to_vec();
        out.extend_from_slice(&(h.len() as u16).to_le_bytes());
        out.extend_from_slice(h.as_bytes());
        out.extend_from_slice(&bytes[10 + hlen..]);
        std::fs::write(&npy, out).unwrap();
        let e = fails(&["diff", &r, &r]);
        assert!(e.contains(needle), "{n}: {e}");
    }
    // i0 near i64::MAX.
    let mut doc: serde_json::Value = serde_json::from_str(&orig).unwrap();
    doc["grid"]["i0"] = serde_json::json!(i64::MAX - 1);
    std::fs::write(&json_path, doc.to_string()).unwrap();
    let e = fails(&["diff", &r, &r]);
    assert!(e.contains("density.json"), "{e}");
}

#[test]
fn defect_14_unbounded_reads_are_capped() {
    let e = fails(&["info", "/dev/zero"]);
    assert!(e.contains("/dev/zero"), "{e}");
    let d = tempfile::tempdir().unwrap();
    let e = fails(&["evaluate", "/dev/zero", "-o", d.path().join("o").to_str().unwrap()]);
    assert!(e.contains("/dev/zero"), "{e}");
}

/// Messages: a zero segment length or refinement is refused by the parser before anything
/// mentions "0-module segments"; `--paper` with an option it fixes itself is an error, not
/// silently ignored.
#[test]
fn defect_15_messages_are_not_misleading() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("o").display().to_string();
    let mixed = example("mixed-chain.toml");
    let mixed = mixed.to_str().unwrap();
    for (flag, method) in [("--segment", "discrete"), ("--segment", "hermite"), ("--refine", "discrete")] {
        let o = wsd().args(["workspace", mixed, "-o", &out, "--method", method, flag, "0"]).output().unwrap();
        let all = String::from_utf8_lossy(&o.stdout).to_string() + &String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && !all.contains("0-module") && all.contains(flag), "{flag}: {all}");
    }
    for extra in [&["--method", "sample"][..], &["--order", "20"], &["--kernel", "bilinear"]] {
        let mut args = vec!["workspace", "-o", &out, "--paper"];
        args.extend_from_slice(extra);
        let o = wsd().args(&args).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr).to_string();
        assert!(!o.status.success() && err.contains("--paper") && err.contains(extra[0]), "{extra:?}: {err}");
    }
    assert!(!d.path().join("o").exists());
}

/// A closed pipe ends the command quietly (default SIGPIPE action), not with a panic.
#[test]
fn defect_17_closed_pipe_is_quiet() {
    use std::process::Stdio;
    let mut child = std::process::Command::new(assert_cmd::cargo::cargo_bin("wsdensity"))
        .args(["info", example("mixed-chain.toml").to_str().unwrap()])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take()); // the reader goes away before anything is written
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.is_empty(), "stderr: {err}");
    #[cfg(unix)]
    {
        use std::os::unix::process::ExitStatusExt;
        assert_eq!(out.status.signal(), Some(13), "ended by SIGPIPE, as `head` expects: {:?}", out.status);
    }
}

/// `diff` of results whose log factors differ beyond f64 (or are huge and equal) prints
/// finite percentages or says why, never `NaN%` or `inf%`.
#[test]
fn defect_16_diff_with_huge_log_factors_prints_no_nan() {
    let d = tempfile::tempdir().unwrap();
    let small = spec(
        d.path(),
        "b3.toml",
        "name = \"b3\"\n[[module]]\nname = \"t\"\nkind = \"truss\"\nwidth = 0.2\nlegs = { states = 2, min = 0.15, max = 0.25 }\n[[chain]]\nmodule = \"t\"\ncount = 3\n",
    );
    let a = d.path().join("a");
    let b = d.path().join("b");
    let (sa, sb) = (a.display().to_string(), b.display().to_string());
    // A moment-corrected discrete result has negative bins: with a huge factor, +∞ and −∞
    // would meet in the marginal sums.
    succeeds(&["workspace", &small, "-o", &sa, "--method", "discrete", "--segment", "1"]);
    succeeds(&["enumerate", &small, "-o", &sb]);
    let set = |dir: &Path, lf: f64| {
        let p = dir.join("density.json");
        let mut doc: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
        doc["log_factor"] = serde_json::json!(lf);
        std::fs::write(&p, doc.to_string()).unwrap();
    };
    for (la, lb) in [(1e308, 0.0), (0.0, 1e308), (1e308, 1e308), (800.0, 0.0)] {
        set(&a, la);
        set(&b, lb);
        for (x, y) in [(&sa, &sb), (&sb, &sa), (&sa, &sa)] {
            let said = succeeds(&["diff", x, y]);
            assert!(!said.contains("NaN") && !said.contains("inf"), "{la} {lb}: {said}");
        }
    }
    set(&a, 0.0);
    set(&b, 0.0);
    let said = succeeds(&["diff", &sa, &sb]);
    assert!(said.contains("ratio − 1 = "), "{said}");
}

/// Determinism (issue 8, "Also"): Monte Carlo is bit-identical for any thread count.
#[test]
fn monte_carlo_is_thread_count_independent() {
    let spec = wsdensity::spec::Spec::from_file(&example("mixed-chain.toml")).unwrap();
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let opts = wsdensity::sample::SampleOptions { samples: 300_000, seed: 11, ..Default::default() };
            wsdensity::sample::sample(&spec.chain, spec.spacing, &opts).unwrap().histogram
        })
    };
    let one = run(1);
    for threads in [2, 3] {
        assert_eq!(run(threads).values, one.values, "{threads} threads");
    }
}
